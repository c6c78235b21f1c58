"""Everything the twin writes goes through here, so that no file or folder ever holds a partial or
stale result passed off as complete.

* :func:`check_output_dir` and :func:`check_output_file` are called before any work: a target
  that is a file where a folder is expected (or the reverse), that cannot be written, or that
  already holds something (unless ``force``) is refused with a :class:`~twin.errors.TwinInputError`.
* :func:`staged_dir` yields a temporary folder beside the target; once everything has been
  written into it, it takes the target's place whole (an old folder, replaced only with
  ``force``, is moved aside first and removed last; if the swap fails it is put back as it was).
* :func:`atomic_file` writes one file beside its target and renames it into place at the end
  (:func:`write_json`, :func:`write_text` and :func:`write_csv` use it, as do the tables of
  :func:`write_table_csv` and :func:`write_parquet` and the figures of :func:`write_figure`);
  :func:`write_mdf` has asammdf save an MDF4 file beside its target, renamed into place the same way.
* :func:`open_batch_dir` checks and marks the folder of a batch (twin.fleet) that keeps each
  finished task in it as it finishes, each file written whole as above; an earlier batch of the
  same kind is gone on with.

Renames stay within one folder, so they are atomic on POSIX file systems. Replacing a non-empty
folder takes two renames (old aside, new in): between them, for a moment, the target is absent,
never partial.
"""

from __future__ import annotations

import csv
import errno
import json
import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Iterable, Iterator, Mapping

import numpy as np

from twin.errors import TwinInputError


def _fmt(x: float) -> str:
    return "nan" if not np.isfinite(x) else f"{x:.9g}"


def json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serializable: {type(o).__name__}")


# ---------------------------------------------------------------------------------------------
# checks, before any work


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _nearest_existing(path: Path) -> Path:
    p = path
    while not (p.exists() or p.is_symlink()) and p != p.parent:
        p = p.parent
    return p


def _check_writable_parent(target: Path, where: str, field: str) -> None:
    """The folder ``target`` goes into (or its nearest existing ancestor, as it will be created)
    must be a folder in which a file can be made: tried with an empty temporary folder."""
    parent = Path(os.path.abspath(target)).parent
    base = _nearest_existing(parent)
    if not base.is_dir():
        raise TwinInputError(where, field, f"{base} is a file; expected a path whose parents are folders")
    try:
        probe = tempfile.mkdtemp(prefix=".twin-probe-", dir=base)
    except OSError as exc:
        raise TwinInputError(where, field, f"cannot write in {base} ({exc.strerror or type(exc).__name__}); "
                             "expected a writable place") from None
    os.rmdir(probe)


def _holds(folder: Path, path: Path) -> bool:
    try:
        return Path(os.path.realpath(path)).is_relative_to(Path(os.path.realpath(folder)))
    except (OSError, ValueError):
        return False


def _is_nonempty_dir(path: Path, where: str, field: str) -> bool:
    try:
        with os.scandir(path) as it:
            return next(it, None) is not None
    except OSError as exc:
        raise TwinInputError(where, field, f"cannot read the folder ({exc.strerror or type(exc).__name__}); "
                             "expected a readable output folder") from None


def check_output_dir(path, *, force: bool = False, inputs: Iterable = (), field: str = "--out") -> Path:
    """Refuse, before any work, an output folder the run could not write as a whole.

    ``path`` must be a folder or not exist yet, and its parent writable; a non-empty folder is
    refused unless ``force`` (it will be replaced whole), and even then when it holds the current
    folder or one of ``inputs`` (files the run reads)."""
    where = str(path)
    p = Path(path)
    if p.is_symlink() and not p.exists():
        raise TwinInputError(where, field, "a dangling symbolic link; expected a folder or a new path")
    if p.exists() and not p.is_dir():
        raise TwinInputError(where, field, "is a file; expected a folder (new, empty, or replaced whole with --force)")
    if p.is_dir() and _is_nonempty_dir(p, where, field):
        if not force:
            raise TwinInputError(where, field, "folder not empty; expected a new or empty folder, or --force to "
                                 "replace it whole")
        if _holds(p, Path.cwd()):
            raise TwinInputError(where, field, "holds the current folder; expected a folder that can be replaced whole")
        for inp in inputs:
            if inp is not None and _holds(p, Path(inp)):
                raise TwinInputError(where, field, f"holds the input {inp}; expected an output folder apart from "
                                     "the inputs (--force replaces it whole)")
    _check_writable_parent(p, where, field)
    return p


def check_output_file(path, *, force: bool = False, field: str = "--out") -> Path:
    """Refuse, before any work, an output file that is a folder, exists (unless ``force``) or
    cannot be written."""
    where = str(path)
    p = Path(path)
    if p.is_dir():
        raise TwinInputError(where, field, "is a folder; expected a file")
    if (p.exists() or p.is_symlink()) and not force:
        raise TwinInputError(where, field, "file exists; expected a new file, or --force to replace it")
    _check_writable_parent(p, where, field)
    return p


# ---------------------------------------------------------------------------------------------
# writing


@contextmanager
def atomic_file(path, mode: str = "w", **open_kwargs) -> Iterator[IO]:
    """Open a temporary file beside ``path``; on success rename it to ``path``, on error remove it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".partial", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_umask())   # as open() would have made it
        with os.fdopen(fd, mode, **open_kwargs) as fh:
            yield fh
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text(path, text: str) -> None:
    with atomic_file(path, "w", encoding="utf-8", newline="\n") as fh:
        fh.write(text)


def write_json(path, obj) -> None:
    with atomic_file(path, "w", encoding="utf-8") as fh:
        json.dump(obj, fh, indent=2, default=json_default)
        fh.write("\n")


def write_csv(path, columns: Mapping[str, np.ndarray], comments: Mapping[str, str] | None = None) -> None:
    names = list(columns)
    data = np.column_stack([np.asarray(columns[n], dtype=float) for n in names])
    with atomic_file(path, "w", newline="") as fh:
        for k, v in (comments or {}).items():
            fh.write(f"# {k}: {v}\n")
        w = csv.writer(fh)
        w.writerow(names)
        for row in data:
            w.writerow([_fmt(x) for x in row])


def _swap_in(new: Path, target: Path, force: bool, field: str) -> None:
    """Put folder ``new`` in the place of ``target``: a missing or empty target is replaced by one
    rename; a non-empty one (only with ``force``) is moved aside, then removed once ``new`` is in."""
    try:
        os.replace(new, target)
        return
    except OSError as exc:
        if exc.errno not in (errno.ENOTEMPTY, errno.EEXIST, errno.ENOTDIR, errno.EISDIR):
            raise
    where = str(target)
    if not target.is_dir():
        raise TwinInputError(where, field, "is a file; expected a folder (new, empty, or replaced whole with --force)")
    if not force:
        raise TwinInputError(where, field, "folder not empty; expected a new or empty folder, or --force to "
                             "replace it whole")
    aside = Path(tempfile.mkdtemp(prefix=f".{target.name}.old-", dir=target.parent))
    old = aside / target.name
    os.replace(target, old)
    try:
        os.replace(new, target)
    except BaseException:
        os.replace(old, target)   # the old folder back, as it was
        shutil.rmtree(aside, ignore_errors=True)
        raise
    shutil.rmtree(aside, ignore_errors=True)


@contextmanager
def staged_dir(out_dir, *, force: bool = False, field: str = "--out") -> Iterator[Path]:
    """Yield an empty temporary folder beside ``out_dir``; on success it becomes ``out_dir``
    whole (see :func:`_swap_in`); on error ``out_dir`` is left as it was and the temporary
    folder removed."""
    target = Path(os.path.realpath(out_dir))   # a link to a folder: the folder it names is replaced
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.partial-", dir=target.parent))
    try:
        yield tmp
        os.chmod(tmp, 0o777 & ~_umask())   # as mkdir would have made it
        _swap_in(tmp, target, force, field)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def write_mdf(path, groups, *, comment: str = "", start_time=None) -> None:
    """An ASAM MDF 4.10 file through asammdf: one channel group per entry of ``groups`` (a dict with
    ``comment``, ``time_s`` and ``channels``, each channel a dict with ``name``, ``values`` and
    ``unit``), saved to a temporary file beside ``path`` and renamed into place at the end."""
    from asammdf import MDF, Signal

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    mdf = MDF(version="4.10")
    try:
        if start_time is not None:
            mdf.header.start_time = start_time
        if comment:
            mdf.header.comment = comment
        for g in groups:
            mdf.append([Signal(np.asarray(ch["values"]), np.asarray(g["time_s"], dtype=np.float64), name=ch["name"],
                               unit=ch["unit"]) for ch in g["channels"]], comment=g["comment"])
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".partial.mf4", dir=path.parent)
        os.close(fd)
        try:
            mdf.save(tmp, overwrite=True)
            os.chmod(tmp, 0o666 & ~_umask())
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    finally:
        mdf.close()


# ---------------------------------------------------------------------------------------------
# tables, figures and batch folders (twin.fleet)

TABLE_TYPES = ("float64", "int64", "bool", "string")


def _cell(value, kind: str) -> str:
    if value is None:
        return ""
    if kind == "float64":
        return "nan" if value != value else repr(float(value))   # repr: the shortest text that reads back exactly
    if kind == "bool":
        return "true" if value else "false"
    return str(value)


def write_table_csv(path, columns: Mapping[str, list], types: Mapping[str, str]) -> None:
    """A table as CSV: a header row, then one row per entry; floats as their shortest exact text,
    an empty cell for a missing value."""
    names = list(columns)
    n = len(next(iter(columns.values()), []))
    with atomic_file(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for i in range(n):
            w.writerow([_cell(columns[c][i], types[c]) for c in names])


def write_parquet(path, columns: Mapping[str, list], types: Mapping[str, str]) -> None:
    """A table as Parquet through pyarrow, each column of its type in ``types`` (one of
    TABLE_TYPES), None a null."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    kinds = {"float64": pa.float64(), "int64": pa.int64(), "bool": pa.bool_(), "string": pa.string()}
    table = pa.table({c: pa.array(v, type=kinds[types[c]]) for c, v in columns.items()})
    with atomic_file(path, "wb") as fh:
        pq.write_table(table, fh)


def write_figure(path, fig, *, dpi: int = 110) -> None:
    """A matplotlib figure as PNG (rendered with Agg by ``Figure.savefig``)."""
    with atomic_file(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=dpi)


def open_batch_dir(path, marker_name: str, marker: Mapping, *, force: bool = False, inputs: Iterable = (),
                   field: str = "--out", create: bool = True) -> bool:
    """The folder of a batch whose finished tasks are kept in it as they finish: a folder that
    ``marker_name`` marks as a batch of the same ``kind`` is taken up again (True); a new or empty
    one is made and marked, as is a non-empty one with ``force``, which replaces it whole
    (False). Anything else is refused before any work, as :func:`check_output_dir` refuses.
    ``create=False`` only checks (and says whether it would take the folder up again)."""
    p = Path(path)
    mark = p / marker_name
    if not force and p.is_dir() and mark.is_file():
        try:
            old = json.loads(mark.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            old = None
        if not isinstance(old, dict) or old.get("kind") != marker.get("kind"):
            raise TwinInputError(str(p), field, f"holds another batch ({mark.name} is not a {marker.get('kind')} "
                                 "batch's); expected a new or empty folder, a folder of the same command to go on "
                                 "with, or --force to replace it whole")
        _check_writable_parent(p, str(p), field)
        return True
    check_output_dir(p, force=force, inputs=inputs, field=field)
    if not create:
        return False
    if p.is_dir() and _is_nonempty_dir(p, str(p), field):
        with staged_dir(p, force=True, field=field) as tmp:
            write_json(tmp / marker_name, dict(marker))
    else:
        p.mkdir(parents=True, exist_ok=True)
        write_json(mark, dict(marker))
    return False
