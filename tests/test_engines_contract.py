"""The engines' one contract (engines/contract.py): every engine of engines.ENGINES runs
one Target and one scenario through the same call and returns a Trajectory on the sample
grid, in the variable table's names; so a loop over engines needs nothing per engine."""
from __future__ import annotations

import math

import numpy as np
import pytest

from spherical_robot.engines import ENGINES, contract
from spherical_robot.engines.contract import Target
from spherical_robot.model import scenarios

# the turning manoeuvre shortened: the speed loop's start, the pendulum to 15 deg at 0.5 s
SCENARIO = scenarios.Scenario("turn, 1.5 s", "", 1.5, {"servo": True}, {},
                              ((0.0, {"psi_dot_ref": 1.0}), (0.5, {"beta_ref": math.radians(15.0)})))
SAMPLE_DT = 0.01
#: each engine against the reference (the generated equations under Radau) on phi, theta,
#: psi, beta [rad], X, Z [m]: the FMU engines integrate the same equations at rtol 1e-10
#: (measured: 5e-11 co-simulation, 2.3e-9 CVODE), MuJoCo adds its soft contact (4.8e-4); the
#: hybrid model on a floor of mu 100, where this robot needs 14 at most, never leaves rolling
BAR = {"fmu_cs": 1e-9, "native": 1e-9, "ecos": 1e-9, "fmu_me": 1e-7, "mujoco": 2e-3, "hybrid": 1e-9}
OPTIONS = {"fmu_cs": {"step": 0.001}, "native": {"step": 0.005}}      # steps finer than the samples
PARAMS = {"hybrid": {"mu": 100.0}}


def test_the_registry_names_every_engine():
    assert list(ENGINES) == ["fmu_cs", "fmu_me", "native", "reference", "hybrid", "ecos", "mujoco"]


def test_every_engine_runs_one_target_through_one_call(model, all_fmus, cmake_build, ecospy):
    target = Target(model.key, fmu=all_fmus[model.key][3], build_dir=cmake_build)
    params = {"rtol": 1e-10}
    runs = {name: engine(target, SCENARIO, params | PARAMS.get(name, {}), sample_dt=SAMPLE_DT, **OPTIONS.get(name, {}))
            for name, engine in ENGINES.items()}
    ref = runs.pop("reference")
    np.testing.assert_allclose(ref.time, np.arange(151) * SAMPLE_DT, rtol=0, atol=1e-12)
    assert np.abs(ref["theta"]).max() > 0.4          # it turns: the comparison is not of zeros
    for name, run in runs.items():
        assert run.on_grid_of(ref), (name, run)
        for signal in ("phi", "theta", "psi", "beta", "X", "Z"):
            diff = float(np.max(np.abs(run[signal] - ref[signal])))
            assert diff < BAR[name], (f"{model.key} {name}: {signal} differs from the reference by {diff:.2e}, "
                                      f"expected < {BAR[name]:g}")


def test_a_target_names_its_model_and_what_it_lacks():
    assert Target("free-yoke").model == "free_yoke"
    with pytest.raises(ValueError, match="native engine needs a CMake build folder"):
        ENGINES["native"](Target("paper"), SCENARIO, sample_dt=SAMPLE_DT)
    with pytest.raises(ValueError, match="fmu_cs engine needs an FMU archive"):
        ENGINES["fmu_cs"](Target("paper"), SCENARIO, sample_dt=SAMPLE_DT)
    with pytest.raises(ValueError, match="step = 0.003 s: expected a step that divides sample_dt = 0.01 s"):
        contract.step_of(0.003, 0.01)


def test_an_fmu_of_another_model_is_refused(all_fmus):
    with pytest.raises(ValueError, match="holds the free_yoke model, the Target the paper model"):
        ENGINES["fmu_cs"](Target("paper", fmu=all_fmus["free_yoke"][3]), SCENARIO, sample_dt=SAMPLE_DT)
