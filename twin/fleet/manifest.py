"""A fleet manifest: the recordings and measurement logs to diagnose, each with its unit and its
scenario.

CSV (a header row, then one row per recording or log; ``#`` starts a comment line)::

    unit,recording,scenario
    U-0001,recordings/u0001.csv,bench_base
    U-0002,recordings/u0002.csv,scenarios/bench_hot.toml

    unit,log,channels,scenario
    V-0001,logs/v0001.mf4,logs/v0001.channels.toml,ev_vehicle_log

TOML (``scenario`` at the top is every entry's unless it gives its own, ``drive`` every
recording's, ``channels`` every log's)::

    scenario = "bench_base"
    [[recordings]]
    unit = "U-0001"
    recording = "recordings/u0001.csv"
    [[recordings]]
    unit = "V-0001"
    log = "logs/v0001.mf4"
    channels = "logs/v0001.channels.toml"
    scenario = "ev_vehicle_log"

Fields: ``unit`` (the unit's id, unique in the manifest), either ``recording`` (a recording CSV,
docs/recordings.md) or ``log`` (a measurement log, MDF4 or multi-rate CSV, docs/logs.md) with
``channels`` (its channel map), ``scenario`` (a scenario file or the name of one in scenarios/),
and for a recording the optional ``validate`` (a held-out recording of the same unit) and
``drive`` (``controller`` or ``torque``). Paths are relative to the manifest's folder. Everything
is checked before any work: the fields, the units, that each recording or log is a file (a log by
the log reader's own first checks, twin.io.logs.check_log_file), each scenario (loaded once) and
each channel map against its scenario's layout (twin.io.channel_map.read_channel_map). What a
recording or a log records is read by its task: a bad one is that row's error, not the manifest's.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path

from twin.diagnosis.experiment import DRIVES
from twin.errors import TwinInputError, near_miss
from twin.io.channel_map import read_channel_map
from twin.io.config import read_toml
from twin.io.logs import check_log_file
from twin.io.scenario import Scenario, load_scenario, resolve_scenario_path

FIELDS = ("unit", "recording", "log", "channels", "scenario", "validate", "drive")
REQUIRED = ("unit", "scenario")
SOURCES = ("recording", "log")                 # an entry gives exactly one
RECORDING_ONLY = ("validate", "drive")         # fields of a recording's diagnosis (twin diagnose)
LOG_ONLY = ("channels",)                       # fields of a log's (twin diagnose-log)
TOML_TOP = ("scenario", "drive", "channels", "recordings")
MAX_UNIT_CHARS = 200
_WHAT = ("a fleet manifest: a CSV with a header row unit,recording,scenario (or unit,log,channels,scenario) or a "
         "TOML file with [[recordings]]")
_EXPECT = {"unit": "the unit's id", "scenario": "a scenario file or a name in scenarios/",
           "recording": "a recording CSV, or a log with its channel map (log, channels)",
           "channels": "the log's channel map (a TOML file, docs/logs.md)"}
LOG_WHAT = "a measurement log: an MDF4 file (.mf4) or a multi-rate CSV"


@dataclass(frozen=True)
class Entry:
    """One recording or log of the fleet, its paths resolved."""

    unit: str
    recording: Path | None  # None for a log
    scenario: Path
    validate: Path | None = None
    drive: str = "controller"
    row: str = ""           # where the manifest gives it ("line 3", "recordings[2]"), for messages
    log: Path | None = None
    channels: Path | None = None   # the log's channel map

    @property
    def is_log(self) -> bool:
        return self.log is not None

    @property
    def source(self) -> Path:
        """The file diagnosed: the log or the recording."""
        return self.log if self.log is not None else self.recording


@dataclass(frozen=True)
class Manifest:
    path: Path
    entries: tuple[Entry, ...]
    scenarios: dict   # scenario path -> Scenario, each loaded once


def _rows_csv(path: Path, text: str) -> list[tuple[str, dict]]:
    lines = [(i + 1, ln) for i, ln in enumerate(text.splitlines()) if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise TwinInputError(str(path), "header", f"empty; expected {_WHAT}")
    first_no, header_line = lines[0]
    sep = next((s for s in (";", "\t") if s in header_line and "," not in header_line), None)
    if sep is not None:
        raise TwinInputError(str(path), f"line {first_no}", f"separated by {sep!r}; expected commas")
    reader = csv.reader(io.StringIO("\n".join(ln for _, ln in lines)))
    rows = list(reader)
    header = [h.strip() for h in rows[0]]
    for h in header:
        if h not in FIELDS:
            raise TwinInputError(str(path), f"line {first_no} column '{h}'", f"unknown{near_miss(h, FIELDS)}; expected "
                                 f"columns {', '.join(FIELDS)} ({', '.join(REQUIRED)} required)")
    if len(set(header)) != len(header):
        dup = next(h for h in header if header.count(h) > 1)
        raise TwinInputError(str(path), f"line {first_no} column '{dup}'", "given twice; expected each column once")
    for r in REQUIRED:
        if r not in header:
            raise TwinInputError(str(path), f"line {first_no}", f"no '{r}' column; expected columns "
                                 "unit,recording,scenario or unit,log,channels,scenario (and optional validate, drive)")
    if not any(s in header for s in SOURCES):
        raise TwinInputError(str(path), f"line {first_no}", "no 'recording' or 'log' column; expected columns "
                             "unit,recording,scenario or unit,log,channels,scenario (both kinds may be mixed)")
    out = []
    for (no, _), cells in zip(lines[1:], rows[1:]):
        if len(cells) != len(header):
            raise TwinInputError(str(path), f"line {no}", f"{len(cells)} cells; expected {len(header)}, one per column "
                                 f"({', '.join(header)})")
        out.append((f"line {no}", {h: c.strip() for h, c in zip(header, cells) if c.strip() != ""}))
    return out


def _rows_toml(path: Path) -> list[tuple[str, dict]]:
    raw = read_toml(path, "fleet manifest", _WHAT)
    for k in raw:
        if k not in TOML_TOP:
            raise TwinInputError(str(path), k, f"unknown key{near_miss(k, TOML_TOP)}; expected one of "
                                 f"{', '.join(TOML_TOP)}")
    recs = raw.get("recordings")
    if not isinstance(recs, list) or not all(isinstance(r, dict) for r in recs):
        raise TwinInputError(str(path), "recordings", "missing or not an array of tables; expected [[recordings]] "
                             "tables with unit, recording or log and channels (and scenario unless given at the top)")
    out = []
    for i, r in enumerate(recs):
        row = f"recordings[{i}]"
        for k, v in r.items():
            if k not in FIELDS:
                raise TwinInputError(str(path), f"{row}.{k}", f"unknown key{near_miss(k, FIELDS)}; expected one of "
                                     f"{', '.join(FIELDS)}")
        # the top's drive is every recording's, its channels every log's
        kind_top = ("scenario", "channels") if "log" in r and "recording" not in r else ("scenario", "drive")
        merged = {**{k: raw[k] for k in kind_top if k in raw}, **r}
        for k, v in merged.items():
            if not isinstance(v, str):
                raise TwinInputError(str(path), f"{row}.{k}" if k in r else k, f"expected a string, got {v!r}")
        out.append((row, merged))
    return out


def _file(base: Path, text: str, where: str, field: str, what: str) -> Path:
    p = Path(text)
    p = p if p.is_absolute() else base / p
    if not p.exists():
        raise TwinInputError(where, field, f"no such file {text!r} (relative to {base}); expected {what}")
    if not p.is_file():
        raise TwinInputError(where, field, f"{text!r} is not a file; expected {what}")
    return p.resolve()


def read_manifest(path) -> Manifest:
    """The manifest in ``path`` (CSV, or TOML by its .toml suffix), every entry checked; bad
    input raises TwinInputError naming the file, the row and field, and what was expected."""
    p = Path(path)
    where = str(p)
    if p.suffix.lower() == ".toml":
        rows = _rows_toml(p)
    else:
        try:
            text = p.read_text(encoding="utf-8-sig")
        except FileNotFoundError:
            raise TwinInputError(where, "file", f"no such file; expected {_WHAT}") from None
        except IsADirectoryError:
            raise TwinInputError(where, "file", f"is a folder; expected {_WHAT}") from None
        except UnicodeDecodeError:
            raise TwinInputError(where, "file", f"not UTF-8 text; expected {_WHAT}") from None
        except OSError as exc:
            raise TwinInputError(where, "file", f"cannot read ({exc.strerror or type(exc).__name__}); "
                                 f"expected {_WHAT}") from None
        rows = _rows_csv(p, text)
    if not rows:
        raise TwinInputError(where, "recordings", f"none; expected {_WHAT} with at least one recording or log")
    base = p.resolve().parent
    scenarios: dict[Path, Scenario] = {}
    entries, units = [], {}
    for row, f in rows:
        for r in REQUIRED:
            if not f.get(r):
                raise TwinInputError(where, f"{row} {r}", f"missing or empty; expected {_EXPECT[r]}")
        _check_kind(where, row, f)
        unit = f["unit"]
        if len(unit) > MAX_UNIT_CHARS or any(not ch.isprintable() for ch in unit):
            raise TwinInputError(where, f"{row} unit", f"expected a printable id of at most {MAX_UNIT_CHARS} characters")
        if unit in units:
            raise TwinInputError(where, f"{row} unit", f"'{unit}' is the unit of {units[unit]} too; expected each unit "
                                 "once")
        units[unit] = row
        drive = f.get("drive", "controller")
        if drive not in DRIVES:
            raise TwinInputError(where, f"{row} drive", f"'{drive}'{near_miss(drive, DRIVES)}; expected one of "
                                 f"{', '.join(DRIVES)}")
        recording = _file(base, f["recording"], where, f"{row} recording", "a recording CSV") if f.get("recording") \
            else None
        validate = _file(base, f["validate"], where, f"{row} validate", "a recording CSV") if f.get("validate") else None
        log = _file(base, f["log"], where, f"{row} log", LOG_WHAT) if f.get("log") else None
        if log is not None:
            _wrapped(where, f"{row} log", check_log_file, log)
        channels = _file(base, f["channels"], where, f"{row} channels", _EXPECT["channels"]) if log else None
        s_text = f["scenario"]
        local = base / s_text
        s_path = local.resolve() if local.exists() else resolve_scenario_path(s_text)
        key = s_path.resolve() if s_path.exists() else s_path
        if key not in scenarios:
            scenarios[key] = _wrapped(where, f"{row} scenario", load_scenario, s_path)
        if channels is not None:   # the map against the layout the log is diagnosed on
            _wrapped(where, f"{row} channels", read_channel_map, channels, scenarios[key].layout)
        entries.append(Entry(unit, recording, key, validate, drive, row, log, channels))
    return Manifest(p, tuple(entries), scenarios)


def _wrapped(where: str, field: str, check, *args):
    """``check(*args)``, its TwinInputError as the manifest's, at ``field``."""
    try:
        return check(*args)
    except TwinInputError as exc:
        raise TwinInputError(where, field, str(exc)) from None


def _check_kind(where: str, row: str, f: dict) -> None:
    """Exactly one of recording and log, and only the fields of its kind."""
    given = [s for s in SOURCES if f.get(s)]
    if not given:
        raise TwinInputError(where, f"{row} recording", f"missing or empty; expected {_EXPECT['recording']}")
    if len(given) == 2:
        raise TwinInputError(where, f"{row} log", "given with a recording too; expected one of recording (a recording "
                             "CSV) or log (a measurement log with its channel map), one per entry")
    if given == ["log"]:
        if not f.get("channels"):
            raise TwinInputError(where, f"{row} channels", f"missing or empty; expected {_EXPECT['channels']} "
                                 "beside the log")
        for k in RECORDING_ONLY:
            if f.get(k):
                raise TwinInputError(where, f"{row} {k}", f"given with a log; expected {k} only with a recording (a "
                                     "log's held-out shifts are its own, and the twin replays its logged torque)")
    else:
        for k in LOG_ONLY:
            if f.get(k):
                raise TwinInputError(where, f"{row} {k}", f"given with a recording; expected {k} only beside a log")
