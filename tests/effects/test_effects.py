"""Each effect of the library changes the response as its physics says.

Short runs from steady gear 1 at the comparison timestep (0.1 ms); where the PI loop's own
dynamics would blur a check, the drive replays the steady torque instead (open loop).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from conftest import make_spec

from twin.effects import (
    EFFECTS,
    EffectInstance,
    apply_effects,
    check_instance,
    measure,
    parse_effects_table,
    variants,
)
from twin.effects.base import reflected_inertia as _reflected_inertia
from twin.errors import TwinInputError
from twin.model.reduced import build_reduced
from twin.sim.run import run, steady_state
from twin.sim.spec import DriveTorque
from twin.units import rpm_from_rad_s


def _inst(layout, eid, values=None, options=None):
    return check_instance(EffectInstance(eid, values or {}, options or {}), layout, "test", eid)


def _open_loop(layout, spec):
    """The same spec with the drive replaying its steady torque (no PI)."""
    _, torque = steady_state(build_reduced(layout, spec.params), spec)
    return replace(spec, drive_torque=DriveTorque(np.array([0.0, 10.0]), np.array([torque, torque])))


def test_every_effect_documented(layout):
    for eff in EFFECTS.values():
        assert eff.description and "\n" not in eff.description, eff.id
        for p in eff.params:
            assert p.lower <= p.default <= p.upper and p.unit, (eff.id, p.name)
        assert variants(eff, layout), eff.id


@pytest.mark.parametrize("side,k", [("output", 500.0), ("output", 20.0), ("input", 300.0), ("input", 30.0)])
def test_compliance_rings_at_its_natural_frequency(layout, side, k):
    # Two inertias on a torsion spring ring at f = sqrt(k (1/J_rotor + 1/J_rest)) / 2 pi, J_rest the
    # train seen from the member. Measured by the spectral peak of the twist rate after an ideal
    # upshift (1 s of data: 1 Hz resolution); within 5% or one bin.
    base = _open_loop(layout, make_spec(layout, shifts=[(0.05, "gear2")], duration_s=1.05))
    spec = apply_effects(base, [_inst(layout, "shaft_compliance", {"stiffness_Nm_per_rad": k, "damping_ratio": 0.005},
                                      {"side": side})])
    r = run(spec)
    member = layout.output if side == "output" else layout.input
    rotor = r.load_speed if side == "output" else r.drive_speed
    twist_rate = rotor - r.qvel[:, r.reduced.index(member)]
    x = twist_rate[int(0.06 / r.h):]
    x = (x - x.mean()) * np.hanning(len(x))
    freqs = np.fft.rfftfreq(len(x), r.h)
    f_peak = freqs[1 + np.argmax(np.abs(np.fft.rfft(x))[1:])]
    j_rotor = spec.mods.coupling(side).rotor_inertia
    j_rest = _reflected_inertia(replace(spec, initial_gear="gear2"), member)
    f_expected = np.sqrt(k * (1 / j_rotor + 1 / j_rest)) / (2 * np.pi)
    assert abs(f_peak - f_expected) <= max(0.05 * f_expected, freqs[1]), (f_peak, f_expected)


def test_drag_dissipates_its_power_and_slows_the_freed_ring(layout):
    # In steady gear 2 ring 1 turns freely; a drag c on it dissipates c w_r1^2, which the motor
    # supplies: delta(tau_motor) w_sun = c w_r1^2 (0.5%; damping and the load's power unchanged).
    c = 0.02
    base = make_spec(layout, initial_gear="gear2", duration_s=1.5)
    r0 = run(base)
    r1 = run(apply_effects(base, [_inst(layout, "clutch_drag", {"drag_Nms_per_rad": c})]))
    red = r0.reduced
    w_sun, w_r1 = r1.qvel[-1, red.index("sun")], r1.qvel[-1, red.index("ring1")]
    extra = (r1.motor_torque[-1] - r0.motor_torque[-1]) * w_sun
    assert extra == pytest.approx(c * w_r1**2, rel=5e-3)
    # In neutral with no load the freed rings coast; with drag they slow: ring 2's speed falls
    # in magnitude over 0.5 s by more than without drag.
    neutral = make_spec(layout, shifts=[(0.05, "neutral")], duration_s=0.55, load_torque_Nm=0.0)
    k0 = int(0.06 / 1e-4)
    fall = []
    for effects in ([], [_inst(layout, "clutch_drag", {"drag_Nms_per_rad": 0.05})]):
        r = run(apply_effects(neutral, effects))
        ring2 = np.abs(r.qvel[:, r.reduced.index("ring2")])
        fall.append(ring2[k0] - ring2[-1])
    assert fall[1] > fall[0] + 0.5, fall


@pytest.mark.parametrize("delay", [0.005, 0.02])
def test_lag_delays_the_stop_by_the_lag(layout, delay):
    # With the capacity arriving `delay` late, ring 2 stops later by at least the delay and by no
    # more than 1.5 times it (during the lag no clutch holds and ring 2 speeds up a little).
    base = make_spec(layout, shifts=[(0.2, "gear2")], clutch_model="friction", duration_s=0.6)
    t_stop = []
    for d in (0.0, delay):
        r = run(apply_effects(base, [_inst(layout, "clutch_lag", {"delay_s": d, "ramp_s": 0.0})]))
        t_stop.append(r.shifts[0].k_locked["C_ru2"] * r.h)
    assert delay <= t_stop[1] - t_stop[0] <= 1.5 * delay, t_stop


def test_velocity_jump_stops_the_ring_within_the_interval(layout):
    # The impulsive engagement leaves under 2% of ring 2's slip speed after the event interval
    # ((1 + 6) e^-6 = 1.7% for the critically damped lock of time constant interval / 6).
    dt = 0.02
    base = make_spec(layout, shifts=[(0.2, "gear2")], clutch_model="friction", duration_s=0.4)
    r = run(apply_effects(base, [_inst(layout, "velocity_jump", {"event_interval_s": dt})]))
    ring2 = r.qvel[:, r.reduced.index("ring2")]
    k0 = int(round(0.2 / r.h))
    assert abs(ring2[k0 + int(round(dt / r.h))]) < 0.02 * abs(ring2[k0])


@pytest.mark.parametrize("member", ["input", "output"])
def test_bearing_friction_adds_its_torque(layout, member):
    # Coulomb friction tau_f on the sun adds tau_f to the steady motor torque; on the carrier it
    # adds tau_f / ratio (gear 1). 1% (the soft friction constraint's residual slip).
    tau_f = 0.1
    base = make_spec(layout, duration_s=1.0)
    base = replace(base, preroll_s=0.5)
    r0 = run(base)
    r1 = run(apply_effects(base, [_inst(layout, "bearing_friction", {"torque_Nm": tau_f}, {"member": member})]))
    ratio = 1.0 if member == "input" else r0.reduced.gear_ratio("gear1")
    assert r1.motor_torque[-1] - r0.motor_torque[-1] == pytest.approx(tau_f / ratio, rel=1e-2)


def test_load_viscous_adds_c_w_out(layout):
    # A load c w_out more, reflected to the input: delta(tau_motor) = c w_out / ratio (0.1%).
    c = 0.05
    base = replace(make_spec(layout, duration_s=1.0), preroll_s=0.5)
    r0 = run(base)
    r1 = run(apply_effects(base, [_inst(layout, "load_viscous", {"c_Nms_per_rad": c})]))
    w_out = r1.qvel[-1, r1.reduced.index("carrier")]
    ratio = r0.reduced.gear_ratio("gear1")
    assert r1.motor_torque[-1] - r0.motor_torque[-1] == pytest.approx(c * w_out / ratio, rel=1e-3)


def test_inertia_error_scales_the_member(layout):
    base = make_spec(layout)
    spec = apply_effects(base, [_inst(layout, "inertia_error", {"factor": 1.5}, {"member": "carrier"})])
    assert spec.params["I_c"] == pytest.approx(1.5 * base.params["I_c"], rel=1e-12)
    assert build_reduced(layout, spec.params).M[1, 1] > build_reduced(layout, base.params).M[1, 1]


def test_backlash_bounds_the_twist(layout):
    # A rigid coupling with free play b: the twist stays within its dead band (width b, plus the
    # soft stop's penetration, under 10% of b) and uses it when the torque reverses at the shift.
    b = 0.02
    base = make_spec(layout, shifts=[(0.1, "gear2")], duration_s=0.5)
    r = run(apply_effects(base, [_inst(layout, "backlash", {"dead_band_rad": b}, {"side": "input"})]))
    twist = np.cumsum(r.drive_speed - r.qvel[:, r.reduced.index("sun")]) * r.h
    assert np.ptp(twist) <= 1.1 * b
    assert np.ptp(twist) >= 0.9 * b, "the torque reversal at the shift crosses the dead band"


def test_sensor_delay_shifts_the_channel(layout):
    r = run(make_spec(layout, shifts=[(0.1, "gear2")], duration_s=0.3))
    delay = 0.01
    m0 = measure(r)
    m1 = measure(r, [_inst(layout, "sensor_delay", {"delay_s": delay}, {"channel": "input_speed_rpm"})])
    k = int(round(delay / r.h))
    np.testing.assert_allclose(m1.channels["input_speed_rpm"][k:], m0.channels["input_speed_rpm"][:-k], atol=1e-9)
    np.testing.assert_array_equal(m1.channels["output_speed_rpm"], m0.channels["output_speed_rpm"])
    assert np.array_equal(m0.channels["input_speed_rpm"], rpm_from_rad_s(r.drive_speed))


def test_effects_table_errors(layout):
    with pytest.raises(TwinInputError, match="did you mean 'clutch_drag'"):
        parse_effects_table([{"id": "clutch_dreg"}], layout, "s.toml")
    with pytest.raises(TwinInputError, match=r"effects\[0\].drag_Nms_per_rad: expected 0.0001 <="):
        parse_effects_table([{"id": "clutch_drag", "drag_Nms_per_rad": 5.0}], layout, "s.toml")
    with pytest.raises(TwinInputError, match="expected one of input, output"):
        parse_effects_table([{"id": "backlash", "side": "middle"}], layout, "s.toml")
    (inst,) = parse_effects_table([{"id": "inertia_error", "member": "ring2", "factor": 1.3}], layout, "s.toml")
    assert inst.options["member"] == "ring2" and inst.values["factor"] == 1.3
