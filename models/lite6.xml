<!--
  UFactory Lite 6 (6-DOF), nominal model for fdc_jax: a hinge chain, no meshes.

  Numbers (facts only; the file is written for fdc_jax in the style of models/xarm7.xml):
    - kinematics, masses, centres of mass and principal inertias: mujoco_menagerie
      ufactory_lite6/lite6.xml (google-deepmind/mujoco_menagerie), body by body (the offsets 0.2435,
      0.2002, 0.087, 0.22761 and 0.0625 m);
    - joint ranges, rotor inertia (armature) 0.1 kg m^2 on every joint, and the actuators' force ranges
      50 N m (J1, J2), 32 N m (J3-J5), 20 N m (J6): the same file;
    - no joint damping: the paper's nominal plant (eq. 5) is frictionless (the file's 1 N m s/rad is
      left out).
  Speed and acceleration limits: models/lite6_limits.json (chosen, not the maker's: see there).

  The end-effector is the site "tcp": the file's "attachment_site" on the last link.
  The keyframe "home" is the file's home posture.
  Control period 0.5 ms (2 kHz, as the paper). No geoms: no contacts.
  This arm is held out from the fit of the gain-sizing rule (docs/studies.md, question 8).
-->
<mujoco model="lite6">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.0005" integrator="Euler">
    <flag contact="disable"/>
  </option>
  <default>
    <default class="lite6">
      <joint axis="0 0 1" armature="0.1"/>
      <default class="size1">
        <joint actuatorfrcrange="-50 50"/>
      </default>
      <default class="size2">
        <joint actuatorfrcrange="-32 32"/>
      </default>
      <default class="size3">
        <joint actuatorfrcrange="-20 20"/>
      </default>
    </default>
  </default>
  <worldbody>
    <body name="link_base" childclass="lite6">
      <inertial pos="-0.00829545 3.26357e-05 0.0631195" mass="1.65394" diaginertia="0 0 0"/>
      <body name="link1" pos="0 0 0.2435">
        <inertial pos="-0.00036 0.04195 -0.0025" quat="0.608059 0.792349 -0.0438707 0.0228718" mass="1.411"
          diaginertia="0.00145276 0.00135275 0.000853355"/>
        <joint name="joint1" range="-6.28319 6.28319" class="size1"/>
        <body name="link2" quat="-1 1 1 1">
          <inertial pos="0.179 0 0.0584" quat="0.417561 0.571619 0.569585 0.417693" mass="1.34"
            diaginertia="0.00560971 0.0052152 0.00122018"/>
          <joint name="joint2" range="-2.61799 2.61799" class="size1"/>
          <body name="link3" pos="0.2002 0 0" quat="-2.59734e-06 -0.707105 -0.707108 -2.59735e-06">
            <inertial pos="0.072 -0.0357 -0.001" quat="0.128259 0.662963 -0.167256 0.71837" mass="0.953"
              diaginertia="0.0018521 0.00175546 0.000703807"/>
            <joint name="joint3" range="-0.061087 5.23599" class="size2"/>
            <body name="link4" pos="0.087 -0.22761 0" quat="0.707105 0.707108 0 0">
              <inertial pos="-0.002 -0.0285 -0.0813" quat="0.975248 0.22109 0.00203498 -0.00262178" mass="1.284"
                diaginertia="0.00370503 0.00349091 0.00109586"/>
              <joint name="joint4" range="-6.28319 6.28319" class="size2"/>
              <body name="link5" quat="1 1 0 0">
                <inertial pos="0 0.01 0.0019" quat="0.71423 0.696388 -0.0531933 0.0456997" mass="0.804"
                  diaginertia="0.000567553 0.000529266 0.000507681"/>
                <joint name="joint5" range="-2.1642 2.1642" class="size2"/>
                <body name="link6" pos="0 0.0625 0" quat="1 -1 0 0">
                  <inertial pos="0 -0.00194 -0.0102" quat="-0.0376023 0.704057 0.0446838 0.707738" mass="0.13"
                    diaginertia="0.000148148 8.57757e-05 7.71412e-05"/>
                  <joint name="joint6" range="-6.28319 6.28319" class="size3"/>
                  <site name="tcp"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <keyframe>
    <key name="home" qpos="0 0 1.57 0 1.57 0"/>
  </keyframe>
</mujoco>
