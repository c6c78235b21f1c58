"""A measurement log made ready for the diagnosis, and cut into segments: each shift with its
surroundings, and steady stretches between them.

**What is read** (:func:`read_log_data`): the log (:func:`twin.io.logs.read_log`) through its channel
map (:mod:`twin.io.channel_map`), in SI, and its shift events from every source the map has
(:func:`twin.io.log_events.find_events`). The diagnosis takes from it

- the drive torque to replay: ``drive_torque`` (measured), else ``motor_torque`` or
  ``engine_torque`` (an ECU's estimate); its samples are taken half their ``hold_s`` earlier (a held
  or delayed sample is on average half its largest age old);
- every clutch's actuator: ``clutch_position.<clutch>``, else ``clutch_pressure.<clutch>``, its
  samples too taken half their hold earlier;
- the speeds compared with the twin: one of the input side (``input_speed``, else ``motor_speed``,
  else ``engine_speed``: all the layout's input member) and every one of the output side
  (``output_speed``, the transmission's output shaft, :func:`transmission_output`, and
  ``wheel_speed``, the layout's output member; a wheel speed in m/s is turned into rad/s by the
  layout's wheel radius, the one a wheel-speed ECU is set up with).
  ``vehicle_speed`` is left out: it is the wheels at the true rolling radius, which the twin does
  not know.

**Segments** (:func:`cut_segments`). A shift segment runs from ``LEAD_S`` before the earliest start
any source gives for the shift (the flag's rising edge is the command: the torque starts to fall
there) to ``TAIL_S`` after the latest end (the flag's fall: the torque is back), cut halfway to a
neighbouring shift. Events of different sources are one shift when their starts lie within
``MATCH_S``. A steady stretch of ``STEADY_S`` lies in the middle of every gap between shift
segments (and before the first, after the last) that holds it with ``STEADY_MARGIN_S`` to spare,
where the gear signal names one gear throughout and every compared speed stays above
``MIN_SPEED_RAD_S`` (a standing vehicle shows nothing of the driveline).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from twin.errors import TwinInputError

LEAD_S = 0.3            # a shift segment starts this long before the shift's first sign ...
TAIL_S = 0.5            # ... and ends this long after its last (the driveline's shuffle after the torque's return)
MATCH_S = 1.0           # events of two sources starting within this are one shift
STEADY_S = 1.2          # a steady stretch's length
STEADY_MARGIN_S = 0.5   # ... with at least this much of its gap on each side
MIN_SPEED_RAD_S = 5.0   # every compared speed above this throughout a steady stretch
DWELL_BIN = 0.01        # the dwell of an actuator: the most held position, in bins of this share of its stroke ...
DWELL_MIN_S = 0.03      # ... held at least this long in all (a sleeve at its teeth or cone)
INPUT_SIDE = ("input_speed", "motor_speed", "engine_speed")
OUTPUT_SIDE = ("output_speed", "wheel_speed")
TORQUES = ("drive_torque", "motor_torque", "engine_torque")
TWIN_CHANNEL = {"input": "input_speed_rpm", "output": "output_speed_rpm"}


@dataclass(frozen=True, eq=False)
class Series:
    """One recorded quantity in SI: its samples, its largest age ``hold_s`` and its signal's name."""

    key: str
    time_s: np.ndarray
    values: np.ndarray
    hold_s: float
    signal: str

    def window(self, t0: float, t1: float) -> "Series":
        """The samples in [t0, t1], times from t0."""
        m = (self.time_s >= t0) & (self.time_s <= t1)
        return Series(self.key, self.time_s[m] - t0, self.values[m], self.hold_s, self.signal)


@dataclass(frozen=True, eq=False)
class Actuator:
    """A clutch's actuator signal and what the log shows of it: its stroke (the least and largest
    value) and its dwell, the position it holds longest inside the stroke (None if none is held
    ``DWELL_MIN_S``)."""

    clutch: str
    engagement: str
    capacity_Nm: float
    series: Series
    lo: float
    hi: float
    dwell: float | None


@dataclass(frozen=True, eq=False)
class LogData:
    path: str
    map_path: str
    layout: object
    torque: Series
    actuators: dict
    channels: tuple            # Series of the compared speeds, in rad/s; key = quantity
    side: dict                 # quantity -> "input" (the drive's encoder) or the member it reads
    events: object             # twin.io.log_events.EventReport
    gear_signal: Series | None
    span_s: tuple[float, float]
    notes: tuple[str, ...] = ()


@dataclass(frozen=True)
class LogSegment:
    """A stretch of the log the twin is run over: a shift with its surroundings, or a steady one."""

    index: int
    kind: str                   # "shift" or "steady"
    t0_s: float
    t1_s: float
    from_gear: str | None
    to_gear: str | None
    event_s: float | None = None          # the shift's start, +- its uncertainty (the used source's)
    event_uncertainty_s: float | None = None
    event_end_s: float | None = None
    sources: dict = field(default_factory=dict)   # source -> (start, +-, end, +-) of this shift

    @property
    def label(self) -> str:
        if self.kind == "steady":
            return f"steady {self.from_gear}"
        return f"{self.from_gear or '?'} -> {self.to_gear or '?'}"

    def to_json(self) -> dict:
        return {"index": self.index, "kind": self.kind, "label": self.label, "t0_s": self.t0_s, "t1_s": self.t1_s,
                "from_gear": self.from_gear, "to_gear": self.to_gear, "event_s": self.event_s,
                "event_uncertainty_s": self.event_uncertainty_s, "event_end_s": self.event_end_s,
                "sources": {k: list(v) for k, v in self.sources.items()}}


def _series(q) -> Series:
    return Series(q.key, np.asarray(q.time_s, dtype=float), np.asarray(q.values, dtype=float), float(q.hold_s),
                  q.signal)


def dwell_of(x: np.ndarray, t: np.ndarray, lo: float, hi: float) -> float | None:
    """The position an actuator holds longest strictly inside its stroke (module docstring)."""
    span = hi - lo
    if span <= 0 or len(x) < 3:
        return None
    inside = (x > lo + 2 * DWELL_BIN * span) & (x < hi - 2 * DWELL_BIN * span)
    dt = np.append(np.diff(t), 0.0)
    if not inside.any():
        return None
    bins = np.floor((x[inside] - lo) / (DWELL_BIN * span)).astype(int)
    held = np.bincount(bins, weights=dt[inside])
    best = int(np.argmax(held))
    if held[best] < DWELL_MIN_S:
        return None
    sel = x[inside][bins == best]
    return float(np.median(sel))


def transmission_output(layout) -> str:
    """The transmission's output shaft: the member ahead of a compliant shaft that ends at the
    layout's output (a differential ahead of its halfshafts), else the output itself."""
    return next((sh.a for sh in layout.shafts if sh.b == layout.output), layout.output)


def read_log_data(log_path, channels_path, layout) -> LogData:
    """The log through its map, with the quantities the diagnosis needs (module docstring); bad input
    raises TwinInputError naming the map and the field."""
    from twin.io.channel_map import map_log, read_channel_map
    from twin.io.log_events import find_events
    from twin.io.logs import read_log
    from twin.model.gears import gear_table

    cmap = read_channel_map(channels_path, layout)
    mapped = map_log(read_log(log_path), cmap)
    q = mapped.quantities
    where = str(channels_path)
    torque = next((q[k] for k in TORQUES if k in q), None)
    if torque is None:
        raise TwinInputError(where, "signals", f"no drive torque; expected one of {', '.join(TORQUES)} (the log's "
                             "torque is replayed as the twin's drive)")
    inp = next((k for k in INPUT_SIDE if k in q), None)
    outs = [k for k in OUTPUT_SIDE if k in q]
    if inp is None or not outs:
        raise TwinInputError(where, "signals", f"expected a speed of the input side ({', '.join(INPUT_SIDE)}) and one "
                             f"of the output side ({', '.join(OUTPUT_SIDE)}) to compare with the twin")
    notes = []
    channels, side = [], {}
    for k in [inp] + outs:
        s = _series(q[k])
        if q[k].si_unit == "m/s":   # at the tyre: the wheel-speed ECU's radius is the layout's
            if layout.vehicle is None:
                raise TwinInputError(where, f"signals.{k}.unit", "a speed in m/s needs a layout with a [vehicle] "
                                     "(its wheel radius); expected an angular speed")
            s = Series(s.key, s.time_s, s.values / layout.vehicle.wheel_radius_m, s.hold_s, s.signal)
            notes.append(f"{k}: m/s read as rad/s at the layout's wheel radius {layout.vehicle.wheel_radius_m:g} m")
        channels.append(s)
        side[k] = "input" if k == inp else transmission_output(layout) if k == "output_speed" else layout.output
    actuators = {}
    params = layout.nominal()
    for c in layout.clutches:
        key = next((f"{kind}.{c.name}" for kind in ("clutch_position", "clutch_pressure") if f"{kind}.{c.name}" in q),
                   None)
        if key is None:
            continue
        s = _series(q[key])
        lo, hi = float(np.min(s.values)), float(np.max(s.values))
        actuators[c.name] = Actuator(c.name, c.engagement, float(params[c.capacity]), s, lo, hi,
                                     dwell_of(s.values, s.time_s, lo, hi))
    missing = [c.name for c in layout.clutches if c.name not in actuators]
    if missing:
        raise TwinInputError(where, "signals", f"no actuator signal for clutch(es) {', '.join(missing)}; expected "
                             "clutch_position.<clutch> or clutch_pressure.<clutch> for every clutch of layout "
                             f"{layout.name} (the twin's capacities follow them)")
    table = gear_table(layout)
    ratios = {g.name: g.ratio for g in table.gears if g.ratio is not None}
    events = find_events(q, table.forward, ratios, gear_of=cmap.gears, options=cmap.events)
    gear_key = next((k for k in ("gear_actual", "gear_selected") if k in q), None)
    spans = [(float(s.time_s[0]), float(s.time_s[-1])) for s in channels + [_series(torque)]]
    span = (max(a for a, _ in spans), min(b for _, b in spans))
    return LogData(str(log_path), where, layout, _series(torque), actuators, tuple(channels), side, events,
                   _series(q[gear_key]) if gear_key else None, span, tuple(notes))


def _shift_groups(events) -> list[dict]:
    """The shifts of the used source, each with the events of every source that start within MATCH_S."""
    groups = []
    for e in events.events:
        g = {"event": e, "sources": {}}
        for src, evs in events.by_source.items():
            near = [x for x in evs if abs(x.time_s - e.time_s) <= MATCH_S]
            if near:
                x = min(near, key=lambda x: abs(x.time_s - e.time_s))
                g["sources"][src] = (x.time_s, x.uncertainty_s, x.end_s, x.end_uncertainty_s)
        groups.append(g)
    return groups


def _gear_named(data: LogData, t0: float, t1: float) -> str | None:
    """The one gear the gear signal names throughout [t0, t1] (None if it changes or names none)."""
    g = data.gear_signal
    if g is None:
        return None
    m = (g.time_s >= t0 - g.hold_s) & (g.time_s <= t1)
    vals = set(np.unique(g.values[m]).tolist())
    gear_of = data.events.gear_of
    if len(vals) != 1 or next(iter(vals)) not in gear_of:
        return None
    return gear_of[next(iter(vals))]


def _moving(data: LogData, t0: float, t1: float) -> bool:
    for s in data.channels:
        m = (s.time_s >= t0) & (s.time_s <= t1)
        if not m.any() or float(np.min(s.values[m])) < MIN_SPEED_RAD_S:
            return False
    return True


def cut_segments(data: LogData, *, steady: bool = True) -> list[LogSegment]:
    """The log's shift segments and steady stretches, in time order (module docstring)."""
    lo, hi = data.span_s
    shifts = []
    for g in _shift_groups(data.events):
        e = g["event"]
        starts = [v[0] for v in g["sources"].values()]
        ends = [v[2] if v[2] is not None else v[0] for v in g["sources"].values()]
        shifts.append([min(starts) - LEAD_S, max(ends) + TAIL_S, e, g["sources"]])
    shifts.sort(key=lambda s: s[0])
    for a, b in zip(shifts[:-1], shifts[1:]):   # neighbours share the time between them
        if a[1] > b[0]:
            mid = 0.5 * (a[1] + b[0])
            a[1], b[0] = mid, mid
    out = []
    for t0, t1, e, src in shifts:
        t0, t1 = max(t0, lo), min(t1, hi)
        if t1 - t0 < LEAD_S + TAIL_S:
            continue
        out.append(LogSegment(0, "shift", t0, t1, e.from_gear, e.to_gear, e.time_s, e.uncertainty_s, e.end_s, src))
    if steady:
        bounds = [lo] + [x for s in out for x in (s.t0_s, s.t1_s)] + [hi]
        for a, b in zip(bounds[::2], bounds[1::2]):
            if b - a < STEADY_S + 2 * STEADY_MARGIN_S:
                continue
            t0 = 0.5 * (a + b) - 0.5 * STEADY_S
            t1 = t0 + STEADY_S
            gear = _gear_named(data, t0, t1)
            if gear is not None and _moving(data, t0, t1):
                out.append(LogSegment(0, "steady", t0, t1, gear, gear))
    out.sort(key=lambda s: s.t0_s)
    return [LogSegment(i, s.kind, s.t0_s, s.t1_s, s.from_gear, s.to_gear, s.event_s, s.event_uncertainty_s,
                       s.event_end_s, s.sources) for i, s in enumerate(out)]


@dataclass(frozen=True, eq=False)
class SegmentData:
    """What a run over one segment needs, times from the segment's start: picklable for the workers."""

    segment: LogSegment
    duration_s: float
    torque_t: np.ndarray          # the replayed torque's sample times (half its hold earlier)
    torque: np.ndarray            # N m, as logged
    actuators: dict               # clutch -> (times, values, lo, hi, dwell, engagement, capacity)
    channels: tuple               # (quantity, side, times, values rad/s, hold_s)
    start_speed_rad_s: float      # the input member's speed at the start (its sensor's reading)

    def n_samples(self) -> int:
        return sum(len(c[2]) for c in self.channels)


COMPARE_AFTER_S = 0.05   # compared samples start this long plus their hold after the segment's start


def segment_data(data: LogData, seg: LogSegment) -> SegmentData:
    t0, t1 = seg.t0_s, seg.t1_s
    pad = 0.2
    tq = data.torque.window(t0 - pad, t1 + pad)
    acts = {}
    for c, a in data.actuators.items():
        s = a.series.window(t0 - pad, t1 + pad)
        acts[c] = (s.time_s - pad - 0.5 * s.hold_s, s.values, a.lo, a.hi, a.dwell, a.engagement, a.capacity_Nm)
    chans = []
    start = math.nan
    for s in data.channels:
        w = s.window(t0, t1)
        # a held signal repeats its last message: only each fresh value is compared
        fresh = np.concatenate([[True], np.diff(w.values) != 0]) if len(w.values) else np.zeros(0, dtype=bool)
        keep = (w.time_s >= COMPARE_AFTER_S + s.hold_s) & fresh
        chans.append((s.key, data.side[s.key], w.time_s[keep], w.values[keep], s.hold_s))
        if data.side[s.key] == "input":
            start = float(np.interp(t0 + 0.5 * s.hold_s, s.time_s, s.values))
    return SegmentData(seg, t1 - t0, tq.time_s - pad - 0.5 * data.torque.hold_s, tq.values, acts, tuple(chans), start)
