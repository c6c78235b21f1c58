"""Turn a run into its outputs: the trace table, the summary, the side-by-side jump table.

Computation only; files are written by :mod:`twin.io.outputs` and figures drawn by
:mod:`twin.report.plots`, from the traces and a :class:`RunPlotSpec`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from twin.analysis.compare import JumpComparison, compare_holding, compare_jumps
from twin.analysis.shift_quality import shift_qualities
from twin.io.scenario import Scenario
from twin.model.reduced import build_reduced, member_speeds
from twin.sim.spec import RunResult
from twin.units import RPM_PER_RAD_S, rpm_from_rad_s

# Below this output speed the speed ratio is undefined and left as NaN.
RATIO_MIN_OUTPUT_RAD_S = 1e-2


@dataclass(frozen=True)
class Traces:
    """Columns sampled at the scenario's output rate; names carry their units."""

    columns: dict[str, np.ndarray]

    @property
    def names(self) -> list[str]:
        return list(self.columns)

    def __getitem__(self, key: str) -> np.ndarray:
        return self.columns[key]


def traces(result: RunResult, rate_hz: float) -> Traces:
    stride = max(1, int(round(1.0 / (rate_hz * result.h))))
    ks = np.arange(0, len(result.t), stride)
    kt = np.minimum(ks, len(result.motor_torque) - 1)   # torque of the step taken from sample k
    red = result.reduced
    cols = {"time_s": result.t[ks]}
    for name, w in member_speeds(red, result.qvel[ks]).items():
        cols[f"{name}_speed_rpm"] = rpm_from_rad_s(w)
    cols["motor_torque_Nm"] = result.motor_torque[kt]
    cols["load_torque_Nm"] = result.load_torque[kt]
    if result.road_load_torque is not None:   # the vehicle's road load, apart from the scenario's load
        cols["road_load_torque_Nm"] = result.road_load_torque[kt]
    for c, tq in result.clutch_torque.items():
        cols[f"{c}_torque_Nm"] = tq[kt]
    for name, tq in result.shaft_torque.items():
        cols[f"{name}_torque_Nm"] = tq[kt]
    vehicle = red.layout.vehicle
    if vehicle is not None:
        cols["vehicle_speed_km_h"] = 3.6 * vehicle.speed_m_s(result.qvel[ks, red.index(red.layout.output)])
    w_in = result.qvel[ks, red.index(red.layout.input)]
    w_out = result.qvel[ks, red.index(red.layout.output)]
    with np.errstate(divide="ignore", invalid="ignore"):
        cols["speed_ratio"] = np.where(np.abs(w_out) > RATIO_MIN_OUTPUT_RAD_S, w_in / w_out, np.nan)
    return Traces(cols)


def gear_ratios(scenario: Scenario) -> dict[str, float]:
    """Input over output speed of every one-degree-of-freedom gear of the model in which both
    turn (a gear that holds the output or the input, a parking lock, has no ratio: left out, as
    ``twin gears`` shows it)."""
    from twin.model.gears import gear_table

    turning = {g.name for g in gear_table(scenario.layout, scenario.spec.params).gears if g.ratio is not None}
    red = build_reduced(scenario.layout, scenario.spec.params)
    return {g: red.gear_ratio(g) for g in scenario.layout.gears if g in turning and red.gear_dof(g) == 1}


def resolved_parameters(scenario: Scenario) -> dict:
    """Every parameter the run used, SI units, keys in the paper's notation."""
    spec = scenario.spec
    p = spec.params
    out = {k: (int(v) if k == "n_planets" else v) for k, v in p.items()}
    for s in scenario.layout.pgs:   # derived: planet centre radius, as the model uses it
        out[s.r_c] = p[s.r_s] + p[s.r_p]
    c = spec.controller
    out.update({
        "tau_l": spec.load_torque_Nm,
        "controller": {"kind": "PI", "kp": c.kp, "ki": c.ki, "kd": c.kd, "torque_limit_Nm": c.torque_limit_Nm,
                       "min_torque_Nm": c.torque_range[0]},
        "drive": None if spec.drive_profile is None else {
            "t_s": [float(x) for x in spec.drive_profile.t_s], "torque_Nm": [float(x) for x in spec.drive_profile.torque_Nm]},
        "vehicle": None if scenario.layout.vehicle is None else scenario.layout.vehicle.to_json(),
        "shafts": {sh.name: {"a": sh.a, "b": sh.b, "stiffness_Nm_per_rad": p[sh.stiffness],
                             "damping_Nms_per_rad": p[sh.damping] if sh.damping else 0.0} for sh in scenario.layout.shafts},
        "set_speed_rad_s": c.set_speed_rad_s,
        "set_speed_rpm": c.set_speed_rad_s * RPM_PER_RAD_S,
        "shifts": [_shift_json(s) for s in spec.shifts],
        "initial_gear": spec.initial_gear,
        "start": spec.start,
        "duration_s": spec.duration_s,
        "timestep_s": spec.timestep_s,
        "clutch_model": spec.clutch_model,
        "static_ratio": spec.static_ratio,
        "friction_curve": None if spec.friction_curve is None else {
            "rise": spec.friction_curve.rise, "speed_rad_s": spec.friction_curve.speed_rad_s},
        "settle_window_s": scenario.comparison_window_s,
        "output_rate_hz": scenario.output_rate_hz,
        "numerics": {"mesh_timeconst_s": spec.numerics.mesh_timeconst_steps * spec.timestep_s,
                     "lock_timeconst_s": spec.numerics.lock_timeconst_steps * spec.timestep_s,
                     "integrator": "Euler (eulerdamp disabled)"},
        "model": scenario.layout.name,
    })
    return out


def _shift_json(s) -> dict:
    out = {"t_s": s.t_s, "to": s.to}
    if s.capacity:
        out["capacity"] = [{"clutch": p.clutch, "t_s": list(p.t_s), "capacity_Nm": list(p.capacity_Nm)} for p in s.capacity]
    if s.sync_to is not None:
        out["sync_to"] = s.sync_to
    if s.intervention is not None:
        iv = s.intervention
        out["torque_intervention"] = {"reduction_Nm": iv.reduction_Nm, "start_s": iv.start_s, "end_s": iv.end_s}
    return out


def summary(scenario: Scenario, result: RunResult, jumps: list[JumpComparison] | None = None) -> dict:
    jumps = compare_jumps(result, scenario.comparison_window_s) if jumps is None else jumps
    final = member_speeds(result.reduced, rpm_from_rad_s(result.qvel[-1]))
    return {
        "scenario": scenario.name,
        "description": scenario.description,
        "model": scenario.layout.name,
        "clutch_model": result.spec.clutch_model,
        "gear_ratios": gear_ratios(scenario),
        "shifts": [j.to_json() for j in jumps],
        "shift_quality": [q.to_json() for q in shift_qualities(result)],
        "holding_torque": [h.to_json() for h in compare_holding(result)],
        "clutch_events": result.clutch_events,
        "energy_check": result.energy_check,
        "warnings": list(result.warnings),
        "final_speeds_rpm": {k: float(v) for k, v in final.items()},
        "parameters": resolved_parameters(scenario),
    }


JUMP_COLUMNS = ("member", "speed before (rpm)", "analytic jump (rpm)", "MuJoCo jump (rpm)", "speed after (rpm)",
                "abs err (rpm)", "rel err")


def jump_table(jumps: list[JumpComparison]) -> str:
    """The side-by-side table `twin jump` prints: per shift a header and one row per member."""
    lines = []
    widths = [max(10, len(c)) for c in JUMP_COLUMNS]
    for j in jumps:
        t0, t1 = j.window_s
        locks = ", ".join(f"{c} closed at {t:.4f} s" for c, t in j.lock_time_s.items()) or "no lock closed"
        lines.append(f"shift {j.from_gear} -> {j.to_gear} at t = {j.t_s:g} s ({locks}); "
                     f"window {t0:.4f} .. {t1:.4f} s{' (TRUNCATED)' if j.truncated else ''}")
        lines.append("  jumps are speed changes over the window; speed after = speed before + MuJoCo jump; "
                     "rel err = abs err / largest member jump")
        lines.append("  " + "  ".join(f"{c:<{w}}" if i == 0 else f"{c:>{w}}"
                                      for i, (c, w) in enumerate(zip(JUMP_COLUMNS, widths))))
        for m in j.analytic_rpm:
            before, mj = j.v_minus_rpm[m], j.mujoco_rpm[m]
            cells = [f"{before:.4f}", f"{j.analytic_rpm[m]:.4f}", f"{mj:.4f}", f"{before + mj:.4f}",
                     f"{j.abs_error_rpm[m]:.2e}", f"{j.rel_error[m]:.2e}"]
            lines.append("  " + f"{m:<{widths[0]}}" + "".join(f"  {c:>{w}}" for c, w in zip(cells, widths[1:])))
        lines.append(f"  max relative error {j.max_rel_error:.2e} (of the largest member jump)")
    return "\n".join(lines) if lines else "no shifts in this scenario"


# ----- what the run figures draw beside the traces ------------------------------------------------
LOCKED, SLIPPING, RELEASED = "locked", "slipping", "released"


@dataclass(frozen=True)
class ShiftMarks:
    """One shift as the summary records it: the command, the gears, when each on-coming lock closed."""

    t_s: float
    from_gear: str
    to_gear: str
    oncoming: tuple[str, ...]
    offgoing: tuple[str, ...]
    lock_time_s: Mapping[str, float]

    @property
    def all_locked(self) -> bool:
        return all(c in self.lock_time_s for c in self.oncoming)

    @property
    def last_lock_s(self) -> float | None:
        """When the last on-coming lock closed (None if one never did or none was to close)."""
        if not self.oncoming or not self.all_locked:
            return None
        return max(self.lock_time_s[c] for c in self.oncoming)


@dataclass(frozen=True)
class RunPlotSpec:
    """What the run figures draw besides the trace columns: the layout's input, output, members,
    planets, clutches (with their capacities) and gears, the shift records of the summary, the
    set speed and the load as the scenario writes it (positive brakes the output)."""

    input: str
    output: str
    members: tuple[str, ...]
    planets: tuple[str, ...]
    capacity_Nm: Mapping[str, float]            # clutch -> torque capacity
    gears: Mapping[str, tuple[str, ...]]        # gear -> the clutches closed in it
    gear_ratios: Mapping[str, float]            # one-degree-of-freedom gears: input / output speed
    initial_gear: str
    shifts: tuple[ShiftMarks, ...]
    duration_s: float
    set_speed_rpm: float | None                 # None when the drive replays a torque
    load_torque_Nm: float                       # the scenario's sign: positive brakes the output
    engage_delay_s: float = 0.0
    # clutch -> (time, state) of the changes a shift does not command: break-aways, locks, one-way
    # freewheeling, an off-going lock opening on its ramp (from summary.json's clutch_events)
    clutch_changes: Mapping[str, tuple[tuple[float, str], ...]] = field(default_factory=dict)

    @property
    def clutches(self) -> tuple[str, ...]:
        return tuple(self.capacity_Nm)

    def gear_segments(self) -> list[tuple[float, float, str]]:
        """(start, end, gear) of every stretch between shift commands."""
        starts = [(0.0, self.initial_gear)] + [(s.t_s, s.to_gear) for s in self.shifts]
        ends = [t for t, _ in starts[1:]] + [self.duration_s]
        return [(t0, t1, g) for (t0, g), t1 in zip(starts, ends)]

    def clutch_state(self, clutch: str, t: np.ndarray) -> np.ndarray:
        """LOCKED, SLIPPING or RELEASED at each time of ``t``, from the gears and the shift records:
        a clutch of the initial gear is locked from the start; an on-coming clutch slips from its
        engagement to its lock time (an ideal lock closes at once); an off-going one is released."""
        events = [(0.0, LOCKED if clutch in self.gears[self.initial_gear] else RELEASED)]
        for s in self.shifts:
            if clutch in s.offgoing:
                events.append((s.t_s, RELEASED))
            elif clutch in s.oncoming:
                engage = s.t_s + self.engage_delay_s
                lock = s.lock_time_s.get(clutch)
                if lock is None or lock > engage:
                    events.append((engage, SLIPPING))
                if lock is not None:
                    events.append((lock, LOCKED))
        events += list(self.clutch_changes.get(clutch, ()))
        t = np.asarray(t, dtype=float)
        state = np.full(t.shape, RELEASED, dtype=object)
        tol = 1e-9 * max(1.0, self.duration_s)
        for t_ev, st in sorted(events, key=lambda e: e[0]):   # stable: a change after the command at its time
            state[t >= t_ev - tol] = st
        return state


def run_plot_spec(scenario: Scenario, summ: Mapping) -> RunPlotSpec:
    """The plot spec of a run: the layout and conditions from the scenario, the shifts (command,
    lock times) as ``summary(...)`` recorded them in ``summ["shifts"]``."""
    layout, spec = scenario.layout, scenario.spec
    gears = {g: tuple(cs) for g, cs in layout.gears.items()}
    shifts = []
    for s in summ["shifts"]:
        before, after = set(gears[s["from"]]), set(gears[s["to"]])
        shifts.append(ShiftMarks(t_s=float(s["t_s"]), from_gear=s["from"], to_gear=s["to"],
                                 oncoming=tuple(sorted(after - before)), offgoing=tuple(sorted(before - after)),
                                 lock_time_s={c: float(t) for c, t in s["lock_time_s"].items()}))
    return RunPlotSpec(
        input=layout.input, output=layout.output, members=layout.member_names,
        planets=tuple(p.planet for p in layout.pgs),
        capacity_Nm={c.name: float(spec.params[c.capacity]) for c in layout.clutches},
        gears=gears, gear_ratios=dict(summ.get("gear_ratios") or gear_ratios(scenario)),
        initial_gear=spec.initial_gear, shifts=tuple(shifts), duration_s=spec.duration_s,
        set_speed_rpm=None if spec.open_loop_torque is not None else spec.controller.set_speed_rad_s * RPM_PER_RAD_S,
        load_torque_Nm=spec.load_torque_Nm, engage_delay_s=spec.engage_delay_s,
        clutch_changes=clutch_changes(summ.get("clutch_events") or {}))


def clutch_changes(events: Mapping) -> dict[str, tuple[tuple[float, str], ...]]:
    """From summary.json's clutch_events: each clutch's changes of state that no shift commands."""
    out = {}
    for c, engs in events.items():
        ch = []
        for e in engs:
            ch += [(t, SLIPPING) for t in e.get("breakaway_s", [])]
            ch += [(t, SLIPPING) for t in e.get("free_times_s", [])]
            if e.get("ramp_command_s") is not None:   # an off-going clutch on its ramp: it holds, then slips
                ch.append((e["ramp_command_s"], LOCKED))
                if e.get("ramp_open_s") is not None:
                    ch.append((e["ramp_open_s"], SLIPPING))
                if e.get("release_s") is not None:
                    ch.append((e["release_s"], RELEASED))
            ch += [(t, LOCKED) for t in e.get("lock_times_s", []) if e.get("command_s") is not None or t > 0]
        out[c] = tuple(sorted(ch))
    return out
