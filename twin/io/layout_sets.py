"""The gear sets, couplings and clutches of a layout file, read and checked.

``[[pgs]]`` holds simple planetary sets; ``[[sets]]`` any set type (``type = "simple" |
"double_pinion" | "ravigneaux" | "gear_pair" | "fixed_ratio"``); ``[[couplings]]`` bare rows.
A set gives its pitch radii as parameter names (``r_s = "r_s1"``) or its tooth counts
(``z_s = "z_s1"``) with ``module = "<parameter>"``: the radius is then the derived parameter
``r_s_<set> = module * z_s / 2``. A gear pair given by tooth counts alone couples the teeth
(the module cancels from its row).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping

from twin.errors import TwinInputError, near_miss
from twin.io.config import require
from twin.model.couplings import Coef, Coupling, Term, parse_coef
from twin.model.layout import CLUTCH_KIND_ALIASES, CLUTCH_KINDS, ENGAGEMENTS, Clutch, Parameter
from twin.model.sets import (
    SET_TYPES,
    CouplingSet,
    DoublePinionSet,
    FixedRatio,
    GearPair,
    PlanetarySet,
    RavigneauxSet,
)


@dataclass(frozen=True)
class _Spec:
    cls: type
    members: tuple[str, ...]
    planets: tuple[str, ...]
    radii: tuple[str, ...]
    params: tuple[str, ...]


_SPECS = {
    "simple": _Spec(PlanetarySet, ("sun", "carrier", "ring"), ("planet",), ("r_s", "r_p", "r_r"), ("I_p", "m_p")),
    "double_pinion": _Spec(DoublePinionSet, ("sun", "carrier", "ring"), ("inner", "outer"),
                           ("r_s", "r_pi", "r_po", "r_r"), ("I_pi", "m_pi", "I_po", "m_po")),
    "ravigneaux": _Spec(RavigneauxSet, ("sun_small", "sun_large", "carrier", "ring"), ("short", "long"),
                        ("r_s1", "r_s2", "r_ps", "r_pl", "r_r"), ("I_ps", "m_ps", "I_pl", "m_pl")),
    "gear_pair": _Spec(GearPair, ("a", "b"), (), ("r_a", "r_b"), ()),
    "fixed_ratio": _Spec(FixedRatio, ("a", "b"), (), (), ("ratio",)),
}


def derived_radii(raw: Mapping, parameters: Mapping[str, Parameter], where: str) -> dict[str, Coef]:
    """The radii that sets give as tooth counts: ``r_X_<set> = module * z_X / 2`` (checked later)."""
    derived = {}
    for key, entries in (("pgs", raw.get("pgs", [])), ("sets", raw.get("sets", []))):
        if not isinstance(entries, list):
            raise TwinInputError(where, key, f"expected an array of tables [[{key}]]")
        for i, entry in enumerate(entries):
            if not isinstance(entry, dict):
                raise TwinInputError(where, f"{key}[{i}]", "expected a table")
            kind = entry.get("type", "simple")
            spec = _SPECS.get(kind) if isinstance(kind, str) else None
            if spec is None or "module" not in entry:
                continue
            module = entry["module"]
            if not isinstance(module, str) or module not in parameters:
                raise TwinInputError(where, f"{key}[{i}].module", f"unknown parameter {module!r}"
                                     f"{near_miss(str(module), parameters)}; expected a parameter name")
            if parameters[module].unit != "m":
                raise TwinInputError(where, f"{key}[{i}].module", f"expected a parameter in m for the module, "
                                     f"'{module}' is in {parameters[module].unit}")
            for r in spec.radii:
                z = entry.get("z" + r[1:])
                if isinstance(z, str) and z in parameters:
                    derived[f"{r}_{entry.get('name', i)}"] = Coef(0.5, (module, z))
    return derived


def read_sets(raw: Mapping, where: str, param_ref: Callable, member_ref: Callable,
              known: Mapping[str, object]) -> list:
    """Every ``[[pgs]]``, ``[[sets]]`` and ``[[couplings]]`` entry as a set object, in that order."""
    out = []
    for key, default in (("pgs", "simple"), ("sets", None)):
        for i, entry in enumerate(raw.get(key, [])):
            ctx = f"{key}[{i}]"
            kind = entry.get("type", default)
            if not isinstance(kind, str) or kind not in SET_TYPES:
                raise TwinInputError(where, f"{ctx}.type", f"expected one of {', '.join(SET_TYPES)}, got {kind!r}")
            if key == "pgs" and kind != "simple":
                raise TwinInputError(where, f"{ctx}.type", "expected 'simple' in [[pgs]] (other set types go in [[sets]])")
            out.append(_read_set(entry, kind, ctx, where, param_ref, member_ref, known))
    for i, entry in enumerate(raw.get("couplings", [])):
        ctx = f"couplings[{i}]"
        name = require(entry, "name", where, str, f"a name for {ctx}")
        terms = require(entry, "terms", where, dict, f"a table member = coefficient for {ctx}, e.g. "
                        "{ sun = \"r_a\", ring = \"-r_b\" }")
        if not terms:
            raise TwinInputError(where, f"{ctx}.terms", "expected at least one member = coefficient")
        parsed = []
        for member, text in terms.items():
            try:
                member_ref({member: member}, member, f"{ctx}.terms")
                coef = parse_coef(text)
                for f in coef.factors:
                    param_ref({member: f}, member, f"{ctx}.terms")
            except ValueError as exc:
                raise TwinInputError(where, f"{ctx}.terms.{member}", str(exc)) from None
            parsed.append(Term(member, coef))
        eq = " + ".join(f"({t.coef.symbol()}) w_{t.coord}" for t in parsed) + " = 0"
        out.append(CouplingSet(name, Coupling(name, tuple(parsed), f"{name}: a linear coupling (layout [[couplings]]):", eq)))
    names = [s.name for s in out]
    for n in names:
        if names.count(n) > 1:
            raise TwinInputError(where, "sets", f"expected unique set names, '{n}' is used twice")
    return out


def _read_set(entry, kind, ctx, where, param_ref, member_ref, known):
    spec = _SPECS[kind]
    name = require(entry, "name", where, str, f"a name for {ctx}")
    allowed = {"type", "name", "module", "n_planets", "r_c", *spec.members, *spec.planets, *spec.radii,
               *("z" + r[1:] for r in spec.radii), *spec.params}
    for k in entry:
        if k not in allowed:
            raise TwinInputError(where, f"{ctx}.{k}", f"unknown key{near_miss(k, allowed)} for a {kind} set; "
                                 f"expected {', '.join(sorted(allowed))}")
    args = {"name": name}
    for m in spec.members:
        args[m] = member_ref(entry, m, ctx)
        twice = [r for r in spec.members if r in args and r != m and args[r] == args[m]]
        if twice:
            raise TwinInputError(where, f"{ctx}.{m}", f"expected a member other than the {twice[0]}'s "
                                 f"('{args[m]}'): one member in two roles locks the set solid")
    for p in spec.planets:
        planet = require(entry, p, where, str, f"a planet name in {ctx}")
        if planet in known:
            raise TwinInputError(where, f"{ctx}.{p}", f"expected a new name for the planets, '{planet}' is taken")
        known[planet] = ctx
        args[p] = planet
    for r in spec.radii:
        z = "z" + r[1:]
        if r in entry and z in entry:
            raise TwinInputError(where, f"{ctx}.{z}", f"expected {r} or {z}, not both")
        if z in entry:
            param_ref(entry, z, ctx)
            if "module" in entry:
                args[r] = f"{r}_{name}"
            elif spec.planets:
                raise TwinInputError(where, f"{ctx}.module", f"expected a module parameter (m) with tooth counts: "
                                     f"the planets' centres are module * (z_s + z_p) / 2")
            else:
                args[r] = entry[z]
        else:
            args[r] = param_ref(entry, r, ctx)
    for p in spec.params:
        args[p] = param_ref(entry, p, ctx)
    if spec.planets:
        args["n_planets"] = param_ref(entry, "n_planets", ctx) if "n_planets" in entry else "n_planets"
        try:
            param_ref({"n_planets": args["n_planets"]}, "n_planets", ctx)
        except TwinInputError as exc:
            if "unknown parameter" not in str(exc):
                raise
            raise TwinInputError(where, f"{ctx}.n_planets", "expected a planet count: a parameter named by the set's "
                                 "n_planets, or the layout's parameters.n_planets") from None
    if kind == "simple":
        args["r_c"] = str(entry.get("r_c", f"r_c_{name}"))
    return spec.cls(**args)


_CLUTCH_KEYS = ("kind", "member", "other", "capacity", "engagement", "slip_window")


def read_clutches(raw: Mapping, where: str, param_ref: Callable, member_ref: Callable,
                  parameters: Mapping[str, Parameter]) -> list[Clutch]:
    clutches = []
    for cname, entry in raw.get("clutches", {}).items():
        ctx = f"clutches.{cname}"
        if not isinstance(entry, dict):
            raise TwinInputError(where, ctx, "expected a table")
        for k in entry:
            if k not in _CLUTCH_KEYS:
                raise TwinInputError(where, f"{ctx}.{k}", f"unknown key{near_miss(k, _CLUTCH_KEYS)}; expected "
                                     f"{', '.join(_CLUTCH_KEYS)} (top-level keys such as gears = \"all\" go before "
                                     "the first table)")
        kind = require(entry, "kind", where, str, f"one of {', '.join(CLUTCH_KINDS)}")
        kind = CLUTCH_KIND_ALIASES.get(kind, kind)
        if kind not in CLUTCH_KINDS:
            raise TwinInputError(where, f"{ctx}.kind", f"expected one of {', '.join(CLUTCH_KINDS)} ('coupling' reads as "
                                 f"'clutch'), got '{kind}'")
        member = member_ref(entry, "member", ctx)
        other = None
        if kind == "clutch":
            if "other" not in entry:
                raise TwinInputError(where, f"{ctx}.other", "missing; a clutch ties its member to another: expected "
                                     "the other member's name (or kind = 'brake' to ground it)")
            other = member_ref(entry, "other", ctx)
            if other == member:
                raise TwinInputError(where, f"{ctx}.other", f"expected a member other than '{member}'")
        elif "other" in entry:
            raise TwinInputError(where, f"{ctx}.other", "a brake grounds its member; expected no 'other' (or kind = "
                                 "'clutch')")
        engagement = entry.get("engagement", "friction")
        if engagement not in ENGAGEMENTS:
            raise TwinInputError(where, f"{ctx}.engagement", f"expected one of {', '.join(ENGAGEMENTS)}, got {engagement!r}")
        window = None
        if engagement == "dog":
            if "slip_window" not in entry:
                raise TwinInputError(where, f"{ctx}.slip_window", "missing; a dog clutch engages only below a slip "
                                     "speed: expected a parameter name (in rad/s or rpm)")
            window = param_ref(entry, "slip_window", ctx)
            if parameters[window].unit != "rad/s":
                raise TwinInputError(where, f"{ctx}.slip_window", f"expected a parameter in rad/s or rpm, "
                                     f"'{window}' is in {parameters[window].unit}")
        elif "slip_window" in entry:
            raise TwinInputError(where, f"{ctx}.slip_window", f"only a dog clutch has a slip window; expected none for "
                                 f"engagement = '{engagement}'")
        clutches.append(Clutch(cname, kind, member, param_ref(entry, "capacity", ctx), other, engagement, window))
    return clutches
