"""Evidence that the free-yoke model (SphericalRobotFreeYoke, docs/free_yoke.md) is right.

It tends to the paper's model as the yoke-pitch spring stiffens; it conserves energy without
torques and balances energy against the motors' work with them; its small yoke-pitch
oscillation and its straight rolling under a constant torque meet the pencil-and-paper
results of docs/free_yoke.md; and its coordinates' singularity at theta = 90 deg is reached
and refused before anything is NaN. (FMI 2 = FMI 3 and CS = ME = scipy for this model:
tests/test_agreement.py, which runs every model.)
"""
import ctypes
import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import cumulative_simpson
from scipy.optimize import brentq

from spherical_robot.fmu import fmi
from spherical_robot.model import scenarios
from spherical_robot.engines import fmu as fmu_engine, native
from spherical_robot.model.trajectory import Trajectory

MODEL = "free_yoke"
DEFAULTS = scenarios.parameter_defaults(MODEL)
STATES = scenarios.state_names(MODEL)
OUTPUTS = fmu_engine.output_names(MODEL)


# ------------------------------------------- the straight-line linearization ---
# docs/free_yoke.md, "Two checks with pencil and paper": along a straight line (phi = theta =
# beta = 0) the hull's rotation gamma = alpha + psi about the drive axis and the yoke pitch
# alpha obey
#     A gamma_ddot - c cos(alpha) alpha_ddot + c sin(alpha) alpha_dot^2 = T_s
#     J alpha_ddot - c cos(alpha) gamma_ddot + m_P g R_p sin(alpha) = -T_s - k_alpha alpha - d_alpha alpha_dot
# written here from the masses and inertias, independently of the generated equations.
@dataclasses.dataclass(frozen=True)
class StraightLine:
    A: float        # inertia of the rolling hull, yoke and pendulum about the contact point
    J: float        # inertia of the yoke and pendulum about the drive axis
    c: float        # their coupling, m_P R_p R_s
    gravity: float  # m_P g R_p: the pendulum's restoring torque per sin(alpha)

    @classmethod
    def of(cls, p: dict) -> "StraightLine":
        return cls(A=(5 / 3 * p["m_H"] + p["m_Y"] + p["m_P"]) * p["R_s"] ** 2,
                   J=p["m_Y"] * p["R_s"] ** 2 / 4 + 4 / 3 * p["m_P"] * p["R_p"] ** 2,
                   c=p["m_P"] * p["R_p"] * p["R_s"], gravity=p["m_P"] * p["g"] * p["R_p"])

    @property
    def pitch_inertia(self) -> float:
        """The yoke pitch's inertia once the free-rolling hull's reaction is eliminated."""
        return self.J - self.c ** 2 / self.A

    def pitch_frequency(self, k_alpha: float = 0.0) -> float:
        return math.sqrt((self.gravity + k_alpha) / self.pitch_inertia)

    def critical_damping(self, k_alpha: float) -> float:
        return 2.0 * math.sqrt((self.gravity + k_alpha) * self.pitch_inertia)


def with_parameters(p: dict) -> dict:
    return {**DEFAULTS, **p}


# --------------------------------------------- 1. tends to the paper's model ---
# Yoke-pitch springs (N.m/rad), each with the critical damping of the pitch mode it makes
# (2 sqrt((k_alpha + m_P g R_p) J_pitch), straight-line linearization): the yoke neither rings
# at the spring's frequency (near 160 Hz at 1e4; the speed loop's 50 N.m torque at the start
# would excite it) nor creeps back over d_alpha / k_alpha as an overdamped one would.
STIFF_SPRINGS = (1e3, 1e4)


def test_a_stiff_yoke_pitch_spring_gives_the_papers_heading(fmus, free_yoke_fmus):
    """The turning manoeuvre (30 s) with a stiff yoke-pitch spring: the heading is the paper's
    within 0.05 deg, and the difference falls as 1 / k_alpha (the yoke's pitch is its reaction
    torque over k_alpha), so the free-yoke model tends to the paper's, not to something near it."""
    paper = fmu_engine.simulate_cs(fmus[3], scenarios.TURNING, step=0.01, rtol=1e-9, outputs=["phi"])
    line = StraightLine.of(with_parameters(scenarios.TURNING.parameters))
    heading_error = {}
    for k_alpha in STIFF_SPRINGS:
        d_alpha = line.critical_damping(k_alpha)
        run = fmu_engine.simulate_cs(free_yoke_fmus[3], scenarios.TURNING, {"k_alpha": k_alpha, "d_alpha": d_alpha},
                                     step=0.01, rtol=1e-9, outputs=["phi", "alpha"])
        heading_error[k_alpha] = math.degrees(np.max(np.abs(run["phi"] - paper["phi"])))
        print(f"k_alpha = {k_alpha:g} N.m/rad, d_alpha = {d_alpha:.4g} N.m.s/rad: max |d phi| = "
              f"{heading_error[k_alpha]:.3g} deg over 30 s, max |alpha| = {np.max(np.abs(run['alpha'])):.3g} rad")
    soft, stiff = (heading_error[k] for k in STIFF_SPRINGS)
    assert stiff < 0.05, f"heading {stiff:.3g} deg from the paper's with k_alpha = {STIFF_SPRINGS[1]:g}"
    assert stiff < soft / 5, f"ten times the stiffness cut the heading error only from {soft:.3g} to {stiff:.3g} deg"


# ------------------------------------------------------ 2. energy, no torques ---
# The paper's free start (tilted 10 deg, spinning 2 rad/s) with the yoke pitched by 20 deg and
# swinging at 1 rad/s; no spring, no damper (the spring's energy is not in `energy`)
FREE_PITCHING = dataclasses.replace(
    scenarios.FREE, name="free-pitching",
    initial={**scenarios.FREE.initial, "alpha": math.radians(20.0), "alpha_dot": 1.0})


@pytest.mark.slow
def test_one_hour_of_free_motion_conserves_energy(cmake_build, tmp_path):
    csv = tmp_path / "hour.csv"
    r = native.run(cmake_build, "run",
                   native.scenario_args(FREE_PITCHING, {"rtol": 1e-10}, step=0.01, t_end=3600.0, model=MODEL)
                   + ["--energy", "--record", "theta,alpha", "--out", str(csv)], model=MODEL)
    run = Trajectory.read_csv(csv)
    last = run["time"] >= 3000.0
    print(f"one hour of free motion: {r['wall_s'][0]:.1f} s wall, {r['solver']['steps']:.0f} steps, "
          f"max |E - E0|/|E0| = {r['energy_drift_max']:.3g}; max |theta| {np.max(np.abs(run['theta'])):.3f} rad, "
          f"alpha over the last 10 min {np.min(run['alpha'][last]):.3f}..{np.max(run['alpha'][last]):.3f} rad")
    assert math.isfinite(r["energy_drift_max"]) and r["energy_drift_max"] < 1e-6
    # the motion must be the coupled one to the end: the robot wobbles and the yoke swings
    assert np.max(np.abs(run["theta"])) > math.radians(5.0)
    assert np.ptp(run["alpha"][last]) > math.radians(20.0)


# ------------------------------------------ 3. energy against the motors' work ---
TURN_12S = scenarios.Scenario("turn12", "", 12.0, scenarios.TURNING.parameters, {}, scenarios.TURNING.schedule)
OPEN_LOOP = scenarios.Scenario(
    "open-loop", "servo off, both motors driven, the yoke pitched and the robot tilted at the start",
    12.0, {"servo": False}, {"theta": 0.1, "alpha": 0.2},
    ((0.0, {"T_s": 0.03, "T_p": 0.02}), (4.0, {"T_s": -0.02, "T_p": -0.04}), (8.0, {"T_s": 0.01, "T_p": 0.03})))


@pytest.mark.parametrize("scenario", [TURN_12S, OPEN_LOOP], ids=["servo-on", "servo-off"])
def test_energy_minus_actuator_work_is_constant_without_spring_and_damper(free_yoke_fmus, scenario):
    """k_alpha = d_alpha = 0: the rolling constraint and the yoke's hinge do no work, so
    energy - actuator_work is exactly constant (to the solver's tolerance), no quadrature."""
    run = fmu_engine.simulate_cs(free_yoke_fmus[3], scenario, step=0.01, rtol=1e-10)
    balance = run["energy"] - run["actuator_work"]
    drift = np.max(np.abs(balance - balance[0]))
    print(f"{scenario.name}: max |actuator_work| {np.max(np.abs(run['actuator_work'])):.4f} J, "
          f"yoke pitch range {np.ptp(run['alpha']):.3f} rad, max |d(energy - actuator_work)| {drift:.2g} J")
    assert np.max(np.abs(run["actuator_work"])) > 0.05, "torques must do real work here"
    assert np.ptp(run["alpha"]) > 0.1, "the yoke must pitch"
    assert drift < 1e-7


def test_spring_and_damper_close_the_energy_balance(free_yoke_fmus):
    """With k_alpha, d_alpha > 0: energy + k_alpha alpha^2 / 2 + the damper's dissipation
    (integral of d_alpha alpha_dot^2, Simpson's rule on 1 ms samples) - actuator_work is
    constant. Each term is worth hundreds of times the bar: dropping any fails."""
    k_alpha, d_alpha = 2.0, 0.05
    run = fmu_engine.simulate_cs(free_yoke_fmus[3], OPEN_LOOP, {"k_alpha": k_alpha, "d_alpha": d_alpha},
                                 step=0.001, rtol=1e-10)
    spring = 0.5 * k_alpha * run["alpha"] ** 2
    dissipated = cumulative_simpson(d_alpha * run["alpha_dot"] ** 2, x=run["time"], initial=0.0)
    balance = run["energy"] + spring + dissipated - run["actuator_work"]
    drift = np.max(np.abs(balance - balance[0]))
    print(f"spring up to {np.max(spring):.4f} J, damper dissipated {dissipated[-1]:.4f} J, "
          f"max |d balance| {drift:.2g} J")
    assert np.max(spring) > 1e-5 and dissipated[-1] > 1e-5
    assert drift < 1e-7


# ------------------------------------------------ 5. pencil-and-paper checks ---
# the default robot and three others: light and heavy pendulums, a small and a large hull,
# a low gravity
PARAMETER_SETS = [{}, {"m_H": 1.5, "m_Y": 0.2, "m_P": 0.5, "R_s": 0.25, "R_p": 0.05},
                  {"m_H": 0.3, "m_Y": 1.2, "m_P": 2.0, "R_s": 0.1, "R_p": 0.08},
                  {"m_H": 0.8, "m_Y": 0.8, "m_P": 0.8, "R_s": 0.2, "R_p": 0.15, "g": 3.7}]
parameter_sets = pytest.mark.parametrize("params", PARAMETER_SETS, ids=["default", "light-pendulum",
                                                                        "heavy-pendulum", "low-gravity"])


def zero_crossing_times(t, x):
    """Upward zero crossings, by linear interpolation between samples."""
    up = np.where((x[:-1] < 0) & (x[1:] >= 0))[0]
    return t[up] - x[up] * (t[up + 1] - t[up]) / (x[up + 1] - x[up])


@parameter_sets
def test_small_yoke_pitch_oscillation_at_rest(free_yoke_fmus, params):
    """At rest, zero torques, the yoke pitched by 1 deg: yoke and pendulum swing about the drive
    axis at omega^2 = m_P g R_p / (J - c^2 / A) while the hull rolls under them: gamma is
    cyclic, so its momentum A gamma_dot - c cos(alpha) alpha_dot stays 0 (exactly, at any
    amplitude) and X_dot = -R_s gamma_dot = -R_s (c / A) cos(alpha) alpha_dot."""
    p = with_parameters(params)
    line = StraightLine.of(p)
    omega = line.pitch_frequency()
    period = 2 * math.pi / omega
    sc = scenarios.Scenario("pitch", "", 6 * period, {"servo": False}, {"alpha": math.radians(1.0)}, ())
    run = fmu_engine.simulate_cs(free_yoke_fmus[3], sc, params, step=period / 200, rtol=1e-10)
    crossings = zero_crossing_times(run["time"], run["alpha"])
    measured = 2 * math.pi / np.mean(np.diff(crossings))
    rolling = -p["R_s"] * line.c / line.A * np.cos(run["alpha"]) * run["alpha_dot"]
    rolling_error = np.max(np.abs(run["X_dot"] - rolling)) / np.max(np.abs(rolling))
    print(f"{params or 'defaults'}: omega {measured:.5f} rad/s measured, {omega:.5f} rad/s analytic "
          f"({measured / omega - 1:+.2e}); X_dot vs -R_s c/A cos(alpha) alpha_dot: {rolling_error:.1e} of its amplitude")
    assert len(crossings) >= 5
    assert measured == pytest.approx(omega, rel=0.01)
    assert rolling_error < 1e-9
    assert np.max(np.abs(run["theta"])) < 1e-12 and np.max(np.abs(run["phi"])) < 1e-12, "the motion left the line"


def settled_pitch(line: StraightLine, T_s: float) -> float:
    """alpha* of the force and torque balance, m_P g R_p sin(alpha) = T_s (c cos(alpha) / A - 1),
    by root finding (no small-angle step)."""
    return brentq(lambda a: line.gravity * math.sin(a) - T_s * (line.c * math.cos(a) / line.A - 1.0),
                  -math.pi / 2, math.pi / 2, xtol=1e-15)


@parameter_sets
def test_straight_rolling_under_constant_torque_settles_to_the_balance(free_yoke_fmus, params):
    """From rest, T_s constant, the yoke-pitch damper on: the motor's reaction pitches the yoke
    back until the pendulum's gravity torque holds it, and the robot accelerates at
    X_ddot = -R_s T_s / A. The run lasts 20 decay times of the damped pitch mode."""
    T_s, d_alpha = 0.02, 0.05
    p = with_parameters(params)
    line = StraightLine.of(p)
    decay_time = 2 * line.pitch_inertia / d_alpha
    t_end = 0.01 * math.ceil(20 * decay_time / 0.01)
    sc = scenarios.Scenario("straight", "", t_end, {"servo": False}, {}, ((0.0, {"T_s": T_s}),))
    run = fmu_engine.simulate_cs(free_yoke_fmus[3], sc, {**params, "d_alpha": d_alpha}, step=0.01, rtol=1e-10)
    alpha_star, X_ddot = settled_pitch(line, T_s), -p["R_s"] * T_s / line.A
    late = run["time"] >= 0.8 * t_end
    measured_X_ddot = np.polyfit(run["time"][late], run["X_dot"][late], 1)[0]
    print(f"{params or 'defaults'}, {t_end:.2f} s: alpha {run['alpha'][-1]:.9f} rad vs the balance's "
          f"{alpha_star:.9f} ({run['alpha'][-1] / alpha_star - 1:+.1e}); X_ddot {measured_X_ddot:.7f} vs "
          f"{X_ddot:.7f} m/s2 ({measured_X_ddot / X_ddot - 1:+.1e})")
    assert run["alpha"][-1] == pytest.approx(alpha_star, rel=0.01)
    assert np.ptp(run["alpha"][late]) < 0.01 * abs(alpha_star), "the yoke has not settled"
    assert measured_X_ddot == pytest.approx(X_ddot, rel=0.01)


# ------------------------------------------------ 6. the coordinates' singularity ---
SINGULARITY = ("singularity of the model's coordinates", "theta", "90 deg", "phi and alpha")


def instance(fmu_path, kind: str, name: str) -> tuple[fmi.Instance, list]:
    """An instance that returns every status and collects (status, message) of its log."""
    log = []
    inst = fmi.Instance(fmu_path, kind, name, logging_on=True, strict=False,
                        logger=lambda status, category, text: log.append((status, text)))
    return inst, log


def reported(log, status) -> str:
    texts = [text for s, text in log if s == status]
    assert texts, f"nothing logged with status {fmi.status_name(status)}: {log}"
    return texts[-1]


def names_the_configuration(text: str):
    for phrase in SINGULARITY:
        assert phrase in text, f"{phrase!r} missing from: {text}"


@pytest.mark.parametrize("version", [2, 3])
def test_model_exchange_at_theta_90_deg_is_refused(free_yoke_fmus, version):
    """A start at theta = 90 deg: ExitInitializationMode returns Error. A state moved there with
    SetContinuousStates: the derivatives return Discard with the last good (finite) values."""
    inst, log = instance(free_yoke_fmus[version], "me", f"start{version}")
    try:
        inst.set({"theta": math.pi / 2})
        assert inst.enter_initialization_mode() == fmi.OK
        assert inst.exit_initialization_mode() == fmi.ERROR
        names_the_configuration(reported(log, fmi.ERROR))
        assert "theta = 1.57079633 rad" in reported(log, fmi.ERROR)
    finally:
        inst.free()

    inst, log = instance(free_yoke_fmus[version], "me", f"moved{version}")
    n = len(STATES)
    derivatives = (ctypes.c_double * n)()
    try:
        inst.set({"theta": 1.0, "alpha": 0.3, "alpha_dot": 0.5})
        assert inst.initialize() == fmi.OK
        assert inst.call("GetContinuousStateDerivatives", derivatives, n) == fmi.OK
        good = np.array(derivatives)
        x = inst.get(STATES)
        x[STATES.index("theta")] = math.pi / 2
        assert inst.set_continuous_states(list(x)) == fmi.OK
        status = inst.call("GetContinuousStateDerivatives", derivatives, n)
        assert status in (fmi.DISCARD, fmi.ERROR), fmi.status_name(status)
        names_the_configuration(reported(log, status))
        assert np.all(np.isfinite(derivatives)), "non-finite derivatives at the singularity"
        if status == fmi.DISCARD:
            np.testing.assert_array_equal(np.array(derivatives), good, err_msg="not the last good values")
        status, outputs = inst.try_get(OUTPUTS)
        assert status in (fmi.OK, fmi.DISCARD) and np.all(np.isfinite(outputs)), (fmi.status_name(status), outputs)
    finally:
        inst.free()


# A quarter turn sideways: the robot rolls about the yoke's x axis at a steady rate w, the
# pendulum hanging (beta = -theta, beta_dot = -w; the potential depends on theta + beta alone at
# alpha = 0), no torque. This is an exact steady motion (the yoke spins about a principal axis,
# the pendulum translates), so theta = theta0 + w t reaches 90 deg exactly at a communication
# point, where the solver evaluates the state. (Crossing 90 deg between communication points,
# the solver's stages step over the 5.7e-5 deg the guard refuses: the rates phi_dot and
# alpha_dot stay 0 along this motion, so nothing is ill-defined there.)
QUARTER_TURN_TIME, QUARTER_TURN_STEP, THETA0 = 1.0, 0.01, 0.3


@pytest.mark.parametrize("version", [2, 3])
def test_rolling_onto_theta_90_deg_is_discarded_before_anything_is_nan(free_yoke_fmus, version):
    w = (math.pi / 2 - THETA0) / QUARTER_TURN_TIME
    inst, log = instance(free_yoke_fmus[version], "cs", f"roll{version}")
    n = round(QUARTER_TURN_TIME / QUARTER_TURN_STEP)
    try:
        inst.set({"theta": THETA0, "beta": -THETA0, "theta_dot": w, "beta_dot": -w})
        assert inst.initialize() == fmi.OK
        e0 = inst.get(["energy"])[0]
        for k in range(n):
            good = inst.get(OUTPUTS)
            status = inst.do_step(k * QUARTER_TURN_STEP, QUARTER_TURN_STEP)
            if status != fmi.OK:
                break
        theta = good[OUTPUTS.index("theta")]
        energy = good[OUTPUTS.index("energy")]
        print(f"FMI {version}: DoStep {k} ({k * QUARTER_TURN_STEP:.2f} s -> {(k + 1) * QUARTER_TURN_STEP:.2f} s) "
              f"returned {fmi.status_name(status)}; last good theta = 90 deg - {math.degrees(math.pi / 2 - theta):.4f} "
              f"deg, energy drift {abs(energy - e0) / abs(e0):.1e}")
        assert (k, status) == (n - 1, fmi.DISCARD), "the step onto theta = 90 deg must be the one discarded"
        names_the_configuration(reported(log, fmi.DISCARD))
        # the motion was the steady roll up to the last good state, one step short of 90 deg
        assert theta == pytest.approx(math.pi / 2 - w * QUARTER_TURN_STEP, abs=1e-9)
        assert abs(energy - e0) < 1e-9 * abs(e0)
        status, outputs = inst.try_get(OUTPUTS)
        assert status in (fmi.OK, fmi.DISCARD), fmi.status_name(status)
        np.testing.assert_array_equal(outputs, good, err_msg="the outputs are not the last good values")
        assert np.all(np.isfinite(outputs))
    finally:
        inst.free()
