"""The one TOML reader and schema checker behind every input file (layouts, scenarios, channel
maps): a file that cannot be read, is not TOML, or holds a value of the wrong kind ends in one
:class:`~twin.errors.TwinInputError` naming the file, the field and what was expected."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any, Mapping

from twin.errors import TwinInputError, near_miss

NUMBER = (int, float)
# Integers beyond this are refused: they do not fit a double, and MuJoCo and numpy need one.
MAX_ABS_NUMBER = 1e300


def read_toml(path: str | Path, kind: str, what: str, *, field: str = "file") -> dict[str, Any]:
    """The TOML table in ``path``; ``kind`` names the file ("scenario file") and ``what`` says what
    was expected ("a .toml path or a name in scenarios/"); ``field`` is the field a file that
    cannot be read is reported under."""
    where = str(path)
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise TwinInputError(where, field, f"no such {kind}; expected {what}") from None
    except IsADirectoryError:
        raise TwinInputError(where, field, f"is a folder; expected {what}") from None
    except tomllib.TOMLDecodeError as exc:
        raise TwinInputError(where, "syntax", f"invalid TOML ({exc})") from None
    except UnicodeDecodeError:
        raise TwinInputError(where, "syntax", f"not UTF-8 text; expected {what} in TOML") from None
    except RecursionError:
        raise TwinInputError(where, "syntax", f"nested too deeply to read; expected {what}") from None
    except ValueError as exc:   # an integer of thousands of digits, a NUL in the name
        raise TwinInputError(where, "syntax", f"cannot read ({str(exc).split(';')[0]}); expected {what}") from None
    except OSError as exc:      # a symlink loop, no permission
        raise TwinInputError(where, field, f"cannot read ({exc.strerror or type(exc).__name__}); "
                             f"expected {what}") from None


def finite_number(value: Any) -> bool:
    """A finite number that fits a double (booleans are not numbers here)."""
    if isinstance(value, bool) or not isinstance(value, NUMBER):
        return False
    return abs(value) < MAX_ABS_NUMBER if isinstance(value, int) else math.isfinite(value)


def check_keys(table: Mapping, schema: Mapping, where: str, prefix: str) -> None:
    """Every key of ``table`` known to ``schema`` (key -> (type, expected)), of its type, and
    finite if a number (a boolean is a number only where the schema asks for a boolean)."""
    for key, value in table.items():
        field_name = f"{prefix}{key}"
        if key not in schema:
            raise TwinInputError(where, field_name, f"unknown key{near_miss(key, schema)}; expected one of "
                                 f"{', '.join(schema)}")
        kind, expected = schema[key]
        if (isinstance(value, bool) and kind is not bool) or not isinstance(value, kind):
            raise TwinInputError(where, field_name, f"expected {expected}, got {value!r}")
        if isinstance(value, NUMBER) and not isinstance(value, bool) and not finite_number(value):
            raise TwinInputError(where, field_name, f"expected {expected}, got {_short(value)}")


def require(table: Mapping, key: str, where: str, kind: type | tuple, expected: str):
    """``table[key]``, which must be present and of ``kind`` (a finite number where ``kind`` is numeric)."""
    if not isinstance(table, Mapping):
        raise TwinInputError(where, key, f"expected a table holding {key}, got {_short(table)}")
    if key not in table:
        raise TwinInputError(where, key, f"missing; expected {expected}")
    value = table[key]
    if not isinstance(value, kind) or isinstance(value, bool) and kind is not bool:
        raise TwinInputError(where, key, f"expected {expected}, got {_short(value)}")
    if isinstance(value, NUMBER) and not isinstance(value, bool) and not finite_number(value):
        raise TwinInputError(where, key, f"expected {expected}, got {_short(value)}")
    return value


def _short(value: Any) -> str:
    """A value for a one-line message: a 400-digit number is not repeated in full."""
    text = repr(value)
    return text if len(text) <= 60 else f"{text[:40]}... ({len(text)} characters)"
