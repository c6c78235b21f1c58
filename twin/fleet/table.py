"""A batch's results table: one row per task, written as Parquet (through pyarrow) and as CSV
beside it, the same columns in both.

The leading columns are the command's own (given in order); the rest follow in the order the rows
(in the tasks' order) first give them, and ``wall_time_s`` last, so that the table is the same
whatever order the tasks finished in. Each column has one type:
float64 where any value is a float, int64, bool or string; a missing value is a null (an empty
cell in the CSV)."""

from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

from twin.io.outputs import write_parquet, write_table_csv

TIMING_COLUMNS = ("wall_time_s",)   # how long a task took: the one column that depends on the machine


def column_type(values: Sequence) -> str:
    present = [v for v in values if v is not None]
    if present and all(isinstance(v, bool) for v in present):
        return "bool"
    if present and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
        return "int64" if all(isinstance(v, int) for v in present) else "float64"
    return "string" if present else "float64"


def columns_of(rows: Sequence[Mapping], lead: Sequence[str]) -> tuple[dict[str, list], dict[str, str]]:
    """(column -> values, column -> type) of ``rows``: ``lead`` first, then the others as they
    first appear, the timing columns last."""
    names = list(dict.fromkeys([*lead, *(k for r in rows for k in r if k not in TIMING_COLUMNS)]))
    names += [c for c in TIMING_COLUMNS if any(c in r for r in rows)]
    cols: dict[str, list] = {}
    types: dict[str, str] = {}
    for c in names:
        raw = [r.get(c) for r in rows]
        kind = column_type(raw)
        if kind == "float64":
            cols[c] = [None if v is None else float(v) for v in raw]
        elif kind == "string":
            cols[c] = [None if v is None else str(v) for v in raw]
        else:
            cols[c] = raw
        types[c] = kind
    return cols, types


def write_results(folder, rows: Sequence[Mapping], lead: Sequence[str], stem: str = "results") -> tuple[str, str]:
    """``<stem>.parquet`` and ``<stem>.csv`` in ``folder``; returns their names."""
    cols, types = columns_of(rows, lead)
    folder = Path(folder)
    write_parquet(folder / f"{stem}.parquet", cols, types)
    write_table_csv(folder / f"{stem}.csv", cols, types)
    return f"{stem}.parquet", f"{stem}.csv"
