"""The scored diagnosis benchmark over a bank made by ``twin testbench --bank``.

The diagnosis reads only each case's ``scenario.toml``, ``recording.csv`` and ``validation.csv``;
the answer key is opened afterwards, only to score. Beside the diagnosis stands the
calibration-only baseline (refit the toleranced nominal parameters with scipy, no new physics),
whose held-out RMS is computed in the same run.
"""

from __future__ import annotations

import json
import statistics
from pathlib import Path

from twin.diagnosis.experiment import experiment
from twin.diagnosis.result import DiagnosisResult, VerdictKind, reduction
from twin.diagnosis.verdict import diagnose
from twin.io.scenario import load_scenario
from twin.progress import progress_of

SIGNATURE_MIN = 3.0   # a case counts toward the identification target above this many noise sigma


def _truth_label(answer: dict) -> str:
    if answer["kind"] == "none":
        return "none"
    if answer["kind"] == "out_of_library":
        return "unexplained"
    return "+".join(sorted(e["id"] for e in answer["effects"]))


def _verdict_ids(result: DiagnosisResult) -> str:
    """The verdict as the truth labels read it: ``none``, ``unexplained`` or the sorted effect ids."""
    v = result.verdict
    if v.kind in (VerdictKind.NONE, VerdictKind.UNEXPLAINED):
        return v.kind.value
    return "+".join(v.ids)


def _param_errors(result: DiagnosisResult, answer: dict) -> list[float]:
    """Relative error of every fitted parameter of a correctly named single effect."""
    if answer["kind"] != "single" or _verdict_ids(result) != _truth_label(answer):
        return []
    truth = answer["effects"][0]["values"]
    (fitted,) = result.chosen.effects
    out = []
    for p in fitted.params:
        v = truth.get(p.name)
        if v is not None and not p.fixed and v != 0:
            out.append(abs(p.value - v) / abs(v))
    return out


def _reduction(before: dict, after: dict) -> float:
    """Mean over channels of the fractional RMS reduction."""
    return statistics.mean(reduction(before, after).values())


def run_benchmark(bank_dir: Path, answers_file: Path, *, limit: int | None = None, jobs: int = 2,
                  progress=None, options: dict | None = None) -> dict:
    """Diagnose every case of the bank, then score; ``progress`` (:mod:`twin.progress`) counts the
    cases and, within each, the diagnosis's stages. ``options`` go to every diagnosis
    (twin.diagnosis.verdict.diagnose: ``allowance``, ``fit_sensors``)."""
    from twin.errors import TwinInputError

    if not (Path(bank_dir) / "cases").is_dir():
        raise TwinInputError(str(bank_dir), "--bank", "expected a bank folder with cases/ (made by twin testbench --bank)")
    if not Path(answers_file).is_file():
        raise TwinInputError(str(answers_file), "--answers", "expected the bank's answer key file")
    cases = sorted(p for p in (Path(bank_dir) / "cases").iterdir() if p.is_dir())[:limit]
    check_bank(cases, answers_file)
    results = {}
    task = progress_of(progress).task("benchmark", total=len(cases), unit="case")
    for folder in cases:
        scenario = load_scenario(folder / "scenario.toml")
        res, _ = diagnose(scenario, folder / "recording.csv", validate_path=folder / "validation.csv", jobs=jobs,
                          progress=progress, **(options or {}))
        results[folder.name] = res
        task.update(1, last=f"{folder.name} {res.verdict.label}")
    task.close()
    return score(results, _answer_cases(answers_file))   # the key's answers read only now, to score


def _answer_cases(answers_file: Path) -> dict:
    from twin.errors import TwinInputError

    try:
        cases = json.loads(Path(answers_file).read_text())["cases"]
    except (ValueError, KeyError, TypeError, UnicodeDecodeError):
        cases = None
    if not isinstance(cases, dict):
        raise TwinInputError(str(answers_file), "cases", "expected the JSON answer key of twin testbench --bank")
    return cases


def check_bank(cases: list[Path], answers_file: Path) -> None:
    """Every case's scenario, recording and held-out recording checked as twin diagnose checks them,
    and the answer key's form (an entry for every case), before any diagnosis. What the key says of a
    case is not read here: it is opened again, to score, only after the diagnoses."""
    from twin.errors import TwinInputError

    if not cases:
        raise TwinInputError(str(answers_file), "--bank", "expected at least one case folder in the bank's cases/")
    missing = [c.name for c in cases if c.name not in _answer_cases(answers_file)]
    if missing:
        raise TwinInputError(str(answers_file), "cases", f"expected an answer for every case of the bank; none for "
                             f"{', '.join(missing[:3])}{' ...' if len(missing) > 3 else ''}")
    for folder in cases:
        scenario = load_scenario(folder / "scenario.toml")
        for name in ("recording.csv", "validation.csv"):
            experiment(scenario, folder / name)


def score(results: dict[str, DiagnosisResult], answers: dict) -> dict:
    """Score diagnoses (case id -> result) against the answer key's cases (case id -> answer).

    A verdict is correct when it names the truth's effect ids (options aside; an
    ``indistinguishable`` verdict by its best model): ``none`` for a no-effect case,
    ``unexplained`` for an out-of-library case, both ids for a pair."""
    rows = []
    for cid, res in results.items():
        a = answers[cid]
        sig = max(a["signature_sigma"].values()) if a["signature_sigma"] else 0.0
        truth = _truth_label(a)
        val = res.validation
        rows.append({
            "case": cid, "kind": a["kind"], "level": a["level"], "truth": truth,
            "truth_detail": [f"{e['id']}{e['options'] or ''}" for e in a["effects"]] or truth,
            "verdict": res.verdict.label, "verdict_kind": res.verdict.kind.value,
            "correct": _verdict_ids(res) == truth, "signature_sigma": sig,
            "param_rel_errors": _param_errors(res, a),
            "heldout_reduction": _reduction(val.rms_before, val.rms_after) if val else None,
            "heldout_reduction_baseline": _reduction(val.rms_before, val.rms_calibrated) if val else None,
            "wall_time_s": res.wall_time_s, "variant": a.get("variant", "bench"),
            "findings": len(res.findings),   # implausible calibrations (or sensors), each a claim in its own right
            # every candidate's evidence over the calibrated twin, to read the verdict's margins off
            "candidates": {c.label: c.score for c in res.candidates if c.effects},
            "candidates_steady": {c.label: c.steady_score for c in res.candidates if c.effects},
        })
    out = _summary(rows)
    out["per_variant"] = {v: {k: x for k, x in _summary([r for r in rows if r["variant"] == v]).items() if k != "rows"}
                          for v in sorted({r["variant"] for r in rows})}
    return out


def _summary(rows: list[dict]) -> dict:
    """The benchmark's measures over some of its rows."""

    def share(sel):
        return (sum(r["correct"] for r in sel) / len(sel)) if sel else None

    singles = [r for r in rows if r["kind"] == "single"]
    visible = [r for r in singles if r["signature_sigma"] > SIGNATURE_MIN]
    per_effect = {}
    for r in singles:
        per_effect.setdefault(r["truth"], {})[r["level"]] = {"correct": r["correct"], "verdict": r["verdict"],
                                                             "signature_sigma": r["signature_sigma"]}
    nones = [r for r in rows if r["kind"] == "none"]
    ool = [r for r in rows if r["kind"] == "out_of_library"]
    pairs = [r for r in rows if r["kind"] == "pair"]
    errs = [e for r in rows for e in r["param_rel_errors"]]
    red = [r["heldout_reduction"] for r in rows if r["heldout_reduction"] is not None and r["kind"] != "none"]
    red_b = [r["heldout_reduction_baseline"] for r in rows if r["heldout_reduction_baseline"] is not None
             and r["kind"] != "none"]
    walls = [r["wall_time_s"] for r in rows]
    return {
        "cases": len(rows),
        "top1_single_visible": share(visible), "n_single_visible": len(visible),
        "top1_single_all": share(singles), "n_single": len(singles),
        "false_positive_rate_none": (1 - share(nones)) if nones else None, "n_none": len(nones),
        "finding_rate_none": (sum(r.get("findings", 0) > 0 for r in nones) / len(nones)) if nones else None,
        "unexplained_rate_out_of_library": share(ool), "n_out_of_library": len(ool),
        "pairs_correct": share(pairs), "n_pairs": len(pairs),
        "median_param_rel_error": statistics.median(errs) if errs else None,
        "median_heldout_rms_reduction": statistics.median(red) if red else None,
        "median_heldout_rms_reduction_baseline": statistics.median(red_b) if red_b else None,
        "median_wall_s": statistics.median(walls) if walls else None, "max_wall_s": max(walls) if walls else None,
        "per_effect": per_effect, "rows": rows,
    }


def pct(x):
    return "n/a" if x is None else f"{100 * x:.0f}%"


def variant_table(scored: dict) -> str:
    """The measures per rig variant beside the pooled ones."""
    per = scored.get("per_variant", {})
    cols = list(per) + ["pooled"]
    data = dict(per, pooled=scored)
    rows = [("top-1, singles above 3 sigma", "top1_single_visible", "n_single_visible"),
            ("false positives, no effect", "false_positive_rate_none", "n_none"),
            ("no effect, with a finding", "finding_rate_none", "n_none"),
            ("`unexplained`, out of library", "unexplained_rate_out_of_library", "n_out_of_library"),
            ("pairs named in full", "pairs_correct", "n_pairs")]
    lines = ["| measure | " + " | ".join(cols) + " |", "|---|" + "---|" * len(cols)]
    for label, key, n in rows:
        lines.append(f"| {label} | " + " | ".join(f"{pct(data[c][key])} (n={data[c][n]})" for c in cols) + " |")
    med = [data[c]["median_heldout_rms_reduction"] for c in cols]
    lines.append("| median held-out RMS reduction | " + " | ".join(pct(m) for m in med) + " |")
    base = [data[c]["median_heldout_rms_reduction_baseline"] for c in cols]
    lines.append("| ... calibration-only baseline | " + " | ".join(pct(m) for m in base) + " |")
    walls = [data[c]["median_wall_s"] for c in cols]
    lines.append("| median wall time per case | " + " | ".join("n/a" if w is None else f"{w:.1f} s" for w in walls) + " |")
    return "\n".join(lines)


def table(scored: dict) -> str:
    e = scored["median_param_rel_error"]
    err = "n/a" if e is None else f"{e:.2f}"
    lines = ["| measure | diagnosis | calibration-only baseline |", "|---|---|---|",
             f"| top-1, single effects above {SIGNATURE_MIN:g} sigma (n={scored['n_single_visible']}) | "
             f"{pct(scored['top1_single_visible'])} | 0% (names no physics) |",
             f"| top-1, all single effects (n={scored['n_single']}) | {pct(scored['top1_single_all'])} | 0% |",
             f"| false positives on no-effect cases (n={scored['n_none']}) | {pct(scored['false_positive_rate_none'])} | 0% |",
             f"| no-effect cases with a finding (a calibration or sensor far off) (n={scored['n_none']}) | "
             f"{pct(scored.get('finding_rate_none'))} | - |",
             f"| `unexplained` on out-of-library cases (n={scored['n_out_of_library']}) | "
             f"{pct(scored['unexplained_rate_out_of_library'])} | 0% |",
             f"| both effects named, two-effect cases (n={scored['n_pairs']}) | {pct(scored['pairs_correct'])} | 0% |",
             f"| median relative parameter error (correctly named singles) | {err} | - |",
             f"| median held-out RMS reduction (cases with an effect) | {pct(scored['median_heldout_rms_reduction'])} | "
             f"{pct(scored['median_heldout_rms_reduction_baseline'])} |",
             f"| wall time per case, median / max | {scored['median_wall_s']:.1f} s / {scored['max_wall_s']:.1f} s | "
             f"(included) |", "", "| effect | low | mid | high |", "|---|---|---|---|"]
    for eff, levels in sorted(scored["per_effect"].items()):
        cells = []
        for lv in ("low", "mid", "high"):
            c = levels.get(lv)
            cells.append("-" if c is None else f"{'ok' if c['correct'] else c['verdict']} ({c['signature_sigma']:.0f} sigma)")
        lines.append(f"| {eff} | " + " | ".join(cells) + " |")
    if scored.get("per_variant"):
        lines += ["", variant_table(scored)]
    return "\n".join(lines)
