"""The speed controller: what Table 3's gains do on this plant, and the PI actually used."""

from __future__ import annotations

import pytest

from twin.analysis import control

KP, KI, KD = 0.1348, 16.5424, -9.9659   # paper Table 3


@pytest.mark.parametrize("gear", ["gear1", "gear2"])
def test_table3_pid_unfiltered_is_unstable(reduced, gear):
    # kd adds to the inertia seen by the loop: J + kd < 0 gives a right-half-plane real pole.
    a = control.analyse(reduced, gear, KP, KI, KD, None)
    assert a.inertia_kgm2 + KD < 0
    assert not a.stable
    assert max(p.real for p in a.poles) > 1.0


@pytest.mark.parametrize("gear", ["gear1", "gear2"])
def test_table3_pid_needs_an_absurdly_slow_filter(reduced, gear):
    # Stable only for N below (c + kp) / -(J + kd) (the s^2 coefficient stays positive), about
    # 0.0136 rad/s: a derivative filter with a 74 s time constant, i.e. no derivative action.
    J, c = control.reflected_plant(reduced, gear)
    bound = (c + KP) / -(J + KD)
    n_max = control.max_stable_filter(reduced, gear, KP, KI, KD)
    assert n_max <= bound * (1 + 1e-9)
    assert n_max == pytest.approx(bound, rel=0.01)
    assert not control.analyse(reduced, gear, KP, KI, KD, 100.0).stable


@pytest.mark.parametrize("gear", ["gear1", "gear2"])
def test_used_pi_is_stable(reduced, gear):
    a = control.analyse(reduced, gear, KP, KI, 0.0, None)
    assert a.stable
    assert 0.05 < a.damping_ratio < 0.5
