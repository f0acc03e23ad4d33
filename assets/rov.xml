<!--
  rov.xml - the BlueROV2 Heavy in six degrees of freedom with its eight thrusters.

  Frames. The world frame is NED (x north, y east, z down: gravity is +9.81 m/s^2 along z) and
  the body frame FRD (x forward, y right, z down), as in Fossen's and von Benzon et al.'s
  equations, so that no sign is converted between the plant, the controller's model and the
  paper's parameters. The body origin is the centre of gravity.

  Body. One body on a free joint: mass 13.5 kg, I = diag(0.26, 0.23, 0.37) kg m^2 (von Benzon
  et al., J. Mar. Sci. Eng. 10 (2022) 1898), frame 0.457 x 0.575 x 0.254 m (drawn only).
  qvel[0:3] is the world-frame velocity of the origin, qvel[3:6] the body-frame angular velocity.

  Thrusters. Eight site motors, one per T200 thruster of the Heavy configuration: the site is
  the thruster's position, the gear its axis in the body frame (sites are not rotated), the
  ctrlrange its thrust limit +-40 N. MuJoCo applies each motor's force at its site, which is the
  allocation matrix B of flatloops/rov_parameters.py (a test reads it back).

  Hydrodynamics and hydrostatics are not MuJoCo physics: flatloops/plants/rov_hydrodynamics.py
  (and its C twin) solves Fossen's equations in a passive-force callback and adds the force that
  makes this rigid body reach that acceleration. MuJoCo's ellipsoid fluid model is not used
  (density 0): it has no added-mass acceleration, its virtual masses follow from the geom shape
  and its drag is |v| v, not per axis. Collisions are off.

  Physics: RK4, 1 ms (flatloops.sim may shorten the step to divide the control period).
-->
<mujoco model="rov">
  <!-- filled by flatloops/plants/native_rov.py for the C callback -->
  <custom>
    <numeric name="flatloops_rov" size="160"/>
  </custom>
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 9.81" density="0" viscosity="0">
    <flag contact="disable"/>
  </option>

  <default>
    <geom contype="0" conaffinity="0" group="1"/>
    <motor ctrllimited="true" ctrlrange="-40 40"/>
  </default>

  <worldbody>
    <light pos="0 0 -5" dir="0 0 1"/>
    <body name="hull" pos="0 0 5">
      <freejoint name="free"/>
      <inertial pos="0 0 0" mass="13.5" diaginertia="0.26 0.23 0.37"/>
      <geom name="frame" type="box" size="0.2285 0.2875 0.127" rgba="0.2 0.4 0.8 0.4"/>
      <geom name="bow" type="sphere" size="0.04" pos="0.2285 0 0" rgba="0.9 0.3 0.2 1"/>
      <site name="T1" pos="0.156 0.111 0.085" size="0.02" rgba="0.9 0.6 0.1 1"/>
      <site name="T2" pos="0.156 -0.111 0.085" size="0.02" rgba="0.9 0.6 0.1 1"/>
      <site name="T3" pos="-0.156 0.111 0.085" size="0.02" rgba="0.9 0.6 0.1 1"/>
      <site name="T4" pos="-0.156 -0.111 0.085" size="0.02" rgba="0.9 0.6 0.1 1"/>
      <site name="T5" pos="0.12 0.218 0" size="0.02" rgba="0.9 0.6 0.1 1"/>
      <site name="T6" pos="0.12 -0.218 0" size="0.02" rgba="0.9 0.6 0.1 1"/>
      <site name="T7" pos="-0.12 0.218 0" size="0.02" rgba="0.9 0.6 0.1 1"/>
      <site name="T8" pos="-0.12 -0.218 0" size="0.02" rgba="0.9 0.6 0.1 1"/>
    </body>
  </worldbody>

  <actuator>
    <motor name="T1" site="T1" gear="0.70710678118654757 -0.70710678118654757 0 0 0 0"/>
    <motor name="T2" site="T2" gear="0.70710678118654757 0.70710678118654757 0 0 0 0"/>
    <motor name="T3" site="T3" gear="-0.70710678118654757 -0.70710678118654757 0 0 0 0"/>
    <motor name="T4" site="T4" gear="-0.70710678118654757 0.70710678118654757 0 0 0 0"/>
    <motor name="T5" site="T5" gear="0 0 -1 0 0 0"/>
    <motor name="T6" site="T6" gear="0 0 1 0 0 0"/>
    <motor name="T7" site="T7" gear="0 0 1 0 0 0"/>
    <motor name="T8" site="T8" gear="0 0 -1 0 0 0"/>
  </actuator>
</mujoco>
