"""Worker pools (twin.sim.workers): the workers exist, with Ctrl-C ignored, when the pool is made;
the parent takes Ctrl-C as before."""

import signal
import sys
import time
from pathlib import Path

import pytest

from twin.sim.workers import stop, worker_pool


def _sigint_in(pid: int, field: str) -> bool:
    # /proc/PID/status "SigIgn" (ignored) or "SigBlk" (blocked): a bitmask, bit n-1 for signal n (proc(5))
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return bool(int(line.split()[1], 16) >> (signal.SIGINT - 1) & 1)
    raise AssertionError(f"no {field} line for {pid}")


def _ignores_sigint(pid: int) -> bool:
    return _sigint_in(pid, "SigIgn")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_workers_are_started_ignoring_ctrl_c_and_the_parent_still_takes_it():
    before = signal.getsignal(signal.SIGINT)
    pool = worker_pool(2)
    try:
        procs = list(pool._processes.values())   # started by worker_pool, not by the first task
        assert len(procs) == 2
        # from its first instruction a worker blocks Ctrl-C (inherited from the parent while it forked),
        # then its initializer ignores it and unblocks it
        assert all(_sigint_in(p.pid, "SigBlk") or _ignores_sigint(p.pid) for p in procs)
        assert signal.getsignal(signal.SIGINT) is before   # the parent's handler untouched ...
        assert not signal.pthread_sigmask(signal.SIG_BLOCK, set()) & {signal.SIGINT}   # ... and unblocked
        assert pool.submit(abs, -3).result(timeout=30) == 3
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and not all(_ignores_sigint(p.pid) and not _sigint_in(p.pid, "SigBlk")
                                                      for p in procs):
            time.sleep(0.01)
        assert all(_ignores_sigint(p.pid) and not _sigint_in(p.pid, "SigBlk") for p in procs)
    finally:
        stop(pool)


def test_a_ctrl_c_while_the_workers_are_forked_is_taken_not_lost():
    # Ctrl-C that comes while the parent forks its workers stays pending (blocked, not ignored) and
    # is raised in the parent as soon as the workers exist: a command is never left running on.
    import os

    from twin.sim.workers import _launch

    class Forking:
        def submit(self, fn):
            os.kill(os.getpid(), signal.SIGINT)   # the terminal's Ctrl-C, mid-fork

    # as from a terminal: a test run started in the background (nohup, &) has SIGINT ignored
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            _launch(Forking())
    finally:
        signal.signal(signal.SIGINT, before)
    assert not signal.pthread_sigmask(signal.SIG_BLOCK, set()) & {signal.SIGINT}
