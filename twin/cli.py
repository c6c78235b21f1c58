"""The command line: ``python -m twin`` or ``twin``.

Bad input ends in one line, ``twin: error: <file>: <field>: <what was expected>``, and exit code
2; a fault during a run (MuJoCo warning, non-finite state) in one line and exit code 3. Nothing is
written to an output folder unless the whole result was produced.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

EXIT_INPUT = 2
EXIT_RUN = 3


def _run_scenario(path):
    from twin.io.scenario import load_scenario
    from twin.sim.run import run

    scenario = load_scenario(path)
    return scenario, run(scenario.spec)


def cmd_run(args) -> int:
    from twin.analysis.compare import compare_jumps
    from twin.io.outputs import staged_output, write_csv, write_json
    from twin.report import plots
    from twin.report.summary import run_plot_spec, summary, traces

    t0 = time.perf_counter()
    scenario, result = _run_scenario(args.scenario)
    paper_run = None
    if getattr(scenario, "paper", None) is not None:   # the paper's two-phase method (twin/paper.py)
        from twin.paper import outputs as paper_out
        from twin.paper.phase2 import run_paper
        paper_run = run_paper(scenario, phase1_result=result)
        result = paper_run.result                       # phase 2: the joined trace
    jumps = compare_jumps(result, scenario.comparison_window_s)
    summ = summary(scenario, result, jumps)
    summ["wall_time_s"] = time.perf_counter() - t0
    tr = traces(result, scenario.output_rate_hz)
    figures = plots.run_figures(tr, run_plot_spec(scenario, summ), title=scenario.name)
    if paper_run is not None:
        summ.update(paper_out.summary_keys(paper_run, scenario.spec.load_torque_Nm))
        tr = paper_out.extend_traces(paper_run, tr, scenario.output_rate_hz)
        figures.update(paper_out.figures(paper_run, tr, title=scenario.name))
    with staged_output(Path(args.out)) as tmp:
        write_csv(tmp / "traces.csv", tr.columns)
        for name, fig in figures.items():
            fig.savefig(tmp / name, dpi=110)
        write_json(tmp / "summary.json", summ)
    print(f"wrote {args.out}/traces.csv, summary.json and {len(figures)} plots "
          f"({len(jumps)} shift(s), max relative jump error "
          f"{max((j.max_rel_error for j in jumps), default=0.0):.2e})")
    return 0


def cmd_paper(args) -> int:
    from twin.io.outputs import json_default
    from twin.io.scenario import load_scenario
    from twin.paper import outputs as paper_out
    from twin.paper.phase2 import run_paper

    scenario = load_scenario(args.scenario)
    pr = run_paper(scenario)
    if args.json:
        print(json.dumps(paper_out.summary_keys(pr, scenario.spec.load_torque_Nm), indent=2, default=json_default))
    else:
        print(paper_out.report_text(pr, scenario.spec.load_torque_Nm))
    return 0


def cmd_jump(args) -> int:
    from twin.analysis.compare import compare_jumps
    from twin.report.summary import jump_table

    scenario, result = _run_scenario(args.scenario)
    print(jump_table(compare_jumps(result, scenario.comparison_window_s)))
    return 0


def cmd_params(args) -> int:
    from twin.io.scenario import load_scenario
    from twin.report.summary import resolved_parameters

    scenario = load_scenario(args.scenario)
    params = resolved_parameters(scenario)
    if args.json:
        print(json.dumps(params, indent=2))
    else:
        for k, v in params.items():
            unit = scenario.layout.parameters[k].unit if k in scenario.layout.parameters else ""
            print(f"{k:<18} {v}{' ' + unit if unit and unit != '1' else ''}")
    return 0


def cmd_model(args) -> int:
    from twin.io.layouts import MODELS_DIR, load_layout
    from twin.model.mjcf import build_xml

    layout = load_layout(args.name)
    c = layout.controller
    first_gear = next(iter(layout.gears))
    xml = build_xml(layout, layout.nominal(), gains=c,
                    active_clutches=layout.gears[first_gear])
    target = MODELS_DIR / layout.name / f"{layout.name}.xml"
    if args.write:
        target.write_text(xml)
        print(f"wrote {target}")
        return 0
    if args.check:
        same = target.exists() and target.read_text() == xml
        print(f"{target}: {'up to date' if same else 'differs from layout.toml; run: python -m twin model ' + layout.name + ' --write'}")
        return 0 if same else 1
    sys.stdout.write(xml)
    return 0


def cmd_controller(args) -> int:
    from twin.analysis import control
    from twin.io.scenario import load_scenario
    from twin.model.reduced import build_reduced

    scenario = load_scenario(args.scenario)
    layout, spec = scenario.layout, scenario.spec
    red = build_reduced(layout, spec.params)
    table3 = (layout.controller.kp, layout.controller.ki, args.table3_kd)
    rows = []
    for gear in scenario.layout.gears:
        try:
            control.reflected_plant(red, gear)
        except ValueError:
            continue
        used = control.analyse(red, gear, spec.controller.kp, spec.controller.ki, 0.0, None)
        rows.append({"gear": gear, "used": used.to_json(),
                     "table3_unfiltered": control.analyse(red, gear, *table3, None).to_json(),
                     "table3_filtered": [control.analyse(red, gear, *table3, N).to_json() for N in args.filters],
                     "table3_max_stable_filter_rad_s": control.max_stable_filter(red, gear, *table3)})
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    for r in rows:
        u = r["used"]
        print(f"{r['gear']}: J = {u['inertia_kgm2']:.6g} kg m^2, c = {u['damping_Nms']:.3g} N m s/rad seen from the input")
        poles = ", ".join(f"{p[0]:.3f}{p[1]:+.3f}j" for p in u["poles"])
        print(f"  used PI kp={u['kp']:g} ki={u['ki']:g}: poles {poles}; stable={u['stable']}; "
              f"damping ratio {u['damping_ratio']:.3f}")
        t = r["table3_unfiltered"]
        poles = ", ".join(f"{p[0]:.3f}{p[1]:+.3f}j" for p in t["poles"])
        print(f"  Table 3 PID, kd={t['kd']:g}, no derivative filter: poles {poles}; stable={t['stable']}")
        for f in r["table3_filtered"]:
            print(f"  Table 3 PID, filter N={f['filter_rad_s']:g} rad/s: stable={f['stable']}, "
                  f"largest pole real part {max(p[0] for p in f['poles']):.4g}")
        print(f"  Table 3 PID is stable only for a derivative filter N < {r['table3_max_stable_filter_rad_s']:.4g} rad/s")
    return 0


def cmd_testbench(args) -> int:
    from twin.errors import TwinInputError
    from twin.io.outputs import staged_output, write_json
    from twin.io.recording import write_recording
    from twin.io.scenario import load_scenario
    from twin.rig import bank, testbench

    if args.bank:
        if not args.answers:
            raise TwinInputError("twin testbench", "--answers", "expected a file for the answer key with --bank")
        if Path(args.answers).resolve().is_relative_to(Path(args.bank).resolve()):
            raise TwinInputError("twin testbench", "--answers", "expected a file outside the bank folder (the key must be kept apart)")
        scenario = load_scenario(args.scenario or "bench_base")
        t0 = time.perf_counter()
        answers = bank.make_bank(scenario, Path(args.bank), Path(args.answers), seed=args.seed, jobs=args.jobs,
                                      limit=args.limit)
        print(f"wrote {len(answers['cases'])} cases to {args.bank}/cases and the key to {args.answers} "
              f"in {time.perf_counter() - t0:.1f} s")
        return 0
    if not args.scenario or not args.out:
        raise TwinInputError("twin testbench", "SCENARIO --out", "expected a scenario and --out DIR (or --bank DIR --answers FILE)")
    scenario = load_scenario(args.scenario)
    effects = [testbench.parse_effect_arg(e, scenario.layout) for e in args.effect]
    conditions = {}
    if args.set_speed_rpm is not None:
        conditions["set_speed_rpm"] = args.set_speed_rpm
    if args.load_torque_Nm is not None:
        conditions["load_torque_Nm"] = args.load_torque_Nm
    rec, answer, _ = testbench.record_case(scenario, effects, seed=args.seed, conditions=conditions or None)
    answer_path = Path(args.answer) if args.answer else Path(str(Path(args.out).resolve()) + ".answer.json")
    if answer_path.resolve().is_relative_to(Path(args.out).resolve()):
        raise TwinInputError("twin testbench", "--answer", "expected a file outside the output folder (the key must be kept apart)")
    with staged_output(Path(args.out)) as tmp:
        write_recording(tmp / "recording.csv", rec)
    write_json(answer_path, answer)
    print(f"wrote {args.out}/recording.csv ({len(rec.time_s)} samples) and the answer to {answer_path}")
    return 0


def cmd_diagnose(args) -> int:
    from twin.diagnosis.report import report_markdown
    from twin.diagnosis.verdict import diagnose
    from twin.io.outputs import staged_output, write_json
    from twin.io.scenario import load_scenario
    from twin.report import plots

    scenario = load_scenario(args.scenario)
    result, arrays = diagnose(scenario, args.recording, validate_path=args.validate, jobs=args.jobs, drive=args.drive)
    summary = result.to_json()
    shift_times = arrays["shift_times"]
    figures = {"diagnosis_overlay.png": plots.plot_diagnosis_overlay(arrays, f"{Path(args.recording).name}: "
                                                                             f"verdict {summary['verdict']}",
                                                                     mismatch=summary["mismatch"],
                                                                     shift_times=shift_times),
               "diagnosis_residuals.png": plots.plot_diagnosis_residuals(arrays, summary["mismatch"],
                                                                         shift_times=shift_times)}
    with staged_output(Path(args.out)) as tmp:
        write_json(tmp / "diagnosis.json", summary)
        (tmp / "report.md").write_text(report_markdown(result))
        for name, fig in figures.items():
            fig.savefig(tmp / name, dpi=110)
    print(f"verdict: {summary['verdict']} ({result.wall_time_s:.1f} s); wrote {args.out}/diagnosis.json, "
          f"report.md and {len(figures)} plots")
    return 0


def cmd_benchmark(args) -> int:
    from twin.diagnosis.benchmark import run_benchmark, table
    from twin.io.outputs import write_json

    scored = run_benchmark(Path(args.bank), Path(args.answers), limit=args.limit, jobs=args.jobs,
                           progress=lambda s: print(s, flush=True))
    if args.out:
        write_json(Path(args.out), scored)
    print(table(scored))
    return 0


def cmd_effects(args) -> int:
    from twin.effects import markdown_table
    from twin.io.layouts import load_layout

    print(markdown_table(load_layout(args.model)))
    return 0


def cmd_bench(args) -> int:
    from twin.perf import bench, table

    result = bench(repeats=args.repeats, skip_diagnosis=args.skip_diagnosis, jobs=args.jobs)
    print(json.dumps(result, indent=2) if args.json else table(result))
    return 0


def cmd_list(args) -> int:
    from twin.io.scenario import list_scenarios, load_scenario

    for path in list_scenarios():
        sc = load_scenario(path)
        print(f"{path.stem:<24} {sc.description}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="twin", description="Digital twin of multi-speed EV transmissions (MuJoCo).")
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser("run", help="run a scenario; write traces.csv, summary.json and plots")
    r.add_argument("scenario", help="scenario file (or the name of one in scenarios/)")
    r.add_argument("--out", required=True, help="output folder")
    r.set_defaults(func=cmd_run)

    j = sub.add_parser("jump", help="print the analytic velocity jump beside MuJoCo's for every shift")
    j.add_argument("scenario")
    j.set_defaults(func=cmd_jump)

    pa = sub.add_parser("params", help="print every resolved parameter of a scenario (SI units)")
    pa.add_argument("scenario")
    pa.add_argument("--json", action="store_true", help="as JSON")
    pa.set_defaults(func=cmd_params)

    m = sub.add_parser("model", help="print, write or check the generated MJCF of a model")
    m.add_argument("name", help="model name under models/")
    g = m.add_mutually_exclusive_group()
    g.add_argument("--write", action="store_true", help="rewrite models/NAME/NAME.xml")
    g.add_argument("--check", action="store_true", help="exit 1 unless models/NAME/NAME.xml is up to date")
    m.set_defaults(func=cmd_model)

    c = sub.add_parser("controller", help="closed-loop poles of the speed controller in each steady gear")
    c.add_argument("scenario")
    c.add_argument("--table3-kd", type=float, default=-9.9659, help="the printed derivative gain (Table 3)")
    c.add_argument("--filters", type=float, nargs="*", default=[100.0, 1.0, 0.01],
                   help="derivative filter bandwidths N (rad/s) to try with the printed gains")
    c.add_argument("--json", action="store_true")
    c.set_defaults(func=cmd_controller)

    tb = sub.add_parser("testbench", help="record a scenario on a simulated rig with concealed effects, or make a bank")
    tb.add_argument("scenario", nargs="?", help="scenario file (with --bank: default bench_base)")
    tb.add_argument("--out", help="output folder for recording.csv")
    tb.add_argument("--effect", action="append", default=[],
                    help="ID or ID:key=value,... (repeatable); keys are the effect's options and parameters")
    tb.add_argument("--answer", help="where the answer key goes (default: next to --out, outside it)")
    tb.add_argument("--seed", type=int, default=2018)
    tb.add_argument("--set-speed-rpm", type=float, help="record under another set speed")
    tb.add_argument("--load-torque-Nm", type=float, help="record under another load")
    tb.add_argument("--bank", help="make the benchmark bank in this folder")
    tb.add_argument("--answers", help="with --bank: the answer key file")
    tb.add_argument("--jobs", type=int, default=2, help="with --bank: parallel processes")
    tb.add_argument("--limit", type=int, help="with --bank: only the first N cases (for a quick look)")
    tb.set_defaults(func=cmd_testbench)

    pp = sub.add_parser("paper", help="the paper's two-phase method: Eq. (21), the Eq. (11) jump, the event-interval "
                        "fit (Fig. 6), phase 2, beside the paper's numbers")
    pp.add_argument("scenario", help="a scenario with one shift ([paper] table optional: default phase 1)")
    pp.add_argument("--json", action="store_true", help="the summary.json keys, as JSON")
    pp.set_defaults(func=cmd_paper)

    dg = sub.add_parser("diagnose", help="locate, name, model and refit what a recording shows the twin lacks")
    dg.add_argument("scenario")
    dg.add_argument("recording")
    dg.add_argument("--out", required=True, help="output folder")
    dg.add_argument("--validate", help="a held-out recording of the same rig under other conditions")
    dg.add_argument("--jobs", type=int, default=2, help="parallel simulation processes")
    dg.add_argument("--drive", choices=("controller", "torque"), default="controller",
                    help="drive the twin by the scenario's controller (default) or replay the recorded torque")
    dg.set_defaults(func=cmd_diagnose)

    bm = sub.add_parser("benchmark", help="score the diagnosis over a bank made by twin testbench --bank")
    bm.add_argument("--bank", required=True)
    bm.add_argument("--answers", required=True, help="the bank's answer key (read only to score)")
    bm.add_argument("--out", help="write the scored results as JSON here")
    bm.add_argument("--limit", type=int)
    bm.add_argument("--jobs", type=int, default=2)
    bm.set_defaults(func=cmd_benchmark)

    ef = sub.add_parser("effects", help="list the effect library (Markdown table)")
    ef.add_argument("--model", default="underdrive")
    ef.set_defaults(func=cmd_effects)

    be = sub.add_parser("bench", help="cost per step against a bare mujoco rollout, real-time factor, diagnosis "
                        "wall time, measured on this machine")
    be.add_argument("--json", action="store_true", help="as JSON")
    be.add_argument("--skip-diagnosis", action="store_true", help="leave out the diagnosis timing (about 40 s)")
    be.add_argument("--repeats", type=int, default=3, help="repeat each step timing this often; the best is reported")
    be.add_argument("--jobs", type=int, default=2, help="worker processes of the timed diagnosis")
    be.set_defaults(func=cmd_bench)

    ls = sub.add_parser("list", help="list the scenarios in scenarios/")
    ls.set_defaults(func=cmd_list)
    return p


def main(argv=None) -> int:
    from twin.errors import TwinInputError, TwinRunError

    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except TwinInputError as exc:
        print(f"twin: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except TwinRunError as exc:
        print(f"twin: run stopped: {exc}", file=sys.stderr)
        return EXIT_RUN


if __name__ == "__main__":
    sys.exit(main())
