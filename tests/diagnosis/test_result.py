"""The diagnosis result (its JSON both ways) and report.md, on hand-built results: no simulation."""

from __future__ import annotations

import json
import math

import pytest
from hand_results import CHANNELS, candidate, fitted, result

from twin.diagnosis.report import report_markdown, times, value_pm
from twin.diagnosis.result import DiagnosisResult, ValidationResult, VerdictKind

# the keys diagnosis.json has always had (docs/diagnosis.md, "What it reports")
LEGACY_KEYS = {"scenario", "recording", "drive", "noise_sigma", "autocorrelation_time_samples", "effective_samples",
               "mismatch", "mismatch_detail", "verdict", "chosen", "chosen_params", "chosen_score", "candidates",
               "calibration", "rms_before", "rms_calibrated", "rms_after", "remaining_mismatch", "unexplained",
               "indistinguishable", "simulations", "validation", "wall_time_s"}


def _pair_result():
    """velocity_jump with a compliant input shaft (its rotor share held), held out on another file."""
    jump = fitted("velocity_jump", {"event_interval_s": 0.0102}, {"event_interval_s": 0.0003})
    comp = fitted("shaft_compliance", {"stiffness_Nm_per_rad": 61.2, "damping_ratio": 0.05, "rotor_fraction": 0.5},
                  {"stiffness_Nm_per_rad": 1.4, "damping_ratio": 0.004}, options={"side": "input"},
                  fixed=("rotor_fraction",))
    pair = candidate((jump, comp), 5400.0, 18100.0)
    single = candidate((jump,), 5400.0 - 2 * math.log(40), 18900.0)   # 40 times less likely than the pair
    val = ValidationResult(recording="/data/rig/held_out.csv", rms_before=dict.fromkeys(CHANNELS, 4.0),
                           rms_calibrated=dict.fromkeys(CHANNELS, 2.0), rms_after=dict.fromkeys(CHANNELS, 1.0))
    return result(kind=VerdictKind.EFFECTS, chosen=pair, others=(single,), validation=val)


def test_to_json_round_trips_and_keeps_the_legacy_keys():
    r = _pair_result()
    d = json.loads(json.dumps(r.to_json()))
    assert DiagnosisResult.from_json(d) == r
    assert LEGACY_KEYS <= set(d)
    assert d["verdict"] == "velocity_jump+shaft_compliance[input]" == d["chosen"]
    assert d["verdict_detail"]["kind"] == "effects"
    assert [e["id"] for e in d["verdict_detail"]["effects"]] == ["velocity_jump", "shaft_compliance"]
    # the flat parameters as before: a pair keeps each effect under its label, with <name>_std entries
    comp = d["chosen_params"]["shaft_compliance[input]"]
    assert comp["options"] == {"side": "input"} and comp["stiffness_Nm_per_rad_std"] == 1.4
    assert "rotor_fraction" in comp and "rotor_fraction_std" not in comp
    assert d["mismatch"][0] == {"channel": "input_torque_Nm", "t_start_s": 2.01, "t_end_s": 2.35, "peak_sigma": 41.3}
    assert d["calibration"] == {"load": 0.012, "capacity:C_ru1": -0.002, "inertia:carrier": -0.04}
    assert d["validation"]["recording"] == "/data/rig/held_out.csv"


def test_round_trip_of_a_none_verdict_without_validation():
    r = result(kind=VerdictKind.NONE, chosen=candidate((), 0.0, 24000.0),
               others=(candidate((fitted("clutch_drag", {"drag_Nms_per_rad": 0.003}),), 4.0, 23990.0),))
    d = r.to_json()
    assert "validation" not in d and d["verdict"] == "none" and d["chosen_params"] == {}
    assert DiagnosisResult.from_json(json.loads(json.dumps(d))) == r


def test_report_of_a_two_effect_verdict_names_every_parameter_with_unit_and_uncertainty():
    r = _pair_result()
    md = report_markdown(r)
    assert md.startswith("# Diagnosis of recording.csv\n")
    assert "**Verdict: `velocity_jump` and `shaft_compliance[input]`.**" in md
    lines = md.splitlines()
    for e in r.chosen.effects:
        for p in e.params:
            (line,) = [ln for ln in lines if ln.strip().startswith(f"- {p.name} = ")]
            if p.fixed:
                assert "(fixed, not fitted)" in line and "±" not in line
            else:
                assert "±" in line and (p.unit == "1" or f" {p.unit}:" in line), line
    assert "event_interval_s = 0.01020 ± 0.00030 s:" in md
    assert "stiffness_Nm_per_rad = 61.2 ± 1.4 N m/rad:" in md
    assert "damping_ratio = 0.0500 ± 0.0040:" in md
    assert "rotor_fraction = 0.5 (fixed, not fitted):" in md
    # the evidence in words: chi-square 24000 -> 18100 over 18000 samples is 98% of the 6000 excess
    assert "explains 98% of the mismatch" in md and "from 1.33 to 1.01" in md
    assert "more than 10^6 times more likely than the calibrated twin alone" in md
    assert "the next-best explanation, `velocity_jump`, is 40 times less likely" in md
    assert "input_torque_Nm from 2.01 to 2.35 s (peak 41 noise sigma, dominant 12.5 Hz)" in md
    # the held-out recording by its own name, RMS 4 -> 1 on every channel
    assert "## Held-out check on held_out.csv" in md
    assert "held_out.csv was not used in the fit" in md and "cut the RMS by 75%" in md and "50% with the calibration" in md
    # calibration: the two that moved beyond half a prior sigma, the largest (in sigmas) first
    assert md.index("- inertia:carrier: -4.0%") < md.index("- load: +1.2%")
    assert "capacity:C_ru1:" not in md and "The other 1 parameter stayed" in md


def test_report_names_folders_when_the_held_out_file_has_the_fitted_ones_name():
    r = _pair_result()
    r = DiagnosisResult.from_json({**r.to_json(), "recording": "/bank/case_01/recording.csv",
                                   "validation": {**r.validation.to_json(), "recording": "/bank/case_02/recording.csv"}})
    md = report_markdown(r)
    assert "# Diagnosis of case_01/recording.csv" in md and "## Held-out check on case_02/recording.csv" in md


def test_report_shows_the_findings_beside_the_verdict():
    # docs/diagnosis.md: a finding is reported in diagnosis.json and in report.md, after the verdict
    from dataclasses import replace

    text = "the carrier inertia fits at +9.3%, 5 sigma outside its tolerance of +-3%"
    base = result(kind=VerdictKind.NONE, chosen=candidate((), 0.0, 24000.0))
    md = report_markdown(replace(base, findings=(text,)))
    assert f"\n- {text}\n" in md and md.index("**Verdict: none.**") < md.index("**Findings.**") < md.index(text)
    assert "**Findings.**" not in report_markdown(base)
    assert DiagnosisResult.from_json(replace(base, findings=(text,)).to_json()).findings == (text,)


def test_report_of_none_and_unexplained():
    drag = candidate((fitted("clutch_drag", {"drag_Nms_per_rad": 0.003}),), 4.0, 23990.0)
    md = report_markdown(result(kind=VerdictKind.NONE, chosen=candidate((), 0.0, 24000.0), others=(drag,)))
    assert "**Verdict: none.**" in md and "## Fitted parameters" not in md
    assert "The best candidate, `clutch_drag`, is 7.4 times more likely than the calibrated twin" in md
    assert "No held-out recording was given" in md
    note = "input_torque_Nm 2.000-2.400 s, peak 30.0 sigma"
    md = report_markdown(result(kind=VerdictKind.UNEXPLAINED, chosen=drag, unexplained=note))
    assert "**Verdict: unexplained.**" in md and note in md and "`clutch_drag`" in md


@pytest.mark.parametrize("delta, text", [(2 * math.log(40), "40 times"), (2 * math.log(3.14), "3.1 times"),
                                         (2 * math.log(1234), "1,200 times"), (1161576.0, "more than 10^6 times")])
def test_likelihood_ratio_in_words(delta, text):
    assert times(delta) == text


@pytest.mark.parametrize("v, sd, unit, text", [(49.86, 0.25, "N m/rad", "49.86 ± 0.25 N m/rad"),
                                               (0.0567, 0.0031, "1", "0.0567 ± 0.0031"),
                                               (2.1e-4, 1.3e-5, "rad", "(2.10 ± 0.13)e-4 rad"),
                                               (123.0, 17.0, "s", "123 ± 17 s"), (0.5, None, "1", "0.5")])
def test_value_with_uncertainty(v, sd, unit, text):
    assert value_pm(v, sd, unit) == text


def test_report_says_why_a_better_scoring_pair_was_not_chosen():
    # the pair adds 50 BIC units to the single's 1000: less than the 10% (100) a second effect must add
    comp = fitted("shaft_compliance", {"stiffness_Nm_per_rad": 52.4, "damping_ratio": 0.087, "rotor_fraction": 0.5},
                  options={"side": "output"}, fixed=("rotor_fraction",))
    # (the single still leaves a chi-square of 2.5 per sample, spread evenly)
    single = candidate((comp,), 1000.0, 45000.0)
    pair = candidate((comp, fitted("inertia_error", {"factor": 0.94}, options={"member": "carrier"})), 1050.0, 44000.0)
    md = report_markdown(result(kind=VerdictKind.EFFECTS, chosen=single, others=(pair,), base_chi2=90000.0,
                                unexplained="no window exceeds the noise; whitened reduced chi-square 2.50"))
    assert "`shaft_compliance[output]+inertia_error[carrier]` scores higher" in md
    assert "its second effect adds 50 BIC units, less than the 100 required" in md
    assert ("**Caveat:** the fit is not down to the noise (no window exceeds the noise; whitened reduced chi-square "
            "2.50), though no stretch of its residual stands out") in md
    # 90000 -> 45000 of an excess of 72000 over the 18000 samples
    assert "explains 62% of the mismatch" in md
