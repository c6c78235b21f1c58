"""The analytic velocity jump beside MuJoCo's, and the analytic holding torque beside the lock's.

For each shift the window runs from the step the clutches switch (v-) to ``settle_window_s``
after the last on-coming lock closed (v+): by then MuJoCo's soft lock has settled (a critically
damped constraint of time constant tc leaves (1 + x) e^-x of its error after x = window / tc; the
default window is 20 lock time constants, 1e-7). The analytic side takes the same v- and the
impulse of the applied torques over the same window, summed from the run's own torque history,
and applies the general impulse-momentum relation of :mod:`twin.reduced` in the new topology.
Torques of the on-coming clutch act on a coordinate the new topology holds fixed, so they drop
out of T^T iota; the analytic jump needs only the drive, the load and the bearing damping.
"""

from __future__ import annotations

from dataclasses import dataclass

from twin.model.reduced import member_speeds
from twin.sim.spec import RunResult
from twin.units import rpm_from_rad_s


@dataclass(frozen=True)
class JumpComparison:
    t_s: float
    from_gear: str
    to_gear: str
    window_s: tuple[float, float]       # (t-, t+) of the comparison
    lock_time_s: dict[str, float]       # when each on-coming lock closed
    v_minus_rpm: dict[str, float]
    analytic_rpm: dict[str, float]      # jump, member -> rpm
    mujoco_rpm: dict[str, float]
    abs_error_rpm: dict[str, float]
    rel_error: dict[str, float]         # |error| / magnitude of the jump (largest member jump)
    max_rel_error: float
    impulse_Nms: dict[str, float]       # impulse of the applied torques on each member
    truncated: bool

    def to_json(self) -> dict:
        return {
            "t_s": self.t_s, "from": self.from_gear, "to": self.to_gear,
            "window_s": list(self.window_s), "lock_time_s": self.lock_time_s,
            "speed_before_rpm": self.v_minus_rpm,
            "jump": {"analytic": self.analytic_rpm, "mujoco": self.mujoco_rpm,
                     "abs_error_rpm": self.abs_error_rpm, "rel_error": self.rel_error},
            "max_rel_error": self.max_rel_error,
            "impulse_Nms": self.impulse_Nms, "window_truncated": self.truncated,
        }


DEFAULT_WINDOW_S = 0.01   # 20 lock time constants at 0.1 ms (twin.model.mjcf.Numerics)


def comparison_window(result: RunResult, i: int, window_s: float = DEFAULT_WINDOW_S) -> tuple[int, int, bool]:
    """Steps (v-, v+) of shift ``i``'s comparison and whether the window was cut short: by the end
    of the run, by the next shift, or because an on-coming lock never closed."""
    rec = result.shifts[i]
    n_steps = len(result.motor_torque)
    start = max(rec.k_locked.values(), default=rec.k_switch)
    end_limit = result.shifts[i + 1].k_switch if i + 1 < len(result.shifts) else n_steps
    w = int(round(window_s / result.h))
    return rec.k_switch, min(start + w, end_limit), start + w > end_limit or len(rec.k_locked) < len(rec.oncoming)


def compare_shift(result: RunResult, i: int, window_s: float = DEFAULT_WINDOW_S) -> JumpComparison:
    red, h = result.reduced, result.h
    rec = result.shifts[i]
    k0, k1, truncated = comparison_window(result, i, window_s)
    v_minus, v_mj = result.qvel[k0], result.qvel[k1]
    impulse = result.f_applied[k0:k1].sum(axis=0) * h
    v_an = red.jump(red.topology(result.spec.layout.gears[rec.to_gear]), v_minus, impulse)
    before = member_speeds(red, rpm_from_rad_s(v_minus))
    d_an = {k: float(v) for k, v in member_speeds(red, rpm_from_rad_s(v_an - v_minus)).items()}
    d_mj = {k: float(v) for k, v in member_speeds(red, rpm_from_rad_s(v_mj - v_minus)).items()}
    magnitude = max(abs(x) for x in d_an.values())
    abs_err = {k: abs(d_an[k] - d_mj[k]) for k in d_an}
    rel = {k: (abs_err[k] / magnitude if magnitude > 0 else 0.0) for k in d_an}
    imp = {m: float(impulse[red.index(m)]) for m in red.layout.member_names}
    return JumpComparison(
        t_s=rec.t_s, from_gear=rec.from_gear, to_gear=rec.to_gear, window_s=(k0 * h, k1 * h),
        lock_time_s={c: k * h for c, k in rec.k_locked.items()},
        v_minus_rpm={k: float(v) for k, v in before.items()}, analytic_rpm=d_an, mujoco_rpm=d_mj,
        abs_error_rpm=abs_err, rel_error=rel, max_rel_error=max(rel.values()), impulse_Nms=imp,
        truncated=truncated)


def compare_jumps(result: RunResult, window_s: float = DEFAULT_WINDOW_S) -> list[JumpComparison]:
    """Every shift's analytic jump beside MuJoCo's, over windows of ``window_s`` after the locks."""
    return [compare_shift(result, i, window_s) for i in range(len(result.shifts))]


@dataclass(frozen=True)
class HoldingComparison:
    gear: str
    t_s: float
    clutch: str
    mujoco_Nm: float
    analytic_Nm: float
    rel_error: float

    def to_json(self) -> dict:
        return {"gear": self.gear, "t_s": self.t_s, "clutch": self.clutch, "mujoco_Nm": self.mujoco_Nm,
                "analytic_Nm": self.analytic_Nm, "rel_error": self.rel_error}


def steady_instants(result: RunResult) -> list[tuple[int, str]]:
    """The last step of every gear segment: steady gear, if the controller has settled by then."""
    out = []
    bounds = [k for k, _ in result.gear_segments[1:]] + [len(result.motor_torque)]
    for (start, gear), end in zip(result.gear_segments, bounds):
        if end - 1 > start:
            out.append((end - 1, gear))
    return out


def compare_holding(result: RunResult) -> list[HoldingComparison]:
    """MuJoCo's lock force beside the analytic holding torque (the lock multiplier of the
    constrained equations with the applied forces of the same step)."""
    red, h = result.reduced, result.h
    out = []
    for k, gear in steady_instants(result):
        topo = red.topology(result.spec.layout.gears[gear])
        if not topo.closed:
            continue
        analytic = red.holding_torque(topo, result.f_applied[k])
        for c, a in analytic.items():
            m = float(result.clutch_torque[c][k])
            out.append(HoldingComparison(gear, k * h, c, m, a, abs(m - a) / max(abs(a), 1e-12)))
    return out
