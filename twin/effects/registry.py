"""The registry of effects (id -> :class:`Effect`, from the effect modules), and what is done
with instances of them: checking, parsing, applying, measuring, listing."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from twin.effects import (
    backlash,
    bearing_friction,
    clutch_drag,
    clutch_lag,
    inertia_error,
    load_viscous,
    sensor_delay,
    shaft_compliance,
    velocity_jump,
)
from twin.effects.base import Effect, EffectInstance, option_values
from twin.errors import TwinInputError, near_miss
from twin.units import rpm_from_rad_s

# The effect modules, in the order of ``twin effects`` and of the bank.
MODULES = (velocity_jump, shaft_compliance, backlash, clutch_drag, clutch_lag, bearing_friction, inertia_error,
           load_viscous, sensor_delay)

EFFECTS: Mapping[str, Effect] = MappingProxyType({m.EFFECT.id: m.EFFECT for m in MODULES})


def check_instance(inst: EffectInstance, layout, where: str, field_name: str) -> EffectInstance:
    """Validate an effect instance (id, options, values within bounds); fill in defaults."""
    if inst.id not in EFFECTS:
        raise TwinInputError(where, f"{field_name}.id", f"unknown effect '{inst.id}'{near_miss(inst.id, EFFECTS)}; "
                             f"expected one of {', '.join(EFFECTS)}")
    eff = EFFECTS[inst.id]
    options = {}
    for opt in eff.options:
        allowed = option_values(eff, opt, layout)
        value = inst.options.get(opt, allowed[0])
        if value not in allowed:
            raise TwinInputError(where, f"{field_name}.{opt}", f"expected one of {', '.join(allowed)}, got {value!r}")
        options[opt] = value
    for key in inst.options:
        if key not in eff.options:
            raise TwinInputError(where, f"{field_name}.{key}", f"unknown option of {eff.id}{near_miss(key, eff.options)}")
    names = {p.name for p in eff.params}
    for key in inst.values:
        if key not in names:
            raise TwinInputError(where, f"{field_name}.{key}", f"unknown parameter of {eff.id}{near_miss(key, names)}; "
                                 f"expected one of {', '.join(sorted(names))}")
    values = {}
    for p in eff.params:
        value = inst.values.get(p.name, p.default)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise TwinInputError(where, f"{field_name}.{p.name}", f"expected a number in {p.unit}, got {value!r}")
        if not p.lower <= value <= p.upper:
            raise TwinInputError(where, f"{field_name}.{p.name}",
                                 f"expected {p.lower:g} <= {p.name} <= {p.upper:g} {p.unit}, got {value:g}")
        values[p.name] = float(value)
    return EffectInstance(inst.id, MappingProxyType(values), MappingProxyType(options))


def parse_effects_table(raw, layout, where: str) -> tuple[EffectInstance, ...]:
    """The ``[[effects]]`` array of a scenario: each table has ``id``, its options and values."""
    if not isinstance(raw, list) or not all(isinstance(e, dict) for e in raw):
        raise TwinInputError(where, "effects", "expected an array of [[effects]] tables")
    out = []
    for i, table in enumerate(raw):
        if "id" not in table or not isinstance(table["id"], str):
            raise TwinInputError(where, f"effects[{i}].id", f"missing; expected one of {', '.join(EFFECTS)}")
        eid = table["id"]
        eff = EFFECTS.get(eid)
        opts = {k: v for k, v in table.items() if eff is not None and k in eff.options}
        vals = {k: v for k, v in table.items() if k != "id" and k not in opts}
        out.append(check_instance(EffectInstance(eid, vals, opts), layout, where, f"effects[{i}]"))
    return tuple(out)


def apply_effects(spec, effects: Sequence[EffectInstance]):
    """The run spec with every effect's physics added (effects on measured channels are left to
    :func:`measure`)."""
    for inst in effects:
        spec = EFFECTS[inst.id].apply(spec, inst.values, inst.options)
    return spec


def channel_delays(effects: Sequence[EffectInstance]) -> dict[str, float]:
    """The extra latency of each measured channel the effects delay (s); a later effect on the
    same channel replaces an earlier one's."""
    out: dict[str, float] = {}
    for inst in effects:
        out.update(EFFECTS[inst.id].channel_delays(inst.values, inst.options))
    return out


@dataclass(frozen=True)
class Measured:
    """What a rig's sensors would read, noise-free, on the twin's own time grid."""

    t_s: np.ndarray
    channels: Mapping[str, np.ndarray]


def measure(result, effects: Sequence[EffectInstance] = ()) -> Measured:
    """Encoder speeds of the drive and load motors (rpm) and the drive motor torque (N m), with
    the effects on measured channels (their delays) applied."""
    t = result.t
    torque = np.append(result.motor_torque, result.motor_torque[-1])
    ch = {"input_speed_rpm": rpm_from_rad_s(result.drive_speed),
          "output_speed_rpm": rpm_from_rad_s(result.load_speed),
          "input_torque_Nm": torque}
    for inst in effects:
        for name, delay in EFFECTS[inst.id].channel_delays(inst.values, inst.options).items():
            ch[name] = np.interp(t - delay, t, ch[name])
    return Measured(t, MappingProxyType(ch))


def markdown_table(layout) -> str:
    """The library as a Markdown table (``twin effects``)."""
    lines = ["| id | physics | options | parameters (unit, bounds, default) | built as |", "|---|---|---|---|---|"]
    for e in EFFECTS.values():
        opts = "; ".join(f"{k}: {', '.join(option_values(e, k, layout))}" for k in e.options) or "-"
        ps = "; ".join(f"{p.name} ({p.unit}, {p.lower:g}..{p.upper:g}, {p.default:g})" for p in e.params)
        lines.append(f"| `{e.id}` | {e.description} | {opts} | {ps} | {e.built_as} |")
    return "\n".join(lines)
