"""Kinematics: the FMU's coordinates in MuJoCo's terms and back.

``paper`` (the equivalent MJCF): the hinge qpos/qvel of phi, theta, psi, beta
ARE the paper's coordinates.

``free_yoke``: the FMU's phi, theta, alpha are the YXZ decomposition of the
yoke's orientation, ``G_R_Y = R_Y(phi) R_X(theta) R_Z(alpha)``, their rates
come from its angular velocity (yxz_rates); psi is the hull relative to the
yoke, beta the pendulum relative to the yoke.  The FMU's yoke-pitch spring
and damper act on alpha alone, through a torque about yoke_pitch_axis.

Initial state: the FMU model's coordinates (default all zero: at rest,
upright); X_dot and Z_dot are set from the model's rolling constraints and the
centre height is set to the static contact equilibrium (vertical acceleration
zero, found by bisection), so that the soft contact does not start with a
bounce.
"""
from __future__ import annotations

import math
from typing import Mapping

import mujoco
import numpy as np

from ...model import equations, floor
from ...model.rotations import rot_x, rot_y, rot_z
from ...model.scenarios import state_names
from .mjcf import RobotParameters, model_key


# ---------------------------------------------------------------------------
# rotations
# ---------------------------------------------------------------------------

def yxz_angles(R: np.ndarray) -> tuple[float, float, float]:
    """(phi, theta, alpha) with R = R_Y(phi) R_X(theta) R_Z(alpha)."""
    theta = math.asin(max(-1.0, min(1.0, -R[1, 2])))
    phi = math.atan2(R[0, 2], R[2, 2])
    alpha = math.atan2(R[1, 0], R[1, 1])
    return phi, theta, alpha


def yxz_rates(phi: float, theta: float, omega_world: np.ndarray) -> np.ndarray:
    """(phi_dot, theta_dot, alpha_dot) from a world angular velocity."""
    return np.linalg.solve(yxz_rate_axes(phi, theta), omega_world)


def yxz_rate_axes(phi: float, theta: float) -> np.ndarray:
    """A with omega_world = A (phi_dot, theta_dot, alpha_dot) for R_Y(phi) R_X(theta) R_Z(alpha):
    its columns are the world vertical, R_Y(phi) e_x and the drive axis R_Y(phi) R_X(theta) e_z."""
    return np.column_stack(([0.0, 1.0, 0.0],
                            [math.cos(phi), 0.0, -math.sin(phi)],
                            [math.sin(phi) * math.cos(theta), -math.sin(theta), math.cos(phi) * math.cos(theta)]))


def yoke_pitch_axis(R02: float, R22: float) -> tuple[float, float, float]:
    """The world torque axis n of the free-yoke model's generalised force on alpha.

    The FMU adds Q = -k_alpha alpha - d_alpha alpha_dot to the alpha row alone:
    a torque about the drive axis between the yoke and the level frame
    R_Y(phi) R_X(theta), whose reaction on that frame cancels the part of the
    torque that would act on phi.  A torque Q n on the yoke has the virtual power
    Q n . omega_yoke, so it is that generalised force exactly when n . A = (0, 0, 1)
    (A = yxz_rate_axes): n is perpendicular to the vertical and to R_Y(phi) e_x
    and n . z_Y = 1, n = (sin phi, 0, cos phi) / cos theta, horizontal.  From
    the yoke's R = R_Y R_X R_Z(alpha): R02 = sin phi cos theta, R22 = cos phi cos theta."""
    c2 = R02 * R02 + R22 * R22                       # cos^2 theta
    return R02 / c2, 0.0, R22 / c2


# -- the same, vectorised over samples (the runner's signals from its records) --

def quat_to_mat(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (n, 3, 3) of unit quaternions (n, 4) (w, x, y, z), with
    mju_quat2Mat's expressions, so that they are MuJoCo's xmat to the last bit."""
    w, x, y, z = q.T
    q00, q01, q02, q03 = w * w, w * x, w * y, w * z
    q11, q12, q13 = x * x, x * y, x * z
    q22, q23, q33 = y * y, y * z, z * z
    R = np.empty((len(q), 3, 3))
    R[:, 0, 0] = q00 + q11 - q22 - q33
    R[:, 1, 1] = q00 - q11 + q22 - q33
    R[:, 2, 2] = q00 - q11 - q22 + q33
    R[:, 0, 1] = 2 * (q12 - q03)
    R[:, 0, 2] = 2 * (q13 + q02)
    R[:, 1, 0] = 2 * (q12 + q03)
    R[:, 1, 2] = 2 * (q23 - q01)
    R[:, 2, 0] = 2 * (q13 - q02)
    R[:, 2, 1] = 2 * (q23 + q01)
    return R


def yxz_angles_of(R: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """yxz_angles of each of the matrices R (n, 3, 3): (phi, theta, alpha), each (n,)."""
    theta = np.arcsin(np.clip(-R[:, 1, 2], -1.0, 1.0))
    return np.arctan2(R[:, 0, 2], R[:, 2, 2]), theta, np.arctan2(R[:, 1, 0], R[:, 1, 1])


def yxz_rates_of(phi: np.ndarray, theta: np.ndarray, omega_world: np.ndarray) -> tuple[np.ndarray, ...]:
    """yxz_rates of each sample: (phi_dot, theta_dot, alpha_dot) from world angular
    velocities (n, 3), solving omega = A (phi_dot, theta_dot, alpha_dot) (A =
    yxz_rate_axes) in closed form: its x and z rows give theta_dot and alpha_dot, its y
    row phi_dot."""
    sp, cp, st, ct = np.sin(phi), np.cos(phi), np.sin(theta), np.cos(theta)
    wx, wy, wz = omega_world.T
    alpha_dot = (sp * wx + cp * wz) / ct
    return wy + st * alpha_dot, cp * wx - sp * wz, alpha_dot


def _mat2quat(R: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R).ravel())
    return q


# ---------------------------------------------------------------------------
# state handling
# ---------------------------------------------------------------------------

#: the Coulomb floor's start values MuJoCo takes too: the hull centre's height and vertical speed
#: (a robot dropped onto the floor)
DROP_KEYS = ("Y", "Y_dot")


def initial_keys(model: str = "paper") -> tuple[str, ...]:
    """The FMU's states but the motors' work, which MuJoCo does not integrate, and DROP_KEYS."""
    return tuple(name for name in state_names(model_key(model)) if name != "actuator_work") + DROP_KEYS


class Indices:
    """Where a model's joints, bodies, geoms and actuators are in MuJoCo's arrays."""

    def __init__(self, m: mujoco.MjModel, model: str):
        self.model = model_key(model)
        self.level_yoke = self.model == "paper"
        j = lambda n: m.joint(n)
        self.hull = m.body("hull").id
        self.yoke = m.body("yoke").id
        self.pend = m.body("pendulum").id
        self.floor_geom = m.geom("floor").id
        self.hull_geom = m.geom("hull").id
        self.q_psi, self.v_psi = int(j("psi").qposadr[0]), int(j("psi").dofadr[0])
        self.q_beta, self.v_beta = int(j("beta").qposadr[0]), int(j("beta").dofadr[0])
        if self.level_yoke:
            self.q = {n: int(j(n).qposadr[0]) for n in ("X", "Y", "Z", "phi", "theta", "psi", "beta")}
            self.v = {n: int(j(n).dofadr[0]) for n in ("X", "Y", "Z", "phi", "theta", "psi", "beta")}
        else:
            self.q_free = int(j("hull_free").qposadr[0])
            self.v_free = int(j("hull_free").dofadr[0])
        self.a_Ts = m.actuator("T_s_motor").id
        self.a_Tp = m.actuator("T_p_motor").id
        self.a_psi = m.actuator("psi_dot_servo").id
        self.a_beta = m.actuator("beta_servo").id


def _set_state(m, d, ix: Indices, params: RobotParameters, init: Mapping[str, float], Y: float):
    """Write the FMU model's coordinates (+ centre height Y, vertical speed init's Y_dot) into
    qpos/qvel; X_dot, Z_dot from the model's rolling constraints (the Coulomb FMUs' zero slip)."""
    eq = equations.of(ix.model)
    s = {k: float(init.get(k, 0.0)) for k in initial_keys(ix.model)}
    Y_dot = s["Y_dot"]
    q = tuple(s[n] for n in eq.ANGLES)
    u = tuple(s[n] for n in eq.RATES)
    Xd, Zd = (float(v) for v in eq.rolling(vars(params), q, u))
    phi, th, psi, beta = s["phi"], s["theta"], s["psi"], s["beta"]
    phid, thd, psid, betad = s["phi_dot"], s["theta_dot"], s["psi_dot"], s["beta_dot"]
    mujoco.mj_resetData(m, d)
    if ix.level_yoke:
        qa, va = ix.q, ix.v
        for n, val in (("X", s["X"]), ("Y", Y), ("Z", s["Z"]), ("phi", phi), ("theta", th),
                       ("psi", psi), ("beta", beta)):
            d.qpos[qa[n]] = val
        for n, val in (("X", Xd), ("Y", Y_dot), ("Z", Zd), ("phi", phid), ("theta", thd),
                       ("psi", psid), ("beta", betad)):
            d.qvel[va[n]] = val
    else:
        RY = rot_y(phi) @ rot_x(th) @ rot_z(s["alpha"])        # yoke
        RH = RY @ rot_z(psi)                                   # hull
        a0, b0 = ix.q_free, ix.v_free
        d.qpos[a0:a0 + 3] = [s["X"], Y, s["Z"]]
        d.qpos[a0 + 3:a0 + 7] = _mat2quat(RH)
        d.qpos[ix.q_psi] = psi
        d.qpos[ix.q_beta] = beta
        omega_yoke = yxz_rate_axes(phi, th) @ [phid, thd, s["alpha_dot"]]
        omega_hull = omega_yoke + psid * RY[:, 2]
        d.qvel[b0:b0 + 3] = [Xd, Y_dot, Zd]
        d.qvel[b0 + 3:b0 + 6] = RH.T @ omega_hull   # free joint: local angular velocity
        d.qvel[ix.v_psi] = psid
        d.qvel[ix.v_beta] = betad


def _vertical_acc(m, d, ix: Indices) -> float:
    mujoco.mj_forward(m, d)
    if ix.level_yoke:
        return float(d.qacc[ix.v["Y"]])
    return float(d.qacc[ix.v_free + 1])


def _set_height(m, d, ix: Indices, Y: float):
    if ix.level_yoke:
        d.qpos[ix.q["Y"]] = Y
    else:
        d.qpos[ix.q_free + 1] = Y


def initialize(m: mujoco.MjModel, d: mujoco.MjData, params: RobotParameters, model: str = "paper",
               initial: Mapping[str, float] | None = None, settle_height: bool = True) -> None:
    """Set the initial state; the centre height is put at static contact equilibrium, or at
    initial's Y where that is above the floor (R_s: a drop, the contact's soft equilibrium
    below it left to the landing)."""
    ix = Indices(m, model)
    init = dict(initial or {})
    bad = set(init) - set(initial_keys(ix.model))
    if bad:
        raise ValueError(f"unknown initial-state keys {sorted(bad)} for the {ix.model} model "
                         f"(it has {list(initial_keys(ix.model))})")
    Y = floor.start_height(init, params.R_s)
    dropped = Y > params.R_s
    _set_state(m, d, ix, params, init, Y)
    if settle_height and not dropped:
        lo, hi = params.R_s - 0.02 * params.R_s, params.R_s + 1e-9   # acc>0 at lo, <0 at hi
        _set_height(m, d, ix, lo)
        if _vertical_acc(m, d, ix) > 0.0:
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                _set_height(m, d, ix, mid)
                if _vertical_acc(m, d, ix) > 0.0:
                    lo = mid
                else:
                    hi = mid
            _set_height(m, d, ix, 0.5 * (lo + hi))
    mujoco.mj_forward(m, d)
