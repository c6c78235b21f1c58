"""The whole-log diagnosis (twin.diagnosis.log_*) on logs of the vehicle rig, whose form differs from
the twin's (twin.rig.vehicle_*), against the rig's answer key.

The fast tests use the short log of tests/rig/test_vehicle_logs.py: ev_two_speed_vehicle, 40 s,
seed 5, no effect, three shifts. The slow ones diagnose whole logs.
"""

from __future__ import annotations

import functools
import json
import math

import numpy as np
import pytest

from twin.diagnosis import log_model as lm
from twin.diagnosis.log_fit import Evaluator, SegmentFit, consistency
from twin.diagnosis.log_segments import cut_segments, read_log_data, segment_data
from twin.io.layouts import load_layout
from twin.io.scenario import load_scenario
from twin.model.gears import gear_table
from twin.rig.vehicle_logs import simulate_log, write_logs

MODEL, SEED, DURATION_S = "ev_two_speed_vehicle", 5, 40.0
POSITION_STEP = 0.001   # the bus's step of an actuator position, 0.1 % (docs/vehicle_logs.md, "The bus")


@functools.lru_cache(maxsize=None)
def _short(tmp_root: str):
    from pathlib import Path

    layout = load_layout(MODEL)
    lg = simulate_log(layout, seed=SEED, index=0, duration_s=DURATION_S, effects=())
    out, key = Path(tmp_root) / "logs", Path(tmp_root) / "key.json"
    write_logs(out, key, layout, [lg], seed=SEED)
    data = read_log_data(out / "vehicle_log_001.mf4", out / "vehicle_log_001.channels.toml", layout)
    return layout, data, lg.answer, out


@pytest.fixture(scope="module")
def short(tmp_path_factory):
    return _short(str(tmp_path_factory.mktemp("log_diagnosis")))


def test_segments_hold_every_shift_of_the_rig(short):
    """Every shift of the key (its command to its torque's return) lies in exactly one shift segment,
    with the segment's lead before the command (the events time it within their uncertainty), and
    the steady stretches stay clear of every shift."""
    layout, data, answer, _ = short
    segs = cut_segments(data)
    shifts = [s for s in segs if s.kind == "shift"]
    assert len(shifts) == len(answer["shifts"]), (len(shifts), len(answer["shifts"]))
    for sh in answer["shifts"]:
        inside = [s for s in shifts if s.t0_s < sh["command_s"] and sh["end_s"] < s.t1_s]
        assert len(inside) == 1, (sh, [(s.t0_s, s.t1_s) for s in shifts])
        assert (inside[0].from_gear, inside[0].to_gear) == (sh["from"], sh["to"])
    for s in (s for s in segs if s.kind == "steady"):
        for sh in answer["shifts"]:
            assert s.t1_s < sh["command_s"] or s.t0_s > sh["end_s"], (s, sh)


def test_dog_dwell_is_its_kiss_point(short):
    """A dog's sleeve waits at its teeth until it locks: the position the log holds longest inside
    the stroke is the key's kiss point, to two of the bus's position steps (the map's start)."""
    layout, data, answer, _ = short
    for c, act in data.actuators.items():
        kiss = answer["truth"]["clutch_maps"][c]["kiss_pct"] / 100
        assert act.dwell is not None and abs(act.dwell - kiss) <= 2 * POSITION_STEP, (c, act.dwell, kiss)


def test_clutch_commands_follow_the_actuators(short):
    """The commands from the logged sleeves: the off-going dog opens the way to neutral, the on-coming
    one locks at its kiss crossing; a later kiss point crosses later, a delay moves every on-coming
    command by itself, and an engaged set that is no gear is refused."""
    layout, data, answer, _ = short
    seg = next(s for s in cut_segments(data) if s.kind == "shift")
    sd = segment_data(data, seg)
    maps = {c: lm.start_map(a) for c, a in sd.actuators.items()}
    gear0, cmds = lm.clutch_commands(sd, layout, maps)
    assert gear0 == seg.from_gear and [c.to for c in cmds] == ["neutral", seg.to_gear]
    on = next(c for c in layout.gears[seg.to_gear] if c not in layout.gears[seg.from_gear])
    # the lock is the sleeve leaving its teeth: the key's engagement, within one actuator sample (10 ms) and its age
    engaged = next(s["engaged_s"] for s in answer["shifts"] if seg.t0_s < s["command_s"] < seg.t1_s) - seg.t0_s
    assert abs(cmds[-1].t_s - engaged) <= 0.01 + data.actuators[on].series.hold_s, (cmds[-1].t_s, engaged)
    later = dict(maps, **{on: (maps[on][0] + 0.2, maps[on][1])})
    assert lm.clutch_commands(sd, layout, later)[1][-1].t_s > cmds[-1].t_s
    delayed = lm.clutch_commands(sd, layout, maps, delay_s=0.02)[1]
    assert delayed[-1].t_s == pytest.approx(cmds[-1].t_s + 0.02, abs=1e-12)
    assert delayed[0].t_s == pytest.approx(cmds[0].t_s, abs=1e-12)   # an off-going clutch is not delayed
    both = {c: (a[2] - 1.0, a[6]) for c, a in sd.actuators.items()}   # every clutch engaged: no gear of the layout
    with pytest.raises(ValueError, match="no gear"):
        lm.clutch_commands(sd, layout, both)


def test_consistency_is_the_weighted_chi_square():
    """Two estimates 1 +- 1 and 3 +- 1: mean 2 +- 1/sqrt 2, chi-square 2 on 1 degree of freedom,
    p = erfc(1) = 0.1573 (the chi-square survival at 2 for one degree of freedom)."""
    c = consistency([(1.0, 1.0), (3.0, 1.0), (5.0, math.nan)])
    assert c["value"] == pytest.approx(2.0) and c["std"] == pytest.approx(1 / math.sqrt(2))
    assert c["chi2"] == pytest.approx(2.0) and c["dof"] == 1 and c["n"] == 2
    assert c["p"] == pytest.approx(math.erfc(1.0), rel=1e-9) and c["agree"] is True


@pytest.mark.slow   # one shift's calibration, re-simulated (about 3 s)
def test_torque_bias_recovered_in_one_shift(short):
    """One shift of the short log calibrated: the logged torque's gain and offset (the inverter's
    estimate, its bias in the key) within 3 sigma of the key, each sigma the fit's own (its Jacobian,
    each signal's rows correlated over its autocorrelation time)."""
    layout, data, answer, _ = short
    scenario = load_scenario("ev_vehicle_log")
    seg = next(s for s in cut_segments(data) if s.kind == "shift")
    ev = Evaluator(scenario, jobs=1)
    try:
        fit = SegmentFit(segment_data(data, seg), layout, scenario.spec, ev)
        fit.calibrate(iters=2)   # two Gauss-Newton iterations (the diagnosis takes four) hold it already
    finally:
        ev.close()
    cal = fit.calibration()
    bias = answer["sensors"]["torque_estimate"]
    for name, truth in (("gain", bias["gain"]), ("offset_Nm", bias["offset_Nm"])):
        z = (cal[name]["value"] - truth) / cal[name]["std"]
        assert abs(z) <= 3.0, (name, cal[name], truth)
    # and the fit is informed: its sigma well below the prior's (10 % in gain)
    assert cal["gain"]["std"] < 0.5 * cal["gain"]["prior_std"], cal["gain"]


@pytest.mark.slow
def test_whole_log_diagnosed(short, tmp_path):
    """`twin diagnose-log` on the short log: the folder holds the JSON, the table (a row per
    segment) and the overlay; the torque gain lies within 3 sigma of the key and agrees across the
    shifts, and the held-out shift's input speed is predicted better than by the nominal twin."""
    from twin.cli import main

    layout, data, answer, out = short
    dest = tmp_path / "dx"
    assert main(["diagnose-log", str(out / "vehicle_log_001.mf4"), "--channels",
                 str(out / "vehicle_log_001.channels.toml"), "--scenario", "ev_vehicle_log", "--out", str(dest)]) == 0
    assert sorted(p.name for p in dest.iterdir()) == ["log_diagnosis.json", "log_overlay.png", "log_segments.csv"]
    result = json.loads((dest / "log_diagnosis.json").read_text())
    rows = (dest / "log_segments.csv").read_text().strip().splitlines()
    assert len(rows) == 1 + len(result["segments"])
    gain = result["calibration"]["gain"]
    assert abs(gain["value"] - answer["sensors"]["torque_estimate"]["gain"]) <= 3 * gain["std"], gain
    assert gain["agree"] is not False
    # the held-out shift's input speed, which the torque's gain and offset drive, better predicted
    # than by the nominal twin (the logged torque as it is)
    assert result["heldout"]["reduction_calibrated"]["input_speed"] > 0.0, result["heldout"]


@pytest.mark.slow
def test_truck_clutch_kiss_recovered(tmp_path):
    """A 40 s truck log (seed 5, no effect): the dry clutch's kiss point, fitted as a nuisance in
    every shift that moves it, agrees across the shifts and lies within 3 sigma of the key's."""
    from twin.diagnosis.log_diagnosis import LogDiagnosis

    layout = load_layout("amt_truck")
    lg = simulate_log(layout, seed=SEED, index=0, duration_s=DURATION_S, effects=())
    write_logs(tmp_path / "logs", tmp_path / "key.json", layout, [lg], seed=SEED)
    out = tmp_path / "logs"
    result = LogDiagnosis(load_scenario("amt_truck_log"), out / "vehicle_log_001.mf4",
                          out / "vehicle_log_001.channels.toml", jobs=2).run()
    (main,) = set.intersection(*(set(layout.gears[g]) for g in gear_table(layout).forward))   # the dry clutch
    kiss = result["calibration"][f"kiss:{main}"]
    truth = lg.answer["truth"]["clutch_maps"][main]["kiss_pct"] / 100
    assert kiss["n"] >= 2 and kiss["agree"] is not False, kiss
    assert abs(kiss["value"] - truth) <= 3 * kiss["std"], (kiss, truth)
    assert np.isfinite(result["wall_time_s"])
