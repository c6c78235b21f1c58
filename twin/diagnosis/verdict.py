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
   them (with the best screened variant of another effect as their partner where the refits are
   all variants of one effect, :func:`pair_partner`). Models are compared by a BIC on the *effective* number of samples: residuals are
   autocorrelated, so both the chi-square and the sample count are divided by the residual's
   integrated autocorrelation time, by batch means (a white-noise BIC over 1 kHz samples
   overstates the evidence by that factor). Every fit, the calibration's included once the
   residual's structure is known, minimises that same deflated chi-square plus the priors.
6. **Verdict.** ``none`` if no effect gains ``evidence_needed`` (``EVIDENCE_MIN``, or what a difference
   of form alone bought per engagement on rigs of other form, times the recording's engagements, if
   more), nor ``steady_evidence_needed`` with its chi-square counted outside the engagement
   segments (what form bought there, per second of them); a pair if it gains ``EVIDENCE_MIN`` over the
   best single; ``unexplained`` if the best model still leaves structured residual; and a warning
   when the runner-up is within ``TIE_MARGIN``.
"""

from __future__ import annotations

import math
import time

import numpy as np

from twin.diagnosis.evaluate import simulate, with_control
from twin.diagnosis.experiment import experiment
from twin.diagnosis.measurement import sensor_findings
from twin.diagnosis.params import Fit, Nuisance, with_nuisance
from twin.diagnosis.result import (
    CalibrationParam,
    Candidate,
    DiagnosisResult,
    FittedEffect,
    FittedParam,
    MismatchWindow,
    ValidationResult,
    Verdict,
    VerdictKind,
)
from twin.diagnosis.rules import (
    EVENT_ALLOWANCE,
    EVIDENCE_MIN,
    LOCATE_WINDOW_S,
    NUISANCE_BOUND,
    PAIR_RELATIVE,
    PAIR_TOP,
    PLAUSIBLE_SIGMAS,
    REFINE_TOP,
    TIE_MARGIN,
    UNEXPLAINED_CHI2,
    UNEXPLAINED_FRACTION,
    UNEXPLAINED_MIN_S,
    UNEXPLAINED_SIGMA,
    evidence_needed,
    steady_evidence_needed,
)
from twin.diagnosis.search import Diagnosis
from twin.diagnosis.stats import (
    channel_sigma,
    engagement_segments,
    engagement_windows,
    locate,
    residuals,
    segment_masks,
    significance_threshold,
    steady_gain,
    whitened,
)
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


def _candidate(fit: Fit, base_score: float, steady_score: float | None = None) -> Candidate:
    """A fitted model as a result record: each effect's parameters with unit and uncertainty."""
    effects = []
    for i, e in enumerate(fit.effects):
        free = {name for j, name in fit.free if j == i}
        params = tuple(FittedParam(name=k, value=float(v), unit=EFFECTS[e.id].param(k).unit,
                                   std=fit.param_std.get((i, k)) if k in free else None, fixed=k not in free)
                       for k, v in e.values.items())
        effects.append(FittedEffect(id=e.id, options=dict(e.options), params=params))
    return Candidate(label=fit.label, effects=tuple(effects), score=base_score - fit.stats.bic_eff,
                     bic_eff=fit.stats.bic_eff, chi2=fit.stats.chi2, n_params=fit.stats.k, steady_score=steady_score)



def plausibility_findings(dg: Diagnosis, fit: Fit, takers: dict[str, tuple[str, float]] | None = None,
                          needed: float | None = None) -> list[str]:
    """A calibrated parameter further than PLAUSIBLE_SIGMAS tolerance sigmas from nominal, or at its
    bound, and a sensor far from its prior: each a finding in words, never a silent nuisance.
    ``takers``: calibration name -> (label, evidence) of the refitted effect that changes that
    parameter itself (the explanation the finding stands for), said beside it with the evidence
    ``needed`` to name an effect."""
    out = []
    for name, x, s in zip(dg.nuis.names, fit.x_nuis, dg.nuis.sigma):
        at_bound = abs(x) >= NUISANCE_BOUND * (1 - 1e-6)
        if abs(x) > PLAUSIBLE_SIGMAS * s or at_bound:
            what, _, member = name.partition(":")
            verb = "fit" if what == "planets" else "fits"
            bound = " (its bound)" if at_bound else ""
            text = (f"the {member + ' ' if member else ''}{what} {verb} at {x:+.1%}{bound}, "
                    f"{abs(x) / s:.0f} sigma outside its tolerance of +-{s * math.sqrt(3):.0%}")
            if takers and name in takers:
                label, gain = takers[name]
                text += (f"; as an effect, `{label}` gains {gain:.1f} in evidence over the calibrated twin"
                         + (f" ({needed:.0f} names one)" if needed is not None else ""))
            out.append(text)
    out += sensor_findings(fit.sensor or {}, sigmas=PLAUSIBLE_SIGMAS)
    return out


def _depends(eid: str) -> str:
    """What separates two effects that fit equally well: a change of condition one depends on."""
    return EFFECTS[eid].separated_by if eid in EFFECTS else "?"


def pair_partner(ranked: list[tuple], taken: set[str]) -> tuple | None:
    """The best screened variant (``ranked``: (chi2, id, options, values), best first) of an effect
    none of whose variants is in ``taken``, or None: a pair's partner where the refitted singles are
    all variants of one effect."""
    return next((s for s in ranked if s[1] not in taken), None)


def diagnose(scenario: Scenario, recording_path, *, validate_path=None, jobs: int = 2,
             max_nfev: int = 4, drive: str = "controller",
             allowance: dict | None = None, fit_sensors: bool = False, refit_all: bool = False,
             progress=None) -> tuple[DiagnosisResult, dict]:
    """The whole diagnosis: (its result, whose ``to_json()`` is diagnosis.json; arrays for the plots).
    ``allowance``: the event-model allowance, channel -> A per engagement segment (the noise
    inflated there), as twin.diagnosis.allowance measures it; None: the measured one of
    twin.diagnosis.rules (EVENT_ALLOWANCE); ``{}``: none; ``fit_sensors``: estimate
    each model's measurement chain (twin.diagnosis.measurement) instead of taking the documented
    one. ``refit_all``: refit and polish every candidate whose screening improves on the
    calibrated twin, not only the ``REFINE_TOP`` best (what a difference of form buys each effect,
    measured by twin.diagnosis.allowance; slow). ``progress``
    (:mod:`twin.progress`) counts its stages and, within them, the batches of simulations."""
    t_start = time.perf_counter()
    if validate_path is not None:
        experiment(scenario, validate_path, drive)   # a bad held-out recording ends here, before any work
    dg = Diagnosis(scenario, recording_path, jobs=jobs, max_nfev=max_nfev, drive=drive, fit_sensors=fit_sensors)
    stages = progress_of(progress).task("diagnosis", total=7 + (validate_path is not None), unit="stage")
    dg.ev.progress = progress_of(progress)
    try:
        exp = dg.exp
        dg.choose_controller_delay()
        nom = dg.nominal()
        sim_nom, r_nom = nom.sim, nom.residual
        mismatch = locate(exp, r_nom)
        stages.update(1, done="nominal", simulations=dg.ev.count)
        # the event-model allowance: the noise inflated over each engagement by the model-form
        # residual measured there on rigs of other form (twin.diagnosis.rules)
        engagements = engagement_windows(exp, nom.locks)
        segments = engagement_segments(exp, nom.locks)
        allowance = EVENT_ALLOWANCE if allowance is None else allowance
        dg.set_event_allowance(segments, allowance)
        cal = dg.calibrate()
        # noise structure: the AR model of the calibrated twin's residual, refined below with the
        # best model's (the whitest plausible residual)
        dg.set_noise(cal.residual)
        cal = dg.reweight(cal)   # from here every fit minimises the evidence's chi-square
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
        # refit_all: also every variant whose screening lowers the calibrated twin's cost (one that
        # lowers it nowhere on its grid has no evidence to gain)
        refit = ranked[:REFINE_TOP] + ([s for s in ranked[REFINE_TOP:] if s[0] < dg.cost(cal)] if refit_all else [])
        for chi2, eid, opts, vals in refit:
            fits.append(dg.fit_candidate([(eid, opts)], [vals]))
        singles = fits[1:]
        stages.update(1, done="refits", simulations=dg.ev.count)
        # the best single (with refit_all every one that lowers the calibrated twin's cost), polished
        # jointly with the whole calibration
        best0 = min(singles, key=dg.cost)
        for f in [f for f in singles if dg.cost(f) < dg.cost(cal)] if refit_all else [best0]:
            fits[fits.index(f)] = dg.polish(f)
        singles = fits[1:]
        polished = min(singles, key=dg.cost)
        singles_sorted = sorted(singles, key=dg.cost)
        stages.update(1, done="polish", simulations=dg.ev.count)
        # pairs only where the best single still leaves a located mismatch
        leftover = [w for w in locate(exp, polished.residual) if w["t_end_s"] - w["t_start_s"] >= UNEXPLAINED_MIN_S]
        refitted_ids = {f.effects[0].id for f in singles}
        if leftover and len(refitted_ids) < 2:
            # the refitted singles are variants of one effect (two members of one inertia error), and
            # a pair joins two effects: the best screened variant of another effect is refitted as the
            # partner (for the pairs only: a single is named from the REFINE_TOP refits, as measured)
            other = pair_partner(ranked, refitted_ids)
            if other is not None:
                partner = dg.fit_candidate([(other[1], other[2])], [other[3]])
                fits.append(partner)
                singles_sorted = sorted(singles + [partner], key=dg.cost)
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
            bp = min(pair_fits, key=dg.cost)
            pair_fits[pair_fits.index(bp)] = dg.polish(bp)
        fits += pair_fits
        stages.update(1, done="pairs", simulations=dg.ev.count)
        # statistics on the effective sample count, tau from the best model's residual
        best_raw = min(fits, key=lambda f: float(f.residual @ f.residual))
        dg.set_noise(best_raw.residual)
        for f in fits:
            f.stats = dg._stats(f)
        by_score = sorted(fits, key=lambda f: f.stats.bic_eff)
        base_score = cal.stats.bic_eff
        # the evidence outside every engagement segment (where no allowance inflates the noise):
        # what a model gains in the steady stretches, where a different engagement leaves nothing
        outside = ~np.any(segment_masks(exp.recording.time_s, segments), axis=0) if segments else \
            np.ones(len(exp.recording.time_s), dtype=bool)
        steady_s = float(outside.sum()) / exp.recording.meta.sample_rate_hz
        base = (cal.residual, np.concatenate([cal.prior, cal.sensor_prior]), cal.stats.k)
        steady = {id(f): steady_gain(exp, base, (f.residual, np.concatenate([f.prior, f.sensor_prior]), f.stats.k),
                                     dg.tau, cal.stats.n_eff, outside) for f in fits}
        needed = evidence_needed(len(exp.spec.shifts))
        steady_needed = steady_evidence_needed(steady_s)
        # a single is named if it gains more than form buys at the engagements, or more than form
        # buys in the steady stretches counted there alone; the best of those by its whole evidence
        named_ok = [f for f in singles if base_score - f.stats.bic_eff >= needed or steady[id(f)] >= steady_needed]
        best_single = min(named_ok, key=lambda f: f.stats.bic_eff) if named_ok else None
        pairs = [f for f in fits if len(f.effects) == 2]
        best_pair = min(pairs, key=lambda f: f.stats.bic_eff) if pairs else None

        chosen = cal
        evidence_min = EVIDENCE_MIN
        if best_single is not None:
            chosen = best_single
            single_gain = base_score - best_single.stats.bic_eff
            if best_pair is not None and best_single.stats.bic_eff - best_pair.stats.bic_eff >= max(
                    evidence_min, PAIR_RELATIVE * single_gain):
                # each effect of the pair must earn its place: removing it must cost the evidence
                kept = dg.cost(best_pair) - float(best_pair.sensor_prior @ best_pair.sensor_prior)
                drops = dg.drop_one(best_pair)
                if all(d - kept >= evidence_min for d in drops):
                    chosen = best_pair
        # what the chosen model leaves: structured residual (a window above UNEXPLAINED_SIGMA, lasting
        # UNEXPLAINED_MIN_S, keeping more than UNEXPLAINED_FRACTION of the nominal twin's peak there),
        # or a reduced chi-square above UNEXPLAINED_CHI2
        nominal_peak = {}
        for m in mismatch:
            nominal_peak[m["channel"]] = max(nominal_peak.get(m["channel"], 0.0), m["peak_sigma"])
        remaining = [m for m in locate(exp, chosen.residual, sigma_threshold=UNEXPLAINED_SIGMA)
                     if m["t_end_s"] - m["t_start_s"] >= UNEXPLAINED_MIN_S
                     and m["peak_sigma"] > UNEXPLAINED_FRACTION * nominal_peak.get(m["channel"], 0.0)]
        n = len(exp.recording.time_s)
        reduced_chi2 = float(chosen.residual @ chosen.residual) / (n * len(exp.channels))
        white = whitened(exp, chosen.residual, dg.noise)
        w = max(1, round(LOCATE_WINDOW_S * exp.recording.meta.sample_rate_hz))
        level = significance_threshold(len(exp.channels) * n / w)
        smoothed = np.abs(np.concatenate([np.convolve(white[i * n:(i + 1) * n], np.ones(w) / w, mode="same")
                                          for i in range(len(exp.channels))])) * math.sqrt(w)
        verdict = chosen.label
        unexplained_note = None
        if remaining or reduced_chi2 > UNEXPLAINED_CHI2:
            unexplained_note = _describe_residual(remaining) + f"; reduced chi-square {reduced_chi2:.2f}"
            if chosen is cal or remaining:
                verdict = "unexplained"
        # each implausible calibration beside the refitted single that would make it so
        takers: dict[str, tuple[str, float]] = {}
        for f in (f for f in fits if len(f.effects) == 1):
            e = f.effects[0]
            for nm in EFFECTS[e.id].replaces_nuisance(e.options):
                gain = base_score - f.stats.bic_eff
                if nm not in takers or gain > takers[nm][1]:
                    takers[nm] = (f.label, gain)
        findings = plausibility_findings(dg, chosen, takers, needed)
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
            return {c: float(np.sqrt(np.mean((r[i * n:(i + 1) * n] * dg.sigma_t[c]) ** 2))) for i, c in enumerate(exp.channels)}

        candidates = {id(f): _candidate(f, base_score, steady[id(f)]) for f in by_score}
        if verdict == "unexplained":
            kind = VerdictKind.UNEXPLAINED
        elif chosen is cal:
            kind = VerdictKind.NONE
        else:
            kind = VerdictKind.INDISTINGUISHABLE if ties else VerdictKind.EFFECTS
        named = tuple(chosen.effects) if kind in (VerdictKind.EFFECTS, VerdictKind.INDISTINGUISHABLE) else ()
        parts = dict(
            scenario=str(scenario.path), recording=str(recording_path), drive=exp.drive,
            noise_sigma=dict(dg.sigma), autocorrelation_time_samples=dict(dg.tau),
            effective_samples=cal.stats.n_eff, samples=n * len(exp.channels), chi2_nominal=float(r_nom @ r_nom),
            mismatch=tuple(MismatchWindow(**m) for m in mismatch),
            verdict=Verdict(kind=kind, effects=named, tied=tuple(f.label for f in ties) if named else ()),
            chosen=candidates[id(chosen)], candidates=tuple(candidates[id(f)] for f in by_score),
            calibration=tuple(CalibrationParam(name=nm, value=float(x), prior_sigma=float(s), calibration_only=float(xc))
                              for nm, x, s, xc in zip(dg.nuis.names, chosen.x_nuis, dg.nuis.sigma, cal.x_nuis)),
            rms_before=rms(r_nom), rms_calibrated=rms(cal.residual), rms_after=rms(chosen.residual),
            remaining_mismatch=tuple(MismatchWindow(**m) for m in remaining),
            unexplained=unexplained_note, indistinguishable=tie_note, simulations=dg.ev.count,
        )
        arrays = {"t": exp.recording.time_s, "recording": dict(exp.recording.channels), "nominal": sim_nom,
                  "r_before": r_nom, "r_after": chosen.residual, "sigma": dg.sigma, "channels": exp.channels,
                  "shift_times": tuple(s.t_s for s in exp.spec.shifts)}
        (chosen_sim,) = dg.ev.many(dg._tasks([chosen.effects], [chosen.x_nuis], fine=True))
        arrays["fitted"] = dg.observed(chosen.sensor, chosen_sim) if chosen_sim is not None else sim_nom
        parts.update(residual_level={"reduced_chi2": reduced_chi2,
                                     "whitened_peak_sigma": float(smoothed.max()) if smoothed.size else 0.0,
                                     "significance_sigma": level, "engagements_s": [list(e) for e in engagements],
                                     "evidence_needed": needed, "steady_evidence_needed": steady_needed,
                                     "steady_s": steady_s,
                                     "engagement_segments_s": [[list(e) for e in seg] for seg in segments],
                                     "event_allowance_sigma": {c: list(a) if not isinstance(a, (int, float)) else [a]
                                                               for c, a in allowance.items()}},
                     sensor_chain={c: f.to_json() for c, f in (chosen.sensor or {}).items()},
                     noise_model={c: m.to_json() for c, m in dg.noise.items()}, findings=tuple(findings),
                     controller=dict(dg.controller_choice))
        stages.update(1, done="verdict", simulations=dg.ev.count)
    finally:
        dg.close()

    validation = None
    if validate_path is not None:
        validation = validate(scenario, validate_path, chosen.effects, dg.nuis, chosen.x_nuis, cal.x_nuis, drive,
                              sensors=(sensor_values(cal), sensor_values(chosen)), control=dg.control)
        stages.update(1, done="validation")
    stages.close()
    return DiagnosisResult(**parts, validation=validation, wall_time_s=time.perf_counter() - t_start), arrays


def sensor_values(fit: Fit) -> dict | None:
    """A model's fitted sensors as channel -> (delay, filter, gain, offset), or None."""
    if not fit.sensor:
        return None
    return {c: f.params() for c, f in fit.sensor.items()}


def validate(scenario: Scenario, path, effects, nuis: Nuisance, x_chosen, x_cal,
             drive="controller", *, sensors=(None, None), control=None) -> ValidationResult:
    """The fitted model applied unchanged to a held-out recording: RMS per channel before
    (nominal twin, documented sensors), calibrated only, and after (calibration + fitted effects),
    each with the sensors fitted with it (``sensors``: the calibrated twin's, the chosen model's)."""
    exp = experiment(scenario, path, drive)
    sigma = {c: channel_sigma(exp, c) for c in exp.channels}
    n = len(exp.recording.time_s)

    def rms_of(effs, x, sensor):
        sim = simulate(exp, effs, with_nuisance(with_control(exp.spec, control), nuis, x), sensor=sensor)
        r = residuals(exp, sim, sigma)
        return {c: float(np.sqrt(np.mean(r[i * n:(i + 1) * n] ** 2)) * sigma[c]) for i, c in enumerate(exp.channels)}

    zero = np.zeros(len(nuis.names))
    return ValidationResult(recording=str(path), rms_before=rms_of([], zero, None),
                            rms_calibrated=rms_of([], x_cal, sensors[0]), rms_after=rms_of(effects, x_chosen, sensors[1]))
