<!--
  Rethink Robotics Sawyer (7-DOF), nominal model for fdc_jax: a hinge chain, no meshes.

  Numbers (facts only; the file is written for fdc_jax in the style of models/xarm7.xml):
    - kinematics, masses, centres of mass and inertias: mujoco_menagerie
      rethink_robotics_sawyer/sawyer.xml (google-deepmind/mujoco_menagerie), body by body, the head
      (its pan joint commented out there) a rigid part of the first link;
    - joint ranges, rotor inertia (armature) 1 kg m^2 on every joint, and the actuators' force ranges
      80 N m (J0, J1), 40 N m (J2, J3), 9 N m (J4-J6): the same file;
    - no joint damping or friction loss: the paper's nominal plant (eq. 5) is frictionless (the file's
      0.1 N m s/rad and 0.1-0.3 N m are left out).
  Speed and acceleration limits: models/sawyer_limits.json (chosen, not the maker's: see there).

  The end-effector is the site "tcp": the file's "attachment_site" on the last link.
  The keyframe "home" is the file's home posture.
  Control period 0.5 ms (2 kHz, as the paper). No geoms: no contacts.
  This arm is held out from the fit of the gain-sizing rule (docs/studies.md, question 8).
-->
<mujoco model="sawyer">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.0005" integrator="Euler">
    <flag contact="disable"/>
  </option>
  <default>
    <default class="sawyer">
      <joint axis="0 0 1" armature="1"/>
      <default class="large_joint">
        <joint actuatorfrcrange="-80 80"/>
      </default>
      <default class="medium_joint">
        <joint actuatorfrcrange="-40 40"/>
      </default>
      <default class="small_joint">
        <joint actuatorfrcrange="-9 9"/>
      </default>
    </default>
  </default>
  <worldbody>
    <body name="base" childclass="sawyer">
      <inertial mass="2.0687" pos="-0.0006241 -2.8025E-05 0.065404"
        fullinertia="0.0067599 0.0067877 0.0074031 -4.2024E-05 -6.1904E-07 1.5888E-05"/>
      <body name="right_l0" pos="0 0 0.08">
        <inertial mass="5.3213" pos="0.0243645 0.0109688 0.143631" quat="0.894821 0.0089945 -0.17028 0.412576"
          diaginertia="0.0651599 0.0510954 0.0186221"/>
        <joint name="right_j0" class="large_joint" range="-3.0503 3.0503"/>
        <body name="head" pos="0 0 0.2965">
          <inertial mass="1.5795" pos="0.00532226 -2.65473e-05 0.1021"
            quat="0.999993 7.08384e-05 -0.00359812 -0.000626267" diaginertia="0.0118334 0.00827097 0.00496582"/>
        </body>
        <body name="right_l1" pos="0.081 0.05 0.237" quat="1 -1 1 1">
          <inertial mass="4.505" pos="-0.0030849 -0.026811 0.092521" quat="0.424888 0.891987 0.132364 -0.0794294"
            diaginertia="0.0224339 0.0221624 0.00970971"/>
          <joint name="right_j1" class="large_joint" range="-3.8095 2.2736"/>
          <body name="right_l2" pos="0 -0.14 0.1425" quat="1 1 0 0">
            <inertial mass="1.745" pos="-0.00016044 -0.014967 0.13582" quat="0.707831 -0.0524761 0.0516006 0.702537"
              diaginertia="0.0257928 0.025506 0.00292516"/>
            <joint name="right_j2" class="medium_joint" range="-3.0426 3.0426"/>
            <body name="right_l3" pos="0 -0.042 0.26" quat="1 -1 0 0">
              <inertial mass="2.5097" pos="-0.0048135 -0.0281 -0.084154" quat="0.902999 0.385391 -0.0880901 0.168247"
                diaginertia="0.0102404 0.0096997 0.00369622"/>
              <joint name="right_j3" class="medium_joint" range="-3.0439 3.0439"/>
              <body name="right_l4" pos="0 -0.125 -0.1265" quat="1 1 0 0">
                <inertial mass="1.1136" pos="-0.00188917 0.00689948 0.134095"
                  quat="0.803247 0.031244 -0.0298409 0.594077" diaginertia="0.0136555 0.0135498 0.00127385"/>
                <joint name="right_j4" class="small_joint" range="-2.9761 2.9761"/>
                <body name="right_l5" pos="0 0.031 0.275" quat="1 -1 0 0">
                  <inertial mass="1.5625" pos="0.0061133 -0.023697 0.076416" quat="0.404076 0.9135 0.0473125 0.00158335"
                    diaginertia="0.00474131 0.00422857 0.00190672"/>
                  <joint name="right_j5" class="small_joint" range="-2.9761 2.9761"/>
                  <body name="right_l6" pos="0 -0.11 0.1053" quat="0.0616248 0.06163 -0.704416 0.704416">
                    <inertial mass="0.3292" pos="-8.0726e-06 0.0085838 -0.0049566"
                      quat="0.479044 0.515636 -0.513069 0.491321" diaginertia="0.000360268 0.000311078 0.000214984"/>
                    <joint name="right_j6" class="small_joint" range="-4.7124 4.7124"/>
                    <site name="tcp" pos="0 0 0.0245" quat="0 0 0 1"/>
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
    <key name="home" qpos="0 -1.18 0 2.18 0 0.57 3.3161"/>
  </keyframe>
</mujoco>
