"""CSV logs: a multi-rate CSV (time first, a cell left empty where a signal has no sample) and the
project's recording CSV, each into a :class:`~twin.io.log_signals.Log` without resampling."""

from __future__ import annotations

import csv
import math
import re

import numpy as np

from twin.errors import TwinInputError
from twin.io import log_units
from twin.io.log_signals import Log, LogSignal
from twin.io.recording import Recording, parse_number

TIME_NAMES = ("time", "t", "timestamp", "timestamps", "zeit", "time_s")
_BRACKET_RE = re.compile(r"^(.*?)\s*\[([^\[\]]*)\]\s*$")


# ---------------------------------------------------------------------------------------------
# the project's recording


_SUFFIX_UNITS = {"_rpm": "rpm", "_Nm": "N m", "_s": "s"}


def log_from_recording(rec: Recording, where: str) -> Log:
    """A recording as a log: every column a signal on the recording's one time base, its unit from
    the column name's suffix (``input_speed_rpm`` in rpm); the metadata as text."""
    signals = {}
    for k, (name, values) in enumerate(rec.channels.items(), start=2):
        unit = next((u for s, u in _SUFFIX_UNITS.items() if name.endswith(s)), "")
        signals[name] = LogSignal(name, rec.time_s, values, unit, f"column {k}")
    m = rec.meta
    meta = {"sample_rate_hz": repr(m.sample_rate_hz), "shift_command_s": ", ".join(map(repr, m.shift_command_s)),
            "set_speed_rpm": repr(m.set_speed_rpm), "load_torque_Nm": repr(m.load_torque_Nm), **m.extra}
    return Log(where, "recording", signals, meta=meta)


# ---------------------------------------------------------------------------------------------
# multi-rate CSV


def _split_unit(text: str) -> tuple[str, str | None]:
    """'Speed [rpm]' -> ('Speed', 'rpm'); 'Speed' -> ('Speed', None)."""
    m = _BRACKET_RE.match(text)
    return (m[1].strip(), m[2].strip()) if m else (text.strip(), None)


def _cell(text: str) -> float | None:
    """A cell's number; None for an empty cell or NaN (no sample); ValueError if not a number."""
    s = text.strip()
    if not s:
        return None
    v = parse_number(s)
    return None if math.isnan(v) else v


def _time_unit(where: str, name: str, unit: str | None) -> float:
    """The factor from the time column's unit to seconds."""
    if unit is None:
        stem = name.strip().lower()
        if stem.endswith("_ms"):
            unit = "ms"
        elif stem in TIME_NAMES or stem.endswith("_s"):
            unit = "s"
        else:
            raise TwinInputError(where, f"column {name}", "the first column is not time; expected a time column "
                                 "first (named e.g. time, t, timestamps, or with a unit as 'time [s]')")
    try:
        unit_ = log_units.parse(unit)
        if unit_.dimensionality != log_units.UREG.Unit("s").dimensionality:
            raise log_units.UnitProblem(f"unit '{unit}' is not a time")
        return float(log_units.UREG.Quantity(1.0, unit_).to("s").magnitude)
    except log_units.UnitProblem as exc:
        raise TwinInputError(where, f"column {name}", f"{exc}; expected the first column to be time, in s or ms") from None


def _number_error(where: str, col: str, lineno: int, text: str) -> TwinInputError:
    s = text.strip()
    if re.fullmatch(r"[+-]?\d+,\d+", s):
        return TwinInputError(where, f"column {col} line {lineno}", f"'{s}' has a decimal comma; expected a "
                              "number with a decimal point (1.5)")
    return TwinInputError(where, f"column {col} line {lineno}", f"expected a number or an empty cell, got {s!r}")


def read_csv_log(where: str, lines: list[str]) -> Log:
    """A multi-rate CSV log from its lines (see the module docstring)."""
    k = 0
    meta: dict[str, str] = {}
    while k < len(lines) and (not lines[k].strip() or lines[k].lstrip().startswith("#")):
        key, sep, value = lines[k].strip()[1:].partition(":")
        if sep and key.strip():
            meta[key.strip()] = value.strip()
        k += 1
    if k == len(lines):
        raise TwinInputError(where, "file", "no header row; expected a header (time first, then the signal names) "
                             "and rows of samples")
    header_line = k + 1
    raw = lines[k]
    header = next(csv.reader([raw]))
    if len(header) == 1:
        sep = ";" if ";" in raw else "\t" if "\t" in raw else None
        if sep:
            name = "semicolons" if sep == ";" else "tabs"
            raise TwinInputError(where, "header", f"line {header_line} is separated by {name}; expected a comma-"
                                 "separated file with a decimal point (export with ',' as separator and '.' as "
                                 "decimal mark)")
        raise TwinInputError(where, "header", f"line {header_line} holds one column; expected time and at least one "
                             "signal, comma-separated")
    if all(_is_number(h) for h in header):
        raise TwinInputError(where, "header", f"line {header_line} holds numbers, not names; expected a header row "
                             "(time first, then the signal names)")
    names, units = zip(*(_split_unit(h) for h in header))
    names, units = list(names), list(units)
    seen: dict[str, int] = {}
    for pos, name in enumerate(names, start=1):
        if not name:
            raise TwinInputError(where, f"header column {pos}", f"empty name (line {header_line}); expected a name "
                                 "for every column")
        if name in seen:
            raise TwinInputError(where, f"column {name}", f"duplicate column (columns {seen[name]} and {pos}); "
                                 "expected each signal once")
        seen[name] = pos
    k += 1
    rows = lines[k:]
    if rows:   # a second header row of units: no cell of it a number, one at least not empty
        cells = next(csv.reader([rows[0]]))
        if len(cells) == len(names) and any(c.strip() for c in cells) and not any(_is_number(c) for c in cells):
            units = [u if u is not None else c.strip().removeprefix("[").removesuffix("]").strip()
                     for u, c in zip(units, cells)]
            rows, k = rows[1:], k + 1
    to_s = _time_unit(where, names[0], units[0])
    width = len(names)
    first_line = k + 1
    times: list[float] = []
    cols: list[list[float | None]] = [[] for _ in names[1:]]
    for i, row in enumerate(csv.reader(rows)):
        lineno = first_line + i
        if not row and not rows[i].strip():
            continue   # blank lines carry nothing
        if len(row) != width:
            hint = (" (a decimal comma, as in '1,5'? expected a decimal point)" if len(row) > width else "")
            raise TwinInputError(where, f"line {lineno}", f"expected {width} fields, as the header, got "
                                 f"{len(row)}{hint}")
        try:
            t = _cell(row[0])
        except ValueError:
            raise _number_error(where, names[0], lineno, row[0]) from None
        if t is None or not math.isfinite(t):
            raise TwinInputError(where, f"column {names[0]} line {lineno}", "expected a finite time in every row")
        times.append(t * to_s)
        for j, text in enumerate(row[1:]):
            try:
                v = _cell(text)
            except ValueError:
                raise _number_error(where, names[j + 1], lineno, text) from None
            if v is not None and not math.isfinite(v):
                raise TwinInputError(where, f"column {names[j + 1]} line {lineno}", f"{text.strip()!r}; expected a "
                                     "finite number or an empty cell")
            cols[j].append(v)
    if len(times) < 2:
        raise TwinInputError(where, "data", f"expected at least 2 rows of samples, got {len(times)}")
    t = np.array(times)
    step = np.diff(t)
    back = np.flatnonzero(step <= 0)
    if back.size:
        i = back[0]
        raise TwinInputError(where, f"column {names[0]} line {first_line + i + 1}", f"time {float(t[i + 1])!r} s after "
                             f"{float(t[i])!r} s; expected strictly increasing times")
    signals = {}
    for j, name in enumerate(names[1:]):
        vals = cols[j]
        keep = np.array([v is not None for v in vals], dtype=bool)
        values = np.array([v for v in vals if v is not None], dtype=np.float64)
        signals[name] = LogSignal(name, t[keep], values, units[j + 1] or "", f"column {j + 2}")
    return Log(where, "csv", signals, meta=meta)


def _is_number(text: str) -> bool:
    try:
        parse_number(text)
    except ValueError:
        return False
    return True
