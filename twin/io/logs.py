"""Measurement logs as a vehicle or a rig records them: named signals, each on its own time base,
with its unit text and where in the file it came from. Nothing is resampled on reading.

:func:`read_log` reads, by suffix and content:

- ASAM MDF (``.mf4``, or any file that begins with the MDF identification block), through
  ``asammdf`` (:mod:`twin.io.log_mdf`);
- the project's recording CSV (``# sample_rate_hz: ...`` metadata lines, :mod:`twin.io.recording`),
  read and validated as before and given as a log of one time base;
- a multi-rate CSV: a header row (``time [s],TransInputShaftSpeed [rpm],...``, a unit in brackets,
  or a second row of units), time in the first column, and a cell left empty where a signal has no
  sample, as measurement tools export a log of several rates.

Bad input raises :class:`twin.errors.TwinInputError` naming the file, the field and what was
expected: a semicolon- or tab-separated file, a decimal comma (``1,5``), a time that does not
increase, a cell that is not a number.
"""

from __future__ import annotations

import re
from pathlib import Path

from twin.errors import TwinInputError
from twin.io.log_csv import log_from_recording, read_csv_log
from twin.io.log_signals import FORMATS, Log, LogSignal, check_signal  # noqa: F401  (re-exported)
from twin.io.recording import read_recording

MDF_MAGIC = b"MDF     "
MDF_SUFFIXES = (".mf4", ".mdf", ".dat")
_WHAT = "a log: an MDF4 file (.mf4), a multi-rate CSV or a recording CSV"


def check_log_file(path) -> bool:
    """The checks :func:`read_log` makes before it reads: that ``path`` is a readable file and, by
    its first bytes, an MDF file where its suffix says so. Returns whether it is MDF (else text)."""
    where = str(path)
    p = Path(path)
    try:
        with open(p, "rb") as fh:
            head = fh.read(len(MDF_MAGIC))
    except FileNotFoundError:
        raise TwinInputError(where, "file", f"no such file; expected {_WHAT}") from None
    except IsADirectoryError:
        raise TwinInputError(where, "file", f"is a folder; expected {_WHAT}") from None
    except OSError as exc:
        raise TwinInputError(where, "file", f"cannot read ({exc.strerror or type(exc).__name__}); "
                             f"expected {_WHAT}") from None
    except ValueError:
        raise TwinInputError(where, "file", f"not a valid file name; expected {_WHAT}") from None
    if head == MDF_MAGIC:
        return True
    if p.suffix.lower() in MDF_SUFFIXES:
        raise TwinInputError(where, "file", f"does not begin with the MDF identification block ({MDF_MAGIC!r}); "
                             "expected an ASAM MDF file")
    return False


def read_log(path) -> Log:
    """The log in ``path``: MDF by its identification block (or an MDF suffix), the project's
    recording CSV by its ``# sample_rate_hz`` line, else a multi-rate CSV."""
    where = str(path)
    p = Path(path)
    if check_log_file(p):
        from twin.io.log_mdf import read_mdf
        return read_mdf(p)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        raise TwinInputError(where, "file", f"neither MDF nor UTF-8 text; expected {_WHAT}") from None
    lines = text.splitlines()
    comments = [ln.strip() for ln in lines[:200] if ln.strip().startswith("#")]
    if any(re.match(r"#\s*sample_rate_hz\s*:", ln) for ln in comments):
        return log_from_recording(read_recording(p), where)
    return read_csv_log(where, lines)
