<mujoco model="modular">
  <!-- Modular transmission, paper Figs. 2-4: two underdrive and two overdrive simple planetary sets on a common carrier.
       Generated from layout.toml by `python -m twin model modular --write`; do not edit by hand.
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
    <body name="sun_u">
      <!-- sun_u: hinge about the common axis; c_s = 0.0001 N m s/rad -->
      <joint name="sun_u" damping="0.0001"/>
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
      <!-- pgs3: 3 planets at the centre radius r_s3 + r_p3 = 0.045 m, evenly spaced;
           spin inertia I_p3 = 1.4982e-05 kg m^2, mass m_p3 = 0.13317 kg (orbit inertia from MuJoCo) -->
      <body name="planet3_1" pos="0.045 0 0.1">
        <joint name="planet3_1"/>
        <inertial pos="0 0 0" mass="0.13317" diaginertia="8.11525e-06 8.11525e-06 1.4982e-05"/>
        <geom name="planet3_1" size="0.015 0.001875"/>
      </body>
      <body name="planet3_2" pos="-0.0225 0.03897114317 0.1">
        <joint name="planet3_2"/>
        <inertial pos="0 0 0" mass="0.13317" diaginertia="8.11525e-06 8.11525e-06 1.4982e-05"/>
        <geom name="planet3_2" size="0.015 0.001875"/>
      </body>
      <body name="planet3_3" pos="-0.0225 -0.03897114317 0.1">
        <joint name="planet3_3"/>
        <inertial pos="0 0 0" mass="0.13317" diaginertia="8.11525e-06 8.11525e-06 1.4982e-05"/>
        <geom name="planet3_3" size="0.015 0.001875"/>
      </body>
      <!-- pgs4: 3 planets at the centre radius r_s4 + r_p4 = 0.05 m, evenly spaced;
           spin inertia I_p4 = 2.9594e-06 kg m^2, mass m_p4 = 0.059188 kg (orbit inertia from MuJoCo) -->
      <body name="planet4_1" pos="0.05 0 0.15">
        <joint name="planet4_1"/>
        <inertial pos="0 0 0" mass="0.059188" diaginertia="1.603008333e-06 1.603008333e-06 2.9594e-06"/>
        <geom name="planet4_1" size="0.01 0.00125"/>
      </body>
      <body name="planet4_2" pos="-0.025 0.04330127019 0.15">
        <joint name="planet4_2"/>
        <inertial pos="0 0 0" mass="0.059188" diaginertia="1.603008333e-06 1.603008333e-06 2.9594e-06"/>
        <geom name="planet4_2" size="0.01 0.00125"/>
      </body>
      <body name="planet4_3" pos="-0.025 -0.04330127019 0.15">
        <joint name="planet4_3"/>
        <inertial pos="0 0 0" mass="0.059188" diaginertia="1.603008333e-06 1.603008333e-06 2.9594e-06"/>
        <geom name="planet4_3" size="0.01 0.00125"/>
      </body>
    </body>
    <body name="sun_o">
      <!-- sun_o: hinge about the common axis; c_o = 0.0001 N m s/rad -->
      <joint name="sun_o" damping="0.0001"/>
      <!-- sun3: axial inertia I_s3 = 0.00023971 kg m^2; mass and transverse inertia of a solid disk of radius r_s3 (they never move a hinge about z) -->
      <body name="sun3" pos="0 0 0">
        <inertial pos="0 0 0" mass="0.5326888889" diaginertia="0.0001298429167 0.0001298429167 0.00023971"/>
        <geom name="sun3" size="0.03 0.00375"/>
      </body>
      <!-- sun4: axial inertia I_s4 = 0.0007576 kg m^2; mass and transverse inertia of a solid disk of radius r_s4 (they never move a hinge about z) -->
      <body name="sun4" pos="0 0 0.05">
        <inertial pos="0 0 0" mass="0.947" diaginertia="0.0004103666667 0.0004103666667 0.0007576"/>
        <geom name="sun4" size="0.04 0.005"/>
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
    <body name="ring3">
      <!-- ring3: hinge about the common axis; no bearing damping -->
      <joint name="ring3" damping="0"/>
      <!-- ring3_gear: axial inertia I_r3 = 0.0083661 kg m^2; mass and transverse inertia of a solid disk of radius r_r3 (they never move a hinge about z) -->
      <body name="ring3_gear" pos="0 0 0.1">
        <inertial pos="0 0 0" mass="4.647833333" diaginertia="0.0045316375 0.0045316375 0.0083661"/>
        <geom name="ring3_gear" size="0.06 0.0075"/>
      </body>
    </body>
    <body name="ring4">
      <!-- ring4: hinge about the common axis; no bearing damping -->
      <joint name="ring4" damping="0"/>
      <!-- ring4_gear: axial inertia I_r4 = 0.0083661 kg m^2; mass and transverse inertia of a solid disk of radius r_r4 (they never move a hinge about z) -->
      <body name="ring4_gear" pos="0 0 0.15">
        <inertial pos="0 0 0" mass="4.647833333" diaginertia="0.0045316375 0.0045316375 0.0083661"/>
        <geom name="ring4_gear" size="0.06 0.0075"/>
      </body>
    </body>
  </worldbody>

  <tendon>
    <!-- sun_u-planet1_1 mesh, an external pair relative to the carrier:
         r_s1 (w_sun_u - w_carrier) + r_p1 w_planet1_1 = 0, so the coefficients are
         sun_u: r_s1 = 0.0239, carrier: -r_s1 = -0.0239, planet1_1: r_p1 = 0.0239 -->
    <fixed name="sun_planet1_1">
      <joint joint="sun_u" coef="0.0239"/>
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
    <!-- sun_u-planet1_2 mesh, an external pair relative to the carrier:
         r_s1 (w_sun_u - w_carrier) + r_p1 w_planet1_2 = 0, so the coefficients are
         sun_u: r_s1 = 0.0239, carrier: -r_s1 = -0.0239, planet1_2: r_p1 = 0.0239 -->
    <fixed name="sun_planet1_2">
      <joint joint="sun_u" coef="0.0239"/>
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
    <!-- sun_u-planet1_3 mesh, an external pair relative to the carrier:
         r_s1 (w_sun_u - w_carrier) + r_p1 w_planet1_3 = 0, so the coefficients are
         sun_u: r_s1 = 0.0239, carrier: -r_s1 = -0.0239, planet1_3: r_p1 = 0.0239 -->
    <fixed name="sun_planet1_3">
      <joint joint="sun_u" coef="0.0239"/>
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
    <!-- sun_u-planet2_1 mesh, an external pair relative to the carrier:
         r_s2 (w_sun_u - w_carrier) + r_p2 w_planet2_1 = 0, so the coefficients are
         sun_u: r_s2 = 0.0358, carrier: -r_s2 = -0.0358, planet2_1: r_p2 = 0.0119 -->
    <fixed name="sun_planet2_1">
      <joint joint="sun_u" coef="0.0358"/>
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
    <!-- sun_u-planet2_2 mesh, an external pair relative to the carrier:
         r_s2 (w_sun_u - w_carrier) + r_p2 w_planet2_2 = 0, so the coefficients are
         sun_u: r_s2 = 0.0358, carrier: -r_s2 = -0.0358, planet2_2: r_p2 = 0.0119 -->
    <fixed name="sun_planet2_2">
      <joint joint="sun_u" coef="0.0358"/>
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
    <!-- sun_u-planet2_3 mesh, an external pair relative to the carrier:
         r_s2 (w_sun_u - w_carrier) + r_p2 w_planet2_3 = 0, so the coefficients are
         sun_u: r_s2 = 0.0358, carrier: -r_s2 = -0.0358, planet2_3: r_p2 = 0.0119 -->
    <fixed name="sun_planet2_3">
      <joint joint="sun_u" coef="0.0358"/>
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
    <!-- sun_o-planet3_1 mesh, an external pair relative to the carrier:
         r_s3 (w_sun_o - w_carrier) + r_p3 w_planet3_1 = 0, so the coefficients are
         sun_o: r_s3 = 0.03, carrier: -r_s3 = -0.03, planet3_1: r_p3 = 0.015 -->
    <fixed name="sun_planet3_1">
      <joint joint="sun_o" coef="0.03"/>
      <joint joint="carrier" coef="-0.03"/>
      <joint joint="planet3_1" coef="0.015"/>
    </fixed>
    <!-- ring3-planet3_1 mesh, an internal pair relative to the carrier:
         r_r3 (w_ring3 - w_carrier) - r_p3 w_planet3_1 = 0, so the coefficients are
         ring3: r_r3 = 0.06, carrier: -r_r3 = -0.06, planet3_1: -r_p3 = -0.015 -->
    <fixed name="ring_planet3_1">
      <joint joint="ring3" coef="0.06"/>
      <joint joint="carrier" coef="-0.06"/>
      <joint joint="planet3_1" coef="-0.015"/>
    </fixed>
    <!-- sun_o-planet3_2 mesh, an external pair relative to the carrier:
         r_s3 (w_sun_o - w_carrier) + r_p3 w_planet3_2 = 0, so the coefficients are
         sun_o: r_s3 = 0.03, carrier: -r_s3 = -0.03, planet3_2: r_p3 = 0.015 -->
    <fixed name="sun_planet3_2">
      <joint joint="sun_o" coef="0.03"/>
      <joint joint="carrier" coef="-0.03"/>
      <joint joint="planet3_2" coef="0.015"/>
    </fixed>
    <!-- ring3-planet3_2 mesh, an internal pair relative to the carrier:
         r_r3 (w_ring3 - w_carrier) - r_p3 w_planet3_2 = 0, so the coefficients are
         ring3: r_r3 = 0.06, carrier: -r_r3 = -0.06, planet3_2: -r_p3 = -0.015 -->
    <fixed name="ring_planet3_2">
      <joint joint="ring3" coef="0.06"/>
      <joint joint="carrier" coef="-0.06"/>
      <joint joint="planet3_2" coef="-0.015"/>
    </fixed>
    <!-- sun_o-planet3_3 mesh, an external pair relative to the carrier:
         r_s3 (w_sun_o - w_carrier) + r_p3 w_planet3_3 = 0, so the coefficients are
         sun_o: r_s3 = 0.03, carrier: -r_s3 = -0.03, planet3_3: r_p3 = 0.015 -->
    <fixed name="sun_planet3_3">
      <joint joint="sun_o" coef="0.03"/>
      <joint joint="carrier" coef="-0.03"/>
      <joint joint="planet3_3" coef="0.015"/>
    </fixed>
    <!-- ring3-planet3_3 mesh, an internal pair relative to the carrier:
         r_r3 (w_ring3 - w_carrier) - r_p3 w_planet3_3 = 0, so the coefficients are
         ring3: r_r3 = 0.06, carrier: -r_r3 = -0.06, planet3_3: -r_p3 = -0.015 -->
    <fixed name="ring_planet3_3">
      <joint joint="ring3" coef="0.06"/>
      <joint joint="carrier" coef="-0.06"/>
      <joint joint="planet3_3" coef="-0.015"/>
    </fixed>
    <!-- sun_o-planet4_1 mesh, an external pair relative to the carrier:
         r_s4 (w_sun_o - w_carrier) + r_p4 w_planet4_1 = 0, so the coefficients are
         sun_o: r_s4 = 0.04, carrier: -r_s4 = -0.04, planet4_1: r_p4 = 0.01 -->
    <fixed name="sun_planet4_1">
      <joint joint="sun_o" coef="0.04"/>
      <joint joint="carrier" coef="-0.04"/>
      <joint joint="planet4_1" coef="0.01"/>
    </fixed>
    <!-- ring4-planet4_1 mesh, an internal pair relative to the carrier:
         r_r4 (w_ring4 - w_carrier) - r_p4 w_planet4_1 = 0, so the coefficients are
         ring4: r_r4 = 0.06, carrier: -r_r4 = -0.06, planet4_1: -r_p4 = -0.01 -->
    <fixed name="ring_planet4_1">
      <joint joint="ring4" coef="0.06"/>
      <joint joint="carrier" coef="-0.06"/>
      <joint joint="planet4_1" coef="-0.01"/>
    </fixed>
    <!-- sun_o-planet4_2 mesh, an external pair relative to the carrier:
         r_s4 (w_sun_o - w_carrier) + r_p4 w_planet4_2 = 0, so the coefficients are
         sun_o: r_s4 = 0.04, carrier: -r_s4 = -0.04, planet4_2: r_p4 = 0.01 -->
    <fixed name="sun_planet4_2">
      <joint joint="sun_o" coef="0.04"/>
      <joint joint="carrier" coef="-0.04"/>
      <joint joint="planet4_2" coef="0.01"/>
    </fixed>
    <!-- ring4-planet4_2 mesh, an internal pair relative to the carrier:
         r_r4 (w_ring4 - w_carrier) - r_p4 w_planet4_2 = 0, so the coefficients are
         ring4: r_r4 = 0.06, carrier: -r_r4 = -0.06, planet4_2: -r_p4 = -0.01 -->
    <fixed name="ring_planet4_2">
      <joint joint="ring4" coef="0.06"/>
      <joint joint="carrier" coef="-0.06"/>
      <joint joint="planet4_2" coef="-0.01"/>
    </fixed>
    <!-- sun_o-planet4_3 mesh, an external pair relative to the carrier:
         r_s4 (w_sun_o - w_carrier) + r_p4 w_planet4_3 = 0, so the coefficients are
         sun_o: r_s4 = 0.04, carrier: -r_s4 = -0.04, planet4_3: r_p4 = 0.01 -->
    <fixed name="sun_planet4_3">
      <joint joint="sun_o" coef="0.04"/>
      <joint joint="carrier" coef="-0.04"/>
      <joint joint="planet4_3" coef="0.01"/>
    </fixed>
    <!-- ring4-planet4_3 mesh, an internal pair relative to the carrier:
         r_r4 (w_ring4 - w_carrier) - r_p4 w_planet4_3 = 0, so the coefficients are
         ring4: r_r4 = 0.06, carrier: -r_r4 = -0.06, planet4_3: -r_p4 = -0.01 -->
    <fixed name="ring_planet4_3">
      <joint joint="ring4" coef="0.06"/>
      <joint joint="carrier" coef="-0.06"/>
      <joint joint="planet4_3" coef="-0.01"/>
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
    <!-- Slip coordinate of clutch C_ro1 (brake): q_ring3. Its lock holds it; while the clutch
         slips, the actuator clutch_C_ro1 applies the slipping torque along it. -->
    <fixed name="slip_C_ro1">
      <joint joint="ring3" coef="1"/>
    </fixed>
    <!-- Slip coordinate of clutch C_ro2 (brake): q_ring4. Its lock holds it; while the clutch
         slips, the actuator clutch_C_ro2 applies the slipping torque along it. -->
    <fixed name="slip_C_ro2">
      <joint joint="ring4" coef="1"/>
    </fixed>
    <!-- Slip coordinate of clutch C_u (clutch): q_carrier - q_sun_u. Its lock holds it; while the clutch
         slips, the actuator clutch_C_u applies the slipping torque along it. -->
    <fixed name="slip_C_u">
      <joint joint="carrier" coef="1"/>
      <joint joint="sun_u" coef="-1"/>
    </fixed>
    <!-- Slip coordinate of clutch C_o (clutch): q_carrier - q_sun_o. Its lock holds it; while the clutch
         slips, the actuator clutch_C_o applies the slipping torque along it. -->
    <fixed name="slip_C_o">
      <joint joint="carrier" coef="1"/>
      <joint joint="sun_o" coef="-1"/>
    </fixed>
    <!-- drive_motor: the drive joint sun_u itself, the path of the drive's actuators alone. Its
         actuatorfrcrange clamps their sum to the motor's torque limit, -80 to 80 N m; a clutch
         acting on the same joint through its slip tendon is outside that clamp, so its torque and its
         reaction stay equal and opposite. -->
    <fixed name="drive_motor" actuatorfrclimited="true" actuatorfrcrange="-80 80">
      <joint joint="sun_u" coef="1"/>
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
    <tendon name="mesh_sun_planet3_1" class="mesh" tendon1="sun_planet3_1"/>
    <tendon name="mesh_ring_planet3_1" class="mesh" tendon1="ring_planet3_1"/>
    <tendon name="mesh_sun_planet3_2" class="mesh" tendon1="sun_planet3_2"/>
    <tendon name="mesh_ring_planet3_2" class="mesh" tendon1="ring_planet3_2"/>
    <tendon name="mesh_sun_planet3_3" class="mesh" tendon1="sun_planet3_3"/>
    <tendon name="mesh_ring_planet3_3" class="mesh" tendon1="ring_planet3_3"/>
    <tendon name="mesh_sun_planet4_1" class="mesh" tendon1="sun_planet4_1"/>
    <tendon name="mesh_ring_planet4_1" class="mesh" tendon1="ring_planet4_1"/>
    <tendon name="mesh_sun_planet4_2" class="mesh" tendon1="sun_planet4_2"/>
    <tendon name="mesh_ring_planet4_2" class="mesh" tendon1="ring_planet4_2"/>
    <tendon name="mesh_sun_planet4_3" class="mesh" tendon1="sun_planet4_3"/>
    <tendon name="mesh_ring_planet4_3" class="mesh" tendon1="ring_planet4_3"/>
    <!-- Lock of clutch C_ru1: holds slip_C_ru1 at its reference. The twin re-references it to the
         current slip angle whenever it closes (polycoef[0]); a re-enabled equality would otherwise
         pull back to the angle it had at load time. -->
    <tendon name="C_ru1" class="lock" tendon1="slip_C_ru1" active="true"/>
    <!-- Lock of clutch C_ru2: holds slip_C_ru2 at its reference. The twin re-references it to the
         current slip angle whenever it closes (polycoef[0]); a re-enabled equality would otherwise
         pull back to the angle it had at load time. -->
    <tendon name="C_ru2" class="lock" tendon1="slip_C_ru2" active="false"/>
    <!-- Lock of clutch C_ro1: holds slip_C_ro1 at its reference. The twin re-references it to the
         current slip angle whenever it closes (polycoef[0]); a re-enabled equality would otherwise
         pull back to the angle it had at load time. -->
    <tendon name="C_ro1" class="lock" tendon1="slip_C_ro1" active="false"/>
    <!-- Lock of clutch C_ro2: holds slip_C_ro2 at its reference. The twin re-references it to the
         current slip angle whenever it closes (polycoef[0]); a re-enabled equality would otherwise
         pull back to the angle it had at load time. -->
    <tendon name="C_ro2" class="lock" tendon1="slip_C_ro2" active="false"/>
    <!-- Lock of clutch C_u: holds slip_C_u at its reference. The twin re-references it to the
         current slip angle whenever it closes (polycoef[0]); a re-enabled equality would otherwise
         pull back to the angle it had at load time. -->
    <tendon name="C_u" class="lock" tendon1="slip_C_u" active="false"/>
    <!-- Lock of clutch C_o: holds slip_C_o at its reference. The twin re-references it to the
         current slip angle whenever it closes (polycoef[0]); a re-enabled equality would otherwise
         pull back to the angle it had at load time. -->
    <tendon name="C_o" class="lock" tendon1="slip_C_o" active="true"/>
  </equality>

  <actuator>
    <!-- Drive motor on sun_u: a PI speed controller built from two actuators, both with the set
         speed (rad/s) as control. motor_p: kv (w_set - w); motor_i integrates w_set into its activation
         (a reference angle) and pushes kp (reference - angle) = Ki * integral of the speed error.
         They act on the tendon drive_motor, whose actuatorfrcrange clamps their sum to the motor's torque limit. -->
    <velocity name="motor_p" tendon="drive_motor" kv="6"/>
    <intvelocity name="motor_i" tendon="drive_motor" kp="60" actrange="-1e9 1e9"/>
    <!-- Open-loop drive torque (N m), used instead of the PI when a run replays a recorded torque. -->
    <motor name="drive_torque" tendon="drive_motor"/>
    <!-- Load motor on sun_o: its control is the torque it applies (N m; negative brakes), less
         0 N m s/rad times the output speed. -->
    <general name="load" joint="sun_o" gainprm="1" biastype="affine" biasprm="0 0 -0"/>
    <!-- Slipping torque of clutch C_ru1 on its slip coordinate (N m): the twin sets it to
         -tau_c_r1 sign(slip speed) while the clutch engages by friction, else 0. -->
    <motor name="clutch_C_ru1" tendon="slip_C_ru1"/>
    <!-- Slipping torque of clutch C_ru2 on its slip coordinate (N m): the twin sets it to
         -tau_c_r2 sign(slip speed) while the clutch engages by friction, else 0. -->
    <motor name="clutch_C_ru2" tendon="slip_C_ru2"/>
    <!-- Slipping torque of clutch C_ro1 on its slip coordinate (N m): the twin sets it to
         -tau_c_r3 sign(slip speed) while the clutch engages by friction, else 0. -->
    <motor name="clutch_C_ro1" tendon="slip_C_ro1"/>
    <!-- Slipping torque of clutch C_ro2 on its slip coordinate (N m): the twin sets it to
         -tau_c_r4 sign(slip speed) while the clutch engages by friction, else 0. -->
    <motor name="clutch_C_ro2" tendon="slip_C_ro2"/>
    <!-- Slipping torque of clutch C_u on its slip coordinate (N m): the twin sets it to
         -tau_c_u sign(slip speed) while the clutch engages by friction, else 0. -->
    <motor name="clutch_C_u" tendon="slip_C_u"/>
    <!-- Slipping torque of clutch C_o on its slip coordinate (N m): the twin sets it to
         -tau_c_o sign(slip speed) while the clutch engages by friction, else 0. -->
    <motor name="clutch_C_o" tendon="slip_C_o"/>
  </actuator>
</mujoco>
