"""The diagnosis as a Markdown report."""

from __future__ import annotations

from pathlib import Path


def report_markdown(result: dict) -> str:
    """The diagnosis in words a transmission engineer reads in a minute."""
    lines = [f"# Diagnosis of {Path(result['recording']).name}", ""]
    v = result["verdict"]
    if v == "none":
        lines.append("**Verdict: none.** After calibrating the rig's toleranced parameters the twin explains the "
                     "recording to the noise; no effect of the library earns its extra parameters.")
    elif v == "unexplained":
        lines.append(f"**Verdict: unexplained.** The best candidate ({result['chosen']}) still leaves structured "
                     f"residual: {result['unexplained']}. The missing physics is likely outside the library.")
    else:
        lines.append(f"**Verdict: {v}.** Evidence {result['chosen_score']:.0f} (effective BIC units over the calibrated "
                     f"twin; 10 is very strong).")
        params = {k: val for k, val in result["chosen_params"].items() if k != "options"}
        lines.append("")
        lines.append("Fitted parameters (1 sigma, inflated by the residual's autocorrelation time): " +
                     ", ".join(f"{k} = {val:.4g}" for k, val in params.items() if not k.endswith("_std") and
                               not isinstance(val, dict)) + (" " + ", ".join(
                                   f"({k} {val:.2g})" for k, val in params.items() if k.endswith("_std")) if params else ""))
    lines += ["", "## Where the nominal twin and the recording disagree", ""]
    if result["mismatch"]:
        lines.append("| channel | from (s) | to (s) | peak (sigma) |")
        lines.append("|---|---|---|---|")
        for m in result["mismatch"][:8]:
            lines.append(f"| {m['channel']} | {m['t_start_s']:.3f} | {m['t_end_s']:.3f} | {m['peak_sigma']:.1f} |")
    else:
        lines.append("Nowhere beyond the noise.")
    lines += ["", "Noise sigma estimated from the data: " + ", ".join(
        f"{c} {s:.3g}" for c, s in result["noise_sigma"].items()), ""]
    lines += ["## Fit", "", "| channel | RMS nominal | RMS calibrated | RMS refitted |", "|---|---|---|---|"]
    for c in result["rms_before"]:
        lines.append(f"| {c} | {result['rms_before'][c]:.4g} | {result['rms_calibrated'][c]:.4g} | "
                     f"{result['rms_after'][c]:.4g} |")
    if "validation" in result:
        val = result["validation"]
        lines += ["", f"Held-out recording {Path(val['recording']).name}, the fitted model applied unchanged:", "",
                  "| channel | RMS nominal | RMS calibrated | RMS refitted |", "|---|---|---|---|"]
        for c in val["rms_before"]:
            lines.append(f"| {c} | {val['rms_before'][c]:.4g} | {val['rms_calibrated'][c]:.4g} | "
                         f"{val['rms_after'][c]:.4g} |")
    if result.get("indistinguishable"):
        lines += ["", "**Cannot be told apart here:** " + result["indistinguishable"]]
    lines += ["", "## Candidates", "", "| model | score | parameters |", "|---|---|---|"]
    for c in result["candidates"][:6]:
        ps = ", ".join(f"{k}={val:.3g}" for k, val in c["params"].items() if isinstance(val, float) and not k.endswith("_std"))
        lines.append(f"| {c['effect']} | {c['score']:.1f} | {ps} |")
    lines += ["", "Calibration (relative change of each toleranced parameter): " +
              ", ".join(f"{k} {v:+.3%}" for k, v in result["calibration"].items()),
              "", f"{result['simulations']} twin simulations, {result.get('wall_time_s', 0):.1f} s."]
    return "\n".join(lines) + "\n"
