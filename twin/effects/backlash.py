"""Free play in the coupling between a motor and its member: half the member's inertia on a rotor
body on its own hinge, held to the member by tendon limits (a rigid coupling with a dead band)."""

from __future__ import annotations

from twin.effects.base import BankLevel, Effect, EffectParam, split_rotor, with_coupling
from twin.model.mjcf import Coupling


def apply(spec, v, o):
    side = o["side"]
    spec, rotor = split_rotor(spec, side, 0.5)
    return with_coupling(spec, Coupling(side=side, rotor_inertia=rotor, dead_band=v["dead_band_rad"],
                                        damping=1e-4))


EFFECT = Effect(
    id="backlash",
    description="a dead band (free play) in the coupling between a motor and its member",
    built_as="rotor body + hinge, tendon limits",
    params=(EffectParam("dead_band_rad", "rad", 0.005, 1e-4, 0.1, "total free play", log=True,
                        grid=(3e-4, 2e-3, 0.01, 0.05)),),
    options={"side": ("input", "output")},
    apply=apply,
    separated_by="torque reversals (a load step through zero)",
    bank_levels=(BankLevel(options={"side": "input"}, values={"dead_band_rad": 2e-4}),
                 BankLevel(options={"side": "output"}, values={"dead_band_rad": 0.003}),
                 BankLevel(options={"side": "input"}, values={"dead_band_rad": 0.02})),
)
