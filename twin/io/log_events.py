"""Shift events found from a log's data: pure functions on arrays.

Three sources, each giving events with a time, its uncertainty, the gear before and after:

- a gear signal (``gear_actual`` or ``gear_selected``, :func:`gear_signal_events`): a change of
  value. The change lies between the last sample of the old value and the first of the new; the
  time is their midpoint, its uncertainty half their interval plus the signal's hold (a bus signal
  held between updates may have changed up to a hold before the sample shows it). Values the gear
  map does not name (a neutral or 'shift in progress' code) are passed over: the event then runs
  from leaving the old gear's value (``time_s``) to reaching the new one (``end_s``). So is a value
  the map names as a gear that is not a forward gear (its ``neutral``) for up to
  ``NEUTRAL_IN_SHIFT_S``: the shift's own neutral (the old gear released, the new not yet engaged);
  held longer, it is a stop in neutral, and the changes into and out of it are events of their own;
- the shift-in-progress flag (:func:`flag_events`): a rising edge (``time_s``) and the falling
  edge after it (``end_s``), each timed as a gear signal's change;
- with neither, the speed ratio input / output (:func:`ratio_segments`, :func:`ratio_events`): the
  stretches where the ratio stays within ``rtol`` of one of the layout's gear ratios for at least
  ``min_segment_s`` (runs of a band joined across shorter gaps that touch no other band). An event
  runs from the ratio leaving the old gear's band (``time_s``: the ratio starts to change, the
  start of the inertia phase) to its entering the new one's (``end_s``: the on-coming clutch's
  slip is within the band; its lock follows when the slip reaches zero). The ratio is taken on the
  time base of the slower of the two speeds, the faster one interpolated to it, each speed's times
  taken half its hold earlier (a held sample is on average half a hold old); each time's
  uncertainty is half the base's interval there, plus half the faster speed's interval (the
  interpolation), plus half the larger hold. Samples where either speed is below
  ``min_speed_rad_s`` (a wheel speed sensor reads 0 at low speed) carry no ratio.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

NEUTRAL_IN_SHIFT_S = 2.0     # a neutral held this long or less between two gears is the shift's own (a choice: the
                             # vehicle rig's dogs are out 0.11 to 0.35 s, release to engagement, in the car and the
                             # truck; a slow synchroniser takes a second or so; a driver's stop in neutral, longer)
RATIO_RTOL_MAX = 0.03        # the default band: 3 % of the ratio, or less where the gears lie closer
BAND_SHARE = 0.5             # ... at most this share of the closest two gears' relative gap
MIN_SEGMENT_S = 0.1          # a gear held for less than this is not a gear (a ratio passing through)
MIN_SPEED_RAD_S = 1.0        # below this a speed carries no ratio (about 10 rpm)
FLAG_THRESHOLD = 0.5         # a flag at or above this is set


@dataclass(frozen=True)
class ShiftEvent:
    """A shift found in the data: ``time_s`` +- ``uncertainty_s`` (the start), ``end_s`` +-
    ``end_uncertainty_s`` where the source shows an end, the gears before and after (None where
    the source does not tell), the gear signal's values, and the source used."""

    time_s: float
    uncertainty_s: float
    from_gear: str | None
    to_gear: str | None
    source: str
    end_s: float | None = None
    end_uncertainty_s: float | None = None
    from_value: float | None = None
    to_value: float | None = None

    def to_json(self) -> dict:
        return {k: getattr(self, k) for k in ("time_s", "uncertainty_s", "end_s", "end_uncertainty_s", "from_gear",
                                              "to_gear", "from_value", "to_value", "source")}


@dataclass(frozen=True)
class Segment:
    """A stretch of the ratio's time base in one gear's band: samples i0..i1 inclusive."""

    gear: str
    i0: int
    i1: int
    start_s: float
    end_s: float


def _edge(t: np.ndarray, i: int, extra: float) -> tuple[float, float]:
    """A change between samples i and i + 1: their midpoint, half their interval plus ``extra``."""
    return float(0.5 * (t[i] + t[i + 1])), float(0.5 * (t[i + 1] - t[i]) + extra)


def _runs(values: np.ndarray) -> list[tuple[int, int, float]]:
    """Runs of equal values: (first index, last index, value)."""
    if len(values) == 0:
        return []
    cut = np.flatnonzero(np.diff(values) != 0) + 1
    starts = np.concatenate(([0], cut))
    ends = np.concatenate((cut - 1, [len(values) - 1]))
    return [(int(a), int(b), float(values[a])) for a, b in zip(starts, ends)]


def _check_time(time_s: np.ndarray, values: np.ndarray, what: str) -> None:
    if time_s.shape != values.shape or time_s.ndim != 1:
        raise ValueError(f"{what}: time and values must be 1-D of one length")
    if len(time_s) > 1 and not np.all(np.diff(time_s) > 0):
        raise ValueError(f"{what}: time must increase strictly")


def gear_signal_events(time_s, values, gear_of: Mapping[float, str], *, hold_s: float = 0.0,
                       source: str = "gear_actual", through: Sequence[str] = ()) -> tuple[ShiftEvent, ...]:
    """The shifts a gear signal shows: every change from one named gear to another (see the module
    docstring). ``gear_of`` maps a signal value to a gear name; ``through``: gears (a neutral) held
    for up to NEUTRAL_IN_SHIFT_S between two others are passed over as the shift's own."""
    t, v = np.asarray(time_s, dtype=np.float64), np.asarray(values, dtype=np.float64)
    _check_time(t, v, source)
    events = []
    prev = None   # the last run of a named gear
    for a, b, value in _runs(v):
        gear = gear_of.get(value)
        if gear is None:
            continue
        if gear in through and prev is not None and b + 1 < len(t) and t[b + 1] - t[a] <= NEUTRAL_IN_SHIFT_S:
            continue   # left before the log ends, within a shift's neutral: the shift's own
        if prev is not None and gear != gear_of[prev[2]]:
            t0, u0 = _edge(t, prev[1], hold_s)
            end = _edge(t, a - 1, hold_s) if a > prev[1] + 1 else (None, None)
            events.append(ShiftEvent(t0, u0, gear_of[prev[2]], gear, source, end[0], end[1], prev[2], value))
        prev = (a, b, value)
    return tuple(events)


def unnamed_values(time_s, values, gear_of: Mapping[float, str]) -> dict[float, float]:
    """The values a gear signal takes that ``gear_of`` does not name, each with the time it holds
    them (the intervals after its samples): a wrong gear map shows here."""
    t, v = np.asarray(time_s, dtype=np.float64), np.asarray(values, dtype=np.float64)
    if len(t) < 2:
        return {}
    dt = np.append(np.diff(t), np.median(np.diff(t)))
    out: dict[float, float] = {}
    for value in np.unique(v):
        if float(value) not in gear_of:
            out[float(value)] = float(dt[v == value].sum())
    return out


def _gear_at(segments: Sequence[Segment], t: float, *, before: bool) -> str | None:
    """``before``: the gear of the last segment begun by ``t`` (the gear a shift starts from; the
    ratio holds it through the torque phase); else the gear of the first segment not over by ``t``."""
    if before:
        prior = [s for s in segments if s.start_s <= t]
        return prior[-1].gear if prior else None
    later = [s for s in segments if s.end_s >= t]
    return later[0].gear if later else None


def flag_events(time_s, values, *, hold_s: float = 0.0, threshold: float = FLAG_THRESHOLD,
                segments: Sequence[Segment] = ()) -> tuple[ShiftEvent, ...]:
    """The shifts a shift-in-progress flag shows: each rising edge, with the falling edge after it.
    The gears come from ``segments`` (the speed ratio's, :func:`ratio_segments`) where given: the
    gear before the rising edge and the one after the falling edge (None without one). A flag
    already set at the log's start has no rising edge in it and gives no event."""
    t, v = np.asarray(time_s, dtype=np.float64), np.asarray(values, dtype=np.float64)
    _check_time(t, v, "shift_active")
    on = v >= threshold
    rises = np.flatnonzero(~on[:-1] & on[1:])
    falls = np.flatnonzero(on[:-1] & ~on[1:])
    events = []
    for r in rises:
        t0, u0 = _edge(t, int(r), hold_s)
        after = falls[falls > r]
        t1, u1 = _edge(t, int(after[0]), hold_s) if after.size else (None, None)
        to = _gear_at(segments, t1, before=False) if t1 is not None else None
        events.append(ShiftEvent(t0, u0, _gear_at(segments, t0, before=True), to, "shift_active", t1, u1))
    return tuple(events)


def default_rtol(ratios: Mapping[str, float]) -> float:
    """The ratio band: :data:`RATIO_RTOL_MAX`, or :data:`BAND_SHARE` of the largest band that keeps
    the two closest gears' bands apart, whichever is smaller."""
    return min(RATIO_RTOL_MAX, BAND_SHARE * max_rtol(ratios))


def max_rtol(ratios: Mapping[str, float]) -> float:
    """The largest relative band with no two gears' bands touching: |r/r_g - 1| <= rtol for two
    ratios of one sign r_a > r_b needs rtol < (r_a - r_b) / (r_a + r_b)."""
    best = math.inf
    values = sorted(ratios.values())
    for a, b in zip(values, values[1:]):
        if a * b > 0:
            best = min(best, abs(b - a) / (abs(a) + abs(b)))
    return best if math.isfinite(best) else 0.5


def distinct_ratios(ratios: Mapping[str, float]) -> dict[str, float]:
    """The first gear of each ratio (gears of one ratio cannot be told apart by speeds)."""
    out: dict[str, float] = {}
    for name, r in ratios.items():
        if not any(math.isclose(r, q, rel_tol=1e-9) for q in out.values()):
            out[name] = r
    return out


@dataclass(frozen=True)
class RatioTrace:
    """The speed ratio on its time base, the gear segments in it, and the timing uncertainty the
    interpolation and the hold add to every edge."""

    time_s: np.ndarray
    ratio: np.ndarray          # NaN where a speed is below the floor or out of the other's span
    segments: tuple[Segment, ...]
    extra_s: float
    rtol: float


def ratio_segments(t_in, w_in, t_out, w_out, ratios: Mapping[str, float], *, rtol: float | None = None,
                   min_speed_rad_s: float = MIN_SPEED_RAD_S, min_segment_s: float = MIN_SEGMENT_S,
                   hold_in_s: float = 0.0, hold_out_s: float = 0.0) -> RatioTrace:
    """The speed ratio input / output and the stretches of it in a gear's band (module docstring).
    ``ratios`` maps gear names to ratios (input over output speed); ``hold_in_s``, ``hold_out_s``:
    how long each speed is held between updates."""
    t_in, w_in = np.asarray(t_in, dtype=np.float64), np.asarray(w_in, dtype=np.float64)
    t_out, w_out = np.asarray(t_out, dtype=np.float64), np.asarray(w_out, dtype=np.float64)
    _check_time(t_in, w_in, "input speed")
    _check_time(t_out, w_out, "output speed")
    ratios = distinct_ratios(ratios)
    if not ratios:
        raise ValueError("no gear ratios to find")
    if rtol is None:
        rtol = default_rtol(ratios)
    if not 0 < rtol < max_rtol(ratios):
        raise ValueError(f"rtol {rtol:g}: expected 0 < rtol < {max_rtol(ratios):.4g}, where the two closest gears' "
                         "bands would touch")
    same = t_in.shape == t_out.shape and np.array_equal(t_in, t_out) and hold_in_s == hold_out_s
    t_in, t_out = t_in - 0.5 * hold_in_s, t_out - 0.5 * hold_out_s   # a held sample is half a hold old
    d_in = np.median(np.diff(t_in)) if len(t_in) > 1 else math.inf
    d_out = np.median(np.diff(t_out)) if len(t_out) > 1 else math.inf
    if same or d_out >= d_in:      # the output (or one shared base) is the slower: the base
        base, w_o = t_out, w_out
        w_i = w_in if same else np.interp(t_out, t_in, w_in)
        inside = (t_out >= t_in[0]) & (t_out <= t_in[-1])
        extra = 0.0 if same else 0.5 * d_in
    else:
        base, w_i = t_in, w_in
        w_o = np.interp(t_in, t_out, w_out)
        inside = (t_in >= t_out[0]) & (t_in <= t_out[-1])
        extra = 0.5 * d_out
    valid = inside & (np.abs(w_i) >= min_speed_rad_s) & (np.abs(w_o) >= min_speed_rad_s)
    ratio = np.full(base.shape, np.nan)
    ratio[valid] = w_i[valid] / w_o[valid]
    names = list(ratios)
    band = np.full(base.shape, -1)
    with np.errstate(invalid="ignore"):
        for k, r in enumerate(ratios[n] for n in names):
            band[np.abs(ratio / r - 1.0) <= rtol] = k
    return RatioTrace(base, ratio, _segments(base, band, names, min_segment_s),
                      extra + 0.5 * max(hold_in_s, hold_out_s), rtol)


def _segments(base: np.ndarray, band: np.ndarray, names: list[str], min_segment_s: float) -> tuple[Segment, ...]:
    """A gear's stretches: runs of its band joined across gaps shorter than ``min_segment_s`` that
    touch no other band (noise, ringing seen through held samples); kept if they last
    ``min_segment_s``; then joined again where only dropped stretches lay between."""
    joined: list[Segment] = []
    for a, b, k in _runs(band):
        if k < 0:
            continue
        gear = names[int(k)]
        last = joined[-1] if joined else None
        if last is not None and last.gear == gear and base[a] - base[last.i1] < min_segment_s \
                and not np.any(band[last.i1 + 1:a] >= 0):
            joined[-1] = Segment(gear, last.i0, b, last.start_s, float(base[b]))
        else:
            joined.append(Segment(gear, a, b, float(base[a]), float(base[b])))
    kept: list[Segment] = []
    for s in joined:
        if s.end_s - s.start_s < min_segment_s:
            continue
        if kept and kept[-1].gear == s.gear:   # the same gear again after a dropped blip: one stretch
            kept[-1] = Segment(s.gear, kept[-1].i0, s.i1, kept[-1].start_s, s.end_s)
        else:
            kept.append(s)
    return tuple(kept)


def ratio_events(trace: RatioTrace) -> tuple[ShiftEvent, ...]:
    """The shifts between consecutive gear segments of a :class:`RatioTrace`: from leaving the old
    gear's band to entering the new one's."""
    t, events = trace.time_s, []
    for a, b in zip(trace.segments, trace.segments[1:]):
        t0, u0 = _edge(t, a.i1, trace.extra_s)
        t1, u1 = _edge(t, b.i0 - 1, trace.extra_s)
        events.append(ShiftEvent(t0, u0, a.gear, b.gear, "speed_ratio", t1, u1))
    return tuple(events)


# ---------------------------------------------------------------------------------------------
# every source of a mapped log

SOURCES = ("gear_actual", "gear_selected", "shift_active", "speed_ratio")


@dataclass(frozen=True)
class EventReport:
    """The shifts a log shows: ``events`` from ``source``, the first of :data:`SOURCES` the log
    has; ``by_source`` those of every source it has, to compare. ``unnamed`` holds, per gear
    signal, the values the gear map does not name, with the time spent at each."""

    source: str | None
    events: tuple[ShiftEvent, ...]
    by_source: Mapping[str, tuple[ShiftEvent, ...]]
    gear_of: Mapping[float, str]
    ratios: Mapping[str, float]
    rtol: float | None
    unnamed: Mapping[str, Mapping[float, float]]
    notes: tuple[str, ...] = ()

    def to_json(self) -> dict:
        return {"source": self.source, "events": [e.to_json() for e in self.events],
                "by_source": {k: [e.to_json() for e in v] for k, v in self.by_source.items()},
                "gear_map": {f"{k:g}": g for k, g in self.gear_of.items()}, "ratios": dict(self.ratios),
                "ratio_rtol": self.rtol,
                "unnamed_values": {k: {f"{v:g}": d for v, d in m.items()} for k, m in self.unnamed.items()},
                "notes": list(self.notes)}


def find_events(quantities: Mapping[str, object], forward: Sequence[str], ratios: Mapping[str, float], *,
                gear_of: Mapping[float, str] | None = None, options: Mapping[str, float] | None = None) -> EventReport:
    """Shift events from every source ``quantities`` holds (objects with ``time_s``, ``values`` in
    SI and ``hold_s``, by quantity name). ``forward``: the layout's forward gears, highest ratio
    first (the default gear map: value 1 is the first); ``ratios``: every gear's ratio."""
    options = dict(options or {})
    gear_of = dict(gear_of) if gear_of is not None else {float(k + 1): g for k, g in enumerate(forward)}
    by_source: dict[str, tuple[ShiftEvent, ...]] = {}
    unnamed: dict[str, dict[float, float]] = {}
    notes: list[str] = []
    trace = None
    w_in = quantities.get("input_speed")
    if w_in is None and "motor_speed" in quantities:
        w_in = quantities["motor_speed"]
        notes.append("speed ratio: motor_speed taken as the input speed (no input_speed in the map)")
    w_out = quantities.get("output_speed")
    rtol = options.get("ratio_rtol")
    if w_in is not None and w_out is not None:
        trace = ratio_segments(w_in.time_s, w_in.values, w_out.time_s, w_out.values, ratios, rtol=rtol,
                               min_speed_rad_s=options.get("min_speed_rad_s", MIN_SPEED_RAD_S),
                               min_segment_s=options.get("min_segment_s", MIN_SEGMENT_S),
                               hold_in_s=w_in.hold_s, hold_out_s=w_out.hold_s)
        rtol = trace.rtol
    for key in ("gear_actual", "gear_selected"):
        q = quantities.get(key)
        if q is not None:
            by_source[key] = gear_signal_events(q.time_s, q.values, gear_of, hold_s=q.hold_s, source=key,
                                                through=sorted(set(gear_of.values()) - set(forward)))
            unnamed[key] = unnamed_values(q.time_s, q.values, gear_of)
    flag = quantities.get("shift_active")
    if flag is not None:
        by_source["shift_active"] = flag_events(flag.time_s, flag.values, hold_s=flag.hold_s,
                                                segments=trace.segments if trace is not None else ())
        if len(flag.values) and flag.values[0] >= FLAG_THRESHOLD:
            notes.append("shift_active is set at the log's start: that shift has no rising edge in the log")
    if trace is not None:
        by_source["speed_ratio"] = ratio_events(trace)
    source = next((s for s in SOURCES if s in by_source), None)
    return EventReport(source, by_source.get(source, ()), by_source, gear_of, dict(distinct_ratios(ratios)), rtol,
                       unnamed, tuple(notes))
