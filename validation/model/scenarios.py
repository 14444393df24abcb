"""The manoeuvres every engine runs: piecewise-constant inputs, parameters, start state.

Inputs switch only at the listed times and are held in between, as a
Co-Simulation master holds them over a communication step.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..codegen import variables



def parameter_defaults(model: str | variables.Model = "paper") -> dict:
    """Every parameter of a model (a robot's key, or any FMU's table) with its start value
    from the variable table."""
    table = model if isinstance(model, variables.Model) else variables.model(model)
    return {v.name: (bool(v.start) if v.type == "Boolean" else v.start) for v in table.slot_members("parameter")}


def state_names(model: str = "paper") -> list[str]:
    return [v.name for v in variables.model(model).slot_members("state")]


# the paper's model; the inputs are the same in every model
STATE_NAMES = state_names("paper")
INPUT_NAMES = [v.name for v in variables.PAPER.slot_members("input")]
DEFAULT_PARAMETERS = parameter_defaults("paper")


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    t_end: float
    parameters: dict = field(default_factory=dict)     # overrides of the defaults
    initial: dict = field(default_factory=dict)        # start values of states
    schedule: tuple = ()                               # ((t_switch, {input: value}), ...)

    def inputs_at(self, t: float) -> dict:
        """Inputs in force at time t (a switch at t applies from t on)."""
        values = {name: 0.0 for name in INPUT_NAMES}
        for t_switch, change in self.schedule:
            if t >= t_switch - 1e-12:
                values.update(change)
        return values

    def switch_times(self) -> list[float]:
        return sorted({t for t, _ in self.schedule if 0.0 < t < self.t_end})

    def check_grid(self, step: float) -> None:
        """Raise unless every input switch lies on the communication grid of `step`."""
        for ts in self.switch_times():
            if abs(ts / step - round(ts / step)) > 1e-9:
                raise ValueError(f"input switch at t = {ts} s is not on the communication grid of {step} s")

    def with_parameters(self, params: dict, model: str = "paper") -> dict:
        """The model's defaults, then the scenario's parameters, then params."""
        merged = parameter_defaults(model)
        merged.update(self.parameters)
        merged.update(params)
        return merged


TURNING = Scenario(
    "turning",
    "The paper's manoeuvre: speed loop at psi_dot_ref = 1 rad/s, pendulum to 15 deg at 5 s, "
    "back to 0 at 20 s",
    30.0, {"servo": True}, {},
    ((0.0, {"psi_dot_ref": 1.0, "beta_ref": 0.0}),
     (5.0, {"beta_ref": math.radians(15.0)}),
     (20.0, {"beta_ref": 0.0})))

STRAIGHT = Scenario(
    "straight", "Constant T_s = 0.02 N.m from rest, servo off: straight rolling",
    5.0, {"servo": False}, {}, ((0.0, {"T_s": 0.02}),))

FREE = Scenario(
    "free", "Zero torques from a tilted (10 deg), spinning (2 rad/s) start, servo off",
    5.0, {"servo": False}, {"theta": math.radians(10.0), "psi_dot": 2.0}, ())

ROCKING = Scenario(
    "rocking", "Small tilt (2 deg) at rest, pendulum held at beta = 0 by the servo",
    5.0, {"servo": True}, {"theta": math.radians(2.0)},
    ((0.0, {"psi_dot_ref": 0.0, "beta_ref": 0.0}),))

SCENARIOS = {s.name: s for s in (TURNING, STRAIGHT, FREE, ROCKING)}
