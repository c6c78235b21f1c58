"""The diagnosis's thresholds and tolerances, each with its reason."""

from __future__ import annotations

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

BATCH_SIZES = (10, 20, 50, 100, 200)   # samples; 10 ms to 0.2 s at 1 kHz
