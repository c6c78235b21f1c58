"""Residuals and their statistics: noise from the data, autocorrelation by batch means, the
effective-sample BIC, and the windows where the residual exceeds the noise."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.stats import norm

from twin.diagnosis.experiment import Experiment
from twin.diagnosis.noise import ArNoise, fit_ar, whitened_chi2
from twin.diagnosis.rules import (
    BATCH_SIZES,
    EVENT_LEAD_S,
    EVENT_SEGMENTS_S,
    LOCATE_SIGMA,
    LOCATE_WINDOW_S,
    MERGE_GAP_S,
    SIGNIFICANCE_ALPHA,
)


def noise_sigma(y: np.ndarray) -> float:
    """White-noise sigma from first differences: MAD / 0.6745 / sqrt(2)."""
    d = np.diff(y)
    return float(np.median(np.abs(d - np.median(d))) / 0.6745 / math.sqrt(2)) or float(np.std(d) / math.sqrt(2))


def channel_sigma(exp: Experiment, channel: str) -> float:
    """A channel's noise sigma (:func:`noise_sigma`) from its own messages: a held channel repeats
    each value, and the zero differences between repeats are no measure of its noise."""
    y = exp.recording.channels[channel]
    s = exp.sampling.get(channel)
    if s is not None and s.hold_samples > 1:
        y = y[s.hold_phase::s.hold_samples]
    return noise_sigma(y)


# ----- residuals and statistics -------------------------------------------------------------------
def residuals(exp: Experiment, sim: dict | None, sigma: dict) -> np.ndarray:
    """Normalized residuals of every channel, concatenated (huge where the run faulted)."""
    if sim is None:
        return np.full(len(exp.channels) * len(exp.recording.time_s), 1e3)
    return np.concatenate([(exp.recording.channels[c] - sim[c]) / sigma[c] for c in exp.channels])


@dataclass(frozen=True)
class Stats:
    chi2: float          # sum of squared normalized residuals (plus priors)
    tau: dict            # channel -> autocorrelation time used
    n_eff: float
    k: int
    bic_eff: float


def autocorrelation_time(r: np.ndarray) -> float:
    """Integrated autocorrelation time by batch means: B var(mean of B samples) / var(r), the
    largest over batch sizes of 10 to 200 samples (at least 1).

    Batch means see the slow structure of a misfit, and are not fooled by the negative lag-one
    correlation of an encoder speed (the difference of two quantized angles), which stops a
    summed autocorrelation at its first lag."""
    r = np.asarray(r, dtype=float)
    var = float(np.var(r))
    if var <= 0:
        return 1.0
    tau = 1.0
    for b in BATCH_SIZES:
        m = len(r) // b
        if m < 10:
            break
        means = r[:m * b].reshape(m, b).mean(axis=1)
        tau = max(tau, b * float(np.var(means)) / var)
    return tau


def effective_bic(exp: Experiment, r: np.ndarray, prior: np.ndarray, k: int, tau: dict) -> Stats:
    n = len(exp.recording.time_s)
    chi2_eff = 0.0
    n_eff = 0.0
    for i, c in enumerate(exp.channels):
        rc = r[i * n:(i + 1) * n]
        chi2_eff += float(rc @ rc) / tau[c]
        n_eff += n / tau[c]
    chi2_eff += float(prior @ prior)
    return Stats(float(r @ r + prior @ prior), tau, n_eff, k, chi2_eff + k * math.log(n_eff))


def steady_gain(exp: Experiment, base: tuple, fit: tuple, tau: dict, n_eff: float, keep: np.ndarray) -> float:
    """The effective-BIC gain of ``fit`` over ``base`` (each (residual, prior, k)) with the
    chi-square counted on the samples ``keep`` of every channel alone (outside the engagements);
    the priors and the parameter penalty count in full. With every sample kept it is the gain of
    :func:`effective_bic`."""
    n = len(exp.recording.time_s)
    (r0, p0, k0), (r1, p1, k1) = base, fit
    d = 0.0
    for i, c in enumerate(exp.channels):
        a, b = r0[i * n:(i + 1) * n][keep], r1[i * n:(i + 1) * n][keep]
        d += float(a @ a - b @ b) / tau[c]
    return d - float(p1 @ p1 - p0 @ p0) - (k1 - k0) * math.log(n_eff)


def channel_tau(exp: Experiment, r: np.ndarray) -> dict:
    n = len(exp.recording.time_s)
    return {c: autocorrelation_time(r[i * n:(i + 1) * n]) for i, c in enumerate(exp.channels)}


def noise_models(exp: Experiment, r: np.ndarray) -> dict[str, ArNoise]:
    """Each channel's AR noise model, fitted to its part of the normalized residual ``r``."""
    n = len(exp.recording.time_s)
    return {c: fit_ar(r[i * n:(i + 1) * n]) for i, c in enumerate(exp.channels)}


def whitened(exp: Experiment, r: np.ndarray, noise: dict[str, ArNoise]) -> np.ndarray:
    """The residual whitened channel by channel (white noise of unit sigma if the noise model
    holds), zero over each channel's first AR-order samples so that times stay aligned."""
    n = len(exp.recording.time_s)
    out = np.zeros_like(r)
    for i, c in enumerate(exp.channels):
        e = noise[c].whiten(r[i * n:(i + 1) * n])
        out[(i + 1) * n - len(e):(i + 1) * n] = e
    return out


def whitened_bic(exp: Experiment, r: np.ndarray, prior: np.ndarray, k: int, noise: dict[str, ArNoise]) -> Stats:
    """BIC of a model under the coloured-noise model: chi-square of the whitened residual, plus the
    priors, plus k ln N (N the whitened sample count). ``tau`` reports each channel's integrated
    autocorrelation time."""
    n = len(exp.recording.time_s)
    chi2_w, n_w = 0.0, 0
    for i, c in enumerate(exp.channels):
        x, m = whitened_chi2(r[i * n:(i + 1) * n], noise[c])
        chi2_w += x
        n_w += m
    tau = {c: noise[c].integrated_time() for c in exp.channels}
    return Stats(float(r @ r + prior @ prior), tau, float(n_w), k, chi2_w + float(prior @ prior) + k * math.log(n_w))


def engagement_segments(exp: Experiment, locks: tuple) -> list[list[tuple[float, float]]]:
    """Each shift's engagement segments (t0, t1) in recording time (twin.diagnosis.rules,
    EVENT_SEGMENTS_S): from EVENT_LEAD_S before its command to the first edge after its last lock,
    then to each further edge; cut at the next shift's window. ``locks``: from the nominal run;
    None where a lock never closed, then counted from the command."""
    shifts = exp.spec.shifts
    out = []
    for j, (s, t_lock) in enumerate(zip(shifts, tuple(locks) + (None,) * len(shifts))):
        ref = s.t_s if t_lock is None else max(t_lock, s.t_s)
        stop = shifts[j + 1].t_s - EVENT_LEAD_S if j + 1 < len(shifts) else math.inf
        edges = [s.t_s - EVENT_LEAD_S] + [ref + e for e in EVENT_SEGMENTS_S]
        out.append([(min(a, stop), min(b, stop)) for a, b in zip(edges[:-1], edges[1:])])
    return out


def segment_masks(t: np.ndarray, segments: list[list[tuple[float, float]]]) -> list[np.ndarray]:
    """Per segment index, the samples inside that segment of any shift (the first segment closed,
    the others open at their start)."""
    n_seg = max((len(s) for s in segments), default=0)
    masks = [np.zeros(len(t), dtype=bool) for _ in range(n_seg)]
    for shift in segments:
        for j, (t0, t1) in enumerate(shift):
            masks[j] |= ((t >= t0) if j == 0 else (t > t0)) & (t <= t1)
    return masks


def engagement_windows(exp: Experiment, locks: tuple) -> list[tuple[float, float]]:
    """Each shift's engagement window (t0, t1): its first segment (engagement_segments)."""
    return [seg[0] for seg in engagement_segments(exp, locks)]


def significance_threshold(n_windows: float, alpha: float = SIGNIFICANCE_ALPHA) -> float:
    """The smoothed-residual level that white noise exceeds anywhere in ``n_windows`` independent
    windows with probability ``alpha`` (Bonferroni over both signs)."""
    return float(norm.isf(alpha / (2.0 * max(n_windows, 1.0))))


def locate(exp: Experiment, r: np.ndarray, *, sigma_threshold: float = LOCATE_SIGMA) -> list[dict]:
    """Windows where the smoothed residual exceeds what white noise explains."""
    n = len(exp.recording.time_s)
    rate = exp.recording.meta.sample_rate_hz
    w = max(1, int(round(LOCATE_WINDOW_S * rate)))
    t = exp.recording.time_s
    out = []
    for i, c in enumerate(exp.channels):
        rc = r[i * n:(i + 1) * n]
        z = np.convolve(rc, np.ones(w) / w, mode="same") * math.sqrt(w)   # sigma of smoothed white noise = 1
        flagged = np.flatnonzero(np.abs(z) > sigma_threshold)
        if not flagged.size:
            continue
        gap = int(MERGE_GAP_S * rate)
        starts = [flagged[0]]
        ends = []
        for a, b in zip(flagged[:-1], flagged[1:]):
            if b - a > gap:
                ends.append(a)
                starts.append(b)
        ends.append(flagged[-1])
        for s, e in zip(starts, ends):
            seg = rc[s:e + 1]
            spec = np.abs(np.fft.rfft(seg - seg.mean()))
            freqs = np.fft.rfftfreq(len(seg), 1 / rate)
            f_peak = float(freqs[1 + np.argmax(spec[1:])]) if len(seg) > 8 else 0.0
            out.append({"channel": c, "t_start_s": float(t[s]), "t_end_s": float(t[e]),
                        "peak_sigma": float(np.max(np.abs(z[s:e + 1]))),
                        "mean_residual": float(np.mean(seg)), "dominant_frequency_hz": f_peak})
    return sorted(out, key=lambda m: -m["peak_sigma"])
