"""The measurement-log commands: ``twin log`` (:mod:`twin.commands.logs`), ``twin diagnose-log LOG
--channels MAP.toml --scenario SCN --out DIR`` (a whole log diagnosed, segment by segment) and
``twin benchmark-logs DIR --answers FILE --scenario SCN`` (the whole-log diagnosis scored over a
folder of vehicle logs against its answer key).

The diagnosis is imported when a command runs, so that registering them costs the command line
nothing."""

from __future__ import annotations

import argparse

from twin.commands.args import JOBS, whole
from twin.commands.logs import add_log_command

PROGRESS_HELP = "progress bars on stderr: counts, elapsed time, time left (default: when stderr is a terminal)"


def _common(c, what: str) -> None:
    c.add_argument("--scenario", required=True, metavar="SCN", help="the twin's settings for the log's vehicle: its "
                   "model, timestep and clutch model (a file or a name in scenarios/, e.g. ev_vehicle_log)")
    c.add_argument("--jobs", type=JOBS, default=2, metavar="N", help="parallel simulation processes")
    c.add_argument("--force", action="store_true", help=f"replace {what} whole (nothing of the old is kept)")
    c.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None, help=PROGRESS_HELP)


def add_log_commands(command) -> None:
    """Register ``twin log``, ``twin diagnose-log`` and ``twin benchmark-logs`` with the command line's
    ``command(name, func, help)``."""
    add_log_command(command)
    d = command("diagnose-log", cmd_diagnose_log, "diagnose a whole measurement log driven by what it recorded: its "
                "shifts and steady stretches, an effect per segment, one verdict, held-out shifts")
    d.add_argument("log", help="the log: an MDF4 file (.mf4) or a multi-rate CSV (docs/logs.md)")
    d.add_argument("--channels", required=True, metavar="MAP.toml", help="the log's channel map (docs/logs.md)")
    d.add_argument("--out", required=True, metavar="DIR", help="output folder (new or empty, or replaced with --force)")
    _common(d, "a non-empty --out folder")
    b = command("benchmark-logs", cmd_benchmark_logs, "score the whole-log diagnosis over a folder of vehicle logs "
                "made by twin testbench --vehicle-logs, against its answer key")
    b.add_argument("folder", metavar="DIR", help="the folder of vehicle logs (with logs.json)")
    b.add_argument("--answers", required=True, metavar="FILE", help="the logs' answer key (read only to score)")
    b.add_argument("--out", metavar="FILE", help="write the scored results as JSON here (default: print only)")
    b.add_argument("--limit", type=whole(1, 10**6, "a number of logs"), metavar="N",
                   help="only the first N logs (default: all)")
    _common(b, "an existing --out file")


def cmd_diagnose_log(args, progress) -> int:
    from twin.diagnosis.log_outputs import diagnose_log_to_folder
    from twin.io.scenario import load_scenario

    result = diagnose_log_to_folder(load_scenario(args.scenario), args.log, args.channels, args.out, jobs=args.jobs,
                                    force=args.force, progress=progress)
    shifts = sum(1 for s in result["segments"] if s["kind"] == "shift")
    held = result["heldout"].get("mean_reduction_fitted" if result["verdict_candidate"] else "mean_reduction_calibrated")
    print(f"verdict: {result['verdict']} ({len(result['segments'])} segments, {shifts} shifts, "
          f"{result['wall_time_s']:.1f} s); held-out shifts: "
          f"{'-' if held is None else f'{100 * held:.0f}%'} lower residual RMS than the nominal twin; wrote "
          f"{args.out}/{', '.join(result['files'][:-1])} and {result['files'][-1]}")
    if result.get("unidentified"):
        print(f"not named, at an end of its range (no finite interval): {', '.join(result['unidentified'])}")
    return 0


def cmd_benchmark_logs(args, progress) -> int:
    from twin.diagnosis.log_benchmark import run_log_benchmark, table
    from twin.io.outputs import check_output_file, write_json
    from twin.io.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    if args.out:
        check_output_file(args.out, force=args.force)
    scored = run_log_benchmark(args.folder, args.answers, scenario, limit=args.limit, jobs=args.jobs,
                               progress=progress)
    if args.out:
        write_json(args.out, scored)
    print(table(scored))
    return 0
