"""Faults during a run: MuJoCo warnings and non-finite states stop ``twin.sim.run`` with a
``TwinRunError`` naming the time and a member, and ``twin run`` / ``twin testbench`` end in exit
code 3 with the message on one line, writing nothing.

The faults are physical: a torque ripple of 1e12 N m, a load of 1e12 N m, a PI with an absurd gain
and torque limit, a state event that leaves a member's speed NaN. Every test that makes MuJoCo warn
runs in its own folder, and the last tests check that the run's own warning handler keeps
MuJoCo from printing or writing ``MUJOCO_LOG.TXT``, that the message names the member MuJoCo
blames and the step the fault arose in.
"""

from __future__ import annotations

import re
import subprocess
import sys
import tomllib
from dataclasses import replace

import numpy as np
import pytest
from conftest import SHORT_SCENARIO, make_spec

from twin.cli import EXIT_RUN, main
from twin.errors import TwinRunError
from twin.io.scenario import parse_scenario
from twin.sim.run import run
from twin.sim.spec import Ripple, StateEvent

TIME_RE = re.compile(r"t = (-?\d+\.\d+) s")
SHORT = SHORT_SCENARIO.replace('name = "short"', 'name = "fault"')
FAULTY = {
    # a load the drive could hold (its torque limit is as large), but MuJoCo's control range cannot
    "load_1e12_Nm": SHORT + "[controller]\ntorque_limit_Nm = 1e12\n[load]\ntorque_Nm = 1e12\n",
    "absurd_pi_gain": SHORT + "[controller]\nkp = 1e9\ntorque_limit_Nm = 1e15\n",
}


@pytest.fixture(autouse=True)
def _own_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)   # MuJoCo writes MUJOCO_LOG.TXT into the current folder


@pytest.fixture(scope="module")
def base(layout):
    return make_spec(layout, duration_s=0.2)


def assert_names_time_and_member(exc: TwinRunError, spec, members) -> float:
    text = str(exc)
    assert len(text.splitlines()) == 1, text
    m = TIME_RE.search(text)
    assert m, f"no time in {text!r}"
    t = float(m.group(1))
    assert -spec.preroll_s - spec.timestep_s <= t <= spec.duration_s + spec.timestep_s, text
    assert any(re.search(rf"\b{re.escape(name)}\b", text) for name in members), f"no member in {text!r}"
    return t


def _members(spec):
    from twin.model.reduced import build_reduced
    return build_reduced(spec.layout, spec.params).coords


@pytest.mark.parametrize("member", ["sun", "carrier", "ring2"])
def test_a_ripple_of_1e12_Nm_stops_the_run(base, member):
    spec = replace(base, ripples=(Ripple(member, 1e12, 1.0),))
    with pytest.raises(TwinRunError) as info:
        run(spec)
    assert "mjWARN_BADQACC" in str(info.value)
    assert_names_time_and_member(info.value, spec, _members(spec))


def test_a_fault_in_the_preroll_is_caught_with_its_negative_time(base):
    spec = replace(base, preroll_s=0.05, ripples=(Ripple("sun", 1e12, 1.0),))
    with pytest.raises(TwinRunError) as info:
        run(spec)
    assert assert_names_time_and_member(info.value, spec, _members(spec)) < 0


def test_a_non_finite_state_is_caught(base):
    # a state event (as the paper's phase 2 uses) that leaves every speed NaN
    spec = replace(base, state_events=(StateEvent(0.05, lambda red, v: v * np.nan, "NaN speeds"),))
    with pytest.raises(TwinRunError) as info:
        run(spec)
    t = assert_names_time_and_member(info.value, spec, _members(spec))
    assert t >= 0.05


@pytest.mark.parametrize("label", FAULTY)
def test_faulty_scenarios_parse_and_stop_in_the_run(label):
    sc = parse_scenario(tomllib.loads(FAULTY[label]), f"{label}.toml")
    with pytest.raises(TwinRunError) as info:
        run(sc.spec)
    assert_names_time_and_member(info.value, sc.spec, _members(sc.spec))


@pytest.mark.parametrize("label", FAULTY)
def test_twin_run_exits_3_with_one_line_and_writes_nothing(tmp_path, capsys, label):
    path = tmp_path / f"{label}.toml"
    path.write_text(FAULTY[label])
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out)]) == EXIT_RUN == 3
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("twin:")]
    assert len(err) == 1 and err[0].startswith("twin: run stopped: ") and TIME_RE.search(err[0]), err
    assert not out.exists()
    assert not list(tmp_path.glob(".out*")), "a staging folder was left behind"


def test_twin_testbench_exits_3_and_writes_neither_recording_nor_answer(tmp_path, capsys):
    path = tmp_path / "fault.toml"
    path.write_text(FAULTY["load_1e12_Nm"])
    out = tmp_path / "rec"
    assert main(["testbench", str(path), "--out", str(out)]) == 3
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("twin:")]
    assert len(err) == 1 and err[0].startswith("twin: run stopped: "), err
    assert not out.exists() and not (tmp_path / "rec.answer.json").exists()


def test_twin_testbench_with_a_huge_load_on_the_command_line_is_refused_before_the_run(tmp_path, capsys):
    # a load no scenario may have is bad input (exit 2, before any run), not a fault of the run
    path = tmp_path / "short.toml"
    path.write_text(SHORT)
    out = tmp_path / "rec"
    assert main(["testbench", str(path), "--out", str(out), "--load-torque-Nm", "1e12"]) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("twin:")]
    assert len(err) == 1 and "--load-torque-Nm: expected a load in N m within" in err[0], err
    assert not out.exists() and not (tmp_path / "rec.answer.json").exists()


def test_console_script_fault_no_traceback(tmp_path):
    path = tmp_path / "fault.toml"
    path.write_text(FAULTY["absurd_pi_gain"])
    proc = subprocess.run([sys.executable, "-m", "twin", "run", str(path), "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 3, proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines()[-1].startswith("twin: run stopped: ")
    assert not (tmp_path / "o").exists()


# ----- fault messages: one line, the member and the step ------------------------------------

def test_fault_stderr_is_exactly_one_line_and_no_mujoco_log(tmp_path):
    path = tmp_path / "fault.toml"
    path.write_text(FAULTY["load_1e12_Nm"])
    proc = subprocess.run([sys.executable, "-m", "twin", "run", str(path), "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 3
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_fault_message_names_the_faulty_member_and_step(base):
    h = base.timestep_s

    def nan_ring1(red, v):
        v = v.copy()
        v[red.index("ring1")] = np.nan
        return v

    spec = replace(base, state_events=(StateEvent(0.0505, nan_ring1, "ring 1 NaN"),))
    with pytest.raises(TwinRunError) as info:
        run(spec)
    text = str(info.value)
    assert "ring1" in text and "sun" not in text, text
    assert abs(float(TIME_RE.search(text).group(1)) - 0.0505) <= h + 1e-12, text


def test_bad_control_message_names_the_actuator(base):
    spec = replace(base, load_torque_Nm=1e12)
    with pytest.raises(TwinRunError) as info:
        run(spec)
    assert re.search(r"\bload\b", str(info.value)), str(info.value)
