"""``twin testbench --vehicle-logs DIR --answers FILE [--model NAME] [--count N] [--duration-s S]
[--seed N] [--effect ...]``: CAN-style vehicle logs (MF4 and channel maps) from the vehicle rig, the
answer key kept apart (:mod:`twin.rig.vehicle_logs`).

The rig is imported when the command runs, so that registering the options costs the command line
nothing."""

from __future__ import annotations

import time

from twin.commands.args import flag_of, positive_float, whole
from twin.errors import TwinInputError

VEHICLE_ONLY = ("model", "count", "duration_s")
NOT_WITH = ("scenario", "out", "answer", "set_speed_rpm", "load_torque_Nm", "bank", "jobs", "limit", "plan")
USAGE = "expected --vehicle-logs DIR --answers FILE [--model NAME] [--count N] [--duration-s S] [--seed N]"


def add_vehicle_log_args(tb) -> None:
    """The options of ``twin testbench`` that make vehicle logs."""
    tb.add_argument("--vehicle-logs", metavar="DIR", help="write CAN-style vehicle logs from the vehicle rig into DIR "
                    "(vehicle_log_NNN.mf4 with its channel map, logs.json); their answer key to --answers")
    tb.add_argument("--model", metavar="NAME", help="with --vehicle-logs: the vehicle layout (ev_two_speed_vehicle, "
                    "the default, or amt_truck)")
    tb.add_argument("--count", type=whole(1, 100, "a number of logs"), metavar="N",
                    help="with --vehicle-logs: how many logs (default: 1)")
    tb.add_argument("--duration-s", type=positive_float, metavar="S",
                    help="with --vehicle-logs: each log's length in s (default: 180)")


def vehicle_logs_command(args, progress) -> int | None:
    """Run ``twin testbench --vehicle-logs``; None when the command line does not ask for it."""
    given = [k for k in VEHICLE_ONLY if getattr(args, k) is not None]
    if not args.vehicle_logs:
        if given:
            raise TwinInputError("twin testbench", flag_of(given[0]), "used only with --vehicle-logs; " + USAGE)
        return None
    for key in NOT_WITH:
        if getattr(args, key) not in (None, False):
            name = "SCENARIO" if key == "scenario" else flag_of(key)
            raise TwinInputError("twin testbench", name, "not used with --vehicle-logs; " + USAGE)
    if not args.answers:
        raise TwinInputError("twin testbench", "--answers", "expected a file for the answer key with --vehicle-logs")
    from twin.io.layouts import load_layout
    from twin.rig.testbench import parse_effect_arg
    from twin.rig.vehicle_logs import DEFAULT_MODEL, write_vehicle_logs

    model = args.model or DEFAULT_MODEL
    layout = load_layout(model)
    if args.effect and "none" in args.effect and len(args.effect) > 1:
        raise TwinInputError("twin testbench", "--effect", "expected 'none' alone (every log without an effect) or "
                             "effect ids, not both")
    if args.effect == ["none"]:
        effects = []     # every log without an effect: the false-positive bank
    else:
        effects = [parse_effect_arg(e, layout) for e in args.effect] if args.effect else None
    t0 = time.perf_counter()
    index = write_vehicle_logs(args.vehicle_logs, args.answers, model=model, count=args.count or 1,
                               duration_s=args.duration_s or 180.0, seed=args.seed, effects=effects, force=args.force,
                               progress=progress)
    n = len(index["logs"])
    print(f"wrote {n} log(s) of {model} ({index['shifts']} shifts) to {args.vehicle_logs} and the key to "
          f"{args.answers} in {time.perf_counter() - t0:.1f} s; read one with: {index['logs'][0]['read']}")
    return 0
