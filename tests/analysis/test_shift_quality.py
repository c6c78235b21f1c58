"""Shift-quality metrics: known answers on synthetic arrays, and one real run (paper_upshift)
against the run's own clutch report."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from twin.analysis import shift_quality as sq
from twin.io.scenario import load_scenario
from twin.sim.run import run

H = 1e-4


def test_linear_speed_ramp_has_zero_jerk():
    # w = w0 + alpha t: constant acceleration alpha, jerk 0 (to rounding of the differences).
    t = np.arange(0, 0.5 + H / 2, H)
    w = 7.0 + 30.0 * t
    a = sq.acceleration(w, H)
    assert np.allclose(a, 30.0, rtol=1e-9), "acceleration of a ramp"
    j = sq.jerk(a, H)
    # rounding: differences of w ~ 1e-15 relative, over h twice: well below 1e-3 rad/s^3
    assert sq.peak(j) < 1e-3 and sq.rms(j) < 1e-3, "jerk of a linear speed ramp"


def test_step_in_acceleration_gives_known_vdv_and_jerk():
    # a = 0, then A for a time D: VDV = (A^4 D)^(1/4) = A D^(1/4) (ISO 2631-1:1997 fourth-power dose, unweighted);
    # one jump of A across one step boundary: peak jerk A / h, RMS jerk (A/h) / sqrt(number of jerks).
    A, n0, n1 = 40.0, 1000, 2500
    a = np.concatenate([np.zeros(n0), np.full(n1, A)])
    assert sq.vdv(a, H) == pytest.approx(A * (n1 * H) ** 0.25, rel=1e-12), "VDV of a step"
    j = sq.jerk(a, H)
    assert sq.peak(j) == pytest.approx(A / H, rel=1e-12), "peak jerk of a step"
    assert sq.rms(j) == pytest.approx(A / H / np.sqrt(len(j)), rel=1e-12), "RMS jerk of a step"
    assert sq.rms(a) == pytest.approx(A * np.sqrt(n1 / (n0 + n1)), rel=1e-12), "RMS acceleration"


def test_known_torque_dip_gives_its_depth_and_duration():
    # 2.0 N m, a triangular dip to 0.5 N m over 40 ms: depth 1.5 N m; below 90 % (1.8 N m) while
    # the dip is deeper than 0.2 N m, i.e. for (1 - 0.2/1.5) of its 40 ms = 34.67 ms (to one step).
    n = 2000
    t = np.arange(n) * H
    tq = np.full(n, 2.0)
    t0, half = 0.05, 0.02
    tri = np.clip(1.0 - np.abs(t - t0 - half) / half, 0.0, None)
    tq -= 1.5 * tri
    depth, duration = sq.torque_hole(tq, H, 2.0, 0.9)
    assert depth == pytest.approx(1.5, abs=1e-9), "torque-hole depth"
    assert duration == pytest.approx(2 * half * (1 - 0.2 / 1.5), abs=2 * H), "torque-hole duration"
    # a rise above the reference is no hole
    assert sq.torque_hole(np.full(10, 3.0), H, 2.0) == (0.0, 0.0)


def test_overshoot_of_a_known_excursion():
    # 10 -> 20 rad/s, passing through 23: overshoot 3 rad/s, 30 % of the change.
    w = np.concatenate([np.linspace(10, 23, 50), np.linspace(23, 20, 50)])
    ov, frac = sq.overshoot(w, 10.0, 20.0)
    assert ov == pytest.approx(3.0) and frac == pytest.approx(0.3), "overshoot of an upward change"
    ov, frac = sq.overshoot(30.0 - w, 20.0, 10.0)   # the mirror: a downward change past its end
    assert ov == pytest.approx(3.0) and frac == pytest.approx(0.3), "overshoot of a downward change"


@functools.lru_cache(maxsize=None)
def _paper_upshift():
    return run(load_scenario("paper_upshift").spec)


def test_paper_upshift_shift_time_and_slip_energy_match_the_clutch_report():
    result = _paper_upshift()
    (q,) = sq.shift_qualities(result)
    rec = result.shifts[0]
    assert q.output == result.spec.layout.output
    (clutch,) = rec.oncoming
    (eng,) = [e for e in result.clutch_events[clutch] if e["command_s"] is not None]
    # shift time is the lock time less the command (both on the step grid: to rounding)
    assert q.shift_time_s == pytest.approx(eng["lock_s"] - eng["command_s"], abs=1e-9), "shift time"
    # the whole slip lies inside the window; the lock adds only its force times the soft lock's
    # residual slip, far below 1 % (clutch_events: the friction work while slipping)
    assert q.slip_energy_J[clutch] == pytest.approx(eng["slip_energy_J"], rel=0.01), "slip energy"
    for c in rec.offgoing:   # released at the command: no torque, no slip energy
        assert q.slip_energy_J[c] == pytest.approx(0.0, abs=1e-12), f"slip energy of off-going {c}"
    # window: the command to SETTLE_S after the lock
    assert q.window_s[0] == pytest.approx(rec.t_s, abs=result.h)
    assert q.window_s[1] == pytest.approx(eng["lock_s"] + sq.SETTLE_S, abs=result.h)
    # before the command the gear is steady: the output torque is the load's (2.26 N m, scenario)
    assert q.torque_before_Nm == pytest.approx(result.spec.load_torque_Nm, rel=1e-3), "torque before the shift"
    assert q.vdv > 0 and q.peak_jerk_rad_s3 >= q.rms_jerk_rad_s3 > 0


def test_summary_carries_one_shift_quality_entry_per_shift():
    from twin.report.summary import summary

    scenario = load_scenario("paper_upshift")
    summ = summary(scenario, _paper_upshift())
    assert len(summ["shift_quality"]) == len(summ["shifts"]) == 1
    e = summ["shift_quality"][0]
    assert e["t_s"] == summ["shifts"][0]["t_s"] and e["output"] == scenario.layout.output
    assert set(e["slip_energy_J"]) == {c.name for c in scenario.layout.clutches}


def _bench_shift(**shift):
    """bench_base's upshift alone (2 s in, 0.9 s after), with ``shift``'s keys of the scenario's
    [[shifts]] table set (docs/scenarios.md)."""
    import tomllib

    from twin.io.scenario import parse_scenario

    table = tomllib.loads(load_scenario("bench_base").path.read_text())
    table["shifts"] = [dict(table["shifts"][0], **shift)]
    table["run"]["duration_s"] = 2.9
    return run(parse_scenario(table, "bench_one_shift.toml").spec)


def test_a_ramped_off_going_clutch_does_not_move_the_window_off_the_command():
    # off_ramp_s 0.04 (docs/scenarios.md): the off-going clutch opens on its ramp after the command,
    # and the shift's jump (k_switch) starts there; the metrics still start at the command, so the
    # reference torque is the steady 2.26 N m of the load (scenario) and the on-coming clutch's slip
    # energy is the clutch report's to 1 % (as without a ramp)
    result = _bench_shift(off_ramp_s=0.04)
    rec = result.shifts[0]
    assert rec.k_switch > sq.command_step(result, 0), "the shift's jump started at the command"
    (q,) = sq.shift_qualities(result)
    assert q.window_s[0] == pytest.approx(rec.t_s, abs=result.h)
    assert q.torque_before_Nm == pytest.approx(result.spec.load_torque_Nm, rel=1e-3)
    (clutch,) = rec.oncoming
    (eng,) = [e for e in result.clutch_events[clutch] if e["command_s"] == rec.t_s]
    assert q.slip_energy_J[clutch] == pytest.approx(eng["slip_energy_J"], rel=0.01)
    assert q.shift_time_s == pytest.approx(eng["lock_times_s"][-1] - rec.t_s, abs=1e-9)


def test_a_lock_that_breaks_away_counts_where_it_closed_for_good():
    # the on-coming capacity dips to 0.8 N m 0.15 s after the command (a capacity profile): the
    # lock, closed by then, breaks away under the 1.4 N m it holds and closes again once the
    # capacity is back; the shift time runs to that second lock, and the break-away is counted
    up = load_scenario("bench_base").spec.shifts[0]
    (clutch,) = set(load_scenario("bench_base").layout.gears[up.to]) - set(
        load_scenario("bench_base").layout.gears[load_scenario("bench_base").spec.initial_gear])
    result = _bench_shift(capacity=[{"clutch": clutch, "t_s": [0.0, 0.15, 0.2, 0.3, 0.45],
                                     "capacity_Nm": [6.0, 6.0, 0.8, 0.8, 6.0]}])
    (eng,) = [e for e in result.clutch_events[clutch] if e["command_s"] == up.t_s]
    assert eng["breakaway_s"] and len(eng["lock_times_s"]) >= 2 and eng["locked_last"]
    (q,) = sq.shift_qualities(result)
    assert q.breakaways == len(eng["breakaway_s"])
    assert q.shift_time_s == pytest.approx(eng["lock_times_s"][-1] - up.t_s, abs=1e-9)
    assert q.shift_time_s > 0.15 > eng["lock_times_s"][0] - up.t_s   # past the dip, not the first lock
    assert q.window_s[1] == pytest.approx(min(eng["lock_times_s"][-1] + sq.SETTLE_S, result.spec.duration_s),
                                          abs=result.h)
    assert q.slip_energy_J[clutch] == pytest.approx(eng["slip_energy_J"], rel=0.01)


def test_a_torque_ramp_down_before_the_command_is_the_torque_hole():
    # ev_vehicle_upshift: the drive profile ([drive]) holds 250 N m to 2.4 s and falls to 0 at the
    # 2.6 s command. The hole is measured from 2.4 s against the output torque before it: about the
    # drive's 250 N m times gear 1's ratio (less what accelerates the motor and the box: within
    # 10 %), and the torque falls through zero (the road load's pull): a depth over 100 %.
    result = run(load_scenario("ev_vehicle_upshift").spec)
    (q,) = sq.shift_qualities(result)
    assert q.torque_from_s == pytest.approx(2.4, abs=result.h)
    ratio = result.reduced.gear_ratio(result.spec.initial_gear)
    assert q.torque_before_Nm == pytest.approx(250.0 * ratio, rel=0.10)
    assert q.hole_depth_Nm > q.torque_before_Nm and q.hole_duration_s > 0.2   # from 2.4 s past the command
    assert q.window_s[0] == pytest.approx(2.6, abs=result.h)   # the other metrics stay from the command
