"""The command line's argument types: each refuses a bad value with one line naming what was
expected (argparse turns the ArgumentTypeError into ``twin: error: ...``)."""

from __future__ import annotations

import argparse
import math
import re

from twin.rig.zoo import BENCH, VARIANTS


def short(text: str) -> str:
    return repr(text) if len(text) <= 40 else f"a value of {len(text)} characters"


def flag_of(dest: str) -> str:
    """The command-line flag of an argument's destination: ``load_torque_Nm`` -> ``--load-torque-Nm``."""
    return "--" + dest.replace("_", "-")


def finite_float(text: str) -> float:
    """A finite number (not inf, not nan)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {short(text)}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {short(text)}")
    return value


def positive_float(text: str) -> float:
    value = finite_float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {short(text)}")
    return value


def whole(lo: int, hi: int, what: str = "a whole number"):
    """An integer in [lo, hi] (its text is checked for length first: int() of 5000 digits fails)."""
    def parse(text: str) -> int:
        t = text.strip()
        if len(t) > len(str(hi)) + 1 or not re.fullmatch(r"[+-]?[0-9]+", t):   # ASCII digits only
            raise argparse.ArgumentTypeError(f"expected {what} from {lo} to {hi}, got {short(text)}")
        value = int(t)
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"expected {what} from {lo} to {hi}, got {value}")
        return value
    parse.__name__ = what
    return parse


JOBS = whole(1, 256, "a number of processes")
SEED = whole(0, 2**63 - 1, "a seed")


def rig_list(text: str) -> list[str]:
    """--rigs: comma-separated rig names (argparse type: a bad one is a one-line error)."""
    known = (BENCH, *VARIANTS)
    names = [t.strip() for t in text.split(",") if t.strip()]
    for n in names:
        if n not in known:
            raise argparse.ArgumentTypeError(f"unknown rig '{n}'; expected some of {', '.join(known)}")
    if not names:
        raise argparse.ArgumentTypeError(f"expected some of {', '.join(known)}")
    return names
