"""Twin simulations for the diagnosis, at the recording's sample times, in worker processes."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from twin.diagnosis.experiment import Experiment, experiment
from twin.diagnosis.params import nuisance_for, with_nuisance
from twin.effects import EffectInstance, apply_effects, check_instance, measure
from twin.errors import TwinRunError
from twin.io.scenario import load_scenario
from twin.progress import NULL
from twin.sim.run import run
from twin.sim.spec import RunSpec
from twin.sim.workers import map_tasks, worker_pool

# ----- simulation workers -------------------------------------------------------------------------
_W: dict = {}


def _init_worker(scenario_path: str, recording_path: str, drive: str):
    scenario = load_scenario(scenario_path)
    exp = experiment(scenario, recording_path, drive)
    _W["exp"] = exp
    _W["layout"] = scenario.layout


def simulate(exp: Experiment, effects: Sequence[EffectInstance], spec: RunSpec | None = None) -> dict | None:
    """The twin's channels at the recording's sample times (None if the run faulted)."""
    spec = apply_effects(spec or exp.spec, effects)
    try:
        result = run(spec)
    except (TwinRunError, ValueError):
        return None
    m = measure(result, effects)
    t = exp.recording.time_s
    dt = 1.0 / exp.recording.meta.sample_rate_hz
    out = {}
    for ch in exp.channels:
        # encoder speed: the angle difference over the last sample period, centred dt/2 earlier
        lag = exp.speed_latency_s + dt / 2 if ch.endswith("_rpm") else exp.torque_latency_s
        out[ch] = np.interp(t - lag, m.t_s, m.channels[ch])
    return out


def _eval_task(task):
    """Worker: (effects as plain dicts, nuisance indices, x) -> channels or None."""
    effect_dicts, nuis_idx, x = task
    exp, layout = _W["exp"], _W["layout"]
    spec = with_nuisance(exp.spec, nuisance_for(layout).subset(nuis_idx), x)
    effects = [check_instance(EffectInstance(e["id"], e["values"], e["options"]), layout, "diagnosis", e["id"])
               for e in effect_dicts]
    return simulate(exp, effects, spec)


class Evaluator:
    """Runs twin simulations for the diagnosis, in parallel worker processes where allowed."""

    def __init__(self, exp: Experiment, layout, *, jobs: int = 1):
        self.exp, self.layout, self.jobs = exp, layout, jobs
        self.count = 0
        self.pool = None
        self.progress = NULL   # batches of simulations are counted here
        _W["exp"], _W["layout"] = exp, layout   # single evaluations run here
        if jobs > 1:
            self.pool = worker_pool(jobs, _init_worker, (exp.scenario_path, exp.recording_path, exp.drive))

    def close(self):
        if self.pool:
            self.pool.shutdown()

    def many(self, tasks: list) -> list:
        self.count += len(tasks)
        if len(tasks) == 1:
            return [_eval_task(tasks[0])]
        with self.progress.task("simulations", total=len(tasks), unit="sim") as task:
            return map_tasks(self.pool, _eval_task, tasks, task)
