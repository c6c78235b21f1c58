"""The figures of a batch: a fleet's verdict counts and parameter histograms, and a sweep's
trade-offs with their Pareto fronts. Drawing only (plain data in, a Figure out, made without
pyplot by twin.report.figure); the gids ("pareto_front", "median", "outlier_band", ...) let tests
find the marks."""

from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np

from twin.report.figure import grid_figure, new_figure


def plot_verdict_counts(counts: Mapping[str, int], errors: int = 0):
    """Bars: units per verdict (and with an error)."""
    labels = list(counts) + (["(error)"] if errors else [])
    values = list(counts.values()) + ([errors] if errors else [])
    fig, (ax,) = new_figure(1, height=max(2.2, 0.35 * len(labels) + 1.0), width=7.0)
    bars = ax.barh(range(len(labels)), values, color=["C0"] * len(counts) + ["C3"] * bool(errors))
    for bar in bars:
        bar.set_gid("verdict_bar")
    ax.set_yticks(range(len(labels)), labels, fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("units")
    ax.set_title("verdicts across the fleet", fontsize=9)
    return fig


def plot_histograms(title: str, params: Mapping[str, Mapping], outlier_sigma: float):
    """One histogram per parameter (``params``: name -> {"values": unit -> value, "unit",
    "median", "mad_sigma"}), its median and the band of ``outlier_sigma`` robust sigmas marked."""
    names = list(params)
    ncols = min(3, max(1, len(names)))
    nrows = math.ceil(len(names) / ncols)
    fig, axes = grid_figure(nrows, ncols, height=2.8, width=3.6 * ncols)
    for k, name in enumerate(names):
        ax = axes[k // ncols][k % ncols]
        p = params[name]
        x = np.asarray(list(p["values"].values()), dtype=float)
        ax.hist(x, bins=max(5, min(30, int(math.sqrt(len(x))) * 2)), color="C0", alpha=0.8)
        med, s = p["median"], p["mad_sigma"]
        ax.axvline(med, color="k", lw=1.2, label="median").set_gid("median")
        if s > 0:
            for side in (-1, 1):
                ax.axvline(med + side * outlier_sigma * s, color="C3", ls="--", lw=1.0,
                           label=f"median +- {outlier_sigma:g} robust sigma" if side < 0 else None).set_gid("outlier_band")
        unit = p.get("unit")
        ax.set_xlabel(f"{name}" + (f" ({unit})" if unit and unit != "1" else ""), fontsize=8)
        ax.set_ylabel("units", fontsize=8)
        ax.tick_params(labelsize=7)
        if k == 0:
            ax.legend(fontsize=7)
    for k in range(len(names), nrows * ncols):
        axes[k // ncols][k % ncols].set_visible(False)
    fig.suptitle(title, fontsize=9)
    return fig


def plot_tradeoff(panels: Sequence[Mapping], xlabel: str, ylabel: str, color_label: str | None = None):
    """A scatter per panel (``panels``: dicts of ``title``, ``x``, ``y``, ``color`` (or None) and
    ``front``, indices of its Pareto front), the front drawn as a line through its points."""
    fig, axes = grid_figure(len(panels), 1, height=3.4, width=6.5)
    for ax_row, p in zip(axes, panels):
        ax = ax_row[0]
        x = np.asarray([np.nan if v is None else v for v in p["x"]], dtype=float)
        y = np.asarray([np.nan if v is None else v for v in p["y"]], dtype=float)
        c = p.get("color")
        c = None if c is None else np.asarray([np.nan if v is None else v for v in c], dtype=float)
        sc = ax.scatter(x, y, c=c if c is not None else "C0", cmap="viridis" if c is not None else None, s=22,
                        alpha=0.85, label="runs")
        sc.set_gid("runs")
        if c is not None and color_label:
            fig.colorbar(sc, ax=ax, label=color_label)
        f = list(p["front"])
        if f:
            (line,) = ax.plot(x[f], y[f], "o-", mfc="none", mec="C3", color="C3", ms=9, lw=1.2,
                              label=f"Pareto front ({len(f)} runs)")
            line.set_gid("pareto_front")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_title(p["title"], fontsize=9)
        ax.legend(fontsize=8)
    return fig
