"""Worker processes for batches of simulations (the bank, the diagnosis).

Workers ignore Ctrl-C: it is the parent's to handle. When the parent stops a batch (Ctrl-C, or a
task that raised), the tasks not yet started are cancelled and the workers ended at once, so that
the command ends promptly and no worker prints a traceback of its own.
"""

from __future__ import annotations

import signal
import threading
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Callable, Iterable

from twin.progress import Task


def _init(initializer, initargs) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})   # blocked by the parent while it forked
    if initializer is not None:
        initializer(*initargs)


def worker_pool(jobs: int, initializer: Callable | None = None, initargs: tuple = ()) -> ProcessPoolExecutor:
    """A pool of ``jobs`` processes whose workers ignore Ctrl-C, started now (:func:`_launch`)."""
    pool = ProcessPoolExecutor(max_workers=jobs, initializer=_init, initargs=(initializer, initargs))
    _launch(pool)
    return pool


def _launch(pool: ProcessPoolExecutor) -> None:
    """Start the workers with Ctrl-C held off from their first instruction: a worker forked while
    the parent takes SIGINT would be interrupted if Ctrl-C came before its initializer ran, and
    print a traceback of its own. The parent blocks SIGINT only while it forks them (the first
    submit forks every worker of a fork-context pool); a worker inherits the block and its
    initializer ignores SIGINT before it unblocks it. A Ctrl-C that comes while the parent forks
    stays pending, and the parent takes it as soon as it unblocks (ignoring it instead would lose it)."""
    if threading.current_thread() is not threading.main_thread():
        return   # only the main thread may set a handler; a pool made elsewhere starts as it would
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        pool.submit(int)   # a no-op task: it starts the workers
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def stop(pool: ProcessPoolExecutor) -> None:
    """Cancel what has not started and end the workers now (what they are running is lost)."""
    procs = list((getattr(pool, "_processes", None) or {}).values())   # shutdown() forgets them
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        proc.terminate()


def map_tasks(pool: ProcessPoolExecutor | None, fn: Callable, tasks: Iterable, task: Task | None = None) -> list:
    """``[fn(t) for t in tasks]`` in the pool (here without one), in order; ``task`` advances by
    one per result, as each comes. On any exception (a task's, the first to come, or Ctrl-C)
    the pool is stopped (:func:`stop`) and the exception raised."""
    if pool is None:
        out = []
        for t in tasks:
            out.append(fn(t))
            if task is not None:
                task.update(1)
        return out
    try:
        futures = [pool.submit(fn, t) for t in tasks]
        for done in as_completed(futures):
            done.result()
            if task is not None:
                task.update(1)
        return [f.result() for f in futures]
    except BaseException:
        stop(pool)
        raise
