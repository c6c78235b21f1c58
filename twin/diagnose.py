"""Diagnosis: where and how a recording disagrees with the twin, which physics the twin left out,
that physics added and refitted, and the fit shown to improve, with honest statistics.

The steps (README, "Diagnosis"):

1. **Experiment.** The scenario's experiment with the recording's own metadata (set speed, load,
   shift times). The twin runs it closed loop, with the scenario's controller, and its drive
   torque, encoder speeds and load are compared with the recording's channels at the recording's
   times, delayed by the latencies the rig documents (``speed_latency_s``, ``torque_latency_s``).
2. **Noise** of each channel from the data itself: the spread of first differences (MAD), which
   a smooth signal does not inflate.
3. **Locate.** The nominal twin's residual, smoothed over a window, against what white noise of
   that sigma would give: windows where it exceeds ``LOCATE_SIGMA`` and by how many sigma.
4. **Calibrate.** Refit the parameters the rig is only known to within a tolerance (load, clutch
   capacities, output inertia and damping), each with a Gaussian prior of the tolerance's width.
   This is also the calibration-only baseline of the benchmark.
5. **Name.** Screen every effect variant of the library on a grid of its parameters with the
   calibration held, refit the best few jointly with the calibration parameters, then pairs of
   them. Models are compared by a BIC on the *effective* number of samples: residuals are
   autocorrelated, so both the chi-square and the sample count are divided by the residual's
   integrated autocorrelation time, by batch means (a white-noise BIC over 1 kHz samples
   overstates the evidence by that factor).
6. **Verdict.** ``none`` if no effect gains ``EVIDENCE_MIN``; a pair if it gains that much over the
   best single; ``unexplained`` if the best model still leaves structured residual; and a warning
   when the runner-up is within ``TIE_MARGIN``.
"""

from __future__ import annotations

import math
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Sequence

import numpy as np
from scipy.optimize import least_squares

from twin.effects import EFFECTS, EffectInstance, apply_effects, check_instance, measure, variants
from twin.errors import TwinInputError, TwinRunError
from twin.recording import Recording, read_recording
from twin.scenario import Scenario, load_scenario
from twin.sim import DriveTorque, RunSpec, ShiftCommand, run
from twin.units import rad_s_from_rpm

CHANNELS = ("input_speed_rpm", "output_speed_rpm", "input_torque_Nm")
LOCATE_WINDOW_S = 0.025      # residual smoothed over this window to locate mismatches
LOCATE_SIGMA = 5.0           # ... and flagged where it exceeds this many sigma of smoothed noise
MERGE_GAP_S = 0.05           # flagged stretches closer than this are one window
EVIDENCE_MIN = 10.0          # BIC units: "very strong" evidence (Kass & Raftery) to add physics
PAIR_RELATIVE = 0.10         # a second effect must add this share of the first one's evidence too
TIE_MARGIN = 2.0             # BIC units: candidates closer than this cannot be told apart
UNEXPLAINED_SIGMA = 8.0      # a window of the best model's residual above this ...
UNEXPLAINED_MIN_S = 0.03     # ... lasting at least this long stays unexplained (shorter ones are the
                             # diagnosis timestep's discretization of the clutch events)
UNEXPLAINED_FRACTION = 0.15  # ... and keeping more than this share of the nominal twin's peak there
UNEXPLAINED_CHI2 = 2.0       # ... as does a reduced chi-square above this
CALIBRATION_GN_STEPS = 4     # extra re-simulated Gauss-Newton steps of the calibration
REFINE_TOP = 2               # candidates refitted jointly with the calibration
PAIR_TOP = 3                 # the best singles that are tried in pairs

# The rig's parameters known only to a tolerance (1 sigma, relative): the calibration refits them.
NUISANCE_TOLERANCE = {"load": 0.01, "capacity": 0.10, "inertia": 0.03, "damping": 0.30}


# ----- the experiment ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Experiment:
    scenario_path: str
    recording_path: str
    spec: RunSpec
    recording: Recording
    speed_latency_s: float
    torque_latency_s: float
    channels: tuple[str, ...]
    drive: str = "controller"


DRIVES = ("controller", "torque")


def experiment(scenario: Scenario, recording_path: str | Path, drive: str = "controller") -> Experiment:
    """The scenario's experiment with the recording's metadata taking precedence. ``drive``:
    the scenario's controller (default; the torque is then compared as a channel), or the
    recorded input torque replayed open loop (the torque is then an input, not a channel)."""
    rec = read_recording(recording_path, min_duration_s=scenario.spec.duration_s)
    where = str(recording_path)
    spec = scenario.spec
    meta = rec.meta
    if len(meta.shift_command_s) != len(spec.shifts):
        raise TwinInputError(where, "metadata shift_command_s",
                             f"expected {len(spec.shifts)} shift time(s), as scenario {scenario.path} has, "
                             f"got {len(meta.shift_command_s)}")
    shifts = tuple(ShiftCommand(t, s.to) for t, s in zip(meta.shift_command_s, spec.shifts))
    spec = replace(spec, shifts=shifts, load_torque_Nm=meta.load_torque_Nm,
                   controller=replace(spec.controller, set_speed_rad_s=rad_s_from_rpm(meta.set_speed_rpm)))

    def latency(key):
        try:
            return float(meta.extra.get(key, 0.0))
        except ValueError:
            raise TwinInputError(where, f"metadata {key}", f"expected a latency in s, got {meta.extra[key]!r}") from None

    _check_output_units(scenario, rec, where)
    channels = tuple(c for c in CHANNELS if c in rec.channels)
    if drive == "torque":
        # the torque read at t was applied at t - latency
        spec = replace(spec, drive_torque=DriveTorque(rec.time_s - latency("torque_latency_s"), rec.input_torque_Nm))
        channels = tuple(c for c in channels if c != "input_torque_Nm")
    elif drive != "controller":
        raise TwinInputError("twin diagnose", "--drive", f"expected one of {DRIVES}, got {drive!r}")
    return Experiment(str(scenario.path), str(recording_path), spec, rec, latency("speed_latency_s"),
                      latency("torque_latency_s"), channels, drive)


def _check_output_units(scenario: Scenario, rec: Recording, where: str) -> None:
    """The reader checks the input speed's unit against the set speed; with the scenario's gears
    the output can be checked too: its median after start-up near set speed / ratio in rad/s,
    and not near it in rpm, means the column holds rad/s."""
    from twin.reduced import build_reduced
    from twin.units import RPM_PER_RAD_S

    set_rpm = rec.meta.set_speed_rpm
    if set_rpm == 0:
        return
    red = build_reduced(scenario.layout, scenario.spec.params)
    gears = {scenario.spec.initial_gear, *(s.to for s in scenario.spec.shifts)}
    expected = []
    for g in gears:
        try:
            expected.append(set_rpm / red.gear_ratio(g))
        except ValueError:   # no single ratio (neutral, tie-up)
            continue
    y = rec.output_speed_rpm
    med = float(np.median(y[len(y) // 10:]))
    as_rad = any(abs(med - e / RPM_PER_RAD_S) <= 0.05 * abs(e / RPM_PER_RAD_S) for e in expected)
    as_rpm = any(abs(med - e) <= 0.5 * abs(e) for e in expected)
    if expected and as_rad and not as_rpm:
        raise TwinInputError(where, "column output_speed_rpm",
                             f"expected rpm; its median {med:.4g} is the gear's output speed in rad/s "
                             f"({', '.join(f'{e / RPM_PER_RAD_S:.4g}' for e in expected)} rad/s)")


def noise_sigma(y: np.ndarray) -> float:
    """White-noise sigma from first differences: MAD / 0.6745 / sqrt(2)."""
    d = np.diff(y)
    return float(np.median(np.abs(d - np.median(d))) / 0.6745 / math.sqrt(2)) or float(np.std(d) / math.sqrt(2))


# ----- parameters of a model: nuisance + effects ---------------------------------------------------
@dataclass(frozen=True)
class Nuisance:
    """Calibration parameters: each scales a group of layout parameters (or the load) by
    (1 + x), with a Gaussian prior of relative sigma on x."""

    names: tuple[str, ...]                 # "load", "capacity:C_ru1", "inertia:sun", "damping:carrier"
    groups: tuple[tuple[str, ...], ...]    # layout parameters each one scales (empty for the load)
    sigma: tuple[float, ...]

    def subset(self, keep: Sequence[int]) -> "Nuisance":
        return Nuisance(tuple(self.names[i] for i in keep), tuple(self.groups[i] for i in keep),
                        tuple(self.sigma[i] for i in keep))


def nuisance_for(layout) -> Nuisance:
    """Load, every clutch capacity, every member's inertia and the output bearing's damping, each
    with the standard deviation of its tolerance band (uniform: tolerance / sqrt 3)."""
    k = 1 / math.sqrt(3)
    names, groups, sig = ["load"], [()], [NUISANCE_TOLERANCE["load"] * k]
    for c in layout.clutches:
        names.append(f"capacity:{c.name}")
        groups.append((c.capacity,))
        sig.append(NUISANCE_TOLERANCE["capacity"] * k)
    for m in layout.members:
        names.append(f"inertia:{m.name}")
        groups.append(tuple(g.inertia for g in m.gears))
        sig.append(NUISANCE_TOLERANCE["inertia"] * k)
    out = next(m for m in layout.members if m.name == layout.output)
    if out.damping:
        names.append(f"damping:{out.name}")
        groups.append((out.damping,))
        sig.append(NUISANCE_TOLERANCE["damping"] * k)
    return Nuisance(tuple(names), tuple(groups), tuple(sig))


def _with_nuisance(spec: RunSpec, nuis: Nuisance, x: Sequence[float]) -> RunSpec:
    changes = {}
    load = spec.load_torque_Nm
    for name, group, rel in zip(nuis.names, nuis.groups, x):
        if name == "load":
            load = spec.load_torque_Nm * (1 + rel)
        for p in group:
            changes[p] = spec.params[p] * (1 + rel)
    return replace(spec, params=spec.params.replace(**changes), load_torque_Nm=load)


def _effect_from(eid: str, options: dict, names: Sequence[str], z: Sequence[float], fixed: dict, layout) -> EffectInstance:
    """An effect instance from its free parameters in fitting units (log10 for log parameters)."""
    eff = EFFECTS[eid]
    values = dict(fixed)
    for name, zi in zip(names, z):
        p = eff.param(name)
        v = 10.0 ** zi if p.log else zi
        values[name] = float(min(max(v, p.lower), p.upper))
    return check_instance(EffectInstance(eid, values, options), layout, "diagnosis", eid)


# ----- simulation workers -------------------------------------------------------------------------
_W: dict = {}


def _init_worker(scenario_path: str, recording_path: str, drive: str):
    scenario = load_scenario(scenario_path)
    exp = experiment(scenario, recording_path, drive)
    _W["exp"] = exp
    _W["layout"] = scenario.layout


def simulate(exp: Experiment, effects: Sequence[EffectInstance], spec: RunSpec | None = None) -> dict | None:
    """The twin's channels at the recording's sample times (None if the run faulted)."""
    spec = apply_effects(spec or exp.spec, effects)
    try:
        result = run(spec)
    except (TwinRunError, ValueError):
        return None
    m = measure(result, effects)
    t = exp.recording.time_s
    dt = 1.0 / exp.recording.meta.sample_rate_hz
    out = {}
    for ch in exp.channels:
        # encoder speed: the angle difference over the last sample period, centred dt/2 earlier
        lag = exp.speed_latency_s + dt / 2 if ch.endswith("_rpm") else exp.torque_latency_s
        out[ch] = np.interp(t - lag, m.t_s, m.channels[ch])
    return out


def _eval_task(task):
    """Worker: (effects as plain dicts, nuisance indices, x) -> channels or None."""
    effect_dicts, nuis_idx, x = task
    exp, layout = _W["exp"], _W["layout"]
    spec = _with_nuisance(exp.spec, nuisance_for(layout).subset(nuis_idx), x)
    effects = [check_instance(EffectInstance(e["id"], e["values"], e["options"]), layout, "diagnosis", e["id"])
               for e in effect_dicts]
    return simulate(exp, effects, spec)


class Evaluator:
    """Runs twin simulations for the diagnosis, in parallel worker processes where allowed."""

    def __init__(self, exp: Experiment, layout, *, jobs: int = 1):
        self.exp, self.layout, self.jobs = exp, layout, jobs
        self.count = 0
        self.pool = None
        _W["exp"], _W["layout"] = exp, layout   # single evaluations run here
        if jobs > 1:
            self.pool = ProcessPoolExecutor(max_workers=jobs, initializer=_init_worker,
                                            initargs=(exp.scenario_path, exp.recording_path, exp.drive))

    def close(self):
        if self.pool:
            self.pool.shutdown()

    def many(self, tasks: list) -> list:
        self.count += len(tasks)
        if self.pool and len(tasks) > 1:
            return list(self.pool.map(_eval_task, tasks))
        return [_eval_task(t) for t in tasks]


# ----- residuals and statistics -------------------------------------------------------------------
def residuals(exp: Experiment, sim: dict | None, sigma: dict) -> np.ndarray:
    """Normalized residuals of every channel, concatenated (huge where the run faulted)."""
    if sim is None:
        return np.full(len(exp.channels) * len(exp.recording.time_s), 1e3)
    return np.concatenate([(exp.recording.channels[c] - sim[c]) / sigma[c] for c in exp.channels])


BATCH_SIZES = (10, 20, 50, 100, 200)   # samples; 10 ms to 0.2 s at 1 kHz


def autocorrelation_time(r: np.ndarray) -> float:
    """Integrated autocorrelation time by batch means: B var(mean of B samples) / var(r), the
    largest over batch sizes of 10 to 200 samples (at least 1).

    Batch means see the slow structure of a misfit, and are not fooled by the negative lag-one
    correlation of an encoder speed (the difference of two quantized angles), which stops a
    summed autocorrelation at its first lag."""
    r = np.asarray(r, dtype=float)
    var = float(np.var(r))
    if var <= 0:
        return 1.0
    tau = 1.0
    for b in BATCH_SIZES:
        m = len(r) // b
        if m < 10:
            break
        means = r[:m * b].reshape(m, b).mean(axis=1)
        tau = max(tau, b * float(np.var(means)) / var)
    return tau


@dataclass(frozen=True)
class Stats:
    chi2: float          # sum of squared normalized residuals (plus priors)
    tau: dict            # channel -> autocorrelation time used
    n_eff: float
    k: int
    bic_eff: float


def effective_bic(exp: Experiment, r: np.ndarray, prior: np.ndarray, k: int, tau: dict) -> Stats:
    n = len(exp.recording.time_s)
    chi2_eff = 0.0
    n_eff = 0.0
    for i, c in enumerate(exp.channels):
        rc = r[i * n:(i + 1) * n]
        chi2_eff += float(rc @ rc) / tau[c]
        n_eff += n / tau[c]
    chi2_eff += float(prior @ prior)
    return Stats(float(r @ r + prior @ prior), tau, n_eff, k, chi2_eff + k * math.log(n_eff))


def channel_tau(exp: Experiment, r: np.ndarray) -> dict:
    n = len(exp.recording.time_s)
    return {c: autocorrelation_time(r[i * n:(i + 1) * n]) for i, c in enumerate(exp.channels)}


def locate(exp: Experiment, r: np.ndarray, *, sigma_threshold: float = LOCATE_SIGMA) -> list[dict]:
    """Windows where the smoothed residual exceeds what white noise explains."""
    n = len(exp.recording.time_s)
    rate = exp.recording.meta.sample_rate_hz
    w = max(1, int(round(LOCATE_WINDOW_S * rate)))
    t = exp.recording.time_s
    out = []
    for i, c in enumerate(exp.channels):
        rc = r[i * n:(i + 1) * n]
        z = np.convolve(rc, np.ones(w) / w, mode="same") * math.sqrt(w)   # sigma of smoothed white noise = 1
        flagged = np.flatnonzero(np.abs(z) > sigma_threshold)
        if not flagged.size:
            continue
        gap = int(MERGE_GAP_S * rate)
        starts = [flagged[0]]
        ends = []
        for a, b in zip(flagged[:-1], flagged[1:]):
            if b - a > gap:
                ends.append(a)
                starts.append(b)
        ends.append(flagged[-1])
        for s, e in zip(starts, ends):
            seg = rc[s:e + 1]
            spec = np.abs(np.fft.rfft(seg - seg.mean()))
            freqs = np.fft.rfftfreq(len(seg), 1 / rate)
            f_peak = float(freqs[1 + np.argmax(spec[1:])]) if len(seg) > 8 else 0.0
            out.append({"channel": c, "t_start_s": float(t[s]), "t_end_s": float(t[e]),
                        "peak_sigma": float(np.max(np.abs(z[s:e + 1]))),
                        "mean_residual": float(np.mean(seg)), "dominant_frequency_hz": f_peak})
    return sorted(out, key=lambda m: -m["peak_sigma"])


# ----- fitting ------------------------------------------------------------------------------------
@dataclass
class Fit:
    label: str                       # "none", an effect label, or "a+b"
    effects: list[EffectInstance]
    free: list[tuple[int, str]]      # (effect index, parameter name) of the fitted effect parameters
    x_nuis: np.ndarray
    residual: np.ndarray
    prior: np.ndarray
    param_std: dict
    stats: Stats | None = None

    def params_json(self) -> dict:
        out = {}
        for i, e in enumerate(self.effects):
            key = e.label() if len(self.effects) > 1 else None
            vals = {k: v for k, v in e.values.items()}
            for (j, name) in self.free:
                if j == i and name in self.param_std:
                    vals[f"{name}_std"] = self.param_std[name]
            if key:
                out[key] = {"options": dict(e.options), **vals}
            else:
                out.update({"options": dict(e.options), **vals})
        return out


def _effects_builder(variants_, free, fixed, layout):
    """z (the free parameters in fitting units, in ``free`` order) -> the effect instances."""
    def effects_fn(z):
        effs = []
        for i, (eid, opts) in enumerate(variants_):
            zi = [z[j] for j, (ei, _) in enumerate(free) if ei == i]
            ni = [name for ei, name in free if ei == i]
            effs.append(_effect_from(eid, opts, ni, zi, fixed[i], layout))
        return effs
    return effects_fn


def _free_params(eid: str) -> list[str]:
    """Fitted parameters of an effect (the rotor share of a compliant shaft is held at 0.5)."""
    return [p.name for p in EFFECTS[eid].params if p.name != "rotor_fraction"]


def _grid(eid: str) -> list[dict]:
    """Screening grid of an effect's free parameters (each parameter's declared grid)."""
    combos = [{}]
    for name in _free_params(eid):
        p = EFFECTS[eid].param(name)
        combos = [dict(c, **{name: float(v)}) for c in combos for v in (p.grid or (p.default,))]
    return combos


class Diagnosis:
    """One diagnosis: holds the experiment, the noise and the fits."""

    def __init__(self, scenario: Scenario, recording_path, *, jobs: int = 2, max_nfev: int = 4,
                 drive: str = "controller"):
        self.scenario = scenario
        self.layout = scenario.layout
        self.exp = experiment(scenario, recording_path, drive)
        self.sigma = {c: noise_sigma(self.exp.recording.channels[c]) for c in self.exp.channels}
        self.nuis = nuisance_for(self.layout)
        self.max_nfev = max_nfev
        self.ev = Evaluator(self.exp, self.layout, jobs=jobs)
        self.tau: dict | None = None
        self.J_cal: np.ndarray | None = None
        self.x_cal: np.ndarray | None = None

    def close(self):
        self.ev.close()

    # -- evaluation helpers --
    def _tasks(self, effects_list, x_list, nuis_idx=None):
        idx = list(range(len(self.nuis.names)) if nuis_idx is None else nuis_idx)
        return [([e.to_json() for e in effs], idx, list(map(float, x))) for effs, x in zip(effects_list, x_list)]

    def _prior(self, x, nuis_idx=None):
        idx = list(range(len(self.nuis.names)) if nuis_idx is None else nuis_idx)
        return np.array([xi / self.nuis.sigma[i] for xi, i in zip(x, idx)])

    def _stats(self, fit: Fit) -> Stats:
        k = len(fit.free) + len(fit.x_nuis)
        return effective_bic(self.exp, fit.residual, fit.prior, k, self.tau)

    # -- stages --
    def nominal(self) -> tuple[dict, np.ndarray]:
        (sim,) = self.ev.many(self._tasks([[]], [np.zeros(len(self.nuis.names))]))
        return sim, residuals(self.exp, sim, self.sigma)

    def _least_squares(self, effects_fn, z0, x0, nuis_idx, bounds_z):
        """Joint fit of effect parameters z (fitting units) and nuisance x; parallel Jacobian."""
        nz = len(z0)
        names = list(nuis_idx)
        p0 = np.concatenate([z0, x0])
        steps = np.array([0.02] * nz + [0.002] * len(x0))

        def sims_for(points):
            effs = [effects_fn(p[:nz]) for p in points]
            return self.ev.many(self._tasks(effs, [p[nz:] for p in points], names))

        def res_of(p, sim):
            return np.concatenate([residuals(self.exp, sim, self.sigma), self._prior(p[nz:], names)])

        cache = {}

        def fun(p):
            key = tuple(np.round(p, 12))
            if key not in cache:
                (sim,) = sims_for([p])
                cache[key] = res_of(p, sim)
            return cache[key]

        def jac(p):
            f0 = fun(p)
            points = []
            for i in range(len(p)):
                q = p.copy()
                q[i] += steps[i]
                points.append(q)
            sims = sims_for(points)
            J = np.empty((len(f0), len(p)))
            for i, (q, sim) in enumerate(zip(points, sims)):
                J[:, i] = (res_of(q, sim) - f0) / steps[i]
            return J

        lo = np.concatenate([[b[0] for b in bounds_z], [-0.5] * len(x0)])
        hi = np.concatenate([[b[1] for b in bounds_z], [0.5] * len(x0)])
        p0 = np.clip(p0, lo + 1e-9, hi - 1e-9)
        sol = least_squares(fun, p0, jac=jac, bounds=(lo, hi), max_nfev=self.max_nfev, x_scale="jac")
        return sol

    def calibrate(self) -> Fit:
        """Refit the calibration parameters alone (twice the iterations: every fit starts here).
        Keeps the Jacobian of the residual in the calibration parameters at the solution: the
        candidates re-adjust the calibration through it (linearly) instead of re-simulating."""
        nfev, self.max_nfev = self.max_nfev, self.max_nfev + 2
        try:
            sol = self._least_squares(lambda z: [], np.zeros(0), np.zeros(len(self.nuis.names)),
                                      list(range(len(self.nuis.names))), [])
        finally:
            self.max_nfev = nfev
        n = len(self.exp.channels) * len(self.exp.recording.time_s)
        self.J_cal = np.asarray(sol.jac)[:n]   # d(normalized residual) / d(x), at x_cal
        x, r, prior = sol.x, sol.fun[:n], sol.fun[n:]
        # Gauss-Newton steps through the same Jacobian, each re-simulated and kept only if better:
        # the calibration must be converged as far as the candidates' linear re-adjustment can
        # take it, or a candidate would gain evidence from the calibration instead of its physics
        for _ in range(CALIBRATION_GN_STEPS):
            self.x_cal = x
            _, _, x_try = self._project(r, [])
            (sim,) = self.ev.many(self._tasks([[]], [x_try]))
            r_try = residuals(self.exp, sim, self.sigma)
            p_try = self._prior(x_try)
            if float(r_try @ r_try + p_try @ p_try) >= float(r @ r + prior @ prior) - 1e-6:
                break
            x, r, prior = x_try, r_try, p_try
        self.x_cal = x
        return Fit("none", [], [], x, r, prior, {})

    def _taken(self, variants_) -> list[int]:
        """Calibration parameters an effect takes over (it changes them itself, with no prior)."""
        taken = {f"inertia:{opts['member']}" for eid, opts in variants_ if eid == "inertia_error"}
        return [i for i, n in enumerate(self.nuis.names) if n in taken]

    def _project(self, r_sim: np.ndarray, taken: list[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Re-adjust the calibration linearly around x_cal for a candidate's residual r_sim
        (simulated at x_cal, taken-over parameters at 0): (residual, prior residual, x)."""
        keep = [i for i in range(len(self.x_cal)) if i not in taken]
        x = self.x_cal.copy()
        x[taken] = 0.0
        if not keep:
            return r_sim, np.zeros(0), x
        J = self.J_cal[:, keep]
        sig = np.array([self.nuis.sigma[i] for i in keep])
        A = np.vstack([J, np.diag(1 / sig)])
        b = np.concatenate([r_sim, x[keep] / sig])
        dx = -np.linalg.lstsq(A, b, rcond=None)[0]
        x[keep] += dx
        return r_sim + J @ dx, x[keep] / sig, x

    def _x_for_sim(self, taken: list[int]) -> np.ndarray:
        x = self.x_cal.copy()
        x[taken] = 0.0
        return x

    def fit_candidate(self, variants_: list[tuple[str, dict]], start: list[dict]) -> Fit:
        """Fit one or more effects (each (id, options), started at ``start`` values), with the
        calibration re-adjusted through its Jacobian at every evaluation."""
        free = [(i, name) for i, (eid, _) in enumerate(variants_) for name in _free_params(eid)]
        fixed = [{p.name: start[i].get(p.name, p.default) for p in EFFECTS[eid].params if p.name not in _free_params(eid)}
                 for i, (eid, _) in enumerate(variants_)]
        z0, lo, hi = [], [], []
        for i, name in free:
            p = EFFECTS[variants_[i][0]].param(name)
            v = max(start[i].get(name, p.default), p.lower if p.lower > 0 or not p.log else 1e-12)
            z0.append(math.log10(v) if p.log else v)
            lo.append(math.log10(p.lower) if p.log else p.lower)
            hi.append(math.log10(p.upper) if p.log else p.upper)
        taken = self._taken(variants_)
        x_sim = self._x_for_sim(taken)
        steps = np.array([0.02 if EFFECTS[variants_[i][0]].param(nm).log else
                          0.01 * (EFFECTS[variants_[i][0]].param(nm).upper - EFFECTS[variants_[i][0]].param(nm).lower)
                          for i, nm in free])

        effects_fn = _effects_builder(variants_, free, fixed, self.layout)

        cache = {}

        def evaluate(points):
            todo = [p for p in points if tuple(np.round(p, 12)) not in cache]
            sims = self.ev.many(self._tasks([effects_fn(p) for p in todo], [x_sim] * len(todo)))
            for p, sim in zip(todo, sims):
                r, prior, _ = self._project(residuals(self.exp, sim, self.sigma), taken)
                cache[tuple(np.round(p, 12))] = np.concatenate([r, prior])
            return [cache[tuple(np.round(p, 12))] for p in points]

        def fun(z):
            return evaluate([z])[0]

        def jac(z):
            f0 = fun(z)
            pts = []
            for i in range(len(z)):
                q = z.copy()
                q[i] = q[i] + steps[i] if q[i] + steps[i] <= hi[i] else q[i] - steps[i]
                pts.append(q)
            cols = evaluate(pts)
            return np.column_stack([(c - f0) / (q[i] - z[i]) for i, (q, c) in enumerate(zip(pts, cols))])

        z0 = np.clip(np.array(z0, dtype=float), np.array(lo) + 1e-12, np.array(hi) - 1e-12)
        sol = least_squares(fun, z0, jac=jac, bounds=(lo, hi), max_nfev=self.max_nfev, x_scale="jac")
        effects = effects_fn(sol.x)
        n = len(self.exp.channels) * len(self.exp.recording.time_s)
        (sim,) = self.ev.many(self._tasks([effects], [x_sim]))
        r, prior, x = self._project(residuals(self.exp, sim, self.sigma), taken)
        # parameter uncertainty: Gauss-Newton covariance, inflated by the autocorrelation time
        std = {}
        try:
            J = np.asarray(sol.jac)[:n]
            cov = np.linalg.pinv(J.T @ J) * max(self.tau.values())
            for j, (i, name) in enumerate(free):
                p = EFFECTS[variants_[i][0]].param(name)
                sd = math.sqrt(max(cov[j, j], 0.0))
                std[name] = float(effects[i].values[name] * math.log(10) * sd) if p.log else float(sd)
        except (np.linalg.LinAlgError, ValueError):
            pass
        return Fit("+".join(e.label() for e in effects), effects, free, x, r, prior, std)

    def screen(self) -> list[tuple[float, str, dict, dict]]:
        """Every effect variant on its grid, calibration re-adjusted linearly: (chi2, id, options, values)."""
        jobs = []
        for eid, eff in EFFECTS.items():
            for opts in variants(eff, self.layout):
                taken = self._taken([(eid, opts)])
                grid = _grid(eid)
                if eid == "inertia_error":   # start where the calibration put that member's inertia
                    grid = grid + [{"factor": float(np.clip(1 + self.x_cal[taken[0]], 0.5, 2.0))}]
                for vals in grid:
                    inst = check_instance(EffectInstance(eid, vals, opts), self.layout, "diagnosis", eid)
                    jobs.append((eid, opts, vals, inst, taken))
        sims = self.ev.many(self._tasks([[j[3]] for j in jobs], [self._x_for_sim(j[4]) for j in jobs]))
        out = []
        for (eid, opts, vals, _, taken), sim in zip(jobs, sims):
            r, prior, _ = self._project(residuals(self.exp, sim, self.sigma), taken)
            out.append((float(r @ r + prior @ prior), eid, opts, vals))
        return out

    def polish(self, fit: Fit) -> Fit:
        """Refit a candidate jointly with the whole calibration, re-simulated (not linearized):
        a strong effect distorts the calibration it was screened against."""
        variants_ = [(e.id, dict(e.options)) for e in fit.effects]
        free = fit.free
        z0, bounds = [], []
        for i, name in free:
            p = EFFECTS[variants_[i][0]].param(name)
            v = max(fit.effects[i].values[name], p.lower if p.log else -np.inf)
            z0.append(math.log10(max(v, 1e-12)) if p.log else v)
            bounds.append((math.log10(p.lower), math.log10(p.upper)) if p.log else (p.lower, p.upper))
        fixed = [{k: v for k, v in e.values.items() if k not in _free_params(e.id)} for e in fit.effects]
        taken = self._taken(variants_)
        idx = [i for i in range(len(self.nuis.names)) if i not in taken]

        effects_fn = _effects_builder(variants_, free, fixed, self.layout)

        sol = self._least_squares(effects_fn, np.array(z0, dtype=float), fit.x_nuis[idx], idx, bounds)
        n = len(self.exp.channels) * len(self.exp.recording.time_s)
        nz = len(z0)
        x = np.zeros(len(self.nuis.names))
        x[idx] = sol.x[nz:]
        new = Fit(fit.label, effects_fn(sol.x[:nz]), free, x, sol.fun[:n], sol.fun[n:], dict(fit.param_std))
        old_cost = float(fit.residual @ fit.residual + fit.prior @ fit.prior)
        return new if float(new.residual @ new.residual + new.prior @ new.prior) < old_cost else fit

    def drop_one(self, fit: Fit) -> list[float]:
        """Chi-square of a multi-effect fit with each effect removed in turn (others unchanged)."""
        out = []
        for k in range(len(fit.effects)):
            rest = [e for j, e in enumerate(fit.effects) if j != k]
            variants_ = [(e.id, dict(e.options)) for e in rest]
            taken = self._taken(variants_)
            (sim,) = self.ev.many(self._tasks([rest], [self._x_for_sim(taken)]))
            r, prior, _ = self._project(residuals(self.exp, sim, self.sigma), taken)
            out.append(float(r @ r + prior @ prior))
        return out


def _describe_residual(windows: list[dict]) -> str:
    if not windows:
        return "no window exceeds the noise"
    parts = []
    for w in windows[:3]:
        parts.append(f"{w['channel']} {w['t_start_s']:.3f}-{w['t_end_s']:.3f} s, peak {w['peak_sigma']:.1f} sigma, "
                     f"mean {w['mean_residual']:+.2f} sigma, dominant {w['dominant_frequency_hz']:.1f} Hz")
    return "; ".join(parts)


# What separates two effects that fit equally well: a change of condition one depends on.
_DEPENDS = {
    "clutch_drag": "the slip speed of the open clutch (another set speed)",
    "load_viscous": "the output speed (another set speed)",
    "bearing_friction": "only the direction of rotation (another load, at the same speed)",
    "inertia_error": "accelerations (a set-speed step in steady gear)",
    "shaft_compliance": "the transmitted torque's frequency content (a torque step in steady gear)",
    "backlash": "torque reversals (a load step through zero)",
    "clutch_lag": "the clutch command (a shift with another capacity or a staged engagement)",
    "velocity_jump": "the clutch engagement (a shift with another capacity)",
    "sensor_delay": "timing only (an external trigger on both channels)",
}


def diagnose(scenario: Scenario, recording_path, *, validate_path=None, jobs: int = 2,
             max_nfev: int = 4, drive: str = "controller") -> tuple[dict, dict]:
    """The whole diagnosis: (what diagnosis.json holds, arrays for the plots)."""
    t_start = time.perf_counter()
    dg = Diagnosis(scenario, recording_path, jobs=jobs, max_nfev=max_nfev, drive=drive)
    try:
        exp = dg.exp
        sim_nom, r_nom = dg.nominal()
        mismatch = locate(exp, r_nom)
        # noise structure: the autocorrelation of the calibrated twin's residual, refined below with
        # the best model's (the whitest plausible residual)
        dg.tau = {c: 1.0 for c in exp.channels}
        cal = dg.calibrate()
        dg.tau = channel_tau(exp, cal.residual)
        screened = sorted(dg.screen(), key=lambda s: s[0])
        best_by_variant = {}
        for chi2, eid, opts, vals in screened:
            key = (eid, tuple(sorted(opts.items())))
            if key not in best_by_variant:
                best_by_variant[key] = (chi2, eid, opts, vals)
        ranked = sorted(best_by_variant.values(), key=lambda s: s[0])
        fits = [cal]
        for chi2, eid, opts, vals in ranked[:REFINE_TOP]:
            fits.append(dg.fit_candidate([(eid, opts)], [vals]))
        singles = fits[1:]
        # the best single, polished jointly with the whole calibration
        best0 = min(singles, key=lambda f: float(f.residual @ f.residual + f.prior @ f.prior))
        polished = dg.polish(best0)
        fits[fits.index(best0)] = polished
        singles = fits[1:]
        singles_sorted = sorted(singles, key=lambda f: float(f.residual @ f.residual + f.prior @ f.prior))
        # pairs only where the best single still leaves a located mismatch
        leftover = [w for w in locate(exp, polished.residual) if w["t_end_s"] - w["t_start_s"] >= UNEXPLAINED_MIN_S]
        pair_fits = []
        for a in range(min(PAIR_TOP, len(singles_sorted)) if leftover else 0):
            for b in range(a + 1, min(PAIR_TOP, len(singles_sorted))):
                fa, fb = singles_sorted[a], singles_sorted[b]
                if fa.effects[0].id == fb.effects[0].id:
                    continue
                pair_fits.append(dg.fit_candidate([(fa.effects[0].id, dict(fa.effects[0].options)),
                                                   (fb.effects[0].id, dict(fb.effects[0].options))],
                                                  [dict(fa.effects[0].values), dict(fb.effects[0].values)]))
        if pair_fits:
            bp = min(pair_fits, key=lambda f: float(f.residual @ f.residual + f.prior @ f.prior))
            pair_fits[pair_fits.index(bp)] = dg.polish(bp)
        fits += pair_fits
        # statistics on the effective sample count, tau from the best model's residual
        best_raw = min(fits, key=lambda f: float(f.residual @ f.residual))
        dg.tau = channel_tau(exp, best_raw.residual)
        for f in fits:
            f.stats = dg._stats(f)
        by_score = sorted(fits, key=lambda f: f.stats.bic_eff)
        base_score = cal.stats.bic_eff
        best_single = min(singles, key=lambda f: f.stats.bic_eff) if singles else None
        pairs = [f for f in fits if len(f.effects) == 2]
        best_pair = min(pairs, key=lambda f: f.stats.bic_eff) if pairs else None

        chosen = cal
        if best_single is not None and base_score - best_single.stats.bic_eff >= EVIDENCE_MIN:
            chosen = best_single
            single_gain = base_score - best_single.stats.bic_eff
            if best_pair is not None and best_single.stats.bic_eff - best_pair.stats.bic_eff >= max(
                    EVIDENCE_MIN, PAIR_RELATIVE * single_gain):
                # each effect of the pair must earn its place: removing it must cost the evidence
                per_dof = best_pair.stats.bic_eff - best_pair.stats.chi2   # k ln(N_eff) and tau factors
                ratio = (best_pair.stats.bic_eff - per_dof) / max(best_pair.stats.chi2, 1e-12)
                drops = dg.drop_one(best_pair)
                if all((d - best_pair.stats.chi2) * ratio >= EVIDENCE_MIN for d in drops):
                    chosen = best_pair
        nominal_peak = {}
        for m in mismatch:
            nominal_peak[m["channel"]] = max(nominal_peak.get(m["channel"], 0.0), m["peak_sigma"])
        remaining = [w for w in locate(exp, chosen.residual, sigma_threshold=UNEXPLAINED_SIGMA)
                     if w["t_end_s"] - w["t_start_s"] >= UNEXPLAINED_MIN_S
                     and w["peak_sigma"] > UNEXPLAINED_FRACTION * nominal_peak.get(w["channel"], 0.0)]
        n = len(exp.recording.time_s)
        reduced_chi2 = float(chosen.residual @ chosen.residual) / (n * len(exp.channels))
        verdict = chosen.label
        unexplained_note = None
        if remaining or reduced_chi2 > UNEXPLAINED_CHI2:
            unexplained_note = _describe_residual(remaining) + f"; reduced chi-square {reduced_chi2:.2f}"
            if chosen is cal or remaining:
                verdict = "unexplained"
        # ties
        ties = []
        if chosen is not cal:
            for f in by_score:
                if f is chosen or f is cal or len(f.effects) != len(chosen.effects):
                    continue
                if f.stats.bic_eff - chosen.stats.bic_eff < TIE_MARGIN:
                    ties.append(f)
        tie_note = None
        if ties:
            other = ties[0]
            a, b = chosen.effects[0].id, other.effects[0].id
            tie_note = (f"{chosen.label} and {other.label} fit this recording equally well "
                        f"(BIC difference {other.stats.bic_eff - chosen.stats.bic_eff:.1f}); {a} depends on "
                        f"{_DEPENDS.get(a, '?')}, {b} on {_DEPENDS.get(b, '?')}: a recording that varies that "
                        f"would separate them")

        def rms(r):
            return {c: float(np.sqrt(np.mean(r[i * n:(i + 1) * n] ** 2)) * dg.sigma[c]) for i, c in enumerate(exp.channels)}

        candidates = []
        for f in by_score:
            candidates.append({"effect": f.label, "params": f.params_json(), "score": base_score - f.stats.bic_eff,
                               "bic_eff": f.stats.bic_eff, "chi2": f.stats.chi2, "n_params": f.stats.k})
        result = {
            "scenario": str(scenario.path), "recording": str(recording_path), "drive": exp.drive,
            "noise_sigma": dg.sigma,
            "autocorrelation_time_samples": dg.tau,
            "effective_samples": cal.stats.n_eff,
            "mismatch": [{k: m[k] for k in ("channel", "t_start_s", "t_end_s", "peak_sigma")} for m in mismatch],
            "mismatch_detail": mismatch,
            "verdict": verdict,
            "chosen": chosen.label,
            "chosen_params": chosen.params_json(),
            "chosen_score": base_score - chosen.stats.bic_eff,
            "candidates": candidates,
            "calibration": dict(zip(dg.nuis.names, map(float, chosen.x_nuis))),
            "rms_before": rms(r_nom), "rms_calibrated": rms(cal.residual), "rms_after": rms(chosen.residual),
            "remaining_mismatch": remaining,
            "unexplained": unexplained_note,
            "indistinguishable": tie_note,
            "simulations": dg.ev.count,
        }
        arrays = {"t": exp.recording.time_s, "recording": dict(exp.recording.channels), "nominal": sim_nom,
                  "r_before": r_nom, "r_after": chosen.residual, "sigma": dg.sigma, "channels": exp.channels}
        chosen_sims = dg.ev.many(dg._tasks([chosen.effects], [chosen.x_nuis]))
        arrays["fitted"] = chosen_sims[0]
    finally:
        dg.close()

    if validate_path is not None:
        result["validation"] = validate(scenario, validate_path, chosen.effects, dg.nuis, chosen.x_nuis, cal.x_nuis,
                                        drive)
    result["wall_time_s"] = time.perf_counter() - t_start
    return result, arrays


def validate(scenario: Scenario, path, effects, nuis: Nuisance, x_chosen, x_cal, drive="controller") -> dict:
    """The fitted model applied unchanged to a held-out recording: RMS per channel before
    (nominal twin), calibrated only, and after (calibration + fitted effects)."""
    exp = experiment(scenario, path, drive)
    sigma = {c: noise_sigma(exp.recording.channels[c]) for c in exp.channels}
    n = len(exp.recording.time_s)

    def rms_of(effs, x):
        sim = simulate(exp, effs, _with_nuisance(exp.spec, nuis, x))
        r = residuals(exp, sim, sigma)
        return {c: float(np.sqrt(np.mean(r[i * n:(i + 1) * n] ** 2)) * sigma[c]) for i, c in enumerate(exp.channels)}

    zero = np.zeros(len(nuis.names))
    return {"recording": str(path), "rms_before": rms_of([], zero), "rms_calibrated": rms_of([], x_cal),
            "rms_after": rms_of(effects, x_chosen)}


def report_markdown(result: dict) -> str:
    """The diagnosis in words a transmission engineer reads in a minute."""
    lines = [f"# Diagnosis of {Path(result['recording']).name}", ""]
    v = result["verdict"]
    if v == "none":
        lines.append("**Verdict: none.** After calibrating the rig's toleranced parameters the twin explains the "
                     "recording to the noise; no effect of the library earns its extra parameters.")
    elif v == "unexplained":
        lines.append(f"**Verdict: unexplained.** The best candidate ({result['chosen']}) still leaves structured "
                     f"residual: {result['unexplained']}. The missing physics is likely outside the library.")
    else:
        lines.append(f"**Verdict: {v}.** Evidence {result['chosen_score']:.0f} (effective BIC units over the calibrated "
                     f"twin; 10 is very strong).")
        params = {k: val for k, val in result["chosen_params"].items() if k != "options"}
        lines.append("")
        lines.append("Fitted parameters (1 sigma, inflated by the residual's autocorrelation time): " +
                     ", ".join(f"{k} = {val:.4g}" for k, val in params.items() if not k.endswith("_std") and
                               not isinstance(val, dict)) + (" " + ", ".join(
                                   f"({k} {val:.2g})" for k, val in params.items() if k.endswith("_std")) if params else ""))
    lines += ["", "## Where the nominal twin and the recording disagree", ""]
    if result["mismatch"]:
        lines.append("| channel | from (s) | to (s) | peak (sigma) |")
        lines.append("|---|---|---|---|")
        for m in result["mismatch"][:8]:
            lines.append(f"| {m['channel']} | {m['t_start_s']:.3f} | {m['t_end_s']:.3f} | {m['peak_sigma']:.1f} |")
    else:
        lines.append("Nowhere beyond the noise.")
    lines += ["", "Noise sigma estimated from the data: " + ", ".join(
        f"{c} {s:.3g}" for c, s in result["noise_sigma"].items()), ""]
    lines += ["## Fit", "", "| channel | RMS nominal | RMS calibrated | RMS refitted |", "|---|---|---|---|"]
    for c in result["rms_before"]:
        lines.append(f"| {c} | {result['rms_before'][c]:.4g} | {result['rms_calibrated'][c]:.4g} | "
                     f"{result['rms_after'][c]:.4g} |")
    if "validation" in result:
        val = result["validation"]
        lines += ["", f"Held-out recording {Path(val['recording']).name}, the fitted model applied unchanged:", "",
                  "| channel | RMS nominal | RMS calibrated | RMS refitted |", "|---|---|---|---|"]
        for c in val["rms_before"]:
            lines.append(f"| {c} | {val['rms_before'][c]:.4g} | {val['rms_calibrated'][c]:.4g} | "
                         f"{val['rms_after'][c]:.4g} |")
    if result.get("indistinguishable"):
        lines += ["", "**Cannot be told apart here:** " + result["indistinguishable"]]
    lines += ["", "## Candidates", "", "| model | score | parameters |", "|---|---|---|"]
    for c in result["candidates"][:6]:
        ps = ", ".join(f"{k}={val:.3g}" for k, val in c["params"].items() if isinstance(val, float) and not k.endswith("_std"))
        lines.append(f"| {c['effect']} | {c['score']:.1f} | {ps} |")
    lines += ["", "Calibration (relative change of each toleranced parameter): " +
              ", ".join(f"{k} {v:+.3%}" for k, v in result["calibration"].items()),
              "", f"{result['simulations']} twin simulations, {result.get('wall_time_s', 0):.1f} s."]
    return "\n".join(lines) + "\n"
