"""The measurement chain between the twin and a recording, estimated as nuisance in every model.

A real rig does not read the twin's shaft speeds and motor torque as they are: each channel passes
a sensor with its own latency, an anti-alias or averaging filter, a gain error and an offset. The
diagnosis models each channel as

    y_rec(t) = c + (1 + gain) * (F_tau[y_twin](t - delay) - c) + offset

with c the channel's mean level in the recording (so that gain and offset do not trade against each
other on a near-constant signal: the offset is the error at the mean level, the gain the error of
the swings about it), F_tau a first-order low-pass of time constant ``filter_s`` (exact discretisation on the twin's
own time grid), and estimates (delay, filter, gain, offset) per channel with Gaussian priors: what
the recording documents (``speed_latency_s``, ``torque_latency_s``, ``speed_filter_s``,
``torque_filter_s``) where it does, a broad prior where it does not. None of these is missing
physics; what they cannot absorb is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import lfilter

from twin.errors import TwinInputError

SENSOR_PARAMS = ("delay_s", "filter_s", "gain", "offset")

# Priors (1 sigma) where the recording documents nothing, and how far a documented value is trusted.
BROAD_DELAY_S = 0.005            # 5 ms: bus and DAQ latencies seen on rigs are a few ms
BROAD_FILTER_S = 0.001           # 1 ms: anti-alias filters of 1 kHz DAQs cut off above 160 Hz
DOCUMENTED_DELAY_S = 0.0005      # a documented latency, to within 0.5 ms
DOCUMENTED_FILTER_REL = 0.2      # a documented filter time constant, to within 20%
GAIN_SIGMA = 0.02                # 2%: a calibrated speed or torque sensor
OFFSET_SIGMA = {"rpm": 1.0, "Nm": 0.05}   # per unit: an encoder has no offset to speak of; a torque
                                          # sensor drifts by a few hundredths of a N m on a small rig
MAX_DELAY_S = 0.05
MAX_FILTER_S = 0.05


@dataclass(frozen=True, kw_only=True)
class SensorPrior:
    """Gaussian prior of one channel's sensor parameters (means and sigmas)."""

    delay_s: float
    delay_sigma_s: float
    filter_s: float
    filter_sigma_s: float
    gain_sigma: float = GAIN_SIGMA
    offset_sigma: float
    documented: bool = False

    def mean(self) -> np.ndarray:
        return np.array([self.delay_s, self.filter_s, 0.0, 0.0])

    def sigma(self) -> np.ndarray:
        return np.array([self.delay_sigma_s, self.filter_sigma_s, self.gain_sigma, self.offset_sigma])


@dataclass(frozen=True, kw_only=True)
class SensorFit:
    """One channel's estimated sensor: values, 1-sigma uncertainties and the prior they came from."""

    channel: str
    values: dict
    std: dict
    prior: SensorPrior
    center: float = 0.0   # the mean level the gain acts about

    def params(self) -> tuple[float, float, float, float, float]:
        """(delay, filter, gain, offset, center), as :func:`observe` takes them."""
        return (*(self.values[k] for k in SENSOR_PARAMS), self.center)

    def to_json(self) -> dict:
        return {"values": dict(self.values), "std": dict(self.std), "center": self.center,
                "prior_mean": dict(zip(SENSOR_PARAMS, map(float, self.prior.mean()))),
                "prior_sigma": dict(zip(SENSOR_PARAMS, map(float, self.prior.sigma()))),
                "documented": self.prior.documented}


def channel_unit(channel: str) -> str:
    return "rpm" if channel.endswith("_rpm") else "Nm"


def prior_for(channel: str, extra: dict, sample_period_s: float) -> SensorPrior:
    """The prior of a channel's sensor from what the recording documents (``extra`` metadata).

    An encoder speed is the angle difference over the last sample period, so it reads the speed
    half a period late on top of any latency."""
    kind = "speed" if channel.endswith("_rpm") else "torque"
    base = sample_period_s / 2 if kind == "speed" else 0.0
    latency = extra.get(f"{kind}_latency_s")
    filt = extra.get(f"{kind}_filter_s")
    documented = latency is not None or filt is not None
    delay, delay_sd = (base + float(latency), DOCUMENTED_DELAY_S) if latency is not None else (base, BROAD_DELAY_S)
    if filt is not None:
        f = float(filt)
        f_mean, f_sd = f, max(DOCUMENTED_FILTER_REL * f, 1e-5)
    else:
        f_mean, f_sd = 0.0, BROAD_FILTER_S
    return SensorPrior(delay_s=delay, delay_sigma_s=delay_sd, filter_s=f_mean, filter_sigma_s=f_sd,
                       offset_sigma=OFFSET_SIGMA[channel_unit(channel)], documented=documented)


def low_pass(y: np.ndarray, h: float, tau: float) -> np.ndarray:
    """First-order low-pass of time constant tau on a uniform grid of step h (exact for a
    piecewise-constant input), started at rest on the first value."""
    if tau <= 0:
        return y
    a = math.exp(-h / tau)
    out, _ = lfilter([1.0 - a], [1.0, -a], y, zi=[a * y[0]])
    return out


def observe(t_fine: np.ndarray, y_fine: np.ndarray, t_rec: np.ndarray, p, center: float = 0.0) -> np.ndarray:
    """The channel the sensor with parameters p = (delay, filter, gain, offset) reads at t_rec;
    the gain acts about ``center`` (the channel's mean level)."""
    delay, tau, gain, offset = p[:4]
    h = float(t_fine[1] - t_fine[0])
    y = low_pass(np.asarray(y_fine, dtype=float), h, max(tau, 0.0))
    return center + (1.0 + gain) * (np.interp(t_rec - delay, t_fine, y) - center) + offset


def fit_sensor(channel: str, t_fine: np.ndarray, y_fine: np.ndarray, t_rec: np.ndarray, y_rec: np.ndarray,
               sigma: np.ndarray | float, prior: SensorPrior, *, start=None) -> tuple[SensorFit, np.ndarray, np.ndarray]:
    """Estimate one channel's sensor by least squares with its prior: (fit, normalized residual
    (y_rec - observed) / sigma, normalized prior residual). ``sigma`` may vary over the samples."""
    mean, sd = prior.mean(), prior.sigma()
    sigma = np.broadcast_to(np.asarray(sigma, dtype=float), y_rec.shape)

    center = float(np.mean(y_rec))

    def fun(p):
        r = (y_rec - observe(t_fine, y_fine, t_rec, p, center)) / sigma
        return np.concatenate([r, (p - mean) / sd])

    lo = np.array([0.0, 0.0, -0.5, -np.inf])
    hi = np.array([MAX_DELAY_S, MAX_FILTER_S, 0.5, np.inf])
    # start off the bounds: a filter started at exactly 0 would see no gradient on one side
    p0 = mean.copy() if start is None else np.asarray(start, dtype=float).copy()
    p0[1] = max(p0[1], 0.25 * prior.filter_sigma_s)
    p0 = np.clip(p0, lo + [1e-6, 1e-6, 0, 0], hi - [1e-6, 1e-6, 0, 0])
    steps = np.array([1e-5, 1e-5, 1e-4, 1e-3 * prior.offset_sigma])   # absolute: s, s, 1, channel unit

    def jac(p):
        f0 = fun(p)
        cols = []
        for i in range(4):
            q = p.copy()
            q[i] = q[i] + steps[i] if q[i] + steps[i] <= hi[i] else q[i] - steps[i]
            cols.append((fun(q) - f0) / (q[i] - p[i]))
        return np.column_stack(cols)

    sol = least_squares(fun, p0, jac=jac, bounds=(lo, hi), x_scale=sd, max_nfev=40)
    n = len(y_rec)
    std = {}
    try:
        cov = np.linalg.pinv(sol.jac.T @ sol.jac)
        std = {k: float(math.sqrt(max(cov[i, i], 0.0))) for i, k in enumerate(SENSOR_PARAMS)}
    except (np.linalg.LinAlgError, ValueError):
        std = {k: float("nan") for k in SENSOR_PARAMS}
    fit = SensorFit(channel=channel, values=dict(zip(SENSOR_PARAMS, map(float, sol.x))), std=std, prior=prior,
                    center=center)
    return fit, sol.fun[:n], sol.fun[n:]


@dataclass(frozen=True, kw_only=True)
class Sampling:
    """How a DAQ turns a channel into samples, as the recording documents it: the mean over the
    ``average_s`` before each sample (a torque sampled faster and averaged down), and a hold of
    ``hold_samples`` samples (a value that comes as a bus message at a lower rate is repeated until
    the next), the messages arriving at the samples k with (k - ``hold_phase``) % hold == 0."""

    average_s: float = 0.0
    hold_samples: int = 1
    hold_phase: int = 0

    def to_json(self) -> dict:
        return {"average_s": self.average_s, "hold_samples": self.hold_samples, "hold_phase": self.hold_phase}


def hold_phase(y: np.ndarray, hold: int) -> int:
    """The phase of a hold of ``hold`` samples in a recorded channel: the one under which the most
    samples repeat their predecessor where the hold says they do."""
    if hold <= 1:
        return 0
    same = np.concatenate([[False], y[1:] == y[:-1]])
    k = np.arange(len(y))
    counts = [int(np.sum(same & ((k - p) % hold != 0))) for p in range(hold)]
    return int(np.argmax(counts))


def _metadata_time(extra: dict, key: str, where: str, what: str) -> float | None:
    """A documented time of the sensor chain (``extra[key]``), if any: finite, 0 to MAX_FILTER_S."""
    text = extra.get(key)
    if text is None:
        return None
    try:
        v = float(text)
    except ValueError:
        v = float("nan")
    if not (math.isfinite(v) and 0 <= v <= MAX_FILTER_S):
        raise TwinInputError(where, f"metadata {key}", f"expected {what} in s, 0 to {MAX_FILTER_S:g}, got {text!r}")
    return v


def check_filter(channel: str, extra: dict, where: str = "recording") -> None:
    """A channel's documented filter time constant (``speed_filter_s``, ``torque_filter_s``), if
    any: finite, 0 to MAX_FILTER_S."""
    kind = "speed" if channel.endswith("_rpm") else "torque"
    _metadata_time(extra, f"{kind}_filter_s", where, "a time constant")


def sampling_for(channel: str, extra: dict, y: np.ndarray, sample_period_s: float, where: str = "recording") -> Sampling:
    """A channel's documented sampling (``torque_average_s``, ``torque_hold_s``; speeds: ``speed_...``),
    its hold phase read from the recording itself."""
    kind = "speed" if channel.endswith("_rpm") else "torque"
    values = {}
    for key in ("average_s", "hold_s"):
        v = _metadata_time(extra, f"{kind}_{key}", where, "a time")
        if v is not None:
            values[key] = v
    hold = max(1, int(round(values.get("hold_s", 0.0) / sample_period_s)))
    return Sampling(average_s=values.get("average_s", 0.0), hold_samples=hold, hold_phase=hold_phase(y, hold))


def moving_average(y: np.ndarray, h: float, window_s: float) -> np.ndarray:
    """The mean of y over the ``window_s`` before each point of its uniform grid of step h
    (trapezoidal; the first points average what there is)."""
    if window_s <= 0:
        return y
    c = np.concatenate([[0.0], np.cumsum((y[1:] + y[:-1]) * (h / 2))])
    t = np.arange(len(y)) * h
    before = np.interp(t - window_s, t, c, left=0.0)
    span = np.minimum(t, window_s)
    out = y.copy()
    ok = span > 0
    out[ok] = (c[ok] - before[ok]) / span[ok]
    return out


def held(y: np.ndarray, s: Sampling) -> np.ndarray:
    """Samples as a hold of ``s.hold_samples`` delivers them: each the latest message's value."""
    if s.hold_samples <= 1:
        return y
    k = np.arange(len(y))
    return y[np.clip(k - (k - s.hold_phase) % s.hold_samples, 0, None)]


def sensor_findings(fits: dict[str, SensorFit], *, sigmas: float = 3.0) -> list[str]:
    """A sensor far from its prior, in words: its lag (delay plus filter time constant, which a
    slow signal cannot tell apart), its gain or its offset more than ``sigmas`` prior sigmas off."""
    out = []
    for ch, f in fits.items():
        mean, sd = f.prior.mean(), f.prior.sigma()
        kind = "documented" if f.prior.documented else "broad"
        lag, lag_prior = f.values["delay_s"] + f.values["filter_s"], mean[0] + mean[1]
        lag_sd = math.hypot(sd[0], sd[1])
        checks = [("lag", lag, lag_prior, lag_sd, "ms", 1e3),
                  ("gain", f.values["gain"], mean[2], sd[2], "%", 1e2),
                  ("offset", f.values["offset"], mean[3], sd[3], channel_unit(ch).replace("Nm", "N m"), 1.0)]
        for name, v, m, s, unit, scale in checks:
            if abs(v - m) > sigmas * s:
                out.append(f"the {ch} sensor's {name} fits at {v * scale:.3g} {unit}, {abs(v - m) / s:.1f} sigma from "
                           f"its {kind} prior {m * scale:.3g} {unit}")
    return out
