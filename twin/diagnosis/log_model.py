"""The twin over one segment of a log, driven by what was recorded.

**The drive.** The twin's drive replays the logged torque (:class:`twin.sim.spec.DriveTorque`, open
loop: no speed loop). A logged torque is an ECU's estimate, biased: it reads ``gain`` x true +
``offset``, so the twin's drive is (logged - offset) / gain, both fitted.

**The clutches.** Each clutch's capacity follows its logged actuator signal x through a monotone
map, capacity = min(C, slope max(0, x - kiss)), C the clutch's nominal capacity; ``kiss`` and
``slope`` are fitted. A clutch is engaged while its capacity is above zero: the changes of the
engaged set are the run's shift commands (:func:`clutch_commands`), each to the layout's gear of
that set. An on-coming clutch's command is its crossing of the kiss point, with its capacity
profile from there; an off-going clutch's command is its last moment at full capacity, with its
profile down to zero at the kiss point, where it opens. A dog locks at its crossing whatever its
slip (its slip window is opened wide): a sleeve that waits at its teeth until the slip allows goes
past its kiss point only as it locks, so the recorded crossing is the lock. An effect that delays
engagement (``engage_delay_s``, ``clutch_lag``) delays every on-coming command and profile:
the capacity follows the position that much later.

**The vehicle and the road.** The vehicle's mass is scaled by ``mass``; ``road`` is a torque at
the output (N m, braking positive) beyond the layout's road load: the grade, the wheel brake, the
errors of the rolling resistance and the drag, a head wind; it changes at ``road_rate`` (N m/s)
over the segment (a brake applied, a change of grade, the drag's change with speed).

**The start.** Each segment starts at the logged input speed (plus ``start_rad_s``, fitted: the
reading's age is known only to within its hold) in the gear of its engaged clutches, its compliant
shafts twisted for the replayed torque at the start (``RunSpec.start_torque_Nm``).

**What is compared.** The twin's drive encoder speed (:func:`twin.effects.measure`) and the speed
of each member an output-side signal reads (:mod:`twin.diagnosis.log_segments`), at every compared
sample's time less its age; the age of each signal is fitted between 0 and its
map's ``hold_s`` (its documented largest age). An effect on a measured channel adds its delay to
the quantity that is the layout's input speed (the input side) or output speed (``output_speed``,
else ``wheel_speed``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from twin.effects import EFFECTS, EffectInstance, apply_effects, check_instance
from twin.errors import TwinRunError
from twin.sim.run import run
from twin.sim.spec import CapacityProfile, DriveTorque, ShiftCommand

DOG_WINDOW_OPEN_RAD_S = 1e9     # a dog's slip window in the log's twin: it locks at its recorded crossing
FINE_STEP_S = 1e-3              # the twin's speeds are kept on this grid (or its timestep, if coarser)
MOVING_SHARE = 0.05             # a clutch moves in a segment when its actuator spans this share of its stroke
MERGE_S = 1e-6                  # clutch commands closer than this are one


LOCAL_KINDS = ("road", "road_rate", "start")   # each segment's own: no other segment can know them


@dataclass(frozen=True)
class Param:
    """A calibration parameter of the log's twin: value = f(z), z fitted with prior N(0, 1) (or none)."""

    name: str
    kind: str          # gain, offset, mass, road, kiss, slope
    clutch: str | None
    nominal: float
    scale: float
    prior: bool = True
    lo: float = -5.0   # bounds on z
    hi: float = 5.0

    def value(self, z: float) -> float:
        if self.kind == "slope":
            return self.nominal * math.exp(self.scale * z)
        return self.nominal + self.scale * z

    def z_of(self, value: float) -> float:
        if self.kind == "slope":
            return math.log(value / self.nominal) / self.scale
        return (value - self.nominal) / self.scale


# The priors (1 sigma) of the calibration, each an assumption stated in docs/vehicle_logs.md.
GAIN_SIGMA = 0.10               # an ECU's torque estimate within 10 % in gain ...
OFFSET_SIGMA_SHARE = 0.05       # ... and 5 % of the drive's torque limit in offset
MASS_SIGMA = 0.20               # the vehicle's mass (a driver, a payload) within 20 %
ROAD_SCALE_GRADE = 0.03         # the road torque's fitting scale: a 3 % grade (no prior)
KISS_SIGMA_SHARE = 0.10         # a kiss point within 10 % of the stroke of its start ...
SLOPE_SIGMA_LOG = 0.5           # ... and a slope within a factor e^0.5
KISS_START_SHARE = 0.2          # a friction clutch's kiss point starts at 20 % of its stroke
START_SLOPE_S = 0.1             # the start speed's rate of change, over the segment's first samples
START_SIGMA_MIN_RAD_S = 0.05    # the start speed within this at least (the speed's quantisation, its noise)
DWELL_ABOVE_SHARE = 0.005       # a dog's kiss point starts this share of its stroke above its dwell


def moving_clutches(sd) -> list[str]:
    out = []
    for c, (t, x, lo, hi, *_rest) in sd.actuators.items():
        m = (t >= 0) & (t <= sd.duration_s)
        if m.any() and hi > lo and (float(np.max(x[m])) - float(np.min(x[m]))) >= MOVING_SHARE * (hi - lo):
            out.append(c)
    return out


def start_map(act) -> tuple[float, float]:
    """A clutch's map to start from: (kiss, slope) from its actuator (docs/vehicle_logs.md): a dog's
    kiss point just above its dwell (its teeth), a synchroniser's full capacity at its dwell (its
    cone), a friction clutch's kiss point at KISS_START_SHARE of its stroke and full capacity at its end."""
    _, _, lo, hi, dwell, engagement, cap = act
    span = max(hi - lo, 1e-12)
    if engagement == "dog" and dwell is not None:
        kiss = dwell + DWELL_ABOVE_SHARE * span
        return kiss, cap / max(hi - kiss, 1e-9 * span)
    kiss = lo + KISS_START_SHARE * span
    full = dwell if engagement == "synchro" and dwell is not None and dwell > kiss else hi
    return kiss, cap / max(full - kiss, 1e-9 * span)


def start_sigma(sd) -> float:
    """The 1 sigma of the input speed the segment starts at: its sensor's reading, timed to within
    half its largest age, at the speed's rate of change there, and at least START_SIGMA_MIN_RAD_S."""
    _, _, t, y, hold = next(c for c in sd.channels if c[1] == "input")
    early = t <= t[0] + START_SLOPE_S if len(t) else t
    slope = float(np.polyfit(t[early], y[early], 1)[0]) if early.sum() >= 3 else 0.0
    return max(START_SIGMA_MIN_RAD_S, 0.5 * hold * abs(slope))


def calibration_params(sd, layout, base_spec, *, local_only: bool = False) -> list[Param]:
    """The segment's calibration parameters: gain, offset, mass (with a vehicle), the road torque and
    its rate, the start speed, and the kiss point (and slope, but for a dog) of every clutch that
    moves in it."""
    t_max = float(max(abs(x) for x in base_spec.controller.torque_range))
    road_scale = ROAD_SCALE_GRADE * 9.80665 * layout.vehicle.mass_kg * layout.vehicle.wheel_radius_m \
        if layout.vehicle is not None else max(1.0, 0.05 * t_max)
    road = Param("road", "road", None, 0.0, road_scale, prior=False, lo=-10.0, hi=10.0)
    rate = Param("road_rate", "road_rate", None, 0.0, road_scale / max(sd.duration_s, 0.1), prior=False, lo=-10.0,
                 hi=10.0)
    start = Param("start_rad_s", "start", None, 0.0, start_sigma(sd))
    if local_only:
        return [road, rate, start]
    ps = [Param("gain", "gain", None, 1.0, GAIN_SIGMA),
          Param("offset_Nm", "offset", None, 0.0, OFFSET_SIGMA_SHARE * t_max)]
    if layout.vehicle is not None:
        ps.append(Param("mass", "mass", None, 1.0, MASS_SIGMA, lo=-3.0, hi=3.0))
    ps += [road, rate, start]
    for c in moving_clutches(sd):
        act = sd.actuators[c]
        kiss, slope = start_map(act)
        lo, hi = act[2], act[3]
        ks = KISS_SIGMA_SHARE * (hi - lo)
        # a dog's teeth meet where its sleeve waits: its kiss point is not below its dwell (the
        # crossing of a lower one would be the sleeve's approach, long before it can lock)
        floor = 0.0 if act[5] == "dog" and act[4] is not None else (lo - kiss) / ks
        ps.append(Param(f"kiss:{c}", "kiss", c, kiss, ks, lo=floor, hi=(hi - kiss) / ks))
        if act[5] != "dog":
            ps.append(Param(f"slope:{c}", "slope", c, slope, SLOPE_SIGMA_LOG))
    return ps


def values_of(params: list[Param], z) -> dict[str, float]:
    return {p.name: p.value(float(zi)) for p, zi in zip(params, z)}


def _crossings(t, x, level):
    """Times where x goes above ``level`` (up) and falls to it or below (down), linearly interpolated."""
    above = x > level
    ups, downs = [], []
    for i in np.flatnonzero(above[1:] != above[:-1]):
        a, b = x[i], x[i + 1]
        tc = t[i] + (t[i + 1] - t[i]) * ((level - a) / (b - a) if b != a else 0.5)
        (ups if above[i + 1] else downs).append(float(tc))
    return ups, downs


def clutch_commands(sd, layout, maps: dict, *, delay_s: float = 0.0):
    """(the initial gear, the shift commands) of a segment from its actuators (module docstring).
    ``maps``: clutch -> (kiss, slope). Raises ValueError where an engaged set is no gear of the layout."""
    by_set = {frozenset(cl): g for g, cl in layout.gears.items()}
    events = []     # (time, clutch, on?, profile times, profile capacities)
    engaged0 = set()
    for c, (t, x, _lo, _hi, _dwell, _eng, cap) in sd.actuators.items():
        kiss, slope = maps[c]

        def capacity(v, kiss=kiss, slope=slope, cap=cap):
            return np.minimum(cap, slope * np.maximum(0.0, v - kiss))
        if float(np.interp(0.0, t, x)) > kiss:
            engaged0.add(c)
        ups, downs = _crossings(t, x, kiss)
        full = kiss + cap / slope
        for tu in ups:
            if tu <= 0.0 or tu >= sd.duration_s:
                continue
            ton = tu + delay_s
            nxt = [d for d in downs if d > tu]
            sel = (t > tu) & (t < (nxt[0] if nxt else np.inf))
            pt = np.concatenate([[0.0], t[sel] - tu])
            events.append((ton, c, True, pt, np.concatenate([[0.0], capacity(x[sel])])))
        for td in downs:
            if td <= 0.0 or td >= sd.duration_s:
                continue
            prev = np.flatnonzero((t < td) & (x >= full))
            tf = float(t[prev[-1]]) if prev.size and t[prev[-1]] > 0.0 and td - t[prev[-1]] < 1.0 else td
            sel = (t > tf) & (t < td)
            pt = np.concatenate([[0.0], t[sel] - tf, [td - tf]])
            pc = np.concatenate([[float(capacity(np.interp(tf, t, x)))], capacity(x[sel]), [0.0]])
            events.append((tf, c, False, pt, pc))
    gear0 = by_set.get(frozenset(engaged0))
    if gear0 is None:
        raise ValueError(f"clutches engaged at the start ({', '.join(sorted(engaged0)) or 'none'}) are no gear of "
                         f"{layout.name}")
    events.sort(key=lambda e: e[0])
    cmds, current = [], set(engaged0)
    i = 0
    while i < len(events):
        j = i
        while j < len(events) and events[j][0] - events[i][0] <= MERGE_S:
            j += 1
        group = events[i:j]
        i = j
        new = set(current)
        profiles = []
        for _, c, on, pt, pc in group:
            (new.add if on else new.discard)(c)
            profiles.append(CapacityProfile(c, tuple(map(float, pt)), tuple(map(float, pc))))
        if new == current:
            continue
        gear = by_set.get(frozenset(new))
        if gear is None:    # a set between gears (two clutches in one moment): wait for the next change
            continue
        cmds.append(ShiftCommand(t_s=float(group[0][0]), to=gear, capacity=tuple(profiles)))
        current = new
    return gear0, tuple(cmds)


def segment_spec(base_spec, sd, values: dict, effects=()):
    """The twin's run over segment ``sd`` with calibration ``values`` and ``effects``."""
    layout = base_spec.layout
    if layout.vehicle is not None:
        mass = layout.vehicle.mass_kg * values.get("mass", 1.0)
        layout = replace(layout, vehicle=replace(layout.vehicle, mass_kg=mass))
    params = base_spec.params
    dogs = {c.slip_window: DOG_WINDOW_OPEN_RAD_S for c in layout.clutches if c.engagement == "dog"}
    if dogs:
        params = params.replace(**dogs)
    maps = {}
    for c, act in sd.actuators.items():
        kiss, slope = start_map(act)
        maps[c] = (values.get(f"kiss:{c}", kiss), values.get(f"slope:{c}", slope))
    g, o = values.get("gain", 1.0), values.get("offset_Nm", 0.0)
    torque = (np.asarray(sd.torque) - o) / g
    drive = DriveTorque(np.asarray(sd.torque_t), torque)
    gear0, cmds = clutch_commands(sd, layout, maps)
    road0, rate = float(values.get("road", 0.0)), float(values.get("road_rate", 0.0))
    spec = replace(base_spec, layout=layout, params=params, duration_s=float(sd.duration_s), initial_gear=gear0,
                   start="steady", controller=replace(base_spec.controller,
                                                                  set_speed_rad_s=float(sd.start_speed_rad_s)
                                                                  + values.get("start_rad_s", 0.0)),
                   load_torque_Nm=road0, load_profile=DriveTorque(np.array([0.0, sd.duration_s]),
                                                                  np.array([road0, road0 + rate * sd.duration_s])),
                   shifts=cmds, state_events=(), drive_torque=drive,
                   drive_profile=None, preroll_s=0.0, start_torque_Nm=float(drive.at(np.array([0.0]))[0]),
                   engage_delay_s=0.0)
    out = apply_effects(spec, effects)
    if out.engage_delay_s > 0:   # the capacity follows the position that much later
        _, cmds = clutch_commands(sd, layout, maps, delay_s=out.engage_delay_s)
        out = replace(apply_effects(replace(spec, shifts=cmds), effects), engage_delay_s=0.0)
    return out


def extra_delays(effects, sd) -> dict[str, float]:
    """Each compared quantity's extra delay from effects on measured channels (module docstring)."""
    quantities = [c[0] for c in sd.channels]
    side_q = {"input_speed_rpm": next((c[0] for c in sd.channels if c[1] == "input"), None),
              "output_speed_rpm": next((q for q in ("output_speed", "wheel_speed") if q in quantities), None)}
    out: dict[str, float] = {}
    for inst in effects:
        for ch, d in EFFECTS[inst.id].channel_delays(inst.values, inst.options).items():
            if side_q.get(ch) is not None:
                out[side_q[ch]] = d
    return out


def simulate_segment(base_spec, sd, values: dict, effects=()) -> dict | None:
    """The twin's speeds (rad/s) on a fine grid over the segment: {'t', 'input' (the drive's
    encoder), and each compared member's}; None if the run faulted or the segment's clutches give no
    gear."""
    from twin.effects import measure
    from twin.units import rad_s_from_rpm

    try:
        spec = segment_spec(base_spec, sd, values, effects)
        result = run(spec)
    except (TwinRunError, ValueError):
        return None
    m = measure(result, ())
    k = max(1, int(round(FINE_STEP_S / spec.timestep_s)))
    out = {"t": np.asarray(m.t_s[::k]), "input": rad_s_from_rpm(np.asarray(m.channels["input_speed_rpm"][::k]))}
    for member in {c[1] for c in sd.channels} - {"input"}:
        out[member] = np.asarray(result.qvel[::k, result.reduced.index(member)])
    return out


def predict(sim: dict, channel, age_s: float) -> np.ndarray:
    """A compared channel's samples as the twin gives them: its side's speed ``age_s`` earlier."""
    _, side, t, _, _ = channel
    return np.interp(t - age_s, sim["t"], sim[side])


def fit_ages(sim: dict, sd, extra: dict, sigma: dict) -> tuple[dict, dict]:
    """Each channel's age in [extra, extra + hold_s] that fits best (a grid, then a golden section):
    (quantity -> age, quantity -> normalized residual)."""
    from scipy.optimize import minimize_scalar

    ages, res = {}, {}
    for ch in sd.channels:
        q, _, t, y, hold = ch
        e0 = extra.get(q, 0.0)
        if hold <= 0:
            ages[q] = e0
            res[q] = (y - predict(sim, ch, e0)) / sigma[q]
            continue

        def cost(a):
            r = y - predict(sim, ch, a)
            return float(r @ r)
        grid = np.linspace(e0, e0 + hold, 9)
        costs = [cost(a) for a in grid]
        j = int(np.argmin(costs))
        lo, hi = grid[max(j - 1, 0)], grid[min(j + 1, len(grid) - 1)]
        sol = minimize_scalar(cost, bounds=(lo, hi), method="bounded", options={"xatol": 1e-6})
        a = float(sol.x) if sol.fun < costs[j] else float(grid[j])
        ages[q] = a
        res[q] = (y - predict(sim, ch, a)) / sigma[q]
    return ages, res


def effect_instances(effect_dicts, layout) -> list[EffectInstance]:
    return [check_instance(EffectInstance(e["id"], e["values"], e["options"]), layout, "diagnosis", e["id"])
            for e in effect_dicts]


# ----- workers ------------------------------------------------------------------------------------
_W: dict = {}


def init_worker(scenario_path: str) -> None:
    from twin.io.scenario import load_scenario

    _W["spec"] = load_scenario(scenario_path).spec


def set_base(spec) -> None:
    """The base run (the scenario's) for evaluations in this process."""
    _W["spec"] = spec


def sim_task(task):
    """Worker: (SegmentData, calibration values, effects as plain dicts) -> simulate_segment's result."""
    sd, values, effect_dicts = task
    spec = _W["spec"]
    return simulate_segment(spec, sd, values, effect_instances(effect_dicts, spec.layout))
