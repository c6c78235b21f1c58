"""A diagnosis's folder: ``diagnosis.json``, ``report.md`` and two plots (``twin diagnose``).

The inputs (both recordings) and the output folder are checked before the diagnosis starts; the
folder is written whole at the end (:mod:`twin.io.outputs`)."""

from __future__ import annotations

from pathlib import Path

from twin.diagnosis.experiment import experiment
from twin.diagnosis.report import report_markdown
from twin.diagnosis.result import DiagnosisResult
from twin.diagnosis.verdict import diagnose
from twin.io.outputs import check_output_dir, staged_dir, write_json, write_text
from twin.io.scenario import Scenario
from twin.report import plots

FILES = ("diagnosis.json", "report.md", "diagnosis_overlay.png", "diagnosis_residuals.png")


def write_diagnosis(out, result: DiagnosisResult, arrays: dict, recording_name: str, *,
                    force: bool = False) -> tuple[str, ...]:
    """Write the folder ``out`` whole from what :func:`twin.diagnosis.verdict.diagnose` returned."""
    summary = result.to_json()
    shift_times = arrays["shift_times"]
    figures = {"diagnosis_overlay.png": plots.plot_diagnosis_overlay(arrays, f"{recording_name}: "
                                                                             f"verdict {summary['verdict']}",
                                                                     mismatch=summary["mismatch"],
                                                                     shift_times=shift_times),
               "diagnosis_residuals.png": plots.plot_diagnosis_residuals(arrays, summary["mismatch"],
                                                                         shift_times=shift_times)}
    with staged_dir(out, force=force) as tmp:
        write_json(tmp / "diagnosis.json", summary)
        write_text(tmp / "report.md", report_markdown(result))
        for name, fig in figures.items():
            fig.savefig(tmp / name, dpi=110)
    return ("diagnosis.json", "report.md", *figures)


def diagnose_to_folder(scenario: Scenario, recording, out, *, validate=None, jobs: int = 2, drive: str = "controller",
                       force: bool = False, progress=None, allowance: dict | None = None) -> DiagnosisResult:
    """Check the recordings and ``out``, diagnose, write the folder; returns the result.
    ``allowance``: as twin.diagnosis.verdict.diagnose takes it (None: the measured one)."""
    for path in (recording, validate):
        if path is not None:
            experiment(scenario, path, drive)   # bad input (file, metadata, drive) ends here, before any work
    check_output_dir(out, force=force, inputs=[scenario.path, recording, validate])
    result, arrays = diagnose(scenario, recording, validate_path=validate, jobs=jobs, drive=drive, progress=progress,
                              allowance=allowance)
    write_diagnosis(out, result, arrays, Path(recording).name, force=force)
    return result
