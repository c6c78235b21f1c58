"""Drawing helpers shared by the run, diagnosis and paper figures.

Figures are made with :class:`matplotlib.figure.Figure` directly, never through pyplot: making
one needs no backend and leaves the caller's backend as it is; ``Figure.savefig`` renders a PNG
with Agg. Markers carry a ``gid`` ("shift_command", "lock", "set_speed", ...) so that a test can
find them without depending on legend labels.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.transforms import blended_transform_factory

SHIFT_STYLE = {"color": "0.35", "ls": "--", "lw": 0.9}
LOCK_STYLE = {"color": "darkgreen", "ls": ":", "lw": 1.5}
SET_SPEED_STYLE = {"color": "k", "ls": "-.", "lw": 0.9}


def new_figure(nrows: int = 1, height: float = 3.2, width: float = 8.0):
    """A figure of ``nrows`` stacked axes: (figure, list of axes)."""
    fig = Figure(figsize=(width, height * nrows), layout="constrained")
    axes = [fig.add_subplot(nrows, 1, i + 1) for i in range(nrows)]
    return fig, axes


def grid_figure(nrows: int, ncols: int, *, height: float = 3.0, width: float = 11.0,
                width_ratios: Sequence[float] | None = None, share_columns: bool = False):
    """A figure of ``nrows`` x ``ncols`` axes: (figure, axes[row][column]). With
    ``share_columns`` the axes of one column share their x axis."""
    fig = Figure(figsize=(width, height * nrows), layout="constrained")
    gs = fig.add_gridspec(nrows, ncols, width_ratios=width_ratios)
    axes: list[list] = [[None] * ncols for _ in range(nrows)]
    for c in range(ncols):
        for r in range(nrows):
            share = axes[0][c] if (share_columns and r > 0) else None
            axes[r][c] = fig.add_subplot(gs[r, c], sharex=share)
    return fig, axes


def mark_times(ax, times: Iterable[float], *, label: str | None, gid: str, **style) -> None:
    """Vertical lines at ``times``; the first carries ``label`` for the legend."""
    for i, t in enumerate(times):
        line = ax.axvline(t, label=label if i == 0 else None, **style)
        line.set_gid(gid)


def mark_shifts(ax, shift_times: Iterable[float], label: str = "shift command") -> None:
    mark_times(ax, shift_times, label=label, gid="shift_command", **SHIFT_STYLE)


def label_segments(ax, segments: Sequence[tuple[float, float, str]], fontsize: float = 8,
                   headroom: float = 0.12) -> None:
    """A text at the top of the axes over the middle of each (start, end, text) segment; the y
    range grows by ``headroom`` (a fraction) at the top to leave the texts room over the data."""
    lo, hi = ax.get_ylim()
    ax.set_ylim(lo, hi + headroom * (hi - lo))
    tr = blended_transform_factory(ax.transData, ax.transAxes)
    for t0, t1, text in segments:
        txt = ax.text(0.5 * (t0 + t1), 0.97, text, transform=tr, ha="center", va="top", fontsize=fontsize,
                      bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "0.7", "alpha": 0.85})
        txt.set_gid("gear_label")


def zoom_y(ax, t0: float, t1: float, pad: float = 0.08) -> None:
    """Show x in [t0, t1] with the y range of the data lines inside it (markers left out)."""
    ax.set_xlim(t0, t1)
    lo, hi = np.inf, -np.inf
    for line in ax.get_lines():
        x = np.asarray(line.get_xdata(), dtype=float)
        y = np.asarray(line.get_ydata(), dtype=float)
        if len(x) <= 2:   # axvline, axhline: not data
            continue
        sel = (x >= t0) & (x <= t1) & np.isfinite(y)
        if sel.sum() > 0:
            lo, hi = min(lo, y[sel].min()), max(hi, y[sel].max())
    for line in ax.get_lines():   # horizontal markers inside the range stay in view
        y = np.asarray(line.get_ydata(), dtype=float)
        if len(y) == 2 and y[0] == y[1] and np.isfinite(lo) and lo - 0.5 * (hi - lo) <= y[0] <= hi + 0.5 * (hi - lo):
            lo, hi = min(lo, y[0]), max(hi, y[0])
    if np.isfinite(lo) and np.isfinite(hi):
        p = pad * (hi - lo) if hi > lo else max(abs(hi), 1.0) * 0.05
        ax.set_ylim(lo - p, hi + p)


def unique_legend(ax, *, source=None, outside: bool = False, **kw):
    """A legend on ``ax`` of the lines of ``source`` (default ``ax``), each label once (lines drawn
    in pieces share one label); ``outside`` puts it to the right of ``ax``."""
    handles, labels = (source or ax).get_legend_handles_labels()
    seen: dict[str, object] = {}
    for h, lab in zip(handles, labels):
        seen.setdefault(lab, h)
    if not seen:
        return None
    if outside:
        kw = {"loc": "upper left", "bbox_to_anchor": (1.02, 1.0), "borderaxespad": 0.0, **kw}
    return ax.legend(list(seen.values()), list(seen), **kw)
