"""Bad input ends before any work: a held-out recording is checked as the recording is, and a
bank's cases and the form of its answer key before the first diagnosis (twin.diagnosis.outputs,
verdict, benchmark)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import SHORT_SCENARIO

from twin.diagnosis import benchmark, outputs, verdict
from twin.errors import TwinInputError
from twin.io.recording import Recording, RecordingMeta, write_recording
from twin.io.scenario import load_scenario


def _recording(path, *, shifts=(0.1,), extra=None):
    """A recording the short scenario (0.3 s, steady at 269 rpm, one shift at 0.1 s) stands for."""
    t = np.arange(301) / 1000.0
    ones = np.ones_like(t)
    meta = RecordingMeta(sample_rate_hz=1000.0, shift_command_s=shifts, set_speed_rpm=269.0, load_torque_Nm=2.26,
                         extra=extra or {})
    write_recording(path, Recording(meta=meta, time_s=t, channels={
        "input_speed_rpm": 269.0 * ones, "output_speed_rpm": 67.32 * ones, "input_torque_Nm": 0.57 * ones}))
    return path


@pytest.fixture()
def scenario(tmp_path):
    (tmp_path / "short.toml").write_text(SHORT_SCENARIO)
    return load_scenario(tmp_path / "short.toml")


def _no_work(*args, **kwargs):
    raise AssertionError("work began before the input was checked")


@pytest.mark.parametrize("bad,field", [({"shifts": (0.1, 0.2)}, "metadata shift_command_s"),
                                       ({"extra": {"speed_latency_s": "-0.5"}}, "metadata speed_latency_s"),
                                       ({"extra": {"torque_filter_s": "inf"}}, "metadata torque_filter_s")])
def test_a_bad_held_out_recording_ends_before_the_diagnosis(tmp_path, scenario, monkeypatch, bad, field):
    rec = _recording(tmp_path / "rec.csv")
    val = _recording(tmp_path / "val.csv", **bad)
    monkeypatch.setattr(outputs, "diagnose", _no_work)
    with pytest.raises(TwinInputError) as info:
        outputs.diagnose_to_folder(scenario, rec, tmp_path / "out", validate=val)
    assert info.value.field == field and info.value.where.endswith("val.csv")
    assert not (tmp_path / "out").exists()
    monkeypatch.setattr(verdict, "Diagnosis", _no_work)   # diagnose() itself, as the bank and the fleet call it
    with pytest.raises(TwinInputError) as info:
        verdict.diagnose(scenario, rec, validate_path=val)
    assert info.value.field == field


def _bank(tmp_path, scenario, names=("case_a", "case_b"), bad=None):
    for name in names:
        case = tmp_path / "bank" / "cases" / name
        case.mkdir(parents=True)
        (case / "scenario.toml").write_text(SHORT_SCENARIO)
        _recording(case / "recording.csv", **(bad or {}) if name == names[-1] else {})
        _recording(case / "validation.csv")
    return tmp_path / "bank"


@pytest.mark.parametrize("key,bad,needle", [
    ("not json", None, "expected the JSON answer key"),
    ({"cases": []}, None, "expected the JSON answer key"),
    ({"cases": {"case_a": {}}}, None, "none for case_b"),                        # a case without its answer
    ({"cases": {"case_a": {}, "case_b": {}}}, {"shifts": ()}, "metadata shift_command_s"),   # the last case's file
])
def test_a_bank_is_checked_whole_before_the_first_diagnosis(tmp_path, scenario, monkeypatch, key, bad, needle):
    bank = _bank(tmp_path, scenario, bad=bad)
    answers = tmp_path / "answers.json"
    answers.write_text(key if isinstance(key, str) else json.dumps(key))
    monkeypatch.setattr(benchmark, "diagnose", _no_work)
    with pytest.raises(TwinInputError) as info:
        benchmark.run_benchmark(bank, answers)
    assert needle in str(info.value) and "\n" not in str(info.value)
