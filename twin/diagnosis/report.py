"""The diagnosis as a Markdown report: the verdict in a sentence, the evidence in words, the fitted
parameters with units and uncertainties, where the mismatch was, what the calibration moved and
how the fit holds on the held-out recording."""

from __future__ import annotations

import math
from pathlib import Path

from twin.diagnosis.result import (
    Candidate,
    DiagnosisResult,
    FittedEffect,
    MismatchWindow,
    VerdictKind,
    reduction,
)
from twin.diagnosis.rules import (
    EVIDENCE_MIN,
    PAIR_RELATIVE,
    TIE_MARGIN,
)
from twin.effects import EFFECTS

RATIO_CAP = 1e6              # likelihood ratios above this are printed as "more than 10^6"
MOVED_SIGMA = 0.5            # a calibration parameter counts as moved beyond this many prior sigma
TABLE_ROWS = 6


# ----- numbers in words ---------------------------------------------------------------------------
def times(delta_bic: float) -> str:
    """A BIC difference as a likelihood ratio exp(delta / 2): "40 times", "more than 10^6 times"."""
    half = abs(delta_bic) / 2
    if half > math.log(RATIO_CAP):
        return f"more than 10^{round(math.log10(RATIO_CAP))} times"
    r = math.exp(half)
    if r < 10:
        return f"{r:.1f} times"
    return f"{float(f'{r:.2g}'):,.0f} times"


def likelier(delta_bic: float, than: str) -> str:
    """How much less (delta > 0) or more (delta < 0) likely a model is than another, in words."""
    if abs(delta_bic) < TIE_MARGIN:
        return f"about as likely as {than} (BIC difference {delta_bic:+.1f}, within {TIE_MARGIN:g})"
    return f"{times(delta_bic)} {'less' if delta_bic > 0 else 'more'} likely than {than}"


def _unit(unit: str) -> str:
    return "" if unit in ("", "1") else f" {unit}"


def value_pm(value: float, std: float | None, unit: str = "") -> str:
    """``49.86 ± 0.25 N m/rad``: the uncertainty to two significant digits, the value to match."""
    u = _unit(unit)
    if std is None or not math.isfinite(std) or std <= 0:
        return f"{value:.4g}{u}"
    exp10 = 0
    if value != 0 and (abs(value) < 1e-3 or abs(value) >= 1e5):
        exp10 = math.floor(math.log10(abs(value)))
    v, s = value / 10 ** exp10, std / 10 ** exp10
    digits = max(0, 1 - math.floor(math.log10(s)))
    text = f"{v:.{digits}f} ± {s:.{digits}f}"
    return f"({text})e{exp10}{u}" if exp10 else f"{text}{u}"


def channel_unit(channel: str) -> str:
    """The unit a channel's name ends in: ``input_speed_rpm`` -> rpm, ``input_torque_Nm`` -> N m."""
    return {"rpm": "rpm", "Nm": "N m", "rad": "rad", "s": "s"}.get(channel.rsplit("_", 1)[-1], "")


def explained(result: DiagnosisResult, cand: Candidate) -> float:
    """Share of the calibrated twin's chi-square beyond the noise that a model removes (0 to 1).
    The noise level is one per normalized sample, or the model's own chi-square if that is lower
    (an encoder speed's quantization noise sits below one)."""
    base, chi2 = result.baseline.chi2, cand.chi2
    floor = min(float(result.samples), chi2)
    if base <= floor:
        return 0.0
    return min(1.0, max(0.0, (base - chi2) / (base - floor)))


def _pct(x: float) -> str:
    return f"{100 * x:.0f}%"


def _file_names(result: DiagnosisResult) -> tuple[str, str | None]:
    """The fitted and the held-out recording's names, with their folders when the names alone coincide."""
    fit = Path(result.recording)
    if result.validation is None:
        return fit.name, None
    val = Path(result.validation.recording)
    if val.name != fit.name:
        return fit.name, val.name
    return f"{fit.parent.name}/{fit.name}", f"{val.parent.name}/{val.name}"


# ----- sections -----------------------------------------------------------------------------------
def _describe(e: FittedEffect) -> str:
    opts = ", ".join(f"{k} = {v}" for k, v in e.options.items())
    return f"`{e.label}`: {EFFECTS[e.id].description}" + (f" ({opts})" if opts else "")


def _best_other(result: DiagnosisResult, chosen: Candidate) -> Candidate | None:
    others = [c for c in result.candidates if c is not chosen and c.label != chosen.label and c.effects]
    return min(others, key=lambda c: c.bic_eff) if others else None


def _evidence(result: DiagnosisResult, cand: Candidate) -> str:
    n = result.samples
    it = "it" if len(cand.effects) == 1 else "them"
    text = (f"With {it} the twin explains {_pct(explained(result, cand))} of the mismatch the calibration leaves "
            f"beyond the noise (chi-square per sample from {result.baseline.chi2 / n:.3g} to {cand.chi2 / n:.3g}; "
            f"the noise alone gives about 1), and is {likelier(-cand.score, 'the calibrated twin alone')}")
    other = _best_other(result, cand)
    if other is not None:
        delta = other.bic_eff - cand.bic_eff
        if delta > -TIE_MARGIN:
            text += f"; the next-best explanation, `{other.label}`, is {likelier(delta, 'the chosen one')}"
        else:
            text += (f"; `{other.label}` scores higher ({likelier(delta, 'the chosen one')}) but was not accepted: "
                     f"{_why_not(result, other)}")
    return text + "."


def _needed(result: DiagnosisResult) -> float:
    """The evidence the first effect needed (diagnosis.json's residual_level, else the rules')."""
    return float((result.residual_level or {}).get("evidence_needed", EVIDENCE_MIN))


def _form_note(need: float) -> str:
    return (": what a difference of form alone bought on rigs of other form, per engagement" if need > EVIDENCE_MIN
            else "")


def _why_not(result: DiagnosisResult, pair: Candidate) -> str:
    """Why a better-scoring pair was not chosen, by the verdict's pair rules."""
    singles = [c for c in result.candidates if len(c.effects) == 1]
    if len(pair.effects) < 2 or not singles:
        return "the verdict rules keep the chosen one"
    best = max(singles, key=lambda c: c.score)
    added, needed = pair.score - best.score, max(EVIDENCE_MIN, PAIR_RELATIVE * best.score)
    if added < needed:
        return (f"its second effect adds {added:.0f} BIC units, less than the {needed:.0f} required "
                f"({PAIR_RELATIVE:.0%} of the first one's, so that a second effect does not soak up misfit)")
    return f"removing one of its effects costs less than {EVIDENCE_MIN:g} BIC units: that effect does not earn its place"


def mismatch_sentence(result: DiagnosisResult, top: int = 2) -> str:
    """The nominal twin's strongest mismatch windows in one sentence."""
    if not result.mismatch:
        return "The nominal twin departs from the recording nowhere beyond the noise."
    parts = [f"{m.channel} from {m.t_start_s:.2f} to {m.t_end_s:.2f} s (peak {m.peak_sigma:.0f} noise sigma, "
             f"dominant {m.dominant_frequency_hz:.1f} Hz)" for m in result.mismatch[:top]]
    more = len(result.mismatch) - top
    tail = f", and {more} weaker window{'s' if more > 1 else ''}" if more > 0 else ""
    return "The nominal twin departs from the recording most in " + " and ".join(parts) + tail + "."


def _verdict(result: DiagnosisResult) -> list[str]:
    v, chosen = result.verdict, result.chosen
    fit_name, _ = _file_names(result)
    if v.kind is VerdictKind.NONE:
        lines = [f"**Verdict: none.** After calibrating the rig's toleranced parameters the twin explains "
                 f"{fit_name} to the noise; no effect of the library earns its extra parameters."]
        other = _best_other(result, chosen)
        if other is not None:
            need = _needed(result)
            lines += ["", f"The best candidate, `{other.label}`, is {likelier(-other.score, 'the calibrated twin')} "
                          f"({other.score:.1f} BIC units); adding physics takes {times(need)} more likely "
                          f"({need:g} BIC units{_form_note(need)})."]
        return lines
    if v.kind is VerdictKind.UNEXPLAINED:
        model = (f"The twin, calibrated and with the library's best candidate `{chosen.label}`," if chosen.effects
                 else "The calibrated twin (no effect of the library earns its parameters)")
        lines = [f"**Verdict: unexplained.** {model} still leaves structured residual in {fit_name}: "
                 f"{result.unexplained}. The missing physics is likely outside the library."]
        if chosen.effects:
            lines += ["", "**Evidence.** " + _evidence(result, chosen)]
        return lines
    names = " and ".join(f"`{e.label}`" for e in chosen.effects)
    head = (f"**Verdict: {names}.** {fit_name} shows "
            f"{'this effect' if len(chosen.effects) == 1 else 'these two effects'}, which the nominal twin "
            f"leaves out:")
    if v.kind is VerdictKind.INDISTINGUISHABLE:
        head = (f"**Verdict: {names}, or {' or '.join(f'`{t}`' for t in v.tied)}: these cannot be told apart "
                f"on this recording.** The best of them:")
    lines = [head, ""] + [f"- {_describe(e)}" for e in chosen.effects]
    lines += ["", "**Evidence.** " + _evidence(result, chosen)]
    if v.kind is VerdictKind.INDISTINGUISHABLE and result.indistinguishable:
        lines += ["", f"**What would separate them:** {result.indistinguishable}."]
    if result.remaining_mismatch:
        lines += ["", f"**Caveat:** the fit leaves structured residual: {result.unexplained}."]
    elif result.unexplained:
        lines += ["", f"**Caveat:** the fit is not down to the noise ({result.unexplained}), though no stretch "
                      f"of its residual stands out."]
    return lines


def _findings(result: DiagnosisResult) -> list[str]:
    """Calibrated values (or sensors) far outside their tolerance: each an explanation in its own right."""
    if not result.findings:
        return []
    return (["", "**Findings.** Calibrated values far outside their tolerance, each an explanation in its own right "
             "(the twin's value, or the rig, may be wrong):", ""] + [f"- {f}" for f in result.findings])


def _parameters(chosen: Candidate) -> list[str]:
    if not chosen.effects:
        return []
    lines = ["## Fitted parameters", "",
             "1 sigma uncertainties, from the fit's covariance inflated by the residual's autocorrelation time "
             "(from its AR noise model).", ""]
    for e in chosen.effects:
        lines.append(f"- `{e.label}`")
        for p in e.params:
            desc = EFFECTS[e.id].param(p.name).description
            if p.fixed:
                val = f"{p.value:.4g}{_unit(p.unit)} (fixed, not fitted)"
            elif p.std is None:
                val = f"{p.value:.4g}{_unit(p.unit)} (no uncertainty: the fit could not resolve it)"
            else:
                val = value_pm(p.value, p.std, p.unit)
            lines.append(f"  - {p.name} = {val}: {desc}")
    return lines + [""]


def _windows(windows: tuple[MismatchWindow, ...], result: DiagnosisResult) -> list[str]:
    lines = ["| channel | from (s) | to (s) | peak (noise sigma) | mean (noise sigma) | dominant frequency (Hz) |",
             "|---|---|---|---|---|---|"]
    for m in windows[:TABLE_ROWS]:
        lines.append(f"| {m.channel} | {m.t_start_s:.3f} | {m.t_end_s:.3f} | {m.peak_sigma:.1f} | "
                     f"{m.mean_residual:+.2f} | {m.dominant_frequency_hz:.1f} |")
    if len(windows) > TABLE_ROWS:
        lines.append(f"\n{len(windows) - TABLE_ROWS} more windows, weaker, in diagnosis.json.")
    return lines


def _mismatch(result: DiagnosisResult) -> list[str]:
    lines = ["## Where the nominal twin and the recording disagree", ""]
    if result.mismatch:
        lines.append("Windows where the residual, smoothed over 25 ms, exceeds the noise; strongest first.")
        lines += [""] + _windows(result.mismatch, result)
    else:
        lines.append("Nowhere beyond the noise.")
    lines += ["", "Noise sigma, estimated from the recording: " + ", ".join(
        f"{c} {s:.3g}{_unit(channel_unit(c))}" for c, s in result.noise_sigma.items()) + "."]
    if result.remaining_mismatch:
        lines += ["", f"Left by `{result.chosen.label}`:", ""] + _windows(result.remaining_mismatch, result)
    return lines + [""]


def _rms_table(before, calibrated, after) -> list[str]:
    red, red_cal = reduction(before, after), reduction(before, calibrated)
    lines = ["| channel | nominal twin | calibrated | fitted model | change (calibrated / fitted) |",
             "|---|---|---|---|---|"]
    for c in before:
        u = _unit(channel_unit(c))
        change = (f"{-100 * red_cal[c]:+.0f}% / {-100 * red[c]:+.0f}%" if c in red else "-")
        lines.append(f"| {c} | {before[c]:.4g}{u} | {calibrated[c]:.4g}{u} | {after[c]:.4g}{u} | {change} |")
    return lines


def _mean(d: dict) -> float:
    return sum(d.values()) / len(d) if d else 0.0


def _fit(result: DiagnosisResult) -> list[str]:
    fit_name, val_name = _file_names(result)
    lines = [f"## RMS of the residual on {fit_name} (fitted)", ""]
    lines += _rms_table(result.rms_before, result.rms_calibrated, result.rms_after)
    lines += ["", f"## Held-out check on {val_name}" if val_name else "## Held-out check", ""]
    val = result.validation
    if val is None:
        lines.append("No held-out recording was given (`--validate`): the fit is not checked under other conditions.")
        return lines + [""]
    red = _mean(reduction(val.rms_before, val.rms_after))
    red_cal = _mean(reduction(val.rms_before, val.rms_calibrated))
    lines.append(f"{val_name} was not used in the fit; the fitted model and calibration applied to it unchanged "
                 f"(its own load and set speed) cut the RMS by {_pct(red)} on average over the channels, "
                 f"against {_pct(red_cal)} with the calibration alone.")
    lines += [""] + _rms_table(val.rms_before, val.rms_calibrated, val.rms_after)
    return lines + [""]


def _calibration(result: DiagnosisResult) -> list[str]:
    moved = sorted((p for p in result.calibration if abs(p.value) >= MOVED_SIGMA * p.prior_sigma),
                   key=lambda p: -abs(p.value) / p.prior_sigma)
    lines = ["## Calibration", "",
             "The rig's toleranced parameters, refitted with a Gaussian prior of their tolerance."]
    if moved:
        lines.append("Moved by more than half a prior sigma, with the chosen model:")
        lines += [""] + [f"- {p.name}: {100 * p.value:+.1f}% (prior ±{100 * p.prior_sigma:.1f}%, "
                         f"{p.value / p.prior_sigma:+.1f} sigma; calibration alone {100 * p.calibration_only:+.1f}%)"
                         for p in moved]
    rest = len(result.calibration) - len(moved)
    if rest:
        noun = "parameter" if rest == 1 else "parameters"
        lines += ["", f"{'The other' if moved else 'All'} {rest} {noun} stayed within half a prior sigma of nominal."]
    return lines + [""]


def _candidates(result: DiagnosisResult) -> list[str]:
    chosen = result.chosen
    lines = ["## Candidates", "",
             f"Ranked by evidence (effective BIC gain over the calibrated twin; {EVIDENCE_MIN:g} is very strong, "
             f"and an effect is named from {_needed(result):g}{_form_note(_needed(result))}).", "",
             "| model | evidence | against the chosen model | parameters |", "|---|---|---|---|"]
    for c in result.candidates[:TABLE_ROWS]:
        rel = "chosen" if c is chosen else likelier(c.bic_eff - chosen.bic_eff, "the chosen")
        ps = "; ".join(f"{p.name} = {value_pm(p.value, p.std, p.unit)}" for e in c.effects for p in e.params
                       if not p.fixed) or "-"
        lines.append(f"| `{c.label}` | {c.score:.1f} | {rel} | {ps} |")
    return lines + [""]


def report_markdown(result: DiagnosisResult) -> str:
    """The diagnosis in words a transmission engineer reads in a minute."""
    fit_name, val_name = _file_names(result)
    lines = [f"# Diagnosis of {fit_name}", "",
             f"Scenario {Path(result.scenario).name}, twin driven by its {result.drive}"
             + (f"; held out: {val_name}." if val_name else "."), ""]
    lines += _verdict(result) + _findings(result) + ["", "**Mismatch.** " + mismatch_sentence(result), ""]
    lines += _parameters(result.chosen)
    lines += _mismatch(result)
    lines += _fit(result)
    lines += _calibration(result)
    lines += _candidates(result)
    tau = ", ".join(f"{c} {t:.1f}" for c, t in result.autocorrelation_time_samples.items())
    lines.append(f"Evidence counts the residual's autocorrelation (tau in samples: {tau}). "
                 f"{result.simulations} twin simulations, {result.wall_time_s:.1f} s.")
    return "\n".join(lines) + "\n"
