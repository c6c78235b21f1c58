"""Event-free stretches of a run stepped inside MuJoCo (:func:`mujoco.rollout`), not in Python.

Between events nothing in the run's loop (:func:`twin.sim.run.run`) depends on the state: the PI
speed controller is MuJoCo's own (actuators ``motor_p``, ``motor_i``), the load a constant control,
a replayed drive torque and a shift's torque intervention open-loop controls known in advance, and
the clutches need Python only while the bank is busy (slipping, waiting, engaging, watched near
capacity, just changed). Such a stretch, from a step at which none of that holds to the next shift
command or state event (or the end), runs as one :class:`mujoco.rollout.Rollout` on the calling
thread (pieces of at most ``PIECE`` steps), from the run's own ``MjData`` with its controls, applied
forces and active locks, and its solver's warm start: the same ``mj_step`` calls the loop makes, so
the same states. What the loop records of each step is rebuilt from the states
(:mod:`twin.sim.forces`) and compared, at each piece's last step, with what MuJoCo left in
``MjData``; the fast path stops for the run (and the piece is taken again in Python) if they
differ by more than rounding.

A stretch is taken again step by step in Python from its saved start when it would hide anything
the loop acts on: a breakable lock's force passing its watch level (``bank.limits``; MuJoCo is
stepped natively up to that step, and the loop takes that step and calls ``near_capacity``), a
MuJoCo warning or a non-finite state (the loop then stops with its own message at that step), or
a lock whose force the motion does not determine (a redundant lock, as in a tie-up).

It stays in Python: the sampled PI, a torque ripple, a vehicle's road load, a speed
synchronisation (each reads the state at every step), models with features whose forces are not
rebuilt (:func:`twin.sim.forces.unsupported`), and ``run(..., fast_path=False)``.
"""

from __future__ import annotations

import mujoco
import numpy as np
from mujoco import rollout

from twin.model.mjcompat import full_mass_matrix
from twin.sim.clutches import LOCKED, SLIPPING, WAITING
from twin.sim.forces import LockForces, StepForces, unsupported

PIECE = 20_000   # steps per rollout call: bounds the state buffer (a few MB), costs ~30 us a call
SLIP_PIECE = 64   # the least steps per call while a clutch slips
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
        self.stats = {"steps": 0, "stretches": 0, "redone": 0, "off": unsupported(model)}
        self.hold = -1            # steps before this one are taken in Python
        if self.stats["off"] is not None:
            return
        nq, nv, na = model.nq, model.nv, model.na
        self.sq, self.sv, self.sa = slice(1, 1 + nq), slice(1 + nq, 1 + nq + nv), slice(1 + nq + nv, 1 + nq + nv + na)
        self.nstate = mujoco.mj_stateSize(model, _FP)
        self.forces = StepForces(model)
        self.roll = rollout.Rollout(nthread=0)
        self.saved = np.empty(mujoco.mj_stateSize(model, _INT))
        self.x0 = np.empty((1, self.nstate))
        self.buf = np.empty((1, min(PIECE, max(1, len(rec["frc_act"]))), self.nstate))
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
        self.roll.rollout([self.m], [d], self.x0, control, control_spec=_USER, skip_checks=True, nstep=n,
                          initial_warmstart=d.qacc_warmstart[None].copy(), state=state, sensordata=None,
                          chunk_size=None)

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
        mujoco.mj_setState(self.m, self.d, self.saved, _INT)

    def _clean(self, states: np.ndarray) -> bool:
        """No MuJoCo warning in the piece (rollout clears the counters first) and a finite state."""
        return not self.d.warning.number.any() and bool(np.isfinite(states[:, 1:]).all())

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
        if not self.on or k0 < self.hold or k_end <= k0:
            return 0
        slips = slipping(bank, k0)
        if slips is None:
            return 0
        locks = self._lock_forces(bank)
        if locks is None:
            return 0
        if not locks.ok:
            self.hold = k_end
            return 0
        k = k0
        while k < k_end:
            n = min(PIECE, k_end - k) if not slips else min(k_end - k, self._slip_piece(bank, slips))
            mujoco.mj_getState(self.m, self.d, self.saved, _INT)
            ok, cut = self._piece(k, n, bank, locks, slips)
            if not ok:   # taken again in Python from this piece's start
                self._restore()
                self.stats["redone"] += 1
                self.hold = k_end
                break
            if cut is not None:   # the loop takes step cut: a lock near its capacity, a slip reaching zero
                self._restore()
                if cut > k:
                    self._roll(cut - k, self._controls(k, cut - k), None)
                self.hold = cut + 1
                k = cut
                break
            k += n
        self._count(k - k0)
        return k - k0

    def _count(self, n: int) -> None:
        if n:
            self.stats["steps"] += n
            self.stats["stretches"] += 1

    def _slip_piece(self, bank, slips: list[int]) -> int:
        """Steps to roll while clutches slip: 90% of the steps the last step's deceleration of the
        slips would take to bring the first to zero (so that pieces shrink towards the step it does
        and a piece that passes it, cut and rolled again up to it, is short); SLIP_PIECE x 4 while
        no slip decelerates."""
        d, left = self.d, float("inf")
        for i in slips:
            rate = -bank.sigma[i] * float(d.qacc[bank.slip_dofs[i]] @ bank.slip_coefs[i]) * self.h
            if rate > 0:
                left = min(left, bank.sigma[i] * bank.slip(i) / rate)
        return 4 * SLIP_PIECE if left == float("inf") else int(min(PIECE, max(SLIP_PIECE, 0.9 * left)))

    def _piece(self, k: int, n: int, bank, locks: LockForces, slips: list[int]) -> tuple[bool, int | None]:
        """Steps k .. k + n - 1: (whether they ran clean and their rebuilt forces agree with MuJoCo's,
        the first step the loop must take: a lock's force near its watch level, a slip reaching zero)."""
        d, rec, f, m = self.d, self.rec, self.forces, self.m
        end = k + n
        qpos, qvel, act = np.empty((n, m.nq)), np.empty((n + 1, m.nv)), np.empty((n + 1, m.na))
        qpos[0], qvel[0], act[0] = d.qpos, d.qvel, d.act
        ctrl = self._controls(k, n)
        states = self.buf[:, :n]
        self._roll(n, ctrl, states)
        s = states[0]
        if not self._clean(s):
            return False, None
        qvel[1:] = s[:, self.sv]
        qpos[1:] = s[:-1, self.sq]
        act[1:] = s[:, self.sa]
        u = d.ctrl[None] if ctrl is None else ctrl[0, :, :m.nu]
        force, qfrc = f.actuators(qpos, qvel[:-1], act[:-1], act[1:], u)
        passive = f.passive(qpos, qvel[:-1])
        total = qfrc + passive
        total += d.qfrc_applied
        lock = locks.forces(qvel, total)
        if not self._agrees(force[-1], qfrc[-1], passive[-1], lock[-1], bank, qvel):
            return False, None
        rec["qvel"][k + 1:end + 1] = qvel[1:]
        rec["frc_act"][k:end] = qfrc
        rec["frc_pas"][k:end] = passive
        rec["frc_app"][k:end] = d.qfrc_applied
        rec["act_force"][k:end] = force
        if bank.rows_sel.size:
            rec["lock"][k:end, bank.has_row] = lock
        sq, sd = self.p.shaft_q, self.p.shaft_dof
        if len(sq):
            rec["twist"][k:end] = qpos[:, sq[:, 0]] - qpos[:, sq[:, 1]]
            rec["twist_rate"][k:end] = qvel[:-1, sd[:, 0]] - qvel[:-1, sd[:, 1]]
        first = []
        for i in slips:   # the step in which a slip reaches zero (the bank stops it there)
            ahead = np.flatnonzero((qvel[1:, bank.slip_dofs[i]] @ bank.slip_coefs[i]) * bank.sigma[i] <= 0.0)
            if ahead.size:
                first.append(int(ahead[0]))
        if bank.limits:
            full = rec["lock"][k:end]
            tol = self._lock_tol(qvel, full)
            for i, level in bank.limits:   # a margin of the rebuild's precision: the loop decides exactly
                over = np.flatnonzero(np.abs(full[:, i]) > level - tol)
                if over.size:
                    first.append(int(over[0]))
        return True, (k + min(first) if first else None)

    def _lock_tol(self, qvel: np.ndarray, lock: np.ndarray) -> float:
        eps = np.finfo(float).eps
        scale_v = float(np.abs(qvel).max()) if qvel.size else 0.0
        scale_m = float(np.abs(self.M).max()) if self.M is not None else 0.0
        scale_f = float(np.abs(lock).max()) if lock.size else 0.0
        return RTOL * (1.0 + scale_f) + 1e3 * eps * scale_v * scale_m * self.m.nv / self.h

    def _agrees(self, force, qfrc, passive, lock, bank, qvel) -> bool:
        """The rebuilt forces of the piece's last step against MuJoCo's (``d`` holds that step)."""
        d = self.d

        def close(a, b):
            return bool(np.all(np.abs(a - b) <= RTOL * (1.0 + np.abs(b))))
        ok = (close(force, d.actuator_force) and close(qfrc, d.qfrc_actuator) and close(passive, d.qfrc_passive)
              and bool(np.all(np.abs(d.qfrc_bias) <= RTOL * (1.0 + np.abs(qfrc + passive)))))
        if ok and bank.rows_sel.size:
            mujoco_lock = d.efc_force[bank.rows_sel]
            ok = bool(np.all(np.abs(lock - mujoco_lock) <= self._lock_tol(qvel[-2:], mujoco_lock)))
        if ok and self.M is not None:
            ok = bool(np.allclose(full_mass_matrix(self.m, d), self.M, rtol=RTOL, atol=0.0))
        if not ok:
            self.stats["off"] = "the rebuilt forces differ from MuJoCo's"
        return ok


def slipping(bank, k: int) -> list[int] | None:
    """The clutches slipping at a constant torque, if they are all that keeps the bank busy at step
    k: nothing of the bank then acts until a slip reaches zero (the step the bank stops it in). An
    idle bank: []. None otherwise (anything else the bank does at every step: a watched lock, a
    waiting dog or one-way clutch, a capacity profile or friction curve, a filtered torque, a probe,
    a pending engagement, a torque intervention's edge, rows to find, a slip at or past zero)."""
    if not bank.busy:
        return []
    if bank.rows_stale or bank.watched or bank.probes or bank.pending or bank.edges or bank.first_part \
            or bank.offramp or bank.curve is not None:
        return None
    out = []
    for i, mode in enumerate(bank.mode):
        if mode == WAITING or (mode == LOCKED and bank.kind[i] == "one_way"):
            return None
        if mode == SLIPPING:
            if bank.profile[i] is not None or bank.actadr[i] >= 0 or bank.capacity(i, k) <= 0 \
                    or bank.slip(i) * bank.sigma[i] <= 0.0:
                return None
            out.append(i)
    return out or None
