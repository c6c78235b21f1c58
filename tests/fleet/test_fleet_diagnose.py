"""(slow) A fleet of two test-bench units and one broken recording diagnosed end to end through
the command line: the verdicts the bench's answers call for, the fitted parameter within its
uncertainty of the concealed value, one error row for the broken file, the report, and a rerun that
diagnoses nothing."""

from __future__ import annotations

import json

import pyarrow.parquet as pq
import pytest

from twin.cli import main
from twin.effects import EffectInstance, check_instance
from twin.fleet.tasks import diagnosis_row
from twin.io.recording import write_recording
from twin.io.scenario import load_scenario
from twin.rig.testbench import record_case

# A 1 s bench experiment at the diagnosis's 0.5 ms: one friction upshift at 0.4 s (a diagnosis of
# it takes about 10 s).
SHORT = """
name = "bench_1s"
model = "underdrive"
[run]
duration_s = 1.0
timestep_s = 5e-4
initial_gear = "gear1"
start = "steady"
preroll_s = 0.5
[clutch]
model = "friction"
[comparison]
settle_window_s = 0.05
[[shifts]]
t_s = 0.4
to = "gear2"
"""
# N m s/rad: the concealed clutch drag of unit B, the bank's high level: on one engagement the
# bank's mid level (0.02) gains less than what a difference of form alone buys (53.0 BIC units,
# twin.diagnosis.rules.MODEL_FORM_EVIDENCE), so it is not named
DRAG = 0.1


@pytest.mark.slow
def test_fleet_diagnosis_end_to_end(tmp_path, capsys):
    scen = tmp_path / "bench_1s.toml"
    scen.write_text(SHORT)
    sc = load_scenario(scen)
    drag = check_instance(EffectInstance("clutch_drag", {"drag_Nms_per_rad": DRAG}), sc.layout, "test", "drag")
    for name, effects, seed in (("a.csv", (), 1), ("b.csv", (drag,), 2)):
        rec, _, _ = record_case(sc, effects, seed=seed)
        write_recording(tmp_path / name, rec)
    (tmp_path / "broken.csv").write_text((tmp_path / "a.csv").read_text()[:300])
    manifest = tmp_path / "fleet.csv"
    manifest.write_text("unit,recording,scenario\nA,a.csv,bench_1s.toml\nB,b.csv,bench_1s.toml\n"
                        "C,broken.csv,bench_1s.toml\n")
    out = tmp_path / "out"
    assert main(["fleet", "diagnose", str(manifest), "--out", str(out), "--workers", "2"]) == 0
    assert "3 diagnosed, 0 reused" in capsys.readouterr().out
    t = pq.read_table(out / "results.parquet").to_pydict()
    assert t["unit"] == ["A", "B", "C"] and t["status"] == ["ok", "ok", "error"]
    # the bench's answers: A has no effect, B the clutch drag, its value within 3 of its fitted
    # sigmas (the fit's own 1-sigma uncertainty; 3 sigma: a 0.3% chance of a false failure)
    assert t["verdict"][:2] == ["none", "clutch_drag"]
    value, std = t["clutch_drag.drag_Nms_per_rad"][1], t["clutch_drag.drag_Nms_per_rad.std"][1]
    assert std > 0 and abs(value - DRAG) < 3 * std, (value, std)
    assert t["error"][2].startswith(f"bad input: {tmp_path / 'broken.csv'}: ") and "\n" not in t["error"][2]
    for ch in ("input_speed_rpm", "output_speed_rpm"):   # the named effect fits B better than the nominal twin
        assert t[f"rms_after.{ch}"][1] < t[f"rms_before.{ch}"][1]
    # each row is its diagnosis.json's, kept whole under tasks/
    stored = [json.loads(p.read_text()) for p in (out / "tasks").glob("*.json")]
    assert len(stored) == 3
    for rec in stored:
        if rec["detail"] is not None:
            i = t["recording"].index(rec["detail"]["recording"])
            row = diagnosis_row(rec["detail"])
            assert all(t[k][i] == v for k, v in row.items()), t["unit"][i]
    rep = json.loads((out / "report.json").read_text())
    assert rep["verdicts"] == {"clutch_drag": 1, "none": 1} and [e["unit"] for e in rep["errors"]] == ["C"]
    assert "clutch_drag" in (out / "report.md").read_text()
    for png in ("verdicts.png", "calibration.png", "effect_clutch_drag.png"):
        assert (out / png).stat().st_size > 5000, png
    before = pq.read_table(out / "results.parquet").to_pydict()
    assert main(["fleet", "diagnose", str(manifest), "--out", str(out), "--workers", "1"]) == 0
    assert "0 diagnosed, 3 reused" in capsys.readouterr().out
    assert pq.read_table(out / "results.parquet").to_pydict() == before
