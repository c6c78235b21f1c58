"""Scenario files (TOML, read with :mod:`tomllib`): what to run, with every input checked.

A scenario names a model (``models/<name>/layout.toml``) and may override any of its parameters
under ``[params]``; the run, the controller, the load, the clutch model, the shifts and the
comparison window have their own tables. See docs/scenarios.md for the full format. Every error names
the file, the field and what was expected, with a near miss suggested for unknown keys.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np

from twin.errors import TwinInputError, near_miss
from twin.io.config import NUMBER, check_keys, read_toml
from twin.io.drive_table import check_shaft_timestep, check_sync, parse_drive
from twin.io.layout_vehicle import VEHICLE_TABLE, read_vehicle
from twin.io.layouts import load_layout
from twin.io.operating_point import layout_operating_point, operating_value
from twin.io.shift_table import SHIFT_SCHEMA, parse_shift_extras
from twin.model.controller import Controller
from twin.model.layout import Layout, resolve_params
from twin.model.mjcf import Numerics
from twin.sim.control import period_steps
from twin.sim.spec import CLUTCH_MODELS, STARTS, FrictionCurve, RunSpec, ShiftCommand
from twin.units import rad_s_from_rpm

if TYPE_CHECKING:
    from twin.io.paper_table import PaperOptions
    from twin.io.recording import Recording

SCENARIOS_DIR = Path(__file__).resolve().parent.parent.parent / "scenarios"

# A lock needs about 20 of its time constants to settle to 1e-6 of a jump (critically damped:
# (1 + x) e^-x < 1e-6 at x = 17); the comparison window must hold that many.
SETTLE_TIMECONSTS = 20.0
MAX_TIMESTEP_S = 1e-3   # the PI loop's fastest closed-loop pole (~40 rad/s) needs far less; this
                        # bound keeps the lock and mesh time constants (multiples of dt) short

# Admissible operating points. A set speed beyond the fastest EV traction motors (about 20,000 rpm)
# is a unit error; so is a load more than twice what the drive can hold through the train's largest
# ratio (its torque limit times that ratio), e.g. N cm written for N m.
MAX_SET_SPEED_RPM = 30_000.0
LOAD_MARGIN = 2.0

MAX_DELAY_SAMPLES = 100   # a computation delay of more samples is no speed loop
MAX_STEPS = 10_000_000   # 1000 s at 0.1 ms; the run keeps every step's velocities and forces
BYTES_PER_STEP = 400

# The schema: table -> key -> (type, description of what is expected)
_SCHEMA: dict[str, dict[str, tuple[Any, str]]] = {
    "": {"name": (str, "a scenario name"), "description": (str, "a description"),
         "model": (str, "a model name under models/")},
    "run": {"duration_s": (NUMBER, "a duration in s > 0"), "timestep_s": (NUMBER, "a timestep in s > 0"),
            "initial_gear": (str, "a gear of the model"), "start": (str, f"one of {STARTS}"),
            "output_rate_hz": (NUMBER, "a trace sample rate in Hz > 0"),
            "preroll_s": (NUMBER, "a settling time in s >= 0 simulated before t = 0")},
    "controller": {"set_speed_rpm": (NUMBER, "the input set speed in rpm"), "kp": (NUMBER, "a gain in N m s/rad"),
                   "ki": (NUMBER, "a gain in N m/rad"), "kd": (NUMBER, "0 (the controller is PI)"),
                   "torque_limit_Nm": (NUMBER, "a torque limit in N m > 0"),
                   "min_torque_Nm": (NUMBER, "the least drive torque in N m, below torque_limit_Nm (negative brakes)"),
                   "sample_rate_hz": (NUMBER, "the sampled controller's rate in Hz > 0 (absent: continuous)"),
                   "delay_samples": (int, "a computation delay in whole samples >= 0")},
    "load": {"torque_Nm": (NUMBER, "the load torque in N m (positive brakes the output)")},
    "clutch": {"model": (str, f"one of {CLUTCH_MODELS}"),
               "static_ratio": (NUMBER, "the static over the kinetic capacity of a friction clutch, >= 1"),
               "friction_rise": (NUMBER, "a friction clutch's slipping torque rise towards lock, a fraction > -1"),
               "friction_rise_speed_rad_s": (NUMBER, "the slip speed in rad/s > 0 over which the rise falls by 1/e")},
    "comparison": {"settle_window_s": (NUMBER, "a window in s > 0")},
    "shifts": SHIFT_SCHEMA,
}
_TABLES = {"run", "controller", "load", "clutch", "comparison", "params", "shifts", "effects", "paper", "drive",
           VEHICLE_TABLE}


@dataclass(frozen=True)
class Scenario:
    path: Path
    name: str
    description: str
    layout: Layout
    spec: RunSpec
    output_rate_hz: float
    overrides: Mapping[str, float]
    comparison_window_s: float = 0.01   # [comparison] settle_window_s: jumps are compared this long after the locks
    effects: tuple = ()          # EffectInstance, already applied to spec (output-only ones to measure)
    paper: "PaperOptions | None" = None   # the [paper] table (twin.paper): the paper's two-phase method


def max_load_torque_Nm(spec: RunSpec) -> float:
    """The largest admissible load of a run: LOAD_MARGIN x the drive's torque limit x the train's
    largest gear ratio (a gear with no single ratio, neutral or a tie-up, is passed over)."""
    from twin.model.reduced import build_reduced

    red = build_reduced(spec.layout, spec.params)
    ratios = []
    for g in spec.layout.gears:
        try:
            ratios.append(abs(red.gear_ratio(g)))
        except ValueError:
            continue
    return LOAD_MARGIN * spec.controller.torque_limit_Nm * max(ratios, default=1.0)


def sampled_controller(controller: Controller, table: dict, where: str, timestep_s: float,
                       fields: tuple[str, str] = ("controller.sample_rate_hz", "controller.delay_samples")) -> Controller:
    """``controller`` with the sampled PI of ``table`` (``sample_rate_hz``, ``delay_samples``), if it
    names one: a rate whose period is a whole number of timesteps, a delay of whole samples >= 0."""
    if "sample_rate_hz" not in table:
        if "delay_samples" in table:
            raise TwinInputError(where, fields[1], f"expected it only with {fields[0]} (a continuous PI has no samples)")
        return controller
    rate, delay = table["sample_rate_hz"], table.get("delay_samples", 0)
    try:
        rate = float(rate)
    except (TypeError, ValueError, OverflowError):
        raise TwinInputError(where, fields[0], f"expected a rate in Hz > 0, got {rate!r}") from None
    if not (math.isfinite(rate) and rate > 0):
        raise TwinInputError(where, fields[0], f"expected a rate in Hz > 0, got {rate!r}")
    if isinstance(delay, bool) or not isinstance(delay, int) or not 0 <= delay <= MAX_DELAY_SAMPLES:
        raise TwinInputError(where, fields[1], f"expected a whole number of samples, 0 to {MAX_DELAY_SAMPLES}, "
                             f"got {delay!r}")
    controller = replace(controller, sample_rate_hz=rate, delay_samples=delay)
    try:
        period_steps(controller, timestep_s)
    except ValueError as exc:
        raise TwinInputError(where, fields[0], str(exc).split(": ", 1)[1]) from None
    return controller


CONTROLLER_KEYS = {"controller_rate_hz": "sample_rate_hz", "controller_delay_samples": "delay_samples"}


def documented_controller(controller: Controller, rec: "Recording", where: str, timestep_s: float):
    """The scenario's controller, sampled as the recording documents the rig's speed loop
    (``controller_rate_hz``, ``controller_delay_samples``; absent: as the scenario says)."""
    table = {}
    for key, field in CONTROLLER_KEYS.items():
        text = rec.meta.extra.get(key)
        if text is None:
            continue
        try:
            table[field] = float(text) if field == "sample_rate_hz" else int(text)
        except ValueError:
            kind = "a rate in Hz" if field == "sample_rate_hz" else "a whole number of samples"
            raise TwinInputError(where, f"metadata {key}", f"expected {kind}, got {text!r}") from None
    return sampled_controller(controller, table, where, timestep_s,
                              ("metadata controller_rate_hz", "metadata controller_delay_samples"))


def check_operating_point(spec: RunSpec, set_speed_rpm: float, load_torque_Nm: float, where: str,
                          fields: tuple[str, str]) -> None:
    """Raise TwinInputError unless the set speed and the load are finite and admissible for the run
    (``fields`` names them for the message: the scenario's keys or a recording's metadata)."""
    if not (math.isfinite(set_speed_rpm) and abs(set_speed_rpm) <= MAX_SET_SPEED_RPM):
        raise TwinInputError(where, fields[0], f"expected a set speed in rpm within +-{MAX_SET_SPEED_RPM:g}, "
                             f"got {set_speed_rpm!r}")
    limit = max_load_torque_Nm(spec)
    if not (math.isfinite(load_torque_Nm) and abs(load_torque_Nm) <= limit):
        raise TwinInputError(where, fields[1], f"expected a load in N m within +-{limit:.4g} ({LOAD_MARGIN:g} x the "
                             f"drive's torque limit x the largest gear ratio), got {load_torque_Nm!r}")


def resolve_scenario_path(name_or_path: str | Path) -> Path:
    path = Path(name_or_path)
    if not path.exists() and not path.suffix and (SCENARIOS_DIR / f"{name_or_path}.toml").exists():
        path = SCENARIOS_DIR / f"{name_or_path}.toml"
    return path


def load_scenario(name_or_path: str | Path) -> Scenario:
    path = resolve_scenario_path(name_or_path)
    where = str(path)
    if not (path.exists() or path.is_symlink()) and not path.suffix and len(path.parts) == 1:
        names = [p.stem for p in list_scenarios()]
        raise TwinInputError(where, "file", f"no such scenario file or name{near_miss(where, names)}; expected a "
                             f".toml path or one of the scenarios in scenarios/: {', '.join(names)}")
    raw = read_toml(path, "scenario file", "a .toml path or a name in scenarios/")
    return parse_scenario(raw, where, path)


def parse_scenario(raw: Mapping[str, Any], where: str, path: Path | None = None) -> Scenario:
    top = {k: v for k, v in raw.items() if k not in _TABLES}
    for key in top:
        if key not in _SCHEMA[""]:
            known = list(_SCHEMA[""]) + sorted(_TABLES)
            raise TwinInputError(where, key, f"unknown key or table{near_miss(key, known)}; expected one of {', '.join(known)}")
    check_keys(top, _SCHEMA[""], where, "")
    tables = {}
    for t in _TABLES - {"shifts", "params", "effects", "paper", "drive", VEHICLE_TABLE}:
        value = raw.get(t, {})
        if not isinstance(value, dict):
            raise TwinInputError(where, t, f"expected a [{t}] table, got {value!r}")
        check_keys(value, _SCHEMA[t], where, f"{t}.")
        tables[t] = value
    params_raw = raw.get("params", {})
    if not isinstance(params_raw, dict):
        raise TwinInputError(where, "params", f"expected a [params] table, got {params_raw!r}")
    shifts_raw = raw.get("shifts", [])
    if not isinstance(shifts_raw, list) or not all(isinstance(s, dict) for s in shifts_raw):
        raise TwinInputError(where, "shifts", "expected an array of [[shifts]] tables")
    for i, s in enumerate(shifts_raw):
        check_keys(s, _SCHEMA["shifts"], where, f"shifts[{i}].")
        for key in ("t_s", "to"):
            if key not in s:
                raise TwinInputError(where, f"shifts[{i}].{key}", f"missing; expected {_SCHEMA['shifts'][key][1]}")

    model_name = top.get("model")
    if model_name is None:
        raise TwinInputError(where, "model", "missing; expected a model name under models/ (e.g. 'underdrive')")
    layout = load_layout(model_name)
    if VEHICLE_TABLE in raw:   # the layout's vehicle, with the scenario's values
        if layout.vehicle is None:
            raise TwinInputError(where, VEHICLE_TABLE, f"model '{layout.name}' has no [{VEHICLE_TABLE}]; expected a model "
                                 "with a vehicle on its output")
        layout = replace(layout, vehicle=read_vehicle(raw[VEHICLE_TABLE], where, base=layout.vehicle))
    params = resolve_params(layout, params_raw, where)

    run_t, ctl_t = tables["run"], tables["controller"]
    duration = float(run_t.get("duration_s", 6.0))
    h = float(run_t.get("timestep_s", 1e-4))
    rate = float(run_t.get("output_rate_hz", 1000.0))
    if not duration > 0:
        raise TwinInputError(where, "run.duration_s", f"expected a duration in s > 0, got {duration}")
    if not 0 < h <= MAX_TIMESTEP_S:
        raise TwinInputError(where, "run.timestep_s", f"expected 0 < timestep <= {MAX_TIMESTEP_S} s, got {h}")
    if not 0 < rate <= 1.0 / h:
        raise TwinInputError(where, "run.output_rate_hz", f"expected 0 < rate <= 1/timestep = {1 / h:g} Hz, got {rate}")
    gear = run_t.get("initial_gear", next(iter(layout.gears)))
    if gear not in layout.gears:
        raise TwinInputError(where, "run.initial_gear", f"unknown gear '{gear}'{near_miss(gear, layout.gears)}; "
                             f"expected one of {', '.join(layout.gears)}")
    start = run_t.get("start", "steady")
    if start not in STARTS:
        raise TwinInputError(where, "run.start", f"expected one of {STARTS}, got '{start}'")

    point = layout_operating_point(layout)   # the layout's [operating_point], if it has one
    set_speed_rpm = operating_value(ctl_t.get("set_speed_rpm"), point, "set_speed_rpm", where,
                                    "controller.set_speed_rpm", layout)
    load_torque_Nm = operating_value(tables["load"].get("torque_Nm"), point, "load_torque_Nm", where,
                                     "load.torque_Nm", layout)
    defaults = layout.controller
    kd = float(ctl_t.get("kd", defaults.kd))
    if kd != 0:
        raise TwinInputError(where, "controller.kd", f"expected 0: the twin's controller is PI (Table 3's D is "
                             f"destabilizing, see docs/paper.md, 'The controller'), got {kd}")
    controller = replace(
        defaults, kp=float(ctl_t.get("kp", defaults.kp)), ki=float(ctl_t.get("ki", defaults.ki)), kd=kd,
        torque_limit_Nm=float(ctl_t.get("torque_limit_Nm", defaults.torque_limit_Nm)),
        min_torque_Nm=float(ctl_t["min_torque_Nm"]) if "min_torque_Nm" in ctl_t else defaults.min_torque_Nm,
        set_speed_rad_s=rad_s_from_rpm(set_speed_rpm))
    if not controller.torque_limit_Nm > 0:
        raise TwinInputError(where, "controller.torque_limit_Nm", f"expected a torque limit > 0, got {controller.torque_limit_Nm}")
    if not controller.torque_range[0] < controller.torque_limit_Nm:
        raise TwinInputError(where, "controller.min_torque_Nm", f"expected a least torque below torque_limit_Nm = "
                             f"{controller.torque_limit_Nm:g} N m, got {controller.torque_range[0]:g}")
    if controller.kp < 0 or controller.ki < 0:
        raise TwinInputError(where, "controller.kp" if controller.kp < 0 else "controller.ki", "expected a gain >= 0")
    controller = sampled_controller(controller, ctl_t, where, h)
    drive = parse_drive(raw["drive"], where, controller) if "drive" in raw else None
    if start == "steady" and controller.ki == 0:
        raise TwinInputError(where, "controller.ki", "expected ki > 0 with run.start = 'steady' (the integrator holds the torque)")

    clutch_model = tables["clutch"].get("model", "ideal")
    if clutch_model not in CLUTCH_MODELS:
        raise TwinInputError(where, "clutch.model", f"expected one of {CLUTCH_MODELS}, got '{clutch_model}'")
    static_ratio = float(tables["clutch"].get("static_ratio", 1.0))
    if not static_ratio >= 1:
        raise TwinInputError(where, "clutch.static_ratio", f"expected a static over kinetic capacity >= 1, got {static_ratio:g}")

    curve = None
    if "friction_rise" in tables["clutch"] or "friction_rise_speed_rad_s" in tables["clutch"]:
        rise = float(tables["clutch"].get("friction_rise", 0.0))
        speed = float(tables["clutch"].get("friction_rise_speed_rad_s", 1.0))
        if not (math.isfinite(rise) and rise > -1):
            raise TwinInputError(where, "clutch.friction_rise", f"expected a fraction > -1 (the torque stays positive), got {rise:g}")
        if not (math.isfinite(speed) and speed > 0):
            raise TwinInputError(where, "clutch.friction_rise_speed_rad_s", f"expected a slip speed in rad/s > 0, got {speed:g}")
        if clutch_model != "friction":
            raise TwinInputError(where, "clutch.friction_rise", "expected clutch.model = 'friction' (an ideal lock has no slip)")
        curve = FrictionCurve(rise, speed) if rise != 0.0 else None

    numerics = Numerics(timestep_s=h)
    window = float(tables["comparison"].get("settle_window_s", 0.01))
    lock_tc = numerics.lock_timeconst_steps * h
    if not window > 0:
        raise TwinInputError(where, "comparison.settle_window_s", f"expected a window in s > 0, got {window}")
    if window < SETTLE_TIMECONSTS * lock_tc:
        raise TwinInputError(
            where, "run.timestep_s",
            f"timestep {h:g} s too large for the clutch locks to settle within comparison.settle_window_s = "
            f"{window:g} s (needs timestep <= {window / (SETTLE_TIMECONSTS * numerics.lock_timeconst_steps):g} s)")
    check_shaft_timestep(layout, params, h, where)

    preroll = float(run_t.get("preroll_s", 0.0))
    if preroll < 0:
        raise TwinInputError(where, "run.preroll_s", f"expected a settling time >= 0 s, got {preroll}")
    steps = (duration + preroll) / h
    if steps > MAX_STEPS:
        raise TwinInputError(where, "run.duration_s", f"expected at most {MAX_STEPS:.0e} steps of run.timestep_s "
                             f"(each step keeps about {BYTES_PER_STEP} bytes of history), got {steps:.3g}")

    shifts = []
    current = gear
    last_t = 0.0
    ordered = sorted(shifts_raw, key=lambda s: s["t_s"])
    for i, s in enumerate(ordered):
        t_s, to = float(s["t_s"]), s["to"]
        field_name = f"shifts[{shifts_raw.index(s)}]"
        if to not in layout.gears:
            raise TwinInputError(where, f"{field_name}.to", f"unknown gear '{to}'{near_miss(to, layout.gears)}; "
                                 f"expected one of {', '.join(layout.gears)}")
        if to == current:
            raise TwinInputError(where, f"{field_name}.to", f"shift to '{to}', the gear already engaged at "
                                 f"t = {t_s:g} s; expected another gear")
        if not 0 < t_s < duration - window:
            raise TwinInputError(where, f"{field_name}.t_s", f"expected a time inside the run, 0 < t_s < "
                                 f"duration_s - settle_window_s = {duration - window:g} s, got {t_s:g}")
        if shifts and t_s - last_t < window:
            raise TwinInputError(where, f"{field_name}.t_s", f"expected shifts at least settle_window_s = {window:g} s "
                                 f"apart, got {t_s - last_t:g} s after the previous one")
        span = (float(ordered[i + 1]["t_s"]) if i + 1 < len(ordered) else duration) - t_s
        profiles, intervention = parse_shift_extras(s, where, field_name, layout, params, current, clutch_model, span)
        sync = None
        if "set_speed_rpm" in s:
            sync = float(s["set_speed_rpm"])
            if not (math.isfinite(sync) and abs(sync) <= MAX_SET_SPEED_RPM):
                raise TwinInputError(where, f"{field_name}.set_speed_rpm", f"expected a set speed in rpm within "
                                     f"+-{MAX_SET_SPEED_RPM:g}, got {s['set_speed_rpm']!r}")
            sync = rad_s_from_rpm(sync)
        sync_to = check_sync(s, field_name, where, layout, params, drive is not None)
        shifts.append(ShiftCommand(t_s, to, profiles, intervention, sync, sync_to))
        current, last_t = to, t_s

    spec = RunSpec(layout=layout, params=params, duration_s=duration, numerics=numerics, initial_gear=gear,
                   controller=controller, load_torque_Nm=load_torque_Nm,
                   clutch_model=clutch_model, start=start, shifts=tuple(shifts), preroll_s=preroll,
                   static_ratio=static_ratio, friction_curve=curve, drive_profile=drive)
    check_operating_point(spec, set_speed_rpm, spec.load_torque_Nm, where,
                          ("controller.set_speed_rpm", "load.torque_Nm"))
    effects = ()
    if "effects" in raw:
        from twin.effects import apply_effects, parse_effects_table
        effects = parse_effects_table(raw["effects"], layout, where)
        spec = apply_effects(spec, effects)
    if start == "steady":
        from twin.model.reduced import build_reduced
        red = build_reduced(layout, params)
        dof = red.gear_dof(gear)
        if dof != 1:
            raise TwinInputError(where, "run.start", f"'steady' needs an initial gear with one degree of freedom; "
                                 f"'{gear}' has {dof}; expected start = 'rest'")
        T = red.complement(red.topology(gear, rigid_shafts=True))[:, 0]
        if abs(T[red.index(layout.input)]) <= 1e-9 * float(np.max(np.abs(T))):
            raise TwinInputError(where, "run.start", f"'steady' holds the input at the set speed, and '{gear}' holds "
                                 f"the input ({layout.input}) still; expected start = 'rest' or another initial gear")
    paper = None
    if "paper" in raw:
        from twin.io.paper_table import parse_paper_options
        paper = parse_paper_options(raw["paper"], where, spec)
    return Scenario(path=path or Path(where), name=str(top.get("name", Path(where).stem)),
                    description=str(top.get("description", "")), layout=layout, spec=spec,
                    output_rate_hz=rate, overrides=dict(params_raw), comparison_window_s=window,
                    effects=effects, paper=paper)


def list_scenarios() -> list[Path]:
    return sorted(SCENARIOS_DIR.glob("*.toml"))
