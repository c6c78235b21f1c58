"""One segment of a log diagnosed: the calibration fitted, every effect variant screened, the best
ones refitted, each model's evidence against the calibrated nominal twin.

**Noise.** Each compared signal's noise sigma is the RMS of the calibrated nominal twin's residual
on it in this segment (at least the signal's own noise, from its first differences): the twin's
model-form residual, not the sensor's quantisation, sets the floor a log is compared against. A
model's log-likelihood is then that of a Gaussian of unknown sigma per signal, -1/2 n_eff ln(RSS),
with n_eff = n / tau, tau the residual's integrated autocorrelation time by batch means
(:func:`residual_time`). A model's **evidence** against the calibrated nominal twin (re-adjusted
linearly as the candidate is) is D = sum over signals of n_eff ln(RSS_nominal / RSS_model), plus the change of its
calibration priors' chi-square; its BIC gain is D - k ln N_eff for k effect parameters.

**Calibration** (:meth:`SegmentFit.calibrate`): least squares over the parameters of
:func:`twin.diagnosis.log_model.calibration_params` with their priors, each evaluation refitting
every signal's age (:func:`twin.diagnosis.log_model.fit_ages`), the Jacobian by forward
differences, simulated in parallel. Candidates re-adjust it linearly through that Jacobian
(bounded), as the recording's diagnosis does (:mod:`twin.diagnosis.search`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import lsq_linear
from scipy.stats import chi2 as chi2_dist

from twin.diagnosis import log_model as lm
from twin.diagnosis.noise import MAX_ORDER, fit_ar
from twin.diagnosis.params import free_params
from twin.diagnosis.stats import noise_sigma
from twin.effects import (
    EFFECTS,
    EffectInstance,
    apply_effects,
    check_instance,
    variants,
)
from twin.progress import NULL
from twin.sim.workers import map_tasks, worker_pool

CAL_STEP = 0.05         # forward-difference step of the calibration, in prior sigmas
CAL_ITERS = 4           # Gauss-Newton iterations of the calibration
TRIAL_STEPS = (1.0, 0.5, 0.25, 0.1)   # each iteration tries these shares of its Gauss-Newton step at once
FAULT_RESIDUAL = 1e3    # a faulted run's normalized residual, per sample
CONSISTENCY_ALPHA = 0.01  # estimates disagree across segments below this p-value


def residual_time(r: np.ndarray) -> float:
    """A short residual's integrated autocorrelation time in samples: the larger of its AR model's
    (:func:`twin.diagnosis.noise.fit_ar`) and batch means over batches of 2 to n/8 samples; at most
    n/2 (two effective samples)."""
    r = np.asarray(r, dtype=float)
    n = len(r)
    if n < 4 or float(np.var(r)) <= 0:
        return 1.0
    tau = fit_ar(r, max_order=max(1, min(MAX_ORDER, n // 4))).integrated_time()   # lags shorter than the residual
    var = float(np.var(r))
    for b in (2, 3, 5, 8, 12, 20, 30, 50):
        m = n // b
        if m < 8:
            break
        means = r[:m * b].reshape(m, b).mean(axis=1)
        tau = max(tau, b * float(np.var(means)) / var)
    return float(min(max(tau, 1.0), n / 2))


def gauss_newton(evaluate, z0, lo, hi, steps, *, iters: int):
    """Bounded Gauss-Newton on residual vectors: ``evaluate(points, ages)`` gives a batch (run in
    parallel) of (residual, signal ages), each point's ages refitted, or held at ``ages`` if given.
    At each iteration the Jacobian by forward differences (``steps``) with the signals' ages held
    at the point's (a refitted age jumps by its tolerance and would give its derivative noise that
    reads as information), the bounded linear step, and TRIAL_STEPS of it tried at once, the best
    kept if it lowers the cost (else stop). Returns (z, residual at z, Jacobian at z)."""
    z = np.clip(np.asarray(z0, dtype=float), lo, hi)
    ((f, ages),) = evaluate([z], None)
    cost = float(f @ f)

    def jacobian(z, f):
        pts = []
        for i in range(len(z)):
            q = z.copy()
            q[i] = q[i] + steps[i] if q[i] + steps[i] <= hi[i] else q[i] - steps[i]
            pts.append(q)
        cols = [c for c, _ in evaluate(pts, ages)]
        return np.column_stack([(c - f) / (q[i] - z[i]) for i, (q, c) in enumerate(zip(pts, cols))])

    J = jacobian(z, f)
    for _ in range(iters):
        s = lsq_linear(J, -f, bounds=(lo - z, hi - z), method="bvls").x
        trials = [np.clip(z + a * s, lo, hi) for a in TRIAL_STEPS]
        fs = evaluate(trials, None)
        costs = [float(x @ x) for x, _ in fs]
        k = int(np.argmin(costs))
        if not costs[k] < cost - 1e-9 * max(cost, 1.0):
            break
        z, (f, ages), cost = trials[k], fs[k], costs[k]
        J = jacobian(z, f)
    return z, f, J


def consistency(estimates: list[tuple[float, float]]) -> dict:
    """The weighted mean of per-segment estimates (value, 1 sigma) and the chi-square test of their
    agreement: {'value', 'std', 'chi2', 'dof', 'p', 'n', 'agree'}; estimates without a finite
    positive sigma are left out."""
    est = [(v, s) for v, s in estimates if math.isfinite(v) and math.isfinite(s) and s > 0]
    if not est:
        return {"value": None, "std": None, "chi2": None, "dof": 0, "p": None, "n": 0, "agree": None}
    v = np.array([e[0] for e in est])
    w = 1.0 / np.array([e[1] for e in est]) ** 2
    mean = float(np.sum(w * v) / np.sum(w))
    chi2 = float(np.sum(w * (v - mean) ** 2))
    dof = len(est) - 1
    p = float(chi2_dist.sf(chi2, dof)) if dof > 0 else None
    return {"value": mean, "std": float(1.0 / math.sqrt(np.sum(w))), "chi2": chi2, "dof": dof, "p": p, "n": len(est),
            "agree": None if p is None else bool(p >= CONSISTENCY_ALPHA)}


class Evaluator:
    """Twin runs over segments, in worker processes where ``jobs`` > 1."""

    def __init__(self, scenario, *, jobs: int = 1):
        lm.set_base(scenario.spec)
        self.count = 0
        self.progress = NULL
        self.pool = worker_pool(jobs, lm.init_worker, (str(scenario.path),)) if jobs > 1 else None

    def close(self):
        if self.pool is not None:
            self.pool.shutdown()

    def many(self, tasks: list) -> list:
        self.count += len(tasks)
        if len(tasks) == 1 or self.pool is None:
            return [lm.sim_task(t) for t in tasks]
        return map_tasks(self.pool, lm.sim_task, tasks)


PROFILE_POINTS = 8       # a refitted variant's evidence profile: this many values across its first parameter's range


def profile_grid(eid: str) -> list[float]:
    """The values of a variant's evidence profile: PROFILE_POINTS across its first free parameter's
    bounds, evenly on its fitting scale (log-spaced for a log parameter), every segment the same."""
    p = EFFECTS[eid].param(free_params(eid)[0])
    if p.log:
        return [float(v) for v in np.geomspace(max(p.lower, 1e-12), p.upper, PROFILE_POINTS)]
    return [float(v) for v in np.linspace(p.lower, p.upper, PROFILE_POINTS)]


def peak(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """The maximum of a profile y(x) (an evidence in -2 ln L units) and its 1 sigma, where it has
    fallen by 1: the parabola through the best point and its neighbours, (x, y, sigma); at an edge,
    or where the profile is not curved down, the best point with an infinite sigma."""
    j = int(np.argmax(y))
    if 0 < j < len(x) - 1:
        a, b, c = np.polyfit(x[j - 1:j + 2], y[j - 1:j + 2], 2)
        if a < 0:
            xv = float(min(max(-b / (2 * a), x[j - 1]), x[j + 1]))
            return xv, float(max(np.polyval([a, b, c], xv), y[j])), float(math.sqrt(-1.0 / a))
    return float(x[j]), float(y[j]), math.inf


def screening_values(eid: str) -> list[dict]:
    """A screening grid of few runs: the first free parameter's faintest and strongest grid values,
    the others at their first (or default)."""
    out = [{}]
    for j, name in enumerate(free_params(eid)):
        p = EFFECTS[eid].param(name)
        grid = list(p.grid or (p.default,))
        vals = [grid[0], grid[-1]] if j == 0 and len(grid) > 1 else [grid[0]]
        out = [dict(c, **{name: float(v)}) for c in out for v in vals]
    return out


def candidate_variants(spec) -> list[tuple[str, dict]]:
    """Every effect of the library with every combination of its options, for the run ``spec``
    (a scenario's), but those whose physics leaves it unchanged or cannot be built on it (an inertia
    error on a member without inertia of its own, a compliant coupling with no rotor to split off)."""
    out = []
    for eid, eff in EFFECTS.items():
        for opts in variants(eff, spec.layout):
            inst = check_instance(EffectInstance(eid, screening_values(eid)[-1], opts), spec.layout, "diagnosis", eid)
            try:
                changed = eff.output_only or apply_effects(spec, [inst]) != spec
            except ValueError:
                changed = False
            if changed:
                out.append((eid, opts))
    return out


def variant_key(eid: str, opts: dict) -> str:
    return EffectInstance(eid, {}, opts).label()


@dataclass
class ModelFit:
    """One model fitted on one segment."""

    key: str                         # 'none' or the variant's label
    effects: list
    z: np.ndarray                    # the calibration, in fitting units
    ages: dict
    rss: dict                        # signal -> sum of squared normalized residuals
    prior: float                     # chi-square of the calibration priors
    evidence: float = 0.0            # D against the calibrated nominal twin (module docstring)
    param_std: dict = field(default_factory=dict)   # effect parameter -> 1 sigma
    residual: dict | None = None     # signal -> residual (rad/s), where kept
    sim: dict | None = None


class SegmentFit:
    """The diagnosis of one segment (module docstring)."""

    def __init__(self, sd, layout, base_spec, ev: Evaluator, *, ages: dict | None = None):
        self.sd, self.layout, self.ev = sd, layout, ev
        self.fixed_ages = ages      # every signal's age held here (a steady stretch's), else fitted
        self.params = lm.calibration_params(sd, layout, base_spec)
        self.has_prior = np.array([p.prior for p in self.params])
        self.lo = np.array([p.lo for p in self.params])
        self.hi = np.array([p.hi for p in self.params])
        self.floor = {q: max(noise_sigma(y), 1e-6) if len(y) > 2 else 1e-6 for q, _, _, y, _ in sd.channels}
        self.sigma = dict(self.floor)
        self.tau = {q: 1.0 for q in self.floor}
        self.n = {q: len(c[2]) for q, c in zip(self.floor, sd.channels)}
        self.cal: ModelFit | None = None
        self.base: ModelFit | None = None
        self.J: np.ndarray | None = None
        self.z_std: np.ndarray | None = None
        self.note = ""

    # -- residuals --
    def values(self, z) -> dict:
        return lm.values_of(self.params, z)

    def task(self, z, effects=()):
        return (self.sd, self.values(z), [e.to_json() for e in effects])

    def residuals(self, sim, effects=(), ages: dict | None = None) -> tuple[dict, dict]:
        """signal -> normalized residual, signal -> its age beyond the effects' delays, in [0, hold]
        (refitted, or held at ``ages``)."""
        if sim is None:
            return ({q: np.full(len(c[2]), FAULT_RESIDUAL) for q, c in zip(self.floor, self.sd.channels)},
                    {q: 0.0 for q in self.floor} if ages is None else dict(ages))
        extra = lm.extra_delays(effects, self.sd)
        ages = ages if ages is not None else self.fixed_ages
        if ages is not None:
            return {ch[0]: (ch[3] - lm.predict(sim, ch, ages[ch[0]] + extra.get(ch[0], 0.0))) / self.sigma[ch[0]]
                    for ch in self.sd.channels}, dict(ages)
        total, res = lm.fit_ages(sim, self.sd, extra, self.sigma)
        return res, {q: a - extra.get(q, 0.0) for q, a in total.items()}

    def _prior_rows(self, z) -> np.ndarray:
        return np.asarray(z)[self.has_prior]

    def model_fit(self, key, effects, z, sim, *, keep: bool = False) -> ModelFit:
        res, ages = self.residuals(sim, effects)
        rss = {q: float(r @ r) for q, r in res.items()}
        pr = self._prior_rows(z)
        fit = ModelFit(key, list(effects), np.asarray(z, dtype=float), ages, rss, float(pr @ pr))
        if keep:
            fit.residual = {q: r * self.sigma[q] for q, r in res.items()}
            fit.sim = sim
        return fit

    def evidence(self, fit: ModelFit) -> float:
        base = self.base
        d = sum(self.n[q] / self.tau[q] * math.log(max(base.rss[q], 1e-300) / max(fit.rss[q], 1e-300))
                for q in base.rss)
        return float(d + base.prior - fit.prior)

    def sandwich(self, J: np.ndarray, prior: np.ndarray) -> np.ndarray:
        """The covariance of fitted parameters from the Jacobian J of the normalized residual (rows in
        signal order) and the priors' information ``prior``, each signal's rows correlated over its
        autocorrelation time: A^-1 (sum_c tau_c J_c^T J_c + prior) A^-1, A = J^T J + prior."""
        A = J.T @ J + prior
        B = prior.copy()
        i = 0
        for q, n in self.n.items():
            Jc = J[i:i + n]
            B = B + self.tau[q] * (Jc.T @ Jc)
            i += n
        Ai = np.linalg.pinv(A)
        return Ai @ B @ Ai

    def n_eff(self) -> float:
        return float(sum(self.n[q] / self.tau[q] for q in self.n))

    # -- the calibration --
    def calibrate(self, *, iters: int = CAL_ITERS) -> ModelFit:
        z0 = np.zeros(len(self.params))
        cache = {}

        def sims(points):
            todo = [p for p in points if tuple(np.round(p, 12)) not in cache]
            for p, sim in zip(todo, self.ev.many([self.task(p) for p in todo])):
                cache[tuple(np.round(p, 12))] = sim
            return [cache[tuple(np.round(p, 12))] for p in points]

        def evaluate(points, ages):
            out = []
            for z, sim in zip(points, sims(points)):
                res, a = self.residuals(sim, (), ages)
                out.append((np.concatenate([*res.values(), self._prior_rows(z)]), a))
            return out

        # first the nominal twin's own residual sets each signal's weight (its RMS) ...
        (sim0,) = sims([z0])
        res0, _ = self.residuals(sim0)
        self.sigma = {q: max(self.floor[q], float(np.sqrt(np.mean((r * self.sigma[q]) ** 2)))) for q, r in res0.items()}
        z, _, jac = gauss_newton(evaluate, z0, self.lo, self.hi, np.full(len(z0), CAL_STEP), iters=iters)
        (sim,) = sims([z])
        res, _ = self.residuals(sim)
        # ... then the calibrated twin's: the noise every model is compared against
        old = dict(self.sigma)
        self.sigma = {q: max(self.floor[q], float(np.sqrt(np.mean((r * old[q]) ** 2)))) for q, r in res.items()}
        n = sum(self.n.values())
        scale = np.concatenate([np.full(self.n[q], old[q] / self.sigma[q]) for q in self.n])
        self.J = jac[:n] * scale[:, None]
        self.cal = self.model_fit("none", [], z, sim, keep=True)
        self.tau = {q: residual_time(self.cal.residual[q] / self.sigma[q]) for q in self.n}
        # the nominal twin re-adjusted linearly as every candidate is: the evidence's baseline (what
        # the linear re-adjustment gains by itself is no candidate's)
        self.base = self.cal
        self.base = self.candidate("none", [], sim)
        prior = np.diag(self.has_prior.astype(float))
        try:
            cov = self.sandwich(self.J, prior)
            self.z_std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
        except (np.linalg.LinAlgError, ValueError):
            self.z_std = np.full(len(z), np.nan)
        return self.cal

    def calibration(self) -> dict:
        """Each calibration parameter's value and 1 sigma (:meth:`sandwich`, with the priors)."""
        out = {}
        for p, zi, si in zip(self.params, self.cal.z, self.z_std):
            v = p.value(zi)
            d = p.scale * v if p.kind == "slope" else p.scale
            out[p.name] = {"value": v, "std": float(abs(d) * si), "kind": p.kind, "clutch": p.clutch,
                           "prior_std": abs(d) if p.prior else None}
        return out

    def project(self, res: dict, effects) -> tuple[float, dict, np.ndarray]:
        """A candidate run at the calibration (its residual ``res``) with the calibration re-adjusted
        linearly, in bounds: (prior chi-square, signal -> RSS, z)."""
        r = np.concatenate([res[q] for q in self.n])
        z = self.cal.z
        sel = self.has_prior
        A = np.vstack([self.J, np.diag(sel.astype(float))[sel]])
        b = np.concatenate([r, z[sel]])
        step = lsq_linear(A, -b, bounds=(self.lo - z, self.hi - z), method="bvls")
        r2 = r + self.J @ step.x
        z2 = z + step.x
        out, i = {}, 0
        for q in self.n:
            out[q] = float(r2[i:i + self.n[q]] @ r2[i:i + self.n[q]])
            i += self.n[q]
        pr = z2[sel]
        return float(pr @ pr), out, z2

    def candidate(self, key, effects, sim) -> ModelFit:
        res, ages = self.residuals(sim, effects)
        prior, rss, z = self.project(res, effects)
        fit = ModelFit(key, list(effects), z, ages, rss, prior)
        fit.evidence = self.evidence(fit)
        return fit

    # -- screening and refits --
    def screen_all(self, jobs: list[tuple[str, dict, dict]]) -> dict[tuple, ModelFit]:
        """Every (effect id, options, values) of ``jobs`` at the calibration, re-adjusted linearly:
        (variant key, sorted values) -> its fit. An effect on measured channels alone needs no run."""
        insts = [check_instance(EffectInstance(eid, vals, opts), self.layout, "diagnosis", eid)
                 for eid, opts, vals in jobs]
        physics = [inst for inst in insts if not EFFECTS[inst.id].output_only]
        sims = iter(self.ev.many([self.task(self.cal.z, [inst]) for inst in physics]))
        out = {}
        for (eid, opts, vals), inst in zip(jobs, insts):
            sim = self.cal.sim if EFFECTS[eid].output_only else next(sims)
            key = variant_key(eid, opts)
            out[(key, tuple(sorted(vals.items())))] = self.candidate(key, [inst], sim)
        return out

    def profile(self, eid: str, opts: dict, values: dict, grid: list[float]) -> list[ModelFit]:
        """A variant's fit at every value of ``grid`` of its first free parameter (the others at
        ``values``), the calibration re-adjusted linearly at each: its evidence profile."""
        name = free_params(eid)[0]
        insts = [check_instance(EffectInstance(eid, dict(values, **{name: float(v)}), opts), self.layout, "diagnosis",
                                eid) for v in grid]
        if EFFECTS[eid].output_only:
            sims = [self.cal.sim] * len(insts)
        else:
            sims = self.ev.many([self.task(self.cal.z, [inst]) for inst in insts])
        return [self.candidate(variant_key(eid, opts), [inst], sim) for inst, sim in zip(insts, sims)]

    def linear_step(self, r: np.ndarray) -> np.ndarray:
        z = self.cal.z
        sel = self.has_prior
        A = np.vstack([self.J, np.diag(sel.astype(float))[sel]])
        b = np.concatenate([r, z[sel]])
        return lsq_linear(A, -b, bounds=(self.lo - z, self.hi - z), method="bvls").x

    def at(self, effects, z=None, *, keep: bool = True) -> ModelFit:
        """One model simulated at calibration z (default: the calibrated one), not re-adjusted."""
        z = self.cal.z if z is None else z
        (sim,) = self.ev.many([self.task(z, effects)])
        fit = self.model_fit("+".join(e.label() for e in effects) or "none", effects, z, sim, keep=keep)
        return fit
