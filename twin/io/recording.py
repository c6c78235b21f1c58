"""Recordings: a measured (or simulated) shift as a CSV file, its reader, its validator and its
writer.

A recording is ``# key: value`` metadata lines, then a header row, then one row per sample::

    # sample_rate_hz: 1000.0
    # shift_command_s: 3.675
    # set_speed_rpm: 269.0
    # load_torque_Nm: 2.26
    time_s,input_speed_rpm,output_speed_rpm,input_torque_Nm,load_torque_Nm
    0.0,269.0,67.32,0.57,2.26
    ...

Required metadata: ``sample_rate_hz`` (> 0), ``shift_command_s`` (the commanded shift times, comma
separated, increasing; empty for none), ``set_speed_rpm``, ``load_torque_Nm`` (the commanded load,
positive brakes the output, as the scenario's ``[load] torque_Nm``); any other key is kept, as
text, in :attr:`RecordingMeta.extra`. Required columns: ``time_s``, ``input_speed_rpm``,
``output_speed_rpm``, ``input_torque_Nm`` (the measured motor torque); optional
``load_torque_Nm`` (the measured load, same sign as the metadata). Every column name ends in its
unit: ``_s``, ``_rpm`` or ``_Nm``.

Bad input raises :class:`twin.errors.TwinInputError` naming the file, the field and what was
expected; each kind of fault has its own message. The tolerances are the module constants below.
"""

from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Mapping

import numpy as np

from twin.errors import TwinInputError, near_miss
from twin.io.outputs import write_text
from twin.units import RPM_PER_RAD_S

TIME = "time_s"
INPUT_SPEED = "input_speed_rpm"
OUTPUT_SPEED = "output_speed_rpm"
INPUT_TORQUE = "input_torque_Nm"
LOAD_TORQUE = "load_torque_Nm"
REQUIRED_COLUMNS = (TIME, INPUT_SPEED, OUTPUT_SPEED, INPUT_TORQUE)
OPTIONAL_COLUMNS = (LOAD_TORQUE,)
KNOWN_COLUMNS = REQUIRED_COLUMNS + OPTIONAL_COLUMNS
UNIT_SUFFIXES = ("_s", "_rpm", "_Nm")
REQUIRED_META = ("sample_rate_hz", "shift_command_s", "set_speed_rpm", "load_torque_Nm")

# The median time step must equal 1/sample_rate_hz within this relative tolerance ...
STEP_MEDIAN_RTOL = 0.01
# ... and every single step must lie within this fraction of 1/sample_rate_hz (dropped samples).
STEP_EACH_RTOL = 0.5
# rad/s heuristic: the median input speed after the first RAD_S_SKIP_FRACTION of the recording
# (start-up) within RAD_S_RTOL of set_speed_rpm converted to rad/s means the column is in rad/s.
RAD_S_SKIP_FRACTION = 0.1
RAD_S_RTOL = 0.05
MIN_ROWS = 2

_KEY_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_ALLOWED = ", ".join(UNIT_SUFFIXES)
_COLUMNS_EXPECTED = (f"expected the columns {', '.join(REQUIRED_COLUMNS)} and optionally "
                     f"{', '.join(OPTIONAL_COLUMNS)}")
_META_UNITS = {"sample_rate_hz": "Hz", "set_speed_rpm": "rpm", "load_torque_Nm": "N m"}


def _frozen(a) -> np.ndarray:
    arr = np.array(a, dtype=np.float64, copy=True)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class RecordingMeta:
    """The ``# key: value`` lines: the four required ones typed, every other one as text."""

    sample_rate_hz: float
    shift_command_s: tuple[float, ...]
    set_speed_rpm: float
    load_torque_Nm: float
    extra: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self):
        shifts = self.shift_command_s
        shifts = (shifts,) if np.ndim(shifts) == 0 else tuple(shifts)
        object.__setattr__(self, "shift_command_s", tuple(float(s) for s in shifts))
        for k in ("sample_rate_hz", "set_speed_rpm", "load_torque_Nm"):
            object.__setattr__(self, k, float(getattr(self, k)))
        object.__setattr__(self, "extra", MappingProxyType(dict(self.extra)))


@dataclass(frozen=True, eq=False)
class Recording:
    """One recording: its metadata, its time column and its other columns in file order.

    Arrays are float64 copies, read-only. ``==`` is bitwise equality of every array (NaN equal
    to the same NaN) and equality of the metadata and the column order.
    """

    meta: RecordingMeta
    time_s: np.ndarray
    channels: Mapping[str, np.ndarray]

    def __post_init__(self):
        object.__setattr__(self, "time_s", _frozen(self.time_s))
        object.__setattr__(self, "channels",
                           MappingProxyType({str(k): _frozen(v) for k, v in self.channels.items()}))

    @property
    def input_speed_rpm(self) -> np.ndarray:
        return self.channels[INPUT_SPEED]

    @property
    def output_speed_rpm(self) -> np.ndarray:
        return self.channels[OUTPUT_SPEED]

    @property
    def input_torque_Nm(self) -> np.ndarray:
        """The measured motor torque."""
        return self.channels[INPUT_TORQUE]

    @property
    def load_torque_Nm(self) -> np.ndarray | None:
        """The measured load torque, or None when the recording has no such column."""
        return self.channels.get(LOAD_TORQUE)

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1] - self.time_s[0]) if len(self.time_s) else 0.0

    def __eq__(self, other):
        if not isinstance(other, Recording):
            return NotImplemented
        return (self.meta == other.meta and list(self.channels) == list(other.channels)
                and _same_bits(self.time_s, other.time_s)
                and all(_same_bits(a, other.channels[k]) for k, a in self.channels.items()))

    __hash__ = None


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.tobytes() == b.tobytes()


# ---------------------------------------------------------------------------------------------
# validation


def _row_field(col: str, i: int, first_line: int | None) -> str:
    """'time_s row 17 (line 22)': i is the 0-based data row."""
    where = f"{col} row {i + 1}" if col else f"row {i + 1}"
    return f"{where} (line {first_line + i})" if first_line is not None else where


def _check_column_name(where: str, name: str) -> None:
    """A column name must be a known one; say whether its unit or its name is wrong."""
    if name in KNOWN_COLUMNS:
        return
    if not name.strip():
        raise TwinInputError(where, "column ''", f"empty column name; {_COLUMNS_EXPECTED}")
    for known in KNOWN_COLUMNS:
        stem, unit = known.rsplit("_", 1)
        if name.startswith(stem + "_"):
            got = name[len(stem) + 1:]
            raise TwinInputError(where, f"column {name}", f"unknown unit '{got}' for {stem}; expected "
                                 f"'{known}' in {unit} (allowed unit suffixes: {_ALLOWED})")
    hint = near_miss(name, KNOWN_COLUMNS)
    if "_" not in name:
        raise TwinInputError(where, f"column {name}", f"no unit suffix{hint}; every column name ends in its "
                             f"unit, one of {_ALLOWED}")
    suffix = "_" + name.rsplit("_", 1)[1]
    if suffix not in UNIT_SUFFIXES:
        raise TwinInputError(where, f"column {name}", f"unknown unit suffix '{suffix}'{hint}; allowed unit "
                             f"suffixes: {_ALLOWED}")
    raise TwinInputError(where, f"column {name}", f"unknown column{hint}; {_COLUMNS_EXPECTED}")


def _check_columns(where: str, names: list[str]) -> None:
    """Header names: no duplicates, each known, every required one present."""
    seen: dict[str, int] = {}
    for pos, name in enumerate(names, start=1):
        if name in seen:
            raise TwinInputError(where, f"column {name}", f"duplicate column (columns {seen[name]} and {pos}); "
                                 "expected each column once")
        seen[name] = pos
    for name in names:
        _check_column_name(where, name)
    for req in REQUIRED_COLUMNS:
        if req not in seen:
            raise TwinInputError(where, f"column {req}", f"missing; {_COLUMNS_EXPECTED}, got {', '.join(names)}")


def _check_meta(where: str, meta: RecordingMeta) -> None:
    for key in ("sample_rate_hz", "set_speed_rpm", "load_torque_Nm"):
        v = getattr(meta, key)
        if not math.isfinite(v):
            raise TwinInputError(where, f"metadata {key}", f"expected a finite number in {_META_UNITS[key]}, got {v!r}")
    if meta.sample_rate_hz <= 0:
        raise TwinInputError(where, "metadata sample_rate_hz", f"expected a sample rate > 0 Hz, got {meta.sample_rate_hz!r}")
    prev = None
    for s in meta.shift_command_s:
        if not math.isfinite(s):
            raise TwinInputError(where, "metadata shift_command_s", f"expected finite shift times in s, got {s!r}")
        if prev is not None and s <= prev:
            raise TwinInputError(where, "metadata shift_command_s",
                                 f"expected increasing shift times, got {s!r} after {prev!r}")
        prev = s
    for key, value in meta.extra.items():
        if key in REQUIRED_META:
            raise TwinInputError(where, f"metadata {key}", "duplicate key: it is a field of RecordingMeta, "
                                 "expected it there and not in extra")
        if not isinstance(key, str) or not _KEY_RE.match(key):
            raise TwinInputError(where, f"metadata {key!r}", "expected a key of letters, digits and '_', "
                                 "not starting with a digit")
        if not isinstance(value, str) or "\n" in value or "\r" in value or value != value.strip():
            raise TwinInputError(where, f"metadata {key}", "expected a one-line text value without leading or "
                                 f"trailing spaces, got {value!r}")


def _check_finite(where: str, table: np.ndarray, names: list[str], first_line: int | None) -> None:
    """The first NaN or infinity in file order (row by row), named by column, row and line."""
    bad = ~np.isfinite(table)
    if bad.any():
        i = int(np.argmax(bad.any(axis=1)))
        j = int(np.argmax(bad[i]))
        v = float(table[i, j])
        what = "NaN" if np.isnan(v) else f"infinite value {v!r}"
        raise TwinInputError(where, _row_field(names[j], i, first_line), f"{what}; expected a finite number")


def validate(rec: Recording, *, where: str = "recording", min_duration_s: float | None = None,
             _first_line: int | None = None) -> None:
    """Raise TwinInputError on the first fault of ``rec``; return None when it is a valid recording.

    ``min_duration_s``: the recording must span at least this long, less one sample period
    (``time_s[-1] - time_s[0] >= min_duration_s - 1/sample_rate_hz``), e.g. its scenario's duration.
    """
    where = str(where)
    meta = rec.meta
    _check_meta(where, meta)
    if TIME in rec.channels:
        raise TwinInputError(where, f"column {TIME}", "duplicate column: time is Recording.time_s, "
                             "expected it not among the channels")
    _check_columns(where, [TIME, *rec.channels])
    t = rec.time_s
    n = len(t)
    if t.ndim != 1 or n < MIN_ROWS:
        raise TwinInputError(where, "data", f"expected at least {MIN_ROWS} rows of samples, got {n if t.ndim == 1 else t.shape}")
    for name, a in rec.channels.items():
        if a.shape != t.shape:
            raise TwinInputError(where, f"column {name}", f"expected {n} values (as {TIME}), got shape {a.shape}")

    # NaN and infinities: the first in file order (row by row, time first)
    names = [TIME, *rec.channels]
    table = np.column_stack([t, *rec.channels.values()])
    _check_finite(where, table, names, _first_line)

    # time: strictly increasing, at the metadata's sample rate
    dt = np.diff(t)
    nonpos = dt <= 0
    if nonpos.any():
        i = int(np.argmax(nonpos)) + 1
        if dt[i - 1] == 0:
            raise TwinInputError(where, _row_field(TIME, i, _first_line),
                                 f"duplicate time {float(t[i])!r} (same as row {i}); expected increasing time")
        raise TwinInputError(where, _row_field(TIME, i, _first_line),
                             f"time goes backwards, {float(t[i])!r} after {float(t[i - 1])!r} (row {i}); expected increasing time")
    nominal = 1.0 / meta.sample_rate_hz
    median = float(np.median(dt))
    if abs(median - nominal) > STEP_MEDIAN_RTOL * nominal:
        raise TwinInputError(where, TIME, f"median time step {median:.6g} s ({1 / median:.6g} Hz); expected "
                             f"1/sample_rate_hz = {nominal:.6g} s within {STEP_MEDIAN_RTOL:.0%}")
    off = np.abs(dt - nominal) > STEP_EACH_RTOL * nominal
    if off.any():
        i = int(np.argmax(off)) + 1
        raise TwinInputError(where, _row_field(TIME, i, _first_line),
                             f"time step {dt[i - 1]:.6g} s from row {i}; expected 1/sample_rate_hz = {nominal:.6g} s "
                             f"within {STEP_EACH_RTOL:.0%} (dropped or inserted samples?)")

    # speeds in rad/s in an rpm column
    set_rpm = meta.set_speed_rpm
    if set_rpm != 0:
        late = t >= t[0] + RAD_S_SKIP_FRACTION * (t[-1] - t[0])
        med = float(np.median(rec.channels[INPUT_SPEED][late]))
        set_as_rad_s = set_rpm / RPM_PER_RAD_S
        if abs(med - set_as_rad_s) <= RAD_S_RTOL * abs(set_as_rad_s):
            raise TwinInputError(where, f"column {INPUT_SPEED}",
                                 f"looks like rad/s, not rpm: its median {med:.6g} after the first "
                                 f"{RAD_S_SKIP_FRACTION:.0%} of the recording is within {RAD_S_RTOL:.0%} of "
                                 f"set_speed_rpm {set_rpm:g} converted to rad/s ({set_as_rad_s:.6g}); "
                                 f"expected rpm, near {set_rpm:g}")

    if min_duration_s is not None:
        span = float(t[-1] - t[0])
        if span < min_duration_s - nominal:
            raise TwinInputError(where, TIME, f"recording too short: spans {span:.6g} s ({float(t[0])!r} .. {float(t[-1])!r} s); "
                                 f"expected at least min_duration_s = {min_duration_s:g} s (less one sample)")


# ---------------------------------------------------------------------------------------------
# reading


# A number as a CSV reader should take it: decimal digits with a point, an exponent, nan or inf.
# Python's float() also takes '0_5' (as 5) and ' 1e3 '; a decimal comma ('1,5') splits the field.
_NUMBER_RE = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|[+-]?(?:nan|inf|infinity)", re.IGNORECASE)


def parse_number(text: str) -> float:
    """The number in ``text`` (surrounding blanks allowed), or ValueError."""
    s = text.strip()
    if not _NUMBER_RE.fullmatch(s):
        raise ValueError(f"not a number: {text!r}")
    return float(s)


def _parse_float(where: str, key: str, text: str) -> float:
    unit = _META_UNITS[key]
    try:
        v = parse_number(text)
    except ValueError:
        raise TwinInputError(where, f"metadata {key}", f"expected a number in {unit}, got {text!r}") from None
    return v


def _parse_meta(where: str, lines: list[tuple[int, str]]) -> RecordingMeta:
    values: dict[str, str] = {}
    line_of: dict[str, int] = {}
    for lineno, line in lines:
        key, sep, value = line[1:].partition(":")
        key, value = key.strip(), value.strip()
        if not sep or not _KEY_RE.match(key):
            raise TwinInputError(where, f"metadata line {lineno}", f"expected '# key: value', got {line!r}")
        if key in values:
            raise TwinInputError(where, f"metadata {key}", f"duplicate key (lines {line_of[key]} and {lineno}); "
                                 "expected each key once")
        values[key], line_of[key] = value, lineno
    for key in REQUIRED_META:
        if key not in values:
            unit = "s, comma-separated" if key == "shift_command_s" else _META_UNITS[key]
            hint = near_miss(key, [k for k in values if k not in REQUIRED_META])
            found = f" (found {hint[len(' (did you mean '):-2]}, a near miss)" if hint else ""
            raise TwinInputError(where, f"metadata {key}", f"missing; expected a line '# {key}: <{unit}>'{found}")
    shift_text = values["shift_command_s"]
    shifts: list[float] = []
    if shift_text:
        for part in shift_text.split(","):
            try:
                shifts.append(parse_number(part))
            except ValueError:
                raise TwinInputError(where, "metadata shift_command_s",
                                     f"expected comma-separated times in s (e.g. '3.675' or '1.0, 3.675', empty for "
                                     f"none), got {shift_text!r}") from None
    if re.search(r"\d,\d", shift_text) and any(b <= a for a, b in zip(shifts, shifts[1:])):
        raise TwinInputError(where, "metadata shift_command_s", f"expected comma-separated times in s with a "
                             f"decimal point (e.g. '2.0, 4.0'), got {shift_text!r}: a decimal comma?")
    return RecordingMeta(
        sample_rate_hz=_parse_float(where, "sample_rate_hz", values["sample_rate_hz"]),
        shift_command_s=tuple(shifts),
        set_speed_rpm=_parse_float(where, "set_speed_rpm", values["set_speed_rpm"]),
        load_torque_Nm=_parse_float(where, "load_torque_Nm", values["load_torque_Nm"]),
        extra={k: v for k, v in values.items() if k not in REQUIRED_META},
    )


def _looks_numeric(fields: list[str]) -> bool:
    try:
        [parse_number(f) for f in fields]
    except ValueError:
        return False
    return True


def read_recording(path, *, min_duration_s: float | None = None) -> Recording:
    """Read and validate a recording file; see the module docstring for the format."""
    where = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise TwinInputError(where, "file", "no such file; expected a recording CSV") from None
    except IsADirectoryError:
        raise TwinInputError(where, "file", "is a folder; expected a recording CSV file") from None
    except UnicodeDecodeError:
        raise TwinInputError(where, "file", "not UTF-8 text; expected a recording CSV") from None
    except OSError as exc:      # a symlink loop, no permission
        raise TwinInputError(where, "file", f"cannot read ({exc.strerror or type(exc).__name__}); "
                             "expected a recording CSV") from None
    except ValueError:          # a NUL in the name
        raise TwinInputError(where, "file", "not a valid file name; expected a recording CSV") from None
    lines = text.splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    if not lines:
        raise TwinInputError(where, "file", "empty file; expected '# key: value' metadata lines, a header row "
                             "and rows of samples")

    k = 0
    meta_lines = []
    while k < len(lines) and (lines[k].lstrip().startswith("#") or not lines[k].strip()):
        if lines[k].strip():   # blank lines before the header are skipped
            meta_lines.append((k + 1, lines[k].strip()))
        k += 1
    meta = _parse_meta(where, meta_lines)
    _check_meta(where, meta)
    expected_header = ",".join(REQUIRED_COLUMNS)
    if k == len(lines):
        raise TwinInputError(where, "header", f"missing: the file ends after its metadata; expected a header row "
                             f"({expected_header}[,{LOAD_TORQUE}]) and rows of samples")
    header_line = k + 1
    header = [h.strip() for h in next(csv.reader([lines[k]]))]
    if len(header) == 1 and ";" in header[0]:
        raise TwinInputError(where, "header", f"line {header_line} is separated by semicolons; expected a "
                             f"comma-separated file ({expected_header}[,{LOAD_TORQUE}]) with a decimal point")
    if _looks_numeric(header):
        raise TwinInputError(where, "header", f"line {header_line} holds numbers, not column names; expected a "
                             f"header row ({expected_header}[,{LOAD_TORQUE}]) after the metadata lines")
    _check_columns(where, header)

    first_line = header_line + 1
    rows = lines[k + 1:]
    width = len(header)
    data = []
    for i, row in enumerate(csv.reader(rows)):
        if len(row) != width:
            if rows[i].lstrip().startswith("#"):
                raise TwinInputError(where, _row_field("", i, first_line), "a '#' line after the header; expected "
                                     "metadata lines only before the header")
            got = "0 (a blank line)" if not row else str(len(row))
            hint = " (a decimal comma, as in '1,5'? expected a decimal point)" if len(row) > width else ""
            raise TwinInputError(where, _row_field("", i, first_line),
                                 f"expected {width} fields, as the header, got {got}{hint}")
        try:
            data.append([parse_number(x) for x in row])
        except ValueError:
            for j, x in enumerate(row):
                try:
                    parse_number(x)
                except ValueError:
                    f = _row_field(header[j], i, first_line)
                    if not x.strip():
                        raise TwinInputError(where, f, "missing value (empty field); expected a number") from None
                    raise TwinInputError(where, f, f"expected a number, got {x.strip()!r}") from None
    if len(data) < MIN_ROWS:
        raise TwinInputError(where, "data", f"expected at least {MIN_ROWS} rows of samples after the header, "
                             f"got {len(data)}")
    table = np.array(data, dtype=np.float64)
    # NaN is reported in file column order, before anything else about the values
    _check_finite(where, table, header, first_line)
    ti = header.index(TIME)
    rec = Recording(meta=meta, time_s=table[:, ti],
                    channels={name: table[:, j] for j, name in enumerate(header) if j != ti})
    validate(rec, where=where, min_duration_s=min_duration_s, _first_line=first_line)
    return rec


# ---------------------------------------------------------------------------------------------
# writing


def _fmt(x: float) -> str:
    return repr(float(x))   # the shortest text that reads back to the same double


def write_recording(path, rec: Recording) -> None:
    """Validate ``rec`` and write it: metadata (required keys, then extra, in order), the header
    (time_s first, then the channels in order), the rows. Written beside the target and moved into
    place, so a failed write leaves no partial file."""
    path = Path(path)
    validate(rec, where=str(path))
    m = rec.meta
    out = [f"# sample_rate_hz: {_fmt(m.sample_rate_hz)}",
           f"# shift_command_s: {', '.join(_fmt(s) for s in m.shift_command_s)}".rstrip(),
           f"# set_speed_rpm: {_fmt(m.set_speed_rpm)}",
           f"# load_torque_Nm: {_fmt(m.load_torque_Nm)}"]
    out += [f"# {k}: {v}".rstrip() for k, v in m.extra.items()]
    out.append(",".join([TIME, *rec.channels]))
    table = np.column_stack([rec.time_s, *rec.channels.values()])
    out += [",".join(map(repr, row)) for row in table.tolist()]
    write_text(path, "\n".join(out) + "\n")
