"""The run loop's steps between commands, events and delayed engagements, with as little Python
as each step allows.

A run whose steps stay in Python (the sampled PI, a ripple, a road load, or features the fast path
of :mod:`twin.sim.fastpath` does not rebuild) spent most of a step's Python in the run loop's
general work: looking up a shift, an engagement, an event, a synchronisation, at every step, and
reading MuJoCo's arrays anew. Between the steps where those are due a step does only this, in this
order, as the general loop does it: the drive's control (the sampled PI at its samples, a replayed
or intervention torque), the other inputs (a ripple, a road load, a load profile), the shaft
twists, the clutch bank's work before the step while it is busy, ``mj_step``, the bank's work
after it, the warning check, the records (velocities, actuator, passive and applied forces,
actuator forces, each lock's row of ``efc_force``), the comparison of each breakable lock's force
with its watch level (:attr:`twin.sim.clutches.ClutchBank.limits`), and the fault check every
CHECK_EVERY steps. :class:`LeanSteps` takes such stretches with each lookup done once a stretch and
MuJoCo's arrays held as views: the same operations on the same numbers, so every record is the
general loop's to the last bit. While the bank is idle (nothing slips, waits, ramps, is watched or
probed) its rows and watch levels cannot change, so they are read once, until a lock's force
reaches its level and the bank is busy again. ``run(spec, lean_steps=False)`` takes every step in
the general loop; tests/sim/test_lean_steps.py compares the two on the bench experiment.
"""

from __future__ import annotations

import mujoco
import numpy as np

from twin.sim.faults import CHECK_EVERY, check_warnings


class LeanSteps:
    """Idle stretches of one run (module docstring). ``controls(k)`` is the general loop's own
    per-step input work before the step (ripple, road load, load profile), None if it has none,
    ``preroll_controls(k)`` the preroll's; ``check(k)`` its fault check after step k - 1."""

    def __init__(self, model: mujoco.MjModel, d: mujoco.MjData, plant, rec: dict, bank, *, pi, drive_u,
                 shaft_q, shaft_dof, controls, preroll_controls, check, warned, clean: bytes, applied_varies: bool):
        self.m, self.d, self.p, self.rec, self.bank = model, d, plant, rec, bank
        self.pi, self.drive_u, self.controls, self.check = pi, drive_u, controls, check
        self.preroll_controls = preroll_controls
        self.shaft_q, self.shaft_dof = shaft_q, shaft_dof
        self.warned, self.clean = warned, clean
        self.h = model.opt.timestep
        # qfrc_applied is written only by a ripple: without one it holds what it held at the start
        self.applied_varies = applied_varies
        self.steps = 0   # steps taken here

    def _applied_zero(self) -> bool:
        """qfrc_applied is +0.0 throughout (the run's array starts so): no need to record it."""
        a = self.d.qfrc_applied
        return not self.applied_varies and not a.any() and not np.signbit(a).any()

    def preroll(self, n_pre: int) -> None:
        """The preroll's n_pre steps (nothing recorded), steps -n_pre .. -1 relative to t = 0."""
        m, d, pi, controls, check = self.m, self.d, self.pi, self.preroll_controls, self.check
        warned, clean, h = self.warned, self.clean, self.h
        ctrl, qpos = d.ctrl, d.qpos
        step = mujoco.mj_step
        drive_q, act_drive = int(self.p.drive_q), int(self.p.act_drive)
        n = pi.n if pi is not None else 0
        for k in range(n_pre):
            kr = k - n_pre
            if pi is not None:
                if kr % n == 0:
                    pi.sample(float(qpos[drive_q]))
                ctrl[act_drive] = pi.held + 0.0
            if controls is not None:
                controls(kr)
            step(m, d)
            if warned.tobytes() != clean:
                check_warnings(d, m, kr, h)
            if (k + 1) % CHECK_EVERY == 0:
                check(k + 1 - n_pre)
        self.steps += n_pre

    def stretch(self, k0: int, k_end: int, n_steps: int, task, reported: int) -> int:
        """Steps k0 .. k_end - 1 (no command, event or delayed engagement is due in them); returns
        the steps told to the progress ``task``."""
        m, d, bank, pi, controls, check = self.m, self.d, self.bank, self.pi, self.controls, self.check
        warned, clean, h = self.warned, self.clean, self.h
        rec = self.rec
        qvel_all, frc_act, frc_pas, frc_app = rec["qvel"], rec["frc_act"], rec["frc_pas"], rec["frc_app"]
        act_force, lock_all, twist, twist_rate = rec["act_force"], rec["lock"], rec["twist"], rec["twist_rate"]
        qvel, qpos, ctrl = d.qvel, d.qpos, d.ctrl
        qfrc_act, qfrc_pas, qfrc_app, actuator_force = d.qfrc_actuator, d.qfrc_passive, d.qfrc_applied, d.actuator_force
        record_applied = not self._applied_zero()
        drive_u = self.drive_u
        drive_q, act_drive = int(self.p.drive_q), int(self.p.act_drive)
        n = pi.n if pi is not None else 0
        n_sh = len(self.shaft_q)
        if n_sh:
            qa, qb = self.shaft_q[:, 0], self.shaft_q[:, 1]
            va, vb = self.shaft_dof[:, 0], self.shaft_dof[:, 1]
        step = mujoco.mj_step
        before, after = bank.before_step, bank.after_step
        if pi is not None and drive_u is None:
            ctrl[act_drive] = pi.held + 0.0   # held between samples: written again only at a sample
        idle = None   # the idle bank's lock rows and watch levels (they change only while it is busy)
        k = k0
        while k < k_end:
            start, stop = k, min(k_end, (k // CHECK_EVERY + 1) * CHECK_EVERY)
            for k in range(start, stop):
                if pi is not None:
                    if drive_u is None:
                        if k % n == 0:
                            pi.sample(float(qpos[drive_q]))
                            ctrl[act_drive] = pi.held + 0.0
                    else:
                        if k % n == 0:
                            pi.sample(float(qpos[drive_q]))
                        ctrl[act_drive] = pi.held + float(drive_u[k])
                elif drive_u is not None:
                    ctrl[act_drive] = drive_u[k]
                if controls is not None:
                    controls(k)
                if n_sh:
                    twist[k] = qpos[qa] - qpos[qb]
                    twist_rate[k] = qvel[va] - qvel[vb]
                busy = bank.busy
                if busy:
                    before(k)
                    step(m, d)
                    after(k)   # may take the step again (a break-away, a stop); closes and opens locks
                else:
                    step(m, d)
                if warned.tobytes() != clean:
                    check_warnings(d, m, k, h)   # the step that started at t = k h
                qvel_all[k + 1] = qvel
                frc_act[k] = qfrc_act
                frc_pas[k] = qfrc_pas
                if record_applied:
                    frc_app[k] = qfrc_app
                act_force[k] = actuator_force
                if not busy and idle is None:
                    idle = _idle_rows(bank)
                if busy or idle is False:   # the general loop's own bookkeeping
                    if busy:
                        idle = None
                    if bank.rows_sel.size:
                        lock_all[k, bank.has_row] = d.efc_force[bank.rows_sel]
                    if bank.limits:
                        lk = lock_all[k]
                        for i, level in bank.limits:
                            if abs(lk[i]) > level:
                                bank.near_capacity(k, i, float(lk[i]))
                    continue
                if idle:
                    efc = d.efc_force
                    for i, r, level in idle:   # a lock's row; breakable locks not watched: one comparison each
                        f = efc[r]
                        lock_all[k, i] = f
                        if level is not None and abs(f) > level:
                            bank.near_capacity(k, i, float(f))
                    if bank.busy:
                        idle = None
            if (k + 1) % CHECK_EVERY == 0 or k + 1 == n_steps:
                check(k + 1)
                task.update(h * (k + 1 - reported))
                reported = k + 1
            k += 1
        self.steps += k - k0
        return reported


def _idle_rows(bank) -> list[tuple[int, int, float | None]] | bool:
    """The idle bank's bookkeeping after a step as one list in clutch order: (clutch, its lock's row
    in efc_force, its watch level or None); False where that is not the general loop's order (watch
    levels out of clutch order, or one of a clutch whose lock has no row)."""
    rows = {i: int(r) for i, r in enumerate(bank.rows) if r >= 0}
    order = [i for i, _ in bank.limits]
    if order != sorted(set(order)) or any(i not in rows for i in order):
        return False
    level = dict(bank.limits)
    return [(i, r, level.get(i)) for i, r in sorted(rows.items())]
