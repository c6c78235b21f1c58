"""The diagnosis's thresholds and tolerances, each with its reason."""

from __future__ import annotations

LOCATE_WINDOW_S = 0.025      # residual smoothed over this window to locate mismatches
LOCATE_SIGMA = 5.0           # ... and flagged where it exceeds this many sigma of smoothed noise
MERGE_GAP_S = 0.05           # flagged stretches closer than this are one window
EVIDENCE_MIN = 10.0          # BIC units: "very strong" evidence (Kass & Raftery) to add physics ...
MODEL_FORM_EVIDENCE = 53.0   # ... or more: per engagement of the recording, the most evidence any
                             # effect of the library gained on a no-effect recording of a rig that
                             # differs from the twin in form (what a difference of form alone buys,
                             # at the engagements), over 70 training recordings of bench_base (the
                             # allowance below in place; `python -m twin.diagnosis.allowance
                             # --diagnoses-only`): stepped and daq 7000-7009, stepped 7010-7039 and
                             # 9000-9019; 105.82 BIC units, clutch_lag on stepped seed 9004, over its
                             # 2 engagements, rounded up (20 more, stepped 9020-9039: at most 98.9;
                             # docs/diagnosis.md, "The evidence an effect needs")
MODEL_FORM_STEADY_EVIDENCE_PER_S = 8.04  # ... or, with the chi-square counted outside the engagement
                             # segments alone, this per second of the recording outside them (and
                             # EVIDENCE_MIN at least): the most any candidate gained there on 90
                             # no-effect recordings (the 70 above and stepped 9020-9039), 36.59
                             # (inertia_error[ring1] on stepped seed 9031) over 4.554 s, rounded up; the first 70
                             # gave 17.75, which 3 of the last 20 exceeded (docs/diagnosis.md)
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
NUISANCE_TOLERANCE = {"load": 0.01, "capacity": 0.10, "inertia": 0.03, "planet_mass": 0.05, "damping": 0.30}
NUISANCE_BOUND = 0.5         # the calibration moves a parameter by at most +-50%
PLAUSIBLE_SIGMAS = 3.0       # a calibrated value further than this many tolerance sigmas from nominal,
                             # or at its bound, is reported as a finding

# The event model. Each engagement is split into segments by the time since its on-coming lock
# closed (or since the command where it never does): the first from EVENT_LEAD_S before the shift
# command (the command's own jitter) to EVENT_SEGMENTS_S[0] after the lock, then one segment up to
# each further edge. A different engagement (its friction law near lock, lock detection, actuation
# timing) leaves the speed loop in another state at the lock, which it then settles; the tail
# segments cover that settling. Inside segment j each channel's noise sigma is inflated to
# sigma sqrt(1 + A_j^2), with A_j the model-form residual measured there, in noise sigmas, on
# no-effect recordings of rigs that differ from the twin in form (docs/diagnosis.md, "The
# model-form allowance"); no inflation after the last edge.
EVENT_LEAD_S = 0.002
EVENT_SEGMENTS_S = (0.08, 0.16, 0.32, 0.64)
EVENT_TAIL_S = EVENT_SEGMENTS_S[0]
# A_j per channel and segment, measured by `python -m twin.diagnosis.allowance --allowance-only`
# (train stepped,daq; bench_base, no effect, seeds 7000-7002; the largest over the six
# recordings, all of it the stepped rig's; docs/diagnosis.md gives every recording's numbers).
EVENT_ALLOWANCE: dict[str, tuple[float, ...]] = {
    "input_speed_rpm": (13.24, 4.66, 3.59, 2.03),
    "output_speed_rpm": (1.8, 0.56, 0.0, 0.0),
    "input_torque_Nm": (20.86, 13.99, 7.68, 3.68),
}
BATCH_SIZES = (10, 20, 50, 100, 200)   # samples; 10 ms to 0.2 s at 1 kHz

# A window of the whitened residual is significant where white noise would reach it anywhere in the
# recording with this probability or less (the family-wise error of the "unexplained" rule).
SIGNIFICANCE_ALPHA = 0.01

# A sampled controller's computation delay is chosen from the data within this many samples of the
# documented one (twin.diagnosis.search.Diagnosis.choose_controller_delay).
CONTROLLER_DELAY_SEARCH = 1



def steady_evidence_needed(steady_s: float) -> float:
    """The evidence an effect must gain outside the engagement segments (over ``steady_s`` seconds
    of the recording) to be named whatever it gains at the engagements."""
    return max(EVIDENCE_MIN, MODEL_FORM_STEADY_EVIDENCE_PER_S * steady_s)


def evidence_needed(engagements: int) -> float:
    """The evidence the first effect must gain over the calibrated twin to be named, on a recording
    with this many engagements (shifts)."""
    return max(EVIDENCE_MIN, MODEL_FORM_EVIDENCE * engagements)
