"""The ``reduced_ode`` rig: no MuJoCo at all. The train is the reduced model of
:mod:`twin.model.reduced` (mass matrix M of the joint coordinates, planets on their carriers; the
closed locks and the meshes eliminated by the topology's complement T, v = T w), integrated by
:func:`scipy.integrate.solve_ivp` between the shift commands, with an event at every slipping
clutch's zero slip:

    (T^T M T) dw/dt = T^T f(t, v),   f = e_in u - e_out (load + c_load v_out) - C v + friction terms

* the drive is a continuous PI on the input speed (its integral a state of the ODE), clamped to the
  torque limit;
* a shift releases the off-going locks at the command instant; an on-coming friction clutch
  applies its capacity against its slip until the slip's zero crossing (an event located by the
  solver, not a timestep); there it locks if the torque the lock would have to hold (the lock's
  Lagrange multiplier under the applied forces) is within its capacity, else it slips on the
  other way. An ideal clutch locks at once, by the impulse-momentum jump with zero impulse;
* effects are the rig's own: drag on every open or slipping clutch (viscous on its slip speed),
  load viscosity, Coulomb bearing friction regularized as F tanh(w / w_c), an inertia error, the
  on-coming capacity arriving late and rising as 1 - exp(-t / ramp), and sensor delay. The rig
  cannot represent shaft compliance, backlash or an impulsive lock: asked for them it raises
  :class:`twin.errors.TwinInputError`.

The sensors are the bench's documented chain read from the exact angles
(:func:`twin.rig.zoo.sensors.encoder_channels`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np
from scipy.integrate import solve_ivp

from twin.effects import EffectInstance
from twin.errors import TwinRunError
from twin.model.reduced import build_reduced, jump_general
from twin.rig.testbench import SensorChain, Tolerances
from twin.rig.zoo import common
from twin.rig.zoo.sensors import draw_latencies, encoder_channels

NAME = "reduced_ode"
SUPPORTED = ("clutch_drag", "load_viscous", "bearing_friction", "inertia_error", "clutch_lag", "sensor_delay")


@dataclass(frozen=True, kw_only=True)
class OdeConfig:
    method: str = "LSODA"
    rtol: float = 1e-10
    atol: float = 1e-10
    max_step_s: float = 0.01
    coulomb_speed_rad_s: float = 0.01   # regularization of bearing friction: F tanh(w / this)
    static_ratio: float = 1.0           # a lock holds up to this times the clutch's capacity


@dataclass(frozen=True, kw_only=True)
class OdePhysics:
    """The rig's physics beyond the nominal train, from the effects."""

    drag: float = 0.0                                  # N m s/rad on each open or slipping clutch
    load_viscous: float = 0.0                          # N m s/rad
    coulomb: tuple[tuple[str, float], ...] = ()        # (member, N m)
    inertia: tuple[tuple[str, float], ...] = ()        # (member, factor)
    engage_delay_s: float = 0.0
    ramp_s: float = 0.0


def physics_of(effects: Sequence[EffectInstance], layout) -> OdePhysics:
    common.check_supported(effects, SUPPORTED, NAME)
    p = OdePhysics()
    side = {"input": layout.input, "output": layout.output}
    for e in effects:
        v = e.values
        if e.id == "clutch_drag":
            p = replace(p, drag=p.drag + v["drag_Nms_per_rad"])
        elif e.id == "load_viscous":
            p = replace(p, load_viscous=p.load_viscous + v["c_Nms_per_rad"])
        elif e.id == "bearing_friction":
            p = replace(p, coulomb=p.coulomb + ((side[e.options["member"]], v["torque_Nm"]),))
        elif e.id == "inertia_error":
            p = replace(p, inertia=p.inertia + ((e.options["member"], v["factor"]),))
        elif e.id == "clutch_lag":
            p = replace(p, engage_delay_s=v["delay_s"], ramp_s=v["ramp_s"])
    return p


class _Train:
    """The reduced train with its applied forces and, per set of closed locks, its complement."""

    def __init__(self, spec, phys: OdePhysics, cfg: OdeConfig):
        layout, params = spec.layout, spec.params
        changes = {}
        for member, factor in phys.inertia:   # the member's own inertia, not its planets'
            for g in next(m for m in layout.members if m.name == member).gears:
                changes[g.inertia] = changes.get(g.inertia, params[g.inertia]) * factor
        self.red = build_reduced(layout, params.replace(**changes))
        self.layout, self.phys, self.cfg = layout, phys, cfg
        n = len(self.red.coords)
        self.i_in, self.i_out = self.red.index(layout.input), self.red.index(layout.output)
        self.damping = np.zeros(n)
        for m in layout.members:
            if m.damping:
                self.damping[self.red.index(m.name)] = params[m.damping]
        self.coulomb = [(self.red.index(m), f) for m, f in phys.coulomb]
        self.rows = {c.name: self.red.clutch_row(c.name) for c in layout.clutches}
        self.capacity = {c.name: params[c.capacity] for c in layout.clutches}
        ctl = spec.controller
        self.kp, self.ki, self.limit, self.w_set = ctl.kp, ctl.ki, ctl.torque_limit_Nm, ctl.set_speed_rad_s
        self.load = spec.load_torque_Nm
        self._basis: dict[frozenset, tuple[np.ndarray, np.ndarray]] = {}

    def basis(self, closed: frozenset) -> tuple[np.ndarray, np.ndarray]:
        """(T, G) with v = T w and dw/dt = G f."""
        if closed not in self._basis:
            T = self.red.complement(self.red.topology(tuple(sorted(closed))))
            G = np.linalg.solve(T.T @ self.red.M @ T, T.T) if T.shape[1] else np.zeros((0, len(self.red.coords)))
            self._basis[closed] = (T, G)
        return self._basis[closed]

    def motor(self, v_in, z):
        return np.clip(self.kp * (self.w_set - v_in) + self.ki * z, -self.limit, self.limit)

    def forces(self, t: float, v: np.ndarray, u: float, closed: frozenset, slipping: dict) -> np.ndarray:
        """Applied generalized forces: drive, load, bearings, clutch drag and slipping torques."""
        f = -self.damping * v
        f[self.i_in] += u
        f[self.i_out] -= self.load + self.phys.load_viscous * v[self.i_out]
        for i, friction in self.coulomb:
            f[i] -= friction * math.tanh(v[i] / self.cfg.coulomb_speed_rad_s)
        for c, row in self.rows.items():
            if c in closed:
                continue
            if self.phys.drag:
                f -= self.phys.drag * (row @ v) * row
            if c in slipping:
                direction, t_on = slipping[c]
                f -= direction * self.capacity_at(c, t - t_on) * row
        return f

    def capacity_at(self, clutch: str, since: float) -> float:
        ramp = self.phys.ramp_s
        return self.capacity[clutch] * (1.0 - math.exp(-max(since, 0.0) / ramp) if ramp > 0 else 1.0)

    def holding(self, closed: frozenset, v: np.ndarray, u: float, t: float, slipping: dict, clutch: str) -> float:
        """Torque the lock of ``clutch`` would hold with ``closed`` locked (its Lagrange multiplier)."""
        others = {c: s for c, s in slipping.items() if c != clutch}
        topo = self.red.topology(tuple(sorted(closed)))
        return self.red.holding_torque(topo, self.forces(t, v, u, closed, others))[clutch]


@dataclass
class _Segment:
    t0: float
    t1: float
    sol: object
    T: np.ndarray


class OdeTrace:
    """The run as a trace: the solver's dense output, segment by segment."""

    def __init__(self, train: _Train, segments: list[_Segment]):
        self.train, self.segments = train, segments
        self.starts = np.array([s.t0 for s in segments])

    def _states(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(velocities (len(t), n), rest of the state: angle in, angle out, PI integral)."""
        t = np.asarray(t, dtype=float)
        seg = np.clip(np.searchsorted(self.starts, t, side="right") - 1, 0, len(self.segments) - 1)
        v = np.empty((t.size, self.segments[0].T.shape[0]))
        rest = np.empty((t.size, 3))
        for j in np.unique(seg):
            s = self.segments[j]
            sel = seg == j
            y = np.atleast_2d(s.sol(np.clip(t[sel], s.t0, s.t1)))
            k = s.T.shape[1]
            v[sel] = (s.T @ y[:k]).T
            rest[sel] = y[k:].T
        return v, rest

    def angle(self, side: str, t: np.ndarray) -> np.ndarray:
        return self._states(t)[1][:, 0 if side == "input" else 1]

    def torque(self, t: np.ndarray) -> np.ndarray:
        v, rest = self._states(t)
        return self.train.motor(v[:, self.train.i_in], rest[:, 2])


class _Run:
    """The integration: the state (closed locks, slipping clutches, w, angles and PI integral) and
    the log of what happened at each shift."""

    def __init__(self, spec, phys: OdePhysics, cfg: OdeConfig, t_start: float):
        self.spec, self.phys, self.cfg = spec, phys, cfg
        self.train = train = _Train(spec, phys, cfg)
        red, layout = train.red, spec.layout
        self.closed = frozenset(layout.gears[spec.initial_gear])
        T, _ = train.basis(self.closed)
        if spec.start == "steady":
            v0 = red.steady_velocity(spec.initial_gear, spec.controller.set_speed_rad_s)
            f_rest = train.forces(t_start, v0, 0.0, self.closed, {})
            u0 = -float(T[:, 0] @ f_rest) / float(T[:, 0] @ red.unit(layout.input))
            z0 = (u0 - train.kp * (train.w_set - v0[train.i_in])) / train.ki
        else:
            v0, z0 = np.zeros(len(red.coords)), 0.0
        self.w = red.reduced_coordinates(T, v0) if T.shape[1] else np.zeros(0)
        self.rest = np.array([0.0, 0.0, z0])
        self.t = t_start
        self.slipping: dict[str, tuple[float, float]] = {}   # clutch -> (slip direction, engagement time)
        self.log: list[dict] = []
        self.segments: list[_Segment] = []

    def velocity(self) -> np.ndarray:
        return self.train.basis(self.closed)[0] @ self.w

    def set_closed(self, closed: frozenset, v: np.ndarray) -> None:
        self.closed = closed
        T, _ = self.train.basis(closed)
        self.w = self.train.red.reduced_coordinates(T, v) if T.shape[1] else np.zeros(0)

    def shift(self, cmd) -> list[tuple[float, str, dict]]:
        """Release the off-going locks; lock (ideal) or schedule (friction) the on-coming ones."""
        layout, red = self.spec.layout, self.train.red
        before, after = set(self.closed), set(layout.gears[cmd.to])
        entry = {"command_s": cmd.t_s, "actuated_s": self.t, "to": cmd.to, "locked_s": {}, "reversals": 0}
        self.log.append(entry)
        for c in before - after:
            self.slipping.pop(c, None)
        v = self.velocity()
        closed = frozenset(before & after)
        if self.spec.clutch_model == "ideal":
            closed = frozenset(after)
            v = jump_general(self.train.basis(closed)[0], red.M, v, np.zeros_like(v))
            entry["locked_s"].update({c: self.t for c in after - before})
        self.set_closed(closed, v)
        if self.spec.clutch_model == "ideal":
            return []
        return [(self.t + self.phys.engage_delay_s, c, entry) for c in sorted(after - before)]

    def engage(self, c: str, entry: dict) -> None:
        """An on-coming clutch starts to slip at its capacity (if it is still wanted)."""
        if c not in self.spec.layout.gears[entry["to"]] or c in self.closed or entry is not self.log[-1]:
            return
        v = self.velocity()
        s0 = float(self.train.rows[c] @ v)
        if s0 == 0.0:
            entry["locked_s"][c] = self.t
            self.set_closed(self.closed | {c}, v)
        else:
            self.slipping[c] = (math.copysign(1.0, s0), self.t)

    def integrate_to(self, t1: float) -> None:
        """Integrate to t1, stopping at every zero slip of a slipping clutch to lock it or let it
        slip on the other way."""
        train, cfg = self.train, self.cfg
        while self.t < t1:
            closed, slipping = self.closed, dict(self.slipping)
            T, _ = train.basis(closed)
            k = T.shape[1]
            names = list(slipping)
            events = [self._slip_event(c, T, k, slipping[c][0]) for c in names]
            sol = solve_ivp(self._rhs(closed, slipping), (self.t, t1), np.concatenate([self.w, self.rest]), method=cfg.method, rtol=cfg.rtol,
                            atol=cfg.atol, max_step=cfg.max_step_s, dense_output=True, events=events or None)
            if sol.status < 0:
                raise TwinRunError(f"reduced_ode rig: the solver failed at t = {sol.t[-1]:.6f} s: {sol.message}")
            if not np.all(np.isfinite(sol.y[:, -1])):
                raise TwinRunError(f"reduced_ode rig: non-finite state at t = {sol.t[-1]:.6f} s")
            self.segments.append(_Segment(self.t, float(sol.t[-1]), sol.sol, T))
            y = sol.y[:, -1]
            self.w, self.rest, self.t = y[:k], y[k:], float(sol.t[-1])
            if sol.status != 1:
                break
            for i, c in enumerate(names):
                if len(sol.t_events[i]):
                    self._zero_slip(c)

    def _rhs(self, closed: frozenset, slipping: dict):
        """d/dt [w, angle in, angle out, PI integral] with these locks closed and clutches slipping."""
        train = self.train
        T, G = train.basis(closed)
        k = T.shape[1]

        def rhs(t, y):
            v = T @ y[:k]
            u = float(train.motor(v[train.i_in], y[k + 2]))
            f = train.forces(t, v, u, closed, slipping)
            return np.concatenate([G @ f, [v[train.i_in], v[train.i_out], train.w_set - v[train.i_in]]])
        return rhs

    def _slip_event(self, c: str, T: np.ndarray, k: int, direction: float):
        row = self.train.rows[c]

        def ev(tt, y):
            return float(row @ (T @ y[:k]))
        ev.terminal, ev.direction = True, -direction
        return ev

    def _zero_slip(self, c: str) -> None:
        train = self.train
        entry = self.log[-1]
        direction, t_on = self.slipping[c]
        v = self.velocity()
        u = float(train.motor(v[train.i_in], self.rest[2]))
        hold = train.holding(self.closed | {c}, v, u, self.t, self.slipping, c)
        if abs(hold) <= self.cfg.static_ratio * train.capacity_at(c, self.t - t_on):
            del self.slipping[c]
            entry["locked_s"][c] = self.t
            v = v - (train.rows[c] @ v) / (train.rows[c] @ train.rows[c]) * train.rows[c]   # exactly zero slip
            self.set_closed(self.closed | {c}, v)
        else:
            self.slipping[c] = (-direction, t_on)
            entry["reversals"] += 1


def simulate(spec, phys: OdePhysics, cfg: OdeConfig, t_start: float) -> tuple[OdeTrace, list[dict]]:
    """Integrate the rig's run from ``t_start`` to ``spec.duration_s`` (shift times as given)."""
    run = _Run(spec, phys, cfg, t_start)
    agenda = [(s.t_s, 0, s) for s in spec.shifts]   # (time, order, what): shifts, then engagements
    while True:
        agenda.sort(key=lambda a: (a[0], a[1]))
        t_next = min(agenda[0][0], spec.duration_s) if agenda else spec.duration_s
        if t_next > run.t:
            run.integrate_to(t_next)
        if not agenda or run.t >= spec.duration_s:
            break
        _, order, item = agenda.pop(0)
        if order == 0:
            agenda += [(t_on, 1, (c, entry)) for t_on, c, entry in run.shift(item)]
        else:
            run.engage(*item)
    return OdeTrace(run.train, run.segments), run.log


def record(scenario, effects: Sequence[EffectInstance] = (), *, seed: int, conditions=None,
           chain: SensorChain = SensorChain(), tol: Tolerances = Tolerances(), config: OdeConfig = OdeConfig(),
           signature: bool = False):
    """One recording of the scenario's experiment on the reduced_ode rig: (Recording, answer)."""
    phys = physics_of(effects, scenario.layout)
    rng_rig, rng = common.streams(seed, conditions)
    base, rig, truth = common.perturbed(scenario, conditions, rng_rig, tol, 0.0)
    truth = {k: v for k, v in truth.items() if k != "timestep_s"}
    delays = common.extra_delays(effects)
    t_start = -(rig.preroll_s + common.LEAD_S + max(delays.values(), default=0.0))
    actual = draw_latencies(chain, rng)
    ts = common.sample_times(base.duration_s, chain.sample_rate_hz)
    trace, log = simulate(rig, phys, config, t_start)
    channels = encoder_channels(trace, chain, actual, rng, ts, delays)
    extra = {"events": log, "solver": dict(config.__dict__)}
    if signature:
        clean = encoder_channels(trace, chain, actual, None, ts, delays, clean=True)
        nominal_trace, _ = simulate(rig, OdePhysics(), config, t_start)
        nominal = encoder_channels(nominal_trace, chain, actual, None, ts, {}, clean=True)
        extra["signature_sigma"] = common.signature(clean, nominal, {c: chain.noise_sigma(c) for c in clean})
    documented = {"encoder_counts_per_rev": chain.encoder_counts_per_rev, "speed_latency_s": chain.speed_latency_s,
                  "torque_latency_s": chain.torque_latency_s}
    rec = common.recording(base, channels, ts, chain.sample_rate_hz, "zoo reduced_ode: reduced-model ODE", documented)
    sensor = dict(actual, **{k: getattr(chain, k) for k in ("speed_noise_rpm", "torque_noise_Nm", "torque_lsb_Nm",
                                                            "encoder_counts_per_rev")})
    return rec, common.answer(NAME, effects, truth, sensor, seed, conditions, **extra)
