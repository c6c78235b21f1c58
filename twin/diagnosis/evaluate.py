"""Twin simulations for the diagnosis, at the recording's sample times, in worker processes."""

from __future__ import annotations

import copyreg
import io
import pickle
from collections import OrderedDict
from dataclasses import replace
from types import MappingProxyType
from typing import ClassVar, Sequence

import numpy as np

from twin.diagnosis.experiment import Experiment, experiment
from twin.diagnosis.measurement import held, moving_average, observe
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


# ----- runs asked for again ----------------------------------------------------------------------
# A diagnosis asks for the same run more than once (a candidate whose effect acts on a measured
# channel only runs the nominal physics; a parameter that enters no spec value leaves its
# finite-difference run the nominal one), usually within a few requests of each other. Each process
# keeps its last RUN_CACHE runs, keyed by the spec's pickled bytes: equal bytes are equal specs, and
# a run is a deterministic function of its spec, so a kept run is the run to the last bit. A spec
# that does not pickle is run every time. A kept run of the bench experiment holds about 2.6 MB.
RUN_CACHE = 8
_RUNS: OrderedDict = OrderedDict()


def _proxy(mapping):   # a mapping proxy's place in a key (a key is compared, never loaded)
    return mapping


class _KeyPickler(pickle.Pickler):
    dispatch_table: ClassVar[dict] = {**copyreg.dispatch_table, MappingProxyType: lambda m: (_proxy, (dict(m),))}


def _spec_key(spec: RunSpec) -> bytes | None:
    buf = io.BytesIO()
    try:
        _KeyPickler(buf, protocol=pickle.HIGHEST_PROTOCOL).dump(spec)
    except (pickle.PicklingError, TypeError, AttributeError):
        return None
    return buf.getvalue()


def run_kept(spec: RunSpec):
    """``run(spec)``, or this process's kept result of an equal spec (module note above)."""
    key = _spec_key(spec)
    if key is not None and key in _RUNS:
        _RUNS.move_to_end(key)
        return _RUNS[key]
    result = run(spec)
    if key is not None:
        _RUNS[key] = result
        while len(_RUNS) > RUN_CACHE:
            _RUNS.popitem(last=False)
    return result


FINE = "_fine"   # key of the twin's own channels on its own time grid, for refitting the sensors
LOCKS = "_locks"  # key of each shift's last lock time (None where a lock never closed)


def simulate(exp: Experiment, effects: Sequence[EffectInstance], spec: RunSpec | None = None, *,
             sensor: dict | None = None, fine: bool = False) -> dict | None:
    """The twin's channels as the recording's sensors read them at its sample times (None if the
    run faulted). ``sensor``: channel -> (delay, filter, gain, offset) (twin.diagnosis.measurement),
    by default the documented sensors. ``fine``: also the unsensed channels on the twin's grid."""
    spec = apply_effects(spec or exp.spec, effects)
    try:
        result = run_kept(spec)
    except (TwinRunError, ValueError):
        return None
    m = measure(result, effects)
    t = exp.recording.time_s
    sensor = sensor or exp.sensor_means()
    out = {}
    for ch in exp.channels:
        y, s = np.asarray(m.channels[ch], dtype=float), exp.sampling.get(ch)
        if s is not None:
            y = moving_average(y, float(m.t_s[1] - m.t_s[0]), s.average_s)
        out[ch] = observe(m.t_s, y, t, sensor[ch][:4], *sensor[ch][4:])
        if s is not None:
            out[ch] = held(out[ch], s)
    if fine:
        out[FINE] = (m.t_s.copy(), {ch: np.asarray(m.channels[ch]) for ch in exp.channels})   # not the kept run's
        out[LOCKS] = tuple(float(result.t[max(r.k_locked.values())]) if len(r.k_locked) == len(r.oncoming) else None
                           for r in result.shifts)
    return out


def with_control(spec: RunSpec, control: dict | None) -> RunSpec:
    """``spec`` with its controller's fields changed as ``control`` says (e.g. ``delay_samples``)."""
    return replace(spec, controller=replace(spec.controller, **control)) if control else spec


def _eval_task(task):
    """Worker: (effects as plain dicts, nuisance indices, x, sensor, fine, controller changes) ->
    channels or None."""
    effect_dicts, nuis_idx, x, sensor, fine, control = task
    exp, layout = _W["exp"], _W["layout"]
    spec = with_nuisance(with_control(exp.spec, control), nuisance_for(layout).subset(nuis_idx), x)
    effects = [check_instance(EffectInstance(e["id"], e["values"], e["options"]), layout, "diagnosis", e["id"])
               for e in effect_dicts]
    return simulate(exp, effects, spec, sensor=sensor, fine=fine)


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
