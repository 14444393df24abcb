"""The paper's claims about its turning manoeuvre (servo on, psi_dot_ref = 1 rad/s,
beta_ref 0 -> 15 deg at 5 s -> 0 at 20 s), checked on the FMU's trajectory by
the claim functions of spherical_robot.analysis.claims (which compare-models reports for
both models). The bars are stated here as well: the module's verdict and these
assertions must agree."""
import math

import numpy as np
import pytest

from spherical_robot.analysis import claims
from spherical_robot.model import scenarios
from spherical_robot.engines import fmu as fmu_engine
from spherical_robot.model.trajectory import Trajectory

# one xdist worker runs this file: the manoeuvre once
pytestmark = pytest.mark.xdist_group("paper-claims")


@pytest.fixture(scope="module")
def turn(fmu3):
    return fmu_engine.simulate_cs(fmu3, scenarios.TURNING, step=0.01, rtol=1e-8)


@pytest.fixture(scope="module")
def verdicts(turn):
    return claims.evaluate(turn)


def test_the_phases_are_the_scenarios():
    ph = claims.Phases.of(scenarios.TURNING)
    assert (ph.straight, ph.circle, ph.after) == ((0.0, 5.0), (6.0, 20.0), (21.0, 30.0))
    assert ph.psi_dot_ref == 1.0
    with pytest.raises(ValueError, match="turning"):
        claims.Phases.of(scenarios.STRAIGHT)


def test_no_wobble_or_precession_before_5_s(verdicts):
    c = verdicts["straight"]
    assert c["max_theta"] < 1e-9
    assert c["max_phi"] < 1e-9
    assert c["min_psi_dot"] > 0.99
    assert c.holds


def test_circle_theta_oscillates_about_a_nonzero_mean(verdicts):
    c = verdicts["circle_wobble"]
    assert abs(c["mean"]) > 5.0
    assert c["std"] > 1.0
    assert c.holds


def test_circle_phi_drifts_at_near_constant_rate_with_ripple(verdicts):
    c = verdicts["circle_precession"]
    assert abs(c["rate"]) > 3.0                        # deg/s: a real turn
    assert c["ripple"] < 0.05 * abs(c["rate"]) * 14.0  # near-constant rate over the 6-20 s window
    assert c["ripple"] > 0.1                           # with a ripple
    # Sign convention (docs/model.md): with beta = +15 deg the paper's own
    # equations turn the robot towards negative phi; its text says phi "keeps increasing".
    assert c["rate"] < 0
    # the rate docs/model.md states: about -9.7 deg/s with the default robot
    assert c["rate"] == pytest.approx(-9.7, abs=0.05)
    assert c.holds


def test_after_20_s_wobble_grows(verdicts):
    c = verdicts["wobble_grows"]
    assert c["after"] > c["circle"]
    assert c.holds


def test_after_20_s_phi_has_no_net_drift(verdicts):
    c = verdicts["heading_averages_out"]
    assert c["periods_circle"] >= 5 and c["periods_after"] >= 4
    # Measured with the default robot (docs/model.md): +0.59 deg/s after 20 s
    # against -9.7 deg/s on the circle (6 %): "averages out" holds to that extent.
    assert abs(c["rate_after"]) < 0.1 * abs(c["rate_circle"]), (c["rate_after"], c["rate_circle"])
    assert c["rate_after"] == pytest.approx(0.59, abs=0.005)
    assert c["rate_circle"] == pytest.approx(-9.7, abs=0.05)
    assert c["ratio"] == pytest.approx(6.0, abs=0.5)
    assert c.holds


def _changed(run, **signals):
    return Trajectory(run.time, {**run.signals, **signals})


def test_the_claims_fail_on_a_trajectory_that_breaks_them(turn):
    """Each claim can fail: the paper's trajectory, altered the way a robot could
    behave instead, turns each verdict (and only the altered condition)."""
    t = turn.time
    after = t > 20.0
    # phi keeps turning after 20 s at half the circle's rate
    drifting = _changed(turn, phi=turn["phi"] + np.where(after, math.radians(-5.0) * (t - 20.0), 0.0))
    c = claims.evaluate(drifting)
    assert not c["heading_averages_out"].holds and c["heading_averages_out"]["rate_after"] < -4.0
    assert all(c[k].holds for k in ("straight", "circle_wobble", "circle_precession", "wobble_grows"))
    # the mirror image: phi increases on the circle, as the paper's text says
    mirrored = claims.evaluate(_changed(turn, phi=-turn["phi"], theta=-turn["theta"]))
    failed = [text for text, met in mirrored["circle_precession"].conditions if not met]
    assert failed == ["rate < 0"]
    # the wobble dies out after 20 s instead of growing
    damped = claims.evaluate(_changed(turn, theta=np.where(after, 0.1 * turn["theta"], turn["theta"])))
    assert not damped["wobble_grows"].holds
    # a lean before the turn, and no oscillation on the circle
    leaning = claims.evaluate(_changed(turn, theta=np.where(t < 5.0, 1e-6, turn["theta"])))
    assert not leaning["straight"].holds
    circle = (t >= 6.0) & (t <= 20.0)
    flat = claims.evaluate(_changed(turn, theta=np.where(circle, np.mean(turn["theta"][circle]), turn["theta"])))
    assert not flat["circle_wobble"].holds and flat["circle_wobble"]["std"] < 1e-9


def test_a_claim_reports_its_numbers_and_conditions(verdicts):
    d = verdicts["heading_averages_out"].as_dict()
    assert d["holds"] is True and d["key"] == "heading_averages_out"
    assert d["numbers"]["rate_after"]["unit"] == "deg/s"
    assert all(set(c) == {"condition", "met"} for c in d["conditions"])
    assert list(verdicts) == ["straight", "circle_wobble", "circle_precession", "wobble_grows",
                              "heading_averages_out"]
    assert str(verdicts["circle_precession"].numbers["rate"]) == f"{verdicts['circle_precession']['rate']:.3f} deg/s"
