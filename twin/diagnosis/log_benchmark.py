"""The whole-log diagnosis scored over a folder of vehicle logs (``twin benchmark-logs``), made by
``twin testbench --vehicle-logs DIR --answers FILE``.

Every log is diagnosed from its MF4 file and its channel map alone (:mod:`twin.diagnosis.log_diagnosis`);
the answer key is opened afterwards, only to score. Per log:

- **the verdict** against the key's effects: correct when it names the key's effect ids (options
  aside; an ``indistinguishable`` verdict by its best model), ``none`` for a log without effects;
  the verdict names one effect at most, so a log with two is scored for the record only;
- **the effect's signature**: the key's effects added to each diagnosed shift's calibrated twin,
  the calibration re-adjusted linearly as a candidate's is, and the largest change they make to
  any compared signal, in that segment's noise sigmas (its calibrated twin's residual RMS); a
  single-effect log counts toward the identification target above ``SIGNATURE_MIN`` sigma, as a
  bank case does (:mod:`twin.diagnosis.benchmark`);
- **the calibration against the key**: the torque estimate's gain and offset and the vehicle's
  mass, each as (fitted - true) / its 1 sigma, and whether the per-segment estimates agree
  (the chi-square test of :func:`twin.diagnosis.log_fit.consistency`);
- **the held-out shifts**: the mean over signals of the residual RMS reduction against the nominal
  twin (:mod:`twin.diagnosis.log_heldout`);
- the wall time, and per shift.
"""

from __future__ import annotations

import json
import statistics
from pathlib import Path

import numpy as np

from twin.diagnosis.benchmark import SIGNATURE_MIN, pct
from twin.diagnosis.log_fit import Evaluator
from twin.diagnosis.result import VerdictKind
from twin.effects import EffectInstance, check_instance
from twin.errors import TwinInputError
from twin.progress import progress_of

HELDOUT_TARGET = 0.5   # held-out shifts at least this much lower in residual RMS than the nominal twin


def _truth(answer: dict) -> tuple[str, str]:
    effects = answer.get("effects", [])
    kind = "none" if not effects else "single" if len(effects) == 1 else "pair"
    return kind, "+".join(sorted(e["id"] for e in effects)) or "none"


def _verdict_ids(result: dict) -> str:
    v = result["verdict_detail"]
    if v["kind"] in (VerdictKind.NONE.value, VerdictKind.UNEXPLAINED.value):
        return v["kind"]
    return "+".join(sorted(e["id"] for e in v["effects"]))


def signature(dx, effects: list, ev: Evaluator) -> float:
    """The key's effects' largest change to a compared signal of any diagnosed shift, in noise sigmas,
    after the calibration's linear re-adjustment (module docstring)."""
    shifts = [i for i, s in enumerate(dx.segments) if s.kind == "shift" and i in dx.fits]
    if not effects or not shifts:
        return 0.0
    sims = ev.many([dx.fits[i].task(dx.fits[i].cal.z, effects) for i in shifts])
    peak = 0.0
    for i, sim in zip(shifts, sims):
        fit = dx.fits[i]
        if sim is None:
            continue
        res, _ = fit.residuals(sim, effects)
        r = np.concatenate([res[q] for q in fit.n])
        r_with = r + fit.J @ fit.linear_step(r)
        base_res, _ = fit.residuals(fit.cal.sim)
        b = np.concatenate([base_res[q] for q in fit.n])
        r_base = b + fit.J @ fit.linear_step(b)
        peak = max(peak, float(np.max(np.abs(r_with - r_base))))
    return peak


def _z(fitted: dict | None, truth: float) -> float | None:
    if not fitted or fitted.get("value") is None or not fitted.get("std"):
        return None
    return (fitted["value"] - truth) / fitted["std"]


def score_log(result: dict, answer: dict, signature_sigma: float, nominal_mass_kg: float | None) -> dict:
    kind, truth = _truth(answer)
    cal = result["calibration"]
    est = answer["sensors"]["torque_estimate"]
    cand = next((c for c in result["candidates"] if c["key"] == result["verdict_candidate"]), None)
    best = max(result["candidates"], key=lambda c: c["bic_gain"], default=None)
    held = result.get("heldout", {})
    n_shifts = sum(1 for s in result["segments"] if s["kind"] == "shift")
    mass = None
    if nominal_mass_kg and "mass" in cal:
        mass = _z(cal["mass"], answer["truth"]["vehicle"]["mass_kg"] / nominal_mass_kg)
    return {"log": Path(result["log"]).name, "kind": kind, "truth": truth,
            "truth_detail": [EffectInstance(e["id"], e["values"], e["options"]).label() for e in answer["effects"]],
            "truth_values": [e["values"] for e in answer["effects"]],
            "verdict": result["verdict"], "correct": _verdict_ids(result) == truth, "signature_sigma": signature_sigma,
            "verdict_params": cand["params"] if cand else None,
            "verdict_params_agree": all(p["agree"] is not False for p in cand["params"].values()) if cand else None,
            "gain_z": _z(cal.get("gain"), est["gain"]), "offset_z": _z(cal.get("offset_Nm"), est["offset_Nm"]),
            "mass_z": mass, "calibration_agree": {k: v["agree"] for k, v in cal.items() if v.get("agree") is not None},
            "heldout_reduction": held.get("mean_reduction_fitted") if cand else held.get("mean_reduction_calibrated"),
            "heldout_reduction_calibrated": held.get("mean_reduction_calibrated"),
            "shifts": n_shifts, "shifts_key": len(answer["shifts"]), "segments": len(result["segments"]),
            # the best variant's log-level BIC gain, named or not, and its replication on the held-out
            # shifts: what a difference of form buys on a log without an effect
            "best_variant": best["key"] if best else None, "best_bic_gain": best["bic_gain"] if best else None,
            "replication_bic_gain": (result.get("replication") or {}).get("bic_gain"),
            "unidentified": list(result.get("unidentified", [])),
            "wall_time_s": result["wall_time_s"], "wall_per_shift_s": result["wall_time_s"] / max(n_shifts, 1)}


def summary(rows: list[dict]) -> dict:
    def share(sel, key="correct"):
        return (sum(bool(r[key]) for r in sel) / len(sel)) if sel else None

    singles = [r for r in rows if r["kind"] == "single"]
    visible = [r for r in singles if r["signature_sigma"] > SIGNATURE_MIN]
    nones = [r for r in rows if r["kind"] == "none"]
    red = [r["heldout_reduction"] for r in rows if r["heldout_reduction"] is not None]
    agree = [r for r in rows if r["verdict_params_agree"] is not None]
    zs = {k: [abs(r[k]) for r in rows if r[k] is not None] for k in ("gain_z", "offset_z", "mass_z")}
    return {"logs": len(rows), "top1_single_visible": share(visible), "n_single_visible": len(visible),
            "top1_single_all": share(singles), "n_single": len(singles),
            "false_positives_none": sum(not r["correct"] for r in nones), "n_none": len(nones),
            "pairs": sum(r["kind"] == "pair" for r in rows),
            "verdict_params_agree": share(agree, "verdict_params_agree"), "n_verdict_params": len(agree),
            "within_3_sigma": {k: (sum(z <= 3 for z in v) / len(v)) if v else None for k, v in zs.items()},
            "median_heldout_reduction": statistics.median(red) if red else None,
            "heldout_at_target": (sum(x >= HELDOUT_TARGET for x in red) / len(red)) if red else None,
            "median_wall_s": statistics.median(r["wall_time_s"] for r in rows) if rows else None,
            "median_wall_per_shift_s": statistics.median(r["wall_per_shift_s"] for r in rows) if rows else None,
            "rows": rows}


def run_log_benchmark(folder, answers, scenario, *, limit: int | None = None, jobs: int = 2, progress=None) -> dict:
    """Diagnose every log of ``folder`` (its ``logs.json``), then score against ``answers``."""
    from twin.diagnosis.log_diagnosis import LogDiagnosis

    folder = Path(folder)
    try:
        index = json.loads((folder / "logs.json").read_text())
        entries = index["logs"][:limit]
    except (OSError, ValueError, KeyError, TypeError):
        raise TwinInputError(str(folder), "logs.json", "expected a folder of vehicle logs with its logs.json (made by "
                             "twin testbench --vehicle-logs)") from None
    if not Path(answers).is_file():
        raise TwinInputError(str(answers), "--answers", "expected the vehicle logs' answer key file")
    models = {e.get("model") for e in entries}
    if models != {scenario.layout.name}:
        raise TwinInputError(str(scenario.path), "model", f"the logs are of {', '.join(sorted(map(str, models)))}; "
                             f"expected a scenario of that model, got {scenario.layout.name}")
    done = []
    task = progress_of(progress).task("logs", total=len(entries), unit="log")
    for e in entries:
        dx = LogDiagnosis(scenario, folder / e["log"], folder / e["channels"], jobs=jobs, progress=progress)
        result = dx.run()
        done.append((e, dx, result))
        task.update(1, last=f"{e['log']} {result['verdict']}")
    task.close()
    try:
        key = json.loads(Path(answers).read_text())["logs"]   # opened only now, to score
    except (ValueError, KeyError, TypeError):
        raise TwinInputError(str(answers), "logs", "expected the JSON answer key of twin testbench --vehicle-logs") \
            from None
    layout = scenario.layout
    nominal_mass = layout.vehicle.mass_kg if layout.vehicle is not None else None
    rows = []
    ev = Evaluator(scenario, jobs=jobs)
    try:
        for e, dx, result in done:
            answer = key[e["log"]]
            effects = [check_instance(EffectInstance(x["id"], x["values"], x["options"]), layout, "answer key", x["id"])
                       for x in answer["effects"]]
            rows.append(score_log(result, answer, signature(dx, effects, ev), nominal_mass))
    finally:
        ev.close()
    return summary(rows)


def table(scored: dict) -> str:
    def num(x, fmt=".1f"):
        return "n/a" if x is None else format(x, fmt)

    w = scored["within_3_sigma"]
    lines = ["| measure | value | target |", "|---|---|---|",
             f"| top-1, single effects above {SIGNATURE_MIN:g} sigma (n={scored['n_single_visible']}) | "
             f"{pct(scored['top1_single_visible'])} | >= 90% |",
             f"| top-1, all single effects (n={scored['n_single']}) | {pct(scored['top1_single_all'])} | - |",
             f"| false positives on no-effect logs | {scored['false_positives_none']} of {scored['n_none']} | "
             "<= 1 in 20 |",
             f"| logs with two effects (one named at most) | {scored['pairs']} | - |",
             f"| verdict's parameters agree across shifts (n={scored['n_verdict_params']}) | "
             f"{pct(scored['verdict_params_agree'])} | - |",
             f"| torque gain / offset / mass within 3 sigma of the key | {pct(w['gain_z'])} / {pct(w['offset_z'])} / "
             f"{pct(w['mass_z'])} | - |",
             f"| median held-out RMS reduction against the nominal twin | {pct(scored['median_heldout_reduction'])} | "
             f">= {pct(HELDOUT_TARGET)} |",
             f"| logs with held-out shifts at the target | {pct(scored['heldout_at_target'])} | - |",
             f"| wall time per log, median (per shift) | {num(scored['median_wall_s'])} s "
             f"({num(scored['median_wall_per_shift_s'])} s) | 30 shifts in 5 min: 10 s a shift |",
             "", "| log | truth | verdict | signature (sigma) | held-out reduction | gain z | offset z | mass z | "
                 "shifts | wall (s) |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in scored["rows"]:
        lines.append(f"| {r['log']} | {', '.join(r['truth_detail']) or 'none'} | {r['verdict']}"
                     f"{'' if r['correct'] else ' (wrong)'} | {r['signature_sigma']:.1f} | "
                     f"{pct(r['heldout_reduction'])} | {num(r['gain_z'])} | {num(r['offset_z'])} | {num(r['mass_z'])} | "
                     f"{r['shifts']} of {r['shifts_key']} | {r['wall_time_s']:.0f} |")
    return "\n".join(lines)
