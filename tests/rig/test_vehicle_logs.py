"""Vehicle logs from the vehicle rig (twin.rig.vehicle_logs): a short drive of the EV car written as
MF4 with its channel map, read back by twin.io.logs, mapped by twin.io.channel_map and searched by
twin.io.log_events, against the rig's own truth and the answer key.

The short log: ev_two_speed_vehicle, 40 s, seed 5, no effect (three shifts: up, down, up). The
tolerances are the bus's own: half a quantisation step (each value is rounded to its step), the
change of the true speed over a signal's counting window, each signal's documented largest age
(hold_s of the map) for event times.
"""

from __future__ import annotations

import functools
import json
from dataclasses import replace

import numpy as np
import pytest

from twin.effects import EffectInstance, check_instance
from twin.errors import TwinInputError
from twin.io.channel_map import map_log, read_channel_map
from twin.io.layouts import load_layout
from twin.io.log_events import find_events
from twin.io.logs import read_log
from twin.model.gears import gear_table
from twin.rig import vehicle_plant as vp
from twin.rig.vehicle_logs import simulate_log, write_logs, write_vehicle_logs
from twin.rig.vehicle_trace import VehicleTrace
from twin.units import RPM_PER_RAD_S

MODEL, SEED, DURATION_S = "ev_two_speed_vehicle", 5, 40.0
KMH_PER_M_S = 3.6


@functools.lru_cache(maxsize=None)
def short_log():
    layout = load_layout(MODEL)
    return layout, simulate_log(layout, seed=SEED, index=0, duration_s=DURATION_S, effects=())


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    layout, lg = short_log()
    root = tmp_path_factory.mktemp("vehicle_logs")
    out, key = root / "logs", root / "key.json"
    write_logs(out, key, layout, [lg], seed=SEED)
    log = read_log(out / "vehicle_log_001.mf4")
    cmap = read_channel_map(out / "vehicle_log_001.channels.toml", layout)
    return {"layout": layout, "log": log, "cmap": cmap, "mapped": map_log(log, cmap), "answer": lg.answer,
            "trace": VehicleTrace(lg.run), "out": out, "key": key}


def _doc(answer, signal: str) -> tuple[dict, dict]:
    """(the signal's row of the documented table, its message's actual values) from the answer."""
    row = next(s for s in answer["sensors"]["signals"] if s["signal"] == signal)
    return row, answer["sensors"]["messages"][row["message"]]


def _sampled(t: np.ndarray, msg: dict, doc: dict) -> np.ndarray:
    """When the ECU sampled what the logger stamped at t: a latency earlier, at its last refresh."""
    s = t - msg["latency_s"]
    if doc["update_s"]:
        s = msg["update_phase_s"] + np.floor((s - msg["update_phase_s"]) / doc["update_s"]) * doc["update_s"]
    return s


def _window(trace, member_index: int, t: np.ndarray, window_s: float, n: int = 21) -> tuple[np.ndarray, np.ndarray]:
    """(min, max) of the true speed (rad/s) over [t - window, t] at each t."""
    offsets = np.linspace(-window_s, 0.0, n) if window_s > 0 else np.zeros(1)
    v, _ = trace.states((t[:, None] + offsets[None, :]).ravel())
    s = v[:, member_index].reshape(t.size, offsets.size)
    return s.min(axis=1), s.max(axis=1)


def test_each_signal_keeps_its_own_rate_unit_and_time_base(written):
    log, answer = written["log"], written["answer"]
    table = {s["signal"]: s for s in answer["sensors"]["signals"]}
    assert set(log.signals) == set(table)
    for name, sig in log.signals.items():
        doc = table[name]
        # the median interval is the message period: 0.3 ms of stamp jitter moves it by far less than 1 %
        assert sig.rate_hz == pytest.approx(doc["rate_hz"], rel=0.01), name
        assert sig.unit == ("" if doc["unit"] == "-" else doc["unit"]), name
        assert doc["message"] in sig.source, name
        if doc["update_s"] >= 2 / doc["rate_hz"]:   # refreshed every other message or less: held, values repeat
            assert np.mean(np.diff(sig.values) == 0) > 0.4, name
    messages = answer["sensors"]["messages"]
    firsts = [log.signals[m["signals"][0]].time_s[0] for m in messages.values()]
    assert len(set(firsts)) == len(messages), "messages share a time base"
    gaps = [(label, a, b) for label, m in messages.items() for a, b in m["dropouts_s"] if b < DURATION_S]
    assert gaps, "no dropout in the log"
    for label, a, b in gaps:   # a lost stretch of messages is a gap at least that long, less one period
        sig = log.signals[messages[label]["signals"][0]]
        assert sig.max_interval_s >= (b - a) - messages[label]["period_s"], label


def test_speeds_in_si_match_the_rig_within_a_step_and_their_counting_window(written):
    layout, mapped, answer, trace = written["layout"], written["mapped"], written["answer"], written["trace"]
    red = trace.run.plant.red
    for key in ("input_speed", "output_speed", "motor_speed"):
        q = mapped.quantities[key]
        assert q.si_unit == "rad/s"
        doc, msg = _doc(answer, q.signal)
        lo, hi = _window(trace, red.index(doc["member"]), _sampled(q.time_s, msg, doc), doc["window_s"])
        rpm = q.values * RPM_PER_RAD_S
        half = 0.5 * doc["step"] + 1e-6   # rounded to the bus step (0.125 rpm for the TCU's speeds, 1 rpm the inverter's)
        assert np.all(rpm >= lo * RPM_PER_RAD_S - half) and np.all(rpm <= hi * RPM_PER_RAD_S + half), key
    q = mapped.quantities["wheel_speed"]   # km/h on the ECU's nominal tyre radius, read as m/s; 0 below 2 km/h
    doc, msg = _doc(answer, q.signal)
    lo, hi = _window(trace, red.index(layout.output), _sampled(q.time_s, msg, doc), doc["window_s"])
    r = answer["sensors"]["wheel_speed_radius_m"]
    half = 0.5 * doc["step"] / KMH_PER_M_S + 1e-9
    moving = q.values > 0
    assert np.all(q.values[moving] >= lo[moving] * r - half) and np.all(q.values[moving] <= hi[moving] * r + half)
    assert np.all(hi[~moving] * r * KMH_PER_M_S <= doc["floor"] + doc["step"]) and np.any(~moving)


def test_a_concealed_sensor_delay_delays_the_input_speed_signal_by_its_amount():
    # 12 s from rest: the car accelerates at about 2 m/s^2, the motor by some 200 rpm per 20 ms
    layout = load_layout(MODEL)
    delay = check_instance(EffectInstance("sensor_delay", {"delay_s": 0.02}, {"channel": "input_speed_rpm"}), layout,
                           "test", "sensor_delay")
    lg = simulate_log(layout, seed=SEED, index=1, duration_s=12.0, effects=(delay,))
    trace = VehicleTrace(lg.run)
    (msg, t, values, actual), = [r for r in lg.recorded if "TransInputShaftSpeed" in r[2]]
    doc, _ = _doc(lg.answer, "TransInputShaftSpeed")
    rpm = values["TransInputShaftSpeed"]
    member = trace.run.plant.red.index(doc["member"])
    inside = []
    for extra in (0.02, 0.0):   # at the documented latency plus the delay it holds, at the latency alone it does not
        lo, hi = _window(trace, member, t - actual["latency_s"] - extra, doc["window_s"])
        inside.append(np.all((rpm >= lo * RPM_PER_RAD_S - 0.0625 - 1e-6) & (rpm <= hi * RPM_PER_RAD_S + 0.0625 + 1e-6)))
    assert inside == [True, False]


def test_a_dog_locks_only_once_its_logged_sleeve_is_past_the_kiss_point(written):
    mapped, answer = written["mapped"], written["answer"]
    locks = [e for e in answer["clutch_events"] if "slip_rad_s" in e and e["t_s"] > 0.1]
    assert locks
    for e in locks:
        q = mapped.quantities[f"clutch_position.{e['clutch']}"]
        _, msg = _doc(answer, q.signal)
        kiss = answer["truth"]["clutch_maps"][e["clutch"]]["kiss_pct"] / 100
        # the logged position a latency after the lock (the next sample), within its 0.1 % step
        k = np.searchsorted(q.time_s, e["t_s"] + msg["latency_s"])
        assert q.values[k] >= kiss - 0.0005, e
        # and the dog's slip at its lock is inside the window (30 rpm nominal, the rig's own +-0 %)
        assert abs(e["slip_rad_s"]) <= answer["truth"]["params"]["dog_window"] + 1e-6


def test_log_events_find_every_true_shift_within_their_uncertainty(written):
    layout, mapped, cmap, answer = written["layout"], written["mapped"], written["cmap"], written["answer"]
    table = gear_table(layout)
    ratios = {g.name: g.ratio for g in table.gears if g.ratio is not None}
    report = find_events(mapped.quantities, table.forward, ratios, gear_of=cmap.gears, options=cmap.events)
    shifts = answer["shifts"]
    assert len(shifts) >= 3 and {s["to"] for s in shifts} == set(table.forward), "the drive shifts up and down"
    assert report.source == "gear_actual"
    for src in ("gear_actual", "gear_selected", "shift_active", "speed_ratio"):
        assert len(report.by_source[src]) == len(shifts), src
    for s, act, sel, flag, ratio in zip(shifts, *(report.by_source[k] for k in ("gear_actual", "gear_selected",
                                                                                  "shift_active", "speed_ratio"))):
        assert (act.from_gear, act.to_gear) == (s["from"], s["to"]) == (ratio.from_gear, ratio.to_gear)
        # the gear signal leaves the old gear when its dog is out and reaches the new one when the new dog is in
        assert abs(act.time_s - s["released_s"]) <= act.uncertainty_s, s
        assert abs(act.end_s - s["engaged_s"]) <= act.end_uncertainty_s, s
        assert abs(sel.time_s - s["command_s"]) <= sel.uncertainty_s, s
        assert abs(flag.time_s - s["command_s"]) <= flag.uncertainty_s, s
        assert abs(flag.end_s - s["end_s"]) <= flag.end_uncertainty_s, s
        # the ratio leaves the old gear's band once the old dog is out; it is in the new one's by the new dog's lock
        assert ratio.time_s >= s["released_s"] - ratio.uncertainty_s, s
        assert ratio.end_s <= s["engaged_s"] + ratio.end_uncertainty_s, s


def test_the_torque_estimate_carries_the_bias_the_answer_gives(written):
    mapped, answer, trace = written["mapped"], written["answer"], written["trace"]
    q = mapped.quantities["motor_torque"]
    _, msg = _doc(answer, q.signal)
    true = trace.torque(q.time_s - msg["latency_s"])
    gain, offset = np.polyfit(true, q.values, 1)
    bias = answer["sensors"]["torque_estimate"]
    # a regression over the log's 4000 samples: 0.3 N m noise and a 0.25 N m step leave far under 1 %
    assert gain == pytest.approx(bias["gain"], rel=0.01)
    assert offset == pytest.approx(bias["offset_Nm"], rel=0.01)
    assert abs(bias["gain"] - 1) > 0.001 or abs(bias["offset_Nm"]) > 1.0, "no bias to find"


def test_the_answer_key_is_kept_apart_from_the_logs(written, tmp_path):
    out, key = written["out"], written["key"]
    assert sorted(p.name for p in out.iterdir()) == ["logs.json", "vehicle_log_001.channels.toml",
                                                     "vehicle_log_001.mf4"]
    assert not key.resolve().is_relative_to(out.resolve())
    answer = json.loads(key.read_text())["logs"]["vehicle_log_001.mf4"]
    assert answer["sensors"]["torque_estimate"]["offset_Nm"] == written["answer"]["sensors"]["torque_estimate"]["offset_Nm"]
    for p in out.iterdir():   # nothing of the key in the folder: no effect, no truth, no bias
        text = p.read_bytes()
        for word in (b"offset_Nm", b"truth", b"effects", b"clutch_maps", b"released_s"):
            assert word not in text, (p.name, word)
    with pytest.raises(TwinInputError, match="outside the log folder"):
        write_vehicle_logs(tmp_path / "logs", tmp_path / "logs" / "key.json", duration_s=10.0)
    assert not (tmp_path / "logs").exists()


def test_the_rig_refuses_what_it_cannot_represent():
    layout = load_layout(MODEL)
    for eid, options in (("shaft_compliance", {}), ("backlash", {}), ("velocity_jump", {})):
        inst = check_instance(EffectInstance(eid, {}, options), layout, "test", eid)
        with pytest.raises(TwinInputError, match=f"rig vehicle: effects.{eid}: the vehicle rig cannot represent {eid}"):
            vp.extra_of((inst,), layout)
    wheels = check_instance(EffectInstance("inertia_error", {}, {"member": layout.output}), layout, "test", "x")
    with pytest.raises(TwinInputError, match="no inertia of its own"):
        vp.extra_of((wheels,), layout)
    with pytest.raises(TwinInputError, match="has no \\[vehicle\\]"):
        vp.check_layout(load_layout("underdrive"), "underdrive")
    truck = load_layout("amt_truck")   # its first gear's synchroniser made a friction clutch: no gear the rig shifts
    first = truck.clutch(truck.gears[gear_table(truck).forward[0]][1])
    bad = replace(truck, clutches=tuple(replace(c, engagement="friction") if c == first else c for c in truck.clutches))
    with pytest.raises(TwinInputError, match="expected dogs or synchronisers"):
        vp.check_layout(bad, "amt_truck")


@pytest.mark.slow
@pytest.mark.parametrize("model", ["ev_two_speed_vehicle", "amt_truck"])
def test_a_log_of_three_minutes_has_10_to_30_shifts_each_found_from_the_gear_signal(model, tmp_path):
    index = write_vehicle_logs(tmp_path / "logs", tmp_path / "key.json", model=model, duration_s=180.0, seed=2018)
    layout = load_layout(model)
    answer = json.loads((tmp_path / "key.json").read_text())["logs"]["vehicle_log_001.mf4"]
    assert 10 <= index["shifts"] == len(answer["shifts"]) <= 30
    log = read_log(tmp_path / "logs" / "vehicle_log_001.mf4")
    cmap = read_channel_map(tmp_path / "logs" / "vehicle_log_001.channels.toml", layout)
    mapped = map_log(log, cmap)
    table = gear_table(layout)
    ratios = {g.name: g.ratio for g in table.gears if g.ratio is not None}
    report = find_events(mapped.quantities, table.forward, ratios, gear_of=cmap.gears, options=cmap.events)
    found = report.by_source["gear_actual"]
    assert len(found) == len(answer["shifts"])
    for ev, s in zip(found, answer["shifts"]):
        assert (ev.from_gear, ev.to_gear) == (s["from"], s["to"])
        assert abs(ev.time_s - s["released_s"]) <= ev.uncertainty_s and abs(ev.end_s - s["engaged_s"]) <= ev.end_uncertainty_s
        assert "timeouts" not in s, s   # every step of every shift done, none waited out


def test_a_log_without_a_shift_is_refused_in_one_line(written, tmp_path):
    # its first 3 s hold no shift (the first is later): nothing to diagnose a log by, so bad input
    # before any run, not an empty verdict (twin.diagnosis.log_diagnosis.LogDiagnosis)
    from asammdf import MDF

    from twin.diagnosis.log_diagnosis import LogDiagnosis
    from twin.io.scenario import load_scenario

    assert min(s["command_s"] for s in written["answer"]["shifts"]) > 3.0
    src = MDF(str(written["out"] / "vehicle_log_001.mf4"))
    cut = src.cut(stop=3.0)
    cut.save(tmp_path / "first3s.mf4", overwrite=True)
    cut.close()
    src.close()
    with pytest.raises(TwinInputError) as err:
        LogDiagnosis(load_scenario("ev_vehicle_log"), tmp_path / "first3s.mf4",
                     written["out"] / "vehicle_log_001.channels.toml")
    assert err.value.field == "shifts" and "expected at least one shift" in str(err.value)
    assert "\n" not in str(err.value)
