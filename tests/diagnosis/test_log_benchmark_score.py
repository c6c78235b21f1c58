"""Scoring one diagnosed log against its key (twin.diagnosis.log_benchmark.score_log), on hand-made
results: the verdict's correctness, and the best variant's gain kept whether it was named or not
(what a difference of form buys on a log without an effect, docs/vehicle_logs.md)."""

from __future__ import annotations

import pytest

from twin.diagnosis.log_benchmark import score_log, summary


def _answer(effects=()):
    return {"effects": list(effects), "sensors": {"torque_estimate": {"gain": 1.0, "offset_Nm": 0.0}},
            "truth": {"vehicle": {"mass_kg": 1500.0}}, "shifts": [{}, {}, {}]}


def _result(verdict, kind, candidates, chosen=None, replication=None):
    return {"log": "out/x/vehicle_log_001.mf4", "verdict": verdict,
            "verdict_detail": {"kind": kind, "effects": [{"id": verdict.split("[")[0]}] if kind == "effects" else []},
            "verdict_candidate": chosen, "candidates": candidates, "replication": replication,
            "calibration": {"gain": {"value": 1.01, "std": 0.01, "agree": True}}, "heldout": {},
            "segments": [{"kind": "shift"}, {"kind": "steady"}, {"kind": "shift"}, {"kind": "shift"}],
            "wall_time_s": 30.0}


def _cand(key, gain):
    return {"key": key, "bic_gain": gain, "params": {"factor": {"value": 1.2, "agree": True}}}


def test_a_none_log_keeps_its_best_variants_gain_below_the_rule():
    res = _result("none", "none", [_cand("inertia_error[wheel2]", 7.5), _cand("backlash", -3.0)])
    row = score_log(res, _answer(), 0.0, 1500.0)
    assert row["correct"] and row["kind"] == "none" and row["shifts"] == 3
    best = (row["best_variant"], row["best_bic_gain"], row["replication_bic_gain"])
    assert best == ("inertia_error[wheel2]", 7.5, None)


def test_a_named_effect_on_a_none_log_is_a_false_positive_with_its_replication():
    res = _result("inertia_error[wheel2]", "effects", [_cand("inertia_error[wheel2]", 42.0)],
                  chosen="inertia_error[wheel2]", replication={"bic_gain": 12.5, "replicated": True})
    row = score_log(res, _answer(), 0.0, 1500.0)
    assert not row["correct"] and row["best_bic_gain"] == 42.0 and row["replication_bic_gain"] == 12.5
    assert row["gain_z"] == pytest.approx(1.0)          # (1.01 - 1.0) / 0.01
    out = summary([row, score_log(_result("none", "none", []), _answer(), 0.0, 1500.0)])
    assert (out["false_positives_none"], out["n_none"]) == (1, 2)


def _variant(key, gain, std):
    return {"key": key, "id": "inertia_error", "options": {"member": key.split("[")[1][:-1]}, "held": {},
            "bic_gain": gain, "params": {"factor": {"value": 0.5 if std == float("inf") else 1.3, "std": std}}}


def test_a_variant_at_an_end_of_its_range_is_listed_not_named():
    # the profile peaks at the parameter's bound (factor 0.5, infinite sigma): no finite interval
    from twin.diagnosis.log_diagnosis import LogDiagnosis, identified
    from twin.diagnosis.rules import EVIDENCE_MIN
    from twin.io.layouts import load_layout

    dx = LogDiagnosis.__new__(LogDiagnosis)
    dx.layout = load_layout("ev_two_speed_vehicle")
    wheel = dx.layout.members[-1].name
    key = f"inertia_error[{wheel}]"
    at_end, inside = _variant(key, 100.0, float("inf")), _variant(key, 30.0, 0.1)
    assert not identified(at_end) and identified(inside)
    # the strongest is unidentified: a runner-up may be the same difference, so none is named
    v = dx._verdict([at_end, inside])
    assert v["verdict"].label == "none" and v["candidate"] is None and v["unidentified"] == [at_end["key"]]
    # an identified variant stronger than an unidentified one is named, the other listed
    v = dx._verdict([_variant(key, 120.0, 0.1), at_end])
    assert v["verdict"].label == key and v["unidentified"] == [at_end["key"]]
    weak = _variant(key, EVIDENCE_MIN - 1, 0.1)
    v = dx._verdict([weak, at_end])
    assert v["verdict"].label == "none"
