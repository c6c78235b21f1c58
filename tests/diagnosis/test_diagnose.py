"""The diagnosis: its statistics on synthetic data with known answers, its errors on bad input, and
(slow) end-to-end cases from the test bench with the answer kept apart."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from twin.cli import main
from twin.diagnosis.noise import fit_ar
from twin.diagnosis.result import VerdictKind
from twin.diagnosis.stats import locate, noise_sigma
from twin.diagnosis.verdict import diagnose
from twin.effects import EffectInstance, check_instance
from twin.io.recording import Recording, RecordingMeta, write_recording
from twin.io.scenario import load_scenario
from twin.rig.testbench import record_case


def test_autocorrelation_time_not_fooled_by_differenced_quantization():
    # Encoder speed noise is a difference of quantized angles: lag-one correlation -0.5. On top,
    # a slow misfit (a 2 Hz sine of half the noise's size). A summed autocorrelation would stop at
    # lag one and call it white; the AR model sees the slow part: tau well above 1.
    rng = np.random.default_rng(3)
    q = rng.uniform(-0.5, 0.5, 60001)
    t = np.arange(60000) / 1000
    r = np.diff(q) + 0.2 * np.sin(2 * np.pi * 2 * t)
    assert fit_ar(r).integrated_time() > 5


def test_noise_sigma_from_differences_ignores_the_signal():
    # White noise of sigma 0.3 on a large smooth signal: the first-difference MAD estimate
    # recovers sigma within 5% (6000 samples: the estimator's spread is about 1.5%).
    rng = np.random.default_rng(0)
    t = np.linspace(0, 6, 6000)
    y = 200 * np.sin(t) + 50 * t + rng.normal(0, 0.3, t.size)
    assert noise_sigma(y) == pytest.approx(0.3, rel=0.05)


@pytest.mark.parametrize("rho", [0.0, 0.5, 0.9])
def test_autocorrelation_time_of_ar1(rho):
    # AR(1) with coefficient rho has integrated autocorrelation time (1 + rho) / (1 - rho); the
    # Yule-Walker AR fit gives rho to about 1/sqrt(60000) = 0.004, so the time within 5%.
    rng = np.random.default_rng(1)
    e = rng.normal(size=60000)
    x = np.empty_like(e)
    x[0] = e[0]
    for i in range(1, len(e)):
        x[i] = rho * x[i - 1] + e[i]
    assert fit_ar(x).integrated_time() == pytest.approx((1 + rho) / (1 - rho), rel=0.05)


class _Exp:
    """Just what locate() reads."""

    def __init__(self, n, rate=1000.0):
        self.recording = type("R", (), {"time_s": np.arange(n) / rate,
                                        "meta": type("M", (), {"sample_rate_hz": rate})()})()
        self.channels = ("input_speed_rpm",)


def test_locate_finds_an_injected_mismatch():
    # A 2-sigma step lasting 0.2 s in unit white noise: smoothed over 25 ms it stands at
    # 2 sqrt(25) = 10 sigma; located within one smoothing window of its true edges, and nothing
    # else is flagged.
    rng = np.random.default_rng(2)
    r = rng.normal(size=6000)
    r[3000:3200] += 2.0
    (w,) = locate(_Exp(6000), r)
    assert w["channel"] == "input_speed_rpm"
    assert abs(w["t_start_s"] - 3.0) < 0.025 and abs(w["t_end_s"] - 3.2) < 0.025
    assert 7 < w["peak_sigma"] < 14


def _recording(tmp_path, scenario, effects, seed, name="rec.csv"):
    rec, answer, _ = record_case(scenario, effects, seed=seed)
    path = tmp_path / name
    write_recording(path, rec)
    (tmp_path / f"{name}.answer.json").write_text(json.dumps(answer, default=float))
    return path, rec


def test_diagnose_rejects_a_short_recording_and_a_shift_mismatch(tmp_path, capsys):
    scenario = load_scenario("bench_base")
    _, rec = _recording(tmp_path, scenario, [], seed=5)
    short = Recording(meta=rec.meta, time_s=rec.time_s[:3000], channels={k: v[:3000] for k, v in rec.channels.items()})
    write_recording(tmp_path / "short.csv", short)
    out = tmp_path / "out"
    assert main(["diagnose", str(scenario.path), str(tmp_path / "short.csv"), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "short.csv" in err and "too short" in err, err
    one_shift = Recording(meta=RecordingMeta(rec.meta.sample_rate_hz, (2.0,), rec.meta.set_speed_rpm,
                                             rec.meta.load_torque_Nm, dict(rec.meta.extra)),
                          time_s=rec.time_s, channels=dict(rec.channels))
    write_recording(tmp_path / "one.csv", one_shift)
    assert main(["diagnose", str(scenario.path), str(tmp_path / "one.csv"), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "shift_command_s" in err and "expected 2 shift time(s)" in err
    assert not out.exists()


def test_diagnose_rejects_output_speed_in_rad_s(tmp_path, capsys):
    # The reader checks the input column against the set speed; the diagnosis, knowing the gears,
    # checks the output column too.
    scenario = load_scenario("bench_base")
    _, rec = _recording(tmp_path, scenario, [], seed=6)
    ch = dict(rec.channels)
    ch["output_speed_rpm"] = ch["output_speed_rpm"] * (2 * math.pi / 60)
    write_recording(tmp_path / "rad.csv", Recording(meta=rec.meta, time_s=rec.time_s, channels=ch))
    assert main(["diagnose", str(scenario.path), str(tmp_path / "rad.csv"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert "column output_speed_rpm" in err and "rad/s" in err and len(err.splitlines()) == 1


@pytest.mark.slow
def test_no_effect_recording_gives_none(tmp_path):
    # A rig with no effect (but perturbed parameters, noise, quantization, latency): after
    # calibration nothing is warranted.
    scenario = load_scenario("bench_base")
    path, _ = _recording(tmp_path, scenario, [], seed=11)
    result, _ = diagnose(scenario, path, jobs=2)
    assert result.verdict.kind is VerdictKind.NONE, result.candidates[:3]
    assert result.to_json()["verdict"] == "none"


@pytest.mark.slow
def test_drag_is_named_and_fitted(tmp_path):
    # Clutch drag 0.02 N m s/rad (the bank's mid level, 6 sigma): named, its coefficient within
    # 3 fitted standard deviations (and 5%), and the held-out recording's torque RMS falls.
    scenario = load_scenario("bench_base")
    layout = scenario.layout
    drag_value = 0.02
    eff = check_instance(EffectInstance("clutch_drag", {"drag_Nms_per_rad": drag_value}), layout, "t", "e")
    path, _ = _recording(tmp_path, scenario, [eff], seed=12)
    _, _, rig = record_case(scenario, [eff], seed=13)
    val_rec, _, _ = record_case(scenario, [eff], seed=14, rig=rig, conditions={"load_torque_Nm": 1.6})
    write_recording(tmp_path / "val.csv", val_rec)
    result, _ = diagnose(scenario, path, validate_path=tmp_path / "val.csv", jobs=2)
    assert result.verdict.kind is VerdictKind.EFFECTS and result.verdict.label == "clutch_drag", result.candidates[:3]
    (drag,) = result.chosen.effects
    p = drag.param("drag_Nms_per_rad")
    assert abs(p.value - drag_value) < 3 * p.std + 0.05 * drag_value and p.unit == "N m s/rad"
    v = result.validation
    assert v.file_name == "val.csv" and v.rms_after["input_torque_Nm"] < v.rms_before["input_torque_Nm"]
    assert math.isfinite(result.wall_time_s)
    d = result.to_json()
    assert d["verdict"] == "clutch_drag" and d["chosen_params"]["drag_Nms_per_rad_std"] == p.std
