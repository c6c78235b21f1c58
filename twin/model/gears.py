"""Gears of a layout: which clutch states have one degree of freedom, their ratios, their shifts.

A gear is a named set of closed clutches. In a gear with one degree of freedom the rank of the
coupling rows, the closed clutches' lock rows and the compliant shafts' rows (rigid for the
kinematics, w_a = w_b) is n - 1 (n coordinates), and the ratio is the
input speed over the output speed along the one free direction. :func:`find_gears` tries every
combination of clutches and keeps those with one degree of freedom in which every closed clutch
is needed (opening any one of them frees a second degree) and both input and output turn. Forward
gears (positive ratio) are named ``gear1, gear2, ...`` from the highest ratio down, reverse gears
``R1, R2, ...`` from the highest magnitude down; gears of equal ratio share the number, the later
ones suffixed ``_2, _3`` in clutch-name order.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import numpy as np

from twin.model.layout import Layout, Params
from twin.model.reduced import build_reduced, matrix_rank, nullspace_svd

FIND_ALL = "all"
# gears = "all" tries every clutch combination, 2^n of them: 16 clutches take about 8 s, and each
# more doubles it. A transmission's shift elements are far fewer (a 10-speed automatic has 6).
MAX_FIND_CLUTCHES = 16
NEUTRAL = "neutral"
MOVING_RTOL = 1e-9    # a member turns in a gear if its speed exceeds this fraction of the largest
RATIO_RTOL = 1e-9     # ratios closer than this (relative) are the same ratio


@dataclass(frozen=True)
class GearInfo:
    name: str
    closed: tuple[str, ...]
    dof: int
    ratio: float | None    # input over output speed: one degree of freedom, both turning

    @property
    def direction(self) -> str:
        if self.ratio is None:
            return "none"
        return "forward" if self.ratio > 0 else "reverse"


@dataclass(frozen=True)
class Shift:
    from_gear: str
    to_gear: str
    close: tuple[str, ...]
    open: tuple[str, ...]


@dataclass(frozen=True)
class GearTable:
    layout: str
    input: str
    output: str
    gears: tuple[GearInfo, ...]      # every named gear of the layout, in the layout's order
    forward: tuple[str, ...]         # one-DOF forward gears, highest ratio first
    reverse: tuple[str, ...]
    shifts: tuple[Shift, ...]        # up-shifts between adjacent forward ratios (a down-shift is the reverse)
    found: bool                      # gears found (gears = "all") rather than listed

    def gear(self, name: str) -> GearInfo:
        return next(g for g in self.gears if g.name == name)

    def to_json(self) -> dict:
        return {
            "layout": self.layout, "input": self.input, "output": self.output, "gears_found": self.found,
            "gears": [{"name": g.name, "closed": list(g.closed), "dof": g.dof, "ratio": g.ratio,
                       "direction": g.direction} for g in self.gears],
            "forward": list(self.forward), "reverse": list(self.reverse),
            "shifts": [{"from": s.from_gear, "to": s.to_gear, "close": list(s.close), "open": list(s.open)}
                       for s in self.shifts],
        }


class _Kinematics:
    """Rank and free direction of clutch states, from the reduced model's rows."""

    def __init__(self, layout: Layout, params: Params):
        self.red = build_reduced(layout, params)
        rows, _ = self.red.mesh_rows()
        rows += self.red.shaft_rows()[0]   # a compliant shaft turns as one in a gear
        self.mesh = np.array(rows).reshape(len(rows), len(self.red.coords))
        self.lock = {c.name: self.red.clutch_row(c.name) for c in layout.clutches}
        self.n = len(self.red.coords)
        self._dof: dict[frozenset, int] = {}

    def phi(self, closed) -> np.ndarray:
        return np.vstack([self.mesh] + [self.lock[c][None, :] for c in closed])

    def dof(self, closed) -> int:
        key = frozenset(closed)
        if key not in self._dof:
            self._dof[key] = self.n - matrix_rank(self.phi(sorted(key)))
        return self._dof[key]

    def ratio(self, closed) -> float | None:
        """Input over output speed in a one-DOF state in which both turn, else None."""
        if self.dof(closed) != 1:
            return None
        t = nullspace_svd(self.phi(closed))[:, 0]
        lay = self.red.layout
        w_in, w_out = t[self.red.index(lay.input)], t[self.red.index(lay.output)]
        scale = np.max(np.abs(t))
        if abs(w_in) <= MOVING_RTOL * scale or abs(w_out) <= MOVING_RTOL * scale:
            return None
        return float(w_in / w_out)


def one_dof_states(layout: Layout, params: Params) -> list[tuple[tuple[str, ...], float]]:
    """Every minimal clutch combination with one degree of freedom in which input and output turn,
    with its ratio."""
    kin = _Kinematics(layout, params)
    names = [c.name for c in layout.clutches]
    out = []
    for k in range(len(names) + 1):
        for combo in combinations(names, k):
            if kin.dof(combo) != 1:
                continue
            if any(kin.dof([c for c in combo if c != drop]) == 1 for drop in combo):
                continue   # a clutch of it is not needed
            ratio = kin.ratio(combo)
            if ratio is not None:
                out.append((combo, ratio))
    return out


def _named(states: list[tuple[tuple[str, ...], float]], prefix: str) -> dict[str, tuple[str, ...]]:
    states = sorted(states, key=lambda s: (-abs(s[1]), s[0]))
    named: dict[str, tuple[str, ...]] = {}
    number, last, dup = 0, None, 1
    for closed, ratio in states:
        if last is not None and abs(abs(ratio) - last) <= RATIO_RTOL * last:
            dup += 1
            named[f"{prefix}{number}_{dup}"] = closed
        else:
            number, dup, last = number + 1, 1, abs(ratio)
            named[f"{prefix}{number}"] = closed
    return named


def find_gears(layout: Layout, params: Params) -> dict[str, tuple[str, ...]]:
    """Every one-DOF gear (:func:`one_dof_states`), named by ratio order, then ``neutral`` (no
    clutch closed) when that leaves more than one degree of freedom."""
    states = one_dof_states(layout, params)
    gears = _named([s for s in states if s[1] > 0], "gear")
    gears.update(_named([s for s in states if s[1] < 0], "R"))
    if _Kinematics(layout, params).dof(()) > 1 and NEUTRAL not in gears:
        gears[NEUTRAL] = ()
    return gears


def gear_table(layout: Layout, params: Params | None = None) -> GearTable:
    """The layout's gears with their degrees of freedom and ratios, and the shifts between adjacent
    forward gears: which clutches close and which open."""
    params = params if params is not None else layout.nominal()
    kin = _Kinematics(layout, params)
    infos = tuple(GearInfo(g, tuple(closed), kin.dof(closed), kin.ratio(closed)) for g, closed in layout.gears.items())
    fwd = sorted((g for g in infos if g.direction == "forward"), key=lambda g: -g.ratio)
    rev = sorted((g for g in infos if g.direction == "reverse"), key=lambda g: g.ratio)
    steps = []   # the first gear of each distinct ratio: a shift changes the ratio
    for g in fwd:
        if not steps or abs(g.ratio - steps[-1].ratio) > RATIO_RTOL * abs(steps[-1].ratio):
            steps.append(g)
    shifts = tuple(Shift(a.name, b.name, tuple(sorted(set(b.closed) - set(a.closed))),
                         tuple(sorted(set(a.closed) - set(b.closed)))) for a, b in zip(steps, steps[1:]))
    return GearTable(layout.name, layout.input, layout.output, infos, tuple(g.name for g in fwd),
                     tuple(g.name for g in rev), shifts, layout.gears_found)


def table_text(table: GearTable) -> str:
    """The gear table as text: one line per gear, then the shifts between adjacent forward gears."""
    lines = [f"{table.layout}: input {table.input}, output {table.output}; ratio = input speed / output speed"
             + (" (gears found: every clutch state with one degree of freedom)" if table.found else "")]
    width = max([len(g.name) for g in table.gears] + [4])
    lines.append(f"{'gear':<{width}}  {'ratio':>10}  dof  closed")
    order = list(table.forward) + list(table.reverse)
    order += [g.name for g in table.gears if g.name not in order]
    for name in order:
        g = table.gear(name)
        ratio = f"{g.ratio:10.4f}" if g.ratio is not None else f"{'-':>10}"
        lines.append(f"{g.name:<{width}}  {ratio}  {g.dof:>3}  {', '.join(g.closed) or '(none)'}")
    if table.shifts:
        lines.append("shifts between adjacent forward gears (up; a down-shift closes what the up-shift opens):")
        for s in table.shifts:
            lines.append(f"  {s.from_gear} -> {s.to_gear}: close {', '.join(s.close) or '-'}; "
                         f"open {', '.join(s.open) or '-'}")
    return "\n".join(lines)
