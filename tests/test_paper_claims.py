"""The paper's claims about its turning manoeuvre (servo on, psi_dot_ref = 1 rad/s,
beta_ref 0 -> 15 deg at 5 s -> 0 at 20 s), checked on the FMU's trajectory."""
import math

import numpy as np
import pytest

from spherical_robot import scenarios
from spherical_robot.engines import fmu as fmu_engine


@pytest.fixture(scope="module")
def turn(fmu3):
    return fmu_engine.simulate_cs(fmu3, scenarios.TURNING, step=0.01, rtol=1e-8)


def window(run, a, b):
    return (run["time"] >= a) & (run["time"] <= b)


def test_no_wobble_or_precession_before_5_s(turn):
    w = window(turn, 0, 5.0)
    assert np.max(np.abs(turn["theta"][w])) < 1e-9
    assert np.max(np.abs(turn["phi"][w])) < 1e-9
    assert turn["psi_dot"][window(turn, 1, 5)].min() > 0.99


def test_circle_theta_oscillates_about_a_nonzero_mean(turn):
    th = np.degrees(turn["theta"][window(turn, 6, 20)])
    assert abs(th.mean()) > 5.0
    assert th.std() > 1.0


def test_circle_phi_drifts_at_near_constant_rate_with_ripple(turn):
    w = window(turn, 6, 20)
    t, phi = turn["time"][w], np.degrees(turn["phi"][w])
    slope, offset = np.polyfit(t, phi, 1)
    residual = phi - (slope * t + offset)
    assert abs(slope) > 3.0                      # deg/s: a real turn
    assert np.std(residual) < 0.05 * abs(slope) * (t[-1] - t[0])   # near-constant rate
    assert np.std(residual) > 0.1                # with a ripple
    # Sign convention (README): with beta = +15 deg the paper's own equations
    # turn the robot towards negative phi; its text says phi "keeps increasing".
    assert slope < 0


def period_means(run, a, b):
    """Mean phi over each full wobble period in [a, b] (periods between upward
    zero crossings of theta - its mean), with the period mid-times."""
    w = window(run, a, b)
    t, th, phi = run["time"][w], run["theta"][w], run["phi"][w]
    th = th - th.mean()
    up = np.where((th[:-1] < 0) & (th[1:] >= 0))[0]
    mids = [(t[i] + t[j]) / 2 for i, j in zip(up[:-1], up[1:])]
    means = [phi[i:j].mean() for i, j in zip(up[:-1], up[1:])]
    return np.array(mids), np.array(means)


def test_after_20_s_wobble_grows_and_phi_has_no_net_drift(turn):
    circle = np.degrees(turn["theta"][window(turn, 6, 20)])
    after = np.degrees(turn["theta"][window(turn, 21, 30)])
    assert (after.max() - after.min()) / 2 > (circle.max() - circle.min()) / 2
    t_c, m_c = period_means(turn, 6, 20)
    t_a, m_a = period_means(turn, 21, 30)
    assert len(t_c) >= 5 and len(t_a) >= 4
    rate_circle = np.polyfit(t_c, m_c, 1)[0]
    rate_after = np.polyfit(t_a, m_a, 1)[0]
    # Measured with the default robot: +0.59 deg/s after 20 s against -9.7 deg/s
    # on the circle (6 %): "averages out" holds to that extent (README).
    assert abs(rate_after) < 0.1 * abs(rate_circle), (rate_after, rate_circle)
