"""Physics the equations must obey, checked on the FMU."""
import math

import numpy as np
import pytest

from spherical_robot.model import scenarios
from spherical_robot.engines import fmu as fmu_engine

P = scenarios.DEFAULT_PARAMETERS


def test_energy_is_conserved_without_torques(fmu3):
    run = fmu_engine.simulate_cs(fmu3, scenarios.FREE, step=0.01, rtol=1e-10)
    E = run["energy"]
    drift = np.max(np.abs(E - E[0])) / abs(E[0])
    assert drift < 1e-8, drift
    assert np.max(np.abs(run["theta"])) > math.radians(5), "the free run must actually wobble"


def test_rolling_constraint_does_no_work(fmu3):
    sc = scenarios.Scenario("turn12", "", 12.0, scenarios.TURNING.parameters, {},
                            scenarios.TURNING.schedule)
    run = fmu_engine.simulate_cs(fmu3, sc, step=0.01, rtol=1e-10)
    balance = run["energy"] - run["actuator_work"]
    assert np.max(np.abs(run["actuator_work"])) > 0.05, "torques must do real work here"
    assert np.max(np.abs(balance - balance[0])) < 1e-7


def test_straight_rolling_acceleration(fmu3):
    run = fmu_engine.simulate_cs(fmu3, scenarios.STRAIGHT, step=0.01, rtol=1e-10)
    T_s = 0.02
    expected = T_s / ((2 / 3 * P["m_H"] + P["m_H"] + P["m_Y"] + P["m_P"]) * P["R_s"] ** 2)
    measured = np.polyfit(run["time"], run["psi_dot"], 1)[0]
    assert measured == pytest.approx(expected, rel=1e-8)
    np.testing.assert_allclose(run["X_dot"], -P["R_s"] * run["psi_dot"], atol=1e-12)
    assert np.max(np.abs(run["theta"])) < 1e-12 and np.max(np.abs(run["phi"])) < 1e-12


def test_rocking_frequency(fmu3):
    run = fmu_engine.simulate_cs(fmu3, scenarios.ROCKING, step=0.001, rtol=1e-10)
    m_H, m_Y, m_P, R_s, R_p, g = (P[k] for k in ("m_H", "m_Y", "m_P", "R_s", "R_p", "g"))
    J = (2 / 3 * m_H * R_s**2 + 1 / 4 * m_Y * R_s**2 + 1 / 3 * m_P * R_p**2
         + (m_H + m_Y) * R_s**2 + m_P * (R_s - R_p) ** 2)
    omega_expected = math.sqrt(m_P * g * R_p / J)
    th, t = run["theta"], run["time"]
    up = np.where((th[:-1] < 0) & (th[1:] >= 0))[0]
    crossings = t[up] - th[up] * (t[up + 1] - t[up]) / (th[up + 1] - th[up])
    assert len(crossings) >= 3
    omega = 2 * math.pi / np.mean(np.diff(crossings))
    assert omega == pytest.approx(omega_expected, rel=0.01)
