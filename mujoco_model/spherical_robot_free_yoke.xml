<!--
  Pendulum-actuated spherical robot: PHYSICAL ("free yoke") model, the MuJoCo
  model of the SphericalRobotFreeYoke FMU (the cross-check's `--model free-yoke`).

  Same bodies, masses, inertias and actuators as spherical_robot.xml, but without
  the paper's level-yoke assumption:
    hull     : free body (freejoint) carrying the only colliding geom, the sphere.
    yoke     : child of the hull, hinge `psi` about the hull/yoke drive axis z.  The
               joint axis is (0 0 -1) so that the joint coordinate is the rotation
               of the HULL relative to the YOKE, i.e. G_R_H = G_R_Yoke R_Z(psi) exactly
               as in the paper, and the generalized force on the joint is T_s.
               The yoke can now pitch about the drive axis (the paper forbids it);
               its orientation is decomposed as the FMU's G_R_Y = R_Y(phi) R_X(theta) R_Z(alpha).
    pendulum : child of the yoke, hinge `beta` about the yoke x axis: G_R_P = G_R_Y R_X(beta).
  The FMU's yoke-pitch spring and damper (k_alpha, d_alpha) have no joint here (alpha is
  not a joint coordinate): validation/engines/mujoco/stepping.py applies them as a torque on the yoke.
  Y axis up.  All parameter values are placeholders overwritten by
  validation/engines/mujoco/mjcf.py (build_spec); see spherical_robot.xml for the inertias
  and the pendulum's 1e-9 * m_P R_p^2 inertia epsilon.
-->
<mujoco model="spherical_robot_free_yoke">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" gravity="0 -9.81 0" integrator="discrete"
          cone="elliptic" impratio="100" noslip_iterations="0"/>

  <worldbody>
    <light pos="0 3 0" dir="0 -1 0"/>
    <geom name="floor" type="plane" size="0 0 1" euler="-1.5707963267948966 0 0"
          condim="3" friction="100 0 0" solref="1e-6 1" solimp="0.99 0.999 0.001 0.5 2" contype="1" conaffinity="1" rgba="0.8 0.8 0.8 1"/>

    <body name="hull" pos="0 0.15 0">
      <freejoint name="hull_free"/>
      <inertial pos="0 0 0" mass="0.6" diaginertia="0.009 0.009 0.009"/>
      <geom name="hull" type="sphere" size="0.15" condim="3" friction="100 0 0" solref="1e-6 1" solimp="0.99 0.999 0.001 0.5 2"
            contype="1" conaffinity="1" mass="0" rgba="0.9 0.9 0.9 0.3"/>

      <body name="yoke" pos="0 0 0">
        <joint name="psi" type="hinge" axis="0 0 -1"/>
        <inertial pos="0 0 0" mass="0.4" diaginertia="0.00225 0.0045 0.00225"/>
        <geom name="yoke_vis" type="box" size="0.12 0.01 0.05" contype="0" conaffinity="0"
              mass="0" rgba="0.2 0.2 0.8 1"/>

        <body name="pendulum" pos="0 0 0">
          <joint name="beta" type="hinge" axis="1 0 0"/>
          <inertial pos="0 -0.09 0" mass="1.0" diaginertia="0.0027 8.1e-12 0.0027"/>
          <geom name="pendulum_vis" type="capsule" fromto="0 0 0 0 -0.09 0" size="0.01"
                contype="0" conaffinity="0" mass="0" rgba="0.8 0.2 0.2 1"/>
          <site name="pendulum_com" pos="0 -0.09 0" size="0.005"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="T_s_motor" joint="psi" gear="1"/>
    <motor name="T_p_motor" joint="beta" gear="1"/>
    <velocity name="psi_dot_servo" joint="psi" kv="50"/>
    <position name="beta_servo" joint="beta" kp="400" kv="40"/>
  </actuator>
</mujoco>
