"""What a diagnosis returns: frozen records of the verdict, the mismatch, the candidates with their
fitted parameters, the fit per channel and the held-out check, each with ``to_json`` (the keys of
``diagnosis.json``) and ``from_json``.

``DiagnosisResult.to_json()`` keeps the flat keys the first ``diagnosis.json`` had (``verdict`` as
a string, ``chosen_params`` with ``<name>_std`` entries, ...) and adds the structured ones
(``verdict_detail``, each candidate's ``effects``, ``calibration_detail``, ``chi2_nominal``,
``samples``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path

from twin.effects import EffectInstance


class VerdictKind(str, Enum):
    NONE = "none"                            # the calibrated twin explains the recording
    EFFECTS = "effects"                      # one or two effects of the library named
    UNEXPLAINED = "unexplained"              # structured residual left that the library does not explain
    INDISTINGUISHABLE = "indistinguishable"  # effects named, but another model fits as well


@dataclass(frozen=True, kw_only=True)
class Verdict:
    kind: VerdictKind
    effects: tuple[EffectInstance, ...] = ()   # the named effects (EFFECTS, INDISTINGUISHABLE)
    tied: tuple[str, ...] = ()                 # labels of the models that fit as well (INDISTINGUISHABLE)

    @property
    def label(self) -> str:
        """The verdict as one string: ``none``, ``unexplained``, an effect label or ``a+b``."""
        if self.kind in (VerdictKind.NONE, VerdictKind.UNEXPLAINED):
            return self.kind.value
        return "+".join(e.label() for e in self.effects)

    @property
    def ids(self) -> tuple[str, ...]:
        """The named effects' ids, sorted (options left out)."""
        return tuple(sorted(e.id for e in self.effects))

    def to_json(self) -> dict:
        return {"kind": self.kind.value, "label": self.label, "effects": [e.to_json() for e in self.effects],
                "tied": list(self.tied)}

    @classmethod
    def from_json(cls, d: Mapping) -> Verdict:
        return cls(kind=VerdictKind(d["kind"]), tied=tuple(d.get("tied", ())),
                   effects=tuple(EffectInstance(e["id"], dict(e["values"]), dict(e["options"])) for e in d["effects"]))


@dataclass(frozen=True, kw_only=True)
class MismatchWindow:
    """A stretch of one channel where the smoothed residual exceeds the noise."""

    channel: str
    t_start_s: float
    t_end_s: float
    peak_sigma: float              # peak of the smoothed residual, in sigmas of smoothed noise
    mean_residual: float           # mean normalized residual over the window (noise sigmas)
    dominant_frequency_hz: float

    SUMMARY = ("channel", "t_start_s", "t_end_s", "peak_sigma")

    def to_json(self) -> dict:
        return {"channel": self.channel, "t_start_s": self.t_start_s, "t_end_s": self.t_end_s,
                "peak_sigma": self.peak_sigma, "mean_residual": self.mean_residual,
                "dominant_frequency_hz": self.dominant_frequency_hz}

    def summary_json(self) -> dict:
        return {k: getattr(self, k) for k in self.SUMMARY}

    @classmethod
    def from_json(cls, d: Mapping) -> MismatchWindow:
        return cls(channel=d["channel"], t_start_s=float(d["t_start_s"]), t_end_s=float(d["t_end_s"]),
                   peak_sigma=float(d["peak_sigma"]), mean_residual=float(d["mean_residual"]),
                   dominant_frequency_hz=float(d["dominant_frequency_hz"]))


@dataclass(frozen=True, kw_only=True)
class FittedParam:
    name: str
    value: float
    unit: str                      # as the effect declares it ("1" for a ratio)
    std: float | None = None       # 1 sigma; None for a fixed parameter or a singular fit
    fixed: bool = False            # held at its value, not fitted

    def to_json(self) -> dict:
        return {"name": self.name, "value": self.value, "unit": self.unit, "std": self.std, "fixed": self.fixed}

    @classmethod
    def from_json(cls, d: Mapping) -> FittedParam:
        return cls(name=d["name"], value=float(d["value"]), unit=d["unit"],
                   std=None if d.get("std") is None else float(d["std"]), fixed=bool(d.get("fixed", False)))


@dataclass(frozen=True, kw_only=True)
class FittedEffect:
    id: str
    options: Mapping[str, str] = field(default_factory=dict)
    params: tuple[FittedParam, ...] = ()

    def instance(self) -> EffectInstance:
        return EffectInstance(self.id, {p.name: p.value for p in self.params}, dict(self.options))

    @property
    def label(self) -> str:
        return self.instance().label()

    def param(self, name: str) -> FittedParam:
        return next(p for p in self.params if p.name == name)

    def to_json(self) -> dict:
        return {"id": self.id, "label": self.label, "options": dict(self.options),
                "params": [p.to_json() for p in self.params]}

    @classmethod
    def from_json(cls, d: Mapping) -> FittedEffect:
        return cls(id=d["id"], options=dict(d["options"]), params=tuple(FittedParam.from_json(p) for p in d["params"]))


@dataclass(frozen=True, kw_only=True)
class Candidate:
    """One model the diagnosis fitted: the calibrated twin (no effects), a single effect or a pair."""

    label: str                     # "none", an effect label, or "a+b"
    effects: tuple[FittedEffect, ...] = ()
    score: float                   # effective-BIC gain over the calibrated twin (10: very strong)
    bic_eff: float
    chi2: float                    # normalized residuals' sum of squares, priors included
    n_params: int                  # effect and calibration parameters
    steady_score: float | None = None   # the score with the chi-square counted outside the engagements

    def params_json(self) -> dict:
        """The parameters as the flat ``chosen_params``: one effect's values and ``<name>_std`` at the top
        level, several effects each under its label."""
        out = {}
        for e in self.effects:
            vals = {"options": dict(e.options)}
            for p in e.params:
                vals[p.name] = p.value
            for p in e.params:
                if p.std is not None:
                    vals[f"{p.name}_std"] = p.std
            if len(self.effects) > 1:
                out[e.label] = vals
            else:
                out.update(vals)
        return out

    def to_json(self) -> dict:
        return {"effect": self.label, "params": self.params_json(), "score": self.score, "bic_eff": self.bic_eff,
                "chi2": self.chi2, "n_params": self.n_params, "steady_score": self.steady_score,
                "effects": [e.to_json() for e in self.effects]}

    @classmethod
    def from_json(cls, d: Mapping) -> Candidate:
        return cls(label=d["effect"], effects=tuple(FittedEffect.from_json(e) for e in d["effects"]),
                   score=float(d["score"]), bic_eff=float(d["bic_eff"]), chi2=float(d["chi2"]),
                   n_params=int(d["n_params"]),
                   steady_score=None if d.get("steady_score") is None else float(d["steady_score"]))


@dataclass(frozen=True, kw_only=True)
class CalibrationParam:
    """A toleranced rig parameter, as a relative change x (the parameter scaled by 1 + x)."""

    name: str                      # "load", "capacity:C_ru1", "inertia:sun", "damping:carrier"
    value: float                   # with the chosen model
    prior_sigma: float             # 1 sigma of its Gaussian prior (the tolerance band / sqrt 3)
    calibration_only: float        # with no effect (the calibration-only baseline)

    def to_json(self) -> dict:
        return {"name": self.name, "value": self.value, "prior_sigma": self.prior_sigma,
                "calibration_only": self.calibration_only}

    @classmethod
    def from_json(cls, d: Mapping) -> CalibrationParam:
        return cls(name=d["name"], value=float(d["value"]), prior_sigma=float(d["prior_sigma"]),
                   calibration_only=float(d["calibration_only"]))


def _floats(d: Mapping) -> dict[str, float]:
    return {k: float(v) for k, v in d.items()}


def reduction(before: Mapping[str, float], after: Mapping[str, float]) -> dict[str, float]:
    """Fractional RMS reduction per channel (channels with a zero RMS before left out)."""
    return {c: 1 - after[c] / before[c] for c in before if before[c] > 0}


@dataclass(frozen=True, kw_only=True)
class ValidationResult:
    """The chosen model applied unchanged to a held-out recording: RMS per channel, in the channel's
    units, of the nominal twin (before), the calibrated twin and the chosen model (after)."""

    recording: str                 # the held-out recording's path
    rms_before: Mapping[str, float]
    rms_calibrated: Mapping[str, float]
    rms_after: Mapping[str, float]

    @property
    def file_name(self) -> str:
        return Path(self.recording).name

    def to_json(self) -> dict:
        return {"recording": self.recording, "rms_before": dict(self.rms_before),
                "rms_calibrated": dict(self.rms_calibrated), "rms_after": dict(self.rms_after)}

    @classmethod
    def from_json(cls, d: Mapping) -> ValidationResult:
        return cls(recording=d["recording"], rms_before=_floats(d["rms_before"]),
                   rms_calibrated=_floats(d["rms_calibrated"]), rms_after=_floats(d["rms_after"]))


@dataclass(frozen=True, kw_only=True)
class DiagnosisResult:
    scenario: str
    recording: str                 # the fitted recording's path
    drive: str                     # "controller" or "torque"
    noise_sigma: Mapping[str, float]                     # channel -> sigma, in the channel's units
    autocorrelation_time_samples: Mapping[str, float]    # channel -> tau used by the statistics
    effective_samples: float
    samples: int                   # normalized residuals compared (samples x channels)
    chi2_nominal: float            # the nominal twin's sum of squared normalized residuals
    mismatch: tuple[MismatchWindow, ...]                 # of the nominal twin, strongest first
    verdict: Verdict
    chosen: Candidate              # the model the verdict rests on (the calibrated twin for none)
    candidates: tuple[Candidate, ...]                    # every model fitted, best score first
    calibration: tuple[CalibrationParam, ...]
    rms_before: Mapping[str, float]                      # nominal twin, in the channel's units
    rms_calibrated: Mapping[str, float]
    rms_after: Mapping[str, float]                       # the chosen model
    remaining_mismatch: tuple[MismatchWindow, ...]       # structured residual the chosen model leaves
    unexplained: str | None = None                       # what that residual looks like, in words
    indistinguishable: str | None = None                 # which models tie, and what would separate them
    simulations: int
    validation: ValidationResult | None = None
    wall_time_s: float
    # the measurement chain of the chosen model: channel -> {values, std, prior_mean, prior_sigma, documented}
    sensor_chain: Mapping[str, Mapping] = field(default_factory=dict)
    noise_model: Mapping[str, Mapping] = field(default_factory=dict)   # channel -> its AR noise model
    findings: tuple[str, ...] = ()  # implausible calibration or sensor values, each in words
    # what the chosen model leaves under the noise model: whitened reduced chi-square, the peak of its
    # whitened smoothed residual, the significance level used, and the engagement windows
    residual_level: Mapping[str, object] = field(default_factory=dict)
    # a sampled controller's rate, its documented and chosen computation delays (empty: continuous PI)
    controller: Mapping[str, object] = field(default_factory=dict)

    @property
    def baseline(self) -> Candidate:
        """The calibrated twin (no effect): the calibration-only baseline."""
        return next(c for c in self.candidates if not c.effects)

    def to_json(self) -> dict:
        out = {
            "scenario": self.scenario, "recording": self.recording, "drive": self.drive,
            "noise_sigma": dict(self.noise_sigma),
            "autocorrelation_time_samples": dict(self.autocorrelation_time_samples),
            "effective_samples": self.effective_samples,
            "mismatch": [m.summary_json() for m in self.mismatch],
            "mismatch_detail": [m.to_json() for m in self.mismatch],
            "verdict": self.verdict.label,
            "verdict_detail": self.verdict.to_json(),
            "chosen": self.chosen.label,
            "chosen_params": self.chosen.params_json(),
            "chosen_score": self.chosen.score,
            "candidates": [c.to_json() for c in self.candidates],
            "calibration": {p.name: p.value for p in self.calibration},
            "calibration_detail": [p.to_json() for p in self.calibration],
            "rms_before": dict(self.rms_before), "rms_calibrated": dict(self.rms_calibrated),
            "rms_after": dict(self.rms_after),
            "chi2_nominal": self.chi2_nominal, "samples": self.samples,
            "remaining_mismatch": [m.to_json() for m in self.remaining_mismatch],
            "unexplained": self.unexplained,
            "indistinguishable": self.indistinguishable,
            "simulations": self.simulations,
            "sensor_chain": {c: dict(v) for c, v in self.sensor_chain.items()},
            "noise_model": {c: dict(v) for c, v in self.noise_model.items()},
            "findings": list(self.findings),
            "residual_level": dict(self.residual_level),
            "controller": dict(self.controller),
        }
        if self.validation is not None:
            out["validation"] = self.validation.to_json()
        out["wall_time_s"] = self.wall_time_s
        return out

    @classmethod
    def from_json(cls, d: Mapping) -> DiagnosisResult:
        candidates = tuple(Candidate.from_json(c) for c in d["candidates"])
        chosen = next((c for c in candidates if c.label == d["chosen"]), None)
        if chosen is None:
            raise ValueError(f"chosen model {d['chosen']!r} is not among the candidates")
        return cls(
            scenario=d["scenario"], recording=d["recording"], drive=d["drive"],
            noise_sigma=_floats(d["noise_sigma"]),
            autocorrelation_time_samples=_floats(d["autocorrelation_time_samples"]),
            effective_samples=float(d["effective_samples"]), samples=int(d["samples"]),
            chi2_nominal=float(d["chi2_nominal"]),
            mismatch=tuple(MismatchWindow.from_json(m) for m in d["mismatch_detail"]),
            verdict=Verdict.from_json(d["verdict_detail"]), chosen=chosen, candidates=candidates,
            calibration=tuple(CalibrationParam.from_json(p) for p in d["calibration_detail"]),
            rms_before=_floats(d["rms_before"]), rms_calibrated=_floats(d["rms_calibrated"]),
            rms_after=_floats(d["rms_after"]),
            remaining_mismatch=tuple(MismatchWindow.from_json(m) for m in d["remaining_mismatch"]),
            unexplained=d.get("unexplained"), indistinguishable=d.get("indistinguishable"),
            simulations=int(d["simulations"]),
            validation=None if d.get("validation") is None else ValidationResult.from_json(d["validation"]),
            wall_time_s=float(d["wall_time_s"]),
            sensor_chain=dict(d.get("sensor_chain", {})), noise_model=dict(d.get("noise_model", {})),
            findings=tuple(d.get("findings", ())), residual_level=dict(d.get("residual_level", {})),
            controller=dict(d.get("controller", {})),
        )
