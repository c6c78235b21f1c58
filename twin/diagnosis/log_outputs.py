"""A diagnosed log's folder (``twin diagnose-log``): ``log_diagnosis.json`` (everything), the
per-segment table ``log_segments.csv`` and ``log_overlay.png`` (one shift: the log, the nominal and
the fitted twin). The inputs are read and the folder checked before the diagnosis starts; the
folder is written whole at the end (:mod:`twin.io.outputs`)."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

from twin.io.outputs import check_output_dir, staged_dir, write_json, write_text

FILES = ("log_diagnosis.json", "log_segments.csv", "log_overlay.png")


def _num(x, fmt=".6g") -> str:
    return "" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, fmt)


def segment_table(result: dict) -> list[dict]:
    """One row per segment: where it is, its calibration with 1 sigma, its noise, the best screened
    variant, the verdict's evidence and fitted parameters in it, and its held-out role and RMS."""
    key = result["verdict_candidate"]
    held = result.get("heldout", {})
    role = {i: "train" for i in held.get("train", [])} | {i: "test" for i in held.get("test", [])}
    rms = {(r["segment"], r["model"]): r.get("rms_rad_s", {}) for r in held.get("segments", [])}
    cal_names = sorted({n for s in result["segments"] for n in s.get("calibration", {})})
    quantities = sorted({q for s in result["segments"] for q in s.get("sigma_rad_s", {})})
    rows = []
    for s in result["segments"]:
        row = {"segment": s["index"], "kind": s["kind"], "label": s["label"], "t0_s": _num(s["t0_s"], ".4f"),
               "t1_s": _num(s["t1_s"], ".4f"), "event_s": _num(s["event_s"], ".4f"),
               "event_uncertainty_s": _num(s["event_uncertainty_s"], ".4f"), "skipped": s.get("skipped", "")}
        for n in cal_names:
            c = s.get("calibration", {}).get(n)
            row[n] = _num(c["value"]) if c else ""
            row[f"{n}_std"] = _num(c["std"]) if c else ""
        for q in quantities:
            row[f"sigma_{q}_rad_s"] = _num(s.get("sigma_rad_s", {}).get(q))
        row["best_screened"] = s.get("best_screened", "")
        row["best_screened_evidence"] = _num(s.get("best_screened_evidence"), ".2f")
        c = (s.get("candidates") or {}).get(key) if key else None
        row["verdict_bic_gain"] = _num(c["bic_gain"], ".2f") if c else ""
        for n, v in (c["values"].items() if c else ()):
            row[f"verdict_{n}"] = _num(v)
            row[f"verdict_{n}_std"] = _num(c["std"].get(n))
        row["verdict_appears"] = ("yes" if key in s.get("appears", []) else "no") if key and "skipped" not in s else ""
        row["heldout"] = role.get(s["index"], "")
        for m in ("nominal", "fitted" if key else "calibrated"):
            r = rms.get((s["index"], m), {})
            row[f"heldout_rms_{m}_rad_s"] = _num(math.sqrt(sum(v ** 2 for v in r.values()) / len(r))) if r else ""
        rows.append(row)
    return rows


def table_csv(rows: list[dict]) -> str:
    names = list(dict.fromkeys(k for r in rows for k in r))
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=names, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow(r)
    return buf.getvalue()


def write_log_diagnosis(out, result: dict, overlay: dict | None, *, force: bool = False) -> tuple[str, ...]:
    """Write the folder ``out`` whole."""
    from twin.report.log_plots import plot_segment_overlay

    files = ["log_diagnosis.json", "log_segments.csv"]
    fig = None
    if overlay is not None:
        fig = plot_segment_overlay(overlay, f"{Path(result['log']).name}: segment {overlay['segment']} "
                                            f"({overlay['label']}, from {overlay['t0_s']:.2f} s), verdict "
                                            f"{result['verdict']}")
        files.append("log_overlay.png")
    with staged_dir(out, force=force) as tmp:
        write_json(tmp / "log_diagnosis.json", result)
        write_text(tmp / "log_segments.csv", table_csv(segment_table(result)))
        if fig is not None:
            fig.savefig(tmp / "log_overlay.png", dpi=110)
    return tuple(files)


def diagnose_log_to_folder(scenario, log, channels, out, *, jobs: int = 2, force: bool = False,
                           progress=None) -> dict:
    """Read the log and its map, check ``out``, diagnose, write the folder; returns the result, the
    files written under ``files``."""
    from twin.diagnosis.log_diagnosis import LogDiagnosis

    check_output_dir(out, force=force, inputs=[scenario.path, log, channels])
    dx = LogDiagnosis(scenario, log, channels, jobs=jobs, progress=progress)   # bad input ends here
    result = dx.run()
    files = write_log_diagnosis(out, result, dx.overlay, force=force)
    return dict(result, files=list(files))
