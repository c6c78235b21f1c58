"""Coloured residual noise: an autoregressive model fitted to a residual, and the residual whitened
by it, so that a likelihood can be written for samples that are not independent.

A recording's residual against even the right model is not white: encoder speeds are differences
of quantized angles (lag-one correlation near -0.5), filters and controllers colour the rest. An
AR(p) model r[k] = sum_i a_i r[k-i] + e[k] with white innovations e of variance s^2 fits such a
residual; the Gaussian log-likelihood of r is then that of e (conditional on the first p samples),
and chi-square and BIC are computed on e / s. The order is chosen by BIC up to ``MAX_ORDER``,
the coefficients by Yule-Walker (scipy.linalg.solve_toeplitz), which always gives a stable filter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_toeplitz
from scipy.signal import lfilter

MAX_ORDER = 12   # 12 ms at 1 kHz: the encoder's MA(1) structure and a filter's few-ms memory


@dataclass(frozen=True, kw_only=True)
class ArNoise:
    """AR(p) noise of one channel's normalized residual: coefficients a_1..a_p and innovation sigma."""

    coef: tuple[float, ...]
    innovation_sigma: float

    @property
    def order(self) -> int:
        return len(self.coef)

    def whiten(self, r: np.ndarray) -> np.ndarray:
        """The innovations e[k] = r[k] - sum a_i r[k-i], in units of the innovation sigma, from sample p on."""
        b = np.concatenate([[1.0], -np.asarray(self.coef)])
        e = lfilter(b, [1.0], np.asarray(r, dtype=float))
        return e[self.order:] / self.innovation_sigma

    def variance_ratio(self) -> float:
        """Variance of the AR process over that of its innovations (how much larger the residual's
        variance is than white noise of the innovation sigma would make it)."""
        if not self.coef:
            return 1.0
        # the impulse response of 1 / A(z) gives the process variance sum psi_j^2
        imp = np.zeros(4096)
        imp[0] = 1.0
        psi = lfilter([1.0], np.concatenate([[1.0], -np.asarray(self.coef)]), imp)
        return float(psi @ psi)

    def integrated_time(self) -> float:
        """Integrated autocorrelation time in samples, S(0) / variance (at least 1): how much the
        variance of a mean, and so a fitted parameter's, exceeds what white noise would give."""
        if not self.coef:
            return 1.0
        return max(1.0, 1.0 / ((1.0 - sum(self.coef)) ** 2 * self.variance_ratio()))

    def to_json(self) -> dict:
        return {"order": self.order, "coefficients": list(self.coef), "innovation_sigma": self.innovation_sigma}


def _autocov(r: np.ndarray, lags: int) -> np.ndarray:
    r = r - r.mean()
    n = len(r)
    return np.array([float(r[:n - k] @ r[k:]) / n for k in range(lags + 1)])


def fit_ar(r: np.ndarray, *, max_order: int = MAX_ORDER) -> ArNoise:
    """The AR model of ``r`` with the order of least BIC (0 to ``max_order``), by Yule-Walker."""
    r = np.asarray(r, dtype=float)
    n = len(r)
    c = _autocov(r, max_order)
    if c[0] <= 0:
        return ArNoise(coef=(), innovation_sigma=1.0)
    best = (n * math.log(c[0]), (), c[0])
    for p in range(1, min(max_order, n // 10) + 1):
        a = solve_toeplitz(c[:p], c[1:p + 1])
        s2 = float(c[0] - a @ c[1:p + 1])
        if s2 <= 0:
            break
        bic = n * math.log(s2) + p * math.log(n)
        if bic < best[0]:
            best = (bic, tuple(map(float, a)), s2)
    return ArNoise(coef=best[1], innovation_sigma=math.sqrt(best[2]))


def whitened_chi2(r: np.ndarray, noise: ArNoise) -> tuple[float, int]:
    """Chi-square of the whitened residual and its sample count."""
    e = noise.whiten(r)
    return float(e @ e), len(e)
