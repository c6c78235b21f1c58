"""A viscous part of the load: the load torque grows with output speed (an affine bias of the
load actuator)."""

from __future__ import annotations

from dataclasses import replace

from twin.effects.base import BankLevel, Effect, EffectParam


def apply(spec, v, o):
    return replace(spec, mods=replace(spec.mods, load_viscous=spec.mods.load_viscous + v["c_Nms_per_rad"]))


EFFECT = Effect(
    id="load_viscous",
    description="the load torque grows with output speed (viscous part of the load)",
    built_as="load actuator bias",
    params=(EffectParam("c_Nms_per_rad", "N m s/rad", 0.02, 1e-3, 0.3, "load torque per output speed", log=True,
                        grid=(0.002, 0.01, 0.05)),),
    apply=apply,
    separated_by="the output speed (another set speed)",
    bank_levels=(BankLevel(values={"c_Nms_per_rad": 0.002}), BankLevel(values={"c_Nms_per_rad": 0.02}),
                 BankLevel(values={"c_Nms_per_rad": 0.1})),
)
