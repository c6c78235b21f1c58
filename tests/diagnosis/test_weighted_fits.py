"""Every fit minimises what the evidence scores (twin.diagnosis.search.Diagnosis: set_noise,
cost, _project; twin.diagnosis.stats.effective_bic)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from twin.diagnosis.params import Fit
from twin.diagnosis.search import Diagnosis
from twin.diagnosis.stats import effective_bic

N = 2000
CHANNELS = ("a", "b")


def _exp():
    return SimpleNamespace(channels=CHANNELS, recording=SimpleNamespace(time_s=np.arange(N) * 1e-3))


def _coloured(rng, rho):
    e = rng.standard_normal(N)
    x = np.empty(N)
    x[0] = e[0]
    for i in range(1, N):
        x[i] = rho * x[i - 1] + math.sqrt(1 - rho**2) * e[i]
    return x


def test_the_fit_cost_is_the_evidence_chi_square():
    # A channel with a long autocorrelation time (AR(1), rho 0.9: tau about 19) beside a white one:
    # the cost every fit minimises equals the effective chi-square of BIC_eff (chi2/tau per
    # channel plus the priors), to rounding (1e-9 relative).
    rng = np.random.default_rng(3)
    r = np.concatenate([_coloured(rng, 0.9), rng.standard_normal(N)])
    dg = SimpleNamespace(exp=_exp())
    Diagnosis.set_noise(dg, r)
    assert dg.tau["a"] > 5 * dg.tau["b"]
    prior = np.array([0.5, -1.2])
    fit = Fit("none", [], [], np.zeros(2), r, prior, {})
    stats = effective_bic(dg.exp, r, prior, 2, dg.tau)
    chi2_eff = stats.bic_eff - 2 * math.log(stats.n_eff)
    assert math.isclose(Diagnosis.cost(dg, fit), chi2_eff, rel_tol=1e-9)


def test_the_calibration_is_readjusted_under_the_weights():
    # A linear calibration problem in which the two channels pull one parameter opposite ways:
    # the re-adjustment (Diagnosis._project) minimises the weighted cost, so it reaches a cost no
    # higher than the unweighted solution's, and strictly lower when the channels' weights differ
    # (a tenfold autocorrelation time).
    rng = np.random.default_rng(5)
    J = np.concatenate([np.full(N, 0.05), np.full(N, -0.05)])[:, None] + 0.01 * rng.standard_normal((2 * N, 1))
    r = np.concatenate([np.full(N, 1.0), np.full(N, 1.0)]) + rng.standard_normal(2 * N)
    weight = np.concatenate([np.full(N, 1 / math.sqrt(10.0)), np.ones(N)])
    nuis = SimpleNamespace(sigma=[0.2], names=["p"])
    dg = SimpleNamespace(J_cal=J, x_cal=np.zeros(1), nuis=nuis, weight=weight)

    def cost(rr, prior):
        return float((rr * weight) @ (rr * weight) + prior @ prior)

    r_w, prior_w, _ = Diagnosis._project(dg, r, [])
    dg_flat = SimpleNamespace(J_cal=J, x_cal=np.zeros(1), nuis=nuis, weight=np.ones(2 * N))
    r_u, prior_u, _ = Diagnosis._project(dg_flat, r, [])
    assert cost(r_w, prior_w) < cost(r_u, prior_u) - 1.0
    assert cost(r_w, prior_w) <= cost(r, np.zeros(1))
