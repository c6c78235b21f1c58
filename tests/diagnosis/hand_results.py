"""Hand-built diagnosis results (no simulation), shared by the fast result, report and
benchmark-score tests (imported by name: pytest puts this folder on the path)."""

from __future__ import annotations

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
from twin.effects import EFFECTS

CHANNELS = ("input_speed_rpm", "output_speed_rpm", "input_torque_Nm")


def fitted(eid: str, values: dict, std: dict | None = None, options: dict | None = None,
           fixed: tuple[str, ...] = ()) -> FittedEffect:
    """An effect with fitted values; a parameter in ``fixed`` is held, the others get ``std`` (default 1%)."""
    std = std or {}
    params = tuple(FittedParam(name=k, value=v, unit=EFFECTS[eid].param(k).unit, fixed=k in fixed,
                               std=None if k in fixed else std.get(k, 0.01 * abs(v)))
                   for k, v in values.items())
    return FittedEffect(id=eid, options=options or {}, params=params)


def candidate(effects: tuple[FittedEffect, ...], score: float, chi2: float, base_bic: float = 20000.0) -> Candidate:
    label = "+".join(e.label for e in effects) or "none"
    return Candidate(label=label, effects=effects, score=score, bic_eff=base_bic - score, chi2=chi2,
                     n_params=6 + sum(not p.fixed for e in effects for p in e.params))


def result(*, kind: VerdictKind, chosen: Candidate, others: tuple[Candidate, ...] = (),
           validation: ValidationResult | None = None, tied: tuple[str, ...] = (), wall_time_s: float = 20.0,
           recording: str = "/data/rig/recording.csv", unexplained: str | None = None,
           indistinguishable: str | None = None, base_chi2: float = 24000.0) -> DiagnosisResult:
    """A whole result around a chosen model; the calibrated twin (score 0, chi-square ``base_chi2`` over
    18000 samples) is added to the candidates when the chosen model is not it."""
    base = candidate((), 0.0, base_chi2)
    cands = sorted({c.label: c for c in (chosen, base, *others)}.values(), key=lambda c: c.bic_eff)
    chosen = next(c for c in cands if c.label == chosen.label)
    named = tuple(e.instance() for e in chosen.effects) if kind in (VerdictKind.EFFECTS,
                                                                    VerdictKind.INDISTINGUISHABLE) else ()
    mism = (MismatchWindow(channel="input_torque_Nm", t_start_s=2.01, t_end_s=2.35, peak_sigma=41.3,
                           mean_residual=-1.2, dominant_frequency_hz=12.5),
            MismatchWindow(channel="output_speed_rpm", t_start_s=4.0, t_end_s=4.2, peak_sigma=7.9,
                           mean_residual=0.4, dominant_frequency_hz=3.0))
    one = {c: 1.0 for c in CHANNELS}
    return DiagnosisResult(
        scenario="/data/rig/scenario.toml", recording=recording, drive="controller",
        noise_sigma={"input_speed_rpm": 0.05, "output_speed_rpm": 0.02, "input_torque_Nm": 0.01},
        autocorrelation_time_samples={"input_speed_rpm": 1.0, "output_speed_rpm": 1.2, "input_torque_Nm": 3.5},
        effective_samples=9000.0, samples=18000, chi2_nominal=60000.0, mismatch=mism,
        verdict=Verdict(kind=kind, effects=named, tied=tied), chosen=chosen, candidates=tuple(cands),
        calibration=(CalibrationParam(name="load", value=0.012, prior_sigma=0.00577, calibration_only=0.011),
                     CalibrationParam(name="capacity:C_ru1", value=-0.002, prior_sigma=0.0577,
                                      calibration_only=0.03),
                     CalibrationParam(name="inertia:carrier", value=-0.04, prior_sigma=0.0173,
                                      calibration_only=-0.01)),
        rms_before={c: 4.0 * v for c, v in one.items()}, rms_calibrated={c: 2.0 * v for c, v in one.items()},
        rms_after=one, remaining_mismatch=(), unexplained=unexplained, indistinguishable=indistinguishable,
        simulations=420, validation=validation, wall_time_s=wall_time_s)
