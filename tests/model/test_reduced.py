"""The reduced analytic model against the paper's printed numbers and against physics.

Golden values come from Table 5 and Eq. (21) of Setiawan et al. (2018) and from the reference
values of shared/PAPER_NOTES.md (computed from Table 5); each tolerance is stated beside it.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from twin.model.mjcf import build_xml
from twin.model.mjcompat import full_mass_matrix
from twin.model.reduced import (
    build_willis,
    choose_independent,
    independent_complement,
    jump_eq11,
    jump_general,
    member_speeds,
    willis_phi,
)
from twin.units import rad_s_from_rpm, rpm_from_rad_s


def test_gear_ratios_match_table5(reduced):
    # PAPER_NOTES: 1 + r_r/r_s = 3.9958 (gear 1), 2.6676 (gear 2), printed to 4 decimals.
    assert reduced.gear_ratio("gear1") == pytest.approx(3.9958, abs=5e-5), "gear 1 ratio"
    assert reduced.gear_ratio("gear2") == pytest.approx(2.6676, abs=5e-5), "gear 2 ratio"


def test_T_independent_matches_eq21_as_printed(layout):
    # Eq. (20) as printed (ring 2's column zeroed, no lock row) gives Eq. (21)'s 4x2 T.
    params = layout.nominal()
    wm = build_willis(layout, params)
    phi = willis_phi(layout, wm, ["C_ru2"], as_printed=True)
    rings = [wm.coords.index("ring1"), wm.coords.index("ring2")]
    T = independent_complement(phi, choose_independent(phi, rings))
    eq21 = np.array([[6.02, 0], [2.26, 0], [1, 0], [0, 1]])
    # printed to two decimals: agree to half a unit of the last digit
    np.testing.assert_allclose(T, eq21, atol=0.005, err_msg="T of Eq. (21)")
    # and to the digits PAPER_NOTES derives from Table 5
    assert T[0, 0] == pytest.approx(6.0168, abs=5e-5)
    assert T[1, 0] == pytest.approx(2.2555, abs=5e-5)


def test_T_independent_physical_gear2(layout, reduced):
    # With ring 2's lock as a constraint row, gear 2 has one freedom; in the paper's independent
    # coordinate (ring 1) its T is Eq. (21)'s first column, in the four coordinates and in ours.
    params = layout.nominal()
    wm = build_willis(layout, params)
    phi = willis_phi(layout, wm, ["C_ru2"], as_printed=False)
    T = independent_complement(phi, choose_independent(phi, [wm.coords.index("ring1")]))
    np.testing.assert_allclose(T[:, 0], [6.0168, 2.2555, 1.0, 0.0], atol=5e-5)
    Tfull = reduced.complement(reduced.topology("gear2"), "independent")
    assert Tfull.shape[1] == 1
    got = [Tfull[reduced.index(m), 0] for m in ("sun", "carrier", "ring1", "ring2")]
    np.testing.assert_allclose(got, [6.0168, 2.2555, 1.0, 0.0], atol=5e-5)


@pytest.mark.parametrize("gear", ["gear1", "gear2", "neutral", "tieup"])
def test_complements_are_complements(reduced, gear):
    topo = reduced.topology(gear)
    n_free = {"gear1": 1, "gear2": 1, "neutral": 2, "tieup": 0}[gear]
    for method in ("svd", "qr", "independent"):
        T = reduced.complement(topo, method)
        assert T.shape == (len(reduced.coords), n_free), method
        np.testing.assert_allclose(topo.phi @ T, 0, atol=1e-12, err_msg=f"Phi T = 0 ({method})")
        if method != "independent" and n_free:
            np.testing.assert_allclose(T.T @ T, np.eye(n_free), atol=1e-12, err_msg=f"orthonormal ({method})")


@pytest.mark.parametrize("gear", ["gear1", "gear2", "neutral"])
def test_jump_independent_of_complement(reduced, gear):
    # The post-event velocity is a property of the physics, not of the chosen T: the three
    # complements agree to rounding (1e-10 relative).
    rng = np.random.default_rng(1)
    topo = reduced.topology(gear)
    v_minus = reduced.steady_velocity("gear1", 28.0) + 0.3 * rng.standard_normal(len(reduced.coords))
    impulse = 0.01 * rng.standard_normal(len(reduced.coords))
    results = [reduced.jump(topo, v_minus, impulse, m) for m in ("svd", "qr", "independent")]
    for r in results[1:]:
        np.testing.assert_allclose(r, results[0], rtol=1e-10, atol=1e-10 * np.abs(results[0]).max())


def test_eq11_equals_general_form_when_admissible(reduced):
    # Paper Eq. (11) (dw = I0^-1 T^T iota) is the general form when v- is admissible.
    topo = reduced.topology("neutral")
    T = reduced.complement(topo, "independent")
    v_minus = reduced.steady_velocity("gear1", 28.0)   # admissible in neutral (fewer constraints)
    impulse = np.zeros(len(reduced.coords))
    impulse[reduced.index("sun")] = 0.02
    impulse[reduced.index("ring2")] = -0.05
    w_minus = reduced.reduced_coordinates(T, v_minus)
    np.testing.assert_allclose(T @ w_minus, v_minus, atol=1e-12)
    v_eq11 = T @ (w_minus + jump_eq11(T, reduced.M, impulse))
    np.testing.assert_allclose(v_eq11, jump_general(T, reduced.M, v_minus, impulse), rtol=1e-12, atol=1e-12)


def test_ideal_lock_reference_values(reduced):
    # PAPER_NOTES reference: ideal lock of ring 2 from gear 1 at 269 rpm, no impulse:
    # sun 269 -> about 179.6 rpm, carrier 67.32 -> about 67.34, ring 1 0 -> about 29.85.
    v_minus = reduced.steady_velocity("gear1", rad_s_from_rpm(269.0))
    before = member_speeds(reduced, rpm_from_rad_s(v_minus))
    assert before["carrier"] == pytest.approx(67.32, abs=0.005)
    assert before["ring2"] == pytest.approx(-53.62, abs=0.005)
    after = member_speeds(reduced, rpm_from_rad_s(reduced.jump(reduced.topology("gear2"), v_minus,
                                                               np.zeros(len(reduced.coords)))))
    assert after["sun"] == pytest.approx(179.6, abs=0.05)
    assert after["carrier"] == pytest.approx(67.34, abs=0.005)
    assert after["ring1"] == pytest.approx(29.85, abs=0.005)
    assert after["ring2"] == pytest.approx(0.0, abs=1e-9)


def test_momentum_conserved_and_energy_lost_in_plastic_lock(reduced):
    # With no applied impulse T^T M v is conserved in the new topology, and a plastic lock
    # dissipates: kinetic energy after <= before.
    topo = reduced.topology("gear2")
    T = reduced.complement(topo)
    v_minus = reduced.steady_velocity("gear1", 28.0)
    v_plus = reduced.jump(topo, v_minus, np.zeros(len(reduced.coords)))
    np.testing.assert_allclose(T.T @ reduced.M @ v_plus, T.T @ reduced.M @ v_minus, rtol=1e-12)
    assert 0.5 * v_plus @ reduced.M @ v_plus < 0.5 * v_minus @ reduced.M @ v_minus


def test_willis_and_planet_spin_relations(layout, reduced):
    # Every admissible motion satisfies Eq. (12) per set and Eq. (13) with r_c = r_s + r_p.
    p = layout.nominal()
    T = reduced.complement(reduced.topology("neutral"))
    for col in T.T:
        speeds = member_speeds(reduced, col)
        for s in layout.pgs:
            w_s, w_c, w_r = col[reduced.index(s.sun)], col[reduced.index(s.carrier)], col[reduced.index(s.ring)]
            assert w_s * p[s.r_s] + w_r * p[s.r_r] == pytest.approx(w_c * (p[s.r_r] + p[s.r_s]), abs=1e-12)
            w_p = speeds[s.planet]
            assert w_s * p[s.r_s] + w_p * p[s.r_p] == pytest.approx(w_c * (p[s.r_s] + p[s.r_p]), abs=1e-12)


def _compiled(layout):
    c = layout.controller
    return mujoco.MjModel.from_xml_string(
        build_xml(layout, layout.nominal(), gains=c))


def test_mass_matrix_matches_mujoco(layout, reduced):
    # The analytic M (members, planets' orbit mass and spin coupling) is MuJoCo's own, to rounding.
    m = _compiled(layout)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    full = full_mass_matrix(m, d)
    dof = [m.jnt_dofadr[m.joint(c).id] for c in reduced.coords]
    np.testing.assert_allclose(full[np.ix_(dof, dof)], reduced.M, rtol=1e-9, atol=1e-15)


def test_constraint_rows_match_mujoco_tendons(layout, reduced):
    # Each row of Phi is the coefficient vector of the fixed tendon its MJCF equality holds.
    m = _compiled(layout)
    topo = reduced.topology("gear1")
    for row, name in zip(topo.phi, topo.row_names):
        tendon = m.eq_obj1id[m.equality(name).id]
        coef = np.zeros(len(reduced.coords))
        for w in range(m.tendon_adr[tendon], m.tendon_adr[tendon] + m.tendon_num[tendon]):
            coef[reduced.index(m.joint(m.wrap_objid[w]).name)] += m.wrap_prm[w]
        np.testing.assert_allclose(coef, row, atol=1e-12, err_msg=name)


@pytest.mark.parametrize("gear", ["gear1", "gear2"])
def test_holding_torque_equals_housing_balance(layout, reduced, gear):
    # Eqs. (18)-(19) derived afresh: the lock multiplier equals the axial torque balance of the
    # housing, sum(clutch torques) = dH/dt - sum(other external torques), in steady state and
    # under acceleration alike.
    topo = reduced.topology(gear)
    v = reduced.steady_velocity(gear, 28.0)
    for tau_d in (0.6, 2.0):
        f = tau_d * reduced.unit("sun") - 2.26 * reduced.unit("carrier")
        f -= np.array([layout.parameters["c_s"].value if c == "sun" else
                       layout.parameters["c_c"].value if c == "carrier" else 0.0 for c in reduced.coords]) * v
        a, _ = reduced.accelerations_and_forces(topo, f)
        hold = reduced.holding_torque(topo, f)
        assert sum(hold.values()) == pytest.approx(reduced.housing_balance(topo, f, a), rel=1e-10)


def test_steady_holding_torques(reduced):
    # Without damping, the motor supplies tau_l / ratio and the ring holds the rest, as the housing
    # balance says: gear 1 2.26 (1 - 1/3.9958) = 1.69 N m, gear 2 2.26 (1 - 1/2.6676) = 1.41 N m.
    for gear in ("gear1", "gear2"):
        expected = 2.26 * (1 - 1 / reduced.gear_ratio(gear))
        topo = reduced.topology(gear)
        T = reduced.complement(topo)[:, 0]
        f_load = -2.26 * reduced.unit("carrier")
        tau_d = -(T @ f_load) / T[reduced.index("sun")]
        hold = reduced.holding_torque(topo, f_load + tau_d * reduced.unit("sun"))
        assert abs(next(iter(hold.values()))) == pytest.approx(expected, rel=1e-9), gear
