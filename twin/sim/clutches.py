"""Clutches during a run: when each lock closes and opens, and the torque each clutch applies.

Every clutch is a named lock (a tendon equality on its slip tendon ``slip_<clutch>``) and an
actuator on the same tendon (its slipping torque). How a commanded clutch behaves follows from its
engagement (layout) and the scenario's clutch model:

* ``friction`` engagement under the ``ideal`` model (or with an impulsive interval): the lock
  closes at once; its capacity is not used (an ideal lock holds any torque);
* ``friction`` under the ``friction`` model: the clutch slips at its (kinetic) capacity against the
  slip until the slip stops, then its lock closes. The step in which the slip would pass zero is
  taken again with the friction torque that stops the slip at the end of that step (MuJoCo's step
  is linear in an applied torque; the torque comes from probe steps of MuJoCo itself), so the slip
  never reverses within a step and friction never does positive work, however stiff the capacity.
  A locked friction clutch holds at most its static capacity (``static_ratio`` x capacity): a step
  whose lock force exceeds it is taken again with the lock open and the clutch slipping at its
  capacity (break-away), until its slip stops again;
* ``dog``: closes (an ideal lock) once its slip speed is inside its window;
* ``synchro``: engages as a friction clutch (no friction curve), and once locked never breaks away;
* ``one_way``: free while its slip speed is positive, it locks when the slip reaches zero and frees
  when its lock force would turn negative (it holds only against negative slip).

The bank does work per step only while a clutch slips, waits, ramps, holds near its capacity or
has just changed (``busy``); otherwise the run loop compares each breakable lock's force with
WATCH_FRACTION of its static capacity (``limits``), one scalar comparison per lock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

# A breakable lock holding more than this fraction of its static capacity is watched: the state
# before each step is kept so that a step over the capacity can be taken again. Between events the
# holding torque changes by far less than 20% of the capacity in one step (the PI and the load are
# smooth); every change of the constraint set or of a clutch torque (shifts, locks, releases)
# watches every breakable lock for the next step (ClutchBank._touch).
WATCH_FRACTION = 0.8
# A lock's energy check spans this many lock time constants (a critically damped lock keeps
# (1 + 20) e^-20 = 4e-8 of its error then; twin.io.scenario.SETTLE_TIMECONSTS).
SETTLE_TIMECONSTS = 20.0
IMPULSIVE_TIMECONSTS = 6.0

LOCKED, SLIPPING, OPEN, WAITING = "locked", "slipping", "open", "waiting"
_STATE = mujoco.mjtState.mjSTATE_INTEGRATION
_EQUALITY = int(mujoco.mjtConstraint.mjCNSTR_EQUALITY)


@dataclass
class Engagement:
    """One closing of a clutch: from the run's start (a clutch of the initial gear) or a shift's
    command, to its release (or the end of the run). Steps index the run's arrays."""

    clutch: str
    kind: str                             # engagement: friction, dog, one_way
    command_s: float | None               # None: closed from the start
    k_start: int
    modes: list[tuple[int, str]] = field(default_factory=list)   # (first step, mode)
    breakaways: list[int] = field(default_factory=list)
    frees: list[int] = field(default_factory=list)          # a one-way clutch's lock opening on torque reversal
    ramp_open: int | None = None           # an off-going clutch's lock opening on its capacity ramp
    ramp_command_s: float | None = None    # the shift that ramps it down
    k_release: int | None = None
    late_overload_Nm: float = 0.0         # a lock force over capacity in an unwatched step (then released)
    profile: tuple | None = None           # (times, capacities) of a shift's capacity profile it follows

    @property
    def locks(self) -> list[int]:
        return [k for k, m in self.modes if m == LOCKED]


@dataclass
class LockEvent:
    clutch: str
    k: int                 # first step with the lock closed
    settle_steps: int      # its settling time, in steps
    elastic_J: list[float] = field(default_factory=list)   # soft-constraint energy before, after


class ClutchBank:
    """The clutches of one run (layout order) and their state machine; see the module docstring."""

    def __init__(self, spec, model: mujoco.MjModel, plant, d: mujoco.MjData):
        self.spec, self.m, self.p, self.d = spec, model, plant, d
        self.h = spec.timestep_s
        layout = spec.layout
        self.names = [c.name for c in layout.clutches]
        n = self.n = len(self.names)
        self.kind = [c.engagement for c in layout.clutches]
        ideal = spec.clutch_model == "ideal" or spec.impulsive_interval_s is not None
        self.breakable = [k == "friction" and not ideal for k in self.kind]
        self.cap0 = [float(spec.params[c.capacity]) for c in layout.clutches]
        self.curve = spec.friction_curve
        self.window = [float(spec.params[c.slip_window]) if c.engagement == "dog" else 0.0 for c in layout.clutches]
        self.act = [int(a) for a in plant.act_clutch]
        self.actadr = [int(model.actuator_actadr[a]) for a in self.act]
        self.lock_id = [plant.lock[c] for c in self.names]
        self.slip_dofs, self.slip_coefs = [], []
        for c in self.names:
            t = plant.slip[c]
            adr, num = model.tendon_adr[t], model.tendon_num[t]
            self.slip_dofs.append(model.jnt_dofadr[model.wrap_objid[adr:adr + num]].copy())
            self.slip_coefs.append(model.wrap_prm[adr:adr + num].copy())
        self.mode = [OPEN] * n
        self.sigma = [0.0] * n          # the slip direction a slipping clutch's friction opposes
        self.profile: list[tuple[np.ndarray, np.ndarray] | None] = [None] * n
        self.shift_of = [None] * n      # the ShiftRecord a clutch engages for
        self.current: list[Engagement | None] = [None] * n
        self.log: list[Engagement] = []
        self.lock_events: list[LockEvent] = []
        self.probes: dict[int, list[LockEvent]] = {}
        self.pending: dict[int, list[tuple[int, object]]] = {}
        self.first_part: dict[int, float] = {}
        self.ramped: dict[int, tuple[object, set[int]]] = {}   # id(rec) -> (rec, off-going still closed)
        self.offramp: set[int] = set()  # off-going clutches following a capacity ramp
        self.edges: set[int] = set()    # steps where a shift's torque intervention starts or ends
        self.watched: set[int] = set()
        self.limits: list[tuple[int, float]] = []
        self.buf = np.empty(mujoco.mj_stateSize(model, _STATE))
        self.saved = False
        self.step_setup: list = []
        self.s0 = [0.0] * n
        self.rows = np.full(n, -1)
        self.has_row = self.rows >= 0
        self.rows_sel = self.rows[self.has_row]
        self.rows_stale = True
        self.busy = True
        self.delay_steps = int(math.floor(spec.engage_delay_s / self.h + 1e-9))
        part = 1.0 - (spec.engage_delay_s / self.h - self.delay_steps)
        self.delay_part = 1.0 if part < 1e-9 else part
        for i, c in enumerate(self.names):
            d.eq_active[self.lock_id[i]] = 1 if c in layout.gears[spec.initial_gear] else 0
            model.eq_data[self.lock_id[i], 0] = 0.0
            if c in layout.gears[spec.initial_gear]:
                self._begin(i, None, 0)
                self._set_mode(i, LOCKED, 0)
                if self.breakable[i]:
                    self.watched.add(i)

    # ----- helpers -----------------------------------------------------------------------------
    def slip(self, i: int) -> float:
        """The slip speed now (from the velocities; ``ten_velocity`` lags a step after mj_step)."""
        return float(self.d.qvel[self.slip_dofs[i]] @ self.slip_coefs[i])

    def capacity(self, i: int, k: int) -> float:
        """Kinetic capacity at step k (its shift profile, else its parameter)."""
        prof = self.profile[i]
        if prof is None:
            return self.cap0[i]
        return float(np.interp(k * self.h, prof[0], prof[1]))

    def kinetic(self, i: int, k: int, slip: float) -> float:
        """The slipping torque at step k and slip speed ``slip``: the capacity, shaped by the friction curve."""
        cap = self.capacity(i, k)
        return cap if self.curve is None or self.kind[i] != "friction" else cap * self.curve.factor(slip)

    def static(self, i: int, k: int) -> float:
        return self.spec.static_ratio * self.capacity(i, k)

    def _set_mode(self, i: int, mode: str, k: int) -> None:
        self.mode[i] = mode
        if self.current[i] is not None:
            self.current[i].modes.append((k, mode))

    def _begin(self, i: int, command_s: float | None, k: int) -> None:
        eng = Engagement(self.names[i], self.kind[i], command_s, k)
        self.current[i] = eng
        self.log.append(eng)

    def _force_now(self, i: int, u: float, *, hold: bool = False) -> None:
        """The clutch's torque in the step about to be taken (of a filtered actuator: its state);
        ``hold``: the control too, so that it stays there."""
        if self.actadr[i] >= 0:
            self.d.act[self.actadr[i]] = u
            if hold:
                self.d.ctrl[self.act[i]] = u
        else:
            self.d.ctrl[self.act[i]] = u

    def _zero(self, i: int) -> None:
        self.d.ctrl[self.act[i]] = 0.0
        if self.actadr[i] >= 0:
            self.d.act[self.actadr[i]] = 0.0

    def _touch(self) -> None:
        """The constraint set or a clutch torque changed: every lock's force may jump in the next
        step (a released lock's share moves onto the others, an on-coming clutch's torque or a new
        lock's impulse passes through them), so every breakable lock is watched there."""
        self.rows_stale = True
        self.busy = True
        self.watched.update(i for i in range(self.n) if self.breakable[i] and self.mode[i] == LOCKED)

    def _close(self, i: int, k: int) -> None:
        """Close clutch i's lock at the current state, which is the start of step k."""
        self._zero(i)
        self.p.close_lock(self.d, self.names[i])
        self._set_mode(i, LOCKED, k)
        rec = self.shift_of[i]
        if rec is not None:
            rec.k_locked.setdefault(self.names[i], k)
        tc = float(self.m.eq_solref[self.lock_id[i], 0])
        ev = LockEvent(self.names[i], k, max(1, int(math.ceil(SETTLE_TIMECONSTS * tc / self.h))))
        ev.elastic_J.append(self._elastic())
        self.lock_events.append(ev)
        self.probes.setdefault(k + ev.settle_steps, []).append(ev)
        if self.breakable[i]:
            self.watched.add(i)
        self._touch()

    def _open(self, i: int, k: int, mode: str) -> None:
        self.d.eq_active[self.lock_id[i]] = 0
        self._set_mode(i, mode, k)
        self._opened(i, k)
        self._touch()

    def _opened(self, i: int, k: int) -> None:
        """An off-going clutch of a shift with profiles has opened: the shift's jump starts once all have."""
        for key, (rec, closed) in list(self.ramped.items()):
            if i in closed:
                closed.discard(i)
                if not closed:
                    rec.k_switch = k
                    del self.ramped[key]

    def _elastic(self) -> float:
        """Energy held by the soft constraints in the last step (1/2 |force x violation| over their rows)."""
        d, n = self.d, self.d.nefc
        return float(0.5 * np.abs(d.efc_force[:n] * d.efc_pos[:n]).sum())

    def _refresh_rows(self) -> None:
        """Each lock's row in efc_force, from the step just taken (by type and id, never by position)."""
        d = self.d
        first: dict[int, int] = {}   # equality id -> its first row
        for r, (kind, e) in enumerate(zip(d.efc_type[:d.nefc].tolist(), d.efc_id[:d.nefc].tolist())):
            if kind == _EQUALITY and e not in first:
                first[e] = r
        self.rows = np.array([first.get(e, -1) for e in self.lock_id], dtype=int)
        self.has_row = self.rows >= 0
        self.rows_sel = self.rows[self.has_row]
        self.rows_stale = False

    def _lock_force(self, i: int) -> float:
        r = self.rows[i]
        return float(self.d.efc_force[r]) if r >= 0 else 0.0

    # ----- commands --------------------------------------------------------------------------
    def shift(self, k: int, cmd, rec) -> None:
        """A shift command before step k: release (or ramp down) the off-going, engage the on-coming."""
        profiles = {p.clutch: p for p in cmd.capacity}
        ramped = set()
        for c in rec.offgoing:
            i = self.names.index(c)
            prof = profiles.get(c)
            if prof is not None and self.mode[i] in (LOCKED, SLIPPING):
                self.profile[i] = (cmd.t_s + np.asarray(prof.t_s), np.asarray(prof.capacity_Nm, dtype=float))
                self.offramp.add(i)
                self.current[i].ramp_command_s = cmd.t_s
                self.current[i].profile = self.profile[i]
                if self.mode[i] == LOCKED:
                    ramped.add(i)
                    self.watched.add(i)
            else:
                self.release(i, k)
        if ramped:
            self.ramped[id(rec)] = (rec, ramped)
        if cmd.intervention is not None:   # the drive torque steps there: watch the locks
            for t in (cmd.intervention.start_s, cmd.intervention.end_s):
                self.edges.add(int(math.ceil((cmd.t_s + t) / self.h - 1e-9)))
        for c in rec.oncoming:
            i = self.names.index(c)
            prof = profiles.get(c)
            self.profile[i] = None if prof is None else (cmd.t_s + np.asarray(prof.t_s),
                                                         np.asarray(prof.capacity_Nm, dtype=float))
            self.shift_of[i] = rec
            self._begin(i, cmd.t_s, k)
            self.current[i].profile = self.profile[i]
            if self.spec.engage_delay_s > 0:
                self.pending.setdefault(k + self.delay_steps, []).append((i, rec))
            else:
                self.engage(i, k)
        self._touch()

    def release(self, i: int, k: int) -> None:
        self.d.eq_active[self.lock_id[i]] = 0
        self._zero(i)
        self.profile[i] = None
        self.offramp.discard(i)
        self.watched.discard(i)
        self.first_part.pop(i, None)
        if self.current[i] is not None:
            if self.mode[i] != OPEN:
                self._set_mode(i, OPEN, k)
            self.current[i].k_release = k
            self.current[i] = None
        self.mode[i] = OPEN
        self._opened(i, k)
        self._touch()

    def engage_due(self, k: int, gear_clutches) -> None:
        """Delayed engagements due at step k (a clutch released again meanwhile is passed over)."""
        for i, _ in self.pending.pop(k, ()):
            if self.names[i] in gear_clutches and self.current[i] is not None:
                self.engage(i, k)
                if self.mode[i] == SLIPPING and self.delay_part < 1.0:
                    # a delay that is not a whole number of steps: the first step's torque is scaled
                    # by the part of the step that is left (the response is continuous in the delay)
                    self.first_part[i] = float(self.d.ctrl[self.act[i]])
                    self.d.ctrl[self.act[i]] *= self.delay_part
        self._touch()

    def engage(self, i: int, k: int) -> None:
        spec = self.spec
        if self.kind[i] == "friction" and spec.impulsive_interval_s is not None:
            # stop the ring within the interval: 6 time constants of a critically damped lock, after
            # which (1 + 6) e^-6 = 1.7% of the slip speed is left
            self.m.eq_solref[self.lock_id[i]] = (spec.impulsive_interval_s / IMPULSIVE_TIMECONSTS, 1.0)
        s = self.slip(i)
        if self.kind[i] == "dog":
            self._close(i, k) if abs(s) <= self.window[i] else self._set_mode(i, WAITING, k)
        elif self.kind[i] == "one_way":
            self._close(i, k) if s <= 0.0 else self._set_mode(i, WAITING, k)
        elif spec.clutch_model == "ideal" or spec.impulsive_interval_s is not None or s == 0.0:
            self._close(i, k)
        else:
            self.sigma[i] = math.copysign(1.0, s)
            self.d.ctrl[self.act[i]] = -self.sigma[i] * self.kinetic(i, k, s)
            self._set_mode(i, SLIPPING, k)
        self.busy = True

    # ----- the step --------------------------------------------------------------------------
    def before_step(self, k: int) -> None:
        """Just before step k (while busy): this step's slipping torques; keep the state for a retake."""
        if k in self.edges:
            self.edges.discard(k)
            self.state_changed()
        need = bool(self.watched)
        for i in range(self.n):
            mode = self.mode[i]
            if mode in (SLIPPING, WAITING):
                self.s0[i] = self.slip(i)
            if mode == SLIPPING:
                need = True
                if (self.profile[i] is not None or self.curve is not None) and i not in self.first_part:
                    self.d.ctrl[self.act[i]] = -self.sigma[i] * self.kinetic(i, k, self.s0[i])
        if need:
            mujoco.mj_getState(self.m, self.d, self.buf, _STATE)
        self.saved = need
        self.step_setup = []

    def _retake(self, setup=None) -> None:
        """Step k again from its saved start, with this step's break-aways and ``setup`` applied."""
        mujoco.mj_setState(self.m, self.d, self.buf, _STATE)
        for f in self.step_setup:
            f()
        if setup is not None:
            setup()
        mujoco.mj_step(self.m, self.d)

    def after_step(self, k: int) -> None:
        """After step k (while busy): break-aways and stops (retaking the step), dog and one-way
        locks, the end of ramps; then whether the bank stays busy."""
        if self.rows_stale:
            self._refresh_rows()
        if self.saved:
            self._breakaways(k)
            self._stops(k)
        for i in range(self.n):
            mode, kind = self.mode[i], self.kind[i]
            if mode == WAITING:
                s1 = self.slip(i)
                if kind == "dog" and (abs(s1) <= self.window[i] or s1 * self.s0[i] < 0):
                    self._close(i, k + 1)
                elif kind == "one_way" and s1 <= 0.0:
                    self._close(i, k + 1)
            elif mode == LOCKED and kind == "one_way" and self._lock_force(i) < 0.0:
                self.current[i].frees.append(k + 1)
                self._open(i, k + 1, WAITING)
            if i in self.offramp:
                prof = self.profile[i]   # an off-going ramp: open once it is over and at zero
                if (k + 1) * self.h >= prof[0][-1] - 1e-12 and prof[1][-1] <= 0.0:
                    self.release(i, k + 1)
        if self.first_part:
            for i, full in self.first_part.items():
                if self.mode[i] == SLIPPING:
                    self.d.ctrl[self.act[i]] = full
            self.first_part.clear()
        for ev in self.probes.pop(k + 1, ()):
            ev.elastic_J.append(self._elastic())
        self._settle(k)

    def _settle(self, k: int) -> None:
        """Which locks stay watched, and whether anything needs the bank in the next step."""
        for i in list(self.watched):
            if self.mode[i] != LOCKED:
                self.watched.discard(i)
            elif self.profile[i] is None and abs(self._lock_force(i)) <= WATCH_FRACTION * self.static(i, k) \
                    and not self.rows_stale:
                self.watched.discard(i)
        self.limits = [(i, WATCH_FRACTION * self.static(i, k)) for i in range(self.n)
                       if self.breakable[i] and self.mode[i] == LOCKED and i not in self.watched]
        self.busy = (self.rows_stale or bool(self.watched) or bool(self.probes) or bool(self.pending) or bool(self.edges)
                     or any(m in (SLIPPING, WAITING) for m in self.mode)
                     or any(self.kind[i] == "one_way" and self.mode[i] == LOCKED for i in range(self.n)))

    def state_changed(self) -> None:
        """The state was set from outside (a state event): watch every breakable lock for a step."""
        self.watched.update(i for i in range(self.n) if self.breakable[i] and self.mode[i] == LOCKED)
        self.limits = []
        self.busy = True

    def near_capacity(self, k: int, i: int, force: float) -> None:
        """The run loop saw lock i's force of step k above WATCH_FRACTION of its static capacity."""
        static = self.static(i, k)
        if abs(force) > static:   # over it in a step that was not kept: break away from the next step
            self.current[i].late_overload_Nm = max(self.current[i].late_overload_Nm, abs(force) - static)
            self._breakaway(i, k + 1, force)
            self._force_now(i, math.copysign(self.capacity(i, k + 1), force), hold=True)
        self.watched.add(i)
        self.limits = [(j, lvl) for j, lvl in self.limits if j != i]
        self.busy = True

    def _breakaway(self, i: int, k: int, force: float) -> None:
        """Lock i opens at step k under ``force``; it slips from there against the slip that force held."""
        self.d.eq_active[self.lock_id[i]] = 0
        self.sigma[i] = -math.copysign(1.0, force)   # the slip grows against the lock's force
        if i in self.offramp:
            self.current[i].ramp_open = k
        else:
            self.current[i].breakaways.append(k)
        self._set_mode(i, SLIPPING, k)
        self._opened(i, k)
        self._touch()

    def _breakaways(self, k: int) -> None:
        """Watched locks whose force in step k exceeded their static capacity: take the step again
        with those locks open, slipping at their capacity (again, if that overloads another lock)."""
        broken: list[tuple[int, float]] = []
        for _ in range(self.n):
            over = []
            for i in self.watched:
                if self.mode[i] == LOCKED and self.breakable[i]:
                    f = self._lock_force(i)
                    if abs(f) > self.static(i, k):
                        over.append((i, f))
            if not over:
                return
            for i, f in over:
                self._breakaway(i, k, f)
            broken += over

            def setup():
                for i, f in broken:
                    self.d.eq_active[self.lock_id[i]] = 0
                    self._force_now(i, math.copysign(self.capacity(i, k), f), hold=True)
                    self.s0[i] = self.slip(i)
            self.step_setup = [setup]
            self._retake()
            self._refresh_rows()

    def _stops(self, k: int) -> None:
        """Slipping friction clutches whose slip reached zero in step k: retake the step with the
        torque that stops each slip at its end (from probe steps), then close their locks."""
        cross, stuck = [], []
        for i in range(self.n):
            if self.mode[i] != SLIPPING or self.capacity(i, k) <= 0.0:
                if self.mode[i] == SLIPPING and self.slip(i) * self.sigma[i] < 0.0:
                    self.sigma[i] = -self.sigma[i]   # no capacity: the slip turns freely
                continue
            a0, a1 = self.s0[i] * self.sigma[i], self.slip(i) * self.sigma[i]
            if a0 > 0.0 and a1 <= 0.0:
                cross.append(i)
            elif a0 <= 0.0 and a1 < a0:
                stuck.append(i)   # just broken away and the friction wins: it sticks again
        d = self.d
        free = [i for i in cross if d.actuator_force[self.act[i]] == 0.0]   # no torque yet (a filtered rise)
        cross = [i for i in cross if i not in free]
        if cross:
            u_full = np.array([d.actuator_force[self.act[i]] for i in cross])
            s_full = np.array([self.slip(i) for i in cross])

            def forces(u):   # the other clutches keep their torques: the restored state has them
                for i, ui in zip(cross, u):
                    self._force_now(i, ui)
            G = np.empty((len(cross), len(cross)))
            for j in range(len(cross)):
                u = u_full.copy()
                u[j] = 0.0
                self._retake(lambda u=u: forces(u))
                G[:, j] = (s_full - np.array([self.slip(i) for i in cross])) / u_full[j]
            u_star = u_full + np.linalg.lstsq(G, -s_full, rcond=None)[0]
            u_star = np.where(u_star * u_full > 0, np.minimum(np.abs(u_star), np.abs(u_full)), 0.0) * np.sign(u_full)
            self._retake(lambda: forces(u_star))
            self._refresh_rows()
        for i in cross + stuck + free:
            self._close(i, k + 1)
