"""The ``daq`` rig: the twin's own physics (:func:`twin.sim.run` at the bench's 0.1 ms, every
library effect as the twin builds it) read through another measurement chain
(:class:`twin.rig.zoo.sensors.DaqChain`): a 4096 counts/rev counter speed through a 2 ms
first-order low-pass, a torque channel sampled at 5 kHz, averaged to 1 kHz and held at the 500 Hz
bus rate, and latencies of 3 ms (speeds) and 1.5 ms (torque).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Sequence

import numpy as np

from twin.effects import EFFECTS, EffectInstance, apply_effects
from twin.rig.testbench import DEFAULT_TRUTH_TIMESTEP_S, Tolerances
from twin.rig.zoo import common
from twin.rig.zoo.sensors import DaqChain, GridTrace, daq_channels, daq_draw
from twin.sim.run import run

NAME = "daq"
SUPPORTED = tuple(EFFECTS)


def _trace(result, lead: float) -> GridTrace:
    """The run as a trace in recording time (the run's t = 0 is the recording's -lead). The angles
    follow MuJoCo's Euler update q_k+1 = q_k + h v_k+1; the torque of step k is held over it."""
    h = result.h
    t = result.t - lead
    angle = {side: np.concatenate([[0.0], np.cumsum(v[1:]) * h])
             for side, v in (("input", result.drive_speed), ("output", result.load_speed))}
    return GridTrace(t, angle["input"], angle["output"], t[:-1], np.asarray(result.motor_torque))


def record(scenario, effects: Sequence[EffectInstance] = (), *, seed: int, conditions=None,
           chain: DaqChain = DaqChain(), tol: Tolerances = Tolerances(),
           timestep_s: float = DEFAULT_TRUTH_TIMESTEP_S, signature: bool = False):
    """One recording of the scenario's experiment on the daq rig: (Recording, answer)."""
    common.check_supported(effects, SUPPORTED, NAME)
    rng_rig, rng = common.streams(seed, conditions)
    base, rig, truth = common.perturbed(scenario, conditions, rng_rig, tol, timestep_s)
    delays = common.extra_delays(effects)
    lead = common.LEAD_S + max(delays.values(), default=0.0)
    lead_spec = replace(rig, duration_s=rig.duration_s + lead,
                        shifts=tuple(replace(s, t_s=s.t_s + lead) for s in rig.shifts))
    actual = daq_draw(chain, rng)
    ts = common.sample_times(base.duration_s, chain.sample_rate_hz)
    history = lead - max(actual["speed_latency_s"], actual["torque_latency_s"]) - max(delays.values(), default=0.0) \
        - 2.0 / chain.sample_rate_hz
    result = run(apply_effects(lead_spec, effects))
    trace = _trace(result, lead)
    channels = daq_channels(trace, chain, actual, rng, ts, delays, history_s=history)
    extra = {"events": _events(result, lead)}
    if signature:
        clean = daq_channels(trace, chain, actual, None, ts, delays, history_s=history, clean=True)
        nominal = daq_channels(_trace(run(lead_spec), lead), chain, actual, None, ts, {}, history_s=history, clean=True)
        extra["signature_sigma"] = common.signature(clean, nominal, {c: chain.noise_sigma(c) for c in clean})
    rec = common.recording(base, channels, ts, chain.sample_rate_hz, "zoo daq: the twin's physics, another DAQ",
                           chain.documented())
    sensor = dict(actual, **{k: v for k, v in chain.__dict__.items() if k not in actual})
    return rec, common.answer(NAME, effects, truth, sensor, seed, conditions, **extra)


def _events(result, lead: float) -> list[dict]:
    h = result.h
    return [{"command_s": s.t_s - lead, "actuated_s": s.k_switch * h - lead, "from": s.from_gear, "to": s.to_gear,
             "locked_s": {c: k * h - lead for c, k in s.k_locked.items()}} for s in result.shifts]
