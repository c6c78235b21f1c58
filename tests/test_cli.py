"""The command line end to end, and its answer to bad input: one line naming the file, the field
and what was expected, exit code 2, no traceback, nothing written."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import SHORT_SCENARIO

from twin.cli import main
from twin.io.scenario import list_scenarios, load_scenario
from twin.model.reduced import build_reduced
from twin.sim.run import damping_vector, steady_state

SHORT = SHORT_SCENARIO


def _write(tmp_path: Path, text: str, name="s.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_run_writes_traces_summary_and_plots(tmp_path):
    sc = _write(tmp_path, SHORT)
    out = tmp_path / "out"
    assert main(["run", str(sc), "--out", str(out)]) == 0
    with open(out / "traces.csv") as fh:
        header = next(csv.reader(fh))
    assert header[0] == "time_s"
    for m in ("sun", "carrier", "ring1", "ring2", "planet1", "planet2"):
        assert f"{m}_speed_rpm" in header
    for t in ("motor_torque_Nm", "load_torque_Nm", "C_ru1_torque_Nm", "C_ru2_torque_Nm"):
        assert t in header
    summ = json.loads((out / "summary.json").read_text())
    assert summ["gear_ratios"]["gear1"] == pytest.approx(3.9958, abs=5e-5)
    (shift,) = summ["shifts"]
    assert shift["from"] == "gear1" and shift["to"] == "gear2" and shift["t_s"] == 0.1
    assert set(shift["jump"]) >= {"analytic", "mujoco"}
    assert set(shift["jump"]["analytic"]) == {"sun", "carrier", "ring1", "ring2", "planet1", "planet2"}
    assert shift["max_rel_error"] < 1e-3
    for png in ("speeds.png", "ring_planet_speeds.png", "torques.png", "speed_ratio.png"):
        assert (out / png).stat().st_size > 1000
    assert not list(tmp_path.glob(".out.partial-*")), "temporary folder left behind"


def test_params_json_has_paper_keys(tmp_path, capsys):
    assert main(["params", str(_write(tmp_path, SHORT + "\n[params]\ntau_c_r2 = 4.5\n")), "--json"]) == 0
    params = json.loads(capsys.readouterr().out)
    for key in ("r_s1", "r_p1", "r_r1", "r_s2", "r_p2", "r_r2", "I_s1", "I_s2", "I_c", "I_r1", "I_r2", "I_p1",
                "I_p2", "m_p1", "m_p2", "n_planets", "c_s", "c_c", "tau_c_r1", "tau_c_r2", "tau_l",
                "controller", "set_speed_rad_s", "shifts", "timestep_s", "clutch_model"):
        assert key in params, key
    assert params["tau_c_r2"] == 4.5   # the override reached the resolved set


def test_jump_prints_table(tmp_path, capsys):
    assert main(["jump", str(_write(tmp_path, SHORT))]) == 0
    out = capsys.readouterr().out
    assert "analytic jump (rpm)" in out and "MuJoCo jump (rpm)" in out and "ring2" in out


BAD = [
    ("syntax", "name = \n", "syntax"),
    ("unknown key", SHORT.replace("[clutch]", "[clutch]\nmodle = 1"), "did you mean 'model'"),
    ("unknown table", SHORT + "\n[contoller]\nkp = 1\n", "did you mean 'controller'"),
    ("unknown param", SHORT + "\n[params]\nI_c1 = 1.0\n", "params.I_c1"),
    ("wrong type", SHORT.replace("duration_s = 0.3", 'duration_s = "long"'), "run.duration_s"),
    ("zero inertia", SHORT + "\n[params]\nI_c = 0.0\n", "params.I_c: expected a positive"),
    ("negative radius", SHORT + "\n[params]\nr_p2 = -0.01\n", "params.r_p2"),
    ("radii break geometry", SHORT + "\n[params]\nr_r1 = 0.08\n", "r_r1 = r_s1 + 2 r_p1"),
    ("shift to current gear", SHORT.replace('to = "gear2"', 'to = "gear1"'), "already engaged"),
    ("shift to unknown gear", SHORT.replace('to = "gear2"', 'to = "gear3"'), "unknown gear 'gear3'"),
    ("shift outside run", SHORT.replace("t_s = 0.1", "t_s = 5.0"), "shifts[0].t_s"),
    ("timestep too large", SHORT.replace("start = ", "timestep_s = 5e-4\nstart = "), "too large for the clutch locks"),
    ("kd nonzero", SHORT + "\n[controller]\nkd = -9.9659\n", "controller.kd"),
    ("missing file", None, "no such scenario file"),
]


@pytest.mark.parametrize("label,text,needle", BAD, ids=[b[0] for b in BAD])
def test_bad_scenario_one_line_exit_2(tmp_path, capsys, label, text, needle):
    path = tmp_path / "missing.toml" if text is None else _write(tmp_path, text)
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert str(path) in err and needle in err, err
    assert not out.exists(), "output folder written for a bad scenario"


def test_bad_input_no_traceback_through_the_console_script(tmp_path):
    path = _write(tmp_path, SHORT + "\n[params]\nI_c = -1\n")
    proc = subprocess.run([sys.executable, "-m", "twin", "run", str(path), "--out", str(tmp_path / "o")],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("path", list_scenarios(), ids=lambda p: p.stem)
def test_every_scenario_starts_from_a_steady_state_that_balances_power(path):
    # In steady state the motor's power goes into the load (and a vehicle's road load) and the
    # bearings, none into the gears: torque x input speed = load torque x output speed + sum of
    # c v^2, to rounding. It fails if the speeds of the input, the output or a damped member are
    # not along the initial gear's one free motion (the meshes and closed clutches would then do
    # work). A compliant shaft turns as one in a steady state.
    sc = load_scenario(path)
    spec, layout = sc.spec, sc.layout
    red = build_reduced(layout, spec.params)
    if red.gear_dof(spec.initial_gear) != 1:
        pytest.skip(f"{spec.initial_gear} has no single steady state")
    v, torque = steady_state(red, spec)
    p_in = torque * v[red.index(layout.input)]
    w_out = v[red.index(layout.output)]
    road = float(layout.vehicle.road_load_torque_Nm(w_out)) if layout.vehicle is not None else 0.0
    p_out = (spec.load_torque_Nm + road) * w_out + float(damping_vector(red) @ v**2)
    assert p_in > 0
    assert p_in == pytest.approx(p_out, rel=1e-9), (p_in, p_out)
    assert v[red.index(layout.input)] == pytest.approx(spec.controller.set_speed_rad_s, rel=1e-12)


def test_benchmark_bad_bank_one_line_exit_2(tmp_path, capsys):
    assert main(["benchmark", "--bank", str(tmp_path / "nowhere"), "--answers", str(tmp_path / "a.json")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--bank" in err


def test_testbench_keeps_the_answer_apart(tmp_path, capsys):
    # The recording's folder holds only the recording; the answer goes beside it, not inside.
    out = tmp_path / "rec"
    assert main(["testbench", "bench_base", "--out", str(out), "--effect", "clutch_drag:drag_Nms_per_rad=0.02"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["recording.csv"]
    text = (out / "recording.csv").read_text()
    assert "clutch_drag" not in text and "drag" not in text
    answer = json.loads((tmp_path / "rec.answer.json").read_text())
    assert answer["effects"][0]["id"] == "clutch_drag"
    assert main(["testbench", "bench_base", "--out", str(out), "--answer", str(out / "key.json")]) == 2



def test_testbench_vehicle_logs_writes_logs_their_maps_and_a_key_apart(tmp_path, capsys):
    # two short logs of the truck with the effect given; each log readable by twin log with its map
    out, key = tmp_path / "logs", tmp_path / "key.json"
    assert main(["testbench", "--vehicle-logs", str(out), "--answers", str(key), "--model", "amt_truck", "--count", "2",
                 "--duration-s", "6", "--seed", "3", "--effect", "clutch_drag:drag_Nms_per_rad=0.05"]) == 0
    assert "wrote 2 log(s) of amt_truck" in capsys.readouterr().out
    assert sorted(p.name for p in out.iterdir()) == ["logs.json", "vehicle_log_001.channels.toml", "vehicle_log_001.mf4",
                                                     "vehicle_log_002.channels.toml", "vehicle_log_002.mf4"]
    answers = json.loads(key.read_text())["logs"]
    assert [a["effects"][0]["id"] for a in answers.values()] == ["clutch_drag", "clutch_drag"]
    assert main(["log", str(out / "vehicle_log_002.mf4"), "--channels", str(out / "vehicle_log_002.channels.toml"),
                 "--model", "amt_truck"]) == 0
    printed = capsys.readouterr().out
    assert "EngineTorqueActual" in printed and "shift events from gear_actual (used)" in printed


def test_testbench_vehicle_logs_effect_none_writes_logs_without_effects(tmp_path, capsys):
    # 'none' turns off the per-log draw (the false-positive bank of docs/vehicle_logs.md); seed 2018
    # draws an effect in one of the first two truck logs at least, so the test fails if 'none' is ignored
    import numpy as np

    from twin.io.layouts import load_layout
    from twin.rig.vehicle_logs import draw_effects

    out, key = tmp_path / "logs", tmp_path / "key.json"
    layout = load_layout("amt_truck")   # log k draws from the stream (seed, k, 4): the draw the flag turns off
    assert any(draw_effects(layout, np.random.default_rng([2018, k, 4])) for k in range(2))
    assert main(["testbench", "--vehicle-logs", str(out), "--answers", str(key), "--model", "amt_truck", "--count", "2",
                 "--duration-s", "6", "--effect", "none"]) == 0
    assert [a["effects"] for a in json.loads(key.read_text())["logs"].values()] == [[], []]


@pytest.mark.slow
@pytest.mark.parametrize("path", list_scenarios(), ids=lambda p: p.stem)
def test_every_shipped_scenario_runs_through_twin_run(tmp_path, path):
    # the whole command, as a user runs it: traces, summary, every plot (and the paper's for a
    # [paper] table), exit 0; tests/io/test_scenarios.py runs each one's simulation in the fast set
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--no-progress"]) == 0
    assert {"traces.csv", "summary.json", "speeds.png", "torques.png"} <= {p.name for p in out.iterdir()}
