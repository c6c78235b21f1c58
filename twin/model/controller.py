"""The drive motor's speed controller: one type for the layout's defaults, the scenario's run and
the generated MJCF."""

from __future__ import annotations

from dataclasses import dataclass, replace


@dataclass(frozen=True, kw_only=True)
class Controller:
    """PI speed control of the input member. ``kd`` must be 0 (docs/paper.md, "The controller"); the
    set speed is the actuators' control input. ``source`` says where the gains come from."""

    kp: float
    ki: float
    kd: float = 0.0
    torque_limit_Nm: float
    set_speed_rad_s: float = 0.0
    source: str = ""

    def with_set_speed(self, set_speed_rad_s: float) -> "Controller":
        return replace(self, set_speed_rad_s=set_speed_rad_s)
