"""Held-out validation within one log: the twin fitted on some shifts predicts the others.

The log's shift segments are taken in time order, in pairs: the 1st and 2nd, 5th and 6th, ... and
every steady stretch are **training**, the 3rd and 4th, 7th and 8th, ... **test** (pairs, so that
a log whose shifts alternate up and down has both in each set). From the training segments alone
come the log's calibration (each parameter's weighted mean over the segments that inform it, as
:func:`twin.diagnosis.log_fit.consistency` gives it; a clutch's map where no training
segment moves it stays at its start), each signal's age (the median over the training shifts: a
steady stretch, whose speeds change slowly, does not tell a signal's age from its start speed),
and the verdict's effect (at the peak of their summed evidence profiles). A test segment is then
run with those values and nothing fitted on it but its own parameters
(:data:`twin.diagnosis.log_model.LOCAL_KINDS`: the road torque and its rate, the grade and the
brake, and the start speed: no other segment can know them), by one Gauss-Newton step, each signal
weighted alike. The **nominal twin** is run the same way with nominal values: the logged torque as
it is (gain 1, offset 0), the layout's mass, each clutch's map at its start, each signal at half
its largest age, no effect.

Reported per compared signal, over all test samples: the residual RMS of the nominal twin, of the
fitted calibration alone (its signals at the calibration's own ages), and of the fitted twin with
the verdict's effect (at the ages its fits have beside the effect's delays); the reduction is
1 - RMS_fitted / RMS_nominal, and its mean over signals.
"""

from __future__ import annotations

import numpy as np

from twin.diagnosis import log_model as lm
from twin.diagnosis.log_fit import consistency, peak
from twin.diagnosis.log_segments import segment_data
from twin.effects import EFFECTS

LOCAL_STEP = 1.0    # the local parameters' forward-difference step, in their fitting scale


def _global_values(dx, train: list[int], names: list[str]) -> dict:
    rows: dict[str, list] = {}
    for i in train:
        fit = dx.fits[i]
        cal = fit.calibration()
        for name, c in cal.items():
            if c["kind"] in lm.LOCAL_KINDS:
                continue
            if c["prior_std"] is not None and c["std"] > 0.5 * c["prior_std"]:
                continue
            rows.setdefault(name, []).append((c["value"], c["std"]))
    out = {}
    for name, est in rows.items():
        c = consistency(est)
        if c["value"] is not None:
            out[name] = c["value"]
    return out


def _effect(dx, verdict, train: list[int]):
    """The verdict's effect at the peak of its training segments' summed profiles."""
    cand = verdict["candidate"]
    if cand is None:
        return None
    (name,) = [n for n in cand["params"]]
    p = EFFECTS[cand["id"]].param(name)
    prof = [np.array(cand["segments"][i]["profile"]) for i in train if i in cand["segments"]]
    if not prof:
        return dx.instance(cand, {name: cand["params"][name]["value"]})
    grid = np.array(cand["grid"])
    xv, _, _ = peak(np.log10(grid) if p.log else grid, np.sum(prof, axis=0))
    return dx.instance(cand, {name: float(10.0 ** xv) if p.log else xv})


def _residual(sim, sd, ages: dict, effects=()) -> dict:
    if sim is None:
        return None
    extra = lm.extra_delays(effects, sd)
    return {ch[0]: ch[3] - lm.predict(sim, ch, ages[ch[0]] + extra.get(ch[0], 0.0)) for ch in sd.channels}


def _ages(model, sd) -> dict:
    """A model's signal ages: the fitted ones, the nominal twin's half of each largest age."""
    return model[2] if model[2] is not None else {ch[0]: 0.5 * ch[4] for ch in sd.channels}


def heldout(dx, verdict, calibration) -> dict:
    """The held-out validation of a diagnosed log (module docstring)."""
    shifts = [s for s in dx.segments if s.kind == "shift" and s.index in dx.fits]
    if len(shifts) < 2:
        return {"note": "fewer than two diagnosed shifts: nothing to hold out", "train": [], "test": []}
    test = [s.index for k, s in enumerate(shifts) if (k // 2) % 2 == 1]
    train = [s.index for s in shifts if s.index not in test] + [s.index for s in dx.segments
                                                                if s.kind == "steady" and s.index in dx.fits]
    names = sorted({p.name for i in train for p in dx.fits[i].params})
    values = _global_values(dx, train, names)
    timed = [i for i in train if dx.segments[i].kind == "shift"]   # a steady stretch does not time a signal
    qs = {q for i in timed for q in dx.fits[i].cal.ages}
    ages = {q: float(np.median([dx.fits[i].cal.ages[q] for i in timed])) for q in qs}   # the calibration's own
    inst = _effect(dx, verdict, train)
    models = {"nominal": ({}, [], None), "calibrated": (values, [], ages)}
    if inst is not None:   # the ages beside the effect's delays, as its fits have them
        models["fitted"] = (values, [inst], {q: float(np.median([dx.chosen(i, verdict).ages[q] for i in timed]))
                                            for q in qs})
    sds = {i: segment_data(dx.data, dx.segments[i]) for i in test}
    local = {i: lm.calibration_params(sds[i], dx.layout, dx.scenario.spec, local_only=True) for i in test}

    def task(i, m, z):
        return (sds[i], dict(models[m][0], **lm.values_of(local[i], z)), [e.to_json() for e in models[m][1]])

    # j: the local parameter stepped (-1: none)
    jobs = [(i, m, j) for i in test for m in models for j in range(-1, len(local[i]))]
    steps = {(i, m, j): np.eye(len(local[i]))[j] * LOCAL_STEP if j >= 0 else np.zeros(len(local[i]))
             for i, m, j in jobs}
    sims = dict(zip(jobs, dx.ev.many([task(i, m, steps[(i, m, j)]) for i, m, j in jobs])))
    z_local = {}
    for i in test:
        sd = sds[i]
        for m in models:
            a, effs = _ages(models[m], sd), models[m][1]
            r0 = _residual(sims[(i, m, -1)], sd, a, effs)
            rs = [_residual(sims[(i, m, j)], sd, a, effs) for j in range(len(local[i]))]
            if r0 is None or any(r is None for r in rs):
                z_local[(i, m)] = np.zeros(len(local[i]))
                continue
            w = {q: 1.0 / max(float(np.sqrt(np.mean(r ** 2))), 1e-9) for q, r in r0.items()}   # each signal alike
            b = np.concatenate([r0[q] * w[q] for q in r0])
            G = np.column_stack([np.concatenate([(r[q] - r0[q]) * w[q] for q in r0]) / LOCAL_STEP for r in rs])
            z_local[(i, m)] = np.linalg.lstsq(G, -b, rcond=None)[0]
    jobs2 = [(i, m) for i in test for m in models]
    sims2 = dx.ev.many([task(i, m, z_local[(i, m)]) for i, m in jobs2])
    pooled: dict[str, dict[str, list]] = {m: {} for m in models}
    rows = []
    for (i, m), sim in zip(jobs2, sims2):
        sd = sds[i]
        r = _residual(sim, sd, _ages(models[m], sd), models[m][1])
        row = {"segment": i, "model": m, "local": lm.values_of(local[i], z_local[(i, m)]), "faulted": r is None}
        if r is not None:
            row["rms_rad_s"] = {q: float(np.sqrt(np.mean(x ** 2))) for q, x in r.items()}
            for q, x in r.items():
                pooled[m].setdefault(q, []).append(x)
        rows.append(row)
    rms = {m: {q: float(np.sqrt(np.mean(np.concatenate(xs) ** 2))) for q, xs in by_q.items()}
           for m, by_q in pooled.items()}
    out = {"train": train, "test": test, "values": values, "ages_s": ages,
           "ages_fitted_s": models["fitted"][2] if "fitted" in models else None,
           "effect": None if inst is None else inst.to_json(), "rms_rad_s": rms, "segments": rows}
    for m in models:
        if m == "nominal" or not rms.get(m) or not rms.get("nominal"):
            continue
        red = {q: 1.0 - rms[m][q] / rms["nominal"][q] for q in rms[m] if rms["nominal"].get(q, 0) > 0}
        out[f"reduction_{m}"] = red
        out[f"mean_reduction_{m}"] = float(np.mean(list(red.values()))) if red else None
    return out
