"""Faults during a run, reported in one line that names the member and the step: MuJoCo warnings
and non-finite states."""

from __future__ import annotations

import mujoco
import numpy as np

from twin.errors import TwinRunError

# Faults are looked for every this many steps (and at the end of every segment).
CHECK_EVERY = 200


def _warning_place(m: mujoco.MjModel, w: mujoco.mjtWarning, info: int) -> str:
    """Where MuJoCo says a warning arose (its lastinfo), by name."""
    W = mujoco.mjtWarning
    if w in (W.mjWARN_BADQACC, W.mjWARN_BADQVEL) and 0 <= info < m.nv:
        return f" in {m.joint(m.dof_jntid[info]).name}"
    if w == W.mjWARN_BADQPOS and 0 <= info < m.nq:
        j = int(np.searchsorted(m.jnt_qposadr, info, side="right")) - 1
        return f" in {m.joint(j).name}"
    if w == W.mjWARN_BADCTRL and 0 <= info < m.nu:
        trn, tid = int(m.actuator_trntype[info]), int(m.actuator_trnid[info, 0])
        on = (m.joint(tid).name if trn == mujoco.mjtTrn.mjTRN_JOINT
              else m.tendon(tid).name if trn == mujoco.mjtTrn.mjTRN_TENDON else "?")
        return f" in actuator {m.actuator(info).name} (on {on})"
    return ""


# mj_step checks positions, then velocities, then computes the controls and constraints, then
# checks accelerations: the first of these a step raises is the cause, the others follow from it
_WARNING_ORDER = ("mjWARN_BADQPOS", "mjWARN_BADQVEL", "mjWARN_BADCTRL")


def check_warnings(d: mujoco.MjData, m: mujoco.MjModel, k: int, h: float) -> None:
    """Raise on any MuJoCo warning, naming where MuJoCo saw the first one and the step it arose in."""
    number = d.warning.number
    if number.any():
        raised = sorted((mujoco.mjtWarning(i) for i in np.flatnonzero(number)),
                        key=lambda w: _WARNING_ORDER.index(w.name) if w.name in _WARNING_ORDER else len(_WARNING_ORDER))
        first = raised[0]
        then = f" (then {', '.join(w.name for w in raised[1:])})" if raised[1:] else ""
        raise TwinRunError(f"MuJoCo warning {first.name}{_warning_place(m, first, int(d.warning[first].lastinfo))} "
                           f"at t = {k * h:.6f} s{then}; the run was stopped")


def quiet_warning(message: str) -> None:
    """MuJoCo's default handler prints to the terminal and appends to MUJOCO_LOG.TXT in the current
    folder; the run reports every warning itself, from d.warning."""
