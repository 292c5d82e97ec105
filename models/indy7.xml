<!--
  Neuromeka Indy7, nominal model for fdc_jax (the forward-dynamics "nominal plant" P_n of the paper).

  Numbers from the published robot description, as tabulated in shared/reference/indy7/SOURCE.md:
    - joint offsets, axes and position limits: SOURCE.md section 2
      (neuromeka-robotics/indy-ros2, indy_description/urdf_files/indy7.urdf @ 08e355e1,
       same values as indy_description/urdf/config/indy7/{kinematics,joint_limits}.yaml);
    - masses, centres of mass and inertia tensors: SOURCE.md section 3 (physical_parameters.yaml),
      used verbatim, as published (section 4 doubts their frame; models/indy7_real.xml carries the
      COM-converted alternative).
  Joint k of the paper (J1..J6) is joint "joint{k-1}" here, as in the URDF.
  Joint frames use the URDF's fixed-axis roll-pitch-yaw, hence eulerseq="XYZ".
  The end-effector is the site "tcp", 0.06 m beyond the flange of link6 along its z axis.
  Control period 0.5 ms (2 kHz, paper section IV). Visual geoms have no mass and no contacts.
-->
<mujoco model="indy7">
  <compiler angle="radian" eulerseq="XYZ" autolimits="true"/>
  <option timestep="0.0005" integrator="Euler">
    <flag contact="disable"/>
  </option>
  <default>
    <joint type="hinge" axis="0 0 1" range="-3.0543261909900767 3.0543261909900767"/>
    <geom type="capsule" size="0.04" contype="0" conaffinity="0" group="1" mass="0" rgba="0.8 0.8 0.85 1"/>
  </default>
  <worldbody>
    <body name="link0">
      <inertial pos="0.00131966 -2.18e-06 0.03212832" mass="1.6703078"
                fullinertia="0.00661309 0.00644765 0.0079209 1.83e-06 2.695e-05 -2.7e-07"/>
      <geom type="cylinder" size="0.07 0.0387" pos="0 0 0.0387"/>
      <body name="link1" pos="0 0 0.0775">
        <joint name="joint0"/>
        <inertial pos="-0.00023749 -0.04310313 0.13245396" mass="11.44444535"
                  fullinertia="0.35065005 0.304798 0.06003147 0.00011931 -0.00037553 -0.10984447"/>
        <geom fromto="0 0 0 0 0 0.222"/>
        <body name="link2" pos="0 -0.109 0.222" euler="1.570796327 1.570796327 0">
          <joint name="joint1"/>
          <inertial pos="-0.29616699 2.254e-05 0.04483069" mass="5.84766553"
                    fullinertia="0.03599743 0.72293306 0.70024119 -4.693e-05 -0.05240346 1.76e-06"/>
          <geom fromto="0 0 0 -0.45 0 0"/>
          <body name="link3" pos="-0.45 0 -0.0305">
            <joint name="joint2"/>
            <inertial pos="-0.16804016 0.00021421 -0.07000383" mass="2.68206064"
                      fullinertia="0.0161721 0.11364055 0.10022522 -0.00011817 0.03341882 -4.371e-05"/>
            <geom fromto="0 0 -0.075 -0.267 0 -0.075" size="0.035"/>
            <body name="link4" pos="-0.267 0 -0.075" euler="-1.570796327 0 1.570796327">
              <joint name="joint3"/>
              <inertial pos="-0.00026847 -0.0709844 0.07649128" mass="2.12987371"
                        fullinertia="0.02798891 0.01443076 0.01496211 3.893e-05 -4.768e-05 -0.01266296"/>
              <geom fromto="0 0 0 0 0 0.083" size="0.035"/>
              <body name="link5" pos="0 -0.114 0.083" euler="1.570796327 1.570796327 0">
                <joint name="joint4"/>
                <inertial pos="-0.09796232 -0.00023114 0.06445892" mass="2.22412271"
                          fullinertia="0.01105297 0.03698291 0.02754795 5.517e-05 -0.01481977 -3.74e-05"/>
                <geom fromto="0 0 0.069 -0.168 0 0.069" size="0.03"/>
                <body name="link6" pos="-0.168 0 0.069" euler="-1.570796327 0 1.570796327">
                  <joint name="joint5" range="-3.7524578917878086 3.7524578917878086"/>
                  <inertial pos="8.147e-05 -0.00046556 0.03079097" mass="0.38254932"
                            fullinertia="0.00078982 0.00079764 0.00058319 -3.4e-07 8.3e-07 -5.08e-06"/>
                  <geom type="cylinder" size="0.03 0.03" pos="0 0 0.03"/>
                  <site name="tcp" pos="0 0 0.06" size="0.01" rgba="1 0.2 0.2 1"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
