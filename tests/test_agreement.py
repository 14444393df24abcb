"""FMI 2 and FMI 3 give the same trajectories, bit for bit; Co-Simulation (embedded RODASP),
Model Exchange (FMPy's CVODE) and the scipy reference (Radau) agree at tight tolerances for
random parameters, start states and piecewise-constant torques. Each check runs on every
model: the paper's and the free-yoke one (whose yoke pitch alpha, its rate and its spring
and damper are drawn too)."""
import math

import numpy as np
import pytest

from spherical_robot.model import equations, scenarios
from spherical_robot.codegen import variables
from spherical_robot.engines import fmu as fmu_engine, reference

MODELS = list(variables.MODELS)
models = pytest.mark.parametrize("model", MODELS)


def angles(model: str) -> tuple:
    return equations.of(model).ANGLES


def random_scenario(seed: int, model: str = "paper") -> tuple[scenarios.Scenario, dict]:
    """Parameters, start state and inputs drawn from seed. The paper's draws come first, so a
    seed gives the paper's model the same case whatever other models add; the free-yoke
    model adds the yoke pitch and rate and the yoke-pitch spring and damper (from 0, the
    table's lower bound)."""
    rng = np.random.default_rng(seed)
    R_s = rng.uniform(0.1, 0.3)
    params = {"m_H": rng.uniform(0.3, 2.0), "m_Y": rng.uniform(0.2, 1.5), "m_P": rng.uniform(0.3, 2.0),
              "R_s": R_s, "R_p": rng.uniform(0.2, 0.8) * R_s, "g": 9.81, "servo": bool(seed % 2),
              "k_psi_dot": rng.uniform(1, 20), "k_beta": rng.uniform(10, 100), "d_beta": rng.uniform(1, 10)}
    initial = {"theta": rng.uniform(-0.3, 0.3), "beta": rng.uniform(-0.3, 0.3),
               "phi_dot": rng.uniform(-0.5, 0.5), "psi_dot": rng.uniform(-2, 2),
               "theta_dot": rng.uniform(-0.5, 0.5), "phi": rng.uniform(-3, 3)}
    schedule = tuple((t, {"T_s": rng.uniform(-0.05, 0.05), "T_p": rng.uniform(-0.05, 0.05),
                          "psi_dot_ref": rng.uniform(-1.5, 1.5), "beta_ref": rng.uniform(-0.3, 0.3)})
                     for t in (0.0, 1.0, 2.0))
    if model == "free_yoke":
        initial.update(alpha=rng.uniform(-0.5, 0.5), alpha_dot=rng.uniform(-1, 1))
        params.update(k_alpha=rng.uniform(0, 5), d_alpha=rng.uniform(0, 0.5))
    return scenarios.Scenario(f"random{seed}", "", 3.0, {}, initial, schedule), params


# theta = +-90 deg is a singularity of the free-yoke model's coordinates: near it the rates
# phi_dot and alpha_dot are ill-conditioned, and a 1e-6 rad bar would measure that, not the
# agreement of the integrators
THETA_LIMIT = math.radians(80.0)


@models
@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_cs_me_and_reference_agree_to_1e_6_rad(all_fmus, model, seed):
    sc, params = random_scenario(seed, model)
    fmu3 = all_fmus[model][3]
    cs = fmu_engine.simulate_cs(fmu3, sc, params, step=0.05, rtol=1e-10)
    me = fmu_engine.simulate_me(fmu3, sc, params, output_interval=0.05, rtol=1e-10)
    ref = reference.simulate(sc, params, t_eval=cs["time"], rtol=1e-10, atol=1e-12, model=model)
    worst = {}
    for name in angles(model) + ("X", "Z"):
        worst[name] = (np.max(np.abs(cs[name] - ref[name])), np.max(np.abs(me[name] - cs[name])))
    print(f"{model} seed {seed}: max |theta| {math.degrees(np.max(np.abs(cs['theta']))):.1f} deg; "
          + ", ".join(f"{n} CS-scipy {a:.1e} ME-CS {b:.1e}" for n, (a, b) in worst.items()))
    assert np.max(np.abs(cs["theta"])) < THETA_LIMIT
    if model == "free_yoke":
        assert np.ptp(cs["alpha"]) > 0.05, "the yoke must pitch: the check would not cover alpha"
    for name, (cs_ref, me_cs) in worst.items():
        assert cs_ref < 1e-6, (name, "CS vs scipy")
        assert me_cs < 1e-6, (name, "ME vs CS")


@models
def test_fmi2_and_fmi3_give_identical_trajectories(all_fmus, model):
    """The two versions share the C core: Co-Simulation and Model Exchange (under the same
    CVODE settings) give the same numbers, bit for bit."""
    fmu2, fmu3 = all_fmus[model][2], all_fmus[model][3]
    sc, params = random_scenario(7, model)
    a = fmu_engine.simulate_cs(fmu2, sc, params, step=0.02)
    b = fmu_engine.simulate_cs(fmu3, sc, params, step=0.02)
    for name in fmu_engine.output_names(model):
        np.testing.assert_array_equal(a[name], b[name], err_msg=f"CS {name}")
    a = fmu_engine.simulate_me(fmu2, sc, params, output_interval=0.02)
    b = fmu_engine.simulate_me(fmu3, sc, params, output_interval=0.02)
    np.testing.assert_array_equal(a["time"], b["time"], err_msg="ME output times")
    for name in fmu_engine.output_names(model):
        np.testing.assert_array_equal(a[name], b[name], err_msg=f"ME {name}")


@models
def test_result_does_not_depend_on_the_communication_step(all_fmus, model):
    """The embedded solver integrates to the exact end of every step, inputs held."""
    fmu3 = all_fmus[model][3]
    sc = scenarios.Scenario("turn10", "", 10.0, scenarios.TURNING.parameters, {},
                            scenarios.TURNING.schedule)
    fine = fmu_engine.simulate_cs(fmu3, sc, step=0.001, rtol=1e-9)
    coarse = fmu_engine.simulate_cs(fmu3, sc, step=0.1, rtol=1e-9)
    for name in angles(model):
        error = np.max(np.abs(fine[name][::100] - coarse[name]))
        print(f"{model}: {name} 1 ms vs 100 ms steps {error:.1e} rad")
        assert error < 1e-6, name
