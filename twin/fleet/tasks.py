"""The tasks a batch runs on its workers, each a plain function of plain arguments returning a
record ``{"row": {...}, "detail": {...}, "reusable": bool}``:

- :func:`diagnose_task`: one recording's diagnosis (:func:`twin.diagnosis.verdict.diagnose`, one
  process: the worker is the unit of parallelism), its row of the fleet table and its whole
  ``diagnosis.json`` as the detail;
- :func:`log_diagnose_task`: one measurement log's whole-log diagnosis
  (:func:`twin.diagnosis.log_diagnosis.diagnose_log`, one process), its row and its whole
  ``log_diagnosis.json`` as the detail;
- :func:`sweep_task`: one scenario run at one point of a sweep (:func:`twin.sim.run.run`) and the
  shift-quality metrics of each shift (:mod:`twin.analysis.shift_quality`).

Bad input (TwinInputError) and a fault during a run (TwinRunError) are the task's result, an error
row with the one-line message, and are kept like any result: the same inputs give the same error.
Anything else is raised, for Dask to retry (twin.fleet.batch)."""

from __future__ import annotations

import math
import time
import tomllib
from pathlib import Path
from typing import Any, Mapping, Sequence

from twin.errors import TwinInputError, TwinRunError

OK, ERROR = "ok", "error"


def error_record(message: str, *, reusable: bool = True) -> dict:
    return {"row": {"status": ERROR, "error": message}, "detail": None, "reusable": reusable}


def _guarded(fn, *args) -> dict:
    t0 = time.perf_counter()
    try:
        record = fn(*args)
    except TwinInputError as exc:
        record = error_record(f"bad input: {exc}")
    except TwinRunError as exc:
        record = error_record(f"run stopped: {exc}")
    record["row"]["wall_time_s"] = time.perf_counter() - t0
    return record


# ----- a diagnosis ------------------------------------------------------------------------------------
def diagnosis_row(d: Mapping) -> dict:
    """The fleet table's columns of one ``diagnosis.json``: the verdict, the named effects'
    parameters with their 1-sigma uncertainty (``<effect>.<param>``, ``<effect>.<param>.std``), the
    calibration (``calibration.<name>``, a relative change) and the RMS per channel before (the
    nominal twin) and after (the chosen model), in the channel's units."""
    v = d["verdict_detail"]
    row: dict[str, Any] = {"status": OK, "error": None, "verdict": d["verdict"], "verdict_kind": v["kind"],
                           "tied": "; ".join(v["tied"]) or None, "score": d["chosen_score"],
                           "simulations": d["simulations"], "findings": "; ".join(d["findings"]) or None}
    chosen = next(c for c in d["candidates"] if c["effect"] == d["chosen"])
    if v["kind"] in ("effects", "indistinguishable"):
        for e in chosen["effects"]:
            for p in e["params"]:
                row[f"{e['label']}.{p['name']}"] = p["value"]
                row[f"{e['label']}.{p['name']}.std"] = p["std"]
    for p in d["calibration_detail"]:
        row[f"calibration.{p['name']}"] = p["value"]
    for c, x in d["rms_before"].items():
        row[f"rms_before.{c}"] = x
    for c, x in d["rms_after"].items():
        row[f"rms_after.{c}"] = x
    return row


def _diagnose(scenario_path: str, recording: str, validate: str | None, drive: str) -> dict:
    from twin.diagnosis.verdict import diagnose
    from twin.io.scenario import load_scenario

    result, _ = diagnose(load_scenario(scenario_path), recording, validate_path=validate, jobs=1, drive=drive)
    d = result.to_json()
    return {"row": diagnosis_row(d), "detail": d, "reusable": True}


def diagnose_task(scenario_path: str, recording: str, validate: str | None = None, drive: str = "controller") -> dict:
    """One recording diagnosed against its scenario (a record; see the module)."""
    return _guarded(_diagnose, scenario_path, recording, validate, drive)


# ----- a log's diagnosis -----------------------------------------------------------------------------
LOG_CALIBRATION = "log_calibration"   # a log's calibration columns: as fitted, not a change from nominal


def is_log_detail(d: Mapping) -> bool:
    """Whether a record's detail is a log's ``log_diagnosis.json`` (else a recording's ``diagnosis.json``)."""
    return "heldout" in d and "segments" in d


def log_effects(d: Mapping) -> list[tuple[str, list[dict]]]:
    """The named effects of a log's verdict (none unless it is ``effects`` or ``indistinguishable``),
    each (label, its parameters as ``{"name", "value", "std", "unit", "fixed"}``): the profiled
    parameter with its 1 sigma across the log's segments, the others held as screened (fixed)."""
    from twin.effects import EFFECTS, EffectInstance

    v = d["verdict_detail"]
    if v["kind"] not in ("effects", "indistinguishable"):
        return []
    cand = next(c for c in d["candidates"] if c["key"] == d["verdict_candidate"])
    out = []
    for e in v["effects"]:
        eff = EFFECTS[e["id"]]
        params = []
        for name, value in e["values"].items():
            fitted = cand["params"].get(name)
            params.append({"name": name, "value": value, "std": None if fitted is None else fitted["std"],
                           "unit": eff.param(name).unit, "fixed": fitted is None})
        out.append((EffectInstance(e["id"], e["values"], e["options"]).label(), params))
    return out


def log_calibration(d: Mapping) -> dict[str, dict]:
    """A log's calibration across its segments (the torque's ``gain`` and ``offset_Nm``, ``mass`` as
    a factor of the layout's where the layout has a vehicle, each moving clutch's map), as fitted:
    name -> {"value", "std"}; the signals' ages are left out (timing, not the vehicle)."""
    return {n: {"value": c["value"], "std": c["std"]} for n, c in d["calibration"].items()
            if not n.startswith("age:")}


def log_heldout(d: Mapping) -> tuple[str, float | None, dict]:
    """The held-out shifts' reduction of the residual RMS against the nominal twin, for the model the
    verdict names (``fitted`` with an effect, else ``calibrated``, as ``twin diagnose-log`` prints
    it): (model, mean over the signals, per signal)."""
    model = "fitted" if d["verdict_candidate"] else "calibrated"
    held = d["heldout"]
    return model, held.get(f"mean_reduction_{model}"), dict(held.get(f"reduction_{model}") or {})


def log_row(d: Mapping) -> dict:
    """The fleet table's columns of one ``log_diagnosis.json``: the verdict, its evidence (BIC gain
    over the calibrated twin) and whether the held-out shifts replicate it, the variants never named
    because their fit lies at an end of its range (``unidentified``), the segments and shifts,
    the held-out reduction (``heldout_reduction``, per signal ``heldout_reduction.<signal>``), the
    named effects' parameters (``<effect>.<param>``, ``.std``) and the calibration as fitted
    (``log_calibration.<name>``, ``.std``)."""
    v = d["verdict_detail"]
    cand = next((c for c in d["candidates"] if c["key"] == d["verdict_candidate"]), None)
    model, mean, per = log_heldout(d)
    row: dict[str, Any] = {"status": OK, "error": None, "verdict": d["verdict"], "verdict_kind": v["kind"],
                           "tied": "; ".join(v["tied"]) or None, "score": None if cand is None else cand["bic_gain"],
                           "simulations": d["simulations"], "segments": len(d["segments"]),
                           "shifts": sum(1 for s in d["segments"] if s["kind"] == "shift"),
                           "replicated": d["verdict_replicated"], "not_replicated": d["verdict_not_replicated"],
                           "unidentified": "; ".join(d.get("unidentified", [])) or None,
                           "heldout_model": model, "heldout_reduction": mean}
    row.update({f"heldout_reduction.{q}": r for q, r in sorted(per.items())})
    for label, params in log_effects(d):
        for p in params:
            row[f"{label}.{p['name']}"] = p["value"]
            row[f"{label}.{p['name']}.std"] = p["std"]
    for name, c in log_calibration(d).items():
        row[f"{LOG_CALIBRATION}.{name}"] = c["value"]
        row[f"{LOG_CALIBRATION}.{name}.std"] = c["std"]
    return row


def _diagnose_log(scenario_path: str, log: str, channels: str) -> dict:
    from twin.diagnosis.log_diagnosis import diagnose_log
    from twin.io.scenario import load_scenario

    d = diagnose_log(load_scenario(scenario_path), log, channels, jobs=1)
    return {"row": log_row(d), "detail": d, "reusable": True}


def log_diagnose_task(scenario_path: str, log: str, channels: str) -> dict:
    """One measurement log diagnosed whole through its channel map against its scenario (a record;
    see the module)."""
    return _guarded(_diagnose_log, scenario_path, log, channels)


# ----- a sweep run -----------------------------------------------------------------------------------
METRICS = ("shift_time_s", "peak_accel_rad_s2", "rms_accel_rad_s2", "peak_jerk_rad_s3", "rms_jerk_rad_s3",
           "vdv_rad_s-1.75")


def quality_columns(i: int, q: Mapping) -> dict:
    """Shift ``i``'s columns (``shift<i>.<metric>``) from its shift-quality JSON."""
    p = f"shift{i}."
    row: dict[str, Any] = {p + "t_s": q["t_s"], p + "from": q["from"], p + "to": q["to"]}
    row.update({p + k: q[k] for k in METRICS})
    row[p + "slip_energy_J"] = math.fsum(q["slip_energy_J"].values())
    row.update({f"{p}slip_energy_J.{c}": e for c, e in sorted(q["slip_energy_J"].items())})
    row[p + "torque_hole_depth_Nm"] = q["torque_hole"]["depth_Nm"]
    row[p + "torque_hole_duration_s"] = q["torque_hole"]["duration_s"]
    row[p + "overshoot_rpm"] = q["speed_overshoot"]["overshoot_rpm"]
    row[p + "window_truncated"] = q["window_truncated"]
    return row


def _sweep_run(scenario_text: str, scenario_path: str, places: Mapping, point: Mapping[str, float]) -> dict:
    from twin.analysis.shift_quality import shift_qualities
    from twin.fleet.vary import check_point
    from twin.sim.run import run

    raw = tomllib.loads(scenario_text)
    scenario = check_point(raw, {k: tuple(map(tuple, v)) for k, v in places.items()}, point, scenario_path,
                           Path(scenario_path))
    result = run(scenario.spec)
    qualities = [q.to_json() for q in shift_qualities(result)]
    row: dict[str, Any] = {"status": OK, "error": None, "warnings": "; ".join(result.warnings) or None}
    for i, q in enumerate(qualities):
        row.update(quality_columns(i, q))
    return {"row": row, "detail": {"shift_quality": qualities}, "reusable": True}


def sweep_task(scenario_text: str, scenario_path: str, places: Mapping[str, Sequence], point: Mapping[str, float]) -> dict:
    """The scenario (its text) run with the varied fields (``places``, twin.fleet.vary.targets) at
    ``point`` (a record; see the module)."""
    return _guarded(_sweep_run, scenario_text, scenario_path, places, point)
