<!--
  Pendulum-actuated spherical robot: EQUIVALENT model (paper kinematics).

  The kinematic tree reproduces the paper's generalized coordinates exactly:
    yoke   : slides X, Y (vertical, free so the floor carries the weight), Z along
             the world axes, then hinge phi about world Y, then hinge theta about
             the (phi-rotated) x axis.  MuJoCo composes the joints of one body in
             the order they are listed, each about the axis rotated by the joints
             before it, so  G_R_Y = R_Y(phi) R_X(theta)   (verified numerically in
             tests/test_mujoco_model.py).
    hull   : child of the yoke, hinge psi about the yoke z axis  -> G_R_H = G_R_Y R_Z(psi)
    pendulum: child of the yoke, hinge beta about the yoke x axis -> G_R_P = G_R_Y R_X(beta)
  The yoke therefore cannot pitch about the drive axis (the paper's "x axis of the
  yoke stays parallel to the ground" assumption).  Only contact physics differs from
  the paper: rolling without slipping is enforced by MuJoCo's (soft) frictional
  contact of the hull sphere on the floor, condim 3 (normal + 2 tangential, no
  torsional friction: the sphere may spin freely about the vertical, exactly like
  the paper's two rolling constraints allow).

  Y axis is up (gravity 0 -g 0, floor normal +Y).

  All numbers below are placeholders with the default parameter values: masses,
  inertias, radius, pendulum offset, gravity, gains and contact options are
  overwritten from RobotParameters / ContactSettings by validation/engines/mujoco/mjcf.py
  (build_model), so parameters are never duplicated by hand.

  Default values: m_H=0.6, m_Y=0.4, m_P=1.0, R_s=0.15, R_p=0.09, g=9.81
    hull     I = 2/3 m_H R_s^2 (isotropic thin shell)          = 0.009
    yoke     I = diag(1/4, 2/4, 1/4) m_Y R_s^2 about the centre = (0.00225, 0.0045, 0.00225)
    pendulum I_com = 1/3 diag(m_P R_p^2, 0, m_P R_p^2)          = (0.0027, eps, 0.0027)
             MuJoCo's compiler rejects the paper's exact zero ("mass and inertia
             of moving bodies must be larger than mjMINVAL"), so the axial entry
             is 1e-9 * m_P R_p^2 = 8.1e-12 (PENDULUM_AXIAL_INERTIA_EPS in
             validation/engines/mujoco/mjcf.py).

  Contact defaults (ContactSettings(), the cross-check's, also overwritten by
  build_model): elliptic cone, friction 100 (the paper's ideal rolling needs
  |F_t|/F_n up to ~38 during the servo transients of the turning manoeuvre),
  solref timeconst 1e-6 s with the "discrete" integrator, timestep 1e-3 s.
  The hull sphere is the only colliding geom (visual geoms: contype=conaffinity=0).

  Actuators: explicit motors carry the feed-forward (T_s_in; T_p_in + gravity
  compensation, set every step by engines.mujoco.simulate), the velocity-dependent
  servo terms are MuJoCo velocity/position actuators so that the integrator
  treats their damping implicitly (see validation/engines/mujoco/stepping.py).
-->
<mujoco model="spherical_robot_equivalent">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" gravity="0 -9.81 0" integrator="discrete"
          cone="elliptic" impratio="100" noslip_iterations="0"/>

  <worldbody>
    <light pos="0 3 0" dir="0 -1 0"/>
    <!-- floor: plane normal is its local +z; rotate local z onto world +Y -->
    <geom name="floor" type="plane" size="0 0 1" euler="-1.5707963267948966 0 0"
          condim="3" friction="100 0 0" solref="1e-6 1" solimp="0.99 0.999 0.001 0.5 2" contype="1" conaffinity="1" rgba="0.8 0.8 0.8 1"/>

    <!-- body pos y = ref of Y = R_s: qpos(Y) is the absolute centre height, qpos0(Y) = R_s -->
    <body name="yoke" pos="0 0.15 0">
      <joint name="X" type="slide" axis="1 0 0"/>
      <joint name="Y" type="slide" axis="0 1 0" ref="0.15"/>
      <joint name="Z" type="slide" axis="0 0 1"/>
      <joint name="phi" type="hinge" axis="0 1 0"/>
      <joint name="theta" type="hinge" axis="1 0 0"/>
      <inertial pos="0 0 0" mass="0.4" diaginertia="0.00225 0.0045 0.00225"/>
      <geom name="yoke_vis" type="box" size="0.12 0.01 0.05" contype="0" conaffinity="0"
            mass="0" rgba="0.2 0.2 0.8 1"/>

      <body name="hull" pos="0 0 0">
        <joint name="psi" type="hinge" axis="0 0 1"/>
        <inertial pos="0 0 0" mass="0.6" diaginertia="0.009 0.009 0.009"/>
        <geom name="hull" type="sphere" size="0.15" condim="3" friction="100 0 0" solref="1e-6 1" solimp="0.99 0.999 0.001 0.5 2"
              contype="1" conaffinity="1" mass="0" rgba="0.9 0.9 0.9 0.3"/>
      </body>

      <body name="pendulum" pos="0 0 0">
        <joint name="beta" type="hinge" axis="1 0 0"/>
        <inertial pos="0 -0.09 0" mass="1.0" diaginertia="0.0027 8.1e-12 0.0027"/>
        <geom name="pendulum_vis" type="capsule" fromto="0 0 0 0 -0.09 0" size="0.01"
              contype="0" conaffinity="0" mass="0" rgba="0.8 0.2 0.2 1"/>
        <site name="pendulum_com" pos="0 -0.09 0" size="0.005"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- feed-forward / open-loop torques (explicit): T_s_in (+ nothing else), T_p_in + gravity FF -->
    <motor name="T_s_motor" joint="psi" gear="1"/>
    <motor name="T_p_motor" joint="beta" gear="1"/>
    <!-- servo feedback with velocity-dependent parts integrated implicitly (implicitfast) -->
    <velocity name="psi_dot_servo" joint="psi" kv="50"/>
    <position name="beta_servo" joint="beta" kp="400" kv="40"/>
  </actuator>
</mujoco>
