"""What the run and diagnosis figures show: one zoom per shift, axis labels with units, the clutch
states in their own styles, markers at the shift commands and lock times of the summary, gear
labels, the set speed, the load with the scenario's sign, and the diagnosis's located mismatch
windows; and that drawing leaves the caller's matplotlib backend alone."""

from __future__ import annotations

import functools
import subprocess
import sys
import tomllib
from pathlib import Path

import matplotlib
import numpy as np
import pytest
from conftest import SHORT_SCENARIO
from matplotlib.figure import Figure

from twin.analysis.compare import compare_jumps
from twin.io.scenario import parse_scenario
from twin.paper import plots as paper_plots
from twin.report import plots
from twin.report.summary import LOCKED, SLIPPING, Traces, run_plot_spec, summary, traces
from twin.sim.run import run
from twin.units import RPM_PER_RAD_S

# The short scenario with a friction clutch: the on-coming clutch slips at its capacity, then locks.
SHORT_FRICTION = SHORT_SCENARIO.replace('model = "ideal"', 'model = "friction"').replace(
    "duration_s = 0.3", "duration_s = 0.4")


@functools.cache
def _case(kind: str):
    text = {"ideal": SHORT_SCENARIO, "friction": SHORT_FRICTION}[kind]
    scenario = parse_scenario(tomllib.loads(text), f"<{kind}>")
    result = run(scenario.spec)
    summ = summary(scenario, result, compare_jumps(result, scenario.comparison_window_s))
    return scenario, traces(result, scenario.output_rate_hz), summ


@pytest.fixture
def figures():
    """Collects the figures a test makes and closes them afterwards (they are not pyplot's:
    clearing them frees their artists)."""
    made: list[Figure] = []

    def keep(fig):
        made.append(fig)
        return fig

    yield keep
    for fig in made:
        fig.clear()


def _run_figures(kind, keep):
    scenario, tr, summ = _case(kind)
    spec = run_plot_spec(scenario, summ)
    figs = {name: keep(f) for name, f in plots.run_figures(tr, spec, title=scenario.name).items()}
    return scenario, tr, summ, spec, figs


def _by_gid(fig, gid):
    return [ln for ax in fig.axes for ln in ax.get_lines() if ln.get_gid() == gid]


def _full(fig):
    return [ax for ax in fig.axes if ax.get_gid() == "full"]


def _zooms(fig):
    return [ax for ax in fig.axes if (ax.get_gid() or "").startswith("zoom:")]


def _legend_texts(fig):
    return [t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()]


@pytest.mark.parametrize("kind", ["ideal", "friction"])
def test_one_zoom_per_shift_in_every_row(kind, figures):
    _, _, summ, _, figs = _run_figures(kind, figures)
    n_shifts = len(summ["shifts"])
    assert n_shifts == 1
    for name, fig in figs.items():
        rows = len(_full(fig))
        assert rows >= 1, name
        assert len(_zooms(fig)) == rows * n_shifts, name
        assert len(fig.axes) == rows * (1 + n_shifts), name


def test_axis_labels_carry_units(figures):
    _, _, _, _, figs = _run_figures("friction", figures)
    for name, fig in figs.items():
        for ax in _full(fig):
            label = ax.get_ylabel()
            assert any(u in label for u in ("(rpm)", "(N m)", "(input / output)")), (name, label)
        assert fig.axes[-1].get_xlabel() == "time (s)"
    ylabels = [ax.get_ylabel() for ax in _full(figs["speeds.png"])]
    assert ylabels == ["input speed (rpm)", "output speed (rpm)"]


def test_zoom_spans_the_slip_with_margins(figures):
    _, _, summ, spec, figs = _run_figures("friction", figures)
    (sh,) = summ["shifts"]
    (t_lock,) = sh["lock_time_s"].values()
    slip = t_lock - sh["t_s"]
    assert slip > 0.01     # the friction clutch slips
    for fig in figs.values():
        for ax in _zooms(fig):
            lo, hi = ax.get_xlim()
            assert lo == pytest.approx(max(0.0, sh["t_s"] - 2 * slip))
            assert hi == pytest.approx(min(spec.duration_s, t_lock + 2 * slip))


@pytest.mark.parametrize("kind", ["ideal", "friction"])
def test_markers_at_shift_command_and_lock_times(kind, figures):
    scenario, _, summ, _, figs = _run_figures(kind, figures)
    dt = 1.0 / scenario.output_rate_hz      # one trace sample
    commands = [s["t_s"] for s in summ["shifts"]]
    locks = [t for s in summ["shifts"] for t in s["lock_time_s"].values()]
    assert locks
    for name, fig in figs.items():
        for ax in fig.axes:
            xs = [ln.get_xdata()[0] for ln in ax.get_lines() if ln.get_gid() == "shift_command"]
            assert len(xs) == len(commands), name
            assert np.allclose(sorted(xs), sorted(commands), atol=dt, rtol=0), name
            xl = [ln.get_xdata()[0] for ln in ax.get_lines() if ln.get_gid() == "lock"]
            assert len(xl) == len(locks), name
            assert np.allclose(sorted(xl), sorted(locks), atol=dt, rtol=0), name
            for ln in ax.get_lines():
                if ln.get_gid() in ("shift_command", "lock"):
                    assert ln.get_xdata()[0] == ln.get_xdata()[1]   # vertical


def test_gear_labels_on_each_segment(figures):
    _, _, summ, spec, figs = _run_figures("ideal", figures)
    gears = [spec.initial_gear] + [s["to"] for s in summ["shifts"]]
    for name, fig in figs.items():
        for ax in _full(fig):
            texts = [t for t in ax.texts if t.get_gid() == "gear_label"]
            assert [t.get_text().split(" ")[0] for t in texts] == gears, name
            ratio = summ["gear_ratios"][gears[0]]
            assert f"{ratio:.4g}:1" in texts[0].get_text()
            # each label sits over the middle of its segment
            for t, (t0, t1, _) in zip(texts, spec.gear_segments()):
                assert t.get_position()[0] == pytest.approx(0.5 * (t0 + t1))


def test_set_speed_line_on_the_input_speed(figures):
    scenario, _, _, _, figs = _run_figures("ideal", figures)
    fig = figs["speeds.png"]
    input_row = _full(fig)[0]
    (line,) = [ln for ln in input_row.get_lines() if ln.get_gid() == "set_speed"]
    set_rpm = scenario.spec.controller.set_speed_rad_s * RPM_PER_RAD_S
    assert np.allclose(line.get_ydata(), set_rpm, rtol=0, atol=1e-9)
    assert "set speed" in line.get_label()
    # the set speed is drawn on the input speed only
    assert len(_by_gid(fig, "set_speed")) == 1 + len(scenario.spec.shifts)


def test_load_plotted_with_the_scenario_sign(figures):
    scenario, _, _, _, figs = _run_figures("ideal", figures)
    fig = figs["torques.png"]
    loads = _by_gid(fig, "load")
    assert loads
    assert scenario.spec.load_torque_Nm > 0
    for ln in loads:
        y = np.asarray(ln.get_ydata(), dtype=float)
        # steady gear 1 before the shift (the run starts steady) and steady at the end
        t = np.asarray(ln.get_xdata(), dtype=float)
        steady = t < scenario.spec.shifts[0].t_s
        assert np.allclose(y[steady], scenario.spec.load_torque_Nm, rtol=0, atol=1e-9)
        assert "+ brakes" in ln.get_label()
    applied_row = _full(fig)[1]
    assert "brakes" in applied_row.get_ylabel() and "(N m)" in applied_row.get_ylabel()


def test_clutch_torque_styles_and_capacity(figures):
    scenario, tr, summ, spec, figs = _run_figures("friction", figures)
    fig = figs["torques.png"]
    texts = _legend_texts(fig)
    assert any("lock force" in t for t in texts)
    assert any("slip torque (at capacity)" in t for t in texts)
    assert any("capacity" in t and "N m" in t for t in texts)
    assert "shift command" in texts and any(t.startswith("lock closes") for t in texts)
    (sh,) = summ["shifts"]
    t = np.asarray(tr["time_s"])
    clutch_row = _full(fig)[0]
    for cap in spec.capacity_Nm.values():
        caps = [ln for ln in clutch_row.get_lines() if ln.get_gid() == "capacity"]
        assert any(np.allclose(ln.get_ydata(), cap) for ln in caps)
        assert any(np.allclose(ln.get_ydata(), -cap) for ln in caps)
        assert all(ln.get_linestyle() == "--" for ln in caps)
    (c_on,) = sh["lock_time_s"]
    t_lock = sh["lock_time_s"][c_on]
    lines = {ln.get_gid(): ln for ln in clutch_row.get_lines()}
    slip = np.asarray(lines[f"clutch:{c_on}:{SLIPPING}"].get_ydata(), dtype=float)
    lock = np.asarray(lines[f"clutch:{c_on}:{LOCKED}"].get_ydata(), dtype=float)
    dt = 1.0 / scenario.output_rate_hz
    during = (t > sh["t_s"] + 1e-9) & (t < t_lock - dt - 1e-9)   # the last sample joins the lock line
    assert during.sum() > 10
    # while slipping the torque is at the capacity; the lock-force line is absent there
    assert np.allclose(np.abs(slip[during]), spec.capacity_Nm[c_on], rtol=1e-9)
    assert np.all(np.isnan(lock[during]))
    assert np.all(np.isfinite(lock[t > t_lock + 1e-9]))
    assert np.all(np.isnan(slip[t > t_lock + 1e-9]))
    # drawn in two styles
    assert lines[f"clutch:{c_on}:{SLIPPING}"].get_linewidth() > 2 * lines[f"clutch:{c_on}:{LOCKED}"].get_linewidth()


def test_no_layout_names_in_the_plot_code():
    """The run figures read the layout from the plot spec: no member or clutch name in the code."""
    import inspect

    from twin.io.layouts import load_layout

    layout = load_layout("underdrive")
    names = set(layout.member_names) | {c.name for c in layout.clutches} | set(layout.gears)
    names |= {p.planet for p in layout.pgs}
    for module in (plots, paper_plots):
        src = inspect.getsource(module)
        for n in names:
            assert f'"{n}' not in src and f"'{n}" not in src, (module.__name__, n)


# ----- diagnosis --------------------------------------------------------------------------------
def _diagnosis_arrays():
    t = np.arange(0.0, 3.0, 1e-3)
    chans = ("input_speed_rpm", "output_speed_rpm", "input_torque_Nm")
    rng = np.random.default_rng(0)
    rec = {c: np.sin(t * (i + 1)) + 0.01 * rng.standard_normal(len(t)) for i, c in enumerate(chans)}
    nom = {c: np.sin(t * (i + 1)) * 0.9 for i, c in enumerate(chans)}
    fit = {c: np.sin(t * (i + 1)) for i, c in enumerate(chans)}
    n = len(t)
    return {"t": t, "channels": chans, "recording": rec, "nominal": nom, "fitted": fit,
            "r_before": rng.standard_normal(3 * n), "r_after": rng.standard_normal(3 * n),
            "sigma": {c: 0.01 for c in chans}}


MISMATCH = [
    {"channel": "input_speed_rpm", "t_start_s": 2.05, "t_end_s": 2.4, "peak_sigma": 30.0},
    {"channel": "input_speed_rpm", "t_start_s": 2.6, "t_end_s": 2.7, "peak_sigma": 8.0},
    {"channel": "input_torque_Nm", "t_start_s": 2.02, "t_end_s": 2.3, "peak_sigma": 12.0},
]
SHIFTS = [1.0, 2.0]     # the mismatch follows the second shift only


def _spans(ax):
    return sorted(_span(p) for p in ax.patches if p.get_gid() == "mismatch")


def _span(patch) -> tuple[float, float]:
    """An axvspan's (start, end) in data: a Rectangle from matplotlib 3.9 on, a Polygon before."""
    if hasattr(patch, "get_width"):
        return patch.get_x(), patch.get_x() + patch.get_width()
    xs = patch.get_xy()[:, 0]
    return float(xs.min()), float(xs.max())


@pytest.mark.parametrize("which", ["overlay", "residuals"])
def test_diagnosis_shades_exactly_the_located_windows(which, figures):
    arrays = _diagnosis_arrays()
    if which == "overlay":
        fig = figures(plots.plot_diagnosis_overlay(arrays, "t", mismatch=MISMATCH, shift_times=SHIFTS))
    else:
        fig = figures(plots.plot_diagnosis_residuals(arrays, MISMATCH, "t", shift_times=SHIFTS))
    chans = arrays["channels"]
    rows = _full(fig)
    assert len(rows) == len(chans)
    # one zoom per row, on the shift the mismatch follows
    zooms = _zooms(fig)
    assert len(zooms) == len(chans) and {ax.get_gid() for ax in zooms} == {"zoom:1"}
    for ax in zooms:
        lo, hi = ax.get_xlim()
        assert lo < SHIFTS[1] < hi
    by_row = {}
    for ax in fig.axes:
        # the row of an axes: the full axes at the same height
        row = min(range(len(rows)), key=lambda i: abs(rows[i].get_position().y0 - ax.get_position().y0))
        by_row.setdefault(row, []).append(ax)
    for i, ch in enumerate(chans):
        want = sorted((w["t_start_s"], w["t_end_s"]) for w in MISMATCH if w["channel"] == ch)
        for ax in by_row[i]:
            assert np.array(_spans(ax)).ravel().tolist() == np.array(want).ravel().tolist(), (ch, ax.get_gid())
            xs = sorted(ln.get_xdata()[0] for ln in ax.get_lines() if ln.get_gid() == "shift_command")
            assert xs == SHIFTS


def test_diagnosis_labels_with_units_and_recording_on_top(figures):
    arrays = _diagnosis_arrays()
    over = figures(plots.plot_diagnosis_overlay(arrays, "t", mismatch=MISMATCH, shift_times=SHIFTS))
    labels = [ax.get_ylabel() for ax in _full(over)]
    assert labels == ["input speed (rpm)", "output speed (rpm)", "drive torque (N m)"]
    for ax in over.axes:
        lines = {ln.get_gid(): ln for ln in ax.get_lines()}
        rec, nom, fit = lines["recording"], lines["nominal"], lines["fitted"]
        assert rec.get_zorder() > max(nom.get_zorder(), fit.get_zorder())   # drawn over the lines
        assert rec.get_alpha() is not None and rec.get_alpha() < 1
        assert rec.get_linewidth() < min(nom.get_linewidth(), fit.get_linewidth())   # thin, over thicker lines
        assert nom.get_linestyle() == "-" and fit.get_linestyle() == "-"
    res = figures(plots.plot_diagnosis_residuals(arrays, MISMATCH, "t", shift_times=SHIFTS))
    for ax, (q, _) in zip(_full(res), [plots.channel_label(c) for c in arrays["channels"]]):
        assert "residual (noise sigma)" in ax.get_ylabel() and q in ax.get_ylabel()
    assert [plots.channel_label(c) for c in arrays["channels"]] == [
        ("input speed", "rpm"), ("output speed", "rpm"), ("drive torque", "N m")]


def test_diagnosis_without_mismatch_has_no_zoom(figures):
    arrays = _diagnosis_arrays()
    fig = figures(plots.plot_diagnosis_residuals(arrays, [], shift_times=SHIFTS))
    assert not _zooms(fig) and len(fig.axes) == len(arrays["channels"])
    assert not any(p.get_gid() == "mismatch" for ax in fig.axes for p in ax.patches)


# ----- the backend --------------------------------------------------------------------------------
def test_plot_functions_leave_the_backend_alone(figures):
    before = matplotlib.get_backend()
    matplotlib.use("svg")
    try:
        scenario, tr, summ = _case("ideal")
        spec = run_plot_spec(scenario, summ)
        for fn in (plots.plot_io_speeds, plots.plot_ring_planet_speeds, plots.plot_torques, plots.plot_speed_ratio):
            figures(fn(tr, spec))
            assert matplotlib.get_backend() == "svg", fn.__name__
        arrays = _diagnosis_arrays()
        figures(plots.plot_diagnosis_overlay(arrays, mismatch=MISMATCH, shift_times=SHIFTS))
        figures(plots.plot_diagnosis_residuals(arrays, MISMATCH, shift_times=SHIFTS))
        cols = dict(tr.columns)
        for m in (spec.input, spec.output):
            cols[f"phase1_{m}_speed_rpm"] = cols[f"{m}_speed_rpm"]
        figures(paper_plots.plot_phases(Traces(cols), [spec.input, spec.output], 0.1, 0.15))
        figures(paper_plots.plot_interval_fit({"interval_s": np.linspace(0, 0.02, 5), spec.input: np.arange(5.0)},
                                              [(spec.input, 2.0, 0.01)], 0.0099))
        assert matplotlib.get_backend() == "svg"
    finally:
        matplotlib.use(before)


def test_import_and_draw_need_no_pyplot(tmp_path):
    """In a fresh interpreter: the backend chosen before stays, pyplot is never imported, and a
    figure saves as PNG."""
    code = f"""
import sys, matplotlib
matplotlib.use("svg")
import numpy as np
from twin.report import plots
from twin.paper import plots as paper_plots
fig = plots.plot_diagnosis_residuals({{"t": np.arange(10.0), "channels": ["input_speed_rpm"],
    "r_before": np.zeros(10), "r_after": np.zeros(10), "sigma": {{"input_speed_rpm": 1.0}}}}, [])
fig.savefig({str(tmp_path / "f.png")!r})
assert matplotlib.get_backend() == "svg", matplotlib.get_backend()
assert "matplotlib.pyplot" not in sys.modules
"""
    subprocess.run([sys.executable, "-c", code], check=True, cwd=Path(__file__).resolve().parents[2])
    assert (tmp_path / "f.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
