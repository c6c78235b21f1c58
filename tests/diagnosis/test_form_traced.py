"""What a difference of form buys, traced to its part (docs/diagnosis.md, "What form buys on
stepped, traced"): the allowance tool's rig configuration, and the near-miss engagement of
bench_base's upshift that the stepped rig's breakaway friction catches and the twin does not."""

from __future__ import annotations

import pytest

from twin.diagnosis.allowance import rig_config
from twin.errors import TwinInputError
from twin.io.scenario import load_scenario
from twin.rig import zoo
from twin.rig.zoo.mujoco_rig import SteppedConfig
from twin.sim.run import run


def test_rig_config_changes_the_named_fields_and_keeps_the_rest():
    (cfg,) = rig_config("stepped", {"breakaway_ratio": "1.0", "lock_steps": "3"}).values()
    assert cfg == SteppedConfig(breakaway_ratio=1.0, lock_steps=3)
    assert rig_config("stepped", {}) == {}


@pytest.mark.parametrize("variant, changes, field", [
    ("stepped", {"breakaway": "1.0"}, "breakaway"),            # a near miss of a field
    ("stepped", {"lock_steps": "three"}, "lock_steps"),        # a value of the wrong kind
    ("daq", {"breakaway_ratio": "1.0"}, "daq"),                # a variant without a configuration
    ("bench", {"breakaway_ratio": "1.0"}, "bench"),
])
def test_rig_config_refuses_what_the_variant_lacks(variant, changes, field):
    with pytest.raises(TwinInputError) as e:
        rig_config(variant, changes)
    assert e.value.field == field and "\n" not in str(e.value)


@pytest.mark.slow
def test_the_upshift_is_a_near_miss_that_only_the_rigs_breakaway_catches():
    # bench_base's upshift: the on-coming clutch's slip (5.6 rad/s at the command) comes within
    # 0.3-0.9 rad/s of zero about 27 ms after it, turns back and locks some 90 ms after it. The
    # stepped rig's Stribeck friction (15% above its capacity near zero slip) catches the first
    # approach; without that rise it locks on the second, as the twin does. Bounds: halfway between
    # the measured 26.7 ms and 89.7 ms (rig) and 93 ms (twin).
    sc = load_scenario("bench_base")
    twin_lock = {c: [e["lock_s"] for e in ev] for c, ev in run(sc.spec).clutch_events.items()}
    upshift = sc.spec.shifts[0]
    on_coming = next(c for c in sc.layout.gears[upshift.to] if c not in sc.layout.gears[sc.spec.initial_gear])
    assert twin_lock[on_coming][0] - upshift.t_s > 0.06
    lock_after = {}
    for ratio in (1.15, 1.0):
        cfg = SteppedConfig(shift_jitter_s=0.0, breakaway_ratio=ratio)
        _, answer = zoo.record("stepped", sc, (), seed=7002, config=cfg)
        first = answer["events"][0]
        lock_after[ratio] = first["locked_s"][on_coming] - first["actuated_s"]
    assert lock_after[1.15] < 0.06 < lock_after[1.0]


@pytest.mark.parametrize("argv, field", [
    (["--rig-config", "breakaway_ratio", "--train", "stepped"], "breakaway_ratio"),
    (["--rig-config", "breakaway=1.0", "--train", "stepped"], "breakaway"),
])
def test_the_allowance_tool_refuses_a_bad_rig_config_in_one_line_before_any_work(argv, field, capsys):
    from twin.diagnosis.allowance import main
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and f"--rig-config: {field}:" in err


@pytest.mark.slow
def test_what_form_buys_clutch_lag_on_stepped_is_at_the_engagements(tmp_path):
    # stepped seed 7002 without an effect (a training recording of MODEL_FORM_EVIDENCE): clutch_lag
    # gains 102.6 BIC units over the calibrated twin, all at the engagements; counted outside the
    # engagement segments alone it loses (-6.1 measured: its parameter and calibration change cost
    # more there than they buy). Bounds: above half the 102.6; below zero outside.
    # (docs/diagnosis.md, "The evidence in the steady stretches")
    from twin.diagnosis.verdict import diagnose
    from twin.io.recording import write_recording

    sc = load_scenario("bench_base")
    rec, _ = zoo.record("stepped", sc, (), seed=7002)
    path = tmp_path / "stepped_2.csv"
    write_recording(path, rec)
    result, _ = diagnose(sc, path, jobs=2)
    lag = next(c for c in result.candidates if c.label == "clutch_lag")
    assert lag.score > 51.3 and lag.steady_score < 0.0
    assert result.verdict.label == "none"
