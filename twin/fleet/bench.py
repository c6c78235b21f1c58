"""``twin fleet bench``: what a batch on Dask costs, measured on a sweep of real twin runs.

The tasks are ``tasks`` runs of the scenario (by default the AMT truck's four up-shifts, about
1.5 s a run; the capacity of the layout's first clutch stepped over +-``BENCH_SPREAD`` of its
nominal, so that no two are alike), the function a sweep runs (:func:`twin.fleet.tasks.sweep_task`).
One LocalCluster of 2 process workers (one thread each) is started, and one warm-up task run on
each worker. Then, ``rounds`` times:

1. **direct**: each task called in this process, one after the other (after one call to warm up,
   before the first round); its mean is the round's task time T;
2. **1 and 2 workers**: the whole batch through :func:`twin.fleet.batch.run_batch`, the path the
   commands take (no store), restricted to one of the cluster's workers, then on both.
   Throughput = tasks / wall time; the speed-up is the ratio of the two; the overhead per task is
   the 1-worker wall time per task less T (against a direct call) and less the task's own time
   measured on the worker (Dask's share);
3. **the same without Dask**: the batch in 1, then 2 plain worker processes (a process pool, one
   warm-up task each, the tasks handed out one at a time as they finish): their speed-up is what
   the machine itself gives two processes, the reference for Dask's, and their task times say how
   much a task slows when both cores compute.

The order of 1 and 2 workers (and processes) alternates from round to round. A figure is the
median over the rounds, each round's kept beside it (``per_round``): a shared machine's speed
drifts by tens of per cent from one minute to the next, and a speed-up measured once, as two
batches one after the other, carries that drift. **Data moved per task**: the pickled task
(function reference and arguments) and its record.

From these, an extrapolation to 10, 100 and 1000 workers under stated assumptions
(:func:`extrapolate`). The machine's load average is recorded beside the numbers: a loaded
machine makes every figure worse and the speed-up less than the worker count.
"""

from __future__ import annotations

import os
import pickle
import platform
import statistics
import time
from typing import Callable

from twin.fleet.batch import dask_client, run_batch
from twin.fleet.sweep import plan_sweep, sweep_tasks
from twin.fleet.tasks import sweep_task
from twin.progress import progress_of

BENCH_SCENARIO = "amt_truck_upshifts"
BENCH_SPREAD = 0.1
WORKER_COUNTS = (1, 2)
ROUNDS = 3                    # each measurement repeated, the order of 1 and 2 workers alternating
SCHEDULER_S_PER_TASK = 1e-3   # "Each task suffers about 1ms of overhead" (distributed.dask.org, Motivation)
NETWORK_B_PER_S = 125e6       # assumed: 1 Gbit/s between the scheduler, the client and each worker
EXTRAPOLATE_TO = (10, 100, 1000)


def extrapolate(task_s: float, overhead_s: float, bytes_per_task: float, workers=EXTRAPOLATE_TO,
                scheduler_s: float = SCHEDULER_S_PER_TASK, network_b_per_s: float = NETWORK_B_PER_S) -> list[dict]:
    """Throughput of W workers on independent tasks: each worker spends T + o + d/B per task (task,
    the overhead measured per task, its data over the network); the one scheduler handles tasks
    one at a time at s each, so it passes at most 1/s per second:
    throughput = min(W / (T + o + d/B), 1/s); efficiency = throughput T / W."""
    per_worker = task_s + max(overhead_s, 0.0) + bytes_per_task / network_b_per_s
    rows = []
    for w in workers:
        by_workers = w / per_worker
        thr = min(by_workers, 1.0 / scheduler_s)
        rows.append({"workers": w, "throughput_per_s": thr, "efficiency": thr * task_s / w,
                     "bound": "workers" if by_workers <= 1.0 / scheduler_s else "scheduler"})
    return rows


def bench_vary(scenario: str, tasks: int) -> str:
    """The varied field of the bench's sweep: the first clutch's capacity, +-BENCH_SPREAD."""
    from twin.io.scenario import load_scenario

    sc = load_scenario(scenario)
    clutch = sc.layout.clutches[0]
    cap = sc.spec.params[clutch.capacity]
    return f"capacity.{clutch.name}={(1 - BENCH_SPREAD) * cap!r}:{(1 + BENCH_SPREAD) * cap!r}:{tasks}"


def _call(task):
    t0 = time.perf_counter()
    task.fn(*task.args)
    return time.perf_counter() - t0


def plain_processes(batch: list, processes: int = 2) -> dict:
    """The batch in ``processes`` plain worker processes (no Dask), after one warm-up task each:
    wall time and the mean task time inside the processes."""
    from twin.sim.workers import map_tasks, stop, worker_pool

    pool = worker_pool(processes)
    try:
        map_tasks(pool, _call, [batch[0]] * processes)
        t0 = time.perf_counter()
        times = map_tasks(pool, _call, batch)
        wall = time.perf_counter() - t0
    finally:
        stop(pool)
    return {"processes": processes, "wall_s": wall, "task_s": statistics.fmean(times)}


def _direct(batch: list) -> list[float]:
    """Each task called in this process, one after the other: its wall time."""
    times = []
    for t in batch:
        t0 = time.perf_counter()
        rec = t.fn(*t.args)
        times.append(time.perf_counter() - t0)
        if rec["row"]["status"] != "ok":
            raise RuntimeError(f"bench task {t.label} failed: {rec['row']['error']}")
    return times


def _dask_round(batch: list, client, addresses: list[str], order) -> dict:
    """The batch on the first w workers of the cluster, for each w in ``order``."""
    out = {}
    for w in order:
        res = run_batch(batch, None, client, name=f"bench{w}", unit="run",
                        workers=addresses[:w] if w < len(addresses) else None)
        out[w] = {"workers": w, "wall_s": res.wall_s, "throughput_per_s": len(batch) / res.wall_s,
                  "task_on_worker_s": statistics.fmean(r["row"]["wall_time_s"] for r in res.records),
                  "errors": sum(r["row"]["status"] != "ok" for r in res.records)}
    return out


def fleet_bench(scenario: str = BENCH_SCENARIO, *, tasks: int = 8, rounds: int = ROUNDS, progress=None,
                say: Callable[[str], None] | None = None) -> dict:
    """Measure (see the module); returns the figures as a dict (``bench_table`` prints it)."""
    plan = plan_sweep(scenario, [bench_vary(scenario, tasks)])
    batch = sweep_tasks(plan)
    load_before = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    stages = progress_of(progress).task("fleet bench", total=rounds, unit="round")
    records = [sweep_task(*batch[0].args)]   # warm-up: imports and the first compile
    sizes_in = [len(pickle.dumps((t.fn, t.args))) for t in batch]
    sizes_out = [len(pickle.dumps(rec)) for rec in records]
    per_round = []
    with dask_client(None, max(WORKER_COUNTS), say=say) as client:
        t0 = time.perf_counter()
        addresses = sorted(client.scheduler_info()["workers"])
        warm = [client.submit(sweep_task, *batch[0].args, workers=[a], allow_other_workers=False, pure=False)
                for a in addresses]
        client.gather(warm)
        del warm
        warm_s = time.perf_counter() - t0
        for k in range(rounds):
            # the order alternates from round to round, so that a drift of the machine's speed
            # during a round favours neither worker count
            order = WORKER_COUNTS if k % 2 == 0 else tuple(reversed(WORKER_COUNTS))
            direct = _direct(batch)
            dask = _dask_round(batch, client, addresses, order)
            plain = {n: plain_processes(batch, n) for n in order}
            one, two = dask.get(1), dask.get(2)
            task_s = statistics.fmean(direct)
            per_round.append({
                "order": list(order), "direct_task_s": task_s, "direct_min_s": min(direct), "direct_max_s": max(direct),
                "runs": [dask[w] for w in WORKER_COUNTS], "plain_processes": [plain[n] for n in WORKER_COUNTS],
                "speedup_2_vs_1": two["throughput_per_s"] / one["throughput_per_s"] if one and two else None,
                "plain_speedup_2_vs_1": plain[1]["wall_s"] / plain[2]["wall_s"] if 1 in plain and 2 in plain else None,
                "overhead_per_task_vs_direct_s": one["wall_s"] / tasks - task_s if one else None,
                "overhead_per_task_dask_s": one["wall_s"] / tasks - one["task_on_worker_s"] if one else None,
            })
            stages.update(1, done=f"round {k + 1}")
    stages.close()
    return _summary(plan, tasks, per_round, warm_s, sizes_in, sizes_out, load_before)


def _median(rows: list[dict], key: str):
    xs = [r[key] for r in rows if r.get(key) is not None]
    return statistics.median(xs) if xs else None


def _summary(plan, tasks: int, per_round: list[dict], warm_s: float, sizes_in, sizes_out, load_before) -> dict:
    """The rounds' figures, each the median over the rounds (every round kept beside them)."""
    runs = []
    for j, w in enumerate(WORKER_COUNTS):
        wall = statistics.median(r["runs"][j]["wall_s"] for r in per_round)
        runs.append({"workers": w, "wall_s": wall, "throughput_per_s": tasks / wall,
                     "task_on_worker_s": statistics.median(r["runs"][j]["task_on_worker_s"] for r in per_round),
                     "warm_up_s": warm_s, "errors": sum(r["runs"][j]["errors"] for r in per_round)})
    plain = [{"processes": n, "wall_s": statistics.median(r["plain_processes"][j]["wall_s"] for r in per_round),
              "task_s": statistics.median(r["plain_processes"][j]["task_s"] for r in per_round)}
             for j, n in enumerate(WORKER_COUNTS)]
    task_s = _median(per_round, "direct_task_s")
    overhead_direct = _median(per_round, "overhead_per_task_vs_direct_s")
    overhead_dask = _median(per_round, "overhead_per_task_dask_s")
    one = runs[0] if WORKER_COUNTS[0] == 1 else None
    bytes_per_task = statistics.fmean(sizes_in) + statistics.fmean(sizes_out)
    speedups = [r["speedup_2_vs_1"] for r in per_round if r["speedup_2_vs_1"] is not None]
    result = {
        "scenario": str(plan.scenario.path), "vary": plan.varies[0].name, "tasks": tasks, "rounds": len(per_round),
        "task_s": task_s, "task_s_min": min(r["direct_min_s"] for r in per_round),
        "task_s_max": max(r["direct_max_s"] for r in per_round), "runs": runs,
        "speedup_2_vs_1": _median(per_round, "speedup_2_vs_1"),
        "speedup_2_vs_1_range": [min(speedups), max(speedups)] if speedups else None,
        "plain_processes": plain,
        "plain_speedup_2_vs_1": _median(per_round, "plain_speedup_2_vs_1"),
        "overhead_per_task_vs_direct_s": overhead_direct,
        "overhead_per_task_dask_s": overhead_dask,
        "overhead_fraction_vs_direct": overhead_direct / task_s if one else None,
        "overhead_fraction_dask": overhead_dask / one["task_on_worker_s"] if one else None,
        "bytes_in_per_task": statistics.fmean(sizes_in), "bytes_out_per_task": statistics.fmean(sizes_out),
        "per_round": per_round,
        "assumptions": {"scheduler_s_per_task": SCHEDULER_S_PER_TASK,
                        "scheduler_source": "distributed.dask.org: 'Each task suffers about 1ms of overhead'",
                        "network_bytes_per_s": NETWORK_B_PER_S, "task_s": task_s,
                        "overhead_s": max(overhead_dask or 0.0, 0.0),
                        "tasks": "independent (no data passed between tasks), inputs read from a shared file system"},
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version(),
                    "load_average_1min_before": load_before,
                    "load_average_1min_after": os.getloadavg()[0] if hasattr(os, "getloadavg") else None},
    }
    result["extrapolation"] = extrapolate(task_s, max(overhead_dask or 0.0, 0.0), bytes_per_task)
    return result


def _f(x, fmt: str) -> str:
    return "-" if x is None else format(x, fmt)


def bench_table(r: dict) -> str:
    """What ``twin fleet bench`` prints."""
    m = r["machine"]
    lines = [f"fleet bench: {r['tasks']} runs of {r['scenario']} ({r['vary']}); {m['cpus']} CPUs, load average "
             f"{_f(m['load_average_1min_before'], '.2f')} before, {_f(m['load_average_1min_after'], '.2f')} after",
             f"  task, called directly: {r['task_s']:.3f} s mean ({r['task_s_min']:.3f} .. {r['task_s_max']:.3f})",
             "  workers  wall (s)  throughput (runs/s)  task on worker (s)  warm-up (s)  errors"]
    for run in r["runs"]:
        lines.append(f"  {run['workers']:>7}  {run['wall_s']:>8.2f}  {run['throughput_per_s']:>19.3f}  "
                     f"{run['task_on_worker_s']:>18.3f}  {run['warm_up_s']:>11.2f}  {run['errors']:>6}")
    plain = "; ".join(f"{p['processes']}: {p['wall_s']:.2f} s, a task {p['task_s']:.3f} s"
                      for p in r["plain_processes"])
    spread = r.get("speedup_2_vs_1_range")
    rounds = ", ".join(_f(x["speedup_2_vs_1"], ".2f") for x in r.get("per_round", ()))
    lines += [f"  speed-up 2 vs 1 worker: {_f(r['speedup_2_vs_1'], '.2f')}x, the median of {r.get('rounds', 1)} "
              f"round(s) ({rounds}{f'; {spread[0]:.2f} .. {spread[1]:.2f}' if spread else ''})",
              f"  without Dask, plain processes ({plain}): speed-up {_f(r['plain_speedup_2_vs_1'], '.2f')}x",
              f"  overhead per task (1 worker): {_f(r['overhead_per_task_vs_direct_s'], '.4f')} s against a direct call "
              f"({_f(100 * r['overhead_fraction_vs_direct'] if r['overhead_fraction_vs_direct'] is not None else None, '.1f')}"
              f"% of a task), {_f(r['overhead_per_task_dask_s'], '.4f')} s against the task's time on the worker "
              f"({_f(100 * r['overhead_fraction_dask'] if r['overhead_fraction_dask'] is not None else None, '.2f')}%)",
              f"  data per task: {r['bytes_in_per_task']:.0f} B in, {r['bytes_out_per_task']:.0f} B out", "",
              "extrapolation (assumed: independent tasks of the measured T, the measured overhead o per task, "
              f"{r['assumptions']['scheduler_s_per_task'] * 1e3:g} ms of the one scheduler per task after Dask's "
              f"documentation, {r['assumptions']['network_bytes_per_s'] / 1e6:g} MB/s to each worker):",
              "  workers  throughput (runs/s)  efficiency  bound by"]
    for e in r["extrapolation"]:
        lines.append(f"  {e['workers']:>7}  {e['throughput_per_s']:>19.1f}  {e['efficiency']:>10.1%}  {e['bound']}")
    return "\n".join(lines)
