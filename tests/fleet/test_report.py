"""The fleet report's statistics: the robust spread finds the unit a standard deviation would hide,
and the report counts verdicts and gathers each effect's parameters from the diagnoses' JSON."""

from __future__ import annotations

import numpy as np
import pytest

from twin.fleet.report import MAD_TO_SIGMA, OUTLIER_SIGMA, fleet_report, outliers, report_markdown, robust, safe_name
from twin.fleet.tasks import diagnosis_row, error_record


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


def test_safe_name():
    assert safe_name("backlash[input]") == "backlash_input" and safe_name("a+b[c,d]") == "a_b_c_d"
