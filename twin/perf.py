"""``twin bench``: what the twin costs on this machine, as ratios measured in one run.

(a) The twin's cost per simulated step against a bare :func:`mujoco.rollout.rollout` of the same
    compiled model (:func:`twin.sim.compile_model` of the paper scenario's spec) stepped with
    constant controls (the PI set speed, the load torque) for the same number of steps from the
    same initial state (rest, initial gear's lock closed). The twin's cost is the wall time of
    :func:`twin.sim.run` over its steps: the Python loop around ``mj_step`` (shift logic, fault
    checks, ripple hook) and the per-step recording of velocities, forces and lock forces.
(b) The paper scenario's real-time factor: simulated seconds over the wall seconds of
    :func:`twin.sim.run` (the physics and its recording); beside it, the same for the whole
    ``twin run`` path (parse with :func:`twin.io.scenario.load_scenario`, then
    :func:`twin.commands.run_folder.run_to_folder`, the function the command calls: run, jump
    comparison, summary, four plots, files).
(c) The diagnosis wall time for one case of the test-bench bank (``scenarios/bench_base.toml``,
    made with :func:`twin.rig.bank.make_bank` with ``limit=1`` in a temporary folder), timed
    around :func:`twin.diagnosis.verdict.diagnose` with ``jobs`` worker processes.

Timings (a) and (b) are repeated ``repeats`` times: the figures are the best (the least disturbed
by the rest of the machine), the medians are given beside them. (c) is timed once (tens of
seconds). No figure here is a pass/fail threshold.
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
from twin.diagnosis.verdict import diagnose
from twin.io.scenario import load_scenario
from twin.progress import progress_of
from twin.rig.bank import make_bank
from twin.sim.faults import quiet_mujoco
from twin.sim.run import compile_model, run

PAPER_SCENARIO = "paper_upshift"
BANK_SCENARIO = "bench_base"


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


def _diagnosis(jobs: int, progress=None) -> dict:
    with tempfile.TemporaryDirectory(prefix="twin-bench-") as tmp:
        tmp = Path(tmp)
        t0 = time.perf_counter()
        answers = make_bank(load_scenario(BANK_SCENARIO), tmp / "bank", tmp / "answers.json", limit=1)
        bank_wall = time.perf_counter() - t0
        (case_id,) = answers["cases"]
        case = tmp / "bank" / "cases" / case_id
        scenario = load_scenario(case / "scenario.toml")
        t0 = time.perf_counter()
        out = diagnose(scenario, case / "recording.csv", jobs=jobs, progress=progress)
        wall = time.perf_counter() - t0
    result = out[0].to_json()
    return {"diagnosis_wall_s": wall, "diagnosis_jobs": jobs, "diagnosis_verdict": result.get("verdict"),
            "diagnosis_simulations": result.get("simulations"), "bank_one_case_wall_s": bank_wall}


def bench(*, repeats: int = 3, skip_diagnosis: bool = False, jobs: int = 2, run_command: bool = True,
          progress=None) -> dict:
    """Measure (a), (b) and (c) of the module docstring; returns a JSON-ready dict.

    Keys always present: ``step_cost_ratio_vs_rollout``, ``realtime_factor``, ``diagnosis_wall_s``
    (None with ``skip_diagnosis``). ``run_command=False`` leaves out the ``twin run`` timing.
    ``progress`` (:mod:`twin.progress`) counts the timings."""
    if repeats < 1:
        raise ValueError("repeats: expected at least 1")
    scenario = load_scenario(PAPER_SCENARIO)
    spec = scenario.spec
    steps = int(round(spec.duration_s / spec.timestep_s))
    stages = progress_of(progress).task("bench", total=2 * repeats + repeats * run_command + (not skip_diagnosis),
                                        unit="timing")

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
        "rollout_wall_s": min(rollout_walls),
        "realtime_factor_run_command": None,
        "run_command_wall_s": None,
        "scenario": str(scenario.path.name),
        "steps": steps,
        "timestep_s": spec.timestep_s,
        "simulated_s": spec.duration_s,
        "repeats": repeats,
        "statistic": f"best of {repeats} (medians in the *_median keys); the diagnosis is timed once",
        "machine": {"python": platform.python_version(), "mujoco": mujoco.__version__,
                    "cpus": os.cpu_count(), "platform": platform.platform(), "numpy": np.__version__},
    }
    if run_command:
        walls = []
        for _ in range(repeats):
            walls.append(_run_command_wall(scenario.path))
            stages.update(1, last="twin run")
        out["run_command_wall_s"] = min(walls)
        out["realtime_factor_run_command"] = spec.duration_s / min(walls)
    if not skip_diagnosis:
        out.update(_diagnosis(jobs, progress))
        stages.update(1, last="diagnosis")
    stages.close()
    return out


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
    if r.get("diagnosis_wall_s") is None:
        lines.append("diagnosis of one bank case: skipped (--skip-diagnosis)")
    else:
        lines.append(f"diagnosis of one bank case ({BANK_SCENARIO}, jobs={r['diagnosis_jobs']}): "
                     f"{r['diagnosis_wall_s']:.1f} s, one run ({r['diagnosis_simulations']} simulations; "
                     f"making the case took {r['bank_one_case_wall_s']:.1f} s)")
    return "\n".join(lines)

