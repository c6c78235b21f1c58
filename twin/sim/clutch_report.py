"""What the clutches did in a run, and the energy check every run makes (computed from the run's
arrays once it is over; nothing here runs per step).

``clutch_events``: per clutch, each engagement (closed from the start or commanded by a shift): the
command, the locks, the break-aways, the release, the peak slip and the energy the slip dissipated.

``energy_check``: MuJoCo's step with the Euler integrator and a constant mass matrix (all hinges
about one axis) keeps the discrete energy balance exactly,

    1/2 v_{k+1}^T M v_{k+1} - 1/2 v_k^T M v_k = h f_k . (v_k + v_{k+1}) / 2 + h c_k . (v_k + v_{k+1}) / 2,

with f_k the applied generalized forces (actuators, damping, applied) and c_k the constraint forces.
Over a lock, from the step it closes to SETTLE_TIMECONSTS lock time constants later, the kinetic
energy less the work of the applied forces is therefore the work of the constraints: a plastic lock
makes it negative. The soft constraints (meshes, locks, limits) can give back the elastic energy they hold,
1/2 |force x violation| summed over their rows; the tolerance is twice what they hold at both ends,
plus 1e-9 of the energies involved (rounding). A slipping clutch's friction does work
u_k (s_k + s_{k+1}) / 2 h in a step; it may be positive only on the slip a lock left when it broke
away (at most |u_k| h |s_k|, a step started on the wrong side of zero), never otherwise.
"""

from __future__ import annotations

import numpy as np

from twin.sim.clutches import LOCKED, SLIPPING, WAITING, ClutchBank
from twin.units import RPM_PER_RAD_S

ROUNDING = 1e-9


def _spans(eng, k_end: int) -> list[tuple[int, int, str]]:
    """(first step, end step, mode) of an engagement's stretches."""
    modes = sorted(eng.modes, key=lambda m: m[0])
    out = []
    for j, (k, mode) in enumerate(modes):
        end = modes[j + 1][0] if j + 1 < len(modes) else k_end
        if end > k:
            out.append((k, end, mode))
    return out


def clutch_events(bank: ClutchBank, slip: np.ndarray, torque: np.ndarray, lock: np.ndarray,
                  n_steps: int) -> dict[str, list[dict]]:
    """Per clutch, its engagements. ``slip`` (N+1, n) slip speeds, ``torque`` (N, n) the clutch
    actuators' torques, ``lock`` (N, n) the lock forces, all in layout order."""
    h = bank.h
    out: dict[str, list[dict]] = {c: [] for c in bank.names}
    for eng in bank.log:
        i = bank.names.index(eng.clutch)
        k_end = eng.k_release if eng.k_release is not None else n_steps
        spans = _spans(eng, k_end)
        peak_slip, energy, peak_hold, k_hold = 0.0, 0.0, 0.0, eng.k_start
        for k0, k1, mode in spans:
            if mode in (SLIPPING, WAITING):
                peak_slip = max(peak_slip, float(np.abs(slip[k0:k1 + 1, i]).max()))
            if mode == SLIPPING:
                s = slip[k0:k1 + 1, i]
                energy -= float(np.sum(torque[k0:k1, i] * (s[:-1] + s[1:]) / 2) * h)
            if mode == LOCKED and k1 > k0:
                j = int(np.argmax(np.abs(lock[k0:k1, i])))
                if abs(lock[k0 + j, i]) > peak_hold:
                    peak_hold, k_hold = float(abs(lock[k0 + j, i])), k0 + j
        locks = eng.locks
        last_locked = bool(spans) and spans[-1][2] == LOCKED
        at_end = last_locked if eng.k_release is None else None
        status = "broke_away" if eng.breakaways else ("locked" if locks else "never_locked")
        # a friction clutch held as an ideal lock only because the run's locks are impulsive (an event
        # interval, spec.impulsive_interval_s): what it held beyond its capacity is said, not hidden
        def rated_at(k):   # the static capacity at step k: of the shift's profile where the clutch follows one
            cap = bank.cap0[i] if eng.profile is None else float(np.interp(k * h, eng.profile[0], eng.profile[1]))
            return bank.spec.static_ratio * cap

        rated = rated_at(k_hold)
        over = (peak_hold - rated if eng.kind == "friction" and bank.spec.clutch_model == "friction"
                and not bank.breakable[i] and peak_hold > rated * (1 + 1e-9) else 0.0)
        out[eng.clutch].append({
            "engagement": eng.kind,
            "command_s": eng.command_s,
            "lock_s": locks[0] * h if locks else None,
            "lock_times_s": [k * h for k in locks],
            "breakaway_s": [k * h for k in eng.breakaways],
            "free_times_s": [k * h for k in eng.frees],
            "ramp_command_s": eng.ramp_command_s,
            "ramp_open_s": eng.ramp_open * h if eng.ramp_open is not None else None,
            "release_s": eng.k_release * h if eng.k_release is not None else None,
            "locked_at_end": at_end,
            "peak_slip_rpm": peak_slip * RPM_PER_RAD_S,
            "slip_energy_J": energy,
            "peak_holding_Nm": peak_hold,
            "static_capacity_Nm": rated if bank.breakable[i] else None,   # at the peak holding torque's step
            "static_capacity_at_breakaway_Nm": rated_at(eng.breakaways[0]) if eng.breakaways else None,
            "late_overload_Nm": eng.late_overload_Nm,
            "held_over_capacity_Nm": over,
            "status": status,
            "locked_last": last_locked,
        })
    return out


def _changes(bank: ClutchBank) -> list[int]:
    ks = set()
    for eng in bank.log:
        ks.update(k for k, _ in eng.modes)
        ks.update(eng.breakaways)
        if eng.k_release is not None:
            ks.add(eng.k_release)
        if eng.command_s is not None:
            ks.add(eng.k_start)
    return sorted(ks)


def energy_check(bank: ClutchBank, qvel: np.ndarray, f_applied: np.ndarray, M: np.ndarray,
                 slip: np.ndarray, torque: np.ndarray) -> dict:
    """The energy check (module docstring): ``qvel`` (N+1, nv) and ``f_applied`` (N, nv) over all
    of MuJoCo's dofs, ``M`` its mass matrix; ``slip`` and ``torque`` as for :func:`clutch_events`."""
    h, n_steps = bank.h, len(f_applied)
    changes = np.array(_changes(bank), dtype=int)
    locks = []
    for ev in bank.lock_events:
        kL = ev.k
        if not 0 < kL < n_steps:
            continue
        later = changes[changes > kL]
        kA = min(kL + ev.settle_steps, int(later[0]) if len(later) else n_steps, n_steps)
        v = qvel[kL:kA + 1]
        ke_before = 0.5 * float(v[0] @ M @ v[0])
        ke_after = 0.5 * float(v[-1] @ M @ v[-1])
        power = np.einsum("ij,ij->i", f_applied[kL:kA], (v[:-1] + v[1:]) / 2) * h
        work = float(power.sum())
        gain = ke_after - ke_before - work
        settled = kA == kL + ev.settle_steps
        elastic = ev.elastic_J[:2] if settled else ev.elastic_J[:1]
        tol = 2.0 * sum(elastic) + ROUNDING * (ke_before + ke_after + float(np.abs(power).sum()))
        locks.append({"clutch": ev.clutch, "t_s": kL * h, "window_s": [kL * h, kA * h], "settled": settled,
                      "ke_before_J": ke_before, "ke_after_J": ke_after, "work_applied_J": work,
                      "gain_J": gain, "tolerance_J": tol, "ok": bool(gain <= tol)})
    # friction: positive work only on a lock's leftover slip
    s0, s1 = slip[:-1], slip[1:]
    work = torque * (s0 + s1) / 2 * h
    allowed = np.where(torque * s0 >= 0, np.abs(torque) * np.abs(s0) * h, 0.0)
    allowed = allowed + ROUNDING * np.abs(torque) * (np.abs(s0) + np.abs(s1)) * h
    excess = work - allowed
    k_worst, i_worst = np.unravel_index(int(np.argmax(excess)), excess.shape) if excess.size else (0, 0)
    worst = float(excess[k_worst, i_worst]) if excess.size else 0.0
    bad = excess > 0.0
    friction = {"max_excess_work_J": worst, "ok": bool(worst <= 0.0),
                "worst": {"clutch": bank.names[i_worst], "t_s": k_worst * h,
                          "work_J": float(work[k_worst, i_worst])} if excess.size else None,
                # how many steps were over, and the positive work of every clutch with one, in all
                "steps_over": int(bad.sum()),
                "positive_work_J": {bank.names[i]: float(work[work[:, i] > 0, i].sum())
                                    for i in range(excess.shape[1]) if bad[:, i].any()} if excess.size else {}}
    ok = friction["ok"] and all(x["ok"] for x in locks)
    return {
        "status": "ok" if ok else "fail",
        "rule": ("per lock: kinetic energy SETTLE_TIMECONSTS lock time constants after it closed, less before, "
                 "less the work of the applied torques, <= 2 x the elastic energy of the soft constraints at "
                 "both ends + 1e-9 of the energies; per slipping step: friction work <= 0 (but for the slip a "
                 "broken-away lock left, |u| h |s|)"),
        "locks": locks,
        "friction": friction,
    }


def drive_limit_check(actual: np.ndarray, motor: np.ndarray, clutch: np.ndarray, coef: np.ndarray,
                      torque_range: tuple[float, float], speed: np.ndarray, h: float, names: list[str]) -> dict:
    """Whether anything took from a slipping clutch's torque on the drive joint: the drive's torque
    limit is meant to clamp the drive's own actuators alone (twin.model.mjcf: a fixed tendon's
    ``actuatorfrcrange``), and a clamp that also took in a clutch acting on the input member (a
    joint's ``actuatorfrcrange`` clamps every actuator on the joint) would cut the clutch's
    reaction there, so that action and reaction differ and energy is made or lost. ``actual`` (N,):
    MuJoCo's actuator torque on the drive joint each step; ``motor`` (N,): the drive's own
    actuators, unclamped; ``clutch`` (N, nc) the clutch actuators' torques and ``coef`` (nc,) their
    slip tendons' coefficients on the drive joint; ``speed`` (N+1,) the drive joint's speed (the
    work the cut torque did)."""
    lo, hi = torque_range
    on_drive = clutch @ coef if clutch.size else np.zeros(len(actual))
    intended = np.clip(motor, lo, hi) + on_drive
    cut = actual - intended
    tol = 1e-9 * max(1.0, abs(lo), abs(hi), float(np.max(np.abs(on_drive), initial=0.0)))
    bad = np.flatnonzero(np.abs(cut) > tol)
    out = {"ok": not bad.size, "steps": int(bad.size), "max_cut_Nm": float(np.max(np.abs(cut), initial=0.0)),
           "clutches_on_drive": [names[i] for i in np.flatnonzero(coef != 0)], "clutches_cut": []}
    if bad.size:
        out["clutches_cut"] = [names[i] for i in np.flatnonzero((coef != 0) & np.any(clutch[bad] != 0, axis=0))]
        k = int(bad[np.argmax(np.abs(cut[bad]))])
        out.update(first_s=float(bad[0] * h), worst_s=float(k * h),
                   work_J=float(np.sum(cut * (speed[:-1] + speed[1:]) / 2) * h))
    return out


def run_warnings(events: dict[str, list[dict]], energy: dict, duration_s: float) -> list[str]:
    """One line for each engagement that never locked or broke away, and for a failed energy check."""
    lines = []
    for clutch, engs in events.items():
        for e in engs:
            when = "closed from the start" if e["command_s"] is None else f"commanded at {e['command_s']:g} s"
            until = f"its release at {e['release_s']:g} s" if e["release_s"] is not None else \
                f"the end of the run ({duration_s:g} s)"
            if e["status"] == "never_locked":
                why = " (its slip never came inside its window)" if e["engagement"] == "dog" else ""
                lines.append(f"{clutch} ({when}) never locked before {until}{why}; peak slip "
                             f"{e['peak_slip_rpm']:.4g} rpm, slip energy {e['slip_energy_J']:.4g} J")
            elif e["status"] == "broke_away":
                times = e["breakaway_s"]
                more = f" and {len(times) - 1} more time(s)" if len(times) > 1 else ""
                cap = e["static_capacity_at_breakaway_Nm"]
                late = f", {e['late_overload_Nm']:.3g} N m over it for one step" if e["late_overload_Nm"] > 0 else ""
                after = [t for t in e["lock_times_s"] if t > times[-1]]
                state = f"locked again at {after[0]:.6g} s" if e["locked_last"] and after else f"slipping at {until}"
                lines.append(f"{clutch} ({when}) broke away at {times[0]:.6g} s{more}: its holding torque exceeded "
                             f"its static capacity of {cap:.4g} N m{late}; {state}; peak slip "
                             f"{e['peak_slip_rpm']:.4g} rpm, slip energy {e['slip_energy_J']:.4g} J")
    for clutch, engs in events.items():
        for e in engs:
            if e.get("held_over_capacity_Nm", 0.0) > 0:
                when = "closed from the start" if e["command_s"] is None else f"commanded at {e['command_s']:g} s"
                lines.append(f"{clutch} ({when}) held up to {e['peak_holding_Nm']:.4g} N m, "
                             f"{e['held_over_capacity_Nm']:.4g} N m over its static capacity: with impulsive locks (an "
                             "event interval) every friction clutch's lock is ideal and holds any torque")
    if energy.get("status") == "fail":
        bad = [x for x in energy["locks"] if not x["ok"]]
        parts = [f"the lock of {x['clutch']} at {x['t_s']:.6g} s gained {x['gain_J']:.4g} J (tolerance "
                 f"{x['tolerance_J']:.3g} J)" for x in bad[:3]]
        fr = energy["friction"]
        if not fr["ok"]:
            total = fr.get("positive_work_J", {})
            extra = (f" ({fr['steps_over']} step(s) in all: " + ", ".join(f"{c} {w:.4g} J" for c, w in total.items())
                     + ")") if fr.get("steps_over", 0) > 1 else ""
            parts.append(f"the friction of {fr['worst']['clutch']} did {fr['worst']['work_J']:.4g} J of positive "
                         f"work in the step at {fr['worst']['t_s']:.6g} s{extra}")
        dl = energy.get("drive_limit", {"ok": True})
        if not dl["ok"]:
            parts.append(f"the drive's torque limit cut up to {dl['max_cut_Nm']:.4g} N m from the torque of "
                         f"{', '.join(dl['clutches_cut'])} on the input in {dl['steps']} step(s) from "
                         f"{dl['first_s']:.6g} s, doing {dl['work_J']:.4g} J of work (a clamp of the input's total actuator "
                         "torque took in the clutch's: its reaction is not equal and opposite there)")
        lines.append("ENERGY CHECK FAILED: " + "; ".join(parts) + " (summary.json: energy_check)")
    return lines
