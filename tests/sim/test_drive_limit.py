"""Physics the twin cannot keep is said, never silent (twin.sim.clutch_report, twin.sim.run).

The drive's torque limit is MuJoCo's clamp of the drive's own actuators (a fixed tendon's
``actuatorfrcrange``), so a clutch acting on the input member keeps its reaction there whole. A
clamp that cut a clutch's reaction would break action and reaction (the clutch's torque on the
other member whole, its reaction on the input not) and do work; the run's energy check compares
MuJoCo's torque on the drive joint with the drive's clamped torque plus the clutches' and fails
with a line saying so (``drive_limit_check``). Also warned: a steady start the drive cannot hold, and a
friction clutch that an impulsive lock lets hold more than its capacity.
"""

from __future__ import annotations

import numpy as np
import pytest

from twin.io.scenario import load_scenario
from twin.sim.clutch_report import drive_limit_check, run_warnings
from twin.sim.run import run


def test_the_check_cuts_only_what_the_clamp_takes_from_a_clutch():
    # limit +-10 N m; the motor alone at 4, 12 (clamped to 10: its own limit, no cut) and 4 with a
    # clutch pushing -20 on the input through coefficient -1 (total 24, clamped to 10: 14 cut)
    motor = np.array([4.0, 12.0, 4.0])
    clutch = np.array([[0.0], [0.0], [-20.0]])
    coef = np.array([-1.0])
    actual = np.clip(motor + clutch @ coef, -10.0, 10.0)      # what MuJoCo's joint clamp gives
    speed = np.array([1.0, 1.0, 1.0, 3.0])
    out = drive_limit_check(actual, motor, clutch, coef, (-10.0, 10.0), speed, 0.001, ["C"])
    assert not out["ok"] and out["steps"] == 1 and out["max_cut_Nm"] == pytest.approx(14.0)
    assert out["first_s"] == pytest.approx(0.002) and out["clutches_cut"] == ["C"]
    # the cut torque (-14 N m) times the mean speed over the step (2 rad/s) times h: -0.028 J
    assert out["work_J"] == pytest.approx(-14.0 * 2.0 * 0.001)
    assert drive_limit_check(np.clip(motor, -10, 10), motor, np.zeros((3, 1)), coef, (-10.0, 10.0), speed, 0.001,
                             ["C"])["ok"]


def test_a_cut_fails_the_energy_check_in_one_line():
    # the check's result as a run reports it: one ENERGY CHECK FAILED line naming the cut, the
    # clutch, the steps, the first time and the work
    motor, clutch, coef = np.array([4.0]), np.array([[-20.0]]), np.array([-1.0])
    dl = drive_limit_check(np.array([10.0]), motor, clutch, coef, (-10.0, 10.0), np.array([2.0, 2.0]), 0.001, ["C"])
    energy = {"status": "fail", "locks": [], "friction": {"ok": True}, "drive_limit": dl}
    (line,) = run_warnings({}, energy, 1.0)
    assert line.startswith("ENERGY CHECK FAILED: the drive's torque limit cut up to 14 N m from the torque of C on "
                           "the input in 1 step(s) from 0 s, doing -0.028 J of work"), line


def _ravigneaux_model():
    import mujoco

    from twin.io.layouts import load_layout
    from twin.model.mjcf import build_xml

    layout = load_layout("ravigneaux_aod")
    sc = load_scenario("ravigneaux_upshifts").spec
    return layout, mujoco.MjModel.from_xml_string(build_xml(layout, sc.params, gains=sc.controller))


def test_the_drive_limit_clamps_the_drive_alone_and_a_clutch_on_the_input_stays_whole():
    # MuJoCo's tendon actuatorfrcrange (twin.model.mjcf: the drive's actuators on the fixed tendon
    # drive_motor) clamps the drive's 500 N m to its 200 N m limit, and the 250 N m of C_dir, whose
    # slip tendon spans the input, reaches the input whole: the total there is 200 + coef x 250,
    # exact to rounding. A clamp of the joint's total would give 200 and cut the clutch's reaction.
    import mujoco

    layout, m = _ravigneaux_model()
    d = mujoco.MjData(m)
    d.ctrl[m.actuator("drive_torque").id] = 500.0
    d.ctrl[m.actuator("clutch_C_dir").id] = 250.0
    mujoco.mj_forward(m, d)
    inp = m.jnt_dofadr[m.joint(layout.input).id]
    coef = next(c for c in layout.clutches if c.name == "C_dir").direction()[layout.input]
    assert coef != 0
    assert d.actuator_force[m.actuator("drive_torque").id] == pytest.approx(200.0, abs=1e-12)
    assert d.qfrc_actuator[inp] == pytest.approx(200.0 + coef * 250.0, abs=1e-9)
    # and the other way: -500 N m is clamped to the lower limit, -200 N m
    d.ctrl[m.actuator("drive_torque").id] = -500.0
    mujoco.mj_forward(m, d)
    assert d.qfrc_actuator[inp] == pytest.approx(-200.0 + coef * 250.0, abs=1e-9)


def test_a_clutch_on_the_input_engaging_past_the_drive_limit_passes_the_energy_check():
    # ravigneaux_upshifts: C_dir (input to carrier, 250 N m) engages at 0.8 s with the motor's limit at
    # 200 N m and the drive giving about 40 N m: drive plus clutch on the input pass the limit, which
    # a clamp of the joint's total cut by up to 36.25 N m for 50 steps. The clamp is the drive's
    # alone: nothing is cut, and the energy check holds.
    result = run(load_scenario("ravigneaux_upshifts").spec)
    dl = result.energy_check["drive_limit"]
    assert result.energy_check["status"] == "ok" and dl["ok"] and dl["steps"] == 0 and dl["max_cut_Nm"] <= 1e-9
    assert "C_dir" in dl["clutches_on_drive"]
    k = result.shifts[1].k_switch
    lock = result.shifts[1].k_locked["C_dir"]
    total = np.abs(result.motor_torque[k:lock]) + np.abs(result.clutch_torque["C_dir"][k:lock])
    assert lock - k >= 40 and np.max(total) > 200.0    # the case the joint's clamp cut
    assert not any(w.startswith("ENERGY CHECK FAILED") for w in result.warnings)


@pytest.mark.parametrize("name", ["paper_upshift", "modular_full_sequence"])
def test_runs_the_limit_does_not_cut_pass(name):
    # the underdrive's clutches hold rings, not the input; the modular's C_u acts on the input but
    # its 60 N m stays inside the limit with the motor's torque
    dl = run(load_scenario(name).spec).energy_check["drive_limit"]
    assert dl["ok"] and dl["steps"] == 0 and dl["max_cut_Nm"] <= 1e-9


def test_a_steady_start_the_drive_cannot_hold_is_warned():
    # bench_base under 50 N m: holding 269 rpm in gear 1 asks more of the drive than its 10 N m, so
    # the run starts saturated and its "steady" start is not steady
    from dataclasses import replace

    spec = load_scenario("bench_base").spec
    warned = run(replace(spec, load_torque_Nm=50.0)).warnings
    assert any(w.startswith("start = 'steady': holding the set speed in gear1 needs") and "outside its range -10 "
               "to 10 N m" in w for w in warned), warned
    assert not any(w.startswith("start = 'steady'") for w in run(spec).warnings)


def test_impulsive_locks_that_hold_more_than_a_capacity_are_warned():
    # an event interval makes every friction clutch's lock ideal (twin.sim.clutches: not breakable):
    # from rest C_ru1 then holds the 23.18 N m of the run-up against its 6 N m, which is said
    from dataclasses import replace

    spec = load_scenario("paper_upshift").spec
    result = run(replace(spec, impulsive_interval_s=0.01))
    (event,) = result.clutch_events["C_ru1"]
    assert event["held_over_capacity_Nm"] == pytest.approx(event["peak_holding_Nm"] - 6.0)
    assert event["peak_holding_Nm"] > 23
    warned = result.warnings
    assert any(w.startswith("C_ru1 (closed from the start) held up to 23.18 N m") for w in warned), warned
    # a breakable clutch never holds more than its capacity, and says nothing of the kind
    assert all(e["held_over_capacity_Nm"] == 0.0 for engs in run(spec).clutch_events.values() for e in engs)


def test_under_a_capacity_profile_the_capacity_reported_is_the_profiles(tmp_path):
    # C_ru1 engages on a profile 0 -> 8 -> 0 N m over 0.2 s after a downshift at 1 s: it locks, and
    # breaks away as its capacity falls under what it holds. The capacity said at the break-away and
    # beside the peak holding torque is the profile's at that step, not the 6 N m parameter
    (tmp_path / "p.toml").write_text('''name = "profile_falls"
model = "underdrive"
[run]
duration_s = 2.0
initial_gear = "gear2"
start = "steady"
[controller]
set_speed_rpm = 269.0
[load]
torque_Nm = 2.26
[clutch]
model = "friction"
[[shifts]]
t_s = 1.0
to = "gear1"
[[shifts.capacity]]
clutch = "C_ru1"
t_s = [0.0, 0.05, 0.2]
capacity_Nm = [0.0, 8.0, 0.0]
''')
    result = run(load_scenario(tmp_path / "p.toml").spec)
    (event,) = result.clutch_events["C_ru1"]
    t_b = event["breakaway_s"][0]
    profile = float(np.interp(t_b, [1.0, 1.05, 1.2], [0.0, 8.0, 0.0]))
    assert event["static_capacity_at_breakaway_Nm"] == pytest.approx(profile, rel=1e-9) and profile < 6.0
    assert event["peak_holding_Nm"] <= event["static_capacity_Nm"] * (1 + 1e-9)
    (line,) = [w for w in result.warnings if w.startswith("C_ru1 (commanded at 1 s) broke away")]
    assert f"its static capacity of {profile:.4g} N m" in line


def test_friction_that_does_positive_work_is_said_with_its_total():
    # the worst step names where; the total over every step over says how much (a clutch slipping
    # the wrong way for many steps gains far more than its worst step shows)
    fr = {"ok": False, "max_excess_work_J": 0.0034, "worst": {"clutch": "C", "t_s": 0.2, "work_J": 0.0034},
          "steps_over": 4000, "positive_work_J": {"C": 66.0}}
    (line,) = run_warnings({}, {"status": "fail", "locks": [], "friction": fr}, 1.0)
    assert "the friction of C did 0.0034 J of positive work in the step at 0.2 s (4000 step(s) in all: C 66 J)" in line


def test_a_negative_capacity_given_past_the_checks_fails_the_energy_check_with_its_whole_gain():
    # a spec built in code skips the scenario's checks: a capacity of -6 N m pushes the slip on
    # instead of stopping it; every step of it is positive work, summed in positive_work_J
    from dataclasses import replace

    spec = load_scenario("paper_upshift").spec
    (clutch,) = [c.name for c in spec.layout.clutches if c.name in spec.layout.gears[spec.shifts[0].to]]
    cap = spec.layout.clutch(clutch).capacity
    result = run(replace(spec, params=spec.params.replace(**{cap: -6.0}), duration_s=spec.shifts[0].t_s + 0.3))
    fr = result.energy_check["friction"]
    assert result.energy_check["status"] == "fail" and not fr["ok"] and fr["steps_over"] > 100
    (eng,) = [e for e in result.clutch_events[clutch] if e["command_s"] is not None]
    # the clutch report's slip energy is the friction's work taken as loss: here all of it a gain
    assert fr["positive_work_J"][clutch] == pytest.approx(-eng["slip_energy_J"], rel=0.01)
