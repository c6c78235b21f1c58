"""The diagnosis's kept runs (twin.diagnosis.evaluate.run_kept): an equal spec gets the kept run,
which is the run to the last bit; a spec that differs in any value, or does not pickle, is run."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from twin.diagnosis import evaluate
from twin.io.scenario import load_scenario
from twin.sim.run import run
from twin.sim.spec import StateEvent


@pytest.fixture()
def spec():
    evaluate._RUNS.clear()
    yield dataclasses.replace(load_scenario("bench_base").spec, duration_s=0.2)
    evaluate._RUNS.clear()


def test_an_equal_spec_gets_the_kept_run_which_is_the_run(spec):
    kept = evaluate.run_kept(spec)
    again = evaluate.run_kept(dataclasses.replace(spec))   # another object, equal in every value
    assert again is kept
    fresh = run(spec)
    for name in ("qvel", "f_applied", "motor_torque", "load_torque", "drive_speed", "load_speed"):
        assert np.array_equal(getattr(fresh, name), getattr(kept, name)), name   # bitwise: tolerance 0


def test_a_spec_that_differs_or_does_not_pickle_is_run(spec):
    kept = evaluate.run_kept(spec)
    nearby = dataclasses.replace(spec, load_torque_Nm=float(np.nextafter(spec.load_torque_Nm, np.inf)))
    assert evaluate.run_kept(nearby) is not kept   # one ulp of the load is another run
    jump = dataclasses.replace(spec, state_events=(StateEvent(0.1, lambda red, v: v, "no change"),))
    assert evaluate._spec_key(jump) is None   # a lambda has no pickle: such a spec has no key
    assert evaluate.run_kept(jump) is not evaluate.run_kept(jump)


def test_only_the_last_runs_are_kept(spec):
    specs = [dataclasses.replace(spec, load_torque_Nm=spec.load_torque_Nm + 0.01 * i)
             for i in range(evaluate.RUN_CACHE + 1)]
    first = evaluate.run_kept(specs[0])
    for s in specs[1:]:
        evaluate.run_kept(s)
    assert len(evaluate._RUNS) == evaluate.RUN_CACHE
    assert evaluate.run_kept(specs[0]) is not first   # the oldest was let go
