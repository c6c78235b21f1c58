"""The effect library: named physics that the nominal twin leaves out, each with its parameters,
units, bounds and a one-line physical description.

An effect is applied to a :class:`twin.sim.RunSpec` and returns a changed one: most are built in
MuJoCo (extra bodies and joints, tendon stiffness and damping, ``frictionloss``, tendon limits,
actuator bias and dynamics, see :class:`twin.mjcf.ModelMods`); ``inertia_error`` changes
parameters; ``sensor_delay`` acts on the measured channel (:func:`measure`). Effects are chosen in
a scenario's ``[[effects]]`` tables or from Python with :class:`EffectInstance`. Everything is
expressed through the layout (its input, output, members and clutches), so the library serves any
layout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Callable, Mapping, Sequence

import numpy as np

from twin.errors import TwinInputError, near_miss
from twin.model.mjcf import Coupling
from twin.units import rpm_from_rad_s

CHANNELS = ("input_speed_rpm", "output_speed_rpm", "input_torque_Nm")


@dataclass(frozen=True)
class EffectParam:
    name: str
    unit: str
    default: float
    lower: float
    upper: float
    description: str
    log: bool = False   # fitted on a log scale (spans decades)
    grid: tuple[float, ...] = ()   # screening values of the diagnosis (from faint to strong)


@dataclass(frozen=True)
class Effect:
    id: str
    description: str                       # one line, physical
    params: tuple[EffectParam, ...]
    options: Mapping[str, tuple[str, ...]] = field(default_factory=dict)   # option -> allowed values
    apply: Callable = field(repr=False, default=None)   # (spec, values, options) -> spec
    output_only: bool = False              # acts on a measured channel, not on the physics

    def param(self, name: str) -> EffectParam:
        return next(p for p in self.params if p.name == name)


@dataclass(frozen=True)
class EffectInstance:
    """One effect with its parameter values and options."""

    id: str
    values: Mapping[str, float] = field(default_factory=dict)
    options: Mapping[str, str] = field(default_factory=dict)

    def label(self) -> str:
        opts = ",".join(f"{v}" for v in self.options.values())
        return f"{self.id}[{opts}]" if opts else self.id

    def to_json(self) -> dict:
        return {"id": self.id, "values": dict(self.values), "options": dict(self.options)}


def _member_inertia_params(layout, member: str) -> list[str]:
    m = next(m for m in layout.members if m.name == member)
    return [g.inertia for g in m.gears]


def _side_member(layout, side: str) -> str:
    return layout.input if side == "input" else layout.output


def _reflected_inertia(spec, member: str) -> float:
    """Inertia of the rest of the train seen from ``member`` in the run's initial gear."""
    from twin.model.reduced import build_reduced

    red = build_reduced(spec.layout, spec.params)
    T = red.complement(red.topology(spec.initial_gear))
    if T.shape[1] == 0:
        return float(red.M[red.index(member), red.index(member)])
    t = T[:, 0] / T[red.index(member), 0] if T.shape[1] == 1 else T[:, 0]
    return float(t @ red.M @ t)


def _split_rotor(spec, side: str, fraction: float):
    """Move ``fraction`` of a member's own inertia onto a motor rotor: (spec, rotor inertia)."""
    member = _side_member(spec.layout, side)
    names = _member_inertia_params(spec.layout, member)
    rotor = fraction * sum(spec.params[n] for n in names)
    params = spec.params.replace(**{n: spec.params[n] * (1 - fraction) for n in names})
    return replace(spec, params=params), rotor


def _with_coupling(spec, coupling: Coupling):
    others = tuple(c for c in spec.mods.couplings if c.side != coupling.side)
    return replace(spec, mods=replace(spec.mods, couplings=others + (coupling,)))


def _apply_compliance(spec, v, o):
    side = o["side"]
    spec, rotor = _split_rotor(spec, side, v["rotor_fraction"])
    j_rest = _reflected_inertia(spec, _side_member(spec.layout, side))
    j_eff = rotor * j_rest / (rotor + j_rest)
    k = v["stiffness_Nm_per_rad"]
    c = 2.0 * v["damping_ratio"] * math.sqrt(k * j_eff)
    return _with_coupling(spec, Coupling(side=side, rotor_inertia=rotor, stiffness=k, damping=c))


def _apply_backlash(spec, v, o):
    side = o["side"]
    spec, rotor = _split_rotor(spec, side, 0.5)
    return _with_coupling(spec, Coupling(side=side, rotor_inertia=rotor, dead_band=v["dead_band_rad"],
                                         damping=1e-4))


def _apply_drag(spec, v, o):
    return replace(spec, mods=replace(spec.mods, slip_damping=spec.mods.slip_damping + v["drag_Nms_per_rad"]))


def _apply_lag(spec, v, o):
    return replace(spec, engage_delay_s=v["delay_s"],
                   mods=replace(spec.mods, clutch_ramp_s=v["ramp_s"]))


def _apply_bearing(spec, v, o):
    member = _side_member(spec.layout, o["member"])
    fl = dict(spec.mods.frictionloss)
    fl[member] = fl.get(member, 0.0) + v["torque_Nm"]
    return replace(spec, mods=replace(spec.mods, frictionloss=tuple(fl.items())))


def _apply_inertia(spec, v, o):
    names = _member_inertia_params(spec.layout, o["member"])
    return replace(spec, params=spec.params.replace(**{n: spec.params[n] * v["factor"] for n in names}))


def _apply_load_viscous(spec, v, o):
    return replace(spec, mods=replace(spec.mods, load_viscous=spec.mods.load_viscous + v["c_Nms_per_rad"]))


def _apply_jump(spec, v, o):
    return replace(spec, impulsive_interval_s=v["event_interval_s"])


def _no_physics(spec, v, o):
    return spec


def _registry() -> dict[str, Effect]:
    P = EffectParam
    side = {"side": ("input", "output")}
    effects = [
        Effect("velocity_jump", "impulsive topology change: the on-coming clutch stops its ring within a short "
               "event interval instead of slipping at its nominal capacity",
               (P("event_interval_s", "s", 0.01, 0.002, 0.08, "time in which the ring is stopped", log=True,
                  grid=(0.06, 0.02, 0.005)),),
               apply=_apply_jump),
        Effect("shaft_compliance", "torsional stiffness and damping between a motor's rotor (with its own share of "
               "the inertia, the encoder and the torque on it) and the sun shaft or the carrier",
               (P("stiffness_Nm_per_rad", "N m/rad", 50.0, 0.5, 500.0, "shaft torsional stiffness", log=True,
                  grid=(500.0, 100.0, 20.0)),
                P("damping_ratio", "1", 0.05, 0.005, 1.0, "shaft damping as a fraction of critical", log=True,
                  grid=(0.05, 0.3)),
                P("rotor_fraction", "1", 0.5, 0.1, 0.9, "share of the member's inertia on the rotor")),
               options=side, apply=_apply_compliance),
        Effect("backlash", "a dead band (free play) in the coupling between a motor and its member",
               (P("dead_band_rad", "rad", 0.005, 1e-4, 0.1, "total free play", log=True,
                  grid=(3e-4, 2e-3, 0.01, 0.05)),),
               options=side, apply=_apply_backlash),
        Effect("clutch_drag", "viscous drag torque of an open (or slipping) ring clutch, proportional to its slip speed",
               (P("drag_Nms_per_rad", "N m s/rad", 0.01, 1e-4, 0.1, "drag coefficient per clutch", log=True,
                  grid=(0.002, 0.01, 0.05)),),
               apply=_apply_drag),
        Effect("clutch_lag", "the on-coming clutch's capacity arrives late and/or rises with a first-order lag",
               (P("delay_s", "s", 0.02, 0.0, 0.15, "dead time from command to first torque", grid=(0.001, 0.005, 0.02)),
                P("ramp_s", "s", 0.02, 0.0, 0.15, "time constant of the capacity's rise", grid=(0.0, 0.02))),
               apply=_apply_lag),
        Effect("bearing_friction", "Coulomb (dry) friction in the sun or carrier bearing",
               (P("torque_Nm", "N m", 0.05, 1e-3, 0.5, "friction torque", log=True, grid=(0.01, 0.05, 0.2)),),
               options={"member": ("input", "output")}, apply=_apply_bearing),
        Effect("inertia_error", "a member's inertia differs from its nominal value",
               (P("factor", "1", 1.2, 0.5, 2.0, "actual over nominal inertia", grid=(0.85, 0.93, 1.08, 1.2, 1.5)),),
               options={"member": ()}, apply=_apply_inertia),
        Effect("load_viscous", "the load torque grows with output speed (viscous part of the load)",
               (P("c_Nms_per_rad", "N m s/rad", 0.02, 1e-3, 0.3, "load torque per output speed", log=True,
                  grid=(0.002, 0.01, 0.05)),),
               apply=_apply_load_viscous),
        Effect("sensor_delay", "a speed channel lags the true speed by a fixed time",
               (P("delay_s", "s", 0.005, 0.0, 0.05, "extra latency of the channel", grid=(0.001, 0.004, 0.015)),),
               options={"channel": ("input_speed_rpm", "output_speed_rpm")}, apply=_no_physics,
               output_only=True),
    ]
    return {e.id: e for e in effects}


EFFECTS: Mapping[str, Effect] = MappingProxyType(_registry())


def option_values(effect: Effect, option: str, layout) -> tuple[str, ...]:
    allowed = effect.options[option]
    return allowed if allowed else layout.member_names


def variants(effect: Effect, layout) -> list[dict[str, str]]:
    """Every combination of an effect's options (a candidate each in a diagnosis)."""
    combos: list[dict[str, str]] = [{}]
    for opt in effect.options:
        combos = [dict(c, **{opt: v}) for c in combos for v in option_values(effect, opt, layout)]
    return combos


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
    """The run spec with every effect's physics added (output-only effects are left to
    :func:`measure`)."""
    for inst in effects:
        spec = EFFECTS[inst.id].apply(spec, inst.values, inst.options)
    return spec


@dataclass(frozen=True)
class Measured:
    """What a rig's sensors would read, noise-free, on the twin's own time grid."""

    t_s: np.ndarray
    channels: Mapping[str, np.ndarray]


def measure(result, effects: Sequence[EffectInstance] = ()) -> Measured:
    """Encoder speeds of the drive and load motors (rpm) and the drive motor torque (N m), with
    output-only effects (sensor delay) applied."""
    t = result.t
    torque = np.append(result.motor_torque, result.motor_torque[-1])
    ch = {"input_speed_rpm": rpm_from_rad_s(result.drive_speed),
          "output_speed_rpm": rpm_from_rad_s(result.load_speed),
          "input_torque_Nm": torque}
    for inst in effects:
        if inst.id == "sensor_delay":
            name = inst.options["channel"]
            ch[name] = np.interp(t - inst.values["delay_s"], t, ch[name])
    return Measured(t, MappingProxyType(ch))


def markdown_table(layout) -> str:
    """The library as a Markdown table (``twin effects``)."""
    lines = ["| id | physics | options | parameters (unit, bounds, default) | built as |", "|---|---|---|---|---|"]
    built = {"velocity_jump": "lock with time constant interval/6, closed at once",
             "shaft_compliance": "rotor body + hinge, tendon stiffness/damping", "backlash": "rotor body + hinge, tendon limits",
             "clutch_drag": "slip-tendon damping", "clutch_lag": "delayed engagement, actuator filter dynamics",
             "bearing_friction": "joint frictionloss", "inertia_error": "parameters", "load_viscous": "load actuator bias",
             "sensor_delay": "measured channel delayed"}
    for e in EFFECTS.values():
        opts = "; ".join(f"{k}: {', '.join(option_values(e, k, layout))}" for k in e.options) or "-"
        ps = "; ".join(f"{p.name} ({p.unit}, {p.lower:g}..{p.upper:g}, {p.default:g})" for p in e.params)
        lines.append(f"| `{e.id}` | {e.description} | {opts} | {ps} | {built.get(e.id, '')} |")
    return "\n".join(lines)
