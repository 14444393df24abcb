"""MuJoCo, the cross-check's independent engine, on the models of mujoco_model/.

Two MuJoCo models live in ``mujoco_model/``, one for each FMU's model (the
``model`` argument, variables.MODELS' keys):

``paper``: the equivalent model (``spherical_robot.xml``)
    The paper's own kinematics: a yoke body with slide joints X, Y (vertical,
    free: the floor carries the weight), Z along the world axes, a hinge ``phi``
    about the world vertical Y and a hinge ``theta`` about the yoke x axis.
    MuJoCo composes the joints of one body in the order they are listed, each
    about the axis already rotated by the previous ones, so the yoke rotation is
    ``G_R_Y = R_Y(phi) R_X(theta)`` (checked numerically in the tests).  Hull
    (hinge ``psi`` about the yoke z axis) and pendulum (hinge ``beta`` about the
    yoke x axis, COM at (0, -R_p, 0)) are children of the yoke.  Hence MuJoCo's
    qpos/qvel of phi, theta, psi, beta ARE the paper's coordinates and only the
    contact (MuJoCo's soft frictional contact instead of the paper's ideal
    rolling constraints) differs from the paper's model.

``free_yoke``: the free-yoke model (``spherical_robot_free_yoke.xml``)
    The physical system, the SphericalRobotFreeYoke FMU's: the hull is a free
    body, the yoke hangs on the hinge ``psi`` about the drive axis (axis
    (0,0,-1), so that the joint coordinate is the rotation of the hull relative
    to the yoke, the FMU's psi: G_R_H = G_R_Y R_Z(psi)), and the pendulum on
    hinge ``beta`` (G_R_P = G_R_Y R_X(beta)).  The yoke may pitch about the
    drive axis, which the paper forbids; the FMU's phi, theta, alpha are the
    YXZ decomposition of its orientation and their rates come from its angular
    velocity (the tests check both against the FMU's rotation matrices to
    1e-12); the FMU's yoke-pitch spring and damper are a torque on the yoke.

The parts:

- ``mjcf``: model building -- the MJCF through MjSpec, RobotParameters,
  ContactSettings (and why the cross-check's are what they are), CROSSCHECK_CONTACT
- ``kinematics``: the FMU's coordinates from MuJoCo's (YXZ angles and rates, the
  yoke-pitch axis) and the initial state
- ``stepping``: the runner -- simulate, simulate_scenario (and run_scenario, the
  engines' contract), the servo's implementation, time_mj_step (its baseline)
- ``control``: the runner's control law, MuJoCo's control callback in C
"""
import mujoco        # the library, which crosscheck.report and crosscheck.overview take from here

from . import control, kinematics, mjcf, stepping

from .kinematics import (Indices, initial_keys, initialize, yoke_pitch_axis, yxz_angles, yxz_rate_axes,
                         yxz_rates)
from .mjcf import (CONES, CROSSCHECK_CONTACT, INTEGRATORS, MJCF_NAMES, MODEL_FILES, PENDULUM_AXIAL_INERTIA_EPS,
                   ContactSettings, RobotParameters, build_model, build_spec, model_key)
from .stepping import run_scenario, simulate, simulate_scenario
