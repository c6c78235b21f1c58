"""Worker pools (twin.sim.workers): the workers exist, with Ctrl-C ignored, when the pool is made;
the parent takes Ctrl-C as before."""

import signal
import sys
from pathlib import Path

import pytest

from twin.sim.workers import stop, worker_pool


def _ignores_sigint(pid: int) -> bool:
    # /proc/PID/status "SigIgn": the ignored signals' bitmask, bit n-1 for signal n (proc(5))
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("SigIgn:"):
            return bool(int(line.split()[1], 16) >> (signal.SIGINT - 1) & 1)
    raise AssertionError(f"no SigIgn line for {pid}")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_workers_are_started_ignoring_ctrl_c_and_the_parent_still_takes_it():
    before = signal.getsignal(signal.SIGINT)
    pool = worker_pool(2)
    try:
        procs = list(pool._processes.values())   # started by worker_pool, not by the first task
        assert len(procs) == 2
        assert all(_ignores_sigint(p.pid) for p in procs)
        assert signal.getsignal(signal.SIGINT) is before   # restored in the parent
        assert pool.submit(abs, -3).result(timeout=30) == 3
    finally:
        stop(pool)
