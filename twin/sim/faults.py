"""Faults during a run, reported in one line that names the member and the step: MuJoCo warnings
and non-finite states."""

from __future__ import annotations

from contextlib import contextmanager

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


@contextmanager
def quiet_mujoco():
    """Within: MuJoCo neither prints nor writes its log file (MUJOCO_LOG.TXT in the current folder).

    Two ways out of MuJoCo are closed: the warning handler (:func:`quiet_warning`) and, in MuJoCo
    4, its logger, which writes some warnings (a singular inertia matrix) to the terminal and the
    log file besides calling the handler. Warnings still reach ``d.warning``, from which the run
    reports them (:func:`check_warnings`); errors raise, and :func:`twin.sim.run.run` turns them
    into a :class:`TwinRunError`. Everything is restored on the way out."""
    previous_handler = mujoco.get_mju_user_warning()
    log = getattr(mujoco, "MjLogConfig", None)
    config = log.get() if log is not None else None
    previous_log = (config.logto_console, config.logto_file) if config is not None else None
    if config is not None:
        config.logto_console = config.logto_file = False
        config.set()
    mujoco.set_mju_user_warning(quiet_warning)
    try:
        yield
    finally:
        mujoco.set_mju_user_warning(previous_handler)
        if config is not None:
            config.logto_console, config.logto_file = previous_log
            config.set()
