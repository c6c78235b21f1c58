"""The overlay of one segment of a diagnosed log: every compared speed as logged, as the nominal
twin gives it and as the fitted twin does, the residuals, the logged and the replayed torque and
the clutch actuators. Drawing only: the arrays come from :mod:`twin.diagnosis.log_outputs`."""

from __future__ import annotations

from collections.abc import Mapping

from twin.report.figure import grid_figure, mark_times, unique_legend

MODEL_STYLES = {"nominal": {"color": "tab:orange", "lw": 1.0, "ls": "--"},
                "fitted": {"color": "tab:blue", "lw": 1.3}}
LOG_STYLE = {"color": "k", "marker": ".", "ms": 2.5, "ls": "none"}


def plot_segment_overlay(arrays: Mapping, title: str):
    """``arrays``: {'t0_s', 'channels': {quantity: {'t', 'log', 'nominal', 'fitted'}} in rad/s and
    s from the segment's start, 'torque': {'t', 'logged', 'replayed'}, 'actuators': {clutch: (t,
    x)}, 'events': {label: time}}. Returns the figure: one row per compared speed (speed |
    residual), then torque | actuators."""
    chans = arrays["channels"]
    nrows = len(chans) + 1
    fig, ax = grid_figure(nrows, 2, height=2.2, width=12.0, share_columns=True)
    fig.suptitle(title, fontsize=10)
    for r, (q, c) in enumerate(chans.items()):
        a, b = ax[r][0], ax[r][1]
        a.plot(c["t"], c["log"], label="log", **LOG_STYLE)
        for m, style in MODEL_STYLES.items():
            if c.get(m) is not None:
                a.plot(c["t"], c[m], label=f"{m} twin", **style)
                b.plot(c["t"], c["log"] - c[m], label=f"log - {m} twin", **style)
        a.set_ylabel(f"{q} (rad/s)", fontsize=8)
        b.set_ylabel("residual (rad/s)", fontsize=8)
        b.axhline(0.0, color="0.6", lw=0.6)
    tq = arrays["torque"]
    ax[-1][0].plot(tq["t"], tq["logged"], color="0.5", lw=1.0, label="logged (ECU estimate)")
    if tq.get("replayed") is not None:
        ax[-1][0].plot(tq["t"], tq["replayed"], color="tab:blue", lw=1.2, label="replayed (fitted gain, offset)")
    ax[-1][0].set_ylabel("drive torque (N m)", fontsize=8)
    for clutch, (t, x) in arrays["actuators"].items():
        ax[-1][1].plot(t, x, lw=1.0, label=clutch)
    ax[-1][1].set_ylabel("actuator", fontsize=8)
    for row in ax:
        for a in row:
            mark_times(a, list(arrays.get("events", {}).values()), label="shift (log events)", gid="shift_event",
                       color="0.35", ls="--", lw=0.8)
            a.tick_params(labelsize=7)
    for a in ax[-1]:
        a.set_xlabel("time from the segment's start (s)", fontsize=8)
    for r in range(nrows):
        unique_legend(ax[r][0], fontsize=6, loc="best")
    unique_legend(ax[0][1], fontsize=6, loc="best")
    unique_legend(ax[-1][1], fontsize=6, loc="best")
    return fig
