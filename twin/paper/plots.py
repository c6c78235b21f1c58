"""Offscreen figures of the paper's two-phase method (paper Figs. 11, 12, 14, 15 and the
event-interval fit of Fig. 6). Drawing only: every function takes computed data (trace columns,
curves from :mod:`twin.paper`) and returns a matplotlib Figure, made without pyplot and without a
backend switch (:mod:`twin.report.figure`)."""

from __future__ import annotations

from typing import Sequence

from twin.report.figure import grid_figure, mark_shifts, new_figure, zoom_y

# The window the zoomed panels show around the event: from before t- to after it (s).
ZOOM_BEFORE_S = 0.05
ZOOM_AFTER_S = 0.6


def plot_capacity_and_ratio(traces, shift_times: Sequence[float] = (), gear_ratios: dict | None = None,
                            title: str = ""):
    """Fig. 11: (a) each clutch's torque capacity while applied, (b) the speed ratio."""
    fig, (a, b) = new_figure(2)
    for name in traces.names:
        if name.endswith("_capacity_Nm"):
            a.plot(traces["time_s"], traces[name], label=name.removesuffix("_capacity_Nm") + " capacity")
    a.set_ylabel("clutch torque capacity (N m)")
    b.plot(traces["time_s"], traces["speed_ratio"], label="input / output speed")
    for g, r in (gear_ratios or {}).items():
        b.axhline(r, color="0.7", lw=0.8)
        b.annotate(f"{g} {r:.4g}", (traces["time_s"][0], r), fontsize=8, va="bottom")
    b.set_ylabel("speed ratio")
    for ax in (a, b):
        mark_shifts(ax, shift_times)
        ax.legend(loc="best")
        ax.grid(alpha=0.3)
    b.set_xlabel("time (s)")
    a.set_title(title or "Clutch torque capacities and speed ratio (paper Fig. 11)")
    return fig


def plot_f_and_tau(traces, coords: Sequence[str], f_names: Sequence[str], tau_names: Sequence[str],
                   t_minus: float, interval_s: float):
    """Fig. 12: (a) the applied torques f, (b) tau = T^T f; whole run left, the event right with
    the event interval [t-, t- + interval] shaded."""
    fig, axes = grid_figure(2, 2)
    for col, zoom in enumerate((False, True)):
        a, b = axes[0][col], axes[1][col]
        for c, label in zip(coords, f_names):
            a.plot(traces["time_s"], traces[f"f_{c}_Nm"], label=f"f_{c} = {label}")
        for name in tau_names:
            b.plot(traces["time_s"], traces[f"{name}_Nm"], label=name)
        for ax in (a, b):
            ax.axvspan(t_minus, t_minus + interval_s, color="C3", alpha=0.2,
                       label=f"event interval {interval_s * 1000:.2f} ms")
            ax.grid(alpha=0.3)
            if zoom:
                zoom_y(ax, t_minus - ZOOM_BEFORE_S, t_minus + ZOOM_AFTER_S)
        a.set_ylabel("applied torque f (N m)")
        b.set_ylabel("tau = T^T f (N m)")
        b.set_xlabel("time (s)")
        a.set_title("Applied torques f and tau (paper Fig. 12)" + (", around the event" if zoom else ""))
    axes[0][1].legend(loc="best", fontsize=8)
    axes[1][1].legend(loc="best", fontsize=8)
    return fig


def plot_interval_fit(curve: dict, fits: Sequence[tuple[str, float, float | None]], paper_interval_s: float):
    """The Fig. 6 iteration's function: each member's Eq. (11) jump against the event interval,
    the target(s) and the fitted interval(s), and the paper's interval."""
    fig, (a,) = new_figure(1, height=4.0)
    t_ms = curve["interval_s"] * 1000
    for name, values in curve.items():
        if name != "interval_s":
            a.plot(t_ms, values, label=f"{name} jump (T dw)")
    colors = {name: f"C{i}" for i, name in enumerate(n for n in curve if n != "interval_s")}
    for member, target, interval in fits:
        a.axhline(target, color=colors.get(member, "0.4"), lw=0.8, ls=":", label=f"target {member} {target:g} rad/s")
        if interval is not None:
            a.plot([interval * 1000], [target], "ko")
            a.annotate(f"{interval * 1000:.3f} ms", (interval * 1000, target), textcoords="offset points",
                       xytext=(6, -12), fontsize=8)
    a.axvline(paper_interval_s * 1000, color="C3", lw=0.8, ls="--", label=f"paper {paper_interval_s * 1000:g} ms")
    a.set_xlabel("event interval t+ - t- (ms)")
    a.set_ylabel("Eq. (11) jump (rad/s)")
    a.set_title("Event-interval fit (paper Fig. 6): the jump against the interval")
    a.legend(loc="best", fontsize=8)
    a.grid(alpha=0.3)
    return fig


def plot_phases(traces, members: Sequence[str], t_shift: float, t_jump: float, title: str = ""):
    """Figs. 14-15: phase 1 (smooth) and phase 2 (with the jump) over each other, one row per
    member; whole run left, the shift and the jump right."""
    fig, axes = grid_figure(len(members), 2, height=2.6)
    for r, m in enumerate(members):
        for col, zoom in enumerate((False, True)):
            ax = axes[r][col]
            ax.plot(traces["time_s"], traces[f"phase1_{m}_speed_rpm"], color="C0", lw=1.0, label="phase 1 (smooth)")
            ax.plot(traces["time_s"], traces[f"{m}_speed_rpm"], color="C3", lw=1.0, ls="--",
                    label="phase 2 (jump added)")
            mark_shifts(ax, [t_shift])
            ax.axvline(t_jump, color="C3", lw=0.8, ls=":", label="jump added")
            ax.set_ylabel(f"{m} speed (rpm)")
            ax.grid(alpha=0.3)
            if zoom:
                zoom_y(ax, t_shift - ZOOM_BEFORE_S, max(t_jump, t_shift) + ZOOM_AFTER_S)
    axes[0][1].legend(loc="best", fontsize=8)
    axes[-1][0].set_xlabel("time (s)")
    axes[-1][1].set_xlabel("time (s)")
    axes[0][0].set_title(title or "Phase 1 and phase 2 (paper Fig. 14)")
    axes[0][1].set_title("around the shift and the jump")
    return fig
