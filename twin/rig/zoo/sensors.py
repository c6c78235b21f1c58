"""Measurement chains of the zoo, applied to a rig's continuous trace (its true shaft angles and
the torque its drive applied, evaluated at any time).

* :func:`encoder_channels`: the bench's documented chain (:class:`twin.rig.testbench.SensorChain`:
  65536 counts/rev, speed from the counts over one sample, Gaussian noise, a torque channel with
  noise and an ADC step, latencies), read from the rig's true angles at the sample instants;
* :func:`daq_channels`: another DAQ (:class:`DaqChain`): a coarse encoder (4096 counts/rev), the
  counter speed through a first-order low-pass (the DAQ's anti-alias filter), the torque sampled
  at 5 kHz and averaged to 1 kHz (boxcar), then held at the 500 Hz rate of the bus message it
  travels in, and other latencies.

Each returns the channels and, with ``clean=True``, the same chain without noise and quantization
(the effect's signature is taken on those).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Protocol

import numpy as np

from twin.units import RPM_PER_RAD_S

SPEED_CHANNELS = (("input_speed_rpm", "input"), ("output_speed_rpm", "output"))


class Trace(Protocol):
    """A rig's run: the true angle (rad) of the drive ('input') or load ('output') motor's shaft and
    the torque (N m) the drive applied, at any times within the run."""

    def angle(self, side: str, t: np.ndarray) -> np.ndarray: ...

    def torque(self, t: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class GridTrace:
    """A trace stored on a time grid: angles interpolated linearly, the torque held from each of
    its own instants (``torque_t``) to the next."""

    t: np.ndarray
    angle_in: np.ndarray
    angle_out: np.ndarray
    torque_t: np.ndarray
    torque_Nm: np.ndarray

    def angle(self, side: str, t: np.ndarray) -> np.ndarray:
        return np.interp(t, self.t, self.angle_in if side == "input" else self.angle_out)

    def torque(self, t: np.ndarray) -> np.ndarray:
        i = np.clip(np.searchsorted(self.torque_t, t, side="right") - 1, 0, len(self.torque_Nm) - 1)
        return self.torque_Nm[i]


# ----- the bench's documented chain, on true angles ------------------------------------------------
def draw_latencies(chain, rng: np.random.Generator) -> dict[str, float]:
    """The actual latencies of a chain with ``speed_latency_s``, ``torque_latency_s`` and
    ``latency_jitter_s`` fields (each uniform within the jitter)."""
    j = chain.latency_jitter_s
    return {"speed_latency_s": chain.speed_latency_s + rng.uniform(-j, j),
            "torque_latency_s": chain.torque_latency_s + rng.uniform(-j, j)}


def _counts(angle: np.ndarray, counts_per_rev: int) -> np.ndarray:
    return np.floor(angle / (2 * math.pi / counts_per_rev))


def encoder_channels(trace: Trace, chain, actual: Mapping[str, float], rng: np.random.Generator | None,
                     ts: np.ndarray, delays: Mapping[str, float], *, clean: bool = False) -> dict[str, np.ndarray]:
    """Channels at the sample times ``ts`` (rig time) through a :class:`SensorChain`; ``delays``
    are extra latencies per channel (sensor_delay effects). ``clean``: no counts, no noise."""
    dt = 1.0 / chain.sample_rate_hz
    q = 2 * math.pi / chain.encoder_counts_per_rev
    out = {}
    for name, side in SPEED_CHANNELS:
        lat = actual["speed_latency_s"] + delays.get(name, 0.0)
        now, before = trace.angle(side, ts - lat), trace.angle(side, ts - lat - dt)
        if clean:
            out[name] = (now - before) / dt * RPM_PER_RAD_S
        else:
            counts = _counts(now, chain.encoder_counts_per_rev) - _counts(before, chain.encoder_counts_per_rev)
            out[name] = counts * q / dt * RPM_PER_RAD_S + rng.normal(0.0, chain.speed_noise_rpm, len(ts))
    tq = trace.torque(ts - actual["torque_latency_s"])
    if not clean:
        tq = np.round((tq + rng.normal(0.0, chain.torque_noise_Nm, len(ts))) / chain.torque_lsb_Nm) * chain.torque_lsb_Nm
    out["input_torque_Nm"] = tq
    return out


# ----- another DAQ ------------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class DaqChain:
    """A DAQ with a coarse encoder and filtered, averaged channels (the documented values; the
    latencies are perturbed by ``latency_jitter_s``, the bus phase drawn)."""

    sample_rate_hz: float = 1000.0
    encoder_counts_per_rev: int = 4096
    speed_noise_rpm: float = 0.2          # on the counter speed, before the filter
    speed_filter_s: float = 0.002         # first-order low-pass (anti-alias) of the speed channels
    torque_sample_rate_hz: float = 5000.0
    torque_noise_Nm: float = 0.01         # on each 5 kHz sample
    torque_lsb_Nm: float = 0.005          # ADC step of each 5 kHz sample
    torque_bus_hz: float = 500.0          # the torque reaches the DAQ in bus messages at this rate
    speed_latency_s: float = 0.003
    torque_latency_s: float = 0.0015
    latency_jitter_s: float = 0.0002

    @property
    def alpha(self) -> float:
        """Gain of the speed filter per sample (exact discretization of a first-order lag)."""
        return 1.0 - math.exp(-1.0 / (self.sample_rate_hz * self.speed_filter_s))

    @property
    def torque_average_s(self) -> float:
        return 1.0 / self.sample_rate_hz

    @property
    def torque_hold_samples(self) -> int:
        return max(1, int(round(self.sample_rate_hz / self.torque_bus_hz)))

    def noise_sigma(self, channel: str) -> float:
        """Standard deviation of a channel's noise. Speed: the counter's quantization error e (uniform)
        enters as e_k - e_k-1, which the filter H turns into variance q^2/12 2a^2/(2-a); the
        Gaussian noise gives sigma^2 a/(2-a). Torque: a mean of white sub-samples."""
        a = self.alpha
        if channel.endswith("_rpm"):
            q = 2 * math.pi / self.encoder_counts_per_rev * self.sample_rate_hz * RPM_PER_RAD_S
            return math.sqrt(q**2 / 12 * 2 * a**2 / (2 - a) + self.speed_noise_rpm**2 * a / (2 - a))
        n = self.torque_sample_rate_hz / self.sample_rate_hz
        return math.sqrt((self.torque_lsb_Nm**2 / 12 + self.torque_noise_Nm**2) / n)

    def documented(self) -> dict[str, object]:
        """What the DAQ's documentation (and so the recording's metadata) says."""
        return {"encoder_counts_per_rev": self.encoder_counts_per_rev, "speed_latency_s": self.speed_latency_s,
                "torque_latency_s": self.torque_latency_s, "speed_filter_s": self.speed_filter_s,
                "speed_filter": "first-order low-pass of the counter speed",
                "torque_sample_rate_hz": self.torque_sample_rate_hz, "torque_average_s": self.torque_average_s,
                "torque_hold_s": self.torque_hold_samples / self.sample_rate_hz}


def daq_draw(chain: DaqChain, rng: np.random.Generator) -> dict[str, float]:
    actual = draw_latencies(chain, rng)
    actual["torque_bus_phase"] = int(rng.integers(chain.torque_hold_samples))
    return actual


def first_order(x: np.ndarray, alpha: float) -> np.ndarray:
    """y_k = y_k-1 + alpha (x_k - y_k-1), started at y_0 = x_0."""
    from scipy.signal import lfilter

    y, _ = lfilter([alpha], [1.0, alpha - 1.0], x[1:], zi=[(1.0 - alpha) * x[0]])
    return np.concatenate([[x[0]], y])


def daq_channels(trace: Trace, chain: DaqChain, actual: Mapping[str, float], rng: np.random.Generator | None,
                 ts: np.ndarray, delays: Mapping[str, float], *, history_s: float,
                 clean: bool = False) -> dict[str, np.ndarray]:
    """Channels at ``ts`` through the DAQ. The filter and the bus run from ``history_s`` before
    ``ts[0]`` (the trace must cover that and the latencies), so they have settled at the first sample."""
    dt = 1.0 / chain.sample_rate_hz
    n_hist = int(math.floor(history_s / dt))
    ext = np.concatenate([ts[0] + dt * np.arange(-n_hist, 0), ts])
    q = 2 * math.pi / chain.encoder_counts_per_rev
    out = {}
    for name, side in SPEED_CHANNELS:
        lat = actual["speed_latency_s"] + delays.get(name, 0.0)
        now, before = trace.angle(side, ext - lat), trace.angle(side, ext - lat - dt)
        if clean:
            raw = (now - before) / dt * RPM_PER_RAD_S
        else:
            counts = _counts(now, chain.encoder_counts_per_rev) - _counts(before, chain.encoder_counts_per_rev)
            raw = counts * q / dt * RPM_PER_RAD_S + rng.normal(0.0, chain.speed_noise_rpm, len(ext))
        out[name] = first_order(raw, chain.alpha)[n_hist:]
    n_sub = int(round(chain.torque_sample_rate_hz / chain.sample_rate_hz))
    sub_t = (ext - actual["torque_latency_s"])[:, None] - np.arange(n_sub)[None, :] / chain.torque_sample_rate_hz
    sub = trace.torque(sub_t.ravel()).reshape(sub_t.shape)
    if not clean:
        sub = np.round((sub + rng.normal(0.0, chain.torque_noise_Nm, sub.shape)) / chain.torque_lsb_Nm) * chain.torque_lsb_Nm
    avg = sub.mean(axis=1)
    hold = chain.torque_hold_samples
    k = np.arange(len(ext))
    sent = k - (k - int(actual["torque_bus_phase"])) % hold      # the sample whose message is the latest
    out["input_torque_Nm"] = avg[np.clip(sent, 0, None)][n_hist:]
    return out
