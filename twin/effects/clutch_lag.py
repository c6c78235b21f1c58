"""The on-coming clutch's capacity arrives late (a dead time) and rises with a first-order lag
(MuJoCo ``filterexact`` actuator dynamics)."""

from __future__ import annotations

from dataclasses import replace

from twin.effects.base import BankLevel, Effect, EffectParam


def apply(spec, v, o):
    return replace(spec, engage_delay_s=v["delay_s"],
                   mods=replace(spec.mods, clutch_ramp_s=v["ramp_s"]))


EFFECT = Effect(
    id="clutch_lag",
    description="the on-coming clutch's capacity arrives late and/or rises with a first-order lag",
    built_as="delayed engagement, actuator filter dynamics",
    params=(EffectParam("delay_s", "s", 0.02, 0.0, 0.15, "dead time from command to first torque",
                        grid=(0.001, 0.005, 0.02)),
            EffectParam("ramp_s", "s", 0.02, 0.0, 0.15, "time constant of the capacity's rise", grid=(0.0, 0.02))),
    apply=apply,
    separated_by="the clutch command (a shift with another capacity or a staged engagement)",
    bank_levels=(BankLevel(values={"delay_s": 0.0005, "ramp_s": 0.0}), BankLevel(values={"delay_s": 0.003, "ramp_s": 0.0}),
                 BankLevel(values={"delay_s": 0.01, "ramp_s": 0.02})),
)
