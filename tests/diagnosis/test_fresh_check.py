"""The fresh-recording check (python -m twin.diagnosis.fresh_check): what it plans, and its bad input
refused in one line with exit 2 before any recording is made."""

from __future__ import annotations

import pytest

from twin.diagnosis import fresh_check
from twin.errors import TwinInputError
from twin.io.scenario import load_scenario


def test_plan_is_every_rig_variant_and_value():
    sc = load_scenario("bench_base")
    items = fresh_check.plan(sc, "shaft_compliance", ("stiffness_Nm_per_rad", [35.0, 70.0]), {"damping_ratio": 0.05},
                             ["daq", "stepped"])
    # 2 rigs x 2 sides (the layout's input and output members) x 2 stiffnesses
    assert len(items) == 8
    assert {(i["rig"], tuple(i["options"].values()), i["values"]["stiffness_Nm_per_rad"]) for i in items} == {
        (r, (s,), k) for r in ("daq", "stepped") for s in ("input", "output") for k in (35.0, 70.0)}
    assert all(i["values"]["damping_ratio"] == 0.05 for i in items)


def test_plan_refuses_a_value_out_of_bounds():
    with pytest.raises(TwinInputError, match="stiffness_Nm_per_rad"):
        fresh_check.plan(load_scenario("bench_base"), "shaft_compliance", ("stiffness_Nm_per_rad", [5000.0]), {},
                         ["daq"])


@pytest.mark.parametrize("argv, field", [
    (["--effect", "nope", "--vary", "a=1"], "--effect"),
    (["--effect", "shaft_compliance", "--vary", "stiffness_Nm_per_rad=x"], "--vary"),
    (["--effect", "shaft_compliance", "--vary", "stiffness_Nm_per_rad=50", "--rigs", "foo"], "variant"),
    (["--effect", "shaft_compliance", "--vary", "stiffness_Nm_per_rad=50", "--set", "damping"], "--set"),
    (["--effect", "shaft_compliance", "--vary", "stiffness_Nm_per_rad=1_0"], "--vary"),   # float() takes it as 10
    (["--effect", "shaft_compliance", "--vary", "stiffness_Nm_per_rad=50", "--jobs", "0"], "--jobs"),
])
def test_bad_input_is_one_line_and_exit_2(argv, field, capsys, tmp_path):
    out = tmp_path / "check.json"
    assert fresh_check.main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and field in err and "Traceback" not in err
    assert not out.exists()


def test_an_existing_out_file_is_refused_before_any_recording(capsys, tmp_path):
    out = tmp_path / "check.json"
    out.write_text("{}\n")
    argv = ["--effect", "shaft_compliance", "--vary", "stiffness_Nm_per_rad=50", "--out", str(out)]
    assert fresh_check.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--force" in err and out.read_text() == "{}\n"
