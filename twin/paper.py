"""The paper's two-phase method (Setiawan et al. 2018, Sections 4-5), run with the twin.

Phase 1 (Sec. 4, Fig. 6, Table 4) is the smooth simulation of the shift with the friction clutch.
From it come the applied forces of the paper's four-coordinate model, q = [q_s q_c q_r1 q_r2]
(Eq. 20): f = [tau_d, -tau_l, tau_r1, tau_r2] at every step, and tau = T^T f with the T of
Eq. (21). Their integral over an event interval t+ - t- (the paper uses 0.0099 s) is the impulse
iota_0, and Eq. (11) gives the jump dw = I0^-1 iota_0, I0 = T^T M T. ``t-`` is the first step
taken in the new clutch state (the shift command's step); the torque of a step is constant over
it (explicit Euler), so the integral is exact for any interval, not only whole steps.

The Fig. 6 iteration (:func:`fit_interval`) looks for the interval whose Eq. (11) jump equals a
reported one: start from a reasonable interval, integrate, compute the jump, compare, update.
The update is Newton's, with the exact derivative d(dw)/d(dt) = I0^-1 tau(t- + dt) (which is
also the sensitivity the README reports), kept inside a bracket by bisection.

What the paper's jump is a jump *of*: the text says w = [q_s' q_c'], but the T of Eq. (21) is the
identity on q_r1, q_r2 (its lower block), so Eq. (11) returns w = [q_r1' q_r2']; the member jumps
are T dw. The sun's jump is row q_s of T dw, 6.0168 dw_1. The experiment measured the input and
output speeds (the motor encoders, Sec. 4.1), so the number the iteration can match against an
experiment is a member's jump; by default the sun's, (T dw)_s = 2.4432 rad/s (Eq. 22, Sec. 5).
:func:`fits` reports all four readings of Eq. (22)'s two numbers.

Phase 2 (Sec. 5, Fig. 13, Tables 6-7) runs the pre-event simulation to the shift, adds the jump
to the state (at the shift, or ``jump_delay_s`` later; the paper uses 0.4 s), and runs on; the
twin does this in one run with a :class:`twin.sim.StateEvent`, so the trace is already joined.
What "adding dw to the state" means in the full model: the jump is a motion of the *new* gear's
topology (Eq. 11's T is the complement at the new topology), so it is mapped to every joint by
the full model's complement of that topology, in independent coordinates chosen from the jump's
own (ring 1 for our phase-1 jump, the sun for the paper's printed one). The new state then meets
every mesh and the on-coming lock whenever it is added after the shift; a component on a
coordinate that the new topology makes dependent (ring 2, held; the carrier, tied to the sun in
gear 2) is not added, and is reported as dropped.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np

from twin.errors import TwinInputError, near_miss
from twin.layout import Layout, Params
from twin.reduced import (ReducedModel, build_reduced, build_willis, choose_independent,
                          independent_complement, member_speeds, willis_phi)
from twin.sim import RunResult, RunSpec, StateEvent, run
from twin.units import RPM_PER_RAD_S

if TYPE_CHECKING:   # only for annotations: twin.scenario imports this module
    from twin.report import Traces
    from twin.scenario import Scenario

# ----- the paper's printed numbers: references to compare with, never inputs to the model ------
PAPER_T_EQ21 = ((6.02, 0.0), (2.26, 0.0), (1.0, 0.0), (0.0, 1.0))          # Eq. (21)
PAPER_TAU_EQ21 = ({"tau_d": 6.02, "tau_l": -2.26, "tau_r1": 1.0, "tau_r2": 0.0},   # Eq. (21)
                  {"tau_d": 0.0, "tau_l": 0.0, "tau_r1": 0.0, "tau_r2": 1.0})
PAPER_DW_RAD_S = (2.4432, 2.336)      # Eq. (22); Sec. 5: the sun's and the carrier's jump
PAPER_DW_RPM = (23.3313, 22.308)      # Eq. (22)
PAPER_EVENT_INTERVAL_S = 0.0099       # Sec. 4.1, t+ - t-
PAPER_JUMP_DELAY_S = 0.4              # Sec. 5
PAPER_GEAR_RATIOS = (4.0, 2.67)       # Sec. 4.1, "4:1 and 2.67:1" (rounded)

PHASES = (1, 2)
JUMP_SOURCES = ("phase1", "paper")
FIT_TOL_RAD_S = 1e-12                 # the iteration stops when the jump is this close (relative)
FIT_MAX_ITER = 200

_NUM = (int, float)
_SCHEMA: dict[str, tuple[Any, str]] = {
    "phase": (int, "1 (Sec. 4, the jump) or 2 (Sec. 5, the simulation with the jump)"),
    "event_interval_s": (_NUM, "the topology-change interval t+ - t- in s > 0 (paper: 0.0099)"),
    "fit_member": (str, "a member of the model whose jump the event-interval fit matches"),
    "fit_target_rad_s": (_NUM, "the member jump in rad/s the fit matches (paper Eq. 22: 2.4432, the sun)"),
    "fit_interval": (bool, "true (phase 2 uses the fitted interval) or false (event_interval_s)"),
    "jump": (str, f"one of {JUMP_SOURCES}"),
    "jump_delay_s": (_NUM, "a delay in s >= 0 after the shift (paper: 0.4)"),
}
_PHASE2_ONLY = ("fit_interval", "jump", "jump_delay_s")


@dataclass(frozen=True, kw_only=True)
class PaperOptions:
    """The ``[paper]`` table of a scenario."""

    phase: int
    event_interval_s: float = PAPER_EVENT_INTERVAL_S
    fit_member: str | None = None          # None: the layout's input (the sun)
    fit_target_rad_s: float = PAPER_DW_RAD_S[0]
    fit_interval: bool = False
    jump: str = "phase1"
    jump_delay_s: float = 0.0
    where: str = ""


def parse_paper_options(table: Any, where: str, spec: RunSpec) -> PaperOptions:
    """Check a scenario's ``[paper]`` table against its run; every bad value is a TwinInputError."""
    if not isinstance(table, dict):
        raise TwinInputError(where, "paper", f"expected a [paper] table, got {table!r}")
    from twin.scenario import check_keys   # here: twin.scenario imports this module for [paper]

    check_keys(table, _SCHEMA, where, "paper.")
    if "phase" not in table:
        raise TwinInputError(where, "paper.phase", f"missing; expected {_SCHEMA['phase'][1]}")
    phase = table["phase"]
    if phase not in PHASES:
        raise TwinInputError(where, "paper.phase", f"expected {_SCHEMA['phase'][1]}, got {phase!r}")
    if phase == 1:
        for key in _PHASE2_ONLY:
            if key in table:
                raise TwinInputError(where, f"paper.{key}", "only used in phase 2; expected phase = 2 or no "
                                     f"{key}")
    layout = spec.layout
    if len(spec.shifts) != 1:
        raise TwinInputError(where, "shifts", f"expected exactly one [[shifts]] entry with a [paper] table (the "
                             f"paper's single event), got {len(spec.shifts)}")
    shift = spec.shifts[0]
    closed = layout.gears[shift.to]
    if any(layout.clutch(c).kind != "brake" for c in closed):
        raise TwinInputError(where, "shifts[0].to", f"the paper's Eq. (20) covers ring brakes only; expected a gear "
                             f"held by brakes, got '{shift.to}'")
    red = build_reduced(layout, spec.params)
    if red.complement(red.topology(shift.to)).shape[1] < 1:
        raise TwinInputError(where, "shifts[0].to", f"gear '{shift.to}' has no freedom, so no jump; expected a "
                             f"gear with at least one degree of freedom")
    interval = float(table.get("event_interval_s", PAPER_EVENT_INTERVAL_S))
    available = spec.duration_s - shift.t_s
    if not 0 < interval <= available:
        raise TwinInputError(where, "paper.event_interval_s", f"expected 0 < interval <= duration_s - shift time = "
                             f"{available:g} s, got {interval:g}")
    member = table.get("fit_member", layout.input)
    if member not in layout.member_names:
        raise TwinInputError(where, "paper.fit_member", f"unknown member '{member}'"
                             f"{near_miss(member, layout.member_names)}; expected one of {', '.join(layout.member_names)}")
    target = float(table.get("fit_target_rad_s", PAPER_DW_RAD_S[0]))
    if target == 0:
        raise TwinInputError(where, "paper.fit_target_rad_s", "expected a nonzero jump in rad/s (zero is met by a "
                             "zero interval)")
    jump = table.get("jump", "phase1")
    if jump not in JUMP_SOURCES:
        raise TwinInputError(where, "paper.jump", f"expected one of {JUMP_SOURCES}, got '{jump}'")
    delay = float(table.get("jump_delay_s", 0.0))
    if not 0 <= delay < available:
        raise TwinInputError(where, "paper.jump_delay_s", f"expected 0 <= delay < duration_s - shift time = "
                             f"{available:g} s, got {delay:g}")
    return PaperOptions(phase=phase, event_interval_s=interval, fit_member=member, fit_target_rad_s=target,
                        fit_interval=bool(table.get("fit_interval", False)), jump=jump, jump_delay_s=delay,
                        where=where)


# ----- the paper's four-coordinate model, Eqs. (20)-(21) ----------------------------------------
@dataclass(frozen=True)
class PaperModel:
    """q = members (Eq. 20), M = diag of member inertias (Eq. 20), Phi of the new topology as
    printed (a grounded ring's column zeroed), T in independent coordinates (Eq. 21)."""

    to_gear: str
    coords: tuple[str, ...]          # q
    M: np.ndarray                    # Eq. (20)
    phi: np.ndarray                  # Eq. (20), post-shift, as printed
    T: np.ndarray                    # Eq. (21): identity on ``independent``
    independent: tuple[str, ...]     # the coordinates w (T's identity rows)
    I0: np.ndarray                   # T^T M T (Eq. 10)
    f_names: tuple[str, ...]         # the paper's name of each component of f: tau_d, -tau_l, tau_r1, ...
    torque_names: tuple[str, ...]    # the paper's torques: tau_d, tau_l, tau_r1, tau_r2
    torque_map: np.ndarray           # f = torque_map @ torques
    planets: tuple[tuple[str, str, str, float, float], ...]   # (planet, sun, carrier, r_s, r_p), Eq. (16c-d)
    coords_full: tuple[str, ...]     # the full model's joint coordinates (members and planets)
    T_full: np.ndarray               # the full model's complement of the new gear (independent coordinates)
    independent_full: tuple[str, ...]
    I0_full: np.ndarray              # T_full^T M T_full with the planets the paper's M leaves out

    def index(self, name: str) -> int:
        return self.coords.index(name)

    @property
    def tau_names(self) -> tuple[str, ...]:
        return tuple(f"tau_{w}" for w in self.independent)

    def tau_coefficients(self) -> dict[str, dict[str, float]]:
        """tau = T^T f written in the paper's torques (Eq. 21): tau_i -> torque -> coefficient."""
        coef = self.T.T @ self.torque_map
        return {t: {n: _clean(c) for n, c in zip(self.torque_names, row)} for t, row in zip(self.tau_names, coef)}

    def member_jumps(self, dw: np.ndarray) -> dict[str, float]:
        """T dw for every coordinate, and each planet set's absolute speed from Eq. (16c-d)."""
        v = self.T @ dw
        out = {c: float(v[i]) for i, c in enumerate(self.coords)}
        for planet, sun, carrier, r_s, r_p in self.planets:
            out[planet] = float(((r_s + r_p) * out[carrier] - r_s * out[sun]) / r_p)
        return out


def _clean(x: float) -> float:
    return 0.0 if x == 0 else float(x)   # no -0.0 in the outputs


def _torque_name(layout: Layout, clutch) -> str:
    cap = clutch.capacity
    return "tau_" + cap.removeprefix("tau_c_") if cap.startswith("tau_c_") else f"tau_{clutch.name}"


def paper_model(layout: Layout, params: Params, to_gear: str) -> PaperModel:
    wm = build_willis(layout, params)
    coords = wm.coords
    phi = willis_phi(layout, wm, layout.gears[to_gear], as_printed=True)
    rings = [coords.index(c.member) for c in layout.clutches if c.kind == "brake"]
    indep = choose_independent(phi, rings)
    T = independent_complement(phi, indep) + 0.0
    torque_names = ["tau_d", "tau_l"] + [_torque_name(layout, c) for c in layout.clutches]
    tmap = np.zeros((len(coords), len(torque_names)))
    tmap[coords.index(layout.input), 0] = 1.0
    tmap[coords.index(layout.output), 1] = -1.0          # f = -tau_l on the output (Eq. 20)
    for j, c in enumerate(layout.clutches, start=2):
        for m, coef in c.direction().items():
            tmap[coords.index(m), j] = coef
    f_names = []
    for i in range(len(coords)):
        parts = [("-" if tmap[i, j] < 0 else "") + torque_names[j] for j in np.flatnonzero(tmap[i])]
        f_names.append(" + ".join(parts) if parts else "0")
    planets = tuple((s.planet, s.sun, s.carrier, params[s.r_s], params[s.r_p]) for s in layout.pgs)
    red = build_reduced(layout, params)
    topo = red.topology(to_gear)
    T_full = red.complement(topo, "independent")
    indep_full = tuple(red.coords[j] for j in red.independent_coords(topo))
    return PaperModel(to_gear=to_gear, coords=coords, M=wm.M, phi=phi, T=T,
                      independent=tuple(coords[j] for j in indep), I0=T.T @ wm.M @ T, f_names=tuple(f_names),
                      torque_names=tuple(torque_names), torque_map=tmap, planets=planets,
                      coords_full=red.coords, T_full=T_full,
                      independent_full=indep_full, I0_full=T_full.T @ red.M @ T_full)


# ----- phase 1: f, tau, iota_0 and the jump of Eq. (11) ---------------------------------------
@dataclass(frozen=True)
class EventJump:
    """Eq. (11) over one event interval from t-."""

    interval_s: float
    t_minus_s: float
    impulse_Nms: dict[str, float]            # iota_0, per component of w (tau_<w>)
    f_impulse_Nms: dict[str, float]          # the integral of each paper torque (tau_d, tau_l, ...)
    dw_rad_s: dict[str, float]               # per component of w
    member_jump_rad_s: dict[str, float]      # T dw, and the planets by Eq. (16c-d)
    sensitivity_rad_s_per_s: dict[str, float]          # d(dw)/d(dt) = I0^-1 tau(t- + dt)
    member_sensitivity_rad_s_per_s: dict[str, float]   # d(T dw)/d(dt)

    def to_json(self) -> dict:
        return {"interval_s": self.interval_s, "t_minus_s": self.t_minus_s, "impulse_Nms": self.impulse_Nms,
                "torque_impulse_Nms": self.f_impulse_Nms, "dw_rad_s": self.dw_rad_s,
                "member_jump_rad_s": self.member_jump_rad_s,
                "member_jump_rpm": {k: v * RPM_PER_RAD_S for k, v in self.member_jump_rad_s.items()},
                "sensitivity_rad_s_per_s": self.sensitivity_rad_s_per_s,
                "member_sensitivity_rad_s_per_s": self.member_sensitivity_rad_s_per_s}


@dataclass(frozen=True)
class Phase1:
    model: PaperModel
    result: RunResult
    k_minus: int              # t-: the first step in the new clutch state
    f: np.ndarray             # (N, n) the paper's f at every step
    torques: np.ndarray       # (N, len(torque_names)) tau_d, tau_l, tau_r1, tau_r2
    tau: np.ndarray           # (N, n') T^T f
    cumulative: np.ndarray    # (N - k_minus + 1, n') integral of tau from t- over j whole steps

    @property
    def h(self) -> float:
        return self.result.h

    @property
    def t_minus_s(self) -> float:
        return self.k_minus * self.h

    @property
    def max_interval_s(self) -> float:
        return (len(self.tau) - self.k_minus) * self.h

    def _split(self, interval_s: float) -> tuple[int, float]:
        if not 0 <= interval_s <= self.max_interval_s * (1 + 1e-12):
            raise ValueError(f"interval {interval_s} s outside 0 .. {self.max_interval_s} s of recorded data")
        n = min(int(math.floor(interval_s / self.h + 1e-9)), len(self.cumulative) - 1)
        return n, max(interval_s - n * self.h, 0.0)

    def impulse(self, interval_s: float) -> np.ndarray:
        """iota_0 = integral of tau over [t-, t- + interval] (tau is constant over each step)."""
        n, frac = self._split(interval_s)
        out = self.cumulative[n].copy()
        if frac > 0:
            out += frac * self.tau[self.k_minus + n]
        return out

    def rate(self, interval_s: float) -> np.ndarray:
        """d(iota_0)/d(interval) = tau(t- + interval), the torque of the step the interval ends in."""
        n, _ = self._split(interval_s)
        return self.tau[min(self.k_minus + n, len(self.tau) - 1)]

    def dw(self, interval_s: float) -> np.ndarray:
        """Eq. (11): dw = I0^-1 iota_0."""
        return np.linalg.solve(self.model.I0, self.impulse(interval_s))

    def member_jump(self, member: str, interval_s: float) -> float:
        return float(self.model.T[self.model.index(member)] @ self.dw(interval_s))

    def member_rate(self, member: str, interval_s: float) -> float:
        return float(self.model.T[self.model.index(member)] @ np.linalg.solve(self.model.I0, self.rate(interval_s)))

    def member_jump_grid(self, member: str) -> np.ndarray:
        """(T dw)_member at every whole-step interval j h, j = 0 .. N - k-."""
        row = self.model.T[self.model.index(member)] @ np.linalg.inv(self.model.I0)
        return self.cumulative @ row

    def event(self, interval_s: float) -> EventJump:
        m = self.model
        n, frac = self._split(interval_s)
        k0 = self.k_minus
        torque_imp = self.torques[k0:k0 + n].sum(axis=0) * self.h
        if frac > 0:
            torque_imp = torque_imp + frac * self.torques[k0 + n]
        dw = self.dw(interval_s)
        sens = np.linalg.solve(m.I0, self.rate(interval_s))
        return EventJump(
            interval_s=interval_s, t_minus_s=self.t_minus_s,
            impulse_Nms=dict(zip(m.tau_names, map(float, self.impulse(interval_s)))),
            f_impulse_Nms=dict(zip(m.torque_names, map(float, torque_imp))),
            dw_rad_s=dict(zip(m.independent, map(float, dw))),
            member_jump_rad_s=m.member_jumps(dw),
            sensitivity_rad_s_per_s=dict(zip(m.independent, map(float, sens))),
            member_sensitivity_rad_s_per_s=m.member_jumps(sens))


def paper_torques(model: PaperModel, result: RunResult) -> np.ndarray:
    """tau_d, tau_l, tau_r1, tau_r2 at every step from the run: the drive motor's torque, the
    load (positive brakes), each clutch's torque on its slip coordinate (capacity while slipping,
    the lock force while locked: Table 4's tau_c and tau_s)."""
    layout = result.spec.layout
    cols = [result.motor_torque, -result.load_torque] + [result.clutch_torque[c.name] for c in layout.clutches]
    return np.column_stack(cols)


def phase1(model: PaperModel, result: RunResult) -> Phase1:
    if len(result.shifts) != 1:
        raise ValueError("phase 1 needs a run with exactly one shift")
    k0 = result.shifts[0].k_switch
    torques = paper_torques(model, result)
    f = torques @ model.torque_map.T
    tau = f @ model.T
    cum = np.vstack([np.zeros((1, tau.shape[1])), np.cumsum(tau[k0:], axis=0) * result.h])
    return Phase1(model, result, k0, f, torques, tau, cum)


# ----- the Fig. 6 iteration ---------------------------------------------------------------------
@dataclass(frozen=True)
class IntervalFit:
    """The event interval whose Eq. (11) jump of ``member`` equals ``target_rad_s``."""

    member: str
    target_rad_s: float
    reading: str                          # what the target is taken to be
    start_s: float                        # the iteration's first interval
    reachable: bool
    interval_s: float | None
    iterations: tuple[tuple[float, float], ...]   # (interval s, member jump rad/s) at every iterate
    sensitivity_rad_s_per_s: float | None         # d(member jump)/d(interval) at the solution
    crossings_s: tuple[float, ...]        # every interval in the data with jump = target
    max_jump_rad_s: float                 # the jump of largest magnitude with target's sign, over the data
    max_at_s: float
    search_limit_s: float

    def to_json(self) -> dict:
        return {"member": self.member, "target_rad_s": self.target_rad_s, "reading": self.reading,
                "start_s": self.start_s, "reachable": self.reachable, "interval_s": self.interval_s,
                "iterations": [list(it) for it in self.iterations], "n_iterations": len(self.iterations),
                "sensitivity_rad_s_per_s": self.sensitivity_rad_s_per_s, "crossings_s": list(self.crossings_s),
                "max_jump_rad_s": self.max_jump_rad_s, "max_at_s": self.max_at_s,
                "search_limit_s": self.search_limit_s}


def fit_interval(p1: Phase1, *, member: str, target_rad_s: float, start_s: float = PAPER_EVENT_INTERVAL_S,
                 reading: str = "") -> IntervalFit:
    """Fig. 6: iterate on t+ - t- until the Eq. (11) jump of ``member`` equals the target.

    g(dt) = s ((T dw(dt))_member - target), s = sign(target), so g(0) < 0. Each iterate is a
    Newton step with the exact slope I0^-1 tau(t- + dt); it is replaced by bisection when it
    would leave the bracket [lo, hi] (g(lo) < 0 < g(hi)), and by doubling dt while no hi is known.
    The jump is piecewise linear in dt, so Newton ends exactly once in the root's step. The
    recorded data (to the end of the run) are also scanned for every crossing, so that a reader
    sees whether the root is unique, and for the largest jump, to tell an unreachable target."""
    if target_rad_s == 0:
        raise ValueError("target_rad_s: expected a nonzero jump")
    s = math.copysign(1.0, target_rad_s)
    limit = p1.max_interval_s
    grid = s * (p1.member_jump_grid(member) - target_rad_s)
    dts = np.arange(len(grid)) * p1.h
    jumps = grid * s + target_rad_s
    i_max = int(np.argmax(s * jumps))
    crossings = []
    for j in np.flatnonzero(((grid[:-1] < 0) & (grid[1:] >= 0)) | ((grid[:-1] >= 0) & (grid[1:] < 0))):
        crossings.append(float(dts[j] + p1.h * (-grid[j]) / (grid[j + 1] - grid[j])))
    common = dict(member=member, target_rad_s=target_rad_s, reading=reading, start_s=start_s,
                  crossings_s=tuple(crossings), max_jump_rad_s=float(jumps[i_max]), max_at_s=float(dts[i_max]),
                  search_limit_s=limit)
    if grid.max() < 0:
        return IntervalFit(reachable=False, interval_s=None, iterations=(), sensitivity_rad_s_per_s=None, **common)

    def g(dt):
        return s * (p1.member_jump(member, dt) - target_rad_s)

    tol = FIT_TOL_RAD_S * max(1.0, abs(target_rad_s))
    lo, hi = 0.0, None              # g(lo) < 0 (g(0) = -|target|); g(hi) > 0 once one is seen
    dt = min(max(start_s, p1.h), limit)
    iterations = []
    for _ in range(FIT_MAX_ITER):
        gv = g(dt)
        iterations.append((dt, p1.member_jump(member, dt)))
        if abs(gv) <= tol or (hi is not None and hi - lo <= 1e-15):
            break
        if gv < 0:
            lo = dt
        else:
            hi = dt
        slope = s * p1.member_rate(member, dt)
        step = dt - gv / slope if slope != 0 else math.nan
        if hi is None:                  # no sign change seen yet: every point so far is below the target
            if not (math.isfinite(step) and lo < step <= limit):
                step = min(2 * dt, limit)
            if step == dt:              # at the end of the data, still below: bracket from the scan
                above = np.flatnonzero((grid >= 0) & (dts > lo))
                if above.size:
                    hi = float(dts[above[0]])
                else:
                    lo, hi = 0.0, float(dts[np.flatnonzero(grid >= 0)[0]])
                step = 0.5 * (lo + hi)
        elif not (math.isfinite(step) and lo < step < hi):
            step = 0.5 * (lo + hi)      # Newton would leave the bracket: bisect
        dt = step
    else:
        raise RuntimeError(f"the event-interval iteration did not converge in {FIT_MAX_ITER} steps")
    return IntervalFit(reachable=True, interval_s=float(dt), iterations=tuple(iterations),
                       sensitivity_rad_s_per_s=p1.member_rate(member, dt), **common)


def standard_readings(model: PaperModel, layout: Layout) -> list[tuple[str, float, str]]:
    """The four readings of Eq. (22)'s two numbers: (member, target rad/s, what it means)."""
    w = model.independent
    return [
        (layout.input, PAPER_DW_RAD_S[0], "Eq. 22 first number as the input's (sun's) jump, (T dw)_s, as Sec. 5 says"),
        (w[0], PAPER_DW_RAD_S[0], f"Eq. 22 first number as dw_1 itself, which Eq. 21's T makes {w[0]}'s jump"),
        (layout.output, PAPER_DW_RAD_S[1], "Eq. 22 second number as the output's (carrier's) jump, as Sec. 5 says"),
        (w[-1], PAPER_DW_RAD_S[1], f"Eq. 22 second number as dw_2 itself, which Eq. 21's T makes {w[-1]}'s jump"),
    ]


# ----- phase 2: the jump added to the state ---------------------------------------------------
def jump_velocity_change(reduced: ReducedModel, to_gear: str, jump: Mapping[str, float]
                         ) -> tuple[np.ndarray, dict[str, float], dict[str, float]]:
    """The joint-velocity change of a jump given on some coordinates, as a motion of the new
    gear's topology: the full complement T of that topology in independent coordinates chosen
    from ``jump``'s own (in its order), dv = T x with x the jump on those coordinates (0 on any
    other independent coordinate). Returns dv, the components used and the ones dropped (on
    coordinates the topology makes dependent)."""
    topo = reduced.topology(to_gear)
    indep = choose_independent(topo.phi, [reduced.index(c) for c in jump])
    T = independent_complement(topo.phi, indep)
    names = [reduced.coords[j] for j in indep]
    x = np.array([jump.get(n, 0.0) for n in names])
    used = {n: float(jump[n]) for n in names if n in jump}
    dropped = {n: float(v) for n, v in jump.items() if n not in used}
    return T @ x, used, dropped


@dataclass(frozen=True)
class Phase2:
    result: RunResult
    source: str                        # "phase1" or "paper"
    interval_s: float | None           # the event interval of a phase-1 jump
    t_jump_s: float                    # when it was added (the step at or after shift + delay)
    requested_rad_s: dict[str, float]  # the jump as its source gives it, per coordinate
    used_rad_s: dict[str, float]
    dropped_rad_s: dict[str, float]
    dv: np.ndarray                     # joint velocities added (reduced-model order)
    applied_rad_s: dict[str, float]    # as MuJoCo's state changed: member and planet-set speeds
    recovery: dict[str, float]         # how the input returns to the phase-1 trace

    def to_json(self) -> dict:
        return {"source": self.source, "interval_s": self.interval_s, "t_jump_s": self.t_jump_s,
                "requested_rad_s": self.requested_rad_s, "used_rad_s": self.used_rad_s,
                "dropped_rad_s": self.dropped_rad_s, "applied_rad_s": self.applied_rad_s,
                "applied_rpm": {k: v * RPM_PER_RAD_S for k, v in self.applied_rad_s.items()},
                "recovery": self.recovery}


def recovery(reduced: ReducedModel, phase1_result: RunResult, phase2_result: RunResult, k_jump: int,
             input_jump_rad_s: float, *, fraction: float = 0.1, after_s: float = 0.1) -> dict[str, float | bool]:
    """How the input comes back after the jump (added to the velocities going into step
    ``k_jump``): its difference from the phase-1 trace ``after_s`` later (Sec. 5: the PID brought
    the sun back "within 0.1 s"), the largest after the jump, and the time after which it stays
    within ``fraction`` of the jump."""
    i = reduced.index(reduced.layout.input)
    e = phase2_result.qvel[k_jump + 1:, i] - phase1_result.qvel[k_jump + 1:, i]
    h = phase2_result.h
    k_after = min(int(round(after_s / h)) - 1, len(e) - 1)
    outside = np.flatnonzero(np.abs(e) > fraction * abs(input_jump_rad_s))
    settled = outside.size == 0 or outside[-1] + 1 < len(e)
    return {"input_jump_rad_s": float(input_jump_rad_s),
            f"input_difference_{round(after_s * 1000)}ms_after_rad_s": float(e[k_after]),
            "input_difference_largest_rad_s": float(e[np.argmax(np.abs(e))]),
            "input_difference_smallest_rad_s": float(e.min()),
            f"input_settle_{round(100 * fraction)}pct_s": float((outside[-1] + 2) * h) if outside.size else h,
            "settled_in_run": bool(settled)}


def phase2(scenario: "Scenario", p1: Phase1, options: PaperOptions, interval_s: float) -> Phase2:
    layout, spec = scenario.layout, scenario.spec
    reduced = p1.result.reduced
    if options.jump == "paper":   # Eq. (22), on the coordinates the text names: w = [q_s' q_c']
        requested = {layout.input: PAPER_DW_RAD_S[0], layout.output: PAPER_DW_RAD_S[1]}
        used_interval = None
    else:
        requested = dict(p1.event(interval_s).dw_rad_s)
        used_interval = interval_s
    dv, used, dropped = jump_velocity_change(reduced, p1.model.to_gear, requested)
    t_jump = spec.shifts[0].t_s + options.jump_delay_s
    event = StateEvent(t_jump, lambda red, v: v + dv, label="paper phase-2 jump")
    result = run(dataclasses.replace(spec, state_events=tuple(spec.state_events) + (event,)))
    (k, _, v_before, v_after) = next(e for e in result.state_events if e[1] == event.label)
    applied = {name: float(x) for name, x in member_speeds(reduced, v_after - v_before).items()}
    return Phase2(result=result, source=options.jump, interval_s=used_interval, t_jump_s=k * result.h,
                  requested_rad_s=requested, used_rad_s=used, dropped_rad_s=dropped, dv=dv, applied_rad_s=applied,
                  recovery=recovery(reduced, p1.result, result, k, applied[layout.input]))


# ----- the whole method -------------------------------------------------------------------------
@dataclass(frozen=True)
class PaperRun:
    options: PaperOptions
    phase1: Phase1
    interval_s: float                 # the interval the reported jump (and phase 2's) uses
    event: EventJump                  # Eq. (11) over it
    paper_interval_event: EventJump   # Eq. (11) over the paper's 0.0099 s
    fit: IntervalFit                  # the scenario's reading (fit_member, fit_target_rad_s)
    readings: tuple[IntervalFit, ...] # the four readings of Eq. (22)
    gear_ratios: dict[str, float]
    phase2: Phase2 | None

    @property
    def result(self) -> RunResult:
        """The run whose trace ``twin run`` writes: phase 2's joined trace, else phase 1's."""
        return self.phase2.result if self.phase2 is not None else self.phase1.result


def run_paper(scenario: "Scenario", *, phase1_result: RunResult | None = None,
              options: PaperOptions | None = None) -> PaperRun:
    """Phase 1 (the scenario's own run, or ``phase1_result`` if already run), the Eq. (11) jump,
    the Fig. 6 fits and, for phase 2, the run with the jump added."""
    options = options or getattr(scenario, "paper", None) or PaperOptions(phase=1)
    spec, layout = scenario.spec, scenario.layout
    fit_member = options.fit_member or layout.input
    if len(spec.shifts) != 1:
        raise TwinInputError(str(scenario.path), "shifts", f"expected exactly one [[shifts]] entry for the paper's "
                             f"method (one event), got {len(spec.shifts)}")
    result = phase1_result if phase1_result is not None else run(spec)
    model = paper_model(layout, spec.params, spec.shifts[0].to)
    p1 = phase1(model, result)
    start = options.event_interval_s
    fit = fit_interval(p1, member=fit_member, target_rad_s=options.fit_target_rad_s, start_s=start,
                       reading="the scenario's [paper] fit_member and fit_target_rad_s")
    readings = tuple(fit_interval(p1, member=m, target_rad_s=t, start_s=start, reading=r)
                     for m, t, r in standard_readings(model, layout))
    interval = options.event_interval_s
    if options.phase == 2 and options.fit_interval:
        if not fit.reachable:
            raise TwinInputError(options.where or str(scenario.path), "paper.fit_target_rad_s",
                                 f"no event interval gives {fit_member} a jump of {fit.target_rad_s:g} rad/s: "
                                 f"the largest is {fit.max_jump_rad_s:.6g} rad/s at {fit.max_at_s:.6g} s; expected a "
                                 f"reachable target or fit_interval = false")
        interval = fit.interval_s
    red = result.reduced
    ratios = {g: red.gear_ratio(g) for g in layout.gears if red.complement(red.topology(g)).shape[1] == 1}
    p2 = phase2(scenario, p1, options, interval) if options.phase == 2 else None
    return PaperRun(options=options, phase1=p1, interval_s=interval, event=p1.event(interval),
                    paper_interval_event=p1.event(PAPER_EVENT_INTERVAL_S) if PAPER_EVENT_INTERVAL_S <= p1.max_interval_s
                    else p1.event(interval),
                    fit=fit, readings=readings, gear_ratios=ratios, phase2=p2)


# ----- where Eq. (22) is not self-consistent --------------------------------------------------
def eq22_consistency(model: PaperModel, gear_ratios: Mapping[str, float], load_torque_Nm: float) -> dict:
    """What Eq. (22)'s numbers imply, read with the paper's own Eqs. (11), (20), (21) as printed."""
    dw = np.array(PAPER_DW_RAD_S)
    T = np.array(PAPER_T_EQ21)
    I0 = T.T @ model.M @ T
    iota = I0 @ dw
    mean_tau = iota / PAPER_EVENT_INTERVAL_S
    coef = PAPER_TAU_EQ21[0]   # tau_1 = 6.02 tau_d - 2.26 tau_l + tau_r1, with tau_r1 = 0 after release
    tau_d = (mean_tau[0] - coef["tau_l"] * load_torque_Nm) / coef["tau_d"]
    ratio_new = gear_ratios.get(model.to_gear, math.nan)
    return {
        "rpm_rad_s_agree": [float(rpm / RPM_PER_RAD_S) for rpm in PAPER_DW_RPM],
        "sun_over_carrier": float(dw[0] / dw[1]),
        "gear_ratio_new_gear": float(ratio_new),
        "I0_printed_T": I0.tolist(),
        "member_jumps_if_dw_is_w_of_eq21_rad_s": dict(zip(model.coords, map(float, T @ dw))),
        "implied_impulse_Nms": iota.tolist(),
        "implied_mean_tau_Nm": mean_tau.tolist(),
        "implied_mean_tau_d_Nm": float(tau_d),
        "implied_tau_r2_capacity_Nm": float(mean_tau[1]),
        "carrier_jump_if_sun_jump_in_new_gear_rad_s": float(dw[0] / ratio_new),
    }


# ----- outputs: summary keys, trace columns, the `twin paper` report --------------------------
def _matrix(a: np.ndarray) -> list[list[float]]:
    return [[_clean(x) for x in row] for row in np.asarray(a)]


def reduced_model_json(model: PaperModel) -> dict:
    return {
        "coords": list(model.coords), "to_gear": model.to_gear, "M": _matrix(model.M), "phi": _matrix(model.phi),
        "independent_coords": list(model.independent), "T_independent": _matrix(model.T), "I0": _matrix(model.I0),
        "f": dict(zip(model.coords, model.f_names)), "tau_coefficients": model.tau_coefficients(),
        "full_model": {"coords": list(model.coords_full), "independent_coords": list(model.independent_full),
                       "T_independent": _matrix(model.T_full), "I0": _matrix(model.I0_full)},
        "paper": {"T_eq21": [list(r) for r in PAPER_T_EQ21], "tau_eq21": dict(zip(model.tau_names, PAPER_TAU_EQ21))},
    }


def summary_keys(pr: PaperRun, load_torque_Nm: float) -> dict:
    """The keys ``twin run`` adds to summary.json for a scenario with a [paper] table."""
    ev = pr.event
    out = {
        "reduced_model": reduced_model_json(pr.phase1.model),
        "event_interval_s": pr.interval_s,
        "impulse": {"iota_0_Nms": ev.impulse_Nms, "torque_impulse_Nms": ev.f_impulse_Nms,
                    "t_minus_s": ev.t_minus_s},
        "dw_rad_s": ev.dw_rad_s,
        "paper": {
            "phase": pr.options.phase,
            "event": ev.to_json(),
            "event_at_paper_interval": pr.paper_interval_event.to_json(),
            "fit": pr.fit.to_json(),
            "readings": [r.to_json() for r in pr.readings],
            "reported": {"dw_rad_s": list(PAPER_DW_RAD_S), "dw_rpm": list(PAPER_DW_RPM),
                         "event_interval_s": PAPER_EVENT_INTERVAL_S, "jump_delay_s": PAPER_JUMP_DELAY_S,
                         "gear_ratios": list(PAPER_GEAR_RATIOS)},
            "eq22_consistency": eq22_consistency(pr.phase1.model, pr.gear_ratios, load_torque_Nm),
            "phase2": pr.phase2.to_json() if pr.phase2 is not None else None,
        },
    }
    return out


def capacity_schedule(result: RunResult) -> dict[str, np.ndarray]:
    """Fig. 11(a): each clutch's torque capacity while it is applied (its gear is engaged), else 0."""
    layout = result.spec.layout
    n = len(result.motor_torque)
    out = {}
    bounds = [k for k, _ in result.gear_segments[1:]] + [n]
    for c in layout.clutches:
        cap = np.zeros(n)
        for (start, gear), end in zip(result.gear_segments, bounds):
            if c.name in layout.gears[gear]:
                cap[start:end] = result.spec.params[c.capacity]
        out[c.name] = cap
    return out


def extend_traces(pr: PaperRun, base: "Traces", rate_hz: float) -> "Traces":
    """The trace columns of Figs. 11-15 that the standard set lacks: clutch capacities, the
    paper's f and tau, the impulse of tau from t-, and (phase 2) the phase-1 speeds beside."""
    from twin.report import Traces, traces

    result = pr.result
    model = pr.phase1.model
    stride = max(1, int(round(1.0 / (rate_hz * result.h))))
    ks = np.arange(0, len(result.t), stride)
    kt = np.minimum(ks, len(result.motor_torque) - 1)
    if len(ks) != len(base["time_s"]):
        raise ValueError("trace sampling differs from the standard columns")
    cols = dict(base.columns)
    for c, cap in capacity_schedule(result).items():
        cols[f"{c}_capacity_Nm"] = cap[kt]
    p = phase1(model, result) if pr.phase2 is not None else pr.phase1
    for i, coord in enumerate(model.coords):
        cols[f"f_{coord}_Nm"] = p.f[kt, i]
    for i, name in enumerate(model.tau_names):
        cols[f"{name}_Nm"] = p.tau[kt, i]
    for i, w in enumerate(model.independent):
        iota = np.zeros(len(ks))
        after = ks >= p.k_minus
        iota[after] = p.cumulative[np.minimum(ks[after] - p.k_minus, len(p.cumulative) - 1), i]
        cols[f"iota_{w}_Nms"] = iota
    if pr.phase2 is not None:
        ph1 = traces(pr.phase1.result, rate_hz)
        for name in ph1.names:
            if name.endswith("_speed_rpm") or name == "speed_ratio":
                cols[f"phase1_{name}"] = ph1[name]
    return Traces(cols)


def jump_curve(p1: Phase1, members: Sequence[str], max_interval_s: float) -> dict[str, np.ndarray]:
    """Member jumps (T dw)_m at every whole-step interval up to ``max_interval_s`` (for the plot)."""
    n = min(len(p1.cumulative), int(round(max_interval_s / p1.h)) + 1)
    out = {"interval_s": np.arange(n) * p1.h}
    for m in members:
        out[m] = p1.member_jump_grid(m)[:n]
    return out


def figures(pr: PaperRun, tr: "Traces", *, title: str = "") -> dict:
    """The paper's figures for ``twin run``, file name -> Figure."""
    from twin import paper_plots

    layout = pr.phase1.result.spec.layout
    t_shift = pr.phase1.t_minus_s
    model = pr.phase1.model
    out = {
        "paper_fig11_capacity_ratio.png": paper_plots.plot_capacity_and_ratio(tr, [t_shift], pr.gear_ratios,
                                                                             title=title),
        "paper_fig12_f_tau.png": paper_plots.plot_f_and_tau(tr, model.coords, model.f_names, model.tau_names,
                                                           t_shift, pr.interval_s),
    }
    measured = [layout.input, layout.output]      # the members the rig's encoders measure (Sec. 4.1)
    shown = [f for f in (pr.fit, *pr.readings) if f.member in measured]
    shown = list({(f.member, f.target_rad_s): f for f in shown}.values())
    reach = [f.interval_s for f in shown if f.interval_s is not None] + [PAPER_EVENT_INTERVAL_S, pr.interval_s]
    curve = jump_curve(pr.phase1, measured, min(pr.phase1.max_interval_s, 1.5 * max(reach)))
    out["paper_interval_fit.png"] = paper_plots.plot_interval_fit(
        curve, [(f.member, f.target_rad_s, f.interval_s) for f in shown], PAPER_EVENT_INTERVAL_S)
    if pr.phase2 is not None:
        out["paper_phase1_vs_phase2.png"] = paper_plots.plot_phases(
            tr, [layout.input, layout.output], t_shift, pr.phase2.t_jump_s, title=title)
        rings_planets = [m for m in layout.member_names if m not in (layout.input, layout.output)]
        rings_planets += [s.planet for s in layout.pgs]
        out["paper_fig15_ring_planet_phases.png"] = paper_plots.plot_phases(
            tr, rings_planets, t_shift, pr.phase2.t_jump_s, title="Ring and planet speeds, phase 1 and phase 2")
    return out


def _fmt_matrix(a: np.ndarray, digits: int = 6) -> str:
    a = np.asarray(a)
    if a.ndim == 2 and a.shape[0] == a.shape[1] and np.count_nonzero(a - np.diag(np.diag(a))) == 0:
        return "diag(" + ", ".join(f"{x:.{digits}g}" for x in np.diag(a)) + ")"
    return "[" + "; ".join(", ".join(f"{x:.{digits}g}" for x in row) for row in np.atleast_2d(a)) + "]"


def _fmt_values(d: Mapping[str, Any]) -> str:
    return ", ".join(f"{k} {v}" if isinstance(v, bool) else f"{k} {v:.6g}" for k, v in d.items())


def _fmt_fit(f: IntervalFit) -> str:
    if not f.reachable:
        return (f"not reachable: the largest jump is {f.max_jump_rad_s:.6g} rad/s at {f.max_at_s:.6g} s "
                f"(data to {f.search_limit_s:.4g} s)")
    return (f"interval {f.interval_s:.6f} s in {len(f.iterations)} iterations, d(jump)/d(dt) = "
            f"{f.sensitivity_rad_s_per_s:.6g} rad/s per s ({f.sensitivity_rad_s_per_s * RPM_PER_RAD_S / 1000:.4g} "
            f"rpm per ms); {len(f.crossings_s)} crossing(s) in the data"
            + (f", first at {f.crossings_s[0]:.6f} s" if len(f.crossings_s) > 1 else ""))


def report_text(pr: PaperRun, load_torque_Nm: float) -> str:
    """What ``twin paper`` prints."""
    m = pr.phase1.model
    L = []
    L.append(f"paper's four-coordinate model (Eqs. 20-21): q = [{' '.join(m.coords)}], new gear {m.to_gear}, "
             f"t- = {pr.phase1.t_minus_s:g} s")
    L.append("  gear ratios: " + ", ".join(f"{g} {r:.4f}" for g, r in pr.gear_ratios.items())
             + f"   (paper Sec. 4.1: {PAPER_GEAR_RATIOS[0]:g}:1 and {PAPER_GEAR_RATIOS[1]:g}:1)")
    L.append(f"  M = diag({', '.join(f'{x:.6g}' for x in np.diag(m.M))}) kg m^2 (Eq. 20, Table 5)")
    L.append(f"  T (w = [{' '.join(m.independent)}])      ours                    paper Eq. 21")
    for i, c in enumerate(m.coords):
        ours = "  ".join(f"{x:9.4f}" for x in m.T[i])
        theirs = "  ".join(f"{x:6.2f}" for x in PAPER_T_EQ21[i]) if i < len(PAPER_T_EQ21) else ""
        L.append(f"    {c:<10} {ours}      {theirs}")
    for (name, coefs), theirs in zip(m.tau_coefficients().items(), PAPER_TAU_EQ21):
        ours = " ".join(f"{v:+.4f} {k}" for k, v in coefs.items() if v)
        paper = " ".join(f"{v:+.2f} {k}" for k, v in theirs.items() if v)
        L.append(f"  {name} = {ours}    (paper: {paper})")
    T_printed = np.array(PAPER_T_EQ21)
    L.append(f"  I0 = T^T M T = {_fmt_matrix(m.I0)} kg m^2 (not printed in the paper; Eq. 20's M with Eq. 21's "
             f"printed T gives {_fmt_matrix(T_printed.T @ m.M @ T_printed)})")
    L.append(f"  full model (planets included), {m.to_gear} in its independent coordinate(s) "
             f"{', '.join(m.independent_full)}: I0 = {_fmt_matrix(m.I0_full)} kg m^2")
    for label, ev in (("phase 1, paper's interval", pr.paper_interval_event), ("phase 1, interval used", pr.event)):
        if label.endswith("used") and ev.interval_s == pr.paper_interval_event.interval_s:
            continue
        L.append(f"{label}: {ev.interval_s:.6f} s from t- = {ev.t_minus_s:g} s")
        L.append("  iota_0 = " + ", ".join(f"{k} {v:.6g}" for k, v in ev.impulse_Nms.items()) + " N m s;  "
                 "torque impulses " + ", ".join(f"{k} {v:.6g}" for k, v in ev.f_impulse_Nms.items()) + " N m s")
        L.append("  dw = I0^-1 iota_0 (Eq. 11): " + ", ".join(f"{k} {v:.6g}" for k, v in ev.dw_rad_s.items())
                 + f" rad/s   (paper Eq. 22: {PAPER_DW_RAD_S[0]}, {PAPER_DW_RAD_S[1]} rad/s)")
        L.append("  member jumps T dw: " + ", ".join(f"{k} {v:.6g} rad/s ({v * RPM_PER_RAD_S:.4f} rpm)"
                                                      for k, v in ev.member_jump_rad_s.items()))
        L.append("  d(dw)/d(dt) = I0^-1 tau(t- + dt): " + ", ".join(
            f"{k} {v:.6g}" for k, v in ev.sensitivity_rad_s_per_s.items()) + " rad/s per s; members: " + ", ".join(
            f"{k} {v:.6g}" for k, v in ev.member_sensitivity_rad_s_per_s.items() if k in m.coords))
    L.append(f"event-interval fit (Fig. 6 iteration from {pr.options.event_interval_s:g} s), scenario's reading: "
             f"{pr.fit.member} = {pr.fit.target_rad_s:g} rad/s: {_fmt_fit(pr.fit)}")
    L.append("  the four readings of Eq. (22):")
    for f in pr.readings:
        L.append(f"    {f.member:<8} {f.target_rad_s:>7g} rad/s  [{f.reading}]")
        L.append(f"             {_fmt_fit(f)}")
    if pr.fit.reachable:
        dt = pr.fit.interval_s
        lo, hi = max(dt - 1e-3, 0.0), min(dt + 1e-3, pr.phase1.max_interval_s)
        L.append(f"  sensitivity, finite: {pr.fit.member} jump {pr.phase1.member_jump(pr.fit.member, lo):.6g} rad/s at "
                 f"{lo:.6f} s, {pr.phase1.member_jump(pr.fit.member, hi):.6g} rad/s at {hi:.6f} s")
    c = eq22_consistency(m, pr.gear_ratios, load_torque_Nm)
    L.append("Eq. (22) read with the paper's own Eqs. (11), (20), (21):")
    L.append(f"  rpm and rad/s agree: {PAPER_DW_RPM[0]} rpm = {c['rpm_rad_s_agree'][0]:.5f} rad/s, "
             f"{PAPER_DW_RPM[1]} rpm = {c['rpm_rad_s_agree'][1]:.5f} rad/s")
    L.append(f"  sun / carrier jump = {c['sun_over_carrier']:.4f}, but in {m.to_gear} they are tied in the ratio "
             f"{c['gear_ratio_new_gear']:.4f} (a sun jump of {PAPER_DW_RAD_S[0]} rad/s moves the carrier by "
             f"{c['carrier_jump_if_sun_jump_in_new_gear_rad_s']:.4f} rad/s)")
    L.append("  as dw of Eq. 21's w, the member jumps would be " + ", ".join(
        f"{k} {v:.4f}" for k, v in c["member_jumps_if_dw_is_w_of_eq21_rad_s"].items()) + " rad/s")
    L.append(f"  impulse I0 dw = {c['implied_impulse_Nms'][0]:.5g}, {c['implied_impulse_Nms'][1]:.5g} N m s; over "
             f"{PAPER_EVENT_INTERVAL_S} s a mean tau of {c['implied_mean_tau_Nm'][0]:.4g}, "
             f"{c['implied_mean_tau_Nm'][1]:.4g} N m: tau_d = {c['implied_mean_tau_d_Nm']:.4g} N m on average, "
             f"tau_r2 = {c['implied_tau_r2_capacity_Nm']:.4g} N m")
    if pr.phase2 is not None:
        p2 = pr.phase2
        L.append(f"phase 2: jump '{p2.source}'" + (f" (interval {p2.interval_s:.6f} s)" if p2.interval_s else "")
                 + f" added at t = {p2.t_jump_s:g} s (shift + {pr.options.jump_delay_s:g} s)")
        L.append("  requested " + ", ".join(f"{k} {v:.6g}" for k, v in p2.requested_rad_s.items())
                 + " rad/s; used " + ", ".join(f"{k} {v:.6g}" for k, v in p2.used_rad_s.items())
                 + "; dropped " + (", ".join(f"{k} {v:.6g}" for k, v in p2.dropped_rad_s.items()) or "none"))
        L.append("  applied: " + ", ".join(f"{k} {v:.6g} rad/s ({v * RPM_PER_RAD_S:.4f} rpm)"
                                          for k, v in p2.applied_rad_s.items()))
        L.append("  input vs phase 1 after the jump: " + _fmt_values(p2.recovery))
    return "\n".join(L)
