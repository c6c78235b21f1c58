<mujoco model="ravigneaux_aod">
  <!-- Ford AOD Ravigneaux gear train (ATRA TSB 89-30 tooth counts), four forward gears and reverse.
       Generated from layout.toml by `python -m twin model ravigneaux_aod --write`; do not edit by hand.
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
    <body name="input">
      <!-- input: hinge about the common axis; c_in = 0.001 N m s/rad -->
      <joint name="input" damping="0.001"/>
      <!-- input_shaft: axial inertia I_in = 0.06 kg m^2; mass and transverse inertia of a solid disk of radius r_in (they never move a hinge about z) -->
      <body name="input_shaft" pos="0 0 0">
        <inertial pos="0 0 0" mass="300" diaginertia="0.0325 0.0325 0.06"/>
        <geom name="input_shaft" size="0.02 0.0025"/>
      </body>
    </body>
    <body name="sun_fwd">
      <!-- sun_fwd: hinge about the common axis; no bearing damping -->
      <joint name="sun_fwd" damping="0"/>
      <!-- sun_fwd_gear: axial inertia I_sf = 0.0003 kg m^2; mass and transverse inertia of a solid disk of radius r_s1_rav (they never move a hinge about z) -->
      <body name="sun_fwd_gear" pos="0 0 0">
        <inertial pos="0 0 0" mass="0.6666666667" diaginertia="0.0001625 0.0001625 0.0003"/>
        <geom name="sun_fwd_gear" size="0.03 0.00375"/>
      </body>
    </body>
    <body name="sun_rev">
      <!-- sun_rev: hinge about the common axis; no bearing damping -->
      <joint name="sun_rev" damping="0"/>
      <!-- sun_rev_gear: axial inertia I_sr = 0.002 kg m^2; mass and transverse inertia of a solid disk of radius r_s2_rav (they never move a hinge about z) -->
      <body name="sun_rev_gear" pos="0 0 0">
        <inertial pos="0 0 0" mass="3.086419753" diaginertia="0.001083333333 0.001083333333 0.002"/>
        <geom name="sun_rev_gear" size="0.036 0.0045"/>
      </body>
    </body>
    <body name="carrier">
      <!-- carrier: hinge about the common axis; no bearing damping -->
      <joint name="carrier" damping="0"/>
      <!-- carrier_frame: axial inertia I_c = 0.01 kg m^2; mass and transverse inertia of a solid disk of radius r_c (they never move a hinge about z) -->
      <body name="carrier_frame" pos="0 0 0">
        <inertial pos="0 0 0" mass="8" diaginertia="0.005416666667 0.005416666667 0.01"/>
        <geom name="carrier_frame" size="0.05 0.00625"/>
      </body>
      <!-- rav pinion_s: 3 planets at the centre radius r_s1_rav + r_ps_rav = 0.048 m, evenly spaced from 0.7121717871 rad;
           spin inertia I_ps = 3.883e-05 kg m^2, mass m_ps = 0.2397 kg (orbit inertia from MuJoCo) -->
      <body name="pinion_s_1" pos="0.03633333333 0.03136700319 0">
        <joint name="pinion_s_1"/>
        <inertial pos="0 0 0" mass="0.2397" diaginertia="2.103291667e-05 2.103291667e-05 3.883e-05"/>
        <geom name="pinion_s_1" size="0.018 0.00225"/>
      </body>
      <body name="pinion_s_2" pos="-0.04533128827 0.01578208808 0">
        <joint name="pinion_s_2"/>
        <inertial pos="0 0 0" mass="0.2397" diaginertia="2.103291667e-05 2.103291667e-05 3.883e-05"/>
        <geom name="pinion_s_2" size="0.018 0.00225"/>
      </body>
      <body name="pinion_s_3" pos="0.008997954933 -0.04714909126 0">
        <joint name="pinion_s_3"/>
        <inertial pos="0 0 0" mass="0.2397" diaginertia="2.103291667e-05 2.103291667e-05 3.883e-05"/>
        <geom name="pinion_s_3" size="0.018 0.00225"/>
      </body>
      <!-- rav pinion_l: 3 planets at the centre radius r_s2_rav + r_pl_rav = 0.054 m, evenly spaced;
           spin inertia I_pl = 7.767e-05 kg m^2, mass m_pl = 0.4794 kg (orbit inertia from MuJoCo) -->
      <body name="pinion_l_1" pos="0.054 0 0">
        <joint name="pinion_l_1"/>
        <inertial pos="0 0 0" mass="0.4794" diaginertia="4.207125e-05 4.207125e-05 7.767e-05"/>
        <geom name="pinion_l_1" size="0.018 0.00225"/>
      </body>
      <body name="pinion_l_2" pos="-0.027 0.0467653718 0">
        <joint name="pinion_l_2"/>
        <inertial pos="0 0 0" mass="0.4794" diaginertia="4.207125e-05 4.207125e-05 7.767e-05"/>
        <geom name="pinion_l_2" size="0.018 0.00225"/>
      </body>
      <body name="pinion_l_3" pos="-0.027 -0.0467653718 0">
        <joint name="pinion_l_3"/>
        <inertial pos="0 0 0" mass="0.4794" diaginertia="4.207125e-05 4.207125e-05 7.767e-05"/>
        <geom name="pinion_l_3" size="0.018 0.00225"/>
      </body>
    </body>
    <body name="ring">
      <!-- ring: hinge about the common axis; c_out = 0.002 N m s/rad -->
      <joint name="ring" damping="0.002"/>
      <!-- ring_gear: axial inertia I_r = 0.02 kg m^2; mass and transverse inertia of a solid disk of radius r_r_rav (they never move a hinge about z) -->
      <body name="ring_gear" pos="0 0 0">
        <inertial pos="0 0 0" mass="7.716049383" diaginertia="0.01083333333 0.01083333333 0.02"/>
        <geom name="ring_gear" size="0.072 0.009"/>
      </body>
    </body>
  </worldbody>

  <tendon>
    <!-- sun_fwd-pinion_s_1 mesh, an external pair relative to the carrier:
         r_s1_rav (w_sun_fwd - w_carrier) + r_ps_rav w_pinion_s_1 = 0, so the coefficients are
         sun_fwd: r_s1_rav = 0.03, carrier: -r_s1_rav = -0.03, pinion_s_1: r_ps_rav = 0.018 -->
    <fixed name="sun_small_pinion_s_1">
      <joint joint="sun_fwd" coef="0.03"/>
      <joint joint="carrier" coef="-0.03"/>
      <joint joint="pinion_s_1" coef="0.018"/>
    </fixed>
    <!-- pinion_s_1-pinion_l_1 mesh, an external pair of pinions on the carrier:
         r_ps_rav w_pinion_s_1 + r_pl_rav w_pinion_l_1 = 0, so the coefficients are
         pinion_s_1: r_ps_rav = 0.018, pinion_l_1: r_pl_rav = 0.018 -->
    <fixed name="pinion_pinion_s_1">
      <joint joint="pinion_s_1" coef="0.018"/>
      <joint joint="pinion_l_1" coef="0.018"/>
    </fixed>
    <!-- sun_rev-pinion_l_1 mesh, an external pair relative to the carrier:
         r_s2_rav (w_sun_rev - w_carrier) + r_pl_rav w_pinion_l_1 = 0, so the coefficients are
         sun_rev: r_s2_rav = 0.036, carrier: -r_s2_rav = -0.036, pinion_l_1: r_pl_rav = 0.018 -->
    <fixed name="sun_large_pinion_l_1">
      <joint joint="sun_rev" coef="0.036"/>
      <joint joint="carrier" coef="-0.036"/>
      <joint joint="pinion_l_1" coef="0.018"/>
    </fixed>
    <!-- ring-pinion_l_1 mesh, an internal pair relative to the carrier:
         r_r_rav (w_ring - w_carrier) - r_pl_rav w_pinion_l_1 = 0, so the coefficients are
         ring: r_r_rav = 0.072, carrier: -r_r_rav = -0.072, pinion_l_1: -r_pl_rav = -0.018 -->
    <fixed name="ring_pinion_l_1">
      <joint joint="ring" coef="0.072"/>
      <joint joint="carrier" coef="-0.072"/>
      <joint joint="pinion_l_1" coef="-0.018"/>
    </fixed>
    <!-- sun_fwd-pinion_s_2 mesh, an external pair relative to the carrier:
         r_s1_rav (w_sun_fwd - w_carrier) + r_ps_rav w_pinion_s_2 = 0, so the coefficients are
         sun_fwd: r_s1_rav = 0.03, carrier: -r_s1_rav = -0.03, pinion_s_2: r_ps_rav = 0.018 -->
    <fixed name="sun_small_pinion_s_2">
      <joint joint="sun_fwd" coef="0.03"/>
      <joint joint="carrier" coef="-0.03"/>
      <joint joint="pinion_s_2" coef="0.018"/>
    </fixed>
    <!-- pinion_s_2-pinion_l_2 mesh, an external pair of pinions on the carrier:
         r_ps_rav w_pinion_s_2 + r_pl_rav w_pinion_l_2 = 0, so the coefficients are
         pinion_s_2: r_ps_rav = 0.018, pinion_l_2: r_pl_rav = 0.018 -->
    <fixed name="pinion_pinion_s_2">
      <joint joint="pinion_s_2" coef="0.018"/>
      <joint joint="pinion_l_2" coef="0.018"/>
    </fixed>
    <!-- sun_rev-pinion_l_2 mesh, an external pair relative to the carrier:
         r_s2_rav (w_sun_rev - w_carrier) + r_pl_rav w_pinion_l_2 = 0, so the coefficients are
         sun_rev: r_s2_rav = 0.036, carrier: -r_s2_rav = -0.036, pinion_l_2: r_pl_rav = 0.018 -->
    <fixed name="sun_large_pinion_l_2">
      <joint joint="sun_rev" coef="0.036"/>
      <joint joint="carrier" coef="-0.036"/>
      <joint joint="pinion_l_2" coef="0.018"/>
    </fixed>
    <!-- ring-pinion_l_2 mesh, an internal pair relative to the carrier:
         r_r_rav (w_ring - w_carrier) - r_pl_rav w_pinion_l_2 = 0, so the coefficients are
         ring: r_r_rav = 0.072, carrier: -r_r_rav = -0.072, pinion_l_2: -r_pl_rav = -0.018 -->
    <fixed name="ring_pinion_l_2">
      <joint joint="ring" coef="0.072"/>
      <joint joint="carrier" coef="-0.072"/>
      <joint joint="pinion_l_2" coef="-0.018"/>
    </fixed>
    <!-- sun_fwd-pinion_s_3 mesh, an external pair relative to the carrier:
         r_s1_rav (w_sun_fwd - w_carrier) + r_ps_rav w_pinion_s_3 = 0, so the coefficients are
         sun_fwd: r_s1_rav = 0.03, carrier: -r_s1_rav = -0.03, pinion_s_3: r_ps_rav = 0.018 -->
    <fixed name="sun_small_pinion_s_3">
      <joint joint="sun_fwd" coef="0.03"/>
      <joint joint="carrier" coef="-0.03"/>
      <joint joint="pinion_s_3" coef="0.018"/>
    </fixed>
    <!-- pinion_s_3-pinion_l_3 mesh, an external pair of pinions on the carrier:
         r_ps_rav w_pinion_s_3 + r_pl_rav w_pinion_l_3 = 0, so the coefficients are
         pinion_s_3: r_ps_rav = 0.018, pinion_l_3: r_pl_rav = 0.018 -->
    <fixed name="pinion_pinion_s_3">
      <joint joint="pinion_s_3" coef="0.018"/>
      <joint joint="pinion_l_3" coef="0.018"/>
    </fixed>
    <!-- sun_rev-pinion_l_3 mesh, an external pair relative to the carrier:
         r_s2_rav (w_sun_rev - w_carrier) + r_pl_rav w_pinion_l_3 = 0, so the coefficients are
         sun_rev: r_s2_rav = 0.036, carrier: -r_s2_rav = -0.036, pinion_l_3: r_pl_rav = 0.018 -->
    <fixed name="sun_large_pinion_l_3">
      <joint joint="sun_rev" coef="0.036"/>
      <joint joint="carrier" coef="-0.036"/>
      <joint joint="pinion_l_3" coef="0.018"/>
    </fixed>
    <!-- ring-pinion_l_3 mesh, an internal pair relative to the carrier:
         r_r_rav (w_ring - w_carrier) - r_pl_rav w_pinion_l_3 = 0, so the coefficients are
         ring: r_r_rav = 0.072, carrier: -r_r_rav = -0.072, pinion_l_3: -r_pl_rav = -0.018 -->
    <fixed name="ring_pinion_l_3">
      <joint joint="ring" coef="0.072"/>
      <joint joint="carrier" coef="-0.072"/>
      <joint joint="pinion_l_3" coef="-0.018"/>
    </fixed>
    <!-- Slip coordinate of clutch C_fwd (clutch): q_sun_fwd - q_input. Its lock holds it; while the clutch
         slips, the actuator clutch_C_fwd applies the slipping torque along it. -->
    <fixed name="slip_C_fwd">
      <joint joint="sun_fwd" coef="1"/>
      <joint joint="input" coef="-1"/>
    </fixed>
    <!-- Slip coordinate of clutch C_rev (clutch): q_sun_rev - q_input. Its lock holds it; while the clutch
         slips, the actuator clutch_C_rev applies the slipping torque along it. -->
    <fixed name="slip_C_rev">
      <joint joint="sun_rev" coef="1"/>
      <joint joint="input" coef="-1"/>
    </fixed>
    <!-- Slip coordinate of clutch C_dir (clutch): q_carrier - q_input. Its lock holds it; while the clutch
         slips, the actuator clutch_C_dir applies the slipping torque along it. -->
    <fixed name="slip_C_dir">
      <joint joint="carrier" coef="1"/>
      <joint joint="input" coef="-1"/>
    </fixed>
    <!-- Slip coordinate of clutch B_int (brake): q_sun_rev. Its lock holds it; while the clutch
         slips, the actuator clutch_B_int applies the slipping torque along it. -->
    <fixed name="slip_B_int">
      <joint joint="sun_rev" coef="1"/>
    </fixed>
    <!-- Slip coordinate of clutch B_od (brake): q_sun_rev. Its lock holds it; while the clutch
         slips, the actuator clutch_B_od applies the slipping torque along it. -->
    <fixed name="slip_B_od">
      <joint joint="sun_rev" coef="1"/>
    </fixed>
    <!-- Slip coordinate of clutch OWC_low (brake): q_carrier. Its lock holds it; while the clutch
         slips, the actuator clutch_OWC_low applies the slipping torque along it. -->
    <fixed name="slip_OWC_low">
      <joint joint="carrier" coef="1"/>
    </fixed>
    <!-- Slip coordinate of clutch C_lr (brake): q_carrier. Its lock holds it; while the clutch
         slips, the actuator clutch_C_lr applies the slipping torque along it. -->
    <fixed name="slip_C_lr">
      <joint joint="carrier" coef="1"/>
    </fixed>
    <!-- drive_motor: the drive joint input itself, the path of the drive's actuators alone. Its
         actuatorfrcrange clamps their sum to the motor's torque limit, -200 to 200 N m; a clutch
         acting on the same joint through its slip tendon is outside that clamp, so its torque and its
         reaction stay equal and opposite. -->
    <fixed name="drive_motor" actuatorfrclimited="true" actuatorfrcrange="-200 200">
      <joint joint="input" coef="1"/>
    </fixed>
  </tendon>

  <equality>
    <tendon name="mesh_sun_small_pinion_s_1" class="mesh" tendon1="sun_small_pinion_s_1"/>
    <tendon name="mesh_pinion_pinion_s_1" class="mesh" tendon1="pinion_pinion_s_1"/>
    <tendon name="mesh_sun_large_pinion_l_1" class="mesh" tendon1="sun_large_pinion_l_1"/>
    <tendon name="mesh_ring_pinion_l_1" class="mesh" tendon1="ring_pinion_l_1"/>
    <tendon name="mesh_sun_small_pinion_s_2" class="mesh" tendon1="sun_small_pinion_s_2"/>
    <tendon name="mesh_pinion_pinion_s_2" class="mesh" tendon1="pinion_pinion_s_2"/>
    <tendon name="mesh_sun_large_pinion_l_2" class="mesh" tendon1="sun_large_pinion_l_2"/>
    <tendon name="mesh_ring_pinion_l_2" class="mesh" tendon1="ring_pinion_l_2"/>
    <tendon name="mesh_sun_small_pinion_s_3" class="mesh" tendon1="sun_small_pinion_s_3"/>
    <tendon name="mesh_pinion_pinion_s_3" class="mesh" tendon1="pinion_pinion_s_3"/>
    <tendon name="mesh_sun_large_pinion_l_3" class="mesh" tendon1="sun_large_pinion_l_3"/>
    <tendon name="mesh_ring_pinion_l_3" class="mesh" tendon1="ring_pinion_l_3"/>
    <!-- Lock of clutch C_fwd: holds slip_C_fwd at its reference. The twin re-references it to the
         current slip angle whenever it closes (polycoef[0]); a re-enabled equality would otherwise
         pull back to the angle it had at load time. -->
    <tendon name="C_fwd" class="lock" tendon1="slip_C_fwd" active="true"/>
    <!-- Lock of clutch C_rev: holds slip_C_rev at its reference. The twin re-references it to the
         current slip angle whenever it closes (polycoef[0]); a re-enabled equality would otherwise
         pull back to the angle it had at load time. -->
    <tendon name="C_rev" class="lock" tendon1="slip_C_rev" active="false"/>
    <!-- Lock of clutch C_dir: holds slip_C_dir at its reference. The twin re-references it to the
         current slip angle whenever it closes (polycoef[0]); a re-enabled equality would otherwise
         pull back to the angle it had at load time. -->
    <tendon name="C_dir" class="lock" tendon1="slip_C_dir" active="false"/>
    <!-- Lock of clutch B_int: holds slip_B_int at its reference. The twin re-references it to the
         current slip angle whenever it closes (polycoef[0]); a re-enabled equality would otherwise
         pull back to the angle it had at load time. -->
    <tendon name="B_int" class="lock" tendon1="slip_B_int" active="false"/>
    <!-- Lock of clutch B_od: holds slip_B_od at its reference. The twin re-references it to the
         current slip angle whenever it closes (polycoef[0]); a re-enabled equality would otherwise
         pull back to the angle it had at load time. -->
    <tendon name="B_od" class="lock" tendon1="slip_B_od" active="false"/>
    <!-- Lock of clutch OWC_low: holds slip_OWC_low at its reference. The twin re-references it to the
         current slip angle whenever it closes (polycoef[0]); a re-enabled equality would otherwise
         pull back to the angle it had at load time. -->
    <tendon name="OWC_low" class="lock" tendon1="slip_OWC_low" active="true"/>
    <!-- Lock of clutch C_lr: holds slip_C_lr at its reference. The twin re-references it to the
         current slip angle whenever it closes (polycoef[0]); a re-enabled equality would otherwise
         pull back to the angle it had at load time. -->
    <tendon name="C_lr" class="lock" tendon1="slip_C_lr" active="false"/>
  </equality>

  <actuator>
    <!-- Drive motor on input: a PI speed controller built from two actuators, both with the set
         speed (rad/s) as control. motor_p: kv (w_set - w); motor_i integrates w_set into its activation
         (a reference angle) and pushes kp (reference - angle) = Ki * integral of the speed error.
         They act on the tendon drive_motor, whose actuatorfrcrange clamps their sum to the motor's torque limit. -->
    <velocity name="motor_p" tendon="drive_motor" kv="1.5"/>
    <intvelocity name="motor_i" tendon="drive_motor" kp="10" actrange="-1e9 1e9"/>
    <!-- Open-loop drive torque (N m), used instead of the PI when a run replays a recorded torque. -->
    <motor name="drive_torque" tendon="drive_motor"/>
    <!-- Load motor on ring: its control is the torque it applies (N m; negative brakes), less
         0 N m s/rad times the output speed. -->
    <general name="load" joint="ring" gainprm="1" biastype="affine" biasprm="0 0 -0"/>
    <!-- Slipping torque of clutch C_fwd on its slip coordinate (N m): the twin sets it to
         -tau_fwd sign(slip speed) while the clutch engages by friction, else 0. -->
    <motor name="clutch_C_fwd" tendon="slip_C_fwd"/>
    <!-- Slipping torque of clutch C_rev on its slip coordinate (N m): the twin sets it to
         -tau_rev sign(slip speed) while the clutch engages by friction, else 0. -->
    <motor name="clutch_C_rev" tendon="slip_C_rev"/>
    <!-- Slipping torque of clutch C_dir on its slip coordinate (N m): the twin sets it to
         -tau_dir sign(slip speed) while the clutch engages by friction, else 0. -->
    <motor name="clutch_C_dir" tendon="slip_C_dir"/>
    <!-- Slipping torque of clutch B_int on its slip coordinate (N m): the twin sets it to
         -tau_int sign(slip speed) while the clutch engages by friction, else 0. -->
    <motor name="clutch_B_int" tendon="slip_B_int"/>
    <!-- Slipping torque of clutch B_od on its slip coordinate (N m): the twin sets it to
         -tau_od sign(slip speed) while the clutch engages by friction, else 0. -->
    <motor name="clutch_B_od" tendon="slip_B_od"/>
    <!-- Slipping torque of clutch OWC_low on its slip coordinate (N m): the twin sets it to
         -tau_owc sign(slip speed) while the clutch engages by friction, else 0. -->
    <motor name="clutch_OWC_low" tendon="slip_OWC_low"/>
    <!-- Slipping torque of clutch C_lr on its slip coordinate (N m): the twin sets it to
         -tau_lr sign(slip speed) while the clutch engages by friction, else 0. -->
    <motor name="clutch_C_lr" tendon="slip_C_lr"/>
  </actuator>
</mujoco>
