<!--
  Universal Robots UR10e (6-DOF), nominal model for fdc_jax: a hinge chain, no meshes.

  Numbers (facts only; the file is written for fdc_jax in the style of models/ur5e.xml):
    - kinematics, masses, centres of mass and principal inertias: mujoco_menagerie
      universal_robots_ur10e/ur10e.xml (google-deepmind/mujoco_menagerie), used verbatim, body by body
      (it places its bodies at Universal Robots' UR10e DH offsets: d1 = 0.181, a2 = -0.613,
      a3 = -0.571, d4 = 0.174, d5 = 0.120, d6 = 0.117 m);
    - joint ranges: the same file, +-2 pi on every joint but the elbow (+-pi);
    - rotor inertia (armature) 0.1 kg m^2 on every joint, and the actuators' force ranges 330 N m
      (size-4 joints J1, J2), 150 N m (size-3 elbow), 56 N m (size-2 wrists): the same file;
    - no joint damping: the paper's nominal plant (eq. 5) is frictionless (the file's servo damping
      of 10, 5 and 2 N m s/rad is left out).
  Speed and acceleration limits: models/ur10e_limits.json.

  The end-effector is the site "tcp": the file's "attachment_site" on the tool flange.
  The keyframe "home" is the file's home posture (IK seed, start of built paths).
  Control period 0.5 ms (2 kHz, as the paper). No geoms: no contacts.
  This arm is held out from the fit of the gain-sizing rule (docs/studies.md, question 8).
-->
<mujoco model="ur10e">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.0005" integrator="Euler">
    <flag contact="disable"/>
  </option>
  <default>
    <default class="ur10e">
      <joint axis="0 1 0" range="-6.28319 6.28319" armature="0.1"/>
      <general biastype="affine" ctrlrange="-6.2831 6.2831" gainprm="5000" biasprm="0 -5000 -500"/>
      <default class="size4">
        <general forcerange="-330 330"/>
      </default>
      <default class="size3">
        <general forcerange="-150 150"/>
        <default class="size3_limited">
          <joint range="-3.1415 3.1415"/>
          <general ctrlrange="-3.1415 3.1415"/>
        </default>
      </default>
      <default class="size2">
        <general forcerange="-56 56"/>
      </default>
    </default>
  </default>
  <worldbody>
    <body name="base" quat="0 0 0 -1" childclass="ur10e">
      <inertial mass="4.0" pos="0 0 0" diaginertia="0.0061063308908 0.0061063308908 0.01125"/>
      <body name="shoulder_link" pos="0 0 0.181">
        <inertial pos="0 0 0" mass="7.778" diaginertia="0.0314743 0.0314743 0.0218756"/>
        <joint name="shoulder_pan_joint" class="size4" axis="0 0 1"/>
        <body name="upper_arm_link" pos="0 0.176 0" quat="1 0 1 0">
          <inertial pos="0 0 0.3065" mass="12.93" diaginertia="0.423074 0.423074 0.0363656"/>
          <joint name="shoulder_lift_joint" class="size4"/>
          <body name="forearm_link" pos="0 -0.137 0.613">
            <inertial pos="0 0 0.2855" mass="3.87" diaginertia="0.11059 0.11059 0.0108844"/>
            <joint name="elbow_joint" class="size3_limited"/>
            <body name="wrist_1_link" pos="0 0 0.571" quat="1 0 1 0">
              <inertial pos="0 0.135 0" quat="0.5 0.5 -0.5 0.5" mass="1.96" diaginertia="0.0055125 0.00510825 0.00510825"/>
              <joint name="wrist_1_joint" class="size2"/>
              <body name="wrist_2_link" pos="0 0.135 0">
                <inertial pos="0 0 0.12" quat="0.5 0.5 -0.5 0.5" mass="1.96" diaginertia="0.0055125 0.00510825 0.00510825"/>
                <joint name="wrist_2_joint" axis="0 0 1" class="size2"/>
                <body name="wrist_3_link" pos="0 0 0.12">
                  <inertial pos="0 0.092 0" quat="0 1 -1 0" mass="0.202" diaginertia="0.000204525 0.000144346 0.000144346"/>
                  <joint name="wrist_3_joint" class="size2"/>
                  <site name="tcp" pos="0 0.11655 0" quat="-1 1 0 0"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <general class="size4" name="shoulder_pan" joint="shoulder_pan_joint"/>
    <general class="size4" name="shoulder_lift" joint="shoulder_lift_joint"/>
    <general class="size3_limited" name="elbow" joint="elbow_joint"/>
    <general class="size2" name="wrist_1" joint="wrist_1_joint"/>
    <general class="size2" name="wrist_2" joint="wrist_2_joint"/>
    <general class="size2" name="wrist_3" joint="wrist_3_joint"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="-1.5708 -1.5708 1.5708 -1.5708 -1.5708 0"/>
  </keyframe>
</mujoco>
