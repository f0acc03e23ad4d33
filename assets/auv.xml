<!--
  auv.xml - the fully actuated underwater vehicle of the paper's second case study (Section 4):
  surge, sway and yaw in the horizontal plane, with a passive heave degree of freedom.

  Vehicle. A BlueROV2 Heavy, the open-frame vehicle whose parameters are published in
  M. von Benzon et al., "An Open-Source Benchmark Simulator: Control of a BlueROV2 Underwater
  Robot", J. Mar. Sci. Eng. 10 (2022) 1898: rigid-body mass 13.5 kg, I_zz = 0.37 kg m^2
  (I_xx = 0.26, I_yy = 0.23), frame 0.457 x 0.575 x 0.254 m. Its eight vectored thrusters make it
  fully actuated in the plane, as Eq. 47 assumes. The hydrodynamic coefficients (added mass,
  linear and quadratic damping) are not MuJoCo physics: flatloops/plants/hydrodynamics.py adds
  them through a passive-force callback, with the values and source listed there.

  Joints. Slide x, slide y (world frame), slide z (heave, passive) and a hinge about the vertical
  axis through the centre of mass (heading psi, continuous: never wrapped). The centre of mass is
  on the hinge axis, so MuJoCo's own dynamics are m x'' = Fx, m y'' = Fy, m z'' = Fz - m g,
  I_zz psi'' = N, with no coupling; the callback supplies everything Eq. 47 adds.

  Buoyancy. Archimedes' force rho g V_submerged(z), computed by the same callback from the
  displaced volume V = m / rho (trimmed neutral: the published displacement is 0.0134 m^3, this
  is 0.0135 m^3, a tenth of a litre of trim foam) and the depth of the frame, which is taken as
  uniformly filled over its 0.254 m height. Fresh water, rho = 1000 kg/m^3. MuJoCo's own
  <option density> would give buoyancy too, but it also switches on MuJoCo's fluid drag on
  every axis, which would add forces Eq. 47 does not have; it stays off (density 0).

  Actuation. Three motors with site transmission on the hull's centre: surge force Fu [N] and
  sway force Fv [N] along the body x and y axes, yaw moment Fr [N m] about the body z axis.
  No ctrlrange (unlimited). Collisions are off.

  Physics: RK4, 1 ms (flatloops.sim may shorten the step to divide the control period).
-->
<mujoco model="auv">
  <!-- filled by flatloops/plants/native_hydrodynamics.py for the C hydrodynamics callback -->
  <custom>
    <numeric name="flatloops_hydrodynamics" size="46"/>
  </custom>
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81" density="0" viscosity="0">
    <flag contact="disable"/>
  </option>

  <default>
    <joint limited="false" damping="0" armature="0" frictionloss="0"/>
    <geom contype="0" conaffinity="0" group="1"/>
    <motor ctrllimited="false"/>
  </default>

  <worldbody>
    <light pos="0 0 5" dir="0 0 -1"/>
    <body name="hull" pos="0 0 0">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <joint name="heave" type="slide" axis="0 0 1"/>
      <joint name="yaw" type="hinge" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="13.5" diaginertia="0.26 0.23 0.37"/>
      <geom name="frame" type="box" size="0.2285 0.2875 0.127" rgba="0.2 0.4 0.8 0.4"/>
      <geom name="bow" type="sphere" size="0.04" pos="0.2285 0 0" rgba="0.9 0.3 0.2 1"/>
      <site name="thrust" pos="0 0 0"/>
    </body>
  </worldbody>

  <actuator>
    <motor name="surge" site="thrust" gear="1 0 0 0 0 0"/>
    <motor name="sway" site="thrust" gear="0 1 0 0 0 0"/>
    <motor name="yaw" site="thrust" gear="0 0 0 0 0 1"/>
  </actuator>
</mujoco>
