"""FMI 2 and FMI 3 give the same trajectories; Co-Simulation (embedded RODAS),
Model Exchange (FMPy's CVODE) and the scipy reference (Radau) agree at tight
tolerances for random parameters, start states and piecewise-constant torques."""
import numpy as np
import pytest

from spherical_robot import scenarios
from spherical_robot.engines import fmu as fmu_engine, reference

ANGLES = ("phi", "theta", "psi", "beta")


def random_scenario(seed: int) -> tuple[scenarios.Scenario, dict]:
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
    return scenarios.Scenario(f"random{seed}", "", 3.0, {}, initial, schedule), params


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_cs_me_and_reference_agree_to_1e_6_rad(fmu3, seed):
    sc, params = random_scenario(seed)
    cs = fmu_engine.simulate_cs(fmu3, sc, params, step=0.05, rtol=1e-10)
    me = fmu_engine.simulate_me(fmu3, sc, params, output_interval=0.05, rtol=1e-10)
    ref = reference.simulate(sc, params, t_eval=cs["time"], rtol=1e-10, atol=1e-12)
    for name in ANGLES:
        assert np.max(np.abs(cs[name] - ref[name])) < 1e-6, (name, "CS vs scipy")
        assert np.max(np.abs(me[name] - cs[name])) < 1e-6, (name, "ME vs CS")
    for name in ("X", "Z"):
        assert np.max(np.abs(cs[name] - ref[name])) < 1e-6, name


def test_fmi2_and_fmi3_give_identical_trajectories(fmu2, fmu3):
    sc, params = random_scenario(7)
    a = fmu_engine.simulate_cs(fmu2, sc, params, step=0.02)
    b = fmu_engine.simulate_cs(fmu3, sc, params, step=0.02)
    for name in fmu_engine.OUTPUT_NAMES:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    a = fmu_engine.simulate_me(fmu2, sc, params, output_interval=0.02)
    b = fmu_engine.simulate_me(fmu3, sc, params, output_interval=0.02)
    for name in ANGLES:
        np.testing.assert_allclose(a[name], b[name], rtol=0, atol=1e-9, err_msg=name)


def test_result_does_not_depend_on_the_communication_step(fmu3):
    """The embedded solver integrates to the exact end of every step, inputs held."""
    sc = scenarios.Scenario("turn10", "", 10.0, scenarios.TURNING.parameters, {},
                            scenarios.TURNING.schedule)
    fine = fmu_engine.simulate_cs(fmu3, sc, step=0.001, rtol=1e-9)
    coarse = fmu_engine.simulate_cs(fmu3, sc, step=0.1, rtol=1e-9)
    for name in ANGLES:
        assert np.max(np.abs(fine[name][::100] - coarse[name])) < 1e-6, name
