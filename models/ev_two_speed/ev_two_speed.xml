<mujoco model="ev_two_speed">
  <!-- Two-speed EV countershaft gearbox with dog clutches (Taycan rear-axle ratios, assumed tooth counts).
       Generated from layout.toml by `python -m twin model ev_two_speed --write`; do not edit by hand.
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
    <body name="motor">
      <!-- motor: hinge about the common axis; c_motor = 0.001 N m s/rad -->
      <joint name="motor" damping="0.001"/>
      <!-- rotor: axial inertia I_rotor = 0.05 kg m^2; mass and transverse inertia of a solid disk of radius r_rotor (they never move a hinge about z) -->
      <body name="rotor" pos="0 0 0">
        <inertial pos="0 0 0" mass="15.625" diaginertia="0.02708333333 0.02708333333 0.05"/>
        <geom name="rotor" size="0.08 0.01"/>
      </body>
      <!-- pinion1: axial inertia I_p1 = 3.469e-05 kg m^2; mass and transverse inertia of a solid disk of radius r_a_stage1 (they never move a hinge about z) -->
      <body name="pinion1" pos="0 0 0.05">
        <inertial pos="0 0 0" mass="0.2265469388" diaginertia="1.879041667e-05 1.879041667e-05 3.469e-05"/>
        <geom name="pinion1" size="0.0175 0.0021875"/>
      </body>
      <!-- pinion2: axial inertia I_p2 = 0.0002527 kg m^2; mass and transverse inertia of a solid disk of radius r_a_stage2 (they never move a hinge about z) -->
      <body name="pinion2" pos="0 0 0.1">
        <inertial pos="0 0 0" mass="0.6114480151" diaginertia="0.0001368791667 0.0001368791667 0.0002527"/>
        <geom name="pinion2" size="0.02875 0.00359375"/>
      </body>
    </body>
    <body name="wheel1">
      <!-- wheel1: hinge about the common axis; no bearing damping -->
      <joint name="wheel1" damping="0"/>
      <!-- wheel1_gear: axial inertia I_w1 = 0.0117 kg m^2; mass and transverse inertia of a solid disk of radius r_b_stage1 (they never move a hinge about z) -->
      <body name="wheel1_gear" pos="0 0 0">
        <inertial pos="0 0 0" mass="4.16" diaginertia="0.0063375 0.0063375 0.0117"/>
        <geom name="wheel1_gear" size="0.075 0.009375"/>
      </body>
    </body>
    <body name="wheel2">
      <!-- wheel2: hinge about the common axis; no bearing damping -->
      <joint name="wheel2" damping="0"/>
      <!-- wheel2_gear: axial inertia I_w2 = 0.00611 kg m^2; mass and transverse inertia of a solid disk of radius r_b_stage2 (they never move a hinge about z) -->
      <body name="wheel2_gear" pos="0 0 0">
        <inertial pos="0 0 0" mass="3.006843522" diaginertia="0.003309583333 0.003309583333 0.00611"/>
        <geom name="wheel2_gear" size="0.06375 0.00796875"/>
      </body>
    </body>
    <body name="countershaft">
      <!-- countershaft: hinge about the common axis; c_cs = 0.0005 N m s/rad -->
      <joint name="countershaft" damping="0.0005"/>
      <!-- final_pinion: axial inertia I_fp = 0.001 kg m^2; mass and transverse inertia of a solid disk of radius r_a_final (they never move a hinge about z) -->
      <body name="final_pinion" pos="0 0 0">
        <inertial pos="0 0 0" mass="3.545706371" diaginertia="0.0005416666667 0.0005416666667 0.001"/>
        <geom name="final_pinion" size="0.02375 0.00296875"/>
      </body>
    </body>
    <body name="diff">
      <!-- diff: hinge about the common axis; c_diff = 0.002 N m s/rad -->
      <joint name="diff" damping="0.002"/>
      <!-- diff_ring: axial inertia I_diff = 0.05 kg m^2; mass and transverse inertia of a solid disk of radius r_b_final (they never move a hinge about z) -->
      <body name="diff_ring" pos="0 0 0">
        <inertial pos="0 0 0" mass="13.44255409" diaginertia="0.02708333333 0.02708333333 0.05"/>
        <geom name="diff_ring" size="0.08625 0.01078125"/>
      </body>
    </body>
  </worldbody>

  <tendon>
    <!-- motor-wheel1 mesh (stage1), an external pair on fixed axes (the sense of rotation reverses):
         r_a_stage1 w_motor + r_b_stage1 w_wheel1 = 0, so the coefficients are
         motor: r_a_stage1 = 0.0175, wheel1: r_b_stage1 = 0.075 -->
    <fixed name="stage1">
      <joint joint="motor" coef="0.0175"/>
      <joint joint="wheel1" coef="0.075"/>
    </fixed>
    <!-- motor-wheel2 mesh (stage2), an external pair on fixed axes (the sense of rotation reverses):
         r_a_stage2 w_motor + r_b_stage2 w_wheel2 = 0, so the coefficients are
         motor: r_a_stage2 = 0.02875, wheel2: r_b_stage2 = 0.06375 -->
    <fixed name="stage2">
      <joint joint="motor" coef="0.02875"/>
      <joint joint="wheel2" coef="0.06375"/>
    </fixed>
    <!-- countershaft-diff mesh (final), an external pair on fixed axes (the sense of rotation reverses):
         r_a_final w_countershaft + r_b_final w_diff = 0, so the coefficients are
         countershaft: r_a_final = 0.02375, diff: r_b_final = 0.08625 -->
    <fixed name="final">
      <joint joint="countershaft" coef="0.02375"/>
      <joint joint="diff" coef="0.08625"/>
    </fixed>
    <!-- Slip coordinate of clutch D1 (clutch): q_wheel1 - q_countershaft. Its lock holds it; while the clutch
         slips, the actuator clutch_D1 applies the slipping torque along it. -->
    <fixed name="slip_D1">
      <joint joint="wheel1" coef="1"/>
      <joint joint="countershaft" coef="-1"/>
    </fixed>
    <!-- Slip coordinate of clutch D2 (clutch): q_wheel2 - q_countershaft. Its lock holds it; while the clutch
         slips, the actuator clutch_D2 applies the slipping torque along it. -->
    <fixed name="slip_D2">
      <joint joint="wheel2" coef="1"/>
      <joint joint="countershaft" coef="-1"/>
    </fixed>
    <!-- drive_motor: the drive joint motor itself, the path of the drive's actuators alone. Its
         actuatorfrcrange clamps their sum to the motor's torque limit, -300 to 300 N m; a clutch
         acting on the same joint through its slip tendon is outside that clamp, so its torque and its
         reaction stay equal and opposite. -->
    <fixed name="drive_motor" actuatorfrclimited="true" actuatorfrcrange="-300 300">
      <joint joint="motor" coef="1"/>
    </fixed>
  </tendon>

  <equality>
    <tendon name="mesh_stage1" class="mesh" tendon1="stage1"/>
    <tendon name="mesh_stage2" class="mesh" tendon1="stage2"/>
    <tendon name="mesh_final" class="mesh" tendon1="final"/>
    <!-- Lock of clutch D1: holds slip_D1 at its reference. The twin re-references it to the
         current slip angle whenever it closes (polycoef[0]); a re-enabled equality would otherwise
         pull back to the angle it had at load time. -->
    <tendon name="D1" class="lock" tendon1="slip_D1" active="true"/>
    <!-- Lock of clutch D2: holds slip_D2 at its reference. The twin re-references it to the
         current slip angle whenever it closes (polycoef[0]); a re-enabled equality would otherwise
         pull back to the angle it had at load time. -->
    <tendon name="D2" class="lock" tendon1="slip_D2" active="false"/>
  </equality>

  <actuator>
    <!-- Drive motor on motor: a PI speed controller built from two actuators, both with the set
         speed (rad/s) as control. motor_p: kv (w_set - w); motor_i integrates w_set into its activation
         (a reference angle) and pushes kp (reference - angle) = Ki * integral of the speed error.
         They act on the tendon drive_motor, whose actuatorfrcrange clamps their sum to the motor's torque limit. -->
    <velocity name="motor_p" tendon="drive_motor" kv="1"/>
    <intvelocity name="motor_i" tendon="drive_motor" kp="10" actrange="-1e9 1e9"/>
    <!-- Open-loop drive torque (N m), used instead of the PI when a run replays a recorded torque. -->
    <motor name="drive_torque" tendon="drive_motor"/>
    <!-- Load motor on diff: its control is the torque it applies (N m; negative brakes), less
         0 N m s/rad times the output speed. -->
    <general name="load" joint="diff" gainprm="1" biastype="affine" biasprm="0 0 -0"/>
    <!-- Slipping torque of clutch D1 on its slip coordinate (N m): the twin sets it to
         -tau_dog sign(slip speed) while the clutch engages by friction, else 0. -->
    <motor name="clutch_D1" tendon="slip_D1"/>
    <!-- Slipping torque of clutch D2 on its slip coordinate (N m): the twin sets it to
         -tau_dog sign(slip speed) while the clutch engages by friction, else 0. -->
    <motor name="clutch_D2" tendon="slip_D2"/>
  </actuator>
</mujoco>
