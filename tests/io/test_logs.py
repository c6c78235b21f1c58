"""Measurement logs: an MDF4 file written by asammdf and a multi-rate CSV read back with every
signal on its own time base, bit for bit; the project's recording CSV read as a log as before;
each kind of file a reader should refuse refused in one line naming the file and the field."""

from __future__ import annotations

import numpy as np
import pytest

from twin.errors import TwinInputError
from twin.io.logs import read_log
from twin.io.recording import Recording, RecordingMeta, read_recording, write_recording


def write_mf4(path, groups):
    """An MDF 4.10 file: one channel group per entry of ``groups``, each a list of
    (name, time_s, values, unit[, invalidation bits]) on the group's time base."""
    from asammdf import MDF, Signal

    mdf = MDF(version="4.10")
    for sigs in groups:
        mdf.append([Signal(s[2], s[1], name=s[0], unit=s[3], invalidation_bits=s[4] if len(s) > 4 else None)
                    for s in sigs])
    mdf.save(path, overwrite=True)
    mdf.close()


def _bus_like(seed=5):
    """Three signals at 100, 50 and 20 Hz with different phases: a speed in rpm with a 0.5 rpm step,
    a torque in N m, a gear number; what a CAN log holds."""
    rng = np.random.default_rng(seed)
    t_speed = 0.0013 + np.arange(300) * 0.01
    t_torque = 0.0071 + np.arange(150) * 0.02
    t_gear = 0.0190 + np.arange(60) * 0.05
    speed = np.round((2000 + 50 * np.sin(t_speed) + rng.normal(0, 3, t_speed.size)) * 2) / 2
    torque = 120 + 10 * np.cos(3 * t_torque) + rng.normal(0, 0.5, t_torque.size)
    gear = np.where(t_gear < 1.5, 1.0, 2.0)
    return (t_speed, speed), (t_torque, torque), (t_gear, gear)


def test_mf4_signals_come_back_each_on_its_own_time_base_exactly(tmp_path):
    (ts, vs), (tt, vt), (tg, vg) = _bus_like()
    path = tmp_path / "drive.mf4"
    write_mf4(path, [[("TransInputShaftSpeed", ts, vs, "rpm")], [("EngineTorqueActual", tt, vt, "N m")],
                     [("GearActual", tg, vg.astype(np.uint8), "")]])
    log = read_log(path)
    assert log.format == "mdf" and list(log.signals) == ["TransInputShaftSpeed", "EngineTorqueActual", "GearActual"]
    for name, (t, v), unit, rate in (("TransInputShaftSpeed", (ts, vs), "rpm", 100.0),
                                     ("EngineTorqueActual", (tt, vt), "N m", 50.0), ("GearActual", (tg, vg), "", 20.0)):
        sig = log.signals[name]
        # the file stores float64 times and values (the gear as uint8, exact in float64): no resampling, no loss
        assert np.array_equal(sig.time_s, t) and np.array_equal(sig.values, v), name
        assert sig.unit == unit
        # the rate is one over the median interval: 0.01, 0.02, 0.05 s to the rounding of the sums above
        assert sig.rate_hz == pytest.approx(rate, rel=1e-9), name
        assert sig.source.startswith("group ")


def test_mf4_drops_invalid_samples_and_names_skipped_and_repeated_channels(tmp_path):
    from asammdf import MDF, Signal

    t = np.arange(20) * 0.05
    bits = np.zeros(20, dtype=bool)
    bits[[3, 4, 11]] = True
    mdf = MDF(version="4.10")
    mdf.append([Signal(t * 10, t, name="WheelSpeedFL", unit="km/h", invalidation_bits=bits),
                Signal(np.array([b"WVW"] * 20), t, name="VIN", encoding="latin-1")])
    mdf.append([Signal(t * 20, t, name="EngineSpeed", unit="rpm")])
    mdf.append([Signal(t * 30, t, name="EngineSpeed", unit="rpm")])
    path = tmp_path / "x.mf4"
    mdf.save(path, overwrite=True)
    mdf.close()
    log = read_log(path)
    wheel = log.signals["WheelSpeedFL"]
    # 3 of the 20 samples carry the invalidation bit: 17 kept, the 3 counted
    assert wheel.n_samples == 17 and wheel.dropped == 3
    assert np.array_equal(wheel.time_s, t[~bits]) and np.array_equal(wheel.values, (t * 10)[~bits])
    assert any(s.startswith("VIN") and "not numbers" in s for s in log.skipped)
    # a name in two groups is kept twice, each named by its group, so a map can pick one
    repeated = sorted(n for n in log.signals if n.startswith("EngineSpeed"))
    assert repeated == ["EngineSpeed [group 1]", "EngineSpeed [group 2]"]
    assert np.array_equal(log.signals["EngineSpeed [group 2]"].values, t * 30)


def _csv_text(rows, header="time [s],TransInputShaftSpeed [rpm],EngineTorqueActual [N m],GearActual"):
    return header + "\n" + "\n".join(",".join("" if x is None else repr(float(x)) for x in r) for r in rows) + "\n"


def test_multi_rate_csv_with_empty_cells_gives_each_signal_its_own_samples(tmp_path):
    (ts, vs), (tt, vt), (tg, vg) = _bus_like(seed=9)
    times = np.unique(np.concatenate([ts, tt, tg]))
    cols = [dict(zip(ts, vs)), dict(zip(tt, vt)), dict(zip(tg, vg))]
    rows = [[float(t)] + [c.get(t) for c in cols] for t in times]
    path = tmp_path / "export.csv"
    path.write_text(_csv_text(rows))
    log = read_log(path)
    assert log.format == "csv"
    for name, (t, v), unit in (("TransInputShaftSpeed", (ts, vs), "rpm"), ("EngineTorqueActual", (tt, vt), "N m"),
                               ("GearActual", (tg, vg), "")):
        sig = log.signals[name]
        # the cells hold repr() of each double: read back bit for bit, only where the signal has a sample
        assert np.array_equal(sig.time_s, t) and np.array_equal(sig.values, v), name
        assert sig.unit == unit
    assert log.signals["EngineTorqueActual"].rate_hz == pytest.approx(50.0, rel=1e-9)


def test_csv_units_row_and_time_in_ms(tmp_path):
    path = tmp_path / "ms.csv"
    path.write_text("Time,Speed,Pos\nms,rpm,%\n0,1000,\n10,1010,5.5\n20,,6\n")
    log = read_log(path)
    s, p = log.signals["Speed"], log.signals["Pos"]
    # 10 ms is 0.01 s (pint's millisecond)
    assert np.allclose(s.time_s, [0.0, 0.01], rtol=0, atol=1e-15) and s.unit == "rpm"
    assert np.allclose(p.time_s, [0.01, 0.02], rtol=0, atol=1e-15) and p.unit == "%"
    assert np.array_equal(p.values, [5.5, 6.0])


def test_recording_csv_reads_as_a_log_and_as_a_recording_as_before(tmp_path):
    t = np.arange(200) / 1000.0
    rec = Recording(RecordingMeta(1000.0, (0.1,), 100.0, 1.0), t,
                    {"input_speed_rpm": 100 + t, "output_speed_rpm": 25 + t, "input_torque_Nm": 0.5 + t})
    path = tmp_path / "recording.csv"
    write_recording(path, rec)
    assert read_recording(path) == rec
    log = read_log(path)
    assert log.format == "recording" and list(log.signals) == list(rec.channels)
    for name, values in rec.channels.items():
        assert np.array_equal(log.signals[name].time_s, t) and np.array_equal(log.signals[name].values, values)
    assert log.signals["input_speed_rpm"].unit == "rpm" and log.signals["input_torque_Nm"].unit == "N m"
    assert log.meta["shift_command_s"] == "0.1"
    # a broken recording is refused by the recording reader's own checks, as before
    path.write_text(path.read_text().replace("# sample_rate_hz: 1000.0", "# sample_rate_hz: -1"))
    with pytest.raises(TwinInputError, match="sample_rate_hz"):
        read_log(path)


GOOD = "time [s],A [rpm],B\n0.0,1.0,\n0.01,,2.0\n0.02,3.0,4.0\n"


@pytest.mark.parametrize("text,field,expected", [
    ("time;A;B\n0,1,2\n0,01;3;4\n", "header", "separated by semicolons"),
    ("time\tA\n0\t1\n", "header", "separated by tabs"),
    ("time,A,B\n0.0,1,5,2.0\n0.01,2,2\n", "line 2", "decimal comma"),
    ('time,A\n0.0,"1,5"\n0.01,2\n', "column A line 2", "decimal comma"),
    ("time,A\n0.0,1\n0.0,2\n", "column time line 3", "strictly increasing"),
    ("time,A\n0.1,1\n0.05,2\n", "column time line 3", "time 0.05 s after 0.1 s; expected strictly increasing"),
    ("speed,A\n0.0,1\n0.01,2\n", "column speed", "not time"),
    ("time [rpm],A\n0.0,1\n0.01,2\n", "column time", "not a time"),
    ("time,A\n0.0,abc\n0.01,2\n", "column A line 2", "expected a number or an empty cell"),
    ("time,A\n,1\n0.01,2\n", "column time line 2", "finite time in every row"),
    ("time,A\n0.0,inf\n0.01,2\n", "column A line 2", "finite number"),
    ("0.0,1\n0.01,2\n", "header", "holds numbers"),
    ("time,A,A\n0.0,1,1\n0.01,2,2\n", "column A", "duplicate column"),
    ("time,A\n0.0,1\n", "data", "at least 2 rows"),
    ("time,A,B\n0.0,1\n0.01,2,3\n", "line 2", "expected 3 fields"),
    ("# only a comment\n", "file", "no header row"),
])
def test_csv_reader_refuses_what_a_csv_reader_should(tmp_path, text, field, expected):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(TwinInputError) as err:
        read_log(path)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith(f"{path}: {field}: "), msg
    assert expected in msg, msg


def test_good_csv_of_the_refusal_table_reads(tmp_path):
    path = tmp_path / "good.csv"
    path.write_text(GOOD)
    log = read_log(path)
    assert np.array_equal(log.signals["A"].time_s, [0.0, 0.02]) and np.array_equal(log.signals["B"].values, [2.0, 4.0])


def test_files_that_are_no_log(tmp_path):
    cases = [(tmp_path / "missing.mf4", "no such file"), (tmp_path, "is a folder")]
    fake = tmp_path / "text.mf4"
    fake.write_text("time,A\n0,1\n")
    cases.append((fake, "does not begin with the MDF identification block"))
    broken = tmp_path / "broken.mf4"
    broken.write_bytes(b"MDF     " + b"\x00" * 40)
    cases.append((broken, "cannot read as MDF"))
    binary = tmp_path / "blob.csv"
    binary.write_bytes(b"\xff\xfe\x00\x81" * 10)
    cases.append((binary, "neither MDF nor UTF-8"))
    for path, expected in cases:
        with pytest.raises(TwinInputError) as err:
            read_log(path)
        msg = str(err.value)
        assert "\n" not in msg and msg.startswith(f"{path}: file: ") and expected in msg, msg


@pytest.mark.parametrize("keep", [64, 200, 0.5])
def test_a_truncated_mf4_is_one_line_and_no_ignored_exception(tmp_path, monkeypatch, keep):
    # asammdf's half-built reader raises again when it is collected (its __del__); Python would print
    # that as an ignored exception with a traceback beside the one line (twin.io.log_mdf._forget)
    import gc
    import sys

    ignored = []
    monkeypatch.setattr(sys, "unraisablehook", ignored.append)
    (ts, vs), _, _ = _bus_like()
    whole = tmp_path / "whole.mf4"
    write_mf4(whole, [[("TransInputShaftSpeed", ts, vs, "rpm")]])
    data = whole.read_bytes()
    cut = tmp_path / "cut.mf4"
    cut.write_bytes(data[:keep if isinstance(keep, int) else int(len(data) * keep)])
    with pytest.raises(TwinInputError) as err:
        read_log(cut)
    assert str(err.value).startswith(f"{cut}: file: cannot read as MDF") and "\n" not in str(err.value)
    del err
    gc.collect()
    assert not ignored, [f"{u.exc_type.__name__}: {u.exc_value}" for u in ignored]
