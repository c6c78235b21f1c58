"""A torsionally compliant shaft between a motor's rotor and its member: part of the member's
inertia moves onto a rotor body on its own hinge, joined by a tendon spring and damper."""

from __future__ import annotations

import math

from twin.effects.base import (
    BankLevel,
    Effect,
    EffectParam,
    reflected_inertia,
    side_member,
    split_rotor,
    with_coupling,
)
from twin.model.mjcf import Coupling


def apply(spec, v, o):
    side = o["side"]
    spec, rotor = split_rotor(spec, side, v["rotor_fraction"])
    j_rest = reflected_inertia(spec, side_member(spec.layout, side))
    j_eff = rotor * j_rest / (rotor + j_rest)
    k = v["stiffness_Nm_per_rad"]
    c = 2.0 * v["damping_ratio"] * math.sqrt(k * j_eff)
    return with_coupling(spec, Coupling(side=side, rotor_inertia=rotor, stiffness=k, damping=c))


EFFECT = Effect(
    id="shaft_compliance",
    description="torsional stiffness and damping between a motor's rotor (with its own share of "
                "the inertia, the encoder and the torque on it) and the input or the output member",
    built_as="rotor body + hinge, tendon stiffness/damping",
    # the screening grid steps by sqrt(5) in stiffness, so that any mode from 20 to 500 N m/rad lies
    # within 5**(1/8) = 1.22 in frequency of a screened one (at steps of 5 a mode at 50 N m/rad was
    # 1.5 off either neighbour and screened below unrelated effects; docs/diagnosis.md)
    params=(EffectParam("stiffness_Nm_per_rad", "N m/rad", 50.0, 0.5, 500.0, "shaft torsional stiffness", log=True,
                        grid=(500.0, 224.0, 100.0, 44.7, 20.0)),
            EffectParam("damping_ratio", "1", 0.05, 0.005, 1.0, "shaft damping as a fraction of critical", log=True,
                        grid=(0.05, 0.3)),
            EffectParam("rotor_fraction", "1", 0.5, 0.1, 0.9, "share of the member's inertia on the rotor",
                        fitted=False)),
    options={"side": ("input", "output")},
    apply=apply,
    separated_by="the transmitted torque's frequency content (a torque step in steady gear)",
    bank_levels=(BankLevel(options={"side": "input"}, values={"stiffness_Nm_per_rad": 500.0, "damping_ratio": 0.2}),
                 BankLevel(options={"side": "input"}, values={"stiffness_Nm_per_rad": 150.0, "damping_ratio": 0.05}),
                 BankLevel(options={"side": "output"}, values={"stiffness_Nm_per_rad": 50.0, "damping_ratio": 0.05})),
)
