"""A speed channel lags the true speed by a fixed time. No physics: it is an extra latency of the
measured channel (``twin.effects.measure``, and the rig's encoder)."""

from __future__ import annotations

from twin.effects.base import BankLevel, Effect, EffectParam


def delays(v, o) -> dict[str, float]:
    return {o["channel"]: v["delay_s"]}


EFFECT = Effect(
    id="sensor_delay",
    description="a speed channel lags the true speed by a fixed time",
    built_as="measured channel delayed",
    params=(EffectParam("delay_s", "s", 0.005, 0.0, 0.05, "extra latency of the channel", grid=(0.001, 0.004, 0.015)),),
    options={"channel": ("input_speed_rpm", "output_speed_rpm")},
    delays=delays,
    separated_by="timing only (an external trigger on both channels)",
    bank_levels=(BankLevel(options={"channel": "output_speed_rpm"}, values={"delay_s": 0.001}),
                 BankLevel(options={"channel": "input_speed_rpm"}, values={"delay_s": 0.005}),
                 BankLevel(options={"channel": "input_speed_rpm"}, values={"delay_s": 0.02})),
)
