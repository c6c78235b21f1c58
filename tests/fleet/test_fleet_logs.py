"""(slow) A fleet of two short vehicle logs of the test bench and one whose channel map names a
signal its log has not, diagnosed through the command line on a local cluster of one worker: each
log's row is what ``twin diagnose-log`` gives for it directly, the broken one is its row's error,
and a rerun diagnoses nothing."""

from __future__ import annotations

import json
from collections import Counter

import pyarrow.parquet as pq
import pytest

from twin.cli import main
from twin.diagnosis.log_outputs import diagnose_log_to_folder
from twin.io.layouts import load_layout
from twin.io.scenario import load_scenario
from twin.rig.vehicle_logs import simulate_log, write_logs

MODEL, SCENARIO, DURATION_S = "ev_two_speed_vehicle", "ev_vehicle_log", 40.0
# (seed, index) of each 40 s log, no effect: three shifts each, so that each has a held-out shift
# (the first is tests/diagnosis/test_log_diagnosis.py's short log)
LOGS = ((5, 0), (1, 1))
SAME = 1e-9   # the same deterministic computation on a worker and called directly: equal but for rounding


@pytest.mark.slow
def test_fleet_of_logs(tmp_path, capsys):
    layout = load_layout(MODEL)
    lgs = [simulate_log(layout, seed=s, index=i, duration_s=DURATION_S, effects=()) for s, i in LOGS]
    logs = tmp_path / "logs"
    write_logs(logs, tmp_path / "key.json", layout, lgs, seed=LOGS[0][0])
    names = [lg.name for lg in lgs]
    text = (logs / f"{names[0]}.channels.toml").read_text()
    assert 'name = "TransInputShaftSpeed"' in text
    (logs / "renamed.channels.toml").write_text(text.replace('name = "TransInputShaftSpeed"', 'name = "InputSpeed"'))
    manifest = tmp_path / "fleet.toml"
    manifest.write_text(f'scenario = "{SCENARIO}"\n' + "".join(
        f'[[recordings]]\nunit = "V{k + 1}"\nlog = "logs/{n}.mf4"\nchannels = "logs/{n}.channels.toml"\n'
        for k, n in enumerate(names)) + f'[[recordings]]\nunit = "V3"\nlog = "logs/{names[0]}.mf4"\n'
        'channels = "logs/renamed.channels.toml"\n')
    out = tmp_path / "out"
    assert main(["fleet", "diagnose", str(manifest), "--out", str(out), "--workers", "1"]) == 0
    said = capsys.readouterr().out
    assert "0 recording(s) and 3 log(s)" in said and "3 diagnosed, 0 reused" in said, said
    t = pq.read_table(out / "results.parquet").to_pydict()
    assert t["unit"] == ["V1", "V2", "V3"] and t["status"] == ["ok", "ok", "error"], t["status"]
    # the map fits the layout (the manifest takes it); the log has no such signal: that row's error
    assert t["error"][2].startswith(f"bad input: {logs / 'renamed.channels.toml'}: ") and "InputSpeed" in t["error"][2]
    scenario = load_scenario(SCENARIO)
    direct = []
    for i, (n, lg) in enumerate(zip(names, lgs)):
        d = diagnose_log_to_folder(scenario, logs / f"{n}.mf4", logs / f"{n}.channels.toml", tmp_path / f"direct{i}")
        direct.append(d)
        assert t["log"][i] == str(logs / f"{n}.mf4") and t["recording"][i] is None
        assert t["verdict"][i] == d["verdict"], (n, t["verdict"][i], d["verdict"])
        assert t["segments"][i] == len(d["segments"]) and t["shifts"][i] == 3
        # the held-out reduction `twin diagnose-log` prints: the verdict's model's
        held = d["heldout"]["mean_reduction_fitted" if d["verdict_candidate"] else "mean_reduction_calibrated"]
        assert held is not None and abs(t["heldout_reduction"][i] - held) <= SAME, (n, t["heldout_reduction"][i], held)
        for name in ("gain", "offset_Nm"):
            c = d["calibration"][name]
            assert abs(t[f"log_calibration.{name}"][i] - c["value"]) <= SAME * max(1.0, abs(c["value"])), (n, name)
            assert abs(t[f"log_calibration.{name}.std"][i] - c["std"]) <= SAME * max(1.0, abs(c["std"])), (n, name)
        # and the physics: the logged torque's gain within 3 of its fitted sigmas of the rig's key (the
        # inverter's estimate; 3 sigma: a 0.3% chance of a false failure)
        truth = lg.answer["sensors"]["torque_estimate"]["gain"]
        assert abs(t["log_calibration.gain"][i] - truth) <= 3 * t["log_calibration.gain.std"][i], (n, truth)
        assert t["wall_time_s"][i] > 0
    rep = json.loads((out / "report.json").read_text())
    assert rep["logs"] == 3 and rep["diagnosed"] == 2 and [e["unit"] for e in rep["errors"]] == ["V3"]
    assert rep["verdicts"] == dict(Counter(d["verdict"] for d in direct)), rep["verdicts"]
    assert rep["log_calibration"]["gain"]["n"] == 2
    assert (out / "log_calibration.png").stat().st_size > 5000
    before = pq.read_table(out / "results.parquet").to_pydict()
    assert main(["fleet", "diagnose", str(manifest), "--out", str(out), "--workers", "1"]) == 0
    assert "0 diagnosed, 3 reused" in capsys.readouterr().out
    assert pq.read_table(out / "results.parquet").to_pydict() == before
