"""The exceptions the command line turns into a one-line message: bad input (exit code 2) and a
fault during a run (exit code 3)."""

from __future__ import annotations

import difflib

EXIT_INPUT = 2   # bad input: nothing was done
EXIT_RUN = 3     # a fault during a run: nothing was written


class TwinInputError(Exception):
    """Bad input: a file, a field and what was expected.

    The message is a single line, ``<where>: <field>: <what was expected>``, so that the command
    line can print it as it is.
    """

    def __init__(self, where: str, field: str, expected: str):
        self.where = str(where)
        self.field = field
        self.expected = expected
        super().__init__(_one_line(f"{self.where}: {field}: {expected}"))

    def __reduce__(self):   # picklable (worker processes): the default would call __init__(message)
        return (type(self), (self.where, self.field, self.expected))


def _one_line(text: str) -> str:
    """Line breaks of any kind (a file or key name may hold one) escaped, so the message stays one line."""
    if len(text.splitlines()) <= 1 and not text.endswith(("\n", "\r")):
        return text
    return "".join(repr(ch)[1:-1] if ch.splitlines() != [ch] or ch in "\n\r" else ch for ch in text)


class TwinRunError(Exception):
    """A fault during a run (MuJoCo warning, non-finite state): time, member and what happened."""


def closest(name: str, known) -> str | None:
    """The known name closest to ``name``, or None when none is close.

    A name is compared whole and with the start of each known name as long as itself, ignoring
    case, so that a misspelt stem finds the name with its unit suffix ('stifness' finds
    'stiffness_Nm_per_rad')."""
    name = str(name)
    best, best_score = None, 0.0
    for k in map(str, known):
        a, b = name.lower(), k.lower()
        score = difflib.SequenceMatcher(None, a, b).ratio()
        if len(b) > len(a) >= 4:
            score = max(score, difflib.SequenceMatcher(None, a, b[:len(a) + 1]).ratio() - 0.05)
        if score > best_score:
            best, best_score = k, score
    return best if best_score >= 0.6 else None


def near_miss(name: str, known) -> str:
    """A ' (did you mean X?)' suffix for an unknown name, or '' when nothing is close."""
    match = closest(name, known)
    return f" (did you mean '{match}'?)" if match is not None else ""
