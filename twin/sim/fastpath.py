"""Stretches of a run stepped inside MuJoCo (:class:`mujoco.rollout.Rollout`), not in Python.

The run's loop (:func:`twin.sim.run.run`) does Python work at a step only when something happens
there. The PI speed controller is MuJoCo's own (actuators ``motor_p``, ``motor_i``), the load a
constant control, a replayed drive torque and a shift's torque intervention open-loop controls
known in advance. The clutch bank (:mod:`twin.sim.clutches`) acts at a step only when a shift
command, a state event, a delayed engagement, an intervention's edge or an energy probe is due,
or when the state crosses a level: a slipping clutch's slip reaches zero (it is stopped and
locked), a held breakable lock's force rises to its watch level (it is watched), a watched one's
passes its static capacity (it breaks away) or falls below the watch level, a locked one-way
clutch's force turns negative (it frees). Between those steps it changes nothing (:func:`quiet`).

Such a stretch runs as rollouts on the calling thread, from the run's own ``MjData`` with its
controls, applied forces, active locks and solver warm start: the same ``mj_step`` calls from the
same state as the loop's, so the same states to the last bit. What the loop records of every step
is rebuilt from the states (:mod:`twin.sim.forces`): velocities and shaft twists are in them; the
actuator, passive and applied forces are explicit functions of them; a lock's force is the
constraint force M (v_k+1 - v_k) / h - f_k projected on that lock. At each piece's last step the
rebuilt forces are compared with MuJoCo's own, still in ``MjData``; if they differ by more than
rounding the piece is taken again in Python and the fast path is off for the rest of the run.

The levels are found in the rebuilt states and forces, within the rebuild's precision: the
stretch ends at the first step that reaches one, MuJoCo is rolled again from the piece's start up
to it (so that ``MjData`` holds that step's start with its warm start), and the loop takes that
step itself and decides. Pieces are short where a level is near (predicted from the slip's
deceleration or the fastest change of a lock's force), long where none is. A piece that warns or
goes non-finite is taken again by the loop from its start, which stops with its own message at
its own step.

It stays in Python: the sampled PI, a torque ripple, a vehicle's road load, a speed
synchronisation (each reads the state at every step), a capacity profile or friction curve (the
slipping torque changes at every step), a filtered clutch torque, a waiting dog or one-way clutch,
a redundant lock (its force is not determined by the motion), models with features whose forces
are not rebuilt (:func:`twin.sim.forces.unsupported`), and ``run(..., fast_path=False)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco import rollout

from twin.model.mjcompat import full_mass_matrix
from twin.sim.clutches import LOCKED, SLIPPING, WAITING, WATCH_FRACTION
from twin.sim.forces import LockForces, StepForces, unsupported

PIECE = 20_000   # steps per rollout call: bounds the state buffer (a few MB), costs ~30 us a call
SLIP_PIECE = 64   # the least steps per call while a clutch slips
WATCHED_PIECE = 1024   # the first call's steps while a breakable lock is held (then from how fast its force moves)
_FP = mujoco.mjtState.mjSTATE_FULLPHYSICS
_INT = mujoco.mjtState.mjSTATE_INTEGRATION
_USER = int(mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_QFRC_APPLIED | mujoco.mjtState.mjSTATE_EQ_ACTIVE)
_EQUALITY = int(mujoco.mjtConstraint.mjCNSTR_EQUALITY)
# rebuilt forces agree with MuJoCo's to this relative precision (rounding of the same operations)
# plus, for the lock forces, the rounding of the velocities through M/h (FastPath._lock_tol)
RTOL = 1e-9


class FastPath:
    """The fast path of one run (module docstring): :meth:`stretch` and :meth:`preroll`. ``stats``
    counts the steps and stretches it took, the stretches taken again in Python, and why it is off."""

    def __init__(self, model: mujoco.MjModel, d: mujoco.MjData, plant, rec: dict, drive_u: np.ndarray | None):
        self.m, self.d, self.p, self.rec, self.drive_u = model, d, plant, rec, drive_u
        self.h = model.opt.timestep
        self.stats = no_fast_path(unsupported(model))
        self.hold = -1            # steps before this one are taken in Python
        self.ahead = PIECE        # steps of the next piece of a stretch
        if self.stats["off"] is not None:
            return
        nq, nv, na = model.nq, model.nv, model.na
        self.sq, self.sv, self.sa = slice(1, 1 + nq), slice(1 + nq, 1 + nq + nv), slice(1 + nq + nv, 1 + nq + nv + na)
        self.nstate = mujoco.mj_stateSize(model, _FP)
        self.forces = StepForces(model)
        # MuJoCo >= 3.3: a rollout object on the calling thread (nthread=0: no pool to start);
        # 3.2: the module's function, which takes one model and data and runs on the calling thread
        self.roll = rollout.Rollout(nthread=0) if hasattr(rollout, "Rollout") else None
        self.saved = np.empty(mujoco.mj_stateSize(model, _INT))
        self.x0 = np.empty((1, self.nstate))
        n = min(PIECE, max(1, len(rec["frc_act"])))
        # a piece's states: its start, then the state after each of its steps (MuJoCo's output)
        self.buf = np.empty((1, n + 1, self.nstate))
        self.total = np.empty((n, nv))   # a piece's actuator, passive and applied forces
        self.M: np.ndarray | None = None
        self.locks: dict = {}

    @property
    def on(self) -> bool:
        return self.stats["off"] is None

    # ----- MuJoCo --------------------------------------------------------------------------------
    def _roll(self, n: int, control: np.ndarray | None, state: np.ndarray | None) -> None:
        """n steps of MuJoCo from ``d`` as it is (its controls, applied forces, locks, warm start)."""
        d = self.d
        mujoco.mj_getState(self.m, d, self.x0[0], _FP)
        warm = d.qacc_warmstart[None].copy()
        if self.roll is not None:
            self.roll.rollout([self.m], [d], self.x0, control, control_spec=_USER, skip_checks=True, nstep=n,
                              initial_warmstart=warm, state=state, sensordata=None, chunk_size=None)
        else:
            rollout.rollout(self.m, d, self.x0, control, control_spec=_USER, skip_checks=True, nroll=1, nstep=n,
                            initial_warmstart=warm, state=state, sensordata=None)

    def _controls(self, k0: int, n: int) -> np.ndarray | None:
        """Per-step user inputs of steps k0.. (None: the ones in ``d`` hold throughout)."""
        if self.drive_u is None:
            return None
        u = np.empty(mujoco.mj_stateSize(self.m, _USER))
        mujoco.mj_getState(self.m, self.d, u, _USER)
        c = np.repeat(u[None, None, :], n, axis=1)
        c[0, :, self.p.act_drive] = self.drive_u[k0:k0 + n]   # CTRL comes first in the user state
        return c

    def _restore(self) -> None:
        """Back to the saved state, with no warning counted (rollout leaves its own counts)."""
        mujoco.mj_setState(self.m, self.d, self.saved, _INT)
        self.d.warning.number[:] = 0
        self.d.warning.lastinfo[:] = 0

    def _clean(self, states: np.ndarray) -> bool:
        """No MuJoCo warning in the piece (rollout clears the counters first) and a finite state
        (the time in the state is finite too)."""
        return not self.d.warning.number.any() and bool(np.isfinite(states).all())

    def preroll(self, n: int) -> bool:
        """The preroll's n steps (nothing recorded) inside MuJoCo; False (state untouched) if they
        warned or went non-finite, for the loop to take them itself and report where."""
        if not self.on or n <= 0:
            return False
        mujoco.mj_getState(self.m, self.d, self.saved, _INT)
        self._roll(n, None, None)
        d = self.d
        if d.warning.number.any() or not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
            self._restore()
            return False
        return True

    # ----- a stretch -----------------------------------------------------------------------------
    def _lock_forces(self, bank) -> LockForces | None:
        """The lock-force projection of the current constraint set (from the last step's rows)."""
        d, m = self.d, self.m
        n = d.nefc
        types = d.efc_type[:n]
        if (types != _EQUALITY).any():
            self.stats["off"] = "constraint rows other than equalities"
            return None
        rows = bank.rows_sel
        key = (d.eq_active.tobytes(), rows.tobytes(), n)
        if key not in self.locks:
            if self.M is None:
                self.M = full_mass_matrix(m, d)
            J = np.zeros((n, m.nv))
            if mujoco.mj_isSparse(m):
                for r in range(n):
                    adr, nnz = d.efc_J_rowadr[r], d.efc_J_rownnz[r]
                    J[r, d.efc_J_colind[adr:adr + nnz]] = d.efc_J[adr:adr + nnz]
            else:
                J[:] = d.efc_J[:n * m.nv].reshape(n, m.nv)
            self.locks[key] = LockForces(self.M, self.h, J, rows)
        return self.locks[key]

    def stretch(self, k0: int, k_end: int, bank) -> int:
        """Steps k0 .. k_end - 1 inside MuJoCo, recorded into the run's arrays; returns how many were
        taken (0: step k0 is the loop's). ``d`` is left at the start of step k0 + returned."""
        if not self.on or k0 < self.hold:
            return 0
        q = quiet(bank, k0)
        if q is None:
            return 0
        if q.stop is not None:
            k_end = min(k_end, q.stop)
        if k_end <= k0:
            return 0
        locks = self._lock_forces(bank)
        if locks is None:
            return 0
        if not locks.ok:
            self.hold = k_end
            return 0
        k = k0
        self.ahead = WATCHED_PIECE if q.watched or q.one_way or bank.limits else PIECE
        while k < k_end:
            n = min(k_end - k, self._slip_piece(bank, q.slips) if q.slips else self.ahead)
            mujoco.mj_getState(self.m, self.d, self.saved, _INT)
            ok, cut = self._piece(k, n, bank, locks, q)
            if not ok:   # taken again in Python from this piece's start
                self._restore()
                self.stats["redone"] += 1
                self.hold = k_end
                break
            if cut is not None:   # the loop takes step cut (MuJoCo rolled again up to it)
                self.rec["lock"][cut:k + n] = 0.0   # the loop fills only the rows of closed locks
                self._restore()
                if cut > k:
                    self._roll(cut - k, self._controls(k, cut - k), None)
                self.hold = cut + 1
                k = cut
                break
            k += n
        if k > k0:
            self.stats["steps"] += k - k0
            self.stats["stretches"] += 1
        return k - k0

    def _slip_piece(self, bank, slips: list[int]) -> int:
        """Steps to roll while clutches slip: 90% of the steps the last step's deceleration of the
        slips would take to bring the first to zero (so that pieces shrink towards the step it does
        and a piece that passes it, cut and rolled again up to it, is short); 4 x SLIP_PIECE while
        no slip decelerates."""
        d, left = self.d, float("inf")
        for i in slips:
            rate = -bank.sigma[i] * float(d.qacc[bank.slip_dofs[i]] @ bank.slip_coefs[i]) * self.h
            if rate > 0:
                left = min(left, bank.sigma[i] * bank.slip(i) / rate)
        return 4 * SLIP_PIECE if left == float("inf") else int(min(PIECE, max(SLIP_PIECE, 0.9 * left)))

    def _piece(self, k: int, n: int, bank, locks: LockForces, q: "Quiet") -> tuple[bool, int | None]:
        """Steps k .. k + n - 1: (whether they ran clean and their rebuilt forces agree with MuJoCo's,
        the first step the bank acts in, which the loop must take, or None)."""
        d, rec, f, m = self.d, self.rec, self.forces, self.m
        end = k + n
        ctrl = self._controls(k, n)
        mujoco.mj_getState(m, d, self.buf[0, 0], _FP)
        states = self.buf[:, 1:n + 1]   # contiguous: MuJoCo writes into it
        self._roll(n, ctrl, states)
        if not self._clean(states[0]):
            return False, None
        s = self.buf[0, :n + 1]   # views: row j is the state at the start of step k + j
        qpos, qvel, act, total = s[:n, self.sq], s[:, self.sv], s[:, self.sa], self.total[:n]
        u = d.ctrl[None] if ctrl is None else ctrl[0, :, :m.nu]
        # straight into the run's arrays (rows the loop takes again are written again)
        force, qfrc = f.actuators(qpos, qvel[:-1], act[:-1], act[1:], u,
                                  out=(rec["act_force"][k:end], rec["frc_act"][k:end]))
        passive = f.passive(qpos, qvel[:-1], out=rec["frc_pas"][k:end])
        np.add(qfrc, passive, out=total)
        total += d.qfrc_applied
        lock = locks.forces(qvel, total)
        if not self._agrees(force[-1], qfrc[-1], passive[-1], lock[-1], bank, qvel):
            return False, None
        rec["qvel"][k + 1:end + 1] = qvel[1:]
        if d.qfrc_applied.any():   # the run's array starts at zero
            rec["frc_app"][k:end] = d.qfrc_applied
        if bank.rows_sel.size:
            rec["lock"][k:end, bank.has_row] = lock
        sq, sd = self.p.shaft_q, self.p.shaft_dof
        if len(sq):
            rec["twist"][k:end] = qpos[:, sq[:, 0]] - qpos[:, sq[:, 1]]
            rec["twist_rate"][k:end] = qvel[:-1, sd[:, 0]] - qvel[:-1, sd[:, 1]]
        return True, self._first_action(k, n, bank, q, qvel)

    def _first_action(self, k: int, n: int, bank, q: "Quiet", qvel: np.ndarray) -> int | None:
        """The first step of steps k .. k + n - 1 in which the bank would act: a slip reaches zero
        (it is stopped there), a watched lock's force passes its static capacity (it breaks away) or
        falls to its watch level (it is no longer watched), an unwatched one's rises to it (it is
        watched), a one-way clutch's lock force turns negative (it frees). Forces within the
        rebuild's precision of a level count as there: the loop decides."""
        first = [n]
        for i in q.slips:
            slip = np.einsum("ij,j->i", qvel[1:, bank.slip_dofs[i]], bank.slip_coefs[i])   # no threaded BLAS
            ahead = np.flatnonzero(slip * bank.sigma[i] <= 0.0)
            first.append(int(ahead[0]) if ahead.size else n)
        slip_at = min(first)
        if q.watched or bank.limits or q.one_way:
            signed = self.rec["lock"][k:k + n]
            lock = np.abs(signed)
            tol = self._lock_tol(qvel, lock)
            room = []   # (distance to the nearest level, fastest change in a step) of each lock
            for i in q.one_way:
                first.append(_first(signed[:, i] < tol, n))
                room.append((signed[:, i].min(), np.abs(np.diff(signed[:, i])).max(initial=0.0)))
            for i, level in bank.limits:
                first.append(_first(lock[:, i] > level - tol, n))
                room.append((level - lock[:, i].max(), np.abs(np.diff(lock[:, i])).max(initial=0.0)))
            for i in q.watched:
                static = bank.static(i, k)
                first.append(_first((lock[:, i] > static - tol) | (lock[:, i] <= WATCH_FRACTION * static + tol), n))
                room.append((min(static - lock[:, i].max(), lock[:, i].min() - WATCH_FRACTION * static),
                             np.abs(np.diff(lock[:, i])).max(initial=0.0)))
            # the next piece: half the steps the fastest change would take to reach a level
            steps = min((gap / rate if rate > 0 else PIECE) for gap, rate in room)
            self.ahead = int(min(PIECE, max(SLIP_PIECE, 0.5 * steps)))
        at = min(first)
        if at == n:
            return None
        self.stats["slip_cuts" if at == slip_at else "capacity_cuts"] += 1
        return k + at

    def _lock_tol(self, qvel: np.ndarray, lock: np.ndarray) -> float:
        eps = np.finfo(float).eps
        scale_v = float(np.abs(qvel).max()) if qvel.size else 0.0
        scale_m = float(np.abs(self.M).max()) if self.M is not None else 0.0
        scale_f = float(np.abs(lock).max()) if lock.size else 0.0
        return RTOL * (1.0 + scale_f) + 1e3 * eps * scale_v * scale_m * self.m.nv / self.h

    def _agrees(self, force, qfrc, passive, lock, bank, qvel) -> bool:
        """The rebuilt forces of the piece's last step against MuJoCo's (``d`` holds that step)."""
        d = self.d
        pairs = [(force, d.actuator_force), (qfrc, d.qfrc_actuator), (passive, d.qfrc_passive),
                 (d.qfrc_bias, 0.0 * qfrc)]   # no bias force (constant M, no gravity on the axes)
        scale = 1.0 + np.abs(qfrc).max(initial=0.0) + np.abs(passive).max(initial=0.0)
        ok = all(float(np.abs(a - b).max(initial=0.0)) <= RTOL * (scale + float(np.abs(b).max(initial=0.0)))
                 for a, b in pairs)
        if ok and bank.rows_sel.size:
            mujoco_lock = d.efc_force[bank.rows_sel]
            ok = float(np.abs(lock - mujoco_lock).max()) <= self._lock_tol(qvel[-2:], mujoco_lock)
        if ok and self.M is not None:
            ok = float(np.abs(full_mass_matrix(self.m, d) - self.M).max()) <= RTOL * float(np.abs(self.M).max())
        if not ok:
            self.stats["off"] = "the rebuilt forces differ from MuJoCo's"
        return ok


def no_fast_path(reason: str | None) -> dict:
    """A run's fast-path counts before any stretch (``off``: why it takes every step in Python)."""
    return {"steps": 0, "stretches": 0, "redone": 0, "slip_cuts": 0, "capacity_cuts": 0, "off": reason}


def _first(mask: np.ndarray, n: int) -> int:
    at = np.flatnonzero(mask)
    return int(at[0]) if at.size else n


@dataclass(frozen=True)
class Quiet:
    """What the bank waits for in a stretch: its clutches slipping at a constant torque (until a
    slip reaches zero), its watched locks (until one's force leaves (watch level, capacity]), its
    locked one-way clutches (until one's lock force turns negative), and the step before which a
    probe, a delayed engagement or an intervention's edge is due."""

    slips: list[int]
    watched: list[int]
    one_way: list[int]
    stop: int | None


def quiet(bank, k: int) -> Quiet | None:
    """The bank at step k, if all it does at each step until something it waits for (:class:`Quiet`)
    changes nothing; None if it acts at every step (a capacity profile or friction curve, a
    filtered torque, a waiting dog or one-way clutch, a locked one-way clutch, a torque scaled for a
    part step, rows to find, a slip at or past zero, or just busy for a step)."""
    if not bank.busy:
        return Quiet([], [], [], None)
    if bank.rows_stale or bank.first_part or bank.offramp or bank.curve is not None:
        return None
    slips, one_way = [], []
    for i, mode in enumerate(bank.mode):
        if mode == WAITING:
            return None
        if mode == LOCKED and bank.kind[i] == "one_way":   # frees when its lock force turns negative
            if bank.rows[i] < 0 or bank.d.efc_force[bank.rows[i]] < 0.0:
                return None
            one_way.append(i)
        if mode == SLIPPING:
            if bank.profile[i] is not None or bank.actadr[i] >= 0 or bank.capacity(i, k) <= 0 \
                    or bank.slip(i) * bank.sigma[i] <= 0.0:
                return None
            slips.append(i)
    watched = sorted(bank.watched)
    for i in watched:   # a lock the next step unwatches (or breaks) is the loop's
        if bank.mode[i] != LOCKED or not bank.breakable[i] or bank.profile[i] is not None or bank.rows[i] < 0:
            return None
        force, static = abs(float(bank.d.efc_force[bank.rows[i]])), bank.static(i, k)
        if not WATCH_FRACTION * static < force <= static:
            return None
    due = [p - 1 for p in bank.probes] + list(bank.pending) + list(bank.edges)   # after_step(p - 1) probes p
    if not (slips or watched or one_way or due):
        return None
    return Quiet(slips, watched, one_way, min(due) if due else None)
