"""A measurement log in memory: named signals, each with its own time base, values, unit text and
where in the file it came from (:class:`LogSignal`), gathered in a :class:`Log`. The readers are
in :mod:`twin.io.logs` (which reads any of them), :mod:`twin.io.log_csv` and :mod:`twin.io.log_mdf`."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

import numpy as np

from twin.errors import TwinInputError

FORMATS = ("mdf", "csv", "recording")


def _frozen(a) -> np.ndarray:
    arr = np.array(a, dtype=np.float64, copy=True)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class LogSignal:
    """One recorded signal: its samples (time, value) as the file holds them, its unit text, and
    ``source``, where in the file it is (an MDF channel group, a CSV column). ``dropped`` counts the
    samples the file marks invalid or holds as NaN, which are not kept."""

    name: str
    time_s: np.ndarray
    values: np.ndarray
    unit: str = ""
    source: str = ""
    dropped: int = 0
    note: str = ""

    def __post_init__(self):
        object.__setattr__(self, "time_s", _frozen(self.time_s))
        object.__setattr__(self, "values", _frozen(self.values))
        if self.time_s.shape != self.values.shape or self.time_s.ndim != 1:
            raise ValueError(f"signal {self.name}: time and values must be 1-D of one length")

    @property
    def n_samples(self) -> int:
        return len(self.time_s)

    @property
    def interval_s(self) -> float:
        """The median interval between samples (NaN with fewer than 2 samples)."""
        return float(np.median(np.diff(self.time_s))) if self.n_samples >= 2 else math.nan

    @property
    def max_interval_s(self) -> float:
        """The longest interval between samples: a dropout shows here (NaN with fewer than 2 samples)."""
        return float(np.max(np.diff(self.time_s))) if self.n_samples >= 2 else math.nan

    @property
    def rate_hz(self) -> float:
        """The sample rate, one over the median interval (NaN with fewer than 2 samples)."""
        return 1.0 / self.interval_s if self.n_samples >= 2 else math.nan

    @property
    def span_s(self) -> tuple[float, float]:
        return (float(self.time_s[0]), float(self.time_s[-1])) if self.n_samples else (math.nan, math.nan)

    def to_json(self) -> dict:
        def num(x):
            return None if not math.isfinite(x) else x
        return {"name": self.name, "unit": self.unit, "samples": self.n_samples, "rate_hz": num(self.rate_hz),
                "interval_s": num(self.interval_s),
                "max_interval_s": num(self.max_interval_s), "span_s": [num(x) for x in self.span_s], "source": self.source,
                "dropped": self.dropped, "note": self.note}


@dataclass(frozen=True)
class Log:
    """A log: its signals by name, in file order. ``skipped`` says which channels were not kept
    and why (text, a bus frame); ``notes`` are what the reader reported on the way; ``meta`` the
    file's own key-value lines."""

    path: str
    format: str
    signals: Mapping[str, LogSignal]
    skipped: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()
    meta: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self):
        object.__setattr__(self, "signals", MappingProxyType(dict(self.signals)))
        object.__setattr__(self, "meta", MappingProxyType(dict(self.meta)))

    def to_json(self) -> dict:
        return {"path": self.path, "format": self.format, "signals": [s.to_json() for s in self.signals.values()],
                "skipped": list(self.skipped), "notes": list(self.notes), "meta": dict(self.meta)}


def check_signal(where: str, sig: LogSignal) -> None:
    """A signal's times must be finite and strictly increasing."""
    t = sig.time_s
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise TwinInputError(where, f"signal {sig.name}", f"time of sample {bad[0] + 1} is {float(t[bad[0]])!r}; "
                             "expected finite times in s")
    step = np.diff(t)
    back = np.flatnonzero(step <= 0)
    if back.size:
        i = back[0]
        what = "repeats" if step[i] == 0 else "goes back"
        raise TwinInputError(where, f"signal {sig.name}", f"time {what} at sample {i + 2} ({float(t[i + 1])!r} s after "
                             f"{float(t[i])!r} s); expected strictly increasing times")
