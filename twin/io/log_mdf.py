"""ASAM MDF logs (``.mf4``; MDF 3 too, as asammdf reads it) into a :class:`~twin.io.logs.Log`.

Every numeric channel that is not a channel group's master (time) is one signal, on its own
group's time base, in physical values (the file's conversion applied). A channel whose conversion
gives text (a value table: 1 -> 'D') keeps its raw numbers, noted. Samples the file marks invalid
(invalidation bits) or holds as NaN are not kept, and counted. Channels that are not numbers
(text, byte arrays, raw bus frames, arrays per sample) are skipped and listed. A name found in
several groups gets its group in brackets (``EngineSpeed [group 3]``) on each, so that a channel
map names the one it means. What asammdf warns about while reading becomes the log's notes.
"""

from __future__ import annotations

import gc
import logging
import sys
import traceback
from pathlib import Path

import numpy as np

from twin.errors import TwinInputError
from twin.io.log_signals import Log, LogSignal, check_signal

_EXPECTED = "expected an ASAM MDF file (.mf4) that asammdf can read"


class _Collect(logging.Handler):
    def __init__(self):
        super().__init__(logging.WARNING)
        self.lines: list[str] = []

    def emit(self, record):
        self.lines.append(" ".join(record.getMessage().split()))


def _source_text(sig, group) -> str:
    parts = [f"group {sig.group_index}"]
    src = getattr(sig, "source", None)
    label = (getattr(src, "name", "") or getattr(src, "path", "")) if src is not None else ""
    if not label:
        cg = group.channel_group
        label = getattr(cg, "acq_name", "") or getattr(cg, "comment", "")
    return f"{parts[0]} ({' '.join(str(label).split())})" if label else parts[0]


def _numeric(samples: np.ndarray) -> bool:
    return samples.ndim == 1 and samples.dtype.kind in "biuf" and samples.dtype.names is None


def _forget(exc: BaseException) -> None:
    """Release what a failed open left in the exception's frames now, quietly: asammdf's half-built
    reader raises again in its __del__ (its file was never set), which Python would print as an
    ignored exception with a traceback, at whatever moment the object is collected."""
    hook = sys.unraisablehook
    sys.unraisablehook = lambda _unraisable: None
    try:
        traceback.clear_frames(exc.__traceback__)
        gc.collect()
    finally:
        sys.unraisablehook = hook


def read_mdf(path: Path) -> Log:
    """Read an MDF file's numeric channels, each on its own time base (see the module docstring)."""
    where = str(path)
    try:
        from asammdf import MDF
    except ImportError:
        raise TwinInputError(where, "file", "reading MDF needs the asammdf package; expected it installed "
                             "(pip install asammdf)") from None
    logger = logging.getLogger("asammdf")
    handler, propagate = _Collect(), logger.propagate
    logger.addHandler(handler)
    logger.propagate = False
    raw: list[tuple] = []
    skipped: list[str] = []
    try:
        try:
            mdf = MDF(str(path))
        except Exception as exc:   # asammdf raises many kinds on a damaged file
            msg = " ".join(str(exc).split())[:160]
            _forget(exc)
            raise TwinInputError(where, "file", f"cannot read as MDF ({type(exc).__name__}: {msg}); {_EXPECTED}") from None
        try:
            version = str(mdf.version)
            start = getattr(mdf, "start_time", None)
            start = start.isoformat() if hasattr(start, "isoformat") else ""
            for sig in mdf.iter_channels(skip_master=True, raw=True):
                group = mdf.groups[sig.group_index]
                name = str(sig.name)
                samples = np.asarray(sig.samples)
                if not _numeric(samples):
                    why = ("a raw bus frame; decode it with its database first (asammdf's extract_bus_logging)"
                           if name.startswith(("CAN_", "LIN_", "FLX_", "ETH_")) else "not numbers")
                    skipped.append(f"{name} (group {sig.group_index}): {why}")
                    continue
                note = ""
                if sig.conversion is not None:
                    phys = np.asarray(sig.physical().samples)
                    if _numeric(phys):
                        samples = phys
                    else:
                        note = "raw values: its conversion gives text (a value table)"
                bits = sig.invalidation_bits
                valid = np.ones(len(samples), dtype=bool) if bits is None else ~np.asarray(bits, dtype=bool)
                raw.append((name, np.asarray(sig.timestamps, dtype=np.float64), samples.astype(np.float64), valid,
                            str(sig.unit or ""), _source_text(sig, group), note, sig.group_index))
        except TwinInputError:
            raise
        except Exception as exc:
            msg = " ".join(str(exc).split())[:160]
            raise TwinInputError(where, "file", f"cannot read its channels ({type(exc).__name__}: {msg}); "
                                 f"{_EXPECTED}") from None
        finally:
            mdf.close()
    finally:
        logger.removeHandler(handler)
        logger.propagate = propagate

    counts: dict[str, int] = {}
    for item in raw:
        counts[item[0]] = counts.get(item[0], 0) + 1
    signals: dict[str, LogSignal] = {}
    for name, t, v, valid, unit, source, note, gi in raw:
        keep = valid & ~np.isnan(v)
        label = name if counts[name] == 1 else f"{name} [group {gi}]"
        sig = LogSignal(label, t[keep], v[keep], unit, source, dropped=int((~keep).sum()), note=note)
        bad = np.isinf(sig.values)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise TwinInputError(where, f"signal {label}", f"sample {i + 1} (t = {float(sig.time_s[i])!r} s) is "
                                 f"{float(sig.values[i])!r}; expected finite values")
        check_signal(where, sig)
        signals[label] = sig
    if not signals:
        raise TwinInputError(where, "file", "no numeric channel; expected an MDF log holding measured signals"
                             + (f" (skipped: {'; '.join(skipped[:3])})" if skipped else ""))
    return Log(where, "mdf", signals, skipped=tuple(skipped), notes=tuple(dict.fromkeys(handler.lines)),
               meta={"mdf_version": version, **({"start_time": start} if start else {})})
