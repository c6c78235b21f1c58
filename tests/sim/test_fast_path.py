"""The fast path (twin/sim/fastpath.py) gives the run the stepped loop gives: the same velocities,
recorded forces, lock torques, clutch events, energy check and velocity jumps, on the paper's
experiment and on a run whose breakable lock is watched, breaks away, slips and locks again.

Tolerances. Velocities: none; a stretch inside MuJoCo is the same mj_step calls from the same
state, controls and warm start as the loop's (MuJoCo on one thread is deterministic). Actuator,
passive and applied forces: rebuilt by the same floating-point operations as MuJoCo's, 1e-12
relative. Lock torques: rebuilt from M (v_k+1 - v_k) / h - f_k, whose rounding is about
eps |v| |M| / h (1e-12 N m here, measured up to 1.2e-12 N m on the paper run); 1e-9 N m.
"""

from __future__ import annotations

import dataclasses
import tomllib

import numpy as np
import pytest
from conftest import make_spec
from test_faults import FAULTY

from twin.analysis.compare import compare_jumps
from twin.errors import TwinRunError
from twin.io.scenario import load_scenario, parse_scenario
from twin.sim import forces
from twin.sim.run import run
from twin.sim.spec import DriveTorque, ShiftCommand

FORCE_RTOL = 1e-12   # same operations as MuJoCo's, another order of summation at most
LOCK_ATOL_NM = 1e-9  # the rebuild's rounding through M / h (module docstring)
ROUNDING = 1e-9      # relative, on sums over the run (slip energies, energy balances)


def _pair(spec):
    return run(spec, fast_path=False), run(spec)


@pytest.fixture(scope="module")
def paper():
    return _pair(load_scenario("paper_upshift").spec)


@pytest.fixture(scope="module")
def breakaway():
    # The paper's train, steady in gear 1, driven by an open-loop torque that rises from the
    # steady 0.565 N m to 2.6 N m (0.3 s), holds, and falls to 0.3 N m (0.4-0.6 s); friction upshift
    # at 0.8 s. Ring clutch 1 (6 N m static) holds about 3 x the drive torque: it passes its watch
    # level (80%), breaks away, slips and locks again once the torque falls.
    spec = load_scenario("paper_upshift").spec
    spec = dataclasses.replace(spec, start="steady", duration_s=1.0, shifts=(ShiftCommand(0.8, "gear2"),),
                               drive_profile=DriveTorque(np.array([0.0, 0.3, 0.4, 0.6]),
                                                         np.array([0.565, 2.6, 2.6, 0.3])))
    return _pair(spec)


def _same_run(stepped, fast):
    np.testing.assert_array_equal(fast.qvel, stepped.qvel, err_msg="velocities")
    np.testing.assert_array_equal(fast.drive_speed, stepped.drive_speed, err_msg="drive speed")
    for name in ("f_applied", "motor_torque", "load_torque"):
        np.testing.assert_allclose(getattr(fast, name), getattr(stepped, name), rtol=FORCE_RTOL,
                                   atol=FORCE_RTOL, err_msg=name)
    for clutch, torque in stepped.clutch_torque.items():
        np.testing.assert_allclose(fast.clutch_torque[clutch], torque, rtol=0, atol=LOCK_ATOL_NM,
                                   err_msg=f"{clutch} torque (lock + slip)")
    assert fast.gear_segments == stepped.gear_segments
    assert [s.__dict__ for s in fast.shifts] == [s.__dict__ for s in stepped.shifts]
    assert fast.warnings == stepped.warnings
    for clutch, engs in stepped.clutch_events.items():
        assert len(fast.clutch_events[clutch]) == len(engs)
        for a, b in zip(engs, fast.clutch_events[clutch]):
            for key, value in a.items():
                if isinstance(value, float) and key in ("peak_holding_Nm", "slip_energy_J", "peak_slip_rpm"):
                    assert b[key] == pytest.approx(value, rel=ROUNDING, abs=LOCK_ATOL_NM), f"{clutch} {key}"
                else:
                    assert b[key] == value, f"{clutch} {key}: {b[key]} != {value}"
    assert fast.energy_check["status"] == stepped.energy_check["status"] == "ok"
    for a, b in zip(stepped.energy_check["locks"], fast.energy_check["locks"]):
        assert b["gain_J"] == pytest.approx(a["gain_J"], rel=ROUNDING, abs=1e-12), a["clutch"]


def test_the_paper_run_is_the_stepped_run(paper):
    stepped, fast = paper
    _same_run(stepped, fast)
    n = len(fast.t) - 1
    # measured: 59 992 of 60 000 steps inside MuJoCo (the loop takes the steps in which ring clutch
    # 1 breaks away at the start, the slips stop and the locks settle)
    assert fast.fast_path["steps"] >= 0.99 * n and fast.fast_path["off"] is None, fast.fast_path
    assert stepped.fast_path["steps"] == 0
    # the comparison's own measure (1e-3 on every velocity jump): the jumps are the same
    for a, b in zip(compare_jumps(stepped), compare_jumps(fast)):
        assert b.max_rel_error == pytest.approx(a.max_rel_error, rel=ROUNDING, abs=1e-12)
        assert b.mujoco_rpm == a.mujoco_rpm


def test_a_lock_watched_near_capacity_breaks_away_in_the_same_step(breakaway):
    stepped, fast = breakaway
    (eng,) = stepped.clutch_events["C_ru1"]
    assert eng["breakaway_s"] and len(eng["lock_times_s"]) == 2, "the scenario lost its break-away"
    _same_run(stepped, fast)
    stats = fast.fast_path
    # the lock's force reached its watch level and its capacity inside MuJoCo stretches: each cut
    # the stretch at that step, for the loop to take (measured: 2 cuts, 9 990 of 10 000 steps)
    assert stats["capacity_cuts"] >= 2 and stats["slip_cuts"] >= 2, stats
    assert stats["steps"] >= 0.99 * (len(fast.t) - 1), stats


def test_forces_that_disagree_with_mujoco_turn_the_fast_path_off(layout, monkeypatch):
    # A rebuilt passive force off by 1e-6 N m s (a bearing damping MuJoCo does not have) fails the
    # check against MuJoCo's own at the first stretch's end: that stretch is taken again in Python,
    # and so is the rest of the run.
    spec = make_spec(layout, duration_s=0.1, shifts=[(0.05, "gear2")])
    passive = forces.StepForces.passive

    def off_by_a_little(self, qpos, qvel, out=None):
        f = passive(self, qpos, qvel, out=out)
        f += 1e-6
        return f
    monkeypatch.setattr(forces.StepForces, "passive", off_by_a_little)
    stepped, fast = _pair(spec)
    assert fast.fast_path["off"] == "the rebuilt forces differ from MuJoCo's" and fast.fast_path["steps"] == 0
    np.testing.assert_array_equal(fast.qvel, stepped.qvel)
    np.testing.assert_array_equal(fast.f_applied, stepped.f_applied)


@pytest.mark.parametrize("label", FAULTY)
def test_a_fault_inside_mujoco_is_reported_at_the_loops_step(label, tmp_path, monkeypatch):
    # a stretch that warns is taken again in Python from its start: the same message, time and member
    monkeypatch.chdir(tmp_path)
    spec = parse_scenario(tomllib.loads(FAULTY[label]), f"{label}.toml").spec
    messages = []
    for fast_path in (False, True):
        with pytest.raises(TwinRunError) as info:
            run(spec, fast_path=fast_path)
        messages.append(str(info.value))
    assert messages[0] == messages[1]


# ----- the rebuild, on small models -------------------------------------------------------------
SMALL_XML = """
<mujoco>
  <option timestep="0.001" gravity="0 0 0" integrator="Euler"><flag eulerdamp="disable"/></option>
  <worldbody>
    <body><joint name="a" type="hinge" axis="0 0 1" damping="0.3" stiffness="2" springref="0.1"
                 actuatorfrcrange="-1.5 1.5"/>
      <geom type="cylinder" size="0.1 0.01" mass="1" contype="0" conaffinity="0"/></body>
    <body><joint name="b" type="hinge" axis="0 0 1"/>
      <geom type="cylinder" size="0.2 0.01" mass="2" contype="0" conaffinity="0"/></body>
  </worldbody>
  <tendon>
    <fixed name="twist" stiffness="5" damping="0.2" springlength="-0.05 0.05">
      <joint joint="a" coef="1"/><joint joint="b" coef="-1"/></fixed>
    <fixed name="drive" actuatorfrclimited="true" actuatorfrcrange="-0.6 0.6"><joint joint="b" coef="1"/></fixed>
  </tendon>
  <actuator>
    <velocity joint="a" kv="0.7"/>
    <intvelocity joint="a" kp="3" actrange="-10 10"/>
    <general joint="b" dyntype="filterexact" dynprm="0.02" gainprm="2" actearly="true"/>
    <motor tendon="twist" gear="1.5" ctrllimited="true" ctrlrange="-0.4 0.4"/>
    <general joint="b" gainprm="1" biastype="affine" biasprm="0.1 -0.5 -0.25" forcelimited="true"
             forcerange="-0.8 0.8"/>
    <motor tendon="drive"/>
    <velocity tendon="drive" kv="0.4"/>
  </actuator>
</mujoco>
"""


def test_rebuilt_actuator_and_passive_forces_are_mujocos():
    # Velocity and integrated-velocity actuators, a filtered one acting early, a limited control on
    # a geared tendon, an affine bias with a force range, a joint's actuator force range, a tendon's
    # actuator force range on two actuators (scaled together where their sum passes it), joint and
    # tendon springs (with a dead band) and dampers: at random states the rebuild gives MuJoCo's
    # actuator_force, qfrc_actuator and qfrc_passive to 1e-12 (the same operations).
    import mujoco
    m = mujoco.MjModel.from_xml_string(SMALL_XML)
    assert forces.unsupported(m) is None
    d = mujoco.MjData(m)
    f = forces.StepForces(m)
    rng = np.random.default_rng(1)
    on_drive = [a for a in range(m.nu) if m.actuator_trnid[a, 0] == m.tendon("drive").id
                and m.actuator_trntype[a] == int(mujoco.mjtTrn.mjTRN_TENDON)]
    clamped = 0
    for _ in range(20):
        d.qpos[:] = rng.uniform(-0.3, 0.3, m.nq)
        d.qvel[:] = rng.uniform(-3, 3, m.nv)
        d.act[:] = rng.uniform(-2, 2, m.na)
        d.ctrl[:] = rng.uniform(-1, 1, m.nu)
        act0 = d.act.copy()
        mujoco.mj_forward(m, d)
        act1 = act0 + m.opt.timestep * d.act_dot   # an integrator's and filter's next activation
        dyn = m.actuator_dyntype == int(mujoco.mjtDyn.mjDYN_FILTEREXACT)
        tau = m.actuator_dynprm[dyn, 0]
        act1[m.actuator_actadr[dyn]] = act0[m.actuator_actadr[dyn]] + (d.ctrl[dyn] - act0[m.actuator_actadr[dyn]]) \
            * (1 - np.exp(-m.opt.timestep / tau))
        force, qfrc = f.actuators(d.qpos[None], d.qvel[None], act0[None], act1[None], d.ctrl[None])
        np.testing.assert_allclose(force[0], d.actuator_force, rtol=FORCE_RTOL, atol=FORCE_RTOL)
        np.testing.assert_allclose(qfrc[0], d.qfrc_actuator, rtol=FORCE_RTOL, atol=FORCE_RTOL)
        np.testing.assert_allclose(f.passive(d.qpos[None], d.qvel[None])[0], d.qfrc_passive,
                                   rtol=FORCE_RTOL, atol=FORCE_RTOL)
        clamped += abs(abs(d.actuator_force[on_drive].sum()) - 0.6) < 1e-12
    assert clamped >= 3    # the tendon's clamp was exercised


def test_a_locks_force_from_the_motion_and_a_redundant_lock():
    # Two dofs, M = diag(2, 3) kg m^2, h = 0.1 s, applied f = (1, 2) N m, a row holding dof 0 with
    # 5 N m and the lock on dof 1 with 7 N m: qacc = M^-1 (f + J^T efc) = (3, 3) rad/s^2, so from
    # rest v = (0.3, 0.3) rad/s after the step, and the lock's force is 7 N m again (exact algebra,
    # rounding only). A lock on a dof another row already holds has no force of its own.
    M, h = np.diag([2.0, 3.0]), 0.1
    locks = forces.LockForces(M, h, np.eye(2), np.array([1]))
    assert locks.ok
    got = locks.forces(np.array([[0.0, 0.0], [0.3, 0.3]]), np.array([[1.0, 2.0]]))
    assert got[0, 0] == pytest.approx(7.0, rel=1e-12)
    assert not forces.LockForces(M, h, np.array([[1.0, 0.0], [1.0, 0.0]]), np.array([1])).ok
