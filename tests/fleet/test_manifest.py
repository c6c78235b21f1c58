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


# ----- logs with their channel maps -------------------------------------------------------------------
LOG_SCENARIO = "ev_vehicle_log"   # models/ev_two_speed_vehicle


def _map(clutch: str) -> str:
    return ('[signals.input_speed]\nname = "InSpeed"\nunit = "rpm"\n'
            f'[signals.clutch_position.{clutch}]\nname = "Pos"\nunit = "%"\n')


@pytest.fixture
def logs(recs):
    """An MDF4 file (its identification block: what the manifest reads of it), a multi-rate CSV, a
    file named .mf4 that is not MDF, a channel map of the layout's first clutch and one of a clutch
    the layout has not."""
    from twin.io.layouts import load_layout
    from twin.io.scenario import load_scenario

    layout = load_scenario(LOG_SCENARIO).layout
    assert layout.name == load_layout(layout.name).name
    (recs / "v.mf4").write_bytes(b"MDF     4.10    " + bytes(48))
    (recs / "w.csv").write_text("time [s],InSpeed [rpm],Pos [%]\n0,1,2\n")
    (recs / "bad.mf4").write_text("not an MDF file\n")
    (recs / "v.channels.toml").write_text(_map(layout.clutches[0].name))
    (recs / "c9.channels.toml").write_text(_map("C9"))
    return recs


def test_logs_beside_recordings(logs):
    """A log with its channel map is an entry as a recording is, in both formats; the TOML's top
    ``channels`` is every log's, its ``drive`` every recording's only."""
    c = read_manifest(_csv(logs, "unit,recording,log,channels,scenario\nU1,a.csv,,,bench_base\n"
                                 f"V1,,v.mf4,v.channels.toml,{LOG_SCENARIO}\nV2,,w.csv,v.channels.toml,{LOG_SCENARIO}\n"))
    t = logs / "fleet.toml"
    t.write_text(f'drive = "torque"\nchannels = "v.channels.toml"\n[[recordings]]\nunit = "U1"\nrecording = "a.csv"\n'
                 'scenario = "bench_base"\ndrive = "controller"\n'
                 f'[[recordings]]\nunit = "V1"\nlog = "v.mf4"\nscenario = "{LOG_SCENARIO}"\n'
                 f'[[recordings]]\nunit = "V2"\nlog = "w.csv"\nchannels = "v.channels.toml"\nscenario = "{LOG_SCENARIO}"\n')
    m = read_manifest(t)

    def strip(man):
        return [(e.unit, e.recording, e.log, e.channels, e.scenario, e.drive, e.is_log) for e in man.entries]
    assert strip(c) == strip(m)
    u1, v1, v2 = c.entries
    assert not u1.is_log and u1.source == (logs / "a.csv").resolve() and u1.channels is None
    assert v1.is_log and v1.recording is None and v1.source == (logs / "v.mf4").resolve()
    assert v2.channels == (logs / "v.channels.toml").resolve() and len(c.scenarios) == 2


LOG_HEAD = "unit,recording,log,channels,scenario,drive\n"


@pytest.mark.parametrize("row,field,expected", [
    (f"U1,a.csv,v.mf4,v.channels.toml,{LOG_SCENARIO},", "line 2 log", "given with a recording too"),
    (f"U1,,,v.channels.toml,{LOG_SCENARIO},", "line 2 recording", "or a log with its channel map"),
    (f"U1,,nope.mf4,v.channels.toml,{LOG_SCENARIO},", "line 2 log", "no such file 'nope.mf4'"),
    (f"U1,,bad.mf4,v.channels.toml,{LOG_SCENARIO},", "line 2 log", "MDF identification block"),
    (f"U1,,v.mf4,,{LOG_SCENARIO},", "line 2 channels", "missing or empty; expected the log's channel map"),
    (f"U1,,v.mf4,nope.toml,{LOG_SCENARIO},", "line 2 channels", "no such file 'nope.toml'"),
    (f"U1,,v.mf4,c9.channels.toml,{LOG_SCENARIO},", "line 2 channels", "signals.clutch_position.C9"),
    ("U1,,v.mf4,v.channels.toml,bench_base,", "line 2 channels", "signals.clutch_position."),   # another layout's
    (f"U1,,v.mf4,v.channels.toml,{LOG_SCENARIO},torque", "line 2 drive", "only with a recording"),
    ("U1,a.csv,,v.channels.toml,bench_base,", "line 2 channels", "only beside a log"),
])
def test_bad_log_entry(logs, row, field, expected):
    """Each fault of a log's entry is one line naming the manifest and the field: the channel map's
    own message (its file and field) where the map does not fit the scenario's layout."""
    p = _csv(logs, LOG_HEAD + row + "\n")
    with pytest.raises(TwinInputError) as e:
        read_manifest(p)
    msg = str(e.value)
    assert e.value.field == field and expected in e.value.expected and "\n" not in msg, msg
    assert msg.startswith(f"{p}: {field}: "), msg


def test_bad_log_toml_and_header(logs):
    t = logs / "fleet.toml"
    t.write_text(f'[[recordings]]\nunit = "V1"\nlog = "v.mf4"\nscenario = "{LOG_SCENARIO}"\n')
    with pytest.raises(TwinInputError) as e:
        read_manifest(t)
    assert e.value.field == "recordings[0] channels", str(e.value)
    with pytest.raises(TwinInputError) as e:
        read_manifest(_csv(logs, f"unit,channels,scenario\nU1,v.channels.toml,{LOG_SCENARIO}\n"))
    assert e.value.field == "line 1" and "no 'recording' or 'log' column" in e.value.expected


def test_command_line_refuses_a_bad_log_before_any_work(logs, capsys):
    out = logs / "out"
    m = _csv(logs, f"unit,log,channels,scenario\nV1,v.mf4,v.channels.toml,{LOG_SCENARIO}\n"
                   f"V2,v.mf4,c9.channels.toml,{LOG_SCENARIO}\n")
    assert main(["fleet", "diagnose", str(m), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"twin: error: {m}: line 3 channels:"), err
    assert "dask" not in err and not out.exists()
