"""``twin bench``: what the twin costs on this machine, measured in one run.

(a) The twin's cost per simulated step against a bare :func:`mujoco.rollout.rollout` of the same
    compiled model (:func:`twin.sim.compile_model` of the paper scenario's spec) stepped with
    constant controls (the PI set speed, the load torque) for the same number of steps from the
    same initial state (rest, initial gear's lock closed). The twin's cost is the wall time of
    :func:`twin.sim.run` over its steps: its setup, the Python loop at the steps where something
    happens (shift logic, clutch events, fault checks), the stretches between them inside MuJoCo
    (:mod:`twin.sim.fastpath`) with the recording of velocities, forces and lock forces rebuilt
    from their states, and the run's clutch report and energy check.
(b) The paper scenario's real-time factor: simulated seconds over the wall seconds of
    :func:`twin.sim.run` (the physics and its recording); beside it, the same for the whole
    ``twin run`` path (parse with :func:`twin.io.scenario.load_scenario`, then
    :func:`twin.commands.run_folder.run_to_folder`, the function the command calls: run, jump
    comparison, summary, four plots, files).
(c) The diagnosis wall time for one case of the test-bench bank (:mod:`twin.perf.diagnosis_timing`);
    with ``bank``, the generation of a fixed subset of the default bank and the median diagnosis
    over its cases instead.
(d) The peer a user with only this train would write (:mod:`twin.perf.peer`, a reduced ODE with
    events in SciPy) on the paper experiment, checked against the twin's fine reference.
(e) The twin's accuracy against that reference timestep by timestep, and the coarsest timestep
    that keeps lock times, speeds and jumps (:mod:`twin.perf.accuracy`).
(f) How a run's cost grows with the recording's length and the model's size
    (:mod:`twin.perf.scaling`), and the peak resident set of the process and of its children.

Timings (a), (b) and (d) are repeated ``repeats`` times: the figures are the best (the least
disturbed by the rest of the machine), the medians are given beside them. (c), (e) and (f) are
timed once each. No figure here is a pass/fail threshold.
"""

from __future__ import annotations

import os
import platform
import statistics
import tempfile
import time
from pathlib import Path
from typing import Callable

import mujoco
import numpy as np
from mujoco import rollout

from twin.commands.run_folder import run_to_folder
from twin.io.scenario import load_scenario
from twin.perf import accuracy, diagnosis_timing, scaling
from twin.perf.peer import simulate_peer
from twin.progress import progress_of
from twin.sim.faults import quiet_mujoco
from twin.sim.run import compile_model, run

PAPER_SCENARIO = "paper_upshift"
BANK_SCENARIO = diagnosis_timing.BANK_SCENARIO


def _timed(fn: Callable[[], object], repeats: int, done: Callable[[], object] = lambda: None) -> list[float]:
    """Wall times of ``repeats`` calls of ``fn``; ``done`` is called after each, outside the timing."""
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        walls.append(time.perf_counter() - t0)
        done()
    return walls


def _rollout_inputs(spec, model: mujoco.MjModel):
    """Initial state (as twin.sim.run sets it for a start from rest) and the constant controls."""
    data = mujoco.MjData(model)
    mujoco.mj_resetData(model, data)
    closed = spec.layout.gears[spec.initial_gear]
    for c in spec.layout.clutches:
        data.eq_active[model.equality(c.name).id] = 1 if c.name in closed else 0
    what = mujoco.mjtState.mjSTATE_FULLPHYSICS
    x0 = np.empty(mujoco.mj_stateSize(model, what))
    mujoco.mj_getState(model, data, x0, what)
    u = np.zeros(model.nu)
    u[model.actuator("motor_p").id] = spec.controller.set_speed_rad_s
    u[model.actuator("motor_i").id] = spec.controller.set_speed_rad_s
    u[model.actuator("load").id] = -spec.load_torque_Nm
    return data, x0, u


def _run_command_wall(scenario_path: Path) -> float:
    """Wall time of the ``twin run`` path (parse, run, outputs) into a temporary folder."""
    with tempfile.TemporaryDirectory(prefix="twin-bench-") as tmp:
        t0 = time.perf_counter()
        run_to_folder(load_scenario(scenario_path), Path(tmp) / "out")
        return time.perf_counter() - t0


def _peer(spec, repeats: int, stages) -> tuple[dict, object]:
    walls, results = [], []
    for _ in range(repeats):
        results.append(simulate_peer(spec))
        walls.append(results[-1].wall_s)
        stages.update(1, last="peer")
    return {"peer_ode_wall_s": min(walls), "peer_ode_wall_s_median": statistics.median(walls)}, results[-1]


def bench(*, repeats: int = 3, skip_diagnosis: bool = False, jobs: int = 2, run_command: bool = True,
          accuracy_ladder: bool = True, scaling_runs: bool = True, bank: bool = False,
          timesteps=accuracy.LADDER_S, lengths=scaling.LENGTHS_S, progress=None) -> dict:
    """Measure (a) to (f) of the module docstring; returns a JSON-ready dict.

    Keys always present: ``step_cost_ratio_vs_rollout``, ``realtime_factor``, ``paper_run_wall_s``,
    ``peer_ode_wall_s``, ``peak_rss_mb``, and (None where not measured) ``diagnosis_wall_s``,
    ``diagnosis_median_s``, ``bank_wall_s``, ``accuracy_vs_fine``, ``scaling``.
    ``run_command=False`` leaves out the ``twin run`` timing, ``skip_diagnosis`` the diagnosis,
    ``accuracy_ladder=False`` the ladder (and the peer's check against the fine reference),
    ``scaling_runs=False`` the scaling runs; ``bank`` times the bank subset and the median diagnosis
    (minutes) instead of the one-case diagnosis. ``progress`` (:mod:`twin.progress`) counts the timings."""
    if repeats < 1:
        raise ValueError("repeats: expected at least 1")
    scenario = load_scenario(PAPER_SCENARIO)
    spec = scenario.spec
    steps = int(round(spec.duration_s / spec.timestep_s))
    diagnosis = not skip_diagnosis
    total = (3 * repeats + repeats * run_command + diagnosis + accuracy_ladder * (1 + len(timesteps))
             + scaling_runs * (len(lengths) + len(scaling.SIZE_SCENARIOS)))
    stages = progress_of(progress).task("bench", total=total, unit="timing")

    run_walls = _timed(lambda: run(spec), repeats, lambda: stages.update(1, last="twin.sim.run"))

    with quiet_mujoco():
        model = compile_model(spec)
        data, x0, u = _rollout_inputs(spec, model)
        state = np.empty((1, steps, x0.size))
        rollout_walls = _timed(lambda: rollout.rollout(model, data, x0[None], u[None, None, :], nstep=steps,
                                                       state=state), repeats, lambda: stages.update(1, last="rollout"))
    if not np.all(np.isfinite(state)):
        raise RuntimeError("the bare rollout went non-finite")

    twin_us = min(run_walls) / steps * 1e6
    rollout_us = min(rollout_walls) / steps * 1e6
    out = {
        "step_cost_ratio_vs_rollout": twin_us / rollout_us,
        "realtime_factor": spec.duration_s / min(run_walls),
        "diagnosis_wall_s": None,
        "twin_step_us": twin_us,
        "rollout_step_us": rollout_us,
        "twin_step_us_median": statistics.median(run_walls) / steps * 1e6,
        "rollout_step_us_median": statistics.median(rollout_walls) / steps * 1e6,
        "realtime_factor_median": spec.duration_s / statistics.median(run_walls),
        "run_wall_s": min(run_walls),
        "paper_run_wall_s": min(run_walls),
        "rollout_wall_s": min(rollout_walls),
        "realtime_factor_run_command": None,
        "run_command_wall_s": None,
        "scenario": str(scenario.path.name),
        "steps": steps,
        "timestep_s": spec.timestep_s,
        "simulated_s": spec.duration_s,
        "repeats": repeats,
        "statistic": f"best of {repeats} (medians in the *_median keys); the diagnosis, the ladder and the "
                     "scaling runs are timed once",
        "machine": {"python": platform.python_version(), "mujoco": mujoco.__version__,
                    "cpus": os.cpu_count(), "platform": platform.platform(), "numpy": np.__version__},
        "accuracy_vs_fine": None, "scaling": None, "bank_wall_s": None, "diagnosis_median_s": None,
    }
    peer_walls, peer = _peer(spec, repeats, stages)
    out.update(peer_walls)
    out["peer"] = dict(accuracy.peer_summary(peer), vs_fine=None)
    if run_command:
        walls = []
        for _ in range(repeats):
            walls.append(_run_command_wall(scenario.path))
            stages.update(1, last="twin run")
        out["run_command_wall_s"] = min(walls)
        out["realtime_factor_run_command"] = spec.duration_s / min(walls)
    if accuracy_ladder:
        ref, ref_wall = accuracy.reference_run(scenario)
        stages.update(1, last="reference")
        out["peer"]["vs_fine"] = accuracy.peer_check(peer, ref)
        ladder = accuracy.ladder(scenario, ref, ref_wall, timesteps, stages)
        if ladder["coarsest_passing_wall_s"] is not None:
            ladder["coarsest_vs_peer_cost"] = ladder["coarsest_passing_wall_s"] / out["peer_ode_wall_s"]
        out["accuracy_vs_fine"] = ladder
        del ref
    if scaling_runs:
        out["scaling"] = {"length": scaling.length_scaling(lengths, task=stages), "size": scaling.size_scaling(task=stages)}
    if diagnosis:
        out.update(diagnosis_timing.bank_subset(jobs, progress=progress) if bank
                   else diagnosis_timing.one_case(jobs, progress))
        stages.update(1, last="diagnosis")
    out["peak_rss_mb"] = scaling.peak_rss_mb()
    stages.close()
    return out


def _ms(h) -> str:
    return "-" if h is None else f"{h * 1e3:g} ms"


def _extra_lines(r: dict) -> list[str]:
    """The peer, the ladder, the scaling runs, the bank and the memory, where measured."""
    lines = [f"  {'ODE peer (solve_ivp LSODA, events)':<44} {r['peer_ode_wall_s']:8.3f} s  "
             f"(lock at {', '.join(f'{t:.5f}' for d in r['peer']['lock_time_s'] for t in d.values())} s)"]
    fine = r["peer"].get("vs_fine")
    if fine is not None:
        lines.append(f"  {'peer vs fine twin: lock, final speeds':<44} {fine['lock_dev_vs_fine_s'] * 1e3:8.3f} ms, "
                     f"{fine['final_speed_dev_vs_fine_rpm']:.2g} rpm ({'agree' if fine['agrees'] else 'DISAGREE'})")
    acc = r.get("accuracy_vs_fine")
    if acc is not None:
        lines.append(f"accuracy against the twin at {_ms(acc['reference_timestep_s'])} ({acc['reference_wall_s']:.2f} s):")
        lines.append(f"  {'timestep':>9} {'wall s':>7} {'lock dev ms':>11} {'speed dev rpm':>13} {'jump error':>10}")
        for row in acc["rows"]:
            if row.get("failed"):
                lines.append(f"  {_ms(row['timestep_s']):>9} failed: {row['failed']}")
                continue
            lines.append(f"  {_ms(row['timestep_s']):>9} {row['wall_s']:7.3f} {row['lock_dev_s'] * 1e3:11.3f} "
                         f"{row['max_speed_dev_rpm']:13.4f} {row['max_jump_rel_error']:10.2e}"
                         f"{'' if row['passes'] else '   (fails)'}")
        if acc["coarsest_passing_timestep_s"] is not None:
            lines.append(f"  coarsest passing: {_ms(acc['coarsest_passing_timestep_s'])}, "
                         f"{acc['coarsest_passing_wall_s']:.3f} s, {acc['coarsest_vs_peer_cost']:.1f} x the peer")
    sc = r.get("scaling")
    if sc is not None:
        ln = sc["length"]
        lines.append(f"scaling with length ({ln['scenario']}, {_ms(ln['timestep_s'])}): " + ", ".join(
            f"{row['duration_s']:g} s in {row['wall_s']:.2f} s" for row in ln["rows"])
            + (f"; log-log slope {ln['loglog_slope']:.3f} ({'linear' if ln['linear'] else 'not linear'})"
               if ln["loglog_slope"] is not None else ""))
        lines.append("scaling with size: " + ", ".join(
            f"{row['model']} ({row['nv']} dof) {row['step_us']:.1f} us/step" for row in sc["size"]["rows"]))
    if r.get("bank_wall_s") is not None:
        b = r["bank"]
        lines.append(f"bank subset ({b['cases']} cases, jobs=1): {r['bank_wall_s']:.1f} s; the default bank's "
                     f"{b['default_bank_cases']} cases at jobs={b['estimate_jobs']}: about {b['default_bank_estimate_s']:.0f} s")
        lines.append(f"diagnosis median over those cases: {r['diagnosis_median_s']:.1f} s")
    rss = r["peak_rss_mb"]
    lines.append(f"peak resident set: {rss['process']:.0f} MB (process), {rss['children']:.0f} MB (children)")
    return lines


def table(r: dict) -> str:
    """The figures as a small text table."""
    m = r["machine"]
    lines = [
        f"twin bench on this machine (MuJoCo {m['mujoco']}, Python {m['python']}, {m['cpus']} CPUs); "
        f"{r['statistic']}",
        f"{r['scenario']}: {r['steps']} steps of {r['timestep_s'] * 1e3:g} ms ({r['simulated_s']:g} s simulated)",
        f"  {'twin.sim.run per step':<44} {r['twin_step_us']:8.2f} us   (median {r['twin_step_us_median']:.2f})",
        f"  {'mujoco.rollout.rollout per step':<44} {r['rollout_step_us']:8.2f} us   "
        f"(median {r['rollout_step_us_median']:.2f})",
        f"  {'step cost ratio vs rollout':<44} {r['step_cost_ratio_vs_rollout']:8.2f}",
        f"  {'real-time factor, twin.sim.run':<44} {r['realtime_factor']:8.2f} x  "
        f"(median {r['realtime_factor_median']:.2f})",
    ]
    if r.get("realtime_factor_run_command") is not None:
        lines.append(f"  {'real-time factor, twin run (with outputs)':<44} {r['realtime_factor_run_command']:8.2f} x  "
                     f"({r['run_command_wall_s']:.2f} s)")
    lines += _extra_lines(r)
    if r.get("diagnosis_wall_s") is None:
        lines.append("diagnosis of one bank case: skipped")
    else:
        made = f"; making the case took {r['bank_one_case_wall_s']:.1f} s" if r.get("bank_one_case_wall_s") else ""
        lines.append(f"diagnosis of one bank case ({BANK_SCENARIO}, jobs={r['diagnosis_jobs']}): "
                     f"{r['diagnosis_wall_s']:.1f} s, one run ({r['diagnosis_simulations']} simulations{made})")
    return "\n".join(lines)
