"""A pair joins two effects: where the refitted singles are variants of one effect, the partner is
the best screened variant of another (twin.diagnosis.verdict.pair_partner)."""

from __future__ import annotations

from twin.diagnosis.verdict import pair_partner


def _ranked():
    # (chi2, id, options, values), best first: bank case_047's screening order (an inertia error on
    # ring 2 with a compliant input shaft), two members of one effect ahead of the compliance
    return [(1296.6, "inertia_error", {"member": "carrier"}, {"factor": 1.29}),
            (1390.2, "inertia_error", {"member": "ring2"}, {"factor": 1.5}),
            (1407.9, "shaft_compliance", {"side": "input"}, {"stiffness_Nm_per_rad": 500.0, "damping_ratio": 0.05}),
            (1425.8, "backlash", {"side": "output"}, {"dead_band_rad": 0.01})]


def test_partner_is_the_best_screened_variant_of_another_effect():
    partner = pair_partner(_ranked(), {"inertia_error"})
    assert partner is not None and partner[1] == "shaft_compliance" and partner[2] == {"side": "input"}


def test_no_partner_where_every_screened_variant_is_taken():
    assert pair_partner(_ranked()[:2], {"inertia_error"}) is None
    assert pair_partner(_ranked(), {"inertia_error", "shaft_compliance", "backlash"}) is None
