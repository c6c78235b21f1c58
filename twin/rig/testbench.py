"""A test bench that records as a real rig would, so the diagnosis can be proven on recordings in
which the effect is concealed from it.

The "real rig" is the twin with the chosen effects, run at a finer timestep than the diagnosis
uses, with its nominal parameters perturbed within stated manufacturing tolerances, and read
through a sensor chain: encoders (quantized angle, speed from the angle difference over one
sample), a torque channel (noise, ADC step), latency, 1 kHz sampling. The recording carries no
trace of the effect; the answer (effects, perturbed parameters, the actual sensor chain, the
effect's signature against the noise) goes to a separate file.

Nothing of the inverse crime: the diagnosing twin has other parameters, a coarser timestep, no
sensor chain, and reads only the recording and the scenario.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Sequence

import numpy as np

from twin.effects import (
    EFFECTS,
    EffectInstance,
    apply_effects,
    channel_delays,
    check_instance,
    measure,
)
from twin.errors import TwinInputError
from twin.io.outputs import (
    atomic_file,
    check_output_dir,
    check_output_file,
    json_default,
    staged_dir,
)
from twin.io.recording import Recording, RecordingMeta, write_recording
from twin.io.scenario import Scenario, check_operating_point
from twin.model.mjcf import Numerics
from twin.progress import progress_of
from twin.sim.run import run
from twin.sim.spec import Ripple, RunSpec
from twin.units import RPM_PER_RAD_S


@dataclass(frozen=True)
class SensorChain:
    """The rig's sensors as documented; the actual latencies are perturbed by ``latency_jitter_s``."""

    sample_rate_hz: float = 1000.0
    encoder_counts_per_rev: int = 65536
    speed_noise_rpm: float = 0.2
    torque_noise_Nm: float = 0.01
    torque_lsb_Nm: float = 0.005
    speed_latency_s: float = 0.002
    torque_latency_s: float = 0.001
    latency_jitter_s: float = 0.0002

    def noise_sigma(self, channel: str) -> float:
        """Standard deviation of a channel's noise: quantization (uniform, and for speed the
        difference of two quantized angles) plus Gaussian noise."""
        if channel.endswith("_rpm"):
            q = 2 * math.pi / self.encoder_counts_per_rev * self.sample_rate_hz * RPM_PER_RAD_S
            return math.sqrt(2 * q**2 / 12 + self.speed_noise_rpm**2)
        return math.sqrt(self.torque_lsb_Nm**2 / 12 + self.torque_noise_Nm**2)


@dataclass(frozen=True)
class Tolerances:
    """Manufacturing tolerances of the rig against the nominal parameters (uniform, relative)."""

    inertia: float = 0.03
    planet_mass: float = 0.05
    damping: float = 0.30
    capacity: float = 0.10
    load: float = 0.01


DEFAULT_TRUTH_TIMESTEP_S = 1e-4
LEAD_S = 0.05   # the rig runs this long before its recording starts


def perturbed_spec(spec: RunSpec, rng: np.random.Generator, tol: Tolerances = Tolerances(),
                   truth_timestep_s: float = DEFAULT_TRUTH_TIMESTEP_S) -> tuple[RunSpec, dict]:
    """The rig's own spec: parameters perturbed by unit, finer timestep. Returns (spec, truth)."""
    layout = spec.layout
    changes = {}
    for name, p in layout.parameters.items():
        rel = {"kg m^2": tol.inertia, "kg": tol.planet_mass, "N m s/rad": tol.damping, "N m": tol.capacity}.get(p.unit)
        if rel:
            changes[name] = spec.params[name] * (1 + rng.uniform(-rel, rel))
    load = spec.load_torque_Nm * (1 + rng.uniform(-tol.load, tol.load))
    rig = replace(spec, params=spec.params.replace(**changes), load_torque_Nm=load,
                  numerics=Numerics(timestep_s=truth_timestep_s))
    return rig, {"params": dict(rig.params), "load_torque_Nm": load, "timestep_s": truth_timestep_s}


def _encoder_speed(t: np.ndarray, speed_rad_s: np.ndarray, h: float, t_samples: np.ndarray, latency: float,
                   counts: int) -> np.ndarray:
    """Speed from a quantized encoder angle, differenced over one sample period (rpm)."""
    angle = np.concatenate([[0.0], np.cumsum(speed_rad_s[1:]) * h])   # Euler: q_k+1 = q_k + h v_k+1
    dt = t_samples[1] - t_samples[0]
    quantum = 2 * math.pi / counts
    q_now = np.floor(np.interp(t_samples - latency, t, angle) / quantum)
    q_prev = np.floor(np.interp(t_samples - latency - dt, t, angle) / quantum)
    return (q_now - q_prev) * quantum / dt * RPM_PER_RAD_S


def sense(result, effects: Sequence[EffectInstance], chain: SensorChain, rng: np.random.Generator,
          duration_s: float, t0: float = 0.0) -> tuple[np.ndarray, dict, dict]:
    """Sample a rig run through the sensor chain from its time t0 on: (time from 0, channels,
    actual chain values)."""
    n = int(round(duration_s * chain.sample_rate_hz)) + 1
    ts = np.arange(n) / chain.sample_rate_hz + t0
    lat_speed = chain.speed_latency_s + rng.uniform(-chain.latency_jitter_s, chain.latency_jitter_s)
    lat_torque = chain.torque_latency_s + rng.uniform(-chain.latency_jitter_s, chain.latency_jitter_s)
    truth = measure(result, effects)   # includes the effects' delays of measured channels
    h = result.h
    extra_delay = channel_delays(effects)   # on the encoders' latency, before quantization
    out = {}
    for name, joint_speed in (("input_speed_rpm", result.drive_speed), ("output_speed_rpm", result.load_speed)):
        lat = lat_speed + extra_delay.get(name, 0.0)
        y = _encoder_speed(result.t, joint_speed, h, ts, lat, chain.encoder_counts_per_rev)
        out[name] = y + rng.normal(0.0, chain.speed_noise_rpm, n)
    tq = np.interp(ts - lat_torque, truth.t_s, truth.channels["input_torque_Nm"])
    tq = tq + rng.normal(0.0, chain.torque_noise_Nm, n)
    out["input_torque_Nm"] = np.round(tq / chain.torque_lsb_Nm) * chain.torque_lsb_Nm
    actual = {"speed_latency_s": lat_speed, "torque_latency_s": lat_torque}
    return ts - t0, out, actual


def signature(clean_with: dict, clean_without: dict, chain: SensorChain) -> dict[str, float]:
    """Peak difference the effect makes on each noise-free channel, in noise sigmas."""
    return {ch: float(np.max(np.abs(clean_with[ch] - clean_without[ch])) / chain.noise_sigma(ch))
            for ch in clean_with}


def clean_channels(result, effects, ts) -> dict:
    m = measure(result, effects)
    return {ch: np.interp(ts, m.t_s, y) for ch, y in m.channels.items()}


def record_case(scenario: Scenario, effects: Sequence[EffectInstance], *, seed: int,
                chain: SensorChain = SensorChain(), tol: Tolerances = Tolerances(),
                truth_timestep_s: float = DEFAULT_TRUTH_TIMESTEP_S, ripples: Sequence[Ripple] = (),
                rig: tuple[RunSpec, dict] | None = None, conditions: dict | None = None, progress=None):
    """One recording of the scenario's experiment on a rig with ``effects`` (and, for cases
    outside the library, ``ripples``). ``conditions`` may change the set speed (rpm) or the load
    (N m). ``progress``: a :class:`twin.progress.Task` advanced by one per run (two runs).
    Returns (Recording, answer dict, rig)."""
    rng = np.random.default_rng(seed)
    base = scenario.spec
    if conditions:
        from twin.units import rad_s_from_rpm
        if "set_speed_rpm" in conditions:
            base = replace(base, controller=replace(base.controller,
                                                    set_speed_rad_s=rad_s_from_rpm(conditions["set_speed_rpm"])))
        if "load_torque_Nm" in conditions:
            base = replace(base, load_torque_Nm=float(conditions["load_torque_Nm"]))
    if rig is None:
        rig_spec, truth = perturbed_spec(base, rng, tol, truth_timestep_s)
    else:   # same rig, other conditions: keep its parameters, take the new load and speed
        ref_spec, truth = rig
        load = base.load_torque_Nm * ref_spec.load_torque_Nm / scenario.spec.load_torque_Nm
        rig_spec = replace(ref_spec, controller=base.controller, load_torque_Nm=load)
        truth = dict(truth, load_torque_Nm=load)
    # the rig runs from LEAD_S before the recording starts, so that the encoders have a history
    # at the first sample (the recording's t = 0 is the rig's t = LEAD_S)
    lead = replace(rig_spec, duration_s=rig_spec.duration_s + LEAD_S,
                   shifts=tuple(replace(s, t_s=s.t_s + LEAD_S) for s in rig_spec.shifts))
    physics = replace(apply_effects(lead, effects), ripples=tuple(ripples))
    result = run(physics)
    if progress is not None:
        progress.update(1)
    ts, channels, actual = sense(result, effects, chain, rng, base.duration_s, t0=LEAD_S)
    clean_nominal = clean_channels(run(lead), (), ts + LEAD_S)
    if progress is not None:
        progress.update(1)
    sig = signature(clean_channels(result, effects, ts + LEAD_S), clean_nominal, chain)
    c = base.controller
    meta = RecordingMeta(
        sample_rate_hz=chain.sample_rate_hz, shift_command_s=tuple(s.t_s for s in base.shifts),
        set_speed_rpm=c.set_speed_rad_s * RPM_PER_RAD_S, load_torque_Nm=base.load_torque_Nm,
        extra={"rig": "twin test bench", "encoder_counts_per_rev": str(chain.encoder_counts_per_rev),
               "speed_latency_s": f"{chain.speed_latency_s:g}", "torque_latency_s": f"{chain.torque_latency_s:g}"})
    rec = Recording(meta=meta, time_s=ts, channels=channels)
    answer = {"effects": [e.to_json() for e in effects],
              "out_of_library": [{"id": "torque_ripple", "member": r.member, "amplitude_Nm": r.amplitude_Nm,
                                  "order": r.order} for r in ripples],
              "truth": dict(truth, sensor=dict(actual, **{k: getattr(chain, k) for k in
                                                          ("speed_noise_rpm", "torque_noise_Nm", "torque_lsb_Nm",
                                                           "encoder_counts_per_rev")})),
              "signature_sigma": sig, "seed": seed,
              "conditions": conditions or {}}
    return rec, answer, (rig_spec, truth)


def parse_effect_arg(text: str, layout, where: str = "--effect") -> EffectInstance:
    """``ID`` or ``ID:key=value,key=value`` (keys: the effect's options and parameters)."""
    eid, _, rest = text.partition(":")
    values, options = {}, {}
    eff = EFFECTS.get(eid)
    for item in filter(None, rest.split(",")):
        key, eq, val = item.partition("=")
        if not eq:
            raise TwinInputError(where, text, "expected ID:key=value,key=value")
        if eff is not None and key in eff.options:
            options[key] = val
        else:
            try:
                values[key] = float(val)
            except ValueError:
                raise TwinInputError(where, f"{eid}.{key}", f"expected a number, got {val!r}") from None
    return check_instance(EffectInstance(eid, values, options), layout, where, eid)


def default_answer_path(out) -> Path:
    """Where a recording's answer goes unless told: beside its folder, never inside it."""
    return Path(str(Path(out).resolve()) + ".answer.json")


def record_to_folder(scenario: Scenario, out, *, effects: Sequence[EffectInstance] = (), seed: int = 2018,
                     conditions: dict | None = None, answer=None, force: bool = False,
                     progress=None) -> tuple[Recording, Path]:
    """Record one case (:func:`record_case`) into ``out/recording.csv`` and its answer into
    ``answer`` (default :func:`default_answer_path`), both checked first (``force``: replace them)
    and written whole at the end. Returns (the recording, the answer's path)."""
    answer_path = Path(answer) if answer else default_answer_path(out)
    if answer_path.resolve().is_relative_to(Path(out).resolve()):
        raise TwinInputError(str(answer_path), "--answer", "expected a file outside the output folder (the key must "
                             "be kept apart)")
    if conditions:   # a changed set speed or load is admitted as a scenario's or a recording's is
        spec = scenario.spec
        check_operating_point(spec, float(conditions.get("set_speed_rpm", spec.controller.set_speed_rad_s * RPM_PER_RAD_S)),
                              float(conditions.get("load_torque_Nm", spec.load_torque_Nm)), "twin testbench",
                              ("--set-speed-rpm", "--load-torque-Nm"))
    check_output_dir(out, force=force, inputs=[scenario.path])
    check_output_file(answer_path, force=force, field="--answer")
    with progress_of(progress).task("recording", total=2, unit="run") as task:
        rec, ans, _ = record_case(scenario, effects, seed=seed, conditions=conditions, progress=task)
    # the answer is renamed into place just after the folder: a failure before leaves neither
    with atomic_file(answer_path, "w", encoding="utf-8") as fh, staged_dir(out, force=force) as tmp:
        write_recording(tmp / "recording.csv", rec)
        fh.write(json.dumps(ans, indent=2, default=json_default) + "\n")
    return rec, answer_path
