"""Every scenario file runs headless to the end without MuJoCo warnings (the run stops with a
TwinRunError on any), and each of its shifts compares within 0.1% (1% at the bench's coarser
timestep) where the lock is ideal."""

from __future__ import annotations

import numpy as np
import pytest

from twin.analysis.compare import compare_jumps
from twin.io.scenario import list_scenarios, load_scenario
from twin.sim.run import run


@pytest.mark.parametrize("path", list_scenarios(), ids=lambda p: p.stem)
def test_scenario_runs_clean(path):
    sc = load_scenario(path)
    result = run(sc.spec)   # raises on MuJoCo warnings or non-finite state
    assert np.all(np.isfinite(result.qvel))
    jumps = compare_jumps(result, sc.comparison_window_s)
    assert len(jumps) == len(sc.spec.shifts)
    for j in jumps:
        # 0.1% holds at the comparison timestep (0.1 ms) into one-DOF gears; coarser
        # scenarios (the bench's diagnosis twin at 0.5 ms) are held to 1%
        tol = 1e-3 if sc.spec.timestep_s <= 1e-4 else 1e-2
        if j.to_gear in ("gear1", "gear2"):
            assert j.max_rel_error < tol, (path.stem, j.t_s, j.rel_error)
