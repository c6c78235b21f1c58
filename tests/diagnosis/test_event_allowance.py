"""The event model: engagement segments, the noise inflated inside them, and the allowance rule
(twin.diagnosis.stats, twin.diagnosis.search, twin.diagnosis.allowance)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from twin.diagnosis.allowance import allowance_from
from twin.diagnosis.rules import EVENT_ALLOWANCE, EVENT_LEAD_S, EVENT_SEGMENTS_S
from twin.diagnosis.stats import engagement_segments, engagement_windows, segment_masks


def _exp(*shift_times):
    return SimpleNamespace(spec=SimpleNamespace(shifts=tuple(SimpleNamespace(t_s=t) for t in shift_times)))


def test_segments_run_from_the_command_to_each_edge_after_the_lock():
    (seg,) = engagement_segments(_exp(2.0), (2.09,))
    edges = [2.0 - EVENT_LEAD_S] + [2.09 + e for e in EVENT_SEGMENTS_S]
    assert np.ravel(seg) == pytest.approx(np.ravel(list(zip(edges[:-1], edges[1:]))), abs=1e-12)
    assert engagement_windows(_exp(2.0), (2.09,)) == [seg[0]]


def test_a_lock_that_never_closes_counts_from_the_command():
    (seg,) = engagement_segments(_exp(2.0), (None,))
    assert seg[0] == pytest.approx((2.0 - EVENT_LEAD_S, 2.0 + EVENT_SEGMENTS_S[0]))


def test_segments_stop_where_the_next_shift_begins():
    first, second = engagement_segments(_exp(2.0, 2.3), (2.09, 2.35))
    assert max(t1 for _, t1 in first) == pytest.approx(2.3 - EVENT_LEAD_S)
    assert second[0][0] == pytest.approx(2.3 - EVENT_LEAD_S)


def test_masks_are_disjoint_and_cover_the_segments():
    t = np.arange(0.0, 6.0, 1e-3)
    segments = engagement_segments(_exp(2.0, 4.0), (2.0925, 4.065))
    masks = segment_masks(t, segments)
    assert len(masks) == len(EVENT_SEGMENTS_S)
    total = np.sum(masks, axis=0)
    assert total.max() == 1   # no sample in two segments
    lo, hi = 2.0 - EVENT_LEAD_S, 2.0925 + EVENT_SEGMENTS_S[-1]
    inside = (t >= lo) & (t <= hi)
    assert np.array_equal(total[(t > 1.0) & (t < 3.5)].astype(bool), inside[(t > 1.0) & (t < 3.5)])


def test_the_allowance_is_the_largest_training_excess():
    excess = [{"a": [4.0, -0.5], "b": [0.2, 1.0]}, {"a": [9.0, -0.1], "b": [-1.0, 0.25]}]
    assert allowance_from(excess) == {"a": [3.0, 0.0], "b": [round(math.sqrt(0.2), 2), 1.0]}


def test_the_recorded_allowance_falls_off_after_the_lock():
    # the speed loop settles the state a different engagement leaves: the excess decays by segment
    for c, a in EVENT_ALLOWANCE.items():
        assert len(a) == len(EVENT_SEGMENTS_S)
        assert all(x >= y for x, y in zip(a, a[1:])), c


@pytest.mark.slow
def test_the_allowance_covers_stepped_recordings_it_was_not_measured_on(tmp_path):
    # The stepped rig (its own stepping, Stribeck friction and lock logic, 1 kHz PI, shift jitter)
    # with no effect, seed 7100: neither the allowance's recordings (7000-7002) nor the bank's
    # (2018000 on). Its calibrated twin's excess variance in every engagement segment is within the
    # allowance (one noise variance of slack for the scatter of a segment's mean square); with it
    # the engagements are not `unexplained`, without it they are (docs/diagnosis.md, "The
    # model-form allowance"; measured: 41.7 and 102.9 noise variances in the first segment against
    # 135.7 and 296.5).
    from twin.diagnosis.allowance import excess_variance
    from twin.diagnosis.verdict import diagnose
    from twin.io.recording import write_recording
    from twin.io.scenario import load_scenario
    from twin.rig import zoo

    scenario = load_scenario("bench_base")
    rec, _ = zoo.record("stepped", scenario, (), seed=7100)
    path = tmp_path / "stepped.csv"
    write_recording(path, rec)
    excess = excess_variance(scenario, path)
    for c, a in EVENT_ALLOWANCE.items():
        assert all(e <= aj**2 + 1.0 for e, aj in zip(excess[c], a)), (c, excess[c], a)
    measured, _ = diagnose(scenario, path)
    assert measured.verdict.label != "unexplained", measured.unexplained
    level = measured.residual_level
    assert level["event_allowance_sigma"] == {c: list(a) for c, a in EVENT_ALLOWANCE.items()}
    assert len(level["engagement_segments_s"]) == len(scenario.spec.shifts)
    without, _ = diagnose(scenario, path, allowance={})
    assert without.verdict.label == "unexplained"



def test_the_evidence_form_buys_is_the_largest_per_engagement():
    # MODEL_FORM_EVIDENCE (twin.diagnosis.rules): the best candidate's evidence, the largest over
    # the training recordings, per engagement; held-out rows do not count, and a recording whose
    # candidates all lose counts as 0 (docs/diagnosis.md, "The evidence an effect needs").
    from twin.diagnosis.allowance import model_form_evidence
    from twin.diagnosis.rules import EVIDENCE_MIN, MODEL_FORM_EVIDENCE, evidence_needed

    rows = [{"group": "train", "candidates": {"a": 41.0, "b": 9.0}},
            {"group": "train", "candidates": {"a": -4.0}},
            {"group": "train", "candidates": {}},
            {"group": "held-out", "candidates": {"a": 900.0}}]
    assert model_form_evidence(rows, 2) == 20.5
    assert model_form_evidence([r for r in rows[1:3]], 2) == 0.0
    assert model_form_evidence(rows[3:], 2) is None
    # rounded up, so that the recording that sets the threshold does not pass it (105.82 over two
    # engagements is 52.91: 53.0, not 52.9)
    assert model_form_evidence([{"group": "train", "candidates": {"a": 105.82}}], 2) == 53.0
    # the shipped threshold covers the training recording that set it (clutch_lag, stepped seed 9004:
    # 105.823 over bench_base's two engagements; twin.diagnosis.rules)
    assert evidence_needed(2) >= 105.82328
    # the threshold grows with the engagements and never falls below "very strong"
    assert evidence_needed(0) == EVIDENCE_MIN
    assert evidence_needed(2) == 2 * MODEL_FORM_EVIDENCE > EVIDENCE_MIN


def test_the_evidence_form_buys_each_effect():
    # model_form_evidence_by_effect (twin.diagnosis.allowance): per effect id, over all its
    # variants, the largest evidence of a single candidate on a training recording, per engagement;
    # pairs and held-out rows do not count (docs/diagnosis.md, "A threshold per effect").
    from twin.diagnosis.allowance import model_form_evidence_by_effect

    rows = [{"group": "train", "candidates": {"a[x]": 41.0, "a[y]": 50.0, "b": -9.0, "a[x]+b": 80.0},
             "candidate_effects": {"a[x]": ["a"], "a[y]": ["a"], "b": ["b"], "a[x]+b": ["a", "b"]}},
            {"group": "train", "candidates": {"b": 3.0}, "candidate_effects": {"b": ["b"]}},
            {"group": "held-out", "candidates": {"c": 900.0}, "candidate_effects": {"c": ["c"]}}]
    assert model_form_evidence_by_effect(rows, 2) == {"a": 25.0, "b": 1.5}
    assert model_form_evidence_by_effect(rows[2:], 2) == {}
