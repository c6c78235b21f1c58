"""A whole vehicle log diagnosed, segment by segment, driven by what was recorded
(``twin diagnose-log``; docs/vehicle_logs.md, "Diagnosing a log").

1. **Segments** (:mod:`twin.diagnosis.log_segments`): every shift the log's events show, with its
   surroundings, and steady stretches between them.
2. **Each segment** (:mod:`twin.diagnosis.log_fit`): the twin replays the logged torque and
   follows the logged actuators (:mod:`twin.diagnosis.log_model`); its calibration (the torque's
   gain and offset, the vehicle's mass, the road, each moving clutch's kiss point and slope, each
   signal's age; a steady stretch holds each age at its median over the shifts, as nothing in it
   times a signal) is fitted, then every effect variant of the library is screened on a small grid
   with the calibration re-adjusted linearly (in a steady stretch, no effect on measured channels
   alone: a signal's extra delay there is its start value's change).
3. **Across segments.** A variant's evidence for one parameter shared by the whole log is first
   the sum of its segments' evidence at each screening value; the ``REFINE_TOP`` best variants are
   refitted in every segment. Their per-segment estimates theta_s +- sigma_s are tested for
   agreement by the chi-square sum (theta_s - theta_bar)^2 / sigma_s^2 about their weighted mean,
   on n - 1 degrees of freedom. Holding one parameter for the whole log costs exactly that
   chi-square, so a variant's evidence for the log is D = sum_s D_s - chi2; where the segments
   disagree more than their errors allow (chi2 above its degrees of freedom), their errors are
   scaled up by the Birge ratio, D divided by chi2 / dof (the Particle Data Group's scale factor
   for inconsistent measurements). Its BIC gain is D - k ln N_eff (N_eff all segments' effective
   samples). A variant appears in a segment where
   its own BIC gain there, D_s - k ln N_eff,s, reaches ``EVIDENCE_MIN``.
4. **Verdict.** The variant of largest BIC gain if that reaches ``EVIDENCE_MIN`` (10, "very
   strong" on Kass and Raftery's scale), ``indistinguishable`` if the runner-up is within
   ``TIE_MARGIN``; else ``none``. (A shared profile that peaks at an end of the parameter's range
   gives the value there with an infinite sigma: the log asks for more than the range holds. Such
   a variant is not identified: it is listed as ``unidentified`` and never named; where it is the
   strongest the verdict is ``none``, else it goes to the best identified one.) A
   named effect must also be **replicated** on the held-out
   shifts: at its value fitted on the training shifts, the held-out shifts' summed evidence for it
   (from their profiles) must itself reach ``EVIDENCE_MIN`` in BIC gain, the naming rule out of
   sample; else the verdict is ``none`` (a difference that only accumulates over many segments,
   none of which shows it, or that a few shifts show and the others do not, is not named). The
   calibration parameters are tested for agreement across segments the same way.
5. **Held-out shifts** (:mod:`twin.diagnosis.log_heldout`): fitted on half the shifts, the twin
   predicts the others.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.stats import chi2 as chi2_dist

from twin.diagnosis import log_model as lm
from twin.diagnosis.log_fit import (
    CAL_ITERS,
    CONSISTENCY_ALPHA,
    Evaluator,
    SegmentFit,
    candidate_variants,
    consistency,
    peak,
    profile_grid,
    screening_values,
)
from twin.diagnosis.log_heldout import heldout
from twin.diagnosis.log_segments import cut_segments, read_log_data, segment_data
from twin.diagnosis.params import free_params
from twin.diagnosis.result import Verdict, VerdictKind
from twin.diagnosis.rules import EVIDENCE_MIN, TIE_MARGIN
from twin.effects import EFFECTS, EffectInstance, check_instance
from twin.errors import TwinInputError
from twin.progress import progress_of

REFINE_TOP = 2           # variants refitted in every segment
STEADY_ITERS = 2         # a steady stretch's calibration iterations (its few parameters are degenerate)


class LogDiagnosis:
    """The diagnosis of one log (module docstring); :meth:`run` does it all."""

    def __init__(self, scenario, log_path, channels_path, *, jobs: int = 2, steady: bool = True, progress=None):
        self.scenario = scenario
        self.layout = scenario.layout
        self.log_path, self.channels_path = str(log_path), str(channels_path)
        self.data = read_log_data(log_path, channels_path, self.layout)
        self.segments = cut_segments(self.data, steady=steady)
        if not any(seg.kind == "shift" for seg in self.segments):
            # the shifts time every signal and carry the effects of an engagement: without one there is
            # nothing to diagnose a log by (module docstring)
            lo, hi = self.data.span_s
            unnamed = "; ".join(f"{src} takes {', '.join(f'{v:g}' for v in sorted(vals))}, which [gears] does not name"
                                for src, vals in self.data.events.unnamed.items() if vals)
            raise TwinInputError(self.log_path, "shifts", f"expected at least one shift between two gears of the "
                                 f"channel map's [gears] with its surroundings inside the log; found none in "
                                 f"{lo:g} to {hi:g} s{f' ({unnamed})' if unnamed else ''}; twin log shows the events")
        self.progress = progress_of(progress)
        self.jobs = jobs
        self.fits: dict[int, SegmentFit] = {}
        self.skipped: dict[int, str] = {}
        self.screened: dict[int, dict] = {}     # segment -> (variant key, values) -> ModelFit
        self.refined: dict[str, dict[int, object]] = {}
        self.ev: Evaluator | None = None
        self.overlay: dict | None = None
        self.ages: dict | None = None

    # -- per segment --
    def _segment(self, seg, variants_, ages: dict | None) -> None:
        sd = segment_data(self.data, seg)
        if any(len(c[2]) < 8 for c in sd.channels):
            self.skipped[seg.index] = "fewer than 8 samples of a compared signal"
            return
        fit = SegmentFit(sd, self.layout, self.scenario.spec, self.ev, ages=ages)
        cal = fit.calibrate(iters=CAL_ITERS if seg.kind == "shift" else STEADY_ITERS)
        if cal.sim is None:
            self.skipped[seg.index] = "the nominal twin's run faulted or its clutches give no gear of the layout"
            return
        self.fits[seg.index] = fit
        jobs = []
        for eid, opts in variants_:
            if seg.kind == "steady" and EFFECTS[eid].output_only:   # it would time a signal: not here
                continue
            for vals in screening_values(eid):
                jobs.append((eid, opts, vals))
        self.screened[seg.index] = fit.screen_all(jobs)

    def run(self) -> dict:
        t_start = time.perf_counter()
        variants_ = candidate_variants(self.scenario.spec)
        self.ev = Evaluator(self.scenario, jobs=self.jobs)
        try:
            with self.progress.task("segments", total=len(self.segments), unit="segment") as task:
                # the shifts first: they time every signal; the steady stretches hold those ages
                for seg in [s for s in self.segments if s.kind == "shift"]:
                    self._segment(seg, variants_, None)
                    task.update(1, last=seg.label)
                self.ages = self._shift_ages()
                for seg in [s for s in self.segments if s.kind == "steady"]:
                    self._segment(seg, variants_, self.ages)
                    task.update(1, last=seg.label)
            ranked = self._rank_screened()
            top = [k for k, _ in ranked[:REFINE_TOP]]
            with self.progress.task("profiles", total=len(top) * len(self.fits), unit="profile") as task:
                for key in top:
                    r = dict(ranked)[key]
                    self.refined[key] = {}
                    for i, fit in self.fits.items():
                        # a timing effect is not screened in a steady stretch
                        if (key, r["values"]) in self.screened[i]:
                            self.refined[key][i] = fit.profile(r["id"], r["options"], dict(r["values"]),
                                                               profile_grid(r["id"]))
                        task.update(1)
            candidates = [self._candidate(key) for key in top]
            candidates.sort(key=lambda c: -c["bic_gain"])
            verdict = self._verdict(candidates)
            calibration = self._calibration(verdict)
            with self.progress.task("held-out shifts", total=None, unit="segment"):
                held = heldout(self, verdict, calibration)
            verdict["replication"] = self._replication(verdict, held)
            verdict["replicated"] = None if verdict["replication"] is None else verdict["replication"]["replicated"]
            if verdict["replicated"] is False:   # not carried to the held-out shifts: no verdict
                verdict = dict(self._verdict([]), named=verdict["verdict"].label, replicated=False,
                               replication=verdict["replication"], unidentified=verdict["unidentified"])
                calibration = self._calibration(verdict)
            self.overlay = self._overlay(verdict)
        finally:
            self.ev.close()
        return self._result(ranked, candidates, verdict, calibration, held, time.perf_counter() - t_start)

    def _replication(self, verdict: dict, held: dict) -> dict | None:
        """The named effect at its training value (held-out validation's) on the held-out shifts: their
        summed evidence there, from their profiles, and its BIC gain, which must reach EVIDENCE_MIN
        (the naming rule, out of sample); None without a named effect or a held-out shift."""
        cand = verdict["candidate"]
        test = [i for i in held.get("test", []) if cand is not None and i in cand["segments"]]
        if cand is None or not test or held.get("effect") is None:
            return None
        (name,) = cand["params"]
        p = EFFECTS[cand["id"]].param(name)
        grid = np.array(cand["grid"])
        theta = held["effect"]["values"][name]
        x, xt = (np.log10(grid), math.log10(theta)) if p.log else (grid, theta)
        d = float(sum(np.interp(xt, x, cand["segments"][i]["profile"]) for i in test))
        n_eff = sum(self.fits[i].n_eff() for i in test)
        gain = d - cand["k"] * math.log(max(n_eff, 2.0))
        return {"segments": test, "value": theta, "evidence": d, "bic_gain": gain,
                "replicated": bool(gain >= EVIDENCE_MIN)}

    def _shift_ages(self) -> dict | None:
        """Every signal's age: its median over the diagnosed shifts (None without any)."""
        shifts = [f for i, f in self.fits.items() if self.segments[i].kind == "shift"]
        if not shifts:
            return None
        return {q: float(np.median([f.cal.ages[q] for f in shifts])) for q in shifts[0].cal.ages}

    # -- across segments --
    def _rank_screened(self) -> list[tuple[str, dict]]:
        """Variants by their log-level evidence on the screening grid (one value shared by all
        segments), best first: (key, {'values', 'evidence', 'bic_gain', 'id', 'options'})."""
        n_eff = sum(f.n_eff() for f in self.fits.values())
        total: dict[tuple, float] = {}
        meta = {}
        for i, by in self.screened.items():
            for (key, vals), m in by.items():
                total[(key, vals)] = total.get((key, vals), 0.0) + m.evidence
                meta[key] = m.effects[0]
        best: dict[str, dict] = {}
        for (key, vals), d in total.items():
            k = len(EFFECTS[meta[key].id].fit_params)
            g = d - k * math.log(max(n_eff, 2.0))
            if key not in best or g > best[key]["bic_gain"]:
                best[key] = {"values": vals, "evidence": d, "bic_gain": g, "id": meta[key].id,
                             "options": dict(meta[key].options)}
        return sorted(best.items(), key=lambda kv: -kv[1]["bic_gain"])

    def _candidate(self, key: str) -> dict:
        """A refitted variant across segments (module docstring, 3.): its evidence profiles summed on
        the shared grid, the cost of sharing one value (the consistency chi-square), the Birge scale,
        the BIC gain; per segment its own best value and evidence."""
        profiles = self.refined[key]
        inst = next(iter(profiles.values()))[0].effects[0]
        name = free_params(inst.id)[0]
        p = EFFECTS[inst.id].param(name)
        grid = np.array(profile_grid(inst.id))
        x = np.log10(grid) if p.log else grid
        k = len(EFFECTS[inst.id].fit_params)
        n_eff = sum(f.n_eff() for f in self.fits.values())
        prof = {i: np.array([m.evidence for m in ms]) for i, ms in profiles.items()}
        total = np.sum(list(prof.values()), axis=0)
        g = int(np.argmax(total))
        per_seg, appears, chi2 = {}, [], 0.0
        for i, d in prof.items():
            xs, ds, sig = peak(x, d)
            chi2 += max(0.0, float(np.max(d)) - float(d[g]))
            g_s = ds - k * math.log(max(self.fits[i].n_eff(), 2.0))
            per_seg[i] = {"evidence": ds, "bic_gain": g_s, "at_shared": float(d[g]), "profile": d.tolist(),
                          "values": {name: _value(p, xs)}, "std": {name: _std(p, xs, sig)}}
            if g_s >= EVIDENCE_MIN:
                appears.append(i)
        dof = len(prof) - 1
        scale = max(1.0, chi2 / dof) if dof > 0 else 1.0   # segments that disagree more than their errors allow
        xv, dv, sig = peak(x, total / scale)
        pv = float(chi2_dist.sf(chi2, dof)) if dof > 0 else None
        params = {name: {"value": _value(p, xv), "std": _std(p, xv, sig), "chi2": chi2, "dof": dof, "p": pv,
                         "n": len(prof), "agree": None if pv is None else bool(pv >= CONSISTENCY_ALPHA)}}
        d_log = max(0.0, dv)
        return {"key": key, "id": inst.id, "options": dict(inst.options), "k": k, "grid": grid.tolist(),
                "shared_index": g, "evidence_sum": float(total[g]), "consistency_chi2": chi2, "consistency_dof": dof,
                "scale": scale, "evidence": d_log, "bic_gain": d_log - k * math.log(max(n_eff, 2.0)),
                "held": {n: v for n, v in inst.values.items() if n != name}, "params": params, "segments": per_seg,
                "appears_in": appears}

    def _verdict(self, candidates: list[dict]) -> dict:
        # a variant whose shared profile peaks at an end of its parameter's range has no finite
        # interval: the log asks for more than the effect holds, a difference it only imitates. It is
        # reported (``unidentified``), never named; and where it is the strongest, no other is named
        # either, since a runner-up's evidence is taken against the same calibrated twin and may be
        # the same difference (module docstring, 4.)
        unidentified = [c["key"] for c in candidates if not identified(c) and c["bic_gain"] >= EVIDENCE_MIN]
        if candidates and not identified(candidates[0]) and candidates[0]["bic_gain"] >= EVIDENCE_MIN:
            return {"verdict": Verdict(kind=VerdictKind.NONE), "candidate": None, "margin": candidates[0]["bic_gain"],
                    "unidentified": unidentified}
        candidates = [c for c in candidates if identified(c)]
        best = candidates[0] if candidates else None
        if best is None or best["bic_gain"] < EVIDENCE_MIN:
            return {"verdict": Verdict(kind=VerdictKind.NONE), "candidate": None,
                    "margin": None if best is None else best["bic_gain"], "unidentified": unidentified}
        values = {n: p["value"] for n, p in best["params"].items() if p["value"] is not None}
        inst = self.instance(best, values)
        tied = tuple(c["key"] for c in candidates[1:] if best["bic_gain"] - c["bic_gain"] < TIE_MARGIN)
        kind = VerdictKind.INDISTINGUISHABLE if tied else VerdictKind.EFFECTS
        runner = candidates[1]["bic_gain"] if len(candidates) > 1 else None
        return {"verdict": Verdict(kind=kind, effects=(inst,), tied=tied), "candidate": best,
                "margin": None if runner is None else best["bic_gain"] - runner, "unidentified": unidentified}

    def instance(self, cand: dict, values: dict) -> EffectInstance:
        """The candidate's effect with ``values`` for its profiled parameter, its others as screened."""
        eff = EFFECTS[cand["id"]]
        vals = {}
        for p in eff.params:
            v = values.get(p.name, cand["held"].get(p.name, p.default))
            vals[p.name] = float(min(max(v, p.lower), p.upper))
        return check_instance(EffectInstance(cand["id"], vals, cand["options"]), self.layout, "diagnosis", cand["id"])

    def chosen(self, i: int, verdict: dict):
        """Segment i's fit under the verdict's model (the calibrated nominal twin for ``none``)."""
        cand = verdict["candidate"]
        if cand is None or i not in self.refined[cand["key"]]:
            return self.fits[i].cal
        return self.refined[cand["key"]][i][cand["shared_index"]]   # at the value the log shares

    def _calibration(self, verdict: dict) -> dict:
        """Every calibration parameter but the road (local to each segment) across segments: the
        estimates under the verdict's model, their weighted mean and the agreement test."""
        rows: dict[str, list] = {}
        for i, fit in self.fits.items():
            cal = fit.calibration()
            m = self.chosen(i, verdict)
            for p, zi in zip(fit.params, m.z):
                if p.kind in lm.LOCAL_KINDS:
                    continue
                std = cal[p.name]["std"]
                prior = cal[p.name]["prior_std"]
                if prior is not None and std > 0.5 * prior:   # the segment barely informs it: its prior speaks
                    continue
                rows.setdefault(p.name, []).append((p.value(zi), std))
        ages: dict[str, list] = {}
        for i in self.fits:
            if self.segments[i].kind == "shift":   # a steady stretch does not tell a signal's age from its start
                for q, a in self.chosen(i, verdict).ages.items():
                    ages.setdefault(q, []).append(a)
        out = {name: consistency(est) for name, est in rows.items()}
        for q, a in ages.items():
            out[f"age:{q}"] = {"value": float(np.median(a)), "std": float(np.std(a)), "n": len(a), "chi2": None,
                               "dof": len(a) - 1, "p": None, "agree": None}
        return out

    def _overlay(self, verdict: dict) -> dict | None:
        """The arrays of one shift's overlay (twin.report.log_plots): the shift where the verdict's
        effect has the most evidence, else the first shift diagnosed."""
        shifts = [s for s in self.segments if s.kind == "shift" and s.index in self.fits]
        if not shifts:
            return None
        cand = verdict["candidate"]
        seg = max(shifts, key=lambda s: cand["segments"].get(s.index, {}).get("evidence", 0.0)) if cand else shifts[0]
        fit = self.fits[seg.index]
        chosen = self.chosen(seg.index, verdict)
        local = {k: v for k, v in fit.values(chosen.z).items() if next(p for p in fit.params if p.name == k).kind
                 in lm.LOCAL_KINDS}
        sims = self.ev.many([fit.task(chosen.z, chosen.effects), (fit.sd, local, [])])
        sd = fit.sd
        chans = {}
        extra = lm.extra_delays(chosen.effects, sd)
        for ch in sd.channels:
            q = ch[0]
            entry = {"t": ch[2], "log": ch[3]}
            for name, sim, age in (("fitted", sims[0], chosen.ages.get(q, 0.0) + extra.get(q, 0.0)),
                                   ("nominal", sims[1], 0.5 * ch[4])):
                entry[name] = None if sim is None else lm.predict(sim, ch, age)
            chans[q] = entry
        vals = fit.values(chosen.z)
        t_tq = sd.torque_t
        acts = {c: (a[0], a[1]) for c, a in sd.actuators.items() if c in lm.moving_clutches(sd)}
        events = {src: v[0] - seg.t0_s for src, v in seg.sources.items()}
        return {"segment": seg.index, "label": seg.label, "t0_s": seg.t0_s, "channels": chans,
                "torque": {"t": t_tq, "logged": sd.torque,
                           "replayed": (sd.torque - vals.get("offset_Nm", 0.0)) / vals.get("gain", 1.0)},
                "actuators": acts, "events": events, "model": chosen.key}

    def _result(self, ranked, candidates, verdict, calibration, held, wall) -> dict:
        segs = []
        for seg in self.segments:
            row = seg.to_json()
            if seg.index in self.skipped:
                row["skipped"] = self.skipped[seg.index]
                segs.append(row)
                continue
            fit = self.fits[seg.index]
            best = max(self.screened[seg.index].values(), key=lambda m: m.evidence)
            row.update({"calibration": fit.calibration(), "sigma_rad_s": dict(fit.sigma), "tau": dict(fit.tau),
                        "samples": dict(fit.n), "ages_s": dict(fit.cal.ages), "best_screened": best.key,
                        "best_screened_evidence": best.evidence,
                        "candidates": {c["key"]: c["segments"].get(seg.index) for c in candidates},
                        "appears": [c["key"] for c in candidates if seg.index in c["appears_in"]]})
            segs.append(row)
        v = verdict["verdict"]
        return {"log": self.log_path, "channels": self.channels_path, "scenario": str(self.scenario.path),
                "model": self.layout.name, "wall_time_s": wall, "simulations": self.ev.count,
                "span_s": list(self.data.span_s), "event_source": self.data.events.source,
                "verdict": v.label, "verdict_detail": v.to_json(), "verdict_margin": verdict["margin"],
                "verdict_replicated": verdict.get("replicated"), "verdict_not_replicated": verdict.get("named"),
                "replication": verdict.get("replication"),
                "unidentified": list(verdict.get("unidentified", [])),
                "verdict_candidate": verdict["candidate"]["key"] if verdict["candidate"] else None,
                "evidence_min": EVIDENCE_MIN, "tie_margin": TIE_MARGIN, "consistency_alpha": CONSISTENCY_ALPHA,
                "screened": [{"key": k, **{x: y for x, y in r.items() if x != "values"}, "values": dict(r["values"])}
                             for k, r in ranked], "candidates": candidates, "calibration": calibration,
                "heldout": held, "segments": segs, "notes": list(self.data.notes)}


def identified(candidate: dict) -> bool:
    """Whether a variant's shared value has a finite interval (its profile does not peak at an end
    of the parameter's range)."""
    return all(math.isfinite(p["std"]) for p in candidate["params"].values() if p["std"] is not None)


def _value(p, x: float) -> float:
    return float(10.0 ** x) if p.log else float(x)


def _std(p, x: float, sig: float) -> float:
    """A profile's 1 sigma in the parameter's own unit (from its fitting scale)."""
    return float(10.0 ** x * math.log(10) * sig) if p.log and math.isfinite(sig) else float(sig)


def diagnose_log(scenario, log_path, channels_path, *, jobs: int = 2, steady: bool = True, progress=None) -> dict:
    """Diagnose a whole log (module docstring); the result as :meth:`LogDiagnosis.run` gives it."""
    return LogDiagnosis(scenario, log_path, channels_path, jobs=jobs, steady=steady, progress=progress).run()
