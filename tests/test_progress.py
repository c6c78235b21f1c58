"""Progress reports (twin/progress.py): nothing by default, tqdm bars with counts, elapsed time and
the time left when asked; the library reports what it does (simulated seconds, cases) and never
prints; worker pools stop at once when their batch is given up."""

from __future__ import annotations

import io
import time

import pytest
from conftest import make_spec

from twin.progress import NULL, Bars, Progress, Task, progress_of
from twin.sim.run import run
from twin.sim.workers import map_tasks, worker_pool


class Recorder(Progress):
    """Every task opened and every update made, for the tests."""

    def __init__(self):
        self.tasks: list[dict] = []

    def task(self, desc, total=None, unit="it"):
        rec = {"desc": desc, "total": total, "unit": unit, "updates": [], "closed": False}
        self.tasks.append(rec)

        class T(Task):
            def update(self, n=1, **info):
                rec["updates"].append((n, info))

            def close(self):
                rec["closed"] = True
        return T()


def test_no_progress_is_the_default_and_does_nothing(capsys):
    assert progress_of(None) is NULL
    with NULL.task("x", total=3) as t:
        t.update(1, a=1)
        t.note(b=2)
    NULL.close()
    assert capsys.readouterr() == ("", "")


def test_bars_show_counts_elapsed_time_and_time_left():
    buf = io.StringIO()
    bars = Bars(buf)
    with bars.task("cases", total=4, unit="case") as t:
        t.update(1, last="case_001")
        t.update(3)
    first, *_, final = buf.getvalue().replace("\r", "\n").strip().splitlines()
    assert first.startswith("cases:   0%") and "0/4 [00:00<?" in first, first        # elapsed<left
    assert final.startswith("cases: 100%") and "4/4 [00:00<00:00" in final and "last=case_001" in final, final
    assert bars.open == []


def test_nested_bars_go_when_done_and_close_ends_them_all():
    buf = io.StringIO()
    bars = Bars(buf)
    outer = bars.task("benchmark", total=2, unit="case")
    inner = bars.task("diagnosis", total=8, unit="stage")
    assert inner.bar.leave is False and outer.bar.leave is True
    bars.close()
    assert bars.open == []


def test_a_bar_waits_its_delay():
    buf = io.StringIO()
    with Bars(buf, delay_s=60.0).task("run", total=1.0, unit="s") as t:
        t.update(1.0)
    assert buf.getvalue() == ""


def test_a_run_reports_its_simulated_time(layout):
    spec = make_spec(layout, duration_s=0.2503)   # not a whole number of checks
    rec = Recorder()
    run(spec, progress=rec)
    (task,) = rec.tasks
    assert task["desc"] == "simulated" and task["unit"] == "s" and task["total"] == 0.2503 and task["closed"]
    assert sum(n for n, _ in task["updates"]) == pytest.approx(0.2503, abs=1e-12)


def _square(x):
    return x * x


def _slow_or_fail(x):
    if x == 0:
        raise ValueError("bad case")
    time.sleep(30)
    return x


def test_map_tasks_counts_results_in_order():
    rec = Recorder()
    with rec.task("batch", total=5) as t:
        assert map_tasks(None, _square, range(5), t) == [0, 1, 4, 9, 16]
    pool = worker_pool(2)
    try:
        assert map_tasks(pool, _square, range(5)) == [0, 1, 4, 9, 16]
    finally:
        pool.shutdown()
    assert len(rec.tasks[0]["updates"]) == 5


def test_a_failed_task_stops_the_pool_without_waiting_for_the_others():
    pool = worker_pool(2)
    t0 = time.monotonic()
    with pytest.raises(ValueError, match="bad case"):
        map_tasks(pool, _slow_or_fail, [1, 0, 2, 3, 4])
    pool.shutdown()
    assert time.monotonic() - t0 < 15, "waited for the workers' 30 s tasks"


@pytest.mark.slow
def test_the_bank_counts_its_cases(tmp_path):
    from twin.io.scenario import load_scenario
    from twin.rig.bank import make_bank

    rec = Recorder()
    answers = make_bank(load_scenario("bench_base"), tmp_path / "bank", tmp_path / "key.json", limit=2, jobs=2,
                        progress=rec)
    (task,) = rec.tasks
    assert (task["desc"], task["total"], task["unit"]) == ("bank", 2, "case")
    assert [n for n, _ in task["updates"]] == [1, 1] and len(answers["cases"]) == 2
