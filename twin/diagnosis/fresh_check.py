"""Check the diagnosis on fresh single-effect recordings of rigs that differ from the twin in form:
one effect of the library, every variant of it (its options on the layout), at parameter values of
your choosing (off the screening grid, say), on the zoo's rigs, with seeds apart from the bank's.

Each recording is made by twin.rig.zoo and diagnosed as ``twin diagnose`` does it, from the
recording alone; the truth stays in this tool's own output, which the diagnosis never reads. A rig
whose own speed loop trips on the plant is skipped and listed. A verdict is scored twice: exact
(the effect with its options, nothing else) and by effect id, as the benchmark scores it.

    python -m twin.diagnosis.fresh_check --effect shaft_compliance \\
        --vary stiffness_Nm_per_rad=35,70,150,300 --set damping_ratio=0.05 --rigs daq,stepped \\
        --first-seed 9100 --out out/fresh_compliance.json
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

from twin.diagnosis.verdict import diagnose
from twin.effects import EFFECTS, EffectInstance, check_instance, variants
from twin.errors import TwinInputError, TwinRunError
from twin.io.outputs import check_output_file, write_text
from twin.io.recording import parse_number, write_recording
from twin.io.scenario import load_scenario
from twin.rig import zoo

FIRST_SEED = 9100   # apart from the bank's (2018000 on) and the allowance's training seeds (7000 on)


def _label(eid: str, options: dict) -> str:
    return EffectInstance(eid, {}, options).label()


def plan(scenario, eid: str, vary: tuple[str, list[float]], fixed: dict[str, float], rigs: list[str]) -> list[dict]:
    """The recordings: every rig, every variant of the effect, every value of the varied parameter
    (checked as effect instances on the layout before any work)."""
    if eid not in EFFECTS:
        raise TwinInputError("--effect", eid, f"expected one of {', '.join(EFFECTS)}")
    for rig in rigs:
        zoo.get(rig)
    name, values = vary
    out = []
    for rig in rigs:
        for opts in variants(EFFECTS[eid], scenario.layout):
            for v in values:
                vals = dict(fixed, **{name: v})
                check_instance(EffectInstance(eid, vals, dict(opts)), scenario.layout, "--vary", eid)
                out.append({"rig": rig, "options": dict(opts), "values": vals})
    return out


def run(scenario_name: str, eid: str, vary, fixed, rigs, *, first_seed: int = FIRST_SEED, jobs: int = 2) -> dict:
    """Record and diagnose every planned recording: the rows and their counts."""
    scenario = load_scenario(scenario_name)
    items = plan(scenario, eid, vary, fixed, rigs)
    rows, skipped = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i, item in enumerate(items):
            seed = first_seed + i
            eff = check_instance(EffectInstance(eid, item["values"], item["options"]), scenario.layout, "--vary", eid)
            try:
                rec, answer = zoo.record(item["rig"], scenario, [eff], seed=seed, signature=True)
            except TwinRunError as exc:   # the rig's own speed loop tripped on this plant
                skipped.append(dict(item, seed=seed, fault=str(exc)))
                print(f"skipped: {item['rig']} {_label(eid, item['options'])} {item['values']}: {exc}", flush=True)
                continue
            path = Path(tmp) / f"r{i:02d}.csv"
            write_recording(path, rec)
            res, _ = diagnose(scenario, path, jobs=jobs)
            truth = _label(eid, item["options"])
            best = res.candidates[0] if res.candidates else None
            ids = sorted(e.id for e in res.verdict.effects)
            row = dict(item, seed=seed, signature_sigma=max(answer["signature_sigma"].values()),
                       verdict=res.verdict.label, exact=res.verdict.label == truth, by_id=ids == [eid],
                       best=best.label if best else None, best_score=best.score if best else None,
                       best_params=best.to_json()["params"] if best else None, wall_s=res.wall_time_s,
                       simulations=res.simulations)
            rows.append(row)
            print(f"{item['rig']} {truth} {item['values']}: {row['verdict']} (best {row['best']}, "
                  f"{row['wall_s']:.0f} s)", flush=True)
    return {"scenario": scenario_name, "effect": eid, "vary": {vary[0]: vary[1]}, "set": fixed, "rigs": rigs,
            "first_seed": first_seed, "recordings": len(rows), "exact": sum(r["exact"] for r in rows),
            "by_id": sum(r["by_id"] for r in rows), "skipped": skipped, "rows": rows}


def _pair(text: str, field: str) -> tuple[str, str]:
    name, eq, value = text.partition("=")
    if not eq or not name or not value:
        raise TwinInputError(field, text, "expected NAME=VALUE")
    return name, value


def _number(text: str, field: str) -> float:
    try:
        return parse_number(text)   # as a recording's numbers: not '1_0', not '1,5'
    except ValueError:
        raise TwinInputError(field, text, "expected a number") from None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m twin.diagnosis.fresh_check", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--scenario", default="bench_base", help="the experiment the rigs record")
    ap.add_argument("--effect", required=True, help="the effect of the library (twin effects lists them)")
    ap.add_argument("--vary", required=True, metavar="NAME=V1,V2,...", help="the parameter varied and its values")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="another parameter's value "
                    "(else its default); repeatable")
    ap.add_argument("--rigs", default="daq,stepped", help="the zoo's rigs, comma-separated")
    ap.add_argument("--first-seed", type=int, default=FIRST_SEED, help="the first recording's seed")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes per diagnosis")
    ap.add_argument("--out", help="also write the rows as JSON here (a new file)")
    ap.add_argument("--force", action="store_true", help="replace an existing --out file whole")
    args = ap.parse_args(argv)
    prog = "python -m twin.diagnosis.fresh_check"
    try:   # every input checked before any work
        name, values = _pair(args.vary, "--vary")
        vary = (name, [_number(v, "--vary") for v in values.split(",")])
        fixed = {n: _number(v, "--set") for n, v in (_pair(s, "--set") for s in args.set)}
        rigs = [r for r in args.rigs.split(",") if r]
        plan(load_scenario(args.scenario), args.effect, vary, fixed, rigs)
        if args.jobs < 1:
            raise TwinInputError("--jobs", str(args.jobs), "expected a whole number of processes, 1 or more")
        if args.out:
            check_output_file(args.out, force=args.force)
    except TwinInputError as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        return 2
    out = run(args.scenario, args.effect, vary, fixed, rigs, first_seed=args.first_seed, jobs=args.jobs)
    text = json.dumps(out, indent=2)
    if args.out:
        write_text(args.out, text + "\n")
    print(f"exact {out['exact']} of {out['recordings']}, by effect id {out['by_id']}; skipped {len(out['skipped'])}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
