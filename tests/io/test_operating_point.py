"""A scenario's set speed and load must be admissible before any work is done: finite, a set speed
within the fastest traction motors' range, a load the drive could hold through the largest ratio
with a margin (twin.io.scenario.check_operating_point)."""

from __future__ import annotations

import tomllib

import pytest
from conftest import SHORT_SCENARIO

from twin.errors import TwinInputError
from twin.io.scenario import (
    LOAD_MARGIN,
    MAX_SET_SPEED_RPM,
    max_load_torque_Nm,
    parse_scenario,
)


def _parse(extra: str):
    return parse_scenario(tomllib.loads(SHORT_SCENARIO + extra), "op.toml")


def test_max_load_is_the_margin_times_what_the_drive_holds_through_gear_1():
    sc = _parse("")
    # gear 1's ratio 3.9958 (Table 5) is the underdrive train's largest; torque limit 10 N m
    expected = LOAD_MARGIN * sc.spec.controller.torque_limit_Nm * 3.9958
    assert max_load_torque_Nm(sc.spec) == pytest.approx(expected, rel=1e-4)


@pytest.mark.parametrize("extra,field", [
    ("[load]\ntorque_Nm = 1e12\n", "load.torque_Nm"),
    ("[load]\ntorque_Nm = -100.0\n", "load.torque_Nm"),
    (f"[controller]\nset_speed_rpm = {2 * MAX_SET_SPEED_RPM}\n", "controller.set_speed_rpm"),
])
def test_inadmissible_operating_point_is_bad_input(extra, field):
    with pytest.raises(TwinInputError) as info:
        _parse(extra)
    assert info.value.field == field and "\n" not in str(info.value)


def test_a_load_the_drive_can_hold_is_accepted():
    sc = _parse("[load]\ntorque_Nm = 50.0\n")   # beyond gear 1's 40 N m, within the margin
    assert sc.spec.load_torque_Nm == 50.0
