"""The evidence counted outside the engagements (twin.diagnosis.stats.steady_gain) and what form
buys there (twin.diagnosis.allowance.model_form_steady_evidence): identities of the effective BIC,
not tuned numbers (docs/diagnosis.md, "The evidence in the steady stretches")."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from twin.diagnosis.stats import effective_bic, steady_gain


def _exp(n: int, channels=("a", "b")):
    return SimpleNamespace(recording=SimpleNamespace(time_s=np.arange(n) * 1e-3), channels=channels)


def test_with_every_sample_kept_the_steady_gain_is_the_effective_bic_gain():
    # the same chi-square per channel over its autocorrelation time, the same priors and k ln N
    rng = np.random.default_rng(3)
    n, tau = 400, {"a": 2.5, "b": 7.0}
    exp = _exp(n)
    r0, r1 = rng.normal(size=2 * n) * 1.3, rng.normal(size=2 * n)
    p0, p1 = rng.normal(size=3), rng.normal(size=5)
    s0, s1 = effective_bic(exp, r0, p0, 4, tau), effective_bic(exp, r1, p1, 6, tau)
    keep = np.ones(n, dtype=bool)
    assert steady_gain(exp, (r0, p0, 4), (r1, p1, 6), tau, s0.n_eff, keep) == pytest.approx(
        s0.bic_eff - s1.bic_eff, rel=1e-12)


def test_samples_outside_the_mask_do_not_count():
    # a fit better only inside the engagements gains nothing outside: it pays its parameters alone
    n, tau = 100, {"a": 1.0, "b": 1.0}
    exp = _exp(n)
    keep = np.arange(n) >= 50
    r0 = np.ones(2 * n)
    r1 = r0.copy()
    r1[:50] = 0.0            # channel a, inside only
    r1[n:n + 50] = 0.0       # channel b, inside only
    p = np.zeros(0)
    assert steady_gain(exp, (r0, p, 2), (r1, p, 3), tau, 150.0, keep) == pytest.approx(-math.log(150.0))
    r1[n + 50:] = 0.5        # channel b better outside: 50 (1 - 0.25) = 37.5
    assert steady_gain(exp, (r0, p, 2), (r1, p, 3), tau, 150.0, keep) == pytest.approx(37.5 - math.log(150.0))


def test_the_steady_evidence_form_buys_is_the_largest_per_steady_second():
    from twin.diagnosis.allowance import model_form_steady_evidence
    from twin.diagnosis.rules import EVIDENCE_MIN, MODEL_FORM_STEADY_EVIDENCE_PER_S, steady_evidence_needed

    rows = [{"group": "train", "candidates_steady": {"a": 9.0, "b": 4.0}, "steady_s": 4.5},
            {"group": "train", "candidates_steady": {"a": -3.0}, "steady_s": 4.5},
            {"group": "held-out", "candidates_steady": {"a": 900.0}, "steady_s": 4.5}]
    assert model_form_steady_evidence(rows) == 2.0
    assert model_form_steady_evidence(rows[2:]) is None
    # rounded up: the recording that sets it (36.59 over 4.554 s, 8.0349 per second) stays at or below
    top = [{"group": "train", "candidates_steady": {"a": 36.590820840011425}, "steady_s": 4.554}]
    assert model_form_steady_evidence(top) == 8.04
    assert steady_evidence_needed(4.554) >= 36.590820840011425
    assert steady_evidence_needed(0.0) == EVIDENCE_MIN
    assert steady_evidence_needed(1e3) == pytest.approx(1e3 * MODEL_FORM_STEADY_EVIDENCE_PER_S)
