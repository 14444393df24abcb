"""MuJoCo side of the cross-check for the pendulum-actuated spherical robot.

Two MuJoCo models live in ``mujoco_model/``:

``equivalent`` (``spherical_robot.xml``)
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

``free_yoke`` (``spherical_robot_free_yoke.xml``)
    The physical system: the hull is a free body, the yoke hangs on the hinge
    ``psi`` about the drive axis (axis (0,0,-1), so that the joint coordinate is
    the rotation of the hull relative to the yoke, as the paper's psi), and the
    pendulum on hinge ``beta``.  The yoke may pitch about the drive axis, which
    the paper forbids.  Its orientation is decomposed as
    ``G_R_Yoke = R_Y(phi) R_X(theta) R_Z(yoke_pitch)``.

Servo implementation (``servo=True``) -- reproduces the FMU's law
    T_s = T_s_in + k_psi_dot (psi_dot_ref - psi_dot)
    T_p = T_p_in + m_P g R_p sin(theta + beta) + k_beta (beta_ref - beta) - d_beta beta_dot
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
  ``T_p_motor`` = T_p_in + m_P g R_p sin(theta + beta).  The gravity
  feed-forward is evaluated with the same state as MuJoCo's own gravity in that
  step (in the equivalent model it cancels the pendulum's gravity torque on
  beta exactly).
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
recommended default: ``discrete``, solref timeconst 1e-6 (refsafe left on: the
discrete integrator then substitutes the stiffest row the step can resolve),
elliptic cone, friction 100 (ideal rolling needs |F_t|/F_n up to ~38 in the
turning manoeuvre's servo transients), timestep 1e-4.  See
``turning_convergence_study`` for the numbers.

Sampling: every ``sample_dt`` (which must be an integer multiple of the
timestep, otherwise ``ValueError``) the state is recorded after
``mj_forward``; t = 0 and t = t_end are included.  Time is counted in integer
steps, so input discontinuities (e.g. a step at t = 5 s) happen at exactly the
same step for every run.

Initial state: the paper's coordinates (default all zero: at rest, upright);
X_dot and Z_dot are set from the paper's rolling constraints and the centre
height is set to the static contact equilibrium (vertical acceleration zero,
found by bisection), so that the soft contact does not start with a bounce.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from typing import Callable, Mapping

import mujoco
import numpy as np

from .equations import paper as eq
from . import resources
from .rotations import rot_x, rot_y, rot_z  # noqa: F401  (part of this module's API)

MODEL_FILES = {
    "equivalent": resources.mujoco_model("spherical_robot.xml"),
    "free_yoke": resources.mujoco_model("spherical_robot_free_yoke.xml"),
}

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
    """Physical parameters and servo gains; names follow the paper and the FMU."""

    m_H: float = 0.6   # hull mass [kg]
    m_Y: float = 0.4   # yoke mass [kg]
    m_P: float = 1.0   # pendulum mass [kg]
    R_s: float = 0.15  # sphere radius [m]
    R_p: float = 0.09  # pendulum COM distance from the centre [m]
    g: float = 9.81    # gravity [m/s^2]
    k_psi_dot: float = 50.0  # speed servo gain [N m s/rad]
    k_beta: float = 400.0    # pendulum servo stiffness [N m/rad]
    d_beta: float = 40.0     # pendulum servo damping [N m s/rad]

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
    """Every MuJoCo setting varied by the convergence study.

    Defaults = the recommended "converged" settings (see the module docstring
    and ``turning_convergence_study``).  ``refsafe``: MuJoCo's safety flag (on
    by default); with implicit/implicitfast it clamps solref[0] to >= 2*timestep,
    with ``discrete`` it replaces rows stiffer than the step can resolve by the
    stiffest zero-restitution row.  ``friction`` = (sliding, torsional, rolling);
    with condim 3 only the sliding coefficient is used.
    """

    timestep: float = 1e-4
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


# ---------------------------------------------------------------------------
# model construction
# ---------------------------------------------------------------------------

def build_model(params: RobotParameters | None = None, variant: str = "equivalent",
                contact: ContactSettings | None = None) -> mujoco.MjModel:
    """Load the variant's XML with MjSpec and overwrite every parameter.

    Masses, inertias, sphere radius, pendulum COM offset, gravity, servo gains
    and all contact / solver options come from ``params`` and ``contact``; the
    numbers in the XML files are placeholders only.
    """
    if variant not in MODEL_FILES:
        raise ValueError(f"unknown variant {variant!r}; use one of {sorted(MODEL_FILES)}")
    p = RobotParameters() if params is None else params
    c = ContactSettings() if contact is None else contact
    if c.integrator not in _INTEGRATORS or c.cone not in _CONES:
        raise ValueError(f"integrator must be one of {sorted(_INTEGRATORS)} (\"discrete\" needs "
                         f"MuJoCo >= 3.13, this is {mujoco.__version__}), cone one of {sorted(_CONES)}")
    spec = mujoco.MjSpec.from_file(str(MODEL_FILES[variant]))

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
    if variant == "equivalent":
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
    """(phi, theta, pitch) with R = R_Y(phi) R_X(theta) R_Z(pitch)."""
    theta = math.asin(max(-1.0, min(1.0, -R[1, 2])))
    phi = math.atan2(R[0, 2], R[2, 2])
    pitch = math.atan2(R[1, 0], R[1, 1])
    return phi, theta, pitch


def yxz_rates(phi: float, theta: float, omega_world: np.ndarray) -> np.ndarray:
    """(phi_dot, theta_dot, pitch_dot) from a world angular velocity."""
    A = np.column_stack(([0.0, 1.0, 0.0],
                         [math.cos(phi), 0.0, -math.sin(phi)],
                         [math.sin(phi) * math.cos(theta), -math.sin(theta), math.cos(phi) * math.cos(theta)]))
    return np.linalg.solve(A, omega_world)


def _mat2quat(R: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R).ravel())
    return q


# ---------------------------------------------------------------------------
# state handling
# ---------------------------------------------------------------------------

_INITIAL_KEYS = ("phi", "theta", "psi", "beta", "X", "Z",
                 "phi_dot", "theta_dot", "psi_dot", "beta_dot")


class _Indices:
    def __init__(self, m: mujoco.MjModel, variant: str):
        self.variant = variant
        j = lambda n: m.joint(n)
        self.hull = m.body("hull").id
        self.yoke = m.body("yoke").id
        self.pend = m.body("pendulum").id
        self.floor_geom = m.geom("floor").id
        self.hull_geom = m.geom("hull").id
        self.q_psi, self.v_psi = int(j("psi").qposadr[0]), int(j("psi").dofadr[0])
        self.q_beta, self.v_beta = int(j("beta").qposadr[0]), int(j("beta").dofadr[0])
        if variant == "equivalent":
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
    """Write the paper's coordinates (+ centre height Y) into qpos/qvel."""
    s = {k: float(init.get(k, 0.0)) for k in _INITIAL_KEYS}
    phi, th, psi, beta = s["phi"], s["theta"], s["psi"], s["beta"]
    phid, thd, psid, betad = s["phi_dot"], s["theta_dot"], s["psi_dot"], s["beta_dot"]
    R = params.R_s
    Xd = R * (thd * math.sin(phi) - psid * math.cos(phi) * math.cos(th))
    Zd = R * (thd * math.cos(phi) + psid * math.sin(phi) * math.cos(th))
    mujoco.mj_resetData(m, d)
    if ix.variant == "equivalent":
        q, v = ix.q, ix.v
        for n, val in (("X", s["X"]), ("Y", Y), ("Z", s["Z"]), ("phi", phi), ("theta", th),
                       ("psi", psi), ("beta", beta)):
            d.qpos[q[n]] = val
        for n, val in (("X", Xd), ("Y", 0.0), ("Z", Zd), ("phi", phid), ("theta", thd),
                       ("psi", psid), ("beta", betad)):
            d.qvel[v[n]] = val
    else:
        RY = rot_y(phi) @ rot_x(th)           # yoke, pitch 0
        RH = RY @ rot_z(psi)                  # hull
        a0, b0 = ix.q_free, ix.v_free
        d.qpos[a0:a0 + 3] = [s["X"], Y, s["Z"]]
        d.qpos[a0 + 3:a0 + 7] = _mat2quat(RH)
        d.qpos[ix.q_psi] = psi
        d.qpos[ix.q_beta] = beta
        omega_yoke = (np.array([0.0, phid, 0.0]) + thd * np.array([math.cos(phi), 0.0, -math.sin(phi)]))
        omega_hull = omega_yoke + psid * RY[:, 2]
        d.qvel[b0:b0 + 3] = [Xd, 0.0, Zd]
        d.qvel[b0 + 3:b0 + 6] = RH.T @ omega_hull   # free joint: local angular velocity
        d.qvel[ix.v_psi] = psid
        d.qvel[ix.v_beta] = betad


def _vertical_acc(m, d, ix: _Indices) -> float:
    mujoco.mj_forward(m, d)
    if ix.variant == "equivalent":
        return float(d.qacc[ix.v["Y"]])
    return float(d.qacc[ix.v_free + 1])


def _set_height(m, d, ix: _Indices, Y: float):
    if ix.variant == "equivalent":
        d.qpos[ix.q["Y"]] = Y
    else:
        d.qpos[ix.q_free + 1] = Y


def initialize(m: mujoco.MjModel, d: mujoco.MjData, params: RobotParameters, variant: str,
               initial: Mapping[str, float] | None = None, settle_height: bool = True) -> None:
    """Set the initial state; the centre height is put at static contact equilibrium."""
    ix = _Indices(m, variant)
    init = dict(initial or {})
    bad = set(init) - set(_INITIAL_KEYS)
    if bad:
        raise ValueError(f"unknown initial-state keys {sorted(bad)}")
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

_OUTPUT_KEYS = ("t", "phi", "theta", "psi", "beta", "X", "Z", "phi_dot", "theta_dot", "psi_dot",
                "beta_dot", "X_dot", "Z_dot", "T_s_applied", "T_p_applied", "energy", "slip_speed",
                "yoke_pitch", "yoke_pitch_dot", "hull_psi", "Y", "energy_full", "normal_force",
                "tangential_force", "slip_speed_max", "normal_force_min", "contact_lost_steps")


def _zero_inputs(t: float) -> dict:
    return {}


def simulate(params: RobotParameters | None = None, t_end: float = 1.0,
             inputs: Callable[[float], Mapping[str, float]] | None = None, *,
             servo: bool = True, initial: Mapping[str, float] | None = None,
             variant: str = "equivalent", contact: ContactSettings | None = None,
             sample_dt: float = 0.01, progress: Callable[[float], None] | None = None,
             ) -> dict[str, np.ndarray]:
    """Simulate the robot in MuJoCo and return signals sampled every ``sample_dt``.

    params   -- RobotParameters (masses, radii, g, servo gains); default RobotParameters()
    t_end    -- end time [s], an integer multiple of sample_dt
    inputs   -- callable t -> mapping with any of ``T_s``, ``T_p``, ``psi_dot_ref``,
                ``beta_ref`` (the FMU inputs; missing keys are 0), evaluated at the
                start of every step (t = n * timestep); None = all zero
    servo    -- True: the FMU's servo law (module docstring); False: T_s = T_s_in,
                T_p = T_p_in (references ignored)
    initial  -- any of phi, theta, psi, beta, X, Z, phi_dot, theta_dot, psi_dot,
                beta_dot (paper's coordinates, default 0 = at rest, upright);
                X_dot, Z_dot follow from the rolling constraints, the centre height
                is the static contact equilibrium, the yoke pitch (free_yoke) is 0
    variant  -- "equivalent" (paper's kinematics) or "free_yoke" (physical)
    contact  -- ContactSettings; default ContactSettings() (recommended)
    sample_dt-- output interval, an integer multiple of contact.timestep
    progress -- optional callable(fraction in (0, 1]), called about 100 times

    Returned arrays (length n+1, t = 0, sample_dt, ..., t_end):
      t, phi, theta, psi, beta, X, Z, phi_dot, theta_dot, psi_dot, beta_dot,
      X_dot, Z_dot            -- paper's coordinates.  For free_yoke: phi, theta
                                 and yoke_pitch from the YXZ decomposition of the
                                 yoke orientation; psi, psi_dot = hull relative
                                 to yoke (the motor/servo coordinate); beta
                                 relative to the yoke; X, Z, X_dot, Z_dot of the
                                 hull centre.
      T_s_applied, T_p_applied -- generalized forces of the actuators on psi, beta
      energy                   -- K + V with the paper's V = m_P g y_pend_rel
                                 (datum at the sphere centre)
      energy_full              -- K + V_paper + m_total g (Y - R_s): includes the
                                 potential of the centre height (soft contact)
      slip_speed               -- |v_centre + w_hull x (p_contact - centre)|
      yoke_pitch, yoke_pitch_dot -- 0 for the equivalent model
      hull_psi                 -- hull's own YXZ third angle (= psi + yoke_pitch)
      Y                        -- centre height
      normal_force, tangential_force -- contact force components on the hull [N]
      slip_speed_max, normal_force_min -- max slip / min normal force over every
                                 step of the interval ending at the sample (the
                                 samples alone miss ~1 ms servo transients)
      contact_lost_steps       -- steps of that interval without contact force
    Also ``wall_time`` (0-d array, seconds) and ``steps``.
    """
    params = RobotParameters() if params is None else params
    contact = ContactSettings() if contact is None else contact
    if inputs is None:
        inputs = _zero_inputs
    p = params if servo else replace(params, k_psi_dot=0.0, k_beta=0.0, d_beta=0.0)
    m = build_model(p, variant, contact)
    d = mujoco.MjData(m)
    ix = _Indices(m, variant)

    dt = m.opt.timestep
    nsub = int(round(sample_dt / dt))
    if nsub < 1 or abs(nsub * dt - sample_dt) > 1e-9 * sample_dt:
        raise ValueError(f"sample_dt={sample_dt} is not an integer multiple of timestep={dt}")
    nsamp = int(round(t_end / sample_dt))
    if abs(nsamp * sample_dt - t_end) > 1e-9 * max(1.0, t_end):
        raise ValueError(f"t_end={t_end} is not an integer multiple of sample_dt={sample_dt}")

    initialize(m, d, params, variant, initial)
    out = {k: np.zeros(nsamp + 1) for k in _OUTPUT_KEYS}

    by_name = vars(params)  # the generated feed-forward reads m_P, g, R_p by name
    qpos, qvel, ctrl = d.qpos, d.qvel, d.ctrl
    a_Ts, a_Tp, a_psi, a_beta = ix.a_Ts, ix.a_Tp, ix.a_psi, ix.a_beta
    q_beta = ix.q_beta
    equivalent = variant == "equivalent"
    if equivalent:
        q_theta = ix.q["theta"]
    else:
        qf = ix.q_free
        q_psi = ix.q_psi
    sin, cos, asin = math.sin, math.cos, math.asin

    def set_controls(t: float):
        u = inputs(t)
        Ts = float(u.get("T_s", 0.0))
        Tp = float(u.get("T_p", 0.0))
        if servo:
            beta = qpos[q_beta]
            if equivalent:
                theta = qpos[q_theta]
            else:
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
            Tp += eq.gravity_feedforward(by_name, (0.0, theta, 0.0, beta))  # phi, psi do not enter
            ctrl[a_psi] = float(u.get("psi_dot_ref", 0.0))
            ctrl[a_beta] = float(u.get("beta_ref", 0.0))
        ctrl[a_Ts] = Ts
        ctrl[a_Tp] = Tp

    omega = np.zeros(6)
    K_tmp = np.zeros(m.nv)
    R_s, g = params.R_s, params.g
    m_tot = params.m_total

    def record(k: int, t: float):
        set_controls(t)
        mujoco.mj_forward(m, d)
        out["t"][k] = k * sample_dt      # == t up to rounding (t = k * nsub * timestep)
        Ryoke = d.xmat[ix.yoke].reshape(3, 3)
        if equivalent:
            q, v = ix.q, ix.v
            phi, theta, pitch = qpos[q["phi"]], qpos[q["theta"]], 0.0
            phid, thd, pitchd = qvel[v["phi"]], qvel[v["theta"]], 0.0
        else:
            phi, theta, pitch = yxz_angles(Ryoke)
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, ix.yoke, omega, 0)
            phid, thd, pitchd = yxz_rates(phi, theta, omega[:3])
        out["phi"][k], out["theta"][k], out["yoke_pitch"][k] = phi, theta, pitch
        out["phi_dot"][k], out["theta_dot"][k], out["yoke_pitch_dot"][k] = phid, thd, pitchd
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
        record(k, n * dt)
        out["slip_speed_max"][k] = max(smax, out["slip_speed"][k])
        out["normal_force_min"][k] = min(fmin, out["normal_force"][k])
        out["contact_lost_steps"][k] = lost
        if progress is not None and (k % report_every == 0 or k == nsamp):
            progress(k / nsamp)
    two_pi = 2.0 * math.pi

    def unwrap_to(x: np.ndarray, x0: float) -> np.ndarray:   # continuous, x[0] near x0
        x = np.unwrap(x)
        return x + two_pi * round((x0 - x[0]) / two_pi)

    if not equivalent:
        out["phi"] = unwrap_to(out["phi"], float((initial or {}).get("phi", 0.0)))
        out["yoke_pitch"] = unwrap_to(out["yoke_pitch"], 0.0)
    out["hull_psi"] = unwrap_to(out["hull_psi"], out["psi"][0] + out["yoke_pitch"][0])
    out["wall_time"] = np.array(time.perf_counter() - t0)
    out["steps"] = np.array(n)
    return out


def turning_inputs(psi_dot_ref: float = 1.0, beta_turn: float = math.radians(15.0),
                   t_on: float = 5.0, t_off: float = 20.0) -> Callable[[float], dict]:
    """The paper's turning manoeuvre: psi_dot_ref from t=0, beta_ref = beta_turn on [t_on, t_off)."""
    def u(t: float) -> dict:
        return {"psi_dot_ref": psi_dot_ref,
                "beta_ref": beta_turn if t_on - 1e-12 <= t < t_off - 1e-12 else 0.0}
    return u


# ---------------------------------------------------------------------------
# ideal rolling (no contact model) -- auxiliary cross-check
# ---------------------------------------------------------------------------

def _full_mass_matrix(m: mujoco.MjModel, d: mujoco.MjData, dst: np.ndarray) -> None:
    try:
        mujoco.mj_fullM(m, d, dst)            # MuJoCo 4 signature
    except TypeError:
        mujoco.mj_fullM(m, dst, d.qM)         # MuJoCo 3 signature


def simulate_ideal_rolling(params: RobotParameters | None = None, t_end: float = 1.0,
                           inputs: Callable[[float], Mapping[str, float]] | None = None, *,
                           servo: bool = True, initial: Mapping[str, float] | None = None,
                           sample_dt: float = 0.01, breakpoints: tuple[float, ...] = (),
                           rtol: float = 1e-10, atol: float = 1e-12, method: str = "Radau",
                           ) -> dict[str, np.ndarray]:
    """The equivalent model with the contact replaced by the paper's ideal constraints.

    MuJoCo supplies the rigid-body dynamics of the equivalent model (mass matrix
    M(q) and bias forces c(q, v) incl. gravity, contacts disabled); the floor is
    replaced by the exact constraints Y = R_s (Y_dot = 0) and the paper's two
    rolling constraints A(q) v = 0, enforced with Lagrange multipliers:

        [M  A^T] [v_dot ]   [tau - c         ]
        [A  0  ] [-lam  ] = [-A_dot(q, v) v   ]

    integrated with scipy's ``solve_ivp`` (stiff method, tight tolerances).  Up
    to the integration tolerance this IS the paper's model built from MuJoCo's
    kinematics, so the difference to ``simulate(..., variant="equivalent")`` is
    the soft-contact error alone.  ``breakpoints``: times where ``inputs`` jump
    (each segment [a, b) is integrated separately and ``inputs`` is evaluated
    at t clipped to [a, b - 1e-9], so a jump at b does not leak into the step
    ending at b).  Returns the same signal names as ``simulate`` (slip_speed = 0
    by construction) plus the constraint forces ``normal_force`` (lam_Y) and
    ``tangential_force`` (|(lam_X, lam_Z)|) that the floor must supply.
    """
    from scipy.integrate import solve_ivp

    if inputs is None:
        inputs = _zero_inputs
    p = RobotParameters() if params is None else params
    m = build_model(p, "equivalent", ContactSettings())
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT) | int(mujoco.mjtDisableBit.mjDSBL_ACTUATION)
    d = mujoco.MjData(m)
    ix = _Indices(m, "equivalent")
    init = {k: float((initial or {}).get(k, 0.0)) for k in _INITIAL_KEYS}
    _set_state(m, d, ix, p, init, p.R_s)
    nv = m.nv
    iX, iY, iZ = ix.v["X"], ix.v["Y"], ix.v["Z"]
    iphi, ith, ipsi, ibeta = ix.v["phi"], ix.v["theta"], ix.v["psi"], ix.v["beta"]
    R = p.R_s
    by_name = vars(p)  # the generated feed-forward reads m_P, g, R_p by name
    Mfull = np.zeros((nv, nv))
    K = np.zeros((nv + 3, nv + 3))
    rhs_vec = np.zeros(nv + 3)

    def torques(t, q, v):
        u = inputs(t)
        Ts = float(u.get("T_s", 0.0))
        Tp = float(u.get("T_p", 0.0))
        if servo:
            Ts += p.k_psi_dot * (float(u.get("psi_dot_ref", 0.0)) - v[ipsi])
            Tp += (eq.gravity_feedforward(by_name, (0.0, q[ith], 0.0, q[ibeta]))
                   + p.k_beta * (float(u.get("beta_ref", 0.0)) - q[ibeta]) - p.d_beta * v[ibeta])
        return Ts, Tp

    def solve(t, x):
        q, v = x[:nv], x[nv:]
        d.qpos[:] = q
        d.qvel[:] = v
        mujoco.mj_fwdPosition(m, d)
        mujoco.mj_fwdVelocity(m, d)
        _full_mass_matrix(m, d, Mfull)
        phi, th = q[iphi], q[ith]
        phid, thd, psid = v[iphi], v[ith], v[ipsi]
        sp, cp, st, ct = math.sin(phi), math.cos(phi), math.sin(th), math.cos(th)
        A = np.zeros((3, nv))
        A[0, iX], A[0, ith], A[0, ipsi] = 1.0, -R * sp, R * cp * ct
        A[1, iZ], A[1, ith], A[1, ipsi] = 1.0, -R * cp, -R * sp * ct
        A[2, iY] = 1.0
        Adv = np.array([
            -R * cp * phid * thd + R * (-sp * phid * ct - cp * st * thd) * psid,
            R * sp * phid * thd - R * (cp * phid * ct - sp * st * thd) * psid,
            0.0])
        Ts, Tp = torques(t, q, v)
        tau = -d.qfrc_bias.copy()
        tau[ipsi] += Ts
        tau[ibeta] += Tp
        K[:nv, :nv] = Mfull
        K[:nv, nv:] = A.T
        K[nv:, :nv] = A
        K[nv:, nv:] = 0.0
        rhs_vec[:nv] = tau
        rhs_vec[nv:] = -Adv
        sol = np.linalg.solve(K, rhs_vec)
        return sol[:nv], -sol[nv:], Ts, Tp   # qacc, lam (constraint force on q = A^T lam)

    seg_end = [0.0]

    def f(t, x):
        tt = min(t, seg_end[0] - 1e-9)
        acc, _, _, _ = solve(tt, x)
        return np.concatenate((x[nv:], acc))

    nsamp = int(round(t_end / sample_dt))
    t_samples = np.arange(nsamp + 1) * sample_dt
    edges = sorted({0.0, float(t_end), *[b for b in breakpoints if 0.0 < b < t_end]})
    x = np.concatenate((d.qpos.copy(), d.qvel.copy()))
    X = np.zeros((nsamp + 1, 2 * nv))
    X[0] = x
    seg_of_sample = np.zeros(nsamp + 1, dtype=int)
    t0 = time.perf_counter()
    for si, (a, b) in enumerate(zip(edges[:-1], edges[1:])):
        seg_end[0] = b
        sel = np.where((t_samples > a + 1e-12) & (t_samples <= b + 1e-12))[0]
        res = solve_ivp(f, (a, b), x, method=method, t_eval=t_samples[sel], rtol=rtol, atol=atol,
                        dense_output=False)
        if not res.success:
            raise RuntimeError(res.message)
        X[sel] = res.y.T
        seg_of_sample[sel] = si
        x = res.y[:, -1] if len(sel) and abs(t_samples[sel[-1]] - b) < 1e-12 else \
            solve_ivp(f, (a, b), x, method=method, rtol=rtol, atol=atol).y[:, -1]
    wall = time.perf_counter() - t0

    out = {k: np.zeros(nsamp + 1) for k in _OUTPUT_KEYS}
    for k in range(nsamp + 1):
        t = t_samples[k]
        q, v = X[k, :nv], X[k, nv:]
        # outputs at a sample use the inputs of the segment that starts there
        b = edges[min(np.searchsorted(edges, t + 1e-12, side="right"), len(edges) - 1)]
        seg_end[0] = b if b > t else t + 1.0
        acc, lam, Ts, Tp = solve(min(t, seg_end[0] - 1e-9), X[k])
        out["t"][k] = t
        for n in ("phi", "theta", "psi", "beta", "X", "Y", "Z"):
            out[n][k] = q[ix.q[n]]
        for n in ("phi", "theta", "psi", "beta", "X", "Z"):
            out[n + "_dot"][k] = v[ix.v[n]]
        out["T_s_applied"][k], out["T_p_applied"][k] = Ts, Tp
        Kin = 0.5 * float(v @ Mfull @ v)
        V = p.m_P * p.g * (d.xipos[ix.pend][1] - d.xpos[ix.hull][1])
        out["energy"][k] = out["energy_full"][k] = Kin + V
        out["normal_force"][k] = lam[2]
        out["tangential_force"][k] = math.hypot(lam[0], lam[1])
    out["hull_psi"] = out["psi"].copy()
    out["wall_time"] = np.array(wall)
    return out


# ---------------------------------------------------------------------------
# convergence study of the contact settings (turning manoeuvre)
# ---------------------------------------------------------------------------

def study_cases() -> dict[str, ContactSettings]:
    """The contact settings of the turning-manoeuvre convergence study, coarse to fine."""
    D = ContactSettings
    hi = dict(cone="elliptic", impratio=100.0, friction=(100.0, 0.0, 0.0))
    return {
        "MuJoCo default (pyramidal, solref .02, mu 1), dt 2e-3": D.mujoco_default(),
        "MuJoCo default, dt 2e-4": D.mujoco_default(timestep=2e-4),
        "elliptic mu100 imp100, solref .02, dt 2e-4": D(integrator="implicitfast", timestep=2e-4, solref=(0.02, 1.0), **hi),
        "implicitfast solref 5e-4 (clamped to 2e-3), dt 1e-3": D(integrator="implicitfast", timestep=1e-3, solref=(5e-4, 1.0), **hi),
        "implicitfast solref 4e-4, dt 2e-4": D(integrator="implicitfast", timestep=2e-4, solref=(4e-4, 1.0), **hi),
        "implicitfast solref 4e-4, noslip 20, dt 2e-4": D(integrator="implicitfast", timestep=2e-4, solref=(4e-4, 1.0), noslip_iterations=20, **hi),
        "implicitfast direct solref (-1e6,-2e3), dt 2e-4": D(integrator="implicitfast", timestep=2e-4, solref=(-1e6, -2e3), **hi),
        "implicitfast solref 2e-4, dt 1e-4": D(integrator="implicitfast", timestep=1e-4, solref=(2e-4, 1.0), **hi),
        "discrete solref 2e-3, dt 2e-4": D(timestep=2e-4, solref=(2e-3, 1.0)),
        "discrete solref 1e-6, dt 1e-3": D(timestep=1e-3),
        "discrete solref 1e-6, dt 2e-4": D(timestep=2e-4),
        "discrete solref 1e-6, dt 1e-4 (recommended default)": D(timestep=1e-4),
        "discrete solref 1e-6, dt 5e-5": D(timestep=5e-5),
    }


def turning_convergence_study(params: RobotParameters | None = None,
                              cases: Mapping[str, ContactSettings] | None = None,
                              variant: str = "equivalent", t_end: float = 30.0,
                              report_times: tuple[float, ...] = (5.0, 10.0, 20.0, 30.0),
                              with_ideal: bool = True, sample_dt: float = 0.01) -> list[dict]:
    """Run the paper's turning manoeuvre for every contact setting.

    Each row: label, phi/theta [deg] at ``report_times``, max slip speed over
    every step (all; outside the 0.5 s after the input steps at 0, 5, 20 s;
    within 0.5 s after each of them), total time without contact force [ms],
    wall time, and
    -- if ``with_ideal`` -- the max |phi - phi_ideal|, |theta - theta_ideal| [deg]
    before t = 20 s and over the whole run, against ``simulate_ideal_rolling``
    (first row, label "ideal rolling (scipy Radau)").
    """
    cases = study_cases() if cases is None else cases
    params = RobotParameters() if params is None else params
    u = turning_inputs()
    idx = [int(round(t / sample_dt)) for t in report_times]
    rows = []
    ref = None
    if with_ideal and variant == "equivalent":
        ref = simulate_ideal_rolling(params, t_end, u, sample_dt=sample_dt, breakpoints=(5.0, 20.0))
        rows.append({"label": "ideal rolling (scipy Radau)",
                     "phi": np.degrees(ref["phi"][idx]), "theta": np.degrees(ref["theta"][idx]),
                     "slip_max": 0.0, "slip_quiet": 0.0, "wall": float(ref["wall_time"]),
                     "normal_force_min": float(ref["normal_force"].min())})
    for label, c in cases.items():
        r = simulate(params, t_end, u, contact=c, variant=variant, sample_dt=sample_dt)
        t = r["t"]
        quiet = (t > 0.5) & ((t < 5.0) | (t > 5.5)) & ((t < 20.0) | (t > 20.5))
        sm = r["slip_speed_max"]
        wmax = lambda sel: float(sm[sel].max()) if sel.any() else float("nan")
        win = lambda a: (t > a - 1e-9) & (t < a + 0.5)
        row = {"label": label, "phi": np.degrees(r["phi"][idx]), "theta": np.degrees(r["theta"][idx]),
               "slip_max": float(sm.max()), "slip_quiet": wmax(quiet),
               "slip_t0": wmax(win(0.0)), "slip_t5": wmax(win(5.0)), "slip_t20": wmax(win(20.0)),
               "lost_ms": float(r["contact_lost_steps"].sum() * c.timestep * 1e3),
               "wall": float(r["wall_time"]), "normal_force_min": float(r["normal_force_min"].min())}
        if ref is not None:
            pre = t < 20.0 - 1e-9
            ephi = np.degrees(np.abs(r["phi"] - ref["phi"]))
            eth = np.degrees(np.abs(r["theta"] - ref["theta"]))
            row.update(ephi_pre20=float(ephi[pre].max()), etheta_pre20=float(eth[pre].max()),
                       ephi_all=float(ephi.max()), etheta_all=float(eth.max()))
        rows.append(row)
    return rows


def format_study(rows: list[dict], report_times: tuple[float, ...] = (5.0, 10.0, 20.0, 30.0)) -> str:
    """Markdown table of ``turning_convergence_study`` rows."""
    hdr = (["setting"] + [f"phi({t:g})" for t in report_times] + [f"theta({t:g})" for t in report_times]
           + ["slip quiet", "slip @0s", "slip @5s", "slip @20s", "no contact ms",
              "|dphi| <20s", "|dtheta| <20s", "|dphi| all", "|dtheta| all", "wall s"])
    lines = ["| " + " | ".join(hdr) + " |", "|" + "---|" * len(hdr)]
    for r in rows:
        cells = [r["label"]] + [f"{v:.3f}" for v in r["phi"]] + [f"{v:.3f}" for v in r["theta"]]
        cells += [f"{r.get(k, 0.0):.1e}" for k in ("slip_quiet", "slip_t0", "slip_t5", "slip_t20")]
        cells.append(f"{r.get('lost_ms', 0.0):.1f}")
        for k in ("ephi_pre20", "etheta_pre20", "ephi_all", "etheta_all"):
            cells.append(f"{r[k]:.4f}" if k in r else "-")
        cells.append(f"{r['wall']:.2f}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


if __name__ == "__main__":  # python validation/mujoco_sim.py -> the convergence table
    print(format_study(turning_convergence_study()))
