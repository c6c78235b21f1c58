"""Progress of long work (a diagnosis, a bank, a benchmark, a long run), for whoever watches.

The library never prints. Its long functions take ``progress=`` (a :class:`Progress`; None means
none) and open a task on it with a total and a unit, then advance it as work is done::

    with progress_of(progress).task("bank", total=len(cases), unit="case") as task:
        for case in cases:
            ...
            task.update(1, last=case_id)

Tasks nest: a benchmark's cases hold each diagnosis's stages, which hold its batches of
simulations. :data:`NULL` does nothing; :class:`Bars` draws tqdm bars on stderr, with counts,
elapsed time and the estimated time left.
"""

from __future__ import annotations

import sys
from typing import IO


class Task:
    """One piece of work being counted; this base class ignores everything."""

    def update(self, n: float = 1, **info) -> None:
        """``n`` more units done; ``info`` (short key=value notes) shown beside the count."""

    def note(self, **info) -> None:
        """Replace the notes shown beside the count."""

    def close(self) -> None:
        pass

    def __enter__(self) -> "Task":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class Progress:
    """Where tasks are reported; this base class reports nowhere (the library's default)."""

    def task(self, desc: str, total: float | None = None, unit: str = "it") -> Task:
        return _NULL_TASK

    def close(self) -> None:
        """End every task still open (work stopped by an error or Ctrl-C)."""


_NULL_TASK = Task()
NULL = Progress()


def progress_of(progress: Progress | None) -> Progress:
    """``progress``, or :data:`NULL` for None."""
    return NULL if progress is None else progress


def _short(info: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in info.items())


class _Bar(Task):
    def __init__(self, owner: "Bars", bar):
        self.owner, self.bar = owner, bar

    def update(self, n: float = 1, **info) -> None:
        if info:
            self.bar.set_postfix_str(_short(info), refresh=False)
        self.bar.update(n)

    def note(self, **info) -> None:
        self.bar.set_postfix_str(_short(info))

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None
            self.owner.open.remove(self)


class Bars(Progress):
    """tqdm bars on ``file`` (stderr): the outermost task's bar stays, nested ones go when done.

    ``delay_s``: a bar appears only once its task has run this long, so quick work shows none."""

    def __init__(self, file: IO | None = None, *, delay_s: float = 0.0):
        self.file = file
        self.delay_s = delay_s
        self.open: list[_Bar] = []

    def task(self, desc: str, total: float | None = None, unit: str = "it") -> Task:
        from tqdm import tqdm

        bar = tqdm(total=total, desc=desc, unit=unit, file=self.file or sys.stderr, leave=not self.open,
                   delay=self.delay_s, dynamic_ncols=True, mininterval=0.2,
                   unit_scale=isinstance(total, float))   # simulated seconds: 1.20/6.00 s
        self.open.append(_Bar(self, bar))
        return self.open[-1]

    def close(self) -> None:
        for task in reversed(list(self.open)):
            task.close()
