"""The lean loop (twin.sim.lean) against the general loop, on the bench experiment as the diagnosis
runs it: the same operations on the same numbers, so every record is equal to the last bit
(tolerance 0), and the sampled PI against the formula it replaced."""

from __future__ import annotations

import dataclasses
import math
import random
from collections import deque

import numpy as np
import pytest

from twin.effects import EffectInstance, apply_effects
from twin.io.scenario import load_scenario
from twin.sim.control import SampledPI
from twin.sim.run import run


@pytest.fixture(scope="module")
def bench():
    # the diagnosis's bench experiment: 6 s at 0.5 ms, friction clutches, up at 2 s and down at 4 s,
    # the rig's speed loop sampled at 1 kHz with two samples of computation delay
    spec = load_scenario("bench_base").spec
    return dataclasses.replace(spec, controller=dataclasses.replace(spec.controller, sample_rate_hz=1000.0,
                                                                    delay_samples=2))


def _traces(r) -> dict:
    out = {"t": r.t, "qvel": r.qvel, "f_applied": r.f_applied, "motor": r.motor_torque, "load": r.load_torque,
           "drive_speed": r.drive_speed, "load_speed": r.load_speed}
    out.update({f"clutch {c}": v for c, v in r.clutch_torque.items()})
    out.update({f"shaft torque {c}": v for c, v in r.shaft_torque.items()})
    out.update({f"shaft twist {c}": v for c, v in r.shaft_twist.items()})
    return out


CASES = {
    "plain": [],
    # a dead band on the output: tendon limits, so constraint rows come and go (the bank's level)
    "backlash": [EffectInstance("backlash", {"dead_band_rad": 0.003}, {"side": "output"})],
    # friction loss (constraint rows of its own) and a delayed engagement (the general loop's steps)
    "friction_lag": [EffectInstance("bearing_friction", {"torque_Nm": 0.05}, {"member": "output"}),
                     EffectInstance("clutch_lag", {"delay_s": 0.005, "ramp_s": 0.0}, {})],
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_lean_loop_is_the_general_loop_to_the_last_bit(bench, case):
    spec = apply_effects(bench, CASES[case])
    ref = run(spec, lean_steps=False)
    lean = run(spec)
    assert ref.fast_path["lean_steps"] == 0
    # nearly all of the 13 000 steps (preroll included) are the lean loop's; the rest are the
    # steps at a shift command and those of a pending engagement
    assert lean.fast_path["lean_steps"] > 0.9 * (len(lean.t) - 1 + round(spec.preroll_s / spec.timestep_s))
    a, b = _traces(ref), _traces(lean)
    assert a.keys() == b.keys()
    for name in a:
        assert np.array_equal(a[name], b[name]), f"{case}: {name} differs"   # bitwise: tolerance 0
    assert [(s.k_switch, s.k_locked) for s in ref.shifts] == [(s.k_switch, s.k_locked) for s in lean.shifts]
    assert repr(ref.clutch_events) == repr(lean.clutch_events)
    assert repr(ref.energy_check) == repr(lean.energy_check)
    assert ref.gear_segments == lean.gear_segments and ref.warnings == lean.warnings


def _reference_sample(state, c, period_s, angle):
    """The sampled PI's sample as it was first written (min/max builtins, gains read per sample)."""
    speed = state["speed0"] if state["prev"] is None else (angle - state["prev"]) / period_s
    state["prev"] = angle
    error = c.set_speed_rad_s - speed
    state["integral"] += error * period_s
    u = c.kp * error + c.ki * state["integral"]
    lo, hi = c.torque_range
    state["queue"].append(min(max(u, lo), hi))
    return state["queue"].popleft()


def test_sampled_pi_is_its_first_formula_to_the_last_bit(bench):
    # a drive whose speed follows the held torque, with noise and spikes of +-300 rad/s: the
    # torque is inside its limits at most samples and clipped at each limit at many (checked
    # below), a set speed changed mid-way (as a shift's set speed does): every torque equal bit
    # for bit to the formula the class replaced
    c, h = bench.controller, bench.timestep_s
    pi = SampledPI(c, h, torque0=1.5, speed0=c.set_speed_rad_s)
    state = {"speed0": c.set_speed_rad_s, "prev": None, "integral": 1.5 / c.ki,
             "queue": deque([1.5] * c.delay_samples)}
    rnd = random.Random(2018)
    angle, torques = 0.0, []
    for j in range(4000):
        if j == 2000:
            c = dataclasses.replace(c, set_speed_rad_s=0.8 * c.set_speed_rad_s)
            pi.c = c
        speed = (c.set_speed_rad_s + 2.0 * (pi.held - 2.0) + rnd.gauss(0, 2) if rnd.random() < 0.95
                 else rnd.choice([-300.0, 356.0]))
        angle += pi.period_s * speed
        u, ref = pi.sample(angle), _reference_sample(state, c, pi.period_s, angle)
        assert math.copysign(1.0, u) == math.copysign(1.0, ref) and u == ref, f"sample {j}: {u!r} != {ref!r}"
        assert pi.held == u
        torques.append(u)
    lo, hi = c.torque_range
    torques = np.array(torques)
    assert (torques == lo).sum() > 50 and (torques == hi).sum() > 50 and ((torques > lo) & (torques < hi)).sum() > 1000
