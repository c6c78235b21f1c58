"""The forces MuJoCo applied in each step of a stretch that ran inside MuJoCo
(:mod:`twin.sim.fastpath`), rebuilt afterwards from the stretch's states and controls.

A step of the twin's model starts from (qpos, qvel, act) and the controls; what the run records of
it (``actuator_force``, ``qfrc_actuator``, ``qfrc_passive``, and the clutch locks' constraint
forces) is a function of those. For the models the twin builds (hinges about one axis, fixed
tendons, equality constraints only, Euler with implicit damping off) every part is explicit:

* actuators: ``force = gain * input + bias``, input the (clamped) control or the activation,
  ``gain`` and ``bias`` affine in the actuator's length and velocity, clamped to the actuator's
  force range; the forces of the actuators on a tendon with an actuator force range scaled by
  range / sum when their sum is outside it; ``qfrc_actuator`` the moments times the forces,
  clamped to each joint's actuator force range;
* passive: ``-damping * qvel`` on every dof, joint and tendon springs (a tendon's spring with its
  dead band), tendon damping, mapped through the tendon Jacobian;
* constraints: the Euler step is ``qvel_{k+1} = qvel_k + h qacc_k`` with
  ``M qacc_k = f_k + J^T efc_k`` (M constant for hinges about one axis, no bias force), so the
  generalized constraint force of step k is ``M (qvel_{k+1} - qvel_k) / h - f_k``; a lock's row of
  ``efc_force`` is that force projected on a motion the other rows allow and only that lock's row
  moves (unique when the lock is not redundant).

:func:`unsupported` names the first model feature outside this (a muscle, a joint limit, a
polynomial damping, ...); the fast path is then off for the run. The caller compares the rebuilt
forces of every stretch's last step with MuJoCo's own (still in ``MjData`` after the stretch)
before using them (:mod:`twin.sim.fastpath`).
"""

from __future__ import annotations

import mujoco
import numpy as np

_DYN_OK = {int(mujoco.mjtDyn.mjDYN_NONE), int(mujoco.mjtDyn.mjDYN_INTEGRATOR), int(mujoco.mjtDyn.mjDYN_FILTER),
           int(mujoco.mjtDyn.mjDYN_FILTEREXACT)}
_GAIN_FIXED, _GAIN_AFFINE = int(mujoco.mjtGain.mjGAIN_FIXED), int(mujoco.mjtGain.mjGAIN_AFFINE)
_BIAS_NONE, _BIAS_AFFINE = int(mujoco.mjtBias.mjBIAS_NONE), int(mujoco.mjtBias.mjBIAS_AFFINE)
_TRN_JOINT, _TRN_TENDON = int(mujoco.mjtTrn.mjTRN_JOINT), int(mujoco.mjtTrn.mjTRN_TENDON)
_ONE_DOF = {int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)}
_WRAP_JOINT = int(mujoco.mjtWrap.mjWRAP_JOINT)
_D = mujoco.mjtDisableBit


def _disabled(m: mujoco.MjModel, *names: str) -> bool:
    """Whether any of the named disable flags is set (MuJoCo 3.2 has one flag, mjDSBL_PASSIVE, for
    what 3.3 on splits into mjDSBL_SPRING and mjDSBL_DAMPER; a flag this MuJoCo lacks is not set)."""
    return any(m.opt.disableflags & int(getattr(_D, n)) for n in names if hasattr(_D, n))


def _any(m: mujoco.MjModel, *fields: str) -> bool:
    """Whether any of the model's ``fields`` is non-zero (a field this MuJoCo lacks is not there)."""
    return any(np.any(getattr(m, f, 0)) for f in fields)


def unsupported(m: mujoco.MjModel) -> str | None:
    """The first feature of ``m`` whose forces :class:`StepForces` does not rebuild, else None."""
    checks = [
        (m.opt.integrator != int(mujoco.mjtIntegrator.mjINT_EULER), "an integrator other than Euler"),
        (not _disabled(m, "mjDSBL_EULERDAMP") and (m.dof_damping.any() or m.tendon_damping.any()),
         "implicit damping (eulerdamp)"),
        (_disabled(m, "mjDSBL_ACTUATION"), "actuation disabled"),
        (_any(m, "nhistory", "actuator_delay"), "delayed actuators or sensors"),
        (bool(m.npluginstate), "plugin state"),
        (any(int(t) not in _ONE_DOF for t in m.jnt_type), "a ball or free joint"),
        (m.jnt_limited.any() or m.tendon_limited.any(), "a joint or tendon limit"),
        (m.dof_frictionloss.any() or m.tendon_frictionloss.any(), "friction loss"),
        (bool(m.ngeom) and (m.geom_contype.any() or m.geom_conaffinity.any()), "contacts"),
        (_any(m, "ngravcomp", "jnt_actgravcomp"), "gravity compensation"),
        (m.opt.density > 0 or m.opt.viscosity > 0, "fluid forces"),
        (_any(m, "dof_dampingpoly", "jnt_stiffnesspoly", "tendon_dampingpoly", "tendon_stiffnesspoly",
              "actuator_dampingpoly"), "polynomial springs or damping"),
        (_any(m, "jnt_springyield", "tendon_springyield"), "plastic springs"),
        (_any(m, "actuator_damping"), "actuator damping"),
        (bool(m.nwrap) and (m.wrap_type != _WRAP_JOINT).any(), "a spatial tendon"),
        (any(int(t) not in _DYN_OK for t in m.actuator_dyntype), "an actuator's dynamics (muscle, user, ...)"),
        (any(int(t) not in (_GAIN_FIXED, _GAIN_AFFINE) for t in m.actuator_gaintype), "an actuator's gain type"),
        (any(int(t) not in (_BIAS_NONE, _BIAS_AFFINE) for t in m.actuator_biastype), "an actuator's bias type"),
        (any(int(t) not in (_TRN_JOINT, _TRN_TENDON) for t in m.actuator_trntype), "an actuator's transmission"),
        ((m.actuator_actnum > 1).any(), "an actuator with several activations"),
    ]
    return next((why for bad, why in checks if bad), None)


class StepForces:
    """Per-step forces of a stretch from its start-of-step states (rows); :func:`unsupported` must
    be None for ``m``. Column by column, in MuJoCo's order of summation: the terms are the same
    floating-point operations as MuJoCo's, and tall matrix products (threaded BLAS on a loaded
    machine) are avoided."""

    def __init__(self, m: mujoco.MjModel):
        nv, nu = m.nv, m.nu
        self.nv, self.nu = nv, nu
        # fixed tendons: (qpos address, dof, coefficient) of each wrap
        self.wraps = [[(int(m.jnt_qposadr[m.wrap_objid[w]]), int(m.jnt_dofadr[m.wrap_objid[w]]), float(m.wrap_prm[w]))
                       for w in range(m.tendon_adr[t], m.tendon_adr[t] + m.tendon_num[t])] for t in range(m.ntendon)]
        clamp = not _disabled(m, "mjDSBL_CLAMPCTRL")
        self.acts = []
        for a in range(nu):
            g, tid = float(m.actuator_gear[a, 0]), int(m.actuator_trnid[a, 0])
            if m.actuator_trntype[a] == _TRN_JOINT:
                path = [(int(m.jnt_qposadr[tid]), int(m.jnt_dofadr[tid]), 1.0)]
            else:
                path = self.wraps[tid]
            gain = m.actuator_gainprm[a, :3].copy()
            if m.actuator_gaintype[a] == _GAIN_FIXED:
                gain[1:] = 0.0
            bias = m.actuator_biasprm[a, :3].copy() if m.actuator_biastype[a] == _BIAS_AFFINE else np.zeros(3)
            dyn = m.actuator_dyntype[a] != int(mujoco.mjtDyn.mjDYN_NONE)
            self.acts.append({
                "g": g, "path": path, "gain": gain, "bias": bias, "dyn": dyn,
                "actadr": int(m.actuator_actadr[a] + m.actuator_actnum[a] - 1) if dyn else -1,
                "early": bool(m.actuator_actearly[a]) and dyn,
                "ctrl": tuple(m.actuator_ctrlrange[a]) if m.actuator_ctrllimited[a] and clamp and not dyn else None,
                "force": tuple(m.actuator_forcerange[a]) if m.actuator_forcelimited[a] else None})
        self.act_range = [(int(m.jnt_dofadr[j]), *m.jnt_actfrcrange[j]) for j in np.flatnonzero(m.jnt_actfrclimited)]
        # tendons with an actuator force range: (lo, hi, the actuators on each, in actuator order)
        limited = np.flatnonzero(getattr(m, "tendon_actfrclimited", np.zeros(m.ntendon)))
        on = {int(t): [a for a in range(nu) if m.actuator_trntype[a] == _TRN_TENDON and m.actuator_trnid[a, 0] == t]
              for t in limited}
        self.ten_range = [(*m.tendon_actfrcrange[t], on[t]) for t in on if on[t]]
        damp = not _disabled(m, "mjDSBL_DAMPER", "mjDSBL_PASSIVE")
        spring = not _disabled(m, "mjDSBL_SPRING", "mjDSBL_PASSIVE")
        self.dof_damping = m.dof_damping.copy() if damp else np.zeros(nv)
        self.jnt_springs = [(int(m.jnt_qposadr[j]), int(m.jnt_dofadr[j]), float(m.jnt_stiffness[j]),
                             float(m.qpos_spring[m.jnt_qposadr[j]])) for j in range(m.njnt)
                            if spring and m.jnt_stiffness[j] != 0]
        self.ten_springs = [(t, float(m.tendon_stiffness[t] if spring else 0.0), float(m.tendon_damping[t] if damp else 0.0),
                             *m.tendon_lengthspring[t]) for t in range(m.ntendon)
                            if (spring and m.tendon_stiffness[t] != 0) or (damp and m.tendon_damping[t] != 0)]

    def _length(self, q: np.ndarray, path, g: float) -> np.ndarray:
        L = sum(c * q[:, qa] for qa, _, c in path) if len(path) > 1 else path[0][2] * q[:, path[0][0]]
        return L if g == 1.0 else g * L

    def _velocity(self, v: np.ndarray, path, g: float) -> np.ndarray:
        V = sum(c * v[:, dof] for _, dof, c in path) if len(path) > 1 else path[0][2] * v[:, path[0][1]]
        return V if g == 1.0 else g * V

    def actuators(self, qpos: np.ndarray, qvel: np.ndarray, act: np.ndarray, act_next: np.ndarray,
                  ctrl: np.ndarray, out: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(actuator_force (n, nu), qfrc_actuator (n, nv)) of n steps from their start states;
        ``act_next`` the activations at their ends, ``ctrl`` (n, nu) or (1, nu) their controls;
        ``out`` the two arrays to fill."""
        n = len(qpos)
        force, qfrc = out if out is not None else (np.empty((n, self.nu)), np.empty((n, self.nv)))
        qfrc[:] = 0.0
        for a, x in enumerate(self.acts):
            if x["dyn"]:
                u = (act_next if x["early"] else act)[:, x["actadr"]]
            else:
                u = ctrl[:, a] if x["ctrl"] is None else np.clip(ctrl[:, a], *x["ctrl"])
            (g0, g1, g2), (b0, b1, b2), path, g = x["gain"], x["bias"], x["path"], x["g"]
            L = self._length(qpos, path, g) if g1 or b1 else 0.0
            V = self._velocity(qvel, path, g) if g2 or b2 else 0.0
            gain = g0 + g1 * L + g2 * V if g1 or g2 else g0
            f = gain * u + (b0 + b1 * L + b2 * V)
            force[:, a] = f if x["force"] is None else np.clip(f, *x["force"])
        for lo, hi, acts in self.ten_range:   # MuJoCo: each force times range / sum where the sum is outside
            total = force[:, acts[0]].copy()
            for a in acts[1:]:
                total += force[:, a]
            with np.errstate(divide="ignore", invalid="ignore"):
                scale = np.where(total < lo, lo / total, np.where(total > hi, hi / total, 1.0))
            for a in acts:
                force[:, a] = np.where(scale != 1.0, force[:, a] * scale, force[:, a])
        for a, x in enumerate(self.acts):
            for _, dof, c in x["path"]:
                qfrc[:, dof] += (x["g"] * c) * force[:, a]
        for dof, lo, hi in self.act_range:
            np.clip(qfrc[:, dof], lo, hi, out=qfrc[:, dof])
        return force, qfrc

    def passive(self, qpos: np.ndarray, qvel: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """qfrc_passive (n, nv) of n steps from their start states (into ``out``)."""
        f = np.multiply(qvel, self.dof_damping, out=out)
        np.negative(f, out=f)
        for qa, dof, k, q0 in self.jnt_springs:
            f[:, dof] -= k * (qpos[:, qa] - q0)
        for t, k, b, lo, hi in self.ten_springs:
            L = self._length(qpos, self.wraps[t], 1.0)
            frc = -k * np.where(L > hi, L - hi, np.where(L < lo, L - lo, 0.0)) if k else 0.0
            if b:
                frc = frc - b * self._velocity(qvel, self.wraps[t], 1.0)
            for _, dof, c in self.wraps[t]:
                f[:, dof] += c * frc
        return f


class LockForces:
    """The clutch locks' rows of ``efc_force`` from each step's generalized constraint force (module
    docstring), for one set of active constraint rows ``J`` (nefc x nv) whose ``lock_rows`` are
    wanted; ``ok`` is False when a lock's row is redundant with the others (its force then is not
    determined by the motion)."""

    def __init__(self, M: np.ndarray, h: float, J: np.ndarray, lock_rows: np.ndarray):
        self.M, self.h = M, h
        others = np.delete(J, lock_rows, axis=0)
        JL = J[lock_rows]
        nv = J.shape[1]
        if len(others):
            _, s, vt = np.linalg.svd(others)
            rank = int((s > 1e-12 * s[0]).sum()) if len(s) else 0
            null = vt[rank:].T
        else:
            null = np.eye(nv)
        A = JL @ null
        s_a = np.linalg.svd(A, compute_uv=False) if A.size else np.zeros(0)
        self.ok = len(lock_rows) == 0 or (len(s_a) == len(lock_rows) and s_a.min() > 1e-9 * max(1.0, s_a.max()))
        self.W = null @ np.linalg.pinv(A) if self.ok and len(lock_rows) else np.zeros((nv, len(lock_rows)))
        self.MW = np.ascontiguousarray(M.T @ self.W / h)
        self.W = np.ascontiguousarray(self.W)

    def forces(self, qvel: np.ndarray, f_applied: np.ndarray) -> np.ndarray:
        """Lock forces (n, nlock) of n steps: ``qvel`` (n+1, nv) the velocities at the steps' starts
        and the last one's end, ``f_applied`` (n, nv) the steps' actuator, passive and applied forces."""
        out = np.empty((len(f_applied), self.W.shape[1]))
        if out.shape[1]:
            dv = qvel[1:] - qvel[:-1]
        for i in range(out.shape[1]):   # einsum, not BLAS: a tall product is threaded, slow on a busy machine
            out[:, i] = np.einsum("ij,j->i", dv, self.MW[:, i]) - np.einsum("ij,j->i", f_applied, self.W[:, i])
        return out
