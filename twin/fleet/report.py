"""The fleet report: how many units got each verdict (recordings and logs alike), each named
effect's parameters across the units that have it, the calibration across all units (a recording's
as a relative change from nominal, a log's as fitted, apart), and the units that stand out.

A unit stands out on a parameter when it lies more than ``OUTLIER_SIGMA`` robust sigmas from the
fleet's median, the robust sigma being the median absolute deviation scaled to a normal's
(``MAD_TO_SIGMA`` x median |x - median|): the spread of the many, which the few it looks for do
not inflate as they would a standard deviation. A parameter is scanned once ``MIN_UNITS`` units
have it; one whose MAD is zero (most units alike) is not, and the report says so."""

from __future__ import annotations

import math
import re
import statistics
from typing import Mapping, Sequence

from twin.fleet.tasks import LOG_CALIBRATION, is_log_detail, log_calibration, log_effects

OUTLIER_SIGMA = 3.0
MAD_TO_SIGMA = 1.4826   # 1 / Phi^-1(3/4): a normal's sigma from its median absolute deviation
MIN_UNITS = 5


def robust(values: Sequence[float]) -> dict:
    """Median, MAD sigma, mean, standard deviation, range and count of ``values``."""
    x = [float(v) for v in values]
    med = statistics.median(x)
    mad = statistics.median([abs(v - med) for v in x])
    return {"n": len(x), "median": med, "mad_sigma": MAD_TO_SIGMA * mad, "mean": statistics.fmean(x),
            "std": statistics.stdev(x) if len(x) > 1 else 0.0, "min": min(x), "max": max(x)}


def outliers(values: Mapping[str, float], name: str) -> tuple[list[dict], str | None]:
    """The units of ``values`` (unit -> value) more than OUTLIER_SIGMA MAD sigmas from the median,
    and a note when the parameter could not be scanned."""
    if len(values) < MIN_UNITS:
        return [], f"{name}: {len(values)} unit(s), fewer than {MIN_UNITS}: not scanned"
    s = robust(list(values.values()))
    if s["mad_sigma"] == 0:
        return [], f"{name}: median absolute deviation 0 (most units alike): not scanned"
    out = []
    for unit, v in values.items():
        z = (v - s["median"]) / s["mad_sigma"]
        if abs(z) > OUTLIER_SIGMA:
            out.append({"unit": unit, "parameter": name, "value": v, "median": s["median"],
                        "mad_sigma": s["mad_sigma"], "z": z})
    return out, None


def _recording_effects(d: Mapping) -> list[tuple[str, list[dict]]]:
    """A recording's named effects (label, parameters), as :func:`twin.fleet.tasks.log_effects` gives a log's."""
    if d["verdict_detail"]["kind"] not in ("effects", "indistinguishable"):
        return []
    chosen = next(c for c in d["candidates"] if c["effect"] == d["chosen"])
    return [(e["label"], e["params"]) for e in chosen["effects"]]


def fleet_report(units: Sequence[str], records: Sequence[Mapping], sources: Sequence[str] | None = None) -> dict:
    """The report of a fleet (``units[i]``'s task record ``records[i]``, twin.fleet.tasks, of a
    ``sources[i]``, ``recording`` or ``log``), as JSON."""
    sources = list(sources) if sources is not None else ["recording"] * len(units)
    verdicts: dict[str, int] = {}
    kinds: dict[str, int] = {}
    errors = []
    effects: dict[str, dict] = {}
    calibration: dict[str, dict[str, float]] = {}
    log_cal: dict[str, dict[str, float]] = {}
    for unit, rec in zip(units, records):
        row = rec["row"]
        if row.get("status") != "ok":
            errors.append({"unit": unit, "error": row.get("error")})
            continue
        d = rec["detail"]
        verdicts[d["verdict"]] = verdicts.get(d["verdict"], 0) + 1
        kind = d["verdict_detail"]["kind"]
        kinds[kind] = kinds.get(kind, 0) + 1
        if is_log_detail(d):
            for name, c in log_calibration(d).items():
                log_cal.setdefault(name, {})[unit] = c["value"]
            named = log_effects(d)
        else:
            for p in d["calibration_detail"]:
                calibration.setdefault(p["name"], {})[unit] = p["value"]
            named = _recording_effects(d)
        for label, params in named:
            eff = effects.setdefault(label, {"units": [], "params": {}})
            eff["units"].append(unit)
            for p in params:
                if p.get("fixed"):
                    continue
                par = eff["params"].setdefault(p["name"], {"unit": p["unit"], "values": {}, "uncertainty": {}})
                par["values"][unit] = p["value"]
                par["uncertainty"][unit] = p["std"]
    found, notes = [], []
    for label, eff in sorted(effects.items()):
        for name, par in sorted(eff["params"].items()):
            par.update(robust(list(par["values"].values())))
            o, note = outliers(par["values"], f"{label}.{name}")
            found += o
            notes += [note] if note else []
    cal, lcal = {}, {}
    for prefix, into, by in (("calibration", cal, calibration), (LOG_CALIBRATION, lcal, log_cal)):
        for name, vals in sorted(by.items()):
            finite = {u: v for u, v in vals.items() if v is not None and math.isfinite(v)}
            if not finite:
                continue
            into[name] = {"values": finite, **robust(list(finite.values()))}
            o, note = outliers(finite, f"{prefix}.{name}")
            found += o
            notes += [note] if note else []
    found.sort(key=lambda o: (-abs(o["z"]), o["unit"], o["parameter"]))
    return {"units": len(units), "diagnosed": len(units) - len(errors), "errors": errors,
            "recordings": sum(s != "log" for s in sources), "logs": sum(s == "log" for s in sources),
            "verdicts": dict(sorted(verdicts.items(), key=lambda kv: (-kv[1], kv[0]))),
            "verdict_kinds": dict(sorted(kinds.items())),
            "spread": f"robust sigma = {MAD_TO_SIGMA} x the median absolute deviation from the median",
            "outlier_sigma": OUTLIER_SIGMA, "min_units": MIN_UNITS,
            "effects": {k: effects[k] for k in sorted(effects)}, "calibration": cal, "log_calibration": lcal,
            "outliers": found,
            "not_scanned": notes}


def safe_name(label: str) -> str:
    """A label as a file name: ``backlash[input]`` -> ``backlash_input``."""
    return re.sub(r"_+", "_", re.sub(r"[^A-Za-z0-9.-]+", "_", label)).strip("_") or "effect"


def _g(x) -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.4g}"


def report_markdown(rep: Mapping, figures: Mapping[str, str]) -> str:
    """The report in words and tables (``figures``: what -> file name)."""
    logs = rep.get("logs", 0)
    what = f" ({rep['units'] - logs} recording(s), {logs} log(s))" if logs else ""
    lines = ["# Fleet diagnosis", "",
             f"{rep['units']} unit(s){what}: {rep['diagnosed']} diagnosed, {len(rep['errors'])} with an error.", "",
             "## Verdicts", "", "| verdict | units |", "|---|---|"]
    lines += [f"| {v} | {n} |" for v, n in rep["verdicts"].items()]
    if "verdicts" in figures:
        lines += ["", f"![verdicts]({figures['verdicts']})"]
    lines += ["", "## Parameters across the fleet", "",
              f"Spread: {rep['spread']}; a unit stands out beyond {rep['outlier_sigma']:g} of them from the median "
              f"(scanned from {rep['min_units']} units on).", ""]
    for label, eff in rep["effects"].items():
        lines += [f"### {label} ({len(eff['units'])} unit(s))", "",
                  "| parameter | unit | n | median | robust sigma | mean | std | min | max |", "|---|---|---|---|---|---|---|---|---|"]
        for name, p in eff["params"].items():
            lines.append(f"| {name} | {p['unit']} | {p['n']} | {_g(p['median'])} | {_g(p['mad_sigma'])} | "
                         f"{_g(p['mean'])} | {_g(p['std'])} | {_g(p['min'])} | {_g(p['max'])} |")
        if label in figures:
            lines += ["", f"![{label}]({figures[label]})"]
        lines.append("")
    if rep["calibration"]:
        lines += ["### Calibration (relative change from nominal)", "",
                  "| parameter | n | median | robust sigma | min | max |", "|---|---|---|---|---|---|"]
        for name, p in rep["calibration"].items():
            lines.append(f"| {name} | {p['n']} | {p['median']:+.4f} | {p['mad_sigma']:.4f} | {p['min']:+.4f} | "
                         f"{p['max']:+.4f} |")
        if "calibration" in figures:
            lines += ["", f"![calibration]({figures['calibration']})"]
        lines.append("")
    if rep.get("log_calibration"):
        lines += ["### Log calibration (as fitted: the logged torque's gain and offset in N m, the mass as a factor of "
                  "the layout's, each clutch's map)", "",
                  "| parameter | n | median | robust sigma | min | max |", "|---|---|---|---|---|---|"]
        for name, p in rep["log_calibration"].items():
            lines.append(f"| {name} | {p['n']} | {_g(p['median'])} | {_g(p['mad_sigma'])} | {_g(p['min'])} | "
                         f"{_g(p['max'])} |")
        if "log_calibration" in figures:
            lines += ["", f"![log calibration]({figures['log_calibration']})"]
        lines.append("")
    lines += ["## Units that stand out", ""]
    if rep["outliers"]:
        lines += ["| unit | parameter | value | fleet median | robust sigmas |", "|---|---|---|---|---|"]
        lines += [f"| {o['unit']} | {o['parameter']} | {_g(o['value'])} | {_g(o['median'])} | {o['z']:+.1f} |"
                  for o in rep["outliers"]]
    else:
        lines.append(f"None beyond {rep['outlier_sigma']:g} robust sigmas.")
    if rep["not_scanned"]:
        lines += [""] + [f"- {n}" for n in rep["not_scanned"]]
    if rep["errors"]:
        lines += ["", "## Errors", "", "| unit | error |", "|---|---|"]
        lines += [f"| {e['unit']} | {str(e['error']).replace('|', '/')} |" for e in rep["errors"]]
    return "\n".join(lines) + "\n"
