"""Motor sets: values of the robot FMUs' motor-limit parameters (T_s_max, T_p_max, psi_dot_max,
beta_dot_ref_max; the variable table says what each does), by name or from a JSON file.

PLAUSIBLE is a motor set the paper's robot (2 kg, hull radius 0.15 m) could carry: two
small 12 V geared DC motors of the kind such robots are built with (a 37 mm gearmotor of
about 50:1 stalls near 2 N.m and runs about 200 rpm without load), used at half their
stall torque, the continuous rating a motor driver's current limit would set:

* T_s_max = 1.0 N.m, psi_dot_max = 20 rad/s: the hull motor.  The manoeuvre's 1 rad/s
  speed reference lies on the flat part of its line (95 % of T_s_max available), and
  1 N.m is about five times what rolling at that speed needs to start in a second.
* T_p_max = 1.0 N.m: the pendulum motor; holding the 1 kg pendulum at R_p = 0.09 m takes
  m_P g R_p sin(beta) = 0.23 N.m at the manoeuvre's 15 deg, 0.88 N.m at 90 deg.
* beta_dot_ref_max = 2.0 rad/s: the pendulum servo's speed, a geared position servo's
  (the 15 deg step then takes about 0.13 s; the PD alone would start at 2.6 rad/s).

The servo as the paper idealises it asks 50 N.m of the hull motor at t = 0 and 15.8 N.m of
the pendulum motor at the 5 s and 20 s steps (issue 22's measurement): this set is the
question whether the paper's claims survive motors that cannot give that.

SCALED ("scaled", for a campaign's drawn robots) is the plausible set scaled to each robot:
both motors work against the pendulum's weight (the hull motor's torque is reacted by the
pendulum swinging forward, the pendulum motor holds it), so their torque limits scale with
m_P g R_p over the default robot's (0.88 N.m), as the speed loop's gain scales with the
robot's inertia (population.py); the speeds, psi_dot_max and beta_dot_ref_max, stay the
plausible set's. For the default robot it is the plausible set exactly.
"""
from __future__ import annotations

import json
from pathlib import Path

from ..codegen import variables
from ..errors import InvalidValue

#: the motor-limit parameters, in the variable table's order
NAMES = tuple(v.name for v in variables.MOTOR_LIMIT_PARAMETERS)
PLAUSIBLE = {"T_s_max": 1.0, "T_p_max": 1.0, "psi_dot_max": 20.0, "beta_dot_ref_max": 2.0}
SETS = {"plausible": PLAUSIBLE}
SCALED = "scaled"
TORQUE_LIMITS = ("T_s_max", "T_p_max")


def pendulum_torque(p: dict) -> float:
    """m_P g R_p [N.m]: the pendulum's weight on its arm, what the motors' torques are for."""
    return p["m_P"] * p["g"] * p["R_p"]


def scaled(p: dict, model: str = "paper") -> dict:
    """The plausible set scaled to the robot p (a mapping of its parameters; g and whatever
    it lacks from the model's defaults): torque limits by m_P g R_p over the default robot's."""
    from .scenarios import parameter_defaults
    defaults = parameter_defaults(model)
    ratio = pendulum_torque(defaults | dict(p)) / pendulum_torque(defaults)
    return {k: v * ratio if k in TORQUE_LIMITS else v for k, v in PLAUSIBLE.items()}


def check_spec(spec: str) -> str:
    """spec if it names a motor set (one of SETS, "scaled", or a JSON file of one), else
    InvalidValue (name "limits"); what for_robot takes."""
    if spec != SCALED and spec not in SETS and not Path(spec).is_file():
        raise InvalidValue("limits", spec, f"one of {', '.join([*SETS, SCALED])} or a JSON file")
    if spec != SCALED:
        load(spec)          # a file's content is checked now, before a campaign's first run
    return spec


def for_robot(spec: str, p: dict, model: str = "paper") -> dict:
    """The motor set `spec` (check_spec's) for the robot p: "scaled" scaled to it, any other
    as it is."""
    return scaled(p, model) if spec == SCALED else load(spec)


def check(values: dict, source: str = "motor set") -> dict:
    """values as floats, or InvalidValue naming the entry that is not a motor limit's value."""
    unknown = [k for k in values if k not in NAMES]
    if unknown:
        raise InvalidValue("limits", source, f"motor limits only ({', '.join(NAMES)}), not {unknown[0]!r}")
    out = {}
    for k, v in values.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 <= v < float("inf"):
            raise InvalidValue("limits", source, f"{k} a finite number >= 0 (0: no limit), not {v!r}")
        out[k] = float(v)
    return out


def load(spec: str) -> dict:
    """A motor set by name (SETS) or from a JSON file of {name: value}; InvalidValue (name
    "limits") where it is neither or its content is not a motor set."""
    if spec in SETS:
        return dict(SETS[spec])
    path = Path(spec)
    if not path.is_file():
        raise InvalidValue("limits", spec, f"one of {', '.join(SETS)} or a JSON file")
    try:
        values = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise InvalidValue("limits", spec, f"a JSON file ({e})") from None
    if not isinstance(values, dict):
        raise InvalidValue("limits", spec, f"a JSON object of motor limits, not a {type(values).__name__}")
    return check(values, source=spec)
