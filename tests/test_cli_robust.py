"""The command line never surprises: every bad input ends in one line and exit code 2 before any
work, with nothing written; output folders are refused when non-empty and replaced whole with
--force; a closed stdout and Ctrl-C end quietly (exit codes 141 and 130); MuJoCo neither prints
nor leaves MUJOCO_LOG.TXT; every argument is described, with its default."""

from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import SHORT_SCENARIO

from twin import cli
from twin.cli import EXIT_INTERRUPTED, EXIT_PIPE, build_parser, main
from twin.io.scenario import list_scenarios

FIRST_TWO = ", ".join(p.stem for p in list_scenarios()[:2])   # the scenario list as the messages start it

SHORT = SHORT_SCENARIO
# Radii of 1e6 m on the second set, with inertias that keep every gear above MuJoCo's minimum
# mass: valid input, but MuJoCo finds the inertia matrix singular (its compiler warns too).
SINGULAR = SHORT + "\n[params]\nr_s2 = 1e6\nr_r2 = 1000000.0238\nI_s2 = 1.0\nI_r2 = 1.0\n"
DIGITS_5000 = "9" * 5000


def twin_command() -> list[str]:
    """The console script beside this interpreter (python -m twin where it is not installed)."""
    script = Path(sys.executable).parent / "twin"
    return [str(script)] if script.exists() else [sys.executable, "-m", "twin"]


def _tree(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() and not p.is_symlink() else b"")
            for p in sorted(folder.rglob("*"))}


def _one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err and lines[0].startswith("twin: error: "), err
    return lines[0]


@pytest.fixture
def inputs(tmp_path) -> dict[str, str]:
    """Bad and good input files in tmp_path, by name."""
    def write(name, text):
        (tmp_path / name).write_text(text)
        return str(tmp_path / name)

    (tmp_path / "loop.toml").symlink_to(tmp_path / "loop.toml")
    (tmp_path / "loop.csv").symlink_to(tmp_path / "loop.csv")
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "keep.toml").write_text(SHORT)
    (tmp_path / "bank").mkdir()
    return {
        "short": write("short.toml", SHORT),
        "loop_toml": str(tmp_path / "loop.toml"),
        "loop_csv": str(tmp_path / "loop.csv"),
        "deep": write("deep.toml", "a = " + "[" * 100_000 + "]" * 100_000 + "\n"),
        "digits": write("digits.toml", SHORT + f"\n[params]\ntau_c_r2 = {DIGITS_5000}\n"),
        "tau400": write("tau400.toml", SHORT + f"\n[params]\ntau_c_r2 = {'9' * 400}\n"),
        "massless": write("massless.toml", SHORT + "\n[params]\nr_s2 = 1e6\nr_r2 = 1000000.0238\n"),
        "a_file": write("a_file", "x"),
        "answers": write("answers.json", "{}"),
        "old": str(tmp_path / "old"),
        "bank": str(tmp_path / "bank"),
        "out": str(tmp_path / "out"),
    }


# (id, arguments with {names} of the inputs fixture, what the one line must say)
BAD_INPUT = [
    ("load_inf", "testbench bench_base --out {out} --load-torque-Nm inf", "--load-torque-Nm: expected a finite number"),
    ("speed_nan", "testbench bench_base --out {out} --set-speed-rpm nan", "--set-speed-rpm: expected a finite number"),
    # a set speed and a load admitted as a scenario's are (io.scenario.check_operating_point)
    ("speed_beyond_range", "testbench bench_base --out {out} --set-speed-rpm 1e6",
     "--set-speed-rpm: expected a set speed in rpm within +-30000"),
    ("load_beyond_range", "testbench bench_base --out {out} --load-torque-Nm 500",
     "--load-torque-Nm: expected a load in N m within +-79.92"),
    ("sweep_seed_without_lhs", "sweep bench_base --vary capacity.C_ru2=4:8:2 --seed 3 --out {out}",
     "--seed: used only with --lhs"),
    ("scenario_symlink_loop", "run {loop_toml} --out {out}", "loop.toml: file: cannot read (Too many levels of symbolic"),
    ("recording_symlink_loop", "diagnose bench_base {loop_csv} --out {out}", "loop.csv: file: cannot read (Too many"),
    ("validation_symlink_loop", "diagnose bench_base {loop_csv} --validate {loop_csv} --out {out}", "loop.csv: file:"),
    ("toml_100k_deep", "run {deep} --out {out}", "deep.toml: syntax: nested too deeply"),
    ("toml_5000_digits", "run {digits} --out {out}", "digits.toml: syntax: cannot read (Exceeds the limit"),
    ("argument_5000_digits", f"testbench bench_base --out {{out}} --seed {DIGITS_5000}",
     "--seed: expected a seed from 0 to"),
    ("tau_c_r2_400_digits", "run {tau400} --out {out}", "params.tau_c_r2: expected a finite number in N m, got an "
     "integer of 400 digits"),
    ("radius_1e6_massless_gear", "run {massless} --out {out}", "MuJoCo refuses lighter moving bodies"),
    ("out_is_a_file", "run {short} --out {a_file}", "a_file: --out: is a file; expected a folder"),
    ("out_unwritable", "run {short} --out /proc/x", "/proc/x: --out: cannot write in /proc"),
    ("out_not_empty", "run {short} --out {old}", "old: --out: folder not empty; expected a new or empty folder, or "
     "--force"),
    ("out_holds_the_input", "run {old}/keep.toml --out {old} --force", "holds the input"),
    ("scenario_near_miss", "run paper_upshfit --out {out}", "(did you mean 'paper_upshift'?); expected a .toml path or "
     f"one of the scenarios in scenarios/: {FIRST_TWO}, "),
    ("model_near_miss", "effects --model underdriv", "unknown model 'underdriv' (did you mean 'underdrive'?)"),
    ("model_command_near_miss", "model underdriv", "(did you mean 'underdrive'?)"),
    ("effect_parameter_near_miss", "testbench bench_base --out {out} --effect shaft_compliance:stifness=5",
     "shaft_compliance.stifness: unknown parameter of shaft_compliance (did you mean 'stiffness_Nm_per_rad'?)"),
    ("command_near_miss", "runn {short}", "invalid choice 'runn' (did you mean 'run'?)"),
    ("drive_near_miss", "diagnose bench_base x.csv --out {out} --drive torq", "(did you mean 'torque'?)"),
    ("missing_out", "run {short}", "the following arguments are required: --out"),
    ("jobs_zero", "diagnose bench_base x.csv --out {out} --jobs 0", "--jobs: expected a number of processes from 1"),
    ("filter_negative", "controller bench_base --filters -1", "--filters: expected a number > 0"),
    ("bank_with_effect", "testbench --bank {out} --answers {out}.json --effect clutch_drag", "--effect: not used with "
     "--bank"),
    ("jobs_without_bank", "testbench bench_base --out {out} --jobs 3", "--jobs: used only with --bank"),
    ("answers_inside_bank", "testbench --bank {bank} --answers {bank}/key.json", "outside the bank folder"),
    ("answers_exist", "testbench --bank {out} --answers {answers}", "answers.json: --answers: file exists"),
    ("benchmark_out_is_a_folder", "benchmark --bank {bank} --answers {answers} --out {old}", "old: --out: is a folder"),
    ("diagnose_log_without_map", "diagnose-log x.mf4 --channels nope.toml --scenario ev_vehicle_log --out {out}",
     "nope.toml: file: no such channel map"),
    ("diagnose_log_scenario_near_miss", "diagnose-log x.mf4 --channels nope.toml --scenario ev_vehicl_log --out {out}",
     "(did you mean 'ev_vehicle_log'?)"),
    ("benchmark_logs_not_a_log_folder", "benchmark-logs {bank} --answers {answers} --scenario ev_vehicle_log",
     "logs.json: expected a folder of vehicle logs"),
    ("vehicle_logs_count_zero", "testbench --vehicle-logs {out} --answers {out}.json --count 0",
     "--count: expected a number of logs from 1 to 100, got 0"),
    ("vehicle_logs_too_short", "testbench --vehicle-logs {out} --answers {out}.json --duration-s 2",
     "--duration-s: expected a duration from 5 to 3600 s, got 2"),
    ("vehicle_logs_not_a_vehicle", "testbench --vehicle-logs {out} --answers {out}.json --model underdrive",
     "model: layout underdrive has no [vehicle]"),
    ("vehicle_logs_effect_refused", "testbench --vehicle-logs {out} --answers {out}.json --effect backlash",
     "rig vehicle: effects.backlash: the vehicle rig cannot represent backlash"),
    ("vehicle_logs_none_and_an_effect",
     "testbench --vehicle-logs {out} --answers {out}.json --effect none --effect clutch_drag",
     "--effect: expected 'none' alone"),
    ("vehicle_logs_answers_inside", "testbench --vehicle-logs {bank} --answers {bank}/key.json", "outside the log folder"),
    ("vehicle_logs_without_answers", "testbench --vehicle-logs {out}", "--answers: expected a file for the answer key"),
    ("vehicle_logs_with_a_scenario", "testbench bench_base --vehicle-logs {out} --answers {out}.json",
     "SCENARIO: not used with --vehicle-logs"),
    ("model_without_vehicle_logs", "testbench bench_base --out {out} --model amt_truck",
     "--model: used only with --vehicle-logs"),
]


@pytest.mark.parametrize("label,argv,needle", BAD_INPUT, ids=[b[0] for b in BAD_INPUT])
def test_bad_input_is_one_line_and_exit_2_with_nothing_written(tmp_path, inputs, capsys, monkeypatch, label, argv,
                                                               needle):
    monkeypatch.chdir(tmp_path)
    before = _tree(tmp_path)
    args = [a.format(**inputs) for a in argv.split()]
    assert main(args) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert needle in line, line
    assert len(line) < 800, "a long value repeated in full"
    assert _tree(tmp_path) == before, "something was written for bad input"


# Through the real entry point (a new process each, about 1.3 s): two in the fast set, the rest slow;
# every case also runs in-process above.
CONSOLE_CASES = ["load_inf", "toml_100k_deep"] + [
    pytest.param(c, marks=pytest.mark.slow) for c in ("speed_nan", "scenario_symlink_loop", "recording_symlink_loop",
                                                      "toml_5000_digits", "tau_c_r2_400_digits")]


@pytest.mark.parametrize("label", CONSOLE_CASES)
def test_bad_input_through_the_console_script(tmp_path, inputs, label):
    _, argv, needle = next(b for b in BAD_INPUT if b[0] == label)
    proc = subprocess.run(twin_command() + [a.format(**inputs) for a in argv.split()], capture_output=True,
                          text=True, cwd=tmp_path, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert needle in _one_error_line(proc.stderr)
    assert proc.stdout == ""
    assert not (tmp_path / "out").exists()


# ----- output folders -------------------------------------------------------------------------


RUN_FILES = ["ring_planet_speeds.png", "speed_ratio.png", "speeds.png", "summary.json", "torques.png", "traces.csv"]


def test_a_non_empty_folder_is_refused_and_force_replaces_it_whole(tmp_path, inputs, capsys):
    out = Path(inputs["old"])
    (out / "paper_speeds.png").write_bytes(b"stale")      # from an earlier run of another scenario
    (out / "traces.csv").mkdir()                          # the user's folder, named like an output
    (out / "traces.csv" / "notes.txt").write_text("mine")
    before = _tree(out)
    assert main(["run", inputs["short"], "--out", str(out)]) == 2
    assert "folder not empty" in _one_error_line(capsys.readouterr().err)
    assert _tree(out) == before
    assert main(["run", inputs["short"], "--out", str(out), "--force"]) == 0
    assert sorted(p.name for p in out.iterdir()) == RUN_FILES
    assert [p.name for p in tmp_path.iterdir() if ".partial" in p.name or ".old-" in p.name] == []


def test_an_empty_folder_is_written_without_force(tmp_path, inputs):
    (tmp_path / "empty").mkdir()
    assert main(["run", inputs["short"], "--out", str(tmp_path / "empty")]) == 0
    assert sorted(p.name for p in (tmp_path / "empty").iterdir()) == RUN_FILES


def test_a_fault_leaves_the_forced_folder_as_it_was_and_mujoco_quiet(tmp_path, inputs, capfd, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "singular.toml").write_text(SINGULAR)
    out = Path(inputs["old"])
    before = _tree(out)
    assert main(["run", "singular.toml", "--out", str(out), "--force"]) == 3
    err = capfd.readouterr().err        # file descriptor 2: MuJoCo's own printing would land here
    assert len(err.strip().splitlines()) == 1, err
    # which of MuJoCo's warnings the singular train raises first is the release's: 4.x finds the
    # inertia bad, 3.3 the acceleration it gives (mjWARN_BADQACC, naming the member)
    assert re.match(r"twin: run stopped: MuJoCo warning (mjWARN_INERTIA|mjWARN_BADQACC in sun) at t = 0\.000000 s",
                    err), err
    assert _tree(out) == before
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_mujoco_stays_quiet_through_the_console_script(tmp_path):
    (tmp_path / "singular.toml").write_text(SINGULAR)
    proc = subprocess.run(twin_command() + ["run", "singular.toml", "--out", "o"], capture_output=True, text=True,
                          cwd=tmp_path, timeout=120)
    assert proc.returncode == 3
    assert len(proc.stderr.strip().splitlines()) == 1 and "WARNING" not in proc.stderr, proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["singular.toml"], "MUJOCO_LOG.TXT or an output written"


# ----- closed pipes and Ctrl-C ----------------------------------------------------------------


@pytest.mark.parametrize("argv", [["list"], ["params", "paper_upshift", "--json"], ["--help"], ["--version"]],
                         ids=["list", "params_json", "help", "version"])
def test_a_closed_stdout_ends_quietly_with_141(argv):
    proc = subprocess.Popen(twin_command() + argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    proc.stdout.close()                 # the reader is gone before the first line (as `| head -0`)
    err = proc.stderr.read()
    assert proc.wait(timeout=120) == EXIT_PIPE, err
    assert err == ""


def test_a_reader_that_stops_after_one_line(tmp_path):
    proc = subprocess.run(["bash", "-c", "set -o pipefail; \"$@\" | head -n 1", "sh", *twin_command(), "list"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode in (0, EXIT_PIPE), proc.stderr   # 0 when the output fitted the pipe before head left
    assert proc.stdout.startswith(list_scenarios()[0].stem) and len(proc.stdout.splitlines()) == 1
    assert proc.stderr == ""


def _children(pid: int) -> list[int]:
    try:
        return [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def test_ctrl_c_ends_in_one_line_and_130_with_nothing_written(tmp_path):
    # Ctrl-C in a terminal interrupts the whole process group: the command and its workers.
    proc = subprocess.Popen(twin_command() + ["testbench", "--bank", "bank", "--answers", "key.json", "--limit", "4",
                                              "--jobs", "2"], cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            # as from a terminal: a test run started in the background (nohup, &) has
                            # SIGINT ignored, which a child inherits and Python then leaves ignored
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 60
    while len(_children(proc.pid)) < 2 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)                # until both workers run cases
    workers = _children(proc.pid)
    assert len(workers) >= 2, "the bank's workers never started"
    t0 = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == EXIT_INTERRUPTED, err
    assert time.monotonic() - t0 < 10, "the command waited for its workers' cases"
    assert err == "twin: interrupted; nothing was written\n" and out == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == []
    time.sleep(0.5)
    assert not [w for w in workers if Path(f"/proc/{w}").exists() and "Z" not in
                Path(f"/proc/{w}/stat").read_text().split()[2]], "workers left running"


# ----- help, defaults, version ----------------------------------------------------------------


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(sub.choices)


@pytest.mark.parametrize("name", list(_subparsers(build_parser())))
def test_every_argument_is_described_with_its_default(name):
    parser = _subparsers(build_parser())[name]
    text = parser.format_help()
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        assert action.help, f"twin {name}: {action.dest} has no help"
        if action.option_strings and action.default not in (None, False, [], argparse.SUPPRESS):
            shown = f"(default: {action.default})" if not isinstance(action.default, list) else "(default: ["
            assert shown in " ".join(text.split()), f"twin {name} {action.option_strings[0]}: default not shown"
    if "--progress" in text:
        assert "--no-progress" in text and "(default: when stderr is a terminal)" in " ".join(text.split())


def test_version(capsys):
    from importlib import metadata

    import twin

    try:
        expected = metadata.version("twin")
    except metadata.PackageNotFoundError:   # run from a checkout that is not installed
        expected = twin.__version__
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    assert capsys.readouterr().out == f"twin {expected}\n"


def test_help_tells_the_exit_codes(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    for code in ("2 ", "3 ", "130", "141"):
        assert f"  {code}" in out


def test_help_and_bad_arguments_do_not_wait_for_the_heavy_imports():
    code = ("import sys\nfrom twin.cli import main\ntry:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
            "main(['run'])\n"
            "print(sorted(m for m in ('mujoco', 'scipy', 'matplotlib', 'numpy', 'tqdm') if m in sys.modules))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.stdout.strip().splitlines()[-1] == "[]", proc.stdout + proc.stderr


@pytest.mark.slow   # a new interpreter importing the whole package (about 3 s)
def test_perf_does_not_import_the_command_line():
    code = "import sys, twin.perf\nprint('twin.cli' in sys.modules)"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.stdout.strip() == "False", proc.stderr


@pytest.mark.slow   # two runs of the twin, with and without the bars (about 4 s)
def test_progress_is_shown_on_a_terminal_or_when_asked(monkeypatch, tmp_path, capsys):
    class Args:
        progress = None

    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    assert isinstance(cli._progress_for(Args()), cli.Bars)
    Args.progress = False
    assert cli._progress_for(Args()) is cli.NULL
    monkeypatch.setattr(sys.stderr, "isatty", lambda: False, raising=False)
    Args.progress = None
    assert cli._progress_for(Args()) is cli.NULL
    assert cli._progress_for(argparse.Namespace()) is cli.NULL   # commands without the option

    monkeypatch.setattr(cli, "PROGRESS_DELAY_S", 0.0)
    (tmp_path / "s.toml").write_text(SHORT)
    assert main(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"), "--progress"]) == 0
    err = capsys.readouterr().err
    assert "simulated" in err and "0.30/0.30" in err and "100%" in err, err
    assert main(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o2"), "--no-progress"]) == 0
    assert capsys.readouterr().err == ""
