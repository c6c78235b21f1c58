"""``twin fleet diagnose``, ``twin fleet bench`` and ``twin sweep``: batches on Dask (twin.fleet).

Dask, pyarrow and the twin's own batch code are imported when a command runs, so that
registering the commands costs the command line nothing."""

from __future__ import annotations

import argparse
import json
import sys

from twin.commands.args import SEED, whole
from twin.errors import TwinInputError

WORKERS = whole(1, 256, "a number of workers")
EXIT_INTERRUPTED = 130   # as the command line's own Ctrl-C (128 + SIGINT)
DEFAULT_WORKERS = 2
SWEEP_HELP = "run a scenario over a design of its fields (clutch capacity, ramps, torque intervention, load); " \
             "one row per run with the shift-quality metrics, and the trade-offs with their Pareto fronts"
FLEET_HELP = "batches over a fleet on Dask: diagnose every recording and log of a manifest; measure what a batch costs"


def _cluster_args(c) -> None:
    c.add_argument("--scheduler", metavar="ADDRESS", help="a running Dask scheduler to use (tcp://HOST:PORT; its "
                   "workers must see the same files) instead of a new local cluster")
    c.add_argument("--workers", type=WORKERS, metavar="N", help=f"worker processes of the local cluster, one thread "
                   f"each (default: {DEFAULT_WORKERS}; not with --scheduler)")


def _batch_args(c, what: str) -> None:
    c.add_argument("--out", required=True, metavar="DIR", help=f"the batch folder: new or empty, or one of an earlier "
                   f"{what} to go on with (its finished tasks are reused)")
    _cluster_args(c)
    c.add_argument("--force", action="store_true", help="replace a non-empty --out folder whole (nothing of the old "
                   "is kept, finished tasks neither)")
    c.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="a progress bar on stderr: tasks done, elapsed, time left (default: when stderr is a terminal)")


def add_commands(command) -> None:
    """Register ``twin fleet`` (diagnose, bench) and ``twin sweep`` with the command line's
    ``command(name, func, help)``."""
    f = command("fleet", cmd_fleet, FLEET_HELP)
    sub = f.add_subparsers(dest="fleet_command", required=True, metavar="SUBCOMMAND",
                           help="diagnose (a manifest's recordings and logs) or bench (what a batch costs)")

    def subcommand(name: str, func, help_text: str):
        c = sub.add_parser(name, help=help_text, description=help_text, formatter_class=f.formatter_class)
        c.set_defaults(func=func)
        return c

    d = subcommand("diagnose", cmd_fleet_diagnose, "diagnose every recording (as twin diagnose) and every log with "
                   "its channel map (as twin diagnose-log) of a manifest, one Dask task each; a results table and the "
                   "fleet's report")
    d.add_argument("manifest", help="the manifest: a CSV (unit,recording,scenario[,validate,drive] or "
                   "unit,log,channels,scenario) or a TOML file with [[recordings]] (docs/fleet.md)")
    _batch_args(d, "twin fleet diagnose")
    b = subcommand("bench", cmd_fleet_bench, "measure a batch's throughput at 1 and 2 workers and Dask's overhead "
                   "per task against a direct call, on a sweep of real twin runs; extrapolate to more workers")
    b.add_argument("scenario", nargs="?", default="amt_truck_upshifts", help="the scenario whose runs are the "
                   "tasks (each should take a second or more)")
    b.add_argument("--tasks", type=whole(2, 1000, "a number of tasks"), default=8, metavar="N",
                   help="runs per measurement")
    b.add_argument("--rounds", type=whole(1, 20, "a number of rounds"), default=3, metavar="ROUNDS",
                   help="every measurement repeated this many times, the order of 1 and 2 workers alternating; the "
                        "figures are the medians (default: 3)")
    b.add_argument("--json", action="store_true", help="as JSON")
    s = command("sweep", cmd_sweep, SWEEP_HELP)
    s.add_argument("scenario", help="scenario file (.toml), or the name of one in scenarios/")
    s.add_argument("--vary", action="append", default=[], metavar="NAME=LO:HI:N",
                   help="a field and its range, N values from LO to HI (NAME=LO:HI with --lhs): load.torque_Nm, "
                        "controller.KEY, clutch.KEY, params.NAME, capacity.CLUTCH, shifts[I].KEY or shifts.KEY "
                        "(docs/fleet.md); repeatable, full factorial")
    s.add_argument("--lhs", type=whole(1, 100_000, "a number of runs"), metavar="N",
                   help="N runs of a Latin hypercube over the ranges instead of the full factorial")
    s.add_argument("--seed", type=SEED, default=None, help="with --lhs: the seed of the hypercube (default: 0)")
    _batch_args(s, "twin sweep")


def _check_cluster(args, where: str) -> None:
    if args.scheduler and args.workers is not None:
        raise TwinInputError(where, "--workers", "not used with --scheduler (its workers are the scheduler's); expected "
                             "one of them")


def _client(args, where: str):
    from twin.fleet.batch import dask_client

    return dask_client(args.scheduler, args.workers or DEFAULT_WORKERS, where=where)


def _interrupted(out, progress) -> int:
    """Ctrl-C during a batch: what was finished is kept, and said so (exit code 130)."""
    progress.close()
    print(f"twin: interrupted; the finished tasks are kept in {out}/tasks and a rerun goes on from them; the "
          "table and the report were not written", file=sys.stderr, flush=True)
    return EXIT_INTERRUPTED


def cmd_fleet(args, progress) -> int:   # argparse requires a subcommand; this is never reached
    raise TwinInputError("twin fleet", "SUBCOMMAND", "expected diagnose or bench")


def cmd_fleet_diagnose(args, progress) -> int:
    from twin.fleet.diagnose import diagnose_fleet, open_folder
    from twin.fleet.manifest import read_manifest
    from twin.fleet.store import MARKER

    manifest = read_manifest(args.manifest)   # bad input ends here, before any work
    _check_cluster(args, "twin fleet diagnose")
    open_folder(manifest, args.out, force=args.force, create=False)
    try:
        with _client(args, "twin fleet diagnose") as client:
            done = diagnose_fleet(manifest, open_folder(manifest, args.out, force=args.force), client,
                                  progress=progress)
    except KeyboardInterrupt:
        return _interrupted(args.out, progress)
    o, rep = done.outcome, done.report
    verdicts = ", ".join(f"{v} {n}" for v, n in rep["verdicts"].items()) or "none diagnosed"
    logs = rep.get("logs", 0)
    what = f"{len(done.rows) - logs} recording(s) and {logs} log(s)" if logs else f"{len(done.rows)} recording(s)"
    print(f"{what}: {verdicts}; {len(rep['errors'])} error(s), {len(rep['outliers'])} outlier(s) "
          f"(> {rep['outlier_sigma']:g} robust sigma); {o.computed} diagnosed, {o.reused} reused, in {o.wall_s:.1f} s; "
          f"wrote {args.out}/results.parquet, results.csv, report.json, report.md and {len(done.files) - 4} plot(s) "
          f"(finished tasks in {args.out}/tasks, {MARKER})")
    return 0


def cmd_sweep(args, progress) -> int:
    from twin.fleet.sweep import open_folder, plan_sweep, run_sweep

    if args.seed is not None and args.lhs is None:
        raise TwinInputError("twin sweep", "--seed", "used only with --lhs (a full-factorial grid draws nothing)")
    plan = plan_sweep(args.scenario, args.vary, lhs=args.lhs, seed=args.seed or 0)   # every point checked, before any work
    _check_cluster(args, "twin sweep")
    open_folder(plan, args.out, force=args.force, create=False)
    try:
        with _client(args, "twin sweep") as client:
            done = run_sweep(plan, open_folder(plan, args.out, force=args.force), client, progress=progress)
    except KeyboardInterrupt:
        return _interrupted(args.out, progress)
    o, s = done.outcome, done.summary
    front = s["pareto_fronts"].get("shift0", {}).get("time_jerk", [])
    print(f"{s['runs']} run(s) ({s['design']}): {o.computed} run, {o.reused} reused, {s['errors']} error(s), in "
          f"{o.wall_s:.1f} s; shift 0's time-jerk Pareto front: {len(front)} run(s); wrote {args.out}/results.parquet, "
          f"results.csv, sweep.json and {len(done.files) - 3} plot(s)")
    return 0


def cmd_fleet_bench(args, progress) -> int:
    from twin.fleet.bench import bench_table, fleet_bench

    result = fleet_bench(args.scenario, tasks=args.tasks, rounds=args.rounds, progress=progress,
                         say=lambda s: print(s, file=sys.stderr))
    print(json.dumps(result, indent=2) if args.json else bench_table(result))
    return 0
