"""Shift-quality metrics of every shift of a run, from the run's own arrays (docs/scenarios.md,
"Shift quality").

Per shift, on the layout's output member:

* shift time: from the command to the last on-coming lock (None if one never locks, or none is to
  close); a lock that breaks away and closes again counts where it closed for good, and one that
  breaks away and is still slipping when the next command comes never locked (``breakaways``
  says how often the on-coming locks broke away);
* peak and RMS angular acceleration and jerk, and the vibration dose value of the angular
  acceleration, VDV = (integral a^4 dt)^(1/4) (the ISO 2631-1:1997 formula, applied unweighted
  to the output member's angular acceleration), over the shift window;
* each clutch's slip energy over the window, integral |clutch torque x slip speed| dt;
* the torque hole of the output torque T = J a + tau_load (J the output coordinate's diagonal
  entry of the reduced mass matrix, tau_load the load's braking torque): its depth below the mean
  over the REFERENCE_S before the shift's tip-out and the time it stays below HOLE_FRACTION of that
  mean, from the tip-out to the window's end. The tip-out is the command, or earlier where the
  shift's drive torque falls before it: a torque intervention starting before the command, or the
  open-loop drive profile falling through its points up to the command (an EV's or an AMT's torque
  ramp-down before the shift);
* the output speed's overshoot beyond its final value (the speed at the end of the stretch in the
  new gear: the next command or the end of the run), in rpm and as a fraction of the speed change.

The window runs from the command's step to SETTLE_S after the last on-coming lock closed, cut short
by the next shift command and by the end of the run; with a lock that never closes it runs to one
of those. It starts at the command even where the shift's jump starts later (the off-going clutch
ramped open first: ``ShiftRecord.k_switch``), so that a shift's metrics are always from its command. Step k's acceleration is (v[k+1] - v[k]) / h, the acceleration of the step taken from
sample k; the jerk between steps k-1 and k is their difference over h, so the window's jerk
includes the change the command itself makes. No filter is applied: at a lock the peak jerk is
set by how fast the lock closes (the lock time constant of the numerics).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from twin.sim.spec import RunResult
from twin.units import rpm_from_rad_s

SETTLE_S = 0.2          # the window runs this long past the last on-coming lock
HOLE_FRACTION = 0.9     # the torque hole lasts while the torque is below this fraction of its reference
REFERENCE_S = 0.01      # the reference torque is the mean over this span before the command
MIN_SPEED_CHANGE_RAD_S = 1e-6   # below it the overshoot has no fraction


# ----- metrics on plain arrays ---------------------------------------------------------------------
def acceleration(speed: np.ndarray, h: float) -> np.ndarray:
    """(N,) acceleration of each step from (N+1,) speed samples h apart."""
    return np.diff(np.asarray(speed, dtype=float)) / h


def jerk(accel: np.ndarray, h: float) -> np.ndarray:
    """(N-1,) change of the per-step acceleration over each step boundary, over h."""
    return np.diff(np.asarray(accel, dtype=float)) / h


def rms(x: np.ndarray) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x * x))) if x.size else 0.0


def peak(x: np.ndarray) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.abs(x).max()) if x.size else 0.0


def vdv(accel: np.ndarray, h: float) -> float:
    """Vibration dose value (integral a^4 dt)^(1/4) of per-step accelerations (each held over its
    step of h): the fourth-power vibration dose of ISO 2631-1:1997, without its frequency weighting."""
    a = np.asarray(accel, dtype=float)
    return float((np.sum(a ** 4) * h) ** 0.25)


def torque_hole(torque: np.ndarray, h: float, reference: float, fraction: float = HOLE_FRACTION) -> tuple[float, float | None]:
    """(depth, duration) of a dip of per-step ``torque`` below ``reference``: depth the largest drop
    below it (0 if none; measured towards zero for a negative reference), duration the time
    it spends below ``fraction`` of it (None for a zero reference)."""
    tq = np.asarray(torque, dtype=float)
    if not tq.size:
        return 0.0, 0.0
    s = 1.0 if reference >= 0 else -1.0
    depth = max(0.0, float(np.max(s * (reference - tq))))
    if reference == 0.0:
        return depth, None
    return depth, float(np.count_nonzero(s * tq < fraction * abs(reference)) * h)


def overshoot(speed: np.ndarray, before: float, final: float) -> tuple[float, float | None]:
    """(overshoot, fraction): the largest excursion of ``speed`` beyond ``final`` in the direction of
    the change from ``before`` (either way if there is none), and its ratio to that change."""
    w = np.asarray(speed, dtype=float)
    change = final - before
    if abs(change) < MIN_SPEED_CHANGE_RAD_S:
        return (float(np.abs(w - final).max()) if w.size else 0.0), None
    ex = float(np.max(np.sign(change) * (w - final))) if w.size else 0.0
    ex = max(0.0, ex)
    return ex, ex / abs(change)


# ----- per shift of a run ---------------------------------------------------------------------------
@dataclass(frozen=True)
class ShiftQuality:
    t_s: float
    from_gear: str
    to_gear: str
    output: str
    window_s: tuple[float, float]
    window_truncated: bool
    shift_time_s: float | None
    breakaways: int                         # times an on-coming lock broke away before the next command
    peak_accel_rad_s2: float
    rms_accel_rad_s2: float
    peak_jerk_rad_s3: float
    rms_jerk_rad_s3: float
    vdv: float                              # rad s^-1.75
    slip_energy_J: dict[str, float]
    torque_from_s: float                    # the tip-out: where the torque hole is measured from
    torque_before_Nm: float
    torque_min_Nm: float
    hole_depth_Nm: float
    hole_duration_s: float | None
    speed_before_rpm: float
    speed_final_rpm: float
    speed_final_t_s: float
    overshoot_rpm: float
    overshoot_fraction: float | None

    def to_json(self) -> dict:
        return {
            "t_s": self.t_s, "from": self.from_gear, "to": self.to_gear, "output": self.output,
            "window_s": list(self.window_s), "settle_s": SETTLE_S, "window_truncated": self.window_truncated,
            "shift_time_s": self.shift_time_s, "breakaways": self.breakaways,
            "peak_accel_rad_s2": self.peak_accel_rad_s2, "rms_accel_rad_s2": self.rms_accel_rad_s2,
            "peak_jerk_rad_s3": self.peak_jerk_rad_s3, "rms_jerk_rad_s3": self.rms_jerk_rad_s3,
            "vdv_rad_s-1.75": self.vdv,
            "slip_energy_J": self.slip_energy_J,
            "torque_hole": {"from_s": self.torque_from_s, "torque_before_Nm": self.torque_before_Nm, "torque_min_Nm": self.torque_min_Nm,
                            "depth_Nm": self.hole_depth_Nm,
                            "depth_fraction": (self.hole_depth_Nm / abs(self.torque_before_Nm)
                                               if self.torque_before_Nm != 0 else None),
                            "threshold_fraction": HOLE_FRACTION, "duration_s": self.hole_duration_s},
            "speed_overshoot": {"speed_before_rpm": self.speed_before_rpm, "speed_final_rpm": self.speed_final_rpm,
                                "final_t_s": self.speed_final_t_s, "overshoot_rpm": self.overshoot_rpm,
                                "fraction_of_change": self.overshoot_fraction},
        }


def command_step(result: RunResult, i: int) -> int:
    """The step at which shift ``i`` was commanded (the first step at or after its time, as the run
    takes it)."""
    return int(math.ceil(result.shifts[i].t_s / result.h - 1e-9))


def final_locks(result: RunResult, i: int) -> tuple[dict[str, int], int]:
    """({on-coming clutch: the step its lock closed for good before the next command}, how many
    times the on-coming locks broke away meanwhile). A clutch that broke away after its last lock,
    or never locked, is left out."""
    h, rec = result.h, result.shifts[i]
    t_next = result.shifts[i + 1].t_s if i + 1 < len(result.shifts) else math.inf
    final, breaks = {}, 0
    for c in rec.oncoming:
        eng = next((e for e in result.clutch_events.get(c, ()) if e["command_s"] == rec.t_s), None)
        if eng is None:      # no engagement reported: the shift's own first lock
            if c in rec.k_locked:
                final[c] = rec.k_locked[c]
            continue
        locks = [t for t in eng["lock_times_s"] if t < t_next]
        away = [t for t in eng["breakaway_s"] if t < t_next]
        breaks += len(away)
        if locks and (not away or max(locks) > max(away)):
            final[c] = int(round(max(locks) / h))
    return final, breaks


def tipout_step(result: RunResult, i: int) -> int:
    """The step at which shift ``i``'s drive torque starts to fall (the module's docstring):
    the command, or the start of a torque intervention before it, or the first of the open-loop
    drive profile's points through which its magnitude falls up to the command; never before the
    previous shift's command."""
    spec, rec, h = result.spec, result.shifts[i], result.h
    start = rec.t_s
    cmd = next((s for s in spec.shifts if s.t_s == rec.t_s), None)
    if cmd is not None and cmd.intervention is not None:
        start = min(start, rec.t_s + cmd.intervention.start_s)
    prof = spec.drive_profile if spec.drive_torque is None else None
    if prof is not None:
        level, t_fall = abs(float(prof.at(np.array([rec.t_s]))[0])), rec.t_s
        for tp, tq in sorted(((float(tp), abs(float(tq))) for tp, tq in zip(prof.t_s, prof.torque_Nm)
                              if tp < rec.t_s), reverse=True):
            if tq <= level * (1 + 1e-9) + 1e-12:
                break
            level, t_fall = tq, tp
        start = min(start, t_fall)
    prev = command_step(result, i - 1) if i > 0 else 0
    return max(prev, min(command_step(result, i), int(math.ceil(start / h - 1e-9))))


def shift_window(result: RunResult, i: int, settle_s: float = SETTLE_S) -> tuple[int, int, int, bool]:
    """Steps (command, window end, end of the stretch in the new gear) of shift ``i``, and whether
    the window was cut short (by the next command, the end of the run or a lock that never closed)."""
    rec = result.shifts[i]
    n_steps = len(result.motor_torque)
    k0 = command_step(result, i)
    stretch_end = command_step(result, i + 1) if i + 1 < len(result.shifts) else n_steps
    settle = int(round(settle_s / result.h))
    final, _ = final_locks(result, i)
    if len(final) < len(rec.oncoming):
        return k0, stretch_end, stretch_end, True
    start = max(final.values(), default=k0)
    return k0, min(start + settle, stretch_end), stretch_end, start + settle > stretch_end


def output_torque(result: RunResult, accel: np.ndarray) -> np.ndarray:
    """(N,) torque the train delivers to the output: the output coordinate's inertia times its
    acceleration plus the load's braking torque (``load_torque`` is the load's torque on the
    output, negative when it brakes) and, with a vehicle, its road load's (so is
    ``road_load_torque``); the vehicle's m r^2 is part of the output's inertia."""
    j = result.reduced.index(result.reduced.layout.output)
    road = 0.0 if result.road_load_torque is None else result.road_load_torque
    return result.reduced.M[j, j] * accel - result.load_torque - road


def slip_energies(result: RunResult, k0: int, k1: int) -> dict[str, float]:
    """Each clutch's integral |torque x slip speed| dt over steps k0 .. k1-1 (slip speed at mid-step)."""
    out = {}
    for c, tq in result.clutch_torque.items():
        s = result.qvel[k0:k1 + 1] @ result.reduced.clutch_row(c)
        out[c] = float(np.sum(np.abs(tq[k0:k1] * (s[:-1] + s[1:]) / 2)) * result.h)
    return out


def shift_quality(result: RunResult, i: int, settle_s: float = SETTLE_S) -> ShiftQuality:
    rec, h = result.shifts[i], result.h
    out = result.reduced.layout.output
    w = result.qvel[:, result.reduced.index(out)]
    k0, k1, k_end, truncated = shift_window(result, i, settle_s)
    a = acceleration(w, h)
    tq = output_torque(result, a)
    jk = jerk(a[max(k0 - 1, 0):k1], h)
    prev = command_step(result, i - 1) if i > 0 else 0
    k_tip = tipout_step(result, i)
    ref_span = tq[max(prev, k_tip - int(round(REFERENCE_S / h))):k_tip]
    ref = float(ref_span.mean()) if ref_span.size else float(tq[k_tip])
    depth, duration = torque_hole(tq[k_tip:k1], h, ref)
    before, final = float(w[k0]), float(w[k_end])
    ov, frac = overshoot(w[k0:k_end + 1], before, final)
    closed, breaks = final_locks(result, i)
    locked = len(closed) == len(rec.oncoming)
    shift_time = (max(closed.values()) - k0) * h if rec.oncoming and locked else None
    return ShiftQuality(
        t_s=rec.t_s, from_gear=rec.from_gear, to_gear=rec.to_gear, output=out,
        window_s=(k0 * h, k1 * h), window_truncated=truncated, shift_time_s=shift_time, breakaways=breaks,
        peak_accel_rad_s2=peak(a[k0:k1]), rms_accel_rad_s2=rms(a[k0:k1]),
        peak_jerk_rad_s3=peak(jk), rms_jerk_rad_s3=rms(jk), vdv=vdv(a[k0:k1], h),
        slip_energy_J=slip_energies(result, k0, k1),
        torque_from_s=k_tip * h, torque_before_Nm=ref, torque_min_Nm=float(tq[k_tip:k1].min()) if k1 > k_tip else ref,
        hole_depth_Nm=depth, hole_duration_s=duration,
        speed_before_rpm=float(rpm_from_rad_s(before)), speed_final_rpm=float(rpm_from_rad_s(final)),
        speed_final_t_s=k_end * h, overshoot_rpm=float(rpm_from_rad_s(ov)), overshoot_fraction=frac)


def shift_qualities(result: RunResult, settle_s: float = SETTLE_S) -> list[ShiftQuality]:
    """The shift-quality metrics of every shift of the run."""
    return [shift_quality(result, i, settle_s) for i in range(len(result.shifts))]
