<!--
  Neuromeka Indy7, "real plant" P for the NRIC studies of fdc_jax (paper section III-A, Fig. 2(b)).

  Same kinematics, masses and centres of mass as models/indy7.xml (shared/reference/indy7/SOURCE.md
  sections 2 and 3). It differs from the nominal model where a real arm differs from its description:
    - inertia tensors: the COM-frame values of SOURCE.md section 4 (the published tensors re-read as
      taken about the link origin with CAD-signed products, then moved to the COM). The nominal model
      keeps the published values, so the two disagree by a factor of about 2.7-6 on the largest moment
      of links 1-5: a large, realistic model mismatch;
    - joint viscous damping (dof_damping) [N m s/rad]: 2.0 2.0 1.5 0.5 0.5 0.5, about what a harmonic
      drive of this size shows at low speed;
    - joint Coulomb friction (dof_frictionloss) [N m]: 6.0 6.0 4.0 1.5 1.5 1.5, about 1-2 % of the
      rated torques (SOURCE.md section 5). fdc_jax applies it as a smooth tanh(qdot / 0.01 rad/s)
      torque (fdc_jax.robot.passive_torque); MuJoCo C would treat it as a constraint;
    - reflected rotor inertia (armature) [kg m^2]: 1.2 1.2 0.6 0.25 0.25 0.25, rotor inertia times the
      square of a ~120:1 harmonic-drive ratio (about 8e-5 kg m^2 rotors on J1-J2, 1.7e-5 on the wrist).
      It dominates the wrist's link inertia, as on a real geared arm, and it is what makes the NRIC
      gains of eq. (25) stable at 2 kHz (Ka dt / M_ii < 2 needs M_66 > 0.15 kg m^2 for Ka = 600);
    - a payload body on the flange: 1.0 kg, 0.04 m along the flange axis, a 0.05 m solid sphere.
      Change it per study with fdc_jax.robot.with_payload (it edits the mjx.Model fields, so it batches).
-->
<mujoco model="indy7_real">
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
                fullinertia="0.004889 0.004721 0.007918 -0.000002 0.000044 0.000000"/>
      <geom type="cylinder" size="0.07 0.0387" pos="0 0 0.0387"/>
      <body name="link1" pos="0 0 0.0775">
        <joint name="joint0" damping="2.0" frictionloss="6.0" armature="1.2"/>
        <inertial pos="-0.00023749 -0.04310313 0.13245396" mass="11.44444535"
                  fullinertia="0.128606 0.104015 0.038768 -0.000002 0.000016 0.044506"/>
        <geom fromto="0 0 0 0 0 0.222"/>
        <body name="link2" pos="0 -0.109 0.222" euler="1.570796327 1.570796327 0">
          <joint name="joint1" damping="2.0" frictionloss="6.0" armature="1.2"/>
          <inertial pos="-0.29616699 2.254e-05 0.04483069" mass="5.84766553"
                    fullinertia="0.024245 0.198253 0.187314 0.000008 -0.025238 0.000004"/>
          <geom fromto="0 0 0 -0.45 0 0"/>
          <body name="link3" pos="-0.45 0 -0.0305">
            <joint name="joint2" damping="1.5" frictionloss="4.0" armature="0.6"/>
            <inertial pos="-0.16804016 0.00021421 -0.07000383" mass="2.68206064"
                      fullinertia="0.003028 0.024762 0.024490 0.000022 -0.001869 0.000003"/>
            <geom fromto="0 0 -0.075 -0.267 0 -0.075" size="0.035"/>
            <body name="link4" pos="-0.267 0 -0.075" euler="-1.570796327 0 1.570796327">
              <joint name="joint3" damping="0.5" frictionloss="1.5" armature="0.25"/>
              <inertial pos="-0.00026847 -0.0709844 0.07649128" mass="2.12987371"
                        fullinertia="0.004795 0.001969 0.004230 0.000002 0.000004 0.001098"/>
              <geom fromto="0 0 0 0 0 0.083" size="0.035"/>
              <body name="link5" pos="0 -0.114 0.083" euler="1.570796327 1.570796327 0">
                <joint name="joint4" damping="0.5" frictionloss="1.5" armature="0.25"/>
                <inertial pos="-0.09796232 -0.00023114 0.06445892" mass="2.22412271"
                          fullinertia="0.001812 0.006398 0.006204 -0.000005 0.000775 0.000004"/>
                <geom fromto="0 0 0.069 -0.168 0 0.069" size="0.03"/>
                <body name="link6" pos="-0.168 0 0.069" euler="-1.570796327 0 1.570796327">
                  <joint name="joint5" damping="0.5" frictionloss="1.5" armature="0.25" range="-3.7524578917878086 3.7524578917878086"/>
                  <inertial pos="8.147e-05 -0.00046556 0.03079097" mass="0.38254932"
                            fullinertia="0.000427 0.000435 0.000583 0.000000 0.000000 0.000000"/>
                  <geom type="cylinder" size="0.03 0.03" pos="0 0 0.03"/>
                  <body name="payload" pos="0 0 0.04">
                    <inertial pos="0 0 0" mass="1.0" diaginertia="0.001 0.001 0.001"/>
                    <geom type="sphere" size="0.05" rgba="0.9 0.6 0.2 1"/>
                  </body>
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
