"""The vehicle's road load and the compliant shafts against hand calculations, on small layouts
written here: a coast-down, a vehicle held on a grade, a shaft's twist under a steady torque.
The hand side uses the textbook formulas (Newton's second law, F = m g c_rr + 1/2 rho CdA v^2,
m g sin(theta), T = k phi) and none of the twin's code."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from twin.io.scenario import load_scenario
from twin.sim.run import run

G = 9.80665   # standard gravity, m/s^2 (the layout's vehicle uses the same)

_VEHICLE_LAYOUT = """
name = "vehicle_test"
description = "a motor, a clutch or a final drive, wheels with a vehicle"
input = "motor"
output = "wheels"
[members.motor]
gears = [{{ name = "rotor", inertia = "I_m", radius = "r_m" }}]
[members.wheels]
gears = [{{ name = "hubs", inertia = "I_h", radius = "r_h" }}]
{body}
[parameters]
I_m = {{ value = 0.1, unit = "kg m^2", source = "test" }}
r_m = {{ value = 0.05, unit = "m", source = "test" }}
I_h = {{ value = 2.0, unit = "kg m^2", source = "test" }}
r_h = {{ value = 0.3, unit = "m", source = "test" }}
cap = {{ value = 1.0e4, unit = "N m", source = "test" }}
i_fd = {{ value = 10.0, unit = "-", source = "test" }}
[controller]
kp = 10.0
ki = 50.0
kd = 0.0
torque_limit_Nm = 1.0e4
[vehicle]
mass_kg = 1500.0
wheel_radius_m = 0.3
rolling_resistance = 0.012
drag_area_m2 = 0.7
air_density_kg_m3 = 1.2
{grade}
wheel_inertia_kg_m2 = 3.0
source = "test"
"""
_CLUTCH = """[clutches.K]
kind = "clutch"
member = "motor"
other = "wheels"
capacity = "cap"
[gears.drive]
closed = ["K"]
[gears.neutral]
closed = []
"""
_PARK = """[[sets]]
type = "fixed_ratio"
name = "fd"
a = "motor"
b = "wheels"
ratio = "i_fd"
[clutches.P]
kind = "brake"
member = "wheels"
capacity = "cap"
[gears.park]
closed = ["P"]
"""


def _scenario(tmp_path, body: str, scenario: str, grade: str = "grade_percent = 0.0"):
    layout = tmp_path / "layout.toml"
    layout.write_text(_VEHICLE_LAYOUT.format(body=body, grade=grade))
    path = tmp_path / "scenario.toml"
    path.write_text(f'model = "{layout}"\n' + scenario)
    return load_scenario(path)


def test_a_coasting_vehicle_decelerates_at_its_road_load_over_its_equivalent_mass(tmp_path):
    # Newton: m_eq dv/dt = -(m g c_rr + 1/2 rho CdA v^2), m_eq = m + (J_w + I_hubs) / r^2: the
    # wheels in neutral carry the vehicle, its wheels' inertia and their own hub (tanh(v / 0.1)
    # is 1 to 1e-87 at 20 m/s). Over 0.2 s the speed changes by 0.2%, so the force at the mean
    # speed is the mean force to 1e-6; 1% is the required tolerance.
    v0 = 20.0
    sc = _scenario(tmp_path, _CLUTCH, f"""
[run]
duration_s = 0.35
initial_gear = "drive"
start = "steady"
[controller]
set_speed_rpm = {v0 / 0.3 * 30 / math.pi}
[load]
torque_Nm = 0.0
[[shifts]]
t_s = 0.05
to = "neutral"
""")
    r = run(sc.spec)
    h, i = r.h, r.reduced.index("wheels")
    k0, k1 = int(round(0.1 / h)), int(round(0.3 / h))
    v = r.qvel[:, i] * 0.3
    measured = (v[k0] - v[k1]) / (k1 - k0) / h
    v_mid = 0.5 * (v[k0] + v[k1])
    m_eq = 1500.0 + (3.0 + 2.0) / 0.3 ** 2
    hand = (1500.0 * G * 0.012 + 0.5 * 1.2 * 0.7 * v_mid ** 2) / m_eq
    assert v[k0] == pytest.approx(v0, rel=1e-2)   # still rolling at about 20 m/s
    assert measured == pytest.approx(hand, rel=1e-2), (measured, hand)
    # the road load torque the run applied is the hand's force times r, at each step's speed
    assert -r.road_load_torque[k0] == pytest.approx(0.3 * (1500.0 * G * 0.012 + 0.5 * 1.2 * 0.7 * v[k0] ** 2),
                                                    rel=1e-9)


@pytest.mark.parametrize("grade_percent", [0.0, 8.0, -5.0])
def test_a_vehicle_held_on_a_grade_needs_m_g_r_sin_theta(tmp_path, grade_percent):
    # statics: a parked brake on the wheels holds m g r sin(theta), theta = atan(grade / 100),
    # pushing uphill; on flat ground nothing (the rolling resistance, regularised by
    # tanh(v / 0.1 m/s), is zero at rest, so a standing vehicle is not pushed). 1% (flat: 1e-9
    # of the weight's torque at 1% grade).
    sc = _scenario(tmp_path, _PARK, """
[run]
duration_s = 0.2
initial_gear = "park"
start = "rest"
[controller]
set_speed_rpm = 0.0
[load]
torque_Nm = 0.0
""", grade=f"grade_percent = {grade_percent}")
    r = run(sc.spec)
    held = r.clutch_torque["P"][-1]
    hand = 1500.0 * G * 0.3 * math.sin(math.atan(grade_percent / 100.0))
    if grade_percent == 0.0:
        assert abs(held) < 1e-9 * 1500.0 * G * 0.3 * 0.01
        assert np.abs(r.qvel).max() < 1e-12   # nothing moved
    else:
        assert held == pytest.approx(hand, rel=1e-2), (held, hand)


_SHAFT_LAYOUT = """
name = "shaft_test"
description = "a drive, a compliant shaft, a braked output"
input = "a"
output = "b"
[members.a]
gears = [{ name = "ga", inertia = "I_a", radius = "r" }]
[members.b]
gears = [{ name = "gb", inertia = "I_b", radius = "r" }]
[[shafts]]
name = "spring"
a = "a"
b = "b"
stiffness = "k"
damping = "c"
[gears.direct]
closed = []
[parameters]
I_a = { value = 0.1, unit = "kg m^2", source = "test" }
I_b = { value = 0.5, unit = "kg m^2", source = "test" }
r = { value = 0.05, unit = "m", source = "test" }
k = { value = 5000.0, unit = "N m/rad", source = "test" }
c = { value = 20.0, unit = "N m s/rad", source = "test" }
[controller]
kp = 3.0
ki = 10.0
kd = 0.0
torque_limit_Nm = 500.0
"""


@pytest.mark.parametrize("start", ["rest", "steady"])
def test_a_shaft_under_a_steady_torque_twists_by_torque_over_stiffness(tmp_path, start):
    # Hooke: a shaft of stiffness k carrying T twists by phi = T / k. Here T is the load on the
    # output (50 N m, no bearing damping), so phi = 50 / 5000 = 0.01 rad, once the speed loop has
    # settled (from rest: the loop's poles at -2.5 +- 3.23j rad/s on the 0.6 kg m^2 leave e^-7.5 of
    # the start after 3 s); at a steady start the shaft starts twisted and stays so. 1%.
    layout = tmp_path / "layout.toml"
    layout.write_text(_SHAFT_LAYOUT)
    path = tmp_path / "scenario.toml"
    path.write_text(f'model = "{layout}"\n[run]\nduration_s = 3.0\ntimestep_s = 1e-3\ninitial_gear = "direct"\n'
                    f'start = "{start}"\n[controller]\nset_speed_rpm = 100.0\n[load]\ntorque_Nm = 50.0\n'
                    '[comparison]\nsettle_window_s = 0.1\n')
    r = run(load_scenario(path).spec)
    twist = r.shaft_twist["spring"]
    assert twist[-1] == pytest.approx(50.0 / 5000.0, rel=1e-2)
    assert r.shaft_torque["spring"][-1] == pytest.approx(50.0, rel=1e-2)
    if start == "steady":
        assert np.abs(twist - 0.01).max() < 1e-2 * 0.01   # it never left the steady twist
    assert r.energy_check["status"] == "ok"


def test_a_steady_start_with_a_vehicle_is_steady(tmp_path):
    # at a steady start the halfshafts of the car carry the road load at its speed, r (m g c_rr
    # tanh(v / 0.1) + 1/2 rho CdA v^2), and the PI holds the speed: the shaft starts with that
    # torque (1e-6) and ends with it (1e-3 after 0.3 s). In between it rings by up to 2%: MuJoCo's
    # soft locks (impedance 0.99) carry 99% of their force at once and the last 1% only once
    # their violation has built up, over their first steps; that small impulse rings the
    # halfshafts' 5 Hz mode, damped at 0.1.
    base = load_scenario("ev_vehicle_upshift")
    spec = replace(base.spec, drive_profile=None, shifts=(), duration_s=0.3)
    r = run(spec)
    lay = spec.layout
    v = spec.controller.set_speed_rad_s / 15.563909774436 * lay.vehicle.wheel_radius_m
    hand = lay.vehicle.wheel_radius_m * (lay.vehicle.mass_kg * G * 0.010 * math.tanh(v / 0.1)
                                         + 0.5 * 1.2 * 0.513 * v ** 2)
    torque = r.shaft_torque["halfshafts"]
    assert torque[0] == pytest.approx(hand, rel=1e-6)
    assert torque[-1] == pytest.approx(hand, rel=1e-3)
    assert np.abs(torque - hand).max() < 2e-2 * hand


def test_a_steady_start_no_drive_could_hold_is_warned_under_a_torque_profile_too(tmp_path):
    # a 100 % grade at 10 m/s asks r (m g (c_rr cos + sin) + drag) = 0.3 (1500 g 0.7156 + 42) =
    # 3171 N m of the drive (ratio 1 through K), against a 1000 N m limit: with [drive] the run
    # starts from that state's speeds and twists and says no drive could hold it
    sc = _scenario(tmp_path, _CLUTCH, f"""
[run]
duration_s = 0.02
initial_gear = "drive"
start = "steady"
[controller]
set_speed_rpm = {10.0 / 0.3 * 30 / math.pi}
torque_limit_Nm = 1000.0
[load]
torque_Nm = 0.0
[drive]
t_s = [0.0]
torque_Nm = [0.0]
""", grade="grade_percent = 100.0")
    hand = 0.3 * (1500.0 * G * (0.012 + 1.0) / math.sqrt(2.0) + 0.5 * 1.2 * 0.7 * 10.0 ** 2)
    (line,) = [w for w in run(sc.spec).warnings if w.startswith("start = 'steady'")]
    needed = float(line.split(" needs ")[1].split(" N m")[0])
    assert needed == pytest.approx(hand, rel=1e-3), line
    assert "no drive could hold it" in line and "(0 N m at t = 0)" in line
