"""The worked example of docs/identify.md and the benchmark: a robot that is not the default one
on the turning manoeuvre, measured by ordinary sensors, the FMU making the record.

The sensors: an IMU on the yoke (its tilts theta and alpha, 0.2 deg; its heading phi, 0.5 deg)
and the drive motor's encoder (the wheel speed psi_dot, 0.01 rad/s), white Gaussian noise."""
from __future__ import annotations

import math

import numpy as np

from ...codegen import variables
from ...model import scenarios
from ...model.trajectory import Trajectory

SENSOR_NOISE = {"theta": math.radians(0.2), "alpha": math.radians(0.2), "phi": math.radians(0.5),
                "psi_dot": 0.01}
# the robot (24 deg of heading and 48 deg of wobble from the default one within 30 s of
# the manoeuvre, the paper's model); the free yoke's also has a yoke-pitch spring
ROBOTS = {"paper": {"m_H": 0.55, "m_P": 1.15, "R_p": 0.095},
          "free_yoke": {"m_H": 0.55, "m_P": 1.15, "R_p": 0.095, "k_alpha": 0.2}}
SEED = 20261220


def signals(model: str) -> list[str]:
    """The sensors' signals the model has (the paper's yoke does not pitch: no alpha)."""
    table = variables.model(model).by_name
    return [s for s in SENSOR_NOISE if s in table]


def inputs(scenario: scenarios.Scenario, time) -> dict:
    """The scenario's inputs at the sample times, the columns a record carries (those not all 0)."""
    rows = {n: np.array([scenario.inputs_at(t)[n] for t in time]) for n in scenarios.INPUT_NAMES}
    return {n: v for n, v in rows.items() if np.any(v != 0)}


def noisy(run, names, seed: int = SEED) -> dict:
    """The named signals of a run with the sensors' noise added."""
    rng = np.random.default_rng(seed)
    return {s: np.asarray(run[s]) + rng.normal(0.0, SENSOR_NOISE[s], len(run["time"])) for s in names}


def record(fmu_path, model: str, scenario: scenarios.Scenario = scenarios.TURNING, params: dict | None = None,
           seed: int = SEED) -> Trajectory:
    """The measured record of ROBOTS[model] (or params) on the scenario: the FMU's run (Co-Simulation,
    10 ms), the sensors' signals with their noise, the applied inputs."""
    from ...engines import fmu as fmu_engine
    params = ROBOTS[variables.model(model).key] if params is None else params
    names = signals(model)
    run = fmu_engine.simulate_cs(fmu_path, scenario, params, outputs=names)
    return Trajectory(run.time, {**noisy(run, names, seed), **inputs(scenario, run.time)})
