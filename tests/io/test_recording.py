"""The recording format: a write and a read give back the same recording, bit for bit; the reader
rejects each kind of broken file with its own one-line message naming the file, the field and
what was expected; the writer refuses to write an invalid recording."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from conftest import cached_run
from hypothesis import given, settings
from hypothesis import strategies as st

from twin.errors import TwinInputError
from twin.io.recording import (
    Recording,
    RecordingMeta,
    read_recording,
    validate,
    write_recording,
)
from twin.report.summary import traces

RATE = 1000.0
SET_RPM = 269.0


def shift_profile(t, shifts=(0.8, 1.5), dip_to=None, dip_s=0.3, hold_s=0.0, from_rest=True):
    """An input speed in rpm: a ramp from rest, the set speed, after each shift a dip held for
    hold_s and recovering over dip_s."""
    v = np.full_like(t, SET_RPM)
    if from_rest:
        v = np.where(t < 0.3, SET_RPM * t / 0.3, v)
    for ts in shifts:
        low = SET_RPM - 188.0 if dip_to is None else dip_to
        v = np.where((t >= ts) & (t < ts + hold_s), low, v)
        inside = (t >= ts + hold_s) & (t < ts + hold_s + dip_s)
        v = np.where(inside, low + (SET_RPM - low) * (t - ts - hold_s) / dip_s, v)
    return v


def make_recording(duration_s=2.0, shifts=(0.8, 1.5), load=True, extra=None, dip_to=None, hold_s=0.0) -> Recording:
    n = int(round(duration_s * RATE)) + 1
    t = np.arange(n) / RATE
    w_in = shift_profile(t, shifts, dip_to=dip_to, hold_s=hold_s)
    ch = {
        "input_speed_rpm": w_in,
        "output_speed_rpm": w_in / np.where(t < shifts[0], 3.9958, 2.6676) if shifts else w_in / 3.9958,
        "input_torque_Nm": 0.57 + 0.1 * np.sin(7.0 * t),
    }
    if load:
        ch["load_torque_Nm"] = 2.26 + 1e-3 * np.cos(3.0 * t)
    meta = RecordingMeta(sample_rate_hz=RATE, shift_command_s=shifts, set_speed_rpm=SET_RPM, load_torque_Nm=2.26,
                         extra=extra or {})
    return Recording(meta=meta, time_s=t, channels=ch)


def bits_equal(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype == np.float64 and a.shape == b.shape and a.tobytes() == b.tobytes()


@pytest.fixture
def good_text(tmp_path) -> str:
    """A valid file's text (4 metadata lines, header on line 5, data from line 6)."""
    p = tmp_path / "good.csv"
    write_recording(p, make_recording(load=False))
    return p.read_text()


# ---------------------------------------------------------------------------------------------
# round trip


def test_round_trip_is_bitwise_with_load_column_several_shifts_and_extra_metadata(tmp_path):
    rec = make_recording(shifts=(0.5, 1.0, 1.5), extra={"rig": "bench A: cell 2", "operator": "kp", "note": ""})
    p = tmp_path / "r.csv"
    write_recording(p, rec)
    back = read_recording(p)
    assert back == rec
    assert bits_equal(back.time_s, rec.time_s)
    assert list(back.channels) == ["input_speed_rpm", "output_speed_rpm", "input_torque_Nm", "load_torque_Nm"]
    for name in rec.channels:
        assert bits_equal(back.channels[name], rec.channels[name]), name
    assert back.meta.shift_command_s == (0.5, 1.0, 1.5)
    assert dict(back.meta.extra) == {"rig": "bench A: cell 2", "operator": "kp", "note": ""}
    assert list(back.meta.extra) == ["rig", "operator", "note"]
    assert bits_equal(back.load_torque_Nm, rec.load_torque_Nm)
    # and writing it again gives the same text
    p2 = tmp_path / "r2.csv"
    write_recording(p2, back)
    assert p2.read_text() == p.read_text()


def test_file_layout_metadata_first_required_keys_in_order_then_extra_then_header(tmp_path):
    p = tmp_path / "r.csv"
    write_recording(p, make_recording(shifts=(0.8, 1.5), extra={"rig": "A"}))
    lines = p.read_text().splitlines()
    assert lines[:6] == ["# sample_rate_hz: 1000.0", "# shift_command_s: 0.8, 1.5", "# set_speed_rpm: 269.0",
                         "# load_torque_Nm: 2.26", "# rig: A",
                         "time_s,input_speed_rpm,output_speed_rpm,input_torque_Nm,load_torque_Nm"]
    assert lines[6].startswith("0.0,0.0,0.0,0.57,")
    assert not list(tmp_path.glob("*.partial")), "temporary file left behind"


def test_round_trip_without_load_column_and_without_shifts(tmp_path):
    rec = make_recording(shifts=(), load=False)
    p = tmp_path / "r.csv"
    write_recording(p, rec)
    back = read_recording(p)
    assert back == rec and back.meta.shift_command_s == () and back.load_torque_Nm is None


def test_round_trip_of_awkward_floats_is_exact(tmp_path):
    rec = make_recording(load=True)
    awkward = np.array([1 / 3, -0.0, 5e-324, 1e-300, 1.7976931348623157e308, -2.5e-17, 0.1 + 0.2, 123456789.123456789])
    ch = dict(rec.channels)
    tq = ch["input_torque_Nm"].copy()
    tq[: len(awkward)] = awkward
    ch["input_torque_Nm"] = tq
    rec = Recording(meta=RecordingMeta(RATE, (1 / 3,), SET_RPM, -0.1 - 0.2), time_s=rec.time_s, channels=ch)
    p = tmp_path / "r.csv"
    write_recording(p, rec)
    back = read_recording(p)
    assert back == rec
    assert bits_equal(back.input_torque_Nm, tq)
    assert np.signbit(back.input_torque_Nm[1])          # -0.0 stays negative zero
    assert back.meta.load_torque_Nm == -0.1 - 0.2 and back.meta.shift_command_s == (1 / 3,)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(allow_nan=False, allow_infinity=False, width=64), min_size=6, max_size=6),
       st.integers(min_value=2, max_value=40))
def test_round_trip_of_any_finite_values(tmp_path_factory, values, n):
    t = np.arange(n) / 250.0
    rng = np.resize(np.array(values), (3, n))
    meta = RecordingMeta(250.0, (), 0.0, values[0])    # set speed 0: no rad/s heuristic on random speeds
    rec = Recording(meta, t, {"input_speed_rpm": rng[0], "output_speed_rpm": rng[1], "input_torque_Nm": rng[2]})
    p = tmp_path_factory.mktemp("h") / "r.csv"
    write_recording(p, rec)
    assert read_recording(p) == rec


def test_a_twin_run_written_as_a_recording_reads_back_valid():
    """A real run (ideal upshift at 0.5 s: the sun dips at the shift) passes every check,
    including the rad/s heuristic."""
    result = cached_run("ideal_up")
    tr = traces(result, RATE)
    lay = result.reduced.layout
    rec = Recording(RecordingMeta(RATE, (0.5,), SET_RPM, 2.26), tr["time_s"],
                    {"input_speed_rpm": tr[f"{lay.input}_speed_rpm"], "output_speed_rpm": tr[f"{lay.output}_speed_rpm"],
                     "input_torque_Nm": tr["motor_torque_Nm"], "load_torque_Nm": -tr["load_torque_Nm"]})
    validate(rec, min_duration_s=3.5)


def test_arrays_are_read_only_copies(tmp_path):
    t = np.arange(3001) / RATE
    src = shift_profile(t)
    rec = make_recording(duration_s=3.0)
    with pytest.raises(ValueError):
        rec.time_s[0] = 1.0
    with pytest.raises(ValueError):
        rec.input_speed_rpm[0] = 1.0
    p = tmp_path / "r.csv"
    write_recording(p, rec)
    back = read_recording(p)
    with pytest.raises(ValueError):
        back.output_speed_rpm[0] = 1.0
    with pytest.raises(TypeError):
        back.channels["x_rpm"] = src
    mine = src.copy()
    r2 = Recording(rec.meta, t, {**rec.channels, "input_speed_rpm": mine})
    mine[:] = 0.0
    assert bits_equal(r2.input_speed_rpm, src)


def test_reading_six_seconds_at_1_khz_takes_well_under_a_tenth_of_a_second(tmp_path):
    p = tmp_path / "r.csv"
    write_recording(p, make_recording(duration_s=6.0, shifts=(3.675,)))
    best = math.inf
    for _ in range(3):
        t0 = time.perf_counter()
        rec = read_recording(p)
        best = min(best, time.perf_counter() - t0)
    assert len(rec.time_s) == 6001
    assert best < 0.1, f"read took {best:.3f} s"


# ---------------------------------------------------------------------------------------------
# the rad/s heuristic


def test_rad_s_heuristic_ignores_a_valid_rpm_recording_whose_speed_dips_through_rad_s_level(tmp_path):
    """After each of three shifts the speed sits at set_speed_rpm in rad/s (28.2) for 0.25 s, a
    third of the recording after start-up: still rpm."""
    set_as_rad_s = SET_RPM * 2 * math.pi / 60
    rec = make_recording(duration_s=3.0, shifts=(0.8, 1.5, 2.2), dip_to=set_as_rad_s, hold_s=0.25)
    late = rec.time_s >= 0.3
    near = np.abs(rec.input_speed_rpm[late] - set_as_rad_s) < 0.05 * set_as_rad_s
    assert near.mean() > 0.25
    p = tmp_path / "r.csv"
    write_recording(p, rec)
    assert read_recording(p) == rec


def test_rad_s_heuristic_catches_rad_s_even_with_start_up_and_shift_dips():
    rec = make_recording(duration_s=3.0, shifts=(0.8, 1.5))
    ch = dict(rec.channels)
    ch["input_speed_rpm"] = rec.input_speed_rpm * 2 * math.pi / 60
    with pytest.raises(TwinInputError) as e:
        validate(Recording(rec.meta, rec.time_s, ch), where="rig.csv")
    assert str(e.value).startswith("rig.csv: column input_speed_rpm: looks like rad/s, not rpm")
    assert "expected rpm, near 269" in str(e.value)


# ---------------------------------------------------------------------------------------------
# broken files: one message each


HEADER_LINE = 5     # in good_text: 4 metadata lines, then the header
FIRST_DATA_LINE = 6


def lines_of(text):
    return text.splitlines()


def join(lines):
    return "\n".join(lines) + "\n"


def set_meta(key, value):
    def edit(text):
        return join([f"# {key}: {value}" if ln.startswith(f"# {key}:") else ln for ln in lines_of(text)])
    return edit


def drop_line(pred):
    return lambda text: join([ln for ln in lines_of(text) if not pred(ln)])


def set_cell(row, col, value):
    """row: 1-based data row; col: 0-based column."""
    def edit(text):
        ls = lines_of(text)
        k = FIRST_DATA_LINE - 1 + row - 1
        fields = ls[k].split(",")
        fields[col] = value
        ls[k] = ",".join(fields)
        return join(ls)
    return edit


def rename_column(old, new):
    def edit(text):
        ls = lines_of(text)
        ls[HEADER_LINE - 1] = ",".join(new if h == old else h for h in ls[HEADER_LINE - 1].split(","))
        return join(ls)
    return edit


def map_column(col, fn):
    def edit(text):
        ls = lines_of(text)
        for k in range(FIRST_DATA_LINE - 1, len(ls)):
            f = ls[k].split(",")
            f[col] = repr(fn(float(f[col])))
            ls[k] = ",".join(f)
        return join(ls)
    return edit


def delete_column(col):
    def edit(text):
        ls = lines_of(text)
        for k in range(HEADER_LINE - 1, len(ls)):
            f = ls[k].split(",")
            del f[col]
            ls[k] = ",".join(f)
        return join(ls)
    return edit


def add_column(name, value):
    def edit(text):
        ls = lines_of(text)
        ls[HEADER_LINE - 1] += "," + name
        for k in range(FIRST_DATA_LINE - 1, len(ls)):
            ls[k] += "," + value
        return join(ls)
    return edit


def edit_lines(fn):
    return lambda text: join(fn(lines_of(text)))


def insert_line(after, line):
    return edit_lines(lambda ls: ls[:after] + [line] + ls[after:])


def swap_rows(a, b):
    def fn(ls):
        i, j = FIRST_DATA_LINE - 2 + a, FIRST_DATA_LINE - 2 + b
        ls[i], ls[j] = ls[j], ls[i]
        return ls
    return edit_lines(fn)


def row_line(row):
    return FIRST_DATA_LINE + row - 1


# (id, edit of the good text, expected field, expected substring of what was expected)
BROKEN = [
    ("empty", lambda text: "", "file", "empty file"),
    ("blank_only", lambda text: "\n  \n\n", "file", "empty file"),
    ("no_header", edit_lines(lambda ls: ls[:4]), "header", "the file ends after its metadata"),
    ("header_is_numbers", drop_line(lambda ln: ln.startswith("time_s")), "header",
     f"line {HEADER_LINE} holds numbers, not column names"),
    ("one_row", edit_lines(lambda ls: ls[:6]), "data", "expected at least 2 rows of samples after the header, got 1"),
    ("malformed_metadata_line", insert_line(1, "# a free comment"), "metadata line 2",
     "expected '# key: value', got '# a free comment'"),
    ("missing_metadata_key", drop_line(lambda ln: ln.startswith("# set_speed_rpm")), "metadata set_speed_rpm",
     "missing; expected a line '# set_speed_rpm: <rpm>'"),
    ("missing_metadata_key_near_miss", lambda text: text.replace("# sample_rate_hz:", "# sample_rate_Hz:"),
     "metadata sample_rate_hz", "(found 'sample_rate_Hz', a near miss)"),
    ("unparseable_metadata_value", set_meta("sample_rate_hz", "fast"), "metadata sample_rate_hz",
     "expected a number in Hz, got 'fast'"),
    ("non_finite_metadata_value", set_meta("set_speed_rpm", "nan"), "metadata set_speed_rpm",
     "expected a finite number in rpm, got nan"),
    ("zero_sample_rate", set_meta("sample_rate_hz", "0"), "metadata sample_rate_hz",
     "expected a sample rate > 0 Hz, got 0.0"),
    ("negative_sample_rate", set_meta("sample_rate_hz", "-1000"), "metadata sample_rate_hz",
     "expected a sample rate > 0 Hz, got -1000.0"),
    ("duplicate_metadata_key", insert_line(4, "# sample_rate_hz: 1000.0"), "metadata sample_rate_hz",
     "duplicate key (lines 1 and 5)"),
    ("unparseable_shift_list", set_meta("shift_command_s", "0.8; 1.5"), "metadata shift_command_s",
     "expected comma-separated times in s"),
    ("shift_times_not_increasing", set_meta("shift_command_s", "1.5, 0.8"), "metadata shift_command_s",
     "expected increasing shift times, got 0.8 after 1.5"),
    ("missing_column", delete_column(2), "column output_speed_rpm",
     "missing; expected the columns time_s, input_speed_rpm, output_speed_rpm, input_torque_Nm and optionally "
     "load_torque_Nm, got time_s, input_speed_rpm, input_torque_Nm"),
    ("unknown_column", rename_column("output_speed_rpm", "ouput_speed_rpm"), "column ouput_speed_rpm",
     "unknown column (did you mean 'output_speed_rpm'?)"),
    ("unknown_unit_of_known_quantity", rename_column("input_speed_rpm", "input_speed_rmp"), "column input_speed_rmp",
     "unknown unit 'rmp' for input_speed; expected 'input_speed_rpm' in rpm (allowed unit suffixes: _s, _rpm, _Nm)"),
    ("rad_s_unit_in_name", rename_column("input_speed_rpm", "input_speed_rad_s"), "column input_speed_rad_s",
     "unknown unit 'rad_s' for input_speed"),
    ("unknown_unit_suffix", add_column("oil_temp_C", "40.0"), "column oil_temp_C",
     "unknown unit suffix '_C'; allowed unit suffixes: _s, _rpm, _Nm"),
    ("no_unit_suffix", add_column("comment", "1"), "column comment",
     "no unit suffix; every column name ends in its unit, one of _s, _rpm, _Nm"),
    ("duplicate_column", rename_column("input_torque_Nm", "input_speed_rpm"), "column input_speed_rpm",
     "duplicate column (columns 2 and 4)"),
    ("ragged_row", set_cell(17, 3, "0.5,0.7"), f"row 17 (line {row_line(17)})",
     "expected 4 fields, as the header, got 5"),
    ("blank_line_in_data", insert_line(row_line(10), ""), f"row 11 (line {row_line(11)})",
     "expected 4 fields, as the header, got 0 (a blank line)"),
    ("comment_after_header", insert_line(row_line(10), "# sample_rate_hz: 10"), f"row 11 (line {row_line(11)})",
     "a '#' line after the header"),
    ("non_numeric_value", set_cell(5, 1, "abc"), f"input_speed_rpm row 5 (line {row_line(5)})",
     "expected a number, got 'abc'"),
    ("missing_value", set_cell(5, 2, ""), f"output_speed_rpm row 5 (line {row_line(5)})",
     "missing value (empty field); expected a number"),
    ("nan_value", set_cell(40, 3, "NaN"), f"input_torque_Nm row 40 (line {row_line(40)})",
     "NaN; expected a finite number"),
    ("infinite_value", set_cell(41, 1, "-inf"), f"input_speed_rpm row 41 (line {row_line(41)})",
     "infinite value -inf; expected a finite number"),
    ("non_monotonic_time", swap_rows(100, 101), f"time_s row 101 (line {row_line(101)})",
     "time goes backwards, 0.099 after 0.1 (row 100); expected increasing time"),
    ("duplicate_time", set_cell(101, 0, "0.099"), f"time_s row 101 (line {row_line(101)})",
     "duplicate time 0.099 (same as row 100)"),
    ("steps_disagree_with_sample_rate", set_meta("sample_rate_hz", "500.0"), "time_s",
     "median time step 0.001 s (1000 Hz); expected 1/sample_rate_hz = 0.002 s within 1%"),
    ("dropped_samples", edit_lines(lambda ls: ls[: row_line(200)] + ls[row_line(205):]),
     f"time_s row 201 (line {row_line(201)})", "time step 0.006 s from row 200; expected 1/sample_rate_hz = 0.001 s "
     "within 50% (dropped or inserted samples?)"),
    ("speeds_in_rad_s", map_column(1, lambda v: v * 2 * math.pi / 60), "column input_speed_rpm",
     "looks like rad/s, not rpm"),
]


@pytest.mark.parametrize("edit, field, expected", [b[1:] for b in BROKEN], ids=[b[0] for b in BROKEN])
def test_reader_rejects_broken_file_with_its_own_message(tmp_path, good_text, edit, field, expected):
    p = tmp_path / "broken.csv"
    p.write_text(edit(good_text))
    with pytest.raises(TwinInputError) as e:
        read_recording(p)
    msg = str(e.value)
    assert "\n" not in msg
    assert e.value.where == str(p)
    assert e.value.field == field, msg
    assert expected in e.value.expected, msg
    assert msg.startswith(f"{p}: {field}: ")


def test_every_kind_of_broken_file_has_a_distinguishable_message(tmp_path, good_text):
    """The expected text of each case matches its own message and no other kind's."""
    messages = {}
    for name, edit, _, _ in BROKEN:
        p = tmp_path / f"{name}.csv"
        p.write_text(edit(good_text))
        with pytest.raises(TwinInputError) as e:
            read_recording(p)
        messages[name] = e.value.expected
    kinds = {}
    for name, _, _, expected in BROKEN:
        kinds.setdefault(expected, []).append(name)
    for name, _, _, expected in BROKEN:
        same_text = set(kinds[expected])
        clashes = [other for other, m in messages.items() if expected in m and other not in same_text]
        assert not clashes, f"{name}'s message also matches {clashes}"


def test_good_text_itself_reads(tmp_path, good_text):
    p = tmp_path / "good.csv"
    p.write_text(good_text)
    assert read_recording(p) == make_recording(load=False)
    assert good_text.splitlines()[HEADER_LINE - 1].startswith("time_s,")


def test_missing_file_folder_and_non_utf8(tmp_path):
    with pytest.raises(TwinInputError, match=r"missing\.csv: file: no such file; expected a recording CSV"):
        read_recording(tmp_path / "missing.csv")
    with pytest.raises(TwinInputError, match=r": file: is a folder; expected a recording CSV file"):
        read_recording(tmp_path)
    p = tmp_path / "latin1.csv"
    p.write_bytes(b"# note: caf\xe9\n")
    with pytest.raises(TwinInputError, match=r"latin1\.csv: file: not UTF-8 text"):
        read_recording(p)


def test_recording_shorter_than_its_scenario(tmp_path):
    p = tmp_path / "r.csv"
    write_recording(p, make_recording(duration_s=2.0))
    assert len(read_recording(p, min_duration_s=2.0).time_s) == 2001
    read_recording(p, min_duration_s=2.001)           # less one sample: a recording of N rate samples passes
    with pytest.raises(TwinInputError) as e:
        read_recording(p, min_duration_s=6.0)
    assert e.value.field == "time_s"
    assert e.value.expected.startswith("recording too short: spans 2 s (0.0 .. 2.0 s); expected at least "
                                       "min_duration_s = 6 s")


def test_columns_may_come_in_any_order_and_are_kept_in_file_order(tmp_path, good_text):
    ls = good_text.splitlines()
    order = [3, 0, 2, 1]
    for k in range(HEADER_LINE - 1, len(ls)):
        f = ls[k].split(",")
        ls[k] = ",".join(f[i] for i in order)
    p = tmp_path / "r.csv"
    p.write_text("\n".join(ls) + "\n")
    rec = read_recording(p)
    assert list(rec.channels) == ["input_torque_Nm", "output_speed_rpm", "input_speed_rpm"]
    assert bits_equal(rec.time_s, make_recording(load=False).time_s)


# ---------------------------------------------------------------------------------------------
# the writer refuses invalid recordings


def _with(rec, *, meta=None, time_s=None, **channels):
    ch = dict(rec.channels)
    for k, v in channels.items():
        if v is None:
            ch.pop(k)
        else:
            ch[k] = v
    return Recording(meta or rec.meta, rec.time_s if time_s is None else time_s, ch)


def _bad_recordings():
    rec = make_recording(load=False)
    n = len(rec.time_s)
    nan_tq = rec.input_torque_Nm.copy()
    nan_tq[7] = np.nan
    back = rec.time_s.copy()
    back[[3, 4]] = back[[4, 3]]
    m = rec.meta
    return [
        ("nan", _with(rec, input_torque_Nm=nan_tq), "input_torque_Nm row 8", "NaN; expected a finite number"),
        ("time_backwards", _with(rec, time_s=back), "time_s row 5", "time goes backwards"),
        ("missing_channel", _with(rec, output_speed_rpm=None), "column output_speed_rpm", "missing"),
        ("unknown_channel", _with(rec, ouput_speed_rpm=np.zeros(n)), "column ouput_speed_rpm",
         "unknown column (did you mean 'output_speed_rpm'?)"),
        ("time_as_channel", Recording(m, rec.time_s, {**rec.channels, "time_s": rec.time_s}), "column time_s",
         "duplicate column: time is Recording.time_s"),
        ("wrong_length", _with(rec, input_torque_Nm=np.zeros(n - 1)), "column input_torque_Nm",
         f"expected {n} values (as time_s), got shape ({n - 1},)"),
        ("extra_key_bad", _with(rec, meta=RecordingMeta(RATE, m.shift_command_s, SET_RPM, 2.26, {"two words": "x"})),
         "metadata 'two words'", "expected a key of letters, digits and '_'"),
        ("extra_value_newline", _with(rec, meta=RecordingMeta(RATE, (), SET_RPM, 2.26, {"note": "a\nb"})),
         "metadata note", "expected a one-line text value"),
        ("extra_shadows_required", _with(rec, meta=RecordingMeta(RATE, (), SET_RPM, 2.26, {"set_speed_rpm": "1"})),
         "metadata set_speed_rpm", "duplicate key: it is a field of RecordingMeta"),
        ("rate_negative", _with(rec, meta=RecordingMeta(-RATE, (), SET_RPM, 2.26)), "metadata sample_rate_hz",
         "expected a sample rate > 0 Hz"),
        ("shift_inf", _with(rec, meta=RecordingMeta(RATE, (math.inf,), SET_RPM, 2.26)), "metadata shift_command_s",
         "expected finite shift times in s, got inf"),
    ]


@pytest.mark.parametrize("rec, field, expected", [b[1:] for b in _bad_recordings()],
                         ids=[b[0] for b in _bad_recordings()])
def test_writer_refuses_an_invalid_recording_and_writes_nothing(tmp_path, rec, field, expected):
    p = tmp_path / "out.csv"
    with pytest.raises(TwinInputError) as e:
        write_recording(p, rec)
    assert e.value.where == str(p)
    assert e.value.field == field, str(e.value)
    assert expected in e.value.expected, str(e.value)
    assert list(tmp_path.iterdir()) == []
