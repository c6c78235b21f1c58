"""``twin fleet bench``: its extrapolation is the stated formula, and (slow) a short measurement
has every figure, each consistent with the others. No timing is asserted."""

from __future__ import annotations

import pytest

from twin.cli import main
from twin.fleet.bench import bench_table, extrapolate, fleet_bench


def test_extrapolation_is_worker_bound_until_the_scheduler_saturates():
    # T = 1 s, o = 10 ms, 10 kB over 125 MB/s (80 us): a worker passes 1 / 1.01008 tasks/s; the
    # scheduler at 1 ms a task passes 1000/s: 1000 workers (990/s) are not yet bound by it, 2000
    # workers are (efficiency 1000 T / W = 0.5).
    rows = extrapolate(1.0, 0.01, 10_000, workers=(10, 1000, 2000), scheduler_s=1e-3, network_b_per_s=125e6)
    assert rows[0]["throughput_per_s"] == pytest.approx(10 / 1.01008, rel=1e-12) and rows[0]["bound"] == "workers"
    assert rows[1]["throughput_per_s"] == pytest.approx(1000 / 1.01008, rel=1e-12) and rows[1]["bound"] == "workers"
    assert rows[2]["throughput_per_s"] == 1000.0 and rows[2]["bound"] == "scheduler"
    assert rows[2]["efficiency"] == pytest.approx(0.5, rel=1e-12)
    assert extrapolate(0.5, 0.0, 0, workers=(1000,))[0]["efficiency"] == pytest.approx(0.5)


@pytest.mark.slow
def test_a_short_bench_has_consistent_figures(capsys):
    r = fleet_bench("bench_base", tasks=2, rounds=2)
    assert [run["workers"] for run in r["runs"]] == [1, 2] and all(run["errors"] == 0 for run in r["runs"])
    rounds = r["per_round"]
    assert r["rounds"] == 2 and [x["order"] for x in rounds] == [[1, 2], [2, 1]]   # the order alternates
    for x in rounds:
        one, two = x["runs"]
        assert x["speedup_2_vs_1"] == pytest.approx(one["wall_s"] / two["wall_s"], rel=1e-12)
        assert x["overhead_per_task_vs_direct_s"] == pytest.approx(one["wall_s"] / 2 - x["direct_task_s"], rel=1e-12)
        assert x["plain_speedup_2_vs_1"] == pytest.approx(x["plain_processes"][0]["wall_s"] /
                                                          x["plain_processes"][1]["wall_s"], rel=1e-12)
    # every figure is the median over the rounds (of two: their mean)
    for j, run in enumerate(r["runs"]):
        assert run["wall_s"] == pytest.approx((rounds[0]["runs"][j]["wall_s"] + rounds[1]["runs"][j]["wall_s"]) / 2)
        assert run["throughput_per_s"] == pytest.approx(2 / run["wall_s"], rel=1e-12)
    ups = [x["speedup_2_vs_1"] for x in rounds]
    assert r["speedup_2_vs_1"] == pytest.approx(sum(ups) / 2) and r["speedup_2_vs_1_range"] == [min(ups), max(ups)]
    assert r["task_s"] == pytest.approx((rounds[0]["direct_task_s"] + rounds[1]["direct_task_s"]) / 2)
    assert r["bytes_in_per_task"] > 0 and r["bytes_out_per_task"] > r["bytes_in_per_task"] / 10
    plain = r["plain_processes"]   # the same batch in 1 and 2 plain processes, without Dask
    assert [p["processes"] for p in plain] == [1, 2] and all(p["task_s"] > 0 for p in plain)
    table = bench_table(r)
    assert "without Dask" in table and "the median of 2 round(s)" in table and len(r["extrapolation"]) == 3
    assert main(["fleet", "bench", "bench_base", "--tasks", "1"]) == 2   # at least 2 tasks
    assert "--tasks" in capsys.readouterr().err
    assert main(["fleet", "bench", "bench_base", "--rounds", "0"]) == 2
    assert "--rounds" in capsys.readouterr().err
