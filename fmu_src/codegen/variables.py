"""The FMUs' interfaces as one table per model: the single source of truth that the
generators (interface.py: the C table, modelDescription.xml, the documentation pages, CMake's
source lists) and the runtime code both read. Importing it loads no generator.

One row per model variable: name, value reference, causality, variability,
unit, start, bounds. Two models share the rows they have in common (same names,
value references, units and meanings): SphericalRobot, the paper's model, and
SphericalRobotFreeYoke, whose yoke may pitch about the drive axis; the heading
controller's signals are the robot's (same names, units and value references).
"""
from __future__ import annotations

import functools
import hashlib
import math
import uuid
from dataclasses import dataclass
from pathlib import Path

from .. import __version__ as VERSION  # the one place the version is written

# Regenerating writes into the source tree this file sits in (a checkout, not an installed wheel).
REPO = Path(__file__).resolve().parents[2]
SRC = REPO / "fmu_src"

# Source files of a binary, relative to fmu_src/: the core every FMU shares (instance, values,
# FMU states, log), the FMI layer of the version, the model's own hand-written files (Model.sources,
# Model.headers: ROBOT_* or CONTROLLER_*) and its generated ones (in generated/<model>/); CMake
# builds from these lists (generated/sr_sources.cmake), the source FMU ships them flat. Of the
# core's headers the model's sources include sr_hooks.h only (its data and hooks): the core
# calls the model, never the reverse.
CORE_SOURCES = ["model/sr_instance.c", "model/sr_values.c", "model/sr_state.c", "model/sr_log.c"]
CORE_HEADERS = ["model/sr_instance.h", "model/sr_core.h", "model/sr_hooks.h", "model/sr_log.h", "model/sr_status.h"]
LAYER_SOURCES = {2: ["fmi2/fmi2_layer.c"], 3: ["fmi3/fmi3_layer.c"]}
ROBOT_SOURCES = ("model/sr_robot.c", "model/sr_model.c", "model/sr_linalg.c", "model/sr_rosenbrock.c")
ROBOT_HEADERS = ("model/sr_robot.h", "model/sr_model.h", "model/sr_linalg.h", "model/sr_rosenbrock.h")
# The robots on the Coulomb floor: the same dynamics (sr_model.c) beside the floor's law (sr_floor.c),
# behind their own hooks (sr_coulomb.c: the modes, event indicators and the events located in DoStep)
COULOMB_SOURCES = ("model/sr_coulomb.c", "model/sr_floor.c", "model/sr_model.c", "model/sr_linalg.c",
                   "model/sr_rosenbrock.c")
COULOMB_HEADERS = ("model/sr_coulomb.h", "model/sr_floor.h", "model/sr_model.h", "model/sr_linalg.h",
                   "model/sr_rosenbrock.h")
CONTROLLER_SOURCES = ("model/sr_controller.c",)
CONTROLLER_HEADERS = ("model/sr_controller.h",)

# What the modelDescription says about who made the FMU: the project and its version, and the
# repository's LICENSE (copied into every archive; its copyright line names the authors).
PROJECT = "spherical-robot"
GENERATION_TOOL = f"{PROJECT} {VERSION}"
LICENSE_SPDX = "BSD-2-Clause"
LICENSE_COPY = "generated/LICENSE.txt"      # relative to fmu_src/: the copy the archives ship
# Where the extras sit inside an archive, per FMI version (FMI 2: documentation/_main.html is
# the entry point the standard names, index.html the one FMI 3 names; both carry the same page).
DOCUMENTATION_IN_ARCHIVE = {2: ["documentation/index.html", "documentation/_main.html"],
                            3: ["documentation/index.html"]}
# FMI 3.0 names documentation/licenses/license.{txt|html} the entry point of the licence
# information (the FMI compliance checker looks for it); FMI 2.0 has no such folder.
LICENSE_IN_ARCHIVE = {2: "documentation/LICENSE.txt", 3: "documentation/licenses/license.txt"}
ICON_IN_ARCHIVE = {2: "model.png", 3: "terminalsAndIcons/icon.png"}
PAPER_REFERENCE = ("Singhal, Modi, Gupta, Vachhani, Ghag, \"Pendulum Actuated Spherical Robot: "
                   "Dynamic Modeling & Analysis for Wobble & Precession\"")


@dataclass(frozen=True)
class Unit:
    name: str
    base: dict            # SI base-unit exponents, e.g. {"kg": 1, "m": 2, "s": -2}
    display: tuple = ()   # (name, factor) so that display = factor * value
    # the physical quantity (the modelDescription's type of this unit, TypeDefinitions): N.m is a
    # torque and J an energy though their base units are the same
    quantity: str = ""


UNITS = [
    Unit("s", {"s": 1}, quantity="Time"),
    Unit("kg", {"kg": 1}, quantity="Mass"),
    Unit("m", {"m": 1}, quantity="Length"),
    Unit("m/s", {"m": 1, "s": -1}, quantity="Velocity"),
    Unit("m/s2", {"m": 1, "s": -2}, quantity="Acceleration"),
    Unit("N", {"kg": 1, "m": 1, "s": -2}, quantity="Force"),
    Unit("rad", {"rad": 1}, ("deg", 180.0 / math.pi), quantity="Angle"),
    Unit("rad/s", {"rad": 1, "s": -1}, ("deg/s", 180.0 / math.pi), quantity="AngularVelocity"),
    Unit("rad/s2", {"rad": 1, "s": -2}, ("deg/s2", 180.0 / math.pi), quantity="AngularAcceleration"),
    Unit("N.m", {"kg": 1, "m": 2, "s": -2}, quantity="Torque"),
    Unit("J", {"kg": 1, "m": 2, "s": -2}, quantity="Energy"),
    Unit("W", {"kg": 1, "m": 2, "s": -3}, quantity="Power"),
    Unit("N.m/rad", {"kg": 1, "m": 2, "s": -2, "rad": -1}, quantity="RotationalStiffness"),
    Unit("N.m.s/rad", {"kg": 1, "m": 2, "s": -1, "rad": -1}, quantity="RotationalDamping"),
    Unit("1", {}),
]
UNIT_BY_NAME = {u.name: u for u in UNITS}
DISPLAY = {u.name: u.display[0] for u in UNITS if u.display}


CAUSALITIES = ("parameter", "input", "output", "local", "independent")
VARIABILITIES = ("fixed", "tunable", "continuous", "discrete")


@dataclass(frozen=True)
class Var:
    name: str
    vr: int
    causality: str            # parameter | input | output | local | independent
    variability: str          # fixed | tunable | continuous | discrete
    slot: str                 # where C keeps it: time | parameter | input | state | derivative | output
    unit: str = "1"
    start: float | None = None
    description: str = ""
    type: str = "Float64"     # Float64 | Boolean
    initial: str | None = None
    min: float | None = None
    max: float | None = None
    derivative_of: str | None = None


def _p(name, vr, unit, start, desc, variability="fixed", **kw):
    return Var(name, vr, "parameter", variability, "parameter", unit, start, desc, **kw)


# (name, vr, unit, description) of the states. The state vector holds them in this order: the
# angles q, X and Z, the rates u, the actuator work (the C model takes q and u as runs of it).
# der(x) has value reference vr + 20.
PAPER_STATES = [
    ("phi", 20, "rad", "heading (precession): yoke rotation about the global vertical Y"),
    ("theta", 21, "rad", "lateral tilt (wobble): rotation about the yoke x axis"),
    ("psi", 22, "rad", "forward spin: hull rotation about the yoke z axis"),
    ("beta", 23, "rad", "pendulum angle relative to the yoke, about the yoke x axis"),
    ("X", 24, "m", "hull centre, global X"),
    ("Z", 25, "m", "hull centre, global Z"),
    ("phi_dot", 26, "rad/s", "heading rate"),
    ("theta_dot", 27, "rad/s", "wobble rate"),
    ("psi_dot", 28, "rad/s", "forward spin rate"),
    ("beta_dot", 29, "rad/s", "pendulum rate relative to the yoke"),
    ("actuator_work", 30, "J", "work done by both motors: integral of T_s psi_dot + T_p beta_dot"),
]
ALPHA_STATES = {  # the free-yoke model's yoke pitch, inserted after theta and theta_dot
    "theta": ("alpha", 31, "rad", "yoke pitch about the drive axis (the yoke z axis) from the level "
              "yoke: 0 is the paper's model"),
    "theta_dot": ("alpha_dot", 32, "rad/s", "yoke pitch rate"),
}
FREE_YOKE_STATES = [row for r in PAPER_STATES for row in (r, ALPHA_STATES.get(r[0])) if row]
DERIVATIVE_UNIT = {"rad": "rad/s", "m": "m/s", "rad/s": "rad/s2", "m/s": "m/s2", "J": "W"}
DERIVATIVE_VR_OFFSET = 20

# Every declared bound is a value the FMU accepts (min <= value <= max): a quantity that must be
# positive declares the smallest it takes, far below any robot and far above where its equations
# lose precision; a parameter dialog then offers only what ExitInitializationMode takes (the
# parameters against each other, R_p < R_s, are sr_check_physical's).
SMALLEST_MASS = 1e-6        # kg
SMALLEST_LENGTH = 1e-6      # m
SMALLEST_RTOL, LARGEST_RTOL = 1e-12, 0.1

PARAMETERS = [
    _p("m_H", 1, "kg", 0.6, "hull mass", min=SMALLEST_MASS),
    _p("m_Y", 2, "kg", 0.4, "yoke mass", min=SMALLEST_MASS),
    _p("m_P", 3, "kg", 1.0, "pendulum mass", min=SMALLEST_MASS),
    _p("R_s", 4, "m", 0.15, "hull (sphere) radius", min=2 * SMALLEST_LENGTH),     # room for R_p < R_s
    _p("R_p", 5, "m", 0.09, "pendulum centre of mass distance from the hull centre (< R_s)",
       min=SMALLEST_LENGTH),
    _p("g", 6, "m/s2", 9.81, "gravitational acceleration", min=0.0),
    _p("servo", 7, "1", 0.0, "enable the paper's inner loops (speed loop on T_s, PD plus "
       "gravity feed-forward on T_p)", type="Boolean"),
    _p("k_psi_dot", 8, "N.m.s/rad", 50.0, "speed-loop gain: T_s += k_psi_dot (psi_dot_ref - psi_dot)",
       variability="tunable", min=0.0),
    _p("k_beta", 9, "N.m/rad", 400.0, "pendulum-loop stiffness: T_p += k_beta (beta_ref - beta)",
       variability="tunable", min=0.0),
    _p("d_beta", 10, "N.m.s/rad", 40.0, "pendulum-loop damping: T_p -= d_beta beta_dot",
       variability="tunable", min=0.0),
    _p("rtol", 11, "1", 1e-6, "relative tolerance of the embedded Co-Simulation solver; where it is not set, "
       "the importer's tolerance (SetupExperiment, EnterInitializationMode) where it gives one",
       variability="tunable", min=SMALLEST_RTOL, max=LARGEST_RTOL),
]
# The floor's friction coefficient, for the slip warning only (every robot; after the yoke-pitch
# parameters, so that the free-yoke model's earlier rows keep their places).
FRICTION_PARAMETERS = [
    _p("mu", 14, "1", 0.0, "the floor's friction coefficient, for a warning only: with mu > 0 the "
       "FMU logs a warning (logStatusWarning) where friction_ratio exceeds mu, the real robot "
       "would slip; 0: no such warning. The model always rolls without slipping",
       variability="tunable", min=0.0),
]
# The motors as they are: torque and speed limits (every robot; after mu). 0 is no limit: the
# paper's ideal motors, the FMU's results bitwise as without these rows' law.
MOTOR_LIMIT_PARAMETERS = [
    _p("T_s_max", 15, "N.m", 0.0, "hull motor's torque limit: the total torque on psi (input plus "
       "servo) is clamped to +-T_s_max, the side that drives the motion falling with its speed "
       "(psi_dot_max); 0: no limit", variability="tunable", min=0.0),
    _p("T_p_max", 16, "N.m", 0.0, "pendulum motor's torque limit: the total torque on beta (input "
       "plus servo) is clamped to +-T_p_max; 0: no limit", variability="tunable", min=0.0),
    _p("psi_dot_max", 17, "rad/s", 0.0, "hull motor's no-load speed: the torque it can give in the "
       "direction of its motion falls linearly from T_s_max at rest to 0 at |psi_dot| = psi_dot_max "
       "(braking keeps T_s_max); needs T_s_max > 0; 0: no speed limit", variability="tunable", min=0.0),
    _p("beta_dot_ref_max", 18, "rad/s", 0.0, "slew limit of the pendulum servo: its stiffness term "
       "k_beta (beta_ref - beta) is clamped to +-d_beta beta_dot_ref_max, so that it drives the "
       "pendulum toward its reference at most at this speed; needs d_beta > 0; 0: no limit",
       variability="tunable", min=0.0),
]
YOKE_PITCH_PARAMETERS = [
    _p("k_alpha", 12, "N.m/rad", 0.0, "yoke-pitch spring about the drive axis: torque -k_alpha alpha "
       "on the yoke (large k_alpha tends to the paper's level yoke)", variability="tunable", min=0.0),
    _p("d_alpha", 13, "N.m.s/rad", 0.0, "yoke-pitch damper about the drive axis: torque "
       "-d_alpha alpha_dot on the yoke", variability="tunable", min=0.0),
]
INPUTS_AND_OUTPUTS = [
    Var("T_s", 60, "input", "continuous", "input", "N.m", 0.0,
        "hull motor torque, hull relative to yoke about the drive axis (added to the servo's); positive "
        "drives psi up, which at phi = 0 rolls the robot towards negative X"),
    Var("T_p", 61, "input", "continuous", "input", "N.m", 0.0,
        "pendulum motor torque, pendulum relative to yoke (added to the servo's); positive drives beta "
        "up, the pendulum turning about the yoke x axis"),
    Var("psi_dot_ref", 62, "input", "continuous", "input", "rad/s", 0.0,
        "speed-loop reference (used when servo = true)"),
    Var("beta_ref", 63, "input", "continuous", "input", "rad", 0.0,
        "pendulum-loop reference (used when servo = true)"),
    Var("X_dot", 70, "output", "continuous", "output", "m/s", None,
        "hull centre velocity, global X (rolling constraint)", initial="calculated"),
    Var("Z_dot", 71, "output", "continuous", "output", "m/s", None,
        "hull centre velocity, global Z (rolling constraint)", initial="calculated"),
    Var("energy", 72, "output", "continuous", "output", "J", None,
        "kinetic plus potential energy, potential datum at the sphere centre", initial="calculated"),
    Var("T_s_applied", 73, "output", "continuous", "output", "N.m", None,
        "hull motor torque applied (input plus servo, within the motor's limits)", initial="calculated"),
    Var("T_p_applied", 74, "output", "continuous", "output", "N.m", None,
        "pendulum motor torque applied (input plus servo, within the motor's limits)", initial="calculated"),
    Var("normal_force", 75, "output", "continuous", "output", "N", None,
        "the floor's vertical reaction that rolling on the floor needs, positive pushing up: "
        "the weight plus the rate of the vertical momentum; below 0 the real robot would lift off "
        "(the FMU logs a warning)", initial="calculated"),
    Var("friction_ratio", 76, "output", "continuous", "output", "1", None,
        "the floor's tangential (friction) reaction over normal_force, the friction coefficient "
        "rolling without slip needs; 1e6 where normal_force <= 0 or the ratio would exceed 1e6 "
        "(no friction holds the contact)", initial="calculated"),
    Var("T_s_saturated", 77, "output", "discrete", "output", "1", None,
        "true where the hull motor gives less torque than its law asks (at T_s_max or its speed line); "
        "it changes at events (Model Exchange: where event_T_s_upper or event_T_s_lower crosses 0; "
        "Co-Simulation: at communication points)", type="Boolean", initial="calculated"),
    Var("T_p_saturated", 78, "output", "discrete", "output", "1", None,
        "true where the pendulum motor gives less torque than its law asks (at T_p_max); it changes "
        "at events (where event_T_p_upper or event_T_p_lower crosses 0; Co-Simulation: at "
        "communication points)", type="Boolean", initial="calculated"),
]
# The motors' event indicators (locals, after every output; on the Coulomb floor after its own):
# the torque a motor can give less the torque asked of it, on either side, 1 without a limit. The
# torques themselves stay the continuous clamp: the events mark its kinks and switch the flags.
MOTOR_INDICATORS = [
    Var(f"event_{motor}_{side}", vr, "local", "continuous", "output", "N.m", None,
        f"event indicator: {what}; 1 where {motor}_max = 0 (no limit)", initial="calculated")
    for motor, side, vr, what in (
        ("T_s", "upper", 84, "the hull motor's upper torque limit (T_s_max along its speed line) less the "
                             "torque asked (input plus servo): below 0 it saturates"),
        ("T_s", "lower", 85, "the torque asked less the hull motor's lower limit"),
        ("T_p", "upper", 86, "T_p_max less the torque asked of the pendulum motor"),
        ("T_p", "lower", 87, "the torque asked of the pendulum motor plus T_p_max"))]
MOTOR_INDICATOR_NAMES = tuple(v.name for v in MOTOR_INDICATORS)
LOG_CATEGORIES = [
    ("logEvents", "lifecycle: instantiation, initialization, termination, state get/set"),
    ("logStatusWarning", "warnings"),
    ("logStatusDiscard", "steps discarded: solver could not meet rtol, singular configuration"),
    ("logStatusError", "errors: illegal calls, invalid values"),
    ("logSolver", "per-step statistics of the embedded solver (debug)"),
]


def _variables(parameters, states, outputs=tuple(INPUTS_AND_OUTPUTS + MOTOR_INDICATORS)):
    rows = [Var("time", 0, "independent", "continuous", "time", "s", None, "simulation time")]
    rows += parameters
    rows += [Var(name, vr, "output", "continuous", "state", unit, 0.0, desc, initial="exact")
             for name, vr, unit, desc in states]
    rows += [Var(f"der({name})", vr + DERIVATIVE_VR_OFFSET, "local", "continuous", "derivative",
                 DERIVATIVE_UNIT[unit], None, f"time derivative of {name}", initial="calculated",
                 derivative_of=name) for name, vr, unit, desc in states]
    return tuple(rows + list(outputs))


@dataclass(frozen=True)
class Model:
    """One FMU: its identifier, what it is, and its variable table."""
    key: str                  # the CLI's --model (with - for _) and the Python module's name
    identifier: str           # modelIdentifier, modelName and file name
    description: str
    variables: tuple
    # the documentation's per-model prose (everything else it says comes from the table)
    about: tuple = ()         # what the model is, one paragraph each
    feedforward: str = ""     # the servo's gravity feed-forward on T_p
    limitations: tuple = ()   # beyond those every model shares (LIMITATIONS)
    outputs_to_plot: tuple = ("phi", "theta", "X", "Z", "energy")
    # what the FMU is: "robot" (continuous states, Model Exchange and Co-Simulation, an MJCF
    # twin, the CLI's --model) or "controller" (discrete, Co-Simulation only); code that
    # applies to one kind selects by it (MODELS are the robots, FMUS every FMU)
    role: str = "robot"
    interfaces: tuple = ("ModelExchange", "CoSimulation")
    directional_derivatives: bool = True
    sources: tuple = ROBOT_SOURCES        # its hand-written C, relative to fmu_src/
    headers: tuple = ROBOT_HEADERS        # the first is the one the core includes
    generated_sources: tuple = ("sr_equations.c", "sr_variables.c")
    generated_headers: tuple = ("sr_equations.h", "sr_variables.h")
    stop_time: float = 30.0               # the DefaultExperiment's
    # the DefaultExperiment's stepSize: the parameter whose start it is (the controller's
    # sample_step: a master at another step changes its sampling), or None: no stepSize
    step_size_parameter: str | None = None
    # the floor the hull is on: "rolling" (the paper's: it never lets go nor slides) or
    # "coulomb" (floor.py's law: sliding, flight and landings, as events); a Coulomb FMU is its
    # rolling model's (base, a key of MODELS) with the state grown, and compiles its equations
    floor: str = "rolling"
    base: str | None = None
    indicators: tuple = ()    # the event indicators' names (local outputs, in this order)

    def nominal(self, v: Var) -> float | None:
        """The nominal value of a continuous variable (what a Model Exchange integrator scales its
        absolute tolerance by), from the default robot's scale: lengths R_s, speeds R_s per second
        (rolling at 1 rad/s), accelerations g, forces the weight M g, torques m_P g R_p (what
        holds the pendulum level), energies M g R_s, powers m_P g R_p per second; angles and
        rates 1; the Coulomb floor's slip SLIP_NOMINAL_FRACTION of a speed. None where it is 1
        (the standard's default) or the model is no robot."""
        if self.role != "robot" or v.variability != "continuous" or v.type != "Float64" or v.slot == "time":
            return None
        p = {n: self.by_name[n].start for n in ("m_H", "m_Y", "m_P", "R_s", "R_p", "g")}
        weight = (p["m_H"] + p["m_Y"] + p["m_P"]) * p["g"]
        hold = p["m_P"] * p["g"] * p["R_p"]
        scale = {"m": p["R_s"], "m/s": p["R_s"], "m/s2": p["g"], "N": weight, "N.m": hold,
                 "J": weight * p["R_s"], "W": hold}.get(v.unit)
        if scale is not None and v.name in SLIP_STATES:
            scale *= SLIP_NOMINAL_FRACTION
        return None if scale is None else float(f"{scale:.3g}")

    def slot_members(self, slot):
        return [v for v in self.variables if v.slot == slot]

    @functools.cached_property
    def by_name(self):
        return {v.name: v for v in self.variables}

    def token(self):
        """Deterministic GUID / instantiationToken: changes whenever the interface does."""
        text = repr([(v.name, v.vr, v.causality, v.variability, v.unit, v.type, v.start)
                     for v in self.variables])
        return "{" + str(uuid.UUID(hashlib.sha256(text.encode()).hexdigest()[:32])) + "}"

    @property
    def generated_dir(self):
        """Where its generated C and XML files are, relative to fmu_src/."""
        return f"generated/{self.identifier}"

    @property
    def model_exchange(self) -> bool:
        return "ModelExchange" in self.interfaces

    def c_sources(self, version: int) -> list[str]:
        """Every C source of its FMI `version` binary, relative to fmu_src/."""
        return (CORE_SOURCES + LAYER_SOURCES[version] + list(self.sources)
                + [f"{self.generated_dir}/{g}" for g in self.generated_sources])

    def c_headers(self) -> list[str]:
        return (CORE_HEADERS + list(self.headers)
                + [f"{self.generated_dir}/{g}" for g in self.generated_headers])


PAPER = Model(
    "paper", "SphericalRobot",
    "Pendulum-actuated spherical robot (Singhal et al.): rolling hull, yoke and pendulum, "
    "YXZ Euler angles, rolling without slip", _variables(PARAMETERS + FRICTION_PARAMETERS + MOTOR_LIMIT_PARAMETERS, PAPER_STATES),
    about=(
        "The model of the paper: a spherical hull of radius R_s rolls without slipping on level "
        "ground; inside it a yoke hangs on the drive axle (the yoke z axis) and a pendulum hangs "
        "from the yoke, its centre of mass R_p from the hull centre. Two motors drive it: T_s "
        "turns the hull relative to the yoke about the drive axis (forward spin psi), T_p turns "
        "the pendulum relative to the yoke about the yoke x axis (beta), which tilts the robot "
        "(wobble theta) and turns it (precession phi).",
        "Coordinates q = (X, Z, phi, theta, psi, beta), YXZ Euler angles; two rolling "
        "constraints leave four independent velocities; Lagrange-d'Alembert equations derived "
        "with SymPy from the paper's definitions. As in the paper the yoke's x axis stays level "
        "and the inertias are the paper's approximations. The mass matrix stays regular at "
        "theta = +-90 deg, where the Euler angles have gimbal lock.",
    ),
    feedforward="m_P g R_p sin(theta + beta)",
    limitations=(
        "The yoke's x axis is held level (the paper's assumption); the physical robot's yoke may "
        "pitch about the drive axle: that is the model SphericalRobotFreeYoke.",
    ), indicators=MOTOR_INDICATOR_NAMES)
FREE_YOKE = Model(
    "free_yoke", "SphericalRobotFreeYoke",
    "Pendulum-actuated spherical robot (Singhal et al.) with a yoke that may pitch about "
    "the drive axis: rolling hull, pitching yoke and pendulum, rolling without slip",
    _variables(PARAMETERS + YOKE_PITCH_PARAMETERS + FRICTION_PARAMETERS + MOTOR_LIMIT_PARAMETERS,
               FREE_YOKE_STATES),
    about=(
        "The physical robot: the paper's model (a spherical hull of radius R_s rolling without "
        "slipping, a yoke on the drive axle, a pendulum whose centre of mass is R_p from the "
        "hull centre, motors T_s and T_p), except that the yoke hangs on the drive axle and may "
        "pitch about it (alpha), with an optional spring k_alpha and damper d_alpha (both 0 by "
        "default). With alpha held at 0 it is the paper's model.",
        "Coordinates q = (X, Z, phi, theta, alpha, psi, beta), G_R_Y = R_Y(phi) R_X(theta) "
        "R_Z(alpha); psi is still the hull relative to the yoke (the drive motor's angle). The "
        "same SymPy derivation as the paper's model gives its equations.",
    ),
    feedforward="m_P g R_p (sin theta cos beta + cos alpha cos theta sin beta), the exact hinge torque",
    limitations=(
        "theta = +-90 deg is a true singularity of the coordinates (phi and alpha turn about one "
        "axis): the FMU refuses theta within 5.7e-5 deg of 90 deg with a message naming the "
        "configuration; a Co-Simulation step that approaches it slowly spends its work limit "
        "before the Discard.",
    ),
    outputs_to_plot=("phi", "theta", "alpha", "X", "Z", "energy"), indicators=MOTOR_INDICATOR_NAMES)


# ------------------------------------------------------ the Coulomb floor ---
# The same robots on a floor that pushes but never pulls, with Coulomb friction mu and plastic
# landings (docs/model.md#the-coulomb-floor): the hull centre's height and the contact point's slip
# become states, so that with them 0 the state is the rolling model's and rolling keeps them 0
# exactly; after the rolling model's rows, so that those keep their places.
COULOMB_STATES = [
    ("Y", 33, "m", "hull centre height above the floor: R_s on the floor; a start value above R_s "
     "drops the robot, one below it is refused"),
    ("Y_dot", 34, "m/s", "hull centre vertical velocity (0 on the floor)"),
    ("slip_x", 35, "m/s", "the contact point's slip, global X: the hull centre's velocity less "
     "rolling's (0 while rolling; a start value sets the robot down sliding)"),
    ("slip_z", 36, "m/s", "the contact point's slip, global Z"),
    ("friction_work", 37, "J", "energy the floor's friction has dissipated: integral of the friction "
     "force times the slip (>= 0)"),
]
SLIP_STATES = tuple(name for name, *_ in COULOMB_STATES if name.startswith("slip_"))
# A slide ends where its slip stops, decided at slips far below rolling's speeds (the slip its
# friction stops within STICK_TIME, mu g 40 us: 5.5e-6 m/s at mu 0.014). An importer's absolute
# tolerance on a state is its rtol times the state's nominal: with a speed's nominal (R_s per
# second) the slip's was 1.5e-5 m/s at rtol 1e-4, the slide's last slip went below it unseen,
# the friction's direction turned at every step and CVODE stalled at 18 us steps (mxstep; the
# free scenario at mu 0.014). 1 % of a speed keeps the slip resolved there and at 1e-3.
SLIP_NOMINAL_FRACTION = 0.01
COULOMB_FRICTION = _p(
    "mu", 14, "1", 0.8, "the floor's Coulomb friction coefficient, for sticking and sliding alike: "
    "the hull slides where rolling needs more friction than mu times the normal force", min=1e-6)
_COULOMB_OUTPUT_TEXT = {
    "X_dot": "hull centre velocity, global X: rolling's plus slip_x",
    "Z_dot": "hull centre velocity, global Z: rolling's plus slip_z",
    "energy": "kinetic plus potential energy, potential datum at the sphere centre on the floor "
              "(Y = R_s); energy + friction_work + impact_loss - actuator_work stays constant",
    "normal_force": "the floor's normal force on the hull, positive pushing up; 0 in flight",
    "friction_ratio": "the floor's friction force over normal_force: below mu while rolling, mu while "
                      "sliding; 0 in flight",
}
COULOMB_OUTPUTS = [
    Var("slip_speed", 79, "output", "continuous", "output", "m/s", None,
        "the contact point's slip speed, the length of (slip_x, slip_z) (0 while rolling)", initial="calculated"),
    Var("contact_mode", 80, "output", "discrete", "output", "1", None,
        "the floor's contact: 0 rolling, 1 sliding, 2 flight; it changes at events", initial="calculated"),
    Var("impact_loss", 81, "output", "discrete", "output", "J", None,
        "energy the landings have dissipated (plastic: >= 0); it changes at landings", initial="calculated"),
    Var("event_contact", 82, "local", "continuous", "output", "1", None,
        "event indicator: rolling and sliding: normal_force [N] (lift-off where it falls through 0); "
        "flight: Y - R_s plus 1e-12 m [m] (touchdown)", initial="calculated"),
    Var("event_slip", 83, "local", "continuous", "output", "1", None,
        "event indicator: rolling: mu normal_force less the friction rolling needs [N] (a slide "
        "starts); sliding: the slip along the direction the slide began in, plus 1e-12 m/s [m/s] "
        "(it stops); flight: 1", initial="calculated"),
]
COULOMB_INDICATORS = ("event_contact", "event_slip")


def _on_coulomb_floor(m: Model, identifier: str) -> Model:
    """The rolling model m on the Coulomb floor: its rows, mu the law's, the floor's states
    after m's, the outputs the floor adds."""
    rows = [COULOMB_FRICTION if v.name == "mu" else v for v in m.variables]
    rows = [Var(**{**v.__dict__, "description": _COULOMB_OUTPUT_TEXT[v.name]})
            if v.name in _COULOMB_OUTPUT_TEXT else v for v in rows]
    y_start = {"Y": m.by_name["R_s"].start}      # on the floor at the default radius
    states = [Var(name, vr, "output", "continuous", "state", unit, y_start.get(name, 0.0), desc,
                  initial="exact") for name, vr, unit, desc in COULOMB_STATES]
    ders = [Var(f"der({name})", vr + DERIVATIVE_VR_OFFSET, "local", "continuous", "derivative",
                DERIVATIVE_UNIT[unit], None, f"time derivative of {name}", initial="calculated",
                derivative_of=name) for name, vr, unit, desc in COULOMB_STATES]
    last_state = max(i for i, v in enumerate(rows) if v.slot == "state")
    last_der = max(i for i, v in enumerate(rows) if v.slot == "derivative")
    rows = rows[:last_state + 1] + states + rows[last_state + 1:last_der + 1] + ders + rows[last_der + 1:]
    # the floor's outputs before the motors' indicators, so that the indicators are one run
    rows = [v for v in rows if v.name not in MOTOR_INDICATOR_NAMES] + COULOMB_OUTPUTS + MOTOR_INDICATORS
    return Model(
        f"{m.key}_coulomb", identifier,
        m.description.replace("rolling without slip", "on a floor with Coulomb friction: rolling, "
                              "sliding, flight and plastic landings as events"),
        tuple(rows), about=m.about + (
            "On the Coulomb floor (docs/model.md#the-coulomb-floor): the floor pushes but never pulls, "
            "with Coulomb friction mu. The hull rolls (the paper's constraints), slides (the friction "
            "mu N against the slip) or flies (no contact); it lands plastically. The switches are "
            "events: Model Exchange declares their indicators and switches in the event update, "
            "Co-Simulation locates each inside DoStep.",),
        feedforward=m.feedforward, limitations=m.limitations + (
            "The floor is rigid, flat and level; one point of contact, no rolling resistance, no "
            "restitution, one friction coefficient for sticking and sliding.",),
        outputs_to_plot=m.outputs_to_plot, directional_derivatives=m.directional_derivatives, sources=COULOMB_SOURCES,
        headers=COULOMB_HEADERS, floor="coulomb", base=m.key, indicators=COULOMB_INDICATORS + MOTOR_INDICATOR_NAMES)


PAPER_COULOMB = _on_coulomb_floor(PAPER, "SphericalRobotCoulomb")
FREE_YOKE_COULOMB = _on_coulomb_floor(FREE_YOKE, "SphericalRobotFreeYokeCoulomb")
FLOORS = ("rolling", "coulomb")


# ------------------------------------------------------------- controller ---
# The heading controller's signals are the robot's: its inputs are the robot's measured outputs
# and its outputs the robot's servo references, with the robot table's names, units and value
# references, so that a connection joins equal names.
MEASURED = ("phi", "theta", "theta_dot", "psi_dot")
COMMANDS = ("psi_dot_ref", "beta_ref")


def _measured(name):
    v = PAPER.by_name[name]
    return Var(name, v.vr, "input", "continuous", "input", v.unit, 0.0,
               f"measured {v.description} (the robot's output {name})")


def _command(name, what):
    v = PAPER.by_name[name]
    return Var(name, v.vr, "output", "discrete", "output", v.unit, None,
               f"{what} (to the robot's input {name})", initial="calculated")


_HALF_PI = math.pi / 2
CONTROLLER_VARIABLES = (
    Var("time", 0, "independent", "continuous", "time", "s", None, "simulation time"),
    _p("speed", 1, "rad/s", 1.0, "forward spin rate commanded (psi_dot_ref); the heading loop is "
       "scaled by psi_dot / speed, clipped to [0, 1], so that it acts once the robot rolls",
       variability="tunable", min=1e-6),
    _p("k_phi", 2, "1", -1.154, "heading gain: the heading term is k_phi s wrap(phi_ref - phi), "
       "limited to [beta_min, beta_max]; s is the speed scale (docs/controller.md)",
       variability="tunable"),
    _p("k_theta", 3, "1", 0.4298, "tilt gain: beta_ref += k_theta theta", variability="tunable"),
    _p("k_theta_dot", 4, "s", 0.4364, "wobble damping gain: beta_ref += k_theta_dot theta_dot",
       variability="tunable"),
    _p("beta_min", 5, "rad", -math.radians(15.0), "lower limit of beta_ref",
       variability="tunable", min=-_HALF_PI, max=0.0),
    _p("beta_max", 6, "rad", math.radians(15.0), "upper limit of beta_ref",
       variability="tunable", min=0.0, max=_HALF_PI),
    _p("sample_step", 7, "s", 0.01, "sample step: the controller samples its inputs at the first "
       "communication point at or after each multiple of it (at most once per point)",
       min=1e-6),
    *(_measured(n) for n in MEASURED),
    Var("phi_ref", 64, "input", "continuous", "input", "rad", 0.0, "heading reference"),
    _command("psi_dot_ref", "speed-loop reference: speed"),
    _command("beta_ref", "pendulum reference: heading loop plus wobble damping, limited to "
             "[beta_min, beta_max]"),
)

# What the controller's outputs depend on, read off its law (sr_controller.c; the robots' come
# from their derivation, dependencies.py): psi_dot_ref is the parameter speed; beta_ref reads every
# measured input, phi_ref, the speed and the gains and limits. tests/test_dependencies.py checks it.
CONTROLLER_DEPENDENCIES = {
    "psi_dot_ref": {"speed": "constant"},
    "beta_ref": {n: "dependent" for n in ("speed", "k_phi", "k_theta", "k_theta_dot", "beta_min", "beta_max")
                 + MEASURED + ("phi_ref",)},
}

CONTROLLER = Model(
    "controller", "SphericalRobotController",
    "Heading controller with wobble damping for the pendulum-actuated spherical robot: "
    "sampled output feedback from the robot's measured phi, theta, theta_dot, psi_dot to its "
    "servo references", CONTROLLER_VARIABLES,
    about=(
        "A discrete controller for the robot FMUs (SphericalRobot, SphericalRobotFreeYoke with "
        "servo = true): it commands the speed loop to psi_dot_ref = speed and turns the robot to "
        "the heading phi_ref through the pendulum reference beta_ref, damping the wobble theta "
        "through the same beta_ref. Connect the robot's outputs phi, theta, theta_dot, psi_dot to "
        "the inputs of the same names and psi_dot_ref, beta_ref to the robot's inputs.",
        "Law: beta_ref = clip(h + k_theta theta + k_theta_dot theta_dot, beta_min, beta_max), "
        "h = clip(k_phi s wrap(phi_ref - phi), beta_min, beta_max), s = clip(psi_dot / speed, 0, "
        "1), wrap to [-pi, pi]: the heading term saturates first, so that a large heading error "
        "leaves the tilt and wobble terms room to act. The default gains are designed from the "
        "paper's robot FMU's linear model at straight rolling (docs/controller.md).",
        "Sampling: at a sample instant the outputs follow the inputs set at that communication "
        "point (direct feedthrough), and hold until the next sample; DoStep moves the sample "
        "clock. A master that sets the controller's inputs, reads its outputs and then sets the "
        "robot's inputs before both step applies the law without delay.",
    ),
    limitations=(
        "No Model Exchange: the controller is discrete and has no continuous states.",
        "A communication step longer than sample_step samples once per communication step; one "
        "that is not a multiple of it samples at the first communication point at or after each "
        "sample instant.",
        "Forward rolling only (speed > 0); a heading error of exactly 180 deg turns one way.",
    ),
    outputs_to_plot=COMMANDS, role="controller", interfaces=("CoSimulation",), step_size_parameter="sample_step",
    directional_derivatives=False, sources=CONTROLLER_SOURCES, headers=CONTROLLER_HEADERS,
    generated_sources=("sr_variables.c",), generated_headers=("sr_variables.h",))

FMUS = {m.key: m for m in (PAPER, FREE_YOKE, PAPER_COULOMB, FREE_YOKE_COULOMB, CONTROLLER)}   # every FMU built
# the robots, --model: each names its rolling FMU and, through on_floor, its Coulomb one
MODELS = {k: m for k, m in FMUS.items() if m.role == "robot" and m.floor == "rolling"}
ROBOT_FMUS = {k: m for k, m in FMUS.items() if m.role == "robot"}   # on either floor


def on_floor(key: str, floor: str) -> Model:
    """The FMU of the robot `key` (a key of MODELS, or its CLI form) on `floor` (FLOORS)."""
    m = model(key)
    if floor not in FLOORS:
        raise ValueError(f"floor = {floor!r}: expected one of {', '.join(FLOORS)}")
    return m if floor == "rolling" else FMUS[f"{m.key}_coulomb"]


def name_of(key: str) -> str:
    """A model's name as people write it: its key with - for _ (paper, free-yoke), the
    --model value, a run's folder and a legend's label."""
    return key.replace("_", "-")


def fmu(key: str) -> Model:
    """Any FMU of FMUS by its key (or the CLI's form of it, - for _): the robots and the
    controller."""
    name = key.replace("-", "_")
    if name not in FMUS:
        raise ValueError(f"unknown FMU {key!r}: expected one of "
                         f"{', '.join(k.replace('_', '-') for k in FMUS)}")
    return FMUS[name]


def model_of_fmu(model_name: str) -> Model:
    """The model whose identifier is an FMU's modelName (its modelDescription says)."""
    for m in FMUS.values():
        if m.identifier == model_name:
            return m
    raise ValueError(f"{model_name!r} is not one of this project's models "
                     f"({', '.join(m.identifier for m in FMUS.values())})")


def model(key: str) -> Model:
    """The model named by the CLI's --model (paper | free-yoke) or its key."""
    name = key.replace("-", "_")
    if name not in MODELS:
        raise ValueError(f"unknown model {key!r}: expected one of "
                         f"{', '.join(k.replace('_', '-') for k in MODELS)}")
    return MODELS[name]
