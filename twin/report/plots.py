"""Offscreen figures of a run. Drawing only: every function takes computed data and returns a
matplotlib Figure (Agg backend), which the caller saves or a test inspects."""

from __future__ import annotations

from typing import Sequence


def new_figure(nrows: int = 1, height: float = 3.2):
    import matplotlib

    matplotlib.use("Agg", force=True)
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, height * nrows), constrained_layout=True)
    axes = [fig.add_subplot(nrows, 1, i + 1) for i in range(nrows)]
    return fig, axes


def mark_shifts(ax, shift_times: Sequence[float]) -> None:
    for i, t in enumerate(shift_times):
        ax.axvline(t, color="0.5", ls="--", lw=0.8, label="shift command" if i == 0 else None)


def plot_io_speeds(traces, shift_times: Sequence[float] = (), title: str = ""):
    fig, (a, b) = new_figure(2)
    a.plot(traces["time_s"], traces["sun_speed_rpm"], label="input (sun)")
    a.set_ylabel("input speed (rpm)")
    b.plot(traces["time_s"], traces["carrier_speed_rpm"], color="C1", label="output (carrier)")
    b.set_ylabel("output speed (rpm)")
    for ax in (a, b):
        mark_shifts(ax, shift_times)
        ax.legend(loc="best")
        ax.grid(alpha=0.3)
    b.set_xlabel("time (s)")
    a.set_title(title or "Input and output speed")
    return fig


def plot_ring_planet_speeds(traces, shift_times: Sequence[float] = ()):
    fig, (a, b) = new_figure(2)
    for name in traces.names:
        if name.startswith("ring") and name.endswith("_speed_rpm"):
            a.plot(traces["time_s"], traces[name], label=name.removesuffix("_speed_rpm"))
        if name.startswith("planet") and name.endswith("_speed_rpm"):
            b.plot(traces["time_s"], traces[name], label=name.removesuffix("_speed_rpm") + " (absolute)")
    a.set_ylabel("ring speed (rpm)")
    b.set_ylabel("planet speed (rpm)")
    for ax in (a, b):
        mark_shifts(ax, shift_times)
        ax.legend(loc="best")
        ax.grid(alpha=0.3)
    b.set_xlabel("time (s)")
    a.set_title("Ring and planet speeds")
    return fig


def plot_torques(traces, shift_times: Sequence[float] = ()):
    fig, (a, b) = new_figure(2)
    for name in traces.names:
        if name.endswith("_torque_Nm") and name.startswith("C_"):
            a.plot(traces["time_s"], traces[name], label=name.removesuffix("_torque_Nm"))
    a.set_ylabel("clutch torque (N m)")
    b.plot(traces["time_s"], traces["motor_torque_Nm"], label="drive motor (input)")
    b.plot(traces["time_s"], traces["load_torque_Nm"], label="load (output)")
    b.set_ylabel("applied torque (N m)")
    for ax in (a, b):
        mark_shifts(ax, shift_times)
        ax.legend(loc="best")
        ax.grid(alpha=0.3)
    b.set_xlabel("time (s)")
    a.set_title("Clutch and applied torques")
    return fig


def plot_speed_ratio(traces, shift_times: Sequence[float] = (), gear_ratios: dict | None = None):
    fig, (a,) = new_figure(1)
    a.plot(traces["time_s"], traces["speed_ratio"], label="input / output speed")
    for g, r in (gear_ratios or {}).items():
        a.axhline(r, color="0.7", lw=0.8)
        a.annotate(f"{g} {r:.4g}", (traces["time_s"][0], r), fontsize=8, va="bottom")
    mark_shifts(a, shift_times)
    a.set_ylabel("speed ratio")
    a.set_xlabel("time (s)")
    a.legend(loc="best")
    a.grid(alpha=0.3)
    a.set_title("Speed ratio")
    return fig


def run_figures(traces, shift_times: Sequence[float], gear_ratios: dict, title: str = "") -> dict:
    """The standard set of a run, file name -> Figure."""
    return {
        "speeds.png": plot_io_speeds(traces, shift_times, title),
        "ring_planet_speeds.png": plot_ring_planet_speeds(traces, shift_times),
        "torques.png": plot_torques(traces, shift_times),
        "speed_ratio.png": plot_speed_ratio(traces, shift_times, gear_ratios),
    }


def plot_diagnosis_overlay(arrays: dict, title: str = ""):
    """Recording, nominal twin and refitted twin over each other, one panel per channel."""
    chans = arrays["channels"]
    fig, axes = new_figure(len(chans), height=2.6)
    t = arrays["t"]
    for ax, ch in zip(axes, chans):
        ax.plot(t, arrays["recording"][ch], color="0.6", lw=0.6, label="recording")
        if arrays.get("nominal"):
            ax.plot(t, arrays["nominal"][ch], color="C0", lw=1.0, label="nominal twin")
        if arrays.get("fitted"):
            ax.plot(t, arrays["fitted"][ch], color="C3", lw=1.0, ls="--", label="refitted twin")
        ax.set_ylabel(ch)
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("time (s)")
    axes[0].set_title(title or "Recording and twin")
    return fig


def plot_diagnosis_residuals(arrays: dict, mismatch: list, title: str = ""):
    """Normalized residuals (in noise sigmas) before and after, mismatch windows shaded."""
    chans = arrays["channels"]
    fig, axes = new_figure(len(chans), height=2.6)
    t = arrays["t"]
    n = len(t)
    for i, (ax, ch) in enumerate(zip(axes, chans)):
        ax.plot(t, arrays["r_before"][i * n:(i + 1) * n], color="C0", lw=0.6, label="nominal twin")
        ax.plot(t, arrays["r_after"][i * n:(i + 1) * n], color="C3", lw=0.6, label="refitted twin")
        for k, m in enumerate(w for w in mismatch if w["channel"] == ch):
            ax.axvspan(m["t_start_s"], m["t_end_s"], color="orange", alpha=0.2,
                       label="mismatch (nominal)" if k == 0 else None)
        ax.set_ylabel(f"{ch}\nresidual (sigma)")
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("time (s)")
    axes[0].set_title(title or "Residuals before and after")
    return fig
