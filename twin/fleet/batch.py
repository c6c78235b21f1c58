"""Running a batch of tasks on Dask: a LocalCluster of process workers with one thread each (a
MuJoCo run holds the GIL; Dask's nanny starts each worker with OMP/MKL/OpenBLAS threads at 1), or
an existing scheduler by its address.

What a batch survives (docs/fleet.md, "What a batch survives"):

- a task already in the batch folder's store (same content hash) is not submitted again;
- a task whose worker dies is handed to another worker by the scheduler, up to ``RETRIES`` deaths
  (``distributed.scheduler.allowed-failures``, set for the LocalCluster); a task that raises
  something other than bad input or a run fault is resubmitted by Dask up to ``RETRIES`` times
  (``retries=``). What still fails is an error row for that task, not kept in the store (a rerun
  tries it again), and the batch goes on;
- every finished task is stored as it arrives, so an interrupted batch loses only what was running;
- the records come back in the tasks' order, whatever worker computed them and when.
"""

from __future__ import annotations

import logging
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Callable, Iterator, Sequence

from twin.errors import TwinInputError
from twin.fleet.store import TaskStore
from twin.fleet.tasks import error_record
from twin.progress import progress_of

RETRIES = 2                 # Dask retries of a task that raised, and deaths of its worker allowed
CONNECT_TIMEOUT_S = 10.0    # for --scheduler ADDRESS


@dataclass(frozen=True)
class Task:
    """One task: its content key, the function and its (small, picklable) arguments."""

    key: str
    fn: Callable[..., dict]
    args: tuple
    label: str = ""   # what the task is, for messages ("unit U-0001", "run 12")


@dataclass(frozen=True)
class Outcome:
    records: tuple[dict, ...]   # one per task, in the tasks' order
    computed: int               # submitted to the workers in this batch
    reused: int                 # found in the store
    failed: int                 # still failing after the retries (not stored)
    wall_s: float


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def describe(client) -> str:
    """One line: the scheduler, its workers and threads, and its dashboard."""
    info = client.scheduler_info()
    workers = info.get("workers", {})
    threads = sorted({w.get("nthreads", 1) for w in workers.values()})
    link = client.dashboard_link
    try:
        import bokeh  # noqa: F401
        pages = ""
    except ImportError:
        pages = " (its graphical pages need bokeh, which is not installed; /info/main/workers.html lists the workers)"
    return (f"dask: scheduler {info.get('address', client.scheduler.address)}, {len(workers)} worker(s) x "
            f"{'/'.join(map(str, threads)) or '?'} thread(s); dashboard {link}{pages}")


def _probe_scheduler(address: str, timeout_s: float) -> None:
    """Connect to ``address`` and ask who it is, all within ``timeout_s``: a peer that accepts the
    connection and then never answers (or answers in another protocol) would hold the client's own
    connect forever, or make it read a garbage frame length. Raises unless a Dask scheduler answers."""
    import asyncio
    import socket

    from distributed.comm import connect
    from distributed.comm.addressing import get_address_host_port

    try:
        host, port = get_address_host_port(address)
    except ValueError:
        host = None   # not a TCP address: Dask's own connect tells
    if host is not None:   # a refused port fails now, not after Dask's retries until the limit
        socket.create_connection((host, port), timeout=timeout_s).close()

    async def probe():
        comm = await connect(address, timeout=timeout_s)
        try:
            await comm.write({"op": "identity", "reply": True})
            reply = await comm.read()
        finally:
            comm.abort()
        kind = reply.get("type") if isinstance(reply, dict) else type(reply).__name__
        if kind != "Scheduler":
            raise ValueError(f"it answers as {kind!r}, not as a scheduler")

    try:
        asyncio.run(asyncio.wait_for(probe(), timeout_s))
    except asyncio.TimeoutError:
        raise TimeoutError(f"no answer within {timeout_s:g} s") from None


@contextmanager
def dask_client(scheduler: str | None = None, workers: int = 2, *, say: Callable[[str], None] | None = _stderr,
                where: str = "twin fleet") -> Iterator[Any]:
    """A Dask client: on a new LocalCluster of ``workers`` process workers of one thread each, or
    on the scheduler at ``scheduler`` (one that cannot be reached is a TwinInputError). ``say``
    is told the scheduler and the dashboard address."""
    import dask
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            _probe_scheduler(scheduler, CONNECT_TIMEOUT_S)
            client = Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S}s")
        except Exception as exc:   # whatever a peer that is no Dask scheduler makes the client raise
            why = ("it does not speak Dask's protocol: its first bytes read as an absurd frame length"
                   if isinstance(exc, MemoryError) else
                   f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}")
            raise TwinInputError(where, "--scheduler", f"cannot reach {scheduler!r} ({why}); expected the address of "
                                 "a running Dask scheduler (tcp://HOST:PORT)") from None
        cluster = None
    else:
        with dask.config.set({"distributed.scheduler.allowed-failures": RETRIES}):
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                                   dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)
        client = Client(cluster)
    try:
        if say is not None:
            say(describe(client))
            many = [a for a, w in client.scheduler_info().get("workers", {}).items() if w.get("nthreads", 1) > 1]
            if many:
                say(f"dask: note: {len(many)} worker(s) run more than one thread; twin runs hold the GIL, so one "
                    "thread per worker process is what parallelizes them")
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def run_batch(tasks: Sequence[Task], store: TaskStore | None, client, *, name: str = "batch", unit: str = "task",
              progress=None, workers: Sequence[str] | None = None) -> Outcome:
    """Every task's record, in the tasks' order: from ``store`` where it holds the task's key,
    else computed on ``client``'s workers (only on ``workers``, addresses, where given) and stored
    as it arrives (the reusable ones)."""
    from distributed import as_completed

    t0 = time.perf_counter()
    records: dict[str, dict] = {}
    todo: dict[str, Task] = {}
    for t in tasks:
        if t.key in records or t.key in todo:
            continue
        stored = store.get(t.key) if store is not None else None
        if stored is not None:
            records[t.key] = stored
        else:
            todo[t.key] = t
    reused = len(records)
    failed = 0
    errors = sum(r["row"].get("status") != "ok" for r in records.values())
    bar = progress_of(progress).task(name, total=len(todo), unit=unit)
    try:
        where = {} if workers is None else {"workers": list(workers), "allow_other_workers": False}
        futures = {client.submit(t.fn, *t.args, key=f"{name}-{k[:16]}-{time.monotonic_ns()}", pure=False,
                                 retries=RETRIES, **where): k for k, t in todo.items()}
        for fut in as_completed(list(futures)):
            k = futures[fut]
            try:
                record = fut.result()
            except Exception as exc:   # KilledWorker after RETRIES deaths, or a task that raised RETRIES + 1 times
                first = str(exc).splitlines()[0] if str(exc) else ""
                record = error_record(f"failed after {RETRIES} retries: {type(exc).__name__}: {first}",
                                      reusable=False)
                failed += 1
            fut.release()
            records[k] = record
            if store is not None and record.get("reusable"):
                store.put(k, record)
            errors += record["row"].get("status") != "ok"
            bar.update(1, errors=errors)
        del futures
    finally:
        bar.close()
    return Outcome(tuple(records[t.key] for t in tasks), len(todo), reused, failed, time.perf_counter() - t0)
