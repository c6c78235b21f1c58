"""What a task is keyed by and where it is kept: the code version covers every module a task can
run, a batch folder is gone on with only by the same command, and the table reads back exactly."""

from __future__ import annotations

import ast
import csv
import math
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from twin.errors import TwinInputError
from twin.fleet import store
from twin.fleet.store import TaskStore, task_module
from twin.fleet.table import columns_of, write_results


def _imports(module: str) -> set[str]:
    path = store.TWIN_DIR.parent / (module.replace(".", "/") + ".py")
    if not path.exists():
        path = path.with_suffix("") / "__init__.py"
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("twin"):
            out.add(node.module)
            out |= {f"{node.module}.{a.name}" for a in node.names
                    if (store.TWIN_DIR.parent / f"{node.module}.{a.name}".replace(".", "/")).with_suffix(".py").exists()}
        elif isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("twin")}
    return out


def test_the_code_version_covers_every_module_a_task_can_run():
    # everything twin.fleet.tasks imports, at any depth (in functions too), is hashed
    seen, todo = set(), ["twin.fleet.tasks"]
    while todo:
        m = todo.pop()
        if m in seen:
            continue
        seen.add(m)
        todo += sorted(_imports(m) - seen)
    files = []
    for m in seen:
        p = store.TWIN_DIR.parent / (m.replace(".", "/") + ".py")
        p = p if p.exists() else p.with_suffix("") / "__init__.py"
        files.append(p.relative_to(store.TWIN_DIR).as_posix())
    assert "diagnosis/verdict.py" in files and "sim/run.py" in files
    assert [f for f in files if not task_module(f)] == []
    assert not task_module("report/plots.py") and not task_module("fleet/batch.py")


def test_a_batch_folder_is_gone_on_with_by_its_own_command_only(tmp_path):
    out = tmp_path / "b"
    s = TaskStore.open(out, "twin sweep")
    assert not s.resumed and (out / "batch.json").exists()
    s.put("k" * 64, {"row": {"status": "ok", "x": 0.1 + 0.2}})
    again = TaskStore.open(out, "twin sweep")
    assert again.resumed and again.get("k" * 64)["row"]["x"] == 0.1 + 0.2   # the float read back exactly
    assert again.get("n" * 64) is None
    with pytest.raises(TwinInputError, match="holds another batch"):
        TaskStore.open(out, "twin fleet diagnose")
    fresh = TaskStore.open(out, "twin fleet diagnose", force=True)   # replaced whole
    assert not fresh.resumed and fresh.get("k" * 64) is None
    (tmp_path / "c").mkdir()
    (tmp_path / "c" / "notes.txt").write_text("mine")
    with pytest.raises(TwinInputError, match="folder not empty"):
        TaskStore.open(tmp_path / "c", "twin sweep")
    TaskStore.open(tmp_path / "d", "twin sweep", create=False)
    assert not (tmp_path / "d").exists()


def test_an_earlier_batchs_figures_that_this_one_does_not_draw_are_removed(tmp_path):
    s = TaskStore.open(tmp_path / "b", "twin fleet diagnose")
    for name in ("effect_clutch_drag.png", "effect_backlash.png", "verdicts.png", "notes.png"):
        (s.folder / name).write_bytes(b"png")
    gone = s.drop_stale(["verdicts.png", "effect_*.png"], ["verdicts.png", "effect_backlash.png"])
    assert gone == ["effect_clutch_drag.png"]
    assert sorted(p.name for p in s.folder.glob("*.png")) == ["effect_backlash.png", "notes.png", "verdicts.png"]


def test_parquet_and_csv_hold_the_same_values_exactly(tmp_path):
    rows = [{"run": 0, "a": 0.1 + 0.2, "s": "ok", "flag": True, "wall_time_s": 1.5},
            {"run": 1, "a": None, "s": None, "flag": False, "extra": 3, "wall_time_s": 2.0},
            {"run": 2, "a": math.nan, "s": "error", "extra": 2.5}]
    cols, types = columns_of(rows, ["run"])
    assert list(cols) == ["run", "a", "s", "flag", "extra", "wall_time_s"]
    assert types == {"run": "int64", "a": "float64", "s": "string", "flag": "bool", "extra": "float64",
                     "wall_time_s": "float64"}
    write_results(tmp_path, rows, ["run"])
    t = pq.read_table(tmp_path / "results.parquet").to_pydict()
    assert t["a"][0] == 0.1 + 0.2 and t["a"][1] is None and math.isnan(t["a"][2]) and t["extra"] == [None, 3.0, 2.5]
    with open(Path(tmp_path) / "results.csv", newline="") as fh:
        lines = list(csv.reader(fh))
    assert lines[0] == list(t) and float(lines[1][1]) == 0.1 + 0.2 and lines[2][1] == "" and lines[3][1] == "nan"
    assert lines[1][3] == "true" and lines[3][3] == ""
