"""Diagnosis: where and how a recording disagrees with the twin, which physics the twin left out,
that physics added and refitted, and the fit shown to improve, with honest statistics.

The steps (docs/diagnosis.md, "The method"):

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

import time

import numpy as np

from twin.diagnosis.evaluate import simulate
from twin.diagnosis.experiment import experiment
from twin.diagnosis.params import Nuisance, with_nuisance
from twin.diagnosis.rules import (
    EVIDENCE_MIN,
    PAIR_RELATIVE,
    PAIR_TOP,
    REFINE_TOP,
    TIE_MARGIN,
    UNEXPLAINED_CHI2,
    UNEXPLAINED_FRACTION,
    UNEXPLAINED_MIN_S,
    UNEXPLAINED_SIGMA,
)
from twin.diagnosis.search import Diagnosis
from twin.diagnosis.stats import channel_tau, locate, noise_sigma, residuals
from twin.effects import EFFECTS
from twin.io.scenario import Scenario
from twin.progress import progress_of


def _describe_residual(windows: list[dict]) -> str:
    if not windows:
        return "no window exceeds the noise"
    parts = []
    for w in windows[:3]:
        parts.append(f"{w['channel']} {w['t_start_s']:.3f}-{w['t_end_s']:.3f} s, peak {w['peak_sigma']:.1f} sigma, "
                     f"mean {w['mean_residual']:+.2f} sigma, dominant {w['dominant_frequency_hz']:.1f} Hz")
    return "; ".join(parts)


def _depends(eid: str) -> str:
    """What separates two effects that fit equally well: a change of condition one depends on."""
    return EFFECTS[eid].separated_by if eid in EFFECTS else "?"


def diagnose(scenario: Scenario, recording_path, *, validate_path=None, jobs: int = 2,
             max_nfev: int = 4, drive: str = "controller", progress=None) -> tuple[dict, dict]:
    """The whole diagnosis: (what diagnosis.json holds, arrays for the plots). ``progress``
    (:mod:`twin.progress`) counts its stages and, within them, the batches of simulations."""
    t_start = time.perf_counter()
    dg = Diagnosis(scenario, recording_path, jobs=jobs, max_nfev=max_nfev, drive=drive)
    stages = progress_of(progress).task("diagnosis", total=7 + (validate_path is not None), unit="stage")
    dg.ev.progress = progress_of(progress)
    try:
        exp = dg.exp
        sim_nom, r_nom = dg.nominal()
        mismatch = locate(exp, r_nom)
        stages.update(1, done="nominal", simulations=dg.ev.count)
        # noise structure: the autocorrelation of the calibrated twin's residual, refined below with
        # the best model's (the whitest plausible residual)
        dg.tau = {c: 1.0 for c in exp.channels}
        cal = dg.calibrate()
        dg.tau = channel_tau(exp, cal.residual)
        stages.update(1, done="calibration", simulations=dg.ev.count)
        screened = sorted(dg.screen(), key=lambda s: s[0])
        stages.update(1, done="screening", simulations=dg.ev.count)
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
        stages.update(1, done="refits", simulations=dg.ev.count)
        # the best single, polished jointly with the whole calibration
        best0 = min(singles, key=lambda f: float(f.residual @ f.residual + f.prior @ f.prior))
        polished = dg.polish(best0)
        fits[fits.index(best0)] = polished
        singles = fits[1:]
        singles_sorted = sorted(singles, key=lambda f: float(f.residual @ f.residual + f.prior @ f.prior))
        stages.update(1, done="polish", simulations=dg.ev.count)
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
        stages.update(1, done="pairs", simulations=dg.ev.count)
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
                        f"{_depends(a)}, {b} on {_depends(b)}: a recording that varies that "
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
        stages.update(1, done="verdict", simulations=dg.ev.count)
    finally:
        dg.close()

    if validate_path is not None:
        result["validation"] = validate(scenario, validate_path, chosen.effects, dg.nuis, chosen.x_nuis, cal.x_nuis,
                                        drive)
        stages.update(1, done="validation")
    stages.close()
    result["wall_time_s"] = time.perf_counter() - t_start
    return result, arrays


def validate(scenario: Scenario, path, effects, nuis: Nuisance, x_chosen, x_cal, drive="controller") -> dict:
    """The fitted model applied unchanged to a held-out recording: RMS per channel before
    (nominal twin), calibrated only, and after (calibration + fitted effects)."""
    exp = experiment(scenario, path, drive)
    sigma = {c: noise_sigma(exp.recording.channels[c]) for c in exp.channels}
    n = len(exp.recording.time_s)

    def rms_of(effs, x):
        sim = simulate(exp, effs, with_nuisance(exp.spec, nuis, x))
        r = residuals(exp, sim, sigma)
        return {c: float(np.sqrt(np.mean(r[i * n:(i + 1) * n] ** 2)) * sigma[c]) for i, c in enumerate(exp.channels)}

    zero = np.zeros(len(nuis.names))
    return {"recording": str(path), "rms_before": rms_of([], zero), "rms_calibrated": rms_of([], x_cal),
            "rms_after": rms_of(effects, x_chosen)}
