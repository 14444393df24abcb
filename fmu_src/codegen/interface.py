"""The FMUs' interfaces as one table per model, and everything generated from them.

One row per model variable: name, value reference, causality, variability,
unit, start, bounds. From each model's table come its FMI 2.0 and FMI 3.0
modelDescription.xml files, the FMI 3.0 buildDescription.xml, and the C table
(fmu_src/generated/<model>/sr_variables.[ch]) through which the instance gets,
sets and checks values and names its log categories, so names, value
references, units, categories and C code cannot drift apart; and the
documentation every archive carries (documentation/index.html), whose prose
comes from the table's descriptions and the short per-model texts below.

Two models share the rows they have in common (same names, value references,
units and meanings): SphericalRobot, the paper's model, and
SphericalRobotFreeYoke, whose yoke may pitch about the drive axis.

Run as a module to (re)write the generated files:
    python -m spherical_robot.codegen.interface
"""
from __future__ import annotations

import functools
import hashlib
import html
import math
import uuid
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

from spherical_robot import __version__ as VERSION   # the one place the version is written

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


UNITS = [
    Unit("s", {"s": 1}),
    Unit("kg", {"kg": 1}),
    Unit("m", {"m": 1}),
    Unit("m/s", {"m": 1, "s": -1}),
    Unit("m/s2", {"m": 1, "s": -2}),
    Unit("rad", {"rad": 1}, ("deg", 180.0 / math.pi)),
    Unit("rad/s", {"rad": 1, "s": -1}, ("deg/s", 180.0 / math.pi)),
    Unit("rad/s2", {"rad": 1, "s": -2}, ("deg/s2", 180.0 / math.pi)),
    Unit("N.m", {"kg": 1, "m": 2, "s": -2}),
    Unit("J", {"kg": 1, "m": 2, "s": -2}),
    Unit("W", {"kg": 1, "m": 2, "s": -3}),
    Unit("N.m/rad", {"kg": 1, "m": 2, "s": -2, "rad": -1}),
    Unit("N.m.s/rad", {"kg": 1, "m": 2, "s": -1, "rad": -1}),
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
    open_bounds: bool = False     # checked in C: min < value < max (else min <= value <= max)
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
DERIVATIVE_UNIT = {"rad": "rad/s", "m": "m/s", "rad/s": "rad/s2", "J": "W"}
DERIVATIVE_VR_OFFSET = 20

PARAMETERS = [
    _p("m_H", 1, "kg", 0.6, "hull mass", min=0.0, open_bounds=True),
    _p("m_Y", 2, "kg", 0.4, "yoke mass", min=0.0, open_bounds=True),
    _p("m_P", 3, "kg", 1.0, "pendulum mass", min=0.0, open_bounds=True),
    _p("R_s", 4, "m", 0.15, "hull (sphere) radius", min=0.0, open_bounds=True),
    _p("R_p", 5, "m", 0.09, "pendulum centre of mass distance from the hull centre (< R_s)",
       min=0.0, open_bounds=True),
    _p("g", 6, "m/s2", 9.81, "gravitational acceleration", min=0.0),
    _p("servo", 7, "1", 0.0, "enable the paper's inner loops (speed loop on T_s, PD plus "
       "gravity feed-forward on T_p)", type="Boolean"),
    _p("k_psi_dot", 8, "N.m.s/rad", 50.0, "speed-loop gain: T_s += k_psi_dot (psi_dot_ref - psi_dot)",
       variability="tunable", min=0.0),
    _p("k_beta", 9, "N.m/rad", 400.0, "pendulum-loop stiffness: T_p += k_beta (beta_ref - beta)",
       variability="tunable", min=0.0),
    _p("d_beta", 10, "N.m.s/rad", 40.0, "pendulum-loop damping: T_p -= d_beta beta_dot",
       variability="tunable", min=0.0),
    _p("rtol", 11, "1", 1e-6, "relative tolerance of the embedded Co-Simulation solver",
       variability="tunable", min=0.0, max=1.0, open_bounds=True),
]
YOKE_PITCH_PARAMETERS = [
    _p("k_alpha", 12, "N.m/rad", 0.0, "yoke-pitch spring about the drive axis: torque -k_alpha alpha "
       "on the yoke (large k_alpha tends to the paper's level yoke)", variability="tunable", min=0.0),
    _p("d_alpha", 13, "N.m.s/rad", 0.0, "yoke-pitch damper about the drive axis: torque "
       "-d_alpha alpha_dot on the yoke", variability="tunable", min=0.0),
]
INPUTS_AND_OUTPUTS = [
    Var("T_s", 60, "input", "continuous", "input", "N.m", 0.0,
        "hull motor torque, hull relative to yoke about the drive axis (added to the servo's)"),
    Var("T_p", 61, "input", "continuous", "input", "N.m", 0.0,
        "pendulum motor torque, pendulum relative to yoke (added to the servo's)"),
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
        "hull motor torque applied (input plus servo)", initial="calculated"),
    Var("T_p_applied", 74, "output", "continuous", "output", "N.m", None,
        "pendulum motor torque applied (input plus servo)", initial="calculated"),
]
LOG_CATEGORIES = [
    ("logEvents", "lifecycle: instantiation, initialization, termination, state get/set"),
    ("logStatusWarning", "warnings"),
    ("logStatusDiscard", "steps discarded: solver could not meet rtol, singular configuration"),
    ("logStatusError", "errors: illegal calls, invalid values"),
    ("logSolver", "per-step statistics of the embedded solver (debug)"),
]


def _variables(parameters, states):
    rows = [Var("time", 0, "independent", "continuous", "time", "s", None, "simulation time")]
    rows += parameters
    rows += [Var(name, vr, "output", "continuous", "state", unit, 0.0, desc, initial="exact")
             for name, vr, unit, desc in states]
    rows += [Var(f"der({name})", vr + DERIVATIVE_VR_OFFSET, "local", "continuous", "derivative",
                 DERIVATIVE_UNIT[unit], None, f"time derivative of {name}", initial="calculated",
                 derivative_of=name) for name, vr, unit, desc in states]
    return tuple(rows + INPUTS_AND_OUTPUTS)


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
    "YXZ Euler angles, rolling without slip", _variables(PARAMETERS, PAPER_STATES),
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
    ))
FREE_YOKE = Model(
    "free_yoke", "SphericalRobotFreeYoke",
    "Pendulum-actuated spherical robot (Singhal et al.) with a yoke that may pitch about "
    "the drive axis: rolling hull, pitching yoke and pendulum, rolling without slip",
    _variables(PARAMETERS + YOKE_PITCH_PARAMETERS, FREE_YOKE_STATES),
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
    outputs_to_plot=("phi", "theta", "alpha", "X", "Z", "energy"))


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
       variability="tunable", min=0.0, open_bounds=True),
    _p("k_phi", 2, "1", -1.154, "heading gain: the heading term is k_phi s wrap(phi_ref - phi), "
       "limited to [beta_min, beta_max]; s is the speed scale (docs/controller.md)",
       variability="tunable"),
    _p("k_theta", 3, "1", 0.4298, "tilt gain: beta_ref += k_theta theta", variability="tunable"),
    _p("k_theta_dot", 4, "s", 0.4364, "wobble damping gain: beta_ref += k_theta_dot theta_dot",
       variability="tunable"),
    _p("beta_min", 5, "rad", -math.radians(15.0), "lower limit of beta_ref",
       variability="tunable", min=-_HALF_PI, max=0.0, open_bounds=True),
    _p("beta_max", 6, "rad", math.radians(15.0), "upper limit of beta_ref",
       variability="tunable", min=0.0, max=_HALF_PI, open_bounds=True),
    _p("sample_step", 7, "s", 0.01, "sample step: the controller samples its inputs at the first "
       "communication point at or after each multiple of it (at most once per point)",
       min=0.0, open_bounds=True),
    *(_measured(n) for n in MEASURED),
    Var("phi_ref", 64, "input", "continuous", "input", "rad", 0.0, "heading reference"),
    _command("psi_dot_ref", "speed-loop reference: speed"),
    _command("beta_ref", "pendulum reference: heading loop plus wobble damping, limited to "
             "[beta_min, beta_max]"),
)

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
    outputs_to_plot=COMMANDS, role="controller", interfaces=("CoSimulation",),
    directional_derivatives=False, sources=CONTROLLER_SOURCES, headers=CONTROLLER_HEADERS,
    generated_sources=("sr_variables.c",), generated_headers=("sr_variables.h",))

FMUS = {m.key: m for m in (PAPER, FREE_YOKE, CONTROLLER)}   # every FMU the project builds
MODELS = {k: m for k, m in FMUS.items() if m.role == "robot"}   # the robots: --model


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


def _c_ident(name):
    return name.replace("(", "_").replace(")", "")


HEADER_NOTE = "Generated by fmu_src/codegen/interface.py from its variable table. Do not edit."


def _licence_text():
    return (REPO / "LICENSE").read_text()


def copyright_line():
    """The LICENSE's copyright line, e.g. 'Copyright (c) 2026, the spherical-robot FMU developers'."""
    return next(line.strip() for line in _licence_text().splitlines() if line.startswith("Copyright"))


def author():
    """Who the copyright line names (after the year)."""
    return copyright_line().split(",", 1)[1].strip()


def _about_attrs():
    """fmiModelDescription's attributes on who made the FMU (FMI 2 and 3 alike)."""
    return dict(author=author(), version=VERSION, copyright=copyright_line(), license=LICENSE_SPDX,
                generationTool=GENERATION_TOOL)


def _fmt(x):
    return repr(float(x)) if x is not None else None


# ------------------------------------------------------------------ C side ---
def emit_c(m: Model):
    caus = {c: f"SR_CAUSALITY_{c.upper()}" for c in CAUSALITIES}
    var = {v: f"SR_{v.upper()}" for v in VARIABILITIES}
    h = [f"/* {HEADER_NOTE} */", "#ifndef SR_VARIABLES_H", "#define SR_VARIABLES_H", "",
         "#include <stddef.h>", "",
         f'#define SR_MODEL_IDENTIFIER "{m.identifier}"',
         f'#define SR_INSTANTIATION_TOKEN "{m.token()}"',
         "/* the model behind the core (its SR_ModelMemory and hooks) and what it provides */",
         f'#define SR_MODEL_HEADER "{Path(m.headers[0]).name}"',
         f"#define SR_PROVIDES_MODEL_EXCHANGE {int(m.model_exchange)}",
         f"#define SR_PROVIDES_DIRECTIONAL_DERIVATIVES {int(m.directional_derivatives)}", ""]
    for slot, prefix in (("parameter", "SR_P"), ("input", "SR_IN"), ("state", "SR_X"),
                         ("output", "SR_Y")):
        members = m.slot_members(slot)
        h.append("enum {")
        for i, v in enumerate(members):
            h.append(f"    {prefix}_{_c_ident(v.name)} = {i},")
        h.append(f"    {prefix}_COUNT = {len(members)}")
        h += ["};", ""]
    h += ["#define SR_NX SR_X_COUNT", "#define SR_NU SR_IN_COUNT", "#define SR_NY SR_Y_COUNT",
          "/* the length of an array of n values: C has no arrays of length 0 */",
          "#define SR_ARRAY_LENGTH(n) ((n) > 0 ? (n) : 1)", ""]
    h.append("enum {")
    for v in m.variables:
        h.append(f"    SR_VR_{_c_ident(v.name)} = {v.vr},")
    h += [f"    SR_VR_MAX = {max(v.vr for v in m.variables)}", "};", ""]
    h += ["/* The log categories modelDescription.xml declares, in its order. */", "typedef enum {"]
    for i, (name, _) in enumerate(LOG_CATEGORIES):
        h.append(f"    SR_LOG_{name} = {i},")
    h += [f"    SR_LOG_CATEGORY_COUNT = {len(LOG_CATEGORIES)}", "} SR_LogCategory;", ""]
    h += ["typedef enum { SR_FLOAT64, SR_BOOLEAN } SR_VarType;",
          "typedef enum { " + ", ".join(caus[c] for c in CAUSALITIES) + " } SR_Causality;",
          "typedef enum { " + ", ".join(var[v] for v in VARIABILITIES) + " } SR_Variability;"]
    h += [
        "typedef enum { SR_SLOT_TIME, SR_SLOT_PARAMETER, SR_SLOT_INPUT, SR_SLOT_STATE,",
        "               SR_SLOT_DERIVATIVE, SR_SLOT_OUTPUT } SR_Slot;",
        "",
        "typedef struct {",
        "    unsigned vr;",
        "    const char *name;",
        "    const char *unit;",
        "    SR_VarType type;",
        "    SR_Causality causality;",
        "    SR_Variability variability;",
        "    SR_Slot slot;",
        "    int index;          /* position within its slot's array */",
        "    int settable_start; /* initial=exact or a parameter/input: may be set before init */",
        "    double start;",
        "    double min, max;    /* -HUGE_VAL / HUGE_VAL where unbounded */",
        "    int open_bounds;    /* min < value < max instead of min <= value <= max */",
        "} SR_Variable;",
        "",
        "extern const SR_Variable SR_VARIABLES[];",
        "extern const size_t SR_VARIABLE_COUNT;",
        "/* Names as modelDescription.xml writes them, indexed by the enums above. */",
        "extern const char *const SR_LOG_CATEGORY_NAMES[SR_LOG_CATEGORY_COUNT];",
        f"extern const char *const SR_CAUSALITY_NAMES[{len(CAUSALITIES)}];",
        f"extern const char *const SR_VARIABILITY_NAMES[{len(VARIABILITIES)}];",
        "",
        "/* The variable with value reference vr, or NULL. */",
        "const SR_Variable *sr_variable(unsigned vr);",
        "",
        "#endif", ""]
    c = [f"/* {HEADER_NOTE} */", "#include <math.h>", '#include "sr_variables.h"', "",
         "const SR_Variable SR_VARIABLES[] = {"]
    index = {}
    for v in m.variables:
        members = m.slot_members(v.slot) if v.slot != "time" else [v]
        index[v.name] = members.index(v)
    for v in sorted(m.variables, key=lambda v: v.vr):
        settable = int(v.causality in ("parameter", "input") or v.initial == "exact")
        lo = "-HUGE_VAL" if v.min is None else _fmt(v.min)
        hi = "HUGE_VAL" if v.max is None else _fmt(v.max)
        start = _fmt(v.start) if v.start is not None else "0.0"
        c.append(f'    {{{v.vr}, "{v.name}", "{v.unit}", SR_{v.type.upper()}, {caus[v.causality]}, '
                 f'{var[v.variability]}, SR_SLOT_{v.slot.upper()}, {index[v.name]}, {settable}, '
                 f'{start}, {lo}, {hi}, {int(v.open_bounds)}}},')
    c += ["};", "", "const size_t SR_VARIABLE_COUNT = sizeof(SR_VARIABLES) / sizeof(SR_VARIABLES[0]);", "",
          "const char *const SR_LOG_CATEGORY_NAMES[SR_LOG_CATEGORY_COUNT] = {"]
    c += [f'    "{name}",' for name, _ in LOG_CATEGORIES]
    c += ["};", ""]
    for array, names in (("SR_CAUSALITY_NAMES", CAUSALITIES), ("SR_VARIABILITY_NAMES", VARIABILITIES)):
        c += [f"const char *const {array}[{len(names)}] = {{" + ", ".join(f'"{n}"' for n in names) + "};"]
    c += ["",
          "const SR_Variable *sr_variable(unsigned vr)",
          "{",
          "    /* the table is sorted by value reference */",
          "    size_t lo = 0, hi = SR_VARIABLE_COUNT;",
          "    while (lo < hi) {",
          "        size_t mid = lo + (hi - lo) / 2;",
          "        if (SR_VARIABLES[mid].vr == vr) return &SR_VARIABLES[mid];",
          "        if (SR_VARIABLES[mid].vr < vr) lo = mid + 1; else hi = mid;",
          "    }",
          "    return NULL;",
          "}", ""]
    return "\n".join(h), "\n".join(c)


# ---------------------------------------------------------------- XML side ---
def _attrs(**kw):
    return "".join(f" {k}={quoteattr(str(v))}" for k, v in kw.items() if v is not None)


def _unit_definitions(version):
    lines = ["  <UnitDefinitions>"]
    for u in UNITS:
        base = _attrs(**u.base)
        if version == 2:
            lines.append(f"    <Unit name={quoteattr(u.name)}>")
            lines.append(f"      <BaseUnit{base}/>")
            if u.display:
                lines.append(f"      <DisplayUnit name={quoteattr(u.display[0])} "
                             f"factor=\"{u.display[1]!r}\"/>")
            lines.append("    </Unit>")
        else:
            lines.append(f"    <Unit name={quoteattr(u.name)}>")
            lines.append(f"      <BaseUnit{base}/>")
            if u.display:
                lines.append(f"      <DisplayUnit name={quoteattr(u.display[0])} "
                             f"factor=\"{u.display[1]!r}\"/>")
            lines.append("    </Unit>")
    lines.append("  </UnitDefinitions>")
    return lines


def _log_categories():
    lines = ["  <LogCategories>"]
    for name, desc in LOG_CATEGORIES:
        lines.append(f"    <Category{_attrs(name=name, description=desc)}/>")
    lines.append("  </LogCategories>")
    return lines


def _start_text(v):
    if v.type == "Boolean":
        return "true" if v.start else "false"
    return repr(float(v.start))


def _sources(m, version):
    return [Path(p).name for p in m.c_sources(version)]


def _default_experiment(m):
    return f'  <DefaultExperiment startTime="0.0" stopTime="{m.stop_time!r}" tolerance="1e-06"/>'


def _variable_attrs(v, version):
    unit = None if v.type == "Boolean" or v.unit == "1" else v.unit
    a = dict(name=v.name, valueReference=v.vr, description=v.description or None,
             causality=v.causality, variability=v.variability, initial=v.initial)
    if v.causality == "independent":
        a["variability"] = "continuous"
    return a, unit


def emit_fmi2(m: Model):
    order = m.variables  # ModelVariables order defines the 1-based indices
    idx = {v.name: i + 1 for i, v in enumerate(order)}
    cap = dict(modelIdentifier=m.identifier, canGetAndSetFMUstate="true",
               canSerializeFMUstate="true",
               providesDirectionalDerivative=str(m.directional_derivatives).lower(),
               canNotUseMemoryManagementFunctions="true")
    src = ["      <SourceFiles>"] + [f"        <File name=\"{s}\"/>" for s in _sources(m, 2)] + \
          ["      </SourceFiles>"]
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', f"<!-- {HEADER_NOTE} -->",
             f"<fmiModelDescription{_attrs(fmiVersion='2.0', modelName=m.identifier, guid=m.token(), description=m.description, **_about_attrs(), variableNamingConvention='structured', numberOfEventIndicators=0)}>",
             *([f"  <ModelExchange{_attrs(**cap)}>", *src, "  </ModelExchange>"] if m.model_exchange else []),
             f"  <CoSimulation{_attrs(**cap, canHandleVariableCommunicationStepSize='true', canInterpolateInputs='false', maxOutputDerivativeOrder=0)}>",
             *src, "  </CoSimulation>"]
    lines += _unit_definitions(2)
    lines += _log_categories()
    lines.append(_default_experiment(m))
    lines.append("  <ModelVariables>")
    for v in order:
        a, unit = _variable_attrs(v, 2)
        lines.append(f"    <!-- index {idx[v.name]} -->")
        lines.append(f"    <ScalarVariable{_attrs(**a)}>")
        if v.type == "Boolean":
            start = _start_text(v) if v.start is not None else None
            lines.append(f"      <Boolean{_attrs(start=start)}/>")
        else:
            ta = dict(unit=unit, displayUnit=DISPLAY.get(v.unit) if unit else None)
            if v.derivative_of:
                ta["derivative"] = idx[v.derivative_of]
            if v.min is not None:
                ta["min"] = repr(float(v.min))
            if v.max is not None:
                ta["max"] = repr(float(v.max))
            if v.start is not None:
                ta["start"] = _start_text(v)
            lines.append(f"      <Real{_attrs(**ta)}/>")
        lines.append("    </ScalarVariable>")
    lines.append("  </ModelVariables>")
    lines.append("  <ModelStructure>")
    outputs = [v for v in order if v.causality == "output"]
    ders = [v for v in order if v.derivative_of]
    initial = [v for v in order if (v.causality == "output" and v.initial == "calculated")
               or v.derivative_of]
    for tag, vs in (("Outputs", outputs), ("Derivatives", ders), ("InitialUnknowns", initial)):
        if not vs:      # the schema wants at least one Unknown in each list it is given
            continue
        lines.append(f"    <{tag}>")
        for v in sorted(vs, key=lambda v: idx[v.name]):
            lines.append(f"      <Unknown index=\"{idx[v.name]}\"/>")
        lines.append(f"    </{tag}>")
    lines += ["  </ModelStructure>", "</fmiModelDescription>", ""]
    return "\n".join(lines)


def emit_fmi3(m: Model):
    derivatives = str(m.directional_derivatives).lower()
    cap = dict(modelIdentifier=m.identifier, canGetAndSetFMUState="true",
               canSerializeFMUState="true", providesDirectionalDerivatives=derivatives,
               providesAdjointDerivatives=derivatives)
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', f"<!-- {HEADER_NOTE} -->",
             f"<fmiModelDescription{_attrs(fmiVersion='3.0', modelName=m.identifier, instantiationToken=m.token(), description=m.description, **_about_attrs(), variableNamingConvention='structured')}>",
             *([f"  <ModelExchange{_attrs(**cap)}/>"] if m.model_exchange else []),
             f"  <CoSimulation{_attrs(**cap, canHandleVariableCommunicationStepSize='true', hasEventMode='false', canReturnEarlyAfterIntermediateUpdate='false', providesIntermediateUpdate='false', maxOutputDerivativeOrder=0)}/>"]
    lines += _unit_definitions(3)
    lines += _log_categories()
    lines.append(_default_experiment(m))
    lines.append("  <ModelVariables>")
    for v in m.variables:
        a, unit = _variable_attrs(v, 3)
        if v.type == "Boolean":
            a["start"] = _start_text(v)
            lines.append(f"    <Boolean{_attrs(**a)}/>")
            continue
        a["unit"] = unit
        a["displayUnit"] = DISPLAY.get(v.unit) if unit else None
        if v.derivative_of:
            a["derivative"] = m.by_name[v.derivative_of].vr
        if v.min is not None:
            a["min"] = repr(float(v.min))
        if v.max is not None:
            a["max"] = repr(float(v.max))
        if v.start is not None:
            a["start"] = _start_text(v)
        lines.append(f"    <Float64{_attrs(**a)}/>")
    lines.append("  </ModelVariables>")
    lines.append("  <ModelStructure>")
    for v in m.variables:
        if v.causality == "output":
            lines.append(f"    <Output valueReference=\"{v.vr}\"/>")
    for v in m.variables:
        if v.derivative_of:
            lines.append(f"    <ContinuousStateDerivative valueReference=\"{v.vr}\"/>")
    for v in m.variables:
        if (v.causality == "output" and v.initial == "calculated") or v.derivative_of:
            lines.append(f"    <InitialUnknown valueReference=\"{v.vr}\"/>")
    lines += ["  </ModelStructure>", "</fmiModelDescription>", ""]
    return "\n".join(lines)


def emit_build_description(m: Model):
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', f"<!-- {HEADER_NOTE} -->",
             '<fmiBuildDescription fmiVersion="3.0">',
             f"  <BuildConfiguration modelIdentifier=\"{m.identifier}\">",
             '    <SourceFileSet language="C99">']
    lines += [f"      <SourceFile name=\"{s}\"/>" for s in _sources(m, 3)]
    lines += ["    </SourceFileSet>", "  </BuildConfiguration>", "</fmiBuildDescription>", ""]
    return "\n".join(lines)


CONTROLLER_DOC = "docs/controller.md"       # relative to the checkout; its table is generated
README_BEGIN = "<!-- interface table: generated by fmu_src/codegen/interface.py -->"
README_END = "<!-- end of interface table -->"


def _markdown_row(v):
    unit = v.unit if v.unit != "1" else ""
    if v.unit in DISPLAY:
        unit += f" (display {DISPLAY[v.unit]})"
    start = "" if v.start is None else _start_text(v)
    return (f"| `{v.name}` | {v.vr} | {v.causality} | {v.variability} | {unit} | {start} | "
            f"{v.description} |")


def emit_markdown_table():
    """The README's interface tables, so that the documentation cannot drift either: the
    paper's model in full, then what the free-yoke model adds (every other row is the same)."""
    head = ["| name | vr | causality | variability | unit | start | description |",
            "|---|---|---|---|---|---|---|"]
    ders = [v.vr for v in PAPER.variables if v.slot == "derivative"]
    rows = [f"`{PAPER.identifier}`:", ""] + head
    rows += [_markdown_row(v) for v in PAPER.variables if v.slot != "derivative"]
    rows.append(f"| `der(x)` for each state x | {min(ders)}-{max(ders)} | local | continuous | | | "
                f"the state derivatives Model Exchange importers integrate (vr of x + "
                f"{DERIVATIVE_VR_OFFSET}) |")
    paper = set(PAPER.by_name)
    extra = [v for v in FREE_YOKE.variables if v.name not in paper and v.slot != "derivative"]
    rows += ["", f"`{FREE_YOKE.identifier}` has every row above and these:", ""] + head
    rows += [_markdown_row(v) for v in extra]
    return "\n".join([README_BEGIN] + rows + [README_END])


def readme_with_table(text, table=None):
    """text with its generated table (between README_BEGIN and README_END) rewritten: the
    robots' (the README's) or the one given."""
    a, b = text.index(README_BEGIN), text.index(README_END) + len(README_END)
    return text[:a] + (emit_markdown_table() if table is None else table) + text[b:]


def emit_controller_table():
    """docs/controller.md's interface table of the controller."""
    head = ["| name | vr | causality | variability | unit | start | description |",
            "|---|---|---|---|---|---|---|"]
    rows = [f"`{CONTROLLER.identifier}`:", ""] + head + [_markdown_row(v) for v in CONTROLLER.variables]
    return "\n".join([README_BEGIN] + rows + [README_END])


# ------------------------------------------------------- documentation side ---
# What every model's page says beyond its table and its own texts (Model.about, .feedforward,
# .limitations). Plain text: the emitter escapes it.
SIGN_CONVENTIONS = (
    "Y is up. The potential datum is the sphere centre, so energy starts at -m_P g R_p at rest.",
    "phi turns the yoke about the global vertical Y, theta about the yoke x axis, psi the hull "
    "about the yoke z axis (the drive axis), beta the pendulum relative to the yoke about the "
    "yoke x axis; positive angles follow the right-hand rule.",
    "With phi = 0, psi_dot > 0 rolls the robot towards negative X (X_dot = -R_s psi_dot).",
    "In the paper's turning manoeuvre (beta = +15 deg) the equations make phi decrease, although "
    "the paper's text says phi keeps increasing; the FMU follows the equations.",
    "T_s and T_p act between the yoke and the hull, and between the yoke and the pendulum: "
    "positive torque drives psi and beta positive.",
)
LIMITATIONS = (      # of every FMU
    "fmi3GetVariableDependencies returns Error: the modelDescription declares no dependencies "
    "(every unknown may depend on every known), which is correct but not sparse.",
    "A rejected call returns Error but does not move the instance into the standard's error "
    "state: it changes nothing, so the master may go on or restore an FMU state.",
    "The archive's binaries/ folder holds the platforms it was built for; on others, build it "
    "from sources/ (it is also a source FMU), for example with fmpy compile.",
)
ROBOT_LIMITATIONS = (
    "Rolling without slipping on level ground: no slip, no bouncing, no contact model.",
    "The FMI tolerance argument is ignored: the embedded Co-Simulation solver (RODASP) uses the "
    "parameter rtol. Co-Simulation holds inputs over a step (canInterpolateInputs = false); "
    "the model has no events.",
    "Finite but meaningless start values (for example theta = 1e300 rad) are accepted; steps "
    "from there are bounded by a work limit (Discard) but may take seconds each.",
    "The paper gives no numbers: the default parameters and gains describe a plausible indoor "
    "robot, not a measured one.",
)

_CSS = """body { font-family: sans-serif; max-width: 60em; margin: 1em auto; padding: 0 1em; line-height: 1.4; }
table { border-collapse: collapse; font-size: 90%; }
th, td { border: 1px solid #999; padding: 0.2em 0.5em; text-align: left; vertical-align: top; }
th { background: #e8eef4; }
code, pre { font-family: monospace; }
pre { background: #f4f4f4; padding: 0.5em; overflow-x: auto; }"""


def _e(text):
    return html.escape(str(text), quote=True)


def _unit_text(v):
    return "" if v.unit == "1" else v.unit


def _range_text(v):
    if v.min is None and v.max is None:
        return ""
    lo, hi = ("<" if v.open_bounds else "<="), ("<" if v.open_bounds else "<=")
    parts = []
    if v.min is not None:
        parts.append(f"{v.min!r} {lo}")
    parts.append(v.name)
    if v.max is not None:
        parts.append(f"{hi} {v.max!r}")
    return " ".join(parts)


def _html_table(table_id, head, rows):
    out = [f'<table id="{table_id}">', "<tr>" + "".join(f"<th>{_e(h)}</th>" for h in head) + "</tr>"]
    for row in rows:
        out.append("<tr>" + "".join(f"<td>{cell}</td>" for cell in row) + "</tr>")
    out.append("</table>")
    return out


def _fmpy_snippet(m):
    outputs = ", ".join(f'"{n}"' for n in m.outputs_to_plot)
    return f"""import numpy as np
from fmpy import simulate_fmu

# the paper's manoeuvre: psi_dot_ref 1 rad/s; beta_ref 15 deg at 5 s, 0 at 20 s (repeated time = step)
b = np.radians(15)
inputs = np.array([(0, 1.0, 0), (5, 1.0, 0), (5, 1.0, b), (20, 1.0, b), (20, 1.0, 0), (30, 1.0, 0)],
                  dtype=[("time", float), ("psi_dot_ref", float), ("beta_ref", float)])
result = simulate_fmu("{m.identifier}.fmu", stop_time=30, output_interval=0.01,
                      start_values={{"servo": True}}, input=inputs,
                      output=[{outputs}])"""


def _interfaces_text(m):
    names = {"ModelExchange": "Model Exchange", "CoSimulation": "Co-Simulation"}
    return " and ".join(names[i] for i in reversed(m.interfaces))


def _robot_sections(m):
    """What a robot's page says between its tables and its limitations."""
    p = m.by_name
    gains = ", ".join(f"{n} = {p[n].start!r} {p[n].unit}" for n in ("k_psi_dot", "k_beta", "d_beta"))
    servo = [f"T_s_applied = T_s + k_psi_dot (psi_dot_ref - psi_dot)",
             f"T_p_applied = T_p + tau_g + k_beta (beta_ref - beta) - d_beta beta_dot",
             f"tau_g = {m.feedforward}"]
    lines = ['<h2 id="servo">Servo law</h2>',
             f"<p>With servo = true (default {_e(_start_text(p['servo']))}) the paper's inner "
             "loops act inside the continuous dynamics, so a master may step coarsely: a speed "
             "loop on the hull motor and a PD loop with gravity feed-forward tau_g on the "
             "pendulum motor, added to the inputs T_s and T_p:</p>",
             "<pre>" + _e("\n".join(servo)) + "</pre>",
             f"<p>Default gains: {_e(gains)}. With servo = false the applied torques are the "
             "inputs T_s and T_p; psi_dot_ref and beta_ref are then unused. The outputs "
             "T_s_applied and T_p_applied report what acts.</p>",
             '<h2 id="signs">Sign conventions</h2>', "<ul>"]
    lines += [f"<li>{_e(t)}</li>" for t in SIGN_CONVENTIONS]
    lines += ["</ul>", '<h2 id="running">How to run it</h2>',
              "<p>With FMPy (Co-Simulation with the embedded solver; "
              "fmi_type=\"ModelExchange\" integrates it with FMPy's CVODE instead). Inputs that "
              "change over time go in input= as a structured array with a time column; constant "
              "ones may go in start_values.</p>",
              "<pre>" + _e(_fmpy_snippet(m)) + "</pre>"]
    return lines


def _controller_sections(m):
    """The controller's page: how to wire it (its law and sampling are in Model.about)."""
    wiring = [f"robot.{n} -> {m.identifier}.{n}" for n in MEASURED] + \
             [f"{m.identifier}.{n} -> robot.{n}" for n in COMMANDS]
    return ['<h2 id="wiring">Connections</h2>',
            "<p>To a robot FMU with servo = true, equal names joined; per communication step "
            "from t: set the controller's inputs from the robot's outputs at t, get the "
            "controller's outputs, set them as the robot's inputs, then step both:</p>",
            "<pre>" + _e("\n".join(wiring)) + "</pre>"]


SECTIONS = {"robot": _robot_sections, "controller": _controller_sections}
LIMITATIONS_OF_ROLE = {"robot": ROBOT_LIMITATIONS, "controller": ()}


def emit_documentation(m: Model):
    """documentation/index.html of the model's FMUs: self-contained (no scripts, images, links
    or styles from outside), every text escaped."""
    params = m.slot_members("parameter")
    lines = ["<!DOCTYPE html>", f"<!-- {HEADER_NOTE} -->", '<html lang="en">', "<head>",
             '<meta charset="utf-8">', f"<title>{_e(m.identifier)}</title>",
             f"<style>\n{_CSS}\n</style>", "</head>", "<body>",
             f"<h1>{_e(m.identifier)}</h1>",
             f"<p>{_e(m.description)}.</p>",
             f"<p>FMU made by {_e(GENERATION_TOOL)} (FMI 2.0 and 3.0, {_e(_interfaces_text(m))}). "
             f"{_e(copyright_line())}; licence {_e(LICENSE_SPDX)}.</p>",
             '<h2 id="model">The model</h2>']
    lines += [f"<p>{_e(t)}</p>" for t in m.about]
    lines += [f"<p>It {'implements' if m.role == 'robot' else 'is made for the robot of'} "
              f"{_e(PAPER_REFERENCE)}.</p>",
              '<h2 id="interface">Interface</h2>']
    if m.slot_members("state"):
        lines.append("<p>Every model variable, as the modelDescription declares it. States are "
                     "outputs with initial = exact: set them before initialization to choose the "
                     "start state (default: at rest, upright). Angles are in rad (displayed in "
                     "deg).</p>")
    else:
        lines.append("<p>Every model variable, as the modelDescription declares it. Angles are "
                     "in rad (displayed in deg).</p>")
    head = ["name", "vr", "causality", "variability", "unit", "display unit", "start", "range",
            "description"]
    rows = [[f"<code>{_e(v.name)}</code>", str(v.vr), _e(v.causality), _e(v.variability),
             _e(_unit_text(v)), _e(DISPLAY.get(v.unit, "")),
             "" if v.start is None else _e(_start_text(v)), _e(_range_text(v)), _e(v.description)]
            for v in m.variables]
    lines += _html_table("interface-table", head, rows)
    fixed = ", ".join(v.name for v in params if v.variability == "fixed")
    lines += ['<h2 id="parameters">Parameters and their defaults</h2>',
              f"<p>{_e(fixed)} are fixed (set them before initialization); the others are "
              "tunable between steps.</p>"]
    rows = [[f"<code>{_e(v.name)}</code>", _e(_start_text(v)), _e(_unit_text(v)), _e(v.variability),
             _e(_range_text(v)), _e(v.description)] for v in params]
    lines += _html_table("parameter-table", ["name", "default", "unit", "variability", "range",
                                             "description"], rows)
    lines += SECTIONS[m.role](m)
    lines += ['<h2 id="limitations">Limitations</h2>', "<ul>"]
    lines += [f"<li>{_e(t)}</li>" for t in m.limitations + LIMITATIONS_OF_ROLE[m.role] + LIMITATIONS]
    lines += ["</ul>", '<h2 id="licence">Licence</h2>',
              f"<p>{_e(LICENSE_SPDX)}: the full text is in the archive at "
              f"{_e(LICENSE_IN_ARCHIVE[3])} (FMI 3.0) or {_e(LICENSE_IN_ARCHIVE[2])} (FMI 2.0).</p>",
              "</body>", "</html>", ""]
    return "\n".join(lines)


def emit_cmake_sources():
    """The lists CMakeLists.txt builds from: the same lists the archives ship."""
    lines = [f"# {HEADER_NOTE}",
             "set(SR_FMUS " + " ".join(m.identifier for m in FMUS.values()) + ")",
             "set(SR_ROBOTS " + " ".join(m.identifier for m in MODELS.values()) + ")",
             "set(SR_CORE_SOURCES " + " ".join(CORE_SOURCES) + ")"]
    for version, sources in LAYER_SOURCES.items():
        lines.append(f"set(SR_LAYER_SOURCES_{version} " + " ".join(sources) + ")")
    for m in FMUS.values():
        lines.append(f"set(SR_SOURCES_{m.identifier} " + " ".join(
            list(m.sources) + [f"{m.generated_dir}/{g}" for g in m.generated_sources]) + ")")
    return "\n".join(lines) + "\n"


def generate():
    if not (REPO / "README.md").is_file() or not SRC.is_dir():
        raise RuntimeError(f"regenerating needs a source checkout; {REPO} is not one")
    files = {SRC / "generated" / "sr_sources.cmake": emit_cmake_sources(),
             SRC / LICENSE_COPY: _licence_text(),
             REPO / "README.md": readme_with_table((REPO / "README.md").read_text()),
             REPO / CONTROLLER_DOC: readme_with_table((REPO / CONTROLLER_DOC).read_text(),
                                                      emit_controller_table())}
    for m in FMUS.values():
        out = SRC / m.generated_dir
        h, c = emit_c(m)
        files.update({out / "sr_variables.h": h, out / "sr_variables.c": c,
                      out / "fmi2" / "modelDescription.xml": emit_fmi2(m),
                      out / "fmi3" / "modelDescription.xml": emit_fmi3(m),
                      out / "fmi3" / "buildDescription.xml": emit_build_description(m),
                      out / "documentation" / "index.html": emit_documentation(m)})
    return files


def main():
    for path, text in generate().items():
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
        print(f"wrote {path.relative_to(REPO)}")


if __name__ == "__main__":
    main()
