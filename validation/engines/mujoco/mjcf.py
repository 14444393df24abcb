"""Model building: the MJCF of mujoco_model/ through MjSpec, with every parameter and
contact setting written over its placeholders.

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
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Mapping

import mujoco
import numpy as np

from ...codegen import variables
from ...fmu import resources
from ...model.scenarios import parameter_defaults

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

INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}
if hasattr(mujoco.mjtIntegrator, "mjINT_DISCRETE"):     # MuJoCo >= 3.13
    INTEGRATORS["discrete"] = mujoco.mjtIntegrator.mjINT_DISCRETE
CONES = {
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
    # the motors' limits (0: none), which the runner's control callback applies
    T_s_max: float = _DEFAULTS["T_s_max"]
    T_p_max: float = _DEFAULTS["T_p_max"]
    psi_dot_max: float = _DEFAULTS["psi_dot_max"]
    beta_dot_ref_max: float = _DEFAULTS["beta_dot_ref_max"]

    @property
    def motors_limited(self) -> bool:
        return any(v > 0.0 for v in (self.T_s_max, self.T_p_max, self.psi_dot_max, self.beta_dot_ref_max))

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


def model_key(model: str) -> str:
    """The interface's key of a model named as the CLI does (paper | free-yoke) or by its key."""
    return variables.model(model).key


def build_spec(params: RobotParameters | None = None, model: str = "paper",
               contact: ContactSettings | None = None) -> mujoco.MjSpec:
    """The model's MJCF as an MjSpec with every parameter written over it.

    Masses, inertias, sphere radius, pendulum COM offset, gravity, servo gains
    and all contact / solver options come from ``params`` and ``contact``; the
    numbers in the XML files are placeholders only.
    """
    model = model_key(model)
    p = RobotParameters() if params is None else params
    c = CROSSCHECK_CONTACT[model] if contact is None else contact
    if c.integrator not in INTEGRATORS or c.cone not in CONES:
        raise ValueError(f"integrator must be one of {sorted(INTEGRATORS)} (\"discrete\" needs "
                         f"MuJoCo >= 3.13, this is {mujoco.__version__}), cone one of {sorted(CONES)}; "
                         f"got integrator {c.integrator!r}, cone {c.cone!r}")
    spec = mujoco.MjSpec.from_file(str(MODEL_FILES[model]))

    # options
    spec.option.gravity = [0.0, -p.g, 0.0]
    spec.option.timestep = c.timestep
    spec.option.integrator = INTEGRATORS[c.integrator]
    spec.option.cone = CONES[c.cone]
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
    # the motors' torque limits, as MuJoCo's joint limit on the sum of the actuators' torques:
    # a statement of the limit and a guard (the runner's callback keeps the torque within it
    # and adds the hull motor's speed line, control.py)
    for joint, limit in (("psi", p.T_s_max), ("beta", p.T_p_max)):
        if limit > 0.0:
            j = spec.joint(joint)
            j.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
            j.actfrcrange = [-limit, limit]
    return spec


def build_model(params: RobotParameters | None = None, model: str = "paper",
                contact: ContactSettings | None = None) -> mujoco.MjModel:
    """The compiled model of build_spec (what the MJCF and the parameters say, nothing
    the runner adds to record its signals)."""
    return build_spec(params, model, contact).compile()
