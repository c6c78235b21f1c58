"""Run the twin in MuJoCo: PI-driven (or torque-driven) input, constant load and a vehicle's road
load, clutches switched as topology changes.

A shift at time t releases the off-going clutches and closes the on-coming ones:

* ``ideal``: the on-coming lock (a tendon equality on the clutch's slip coordinate) is enabled at
  once, re-referenced to the current slip angle;
* ``friction`` (paper Table 4): the on-coming clutch slips at its torque capacity (an actuator
  on the slip tendon applies the capacity against the slip) until its slip speed reaches zero,
  then the lock is enabled and holds, up to its static capacity.

What each clutch does (break-away, stops that never reverse the slip, dog and one-way clutches,
capacity profiles) is :mod:`twin.sim.clutches`; what they did and the energy check of every run,
:mod:`twin.sim.clutch_report`. Everything the comparison needs is recorded at every step: joint
velocities, the applied generalized forces (actuators, damping; what MuJoCo used in that step) and
each clutch's torque. The loop takes in Python only the steps at which something happens; the
stretches between them run inside MuJoCo, their records rebuilt from the states
(:mod:`twin.sim.fastpath`; ``fast_path=False`` takes every step in the loop). A run that stays in
the loop takes its steps between commands, events and delayed engagements in a lean loop
(:mod:`twin.sim.lean`: the same operations; ``lean_steps=False`` takes them in the general loop).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import replace

import mujoco
import numpy as np

from twin.errors import TwinRunError
from twin.model.mjcf import ModelMods, build_xml, drive_joint, load_joint
from twin.model.mjcompat import full_mass_matrix
from twin.model.reduced import ReducedModel, build_reduced
from twin.progress import progress_of
from twin.sim.clutch_report import clutch_events, drive_limit_check, energy_check, run_warnings
from twin.sim.clutches import ClutchBank
from twin.sim.control import SampledPI
from twin.sim.drive import SpeedSync, road_load, shaft_positions
from twin.sim.fastpath import FastPath, no_fast_path
from twin.sim.faults import CHECK_EVERY, check_warnings, quiet_mujoco
from twin.sim.lean import LeanSteps
from twin.sim.spec import RunResult, RunSpec, ShiftRecord, StateEvent


def _first_line(exc: Exception) -> str:
    return (str(exc).strip().splitlines() or [type(exc).__name__])[0].removeprefix("Error: ")


def compile_model(spec: RunSpec) -> mujoco.MjModel:
    """The spec's MJCF compiled; a model MuJoCo refuses raises :class:`TwinRunError` (and stays a
    ValueError for callers that catch that)."""
    closed = spec.layout.gears[spec.initial_gear]
    xml = build_xml(spec.layout, spec.params, gains=spec.controller, numerics=spec.numerics, active_clutches=closed,
                    mods=spec.mods)
    try:
        with quiet_mujoco():   # the compiler steps the model too (mj_setConst), and may warn
            return mujoco.MjModel.from_xml_string(xml)
    except ValueError as exc:
        raise ModelRefused(f"MuJoCo refused the model: {_first_line(exc)}") from None


class ModelRefused(TwinRunError, ValueError):
    """MuJoCo's compiler refused the generated model (parameters it cannot simulate)."""


class _Plant:
    """Name-based access to the compiled model (never by index)."""

    def __init__(self, model: mujoco.MjModel, reduced: ReducedModel, mods: ModelMods):
        self.m = model
        self.reduced = reduced
        # reduced coordinate i <-> MuJoCo dof
        self.dof = np.array([model.jnt_dofadr[model.joint(name).id] for name in reduced.coords])
        self.qadr = np.array([model.jnt_qposadr[model.joint(name).id] for name in reduced.coords])
        layout = reduced.layout
        self.lock = {c.name: model.equality(c.name).id for c in layout.clutches}
        self.slip = {c.name: model.tendon(f"slip_{c.name}").id for c in layout.clutches}
        self.act_p = model.actuator("motor_p").id
        self.act_i = model.actuator("motor_i").id
        self.act_load = model.actuator("load").id
        self.act_drive = model.actuator("drive_torque").id
        self.drive_dof = model.jnt_dofadr[model.joint(drive_joint(layout, mods)).id]
        self.drive_q = model.jnt_qposadr[model.joint(drive_joint(layout, mods)).id]
        self.load_dof = model.jnt_dofadr[model.joint(load_joint(layout, mods)).id]
        self.load_q = model.jnt_qposadr[model.joint(load_joint(layout, mods)).id]
        self.act_clutch = np.array([model.actuator(f"clutch_{c.name}").id for c in layout.clutches], dtype=int)
        self.clutch_index = {c.name: i for i, c in enumerate(layout.clutches)}
        self.input_dof = model.jnt_dofadr[model.joint(layout.input).id]
        self.output_dof = model.jnt_dofadr[model.joint(layout.output).id]
        self.input_q = model.jnt_qposadr[model.joint(layout.input).id]
        self.output_q = model.jnt_qposadr[model.joint(layout.output).id]
        joint = model.joint
        self.shaft_q = np.array([[model.jnt_qposadr[joint(s.a).id], model.jnt_qposadr[joint(s.b).id]]
                                 for s in layout.shafts], dtype=int).reshape(-1, 2)
        self.shaft_dof = np.array([[model.jnt_dofadr[joint(s.a).id], model.jnt_dofadr[joint(s.b).id]]
                                   for s in layout.shafts], dtype=int).reshape(-1, 2)

    def disable_pi(self) -> None:
        """Zero the PI actuators' gains (the drive then follows the drive_torque control)."""
        for a in (self.act_p, self.act_i):
            self.m.actuator_gainprm[a, 0] = 0.0
            self.m.actuator_biasprm[a, :3] = 0.0

    def close_lock(self, d: mujoco.MjData, clutch: str) -> None:
        t = self.slip[clutch]
        e = self.lock[clutch]
        mujoco.mj_kinematics(self.m, d)
        mujoco.mj_tendon(self.m, d)
        self.m.eq_data[e, 0] = d.ten_length[t] - self.m.tendon_length0[t]
        d.eq_active[e] = 1


def _check(d: mujoco.MjData, plant: _Plant, k: int, h: float) -> None:
    """Stop with a clear message on non-finite state (MuJoCo warnings: :func:`check_warnings`)."""
    bad = ~np.isfinite(d.qvel[plant.dof]) | ~np.isfinite(d.qpos[plant.qadr])
    if bad.any():
        names = [plant.reduced.coords[i] for i in np.flatnonzero(bad)]
        raise TwinRunError(f"non-finite state at t = {k * h:.6f} s in {', '.join(names)}")
    check_warnings(d, plant.m, k, h)


def steady_state(reduced: ReducedModel, spec: RunSpec) -> tuple[np.ndarray, float]:
    """Velocities and motor torque of a steady run in the initial gear at the set speed (compliant
    shafts turning as one, the vehicle's road load at its speed)."""
    v, torque, _ = _steady(reduced, spec)
    return v, torque


def _steady(reduced: ReducedModel, spec: RunSpec) -> tuple[np.ndarray, float, np.ndarray]:
    layout = reduced.layout
    v = reduced.steady_velocity(spec.initial_gear, spec.controller.set_speed_rad_s)
    T = reduced.complement(reduced.topology(spec.initial_gear, rigid_shafts=True))
    load = spec.load_torque_Nm
    if layout.vehicle is not None:
        load += float(layout.vehicle.road_load_torque_Nm(v[reduced.index(layout.output)]))
    f_rest = -load * reduced.unit(layout.output) - damping_vector(reduced) * v
    e_in = reduced.unit(layout.input)
    torque = float(-(T[:, 0] @ f_rest) / (T[:, 0] @ e_in))
    return v, torque, f_rest


def damping_vector(reduced: ReducedModel) -> np.ndarray:
    c = np.zeros(len(reduced.coords))
    for m in reduced.layout.members:
        if m.damping:
            c[reduced.index(m.name)] = reduced.params[m.damping]
    return c


def _steps(t: float, h: float) -> int:
    """Index of the first step at or after time t."""
    return int(math.ceil(t / h - 1e-9))


def _report(task, h: float, reported: int, done: int, n_steps: int) -> int:
    """Tell ``task`` the simulated time up to step ``done`` in the step-by-step loop's increments
    (CHECK_EVERY steps each, the rest at the end: the same sum, never past the total)."""
    while reported + CHECK_EVERY <= done:
        reported += CHECK_EVERY
        task.update(h * CHECK_EVERY)
    if done == n_steps and reported < n_steps:
        task.update(h * (n_steps - reported))
        reported = n_steps
    return reported


def run(spec: RunSpec, *, progress=None, fast_path: bool = True, lean_steps: bool = True) -> RunResult:
    """Run ``spec``; ``progress`` (:mod:`twin.progress`) is told the simulated time as it passes.
    ``fast_path``: event-free stretches run inside MuJoCo (:mod:`twin.sim.fastpath`, the same
    steps); False takes every step in the Python loop. ``lean_steps``: the loop's idle steps in a
    lean loop (:mod:`twin.sim.lean`, the same operations); False takes each in the general loop."""
    layout = spec.layout
    if spec.controller.kd != 0:
        raise ValueError("controller.kd: the twin's controller is PI; expected kd = 0")
    reduced = build_reduced(layout, spec.params)
    with quiet_mujoco():
        model = compile_model(spec)
        # no auto-reset: a state MuJoCo finds bad stays as the step left it, and the run stops there
        model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
        plant = _Plant(model, reduced, spec.mods)
        d = mujoco.MjData(model)
        warned = d.warning.number          # a view: any MuJoCo warning shows here at once
        with progress_of(progress).task("simulated", total=float(spec.duration_s), unit="s") as task:
            try:
                return _run(spec, reduced, model, plant, d, warned, task, fast_path, lean_steps)
            except mujoco.FatalError as exc:
                raise TwinRunError(f"MuJoCo error at t = {d.time:.6f} s: {_first_line(exc)}; the run was stopped") from None


def drive_controls(spec: RunSpec, n_steps: int) -> np.ndarray | None:
    """The drive_torque actuator's control at each step: a replayed torque (instead of the PI), less
    the shifts' torque interventions (on top of the PI); None when there is neither."""
    t = np.arange(n_steps) * spec.timestep_s
    u = spec.open_loop_torque.at(t) if spec.open_loop_torque is not None else None
    for s in spec.shifts:
        if s.intervention is not None:
            u = np.zeros(n_steps) if u is None else u
            iv, eps = s.intervention, 1e-9 * spec.timestep_s
            u[(t >= s.t_s + iv.start_s - eps) & (t < s.t_s + iv.end_s - eps)] -= iv.reduction_Nm
    return u


def _run(spec, reduced, model, plant, d, warned, task, fast_path, lean_steps) -> RunResult:
    layout, h = spec.layout, spec.timestep_s
    clean = warned.tobytes()           # comparing bytes costs 0.15 us a step, warned.any() 0.75 us
    n_steps = int(round(spec.duration_s / h))
    ctrl = spec.controller

    # initial state
    mujoco.mj_resetData(model, d)
    bank = ClutchBank(spec, model, plant, d)   # the initial gear's locks closed
    sampled = ctrl.discrete and spec.open_loop_torque is None
    syncs = spec.synchronises and any(s.sync_to is not None for s in spec.shifts)
    if spec.open_loop_torque is None and any(s.sync_to is not None for s in spec.shifts):
        raise ValueError("shifts.sync_to: a speed synchronisation needs a drive torque (spec.drive_profile)")
    sync = SpeedSync(spec, reduced, model, plant) if syncs else None   # the PI's gains, before they are zeroed
    if spec.open_loop_torque is not None or sampled:
        plant.disable_pi()
    road = road_load(spec, model)
    torque0 = 0.0
    start_warnings = []
    if spec.start == "steady":
        v0, torque0, f_rest = _steady(reduced, spec)
        lo, hi = ctrl.torque_range
        if not lo <= torque0 <= hi:
            if spec.open_loop_torque is None:
                start_warnings.append(f"start = 'steady': holding the set speed in {spec.initial_gear} needs "
                                      f"{torque0:.4g} N m of the drive, outside its range {lo:g} to {hi:g} N m; the run "
                                      "starts saturated and cannot hold the set speed")
            else:
                u0 = float(spec.open_loop_torque.at(np.zeros(1))[0])
                start_warnings.append(f"start = 'steady': the steady state at the set speed in {spec.initial_gear} "
                                      f"needs {torque0:.4g} N m of the drive, outside its range {lo:g} to {hi:g} N m; "
                                      f"the run starts from its speeds and shaft twists with the drive's own torque "
                                      f"({u0:.4g} N m at t = 0), and no drive could hold it")
        if spec.start_torque_Nm is not None:   # an open-loop drive's own torque at the start (not the steady one)
            torque0 = spec.start_torque_Nm
        q0 = shaft_positions(reduced, spec, v0, torque0, f_rest)
        if q0 is not None:   # the shafts twisted to carry their steady torque
            d.qpos[plant.qadr] = q0
        d.qvel[plant.dof] = v0
        d.qvel[plant.drive_dof] = v0[reduced.index(layout.input)]
        d.qvel[plant.load_dof] = v0[reduced.index(layout.output)]
        for side, torque, q_member, q_rotor in (("input", torque0, plant.input_q, plant.drive_q),
                                               ("output", -spec.load_torque_Nm, plant.output_q, plant.load_q)):
            cpl = spec.mods.coupling(side)
            if cpl is not None:   # pre-twist the shaft to carry the steady torque
                twist = math.copysign(cpl.dead_band / 2, torque) + (torque / cpl.stiffness if cpl.stiffness > 0 else 0)
                d.qpos[q_rotor] = d.qpos[q_member] + twist
        if spec.open_loop_torque is None and not sampled:
            if ctrl.ki == 0:
                raise ValueError("start = 'steady' needs controller.ki > 0 to hold the steady torque")
            d.act[model.actuator_actadr[plant.act_i]] = d.qpos[plant.drive_q] + torque0 / ctrl.ki
    d.ctrl[plant.act_p] = ctrl.set_speed_rad_s
    d.ctrl[plant.act_i] = ctrl.set_speed_rad_s
    d.ctrl[plant.act_load] = -spec.load_torque_Nm
    drive_u = drive_controls(spec, n_steps)
    load_u = None if spec.load_profile is None else -spec.load_profile.at(np.arange(n_steps) * h)
    iv_u = drive_controls(replace(spec, drive_profile=None), n_steps) if syncs else None   # interventions alone
    ripple = [(model.jnt_dofadr[model.joint(r.member).id], model.jnt_qposadr[model.joint(r.member).id],
               r.amplitude_Nm, r.order) for r in spec.ripples]

    def apply_ripple():
        for dof_r, q_r, amp, order in ripple:
            d.qfrc_applied[dof_r] = amp * math.sin(order * d.qpos[q_r])

    mujoco.mj_forward(model, d)
    pi = SampledPI(ctrl, h, torque0=torque0, speed0=float(d.qvel[plant.drive_dof])) if sampled else None

    def control(k, extra=0.0):
        pi.update(k, float(d.qpos[plant.drive_q]))   # pi.held: its torque, held between its samples
        d.ctrl[plant.act_drive] = pi.held + extra   # a shift's torque intervention on top

    t = np.arange(n_steps + 1) * h
    nv, nu = model.nv, model.nu
    n_sh = len(layout.shafts)
    rec = {"qvel": np.empty((n_steps + 1, nv)), "frc_act": np.empty((n_steps, nv)), "frc_pas": np.empty((n_steps, nv)),
           "frc_app": np.zeros((n_steps, nv)), "act_force": np.empty((n_steps, nu)),
           "lock": np.zeros((n_steps, len(layout.clutches))),
           "twist": np.empty((n_steps, n_sh)), "twist_rate": np.empty((n_steps, n_sh))}
    qvel_all, frc_act, frc_pas, frc_app, act_force, lock_all, twist, twist_rate = rec.values()
    # the loop's own per-step work (a sampled PI, a ripple, a road load) keeps every step in Python
    fast = FastPath(model, d, plant, rec, drive_u) if fast_path and pi is None and not ripple and road is None else None

    def step_inputs(k):   # the loop's per-step inputs after the drive's (None: there are none)
        apply_ripple()
        if road is not None:
            road.apply(d)
        if load_u is not None:
            d.ctrl[plant.act_load] = load_u[k]

    def preroll_inputs(k):
        apply_ripple()
        if road is not None:
            road.apply(d)

    def check(k):
        _check(d, plant, k, h)

    lean = LeanSteps(model, d, plant, rec, bank, pi=pi, drive_u=drive_u, shaft_q=plant.shaft_q,
                     shaft_dof=plant.shaft_dof, check=check, warned=warned, clean=clean, applied_varies=bool(ripple),
                     controls=step_inputs if ripple or road is not None or load_u is not None else None,
                     preroll_controls=preroll_inputs if ripple or road is not None else None) \
        if lean_steps and (fast is None or not fast.on) else None

    n_pre = int(round(spec.preroll_s / h))
    if drive_u is not None and n_pre:
        d.ctrl[plant.act_drive] = drive_u[0]
    pre_fast = fast is not None and fast.preroll(n_pre)
    if lean is not None and not pre_fast:
        lean.preroll(n_pre)
    for k in range(0 if pre_fast or lean is not None else n_pre):
        if pi is not None:
            control(k - n_pre)
        apply_ripple()
        if road is not None:
            road.apply(d)
        mujoco.mj_step(model, d)
        if warned.tobytes() != clean:
            check_warnings(d, model, k - n_pre, h)
        if (k + 1) % CHECK_EVERY == 0:
            _check(d, plant, k + 1 - n_pre, h)

    qvel_all[0] = d.qvel

    shift_steps = {}
    for s in sorted(spec.shifts, key=lambda s: s.t_s):
        shift_steps.setdefault(_steps(s.t_s, h), s)
    event_steps: dict[int, list[StateEvent]] = {}
    for ev in spec.state_events:
        event_steps.setdefault(_steps(ev.t_s, h), []).append(ev)
    event_log: list[tuple[int, str, np.ndarray, np.ndarray]] = []
    gear = spec.initial_gear
    segments = [(0, gear)]
    records: list[ShiftRecord] = []
    marks = sorted(s for s in set(shift_steps) | set(event_steps) if s < n_steps) + [n_steps]   # stretches end there
    reported = 0   # steps told to the progress task

    k = -1
    while k + 1 < n_steps:
        k += 1
        cmd = shift_steps.get(k)
        if cmd is not None:
            before, after = set(layout.gears[gear]), set(layout.gears[cmd.to])
            rec = ShiftRecord(cmd.t_s, gear, cmd.to, k, tuple(sorted(after - before)), tuple(sorted(before - after)))
            bank.shift(k, cmd, rec)
            if cmd.set_speed_rad_s is not None:   # the drive's new set speed (a speed synchronisation)
                d.ctrl[plant.act_p] = d.ctrl[plant.act_i] = cmd.set_speed_rad_s
                if pi is not None:
                    pi.c = replace(pi.c, set_speed_rad_s=cmd.set_speed_rad_s)
            if cmd.sync_to is not None and sync is not None:   # the torque drive synchronised by its speed loop
                sync.start(k, d, cmd.sync_to, float(d.ctrl[plant.act_drive]))
            records.append(rec)
            gear = cmd.to
            segments.append((k, gear))
        if bank.pending:
            bank.engage_due(k, layout.gears[gear])

        for ev in event_steps.get(k, ()):
            v_before = d.qvel[plant.dof].copy()
            v_after = np.asarray(ev.apply(reduced, v_before.copy()), dtype=float)
            d.qvel[plant.dof] = v_after
            mujoco.mj_forward(model, d)
            event_log.append((k, ev.label, v_before, v_after))
            bank.state_changed()

        if fast is not None and (sync is None or sync.active is None):
            done = fast.stretch(k, marks[bisect.bisect_right(marks, k)], bank)
            if done:
                k += done - 1
                _check(d, plant, k + 1, h)
                reported = _report(task, h, reported, k + 1, n_steps)
                continue
        if lean is not None and not bank.pending and (sync is None or sync.active is None):
            k_end = marks[bisect.bisect_right(marks, k)]
            reported = lean.stretch(k, k_end, n_steps, task, reported)
            k = k_end - 1
            continue
        if pi is not None:
            control(k, 0.0 if drive_u is None else float(drive_u[k]))
        elif sync is not None and sync.active is not None:
            sync.set_speed(d)
            d.ctrl[plant.act_drive] = 0.0 if iv_u is None else iv_u[k]
        elif drive_u is not None:
            d.ctrl[plant.act_drive] = drive_u[k]
        if ripple:
            apply_ripple()
        if road is not None:
            road.apply(d)
        if load_u is not None:
            d.ctrl[plant.act_load] = load_u[k]
        if n_sh:
            twist[k] = d.qpos[plant.shaft_q[:, 0]] - d.qpos[plant.shaft_q[:, 1]]
            twist_rate[k] = d.qvel[plant.shaft_dof[:, 0]] - d.qvel[plant.shaft_dof[:, 1]]
        if bank.busy:
            bank.before_step(k)
        mujoco.mj_step(model, d)
        if bank.busy:
            bank.after_step(k)   # may take the step again (a break-away, a stop); closes and opens locks
        if sync is not None and sync.active is not None:
            sync.after_step(d)
            sync.finished(k, gear, bank.mode)
        if warned.tobytes() != clean:
            check_warnings(d, model, k, h)   # the step that started at t = k h
        qvel_all[k + 1] = d.qvel
        frc_act[k] = d.qfrc_actuator
        frc_pas[k] = d.qfrc_passive
        frc_app[k] = d.qfrc_applied
        act_force[k] = d.actuator_force
        if bank.rows_sel.size:
            lock_all[k, bank.has_row] = d.efc_force[bank.rows_sel]
        if bank.limits:   # breakable locks not watched: one comparison each with a fraction of capacity
            lk = lock_all[k]
            for i, level in bank.limits:
                if abs(lk[i]) > level:
                    bank.near_capacity(k, i, float(lk[i]))
        if (k + 1) % CHECK_EVERY == 0 or k + 1 == n_steps:
            _check(d, plant, k + 1, h)
            task.update(h * (k + 1 - reported))
            reported = k + 1

    lo, hi = ctrl.torque_range
    own = act_force[:, plant.act_p] + act_force[:, plant.act_i] + act_force[:, plant.act_drive]
    on_drive = np.array([float(np.sum(bank.slip_coefs[i][bank.slip_dofs[i] == plant.drive_dof]))
                         for i in range(len(layout.clutches))])
    drive_limit = drive_limit_check(frc_act[:, plant.drive_dof].copy(), own, act_force[:, plant.act_clutch], on_drive,
                                    (lo, hi), qvel_all[:, plant.drive_dof], h, bank.names)
    dof = plant.dof
    every = np.array_equal(dof, np.arange(nv))   # the reduced coordinates are all of MuJoCo's dofs, in order
    qvel = qvel_all if every else qvel_all[:, dof]
    f_all = frc_act   # summed in place: frc_act, frc_pas and frc_app are not used apart
    f_all += frc_pas
    f_all += frc_app
    f_applied = f_all if every else f_all[:, dof]
    motor = np.clip(own, lo, hi)
    load = act_force[:, plant.act_load]
    shaft_torque, shaft_twist = {}, {}
    for i, sh in enumerate(layout.shafts):
        c = spec.params[sh.damping] if sh.damping else 0.0
        shaft_twist[sh.name] = twist[:, i]
        shaft_torque[sh.name] = spec.params[sh.stiffness] * twist[:, i] + c * twist_rate[:, i]
    slip_torque = act_force[:, plant.act_clutch]
    clutch_total = lock_all + slip_torque
    clutch = {c.name: clutch_total[:, i] for i, c in enumerate(layout.clutches)}
    # einsum, not BLAS: a tall matrix product is threaded, many times slower on a busy machine
    slip = np.empty((n_steps + 1, len(layout.clutches)))
    for i, c in enumerate(layout.clutches):
        slip[:, i] = np.einsum("ij,j->i", qvel, np.asarray(reduced.clutch_row(c.name), dtype=float))
    events = clutch_events(bank, slip, slip_torque, lock_all, n_steps)
    energy = energy_check(bank, qvel_all, f_all, full_mass_matrix(model, d), slip, slip_torque)
    energy["drive_limit"] = drive_limit
    if not drive_limit["ok"]:
        energy["status"] = "fail"

    return RunResult(spec, reduced, model, t, qvel, f_applied, motor, load, clutch,
                     qvel_all[:, plant.drive_dof].copy(), qvel_all[:, plant.load_dof].copy(),
                     segments, records, event_log, clutch_events=events, energy_check=energy,
                     warnings=start_warnings + run_warnings(events, energy, spec.duration_s),
                     road_load_torque=None if road is None else act_force[:, road.act].copy(),
                     shaft_torque=shaft_torque, shaft_twist=shaft_twist,
                     drive_sync=[] if sync is None else [tuple(sp) for sp in sync.spans],
                     fast_path={**(dict(fast.stats) if fast is not None else no_fast_path(
                         "per-step Python work (sampled PI, ripple, road load)" if fast_path else "not requested")),
                                "lean_steps": 0 if lean is None else lean.steps})
