"""The vehicle and the compliant shafts of a layout file, read and checked; a scenario's
``[vehicle]`` table read over the layout's.

    [vehicle]                        # on the layout's output member (the wheels)
    mass_kg = 2295.0
    wheel_radius_m = 0.355
    rolling_resistance = 0.010       # c_rr
    drag_area_m2 = 0.513             # Cd * A
    air_density_kg_m3 = 1.2          # the default
    grade_percent = 0.0              # or grade_rad; constant over the run
    wheel_inertia_kg_m2 = 5.0        # the default is 0
    source = "..."

    [[shafts]]                       # a torsional spring-damper between two members
    name = "halfshafts"
    a = "diff"
    b = "wheels"
    stiffness = "k_half"             # a parameter in N m/rad
    damping = "c_half"               # a parameter in N m s/rad (optional)

Every bad value ends in one line naming the file and the field.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any, Callable, Mapping

from twin.errors import TwinInputError, near_miss
from twin.io.config import NUMBER, check_keys, require
from twin.model.layout import Parameter
from twin.model.vehicle import Shaft, Vehicle

VEHICLE_TABLE = "vehicle"
# key -> (description, lower bound, lower bound included, upper bound): the admissible range of each
# number. The upper bounds catch unit errors (a radius in mm, a mass in g), not real vehicles.
_RANGES: dict[str, tuple[str, float, bool, float]] = {
    "mass_kg": ("the vehicle's mass in kg", 0.0, False, 1e6),
    "wheel_radius_m": ("the wheels' rolling radius in m", 0.0, False, 5.0),
    "rolling_resistance": ("a rolling resistance coefficient (dimensionless)", 0.0, True, 1.0),
    "drag_area_m2": ("the drag area Cd*A in m^2", 0.0, True, 1e3),
    "air_density_kg_m3": ("an air density in kg/m^3", 0.0, True, 100.0),
    "grade_rad": ("a grade angle in rad (uphill > 0)", -math.pi / 2, False, math.pi / 2),
    "grade_percent": ("a grade in percent (rise over run x 100, uphill > 0)", -math.inf, False, math.inf),
    "wheel_inertia_kg_m2": ("the wheels' and axles' inertia in kg m^2", 0.0, True, 1e6),
}
_VEHICLE_SCHEMA: dict[str, tuple[Any, str]] = {k: (NUMBER, v[0]) for k, v in _RANGES.items()}
_VEHICLE_SCHEMA["source"] = (str, "where the vehicle's numbers come from")
_REQUIRED = ("mass_kg", "wheel_radius_m", "rolling_resistance", "drag_area_m2")
_SHAFT_KEYS = ("name", "a", "b", "stiffness", "damping")


def read_vehicle(table: Any, where: str, base: Vehicle | None = None) -> Vehicle:
    """The ``[vehicle]`` table: a layout's (``base`` None: every required key and a source) or a
    scenario's, each key it gives replacing the layout's ``base``."""
    if not isinstance(table, Mapping):
        raise TwinInputError(where, VEHICLE_TABLE, f"expected a [{VEHICLE_TABLE}] table, got {table!r}")
    check_keys(table, _VEHICLE_SCHEMA if base is None else {k: v for k, v in _VEHICLE_SCHEMA.items() if k != "source"},
               where, f"{VEHICLE_TABLE}.")
    if base is None:
        for key in _REQUIRED + ("source",):
            if key not in table:
                raise TwinInputError(where, f"{VEHICLE_TABLE}.{key}", f"missing; expected {_VEHICLE_SCHEMA[key][1]}")
    if "grade_rad" in table and "grade_percent" in table:
        raise TwinInputError(where, f"{VEHICLE_TABLE}.grade_percent", "expected grade_rad or grade_percent, not both")
    for key, value in table.items():
        if key == "source":
            continue
        what, lo, lo_in, hi = _RANGES[key]
        ok = (value >= lo if lo_in else value > lo) and value < hi
        if not ok:
            bound = f"{'>=' if lo_in else '>'} {lo:g}" + (f" and < {hi:g}" if math.isfinite(hi) else "")
            raise TwinInputError(where, f"{VEHICLE_TABLE}.{key}", f"expected {what} {bound}, got {value!r}")
    values = {k: float(v) for k, v in table.items() if k not in ("source", "grade_percent")}
    if "grade_percent" in table:
        values["grade_rad"] = math.atan(float(table["grade_percent"]) / 100.0)
        if not abs(values["grade_rad"]) < math.pi / 2:   # atan of a huge percentage rounds to a vertical road
            raise TwinInputError(where, f"{VEHICLE_TABLE}.grade_percent", f"expected a grade whose angle is inside "
                                 f"+-90 degrees, got {table['grade_percent']!r} % (atan rounds it to "
                                 f"{math.degrees(values['grade_rad']):g} degrees)")
    if base is None:
        return Vehicle(source=str(table["source"]), **values)
    return replace(base, **values)


def read_shafts(raw: Mapping, where: str, param_ref: Callable, member_ref: Callable,
                parameters: Mapping[str, Parameter]) -> tuple[Shaft, ...]:
    """Every ``[[shafts]]`` entry: two members, a stiffness parameter in N m/rad and an optional
    damping parameter in N m s/rad."""
    entries = raw.get("shafts", [])
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        raise TwinInputError(where, "shafts", "expected an array of tables [[shafts]] (name, a, b, stiffness, damping)")
    shafts = []
    for i, entry in enumerate(entries):
        ctx = f"shafts[{i}]"
        for k in entry:
            if k not in _SHAFT_KEYS:
                raise TwinInputError(where, f"{ctx}.{k}", f"unknown key{near_miss(k, _SHAFT_KEYS)}; expected "
                                     f"{', '.join(_SHAFT_KEYS)}")
        name = require(entry, "name", where, str, f"a name for {ctx}")
        a, b = member_ref(entry, "a", ctx), member_ref(entry, "b", ctx)
        if a == b:
            raise TwinInputError(where, f"{ctx}.b", f"expected a member other than '{a}' (a shaft joins two members)")
        stiffness = param_ref(entry, "stiffness", ctx)
        damping = param_ref(entry, "damping", ctx) if "damping" in entry else None
        for key, ref, unit in (("stiffness", stiffness, "N m/rad"), ("damping", damping, "N m s/rad")):
            if ref is not None and parameters[ref].unit != unit:
                raise TwinInputError(where, f"{ctx}.{key}", f"expected a parameter in {unit}, '{ref}' is in "
                                     f"{parameters[ref].unit}")
        shafts.append(Shaft(name, a, b, stiffness, damping))
    names = [s.name for s in shafts]
    for n in names:
        if names.count(n) > 1:
            raise TwinInputError(where, "shafts", f"expected unique shaft names, '{n}' is used twice")
    return tuple(shafts)
