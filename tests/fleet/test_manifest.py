"""The fleet manifest: both formats read to the same entries, and every fault is one line naming
the file, the row and field, and what was expected, with exit code 2 before any work (no folder
made, no cluster started)."""

from __future__ import annotations

from pathlib import Path

import pytest

from twin.cli import main
from twin.errors import TwinInputError
from twin.fleet.manifest import read_manifest
from twin.io.scenario import resolve_scenario_path


@pytest.fixture
def recs(tmp_path):
    for name in ("a.csv", "b.csv"):
        (tmp_path / name).write_text("# the content is read by the task, not by the manifest\n")
    return tmp_path


def _csv(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "fleet.csv"
    p.write_text(text)
    return p


def test_csv_and_toml_give_the_same_entries(recs):
    c = read_manifest(_csv(recs, "# two units\nunit,recording,scenario\nU1,a.csv,bench_base\n\nU2,b.csv,bench_base\n"))
    t = recs / "fleet.toml"
    t.write_text('scenario = "bench_base"\n[[recordings]]\nunit = "U1"\nrecording = "a.csv"\n'
                 '[[recordings]]\nunit = "U2"\nrecording = "b.csv"\ndrive = "controller"\n')
    m = read_manifest(t)
    strip = [(e.unit, e.recording, e.scenario, e.validate, e.drive) for e in c.entries]
    assert strip == [(e.unit, e.recording, e.scenario, e.validate, e.drive) for e in m.entries]
    assert strip[0][1] == (recs / "a.csv").resolve()   # relative to the manifest's folder
    assert strip[0][2] == resolve_scenario_path("bench_base").resolve()
    assert [e.row for e in c.entries] == ["line 3", "line 5"] and len(c.scenarios) == 1


@pytest.mark.parametrize("text,field,expected", [
    ("unit,recording\nU1,a.csv\n", "line 1", "no 'scenario' column"),
    ("unit,recording,scenario,colour\nU1,a.csv,bench_base,red\n", "line 1 column 'colour'", "unknown"),
    ("unit,recording,scenaro\nU1,a.csv,bench_base\n", "line 1 column 'scenaro'", "did you mean 'scenario'"),
    ("unit;recording;scenario\n", "line 1", "expected commas"),
    ("unit,recording,scenario\nU1,a.csv\n", "line 2", "2 cells; expected 3"),
    ("unit,recording,scenario\n,a.csv,bench_base\n", "line 2 unit", "missing or empty"),
    ("unit,recording,scenario\nU1,a.csv,bench_base\nU1,b.csv,bench_base\n", "line 3 unit", "unit of line 2 too"),
    ("unit,recording,scenario\nU1,nope.csv,bench_base\n", "line 2 recording", "no such file 'nope.csv'"),
    ("unit,recording,scenario\nU1,.,bench_base\n", "line 2 recording", "is not a file"),
    ("unit,recording,scenario,drive\nU1,a.csv,bench_base,torq\n", "line 2 drive", "did you mean 'torque'"),
    ("unit,recording,scenario\nU1,a.csv,bench_bse\n", "line 2 scenario", "did you mean 'bench_base'"),
    ("unit,recording,scenario\n", "recordings", "at least one recording"),
])
def test_bad_csv_manifest(recs, text, field, expected):
    with pytest.raises(TwinInputError) as e:
        read_manifest(_csv(recs, text))
    assert e.value.field == field and expected in e.value.expected, str(e.value)


@pytest.mark.parametrize("text,field", [
    ('[[recordings]]\nunit = "U1"\nrecording = "a.csv"\n', "recordings[0] scenario"),
    ('scenario = "bench_base"\n[[recordings]]\nunit = 1\nrecording = "a.csv"\n', "recordings[0].unit"),
    ('scenario = "bench_base"\n[[recordings]]\nunit = "U1"\nrecordin = "a.csv"\n', "recordings[0].recordin"),
    ('scenario = "bench_base"\nunits = []\n', "units"),
    ('scenario = "bench_base"\n', "recordings"),
])
def test_bad_toml_manifest(recs, text, field):
    p = recs / "fleet.toml"
    p.write_text(text)
    with pytest.raises(TwinInputError) as e:
        read_manifest(p)
    assert e.value.field == field and str(p) in str(e.value)


def test_command_line_refuses_a_bad_manifest_before_any_work(recs, capsys):
    out = recs / "out"
    m = _csv(recs, "unit,recording,scenario\nU1,a.csv,bench_base\nU1,b.csv,bench_base\n")
    assert main(["fleet", "diagnose", str(m), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"twin: error: {m}: line 3 unit:")
    assert "dask" not in err and not out.exists()
