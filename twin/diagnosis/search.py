"""One diagnosis's search: calibration, screening of every effect variant, refits, pairs."""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import least_squares, lsq_linear

from twin.diagnosis.evaluate import FINE, LOCKS, Evaluator
from twin.diagnosis.experiment import experiment
from twin.diagnosis.measurement import fit_sensor, observe
from twin.diagnosis.params import (
    Fit,
    effects_builder,
    free_params,
    nuisance_for,
    screening_grid,
)
from twin.diagnosis.rules import (
    CALIBRATION_GN_STEPS,
    CONTROLLER_DELAY_SEARCH,
    NUISANCE_BOUND,
)
from twin.diagnosis.stats import (
    Stats,
    channel_sigma,
    channel_tau,
    effective_bic,
    noise_models,
    residuals,
    segment_masks,
)
from twin.effects import EFFECTS, EffectInstance, check_instance, variants
from twin.errors import TwinRunError
from twin.io.scenario import Scenario
from twin.sim.run import run


class Diagnosis:
    """One diagnosis: holds the experiment, the noise and the fits."""

    def __init__(self, scenario: Scenario, recording_path, *, jobs: int = 2, max_nfev: int = 4,
                 drive: str = "controller", fit_sensors: bool = False):
        self.scenario = scenario
        self.layout = scenario.layout
        self.exp = experiment(scenario, recording_path, drive)
        self.sigma = {c: channel_sigma(self.exp, c) for c in self.exp.channels}
        self.nuis = nuisance_for(self.layout)
        self.max_nfev = max_nfev
        self.ev = Evaluator(self.exp, self.layout, jobs=jobs)
        self.tau: dict | None = None
        # each sample's weight in every fit: 1 / sqrt(tau) of its channel once the noise structure
        # is known (set_noise), so that the fits minimise the chi-square the evidence is scored on
        self.weight = np.ones(len(self.exp.channels) * len(self.exp.recording.time_s))
        self.weighted = False
        self.noise: dict | None = None             # channel -> ArNoise, from set_noise
        self.J_cal: np.ndarray | None = None
        self.x_cal: np.ndarray | None = None
        # the measurement chain: priors from the recording, values refitted at every model's final
        # evaluation and held in between (screening, Jacobians)
        self.fit_sensors = fit_sensors   # estimate each model's sensors (twin.diagnosis.measurement)
        self.sensor_prior = self.exp.sensor_priors()
        self.sensor = self.exp.sensor_means()
        # the rig's speed loop: changes to the documented controller (choose_controller_delay)
        self.control: dict = {}
        self.controller_choice: dict = {}
        # per-sample noise sigma: the data's own, inflated at the engagements (set_event_allowance)
        self.sigma_t = {c: np.full(len(self.exp.recording.time_s), s) for c, s in self.sigma.items()}

    def close(self):
        self.ev.close()

    # -- evaluation helpers --
    def _tasks(self, effects_list, x_list, nuis_idx=None, *, fine=False):
        idx = list(range(len(self.nuis.names)) if nuis_idx is None else nuis_idx)
        return [([e.to_json() for e in effs], idx, list(map(float, x)), dict(self.sensor), fine, dict(self.control))
                for effs, x in zip(effects_list, x_list)]

    def set_noise(self, r: np.ndarray) -> None:
        """The noise structure from a residual: each channel's integrated autocorrelation time by
        batch means (what the evidence is deflated by), and its AR model (reported)."""
        self.noise = noise_models(self.exp, r)
        self.tau = channel_tau(self.exp, r)
        n = len(self.exp.recording.time_s)
        self.weight = np.concatenate([np.full(n, 1.0 / math.sqrt(self.tau[c])) for c in self.exp.channels])
        self.weighted = True

    def cost(self, fit: Fit) -> float:
        """What every fit minimises: the chi-square of the residual, each channel's divided by its
        autocorrelation time (the effective chi-square of the evidence), plus every prior."""
        rw = fit.residual * self.weight
        return float(rw @ rw + fit.prior @ fit.prior + fit.sensor_prior @ fit.sensor_prior)

    def _cost(self, r: np.ndarray, prior: np.ndarray) -> float:
        rw = r * self.weight
        return float(rw @ rw + prior @ prior)

    def set_event_allowance(self, segments: list[list[tuple[float, float]]], amplitude: dict) -> None:
        """Inflate each channel's noise sigma to sigma sqrt(1 + A_j^2) inside segment j of every
        engagement (stats.engagement_segments): the residual a model-form difference of the event
        leaves there (``amplitude``: channel -> A_j per segment, in noise sigmas, measured on rigs
        that differ from the twin in form; a missing channel or segment is not inflated)."""
        masks = segment_masks(self.exp.recording.time_s, segments)
        for c, s in self.sigma.items():
            a = amplitude.get(c, ())
            a = (a,) if isinstance(a, (int, float)) else tuple(a)
            scale = np.ones(len(self.exp.recording.time_s))
            for mask, aj in zip(masks, a):
                scale[mask] = math.sqrt(1.0 + aj**2)
            self.sigma_t[c] = s * scale

    def sensed(self, sim: dict | None) -> tuple[np.ndarray, np.ndarray, dict | None]:
        """Every channel's sensor refitted to a simulation's own channels: (normalized residual,
        sensor prior residual, channel -> SensorFit); a faulted run keeps the held sensors."""
        if sim is None or FINE not in sim or not self.fit_sensors:
            return residuals(self.exp, sim, self.sigma_t), np.zeros(0), None
        t_fine, ys = sim[FINE]
        rec = self.exp.recording
        rs, ps, fits = [], [], {}
        for c in self.exp.channels:
            fit, r, p = fit_sensor(c, t_fine, ys[c], rec.time_s, rec.channels[c], self.sigma_t[c],
                                   self.sensor_prior[c], start=self.sensor[c][:4])
            rs.append(r)
            ps.append(p)
            fits[c] = fit
        return np.concatenate(rs), np.concatenate(ps), fits

    def observed(self, fits: dict | None, sim: dict) -> dict:
        """A simulation's channels as the fitted sensors read them (for the plots)."""
        if fits is None or FINE not in sim:
            return {c: sim[c] for c in self.exp.channels}
        t_fine, ys = sim[FINE]
        return {c: observe(t_fine, ys[c], self.exp.recording.time_s, fits[c].params()[:4], fits[c].center)
                for c in self.exp.channels}

    def _prior(self, x, nuis_idx=None):
        idx = list(range(len(self.nuis.names)) if nuis_idx is None else nuis_idx)
        return np.array([xi / self.nuis.sigma[i] for xi, i in zip(x, idx)])

    def _stats(self, fit: Fit) -> Stats:
        k = len(fit.free) + len(fit.x_nuis) + len(fit.sensor_prior)
        return effective_bic(self.exp, fit.residual, np.concatenate([fit.prior, fit.sensor_prior]), k, self.tau)

    # -- stages --
    def choose_controller_delay(self) -> None:
        """A sampled controller's computation delay, chosen from the data among the documented
        delay and its neighbours (a datasheet's "one sample" may count the output stage or not):
        the nominal twin at each, the least chi-square taken. Kept for every later model."""
        ctl = self.exp.spec.controller
        if not ctl.discrete or self.exp.drive != "controller":
            return
        doc = ctl.delay_samples
        delays = [d for d in range(doc - CONTROLLER_DELAY_SEARCH, doc + CONTROLLER_DELAY_SEARCH + 1) if d >= 0]
        x0 = np.zeros(len(self.nuis.names))
        tasks = self._tasks([[]] * len(delays), [x0] * len(delays))
        for task, d in zip(tasks, delays):
            task[-1]["delay_samples"] = d
        chi2 = {}
        for d, sim in zip(delays, self.ev.many(tasks)):
            if sim is not None:
                r = residuals(self.exp, sim, self.sigma_t)
                chi2[d] = float(r @ r)
        if not chi2:
            return
        best = min(chi2, key=lambda d: (chi2[d], abs(d - doc)))
        self.control = {"delay_samples": best}
        self.controller_choice = {"sample_rate_hz": ctl.sample_rate_hz, "documented_delay_samples": doc,
                                  "delay_samples": best, "chi2_nominal_by_delay": {str(d): c for d, c in chi2.items()}}

    def nominal(self) -> Fit:
        """The nominal twin, with its own sensors fitted. A fault here is the twin's, not a
        candidate's: it is raised (TwinRunError), never scored."""
        x0 = np.zeros(len(self.nuis.names))
        (sim,) = self.ev.many(self._tasks([[]], [x0], fine=True))
        if sim is None:
            run(self.exp.spec)   # raises the fault with its message
            raise TwinRunError("the nominal twin's run faulted")
        r, sp, fits = self.sensed(sim)
        if fits is not None:
            self.sensor = {c: f.params() for c, f in fits.items()}
        fit = Fit("none", [], [], x0, r, np.zeros(0), {}, sensor=fits, sensor_prior=sp)
        fit.sim = self.observed(fits, sim)
        fit.locks = sim[LOCKS]
        return fit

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
            return np.concatenate([residuals(self.exp, sim, self.sigma_t) * self.weight, self._prior(p[nz:], names)])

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

        lo = np.concatenate([[b[0] for b in bounds_z], [-NUISANCE_BOUND] * len(x0)])
        hi = np.concatenate([[b[1] for b in bounds_z], [NUISANCE_BOUND] * len(x0)])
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
        w = self.weight[:, None]
        self.J_cal = np.asarray(sol.jac)[:n] / w   # d(normalized residual) / d(x), at x_cal
        x, r, prior = sol.x, sol.fun[:n] / self.weight, sol.fun[n:]
        return self._converge(x, r, prior)

    def reweight(self, cal: Fit) -> Fit:
        """The calibration re-converged, through its Jacobian, under the weights of the noise
        structure now known (set_noise): every later fit minimises the evidence's chi-square, so
        the calibration they are compared with must too."""
        x = cal.x_nuis
        (sim,) = self.ev.many(self._tasks([[]], [x]))
        return self._converge(x, residuals(self.exp, sim, self.sigma_t), self._prior(x))

    def _converge(self, x, r, prior) -> Fit:
        # Gauss-Newton steps through the calibration's Jacobian, each re-simulated and kept only if
        # better: the calibration must be converged as far as the candidates' linear re-adjustment
        # can take it, or a candidate would gain evidence from the calibration instead of its physics
        for _ in range(CALIBRATION_GN_STEPS):
            self.x_cal = x
            _, _, x_try = self._project(r, [])
            (sim,) = self.ev.many(self._tasks([[]], [x_try]))
            r_try = residuals(self.exp, sim, self.sigma_t)
            p_try = self._prior(x_try)
            if self._cost(r_try, p_try) >= self._cost(r, prior) - 1e-6:
                break
            x, r, prior = x_try, r_try, p_try
        self.x_cal = x
        (sim,) = self.ev.many(self._tasks([[]], [x], fine=True))
        r, sp, fits = self.sensed(sim)
        if fits is not None:
            self.sensor = {c: f.params() for c, f in fits.items()}
        return Fit("none", [], [], x, r, prior, {}, sensor=fits, sensor_prior=sp)

    def _taken(self, variants_) -> list[int]:
        """Calibration parameters an effect takes over (it changes them itself, with no prior)."""
        taken = {name for eid, opts in variants_ for name in EFFECTS[eid].replaces_nuisance(opts)}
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
        A = np.vstack([J * self.weight[:, None], np.diag(1 / sig)])
        b = np.concatenate([r_sim * self.weight, x[keep] / sig])
        # within the calibration's bounds: a linear step must not take a parameter where the twin
        # would never be simulated (a negative damping, a capacity of zero)
        step = lsq_linear(A, -b, bounds=(-NUISANCE_BOUND - x[keep], NUISANCE_BOUND - x[keep]), method="bvls")
        dx = step.x
        x[keep] += dx
        return r_sim + J @ dx, x[keep] / sig, x

    def _x_for_sim(self, taken: list[int]) -> np.ndarray:
        x = self.x_cal.copy()
        x[taken] = 0.0
        return x

    def fit_candidate(self, variants_: list[tuple[str, dict]], start: list[dict]) -> Fit:
        """Fit one or more effects (each (id, options), started at ``start`` values), with the
        calibration re-adjusted through its Jacobian at every evaluation."""
        free = [(i, name) for i, (eid, _) in enumerate(variants_) for name in free_params(eid)]
        fixed = [{p.name: start[i].get(p.name, p.default) for p in EFFECTS[eid].params if p.name not in free_params(eid)}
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

        effects_fn = effects_builder(variants_, free, fixed, self.layout)

        cache = {}

        def evaluate(points):
            todo = [p for p in points if tuple(np.round(p, 12)) not in cache]
            sims = self.ev.many(self._tasks([effects_fn(p) for p in todo], [x_sim] * len(todo)))
            for p, sim in zip(todo, sims):
                r, prior, _ = self._project(residuals(self.exp, sim, self.sigma_t), taken)
                cache[tuple(np.round(p, 12))] = np.concatenate([r * self.weight, prior])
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
        (sim,) = self.ev.many(self._tasks([effects], [x_sim], fine=True))
        r_sensed, sp, fits = self.sensed(sim)
        r, prior, x = self._project(r_sensed, taken)
        # parameter uncertainty: Gauss-Newton covariance of the weighted residual (each channel's
        # chi-square deflated by its autocorrelation time; unweighted, inflated by the largest)
        std = {}
        try:
            J = np.asarray(sol.jac)[:n]
            cov = np.linalg.pinv(J.T @ J) * (1.0 if self.weighted else max(self.tau.values()))
            for j, (i, name) in enumerate(free):
                p = EFFECTS[variants_[i][0]].param(name)
                sd = math.sqrt(max(cov[j, j], 0.0))
                std[(i, name)] = float(effects[i].values[name] * math.log(10) * sd) if p.log else float(sd)
        except (np.linalg.LinAlgError, ValueError):
            pass
        return Fit("+".join(e.label() for e in effects), effects, free, x, r, prior, std, sensor=fits,
                   sensor_prior=sp)

    def screen(self) -> list[tuple[float, str, dict, dict]]:
        """Every effect variant on its grid, calibration re-adjusted linearly: (chi2, id, options, values)."""
        jobs = []
        for eid, eff in EFFECTS.items():
            for opts in variants(eff, self.layout):
                taken = self._taken([(eid, opts)])
                grid = screening_grid(eid)
                # an effect on calibration parameters also starts where the calibration put them
                start = eff.values_from_nuisance([self.x_cal[self.nuis.names.index(n)]
                                                  for n in eff.replaces_nuisance(opts)])
                if start is not None:
                    grid = grid + [start]
                for vals in grid:
                    inst = check_instance(EffectInstance(eid, vals, opts), self.layout, "diagnosis", eid)
                    jobs.append((eid, opts, vals, inst, taken))
        sims = self.ev.many(self._tasks([[j[3]] for j in jobs], [self._x_for_sim(j[4]) for j in jobs]))
        if jobs and all(sim is None for sim in sims):
            raise TwinRunError(f"every one of the {len(jobs)} candidate runs of the diagnosis faulted (MuJoCo warning or "
                               "non-finite state); no verdict can be scored")
        out = []
        for (eid, opts, vals, _, taken), sim in zip(jobs, sims):
            r, prior, _ = self._project(residuals(self.exp, sim, self.sigma_t), taken)
            out.append((self._cost(r, prior), eid, opts, vals))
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
        fixed = [{k: v for k, v in e.values.items() if k not in free_params(e.id)} for e in fit.effects]
        taken = self._taken(variants_)
        idx = [i for i in range(len(self.nuis.names)) if i not in taken]

        effects_fn = effects_builder(variants_, free, fixed, self.layout)

        sol = self._least_squares(effects_fn, np.array(z0, dtype=float), fit.x_nuis[idx], idx, bounds)
        n = len(self.exp.channels) * len(self.exp.recording.time_s)
        nz = len(z0)
        x = np.zeros(len(self.nuis.names))
        x[idx] = sol.x[nz:]
        effects = effects_fn(sol.x[:nz])
        (sim,) = self.ev.many(self._tasks([effects], [x], fine=True))
        r, sp, fits = self.sensed(sim)
        new = Fit(fit.label, effects, free, x, r, sol.fun[n:], dict(fit.param_std), sensor=fits, sensor_prior=sp)
        return new if self.cost(new) < self.cost(fit) else fit

    def drop_one(self, fit: Fit) -> list[float]:
        """Cost (:meth:`cost`, without the sensors' priors) of a multi-effect fit with each effect
        removed in turn (others unchanged)."""
        out = []
        for k in range(len(fit.effects)):
            rest = [e for j, e in enumerate(fit.effects) if j != k]
            variants_ = [(e.id, dict(e.options)) for e in rest]
            taken = self._taken(variants_)
            (sim,) = self.ev.many(self._tasks([rest], [self._x_for_sim(taken)]))
            r, prior, _ = self._project(residuals(self.exp, sim, self.sigma_t), taken)
            out.append(self._cost(r, prior))
        return out
