<mujoco model="amt_truck">
  <!-- Medium-duty truck driveline: diesel engine, dry clutch, six-speed countershaft AMT with synchronisers (Eaton EA(B)O-6106A ratios), propshaft, final drive 4.10, halfshafts, 14 t.
       Generated from layout.toml by `python -m twin model amt_truck --write`; do not edit by hand.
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
    <body name="engine">
      <!-- engine: hinge about the common axis; c_engine = 0.2 N m s/rad -->
      <joint name="engine" damping="0.2"/>
      <!-- flywheel: axial inertia I_engine = 1.5 kg m^2; mass and transverse inertia of a solid disk of radius r_flywheel (they never move a hinge about z) -->
      <body name="flywheel" pos="0 0 0">
        <inertial pos="0 0 0" mass="61.98347107" diaginertia="0.8125 0.8125 1.5"/>
        <geom name="flywheel" size="0.22 0.0275"/>
      </body>
    </body>
    <body name="input_shaft">
      <!-- input_shaft: hinge about the common axis; no bearing damping -->
      <joint name="input_shaft" damping="0"/>
      <!-- clutch_disc: axial inertia I_disc = 0.05 kg m^2; mass and transverse inertia of a solid disk of radius r_disc (they never move a hinge about z) -->
      <body name="clutch_disc" pos="0 0 0">
        <inertial pos="0 0 0" mass="2.5" diaginertia="0.02708333333 0.02708333333 0.05"/>
        <geom name="clutch_disc" size="0.2 0.025"/>
      </body>
      <!-- input_gear: axial inertia I_input_gear = 0.0078 kg m^2; mass and transverse inertia of a solid disk of radius r_input_gear (they never move a hinge about z) -->
      <body name="input_gear" pos="0 0 0.05">
        <inertial pos="0 0 0" mass="3.692307692" diaginertia="0.004225 0.004225 0.0078"/>
        <geom name="input_gear" size="0.065 0.008125"/>
      </body>
    </body>
    <body name="countershaft">
      <!-- countershaft: hinge about the common axis; c_countershaft = 0.01 N m s/rad -->
      <joint name="countershaft" damping="0.01"/>
      <!-- countershaft_gears: axial inertia I_countershaft = 0.12 kg m^2; mass and transverse inertia of a solid disk of radius r_countershaft (they never move a hinge about z) -->
      <body name="countershaft_gears" pos="0 0 0">
        <inertial pos="0 0 0" mass="24" diaginertia="0.065 0.065 0.12"/>
        <geom name="countershaft_gears" size="0.1 0.0125"/>
      </body>
    </body>
    <body name="first_wheel">
      <!-- first_wheel: hinge about the common axis; no bearing damping -->
      <joint name="first_wheel" damping="0"/>
      <!-- first_gear: axial inertia I_first = 0.064 kg m^2; mass and transverse inertia of a solid disk of radius r_first (they never move a hinge about z) -->
      <body name="first_gear" pos="0 0 0">
        <inertial pos="0 0 0" mass="10.5785124" diaginertia="0.03466666667 0.03466666667 0.064"/>
        <geom name="first_gear" size="0.11 0.01375"/>
      </body>
    </body>
    <body name="second_wheel">
      <!-- second_wheel: hinge about the common axis; no bearing damping -->
      <joint name="second_wheel" damping="0"/>
      <!-- second_gear: axial inertia I_second = 0.023 kg m^2; mass and transverse inertia of a solid disk of radius r_second (they never move a hinge about z) -->
      <body name="second_gear" pos="0 0 0">
        <inertial pos="0 0 0" mass="6.292534455" diaginertia="0.01245833333 0.01245833333 0.023"/>
        <geom name="second_gear" size="0.0855 0.0106875"/>
      </body>
    </body>
    <body name="third_wheel">
      <!-- third_wheel: hinge about the common axis; no bearing damping -->
      <joint name="third_wheel" damping="0"/>
      <!-- third_gear: axial inertia I_third = 0.021 kg m^2; mass and transverse inertia of a solid disk of radius r_third (they never move a hinge about z) -->
      <body name="third_gear" pos="0 0 0">
        <inertial pos="0 0 0" mass="6.09667586" diaginertia="0.011375 0.011375 0.021"/>
        <geom name="third_gear" size="0.083 0.010375"/>
      </body>
    </body>
    <body name="fourth_wheel">
      <!-- fourth_wheel: hinge about the common axis; no bearing damping -->
      <joint name="fourth_wheel" damping="0"/>
      <!-- fourth_gear: axial inertia I_fourth = 0.0078 kg m^2; mass and transverse inertia of a solid disk of radius r_fourth (they never move a hinge about z) -->
      <body name="fourth_gear" pos="0 0 0">
        <inertial pos="0 0 0" mass="3.692307692" diaginertia="0.004225 0.004225 0.0078"/>
        <geom name="fourth_gear" size="0.065 0.008125"/>
      </body>
    </body>
    <body name="sixth_wheel">
      <!-- sixth_wheel: hinge about the common axis; no bearing damping -->
      <joint name="sixth_wheel" damping="0"/>
      <!-- sixth_gear: axial inertia I_sixth = 0.0037 kg m^2; mass and transverse inertia of a solid disk of radius r_sixth (they never move a hinge about z) -->
      <body name="sixth_gear" pos="0 0 0">
        <inertial pos="0 0 0" mass="2.537722908" diaginertia="0.002004166667 0.002004166667 0.0037"/>
        <geom name="sixth_gear" size="0.054 0.00675"/>
      </body>
    </body>
    <body name="mainshaft">
      <!-- mainshaft: hinge about the common axis; no bearing damping -->
      <joint name="mainshaft" damping="0"/>
      <!-- mainshaft_body: axial inertia I_mainshaft = 0.06 kg m^2; mass and transverse inertia of a solid disk of radius r_mainshaft (they never move a hinge about z) -->
      <body name="mainshaft_body" pos="0 0 0">
        <inertial pos="0 0 0" mass="33.33333333" diaginertia="0.0325 0.0325 0.06"/>
        <geom name="mainshaft_body" size="0.06 0.0075"/>
      </body>
    </body>
    <body name="pinion">
      <!-- pinion: hinge about the common axis; no bearing damping -->
      <joint name="pinion" damping="0"/>
      <!-- pinion_body: axial inertia I_pinion = 0.03 kg m^2; mass and transverse inertia of a solid disk of radius r_pinion (they never move a hinge about z) -->
      <body name="pinion_body" pos="0 0 0">
        <inertial pos="0 0 0" mass="24" diaginertia="0.01625 0.01625 0.03"/>
        <geom name="pinion_body" size="0.05 0.00625"/>
      </body>
    </body>
    <body name="axle">
      <!-- axle: hinge about the common axis; c_axle = 0.5 N m s/rad -->
      <joint name="axle" damping="0.5"/>
      <!-- crown_wheel: axial inertia I_crown = 0.3 kg m^2; mass and transverse inertia of a solid disk of radius r_crown (they never move a hinge about z) -->
      <body name="crown_wheel" pos="0 0 0">
        <inertial pos="0 0 0" mass="23.4375" diaginertia="0.1625 0.1625 0.3"/>
        <geom name="crown_wheel" size="0.16 0.02"/>
      </body>
    </body>
    <body name="wheels">
      <!-- wheels: hinge about the common axis; no bearing damping -->
      <joint name="wheels" damping="0"/>
      <!-- vehicle: the vehicle at the wheels, m r^2 + J_w = 14000 kg x (0.49 m)^2 + 80 kg m^2 = 3441.4 kg m^2 -->
      <body name="vehicle" pos="0 0 0">
        <inertial pos="0 0 0" mass="28666.389" diaginertia="1864.091667 1864.091667 3441.4"/>
        <geom name="vehicle" size="0.49 0.06125"/>
      </body>
    </body>
  </worldbody>

  <tendon>
    <!-- input_shaft-countershaft mesh (headset), an external pair on fixed axes (the sense of rotation reverses):
         z_input w_input_shaft + z_cs_headset w_countershaft = 0, so the coefficients are
         input_shaft: z_input = 29, countershaft: z_cs_headset = 44 -->
    <fixed name="headset">
      <joint joint="input_shaft" coef="29"/>
      <joint joint="countershaft" coef="44"/>
    </fixed>
    <!-- countershaft-first_wheel mesh (first_pair), an external pair on fixed axes (the sense of rotation reverses):
         z_cs_first w_countershaft + z_first w_first_wheel = 0, so the coefficients are
         countershaft: z_cs_first = 12, first_wheel: z_first = 49 -->
    <fixed name="first_pair">
      <joint joint="countershaft" coef="12"/>
      <joint joint="first_wheel" coef="49"/>
    </fixed>
    <!-- countershaft-second_wheel mesh (second_pair), an external pair on fixed axes (the sense of rotation reverses):
         z_cs_second w_countershaft + z_second w_second_wheel = 0, so the coefficients are
         countershaft: z_cs_second = 17, second_wheel: z_second = 38 -->
    <fixed name="second_pair">
      <joint joint="countershaft" coef="17"/>
      <joint joint="second_wheel" coef="38"/>
    </fixed>
    <!-- countershaft-third_wheel mesh (third_pair), an external pair on fixed axes (the sense of rotation reverses):
         z_cs_third w_countershaft + z_third w_third_wheel = 0, so the coefficients are
         countershaft: z_cs_third = 27, third_wheel: z_third = 37 -->
    <fixed name="third_pair">
      <joint joint="countershaft" coef="27"/>
      <joint joint="third_wheel" coef="37"/>
    </fixed>
    <!-- countershaft-fourth_wheel mesh (fourth_pair), an external pair on fixed axes (the sense of rotation reverses):
         z_cs_fourth w_countershaft + z_fourth w_fourth_wheel = 0, so the coefficients are
         countershaft: z_cs_fourth = 33, fourth_wheel: z_fourth = 29 -->
    <fixed name="fourth_pair">
      <joint joint="countershaft" coef="33"/>
      <joint joint="fourth_wheel" coef="29"/>
    </fixed>
    <!-- countershaft-sixth_wheel mesh (sixth_pair), an external pair on fixed axes (the sense of rotation reverses):
         z_cs_sixth w_countershaft + z_sixth w_sixth_wheel = 0, so the coefficients are
         countershaft: z_cs_sixth = 47, sixth_wheel: z_sixth = 24 -->
    <fixed name="sixth_pair">
      <joint joint="countershaft" coef="47"/>
      <joint joint="sixth_wheel" coef="24"/>
    </fixed>
    <!-- final_drive: a fixed ratio i_final between pinion and axle:
         w_pinion - i_final w_axle = 0, so the coefficients are
         pinion: 1 = 1, axle: -i_final = -4.1 -->
    <fixed name="final_drive">
      <joint joint="pinion" coef="1"/>
      <joint joint="axle" coef="-4.1"/>
    </fixed>
    <!-- Slip coordinate of clutch K (clutch): q_engine - q_input_shaft. Its lock holds it; while the clutch
         slips, the actuator clutch_K applies the slipping torque along it. -->
    <fixed name="slip_K">
      <joint joint="engine" coef="1"/>
      <joint joint="input_shaft" coef="-1"/>
    </fixed>
    <!-- Slip coordinate of clutch S1 (clutch): q_first_wheel - q_mainshaft. Its lock holds it; while the clutch
         slips, the actuator clutch_S1 applies the slipping torque along it. -->
    <fixed name="slip_S1">
      <joint joint="first_wheel" coef="1"/>
      <joint joint="mainshaft" coef="-1"/>
    </fixed>
    <!-- Slip coordinate of clutch S2 (clutch): q_second_wheel - q_mainshaft. Its lock holds it; while the clutch
         slips, the actuator clutch_S2 applies the slipping torque along it. -->
    <fixed name="slip_S2">
      <joint joint="second_wheel" coef="1"/>
      <joint joint="mainshaft" coef="-1"/>
    </fixed>
    <!-- Slip coordinate of clutch S3 (clutch): q_third_wheel - q_mainshaft. Its lock holds it; while the clutch
         slips, the actuator clutch_S3 applies the slipping torque along it. -->
    <fixed name="slip_S3">
      <joint joint="third_wheel" coef="1"/>
      <joint joint="mainshaft" coef="-1"/>
    </fixed>
    <!-- Slip coordinate of clutch S4 (clutch): q_fourth_wheel - q_mainshaft. Its lock holds it; while the clutch
         slips, the actuator clutch_S4 applies the slipping torque along it. -->
    <fixed name="slip_S4">
      <joint joint="fourth_wheel" coef="1"/>
      <joint joint="mainshaft" coef="-1"/>
    </fixed>
    <!-- Slip coordinate of clutch S5 (clutch): q_input_shaft - q_mainshaft. Its lock holds it; while the clutch
         slips, the actuator clutch_S5 applies the slipping torque along it. -->
    <fixed name="slip_S5">
      <joint joint="input_shaft" coef="1"/>
      <joint joint="mainshaft" coef="-1"/>
    </fixed>
    <!-- Slip coordinate of clutch S6 (clutch): q_sixth_wheel - q_mainshaft. Its lock holds it; while the clutch
         slips, the actuator clutch_S6 applies the slipping torque along it. -->
    <fixed name="slip_S6">
      <joint joint="sixth_wheel" coef="1"/>
      <joint joint="mainshaft" coef="-1"/>
    </fixed>
    <!-- Shaft propshaft: a torsional spring and damper, twist q_mainshaft - q_pinion; k_prop = 114000 N m/rad, c_prop = 15 N m s/rad.
         The torque from mainshaft to pinion is k (q_mainshaft - q_pinion) + c (w_mainshaft - w_pinion). -->
    <fixed name="torsion_propshaft" stiffness="114000" damping="15" springlength="0 0">
      <joint joint="mainshaft" coef="1"/>
      <joint joint="pinion" coef="-1"/>
    </fixed>
    <!-- Shaft halfshafts: a torsional spring and damper, twist q_axle - q_wheels; k_half = 92000 N m/rad, c_half = 1400 N m s/rad.
         The torque from axle to wheels is k (q_axle - q_wheels) + c (w_axle - w_wheels). -->
    <fixed name="torsion_halfshafts" stiffness="92000" damping="1400" springlength="0 0">
      <joint joint="axle" coef="1"/>
      <joint joint="wheels" coef="-1"/>
    </fixed>
    <!-- drive_motor: the drive joint engine itself, the path of the drive's actuators alone. Its
         actuatorfrcrange clamps their sum to the motor's torque limit, -200 to 600 N m; a clutch
         acting on the same joint through its slip tendon is outside that clamp, so its torque and its
         reaction stay equal and opposite. -->
    <fixed name="drive_motor" actuatorfrclimited="true" actuatorfrcrange="-200 600">
      <joint joint="engine" coef="1"/>
    </fixed>
  </tendon>

  <equality>
    <tendon name="mesh_headset" class="mesh" tendon1="headset"/>
    <tendon name="mesh_first_pair" class="mesh" tendon1="first_pair"/>
    <tendon name="mesh_second_pair" class="mesh" tendon1="second_pair"/>
    <tendon name="mesh_third_pair" class="mesh" tendon1="third_pair"/>
    <tendon name="mesh_fourth_pair" class="mesh" tendon1="fourth_pair"/>
    <tendon name="mesh_sixth_pair" class="mesh" tendon1="sixth_pair"/>
    <tendon name="mesh_final_drive" class="mesh" tendon1="final_drive"/>
    <!-- Lock of clutch K: holds slip_K at its reference. The twin re-references it to the
         current slip angle whenever it closes (polycoef[0]); a re-enabled equality would otherwise
         pull back to the angle it had at load time. -->
    <tendon name="K" class="lock" tendon1="slip_K" active="true"/>
    <!-- Lock of clutch S1: holds slip_S1 at its reference. The twin re-references it to the
         current slip angle whenever it closes (polycoef[0]); a re-enabled equality would otherwise
         pull back to the angle it had at load time. -->
    <tendon name="S1" class="lock" tendon1="slip_S1" active="true"/>
    <!-- Lock of clutch S2: holds slip_S2 at its reference. The twin re-references it to the
         current slip angle whenever it closes (polycoef[0]); a re-enabled equality would otherwise
         pull back to the angle it had at load time. -->
    <tendon name="S2" class="lock" tendon1="slip_S2" active="false"/>
    <!-- Lock of clutch S3: holds slip_S3 at its reference. The twin re-references it to the
         current slip angle whenever it closes (polycoef[0]); a re-enabled equality would otherwise
         pull back to the angle it had at load time. -->
    <tendon name="S3" class="lock" tendon1="slip_S3" active="false"/>
    <!-- Lock of clutch S4: holds slip_S4 at its reference. The twin re-references it to the
         current slip angle whenever it closes (polycoef[0]); a re-enabled equality would otherwise
         pull back to the angle it had at load time. -->
    <tendon name="S4" class="lock" tendon1="slip_S4" active="false"/>
    <!-- Lock of clutch S5: holds slip_S5 at its reference. The twin re-references it to the
         current slip angle whenever it closes (polycoef[0]); a re-enabled equality would otherwise
         pull back to the angle it had at load time. -->
    <tendon name="S5" class="lock" tendon1="slip_S5" active="false"/>
    <!-- Lock of clutch S6: holds slip_S6 at its reference. The twin re-references it to the
         current slip angle whenever it closes (polycoef[0]); a re-enabled equality would otherwise
         pull back to the angle it had at load time. -->
    <tendon name="S6" class="lock" tendon1="slip_S6" active="false"/>
  </equality>

  <actuator>
    <!-- Drive motor on engine: a PI speed controller built from two actuators, both with the set
         speed (rad/s) as control. motor_p: kv (w_set - w); motor_i integrates w_set into its activation
         (a reference angle) and pushes kp (reference - angle) = Ki * integral of the speed error.
         They act on the tendon drive_motor, whose actuatorfrcrange clamps their sum to the motor's torque limit. -->
    <velocity name="motor_p" tendon="drive_motor" kv="20"/>
    <intvelocity name="motor_i" tendon="drive_motor" kp="100" actrange="-1e9 1e9"/>
    <!-- Open-loop drive torque (N m), used instead of the PI when a run replays a recorded torque. -->
    <motor name="drive_torque" tendon="drive_motor"/>
    <!-- Load motor on wheels: its control is the torque it applies (N m; negative brakes), less
         0 N m s/rad times the output speed. -->
    <general name="load" joint="wheels" gainprm="1" biastype="affine" biasprm="0 0 -0"/>
    <!-- Road load of the vehicle on wheels (N m; negative brakes): the run sets it at every step from
         the wheel speed, -r (m g (c_rr cos(theta) tanh(v / 0.1 m/s) + sin(theta)) + rho CdA v |v| / 2). -->
    <motor name="road_load" joint="wheels"/>
    <!-- Slipping torque of clutch K on its slip coordinate (N m): the twin sets it to
         -tau_clutch sign(slip speed) while the clutch engages by friction, else 0. -->
    <motor name="clutch_K" tendon="slip_K"/>
    <!-- Slipping torque of clutch S1 on its slip coordinate (N m): the twin sets it to
         -tau_sync sign(slip speed) while the clutch engages by friction, else 0. -->
    <motor name="clutch_S1" tendon="slip_S1"/>
    <!-- Slipping torque of clutch S2 on its slip coordinate (N m): the twin sets it to
         -tau_sync sign(slip speed) while the clutch engages by friction, else 0. -->
    <motor name="clutch_S2" tendon="slip_S2"/>
    <!-- Slipping torque of clutch S3 on its slip coordinate (N m): the twin sets it to
         -tau_sync sign(slip speed) while the clutch engages by friction, else 0. -->
    <motor name="clutch_S3" tendon="slip_S3"/>
    <!-- Slipping torque of clutch S4 on its slip coordinate (N m): the twin sets it to
         -tau_sync sign(slip speed) while the clutch engages by friction, else 0. -->
    <motor name="clutch_S4" tendon="slip_S4"/>
    <!-- Slipping torque of clutch S5 on its slip coordinate (N m): the twin sets it to
         -tau_sync sign(slip speed) while the clutch engages by friction, else 0. -->
    <motor name="clutch_S5" tendon="slip_S5"/>
    <!-- Slipping torque of clutch S6 on its slip coordinate (N m): the twin sets it to
         -tau_sync sign(slip speed) while the clutch engages by friction, else 0. -->
    <motor name="clutch_S6" tendon="slip_S6"/>
  </actuator>
</mujoco>
