"""Batches on a real LocalCluster (one per module, two process workers of one thread), on a sweep of
real twin runs of a short bench experiment (0.1-0.2 s each): the same numbers as a direct call, a
rerun that computes nothing, one bad task among good ones, the command line on a cluster of one
worker giving the same table as two bit for bit and on an existing scheduler, and a worker killed
mid-batch."""

from __future__ import annotations

import json
import os
import signal

import pyarrow.parquet as pq
import pytest

from twin.cli import main
from twin.fleet import batch as batch_mod
from twin.fleet.batch import Task, dask_client, run_batch
from twin.fleet.store import TaskStore, task_key
from twin.fleet.sweep import open_folder, plan_sweep, run_sweep, sweep_tasks
from twin.fleet.table import TIMING_COLUMNS
from twin.fleet.tasks import diagnose_task, sweep_task
from twin.io.scenario import load_scenario
from twin.progress import Progress, Task as ProgressTask

# The bench experiment of scenarios/bench_base.toml cut to 1.5 s: up at 0.5 s, down at 1.0 s.
SHORT_BENCH = """
name = "bench_short"
model = "underdrive"
[run]
duration_s = 1.5
timestep_s = 5e-4
initial_gear = "gear1"
start = "steady"
preroll_s = 0.5
[clutch]
model = "friction"
[comparison]
settle_window_s = 0.05
[[shifts]]
t_s = 0.5
to = "gear2"
[[shifts]]
t_s = 1.0
to = "gear1"
"""


def _vary(scenario) -> list[str]:
    """3 capacities of the first shift's on-coming clutch (the nominal +-30%) x an instant or a
    30 ms engagement ramp: 6 runs."""
    sc = load_scenario(scenario)
    first = sc.spec.shifts[0]
    c = next(c for c in sc.layout.clutches if c.name in sc.layout.gears[first.to]
             and c.name not in sc.layout.gears[sc.spec.initial_gear])
    cap = sc.spec.params[c.capacity]
    return [f"capacity.{c.name}={0.7 * cap}:{1.3 * cap}:3", "shifts[0].on_ramp_s=0:0.03:2"]


@pytest.fixture(scope="module")
def scenario(tmp_path_factory):
    p = tmp_path_factory.mktemp("scenario") / "bench_short.toml"
    p.write_text(SHORT_BENCH)
    return str(p)


@pytest.fixture(scope="module")
def client():
    with dask_client(None, 2, say=None) as c:
        yield c


@pytest.fixture(scope="module")
def first(client, scenario, tmp_path_factory):
    plan = plan_sweep(scenario, _vary(scenario))
    out = tmp_path_factory.mktemp("sweep") / "out"
    return plan, out, run_sweep(plan, open_folder(plan, out), client, figures=False)   # the command draws them


def _table(path):
    t = pq.read_table(path).to_pydict()
    return {k: v for k, v in t.items() if k not in TIMING_COLUMNS}


def test_sweep_rows_are_the_direct_runs_and_the_physics_holds(first):
    plan, out, done = first
    assert done.outcome.computed == 6 and done.outcome.reused == 0
    rows = done.rows
    assert [r["run"] for r in rows] == list(range(6)) and all(r["status"] == "ok" for r in rows)
    # a task on a worker computes what the same call computes here, to the bit
    direct = sweep_task(*sweep_tasks(plan)[4].args)["row"]
    for k, v in direct.items():
        if k not in TIMING_COLUMNS:
            assert rows[4][k] == v, k
    # physics: more on-coming capacity closes the lock sooner (it decelerates the ring faster), at
    # either ramp; a ramp, which holds the capacity lower for its 30 ms, closes it later
    name = plan.names[0]
    for ramp in (0.0, 0.03):
        times = [r["shift0.shift_time_s"] for r in sorted(rows, key=lambda r: r[name]) if r["shifts[0].on_ramp_s"] == ramp]
        assert len(times) == 3 and times[0] > times[1] > times[2], (ramp, times)
    for r in rows:
        if r["shifts[0].on_ramp_s"] > 0:
            instant = next(q for q in rows if q[name] == r[name] and q["shifts[0].on_ramp_s"] == 0.0)
            assert r["shift0.shift_time_s"] > instant["shift0.shift_time_s"], r[name]
    # the table: Parquet and CSV, the same columns; the summary's fronts are run numbers of the table
    t = pq.read_table(out / "results.parquet").to_pydict()
    assert t["run"] == list(range(6)) and t[name] == [r[name] for r in rows]
    header = (out / "results.csv").read_text().splitlines()[0].split(",")
    assert header == list(t) and header[:3] == ["run", name, "shifts[0].on_ramp_s"]
    summary = json.loads((out / "sweep.json").read_text())
    assert set(summary["pareto_fronts"]["shift0"]["time_jerk"]) <= set(range(6))


def test_a_rerun_computes_nothing_and_writes_the_same_table(first, client):
    plan, out, done = first
    before = _table(out / "results.parquet")
    (out / "tradeoff_time_jerk.png").write_bytes(b"an earlier batch's figure")   # this one draws none
    again = run_sweep(plan, open_folder(plan, out), client, figures=False)
    assert again.outcome.computed == 0 and again.outcome.reused == 6
    assert not (out / "tradeoff_time_jerk.png").exists(), "an earlier batch's figure left beside this one's table"
    assert _table(out / "results.parquet") == before
    # the key follows the inputs: another point is another task
    t = sweep_tasks(plan)[0]
    assert task_key("sweep run", {"x": 1}) != task_key("sweep run", {"x": 2}) and len(t.key) == 64


def test_one_bad_task_is_one_error_row_and_the_batch_goes_on(first, client, scenario, tmp_path):
    plan, _, _ = first
    bad = tmp_path / "bad.csv"
    bad.write_text("time_s,input_speed_rpm\n0,1\n")
    sc = load_scenario(scenario)
    good = sweep_tasks(plan)[:2]
    tasks = [good[0], Task("bad" * 16, diagnose_task, (str(sc.path), str(bad))), good[1]]
    store = TaskStore.open(tmp_path / "mixed", "test batch")
    done = run_batch(tasks, store, client)
    rows = [r["row"] for r in done.records]
    assert [r["status"] for r in rows] == ["ok", "error", "ok"]
    assert rows[1]["error"].startswith(f"bad input: {bad}: ") and "\n" not in rows[1]["error"]
    assert store.get("bad" * 16)["row"]["error"] == rows[1]["error"]   # kept: the same bytes give the same error


@pytest.mark.slow   # two local clusters and a scheduler started for the command line (about 4 s)
def test_command_line_one_worker_gives_two_workers_table_then_an_existing_scheduler_reuses_it(
        first, client, scenario, tmp_path, capsys):
    plan, out2, _ = first
    out = tmp_path / "cli"
    vary = [a for v in _vary(scenario) for a in ("--vary", v)]
    args = ["sweep", scenario, *vary, "--out", str(out)]
    assert main([*args, "--workers", "1"]) == 0   # a LocalCluster of its own, of one worker
    cap = capsys.readouterr()
    assert "6 run(s) (full factorial): 6 run, 0 reused, 0 error(s)" in cap.out
    assert "1 worker(s) x 1 thread(s)" in cap.err and "dashboard http" in cap.err
    # the number of workers changes nothing but the time: the same table as two workers', to the bit
    assert _table(out / "results.parquet") == _table(out2 / "results.parquet")
    assert (out / "results.csv").read_text().splitlines()[0] == (out2 / "results.csv").read_text().splitlines()[0]
    assert (out / "tradeoff_time_jerk.png").stat().st_size > 5000 and (out / "tradeoff_slip_time.png").exists()
    addr = client.scheduler.address
    assert main([*args, "--scheduler", addr]) == 0
    cap = capsys.readouterr()
    assert "0 run, 6 reused" in cap.out and f"dask: scheduler {addr}" in cap.err
    assert main([*args, "--scheduler", addr, "--workers", "2"]) == 2
    assert "--workers: not used with --scheduler" in capsys.readouterr().err
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "x.txt").write_text("x")
    assert main(["sweep", scenario, *vary, "--out", str(tmp_path / "other"), "--scheduler", addr]) == 2
    assert "folder not empty" in capsys.readouterr().err


def test_an_unreachable_scheduler_is_one_line(scenario, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(batch_mod, "CONNECT_TIMEOUT_S", 0.5)
    args = ["sweep", scenario, "--vary", "load.torque_Nm=2:2.5:2", "--out", str(tmp_path / "o"),
            "--scheduler", "tcp://127.0.0.1:9"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith("twin: error: twin sweep: --scheduler: cannot reach 'tcp://127.0.0.1:9'") and err.count("\n") == 1
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("reply, needle", [(None, "no answer within 0.5 s"),                    # accepts, then silent
                                           (b"HTTP/1.1 400 Bad Request\r\n\r\n" * 3, "does not speak Dask's")])
def test_a_peer_that_is_no_scheduler_is_one_line_within_the_timeout(scenario, tmp_path, capsys, monkeypatch, reply,
                                                                       needle):
    # a server that accepts the connection and never answers, or answers in another protocol: the
    # client's own connect would wait forever, or read a frame length of exabytes (batch._probe_scheduler)
    import socket
    import threading
    import time

    monkeypatch.setattr(batch_mod, "CONNECT_TIMEOUT_S", 0.5)
    server = socket.create_server(("127.0.0.1", 0))
    conns = []

    def serve():
        while True:
            try:
                conn, _ = server.accept()
            except OSError:
                return
            conns.append(conn)
            if reply is not None:
                conn.sendall(reply)

    threading.Thread(target=serve, daemon=True).start()
    addr = f"tcp://127.0.0.1:{server.getsockname()[1]}"
    t0 = time.perf_counter()
    try:
        code = main(["sweep", scenario, "--vary", "load.torque_Nm=2:2.5:2", "--out", str(tmp_path / "o"),
                     "--scheduler", addr])
    finally:
        server.close()
        for c in conns:
            c.close()
    assert code == 2 and time.perf_counter() - t0 < 5.0
    err = capsys.readouterr().err
    assert err.startswith(f"twin: error: twin sweep: --scheduler: cannot reach '{addr}'") and err.count("\n") == 1
    assert needle in err and not (tmp_path / "o").exists()


class _KillOnce(Progress):
    """Kills, once the first task is in, the process of a worker that is running one."""

    def __init__(self, client):
        self.client, self.killed = client, []

    def task(self, desc, total=None, unit="it"):
        outer = self

        class _T(ProgressTask):
            def update(self, n=1, **info):
                if outer.killed:
                    return
                busy = [a for a, keys in outer.client.processing().items() if keys]
                if busy:
                    pid = outer.client.run(os.getpid, workers=busy[:1])[busy[0]]
                    os.kill(pid, signal.SIGKILL)
                    outer.killed.append(busy[0])
        return _T()


def test_a_worker_killed_mid_batch_loses_no_row_and_doubles_none(first, client):
    plan, out, _ = first
    kill = _KillOnce(client)
    done = run_batch(sweep_tasks(plan), None, client, name="killed", progress=kill)
    assert kill.killed, "no worker was busy to kill"
    assert done.computed == 6 and done.failed == 0 and len(done.records) == 6
    rows = [r["row"] for r in done.records]
    assert all(r["status"] == "ok" for r in rows)
    expected = pq.read_table(out / "results.parquet").to_pydict()   # the same runs, on workers left alive
    for k in ("shift0.shift_time_s", "shift0.peak_jerk_rad_s3", "shift1.slip_energy_J"):
        assert [r[k] for r in rows] == expected[k], k
    client.wait_for_workers(2, timeout=30)   # the nanny has started a new worker
