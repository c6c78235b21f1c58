"""The one writer of the project (twin/io/outputs.py): targets checked before any work, files and
folders written beside their target and moved into place whole, an old folder replaced only with
force and left as it was when anything fails."""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pytest

from twin.errors import TwinInputError
from twin.io import outputs
from twin.io.outputs import (
    atomic_file,
    check_output_dir,
    check_output_file,
    staged_dir,
    write_json,
)
from twin.io.recording import Recording, RecordingMeta, read_recording, write_recording

TWIN = Path(outputs.__file__).resolve().parent.parent


def _tree(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else b"<dir>")
            for p in sorted(folder.rglob("*"))}


def _leftovers(parent: Path) -> list[str]:
    return [p.name for p in parent.iterdir() if ".partial" in p.name or ".old-" in p.name]


@pytest.fixture
def old(tmp_path) -> Path:
    """A folder from an earlier run, with a stale file and a user's subfolder named like an output."""
    out = tmp_path / "out"
    (out / "summary.json").mkdir(parents=True)
    (out / "summary.json" / "notes.txt").write_text("mine")
    (out / "paper_old.png").write_bytes(b"stale")
    return out


# ----- checks before any work -----------------------------------------------------------------


def test_a_new_or_empty_folder_passes(tmp_path):
    assert check_output_dir(tmp_path / "a" / "b") == tmp_path / "a" / "b"
    (tmp_path / "empty").mkdir()
    check_output_dir(tmp_path / "empty")
    assert not (tmp_path / "a").exists(), "the check created a folder"


@pytest.mark.parametrize("case,needle", [
    ("file", "is a file; expected a folder"),
    ("under_a_file", "is a file; expected a path whose parents are folders"),
    ("non_empty", "folder not empty; expected a new or empty folder, or --force"),
    ("dangling_link", "dangling symbolic link"),
    ("unwritable", "cannot write in /proc"),
])
def test_a_folder_that_cannot_take_the_outputs_is_refused(tmp_path, old, case, needle):
    (tmp_path / "f").write_text("x")
    (tmp_path / "dangling").symlink_to(tmp_path / "nowhere")
    target = {"file": tmp_path / "f", "under_a_file": tmp_path / "f" / "out", "non_empty": old,
              "dangling_link": tmp_path / "dangling", "unwritable": Path("/proc/x")}[case]
    before = _tree(tmp_path)
    with pytest.raises(TwinInputError) as info:
        check_output_dir(target)
    text = str(info.value)
    assert text.startswith(f"{target}: --out: ") and needle in text and len(text.splitlines()) == 1, text
    assert _tree(tmp_path) == before


def test_force_allows_a_non_empty_folder_but_not_one_holding_the_inputs_or_the_current_folder(
        tmp_path, old, monkeypatch):
    check_output_dir(old, force=True)
    with pytest.raises(TwinInputError, match="holds the input"):
        check_output_dir(old, force=True, inputs=[old / "summary.json" / "notes.txt"])
    monkeypatch.chdir(old / "summary.json")
    with pytest.raises(TwinInputError, match="holds the current folder"):
        check_output_dir(old, force=True)


def test_an_output_file_must_be_new_or_forced_and_not_a_folder(tmp_path):
    (tmp_path / "a.json").write_text("{}")
    check_output_file(tmp_path / "new.json")
    check_output_file(tmp_path / "a.json", force=True)
    with pytest.raises(TwinInputError, match="file exists; expected a new file, or --force"):
        check_output_file(tmp_path / "a.json")
    with pytest.raises(TwinInputError, match="is a folder; expected a file"):
        check_output_file(tmp_path, force=True)


# ----- folders --------------------------------------------------------------------------------


def test_a_staged_folder_appears_whole_with_the_usual_permissions(tmp_path):
    out = tmp_path / "new" / "out"
    with staged_dir(out) as tmp:
        (tmp / "a.txt").write_text("a")
        assert not out.exists(), "the target appeared before the end"
    assert _tree(out) == {"a.txt": b"a"}
    mask = os.umask(0)
    os.umask(mask)
    assert out.stat().st_mode & 0o777 == 0o777 & ~mask
    assert _leftovers(out.parent) == []


def test_force_replaces_the_folder_whole(tmp_path, old):
    with staged_dir(old, force=True) as tmp:
        (tmp / "summary.json").write_text("{}")
    assert _tree(old) == {"summary.json": b"{}"}, "stale files or the user's subfolder survived"
    assert _leftovers(tmp_path) == []


def test_without_force_a_non_empty_folder_is_refused_at_the_end_too(tmp_path, old):
    before = _tree(old)
    with pytest.raises(TwinInputError, match="folder not empty"):
        with staged_dir(old) as tmp:
            (tmp / "summary.json").write_text("{}")
    assert _tree(old) == before
    assert _leftovers(tmp_path) == []


def test_a_failure_while_writing_leaves_the_old_folder_as_it_was(tmp_path, old):
    before = _tree(old)
    with pytest.raises(RuntimeError):
        with staged_dir(old, force=True) as tmp:
            (tmp / "traces.csv").write_text("half")
            raise RuntimeError("the run failed")
    assert _tree(old) == before
    assert _leftovers(tmp_path) == []


def test_a_failure_of_the_swap_puts_the_old_folder_back(tmp_path, old, monkeypatch):
    before = _tree(old)
    real = os.replace
    calls = []

    def failing_replace(src, dst):
        calls.append((Path(src).name, Path(dst).name))
        if len(calls) == 3:   # the new folder into place, after the old one was moved aside
            raise OSError(28, "No space left on device")
        return real(src, dst)

    monkeypatch.setattr(outputs.os, "replace", failing_replace)
    with pytest.raises(OSError, match="No space"):
        with staged_dir(old, force=True) as tmp:
            (tmp / "summary.json").write_text("{}")
    assert len(calls) == 4, calls   # tried in place, moved aside, failed, moved back
    assert _tree(old) == before
    assert _leftovers(tmp_path) == []


# ----- files ----------------------------------------------------------------------------------


def test_a_failed_file_write_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "a.json"
    write_json(path, {"a": np.float64(1.5), "b": np.arange(2)})
    assert path.read_text() == '{\n  "a": 1.5,\n  "b": [\n    0,\n    1\n  ]\n}\n'
    with pytest.raises(TypeError):
        write_json(path, {"a": object()})
    assert path.read_text().startswith('{\n  "a": 1.5')
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json"]
    mask = os.umask(0)
    os.umask(mask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~mask


def test_atomic_file_shows_nothing_at_the_target_until_closed(tmp_path):
    path = tmp_path / "f.txt"
    with atomic_file(path) as fh:
        fh.write("x")
        fh.flush()
        assert not path.exists()
    assert path.read_text() == "x"


def test_recordings_are_written_through_the_one_writer(tmp_path, monkeypatch):
    meta = RecordingMeta(1000.0, (0.001,), 269.0, 2.26)
    t = np.arange(5) / 1000.0
    rec = Recording(meta, t, {"input_speed_rpm": 269.0 + t, "output_speed_rpm": 67.0 + t,
                              "input_torque_Nm": 0.5 + t})
    used = []
    real = outputs.atomic_file

    def spy(path, *a, **k):
        used.append(Path(path).name)
        return real(path, *a, **k)

    monkeypatch.setattr(outputs, "atomic_file", spy)
    write_recording(tmp_path / "r.csv", rec)
    assert used == ["r.csv"]
    assert read_recording(tmp_path / "r.csv") == rec


def test_no_other_module_writes_files_by_its_own_rename():
    pattern = re.compile(r"os\.replace\(|os\.rename\(|mkstemp\(|mkdtemp\(|\.partial|\.write_text\(|\.write_bytes\(")
    offenders = [f"{p.relative_to(TWIN)}:{i}" for p in sorted(TWIN.rglob("*.py")) if p.name != "outputs.py"
                 or p.parent.name != "io" for i, line in enumerate(p.read_text().splitlines(), 1)
                 if pattern.search(line)]
    assert offenders == [], offenders
