"""The ladder's arithmetic, the verdict logic and the domain on synthetic inputs (fast):
the observed order of a first-order sequence, the extrapolation that removes its error,
the refinement and its limit, and each of pass, fail, inconclusive and outside_domain."""
import math

import numpy as np
import pytest

from spherical_robot import crosscheck
from spherical_robot.crosscheck import ladder, metrics, verdict
from spherical_robot.model.trajectory import Trajectory

T = np.linspace(0.0, 5.0, 501)
H = 1e-3
MODEL = "paper"
SIGNALS = metrics.MODEL_SIGNALS[MODEL]
EXACT = {"phi": 0.3 * np.sin(T), "theta": 0.05 * np.cos(3 * T), "psi_dot": np.ones_like(T),
         "beta": 0.1 * T, "beta_dot": np.full_like(T, 0.1), "X": 0.2 * T, "Z": 0.01 * T ** 2}
SHAPE = {s: np.sin(2 * T + i) for i, s in enumerate(EXACT)}          # the error's shape in time


def run_at(h, c1=1.0, c2=0.0, exact=None, **extra) -> Trajectory:
    """A synthetic MuJoCo run at step h: exact + (c1 h + c2 h^2) * shape, in every signal,
    with the contact signals the domain and the budget read (the floor pushing)."""
    exact = EXACT if exact is None else exact
    signals = {s: exact[s] + (c1 * h + c2 * h ** 2) * SHAPE[s] for s in exact}
    signals.update(slip_speed=np.full_like(T, 1e-9), slip_speed_max=np.full_like(T, 2e-9),
                   normal_force=np.full_like(T, 19.6), normal_force_min=np.full_like(T, 19.6),
                   tangential_force=np.full_like(T, 0.5), contact_lost_steps=np.zeros_like(T),
                   T_s_applied=np.zeros_like(T), T_p_applied=np.zeros_like(T), energy=np.zeros_like(T))
    signals.update(extra)
    return Trajectory(T, signals)


def fmu_run(**extra) -> Trajectory:
    return Trajectory(T, {**EXACT, "energy": np.zeros_like(T), "actuator_work": np.zeros_like(T), **extra})


def ladder_of(divisors=(1, 2, 4), **kw):
    steps = [H / k for k in divisors]
    return [run_at(h, **kw) for h in steps], steps


def test_a_first_order_sequence_has_order_one():
    levels, steps = ladder_of((1, 2, 4, 8), c1=30.0, c2=1e3)
    est = ladder.estimate(levels, steps, MODEL)
    for s in ("phi", "theta", "X", "Z"):
        assert est.signals[s].orders == pytest.approx([1.0] * 2, abs=0.05), s
    assert ladder.observed_order(2.0, 1.0) == pytest.approx(1.0)
    assert ladder.observed_order(4.0, 1.0) == pytest.approx(2.0)
    assert ladder.observed_order(0.0, 1.0) is None           # round-off: no order
    assert ladder.fitted_order(steps[:3], [8.0, 4.0, 2.0]) == pytest.approx(1.0)


def test_the_extrapolation_removes_the_first_order_error():
    """M(h) = exact + c1 h + c2 h^2: the extrapolation from (h/2, h/4) leaves the h^2 part only,
    c2 h^2 / 8, and the error estimate is on the safe side of it (3/8 c2 h^2)."""
    c1, c2 = 30.0, 1e3
    levels, steps = ladder_of(c1=c1, c2=c2)
    est = ladder.estimate(levels, steps, MODEL)
    for s in ("phi", "theta", "X", "Z"):
        raw = np.max(np.abs(levels[-1][s] - EXACT[s]))
        left = np.max(np.abs(est.reference[s] - EXACT[s]))
        assert raw == pytest.approx((c1 * steps[-1] + c2 * steps[-1] ** 2) * np.max(np.abs(SHAPE[s])))
        assert left == pytest.approx(c2 * steps[0] ** 2 / 8 * np.max(np.abs(SHAPE[s])), rel=1e-6)
        assert left < 0.02 * raw
        assert est.signals[s].remaining >= left              # the estimate: 3 times the h^2 error
        assert est.signals[s].remaining == pytest.approx(3 * left, rel=1e-6)
        assert est.signals[s].level_errors[0] == pytest.approx(
            np.max(np.abs(levels[0][s] - est.reference[s])))
    # a pure first-order error is removed to round-off
    est = ladder.estimate(*ladder_of(c1=c1), MODEL)
    assert max(np.max(np.abs(est.reference[s] - EXACT[s])) for s in EXACT) < 1e-12


def test_angles_are_extrapolated_across_a_full_turn():
    a, b = np.full(3, math.pi - 0.01), np.full(3, -math.pi + 0.005)      # b is a - 0.01 + ... across pi
    r = ladder.extrapolate(a, b, "phi")
    assert metrics.angle_difference(r, np.full(3, math.pi + 0.02))[0] == pytest.approx(0.0, abs=1e-12)


def test_an_accurate_ladder_is_trusted_and_a_large_remaining_error_is_not():
    est = ladder.estimate(*ladder_of(c1=30.0, c2=1e3), MODEL)
    assert est.trusted and est.reasons == []
    # a large second-order term: the extrapolations disagree by more than a quarter of a tolerance
    est = ladder.estimate(*ladder_of(c1=30.0, c2=3e5), MODEL)
    assert not est.signals["phi"].trusted
    assert "remaining error" in est.signals["phi"].reasons[0]
    assert est.signals["psi_dot"].trusted            # not judged: no tolerance, never untrusted


def test_an_order_far_from_one_where_the_step_error_matters_is_untrusted():
    """Differences that do not shrink (order 0): the remaining error and the order both say so."""
    steps = [H, H / 2, H / 4]
    wobble = [0.0, 0.01, 0.0]               # rad: the level's error, not shrinking with the step
    levels = [run_at(h, c1=0.0, exact={**EXACT, "phi": EXACT["phi"] + w * SHAPE["phi"]})
              for h, w in zip(steps, wobble)]
    est = ladder.estimate(levels, steps, MODEL)
    reasons = " ".join(est.signals["phi"].reasons)
    assert "observed order" in reasons and "remaining error" in reasons
    # the same order where the step error is round-off is not a reason
    tiny = [run_at(h, c1=0.0, exact={**EXACT, "phi": EXACT["phi"] + w * 1e-9 * SHAPE["phi"]})
            for h, w in zip(steps, wobble)]
    assert ladder.estimate(tiny, steps, MODEL).signals["phi"].trusted


def test_the_ladder_refines_while_untrusted_and_stops_at_its_finest_step(monkeypatch):
    ran = []

    def fake(scenario, params, model, contact, timestep, sample_dt, progress=None):
        ran.append(timestep)
        c2 = params["c2"]
        return run_at(timestep, c1=30.0, c2=c2), 0.0

    monkeypatch.setattr(ladder, "_simulate", fake)
    contact = type("C", (), {"timestep": H})()
    lad = ladder.run(None, {"c2": 1e3}, MODEL, contact, 0.01)
    assert ran == [H, H / 2, H / 4] and lad.estimate.trusted
    # the remaining error 3/8 c2 h^2 (h the coarsest of the last three levels) against a
    # quarter of 0.1 deg (4.4e-4 rad): 1.1e-3 rad from h, 2.8e-4 rad from h/2
    ran.clear()
    lad = ladder.run(None, {"c2": 3e3}, MODEL, contact, 0.01)
    assert ran == [H / k for k in (1, 2, 4, 8)] and lad.estimate.trusted
    ran.clear()
    lad = ladder.run(None, {"c2": 1e7}, MODEL, contact, 0.01)
    assert ran == [H / k for k in (1, 2, 4, 8, 16)] and not lad.estimate.trusted
    assert lad.steps[-1] == H / ladder.FINEST_DIVISOR
    fractions = []
    ran.clear()
    ladder.run(None, {"c2": 1e3}, MODEL, contact, 0.01, progress=fractions.append)
    assert fractions[-1] == 1.0 and max(fractions[:-1]) < 1.0
    with pytest.raises(ValueError, match="double"):
        ladder.run(None, {"c2": 1e3}, MODEL, contact, 0.01, first=(1, 3))


def test_a_ball_that_leaves_the_floor_at_every_level_refines_to_h_over_8_only(monkeypatch):
    """A lift-off at every level: the untrusted ladder stops at h / LIFT_OFF_FINEST_DIVISOR;
    where one level keeps the contact, it refines to h / FINEST_DIVISOR as before."""
    ran = []

    def fake(scenario, params, model, contact, timestep, sample_dt, progress=None):
        ran.append(timestep)
        r = run_at(timestep, c1=30.0, c2=1e7)
        lost = np.zeros_like(T)
        if timestep >= params["lost_from"]:
            lost[len(T) // 2] = 3          # three steps without contact force in one interval
        r.signals["contact_lost_steps"] = lost
        return r, 0.0

    monkeypatch.setattr(ladder, "_simulate", fake)
    contact = type("C", (), {"timestep": H})()
    lad = ladder.run(None, {"lost_from": 0.0}, MODEL, contact, 0.01)
    assert ran == [H / k for k in (1, 2, 4, 8)] and not lad.estimate.trusted
    assert ladder.LIFT_OFF_FINEST_DIVISOR == 8 < ladder.FINEST_DIVISOR
    assert all(map(ladder.leaves_the_floor, lad.levels))
    ran.clear()
    # h / 2 keeps the ball on the floor: not a lift-off at every level, the full ladder
    lad = ladder.run(None, {"lost_from": H}, MODEL, contact, 0.01)
    assert ran == [H / k for k in (1, 2, 4, 8, 16)]
    assert ladder.leaves_the_floor(lad.levels[0]) and not ladder.leaves_the_floor(lad.levels[1])


def test_a_contact_that_slides_whatever_the_step_is_untrusted_and_not_refined(monkeypatch):
    """A slip that does not shrink with the step (1 mm/s over 5 s: 5 mm, against a quarter of
    1 cm) is the contact's compliance: every signal untrusted, no finer level run for it."""
    slides = np.full_like(T, 1e-3)
    levels, steps = ladder_of(c1=30.0)
    for r in levels:
        r.signals["slip_speed"] = slides
    est = ladder.estimate(levels, steps, MODEL)
    assert est.compliance_slip == pytest.approx(5e-3) and est.slip_distances == [pytest.approx(5e-3)] * 3
    assert est.step_trusted and not est.trusted and not est.signal_trusted("phi")
    assert est.reasons[-1].startswith("contact: MuJoCo's ball slips 0.005 m")
    # a slip proportional to the step is step error: it extrapolates to none
    for r, h in zip(levels, steps):
        r.signals["slip_speed"] = slides * h / H
    assert ladder.estimate(levels, steps, MODEL).trusted
    ran = []

    def fake(scenario, params, model, contact, timestep, sample_dt, progress=None):
        ran.append(timestep)
        r = run_at(timestep, c1=30.0)
        r.signals["slip_speed"] = slides
        return r, 0.0
    monkeypatch.setattr(ladder, "_simulate", fake)
    lad = ladder.run(None, {}, MODEL, type("C", (), {"timestep": H})(), 0.01)
    assert ran == [H, H / 2, H / 4] and not lad.estimate.trusted


@pytest.mark.parametrize("checks, trusted, lift, before, expected", [
    ({"phi": True, "X": True}, {"phi": True, "X": True}, False, None, verdict.PASS),
    ({"phi": False, "X": True}, {"phi": True, "X": True}, False, None, verdict.FAIL),
    # a failure on a trusted signal is a failure, whatever the others' references
    ({"phi": False, "X": True}, {"phi": True, "X": False}, False, None, verdict.FAIL),
    ({"phi": False, "X": True}, {"phi": False, "X": True}, False, None, verdict.INCONCLUSIVE),
    ({"phi": True, "X": True}, {"phi": False, "X": True}, False, None, verdict.INCONCLUSIVE),
    # a pass with a lift-off is a pass
    ({"phi": True}, {"phi": True}, True, None, verdict.PASS),
    ({"phi": False}, {"phi": True}, True, None, verdict.OUTSIDE_DOMAIN),
    ({"phi": False}, {"phi": False}, True, None, verdict.OUTSIDE_DOMAIN),
    # in the domain (before the first lift-off) it passed: outside the domain
    ({"phi": False}, {"phi": True}, True, ({"phi": True}, {"phi": True}), verdict.OUTSIDE_DOMAIN),
    # it failed before the floor let go: a model error
    ({"phi": False}, {"phi": True}, True, ({"phi": False}, {"phi": True}), verdict.FAIL),
    ({"phi": False}, {"phi": False}, True, ({"phi": True}, {"phi": False}), verdict.INCONCLUSIVE),
])
def test_the_verdict(checks, trusted, lift, before, expected):
    assert verdict.decide(checks, trusted, lift, before) == expected


def test_the_worst_verdict_of_a_set():
    assert verdict.worst([]) == verdict.PASS
    assert verdict.worst([verdict.PASS, verdict.OUTSIDE_DOMAIN]) == verdict.OUTSIDE_DOMAIN
    assert verdict.worst([verdict.OUTSIDE_DOMAIN, verdict.INCONCLUSIVE]) == verdict.INCONCLUSIVE
    assert verdict.worst([verdict.INCONCLUSIVE, verdict.FAIL, verdict.PASS]) == verdict.FAIL


def test_the_domain_from_the_fmu_outputs_and_from_mujoco():
    n = np.full_like(T, 19.6)
    n[200:203] = [-10.0, -30.0, -10.0]                     # the FMU's floor pulls at 2.00-2.02 s
    fmu = fmu_run(normal_force=n, friction_ratio=np.full_like(T, 0.3))
    lost = np.zeros_like(T)
    lost[201] = 3                                           # MuJoCo: 3 steps without contact in 2.00-2.01 s
    mj = run_at(H, contact_lost_steps=lost)
    dom = verdict.domain(fmu, mj, H / 4)
    assert dom["source"] == "fmu" and dom["normal_force_min"] == -30.0
    assert dom["friction_ratio_max"] == 0.3 and dom["friction_ratio_source"] == "fmu"
    assert dom["lift_off"] == [[pytest.approx(1.99), pytest.approx(2.03)]]
    fmu_span, mj_span = sorted(dom["lift_off_detail"], key=lambda d: d["by"])
    # trapezoid of the pull over 1.99 .. 2.03 s: 0.01 * (10 + 30 + 10)
    assert fmu_span["pull_impulse"] == pytest.approx(0.5) and fmu_span["normal_force_min"] == -30.0
    assert mj_span["no_contact_s"] == pytest.approx(3 * H / 4) and mj_span["pull_impulse"] is None
    assert (mj_span["start"], mj_span["end"]) == (pytest.approx(2.0), pytest.approx(2.01))
    # without the FMU's outputs: MuJoCo's normal force (its minimum over every step) and ratio
    dom = verdict.domain(fmu_run(), run_at(H, normal_force_min=np.full_like(T, 3.0)), H)
    assert dom["source"] == "mujoco" and dom["normal_force_min"] == 3.0
    assert dom["friction_ratio_max"] == pytest.approx(0.5 / 19.6) and dom["lift_off"] == []


def test_the_domain_from_the_lift_offs_the_fmu_warned_of():
    """Where the FMU's run kept its warnings (simulate_cs(warnings=...)), its lift-offs are
    the ones it watched at the embedded solver's points, which a 10 ms sample grid misses: a
    closed one with its end, depth and impulse, one still under way at the end to t_end."""
    warned = ["at t = 2 s normal_force = -67.96 N < 0: rolling on the floor needs the floor to pull ...",
              "at t = 2.00039 s normal_force = 2.5 N >= 0 again: the floor pulled the hull from t = 2 s "
              "for 0.00039 s, down to -68.2 N, pull impulse 0.0131 N.s (at the points the FMU watched)",
              "at t = 2.5 s friction_ratio = 0.7 > mu = 0.5: rolling without slip needs more friction ...",
              "at t = 4.5 s normal_force = -3 N < 0: rolling on the floor needs the floor to pull ..."]
    fmu = Trajectory(T, {"normal_force": np.full_like(T, 19.6), "friction_ratio": np.full_like(T, 0.3)},
                     {"warnings": warned})
    dom = verdict.domain(fmu, run_at(H), H)
    assert dom["source"] == "fmu" and dom["fmu_points"] == "solver"
    closed, still = dom["lift_off_detail"]
    assert closed == {"start": 2.0, "end": 2.00039, "by": "fmu", "pull_impulse": 0.0131,
                      "normal_force_min": -68.2, "at": "solver"}
    assert (still["start"], still["end"], still["pull_impulse"]) == (4.5, T[-1], None)
    assert dom["normal_force_min"] == -68.2 and dom["lift_off"] == [[2.0, 2.00039], [4.5, T[-1]]]
    # a run without warnings kept: the samples, as before
    assert verdict.domain(fmu_run(normal_force=np.full_like(T, 19.6)), run_at(H), H)["fmu_points"] == "samples"


def _lad(levels, steps):
    return ladder.Ladder(levels, [0.0] * len(levels), ladder.estimate(levels, steps, MODEL))


def test_assess_fails_a_model_error_and_passes_an_accurate_one():
    levels, steps = ladder_of(c1=30.0)
    m = crosscheck.assess(fmu_run(), fmu_run(), _lad(levels, steps), MODEL)
    assert m["verdict"] == verdict.PASS and m["passed"] is True and m["verdict_reasons"] == []
    assert m["reference"]["timesteps"] == steps
    assert m["reference"]["observed_order"]["phi"] == pytest.approx(1.0)
    assert set(m["reference"]["error_estimate"]) == set(metrics.MODEL_TOLERANCES[MODEL])
    assert m["error_budget"]["signals"]["phi"]["mujoco_step_error_at_h"] == pytest.approx(
        30.0 * H * np.max(np.abs(SHAPE["phi"])), rel=1e-9)
    # MuJoCo's robot is not the FMU's: 0.2 deg of heading from the start, an accurate reference
    off = {**EXACT, "phi": EXACT["phi"] + math.radians(0.2) * np.minimum(T, 1.0)}
    levels = [run_at(h, c1=30.0, exact=off) for h in steps]
    m = crosscheck.assess(fmu_run(), fmu_run(), _lad(levels, steps), MODEL)
    assert m["verdict"] == verdict.FAIL and m["passed"] is False
    assert m["verdict_reasons"][0].startswith("phi: discrepancy 0.2000 deg > tolerance 0.1000 deg")


def test_assess_a_failure_after_a_lift_off_is_outside_the_domain_one_before_it_a_failure():
    steps = [H, H / 2, H / 4]
    lost = np.zeros_like(T)
    lost[301] = 2                                           # the ball leaves the floor at 3.00-3.01 s
    late = {**EXACT, "phi": EXACT["phi"] + math.radians(0.5) * (T > 3.0)}
    levels = [run_at(h, c1=30.0, exact=late, contact_lost_steps=lost) for h in steps]
    m = crosscheck.assess(fmu_run(), fmu_run(), _lad(levels, steps), MODEL)
    assert m["verdict"] == verdict.OUTSIDE_DOMAIN and m["passed"] is False
    assert m["domain"]["lift_off"] == [[pytest.approx(3.0), pytest.approx(3.01)]]
    assert any(r.startswith("lift-off 3-3.01 s") for r in m["verdict_reasons"])
    # the same run on a contact that slides whatever the step: its lift-off is not believed
    sliding = [run_at(h, c1=30.0, exact=late, contact_lost_steps=lost, slip_speed=np.full_like(T, 1e-3))
               for h in steps]
    m = crosscheck.assess(fmu_run(), fmu_run(), _lad(sliding, steps), MODEL)
    assert m["verdict"] == verdict.INCONCLUSIVE and m["domain"]["lift_off"] != []
    early = {**EXACT, "phi": EXACT["phi"] + math.radians(0.5) * (T > 1.0)}
    levels = [run_at(h, c1=30.0, exact=early, contact_lost_steps=lost) for h in steps]
    assert crosscheck.assess(fmu_run(), fmu_run(), _lad(levels, steps), MODEL)["verdict"] == verdict.FAIL
