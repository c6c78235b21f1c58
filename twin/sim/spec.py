"""What a run is given and what it returns: the run specification, shift commands, state events
and the recorded result."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import mujoco
import numpy as np

from twin.model.controller import Controller
from twin.model.layout import Layout, Params
from twin.model.mjcf import ModelMods, Numerics
from twin.model.reduced import ReducedModel

CLUTCH_MODELS = ("ideal", "friction")
STARTS = ("rest", "steady")


@dataclass(frozen=True)
class CapacityProfile:
    """A clutch's torque capacity over a shift: linear between the points, held before the first and
    after the last; times from the shift command. An off-going clutch's profile ends at 0."""

    clutch: str
    t_s: tuple[float, ...]
    capacity_Nm: tuple[float, ...]


@dataclass(frozen=True)
class FrictionCurve:
    """A slipping friction clutch's torque against its slip speed s, as a factor on its kinetic
    capacity: 1 + rise exp(-|s| / speed_rad_s). ``rise`` > 0 is a friction that grows towards lock
    (static above dynamic friction, a negative mu-v slope); < 0 one that falls."""

    rise: float
    speed_rad_s: float

    def factor(self, slip_rad_s: float) -> float:
        return 1.0 + self.rise * math.exp(-abs(slip_rad_s) / self.speed_rad_s)


@dataclass(frozen=True)
class TorqueIntervention:
    """A reduction of the drive torque over a window of a shift (times from the shift command)."""

    reduction_Nm: float
    start_s: float
    end_s: float


@dataclass(frozen=True)
class ShiftCommand:
    """A shift to gear ``to`` at ``t_s``. With no profiles the off-going clutches release at once and
    the on-coming ones engage at their full capacity (the paper's shift)."""

    t_s: float
    to: str
    capacity: tuple[CapacityProfile, ...] = ()
    intervention: TorqueIntervention | None = None
    set_speed_rad_s: float | None = None   # the drive's set speed from this shift on (a motor's speed
                                           # synchronisation for a dog clutch); None: unchanged
    sync_to: str | None = None             # a torque-driven run: the drive synchronised by its speed loop to
                                           # this gear's synchronous speed until the next gear locks (twin.sim.drive)


@dataclass(frozen=True)
class StateEvent:
    """A change of state at a given time: ``apply(reduced, v)`` returns the new joint velocities
    (reduced-model coordinate order) from the current ones. Used to add a computed velocity jump
    to a run (the paper's phase 2). Applied after any shift scheduled for the same step."""

    t_s: float
    apply: Callable[[ReducedModel, np.ndarray], np.ndarray]
    label: str = "state event"


@dataclass(frozen=True)
class DriveTorque:
    """An open-loop drive torque history (replaces the PI): linear between samples, held beyond."""

    t_s: np.ndarray
    torque_Nm: np.ndarray

    def at(self, t: np.ndarray) -> np.ndarray:
        return np.interp(t, self.t_s, self.torque_Nm)


@dataclass(frozen=True)
class Ripple:
    """A torque ripple A sin(order * angle) on a member (not part of the effect library: the test
    bench uses it for out-of-library cases). Applied from Python at every step."""

    member: str
    amplitude_Nm: float
    order: float


@dataclass(frozen=True, kw_only=True)
class RunSpec:
    """Everything one run needs. The timestep is the numerics' own (``numerics.timestep_s``)."""

    layout: Layout
    params: Params
    duration_s: float
    numerics: Numerics
    initial_gear: str
    controller: Controller
    load_torque_Nm: float
    clutch_model: str = "ideal"
    start: str = "steady"
    shifts: tuple[ShiftCommand, ...] = ()
    state_events: tuple[StateEvent, ...] = ()
    mods: ModelMods = ModelMods()          # model changes (effect library)
    engage_delay_s: float = 0.0            # on-coming clutches start to engage this long after the command
    impulsive_interval_s: float | None = None   # on-coming clutches stop their ring within this interval
    drive_torque: DriveTorque | None = None     # replay a torque instead of the PI (and of drive_profile)
    drive_profile: DriveTorque | None = None    # the scenario's [drive]: a torque instead of the PI, whose
                                                # shifts may synchronise (sync_to); a replayed torque overrides it
    preroll_s: float = 0.0                 # simulated before t = 0 in the initial gear, not recorded
    load_profile: DriveTorque | None = None   # the load torque against time (replaces load_torque_Nm in the run;
                                              # the steady start still holds load_torque_Nm)
    start_torque_Nm: float | None = None   # a steady start's drive torque for the shafts' pre-twist (None: the
                                           # torque that holds the set speed; an accelerating start gives its own)
    ripples: tuple[Ripple, ...] = ()
    static_ratio: float = 1.0              # a locked friction clutch holds up to this times its capacity
    friction_curve: FrictionCurve | None = None   # a slipping friction clutch's torque against its slip speed

    @property
    def timestep_s(self) -> float:
        return self.numerics.timestep_s

    @property
    def open_loop_torque(self) -> DriveTorque | None:
        """The drive torque the run applies instead of the PI: a replayed one, else the [drive] profile."""
        return self.drive_torque if self.drive_torque is not None else self.drive_profile

    @property
    def synchronises(self) -> bool:
        """Whether shifts with sync_to hand the drive to its speed loop: with the [drive] profile,
        not while a recorded torque is replayed (the recording holds what the drive did)."""
        return self.drive_torque is None and self.drive_profile is not None


@dataclass
class ShiftRecord:
    """What happened at one shift, as step indices into the run's arrays."""

    t_s: float
    from_gear: str
    to_gear: str
    k_switch: int                   # the first step taken in the new clutch state
    oncoming: tuple[str, ...]
    offgoing: tuple[str, ...]
    k_locked: dict[str, int] = field(default_factory=dict)   # step at which each lock first closed


@dataclass
class RunResult:
    spec: RunSpec
    reduced: ReducedModel
    model: mujoco.MjModel
    t: np.ndarray                   # (N+1,) s
    qvel: np.ndarray                # (N+1, n) rad/s, reduced-model coordinate order
    f_applied: np.ndarray           # (N, n) generalized applied force used in step k
    motor_torque: np.ndarray        # (N,) N m on the input
    load_torque: np.ndarray         # (N,) N m on the output
    clutch_torque: dict[str, np.ndarray]   # (N,) N m on each clutch's slip coordinate (lock + slip)
    drive_speed: np.ndarray         # (N+1,) rad/s of the drive motor's joint (its encoder)
    load_speed: np.ndarray          # (N+1,) rad/s of the load motor's joint
    gear_segments: list[tuple[int, str]]   # (first step, gear)
    shifts: list[ShiftRecord]
    state_events: list[tuple[int, str, np.ndarray, np.ndarray]] = field(default_factory=list)
    # (step, label, velocities before, velocities after), reduced-model coordinate order
    clutch_events: dict[str, list[dict]] = field(default_factory=dict)   # clutch -> its engagements
    energy_check: dict = field(default_factory=dict)   # no lock gains kinetic energy, no friction does work
    warnings: list[str] = field(default_factory=list)   # one line each: never-locks, break-aways, violations
    road_load_torque: np.ndarray | None = None   # (N,) N m on the output from the vehicle's road load (negative brakes)
    shaft_torque: dict[str, np.ndarray] = field(default_factory=dict)   # (N,) N m each compliant shaft carries, a to b
    shaft_twist: dict[str, np.ndarray] = field(default_factory=dict)    # (N,) rad, q_a - q_b at each step's start
    drive_sync: list[tuple[int, int | None]] = field(default_factory=list)   # steps the drive synchronised (from, to)
    # steps and stretches inside MuJoCo (twin.sim.fastpath); "off": why not; "lean_steps": the steps
    # (preroll included) taken in the lean loop (twin.sim.lean)
    fast_path: dict = field(default_factory=dict)

    @property
    def h(self) -> float:
        return self.spec.timestep_s
