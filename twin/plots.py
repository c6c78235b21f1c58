"""Offscreen figures of a run. Drawing only: every function takes computed data and returns a
matplotlib Figure (Agg backend), which the caller saves or a test inspects."""

from __future__ import annotations

from typing import Sequence


def _figure(nrows: int = 1, height: float = 3.2):
    import matplotlib

    matplotlib.use("Agg", force=True)
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, height * nrows), constrained_layout=True)
    axes = [fig.add_subplot(nrows, 1, i + 1) for i in range(nrows)]
    return fig, axes


def _mark_shifts(ax, shift_times: Sequence[float]) -> None:
    for i, t in enumerate(shift_times):
        ax.axvline(t, color="0.5", ls="--", lw=0.8, label="shift command" if i == 0 else None)


def plot_io_speeds(traces, shift_times: Sequence[float] = (), title: str = ""):
    fig, (a, b) = _figure(2)
    a.plot(traces["time_s"], traces["sun_speed_rpm"], label="input (sun)")
    a.set_ylabel("input speed (rpm)")
    b.plot(traces["time_s"], traces["carrier_speed_rpm"], color="C1", label="output (carrier)")
    b.set_ylabel("output speed (rpm)")
    for ax in (a, b):
        _mark_shifts(ax, shift_times)
        ax.legend(loc="best")
        ax.grid(alpha=0.3)
    b.set_xlabel("time (s)")
    a.set_title(title or "Input and output speed")
    return fig


def plot_ring_planet_speeds(traces, shift_times: Sequence[float] = ()):
    fig, (a, b) = _figure(2)
    for name in traces.names:
        if name.startswith("ring") and name.endswith("_speed_rpm"):
            a.plot(traces["time_s"], traces[name], label=name.removesuffix("_speed_rpm"))
        if name.startswith("planet") and name.endswith("_speed_rpm"):
            b.plot(traces["time_s"], traces[name], label=name.removesuffix("_speed_rpm") + " (absolute)")
    a.set_ylabel("ring speed (rpm)")
    b.set_ylabel("planet speed (rpm)")
    for ax in (a, b):
        _mark_shifts(ax, shift_times)
        ax.legend(loc="best")
        ax.grid(alpha=0.3)
    b.set_xlabel("time (s)")
    a.set_title("Ring and planet speeds")
    return fig


def plot_torques(traces, shift_times: Sequence[float] = ()):
    fig, (a, b) = _figure(2)
    for name in traces.names:
        if name.endswith("_torque_Nm") and name.startswith("C_"):
            a.plot(traces["time_s"], traces[name], label=name.removesuffix("_torque_Nm"))
    a.set_ylabel("clutch torque (N m)")
    b.plot(traces["time_s"], traces["motor_torque_Nm"], label="drive motor (input)")
    b.plot(traces["time_s"], traces["load_torque_Nm"], label="load (output)")
    b.set_ylabel("applied torque (N m)")
    for ax in (a, b):
        _mark_shifts(ax, shift_times)
        ax.legend(loc="best")
        ax.grid(alpha=0.3)
    b.set_xlabel("time (s)")
    a.set_title("Clutch and applied torques")
    return fig


def plot_speed_ratio(traces, shift_times: Sequence[float] = (), gear_ratios: dict | None = None):
    fig, (a,) = _figure(1)
    a.plot(traces["time_s"], traces["speed_ratio"], label="input / output speed")
    for g, r in (gear_ratios or {}).items():
        a.axhline(r, color="0.7", lw=0.8)
        a.annotate(f"{g} {r:.4g}", (traces["time_s"][0], r), fontsize=8, va="bottom")
    _mark_shifts(a, shift_times)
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
