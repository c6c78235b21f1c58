"""What a sweep varies: ``--vary NAME=LO:HI:N`` over a scenario's fields, named by dotted names,
and the design of the runs (full factorial, or a Latin hypercube).

The names (docs/fleet.md, "What a sweep varies"):

- ``load.torque_Nm``; ``controller.set_speed_rpm``, ``.kp``, ``.ki``, ``.torque_limit_Nm``;
  ``clutch.static_ratio``, ``.friction_rise``, ``.friction_rise_speed_rad_s``: the scenario's keys;
- ``params.NAME``: a parameter of the scenario's model (``twin params SCENARIO`` lists them);
- ``capacity.CLUTCH``: the torque capacity of a clutch of the model (its capacity parameter);
- ``shifts[I].KEY`` (shift I, from 0, in the file's order) or ``shifts.KEY`` (every shift), KEY one
  of ``t_s``, ``off_ramp_s``, ``on_ramp_s``, ``torque_intervention_Nm``, ``intervention_start_s``,
  ``intervention_end_s``, ``set_speed_rpm``: the shift's timing, its ramps and its motor-torque
  intervention.

A value is written into the scenario's table as the file would hold it, and the scenario is then
checked as a file is (:func:`twin.io.scenario.parse_scenario`), every point of the design before
any run: a point the scenario refuses (an intervention without its times, a ramp on an ideal
clutch) is one line naming the point and the field.
"""

from __future__ import annotations

import copy
import itertools
import math
import re
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from twin.errors import TwinInputError, near_miss
from twin.io.scenario import Scenario, parse_scenario

WHERE = "twin sweep"
MAX_RUNS = 100_000
TABLE_KEYS: dict[str, dict[str, str]] = {
    "load": {"torque_Nm": "the load torque in N m"},
    "controller": {"set_speed_rpm": "the set speed in rpm", "kp": "a gain in N m s/rad", "ki": "a gain in N m/rad",
                   "torque_limit_Nm": "the drive's torque limit in N m"},
    "clutch": {"static_ratio": "static over kinetic capacity", "friction_rise": "the slipping torque's rise",
               "friction_rise_speed_rad_s": "the rise's slip speed in rad/s"},
}
SHIFT_KEYS = ("t_s", "off_ramp_s", "on_ramp_s", "torque_intervention_Nm", "intervention_start_s",
              "intervention_end_s", "set_speed_rpm")
PREFIXES = (*TABLE_KEYS, "params", "capacity", "shifts")
_NAME = re.compile(r"^(?P<table>[A-Za-z_]+)(?:\[(?P<index>[0-9]+)\])?\.(?P<key>[A-Za-z0-9_]+)$")
_FORMAT = "NAME=LO:HI:N (e.g. load.torque_Nm=1.5:3:4)"


@dataclass(frozen=True)
class Vary:
    """One varied field: its dotted name and range; ``n`` values from ``lo`` to ``hi`` (None with
    a Latin hypercube, whose sample count is the design's)."""

    name: str
    lo: float
    hi: float
    n: int | None = None


def _number(text: str, arg: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise TwinInputError(WHERE, f"--vary {arg}", f"{what} {text!r} is not a number; expected {_FORMAT}") from None
    if not math.isfinite(value):
        raise TwinInputError(WHERE, f"--vary {arg}", f"{what} {text!r} is not finite; expected {_FORMAT}")
    return value


def parse_vary(text: str, *, lhs: bool = False) -> Vary:
    """``NAME=LO:HI:N`` (``NAME=LO:HI`` with a Latin hypercube); the name's syntax only (its
    meaning is checked against the scenario by :func:`targets`)."""
    name, eq, spec = text.partition("=")
    name = name.strip()
    parts = spec.split(":")
    if not eq or not name:
        raise TwinInputError(WHERE, f"--vary {text}", f"expected {_FORMAT}")
    if not _NAME.match(name):
        raise TwinInputError(WHERE, f"--vary {text}", "expected a dotted name such as load.torque_Nm, "
                             "params.NAME, capacity.CLUTCH or shifts[0].on_ramp_s")
    if lhs:
        if len(parts) != 2:
            raise TwinInputError(WHERE, f"--vary {text}", "expected NAME=LO:HI with --lhs (the number of runs is "
                                 "--lhs N)")
        n = None
    else:
        if len(parts) != 3:
            raise TwinInputError(WHERE, f"--vary {text}", f"expected {_FORMAT} (or --lhs N with NAME=LO:HI)")
        t = parts[2].strip()
        if not re.fullmatch(r"[0-9]{1,6}", t) or not 1 <= int(t) <= MAX_RUNS:
            raise TwinInputError(WHERE, f"--vary {text}", f"expected N a whole number of values from 1 to {MAX_RUNS}, "
                                 f"got {t!r}")
        n = int(t)
    lo, hi = _number(parts[0].strip(), text, "LO"), _number(parts[1].strip(), text, "HI")
    if (lo != hi or n != 1) and not lo < hi:
        raise TwinInputError(WHERE, f"--vary {text}", f"expected LO < HI (or LO = HI with N = 1), got {lo:g} and "
                             f"{hi:g}")
    if n == 1 and lo != hi:
        raise TwinInputError(WHERE, f"--vary {text}", f"expected LO = HI with N = 1, got {lo:g} and {hi:g}")
    return Vary(name, lo, hi, n)


# ----- the names against a scenario ----------------------------------------------------------------
Path_ = tuple[Any, ...]   # keys into the scenario's TOML tables


def targets(varies: Sequence[Vary], raw: Mapping, scenario: Scenario) -> dict[str, tuple[Path_, ...]]:
    """Each varied name's places in the scenario's tables (``shifts.KEY``: one per shift); a name
    that means nothing for this scenario, or two names for one place, raise TwinInputError."""
    layout = scenario.layout
    out: dict[str, tuple[Path_, ...]] = {}
    seen: dict[Path_, str] = {}
    for v in varies:
        m = _NAME.match(v.name)
        table, index, key = m["table"], m["index"], m["key"]
        field = f"--vary {v.name}"
        if table not in PREFIXES:
            raise TwinInputError(WHERE, field, f"unknown table '{table}'{near_miss(table, PREFIXES)}; expected one "
                                 f"of {', '.join(PREFIXES)}")
        if index is not None and table != "shifts":
            raise TwinInputError(WHERE, field, f"expected an index only on shifts (shifts[0].KEY), not on {table}")
        if table in TABLE_KEYS:
            keys = TABLE_KEYS[table]
            if key not in keys:
                raise TwinInputError(WHERE, field, f"unknown key '{key}'{near_miss(key, keys)}; expected one of "
                                     f"{', '.join(f'{table}.{k}' for k in keys)}")
            paths: tuple[Path_, ...] = ((table, key),)
        elif table == "params":
            if key not in layout.parameters:
                raise TwinInputError(WHERE, field, f"model '{layout.name}' has no parameter '{key}'"
                                     f"{near_miss(key, layout.parameters)}; expected one of its parameters "
                                     "(twin params SCENARIO lists them)")
            for c in layout.clutches:   # a clutch's capacity, by its parameter's name
                why = capacity_unused(scenario, raw, c.name) if c.capacity == key else None
                if why:
                    raise TwinInputError(WHERE, field, f"the run does not use {key} ({c.name}'s capacity): {why}; "
                                         "expected a parameter the scenario uses")
            paths = (("params", key),)
        elif table == "capacity":
            names = [c.name for c in layout.clutches]
            if key not in names:
                raise TwinInputError(WHERE, field, f"model '{layout.name}' has no clutch '{key}'{near_miss(key, names)}; "
                                     f"expected one of {', '.join(names)}")
            why = capacity_unused(scenario, raw, key)
            if why:
                raise TwinInputError(WHERE, field, f"the run does not use {key}'s capacity: {why}; expected a clutch "
                                     "whose capacity the scenario uses")
            paths = (("params", layout.clutch(key).capacity),)
        else:
            shifts = raw.get("shifts", [])
            if key not in SHIFT_KEYS:
                raise TwinInputError(WHERE, field, f"unknown shift key '{key}'{near_miss(key, SHIFT_KEYS)}; expected "
                                     f"one of {', '.join(SHIFT_KEYS)}")
            if not shifts:
                raise TwinInputError(WHERE, field, f"{scenario.path} has no [[shifts]]; expected a scenario with a shift")
            if index is None:
                paths = tuple(("shifts", i, key) for i in range(len(shifts)))
            elif int(index) >= len(shifts):
                raise TwinInputError(WHERE, field, f"{scenario.path} has {len(shifts)} shift(s); expected an index from "
                                     f"0 to {len(shifts) - 1}")
            else:
                paths = (("shifts", int(index), key),)
        for p in paths:
            if p in seen:
                raise TwinInputError(WHERE, field, f"varies what --vary {seen[p]} varies already; expected each field "
                                     "varied once")
            seen[p] = v.name
        if v.name in out:
            raise TwinInputError(WHERE, field, "given twice; expected each name once")
        out[v.name] = paths
    return out


def capacity_unused(scenario: Scenario, raw: Mapping, clutch: str) -> str | None:
    """Why the scenario's runs never read ``clutch``'s capacity parameter (None if they do): every
    lock ideal (clutch.model 'ideal', or impulsive locks), a dog or one-way clutch (an ideal lock
    once it closes), or a clutch not closed at the start that follows a capacity profile of its
    own (``[[shifts.capacity]]``) at every shift that engages it."""
    spec, layout = scenario.spec, scenario.layout
    if spec.clutch_model == "ideal":
        return "clutch.model = 'ideal' (an ideal lock has no capacity)"
    if spec.impulsive_interval_s is not None:
        return "its locks are impulsive (run.impulsive_interval_s: an ideal lock has no capacity)"
    kind = layout.clutch(clutch).engagement
    if kind in ("dog", "one_way"):
        return f"it is a {kind.replace('_', '-')} clutch (an ideal lock once it closes)"
    if clutch in layout.gears[spec.initial_gear]:
        return None
    engaging = [i for i, s in enumerate(spec.shifts) if clutch in layout.gears[s.to]]
    shifts = raw.get("shifts", [])
    def own_profile(i):
        table = shifts[i] if i < len(shifts) else {}
        return any(isinstance(p, Mapping) and p.get("clutch") == clutch for p in table.get("capacity", []))
    if engaging and all(own_profile(i) for i in engaging):
        return "every shift that engages it gives its capacity as a profile ([[shifts.capacity]])"
    return None


def apply(raw: Mapping, places: Mapping[str, tuple[Path_, ...]], point: Mapping[str, float]) -> dict:
    """A copy of the scenario's tables with each varied field set to its value at ``point``."""
    out = copy.deepcopy(dict(raw))
    for name, paths in places.items():
        for p in paths:
            node = out
            for k in p[:-1]:
                if isinstance(k, str):
                    node = node.setdefault(k, {})
                else:
                    node = node[k]
            node[p[-1]] = float(point[name])
    return out


def check_point(raw: Mapping, places, point: Mapping[str, float], where: str, path) -> Scenario:
    """The scenario at ``point``, checked as a file is; a refused point raises TwinInputError
    naming the point and the field."""
    try:
        return parse_scenario(apply(raw, places, point), where, path)
    except TwinInputError as exc:
        at = ", ".join(f"{k}={v:.6g}" for k, v in point.items())
        raise TwinInputError(exc.where, f"--vary point {at}: {exc.field}", exc.expected) from None


# ----- the design ------------------------------------------------------------------------------------
def design(varies: Sequence[Vary], *, lhs: int | None = None, seed: int = 0) -> list[dict[str, float]]:
    """The runs' points: every combination of the ranges' values (the first name varying slowest),
    or ``lhs`` points of a Latin hypercube (scipy.stats.qmc.LatinHypercube, seeded) over the ranges."""
    if lhs is not None:
        from scipy.stats import qmc

        unit = qmc.LatinHypercube(d=len(varies), seed=seed).random(lhs)
        return [{v.name: float(v.lo + u[j] * (v.hi - v.lo)) for j, v in enumerate(varies)} for u in unit]
    total = math.prod(v.n for v in varies)
    if total > MAX_RUNS:
        raise TwinInputError(WHERE, "--vary", f"{total} runs; expected at most {MAX_RUNS} (fewer values, or --lhs N)")
    axes = [[v.lo] if v.n == 1 else [v.lo + (v.hi - v.lo) * i / (v.n - 1) for i in range(v.n - 1)] + [v.hi]
            for v in varies]
    return [dict(zip((v.name for v in varies), combo)) for combo in itertools.product(*axes)]
