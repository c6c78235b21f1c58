"""A sampled PI speed controller on the drive, as a rig's motor controller runs it.

A real drive's speed loop is a program on a controller with its own sample rate: at each sample
it reads the encoder, takes the speed as the angle travelled over the last period, updates its
integral and computes a torque, which the inverter applies one or more samples later and holds
until the next. At 1 kHz with one sample of computation delay this loop lags the continuous PI
by 1.5 ms, which shows around every shift as a speed and torque residual of tens of noise sigmas
(docs/zoo.md, "The model-form residual"); a twin that knows the rig's controller runs it too.

The samples fall at whole multiples of the period from t = 0 (the recording's time base); the
preroll runs the loop too.
"""

from __future__ import annotations

from collections import deque

from twin.model.controller import Controller

PERIOD_RTOL = 1e-6   # a controller period must be a whole number of timesteps to this precision


def period_steps(controller: Controller, timestep_s: float) -> int:
    """Timesteps per controller period; ValueError unless the period is a whole number of them."""
    n = 1.0 / (controller.sample_rate_hz * timestep_s)
    k = int(round(n))
    if k < 1 or abs(n - k) > PERIOD_RTOL * n:
        raise ValueError(f"controller.sample_rate_hz: expected a period that is a whole number of the "
                         f"{timestep_s:g} s timestep, got {controller.sample_rate_hz:g} Hz ({n:.6g} steps)")
    return k


class SampledPI:
    """The discrete PI: ``update(k, angle)`` at every step k (relative to t = 0) returns the torque
    to apply from this step on when k is a sample, else None; ``sample(angle)`` is a sample's work
    (k a multiple of ``n``). ``held`` is the torque applied now (the last sample's)."""

    def __init__(self, controller: Controller, timestep_s: float, *, torque0: float, speed0: float):
        self.c = controller
        self.n = period_steps(controller, timestep_s)
        self.period_s = self.n * timestep_s
        self.integral = torque0 / controller.ki if controller.ki else 0.0
        self.queue = deque([torque0] * controller.delay_samples)   # computed, not yet applied
        self.angle_prev: float | None = None
        self.speed0 = speed0
        self.held = torque0

    @property
    def c(self) -> Controller:
        return self._c

    @c.setter
    def c(self, controller: Controller) -> None:
        self._c = controller
        self._kp, self._ki, self._set = controller.kp, controller.ki, controller.set_speed_rad_s
        self._lo, self._hi = controller.torque_range

    def update(self, k: int, angle: float) -> float | None:
        if k % self.n:
            return None
        return self.sample(angle)

    def sample(self, angle: float) -> float:
        prev = self.angle_prev
        speed = self.speed0 if prev is None else (angle - prev) / self.period_s
        self.angle_prev = angle
        error = self._set - speed
        self.integral += error * self.period_s
        u = self._kp * error + self._ki * self.integral
        if self._lo > u:   # min(max(u, lo), hi), as the builtins compare
            u = self._lo
        if self._hi < u:
            u = self._hi
        queue = self.queue
        queue.append(u)
        self.held = held = queue.popleft()
        return held
