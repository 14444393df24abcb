"""The manoeuvres every engine runs: piecewise-constant inputs, parameters, start state.

Inputs switch only at the listed times and are held in between, as a
Co-Simulation master holds them over a communication step.
"""
from __future__ import annotations

import dataclasses

import math
from dataclasses import dataclass, field

from ..codegen import variables
from ..errors import InvalidValue



def parameter_defaults(model: str | variables.Model = "paper") -> dict:
    """Every parameter of a model (a robot's key, or any FMU's table) with its start value
    from the variable table."""
    table = model if isinstance(model, variables.Model) else variables.model(model)
    return {v.name: (bool(v.start) if v.type == "Boolean" else v.start) for v in table.slot_members("parameter")}


def state_names(model: str | variables.Model = "paper") -> list[str]:
    """The states of a model (a robot's key, or any FMU's table: the Coulomb floor's has more)."""
    table = model if isinstance(model, variables.Model) else variables.model(model)
    return [v.name for v in table.slot_members("state")]


def with_start_values(scenario: "Scenario", values: dict, model: str | variables.Model = "paper"):
    """(the scenario with the model's states among `values` as its start values, the rest of
    `values`: the parameters), so that every engine starts from them."""
    states = set(state_names(model))
    initial = {k: v for k, v in values.items() if k in states}
    params = {k: v for k, v in values.items() if k not in states}
    if initial:
        scenario = dataclasses.replace(scenario, initial={**scenario.initial, **initial})
    return scenario, params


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


# ------------------------------------------------------------ drawn manoeuvres ---
#: The family of drawn manoeuvres: "random:SEED:INDEX" is manoeuvre INDEX of SEED (a campaign's
#: run draws the one of its seed and robot index). The servo on, the pendulum upright at the
#: start; each draws, within these ranges (docs/campaigns.md#drawn-manoeuvres):
RANDOM = "random"
RANDOM_DESCRIPTION = "a drawn manoeuvre: steps and ramps of psi_dot_ref and beta_ref, servo on"
RANDOM_T_END = 20.0                      # s
RANDOM_PSI_DOT_REF = (0.3, 1.5)          # rad/s: the speed loop's reference, at the start and after each change
RANDOM_BETA_REF_DEG = (-20.0, 20.0)      # deg: the pendulum's reference after each change
RANDOM_GAP_S = (1.5, 5.0)                # s between successive changes, the first after one gap
RANDOM_RAMP_S = (0.5, 2.0)               # s: a ramp's duration (each change a step or a ramp, even odds)
RANDOM_RAMP_STAIR_S = 0.05               # s: a ramp is a staircase on this grid
RANDOM_GRID_S = 0.01                     # s: every switch on the 10 ms communication grid
# the plausible motors follow these: the pendulum held at 20 deg takes m_P g R_p sin(20 deg) =
# 0.30 N.m of the default robot (T_p_max 1 N.m), and 1.5 rad/s is far below psi_dot_max (20 rad/s)


def _on_grid(t: float) -> float:
    return round(round(t / RANDOM_GRID_S) * RANDOM_GRID_S, 10)


def random_manoeuvre(seed: int, index: int) -> Scenario:
    """Manoeuvre `index` of `seed`: from its own generator (seeded by (seed, index, 1), so that
    it depends on nothing else and differs from the robot (seed, index) draws)."""
    import numpy as np
    if isinstance(seed, bool) or isinstance(index, bool) or not (int(seed) == seed >= 0 and int(index) == index >= 0):
        raise InvalidValue("scenario", f"{RANDOM}:{seed}:{index}", f"{RANDOM}:SEED:INDEX with integers >= 0")
    rng = np.random.default_rng([int(seed), int(index), 1])
    value = {"psi_dot_ref": float(rng.uniform(*RANDOM_PSI_DOT_REF)), "beta_ref": 0.0}
    schedule = [(0.0, dict(value))]
    t = _on_grid(float(rng.uniform(*RANDOM_GAP_S)))
    while t < RANDOM_T_END - 1.0:
        name = ("psi_dot_ref", "beta_ref")[int(rng.integers(2))]
        target = (float(rng.uniform(*RANDOM_PSI_DOT_REF)) if name == "psi_dot_ref"
                  else math.radians(float(rng.uniform(*RANDOM_BETA_REF_DEG))))
        gap = _on_grid(float(rng.uniform(*RANDOM_GAP_S)))
        if rng.random() < 0.5:
            schedule.append((t, {name: target}))
        else:
            # over before the next change and before the last second
            length = min(float(rng.uniform(*RANDOM_RAMP_S)), gap - 0.5, RANDOM_T_END - 1.0 - t)
            stairs = max(1, round(length / RANDOM_RAMP_STAIR_S))
            start = value[name]
            for k in range(1, stairs + 1):
                schedule.append((_on_grid(t + (k - 1) * RANDOM_RAMP_STAIR_S),
                                 {name: start + (target - start) * k / stairs}))
        value[name] = target
        t = _on_grid(t + gap)
    return Scenario(f"{RANDOM}:{seed}:{index}", f"{RANDOM}:{seed}:{index}, {RANDOM_DESCRIPTION}", RANDOM_T_END,
                    {"servo": True}, {}, tuple(schedule))


def named(name: str) -> Scenario:
    """A scenario by name: one of SCENARIOS, or a drawn manoeuvre random:SEED:INDEX."""
    if name in SCENARIOS:
        return SCENARIOS[name]
    parts = name.split(":")
    if len(parts) == 3 and parts[0] == RANDOM and all(p.isdigit() for p in parts[1:]):
        return random_manoeuvre(int(parts[1]), int(parts[2]))
    raise InvalidValue("scenario", name, f"one of {', '.join(sorted(SCENARIOS))} or {RANDOM}:SEED:INDEX")
