"""The experiment a recording was made in: the scenario with the recording's own metadata
(set speed, load, shift times, latencies), and the channels compared."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from twin.diagnosis.measurement import GAIN_SIGMA, Sampling, check_filter, prior_for, sampling_for
from twin.errors import TwinInputError
from twin.io.recording import Recording, parse_number, read_recording
from twin.io.scenario import Scenario, check_operating_point, documented_controller
from twin.sim.spec import DriveTorque, RunSpec
from twin.units import rad_s_from_rpm

CHANNELS = ("input_speed_rpm", "output_speed_rpm", "input_torque_Nm")


# ----- the experiment ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Experiment:
    scenario_path: str
    recording_path: str
    spec: RunSpec
    recording: Recording
    speed_latency_s: float
    torque_latency_s: float
    channels: tuple[str, ...]
    drive: str = "controller"
    sampling: dict = field(default_factory=dict)   # channel -> Sampling (documented averaging and hold)

    def sensor_priors(self) -> dict:
        """Each channel's sensor prior: what the recording documents, broad where it is silent."""
        dt = 1.0 / self.recording.meta.sample_rate_hz
        return {ch: prior_for(ch, dict(self.recording.meta.extra), dt) for ch in self.channels}

    def sensor_means(self) -> dict:
        return {ch: tuple(map(float, p.mean())) for ch, p in self.sensor_priors().items()}


DRIVES = ("controller", "torque")


def experiment(scenario: Scenario, recording_path: str | Path, drive: str = "controller") -> Experiment:
    """The scenario's experiment with the recording's metadata taking precedence. ``drive``:
    the scenario's controller (default; the torque is then compared as a channel), or the
    recorded input torque replayed open loop (the torque is then an input, not a channel)."""
    rec = read_recording(recording_path, min_duration_s=scenario.spec.duration_s)
    where = str(recording_path)
    spec = scenario.spec
    meta = rec.meta
    check_metadata(scenario, rec, where)
    shifts = tuple(replace(s, t_s=t) for t, s in zip(meta.shift_command_s, spec.shifts))
    spec = replace(spec, shifts=shifts, load_torque_Nm=meta.load_torque_Nm,
                   controller=documented_controller(
                       replace(spec.controller, set_speed_rad_s=rad_s_from_rpm(meta.set_speed_rpm)), rec, where,
                       spec.timestep_s))

    def latency(key):
        return metadata_latency(rec, key, where)

    _check_output_units(scenario, rec, where)
    check_shift_times(scenario, rec, where)
    channels = tuple(c for c in CHANNELS if c in rec.channels)
    if drive == "torque":
        # the torque read at t was applied at t - latency
        spec = replace(spec, drive_torque=DriveTorque(rec.time_s - latency("torque_latency_s"), rec.input_torque_Nm))
        channels = tuple(c for c in channels if c != "input_torque_Nm")
    elif drive != "controller":
        raise TwinInputError("twin diagnose", "--drive", f"expected one of {DRIVES}, got {drive!r}")
    dt = 1.0 / meta.sample_rate_hz
    for c in channels:
        check_filter(c, dict(meta.extra), where)
    sampling = {c: sampling_for(c, dict(meta.extra), rec.channels[c], dt, where) for c in channels}
    return Experiment(str(scenario.path), str(recording_path), spec, rec, latency("speed_latency_s"),
                      latency("torque_latency_s"), channels, drive,
                      {c: s for c, s in sampling.items() if s != Sampling()})


# The recording's first samples tell the state it starts in: their median over this long ...
START_WINDOW_S = 0.02
# ... must be the scenario's start speed (0 at rest, the set speed in steady gear) within this share
# of the set speed, or START_MIN_RPM, whichever is larger (a steady start holds the set speed to
# well under 1%; a PI from rest is far from it for the first 100 ms).
START_RTOL = 0.25
START_MIN_RPM = 5.0
# ... and a steady start the set speed within this share: the rig's speed loop holds it, so what a
# recording can show beyond is its speed sensor's gain error, here up to three sigmas of its
# prior (twin.diagnosis.measurement.GAIN_SIGMA); a wrong set speed in the header is more
STEADY_RTOL = 3 * GAIN_SIGMA
# A shift cannot show before its command: over the RATIO_LEAD_S before each commanded shift (or
# half the time since the one before, if less) the recorded speed ratio, averaged over
# RATIO_SMOOTH_S, stays within RATIO_RTOL of the gear the run is in then.
RATIO_LEAD_S = 0.2
RATIO_SMOOTH_S = 0.02
RATIO_RTOL = 0.05
# A recorded load column must average the metadata's load within this share, or this much.
LOAD_RTOL = 0.05
LOAD_MIN_NM = 0.05


def metadata_latency(rec: Recording, key: str, where: str) -> float:
    """A latency the recording documents (``speed_latency_s``, ``torque_latency_s``; 0 if absent):
    finite, >= 0 and shorter than the recording."""
    text = rec.meta.extra.get(key, "0")
    try:
        value = parse_number(text)   # not float(): it reads '0_002' as 2
    except ValueError:
        raise TwinInputError(where, f"metadata {key}", f"expected a latency in s, got {text!r}") from None
    span = float(rec.time_s[-1] - rec.time_s[0])
    if not (math.isfinite(value) and 0 <= value < span):
        raise TwinInputError(where, f"metadata {key}", f"expected a latency in s, 0 <= latency < the recording's "
                             f"{span:g} s, got {text!r}")
    return value


def check_metadata(scenario: Scenario, rec: Recording, where: str) -> None:
    """The recording's metadata checked like scenario values, against the scenario it is diagnosed
    with: as many shifts, each inside the run and at least the comparison window from the next,
    an admissible set speed and load, a time span the scenario covers, and a first state that is
    the scenario's start."""
    spec, meta = scenario.spec, rec.meta
    if len(meta.shift_command_s) != len(spec.shifts):
        raise TwinInputError(where, "metadata shift_command_s",
                             f"expected {len(spec.shifts)} shift time(s), as scenario {scenario.path} has, "
                             f"got {len(meta.shift_command_s)}"
                             + (f" ({', '.join(f'{t:g}' for t in meta.shift_command_s)} s)" if meta.shift_command_s else ""))
    window = scenario.comparison_window_s
    t0, t1 = float(rec.time_s[0]), float(rec.time_s[-1])
    if t0 >= spec.duration_s - window:
        raise TwinInputError(where, "time_s", f"the recording starts at {t0:g} s, after the scenario's run of "
                             f"{spec.duration_s:g} s; expected times from the experiment's start (t = 0 at the "
                             "start of the scenario's run)")
    last = None
    for t in meta.shift_command_s:
        if not (max(t0, 0.0) < t < min(t1, spec.duration_s) - window):
            raise TwinInputError(where, "metadata shift_command_s", f"expected shift times inside the recording and "
                                 f"the scenario's run, {max(t0, 0.0):g} < t < {min(t1, spec.duration_s) - window:g} s "
                                 f"(less the {window:g} s comparison window), got {t:g}")
        if last is not None and t - last < window:
            raise TwinInputError(where, "metadata shift_command_s", f"expected shifts at least the comparison window "
                                 f"{window:g} s apart, got {t:g} after {last:g}")
        last = t
    check_operating_point(spec, meta.set_speed_rpm, meta.load_torque_Nm, where,
                          ("metadata set_speed_rpm", "metadata load_torque_Nm"))
    dt = 1.0 / meta.sample_rate_hz
    if t1 > spec.duration_s + dt:
        raise TwinInputError(where, "time_s", f"the recording runs to {t1:g} s, beyond the scenario's "
                             f"{spec.duration_s:g} s ({scenario.path}); expected a scenario at least as long "
                             f"([run] duration_s)")
    for key in ("speed_latency_s", "torque_latency_s"):
        metadata_latency(rec, key, where)
    if "load_torque_Nm" in rec.channels:   # a measured load is not compared: it must be the metadata's
        mean = float(np.mean(rec.channels["load_torque_Nm"]))
        if abs(mean - meta.load_torque_Nm) > max(LOAD_RTOL * abs(meta.load_torque_Nm), LOAD_MIN_NM):
            raise TwinInputError(where, "metadata load_torque_Nm", f"the recording's load_torque_Nm column averages "
                                 f"{mean:.4g} N m, the metadata says {meta.load_torque_Nm:g} N m; expected the load "
                                 "the rig held (the twin applies the metadata's load; the column is not compared)")
    first = rec.input_speed_rpm[rec.time_s <= t0 + START_WINDOW_S]
    start_rpm = float(np.median(first))
    set_rpm = meta.set_speed_rpm
    expected = 0.0 if spec.start == "rest" else set_rpm
    tol = max((START_RTOL if spec.start == "rest" else STEADY_RTOL) * abs(set_rpm), START_MIN_RPM)
    if spec.start != "rest" and abs(start_rpm + set_rpm) <= tol < abs(start_rpm - set_rpm):
        raise TwinInputError(where, "metadata set_speed_rpm", f"the set speed {set_rpm:g} rpm is of the opposite sign "
                             f"to the recording's speed at its start ({start_rpm:.4g} rpm); expected a set speed "
                             "of the sign the input turns with")
    if spec.start != "rest" and abs(start_rpm - set_rpm) > tol and abs(start_rpm) > tol:
        raise TwinInputError(where, "metadata set_speed_rpm", f"the recording starts at {start_rpm:.4g} rpm and the "
                             f"scenario {scenario.path} in steady gear at the set speed, {set_rpm:g} rpm"
                             + (f", {abs(start_rpm - set_rpm) / abs(set_rpm):.1%} off (more than {STEADY_RTOL:.0%})"
                                if set_rpm else "") + "; expected the set speed the rig held")
    if abs(start_rpm - expected) > tol:
        state = "at rest" if spec.start == "rest" else f"in steady gear at the set speed {set_rpm:g} rpm"
        other = "steady" if spec.start == "rest" else "rest"
        raise TwinInputError(where, "column input_speed_rpm",
                             f"the recording starts at {start_rpm:.4g} rpm, the scenario {scenario.path} {state}; "
                             f"expected a scenario whose run starts as the recording does (run.start = '{other}')")


def check_shift_times(scenario: Scenario, rec: Recording, where: str) -> None:
    """Raise TwinInputError where the recording's speed ratio has left the gear the run is in before
    a shift is commanded (the metadata's shift times are not the recording's: a shift cannot show
    before its command). Gears without one ratio, and a standing output, are passed over."""
    from twin.model.reduced import build_reduced

    spec, meta = scenario.spec, rec.meta
    red = build_reduced(scenario.layout, spec.params)
    t, w_in, w_out = rec.time_s, rec.input_speed_rpm, rec.output_speed_rpm
    n = max(1, int(round(RATIO_SMOOTH_S * meta.sample_rate_hz)))
    kernel = np.ones(n) / n
    w_in_s, w_out_s = np.convolve(w_in, kernel, "same"), np.convolve(w_out, kernel, "same")
    gear, prev = spec.initial_gear, max(float(t[0]), 0.0)
    for t_cmd, shift in zip(meta.shift_command_s, spec.shifts):
        try:
            ratio = red.gear_ratio(gear)
        except ValueError:   # neutral, a tie-up
            ratio = None
        lead = min(RATIO_LEAD_S, 0.5 * (t_cmd - prev))
        sel = (t >= t_cmd - lead + RATIO_SMOOTH_S) & (t <= t_cmd - RATIO_SMOOTH_S)
        moving = np.abs(w_out_s[sel]) > START_MIN_RPM
        if ratio is not None and moving.sum() > n:
            seen = w_in_s[sel][moving] / w_out_s[sel][moving]
            off = np.abs(seen / ratio - 1.0)
            if np.median(off) > RATIO_RTOL:
                raise TwinInputError(where, "metadata shift_command_s",
                                     f"the recording's speed ratio is {np.median(seen):.4g} over the {lead * 1e3:.0f} ms "
                                     f"before the shift commanded at {t_cmd:g} s, not {gear}'s {ratio:.4g}: it has "
                                     "shifted before its command; expected the shift times of the recording")
        gear, prev = shift.to, t_cmd


def _check_output_units(scenario: Scenario, rec: Recording, where: str) -> None:
    """The reader checks the input speed's unit against the set speed; with the scenario's gears
    the output can be checked too: its median after start-up near set speed / ratio in rad/s,
    and not near it in rpm, means the column holds rad/s."""
    from twin.model.reduced import build_reduced
    from twin.units import RPM_PER_RAD_S

    set_rpm = rec.meta.set_speed_rpm
    if set_rpm == 0:
        return
    red = build_reduced(scenario.layout, scenario.spec.params)
    gears = {scenario.spec.initial_gear, *(s.to for s in scenario.spec.shifts)}
    expected = []
    for g in gears:
        try:
            expected.append(set_rpm / red.gear_ratio(g))
        except ValueError:   # no single ratio (neutral, tie-up)
            continue
    y = rec.output_speed_rpm
    med = float(np.median(y[len(y) // 10:]))
    as_rad = any(abs(med - e / RPM_PER_RAD_S) <= 0.05 * abs(e / RPM_PER_RAD_S) for e in expected)
    as_rpm = any(abs(med - e) <= 0.5 * abs(e) for e in expected)
    if expected and as_rad and not as_rpm:
        raise TwinInputError(where, "column output_speed_rpm",
                             f"expected rpm; its median {med:.4g} is the gear's output speed in rad/s "
                             f"({', '.join(f'{e / RPM_PER_RAD_S:.4g}' for e in expected)} rad/s)")
