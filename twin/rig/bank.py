"""The bank: a plan of test-bench cases (single effects at three levels, pairs, no effect, out of
the library), recorded in worker processes, with the answers kept in a separate file."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from twin.effects import (
    EFFECTS,
    EffectInstance,
    bearing_friction,
    check_instance,
    clutch_drag,
    clutch_lag,
    inertia_error,
    load_viscous,
    sensor_delay,
    shaft_compliance,
    velocity_jump,
)
from twin.errors import TwinInputError, TwinRunError
from twin.io.outputs import (
    atomic_file,
    check_output_dir,
    check_output_file,
    json_default,
    staged_dir,
    write_text,
)
from twin.io.recording import Recording, RecordingMeta, write_recording
from twin.io.scenario import Scenario
from twin.progress import progress_of
from twin.rig import zoo
from twin.rig.testbench import SensorChain, Tolerances, record_case
from twin.sim.spec import Ripple
from twin.sim.workers import map_tasks, worker_pool

# ----- the benchmark bank -------------------------------------------------------------------------
# Single effects: each effect's own bank levels (Effect.bank_levels), from about the noise level to
# clearly visible, named by these levels.
LEVELS = ("low", "mid", "high")


# Two-effect cases: (effect id, options, values) each.
BANK_PAIRS = [
    [(clutch_drag.EFFECT.id, {}, {"drag_Nms_per_rad": 0.03}), (load_viscous.EFFECT.id, {}, {"c_Nms_per_rad": 0.05})],
    [(velocity_jump.EFFECT.id, {}, {"event_interval_s": 0.01}),
     (sensor_delay.EFFECT.id, {"channel": "input_speed_rpm"}, {"delay_s": 0.01})],
    [(bearing_friction.EFFECT.id, {"member": "output"}, {"torque_Nm": 0.2}),
     (clutch_lag.EFFECT.id, {}, {"delay_s": 0.02, "ramp_s": 0.0})],
    [(shaft_compliance.EFFECT.id, {"side": "input"}, {"stiffness_Nm_per_rad": 60.0, "damping_ratio": 0.05}),
     (inertia_error.EFFECT.id, {"member": "ring2"}, {"factor": 1.5})],
]


# No-effect cases: spread over the rigs, as many on each; at least 30 so that a false-positive rate
# of 2% can be told from one of 10%.
BANK_NONE = 32
# The rigs the bank is drawn from: the twin's own test bench and the zoo's variants, which differ
# from the twin in form (twin.rig.zoo). Each case goes to the next rig, in turn, that can represent
# its effects; the out-of-library ripples only the bench can apply.
BENCH = zoo.BENCH
RIGS = (BENCH, *zoo.VARIANTS)
BANK_OUT_OF_LIBRARY = [Ripple("sun", 0.1, 2.0), Ripple("carrier", 0.3, 6.0), Ripple("sun", 0.03, 1.0)]
VALIDATION_CONDITIONS = ({"load_torque_Nm": 1.6}, {"set_speed_rpm": 220.0})


def bank_plan(layout, rigs: tuple[str, ...] = RIGS) -> list[dict]:
    """The cases of the bank, in a fixed order (the ids given to them are opaque), each with its rig."""
    plan = _plan(layout)
    turn = 0
    for item in plan:
        able = [r for r in rigs if r == BENCH and BENCH in rigs or
                (r != BENCH and not item.get("ripples") and zoo.get(r).supports(item["effects"]))]
        item["rig"] = able[turn % len(able)] if able else BENCH
        turn += 1
    return plan


def _plan(layout) -> list[dict]:
    plan = []
    for eid, effect in EFFECTS.items():
        for level, case in zip(LEVELS, effect.bank_levels):
            plan.append({"kind": "single", "level": level,
                         "effects": [check_instance(EffectInstance(eid, case.values, case.options), layout, "bank",
                                                    eid)]})
    for pair in BANK_PAIRS:
        plan.append({"kind": "pair", "level": "mid",
                     "effects": [check_instance(EffectInstance(e, v, o), layout, "bank", e) for e, o, v in pair]})
    for _ in range(BANK_NONE):
        plan.append({"kind": "none", "level": "none", "effects": []})
    for r in BANK_OUT_OF_LIBRARY:
        plan.append({"kind": "out_of_library", "level": "mid", "effects": [], "ripples": [r]})
    return plan


def _bank_case(args):
    """One case of the bank (runs in a worker process: takes and returns plain data)."""
    scenario_path, index, item, seed = args
    from twin.io.scenario import load_scenario

    scenario = load_scenario(scenario_path)
    effects = [check_instance(EffectInstance(e["id"], e["values"], e["options"]), scenario.layout, "bank", e["id"])
               for e in item["effects"]]
    ripples = [Ripple(**r) for r in item.get("ripples", ())]
    cond = VALIDATION_CONDITIONS[index % len(VALIDATION_CONDITIONS)]
    rig_name = item.get("rig", BENCH)
    if rig_name == BENCH:
        rec, answer, rig = record_case(scenario, effects, seed=seed, ripples=ripples)
        val, val_answer, _ = record_case(scenario, effects, seed=seed + 1, ripples=ripples, rig=rig, conditions=cond)
    else:   # the same seed is the same rig; the other conditions give new noise
        try:
            rec, answer = zoo.record(rig_name, scenario, effects, seed=seed, signature=True)
            val, val_answer = zoo.record(rig_name, scenario, effects, seed=seed, conditions=cond, signature=True)
        except TwinRunError as exc:   # the rig tripped (its own speed loop went unstable): the bench records it
            rec_plain, val_plain, answer = _bank_case((scenario_path, index, dict(item, rig=BENCH), seed))
            answer["rig_tripped"] = {"rig": rig_name, "fault": str(exc)}
            return rec_plain, val_plain, answer
    answer.update(kind=item["kind"], level=item["level"], validation_conditions=cond, variant=rig_name,
                  validation_signature_sigma=val_answer["signature_sigma"])
    return _plain(rec), _plain(val), answer


def _plain(rec: Recording) -> tuple:
    m = rec.meta
    return ((m.sample_rate_hz, m.shift_command_s, m.set_speed_rpm, m.load_torque_Nm, dict(m.extra)),
            np.asarray(rec.time_s), {k: np.asarray(v) for k, v in rec.channels.items()})


def _unplain(data: tuple) -> Recording:
    (rate, shifts, speed, load, extra), ts, channels = data
    return Recording(meta=RecordingMeta(rate, shifts, speed, load, extra), time_s=ts, channels=channels)


def check_bank_outputs(scenario: Scenario, out_dir, answers_file, *, force: bool = False) -> None:
    """Before any work: the bank folder and the answer key can be written, and are kept apart."""
    if Path(answers_file).resolve().is_relative_to(Path(out_dir).resolve()):
        raise TwinInputError(str(answers_file), "--answers", "expected a file outside the bank folder (the key must be "
                             "kept apart)")
    check_output_dir(out_dir, force=force, inputs=[scenario.path], field="--bank")
    check_output_file(answers_file, force=force, field="--answers")


def make_bank(scenario: Scenario, out_dir: Path, answers_file: Path, *, seed: int = 2018, jobs: int = 1,
              limit: int | None = None, force: bool = False, progress=None, rigs: tuple[str, ...] = RIGS) -> dict:
    """Generate the bank: ``out_dir/cases/<id>/{recording.csv, validation.csv, scenario.toml}``
    and the answer key in ``answers_file`` (kept apart: nothing under out_dir names an effect).
    Both are checked first (``force``: replace them) and written whole at the end; ``progress``
    (:mod:`twin.progress`) counts the cases."""
    check_bank_outputs(scenario, out_dir, answers_file, force=force)
    plan = bank_plan(scenario.layout, rigs)
    rng = np.random.default_rng(seed)
    order = rng.permutation(len(plan))          # opaque ids: case numbers carry no hint
    plan = [plan[i] for i in order][:limit]
    plain = [dict(item, effects=[e.to_json() for e in item["effects"]],
                  ripples=[r.__dict__ for r in item.get("ripples", ())]) for item in plan]
    tasks = [(str(scenario.path), i, item, seed * 1000 + 7 * i) for i, item in enumerate(plain)]
    pool = worker_pool(jobs) if jobs > 1 else None
    try:
        with progress_of(progress).task("bank", total=len(tasks), unit="case") as task:
            results = map_tasks(pool, _bank_case, tasks, task)
    finally:
        if pool is not None:
            pool.shutdown()
    scenario_text = Path(scenario.path).read_text()
    answers = {"scenario": scenario.name, "seed": seed, "sensor_chain": SensorChain().__dict__,
               "tolerances": Tolerances().__dict__, "cases": {}}
    # the key is renamed into place just after the folder: a failure before leaves neither
    with atomic_file(answers_file, "w", encoding="utf-8") as key, staged_dir(out_dir, force=force, field="--bank") as tmp:
        for i, (rec, val, answer) in enumerate(results):
            rec, val = _unplain(rec), _unplain(val)
            case_id = f"case_{i:03d}"
            folder = tmp / "cases" / case_id
            folder.mkdir(parents=True)
            write_recording(folder / "recording.csv", rec)
            write_recording(folder / "validation.csv", val)
            write_text(folder / "scenario.toml", scenario_text)
            answers["cases"][case_id] = answer
        key.write(json.dumps(answers, indent=2, default=json_default) + "\n")
    return answers
