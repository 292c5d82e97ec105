<!--
  Unitree Z1 (6-DOF), nominal model for fdc_jax: a hinge chain, no meshes.

  Numbers (facts only; the file is written for fdc_jax in the style of models/xarm7.xml):
    - kinematics, masses, centres of mass and principal inertias: mujoco_menagerie unitree_z1/z1.xml
      (google-deepmind/mujoco_menagerie), body by body (the offsets 0.0585, 0.045, 0.35, (0.218, 0.057),
      0.07 and 0.0492 m);
    - joint axes and ranges: the same file;
    - no joint damping or friction loss: the paper's nominal plant (eq. 5) is frictionless (the file's
      1-2 N m s/rad and 1-2 N m are left out); the file has no rotor inertia and no force ranges.
  Speed and acceleration limits: models/z1_limits.json (chosen, not the maker's: see there).

  The end-effector is the site "tcp", at the origin of the last link (the file has no site).
  The file has no keyframe: the library's home is the nearest well-conditioned posture inside the ranges
  (fdc_jax.model.home). Control period 0.5 ms (2 kHz, as the paper). No geoms: no contacts.
  This arm is held out from the fit of the gain-sizing rule (docs/studies.md, question 8).
-->
<mujoco model="z1">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.0005" integrator="Euler">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <body name="link00">
      <inertial pos="-0.00334984 -0.00013615 0.0249584" quat="-0.00692194 0.682592 0.00133293 0.730766" mass="0.472475"
        diaginertia="0.000531375 0.000415207 0.000378658"/>
      <body name="link01" pos="0 0 0.0585">
        <inertial pos="2.47e-06 -0.00025198 0.0231717" quat="0.708578 0.705633 0.000281462 -0.000355927" mass="0.673326"
          diaginertia="0.00128328 0.000839362 0.000719308"/>
        <joint name="joint1" axis="0 0 1" range="-2.61799 2.61799"/>
        <body name="link02" pos="0 0 0.045">
          <inertial pos="-0.110126 0.00240029 0.00158266" quat="0.00748058 0.707092 -0.0114473 0.70699" mass="1.19132"
            diaginertia="0.0246612 0.0243113 0.00100468"/>
          <joint name="joint2" axis="0 1 0" range="0 2.96706"/>
          <body name="link03" pos="-0.35 0 0">
            <inertial pos="0.106092 -0.00541815 0.0347638" quat="0.540557 0.443575 0.426319 0.573839" mass="0.839409"
              diaginertia="0.00954365 0.00938711 0.000558432"/>
            <joint name="joint3" axis="0 1 0" range="-2.87979 0"/>
            <body name="link04" pos="0.218 0 0.057">
              <inertial pos="0.0436668 0.00364738 -0.00170192" quat="0.0390835 0.726445 -0.0526787 0.684087"
                mass="0.564046" diaginertia="0.000981656 0.00094053 0.000302655"/>
              <joint name="joint4" axis="0 1 0" range="-1.51844 1.51844"/>
              <body name="link05" pos="0.07 0 0">
                <inertial pos="0.0312153 0 0.00646316" quat="0.462205 0.535209 0.53785 0.45895" mass="0.389385"
                  diaginertia="0.000558961 0.000547317 0.000167332"/>
                <joint name="joint5" axis="0 0 1" range="-1.3439 1.3439"/>
                <body name="link06" pos="0.0492 0 0">
                  <inertial pos="0.0241569 -0.00017355 -0.00143876" quat="0.998779 0.0457735 -0.00663717 0.0173548"
                    mass="0.288758" diaginertia="0.00018333 0.000147464 0.000146786"/>
                  <joint name="joint6" axis="1 0 0" range="-2.79253 2.79253"/>
                  <site name="tcp"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
