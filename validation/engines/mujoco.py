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
    YXZ decomposition of its orientation, ``G_R_Y = R_Y(phi) R_X(theta)
    R_Z(alpha)``, and their rates come from its angular velocity (the tests
    check both against the FMU's rotation matrices to 1e-12).  The FMU's
    yoke-pitch spring and damper, the generalised force
    ``Q = -k_alpha alpha - d_alpha alpha_dot`` on alpha alone, is a torque
    ``Q n`` on the yoke with n = (sin phi, 0, cos phi) / cos theta
    (yoke_pitch_axis: the axis whose torque does work on alpha and on no other
    coordinate), applied through xfrc_applied before every step.  Explicit, so
    a large damper needs a small step: on the turning manoeuvre at 0.5 ms,
    d_alpha = 30 N.m.s/rad runs and 60 diverges (simulate raises on MuJoCo's
    instability warning), k_alpha up to 2e5 N.m/rad runs.

Servo implementation (``servo=True``) -- reproduces the FMU's law
    T_s = T_s_in + k_psi_dot (psi_dot_ref - psi_dot)
    T_p = T_p_in + tau_g + k_beta (beta_ref - beta) - d_beta beta_dot
with tau_g the model's exact gravity torque about the pendulum hinge (the
generated gravity_feedforward: m_P g R_p sin(theta + beta) in the paper's
model, m_P g R_p (sin theta cos beta + cos alpha cos theta sin beta) in the
free-yoke model).
With the default gains the closed loops have time constants of ~0.3-1 ms
(d_beta / I_beta ~ 3700 1/s, k_psi_dot / I_psi ~ 1000-5000 1/s), so an explicit
velocity feedback is unstable for timesteps above ~0.5 ms.  Therefore:

* the velocity-feedback terms are MuJoCo actuators whose force depends on the
  joint velocity -- ``psi_dot_servo`` (``<velocity kv=k_psi_dot>``, ctrl =
  psi_dot_ref) and ``beta_servo`` (``<position kp=k_beta kv=d_beta>``, ctrl =
  beta_ref).  MuJoCo's implicit integrators treat d(actuator force)/d(qvel)
  implicitly, so the damping stays stable at any timestep.
* the feed-forward terms are explicit ``<motor>`` actuators whose ctrl is set
  before every single step from the current state: ``T_s_motor`` = T_s_in and
  ``T_p_motor`` = T_p_in + tau_g.  The gravity
  feed-forward is evaluated with the same state as MuJoCo's own gravity in that
  step (it cancels the pendulum's gravity torque on beta exactly).
With ``servo=False`` the servo actuators get zero gains and the motors carry
T_s_in, T_p_in only.  The reported ``T_s_applied`` / ``T_p_applied`` are MuJoCo's
actuator generalized forces on psi / beta evaluated at the sample's state,
i.e. exactly the servo law's value there.

Integrator: ``discrete`` (MuJoCo >= 3.13) is the default.  With
``implicitfast`` the sphere slips during every servo transient (0.02-0.9 m/s
for ~1 ms at t = 0, 5, 20 s of the turning manoeuvre); the slip shrinks ~70x
when k_psi_dot is made 100x smaller, consistent with the contact force being
solved in the metric M while the implicit velocity update uses M + h*D (h*D of
the servo damping is comparable to M).  The ``discrete``
integrator solves contact and implicit damping (and the position gain k_beta,
h^2 K) in one metric M + hD + h^2 K, and evaluates the contact's solref
spring-damper at the end of the step, so it is stable for any solref timeconst.

Soft-contact creep (the dominant MuJoCo error): the rolling constraint is
imposed at the acceleration level on J*qacc with the velocity feedback
aref = -b*v_slip, b = 2/(dmax*timeconst); the drift of J*qvel caused by the
changing contact Jacobian (J_dot*qvel) is only corrected by that feedback, so
a rolling, turning sphere creeps with v_slip ~ timeconst*|J_dot qvel|
(observed: slip and heading error proportional to timeconst), plus an
O(timestep) floor from integrating the equivalent model's Euler-angle hinge
chain (observed: 1e-5 m/s per 1e-4 s of timestep; the free body of the
free_yoke model has practically none, ~1e-9 m/s).  MuJoCo's default solref
(0.02, 1) turns this into degrees of heading error; ``noslip_iterations`` do
not help (they remove the regularisation slip R*f, not this drift).  Hence the
default ``ContactSettings()``: ``discrete``, solref timeconst 1e-6 (refsafe left
on: the discrete integrator then substitutes the stiffest row the step can
resolve), elliptic cone, friction 100 (ideal rolling needs |F_t|/F_n up to ~38
in the turning manoeuvre's servo transients), timestep 1 ms: the coarsest
setting of the paper's model's contact study (crosscheck.contact_study, which
measures the numbers) that meets the cross-check's bar, and so the one its
cross-check runs.  The free-yoke model's discrepancy at that contact is first
order in the step (the integrator's error: its free body hardly slips), 1.3 deg
of heading at 1 ms, so its cross-check runs the same contact at 0.5 ms, the
coarsest step of its own study that meets the bar (CROSSCHECK_CONTACT).

Sampling: every ``sample_dt`` (which must be an integer multiple of the
timestep, otherwise ``ValueError``) the state is recorded after
``mj_forward``; t = 0 and t = t_end are included.  Time is counted in integer
steps, so input discontinuities (e.g. a step at t = 5 s) happen at exactly the
same step for every run.

Initial state: the FMU model's coordinates (default all zero: at rest, upright);
X_dot and Z_dot are set from the model's rolling constraints and the centre
height is set to the static contact equilibrium (vertical acceleration zero,
found by bisection), so that the soft contact does not start with a bounce.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, fields, replace
from typing import Callable, Mapping

import mujoco
import numpy as np

from ..model import equations
from ..fmu import resources
from ..codegen import variables
from ..model.rotations import rot_x, rot_y, rot_z
from ..model.scenarios import Scenario, parameter_defaults, state_names
from ..model.trajectory import Trajectory

#: The MJCF of each FMU's model (variables.MODELS' keys): the paper's model
#: against the equivalent MuJoCo model, the free-yoke model against the physical one.
MODEL_FILES = {
    "paper": resources.mujoco_model("spherical_robot.xml"),
    "free_yoke": resources.mujoco_model("spherical_robot_free_yoke.xml"),
}
MJCF_NAMES = {"paper": "equivalent", "free_yoke": "free-yoke"}     # what the docs call them
_DEFAULTS = parameter_defaults("free_yoke")   # the paper's parameters and k_alpha, d_alpha

#: The pendulum's inertia about its own axis is zero in the paper (thin rod);
#: MuJoCo's compiler refuses a zero principal inertia ("mass and inertia of
#: moving bodies must be larger than mjMINVAL"), so this fraction of m_P R_p^2
#: is used instead.
PENDULUM_AXIAL_INERTIA_EPS = 1e-9

_INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}
if hasattr(mujoco.mjtIntegrator, "mjINT_DISCRETE"):     # MuJoCo >= 3.13
    _INTEGRATORS["discrete"] = mujoco.mjtIntegrator.mjINT_DISCRETE
_CONES = {
    "pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL,
    "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC,
}


@dataclass
class RobotParameters:
    """The FMU's parameters that MuJoCo's model takes, by the variable table's
    names and with its defaults (see the README's interface table for units).
    k_alpha, d_alpha: the free-yoke model's yoke-pitch spring and damper (the
    paper's model has no yoke pitch; its MuJoCo model ignores them)."""

    m_H: float = _DEFAULTS["m_H"]
    m_Y: float = _DEFAULTS["m_Y"]
    m_P: float = _DEFAULTS["m_P"]
    R_s: float = _DEFAULTS["R_s"]
    R_p: float = _DEFAULTS["R_p"]
    g: float = _DEFAULTS["g"]
    k_psi_dot: float = _DEFAULTS["k_psi_dot"]
    k_beta: float = _DEFAULTS["k_beta"]
    d_beta: float = _DEFAULTS["d_beta"]
    k_alpha: float = _DEFAULTS["k_alpha"]
    d_alpha: float = _DEFAULTS["d_alpha"]

    @classmethod
    def from_values(cls, values: Mapping) -> "RobotParameters":
        """From the FMU's parameter values; those MuJoCo has no use for (servo, rtol) are left out."""
        names = {f.name for f in fields(cls)}
        return cls(**{k: float(v) for k, v in values.items() if k in names})

    # -- the paper's inertia approximations -------------------------------
    @property
    def I_H(self) -> np.ndarray:
        return np.full(3, 2.0 / 3.0 * self.m_H * self.R_s**2)

    @property
    def I_Y(self) -> np.ndarray:
        return np.array([0.25, 0.5, 0.25]) * self.m_Y * self.R_s**2

    @property
    def I_P(self) -> np.ndarray:
        a = self.m_P * self.R_p**2
        return np.array([a / 3.0, PENDULUM_AXIAL_INERTIA_EPS * a, a / 3.0])

    @property
    def m_total(self) -> float:
        return self.m_H + self.m_Y + self.m_P


@dataclass
class ContactSettings:
    """Every MuJoCo setting the contact study varies.

    The defaults are the cross-check's (see the module docstring).  ``refsafe``:
    MuJoCo's safety flag (on by default); with implicit/implicitfast it clamps
    solref[0] to >= 2*timestep, with ``discrete`` it replaces rows stiffer than
    the step can resolve by the stiffest zero-restitution row.  ``friction`` =
    (sliding, torsional, rolling); with condim 3 only the sliding coefficient is
    used.
    """

    timestep: float = 1e-3
    cone: str = "elliptic"
    impratio: float = 100.0
    noslip_iterations: int = 0
    solref: tuple[float, float] = (1e-6, 1.0)
    solimp: tuple[float, float, float, float, float] = (0.99, 0.999, 0.001, 0.5, 2.0)
    friction: tuple[float, float, float] = (100.0, 0.0, 0.0)
    integrator: str = "discrete"
    solver_iterations: int = 100
    solver_tolerance: float = 1e-10
    noslip_tolerance: float = 1e-10
    refsafe: bool = True

    @classmethod
    def mujoco_default(cls, timestep: float = 2e-3, integrator: str = "implicitfast") -> "ContactSettings":
        """MuJoCo's out-of-the-box contact: pyramidal cone, solref (0.02, 1),
        solimp (0.9, 0.95, 0.001, 0.5, 2), friction (1, 0.005, 0.0001), impratio 1,
        2 ms step, tolerance 1e-8.  The integrator is implicitfast (not MuJoCo's
        default Euler) because the servo damping needs an implicit integrator."""
        return cls(timestep=timestep, cone="pyramidal", impratio=1.0, noslip_iterations=0,
                   solref=(0.02, 1.0), solimp=(0.9, 0.95, 0.001, 0.5, 2.0),
                   friction=(1.0, 0.005, 0.0001), integrator=integrator,
                   solver_iterations=100, solver_tolerance=1e-8, noslip_tolerance=1e-6)


#: The contact setting the cross-check runs for each model: the coarsest of its
#: contact study (crosscheck.contact_study) that meets the bar on the turning
#: manoeuvre (tests/test_crosscheck.py re-derives the choice).
CROSSCHECK_CONTACT = {
    "paper": ContactSettings(),
    "free_yoke": ContactSettings(timestep=5e-4),
}


# ---------------------------------------------------------------------------
# model construction
# ---------------------------------------------------------------------------

def model_key(model: str) -> str:
    """The interface's key of a model named as the CLI does (paper | free-yoke) or by its key."""
    return variables.model(model).key


def build_model(params: RobotParameters | None = None, model: str = "paper",
                contact: ContactSettings | None = None) -> mujoco.MjModel:
    """Load the model's MJCF with MjSpec and overwrite every parameter.

    Masses, inertias, sphere radius, pendulum COM offset, gravity, servo gains
    and all contact / solver options come from ``params`` and ``contact``; the
    numbers in the XML files are placeholders only.
    """
    model = model_key(model)
    p = RobotParameters() if params is None else params
    c = CROSSCHECK_CONTACT[model] if contact is None else contact
    if c.integrator not in _INTEGRATORS or c.cone not in _CONES:
        raise ValueError(f"integrator must be one of {sorted(_INTEGRATORS)} (\"discrete\" needs "
                         f"MuJoCo >= 3.13, this is {mujoco.__version__}), cone one of {sorted(_CONES)}")
    spec = mujoco.MjSpec.from_file(str(MODEL_FILES[model]))

    # options
    spec.option.gravity = [0.0, -p.g, 0.0]
    spec.option.timestep = c.timestep
    spec.option.integrator = _INTEGRATORS[c.integrator]
    spec.option.cone = _CONES[c.cone]
    spec.option.impratio = c.impratio
    spec.option.noslip_iterations = int(c.noslip_iterations)
    spec.option.noslip_tolerance = c.noslip_tolerance
    spec.option.iterations = int(c.solver_iterations)
    spec.option.tolerance = c.solver_tolerance
    if not c.refsafe:
        spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_REFSAFE)

    # bodies (all COMs at the sphere centre except the pendulum's)
    for name, mass, inertia in (("hull", p.m_H, p.I_H), ("yoke", p.m_Y, p.I_Y),
                                ("pendulum", p.m_P, p.I_P)):
        b = spec.body(name)
        b.explicitinertial = True
        b.mass = mass
        b.inertia = list(inertia)
        b.iquat = [1.0, 0.0, 0.0, 0.0]
        b.ipos = [0.0, 0.0, 0.0]
    spec.body("pendulum").ipos = [0.0, -p.R_p, 0.0]
    spec.site("pendulum_com").pos = [0.0, -p.R_p, 0.0]
    spec.geom("pendulum_vis").fromto = [0.0, 0.0, 0.0, 0.0, -p.R_p, 0.0]
    spec.geom("yoke_vis").size = [0.8 * p.R_s, 0.07 * p.R_s, 0.33 * p.R_s]

    # sphere and start height.  Equivalent: qpos(Y) = absolute centre height,
    # qpos0(Y) = R_s (body pos R_s, joint ref R_s).
    spec.geom("hull").size = [p.R_s, 0.0, 0.0]
    if model == "paper":
        spec.body("yoke").pos = [0.0, p.R_s, 0.0]
        spec.joint("Y").ref = p.R_s
    else:
        spec.body("hull").pos = [0.0, p.R_s, 0.0]

    # contact: only hull sphere and floor collide; give both the same values
    for gname in ("hull", "floor"):
        g = spec.geom(gname)
        g.condim = 3
        g.friction = list(c.friction)
        g.solref = list(c.solref)
        g.solimp = list(c.solimp)

    # servo gains (velocity-dependent parts are integrated implicitly)
    a = spec.actuator("psi_dot_servo")
    a.gainprm[0] = p.k_psi_dot
    a.biasprm[0:3] = [0.0, 0.0, -p.k_psi_dot]
    a = spec.actuator("beta_servo")
    a.gainprm[0] = p.k_beta
    a.biasprm[0:3] = [0.0, -p.k_beta, -p.d_beta]

    return spec.compile()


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


def _mat2quat(R: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R).ravel())
    return q


# ---------------------------------------------------------------------------
# state handling
# ---------------------------------------------------------------------------

def initial_keys(model: str = "paper") -> tuple[str, ...]:
    """The FMU's states but the motors' work, which MuJoCo does not integrate."""
    return tuple(name for name in state_names(model_key(model)) if name != "actuator_work")


class _Indices:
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


def _set_state(m, d, ix: _Indices, params: RobotParameters, init: Mapping[str, float], Y: float):
    """Write the FMU model's coordinates (+ centre height Y) into qpos/qvel;
    X_dot, Z_dot from the model's rolling constraints."""
    eq = equations.of(ix.model)
    s = {k: float(init.get(k, 0.0)) for k in initial_keys(ix.model)}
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
        for n, val in (("X", Xd), ("Y", 0.0), ("Z", Zd), ("phi", phid), ("theta", thd),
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
        d.qvel[b0:b0 + 3] = [Xd, 0.0, Zd]
        d.qvel[b0 + 3:b0 + 6] = RH.T @ omega_hull   # free joint: local angular velocity
        d.qvel[ix.v_psi] = psid
        d.qvel[ix.v_beta] = betad


def _vertical_acc(m, d, ix: _Indices) -> float:
    mujoco.mj_forward(m, d)
    if ix.level_yoke:
        return float(d.qacc[ix.v["Y"]])
    return float(d.qacc[ix.v_free + 1])


def _set_height(m, d, ix: _Indices, Y: float):
    if ix.level_yoke:
        d.qpos[ix.q["Y"]] = Y
    else:
        d.qpos[ix.q_free + 1] = Y


def initialize(m: mujoco.MjModel, d: mujoco.MjData, params: RobotParameters, model: str = "paper",
               initial: Mapping[str, float] | None = None, settle_height: bool = True) -> None:
    """Set the initial state; the centre height is put at static contact equilibrium."""
    ix = _Indices(m, model)
    init = dict(initial or {})
    bad = set(init) - set(initial_keys(ix.model))
    if bad:
        raise ValueError(f"unknown initial-state keys {sorted(bad)} for the {ix.model} model")
    _set_state(m, d, ix, params, init, params.R_s)
    if settle_height:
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


# ---------------------------------------------------------------------------
# simulation
# ---------------------------------------------------------------------------

_OUTPUT_KEYS = ("phi", "theta", "psi", "beta", "X", "Z", "phi_dot", "theta_dot", "psi_dot",
                "beta_dot", "X_dot", "Z_dot", "T_s_applied", "T_p_applied", "energy", "slip_speed",
                "hull_psi", "Y", "energy_full", "normal_force", "tangential_force", "slip_speed_max",
                "normal_force_min", "contact_lost_steps")
_YOKE_PITCH_KEYS = ("alpha", "alpha_dot")      # the free-yoke model's


def _zero_inputs(t: float) -> dict:
    return {}


def simulate(params: RobotParameters | None = None, t_end: float = 1.0,
             inputs: Callable[[float], Mapping[str, float]] | None = None, *,
             servo: bool = True, initial: Mapping[str, float] | None = None,
             model: str = "paper", contact: ContactSettings | None = None,
             sample_dt: float = 0.01, progress: Callable[[float], None] | None = None,
             ) -> Trajectory:
    """Simulate the robot in MuJoCo and return signals sampled every ``sample_dt``.

    params   -- RobotParameters (masses, radii, g, servo gains, yoke-pitch spring
                and damper); default RobotParameters()
    t_end    -- end time [s], an integer multiple of sample_dt
    inputs   -- callable t -> mapping with any of ``T_s``, ``T_p``, ``psi_dot_ref``,
                ``beta_ref`` (the FMU inputs; missing keys are 0), evaluated at the
                start of every step (t = n * timestep); None = all zero
    servo    -- True: the FMU's servo law (module docstring); False: T_s = T_s_in,
                T_p = T_p_in (references ignored)
    initial  -- start values of the model's states (the FMU's names: phi, theta,
                psi, beta, X, Z and their rates; the free-yoke model also alpha,
                alpha_dot), default 0 = at rest, upright; X_dot, Z_dot follow from
                the rolling constraints, the centre height is the static contact
                equilibrium
    model    -- the FMU's model: "paper" (the equivalent MJCF, the paper's
                kinematics) or "free_yoke" / "free-yoke" (the physical MJCF)
    contact  -- ContactSettings; default CROSSCHECK_CONTACT[model] (the cross-check's)
    sample_dt-- output interval, an integer multiple of contact.timestep
    progress -- optional callable(fraction in (0, 1]), called about 100 times

    Returned signals (length n+1, time = 0, sample_dt, ..., t_end):
      phi, theta, psi, beta, X, Z, phi_dot, theta_dot, psi_dot, beta_dot,
      X_dot, Z_dot            -- the FMU model's coordinates.  For free_yoke:
                                 phi, theta and alpha from the YXZ decomposition
                                 of the yoke orientation; psi, psi_dot = hull
                                 relative to yoke (the motor/servo coordinate);
                                 beta relative to the yoke; X, Z, X_dot, Z_dot of
                                 the hull centre.
      alpha, alpha_dot         -- the yoke pitch (free_yoke only)
      T_s_applied, T_p_applied -- generalized forces of the actuators on psi, beta
      energy                   -- K + V with the paper's V = m_P g y_pend_rel
                                 (datum at the sphere centre; no yoke-pitch spring)
      energy_full              -- K + V_paper + m_total g (Y - R_s): includes the
                                 potential of the centre height (soft contact)
      slip_speed               -- |v_centre + w_hull x (p_contact - centre)|
      hull_psi                 -- hull's own YXZ third angle (= psi + alpha)
      Y                        -- centre height
      normal_force, tangential_force -- contact force components on the hull [N]
      slip_speed_max, normal_force_min -- max slip / min normal force over every
                                 step of the interval ending at the sample (the
                                 samples alone miss ~1 ms servo transients)
      contact_lost_steps       -- steps of that interval without contact force
    Its ``info``: ``wall_time_s`` and ``steps`` (MuJoCo steps).
    """
    model = model_key(model)
    params = RobotParameters() if params is None else params
    contact = CROSSCHECK_CONTACT[model] if contact is None else contact
    if inputs is None:
        inputs = _zero_inputs
    p = params if servo else replace(params, k_psi_dot=0.0, k_beta=0.0, d_beta=0.0)
    m = build_model(p, model, contact)
    d = mujoco.MjData(m)
    ix = _Indices(m, model)
    level_yoke = ix.level_yoke
    eq = equations.of(model)

    dt = m.opt.timestep
    nsub = int(round(sample_dt / dt))
    if nsub < 1 or abs(nsub * dt - sample_dt) > 1e-9 * sample_dt:
        raise ValueError(f"sample_dt={sample_dt} is not an integer multiple of timestep={dt}")
    nsamp = int(round(t_end / sample_dt))
    if abs(nsamp * sample_dt - t_end) > 1e-9 * max(1.0, t_end):
        raise ValueError(f"t_end={t_end} is not an integer multiple of sample_dt={sample_dt}")

    initialize(m, d, params, model, initial)
    keys = _OUTPUT_KEYS if level_yoke else _OUTPUT_KEYS + _YOKE_PITCH_KEYS
    out = {k: np.zeros(nsamp + 1) for k in keys}

    by_name = vars(params)  # the generated feed-forward reads m_P, g, R_p by name
    qpos, qvel, ctrl = d.qpos, d.qvel, d.ctrl
    a_Ts, a_Tp, a_psi, a_beta = ix.a_Ts, ix.a_Tp, ix.a_psi, ix.a_beta
    q_beta = ix.q_beta
    if level_yoke:
        q_theta = ix.q["theta"]
    else:
        qf, vf, q_psi, v_psi = ix.q_free, ix.v_free, ix.q_psi, ix.v_psi
        k_alpha, d_alpha = params.k_alpha, params.d_alpha
        spring = k_alpha != 0.0 or d_alpha != 0.0
        yoke_torque = d.xfrc_applied[ix.yoke, 3:6]
        R_hull = np.zeros(9)
    sin, cos, asin, atan2 = math.sin, math.cos, math.asin, math.atan2
    two_pi = 2.0 * math.pi
    # the yoke pitch unwrapped from call to call (atan2 gives it in (-pi, pi]),
    # so that the spring sees the FMU's continuous alpha
    alpha_last = [float((initial or {}).get("alpha", 0.0))]

    def yoke_angles():
        """theta, alpha and the yoke's R02, R22 from qpos (MuJoCo's body frames
        are those of the previous step until mj_step's own forward pass)."""
        # yoke quaternion = hull quaternion * (rotation by -psi about z)
        w0, x0, y0, z0 = qpos[qf + 3], qpos[qf + 4], qpos[qf + 5], qpos[qf + 6]
        h = 0.5 * qpos[q_psi]
        c, s = cos(h), -sin(h)
        w = w0 * c - z0 * s
        x = x0 * c + y0 * s
        y = y0 * c - x0 * s
        z = z0 * c + w0 * s
        st = 2.0 * (w * x - y * z)          # sin(theta) = -R[1,2]
        theta = asin(st if -1.0 < st < 1.0 else (1.0 if st > 0 else -1.0))
        raw = atan2(2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z))
        alpha = raw + two_pi * round((alpha_last[0] - raw) / two_pi)
        alpha_last[0] = alpha
        return theta, alpha, 2.0 * (x * z + w * y), 1.0 - 2.0 * (x * x + y * y)

    def set_controls(t: float):
        u = inputs(t)
        Ts = float(u.get("T_s", 0.0))
        Tp = float(u.get("T_p", 0.0))
        if not level_yoke and (servo or spring):
            theta, alpha, R02, R22 = yoke_angles()
        if servo:
            beta = qpos[q_beta]
            # the exact gravity torque about the pendulum hinge (phi, psi do not enter)
            if level_yoke:
                Tp += eq.gravity_feedforward(by_name, (0.0, qpos[q_theta], 0.0, beta))
            else:
                Tp += eq.gravity_feedforward(by_name, (0.0, theta, alpha, 0.0, beta))
            ctrl[a_psi] = float(u.get("psi_dot_ref", 0.0))
            ctrl[a_beta] = float(u.get("beta_ref", 0.0))
        ctrl[a_Ts] = Ts
        ctrl[a_Tp] = Tp
        if not level_yoke and spring:
            # alpha_dot = n . omega_yoke, omega_yoke = R_hull (omega_hull_local - psi_dot e_z)
            nx, _, nz = yoke_pitch_axis(R02, R22)
            mujoco.mju_quat2Mat(R_hull, qpos[qf + 3:qf + 7])
            wx, wy, wz = qvel[vf + 3], qvel[vf + 4], qvel[vf + 5] - qvel[v_psi]
            alpha_dot = (nx * (R_hull[0] * wx + R_hull[1] * wy + R_hull[2] * wz)
                         + nz * (R_hull[6] * wx + R_hull[7] * wy + R_hull[8] * wz))
            tau = -k_alpha * alpha - d_alpha * alpha_dot
            yoke_torque[0], yoke_torque[1], yoke_torque[2] = tau * nx, 0.0, tau * nz

    omega = np.zeros(6)
    K_tmp = np.zeros(m.nv)
    R_s, g = params.R_s, params.g
    m_tot = params.m_total

    def record(k: int, t: float):
        set_controls(t)
        mujoco.mj_forward(m, d)
        if level_yoke:
            qa, va = ix.q, ix.v
            phi, theta = qpos[qa["phi"]], qpos[qa["theta"]]
            phid, thd = qvel[va["phi"]], qvel[va["theta"]]
        else:
            phi, theta, alpha = yxz_angles(d.xmat[ix.yoke].reshape(3, 3))
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, ix.yoke, omega, 0)
            phid, thd, alphad = yxz_rates(phi, theta, omega[:3])
            out["alpha"][k], out["alpha_dot"][k] = alpha, alphad
        out["phi"][k], out["theta"][k] = phi, theta
        out["phi_dot"][k], out["theta_dot"][k] = phid, thd
        out["psi"][k] = qpos[ix.q_psi]
        out["psi_dot"][k] = qvel[ix.v_psi]
        out["beta"][k] = qpos[ix.q_beta]
        out["beta_dot"][k] = qvel[ix.v_beta]
        out["hull_psi"][k] = yxz_angles(d.xmat[ix.hull].reshape(3, 3))[2]
        centre = d.xpos[ix.hull].copy()
        out["X"][k], out["Y"][k], out["Z"][k] = centre
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, ix.hull, omega, 0)
        w_h, v_c = omega[:3].copy(), omega[3:].copy()
        out["X_dot"][k], out["Z_dot"][k] = v_c[0], v_c[2]
        out["T_s_applied"][k] = d.qfrc_actuator[ix.v_psi]
        out["T_p_applied"][k] = d.qfrc_actuator[ix.v_beta]
        # energy
        mujoco.mj_mulM(m, d, K_tmp, qvel)
        K = 0.5 * float(np.dot(qvel, K_tmp))
        V = params.m_P * g * (d.xipos[ix.pend][1] - centre[1])
        out["energy"][k] = K + V
        out["energy_full"][k] = K + V + m_tot * g * (centre[1] - R_s)
        # slip at the contact point
        pc = None
        fn = ft = 0.0
        for i in range(d.ncon):
            con = d.contact[i]
            if {con.geom1, con.geom2} == {ix.floor_geom, ix.hull_geom}:
                pc = con.pos.copy()
                f6 = np.zeros(6)
                mujoco.mj_contactForce(m, d, i, f6)
                fn = f6[0]
                ft = math.hypot(f6[1], f6[2])
                break
        if pc is None:
            pc = centre - np.array([0.0, R_s, 0.0])
        out["slip_speed"][k] = float(np.linalg.norm(v_c + np.cross(w_h, pc - centre)))
        out["normal_force"][k] = fn
        out["tangential_force"][k] = ft

    # per-step contact monitor.  The hull-floor contact is the only constraint of
    # the models, so its rows are efc rows 0..: elliptic = (normal, t1, t2),
    # pyramidal = 4 edges J_n +- mu J_t.  mj_step leaves efc_vel / efc_force of
    # the state at the start of the step, i.e. every step's state is seen once.
    elliptic = m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    mu = float(m.geom_friction[ix.hull_geom, 0])
    inv2mu = 1.0 / (2.0 * mu)
    hypot = math.hypot

    def monitor():
        if d.nefc == 0:
            return -1.0, 0.0
        ev, ef = d.efc_vel, d.efc_force
        if elliptic:
            return hypot(ev[1], ev[2]), ef[0]
        return hypot(ev[0] - ev[1], ev[2] - ev[3]) * inv2mu, ef[0] + ef[1] + ef[2] + ef[3]

    bad_qacc = mujoco.mjtWarning.mjWARN_BADQACC
    t0 = time.perf_counter()
    step = mujoco.mj_step
    record(0, 0.0)
    out["slip_speed_max"][0] = out["slip_speed"][0]
    out["normal_force_min"][0] = out["normal_force"][0]
    n = 0
    report_every = max(1, nsamp // 100)
    for k in range(1, nsamp + 1):
        smax, fmin, lost = 0.0, math.inf, 0
        for _ in range(nsub):
            set_controls(n * dt)
            step(m, d)
            n += 1
            sl, fn = monitor()
            if sl < 0.0 or fn <= 0.0:
                lost += 1
            if sl > smax:
                smax = sl
            if fn < fmin:
                fmin = fn
        if d.warning[bad_qacc].number:
            raise RuntimeError(f"MuJoCo's simulation became unstable before t = {n * dt:g} s (its "
                               "accelerations were not finite and it reset the state)")
        record(k, n * dt)
        out["slip_speed_max"][k] = max(smax, out["slip_speed"][k])
        out["normal_force_min"][k] = min(fmin, out["normal_force"][k])
        out["contact_lost_steps"][k] = lost
        if progress is not None and (k % report_every == 0 or k == nsamp):
            progress(k / nsamp)

    def unwrap_to(x: np.ndarray, x0: float) -> np.ndarray:   # continuous, x[0] near x0
        x = np.unwrap(x)
        return x + two_pi * round((x0 - x[0]) / two_pi)

    alpha0 = 0.0
    if not level_yoke:
        out["phi"] = unwrap_to(out["phi"], float((initial or {}).get("phi", 0.0)))
        out["alpha"] = unwrap_to(out["alpha"], float((initial or {}).get("alpha", 0.0)))
        alpha0 = out["alpha"][0]
    out["hull_psi"] = unwrap_to(out["hull_psi"], out["psi"][0] + alpha0)
    # k * sample_dt is the time of sample k up to rounding (it is k * nsub steps)
    return Trajectory(np.arange(nsamp + 1) * sample_dt, out,
                      {"wall_time_s": time.perf_counter() - t0, "steps": n})


def simulate_scenario(scenario: Scenario, params: Mapping | None = None, model: str = "paper",
                      **options) -> Trajectory:
    """simulate() on a scenario with the model's FMU parameter values (the
    scenario's with `params` over them); options: those of simulate()."""
    model = model_key(model)
    values = scenario.with_parameters(dict(params or {}), model=model)
    return simulate(RobotParameters.from_values(values), scenario.t_end, scenario.inputs_at,
                    servo=bool(values["servo"]), initial=scenario.initial, model=model, **options)
