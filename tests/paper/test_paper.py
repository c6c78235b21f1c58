"""The paper's two-phase method (twin/paper.py) beside the paper's printed numbers.

Every number is checked against the table or equation of Setiawan et al. (2018) it reproduces,
with its tolerance stated; where the paper's numbers are not self-consistent (shared/PAPER_NOTES.md)
the test checks what the twin reports instead. The gear ratios and Eq. (21)'s T themselves are
checked in tests/test_reduced.py (test_gear_ratios_match_table5, test_T_independent_matches_eq21_
as_printed); here only that twin.paper uses that same T.
"""

from __future__ import annotations

import csv
import functools
import json
import tomllib

import numpy as np
import pytest

from twin.cli import main
from twin.errors import TwinInputError
from twin.io.paper_table import PaperOptions
from twin.io.scenario import load_scenario, parse_scenario
from twin.model.reduced import (
    build_willis,
    choose_independent,
    independent_complement,
    willis_phi,
)
from twin.paper import method as paper
from twin.paper import reference
from twin.paper.phase2 import run_paper
from twin.units import RPM_PER_RAD_S


@functools.lru_cache(maxsize=None)
def cached_paper(name: str):
    sc = load_scenario(name)
    return sc, run_paper(sc)


@functools.lru_cache(maxsize=None)
def cached_paper_source_no_delay():
    """Phase 2 with Eq. (22)'s printed jump added at the shift itself (ring 2 still slipping)."""
    sc, pr1 = cached_paper("paper_phase1")
    opts = PaperOptions(phase=2, jump="paper", jump_delay_s=0.0, where="test")
    return run_paper(sc, phase1_result=pr1.phase1.result, options=opts)


@pytest.fixture(scope="module")
def p1run():
    return cached_paper("paper_phase1")


@pytest.fixture(scope="module")
def p2run():
    return cached_paper("paper_phase2")


def _closed_form(p):
    """Gear 2 with ring 1 as coordinate, from Table 5's radii (Eqs. 16a-b with q_r2 = 0):
    carrier / ring 1 and sun / ring 1."""
    k_c = p["r_r1"] / (p["r_r1"] + p["r_s1"] - p["r_s1"] * (p["r_s2"] + p["r_r2"]) / p["r_s2"])
    return k_c * (p["r_s2"] + p["r_r2"]) / p["r_s2"], k_c


# ----- Eqs. (20)-(21): the model -----------------------------------------------------------------
def test_paper_model_uses_the_T_test_reduced_checks(layout):
    # Eq. (21): test_reduced checks this T against the printed one; twin.paper must use it, with
    # w = [q_r1' q_r2'] (T's identity rows), not [q_s' q_c'] as the text says (PAPER_NOTES).
    params = layout.nominal()
    model = paper.paper_model(layout, params, "gear2")
    wm = build_willis(layout, params)
    phi = willis_phi(layout, wm, ["C_ru2"], as_printed=True)
    T = independent_complement(phi, choose_independent(phi, [wm.coords.index("ring1"), wm.coords.index("ring2")]))
    np.testing.assert_array_equal(model.T, T)
    assert model.independent == ("ring1", "ring2")
    assert model.coords == ("sun", "carrier", "ring1", "ring2")   # q of Eq. (20)
    np.testing.assert_allclose(np.diag(model.M), [params["I_s1"] + params["I_s2"], params["I_c"], params["I_r1"],
                                                  params["I_r2"]], rtol=0, atol=0)   # Eq. (20), Table 5


def test_tau_coefficients_match_eq21(layout):
    # Eq. (21): tau = [6.02 tau_d - 2.26 tau_l + tau_r1, tau_r2], printed to two decimals
    # (tolerance half a unit of the last digit); to 1e-12 the closed form from Table 5.
    model = paper.paper_model(layout, layout.nominal(), "gear2")
    coef = model.tau_coefficients()
    assert list(coef) == ["tau_ring1", "tau_ring2"]
    for ours, printed in zip(coef.values(), reference.PAPER_TAU_EQ21):
        assert set(ours) == set(printed)
        for k in printed:
            assert ours[k] == pytest.approx(printed[k], abs=0.005), k
    k_s, k_c = _closed_form(layout.nominal())
    assert coef["tau_ring1"]["tau_d"] == pytest.approx(k_s, rel=1e-12)
    assert coef["tau_ring1"]["tau_l"] == pytest.approx(-k_c, rel=1e-12)
    assert coef["tau_ring1"]["tau_r1"] == 1.0 and coef["tau_ring1"]["tau_r2"] == 0.0
    assert coef["tau_ring2"] == {"tau_d": 0.0, "tau_l": 0.0, "tau_r1": 0.0, "tau_r2": 1.0}
    assert model.f_names == ("tau_d", "-tau_l", "tau_r1", "tau_r2")   # f of Eq. (20)


def test_I0_from_eq20_and_eq21(layout):
    # Eq. (10): I0 = T^T M T, with Eq. (20)'s M and Eq. (21)'s T (the paper does not print I0).
    # Closed form to 1e-12; Eq. (21)'s printed T (rounded to 0.01) gives it to within its rounding:
    # (2.26 / 2.2555)^2 - 1 = 0.4% on the dominant carrier term, so 0.5% is the tolerance.
    p = layout.nominal()
    model = paper.paper_model(layout, p, "gear2")
    k_s, k_c = _closed_form(p)
    expected = k_s**2 * (p["I_s1"] + p["I_s2"]) + k_c**2 * p["I_c"] + p["I_r1"]
    np.testing.assert_allclose(model.I0, np.diag([expected, p["I_r2"]]), rtol=1e-12, atol=1e-15)
    T_printed = np.array(reference.PAPER_T_EQ21)
    I0_printed = T_printed.T @ model.M @ T_printed
    assert model.I0[0, 0] == pytest.approx(I0_printed[0, 0], rel=5e-3)
    assert model.I0[1, 1] == I0_printed[1, 1]
    # the planets, left out of Eq. (20)'s M, add to the one gear-2 inertia of the full model
    assert model.independent_full == ("ring1",)
    assert model.I0_full[0, 0] > model.I0[0, 0]


# ----- Eq. (22): what reproduces and what does not --------------------------------------------
def test_eq22_rpm_and_rad_s_agree():
    # Eq. (22) prints each jump in rpm and rad/s; they agree to the printed digits.
    for rpm, rad_s, digits in zip(reference.PAPER_DW_RPM, reference.PAPER_DW_RAD_S, (4, 3)):
        assert rpm / RPM_PER_RAD_S == pytest.approx(rad_s, abs=0.5 * 10**-digits)


def test_eq22_inconsistencies(layout, reduced):
    # Eq. (22) vs Eqs. (11), (20), (21) as printed (PAPER_NOTES): the sun and carrier jumps are not
    # in the gear-2 ratio, and as an Eq. (11) jump over 0.0099 s they need a mean drive torque far
    # beyond the motor's (10 N m assumed); the second number is a 1.935 N m clutch torque.
    model = paper.paper_model(layout, layout.nominal(), "gear2")
    ratios = {g: reduced.gear_ratio(g) for g in ("gear1", "gear2")}   # the paper's train, by its ratios
    c = paper.eq22_consistency(model, ratios, 2.26)
    assert c["input_over_output"] == pytest.approx(2.4432 / 2.336, rel=1e-12)
    assert abs(c["input_over_output"] / c["gear_ratio_new_gear"] - 1) > 0.5
    assert c["output_jump_if_input_jump_in_new_gear_rad_s"] == pytest.approx(2.4432 / 2.6676, rel=5e-5)
    I0_printed = 6.02**2 * model.M[0, 0] + 2.26**2 * model.M[1, 1] + model.M[2, 2]
    assert c["implied_mean_tau_d_Nm"] == pytest.approx((I0_printed * 2.4432 / 0.0099 + 2.26 * 2.26) / 6.02, rel=1e-12)
    assert c["implied_mean_tau_d_Nm"] > layout.controller.torque_limit_Nm
    assert c["implied_tau_r2_capacity_Nm"] == pytest.approx(0.0082 * 2.336 / 0.0099, rel=1e-12)


# ----- phase 1 (Sec. 4, Table 4): the Eq. (11) jump over the paper's interval ------------------
def test_phase1_event_at_paper_interval(p1run):
    sc, pr = p1run
    p1, ev = pr.phase1, pr.paper_interval_event
    res, h = p1.result, p1.result.h
    assert ev.interval_s == 0.0099 and pr.interval_s == 0.0099                 # Sec. 4.1
    assert ev.t_minus_s == pytest.approx(3.675, abs=h)                           # Sec. 4.1, t_shift
    k0, n = p1.k_minus, 99
    rec = res.shifts[0]
    assert rec.k_locked["C_ru2"] > k0 + n, "ring 2 must still slip over the whole interval"
    # Table 4, lines 9-11: after the shift tau_r1 = 0 and ring clutch 2 acts at its capacity.
    cap = sc.spec.params["tau_c_r2"]
    np.testing.assert_array_equal(res.clutch_torque["C_ru1"][k0:k0 + n], 0.0)
    np.testing.assert_allclose(res.clutch_torque["C_ru2"][k0:k0 + n], cap, rtol=1e-12)
    # Eq. (11), second row: dw_2 = tau_c_r2 dt / I_r2, to 1e-12.
    assert ev.dw_rad_s["ring2"] == pytest.approx(cap * 0.0099 / sc.spec.params["I_r2"], rel=1e-12)
    # Eq. (11), first row with Eq. (21)'s tau_1 summed by hand from the run's drive and load.
    k_s, k_c = _closed_form(sc.spec.params)
    iota1 = h * np.sum(k_s * res.motor_torque[k0:k0 + n] + k_c * res.load_torque[k0:k0 + n])
    assert ev.impulse_Nms["tau_ring1"] == pytest.approx(iota1, rel=1e-10)
    assert ev.dw_rad_s["ring1"] == pytest.approx(iota1 / p1.model.I0[0, 0], rel=1e-10)
    # member jumps are T dw (Eq. 5); planets by Eq. (16c-d) with r_c = r_s + r_p
    assert ev.member_jump_rad_s["sun"] == pytest.approx(k_s * ev.dw_rad_s["ring1"], rel=1e-12)
    assert ev.member_jump_rad_s["carrier"] == pytest.approx(k_c * ev.dw_rad_s["ring1"], rel=1e-12)
    assert ev.member_jump_rad_s["ring2"] == ev.dw_rad_s["ring2"]
    # Eq. (22) does not reproduce over 0.0099 s with our capacities: the sun's jump is < 5% of it.
    assert abs(ev.member_jump_rad_s["sun"]) < 0.05 * reference.PAPER_DW_RAD_S[0]


def test_sensitivity_is_tau_over_I0(p1run):
    # d(dw)/d(dt) = I0^-1 tau(t- + dt), from Eq. (11): against a one-sided difference inside a step.
    _, pr = p1run
    p1 = pr.phase1
    for dt in (0.0099 + 0.3 * p1.h, 0.02 + 0.5 * p1.h):
        ev = p1.event(dt)
        d = 1e-3 * p1.h
        fd = (p1.dw(dt + d) - p1.dw(dt)) / d
        np.testing.assert_allclose(list(ev.sensitivity_rad_s_per_s.values()), fd, rtol=1e-6)


# ----- the Fig. 6 iteration ----------------------------------------------------------------------
def test_fit_reproduces_reported_sun_jump(p1run):
    # Fig. 6: the interval whose Eq. (11) sun jump (T dw)_s equals Eq. (22)'s 2.4432 rad/s.
    sc, pr = p1run
    fit, p1 = pr.fit, pr.phase1
    assert fit.member == "sun" and fit.target_rad_s == 2.4432 and fit.reachable
    assert p1.member_jump("sun", fit.interval_s) == pytest.approx(2.4432, abs=1e-9)
    assert fit.iterations[0][0] == 0.0099 and len(fit.iterations) > 1    # started at the paper's interval
    assert fit.iterations[-1][1] == pytest.approx(2.4432, abs=1e-9)
    assert len(fit.crossings_s) == 1 and fit.crossings_s[0] == pytest.approx(fit.interval_s, abs=1e-9)
    k_s, _ = _closed_form(sc.spec.params)
    tau1 = p1.tau[p1.k_minus + int(fit.interval_s / p1.h), 0]
    assert fit.sensitivity_rad_s_per_s == pytest.approx(k_s * tau1 / p1.model.I0[0, 0], rel=1e-12)
    # the number the README reports (scenarios/paper_phase1.toml, nominal 6 N m capacities)
    assert fit.interval_s == pytest.approx(0.031878, abs=5e-6)


@pytest.mark.parametrize("start_s", [1e-4, 0.0099, 0.2, 2.0])
def test_fit_independent_of_start(p1run, start_s):
    # The iteration is the paper's "arbitrary and reasonable interval to start the loop": any start
    # gives the same (unique) interval, to 1e-12 s.
    _, pr = p1run
    fit = paper.fit_interval(pr.phase1, member="sun", target_rad_s=2.4432, start_s=start_s)
    assert fit.interval_s == pytest.approx(pr.fit.interval_s, abs=1e-12)


def test_readings_of_eq22(p1run):
    # The four readings of Eq. (22)'s numbers (module docstring): dw_1 = 2.4432 as printed (ring 1's
    # jump under Eq. 21's T) is reachable by no interval; dw_2 = 2.336 (ring 2's) needs
    # 2.336 I_r2 / tau_c_r2 (Eq. 11, second row), to 1e-12; the carrier's 2.336 needs a longer
    # interval than the sun's 2.4432: no one interval reproduces both numbers of Eq. (22).
    sc, pr = p1run
    by = {(f.member, f.target_rad_s): f for f in pr.readings}
    ring1 = by[("ring1", 2.4432)]
    assert not ring1.reachable and ring1.interval_s is None
    assert ring1.max_jump_rad_s == pytest.approx(pr.phase1.cumulative[:, 0].max() / pr.phase1.model.I0[0, 0], rel=1e-12)
    assert ring1.max_jump_rad_s < 2.4432
    ring2 = by[("ring2", 2.336)]
    assert ring2.interval_s == pytest.approx(2.336 * sc.spec.params["I_r2"] / sc.spec.params["tau_c_r2"], rel=1e-12)
    carrier, sun = by[("carrier", 2.336)], by[("sun", 2.4432)]
    assert pr.phase1.member_jump("carrier", carrier.interval_s) == pytest.approx(2.336, abs=1e-9)
    assert carrier.interval_s > 1.5 * sun.interval_s


# ----- phase 2 (Sec. 5, Tables 6-7): the jump added to the state -------------------------------
def test_phase2_jump_added_as_gear2_motion(p1run, p2run, reduced):
    _, pr1 = p1run
    sc, pr = p2run
    p2 = pr.phase2
    r1, r2 = pr1.phase1.result, p2.result
    assert p2.t_jump_s == pytest.approx(3.675 + 0.4, abs=r2.h)                  # Sec. 5: 0.4 s after the shift
    k = int(round(p2.t_jump_s / r2.h))
    # pre-event: phase 2 is phase 1 up to the jump, bit for bit (Tables 4 and 6 are the same logic)
    np.testing.assert_array_equal(r2.qvel[:k + 1], r1.qvel[:k + 1])
    # the jump: our phase-1 Eq. (11) jump over the fitted interval, as a gear-2 motion
    assert pr.interval_s == pytest.approx(pr1.fit.interval_s, abs=1e-12)
    assert p2.used_rad_s == {"ring1": pytest.approx(pr.event.dw_rad_s["ring1"], rel=1e-15)}
    assert set(p2.dropped_rad_s) == {"ring2"}                                   # held by C_ru2 in gear 2
    np.testing.assert_allclose(reduced.topology("gear2").phi @ p2.dv, 0, atol=1e-12)  # meshes and the lock
    (_, _, vb, va) = r2.state_events[0]
    np.testing.assert_allclose(va - vb, p2.dv, rtol=0, atol=1e-14)   # v + dv - v, to rounding
    # Eq. (22)'s sun jump, and the carrier's that gear 2 then implies (not Eq. 22's 2.336)
    assert p2.applied_rad_s["sun"] == pytest.approx(2.4432, abs=1e-9)
    assert p2.applied_rad_s["carrier"] == pytest.approx(2.4432 / reduced.gear_ratio("gear2"), rel=1e-9)
    assert abs(p2.applied_rad_s["ring2"]) < 1e-12
    # MuJoCo keeps ring 2 held after the jump: the PI's proportional torque steps with the jump
    # (kp x 2.44 rad/s = 0.33 N m) and the soft lock gives a little; it stays under 1e-3 rad/s.
    assert np.abs(r2.qvel[k + 1:, reduced.index("ring2")]).max() < 1e-3


def test_paper_source_applies_the_same_jump(p2run, reduced):
    # Eq. (22) as printed, on the sun and carrier (w = [q_s' q_c'] of the text), added at the shift
    # while ring 2 still slips: gear 2 admits only the sun's component, which is the one the
    # fitted phase-1 jump has too, so both give the same state change (to 1e-9).
    pr = cached_paper_source_no_delay()
    p2 = pr.phase2
    assert p2.requested_rad_s == {"sun": 2.4432, "carrier": 2.336}
    assert p2.used_rad_s == {"sun": 2.4432} and p2.dropped_rad_s == {"carrier": 2.336}
    assert p2.t_jump_s == pytest.approx(3.675, abs=p2.result.h)
    _, pr_fit = p2run
    np.testing.assert_allclose(p2.dv, pr_fit.phase2.dv, rtol=0, atol=1e-9)
    ring2 = reduced.index("ring2")
    (_, _, vb, va) = p2.result.state_events[0]
    # added while ring 2 slips (at -53.6 rpm, Table 4 line 11): the jump leaves its slip speed alone
    assert vb[ring2] < -5.0 and abs(va[ring2] - vb[ring2]) < 1e-12


def test_phase2_recovery_reported(p2run):
    # Sec. 5 says the PID brought the sun back "within 0.1 s". The twin's PI (Table 3's P and I,
    # damping ratio 0.12 in gear 2) does not: 0.1 s after the jump the input is still off phase 1
    # by more than half the jump (overshooting), and it settles to 10% only after 0.3 s.
    _, pr = p2run
    rec = pr.phase2.recovery
    jump = rec["input_jump_rad_s"]
    assert jump == pytest.approx(2.4432, abs=1e-9)
    assert abs(rec["input_difference_100ms_after_rad_s"]) > 0.5 * jump
    assert rec["input_settle_10pct_s"] > 0.3 and rec["settled_in_run"]


# ----- the [paper] table -------------------------------------------------------------------------
BASE = """
name = "p"
model = "underdrive"
[run]
duration_s = 1.0
initial_gear = "gear1"
start = "steady"
[clutch]
model = "friction"
[[shifts]]
t_s = 0.5
to = "gear2"
"""

BAD_PAPER = [
    ("missing phase", "[paper]\nevent_interval_s = 0.01\n", "paper.phase", "missing"),
    ("phase 3", "[paper]\nphase = 3\n", "paper.phase", "1 (Sec. 4"),
    ("phase bool", "[paper]\nphase = true\n", "paper.phase", "got True"),
    ("phase float", "[paper]\nphase = 1.0\n", "paper.phase", "got 1.0"),
    ("not a table", "paper = 1\n", "paper", "expected a [paper] table"),   # placed at the top (below)
    ("unknown key", "[paper]\nphase = 1\nevent_intervall_s = 0.01\n", "paper.event_intervall_s", "did you mean"),
    ("zero interval", "[paper]\nphase = 1\nevent_interval_s = 0.0\n", "paper.event_interval_s", "0 < interval"),
    ("interval past run", "[paper]\nphase = 1\nevent_interval_s = 0.6\n", "paper.event_interval_s", "<= duration_s"),
    ("interval string", "[paper]\nphase = 1\nevent_interval_s = \"0.01\"\n", "paper.event_interval_s", "expected"),
    ("unknown member", "[paper]\nphase = 1\nfit_member = \"sunn\"\n", "paper.fit_member", "did you mean 'sun'"),
    ("zero target", "[paper]\nphase = 1\nfit_target_rad_s = 0\n", "paper.fit_target_rad_s", "nonzero"),
    ("phase-2 key in phase 1", "[paper]\nphase = 1\njump_delay_s = 0.4\n", "paper.jump_delay_s",
     "only used in phase 2"),
    ("bad jump source", "[paper]\nphase = 2\njump = \"both\"\n", "paper.jump", "one of"),
    ("negative delay", "[paper]\nphase = 2\njump_delay_s = -0.1\n", "paper.jump_delay_s", "0 <= delay"),
    ("delay past run", "[paper]\nphase = 2\njump_delay_s = 0.5\n", "paper.jump_delay_s", "0 <= delay"),
    ("fit_interval not bool", "[paper]\nphase = 2\nfit_interval = 1\n", "paper.fit_interval", "true"),
]


@pytest.mark.parametrize("label,table,field,needle", BAD_PAPER, ids=[b[0] for b in BAD_PAPER])
def test_bad_paper_table(label, table, field, needle):
    raw = tomllib.loads(table + BASE if table.startswith("paper =") else BASE + table)
    with pytest.raises(TwinInputError) as exc:
        parse_scenario(raw, "f.toml")
    assert exc.value.where == "f.toml" and exc.value.field == field, str(exc.value)
    assert needle in exc.value.expected and "\n" not in str(exc.value)


@pytest.mark.parametrize("shifts,needle", [
    ("", "exactly one [[shifts]]"),
    ("[[shifts]]\nt_s = 0.5\nto = \"gear2\"\n[[shifts]]\nt_s = 0.7\nto = \"gear1\"\n", "exactly one [[shifts]]"),
    ("[[shifts]]\nt_s = 0.5\nto = \"tieup\"\n", "no freedom"),
])
def test_paper_needs_one_shift_to_a_free_gear(shifts, needle):
    text = BASE.split("[[shifts]]")[0] + shifts + "[paper]\nphase = 1\n"
    with pytest.raises(TwinInputError) as exc:
        parse_scenario(tomllib.loads(text), "f.toml")
    assert needle in str(exc.value)


def test_unreachable_fit_with_fit_interval_is_input_error(p1run):
    sc, pr = p1run
    opts = PaperOptions(phase=2, fit_member="ring1", fit_target_rad_s=2.4432, fit_interval=True,
                              where="f.toml")
    with pytest.raises(TwinInputError) as exc:
        run_paper(sc, phase1_result=pr.phase1.result, options=opts)
    assert exc.value.field == "paper.fit_target_rad_s" and "largest is 2.09" in exc.value.expected


def test_shipped_paper_scenarios_parse():
    s1, s2 = load_scenario("paper_phase1"), load_scenario("paper_phase2")
    assert s1.paper.phase == 1 and s1.paper.event_interval_s == 0.0099
    assert s2.paper.phase == 2 and s2.paper.jump_delay_s == 0.4 and s2.paper.fit_interval
    assert s1.spec == s2.spec   # the same run: phase 2 is phase 1 plus the jump


# ----- the command line ----------------------------------------------------------------------------
def _header(path):
    with open(path) as fh:
        return next(csv.reader(fh))


def test_run_phase1_writes_paper_outputs(tmp_path):
    out = tmp_path / "p1"
    assert main(["run", "paper_phase1", "--out", str(out)]) == 0
    header = _header(out / "traces.csv")
    for col in ("sun_speed_rpm", "carrier_speed_rpm", "C_ru1_capacity_Nm", "C_ru2_capacity_Nm", "speed_ratio",
                "f_sun_Nm", "f_carrier_Nm", "f_ring1_Nm", "f_ring2_Nm", "tau_ring1_Nm", "tau_ring2_Nm",
                "iota_ring1_Nms", "ring1_speed_rpm", "ring2_speed_rpm", "planet1_speed_rpm", "planet2_speed_rpm"):
        assert col in header, col
    summ = json.loads((out / "summary.json").read_text())
    rm = summ["reduced_model"]
    np.testing.assert_allclose(rm["T_independent"], reference.PAPER_T_EQ21, atol=0.005)   # Eq. (21)
    assert rm["I0"][1][1] == pytest.approx(0.0082, rel=1e-12)                           # I_r2, Table 5
    assert rm["tau_coefficients"]["tau_ring1"]["tau_d"] == pytest.approx(6.02, abs=0.005)
    assert summ["event_interval_s"] == 0.0099                                            # Sec. 4.1
    assert summ["dw_rad_s"]["ring2"] == pytest.approx(6.0 * 0.0099 / 0.0082, rel=1e-12)   # Eq. (11)
    assert set(summ["impulse"]["iota_0_Nms"]) == {"tau_ring1", "tau_ring2"}
    assert summ["paper"]["fit"]["interval_s"] == pytest.approx(0.031878, abs=5e-6)
    for png in ("paper_fig11_capacity_ratio.png", "paper_fig12_f_tau.png", "paper_interval_fit.png"):
        assert (out / png).stat().st_size > 1000


@pytest.mark.slow   # an end-to-end run with both phases and the paper's figures (about 5 s)
def test_run_phase2_writes_both_phases(tmp_path):
    out = tmp_path / "p2"
    assert main(["run", "paper_phase2", "--out", str(out)]) == 0
    header = _header(out / "traces.csv")
    assert "phase1_sun_speed_rpm" in header and "phase1_ring2_speed_rpm" in header
    summ = json.loads((out / "summary.json").read_text())
    assert summ["paper"]["phase2"]["applied_rad_s"]["sun"] == pytest.approx(2.4432, abs=1e-9)   # Eq. (22)
    for png in ("paper_phase1_vs_phase2.png", "paper_fig15_ring_planet_phases.png"):
        assert (out / png).stat().st_size > 1000
    data = np.genfromtxt(out / "traces.csv", delimiter=",", names=True)
    after = data["time_s"] > 4.0755
    before = data["time_s"] < 4.0745
    assert np.array_equal(data["sun_speed_rpm"][before], data["phase1_sun_speed_rpm"][before])
    assert not np.allclose(data["sun_speed_rpm"][after], data["phase1_sun_speed_rpm"][after])


def test_twin_paper_command(capsys):
    assert main(["paper", "paper_upshift", "--json"]) == 0      # no [paper] table: phase 1 defaults
    out = json.loads(capsys.readouterr().out)
    assert out["event_interval_s"] == 0.0099
    assert out["paper"]["fit"]["member"] == "sun" and out["paper"]["fit"]["reachable"]
    assert main(["paper", "paper_phase1"]) == 0
    text = capsys.readouterr().out
    assert "paper Eq. 21" in text and "Eq. (22)" in text and "not reachable" in text
