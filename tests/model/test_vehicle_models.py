"""The vehicle layouts: gear tables against their tooth counts, the vehicle's inertia in MuJoCo's
mass matrix, the car's box equal to ev_two_speed's, and every bad vehicle or shaft value refused in
one line (exit 2) naming the file and the field."""

from __future__ import annotations

import mujoco
import pytest

from twin.cli import main
from twin.io.layouts import load_layout
from twin.model.gears import gear_table
from twin.model.mjcf import build_xml
from twin.model.mjcompat import full_mass_matrix
from twin.model.reduced import build_reduced

RTOL = 1e-12   # ratios are exact rational functions of the tooth counts
EV = "ev_two_speed_vehicle"


def test_truck_gear_table_is_the_eaton_tooth_counts_times_the_final_drive():
    # Eaton EA(B)O-6X06 manual: ratio = (44/29) x (mainshaft / countershaft teeth), fifth direct;
    # the overall ratio (engine over wheels) times the final drive 4.10. The manual prints the
    # gearbox ratios to two decimals: 6.19, 3.39, 2.08, 1.33, 1.00, 0.77.
    t = gear_table(load_layout("amt_truck"))
    box = {1: 44 / 29 * 49 / 12, 2: 44 / 29 * 38 / 17, 3: 44 / 29 * 37 / 27, 4: 44 / 29 * 29 / 33, 5: 1.0,
           6: 44 / 29 * 24 / 47}
    for n, ratio in box.items():
        g = t.gear(f"gear{n}")
        assert g.dof == 1 and g.ratio == pytest.approx(ratio * 4.10, rel=RTOL), g
        assert set(g.closed) == {"K", f"S{n}"}
        assert t.gear(f"gear{n}_open").dof == 2 and t.gear(f"gear{n}_open").ratio is None   # the engine free
    assert [round(r, 2) for r in box.values()] == [6.2, 3.39, 2.08, 1.33, 1.0, 0.77]   # 6.195 prints as 6.19
    assert t.forward == tuple(f"gear{n}" for n in range(1, 7))
    assert {c.engagement for c in load_layout("amt_truck").clutches} == {"friction", "synchro"}


def test_the_car_has_the_ev_box_number_for_number():
    # models/ev_two_speed_vehicle/layout.toml says its box is ev_two_speed's: same ratios, same
    # parameters, same clutches; only the halfshafts, the wheels and the vehicle are added
    box, car = load_layout("ev_two_speed"), load_layout(EV)
    for name, p in box.parameters.items():
        assert car.parameters[name].value == p.value, name
    assert {c.name: (c.member, c.other, c.engagement) for c in box.clutches} == \
           {c.name: (c.member, c.other, c.engagement) for c in car.clutches}
    ratios = {g.name: g.ratio for g in gear_table(car).gears if g.ratio is not None}
    assert ratios == pytest.approx({"gear1": 60 / 14 * 69 / 19, "gear2": 51 / 23 * 69 / 19}, rel=RTOL)
    assert [s.name for s in car.shafts] == ["halfshafts"] and car.output == "wheels"


def test_the_vehicle_is_m_r2_plus_the_wheels_in_mujocos_mass_matrix():
    # a vehicle of mass m on wheels of radius r moves as an inertia m r^2 at the wheels (v = w r,
    # 1/2 m v^2 = 1/2 m r^2 w^2), plus the wheels' own J_w; the car's wheel member has no other
    # inertia, so MuJoCo's mass-matrix entry is exactly that (to rounding: 1e-9 relative)
    lay = load_layout(EV)
    v = lay.vehicle
    expected = v.mass_kg * v.wheel_radius_m ** 2 + v.wheel_inertia_kg_m2
    model = mujoco.MjModel.from_xml_string(build_xml(lay, lay.nominal(), gains=lay.controller))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    dof = model.jnt_dofadr[model.joint(lay.output).id]
    M = full_mass_matrix(model, data)
    assert M[dof, dof] == pytest.approx(expected, rel=1e-9)
    assert abs(M[dof]).sum() - abs(M[dof, dof]) == 0.0   # the wheels couple to nothing by inertia
    red = build_reduced(lay, lay.nominal())   # the analytic model holds the same inertia
    assert red.M[red.index(lay.output), red.index(lay.output)] == pytest.approx(expected, rel=1e-12)


def _write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def _layout_text(old: str, new: str) -> str:
    text = (load_layout(EV).path).read_text()
    assert old in text, old
    return text.replace(old, new)


@pytest.mark.parametrize("old, new, field", [
    ('k_half = { value = 12000.0', 'k_half = { value = -5.0', "params.k_half"),
    ('k_half = { value = 12000.0', 'k_half = { value = 0.0', "params.k_half"),
    ('c_half = { value = 75.0', 'c_half = { value = -1.0', "params.c_half"),
    ('stiffness = "k_half"', 'stiffness = "I_diff"', "shafts[0].stiffness"),
    ('damping = "c_half"', 'damping = "k_half"', "shafts[0].damping"),
    ('b = "wheels"\nstiffness', 'b = "diff"\nstiffness', "shafts[0].b"),
    ('stiffness = "k_half"', 'stiffness = "k_halve"', "shafts[0].stiffness"),
    ('mass_kg = 2295.0', 'mass_kg = -1.0', "vehicle.mass_kg"),
    ('mass_kg = 2295.0', 'mass_kg = "heavy"', "vehicle.mass_kg"),
    ('mass_kg = 2295.0', 'mass = 2295.0', "vehicle.mass"),
    ('wheel_radius_m = 0.355\n', '', "vehicle.wheel_radius_m"),
    ('wheel_radius_m = 0.355', 'wheel_radius_m = 355.0', "vehicle.wheel_radius_m"),
    ('rolling_resistance = 0.010', 'rolling_resistance = 1.5', "vehicle.rolling_resistance"),
    ('drag_area_m2 = 0.513', 'drag_area_m2 = -0.5', "vehicle.drag_area_m2"),
    ('air_density_kg_m3 = 1.2', 'air_density_kg_m3 = nan', "vehicle.air_density_kg_m3"),
    ('grade_percent = 0.0', 'grade_percent = 0.0\ngrade_rad = 0.1', "vehicle.grade_percent"),
    ('grade_percent = 0.0', 'grade_rad = 2.0', "vehicle.grade_rad"),
    ('grade_percent = 0.0', 'grade_percent = 1e20', "vehicle.grade_percent"),    # atan rounds it to 90 degrees
    ('grade_percent = 0.0', 'grade_percent = -1e20', "vehicle.grade_percent"),
    ('wheel_inertia_kg_m2 = 5.0', 'wheel_inertia_kg_m2 = -5.0', "vehicle.wheel_inertia_kg_m2"),
    ('[vehicle]', '[vehicel]', "vehicel"),
])
def test_bad_vehicle_and_shaft_values_end_in_one_line(tmp_path, capsys, old, new, field):
    path = _write(tmp_path, "layout.toml", _layout_text(old, new))
    assert main(["gears", path]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "Traceback" not in err, err
    assert err.startswith(f"twin: error: {path}: {field}: expected") or \
        err.startswith(f"twin: error: {path}: {field}: unknown") or \
        err.startswith(f"twin: error: {path}: {field}: missing"), err


_SCENARIO = f"""
model = "{EV}"
[run]
duration_s = 1.0
[controller]
set_speed_rpm = 3000.0
[load]
torque_Nm = 0.0
"""


@pytest.mark.parametrize("extra, field", [
    ("[vehicle]\nmass_kg = 0.0\n", "vehicle.mass_kg"),
    ("[vehicle]\nsource = 'x'\n", "vehicle.source"),
    ("[params]\nk_half = -1.0\n", "params.k_half"),
    ("[drive]\ntorque_Nm = 400.0\n", "drive.torque_Nm"),
    ("[drive]\nt_s = [0.0, 0.5, 0.4]\ntorque_Nm = [0.0, 1.0, 2.0]\n", "drive.t_s"),
    ("[drive]\nt_s = [0.0, 0.5]\ntorque_Nm = [0.0]\n", "drive.torque_Nm"),
    ("[drive]\ntorque_Nm = 100.0\n[[shifts]]\nt_s = 0.5\nto = 'gear2'\nset_speed_rpm = 1500.0\n",
     "shifts[0].set_speed_rpm"),
    ("[[shifts]]\nt_s = 0.5\nto = 'gear2'\nsync_to = 'gear2'\n", "shifts[0].sync_to"),
    ("[drive]\ntorque_Nm = 100.0\n[[shifts]]\nt_s = 0.5\nto = 'gear2'\nsync_to = 'neutral'\n", "shifts[0].sync_to"),
    ("[controller]\nmin_torque_Nm = 400.0\n", "controller.min_torque_Nm"),
])
def test_bad_scenario_vehicle_drive_and_shaft_values_end_in_one_line(tmp_path, capsys, extra, field):
    text = _SCENARIO + extra
    if extra.startswith("[controller]"):   # the scenario's own [controller] table, once
        text = text.replace("[controller]\nset_speed_rpm = 3000.0\n", "") + "set_speed_rpm = 3000.0\n"
    path = _write(tmp_path, "scenario.toml", text)
    assert main(["params", path]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith(f"twin: error: {path}: {field}: "), err


def test_a_timestep_too_coarse_for_the_shafts_is_refused(tmp_path, capsys):
    # the car's halfshafts against the differential side alone (every clutch open): omega =
    # sqrt(k / J) = sqrt(12000 / 0.0632) = 436 rad/s; with the damper, c / J = 1187 1/s is the
    # faster, so the largest admissible timestep is 1 / 1187 = 8.4e-4 s
    path = _write(tmp_path, "scenario.toml", _SCENARIO.replace("duration_s = 1.0", "duration_s = 1.0\n"
                  "timestep_s = 1e-3") + "[comparison]\nsettle_window_s = 0.5\n")
    assert main(["params", path]) == 2
    err = capsys.readouterr().err.strip()
    assert f"{path}: run.timestep_s: " in err and "needs timestep <= 0.000842 s" in err, err
