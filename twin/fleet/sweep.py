"""``twin sweep``: a scenario run over a design of its fields (twin.fleet.vary), one row per run
with its point and every shift's quality metrics, and the trade-offs with their Pareto fronts.

The folder (docs/fleet.md): ``results.parquet`` and ``results.csv``; ``sweep.json`` (the design,
the counts, each shift's Pareto fronts as run numbers); ``tradeoff_time_jerk.png`` (peak jerk
against shift time) and ``tradeoff_slip_time.png`` (slip energy against shift time), a panel per
shift; ``tasks/`` (each finished run, by its content key) and ``batch.json``."""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from twin.errors import TwinInputError
from twin.fleet.batch import Outcome, Task, run_batch
from twin.fleet.store import TaskStore, task_key
from twin.fleet.table import write_results
from twin.fleet.tasks import sweep_task
from twin.fleet.vary import Vary, check_point, design, parse_vary, targets
from twin.io.outputs import write_figure, write_json
from twin.io.scenario import Scenario, load_scenario, resolve_scenario_path

KIND = "twin sweep"
TRADEOFFS = {   # file -> (x column, y column, x label, y label)
    "tradeoff_time_jerk.png": ("shift_time_s", "peak_jerk_rad_s3", "shift time (s)", "peak jerk (rad/s^3)"),
    "tradeoff_slip_time.png": ("shift_time_s", "slip_energy_J", "shift time (s)", "slip energy, all clutches (J)"),
}


@dataclass(frozen=True)
class SweepPlan:
    """A checked sweep: the scenario, its text and tables, the varied fields and every point."""

    scenario: Scenario
    text: str
    varies: tuple[Vary, ...]
    places: dict
    points: tuple[dict, ...]
    lhs: int | None = None
    seed: int = 0

    @property
    def names(self) -> list[str]:
        return [v.name for v in self.varies]


def plan_sweep(scenario_arg, vary_texts: Sequence[str], *, lhs: int | None = None, seed: int = 0) -> SweepPlan:
    """The sweep of ``scenario_arg`` (a file or a name in scenarios/) over ``vary_texts``
    (``NAME=LO:HI:N``), every point checked as a scenario file is; bad input raises TwinInputError
    before any run."""
    if not vary_texts:
        raise TwinInputError("twin sweep", "--vary", "missing; expected at least one --vary NAME=LO:HI:N")
    scenario = load_scenario(scenario_arg)
    path = resolve_scenario_path(scenario_arg)
    text = path.read_text(encoding="utf-8")
    raw = tomllib.loads(text)
    varies = tuple(parse_vary(t, lhs=lhs is not None) for t in vary_texts)
    places = targets(varies, raw, scenario)
    points = tuple(design(varies, lhs=lhs, seed=seed))
    for p in points:
        check_point(raw, places, p, str(path), path)
    return SweepPlan(scenario, text, varies, places, points, lhs, seed)


def sweep_tasks(plan: SweepPlan) -> list[Task]:
    path = str(plan.scenario.path)
    places = {k: [list(p) for p in v] for k, v in plan.places.items()}
    out = []
    for i, point in enumerate(plan.points):
        key = task_key("sweep run", {"scenario": plan.text, "places": places, "point": point})
        out.append(Task(key, sweep_task, (plan.text, path, places, point), f"run {i}"))
    return out


def pareto_front(x: Sequence, y: Sequence) -> list[int]:
    """The indices of the points no other point dominates, as good in both and better in one (both
    minimized; equal points are kept together; a point with a missing or non-finite value takes
    no part), ordered by x."""
    pts = sorted((float(a), float(b), i) for i, (a, b) in enumerate(zip(x, y))
                 if a is not None and b is not None and math.isfinite(a) and math.isfinite(b))
    front: list[int] = []
    best = math.inf
    last = None
    for a, b, i in pts:
        if b < best or (a, b) == last:
            front.append(i)
            best, last = min(best, b), (a, b)
    return front


def shift_count(rows: Sequence[dict]) -> int:
    found = (re.match(r"^shift([0-9]+)\.t_s$", k) for r in rows for k in r)
    return max((int(m[1]) + 1 for m in found if m), default=0)


def fronts(rows: Sequence[dict]) -> dict:
    """Each shift's Pareto fronts (run numbers) of each trade-off."""
    out = {}
    for s in range(shift_count(rows)):
        out[f"shift{s}"] = {}
        for file, (xc, yc, _, _) in TRADEOFFS.items():
            x = [r.get(f"shift{s}.{xc}") for r in rows]
            y = [r.get(f"shift{s}.{yc}") for r in rows]
            out[f"shift{s}"][file.removeprefix("tradeoff_").removesuffix(".png")] = \
                [rows[i]["run"] for i in pareto_front(x, y)]
    return out


def tradeoff_figures(rows: Sequence[dict], names: Sequence[str]) -> dict:
    from twin.report.fleet_plots import plot_tradeoff

    figs = {}
    n = shift_count(rows)
    if n == 0:
        return figs
    color = names[0] if names else None
    for file, (xc, yc, xl, yl) in TRADEOFFS.items():
        panels = []
        for s in range(n):
            first = next((r for r in rows if r.get(f"shift{s}.t_s") is not None), {})
            x = [r.get(f"shift{s}.{xc}") for r in rows]
            y = [r.get(f"shift{s}.{yc}") for r in rows]
            panels.append({"title": f"shift {s}: {first.get(f'shift{s}.from')} -> {first.get(f'shift{s}.to')} at "
                                    f"{first.get(f'shift{s}.t_s', math.nan):g} s",
                           "x": x, "y": y, "front": pareto_front(x, y),
                           "color": [r.get(color) for r in rows] if color else None})
        figs[file] = plot_tradeoff(panels, xl, yl, color_label=color)
    return figs


@dataclass(frozen=True)
class SweepDone:
    out: Path
    rows: tuple[dict, ...]
    outcome: Outcome
    files: tuple[str, ...]
    summary: dict


def open_folder(plan: SweepPlan, out, *, force: bool = False, create: bool = True) -> TaskStore:
    """The sweep's batch folder, checked before any work (an earlier sweep's is gone on with)."""
    return TaskStore.open(out, KIND, force=force, inputs=[plan.scenario.path], create=create)


def run_sweep(plan: SweepPlan, store: TaskStore, client, *, figures: bool = True, progress=None) -> SweepDone:
    """Run the sweep on ``client``'s workers into the batch folder of ``store`` (:func:`open_folder`;
    the runs it holds already are reused), then write the table, the summary and (``figures``) the
    trade-off figures."""
    outcome = run_batch(sweep_tasks(plan), store, client, name="sweep", unit="run", progress=progress)
    rows = tuple({"run": i, **point, **rec["row"]} for i, (point, rec) in enumerate(zip(plan.points, outcome.records)))
    folder = store.folder
    files = list(write_results(folder, rows, ["run", *plan.names, "status", "error", "warnings"]))
    summary = {"scenario": str(plan.scenario.path), "design": "latin hypercube" if plan.lhs else "full factorial",
               "seed": plan.seed if plan.lhs else None,
               "vary": [{"name": v.name, "lo": v.lo, "hi": v.hi, "n": v.n} for v in plan.varies],
               "runs": len(rows), "computed": outcome.computed, "reused": outcome.reused,
               "errors": sum(r["status"] != "ok" for r in rows), "went_on_from_earlier_batch": store.resumed,
               "pareto_fronts": fronts(rows)}
    write_json(folder / "sweep.json", summary)
    files.append("sweep.json")
    figs = tradeoff_figures(rows, plan.names) if figures else {}
    store.drop_stale(list(TRADEOFFS), figs)
    for name, fig in figs.items():
        write_figure(folder / name, fig)
        files.append(name)
    return SweepDone(folder, rows, outcome, tuple(files), summary)
