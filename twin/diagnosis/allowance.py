"""Measure the model-form allowance of the diagnosis on no-effect recordings of rigs that differ
from the twin in form (twin.rig.zoo), and check it on variants it was not measured on.

Three numbers come out, each with the rule that turns the measurements into it:

* ``EVENT_ALLOWANCE_SIGMA`` per channel and engagement segment (twin.diagnosis.rules,
  EVENT_SEGMENTS_S): the calibrated twin's excess residual variance inside the segment,
  A^2 = mean(r^2) - 1 in noise-sigma units, the largest over the training recordings (so the
  inflation covers every training rig, not their average);
* ``MODEL_FORM_WINDOW_SIGMA``: with that allowance in place, the largest peak of the chosen
  model's whitened, smoothed residual over the training recordings;
* ``MODEL_FORM_EVIDENCE``: likewise, the largest evidence (BIC units over the calibrated twin) that
  any effect of the library gains on a training recording with no effect, per engagement of the
  experiment: what a difference of form alone buys. An effect must gain more than that, times
  its recording's engagements, to be named;
* ``MODEL_FORM_STEADY_EVIDENCE_PER_S``: the same evidence with the chi-square counted outside the
  engagement segments alone, per second of the recording outside them: what form buys in the
  steady stretches. An effect that gains more than that there is named too.

No threshold is adjusted to any verdict: the numbers are the training rigs' own statistics, and
the held-out variants are only compared with them.

    python -m twin.diagnosis.allowance --train stepped,daq --held-out reduced_ode,bench --seeds 3 \\
        --config measured --out FILE
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import json
import math
import sys
import tempfile
from pathlib import Path

import numpy as np

from twin.diagnosis.search import Diagnosis
from twin.diagnosis.stats import engagement_segments, segment_masks
from twin.diagnosis.verdict import diagnose
from twin.errors import TwinInputError
from twin.io.outputs import write_text
from twin.io.recording import write_recording
from twin.io.scenario import load_scenario
from twin.rig import zoo
from twin.rig.testbench import record_case

FIRST_SEED = 7000   # seeds apart from the bank's (2018 on)
BENCH = "bench"     # the twin's own test bench (twin.rig.testbench), beside the zoo's variants


def excess_variance(scenario, recording_path, *, jobs: int = 2) -> dict[str, list[float]]:
    """A_j^2 per channel and engagement segment j: the calibrated twin's mean squared normalized
    residual inside segment j of every engagement, less the noise's 1. The calibration is taken
    twice: without inflation, then with the recording's own excess inflating the segments, so that
    the calibration does not bend the toleranced parameters to the engagement's residual (the
    diagnosis calibrates with the allowance in place); each time re-converged under the residual's
    noise structure, as the diagnosis does (Diagnosis.reweight)."""
    dg = Diagnosis(scenario, recording_path, jobs=jobs)
    try:
        dg.choose_controller_delay()
        nom = dg.nominal()
        segments = engagement_segments(dg.exp, nom.locks)
        masks = segment_masks(dg.exp.recording.time_s, segments)
        n = len(dg.exp.recording.time_s)
        amplitude: dict = {}
        for _ in range(2):
            dg.set_event_allowance(segments, amplitude)
            cal = dg.calibrate()
            dg.set_noise(cal.residual)   # and re-converged under the noise structure, as the diagnosis does
            cal = dg.reweight(cal)
            r = cal.residual * np.concatenate([dg.sigma_t[c] / dg.sigma[c] for c in dg.exp.channels])
            excess = {c: [float(np.mean(r[i * n:(i + 1) * n][m] ** 2) - 1.0) if m.any() else 0.0 for m in masks]
                      for i, c in enumerate(dg.exp.channels)}
            amplitude = {c: [math.sqrt(max(0.0, e)) for e in es] for c, es in excess.items()}
        return excess
    finally:
        dg.close()


def model_form_evidence(rows: list[dict], engagements: int) -> float | None:
    """The most evidence any effect gained over the calibrated twin on a training recording with
    no effect (its candidates' scores), per engagement, rounded up to 0.1 BIC units (so that the
    recording that sets it does not exceed it); None with no rows."""
    gains = [max(r["candidates"].values(), default=0.0) for r in rows if r["group"] == "train"]
    return _round_up(max(gains) / max(engagements, 1), 1) if gains else None


def _round_up(x: float, digits: int) -> float:
    """``x`` rounded up to ``digits`` decimals (a value already on the grid, to 1e-9, stays)."""
    scale = 10.0 ** digits
    return math.ceil(x * scale - 1e-9) / scale


def model_form_steady_evidence(rows: list[dict]) -> float | None:
    """The most evidence any effect gained over the calibrated twin outside the engagement segments
    (its candidates' steady scores) on a training recording with no effect, per second of the
    recording outside them, rounded up to 0.01 BIC units; None with no rows."""
    gains = [max(r["candidates_steady"].values(), default=0.0) / r["steady_s"] for r in rows
             if r["group"] == "train" and r.get("steady_s")]
    return _round_up(max(gains), 2) if gains else None


def model_form_evidence_by_effect(rows: list[dict], engagements: int) -> dict[str, float]:
    """Per effect of the library (its id, over all its variants: no layout's names), the most
    evidence a single candidate of it gained on a training recording with no effect, per
    engagement, to 0.1 BIC units. Only meaningful with every candidate refitted (refit_all): else an
    effect's evidence is known only where it was among the best two."""
    best: dict[str, float] = {}
    for r in rows:
        if r["group"] != "train":
            continue
        for label, score in r["candidates"].items():
            ids = r.get("candidate_effects", {}).get(label)
            if ids is None or len(ids) != 1:
                continue
            best[ids[0]] = max(best.get(ids[0], -math.inf), score)
    return {e: round(v / max(engagements, 1), 1) for e, v in sorted(best.items())}


def allowance_from(excess: list[dict[str, list[float]]]) -> dict[str, list[float]]:
    """A_j per channel and segment from the training recordings' excess variances: the square root
    of the largest (none where no recording exceeds the noise), to 0.01 sigma."""
    channels = list(excess[0])
    n_seg = len(excess[0][channels[0]])
    return {c: [round(math.sqrt(max(0.0, max(e[c][j] for e in excess))), 2) for j in range(n_seg)] for c in channels}


def rig_config(variant: str, changes: dict[str, float]) -> dict:
    """The ``config=`` option of a zoo variant's recorder with ``changes`` to its fields (one part
    of the rig's form removed or changed, to trace what form buys); {} for none."""
    if not changes:
        return {}
    if variant == BENCH:
        raise TwinInputError("--rig-config", variant, "the bench has no stepping configuration; expected zoo variants")
    default = inspect.signature(zoo.get(variant)._module().record).parameters.get("config")
    if default is None or not dataclasses.is_dataclass(default.default):
        raise TwinInputError("--rig-config", variant, "this variant takes no configuration")
    fields = [f.name for f in dataclasses.fields(default.default)]
    unknown = [k for k in changes if k not in fields]
    if unknown:
        raise TwinInputError("--rig-config", unknown[0], f"expected a field of {variant}'s configuration: "
                             f"{', '.join(fields)}")
    cast = {}
    for k, v in changes.items():
        kind = type(getattr(default.default, k))
        try:
            cast[k] = kind(v)
        except ValueError:
            raise TwinInputError("--rig-config", k, f"expected a {kind.__name__}, got {v!r}") from None
    return {"config": dataclasses.replace(default.default, **cast)}


def _recordings(variant: str, scenario, seeds: int, folder: Path, first_seed: int = FIRST_SEED,
                changes: dict | None = None) -> list[Path]:
    paths = []
    options = rig_config(variant, changes or {})
    for k in range(seeds):
        if variant == BENCH:
            rec, _, _ = record_case(scenario, (), seed=first_seed + k)
        else:
            rec, _ = zoo.record(variant, scenario, (), seed=first_seed + k, **options)
        path = folder / f"{variant}_{k}.csv"
        write_recording(path, rec)
        paths.append(path)
    return paths


# the diagnosis as it runs by default (the allowance of twin.diagnosis.rules); with no allowance;
# with the allowance measured here; with that and every model's sensors fitted
CONFIGS = ("default", "none", "measured", "options")


def measure(scenario_name: str, train: list[str], held_out: list[str], seeds: int, *, jobs: int = 2,
            config: str = "default", diagnoses: bool = True, excess: bool = True,
            first_seed: int = FIRST_SEED, refit_all: bool = False, rig_changes: dict | None = None) -> dict:
    """The allowance from the training variants, and every recording's statistics with the
    diagnosis in ``config`` (CONFIGS): ``default`` (what twin diagnose runs: the allowance recorded
    in twin.diagnosis.rules), ``none`` (no allowance), ``measured`` (the allowance measured here)
    or ``options`` (that and every model's sensors fitted). ``diagnoses`` False: the allowance
    alone; ``excess`` False: the diagnoses alone (no allowance measured). Every row keeps each
    candidate's evidence, so that what a difference of form buys each effect can be read off;
    ``refit_all``: every candidate refitted and polished (twin.diagnosis.verdict.diagnose), so that
    each effect's evidence is its best fit's, not only the two the screening ranks first.
    ``rig_changes``: fields of the training variants' configuration changed (:func:`rig_config`)."""
    scenario = load_scenario(scenario_name)
    with tempfile.TemporaryDirectory(prefix="twin-allowance-") as tmp:
        folder = Path(tmp)
        train_paths = {v: _recordings(v, scenario, seeds, folder, first_seed, rig_changes) for v in train}
        held_paths = {v: _recordings(v, scenario, seeds, folder, first_seed) for v in held_out}
        excess_of = {v: [excess_variance(scenario, p, jobs=jobs) for p in ps] for v, ps in train_paths.items()} \
            if excess else {}
        allowance = allowance_from([e for es in excess_of.values() for e in es]) if excess_of else None
        if allowance is None and config in ("measured", "options"):
            raise ValueError(f"config {config!r} needs the allowance measured (excess=True)")
        chosen = {"default": None, "none": {}, "measured": allowance, "options": allowance}[config]
        rows = []
        for group, paths in (("train", train_paths), ("held-out", held_paths)) if diagnoses else ():
            for v, ps in paths.items():
                for p in ps:
                    result, _ = diagnose(scenario, p, jobs=jobs, allowance=chosen, fit_sensors=config == "options",
                                          refit_all=refit_all)
                    print(f"{p.name}: {result.verdict.label}, {result.simulations} simulations, "
                          f"{result.wall_time_s:.0f} s", file=sys.stderr, flush=True)
                    lvl = result.residual_level
                    best = max((c for c in result.candidates if c.effects), key=lambda c: c.score, default=None)
                    rows.append({"group": group, "variant": v, "recording": p.name, "verdict": result.verdict.label,
                                 "best_effect": best.label if best else None,
                                 "best_evidence": best.score if best else 0.0,
                                 "whitened_peak_sigma": lvl["whitened_peak_sigma"],
                                 "reduced_chi2": lvl["reduced_chi2"],
                                 "significance_sigma": lvl["significance_sigma"],
                                 "candidates": {c.label: c.score for c in result.candidates if c.effects},
                                 "candidates_steady": {c.label: c.steady_score for c in result.candidates
                                                       if c.effects},
                                 "steady_s": lvl["steady_s"],
                                 "candidate_effects": {c.label: [e.id for e in c.effects]
                                                       for c in result.candidates if c.effects},
                                 "wall_time_s": result.wall_time_s})
    trained = [r for r in rows if r["group"] == "train"]
    return {"scenario": scenario_name, "train": train, "held_out": held_out, "seeds": seeds, "first_seed": first_seed,
            "config": config, "excess_variance": excess_of,
            "EVENT_ALLOWANCE_SIGMA": allowance,
            "MODEL_FORM_WINDOW_SIGMA": max((r["whitened_peak_sigma"] for r in trained), default=None),
            "MODEL_FORM_EVIDENCE": model_form_evidence(rows, len(scenario.spec.shifts)),
            "MODEL_FORM_EVIDENCE_BY_EFFECT": model_form_evidence_by_effect(rows, len(scenario.spec.shifts)),
            "MODEL_FORM_STEADY_EVIDENCE_PER_S": model_form_steady_evidence(rows),
            "refit_all": refit_all, "rig_config": dict(rig_changes or {}),
            "rows": rows}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m twin.diagnosis.allowance", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--scenario", default="bench_base", help="the experiment the rigs record")
    ap.add_argument("--train", default="stepped,daq", help="variants the allowance is measured on")
    ap.add_argument("--held-out", default="reduced_ode,bench", help="variants it is only checked on (bench: the "
                    "twin's own test bench)")
    ap.add_argument("--seeds", type=int, default=3, help="no-effect recordings per variant")
    ap.add_argument("--first-seed", type=int, default=FIRST_SEED, help="the first recording's seed (the bank's are "
                    "2018000 on)")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes per diagnosis")
    ap.add_argument("--config", default="default", choices=CONFIGS, help="the diagnosis run on every recording: as "
                    "twin diagnose runs it, with no allowance, with the allowance measured here, or with that and "
                    "every model's sensors fitted")
    ap.add_argument("--allowance-only", action="store_true", help="measure the allowance, run no diagnosis")
    ap.add_argument("--diagnoses-only", action="store_true", help="run the diagnoses, measure no allowance")
    ap.add_argument("--refit-all", action="store_true", help="refit and polish every candidate of every diagnosis "
                    "(each effect's own evidence; several times slower)")
    ap.add_argument("--rig-config", action="append", default=[], metavar="FIELD=VALUE",
                    help="change a field of the training variants' configuration (e.g. breakaway_ratio=1.0 on "
                         "stepped): what one part of the rig's form buys; repeatable")
    ap.add_argument("--out", help="also write the measurement as JSON here")
    args = ap.parse_args(argv)
    changes = {}
    for item in args.rig_config:
        key, _, value = item.partition("=")
        changes[key] = value
    try:   # before any work: no FIELD=VALUE, a field the variant lacks, or a value of the wrong kind
        bad = next((item for item in args.rig_config if "=" not in item), None)
        if bad is not None:
            raise TwinInputError("--rig-config", bad, "expected FIELD=VALUE")
        for v in args.train.split(","):
            rig_config(v, changes)
    except TwinInputError as e:
        print(f"python -m twin.diagnosis.allowance: error: {e}", file=sys.stderr)
        return 2
    out = measure(args.scenario, args.train.split(","), [v for v in args.held_out.split(",") if v],
                  args.seeds, jobs=args.jobs, config=args.config,
                  diagnoses=not args.allowance_only, excess=not args.diagnoses_only, first_seed=args.first_seed,
                  refit_all=args.refit_all, rig_changes=changes)
    text = json.dumps(out, indent=2)
    if args.out:
        write_text(args.out, text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
