"""The command line: ``python -m twin`` or ``twin``. Argument parsing, dispatch and error handling
only: each command calls the library function that does its work and prints what it returns.

Bad input ends in one line, ``twin: error: <file>: <field>: <what was expected>``, and exit code
2, before any work is done; a fault during a run (MuJoCo warning, non-finite state) in one line
and exit code 3. Nothing is written to an output folder unless the whole result was produced.

The library is imported by the command that needs it, not here: MuJoCo, SciPy and matplotlib take
a second to import, which ``twin --help``, ``twin --version`` and a mistyped argument need not wait for."""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import time

from twin.commands import bench as bench_args
from twin.commands.args import JOBS, SEED, finite_float, flag_of, positive_float, rig_list, whole
from twin.commands import add_commands
from twin.commands.vehicle_logs import add_vehicle_log_args, vehicle_logs_command
from twin.errors import EXIT_INPUT, EXIT_RUN, TwinInputError, TwinRunError, near_miss
from twin.progress import NULL, Bars, Progress

EXIT_INTERRUPTED = 130   # Ctrl-C: 128 + SIGINT, as a shell reports it
EXIT_PIPE = 141          # stdout closed early (e.g. `| head`): 128 + SIGPIPE, as a shell reports it
EXIT_INTERNAL = 4        # a bug: one line, and the traceback with TWIN_TRACEBACK=1
PROGRESS_DELAY_S = 2.0   # twin run shows its bar only once the run has taken longer than this

EPILOG = f"""\
exit codes:
  0    done
  1    twin model [NAME] --check: a written model differs from its layout.toml
  {EXIT_INPUT}    bad input, reported in one line before any work is done
  {EXIT_RUN}    a fault during a run, reported in one line; nothing is written
  {EXIT_INTERNAL}    an error in the twin itself (a bug), reported in one line; TWIN_TRACEBACK=1 shows
       the traceback
  {EXIT_INTERRUPTED}  interrupted (Ctrl-C); nothing is written
  {EXIT_PIPE}  standard output closed before the command had printed everything (e.g. piped into
       head); the command stops quietly, as one ended by SIGPIPE would

Output folders (--out, --bank) are written whole at the end or not at all. An existing non-empty
folder (or an existing output file) is refused unless --force, which replaces it whole. Progress
bars go to stderr when it is a terminal (--progress / --no-progress to choose).
"""


# ----- the commands ---------------------------------------------------------------------------


def cmd_run(args, progress: Progress) -> int:
    from twin.commands.run_folder import run_to_folder
    from twin.io.scenario import load_scenario

    done = run_to_folder(load_scenario(args.scenario), args.out, force=args.force, progress=progress)
    for line in done.warnings:   # physics the run could not keep: loud, on stderr
        _say(f"twin: warning: {line}")
    print(f"wrote {args.out}/traces.csv, summary.json and {len(done.files) - 2} plots ({done.shifts} shift(s), "
          f"max relative jump error {done.max_rel_error:.2e})")
    return 0


def cmd_jump(args, progress: Progress) -> int:
    from twin.commands import text
    from twin.io.scenario import load_scenario

    print(text.jump_text(load_scenario(args.scenario), progress=progress))
    return 0


def cmd_params(args, progress: Progress) -> int:
    from twin.commands import text
    from twin.io.scenario import load_scenario

    print(text.params_text(load_scenario(args.scenario), as_json=args.json))
    return 0


def cmd_model(args, progress: Progress) -> int:
    from twin.commands.models import model_command

    text, code = model_command(args.name, write=args.write, check=args.check or args.all, every=args.all)
    sys.stdout.write(text)
    return code


def cmd_gears(args, progress: Progress) -> int:
    from twin.commands.models import gears_text

    print(gears_text(args.name, as_json=args.json, all_states=args.all))
    return 0


def cmd_sequence(args, progress: Progress) -> int:
    from twin.commands.models import sequence_figure
    from twin.io.scenario import load_scenario

    n = sequence_figure(load_scenario(args.scenario), args.out, force=args.force, progress=progress)
    print(f"wrote {args.out} ({n} shift(s))")
    return 0


def cmd_controller(args, progress: Progress) -> int:
    from twin.commands import text
    from twin.io.scenario import load_scenario

    rows = text.controller_rows(load_scenario(args.scenario), args.table3_kd, args.filters)
    print(json.dumps(rows, indent=2) if args.json else text.controller_text(rows))
    return 0


_BANK_ONLY = ("answers", "jobs", "limit")
_RECORDING_ONLY = ("out", "answer", "effect", "set_speed_rpm", "load_torque_Nm")


def cmd_testbench(args, progress: Progress) -> int:
    if (code := vehicle_logs_command(args, progress)) is not None:
        return code
    given = {k for k in (*_BANK_ONLY, *_RECORDING_ONLY) if getattr(args, k) not in (None, [])}
    if args.plan:
        if given or args.bank:
            raise TwinInputError("twin testbench", flag_of(sorted(given)[0]) if given else "--bank",
                                 "not used with --plan; expected [SCENARIO] --plan [--rigs R,R]")
        from twin.io.scenario import load_scenario
        from twin.rig import bank

        scenario = load_scenario(args.scenario or "bench_base")
        plan = bank.bank_plan(scenario.layout, tuple(args.rigs))
        print(f"the bank of {scenario.name} (layout {scenario.layout.name}): {len(plan)} cases")
        print("\n".join(bank.plan_lines(plan)))
        return 0
    if args.bank:
        unused = sorted(given & set(_RECORDING_ONLY))
        if unused:
            raise TwinInputError("twin testbench", flag_of(unused[0]), "not used with --bank; expected --bank DIR "
                                 "--answers FILE [--jobs N] [--limit N]")
        if not args.answers:
            raise TwinInputError("twin testbench", "--answers", "expected a file for the answer key with --bank")
    else:
        unused = sorted(given & set(_BANK_ONLY))
        if unused:
            raise TwinInputError("twin testbench", flag_of(unused[0]), "used only with --bank; expected --bank DIR")
        if not args.scenario or not args.out:
            raise TwinInputError("twin testbench", "SCENARIO --out", "expected a scenario and --out DIR (or --bank DIR "
                                 "--answers FILE)")
    from twin.io.scenario import load_scenario
    from twin.rig import bank, testbench

    t0 = time.perf_counter()
    scenario = load_scenario(args.scenario or "bench_base")
    if args.bank:
        answers = bank.make_bank(scenario, args.bank, args.answers, seed=args.seed, jobs=args.jobs or 2,
                                 limit=args.limit, force=args.force, progress=progress, rigs=tuple(args.rigs))
        print(f"wrote {len(answers['cases'])} cases to {args.bank}/cases and the key to {args.answers} "
              f"in {time.perf_counter() - t0:.1f} s")
        return 0
    effects = [testbench.parse_effect_arg(e, scenario.layout) for e in args.effect]
    conditions = {k: getattr(args, k) for k in ("set_speed_rpm", "load_torque_Nm") if getattr(args, k) is not None}
    rec, answer_path = testbench.record_to_folder(scenario, args.out, effects=effects, seed=args.seed,
                                                  conditions=conditions or None, answer=args.answer,
                                                  force=args.force, progress=progress)
    print(f"wrote {args.out}/recording.csv ({len(rec.time_s)} samples) and the answer to {answer_path}")
    return 0


def cmd_paper(args, progress: Progress) -> int:
    from twin.commands import text
    from twin.io.scenario import load_scenario

    print(text.paper_text(load_scenario(args.scenario), as_json=args.json))
    return 0


def cmd_diagnose(args, progress: Progress) -> int:
    from twin.diagnosis.outputs import diagnose_to_folder
    from twin.io.scenario import load_scenario

    result = diagnose_to_folder(load_scenario(args.scenario), args.recording, args.out, validate=args.validate,
                                jobs=args.jobs, drive=args.drive, force=args.force, progress=progress,
                                allowance=None if args.event_allowance == "measured" else {})
    print(f"verdict: {result.verdict.label} ({result.wall_time_s:.1f} s); wrote {args.out}/diagnosis.json, "
          "report.md and 2 plots" + "".join(f"\nfinding: {f}" for f in result.findings))
    return 0


def cmd_benchmark(args, progress: Progress) -> int:
    from twin.diagnosis.benchmark import run_benchmark, table
    from twin.io.outputs import check_output_file, write_json

    if args.out:
        check_output_file(args.out, force=args.force)
    scored = run_benchmark(args.bank, args.answers, limit=args.limit, jobs=args.jobs, progress=progress)
    if args.out:
        write_json(args.out, scored)
    print(table(scored))
    return 0


def cmd_effects(args, progress: Progress) -> int:
    from twin.effects import markdown_table
    from twin.io.layouts import load_layout

    print(markdown_table(load_layout(args.model)))
    return 0


def cmd_bench(args, progress: Progress) -> int:
    if args.plot:   # measure nothing: draw a saved output
        print(bench_args.bench_figure(args.plot, args.out, force=args.force))
        return 0
    from twin.perf import bench, table

    result = bench(**bench_args.options(args), progress=progress)
    print(json.dumps(result, indent=2) if args.json else table(result))
    return 0


def cmd_list(args, progress: Progress) -> int:
    from twin.commands.models import listing

    print("\n".join(listing()))
    return 0


# ----- arguments ------------------------------------------------------------------------------


class _Parser(argparse.ArgumentParser):
    """Bad arguments end in one line and exit code 2, as bad input files do."""

    def error(self, message: str):
        field, sep, expected = message.partition(": ")
        if message.startswith("argument ") and sep:
            field = field.removeprefix("argument ")
        else:
            field, expected = "arguments", message
        choice = re.match(r"invalid choice: '(.*)' \(choose from (.*)\)$", expected)
        if choice:   # a mistyped command or --drive value
            known = re.findall(r"'([^']*)'", choice[2])
            expected = f"invalid choice '{choice[1]}'{near_miss(choice[1], known)}; expected one of {', '.join(known)}"
        raise TwinInputError(self.prog, field, f"{expected} (see {self.prog} --help)")

    def _print_message(self, message, file=None):
        """As argparse's, but a closed stdout is not passed over in silence (exit code 141)."""
        if message:
            file = file or sys.stderr
            file.write(message)
            file.flush()


class _Formatter(argparse.ArgumentDefaultsHelpFormatter):
    """Defaults shown where there is one to show (not for flags off by default or options without one)."""

    def _get_help_string(self, action):
        help_text = action.help or ""
        if "%(default)" in help_text or action.default in (None, False, argparse.SUPPRESS, []) \
                or not action.option_strings:
            return help_text
        return help_text + " (default: %(default)s)"


class _MainFormatter(_Formatter, argparse.RawDescriptionHelpFormatter):
    """The epilog (exit codes) as written."""


class _Version(argparse.Action):
    """``--version``: the installed package's version, else twin.__version__ (looked up only when asked)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        from importlib import metadata

        try:
            version = metadata.version("twin")
        except metadata.PackageNotFoundError:
            from twin import __version__ as version
        parser._print_message(f"twin {version}\n", sys.stdout)
        parser.exit()


SCENARIO_HELP = "scenario file (.toml), or the name of one in scenarios/ (twin list shows them)"


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="twin", description="Digital twin of multi-speed EV transmissions (MuJoCo).", epilog=EPILOG,
                formatter_class=_MainFormatter)
    p.add_argument("--version", action=_Version, help="print the version and exit")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser)

    def command(name: str, func, help_text: str, description: str | None = None) -> argparse.ArgumentParser:
        c = sub.add_parser(name, help=help_text, description=description or help_text, formatter_class=_Formatter)
        c.set_defaults(func=func)
        return c

    def writes(c: argparse.ArgumentParser, what: str) -> None:
        c.add_argument("--force", action="store_true", help=f"replace {what} whole (nothing of the old is kept)")

    def long_running(c: argparse.ArgumentParser) -> None:
        c.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                       help="progress bars on stderr: counts, elapsed time, time left (default: when stderr is "
                            "a terminal)")

    r = command("run", cmd_run, "run a scenario; write traces.csv, summary.json and plots")
    r.add_argument("scenario", help=SCENARIO_HELP)
    r.add_argument("--out", required=True, metavar="DIR", help="output folder (new or empty, or replaced with --force)")
    writes(r, "a non-empty --out folder")
    long_running(r)

    j = command("jump", cmd_jump, "print the analytic velocity jump beside MuJoCo's for every shift")
    j.add_argument("scenario", help=SCENARIO_HELP)

    pa = command("params", cmd_params, "print every resolved parameter of a scenario (SI units)")
    pa.add_argument("scenario", help=SCENARIO_HELP)
    pa.add_argument("--json", action="store_true", help="as JSON")

    m = command("model", cmd_model, "print, write or check the generated MJCF of a model")
    m.add_argument("name", nargs="?", help="model name: a folder of models/ (e.g. underdrive); left out with "
                   "--check, every model")
    g = m.add_mutually_exclusive_group()
    g.add_argument("--write", action="store_true", help="rewrite models/NAME/NAME.xml")
    g.add_argument("--check", action="store_true", help="exit 1 unless models/NAME/NAME.xml (every model's, without "
                   "NAME) is up to date")
    g.add_argument("--all", action="store_true", help="check every model (as --check without NAME)")

    gr = command("gears", cmd_gears, "print a model's gear table: closed clutches, ratio, degrees of freedom, and "
                 "the clutches that close and open between adjacent gears")
    gr.add_argument("name", help="model name: a folder of models/ (twin list shows them)")
    gr.add_argument("--json", action="store_true", help="as JSON")
    gr.add_argument("--all", action="store_true", help="every clutch state with one degree of freedom, also for "
                    "a layout that lists its gears")

    sq = command("sequence", cmd_sequence, "run a scenario and draw every member's speed across its gear sequence "
                 "(one PNG)")
    sq.add_argument("scenario", help=SCENARIO_HELP)
    sq.add_argument("--out", required=True, metavar="FILE", help="the PNG to write (new, or replaced with --force)")
    writes(sq, "an existing --out file")
    long_running(sq)

    c = command("controller", cmd_controller, "closed-loop poles of the speed controller in each steady gear")
    c.add_argument("scenario", help=SCENARIO_HELP)
    c.add_argument("--table3-kd", type=finite_float, default=-9.9659, metavar="KD",
                   help="the printed derivative gain (Table 3), N m s^2/rad")
    c.add_argument("--filters", type=positive_float, nargs="*", default=[100.0, 1.0, 0.01], metavar="N",
                   help="derivative filter bandwidths N (rad/s) to try with the printed gains")
    c.add_argument("--json", action="store_true", help="as JSON")

    tb = command("testbench", cmd_testbench, "record a scenario on a simulated rig with concealed effects, or make "
                 "a bank of such recordings")
    tb.add_argument("scenario", nargs="?", help=SCENARIO_HELP + " (with --bank: bench_base when left out)")
    tb.add_argument("--out", metavar="DIR", help="output folder for recording.csv")
    tb.add_argument("--effect", action="append", default=[], metavar="ID[:KEY=VALUE,...]",
                    help="an effect of the library (twin effects lists them) with its options and parameters; "
                         "repeatable (default: none, the nominal rig; --vehicle-logs: drawn per log, 'none' for none)")
    tb.add_argument("--answer", metavar="FILE", help="where the answer key goes (default: DIR.answer.json, beside "
                    "--out and outside it)")
    tb.add_argument("--seed", type=SEED, default=2018, help="seed of the rig's tolerances and noise")
    tb.add_argument("--set-speed-rpm", type=finite_float, metavar="RPM",
                    help="record under another set speed (default: the scenario's)")
    tb.add_argument("--load-torque-Nm", type=finite_float, metavar="NM",
                    help="record under another load (default: the scenario's)")
    tb.add_argument("--bank", metavar="DIR", help="make the benchmark bank in this folder")
    tb.add_argument("--answers", metavar="FILE", help="with --bank or --vehicle-logs: the answer key file (outside)")
    tb.add_argument("--plan", action="store_true", help="list the bank's cases for the scenario's layout (effects, "
                    "members, rigs) without recording any")
    tb.add_argument("--jobs", type=JOBS, metavar="N", help="with --bank: parallel processes (default: 2)")
    tb.add_argument("--limit", type=whole(1, 10**6, "a number of cases"), metavar="N",
                    help="with --bank: only the first N cases, for a quick look (default: all)")
    tb.add_argument("--rigs", type=rig_list, default="bench,stepped,reduced_ode,daq", metavar="R,R",
                    help="with --bank: the rigs the cases are drawn from, in turn: bench (the twin's own test "
                         "bench) and the zoo's variants stepped, reduced_ode, daq (default: %(default)s)")
    add_vehicle_log_args(tb)
    writes(tb, "an existing output folder or answer file")
    long_running(tb)

    pp = command("paper", cmd_paper, "the paper's two-phase method: Eq. (21), the Eq. (11) jump, the event-interval "
                 "fit (Fig. 6), phase 2, beside the paper's numbers")
    pp.add_argument("scenario", help="a scenario with one shift ([paper] table optional: default phase 1); "
                    "a file or a name in scenarios/")
    pp.add_argument("--json", action="store_true", help="the summary.json keys, as JSON")

    dg = command("diagnose", cmd_diagnose, "locate, name, model and refit what a recording shows the twin lacks")
    dg.add_argument("scenario", help="the scenario of the recorded experiment: " + SCENARIO_HELP)
    dg.add_argument("recording", help="the recording CSV (docs/recordings.md gives its format)")
    dg.add_argument("--out", required=True, metavar="DIR", help="output folder (new or empty, or replaced with --force)")
    dg.add_argument("--validate", metavar="CSV", help="a held-out recording of the same rig under other conditions")
    dg.add_argument("--jobs", type=JOBS, default=2, metavar="N", help="parallel simulation processes")
    dg.add_argument("--drive", choices=("controller", "torque"), default="controller",
                    help="drive the twin by the scenario's controller or replay the recorded torque")
    dg.add_argument("--event-allowance", choices=("measured", "none"), default="measured", help="inflate the noise "
                    "over each engagement by the model-form residual measured on rigs of other form, or not")
    writes(dg, "a non-empty --out folder")
    long_running(dg)

    bm = command("benchmark", cmd_benchmark, "score the diagnosis over a bank made by twin testbench --bank")
    bm.add_argument("--bank", required=True, metavar="DIR", help="the bank folder (with cases/)")
    bm.add_argument("--answers", required=True, metavar="FILE", help="the bank's answer key (read only to score)")
    bm.add_argument("--out", metavar="FILE", help="write the scored results as JSON here (default: print only)")
    bm.add_argument("--limit", type=whole(1, 10**6, "a number of cases"), metavar="N",
                    help="only the first N cases (default: all)")
    bm.add_argument("--jobs", type=JOBS, default=2, metavar="N", help="parallel simulation processes")
    writes(bm, "an existing --out file")
    long_running(bm)

    ef = command("effects", cmd_effects, "list the effect library (Markdown table)")
    ef.add_argument("--model", default="underdrive", help="model whose members and clutches the effects name")

    be = command("bench", cmd_bench, "cost per step against a bare mujoco rollout and an ODE peer, real-time factor, "
                 "accuracy against timestep, scaling, diagnosis wall time, measured on this machine")
    bench_args.add_arguments(be, writes)
    long_running(be)

    add_commands(command)   # twin log, diagnose-log, benchmark-logs, fleet, sweep
    command("list", cmd_list, "list the scenarios in scenarios/ and the models in models/")
    return p


# ----- running a command ----------------------------------------------------------------------


def _one_line(text: str) -> str:
    line = " ".join(text.split())
    return line if len(line) <= 300 else line[:300] + "..."


def _say(line: str) -> None:
    try:
        print(line, file=sys.stderr, flush=True)
    except (OSError, ValueError):   # stderr closed too: nothing left to tell
        pass


def _stdout_to_devnull() -> None:
    """After a closed pipe: later writes (and the flush at exit) go nowhere instead of raising."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):
        pass


def _progress_for(args) -> Progress:
    wanted = getattr(args, "progress", None)
    if wanted is None and hasattr(args, "progress"):
        try:
            wanted = sys.stderr.isatty()
        except (AttributeError, ValueError):
            wanted = False
    if not wanted:
        return NULL
    # a run is often over in a second: no bar for it; the other commands count long steps
    return Bars(sys.stderr, delay_s=PROGRESS_DELAY_S if getattr(args, "command", None) == "run" else 0.0)


def main(argv=None) -> int:
    progress: Progress = NULL
    try:
        try:
            args = build_parser().parse_args(argv)
            progress = _progress_for(args)
            code = args.func(args, progress)
            sys.stdout.flush()
            return code
        except TwinInputError as exc:
            progress.close()
            _say(f"twin: error: {exc}")
            return EXIT_INPUT
        except TwinRunError as exc:
            progress.close()
            _say(f"twin: run stopped: {exc}")
            return EXIT_RUN
        except BrokenPipeError:
            raise
        except OSError as exc:   # a full disk, a folder removed under the run
            progress.close()
            where = f"{exc.filename}: " if exc.filename else ""
            _say(f"twin: run stopped: {where}{exc.strerror or exc}; nothing was written")
            return EXIT_RUN
        except Exception as exc:
            if os.environ.get("TWIN_TRACEBACK"):
                raise
            progress.close()
            _say(f"twin: internal error: {type(exc).__name__}: {_one_line(str(exc))} (TWIN_TRACEBACK=1 shows "
                 "where; please report it)")
            return EXIT_INTERNAL
    except KeyboardInterrupt:
        progress.close()
        _say("twin: interrupted; nothing was written")
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        progress.close()
        _stdout_to_devnull()
        return EXIT_PIPE


if __name__ == "__main__":
    sys.exit(main())
