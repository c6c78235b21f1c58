"""Shift events from a log's data: from a gear signal, a shift flag and the speed ratio against the
underdrive layout's gear ratios, each found within its reported uncertainty of the time the
synthetic signal was built with; and ``twin log`` end to end on an MDF4 file."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_logs import write_mf4

from twin.cli import main
from twin.io import log_events as ev
from twin.io.layouts import load_layout
from twin.model.gears import gear_table

LAYOUT = load_layout("underdrive")
TABLE = gear_table(LAYOUT)
RATIOS = {g.name: g.ratio for g in TABLE.gears if g.ratio is not None}
LOW, HIGH = TABLE.forward[0], TABLE.forward[1]   # the highest ratio first
R1, R2 = RATIOS[LOW], RATIOS[HIGH]
GEAR_OF = {1.0: LOW, 2.0: HIGH}


def _within(found, uncertainty, truth):
    return abs(found - truth) <= uncertainty


@pytest.mark.parametrize("t_true", [3.6751, 3.7, 3.7249, 1.2003])
def test_gear_signal_change_found_within_its_uncertainty(t_true):
    t = 0.0131 + np.arange(100) * 0.05      # 20 Hz, a phase of its own
    v = np.where(t < t_true, 1.0, 2.0)
    (e,) = ev.gear_signal_events(t, v, GEAR_OF)
    # the change lies between the last 1 and the first 2: half the 0.05 s interval either side
    assert e.uncertainty_s == pytest.approx(0.025, rel=1e-9)
    assert _within(e.time_s, e.uncertainty_s, t_true), (e.time_s, t_true)
    assert (e.from_gear, e.to_gear, e.source, e.end_s) == (LOW, HIGH, "gear_actual", None)


def test_a_held_bus_signal_needs_its_hold_in_the_uncertainty():
    # the gear goes out every 0.1 s and the logger samples the last message at 20 Hz
    t_true = 3.6813
    messages = np.arange(0.0, 6.0, 0.1)
    t = 0.0131 + np.arange(100) * 0.05
    last = messages[np.searchsorted(messages, t, side="right") - 1]
    v = np.where(last < t_true, 1.0, 2.0)
    (e,) = ev.gear_signal_events(t, v, GEAR_OF, hold_s=0.1)
    assert e.uncertainty_s == pytest.approx(0.025 + 0.1, rel=1e-9)
    assert _within(e.time_s, e.uncertainty_s, t_true), (e.time_s, t_true)


def test_an_unnamed_code_between_two_gears_gives_one_event_with_an_end():
    t = np.arange(200) * 0.02
    v = np.where(t < 2.0, 1.0, np.where(t < 2.3, 0.0, 2.0))   # 0: 'in neutral' while shifting
    v[(t >= 0.5) & (t < 0.6)] = 0.0                             # a blip out of gear and back: no shift
    (e,) = ev.gear_signal_events(t, v, GEAR_OF, source="gear_selected")
    assert _within(e.time_s, e.uncertainty_s, 2.0) and _within(e.end_s, e.end_uncertainty_s, 2.3)
    assert (e.from_value, e.to_value, e.source) == (1.0, 2.0, "gear_selected")
    # the code the map does not name, with the time spent at it: 0.1 s + 0.3 s
    (value, held), = ev.unnamed_values(t, v, GEAR_OF).items()
    assert value == 0.0 and held == pytest.approx(0.4, abs=1e-9)


def test_a_named_neutral_within_a_shift_is_the_shifts_own_and_a_long_one_is_a_stop():
    # a map that names the in-shift code as the layout's neutral: 0.3 s in it between two gears is
    # the shift's own (log_events.NEUTRAL_IN_SHIFT_S, 2 s), one event 1 -> 2 as with the code unnamed;
    # 3 s in it is a stop in neutral, the changes into and out of it events of their own
    gear_of = {**GEAR_OF, 0.0: "neutral"}
    t = np.arange(400) * 0.02
    v = np.where(t < 2.0, 1.0, np.where(t < 2.3, 0.0, 2.0))
    (e,) = ev.gear_signal_events(t, v, gear_of, through=("neutral",))
    assert (e.from_gear, e.to_gear) == (LOW, HIGH) and e == ev.gear_signal_events(t, v, GEAR_OF)[0]
    assert _within(e.time_s, e.uncertainty_s, 2.0) and _within(e.end_s, e.end_uncertainty_s, 2.3)
    v = np.where(t < 2.0, 1.0, np.where(t < 5.0, 0.0, 2.0))
    a, b = ev.gear_signal_events(t, v, gear_of, through=("neutral",))
    assert (a.from_gear, a.to_gear, b.from_gear, b.to_gear) == (LOW, "neutral", "neutral", HIGH)
    # find_events passes over the layout's gears that are not forward ones
    q = {"gear_actual": type("Q", (), {"time_s": t, "values": np.where(t < 2.0, 1.0, np.where(t < 2.3, 0.0, 2.0)),
                                       "hold_s": 0.0})()}
    report = ev.find_events(q, TABLE.forward, RATIOS, gear_of=gear_of)
    assert [(x.from_gear, x.to_gear) for x in report.events] == [(LOW, HIGH)]


def _speeds(t0=3.7, t1=3.79, t_down=(5.0, 5.08)):
    """Output speed from rest (a sensor reading 0 below 0.5 rad/s), the ratio R1, a ramp to R2
    over [t0, t1] (the inertia phase), and back over t_down; input = ratio * output."""
    t_out = 0.003 + np.arange(320) * 0.02           # 50 Hz
    t_in = np.arange(640) * 0.01                    # 100 Hz

    def ratio(t):
        r = np.where(t < t0, R1, np.where(t < t1, R1 + (R2 - R1) * (t - t0) / (t1 - t0), R2))
        a, b = t_down
        return np.where(t < a, r, np.where(t < b, R2 + (R1 - R2) * (t - a) / (b - a), R1))

    def w_out(t):
        w = np.minimum(t / 0.3, 1.0) * 7.0
        return np.where(w < 0.5, 0.0, w)

    return t_in, ratio(t_in) * w_out(t_in), t_out, w_out(t_out)


def test_speed_ratio_shifts_found_within_their_uncertainty_against_the_layout_ratios():
    t0, t1, (a, b) = 3.7, 3.79, (5.0, 5.08)
    trace = ev.ratio_segments(*_speeds(t0, t1, (a, b)), RATIOS)
    up, down = ev.ratio_events(trace)
    rtol = trace.rtol
    assert rtol == ev.RATIO_RTOL_MAX   # the underdrive's ratios lie far apart
    # the ramp leaves R1's band where R1 + (R2 - R1) s = R1 (1 - rtol), enters R2's at R2 (1 + rtol)
    exit_up = t0 + R1 * rtol / (R1 - R2) * (t1 - t0)
    enter_up = t0 + (R1 - R2 * (1 + rtol)) / (R1 - R2) * (t1 - t0)
    exit_down = a + R2 * rtol / (R1 - R2) * (b - a)
    enter_down = a + (R1 * (1 - rtol) - R2) / (R1 - R2) * (b - a)
    assert (up.from_gear, up.to_gear, down.from_gear, down.to_gear) == (LOW, HIGH, HIGH, LOW)
    for found, unc, truth in ((up.time_s, up.uncertainty_s, exit_up), (up.end_s, up.end_uncertainty_s, enter_up),
                              (down.time_s, down.uncertainty_s, exit_down),
                              (down.end_s, down.end_uncertainty_s, enter_down)):
        assert _within(found, unc, truth), (found, unc, truth)
        # half the 50 Hz base's interval plus half the 100 Hz speed's (its interpolation)
        assert unc == pytest.approx(0.01 + 0.005, rel=1e-9)
    # the start from rest, output below the floor, gives no segment before the speeds turn
    assert trace.segments[0].start_s > 0.0


def test_a_held_output_speed_and_ringing_after_the_lock_still_give_one_shift_within_its_uncertainty():
    # the output rings at 3 Hz, +-2 %, and goes out every 40 ms, sampled at 50 Hz (held); the
    # measured ratio after the lock dips out of its 3 % band for 40 ms twice (ringing seen
    # through the misaligned samples): one stretch of the new gear all the same
    t0, t1 = 3.7, 3.79
    t_in = np.arange(640) * 0.01
    t_out = 0.003 + np.arange(320) * 0.02
    sent = np.floor(t_out / 0.04) * 0.04

    def ratio(t):
        r = np.where(t < t0, R1, np.where(t < t1, R1 + (R2 - R1) * (t - t0) / (t1 - t0), R2))
        dips = ((t >= 3.86) & (t < 3.90)) | ((t >= 3.95) & (t < 3.99))
        return np.where(dips, R2 * 1.05, r)

    def w_out(t):
        return np.minimum(t / 0.3, 1.0) * 7.0 * (1.0 + 0.02 * np.sin(2 * np.pi * 3.0 * t))

    trace = ev.ratio_segments(t_in, ratio(t_in) * w_out(t_in), t_out, w_out(sent), RATIOS,
                              hold_out_s=0.04)
    (up,) = ev.ratio_events(trace)
    exit_up = t0 + R1 * trace.rtol / (R1 - R2) * (t1 - t0)
    enter_up = t0 + (R1 - R2 * (1 + trace.rtol)) / (R1 - R2) * (t1 - t0)
    # half the 50 Hz base's interval, half the 100 Hz speed's, and half the hold (a held sample is
    # on average half a hold old, and its time is taken so)
    assert up.uncertainty_s == pytest.approx(0.01 + 0.005 + 0.02, rel=1e-9)
    assert _within(up.time_s, up.uncertainty_s, exit_up), (up.time_s, exit_up)
    assert _within(up.end_s, up.end_uncertainty_s, enter_up), (up.end_s, enter_up)


def test_a_band_wider_than_the_gears_allow_is_refused():
    with pytest.raises(ValueError, match="rtol"):
        ev.ratio_segments(*_speeds(), RATIOS, rtol=0.3)


def test_shift_flag_edges_found_within_their_uncertainty_with_gears_from_the_ratio():
    t = 0.017 + np.arange(120) * 0.05
    rise, fall = 3.675, 3.768
    flag = ((t >= rise) & (t < fall)).astype(float)
    trace = ev.ratio_segments(*_speeds(3.7, 3.76, (9.0, 9.1)), RATIOS)
    (e,) = ev.flag_events(t, flag, segments=trace.segments)
    assert _within(e.time_s, e.uncertainty_s, rise) and _within(e.end_s, e.end_uncertainty_s, fall)
    assert (e.from_gear, e.to_gear, e.source) == (LOW, HIGH, "shift_active")


class _Q:
    def __init__(self, t, v, hold_s=0.0):
        self.time_s, self.values, self.hold_s = np.asarray(t), np.asarray(v), hold_s


def test_find_events_uses_the_gear_signal_first_and_reports_every_source():
    t_in, w_in, t_out, w_out = _speeds()
    tg = 0.01 + np.arange(130) * 0.05
    q = {"input_speed": _Q(t_in, w_in), "output_speed": _Q(t_out, w_out),
         "gear_actual": _Q(tg, np.where(tg < 3.7, 1.0, np.where(tg < 5.0, 2.0, 1.0)))}
    rep = ev.find_events(q, TABLE.forward, RATIOS)
    assert rep.source == "gear_actual" and set(rep.by_source) == {"gear_actual", "speed_ratio"}
    assert [(e.from_gear, e.to_gear) for e in rep.events] == [(LOW, HIGH), (HIGH, LOW)]
    assert dict(rep.gear_of) == {1.0: LOW, 2.0: HIGH}   # the default: the forward gears in order
    only_ratio = ev.find_events({k: q[k] for k in ("input_speed", "output_speed")}, TABLE.forward, RATIOS)
    assert only_ratio.source == "speed_ratio" and len(only_ratio.events) == 2


def test_twin_log_prints_signals_quantities_and_events_of_an_mf4(tmp_path, capsys):
    t_in, w_in, t_out, w_out = _speeds()
    tg = 0.01 + np.arange(130) * 0.05
    rpm = 60.0 / (2.0 * np.pi)
    log = tmp_path / "drive.mf4"
    write_mf4(log, [[("TransInputShaftSpeed", t_in, w_in * rpm, "rpm")],
                    [("TransOutputShaftSpeed", t_out, w_out * rpm, "1/min")],
                    [("GearActual", tg, np.where(tg < 3.7, 1, np.where(tg < 5.0, 2, 1)).astype(np.uint8), "")]])
    cmap = tmp_path / "map.toml"
    cmap.write_text('[signals.input_speed]\nname = "TransInputShaftSpeed"\n[signals.output_speed]\n'
                    'name = "TransOutputShaftSpeed"\n[signals.gear_actual]\nname = "GearActual"\n')
    assert main(["log", str(log), "--channels", str(cmap), "--model", "underdrive", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [s["name"] for s in out["log"]["signals"]] == ["TransInputShaftSpeed", "TransOutputShaftSpeed", "GearActual"]
    assert out["quantities"]["output_speed"]["si_unit"] == "rad/s"
    # rpm and 1/min (a rotational frequency) both come back to the rad/s the log was written from
    assert out["quantities"]["output_speed"]["max"] == pytest.approx(7.0, rel=1e-12)
    events = out["events"]
    assert events["source"] == "gear_actual" and len(events["events"]) == 2
    assert _within(events["events"][0]["time_s"], events["events"][0]["uncertainty_s"], 3.7)
    assert main(["log", str(log), "--channels", str(cmap), "--model", "underdrive"]) == 0
    text = capsys.readouterr().out
    assert "shift events from gear_actual (used): 2" in text and "shift events from speed_ratio: 2" in text


def test_twin_log_bad_map_is_one_line_and_exit_2(tmp_path, capsys):
    log = tmp_path / "drive.csv"
    log.write_text("time [s],Speed [rpm]\n0.0,1\n0.01,2\n")
    cmap = tmp_path / "map.toml"
    cmap.write_text('[signals.clutch_position.C9]\nname = "Speed"\nunit = "%"\n')
    assert main(["log", str(log), "--channels", str(cmap), "--model", "underdrive"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"twin: error: {cmap}: signals.clutch_position.C9: no clutch 'C9'") and "\n" not in err
    assert "Traceback" not in err
