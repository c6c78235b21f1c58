"""The fleet report's statistics: the robust spread finds the unit a standard deviation would hide,
and the report counts verdicts and gathers each effect's parameters from the diagnoses' JSON."""

from __future__ import annotations

import numpy as np
import pytest

from twin.fleet.report import MAD_TO_SIGMA, OUTLIER_SIGMA, fleet_report, outliers, report_markdown, robust, safe_name
from twin.fleet.tasks import diagnosis_row, error_record, log_row


def test_mad_sigma_estimates_a_normal_sigma():
    # For normal data 1.4826 MAD estimates sigma; its relative standard error is about
    # 1.17 / sqrt(n) (Rousseeuw & Croux 1993), 1.2% at n = 10000: within 5% with margin.
    x = np.random.default_rng(1).normal(3.0, 0.2, 10_000)
    s = robust(x)
    assert s["mad_sigma"] == pytest.approx(0.2, rel=0.05) and s["median"] == pytest.approx(3.0, abs=0.01)
    assert MAD_TO_SIGMA == pytest.approx(1 / 0.6744897501960817, rel=1e-4)   # 1 / Phi^-1(3/4)


def test_the_outlier_a_standard_deviation_would_hide_is_found():
    # 20 units near 1.0 (sigma 0.01) and three worn ones at 1.5: the three inflate the standard
    # deviation to about 0.17, so they sit under 3 standard deviations from the mean; the MAD is
    # set by the twenty, and the three stand out by about 50 robust sigmas.
    rng = np.random.default_rng(2)
    values = {f"U{i:02d}": float(v) for i, v in enumerate(rng.normal(1.0, 0.01, 20))}
    values.update({"W1": 1.5, "W2": 1.5, "W3": 1.5})
    x = np.array(list(values.values()))
    assert np.all(np.abs(x - x.mean()) < OUTLIER_SIGMA * x.std(ddof=1))
    found, note = outliers(values, "capacity")
    assert note is None and sorted(o["unit"] for o in found) == ["W1", "W2", "W3"]
    assert all(o["z"] > 30 for o in found)


def test_too_few_or_identical_units_are_not_scanned():
    assert outliers({"a": 1.0, "b": 2.0, "c": 3.0, "d": 4.0}, "p")[1].endswith("not scanned")
    found, note = outliers({k: 1.0 for k in "abcdef"}, "p")
    assert not found and "median absolute deviation 0" in note


def _diagnosis(verdict: str, kind: str, drag: float | None, load: float) -> dict:
    """The keys of a diagnosis.json that the fleet reads (twin.diagnosis.result.DiagnosisResult.to_json)."""
    effects = [] if drag is None else [{"id": "clutch_drag", "label": "clutch_drag", "options": {},
                                         "params": [{"name": "drag_Nms_per_rad", "value": drag, "unit": "N m s/rad",
                                                     "std": 0.001, "fixed": False}]}]
    chosen = "none" if drag is None else "clutch_drag"
    return {"verdict": verdict, "verdict_detail": {"kind": kind, "label": verdict, "effects": [], "tied": []},
            "chosen": chosen, "chosen_score": 0.0 if drag is None else 40.0, "simulations": 190,
            "findings": [], "candidates": [{"effect": chosen, "effects": effects}],
            "calibration_detail": [{"name": "load", "value": load, "prior_sigma": 0.006, "calibration_only": load}],
            "rms_before": {"input_speed_rpm": 1.0}, "rms_after": {"input_speed_rpm": 0.5}}


def test_fleet_report_counts_and_gathers():
    ds = [_diagnosis("clutch_drag", "effects", 0.02 + 0.001 * i, 0.001 * i) for i in range(6)]
    ds.append(_diagnosis("clutch_drag", "effects", 0.2, 0.002))        # a unit with ten times the drag
    ds.append(_diagnosis("none", "none", None, 0.003))
    records = [{"row": diagnosis_row(d), "detail": d} for d in ds] + [error_record("bad input: x.csv: data: ...")]
    units = [f"U{i}" for i in range(len(records))]
    rep = fleet_report(units, records)
    assert rep["verdicts"] == {"clutch_drag": 7, "none": 1} and rep["diagnosed"] == 8
    assert rep["errors"] == [{"unit": "U8", "error": "bad input: x.csv: data: ..."}]
    drag = rep["effects"]["clutch_drag"]["params"]["drag_Nms_per_rad"]
    assert drag["n"] == 7 and drag["values"]["U6"] == 0.2 and drag["uncertainty"]["U6"] == 0.001
    assert [(o["unit"], o["parameter"]) for o in rep["outliers"]] == [("U6", "clutch_drag.drag_Nms_per_rad")]
    assert rep["calibration"]["load"]["n"] == 8
    text = report_markdown(rep, {"clutch_drag": "effect_clutch_drag.png"})
    assert "| U6 | clutch_drag.drag_Nms_per_rad |" in text and "![clutch_drag](effect_clutch_drag.png)" in text
    row = diagnosis_row(ds[0])
    assert row["clutch_drag.drag_Nms_per_rad"] == 0.02 and row["clutch_drag.drag_Nms_per_rad.std"] == 0.001
    assert row["calibration.load"] == 0.0 and row["rms_after.input_speed_rpm"] == 0.5


def _log_diagnosis(drag: float | None, gain: float) -> dict:
    """The keys of a log_diagnosis.json that the fleet reads (twin.diagnosis.log_diagnosis.LogDiagnosis.run)."""
    segs = [{"kind": k} for k in ("shift", "steady", "shift", "shift")]
    held = {"train": [0, 1, 2], "test": [3], "mean_reduction_calibrated": 0.25,
            "reduction_calibrated": {"input_speed": 0.3, "output_speed": 0.2}}
    cal = {"gain": {"value": gain, "std": 0.01}, "offset_Nm": {"value": 1.5, "std": 0.5},
           "age:input_speed": {"value": 0.004, "std": 0.001}}
    if drag is None:
        return {"verdict": "none", "verdict_detail": {"kind": "none", "label": "none", "effects": [], "tied": []},
                "verdict_candidate": None, "verdict_replicated": None, "verdict_not_replicated": None,
                "candidates": [], "simulations": 900, "segments": segs, "heldout": held, "calibration": cal}
    held.update(mean_reduction_fitted=0.5, reduction_fitted={"input_speed": 0.6, "output_speed": 0.4})
    eff = {"id": "clutch_drag", "values": {"drag_Nms_per_rad": drag}, "options": {}}
    return {"verdict": "clutch_drag", "verdict_detail": {"kind": "effects", "label": "clutch_drag", "effects": [eff],
                                                          "tied": []},
            "verdict_candidate": "clutch_drag", "verdict_replicated": True, "verdict_not_replicated": None,
            "candidates": [{"key": "clutch_drag", "bic_gain": 30.0,
                            "params": {"drag_Nms_per_rad": {"value": drag, "std": 0.002}}}],
            "unidentified": ["load_viscous", "backlash[input]"],
            "simulations": 900, "segments": segs, "heldout": held, "calibration": cal}


def test_fleet_report_counts_recordings_and_logs_alike():
    """A recording's and a log's named effect are one effect across the fleet; each verdict counted
    once whatever was diagnosed; a log's calibration (as fitted) apart from a recording's (a change)."""
    recs = [{"row": diagnosis_row(d), "detail": d} for d in (_diagnosis("clutch_drag", "effects", 0.02, 0.001),
                                                               _diagnosis("none", "none", None, 0.002))]
    logs = [{"row": log_row(d), "detail": d} for d in (_log_diagnosis(0.03, 0.95), _log_diagnosis(None, 1.05))]
    rep = fleet_report(["U1", "U2", "V1", "V2"], recs + logs, sources=["recording"] * 2 + ["log"] * 2)
    assert rep["verdicts"] == {"clutch_drag": 2, "none": 2} and (rep["recordings"], rep["logs"]) == (2, 2)
    drag = rep["effects"]["clutch_drag"]
    assert drag["units"] == ["U1", "V1"] and drag["params"]["drag_Nms_per_rad"]["values"] == {"U1": 0.02, "V1": 0.03}
    assert drag["params"]["drag_Nms_per_rad"]["uncertainty"]["V1"] == 0.002
    assert set(rep["calibration"]) == {"load"} and rep["calibration"]["load"]["n"] == 2
    assert set(rep["log_calibration"]) == {"gain", "offset_Nm"}   # a signal's age is timing, not the vehicle
    assert rep["log_calibration"]["gain"]["values"] == {"V1": 0.95, "V2": 1.05}
    assert "2 recording(s), 2 log(s)" in report_markdown(rep, {})
    # the held-out reduction of the model the verdict names: the fitted one with an effect, else the calibration's
    named, plain = logs[0]["row"], logs[1]["row"]
    assert (named["heldout_model"], named["heldout_reduction"], named["heldout_reduction.input_speed"]) == \
        ("fitted", 0.5, 0.6)
    assert (plain["heldout_model"], plain["heldout_reduction"], plain["score"]) == ("calibrated", 0.25, None)
    assert (named["segments"], named["shifts"], named["score"], named["replicated"]) == (4, 3, 30.0, True)
    # a variant whose fit runs to an end of its range is listed, never named (an older JSON has no key)
    assert (named["unidentified"], plain["unidentified"]) == ("load_viscous; backlash[input]", None)
    assert named["clutch_drag.drag_Nms_per_rad"] == 0.03 and named["clutch_drag.drag_Nms_per_rad.std"] == 0.002
    assert named["log_calibration.gain"] == 0.95 and "log_calibration.age:input_speed" not in named


def test_safe_name():
    assert safe_name("backlash[input]") == "backlash_input" and safe_name("a+b[c,d]") == "a_b_c_d"
