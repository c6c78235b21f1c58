"""What the model commands print: the gear table of a layout, the check of every generated MJCF,
the list of models. Each function returns text (or JSON-ready data); the command line prints it."""

from __future__ import annotations

from pathlib import Path

import json
from dataclasses import replace
from types import MappingProxyType

from twin.errors import TwinInputError
from twin.io import layouts
from twin.model.gears import find_gears, gear_table, table_text


def gears_text(name: str, *, as_json: bool = False, all_states: bool = False) -> str:
    """The gear table of model ``name``; ``all_states``: every clutch state with one degree of
    freedom, whether the layout lists its gears or not."""
    layout = layouts.load_layout(name)
    if all_states and not layout.gears_found:
        layout = replace(layout, gears=MappingProxyType(find_gears(layout, layout.nominal())), gears_found=True)
    table = gear_table(layout)
    return json.dumps(table.to_json(), indent=2) if as_json else table_text(table)


def check_models(names: list[str]) -> tuple[list[str], bool]:
    """One line per model: whether its checked-in MJCF is what its layout generates."""
    lines, ok = [], True
    for name in names:
        layout = layouts.load_layout(name)
        same = layouts.model_file_current(layout)
        ok &= same
        lines.append(f"{layouts.model_file(layout)}: "
                     f"{'up to date' if same else f'differs from {Path(layout.path).name}; run: twin model {name} --write'}")
    return lines, ok


def model_command(name: str | None, *, write: bool, check: bool, every: bool) -> tuple[str, int]:
    """twin model: the generated MJCF of ``name``, or rewrite it, or check it (every model's when
    ``name`` is None); (text to print, exit code)."""
    if every and name:
        raise TwinInputError("twin model", "--all", f"checks every model; expected no NAME (got '{name}')")
    if name is None and not check:
        raise TwinInputError("twin model", "NAME", "expected a model name" + ("" if write else ", or --check / --all "
                             "to check every model (twin list shows them)"))
    if check:
        lines, ok = check_models([name] if name else layouts.list_models())
        return "\n".join(lines) + "\n", 0 if ok else 1
    layout = layouts.load_layout(name)
    if write:
        return f"wrote {layouts.write_model_file(layout)}\n", 0
    return layouts.model_xml(layout), 0


def model_lines():
    """One line per model in models/: its name, gear count and description (a generator)."""
    for name in layouts.list_models():
        layout = layouts.load_layout(name)
        table = gear_table(layout)
        n = len(table.forward) + len(table.reverse)
        yield f"{name:<24} {n} gear(s); {layout.description}"


def sequence_figure(scenario, out, *, force: bool = False, progress=None) -> int:
    """Run ``scenario`` and write the figure of its gear sequence (twin.report.sequence) to ``out``;
    returns the number of shifts."""
    from twin.analysis.compare import compare_jumps
    from twin.io.outputs import atomic_file, check_output_file
    from twin.report.sequence import plot_gear_sequence
    from twin.report.summary import run_plot_spec, summary, traces
    from twin.sim.run import run

    check_output_file(out, force=force)
    result = run(scenario.spec, progress=progress)
    summ = summary(scenario, result, compare_jumps(result, scenario.comparison_window_s))
    fig = plot_gear_sequence(traces(result, scenario.output_rate_hz), run_plot_spec(scenario, summ),
                             title=f"{scenario.name}: {scenario.layout.name}, every member's speed")
    with atomic_file(out, "wb") as f:
        fig.savefig(f, format="png", dpi=110)
    return len(result.shifts)


def listing() -> list[str]:
    """What ``twin list`` prints: the scenarios, then the models."""
    from twin.commands.text import scenario_lines

    return [*scenario_lines(), "", "models in models/ (twin model NAME, twin gears NAME):", *model_lines()]
