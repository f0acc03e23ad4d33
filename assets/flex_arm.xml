<!--
  flex_arm.xml - the 3-link planar arm of planar_arm.xml with elastic joints (Spong's reduced
  model, M. W. Spong, "Modeling and control of elastic joint robots", J. Dyn. Sys. Meas. Control
  109 (1987) 310-319):

    M(q) q'' + C(q, q') q' + G(q) = K (theta - q),      J theta'' + K (theta - q) = u.

  Links: exactly planar_arm.xml's (Winter's anthropometric arm; see that file), vertical axes,
  G = 0. Each link is driven through a torsional spring of stiffness K from a rotor of inertia J.

  How the model is exactly Spong's. The rotors sit on hinges fixed to the world, their centres of
  mass on their axes, so they exchange no inertial force with the links (the reduced model's
  assumption); a fixed tendon with coefficients +1 (rotor) and -1 (link), stiffness K and
  springlength 0 is the spring. A rotor mounted on the preceding link (a real motor, or nested
  hinges with a rotor body) would add the rotor-link inertial coupling the reduced model
  neglects, about as large as the motor torque without gearing. A test holds MuJoCo's
  accelerations to the model equations at random states to 1e-9.

  Parameters. J = 0.01, 0.005, 0.002 kg m^2 (a small geared motor's rotor inertia reflected
  through its drive; the links' inertia about their joints, M's diagonal at q = (0.3, 0.6, 0.4),
  is 0.46, 0.077, 0.0055 kg m^2, so the wrist's rotor is a third of its link). K = 100 N m/rad
  here, the soft setting (a flexible harmonic drive: the shoulder's locked-rotor mode
  sqrt(K / M11) / 2 pi is near 2.3 Hz); the stiff setting, 1000 N m/rad, puts it near 7.4 Hz.
  Torque motors on the rotors, unlimited (no ctrlrange). RK4, 1 ms.
-->
<mujoco model="flex_arm">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>

  <default>
    <joint type="hinge" axis="0 0 1" limited="false" damping="0" armature="0" frictionloss="0"/>
    <geom type="capsule" contype="0" conaffinity="0" group="1"/>
    <motor gear="1" ctrllimited="false"/>
  </default>

  <worldbody>
    <geom name="base" type="cylinder" size="0.06 0.02" pos="0 0 -0.03" rgba="0.3 0.3 0.3 1"/>
    <!-- the links first: Pinocchio's buildModelFromMJCF keeps the first top-level body only -->
    <body name="link1" pos="0 0 0">
      <joint name="shoulder"/>
      <inertial pos="0.141918 0 0" mass="2.1" diaginertia="0.00212625 0.0230692 0.0230692"/>
      <geom name="link1" fromto="0 0 0 0.3255 0 0" size="0.045" rgba="0.2 0.4 0.8 1"/>
      <body name="link2" pos="0.3255 0 0">
        <joint name="elbow"/>
        <inertial pos="0.109865 0 0" mass="1.2" diaginertia="0.000735 0.00719198 0.00719198"/>
        <geom name="link2" fromto="0 0 0 0.2555 0 0" size="0.035" rgba="0.2 0.6 0.8 1"/>
        <body name="link3" pos="0.2555 0 0">
          <joint name="wrist"/>
          <inertial pos="0.095634 0 0" mass="0.45" diaginertia="0.0002025 0.00141791 0.00141791"/>
          <geom name="link3" fromto="0 0 0 0.189 0 0" size="0.03" rgba="0.2 0.8 0.8 1"/>
          <site name="end_effector" pos="0.189 0 0" size="0.01"/>
        </body>
      </body>
    </body>
    <!-- rotors on hinges fixed to the world, centre of mass on the axis: no inertial coupling
         with the links, as Spong's reduced model has it -->
    <body name="rotor1" pos="0 0 -0.2">
      <joint name="rotor1"/>
      <inertial pos="0 0 0" mass="0.5" diaginertia="0.01 0.01 0.01"/>
      <geom name="rotor1" type="cylinder" size="0.04 0.015" rgba="0.8 0.4 0.2 1"/>
    </body>
    <body name="rotor2" pos="0 0 -0.26">
      <joint name="rotor2"/>
      <inertial pos="0 0 0" mass="0.4" diaginertia="0.005 0.005 0.005"/>
      <geom name="rotor2" type="cylinder" size="0.035 0.015" rgba="0.8 0.5 0.2 1"/>
    </body>
    <body name="rotor3" pos="0 0 -0.32">
      <joint name="rotor3"/>
      <inertial pos="0 0 0" mass="0.3" diaginertia="0.002 0.002 0.002"/>
      <geom name="rotor3" type="cylinder" size="0.03 0.015" rgba="0.8 0.6 0.2 1"/>
    </body>
  </worldbody>

  <!-- the joint springs: tendon length theta_i - q_i, force -K (theta_i - q_i) on the rotor and
       +K (theta_i - q_i) on the link; K [N m/rad] is the soft setting (flatloops edits it for the
       stiff one and for the mismatch scenario) -->
  <tendon>
    <fixed name="spring1" stiffness="100" springlength="0">
      <joint joint="rotor1" coef="1"/>
      <joint joint="shoulder" coef="-1"/>
    </fixed>
    <fixed name="spring2" stiffness="100" springlength="0">
      <joint joint="rotor2" coef="1"/>
      <joint joint="elbow" coef="-1"/>
    </fixed>
    <fixed name="spring3" stiffness="100" springlength="0">
      <joint joint="rotor3" coef="1"/>
      <joint joint="wrist" coef="-1"/>
    </fixed>
  </tendon>

  <actuator>
    <motor name="rotor1" joint="rotor1"/>
    <motor name="rotor2" joint="rotor2"/>
    <motor name="rotor3" joint="rotor3"/>
  </actuator>
</mujoco>
