"""A recording's metadata are checked like scenario values before any simulation: the diagnosis
never compares a twin with a recording it cannot stand for (twin.diagnosis.experiment)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SHORT_SCENARIO

from twin.diagnosis.experiment import experiment
from twin.errors import TwinInputError
from twin.io.recording import Recording, RecordingMeta, write_recording
from twin.io.scenario import load_scenario

# SHORT_SCENARIO: 0.3 s, steady gear 1 at 269 rpm (2.26 N m), one shift at 0.1 s, 10 ms window


@pytest.fixture()
def scenario(tmp_path):
    path = tmp_path / "short.toml"
    path.write_text(SHORT_SCENARIO)
    return load_scenario(path)


def _recording(tmp_path, *, duration_s=0.3, start_rpm=269.0, shifts=(0.1,), load=2.26, extra=None, set_rpm=269.0,
               t0=0.0, shifted_at=None):
    """A recording of SHORT_SCENARIO's experiment; ``shifted_at``: the time its speed ratio takes
    gear 2's (269 / 2.6676 rpm at the output), else gear 1's throughout."""
    t = t0 + np.arange(int(round(duration_s * 1000)) + 1) / 1000.0
    ones = np.ones_like(t)
    out = 67.32 * ones if shifted_at is None else np.where(t < shifted_at, 67.32, 269.0 / 2.6676)
    meta = RecordingMeta(sample_rate_hz=1000.0, shift_command_s=shifts, set_speed_rpm=set_rpm,
                         load_torque_Nm=load, extra=extra or {})
    rec = Recording(meta=meta, time_s=t, channels={"input_speed_rpm": start_rpm * ones,
                                                    "output_speed_rpm": out,
                                                    "input_torque_Nm": 0.57 * ones})
    path = tmp_path / "rec.csv"
    write_recording(path, rec)
    return path


def test_a_consistent_recording_is_taken(tmp_path, scenario):
    exp = experiment(scenario, _recording(tmp_path, extra={"speed_latency_s": "0.002"}))
    assert exp.speed_latency_s == 0.002 and exp.spec.shifts[0].t_s == 0.1


def test_a_documented_speed_loop_is_the_twins(tmp_path, scenario):
    # a rig that documents a sampled controller is simulated with one (twin.sim.control)
    exp = experiment(scenario, _recording(tmp_path, extra={"controller_rate_hz": "1000",
                                                           "controller_delay_samples": "1"}))
    assert exp.spec.controller.sample_rate_hz == 1000.0 and exp.spec.controller.delay_samples == 1
    assert not experiment(scenario, _recording(tmp_path)).spec.controller.discrete


@pytest.mark.parametrize("kwargs,field", [
    ({"shifts": (0.295,)}, "metadata shift_command_s"),            # inside the recording, not the window
    ({"shifts": (0.1, 0.2)}, "metadata shift_command_s"),          # one more than the scenario has
    ({"load": 1e12}, "metadata load_torque_Nm"),
    ({"extra": {"speed_latency_s": "inf"}}, "metadata speed_latency_s"),
    ({"extra": {"torque_latency_s": "-0.001"}}, "metadata torque_latency_s"),
    ({"extra": {"speed_latency_s": "5"}}, "metadata speed_latency_s"),   # longer than the recording
    ({"duration_s": 0.5}, "time_s"),                                # longer than the scenario's 0.3 s
    ({"start_rpm": 0.0}, "column input_speed_rpm"),                 # at rest, the scenario is steady
    ({"start_rpm": -269.0}, "metadata set_speed_rpm"),              # the set speed's sign is not the input's
    ({"extra": {"controller_rate_hz": "0"}}, "metadata controller_rate_hz"),
    ({"extra": {"controller_rate_hz": "1e3x"}}, "metadata controller_rate_hz"),
    ({"extra": {"controller_rate_hz": "700"}}, "metadata controller_rate_hz"),   # 1/700 s is no whole step count
    ({"extra": {"controller_rate_hz": "1000", "controller_delay_samples": "1.5"}}, "metadata controller_delay_samples"),
    ({"extra": {"controller_delay_samples": "1"}}, "metadata controller_delay_samples"),   # with no rate
    ({"extra": {"speed_filter_s": "nan"}}, "metadata speed_filter_s"),     # the sensor prior's filter
    ({"extra": {"torque_filter_s": "inf"}}, "metadata torque_filter_s"),
    ({"extra": {"torque_filter_s": "-0.01"}}, "metadata torque_filter_s"),
    ({"extra": {"torque_filter_s": "abc"}}, "metadata torque_filter_s"),
    # the header contradicting the recording: a set speed 10% above the speed the rig held (beyond
    # a speed sensor's gain error), a shift the recording shows 90 ms before its command, a time
    # base that starts after the run, a latency float() would read as 2 s
    ({"set_rpm": 296.0}, "metadata set_speed_rpm"),
    ({"shifts": (0.19,), "shifted_at": 0.1}, "metadata shift_command_s"),
    ({"t0": 100.0}, "time_s"),
    ({"extra": {"speed_latency_s": "0_002"}}, "metadata speed_latency_s"),
])
def test_inconsistent_metadata_is_one_line_bad_input(tmp_path, scenario, kwargs, field):
    with pytest.raises(TwinInputError) as info:
        experiment(scenario, _recording(tmp_path, **kwargs))
    assert info.value.field == field, str(info.value)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("text,needle", [
    ("0_5", "expected a number"),      # float() would read 5
    ("1,5", "decimal comma"),      # a decimal comma splits the field
])
def test_number_syntax_a_csv_reader_refuses(tmp_path, scenario, text, needle):
    path = _recording(tmp_path)
    lines = path.read_text().splitlines()
    header = next(i for i, ln in enumerate(lines) if ln.startswith("time_s"))
    fields = lines[header + 3].split(",")
    fields[2] = text
    lines[header + 3] = ",".join(fields)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(TwinInputError) as info:
        experiment(scenario, path)
    assert needle in str(info.value), str(info.value)


def test_a_recorded_load_column_must_be_the_metadatas_load(tmp_path, scenario):
    from twin.io.recording import read_recording

    path = _recording(tmp_path)
    rec = read_recording(path)
    for load, ok in ((2.26 * 1.02, True), (4.5, False)):
        with_load = Recording(meta=rec.meta, time_s=rec.time_s,
                              channels={**rec.channels, "load_torque_Nm": load * np.ones_like(rec.time_s)})
        write_recording(path, with_load)
        if ok:
            experiment(scenario, path)
        else:
            with pytest.raises(TwinInputError) as info:
                experiment(scenario, path)
            assert info.value.field == "metadata load_torque_Nm" and "4.5 N m" in str(info.value)


def test_a_shift_the_recording_shows_after_its_command_is_taken(tmp_path, scenario):
    # a late shift (a clutch's fill time) is physics the diagnosis may find, not bad input; and a
    # set speed within a speed sensor's gain error (3 % here) is taken
    assert experiment(scenario, _recording(tmp_path, shifted_at=0.15)).spec.shifts[0].t_s == 0.1
    assert experiment(scenario, _recording(tmp_path, set_rpm=269.0 * 1.03)).spec.controller.set_speed_rad_s > 0


def test_a_decimal_comma_in_the_shift_times_shows(tmp_path, scenario):
    path = _recording(tmp_path, shifts=(0.1,))
    text = path.read_text().replace("# shift_command_s: 0.1", "# shift_command_s: 0,1")
    assert "0,1" in text
    path.write_text(text)
    with pytest.raises(TwinInputError) as info:
        experiment(scenario, path)
    # read as two shifts, at 0 and 1 s: the message lists what it read
    assert info.value.field == "metadata shift_command_s" and "got 2 (0, 1 s)" in str(info.value)
    text = path.read_text().replace("# shift_command_s: 0,1", "# shift_command_s: 0,2, 0,1")
    path.write_text(text)
    with pytest.raises(TwinInputError) as info:   # not increasing: the reader says decimal comma
        experiment(scenario, path)
    assert info.value.field == "metadata shift_command_s" and "decimal comma" in str(info.value)


def test_semicolon_separated_file_says_so(tmp_path, scenario):
    path = _recording(tmp_path)
    lines = [ln if ln.startswith("#") else ln.replace(",", ";") for ln in path.read_text().splitlines()]
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(TwinInputError) as info:
        experiment(scenario, path)
    assert "semicolons" in str(info.value)


def test_a_faulting_nominal_twin_is_a_fault_not_a_verdict(tmp_path, scenario, monkeypatch):
    # the nominal twin's run faults: the diagnosis ends with that fault (exit 3 at the command
    # line), never with a verdict scored against a faulted run
    from twin.diagnosis import search
    from twin.diagnosis.verdict import diagnose
    from twin.errors import TwinRunError

    def faulting_run(spec, *a, **k):
        raise TwinRunError("MuJoCo warning mjWARN_BADQACC in sun at t = 0.001000 s; the run was stopped")

    monkeypatch.setattr(search, "run", faulting_run)
    monkeypatch.setattr(search.Evaluator, "many", lambda self, tasks: [None] * len(tasks))
    with pytest.raises(TwinRunError) as info:
        diagnose(scenario, _recording(tmp_path), jobs=1)
    assert "mjWARN_BADQACC" in str(info.value)
