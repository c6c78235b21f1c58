"""The experiment a recording was made in: the scenario with the recording's own metadata
(set speed, load, shift times, latencies), and the channels compared."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from twin.errors import TwinInputError
from twin.io.recording import Recording, read_recording
from twin.io.scenario import Scenario
from twin.sim.spec import DriveTorque, RunSpec, ShiftCommand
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


DRIVES = ("controller", "torque")


def experiment(scenario: Scenario, recording_path: str | Path, drive: str = "controller") -> Experiment:
    """The scenario's experiment with the recording's metadata taking precedence. ``drive``:
    the scenario's controller (default; the torque is then compared as a channel), or the
    recorded input torque replayed open loop (the torque is then an input, not a channel)."""
    rec = read_recording(recording_path, min_duration_s=scenario.spec.duration_s)
    where = str(recording_path)
    spec = scenario.spec
    meta = rec.meta
    if len(meta.shift_command_s) != len(spec.shifts):
        raise TwinInputError(where, "metadata shift_command_s",
                             f"expected {len(spec.shifts)} shift time(s), as scenario {scenario.path} has, "
                             f"got {len(meta.shift_command_s)}")
    shifts = tuple(ShiftCommand(t, s.to) for t, s in zip(meta.shift_command_s, spec.shifts))
    spec = replace(spec, shifts=shifts, load_torque_Nm=meta.load_torque_Nm,
                   controller=replace(spec.controller, set_speed_rad_s=rad_s_from_rpm(meta.set_speed_rpm)))

    def latency(key):
        try:
            return float(meta.extra.get(key, 0.0))
        except ValueError:
            raise TwinInputError(where, f"metadata {key}", f"expected a latency in s, got {meta.extra[key]!r}") from None

    _check_output_units(scenario, rec, where)
    channels = tuple(c for c in CHANNELS if c in rec.channels)
    if drive == "torque":
        # the torque read at t was applied at t - latency
        spec = replace(spec, drive_torque=DriveTorque(rec.time_s - latency("torque_latency_s"), rec.input_torque_Nm))
        channels = tuple(c for c in channels if c != "input_torque_Nm")
    elif drive != "controller":
        raise TwinInputError("twin diagnose", "--drive", f"expected one of {DRIVES}, got {drive!r}")
    return Experiment(str(scenario.path), str(recording_path), spec, rec, latency("speed_latency_s"),
                      latency("torque_latency_s"), channels, drive)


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
