"""Findings: a calibrated parameter far from its tolerance, in words (twin.diagnosis.verdict)."""

from __future__ import annotations

import math
from types import SimpleNamespace


def test_an_implausible_calibration_is_a_finding_in_words():
    # A calibrated parameter beyond 3 tolerance sigmas, or at its +-50% bound, is reported
    # (twin.diagnosis.verdict.plausibility_findings; rules.PLAUSIBLE_SIGMAS, NUISANCE_BOUND).
    from twin.diagnosis.verdict import plausibility_findings

    k = 1 / math.sqrt(3)   # a tolerance band's standard deviation (uniform)
    dg = SimpleNamespace(nuis=SimpleNamespace(names=("inertia:sun", "planets:pgs1", "load", "capacity:C1"),
                                              sigma=(0.03 * k, 0.05 * k, 0.01 * k, 0.10 * k)))
    fit = SimpleNamespace(x_nuis=(0.157, 0.16, 0.001, -0.5), sensor=None)
    assert plausibility_findings(dg, fit) == [
        "the sun inertia fits at +15.7%, 9 sigma outside its tolerance of +-3%",
        "the pgs1 planets fit at +16.0%, 6 sigma outside its tolerance of +-5%",
        "the C1 capacity fits at -50.0% (its bound), 9 sigma outside its tolerance of +-10%",
    ]


def test_a_finding_names_the_effect_that_would_make_it_so_and_its_evidence():
    # The refitted single that changes the parameter itself (inertia_error[carrier] takes over
    # inertia:carrier) is said beside the finding, with its evidence and what names an effect.
    from twin.diagnosis.verdict import plausibility_findings

    k = 1 / math.sqrt(3)
    dg = SimpleNamespace(nuis=SimpleNamespace(names=("inertia:carrier", "load"), sigma=(0.03 * k, 0.01 * k)))
    fit = SimpleNamespace(x_nuis=(0.093, 0.0), sensor=None)
    takers = {"inertia:carrier": ("inertia_error[carrier]", 19.5), "load": ("load_viscous", 3.0)}
    assert plausibility_findings(dg, fit, takers, 106.0) == [
        "the carrier inertia fits at +9.3%, 5 sigma outside its tolerance of +-3%; as an effect, "
        "`inertia_error[carrier]` gains 19.5 in evidence over the calibrated twin (106 names one)",
    ]   # the load is within its tolerance: no finding, whatever an effect gains on it
