"""Generate the MJCF model of a layout, with every coupling derived in a comment above it.

The generated text is what ``models/<name>/<name>.xml`` holds (``python -m twin model NAME
--write`` rewrites it); the twin compiles the same generator's output with the scenario's
parameters, so the file and the simulation cannot drift apart.

Coordinates: every member (sun shaft, carrier, ring) is a body on a hinge about the common z
axis, its joint angle absolute. Each planet is a body on the carrier at radius r_s + r_p with a
hinge of its own, so its joint angle is its spin *relative to the carrier*; MuJoCo then adds the
planet's orbit mass and spin inertia to the carrier by itself. Relative to the carrier each mesh
is a fixed-axis gear pair (pitch-line speeds equal):

    sun-planet (external):  r_s (w_sun  - w_carrier) + r_p w_planet = 0
    ring-planet (internal): r_r (w_ring - w_carrier) - r_p w_planet = 0

Each is a fixed tendon (length = sum of coef * joint angle) held at zero by a tendon equality.
Adding the two rows eliminates the planet and gives the Willis relation, paper Eq. (12):
r_s w_sun + r_r w_ring = (r_s + r_r) w_carrier. The absolute planet speed w_carrier + w_planet
then satisfies paper Eq. (13) with r_c = r_s + r_p.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from twin.model.controller import Controller
from twin.model.couplings import expand_rows, planet_bodies, planet_count
from twin.model.layout import Layout, Params

# Axial spacing of the planetary sets in the picture; it has no effect on the dynamics (all
# hinges are about z and gravity is off).
_SET_SPACING_M = 0.05


@dataclass(frozen=True)
class Numerics:
    """Numerical settings of the compiled model.

    Constraint time constants are multiples of the timestep (MuJoCo needs timeconst >= 2 dt to
    stay stable); a gear mesh is made stiffer than a clutch lock so that a lock engaging does not
    visibly stretch the meshes.
    """

    timestep_s: float = 1e-4
    mesh_timeconst_steps: float = 2.0
    lock_timeconst_steps: float = 5.0
    solver_iterations: int = 50
    solver_tolerance: float = 1e-12


VEHICLE_BODY = "vehicle"     # body of the vehicle's inertia on the output member
ROAD_LOAD = "road_load"      # actuator of the vehicle's road load on the output member
DRIVE_ROTOR = "drive_rotor"   # body/joint of the drive motor's rotor when the input shaft is compliant
LOAD_ROTOR = "load_rotor"     # likewise for the load motor on the output
DRIVE_TENDON = "drive_motor"  # fixed tendon of the drive joint: the drive's actuators, clamped to its torque limit


@dataclass(frozen=True)
class Coupling:
    """A shaft between a motor's rotor and a member (``side`` 'input' or 'output'): the motor, its
    torque and its encoder sit on the rotor. ``stiffness`` > 0 makes it a torsion spring (with a
    free play of ``dead_band`` rad around zero twist); ``stiffness`` = 0 with ``dead_band`` > 0
    makes it a rigid coupling with that much backlash (a tendon limit)."""

    side: str
    rotor_inertia: float   # kg m^2
    stiffness: float = 0.0   # N m/rad
    damping: float = 0.0     # N m s/rad
    dead_band: float = 0.0   # rad, total

    def __post_init__(self):
        if self.side not in ("input", "output"):
            raise ValueError(f"side: expected 'input' or 'output', got {self.side!r}")
        if not self.rotor_inertia > 0:
            raise ValueError("rotor_inertia: expected > 0")
        if self.stiffness <= 0 and self.dead_band <= 0:
            raise ValueError("a coupling needs stiffness > 0 or dead_band > 0")


@dataclass(frozen=True)
class ModelMods:
    """Changes to the nominal model that MuJoCo expresses directly (the effect library's)."""

    extra_damping: tuple[tuple[str, float], ...] = ()   # (member, N m s/rad) added to its bearing
    frictionloss: tuple[tuple[str, float], ...] = ()    # (member, N m) Coulomb bearing friction
    slip_damping: float = 0.0                            # N m s/rad of every clutch while it slips/opens
    couplings: tuple[Coupling, ...] = ()
    load_viscous: float = 0.0                            # N m s/rad: load torque grows with output speed
    clutch_ramp_s: float = 0.0                           # first-order rise time of clutch capacity

    def coupling(self, side: str) -> Coupling | None:
        return next((c for c in self.couplings if c.side == side), None)


def drive_joint(layout: Layout, mods: ModelMods) -> str:
    return DRIVE_ROTOR if mods.coupling("input") else layout.input


def load_joint(layout: Layout, mods: ModelMods) -> str:
    return LOAD_ROTOR if mods.coupling("output") else layout.output


def _f(x: float) -> str:
    return f"{x:.10g}"


def _disk_inertia(izz: float, radius: float) -> tuple[float, float]:
    """(mass, transverse inertia) of a solid disk of thickness radius/2 with axial inertia izz.

    Only the axial inertia matters for hinges about z; the others are needed by MuJoCo."""
    mass = 2.0 * izz / radius**2
    ixx = izz / 2.0 + mass * (radius / 2.0) ** 2 / 12.0
    return mass, ixx


def _vehicle_body(w, layout: Layout, n_gears: int) -> None:
    """The vehicle's inertia at the wheels, m r^2 + J_w, as a disk body on the output member (its mass
    and transverse inertia, those of a disk of the wheel radius, never move a hinge about z)."""
    v = layout.vehicle
    izz, r = v.inertia_kg_m2, v.wheel_radius_m
    mass, ixx = _disk_inertia(izz, r)
    w(f"      <!-- {VEHICLE_BODY}: the vehicle at the wheels, m r^2 + J_w = {_f(v.mass_kg)} kg x ({_f(r)} m)^2 +"
      f" {_f(v.wheel_inertia_kg_m2)} kg m^2 = {_f(izz)} kg m^2 -->")
    w(f'      <body name="{VEHICLE_BODY}" pos="0 0 {_f(n_gears * _SET_SPACING_M)}">')
    w(f'        <inertial pos="0 0 0" mass="{_f(mass)}" diaginertia="{_f(ixx)} {_f(ixx)} {_f(izz)}"/>')
    w(f'        <geom name="{VEHICLE_BODY}" size="{_f(r)} {_f(r / 8)}"/>')
    w("      </body>")


def planet_joints(layout: Layout, params: Params) -> list[str]:
    return [b for _, _, b in planet_bodies(layout.sets, params)]


def build_xml(layout: Layout, params: Params, *, gains: Controller, numerics: Numerics = Numerics(),
              active_clutches: tuple[str, ...] = (), mods: ModelMods = ModelMods()) -> str:
    """The MJCF text of ``layout`` with ``params``; ``active_clutches`` start locked."""
    h = numerics.timestep_s
    extra_damping = dict(mods.extra_damping)
    frictionloss = dict(mods.frictionloss)
    drive, load = drive_joint(layout, mods), load_joint(layout, mods)
    limit = f' actuatorfrclimited="true" actuatorfrcrange="{_f(gains.torque_range[0])} {_f(gains.torque_range[1])}"'
    mesh_tc = numerics.mesh_timeconst_steps * h
    lock_tc = numerics.lock_timeconst_steps * h
    set_z = {s.name: i * _SET_SPACING_M for i, s in enumerate(layout.sets)}
    pgs_of_ring = {s.ring: s for s in layout.sets if hasattr(s, "ring")}
    out: list[str] = []
    w = out.append

    w(f'<mujoco model="{layout.name}">')
    w(f"  <!-- {layout.description.replace('--', '- -')}.")
    w(f"       Generated from layout.toml by `python -m twin model {layout.name} --write`; do not edit by hand.")
    w("       Units SI (m, kg, kg m^2, N m, rad). Minimum MuJoCo version: 3.3.1 (tested on 4.0). -->")
    w('  <compiler angle="radian" autolimits="true"/>')
    w("  <!-- Gravity is off: every hinge is about z, so it would do nothing but load the solver.")
    w("       Euler with eulerdamp off integrates bearing damping explicitly, so the discrete momentum")
    w("       balance over a shift is exact (the analytic jump uses the same applied-torque history). -->")
    w(f'  <option timestep="{_f(h)}" gravity="0 0 0" integrator="Euler" iterations="{numerics.solver_iterations}"'
      f' tolerance="{_f(numerics.solver_tolerance)}">')
    w('    <flag eulerdamp="disable"/>')
    w("  </option>")
    w("")
    w("  <default>")
    w('    <joint type="hinge" axis="0 0 1"/>')
    w('    <geom type="cylinder" contype="0" conaffinity="0" mass="0"/>')
    w(f"    <!-- Gear meshes: rigid teeth, held with a time constant of {numerics.mesh_timeconst_steps:g} timesteps. -->")
    w('    <default class="mesh">')
    w(f'      <equality solref="{_f(mesh_tc)} 1" solimp="0.99 0.999 0.001 0.5 2"/>')
    w("    </default>")
    w(f"    <!-- Clutch locks: critically damped, time constant {numerics.lock_timeconst_steps:g} timesteps. -->")
    w('    <default class="lock">')
    w(f'      <equality solref="{_f(lock_tc)} 1" solimp="0.99 0.999 0.001 0.5 2"/>')
    w("    </default>")
    w("  </default>")
    w("")
    w("  <worldbody>")
    for coupling, name in ((mods.coupling("input"), DRIVE_ROTOR), (mods.coupling("output"), LOAD_ROTOR)):
        if coupling is None:
            continue
        _, ixx = _disk_inertia(coupling.rotor_inertia, 0.03)
        w(f"    <!-- {name}: the {coupling.side} motor's rotor, inertia {_f(coupling.rotor_inertia)} kg m^2, coupled to"
          f" {layout.input if coupling.side == 'input' else layout.output} by the tendon shaft_{coupling.side} -->")
        w(f'    <body name="{name}" pos="0 0 {-0.1 if coupling.side == "input" else 0.15}">')
        w(f'      <joint name="{name}"/>')
        w(f'      <inertial pos="0 0 0" mass="{_f(2 * coupling.rotor_inertia / 0.03**2)}" '
          f'diaginertia="{_f(ixx)} {_f(ixx)} {_f(coupling.rotor_inertia)}"/>')
        w("    </body>")
    for member in layout.members:
        damping = (params[member.damping] if member.damping else 0.0) + extra_damping.get(member.name, 0.0)
        extra = ""
        if member.name in frictionloss:   # Coulomb bearing friction, as stiff as a lock
            extra += f' frictionloss="{_f(frictionloss[member.name])}" solreffriction="{_f(lock_tc)} 1"'
        w(f'    <body name="{member.name}">')
        dnote = f" {member.damping} = {_f(damping)} N m s/rad" if member.damping else " no bearing damping"
        w(f"      <!-- {member.name}: hinge about the common axis;{dnote} -->")
        w(f'      <joint name="{member.name}" damping="{_f(damping)}"{extra}/>')
        for gi, gear in enumerate(member.gears):
            izz, radius = params[gear.inertia], params[gear.radius]
            mass, ixx = _disk_inertia(izz, radius)
            z = set_z[pgs_of_ring[member.name].name] if member.name in pgs_of_ring else gi * _SET_SPACING_M
            w(f"      <!-- {gear.name}: axial inertia {gear.inertia} = {_f(izz)} kg m^2; mass and transverse inertia"
              f" of a solid disk of radius {gear.radius} (they never move a hinge about z) -->")
            w(f'      <body name="{gear.name}" pos="0 0 {_f(z)}">')
            w(f'        <inertial pos="0 0 0" mass="{_f(mass)}" diaginertia="{_f(ixx)} {_f(ixx)} {_f(izz)}"/>')
            w(f'        <geom name="{gear.name}" size="{_f(radius)} {_f(radius / 8)}"/>')
            w("      </body>")
        if layout.vehicle is not None and member.name == layout.output:
            _vehicle_body(w, layout, len(member.gears))
        for s in layout.sets:
            groups = [g for g in s.groups() if g.carrier == member.name]
            if not groups:
                continue
            n = planet_count(s, params)
            place = s.placement(params)
            for g in groups:
                I_p, m_p, pl = params[g.I_p], params[g.m_p], place[g.name]
                r_p = params[g.r_p]
                _, ixx = _disk_inertia(I_p, r_p)
                label = s.name if len(s.groups()) == 1 else f"{s.name} {g.name}"
                offset = "" if pl.phase == 0 else f" from {_f(pl.phase)} rad"
                w(f"      <!-- {label}: {n} planets at the centre radius {pl.symbol} = {_f(pl.radius)} m, evenly spaced{offset};")
                w(f"           spin inertia {g.I_p} = {_f(I_p)} kg m^2, mass {g.m_p} = {_f(m_p)} kg (orbit inertia from MuJoCo) -->")
                for j, planet in enumerate(g.bodies(n)):
                    ang = pl.phase + 2 * math.pi * j / n
                    w(f'      <body name="{planet}" pos="{_f(pl.radius * math.cos(ang))} {_f(pl.radius * math.sin(ang))} {_f(set_z[s.name])}">')
                    w(f'        <joint name="{planet}"/>')
                    w(f'        <inertial pos="0 0 0" mass="{_f(m_p)}" diaginertia="{_f(ixx)} {_f(ixx)} {_f(I_p)}"/>')
                    w(f'        <geom name="{planet}" size="{_f(r_p)} {_f(r_p / 8)}"/>')
                    w("      </body>")
        w("    </body>")
    w("  </worldbody>")
    w("")
    w("  <tendon>")
    rows = list(expand_rows(layout.sets, params))
    for r in rows:
        coefs = ", ".join(f"{coord}: {sym} = {_f(v)}" for coord, v, sym in r.coefs)
        w(f"    <!-- {r.title}")
        w(f"         {r.equation}, so the coefficients are")
        w(f"         {coefs} -->")
        w(f'    <fixed name="{r.name}">')
        for coord, v, _ in r.coefs:
            w(f'      <joint joint="{coord}" coef="{_f(v)}"/>')
        w("    </fixed>")
    for c in layout.clutches:
        parts = " - ".join(f"q_{m}" for m in c.direction())
        w(f"    <!-- Slip coordinate of clutch {c.name} ({c.kind}): {parts}. Its lock holds it; while the clutch")
        w(f"         slips, the actuator clutch_{c.name} applies the slipping torque along it. -->")
        drag = f' damping="{_f(mods.slip_damping)}"' if mods.slip_damping else ""
        w(f'    <fixed name="slip_{c.name}"{drag}>')
        for m, coef in c.direction().items():
            w(f'      <joint joint="{m}" coef="{_f(coef)}"/>')
        w("    </fixed>")
    for coupling, name in ((mods.coupling("input"), DRIVE_ROTOR), (mods.coupling("output"), LOAD_ROTOR)):
        if coupling is None:
            continue
        member = layout.input if coupling.side == "input" else layout.output
        half = coupling.dead_band / 2
        if coupling.stiffness > 0:
            attrs = (f' stiffness="{_f(coupling.stiffness)}" damping="{_f(coupling.damping)}"'
                     f' springlength="{_f(-half)} {_f(half)}"')
        else:
            attrs = (f' damping="{_f(coupling.damping)}" limited="true" range="{_f(-half)} {_f(half)}"'
                     f' solreflimit="{_f(lock_tc)} 1"')
        w(f"    <!-- shaft_{coupling.side}: twist q_{name} - q_{member}; torsion spring with a dead band, or backlash -->")
        w(f'    <fixed name="shaft_{coupling.side}"{attrs}>')
        w(f'      <joint joint="{name}" coef="1"/>')
        w(f'      <joint joint="{member}" coef="-1"/>')
        w("    </fixed>")
    for sh in layout.shafts:
        k, c = params[sh.stiffness], params[sh.damping] if sh.damping else 0.0
        w(f"    <!-- Shaft {sh.name}: a torsional spring and damper, twist q_{sh.a} - q_{sh.b}; {sh.stiffness} = {_f(k)}"
          f" N m/rad, {sh.damping or 'no damper'}{f' = {_f(c)} N m s/rad' if sh.damping else ''}.")
        w(f"         The torque from {sh.a} to {sh.b} is k (q_{sh.a} - q_{sh.b}) + c (w_{sh.a} - w_{sh.b}). -->")
        w(f'    <fixed name="{sh.tendon()}" stiffness="{_f(k)}" damping="{_f(c)}" springlength="0 0">')
        w(f'      <joint joint="{sh.a}" coef="1"/>')
        w(f'      <joint joint="{sh.b}" coef="-1"/>')
        w("    </fixed>")
    lo, hi = gains.torque_range
    w(f"    <!-- {DRIVE_TENDON}: the drive joint {drive} itself, the path of the drive's actuators alone. Its")
    w(f"         actuatorfrcrange clamps their sum to the motor's torque limit, {_f(lo)} to {_f(hi)} N m; a clutch")
    w("         acting on the same joint through its slip tendon is outside that clamp, so its torque and its")
    w("         reaction stay equal and opposite. -->")
    w(f'    <fixed name="{DRIVE_TENDON}"{limit}>')
    w(f'      <joint joint="{drive}" coef="1"/>')
    w("    </fixed>")
    w("  </tendon>")
    w("")
    w("  <equality>")
    for r in rows:
        w(f'    <tendon name="mesh_{r.name}" class="mesh" tendon1="{r.name}"/>')
    for c in layout.clutches:
        active = "true" if c.name in active_clutches else "false"
        w(f"    <!-- Lock of clutch {c.name}: holds slip_{c.name} at its reference. The twin re-references it to the")
        w("         current slip angle whenever it closes (polycoef[0]); a re-enabled equality would otherwise")
        w("         pull back to the angle it had at load time. -->")
        w(f'    <tendon name="{c.name}" class="lock" tendon1="slip_{c.name}" active="{active}"/>')
    w("  </equality>")
    w("")
    w("  <actuator>")
    w(f"    <!-- Drive motor on {layout.input}: a PI speed controller built from two actuators, both with the set")
    w("         speed (rad/s) as control. motor_p: kv (w_set - w); motor_i integrates w_set into its activation")
    w("         (a reference angle) and pushes kp (reference - angle) = Ki * integral of the speed error.")
    w(f"         They act on the tendon {DRIVE_TENDON}, whose actuatorfrcrange clamps their sum to the motor's torque limit. -->")
    w(f'    <velocity name="motor_p" tendon="{DRIVE_TENDON}" kv="{_f(gains.kp)}"/>')
    w(f'    <intvelocity name="motor_i" tendon="{DRIVE_TENDON}" kp="{_f(gains.ki)}" actrange="-1e9 1e9"/>')
    w("    <!-- Open-loop drive torque (N m), used instead of the PI when a run replays a recorded torque. -->")
    w(f'    <motor name="drive_torque" tendon="{DRIVE_TENDON}"/>')
    w(f"    <!-- Load motor on {load}: its control is the torque it applies (N m; negative brakes), less")
    w(f"         {_f(mods.load_viscous)} N m s/rad times the output speed. -->")
    w(f'    <general name="load" joint="{load}" gainprm="1" biastype="affine" biasprm="0 0 {_f(-mods.load_viscous)}"/>')
    if layout.vehicle is not None:
        w(f"    <!-- Road load of the vehicle on {layout.output} (N m; negative brakes): the run sets it at every step from")
        w("         the wheel speed, -r (m g (c_rr cos(theta) tanh(v / 0.1 m/s) + sin(theta)) + rho CdA v |v| / 2). -->")
        w(f'    <motor name="{ROAD_LOAD}" joint="{layout.output}"/>')
    for c in layout.clutches:
        w(f"    <!-- Slipping torque of clutch {c.name} on its slip coordinate (N m): the twin sets it to")
        w(f"         -{c.capacity} sign(slip speed) while the clutch engages by friction, else 0. -->")
        if mods.clutch_ramp_s > 0:
            w(f'    <general name="clutch_{c.name}" tendon="slip_{c.name}" dyntype="filterexact"'
              f' dynprm="{_f(mods.clutch_ramp_s)}" gainprm="1"/>')
        else:
            w(f'    <motor name="clutch_{c.name}" tendon="slip_{c.name}"/>')
    w("  </actuator>")
    w("</mujoco>")
    return "\n".join(out) + "\n"
