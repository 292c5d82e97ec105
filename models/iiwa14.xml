<!--
  KUKA LBR iiwa 14 R820, nominal model for fdc_jax: a 7-DOF (redundant) hinge chain, no meshes.

  Numbers (facts only; the file is written for fdc_jax in the style of models/panda.xml):
    - kinematics, masses, centres of mass and principal inertias: google-deepmind/mujoco_menagerie,
      kuka_iiwa_14/iiwa14.xml (body frames, joint axes z of each body, inertial blocks), used verbatim:
          link1 at (0, 0, 0.1575) of the base, link2 (0, 0, 0.2025) quat (0 0 1 1),
          link3 (0, 0.2045, 0) quat (0 0 1 1), link4 (0, 0, 0.2155) quat (1 1 0 0),
          link5 (0, 0.1845, 0) quat (0 0 1 1), link6 (0, 0, 0.2155) quat (1 1 0 0),
          link7 (0, 0.081, 0) quat (0 0 1 1); flange site 0.045 m along link 7's z  [m]
      (the menagerie's README credits KUKA's published CAD and data for the iiwa 14);
    - joint ranges [rad]: the same file (KUKA's data sheet: +-170, +-120, +-170, +-120, +-170,
      +-120, +-175 deg). Speed and acceleration limits: models/iiwa14_limits.json.
  No rotor inertia (armature), joint damping or friction: the published file has none, and the
  nominal plant of the paper (eq. 5) is frictionless. The wrist (link 7) weighs 1.2 kg with
  1e-3 kg m^2 about each axis, so its joint inertia is small: an arm sized unlike the Indy7.

  Singular postures (the 6 x 7 Jacobian loses rank, found with mj_jacSite and its singular values,
  whatever the joints not named): q4 = 0 (elbow stretched, axes 3 and 5 collinear); q2 = 0 with
  q6 = 0 (axes 1 and 3, and 5 and 7, collinear). q2 = 0 alone or q6 = 0 alone keeps rank 6. At q = 0
  the flange site stands 1.306 m above the base (0.36 + 0.42 + 0.40 + 0.126 m, KUKA's data sheet).
  The keyframe "home" is fdc_jax's home posture of the arm (IK seed, start of built paths):
  (0, 30, 0, -90, 0, 60, 0) deg, away from every singular set above.
  Control period 0.5 ms (2 kHz, as the paper). Geoms are visual only: no mass, no contacts.
-->
<mujoco model="iiwa14">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.0005" integrator="Euler">
    <flag contact="disable"/>
  </option>
  <default>
    <joint type="hinge" axis="0 0 1" damping="0"/>
    <geom type="capsule" size="0.06" contype="0" conaffinity="0" group="1" mass="0" rgba="1 0.42 0.04 1"/>
  </default>
  <worldbody>
    <body name="base">
      <inertial mass="5" pos="-0.1 0 0.07" diaginertia="0.05 0.06 0.03"/>
      <geom type="cylinder" size="0.1 0.07" pos="0 0 0.07"/>
      <body name="link1" pos="0 0 0.1575">
        <inertial mass="5.76" pos="0 -0.03 0.12" diaginertia="0.0333 0.033 0.0123"/>
        <joint name="joint1" range="-2.96706 2.96706"/>
        <geom fromto="0 0 0 0 0 0.2025"/>
        <body name="link2" pos="0 0 0.2025" quat="0 0 1 1">
          <inertial mass="6.35" pos="0.0003 0.059 0.042" diaginertia="0.0305 0.0304 0.011"/>
          <joint name="joint2" range="-2.0944 2.0944"/>
          <geom fromto="0 0 0 0 0.2045 0"/>
          <body name="link3" pos="0 0.2045 0" quat="0 0 1 1">
            <inertial mass="3.5" pos="0 0.03 0.13" diaginertia="0.025 0.0238 0.0076"/>
            <joint name="joint3" range="-3.05433 3.05433"/>
            <geom fromto="0 0 0 0 0 0.2155"/>
            <body name="link4" pos="0 0 0.2155" quat="1 1 0 0">
              <inertial mass="3.5" pos="0 0.067 0.034" diaginertia="0.017 0.0164 0.006"/>
              <joint name="joint4" range="-2.0944 2.0944"/>
              <geom fromto="0 0 0 0 0.1845 0"/>
              <body name="link5" pos="0 0.1845 0" quat="0 0 1 1">
                <inertial mass="3.5" pos="0.0001 0.021 0.076" diaginertia="0.01 0.0087 0.00449"/>
                <joint name="joint5" range="-2.96706 2.96706"/>
                <geom fromto="0 0 0 0 0 0.2155" size="0.05"/>
                <body name="link6" pos="0 0 0.2155" quat="1 1 0 0">
                  <inertial mass="1.8" pos="0 0.0006 0.0004" diaginertia="0.0049 0.0047 0.0036"/>
                  <joint name="joint6" range="-2.0944 2.0944"/>
                  <geom fromto="0 0 0 0 0.081 0" size="0.05"/>
                  <body name="link7" pos="0 0.081 0" quat="0 0 1 1">
                    <inertial mass="1.2" pos="0 0 0.02" diaginertia="0.001 0.001 0.001"/>
                    <joint name="joint7" range="-3.05433 3.05433"/>
                    <geom type="cylinder" size="0.04 0.02" pos="0 0 0.02"/>
                    <site name="tcp" pos="0 0 0.045" size="0.01" rgba="1 0.2 0.2 1"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <keyframe>
    <key name="home" qpos="0 0.5235987755982988 0 -1.5707963267948966 0 1.0471975511965976 0"/>
  </keyframe>
</mujoco>
