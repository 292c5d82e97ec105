<!--
  Kinova Gen3 (7-DOF), nominal model for fdc_jax: a redundant hinge chain, no gripper, no meshes.

  Numbers (facts only; the file is written for fdc_jax in the style of models/panda.xml):
    - kinematics, masses, centres of mass, principal inertias and their frames: mujoco_menagerie
      kinova_gen3/gen3.xml (google-deepmind/mujoco_menagerie), which states Kinova's
      kortex_description values; used verbatim, body by body;
    - joint ranges [rad]: the same file: J2 +-2.24, J4 +-2.57, J6 +-2.09; J1, J3, J5, J7 continuous
      (unlimited);
    - actuator force ranges [N m]: the same file, 105 (J1-J4, large actuators), 52 (J5-J7, small);
    - no rotor inertia (armature), no joint damping: the file states none, and the paper's nominal
      plant (eq. 5) is frictionless.
  Speed and acceleration limits: models/gen3_limits.json.

  The end-effector is the site "tcp": the file's "pinch_site" on the bracelet, 0.0615 m beyond it.
  The keyframe "home" is the file's home posture (IK seed, start of built paths).
  Control period 0.5 ms (2 kHz, as the paper). No geoms: no contacts.
  This arm is held out from the fit of the gain-sizing rule (docs/studies.md, question 8).
-->
<mujoco model="gen3">
  <compiler angle="radian"/>
  <option timestep="0.0005" integrator="Euler">
    <flag contact="disable"/>
  </option>
  <default>
    <default class="large_actuator">
      <position kp="2000" kv="100" forcerange="-105 105"/>
    </default>
    <default class="small_actuator">
      <position kp="500" kv="50" forcerange="-52 52"/>
    </default>
  </default>
  <worldbody>
    <body name="base_link">
      <inertial pos="-0.000648 -0.000166 0.084487" quat="0.999294 0.00139618 -0.0118387 0.035636" mass="1.697"
        diaginertia="0.00462407 0.00449437 0.00207755"/>
      <body name="shoulder_link" pos="0 0 0.15643" quat="0 1 0 0">
        <inertial pos="-2.3e-05 -0.010364 -0.07336" quat="0.707051 0.0451246 -0.0453544 0.704263" mass="1.3773"
          diaginertia="0.00488868 0.00457 0.00135132"/>
        <joint name="joint_1"/>
        <body name="half_arm_1_link" pos="0 0.005375 -0.12838" quat="1 1 0 0">
          <inertial pos="-4.4e-05 -0.09958 -0.013278" quat="0.482348 0.516286 -0.516862 0.483366" mass="1.1636"
            diaginertia="0.0113017 0.011088 0.00102532"/>
          <joint name="joint_2" range="-2.24 2.24"/>
          <body name="half_arm_2_link" pos="0 -0.21038 -0.006375" quat="1 -1 0 0">
            <inertial pos="-4.4e-05 -0.006641 -0.117892" quat="0.706144 0.0213722 -0.0209128 0.707437" mass="1.1636"
              diaginertia="0.0111633 0.010932 0.00100671"/>
            <joint name="joint_3"/>
            <body name="forearm_link" pos="0 0.006375 -0.21038" quat="1 1 0 0">
              <inertial pos="-1.8e-05 -0.075478 -0.015006" quat="0.483678 0.515961 -0.515859 0.483455" mass="0.9302"
                diaginertia="0.00834839 0.008147 0.000598606"/>
              <joint name="joint_4" range="-2.57 2.57"/>
              <body name="spherical_wrist_1_link" pos="0 -0.20843 -0.006375" quat="1 -1 0 0">
                <inertial pos="1e-06 -0.009432 -0.063883" quat="0.703558 0.0707492 -0.0707492 0.703558" mass="0.6781"
                  diaginertia="0.00165901 0.001596 0.000346988"/>
                <joint name="joint_5"/>
                <body name="spherical_wrist_2_link" pos="0 0.00017505 -0.10593" quat="1 1 0 0">
                  <inertial pos="1e-06 -0.045483 -0.00965" quat="0.44426 0.550121 -0.550121 0.44426" mass="0.6781"
                    diaginertia="0.00170087 0.001641 0.00035013"/>
                  <joint name="joint_6" range="-2.09 2.09"/>
                  <body name="bracelet_link" pos="0 -0.10593 -0.00017505" quat="1 -1 0 0">
                    <inertial pos="0.000281 0.011402 -0.029798" quat="0.394358 0.596779 -0.577293 0.393789" mass="0.5"
                      diaginertia="0.000657336 0.000587019 0.000320645"/>
                    <joint name="joint_7"/>
                    <site name="tcp" pos="0 0 -0.061525" quat="0 1 0 0"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position class="large_actuator" name="joint_1" joint="joint_1"/>
    <position class="large_actuator" name="joint_2" joint="joint_2" ctrlrange="-2.2497294058206907 2.2497294058206907"/>
    <position class="large_actuator" name="joint_3" joint="joint_3"/>
    <position class="large_actuator" name="joint_4" joint="joint_4" ctrlrange="-2.5795966344476193 2.5795966344476193"/>
    <position class="small_actuator" name="joint_5" joint="joint_5"/>
    <position class="small_actuator" name="joint_6" joint="joint_6" ctrlrange="-2.0996310901491784 2.0996310901491784"/>
    <position class="small_actuator" name="joint_7" joint="joint_7"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="0 0.26179939 3.14159265 -2.26892803 0 0.95993109 1.57079633"/>
  </keyframe>
</mujoco>
