"""The one exception type the command line turns into a one-line message and exit code 2."""

from __future__ import annotations

import difflib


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


def near_miss(name: str, known) -> str:
    """A ' (did you mean X?)' suffix for an unknown name, or '' when nothing is close."""
    match = difflib.get_close_matches(name, list(known), n=1, cutoff=0.6)
    return f" (did you mean '{match[0]}'?)" if match else ""
