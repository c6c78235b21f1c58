"""Transmission layouts as data: members, planetary sets, clutches, gears and parameters.

A layout file (``models/<name>/layout.toml``) declares the topology and the nominal parameters of
one transmission. Everything else (the MJCF model, the reduced analytic model) is built from a
:class:`Layout` and a resolved parameter set, so no layout's numbers live in the code.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Mapping

from twin.errors import TwinInputError, near_miss

MODELS_DIR = Path(__file__).resolve().parent.parent / "models"

# r_r = r_s + 2 r_p must hold for a planet to fit between sun and ring. Table 5 is printed to
# 0.1 mm and misses it by 0.1 mm in both sets, so the check allows rounding of the printed
# digits but not a real geometric inconsistency.
RADIUS_TOLERANCE_M = 5e-4
# MuJoCo's compiler refuses moving bodies with mass or inertia below mjMINVAL (1e-15)
MIN_MASS_OR_INERTIA = 1e-12

# What each parameter unit admits. Lengths, masses and inertias must be positive; damping and
# torque capacities may be zero (a frictionless bearing, a clutch that cannot slip-engage).
_POSITIVE_UNITS = {"m", "kg", "kg m^2"}
_NONNEGATIVE_UNITS = {"N m s/rad", "N m"}
_COUNT_UNITS = {"1"}

CLUTCH_KINDS = ("brake", "coupling")


@dataclass(frozen=True)
class Gear:
    """A gear rigidly attached to a member, with its own inertia parameter."""

    name: str
    inertia: str
    radius: str


@dataclass(frozen=True)
class Member:
    """A rotating member on one hinge about the common axis (sun shaft, carrier, ring)."""

    name: str
    gears: tuple[Gear, ...]
    damping: str | None = None


@dataclass(frozen=True)
class PlanetarySet:
    """A simple planetary gear set: names of its members and of its parameters."""

    name: str
    sun: str
    carrier: str
    ring: str
    planet: str
    r_s: str
    r_p: str
    r_r: str
    I_p: str
    m_p: str
    r_c: str  # name under which the derived planet-centre radius r_s + r_p is reported

    def planet_names(self, n_planets: int) -> tuple[str, ...]:
        return tuple(f"{self.planet}_{j}" for j in range(1, n_planets + 1))


@dataclass(frozen=True)
class Clutch:
    """A clutch: a ``brake`` grounds ``member``; a ``coupling`` ties ``member`` to ``other``."""

    name: str
    kind: str
    member: str
    capacity: str
    other: str | None = None

    def direction(self) -> dict[str, float]:
        """The slip coordinate as a combination of member angles (its lock holds it constant)."""
        if self.kind == "brake":
            return {self.member: 1.0}
        return {self.member: 1.0, self.other: -1.0}


@dataclass(frozen=True)
class Parameter:
    name: str
    value: float
    unit: str
    source: str


@dataclass(frozen=True)
class ControllerDefaults:
    """The rig's speed controller as the layout declares it (a scenario may override it)."""

    kp: float
    ki: float
    kd: float
    torque_limit_Nm: float
    source: str


@dataclass(frozen=True)
class Layout:
    name: str
    description: str
    input: str
    output: str
    members: tuple[Member, ...]
    pgs: tuple[PlanetarySet, ...]
    clutches: tuple[Clutch, ...]
    gears: Mapping[str, tuple[str, ...]]
    parameters: Mapping[str, Parameter]
    controller: ControllerDefaults
    path: Path = field(compare=False)

    @property
    def member_names(self) -> tuple[str, ...]:
        return tuple(m.name for m in self.members)

    def clutch(self, name: str) -> Clutch:
        for c in self.clutches:
            if c.name == name:
                return c
        raise KeyError(name)

    def nominal(self) -> "Params":
        return Params({k: p.value for k, p in self.parameters.items()})


class Params(Mapping[str, float]):
    """A frozen, resolved parameter set (SI units, the paper's notation)."""

    def __init__(self, values: Mapping[str, float]):
        self._values = MappingProxyType(dict(values))

    def __getitem__(self, key: str) -> float:
        return self._values[key]

    def __iter__(self):
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def __repr__(self) -> str:
        return f"Params({dict(self._values)!r})"

    def n_planets(self) -> int:
        return int(self._values["n_planets"])

    def replace(self, **changes: float) -> "Params":
        values = dict(self._values)
        values.update(changes)
        return Params(values)


def _require(table: Mapping, key: str, where: str, kind: type | tuple, expected: str):
    if key not in table:
        raise TwinInputError(where, key, f"missing; expected {expected}")
    value = table[key]
    if not isinstance(value, kind) or isinstance(value, bool) and kind is not bool:
        raise TwinInputError(where, key, f"expected {expected}, got {value!r}")
    return value


def load_layout(name_or_path: str | Path) -> Layout:
    """Load ``models/<name>/layout.toml`` (or a path to a layout file) and check it."""
    path = Path(name_or_path)
    if not path.suffix:
        path = MODELS_DIR / str(name_or_path) / "layout.toml"
    where = str(path)
    try:
        with open(path, "rb") as fh:
            raw = tomllib.load(fh)
    except FileNotFoundError:
        raise TwinInputError(where, "model", "no such layout file; expected models/<name>/layout.toml") from None
    except tomllib.TOMLDecodeError as exc:
        raise TwinInputError(where, "syntax", f"invalid TOML ({exc})") from None
    except UnicodeDecodeError:
        raise TwinInputError(where, "model", "not UTF-8 text; expected a layout TOML file") from None
    except (OSError, ValueError) as exc:   # a folder, no permission, a NUL in the name
        raise TwinInputError(where, "model", f"cannot read the layout file ({type(exc).__name__}); expected "
                             "models/<name>/layout.toml") from None

    parameters = {}
    for pname, entry in _require(raw, "parameters", where, dict, "a [parameters] table").items():
        f = f"parameters.{pname}"
        value = _require(entry, "value", where, (int, float), f"a number for {f}")
        unit = _require(entry, "unit", where, str, f"a unit string for {f}")
        source = _require(entry, "source", where, str, f"a source for {f}")
        parameters[pname] = Parameter(pname, float(value), unit, source)

    def param_ref(table, key, ctx):
        ref = _require(table, key, where, str, f"a parameter name in {ctx}")
        if ref not in parameters:
            raise TwinInputError(where, f"{ctx}.{key}", f"unknown parameter '{ref}'{near_miss(ref, parameters)}")
        return ref

    members = []
    for mname, entry in _require(raw, "members", where, dict, "a [members] table").items():
        gears = tuple(
            Gear(_require(g, "name", where, str, "a gear name"), param_ref(g, "inertia", f"members.{mname}"),
                 param_ref(g, "radius", f"members.{mname}"))
            for g in _require(entry, "gears", where, list, f"a list of gears for members.{mname}")
        )
        damping = param_ref(entry, "damping", f"members.{mname}") if "damping" in entry else None
        members.append(Member(mname, gears, damping))
    member_names = {m.name for m in members}

    def member_ref(table, key, ctx):
        ref = _require(table, key, where, str, f"a member name in {ctx}")
        if ref not in member_names:
            raise TwinInputError(where, f"{ctx}.{key}", f"unknown member '{ref}'{near_miss(ref, member_names)}")
        return ref

    pgs = []
    for i, entry in enumerate(raw.get("pgs", [])):
        ctx = f"pgs[{i}]"
        pgs.append(PlanetarySet(
            name=_require(entry, "name", where, str, "a name"),
            sun=member_ref(entry, "sun", ctx), carrier=member_ref(entry, "carrier", ctx),
            ring=member_ref(entry, "ring", ctx), planet=_require(entry, "planet", where, str, "a planet name"),
            **{k: param_ref(entry, k, ctx) for k in ("r_s", "r_p", "r_r", "I_p", "m_p")},
            r_c=str(entry.get("r_c", f"r_c_{entry.get('name')}")),
        ))
    if "n_planets" not in parameters and pgs:
        raise TwinInputError(where, "parameters.n_planets", "missing; expected the planet count per set")

    clutches = []
    for cname, entry in raw.get("clutches", {}).items():
        ctx = f"clutches.{cname}"
        kind = _require(entry, "kind", where, str, f"one of {CLUTCH_KINDS}")
        if kind not in CLUTCH_KINDS:
            raise TwinInputError(where, f"{ctx}.kind", f"expected one of {CLUTCH_KINDS}, got '{kind}'")
        other = member_ref(entry, "other", ctx) if kind == "coupling" else None
        clutches.append(Clutch(cname, kind, member_ref(entry, "member", ctx), param_ref(entry, "capacity", ctx), other))
    clutch_names = {c.name for c in clutches}

    gears = {}
    for gname, entry in _require(raw, "gears", where, dict, "a [gears] table").items():
        closed = tuple(_require(entry, "closed", where, list, f"a list of clutches for gears.{gname}"))
        for c in closed:
            if c not in clutch_names:
                raise TwinInputError(where, f"gears.{gname}.closed", f"unknown clutch '{c}'{near_miss(c, clutch_names)}")
        gears[gname] = closed

    ctl = _require(raw, "controller", where, dict, "a [controller] table")
    controller = ControllerDefaults(
        kp=float(_require(ctl, "kp", where, (int, float), "a number")),
        ki=float(_require(ctl, "ki", where, (int, float), "a number")),
        kd=float(_require(ctl, "kd", where, (int, float), "a number")),
        torque_limit_Nm=float(_require(ctl, "torque_limit_Nm", where, (int, float), "a number")),
        source=str(ctl.get("source", "")),
    )

    layout = Layout(
        name=_require(raw, "name", where, str, "a name"),
        description=str(raw.get("description", "")),
        input=member_ref(raw, "input", "layout"), output=member_ref(raw, "output", "layout"),
        members=tuple(members), pgs=tuple(pgs), clutches=tuple(clutches),
        gears=MappingProxyType(gears), parameters=MappingProxyType(parameters),
        controller=controller, path=path,
    )
    check_params(layout, layout.nominal(), where)
    return layout


def check_params(layout: Layout, params: Mapping[str, float], where: str) -> None:
    """Raise :class:`TwinInputError` unless every parameter is admissible for its unit and the
    planetary geometry closes (r_r = r_s + 2 r_p within :data:`RADIUS_TOLERANCE_M`)."""
    for name, p in layout.parameters.items():
        value = params[name]
        field_name = f"params.{name}"
        if not math.isfinite(value):
            raise TwinInputError(where, field_name, f"expected a finite number, got {value}")
        if p.unit in _POSITIVE_UNITS and not value > 0:
            raise TwinInputError(where, field_name, f"expected a positive value in {p.unit}, got {value}")
        if p.unit in ("kg", "kg m^2") and value < MIN_MASS_OR_INERTIA:
            raise TwinInputError(where, field_name, f"expected at least {MIN_MASS_OR_INERTIA:g} {p.unit} (MuJoCo "
                                 f"refuses lighter moving bodies), got {value}")
        if p.unit in _NONNEGATIVE_UNITS and not value >= 0:
            raise TwinInputError(where, field_name, f"expected a value >= 0 in {p.unit}, got {value}")
        if p.unit in _COUNT_UNITS and not (value >= 1 and float(value).is_integer()):
            raise TwinInputError(where, field_name, f"expected a whole number >= 1, got {value}")
    for s in layout.pgs:
        r_s, r_p, r_r = params[s.r_s], params[s.r_p], params[s.r_r]
        n = params["n_planets"]
        if n >= 2 and (r_s + r_p) * math.sin(math.pi / n) <= r_p:
            n_max = max(1, math.ceil(math.pi / math.asin(r_p / (r_s + r_p))) - 1)   # sin(pi/k) > r_p/(r_s+r_p)
            raise TwinInputError(where, "params.n_planets", f"expected at most {n_max} planets of {s.r_p} = {r_p:g} m "
                                 f"around {s.r_s} = {r_s:g} m in {s.name} (more would overlap), got {n:g}")
        miss = r_r - (r_s + 2 * r_p)
        if abs(miss) > RADIUS_TOLERANCE_M:
            raise TwinInputError(
                where, f"params.{s.r_r}",
                f"expected {s.r_r} = {s.r_s} + 2 {s.r_p} = {r_s + 2 * r_p:.6g} m within "
                f"{RADIUS_TOLERANCE_M * 1e3:g} mm, got {r_r:.6g} m (planets of {s.name} would not fit)")


def resolve_params(layout: Layout, overrides: Mapping[str, object], where: str) -> Params:
    """Nominal parameters with ``overrides`` applied, each checked by name, type and value."""
    values = {k: p.value for k, p in layout.parameters.items()}
    for key, value in overrides.items():
        if key not in values:
            raise TwinInputError(where, f"params.{key}", f"unknown parameter{near_miss(key, values)}; "
                                 f"expected one of {', '.join(values)}")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise TwinInputError(where, f"params.{key}", f"expected a number in {layout.parameters[key].unit}, got {value!r}")
        values[key] = float(value)
    params = Params(values)
    check_params(layout, params, where)
    return params
