"""What a task's result is keyed by, and where finished tasks are kept.

A task's key is the SHA-256 of its inputs: the kind of task, the scenario file's text, the bytes of
every recording it reads, its parameters, and the code version (:func:`code_version`: the bytes of
every model layout and of every module a task can run, which is all of the twin but the layers
that only draw or parse the command line and the batch's own bookkeeping (``NOT_RUN``), and the
versions of Python, MuJoCo, NumPy and SciPy). Change any of them and the task is computed again;
leave them and a rerun reuses it.

A batch folder keeps each finished task as ``tasks/<key>.json`` (written whole, through
:mod:`twin.io.outputs`), marked as a batch by ``batch.json``."""

from __future__ import annotations

import functools
import hashlib
import json
import platform
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from twin.io.outputs import open_batch_dir, write_json

TWIN_DIR = Path(__file__).resolve().parent.parent
MODELS_DIR = TWIN_DIR.parent / "models"
MARKER = "batch.json"
TASKS = "tasks"
FORMAT = 1   # of a stored task; another format is computed again
# Modules no task runs (relative to the twin's folder): a change to them leaves the results as they were.
NOT_RUN = ("report/", "commands/", "perf/", "cli.py", "__main__.py", "fleet/")
RUN_ANYWAY = ("fleet/__init__.py", "fleet/tasks.py", "fleet/vary.py", "fleet/store.py")


def task_module(rel: str) -> bool:
    """Whether the module at ``rel`` (e.g. ``sim/run.py``) is one a task can run."""
    return rel in RUN_ANYWAY or not rel.startswith(NOT_RUN)


def digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    """The hash of the twin's code and models and of the libraries its numbers depend on."""
    import mujoco
    import numpy
    import scipy

    h = hashlib.sha256()
    files = [f for f in sorted(TWIN_DIR.rglob("*.py")) if task_module(f.relative_to(TWIN_DIR).as_posix())]
    files += sorted(MODELS_DIR.glob("*/layout.toml"))
    for f in files:
        h.update(str(f.relative_to(TWIN_DIR.parent)).encode())
        h.update(b"\0")
        h.update(f.read_bytes())
        h.update(b"\0")
    h.update(f"python {platform.python_version()} mujoco {mujoco.__version__} numpy {numpy.__version__} "
             f"scipy {scipy.__version__}".encode())
    return h.hexdigest()


def file_digest(path) -> str:
    return digest(Path(path).read_bytes())


def task_key(kind: str, inputs: Mapping[str, Any]) -> str:
    """The key of a task of ``kind`` over ``inputs`` (texts, file digests, parameters: JSON)."""
    text = json.dumps({"kind": kind, "format": FORMAT, "code": code_version(), "inputs": inputs}, sort_keys=True)
    return digest(text.encode())


class TaskStore:
    """The finished tasks of a batch folder, by key."""

    def __init__(self, folder, *, resumed: bool = False):
        self.folder = Path(folder)
        self.resumed = resumed   # the folder held an earlier batch of the same command

    @classmethod
    def open(cls, folder, kind: str, *, force: bool = False, inputs=(), create: bool = True) -> "TaskStore":
        """The store of batch folder ``folder`` for a batch of ``kind``, checked and made before
        any work (twin.io.outputs.open_batch_dir; ``create=False``: checked only)."""
        resumed = open_batch_dir(folder, MARKER, {"kind": kind, "format": FORMAT}, force=force, inputs=inputs,
                                 create=create)
        return cls(folder, resumed=resumed)

    def path(self, key: str) -> Path:
        return self.folder / TASKS / f"{key}.json"

    def get(self, key: str) -> dict | None:
        """The stored record of ``key``, or None (also for a file that cannot be read back: it is
        computed again)."""
        try:
            record = json.loads(self.path(key).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
        return record if isinstance(record, dict) and record.get("key") == key else None

    def put(self, key: str, record: Mapping) -> None:
        write_json(self.path(key), {**record, "key": key})

    def drop_stale(self, patterns: Sequence[str], keep: Iterable[str]) -> list[str]:
        """Remove the figures an earlier batch of this folder wrote that this one does not (files at
        the folder's top matching ``patterns``, glob, other than ``keep``), so that none is left
        beside this batch's as if it were its own; the names removed."""
        keep = set(keep)
        gone = sorted({p.name for pat in patterns for p in self.folder.glob(pat) if p.is_file() and p.name not in keep})
        for name in gone:
            (self.folder / name).unlink()
        return gone
