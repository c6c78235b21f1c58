"""``twin fleet diagnose``: every recording of a manifest (twin.fleet.manifest) diagnosed as
``twin diagnose`` would (twin.diagnosis.verdict.diagnose), every log as ``twin diagnose-log``
would (twin.diagnosis.log_diagnosis.diagnose_log), one task each, and the fleet's report.

The folder (docs/fleet.md): ``results.parquet`` and ``results.csv`` (one row per recording or log,
in the manifest's order); ``report.json`` and ``report.md`` (twin.fleet.report); ``verdicts.png``,
``calibration.png``, ``log_calibration.png`` and one ``effect_<label>.png`` of histograms per
named effect; ``tasks/`` (each finished diagnosis with its whole ``diagnosis.json`` or
``log_diagnosis.json``, by its content key) and ``batch.json``."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from twin.fleet.batch import Outcome, Task, run_batch
from twin.fleet.manifest import Manifest
from twin.fleet.report import fleet_report, report_markdown, safe_name
from twin.fleet.store import TaskStore, file_digest, task_key
from twin.fleet.table import write_results
from twin.fleet.tasks import diagnose_task, log_diagnose_task
from twin.io.outputs import write_figure, write_json, write_text

KIND = "twin fleet diagnose"
LEAD = ("unit", "recording", "scenario", "status", "error", "verdict", "verdict_kind", "tied", "score")
LOG_LEAD = ("unit", "recording", "log", "channels", "scenario", "status", "error", "verdict", "verdict_kind", "tied",
            "score")   # a manifest with logs


def diagnosis_tasks(manifest: Manifest) -> list[Task]:
    """One task per entry, keyed by the scenario's text and the recordings' bytes and the drive, or
    the log's bytes and its channel map's."""
    out = []
    texts = {p: Path(p).read_text(encoding="utf-8") for p in manifest.scenarios}
    for e in manifest.entries:
        if e.is_log:
            key = task_key("log diagnosis", {"scenario": texts[e.scenario], "log": file_digest(e.log),
                                             "channels": file_digest(e.channels)})
            out.append(Task(key, log_diagnose_task, (str(e.scenario), str(e.log), str(e.channels)), f"unit {e.unit}"))
            continue
        key = task_key("diagnosis", {"scenario": texts[e.scenario], "recording": file_digest(e.recording),
                                     "validate": file_digest(e.validate) if e.validate else None, "drive": e.drive})
        out.append(Task(key, diagnose_task, (str(e.scenario), str(e.recording),
                                             str(e.validate) if e.validate else None, e.drive), f"unit {e.unit}"))
    return out


def entry_columns(e) -> dict:
    """The manifest's columns of an entry's row (paths resolved)."""
    if e.is_log:
        return {"unit": e.unit, "recording": None, "log": str(e.log), "channels": str(e.channels),
                "scenario": str(e.scenario)}
    return {"unit": e.unit, "recording": str(e.recording), "scenario": str(e.scenario)}


@dataclass(frozen=True)
class FleetDone:
    out: Path
    rows: tuple[dict, ...]
    outcome: Outcome
    report: dict
    files: tuple[str, ...]


def _figures(rep: dict) -> dict:
    from twin.report.fleet_plots import plot_histograms, plot_verdict_counts

    figs = {"verdicts": ("verdicts.png", plot_verdict_counts(rep["verdicts"], len(rep["errors"])))}
    for label, eff in rep["effects"].items():
        if eff["params"]:
            figs[label] = (f"effect_{safe_name(label)}.png",
                           plot_histograms(f"{label}: {len(eff['units'])} unit(s)", eff["params"], rep["outlier_sigma"]))
    if rep["calibration"]:
        figs["calibration"] = ("calibration.png", plot_histograms("calibration (relative change from nominal)",
                                                                  rep["calibration"], rep["outlier_sigma"]))
    if rep["log_calibration"]:
        figs["log_calibration"] = ("log_calibration.png", plot_histograms("log calibration (as fitted)",
                                                                          rep["log_calibration"], rep["outlier_sigma"]))
    return figs


def open_folder(manifest: Manifest, out, *, force: bool = False, create: bool = True) -> TaskStore:
    """The fleet's batch folder, checked before any work (an earlier fleet diagnosis's is gone on with)."""
    inputs = [manifest.path, *(e.source for e in manifest.entries), *(e.channels for e in manifest.entries if e.is_log),
              *manifest.scenarios]
    return TaskStore.open(out, KIND, force=force, inputs=inputs, create=create)


def diagnose_fleet(manifest: Manifest, store: TaskStore, client, *, progress=None) -> FleetDone:
    """Diagnose the manifest's recordings and logs on ``client``'s workers into the batch folder of
    ``store`` (:func:`open_folder`; the diagnoses it holds already are reused), then write the
    table, the report and its figures."""
    logs = any(e.is_log for e in manifest.entries)
    outcome = run_batch(diagnosis_tasks(manifest), store, client, name="diagnosis", unit="unit" if logs else "recording",
                        progress=progress)
    rows = tuple({**entry_columns(e), **rec["row"]} for e, rec in zip(manifest.entries, outcome.records))
    folder = store.folder
    files = list(write_results(folder, rows, LOG_LEAD if logs else LEAD))
    rep = fleet_report([e.unit for e in manifest.entries], outcome.records,
                       sources=["log" if e.is_log else "recording" for e in manifest.entries])
    rep.update(manifest=str(manifest.path), computed=outcome.computed, reused=outcome.reused,
               went_on_from_earlier_batch=store.resumed)
    figs = _figures(rep)
    write_json(folder / "report.json", rep)
    write_text(folder / "report.md", report_markdown(rep, {k: f for k, (f, _) in figs.items()}))
    files += ["report.json", "report.md"]
    store.drop_stale(["verdicts.png", "effect_*.png", "calibration.png", "log_calibration.png"],
                     [f for f, _ in figs.values()])
    for file, fig in figs.values():
        write_figure(folder / file, fig)
        files.append(file)
    return FleetDone(folder, rows, outcome, rep, tuple(files))
