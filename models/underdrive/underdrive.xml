<mujoco model="underdrive">
  <!-- Two simple planetary gear sets on one sun shaft and one carrier (paper Fig. 5).
       Generated from layout.toml by `python -m twin model underdrive --write`; do not edit by hand.
       Units SI (m, kg, kg m^2, N m, rad). Minimum MuJoCo version: 3.3.1 (tested on 4.0). -->
  <compiler angle="radian" autolimits="true"/>
  <!-- Gravity is off: every hinge is about z, so it would do nothing but load the solver.
       Euler with eulerdamp off integrates bearing damping explicitly, so the discrete momentum
       balance over a shift is exact (the analytic jump uses the same applied-torque history). -->
  <option timestep="0.0001" gravity="0 0 0" integrator="Euler" iterations="50" tolerance="1e-12">
    <flag eulerdamp="disable"/>
  </option>

  <default>
    <joint type="hinge" axis="0 0 1"/>
    <geom type="cylinder" contype="0" conaffinity="0" mass="0"/>
    <!-- Gear meshes: rigid teeth, held with a time constant of 2 timesteps. -->
    <default class="mesh">
      <equality solref="0.0002 1" solimp="0.99 0.999 0.001 0.5 2"/>
    </default>
    <!-- Clutch locks: critically damped, time constant 5 timesteps. -->
    <default class="lock">
      <equality solref="0.0005 1" solimp="0.99 0.999 0.001 0.5 2"/>
    </default>
  </default>

  <worldbody>
    <body name="sun">
      <!-- sun: hinge about the common axis; c_s = 0.0001 N m s/rad -->
      <joint name="sun" damping="0.0001"/>
      <!-- sun1: axial inertia I_s1 = 9.614e-05 kg m^2; mass and transverse inertia of a solid disk of radius r_s1 (they never move a hinge about z) -->
      <body name="sun1" pos="0 0 0">
        <inertial pos="0 0 0" mass="0.3366187567" diaginertia="5.207583333e-05 5.207583333e-05 9.614e-05"/>
        <geom name="sun1" size="0.0239 0.0029875"/>
      </body>
      <!-- sun2: axial inertia I_s2 = 0.0004927 kg m^2; mass and transverse inertia of a solid disk of radius r_s2 (they never move a hinge about z) -->
      <body name="sun2" pos="0 0 0.05">
        <inertial pos="0 0 0" mass="0.7688586499" diaginertia="0.0002668791667 0.0002668791667 0.0004927"/>
        <geom name="sun2" size="0.0358 0.004475"/>
      </body>
    </body>
    <body name="carrier">
      <!-- carrier: hinge about the common axis; c_c = 0.001 N m s/rad -->
      <joint name="carrier" damping="0.001"/>
      <!-- carrier_frame: axial inertia I_c = 0.1262 kg m^2; mass and transverse inertia of a solid disk of radius r_c (they never move a hinge about z) -->
      <body name="carrier_frame" pos="0 0 0">
        <inertial pos="0 0 0" mass="97.80519561" diaginertia="0.06835833333 0.06835833333 0.1262"/>
        <geom name="carrier_frame" size="0.0508 0.00635"/>
      </body>
      <!-- pgs1: 3 planets at the centre radius r_s1 + r_p1 = 0.0478 m, evenly spaced;
           spin inertia I_p1 = 9.614e-05 kg m^2, mass m_p1 = 0.33661 kg (orbit inertia from MuJoCo) -->
      <body name="planet1_1" pos="0.0478 0 0">
        <joint name="planet1_1"/>
        <inertial pos="0 0 0" mass="0.33661" diaginertia="5.207583333e-05 5.207583333e-05 9.614e-05"/>
        <geom name="planet1_1" size="0.0239 0.0029875"/>
      </body>
      <body name="planet1_2" pos="-0.0239 0.0413960143 0">
        <joint name="planet1_2"/>
        <inertial pos="0 0 0" mass="0.33661" diaginertia="5.207583333e-05 5.207583333e-05 9.614e-05"/>
        <geom name="planet1_2" size="0.0239 0.0029875"/>
      </body>
      <body name="planet1_3" pos="-0.0239 -0.0413960143 0">
        <joint name="planet1_3"/>
        <inertial pos="0 0 0" mass="0.33661" diaginertia="5.207583333e-05 5.207583333e-05 9.614e-05"/>
        <geom name="planet1_3" size="0.0239 0.0029875"/>
      </body>
      <!-- pgs2: 3 planets at the centre radius r_s2 + r_p2 = 0.0477 m, evenly spaced;
           spin inertia I_p2 = 5.864e-06 kg m^2, mass m_p2 = 0.082819 kg (orbit inertia from MuJoCo) -->
      <body name="planet2_1" pos="0.0477 0 0.05">
        <joint name="planet2_1"/>
        <inertial pos="0 0 0" mass="0.082819" diaginertia="3.176333333e-06 3.176333333e-06 5.864e-06"/>
        <geom name="planet2_1" size="0.0119 0.0014875"/>
      </body>
      <body name="planet2_2" pos="-0.02385 0.04130941176 0.05">
        <joint name="planet2_2"/>
        <inertial pos="0 0 0" mass="0.082819" diaginertia="3.176333333e-06 3.176333333e-06 5.864e-06"/>
        <geom name="planet2_2" size="0.0119 0.0014875"/>
      </body>
      <body name="planet2_3" pos="-0.02385 -0.04130941176 0.05">
        <joint name="planet2_3"/>
        <inertial pos="0 0 0" mass="0.082819" diaginertia="3.176333333e-06 3.176333333e-06 5.864e-06"/>
        <geom name="planet2_3" size="0.0119 0.0014875"/>
      </body>
    </body>
    <body name="ring1">
      <!-- ring1: hinge about the common axis; no bearing damping -->
      <joint name="ring1" damping="0"/>
      <!-- ring1_gear: axial inertia I_r1 = 0.0132 kg m^2; mass and transverse inertia of a solid disk of radius r_r1 (they never move a hinge about z) -->
      <body name="ring1_gear" pos="0 0 0">
        <inertial pos="0 0 0" mass="5.149652008" diaginertia="0.00715 0.00715 0.0132"/>
        <geom name="ring1_gear" size="0.0716 0.00895"/>
      </body>
    </body>
    <body name="ring2">
      <!-- ring2: hinge about the common axis; no bearing damping -->
      <joint name="ring2" damping="0"/>
      <!-- ring2_gear: axial inertia I_r2 = 0.0082 kg m^2; mass and transverse inertia of a solid disk of radius r_r2 (they never move a hinge about z) -->
      <body name="ring2_gear" pos="0 0 0.05">
        <inertial pos="0 0 0" mass="4.60145507" diaginertia="0.004441666667 0.004441666667 0.0082"/>
        <geom name="ring2_gear" size="0.0597 0.0074625"/>
      </body>
    </body>
  </worldbody>

  <tendon>
    <!-- sun-planet1_1 mesh, an external pair relative to the carrier:
         r_s1 (w_sun - w_carrier) + r_p1 w_planet1_1 = 0, so the coefficients are
         sun: r_s1 = 0.0239, carrier: -r_s1 = -0.0239, planet1_1: r_p1 = 0.0239 -->
    <fixed name="sun_planet1_1">
      <joint joint="sun" coef="0.0239"/>
      <joint joint="carrier" coef="-0.0239"/>
      <joint joint="planet1_1" coef="0.0239"/>
    </fixed>
    <!-- ring1-planet1_1 mesh, an internal pair relative to the carrier:
         r_r1 (w_ring1 - w_carrier) - r_p1 w_planet1_1 = 0, so the coefficients are
         ring1: r_r1 = 0.0716, carrier: -r_r1 = -0.0716, planet1_1: -r_p1 = -0.0239 -->
    <fixed name="ring_planet1_1">
      <joint joint="ring1" coef="0.0716"/>
      <joint joint="carrier" coef="-0.0716"/>
      <joint joint="planet1_1" coef="-0.0239"/>
    </fixed>
    <!-- sun-planet1_2 mesh, an external pair relative to the carrier:
         r_s1 (w_sun - w_carrier) + r_p1 w_planet1_2 = 0, so the coefficients are
         sun: r_s1 = 0.0239, carrier: -r_s1 = -0.0239, planet1_2: r_p1 = 0.0239 -->
    <fixed name="sun_planet1_2">
      <joint joint="sun" coef="0.0239"/>
      <joint joint="carrier" coef="-0.0239"/>
      <joint joint="planet1_2" coef="0.0239"/>
    </fixed>
    <!-- ring1-planet1_2 mesh, an internal pair relative to the carrier:
         r_r1 (w_ring1 - w_carrier) - r_p1 w_planet1_2 = 0, so the coefficients are
         ring1: r_r1 = 0.0716, carrier: -r_r1 = -0.0716, planet1_2: -r_p1 = -0.0239 -->
    <fixed name="ring_planet1_2">
      <joint joint="ring1" coef="0.0716"/>
      <joint joint="carrier" coef="-0.0716"/>
      <joint joint="planet1_2" coef="-0.0239"/>
    </fixed>
    <!-- sun-planet1_3 mesh, an external pair relative to the carrier:
         r_s1 (w_sun - w_carrier) + r_p1 w_planet1_3 = 0, so the coefficients are
         sun: r_s1 = 0.0239, carrier: -r_s1 = -0.0239, planet1_3: r_p1 = 0.0239 -->
    <fixed name="sun_planet1_3">
      <joint joint="sun" coef="0.0239"/>
      <joint joint="carrier" coef="-0.0239"/>
      <joint joint="planet1_3" coef="0.0239"/>
    </fixed>
    <!-- ring1-planet1_3 mesh, an internal pair relative to the carrier:
         r_r1 (w_ring1 - w_carrier) - r_p1 w_planet1_3 = 0, so the coefficients are
         ring1: r_r1 = 0.0716, carrier: -r_r1 = -0.0716, planet1_3: -r_p1 = -0.0239 -->
    <fixed name="ring_planet1_3">
      <joint joint="ring1" coef="0.0716"/>
      <joint joint="carrier" coef="-0.0716"/>
      <joint joint="planet1_3" coef="-0.0239"/>
    </fixed>
    <!-- sun-planet2_1 mesh, an external pair relative to the carrier:
         r_s2 (w_sun - w_carrier) + r_p2 w_planet2_1 = 0, so the coefficients are
         sun: r_s2 = 0.0358, carrier: -r_s2 = -0.0358, planet2_1: r_p2 = 0.0119 -->
    <fixed name="sun_planet2_1">
      <joint joint="sun" coef="0.0358"/>
      <joint joint="carrier" coef="-0.0358"/>
      <joint joint="planet2_1" coef="0.0119"/>
    </fixed>
    <!-- ring2-planet2_1 mesh, an internal pair relative to the carrier:
         r_r2 (w_ring2 - w_carrier) - r_p2 w_planet2_1 = 0, so the coefficients are
         ring2: r_r2 = 0.0597, carrier: -r_r2 = -0.0597, planet2_1: -r_p2 = -0.0119 -->
    <fixed name="ring_planet2_1">
      <joint joint="ring2" coef="0.0597"/>
      <joint joint="carrier" coef="-0.0597"/>
      <joint joint="planet2_1" coef="-0.0119"/>
    </fixed>
    <!-- sun-planet2_2 mesh, an external pair relative to the carrier:
         r_s2 (w_sun - w_carrier) + r_p2 w_planet2_2 = 0, so the coefficients are
         sun: r_s2 = 0.0358, carrier: -r_s2 = -0.0358, planet2_2: r_p2 = 0.0119 -->
    <fixed name="sun_planet2_2">
      <joint joint="sun" coef="0.0358"/>
      <joint joint="carrier" coef="-0.0358"/>
      <joint joint="planet2_2" coef="0.0119"/>
    </fixed>
    <!-- ring2-planet2_2 mesh, an internal pair relative to the carrier:
         r_r2 (w_ring2 - w_carrier) - r_p2 w_planet2_2 = 0, so the coefficients are
         ring2: r_r2 = 0.0597, carrier: -r_r2 = -0.0597, planet2_2: -r_p2 = -0.0119 -->
    <fixed name="ring_planet2_2">
      <joint joint="ring2" coef="0.0597"/>
      <joint joint="carrier" coef="-0.0597"/>
      <joint joint="planet2_2" coef="-0.0119"/>
    </fixed>
    <!-- sun-planet2_3 mesh, an external pair relative to the carrier:
         r_s2 (w_sun - w_carrier) + r_p2 w_planet2_3 = 0, so the coefficients are
         sun: r_s2 = 0.0358, carrier: -r_s2 = -0.0358, planet2_3: r_p2 = 0.0119 -->
    <fixed name="sun_planet2_3">
      <joint joint="sun" coef="0.0358"/>
      <joint joint="carrier" coef="-0.0358"/>
      <joint joint="planet2_3" coef="0.0119"/>
    </fixed>
    <!-- ring2-planet2_3 mesh, an internal pair relative to the carrier:
         r_r2 (w_ring2 - w_carrier) - r_p2 w_planet2_3 = 0, so the coefficients are
         ring2: r_r2 = 0.0597, carrier: -r_r2 = -0.0597, planet2_3: -r_p2 = -0.0119 -->
    <fixed name="ring_planet2_3">
      <joint joint="ring2" coef="0.0597"/>
      <joint joint="carrier" coef="-0.0597"/>
      <joint joint="planet2_3" coef="-0.0119"/>
    </fixed>
    <!-- Slip coordinate of clutch C_ru1 (brake): q_ring1. Its lock holds it; while the clutch
         slips, the actuator clutch_C_ru1 applies the slipping torque along it. -->
    <fixed name="slip_C_ru1">
      <joint joint="ring1" coef="1"/>
    </fixed>
    <!-- Slip coordinate of clutch C_ru2 (brake): q_ring2. Its lock holds it; while the clutch
         slips, the actuator clutch_C_ru2 applies the slipping torque along it. -->
    <fixed name="slip_C_ru2">
      <joint joint="ring2" coef="1"/>
    </fixed>
    <!-- drive_motor: the drive joint sun itself, the path of the drive's actuators alone. Its
         actuatorfrcrange clamps their sum to the motor's torque limit, -10 to 10 N m; a clutch
         acting on the same joint through its slip tendon is outside that clamp, so its torque and its
         reaction stay equal and opposite. -->
    <fixed name="drive_motor" actuatorfrclimited="true" actuatorfrcrange="-10 10">
      <joint joint="sun" coef="1"/>
    </fixed>
  </tendon>

  <equality>
    <tendon name="mesh_sun_planet1_1" class="mesh" tendon1="sun_planet1_1"/>
    <tendon name="mesh_ring_planet1_1" class="mesh" tendon1="ring_planet1_1"/>
    <tendon name="mesh_sun_planet1_2" class="mesh" tendon1="sun_planet1_2"/>
    <tendon name="mesh_ring_planet1_2" class="mesh" tendon1="ring_planet1_2"/>
    <tendon name="mesh_sun_planet1_3" class="mesh" tendon1="sun_planet1_3"/>
    <tendon name="mesh_ring_planet1_3" class="mesh" tendon1="ring_planet1_3"/>
    <tendon name="mesh_sun_planet2_1" class="mesh" tendon1="sun_planet2_1"/>
    <tendon name="mesh_ring_planet2_1" class="mesh" tendon1="ring_planet2_1"/>
    <tendon name="mesh_sun_planet2_2" class="mesh" tendon1="sun_planet2_2"/>
    <tendon name="mesh_ring_planet2_2" class="mesh" tendon1="ring_planet2_2"/>
    <tendon name="mesh_sun_planet2_3" class="mesh" tendon1="sun_planet2_3"/>
    <tendon name="mesh_ring_planet2_3" class="mesh" tendon1="ring_planet2_3"/>
    <!-- Lock of clutch C_ru1: holds slip_C_ru1 at its reference. The twin re-references it to the
         current slip angle whenever it closes (polycoef[0]); a re-enabled equality would otherwise
         pull back to the angle it had at load time. -->
    <tendon name="C_ru1" class="lock" tendon1="slip_C_ru1" active="true"/>
    <!-- Lock of clutch C_ru2: holds slip_C_ru2 at its reference. The twin re-references it to the
         current slip angle whenever it closes (polycoef[0]); a re-enabled equality would otherwise
         pull back to the angle it had at load time. -->
    <tendon name="C_ru2" class="lock" tendon1="slip_C_ru2" active="false"/>
  </equality>

  <actuator>
    <!-- Drive motor on sun: a PI speed controller built from two actuators, both with the set
         speed (rad/s) as control. motor_p: kv (w_set - w); motor_i integrates w_set into its activation
         (a reference angle) and pushes kp (reference - angle) = Ki * integral of the speed error.
         They act on the tendon drive_motor, whose actuatorfrcrange clamps their sum to the motor's torque limit. -->
    <velocity name="motor_p" tendon="drive_motor" kv="0.1348"/>
    <intvelocity name="motor_i" tendon="drive_motor" kp="16.5424" actrange="-1e9 1e9"/>
    <!-- Open-loop drive torque (N m), used instead of the PI when a run replays a recorded torque. -->
    <motor name="drive_torque" tendon="drive_motor"/>
    <!-- Load motor on carrier: its control is the torque it applies (N m; negative brakes), less
         0 N m s/rad times the output speed. -->
    <general name="load" joint="carrier" gainprm="1" biastype="affine" biasprm="0 0 -0"/>
    <!-- Slipping torque of clutch C_ru1 on its slip coordinate (N m): the twin sets it to
         -tau_c_r1 sign(slip speed) while the clutch engages by friction, else 0. -->
    <motor name="clutch_C_ru1" tendon="slip_C_ru1"/>
    <!-- Slipping torque of clutch C_ru2 on its slip coordinate (N m): the twin sets it to
         -tau_c_r2 sign(slip speed) while the clutch engages by friction, else 0. -->
    <motor name="clutch_C_ru2" tendon="slip_C_ru2"/>
  </actuator>
</mujoco>
