"""The robot FMUs on the Coulomb floor (SphericalRobotCoulomb, SphericalRobotFreeYokeCoulomb:
fmu_src/model/sr_floor.c, sr_coulomb.c): the closed-form answers of tests/test_floor.py through
the FMI interface, Co-Simulation locating each event inside DoStep and Model Exchange under
FMPy's CVODE from the declared event indicators; the paper's manoeuvre on a real floor equal
to the independent Python reference (engines/hybrid.py); the rolling floor where nothing
slides or lifts; the energy books closed; the FMU state across a slide."""
from __future__ import annotations

import json
import math
import subprocess

import numpy as np
import pytest

from spherical_robot.codegen import variables
from spherical_robot.engines import fmu as fmu_engine
from spherical_robot.fmu import fmi
from spherical_robot.model import motors
from spherical_robot.model.floor import FLIGHT, ROLLING, SLIDING
from spherical_robot.model.scenarios import INPUT_NAMES, SCENARIOS, Scenario, named, parameter_defaults

import floor_reference

ROBOTS = ("paper", "free_yoke")


def _coulomb(all_fmus, model, version=3):
    return all_fmus[variables.on_floor(model, "coulomb").key][version]


def _balance(run):
    return run["energy"] + run["friction_work"] + run["impact_loss"] - run["actuator_work"]


@pytest.mark.parametrize("model", ROBOTS)
def test_the_coulomb_fmus_declare_their_events_and_grow_the_rolling_state(model):
    rolling, coulomb = variables.model(model), variables.on_floor(model, "coulomb")
    states = [v.name for v in coulomb.slot_members("state")]
    assert states[:len(rolling.slot_members("state"))] == [v.name for v in rolling.slot_members("state")]
    assert states[-5:] == ["Y", "Y_dot", "slip_x", "slip_z", "friction_work"]
    assert coulomb.indicators == ("event_contact", "event_slip") + variables.MOTOR_INDICATOR_NAMES
    assert rolling.indicators == variables.MOTOR_INDICATOR_NAMES
    assert coulomb.by_name["Y"].start == coulomb.by_name["R_s"].start


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("interface", ["CoSimulation", "ModelExchange"])
def test_a_dropped_robot_lands_inside_a_step_after_sqrt_2h_over_g_losing_m_g_h(all_fmus, version, interface):
    """Dropped 5 cm, servo off: it flies sqrt(2 h / g) = 100.96 ms, inside the communication
    step from 100 to 110 ms, and the plastic landing takes M g h = 0.981 J. Co-Simulation
    locates the touchdown to 1e-12 s (the loss exact to 1e-12); Model Exchange is as close as
    CVODE's root finding puts it."""
    p = parameter_defaults("paper")
    h = 0.05
    r = fmu_engine.fmpy.simulate_fmu(
        str(_coulomb(all_fmus, "paper", version)), fmi_type=interface, stop_time=0.2, output_interval=0.01,
        start_values={"Y": p["R_s"] + h}, output=["Y", "Y_dot", "contact_mode", "impact_loss", "energy"],
        relative_tolerance=1e-10)
    t_flight = math.sqrt(2 * h / p["g"])
    M = p["m_H"] + p["m_Y"] + p["m_P"]
    grid = np.isclose(r["time"] / 0.01, np.round(r["time"] / 0.01))
    time, mode, loss = r["time"][grid], r["contact_mode"][grid], r["impact_loss"][grid]
    np.testing.assert_array_equal(mode, np.where(time < t_flight, FLIGHT, ROLLING))
    assert 0.10 < t_flight < 0.11
    rel = 1e-12 if interface == "CoSimulation" else 1e-8
    assert loss[-1] == pytest.approx(M * p["g"] * h, rel=rel)
    assert r["Y"][-1] == p["R_s"] and r["Y_dot"][-1] == 0.0
    # the energy lost is the landing's, nothing else (in flight, to the integrator's accuracy)
    assert r["energy"][0] - r["energy"][-1] == pytest.approx(loss[-1], rel=1e-12 if interface == "CoSimulation" else 1e-8)


def _spin_answer(p, w0):
    """tests/test_floor.py's: the angular momentum about the contact point I_H w0 is kept."""
    I_H = 2.0 / 3.0 * p["m_H"] * p["R_s"] ** 2
    M = p["m_H"] + p["m_Y"] + p["m_P"]
    w_end = I_H * w0 / (I_H + M * p["R_s"] ** 2)
    return w_end, -p["R_s"] * w_end, I_H, M


@pytest.mark.parametrize("version", [2, 3])
def test_a_spinning_hull_set_down_slides_then_rolls_at_the_speed_momentum_gives(all_fmus, version):
    """psi_dot 10 rad/s with the centre at rest (slip_x = R_s psi_dot) on mu 0.3: it slides for
    |X_dot_end| / (mu g) = 84.947 ms, then rolls at X_dot_end = -0.25 m/s; friction takes the
    kinetic energy lost."""
    w0, mu = 10.0, 0.3
    p = parameter_defaults("paper") | {"mu": mu}
    w_end, X_dot_end, I_H, M = _spin_answer(p, w0)
    t_stick = abs(X_dot_end) / (mu * p["g"])
    set_down = Scenario("spin", "", 0.3, {"mu": mu}, {"psi_dot": w0, "slip_x": p["R_s"] * w0}, ())
    run = fmu_engine.simulate_cs(_coulomb(all_fmus, "paper", version), set_down, step=0.001, rtol=1e-10)
    np.testing.assert_array_equal(run["contact_mode"], np.where(run.time < t_stick, SLIDING, ROLLING))
    assert run["X_dot"][0] == pytest.approx(0.0, abs=1e-15)
    assert run["psi_dot"][-1] == pytest.approx(w_end, rel=1e-9)
    assert run["X_dot"][-1] == pytest.approx(X_dot_end, rel=1e-9)
    lost = 0.5 * I_H * w0**2 - 0.5 * I_H * w_end**2 - 0.5 * M * X_dot_end**2
    assert run["friction_work"][-1] == pytest.approx(lost, rel=1e-9)
    assert np.ptp(_balance(run)) < 1e-9


# what the FMU (CS at rtol 1e-8, 10 ms steps; ME under CVODE at 1e-10) may differ from the
@pytest.mark.parametrize("model", ROBOTS)
def test_the_jacobian_off_rolling_is_the_derivative_of_the_rates(cmake_build, model):
    """sr_floor_jacobian sliding and in flight, analytic (the slide's solve differentiated, with
    rolling's second derivatives generated), against central differences of the rates at 400
    drawn states, with the ideal servo and with motor and slew limits; it prints what one
    Jacobian costs beside the forward differences it replaced."""
    ident = variables.on_floor(model, "coulomb").identifier
    proc = subprocess.run([str(cmake_build / f"sr_floor_jacobian_test_{ident}")], capture_output=True, text=True)
    assert proc.stdout, proc.stderr
    r = json.loads(proc.stdout)
    print(f"{ident}: worst entry {r['worst']:.2g} of its row's scale; one Jacobian {r['ns_analytic']:.0f} ns, "
          f"{r['ns_forward_differences']:.0f} ns by forward differences")
    assert proc.returncode == 0 and r["states"] == 400 and r["worst"] <= r["tolerance"] == 1e-6, r


# reference (Radau, rtol 1e-10) by in heading, wobble [rad] and position [m]: measured in CS
# 6.9e-8 rad (paper), 7.1e-7 rad (free yoke) of heading
AGREEMENT = {"paper": 5e-7, "free_yoke": 3e-6}


@floor_reference.GROUP
@pytest.mark.parametrize("model", ROBOTS)
def test_the_papers_manoeuvre_on_mu_0_8_is_the_python_references(all_fmus, model):
    """The turning manoeuvre with the ideal servo at mu 0.8 slides at each kick (and the paper's
    robot hops at 20 s): Co-Simulation equals the event-driven Python reference through the
    slides and the hop, and so does Model Exchange (FMI 2 and 3) under CVODE, and the energy books
    close within 1e-6 J in both."""
    turning = SCENARIOS["turning"]
    ref = floor_reference.turning(model)
    cs = fmu_engine.simulate_cs(_coulomb(all_fmus, model), turning, {"mu": 0.8}, rtol=1e-8)
    for name in ("phi", "theta", "X", "Z"):
        assert np.max(np.abs(cs[name] - ref[name])) < AGREEMENT[model], name
    assert cs["friction_work"][-1] == pytest.approx(ref["friction_work"][-1], rel=1e-4)
    assert cs["impact_loss"][-1] == pytest.approx(ref["impact_loss"][-1], rel=1e-3, abs=1e-9)
    assert (cs["impact_loss"][-1] > 0.0) == (model == "paper")     # the paper's robot hops
    assert np.ptp(_balance(cs)) < 1e-6
    for version in (2, 3):
        me = fmu_engine.simulate_me(_coulomb(all_fmus, model, version), turning, {"mu": 0.8}, rtol=1e-10)
        for name in ("phi", "theta", "X", "Z"):
            assert np.max(np.abs(me[name] - ref[name])) < AGREEMENT[model], (version, name)
        assert np.ptp(_balance(me)) < 1e-6


@pytest.mark.parametrize("model, rtol", [("paper", 1e-10), ("free_yoke", 1e-11)])
def test_where_nothing_slides_or_lifts_the_coulomb_fmu_is_the_rolling_fmu(all_fmus, model, rtol):
    """mu 100 with the plausible motors: nothing slides or lifts, and the Coulomb FMU follows
    the rolling FMU to 1e-9 (the two solvers' error control differs by the grown state)."""
    p = dict(motors.PLAUSIBLE, mu=100.0)
    turning = SCENARIOS["turning"]
    rolling = fmu_engine.simulate_cs(all_fmus[model][3], turning, p, rtol=rtol)
    coulomb = fmu_engine.simulate_cs(_coulomb(all_fmus, model), turning, p, rtol=rtol)
    assert set(coulomb["contact_mode"]) == {ROLLING}
    for name in ("phi", "theta", "X", "Z", "energy", "normal_force"):
        assert np.max(np.abs(coulomb[name] - rolling[name])) < 1e-9 * max(1.0, np.max(np.abs(rolling[name]))), name


def _refusal(path, values, initialize=False, messages=None):
    """(status, messages) of setting values (then initializing) a fresh instance."""
    messages = [] if messages is None else messages
    inst = fmi.Instance(fmi.FMU(path), logging_on=True, logger=lambda status, category, text: messages.append(text))
    try:
        status = inst.set(values)
        if initialize and status <= fmi.WARNING:
            status = inst.initialize()
    finally:
        inst.free()
    return status, messages


@pytest.mark.parametrize("value", [0.0, -0.1])
def test_a_friction_coefficient_of_zero_or_less_is_refused_naming_it(all_fmus, value):
    """At ExitInitializationMode, as every range (Set checks only that a value is finite)."""
    messages = []
    with pytest.raises(fmi.FMICallError, match="ExitInitializationMode returned Error"):
        _refusal(_coulomb(all_fmus, "paper"), {"mu": value}, initialize=True, messages=messages)
    assert any(f"mu = {value:g} is invalid: expected a finite value >= 1e-06" in m for m in messages), messages


def test_a_start_below_the_floor_is_refused_naming_y_and_r_s(all_fmus):
    # Y keeps its start, the default robot's radius 0.15 m
    messages = []
    with pytest.raises(fmi.FMICallError, match="ExitInitializationMode returned Error"):
        _refusal(_coulomb(all_fmus, "paper"), {"R_s": 0.25}, initialize=True, messages=messages)
    assert any("Y = 0.15 m is below R_s = 0.25 m" in m for m in messages), messages


def test_the_fmu_state_keeps_the_slide(all_fmus):
    """An FMU state taken while the hull slides holds the mode and the slide's direction:
    restored, the run from it repeats bit for bit."""
    turning = SCENARIOS["turning"]
    inst = fmi.Instance(fmi.FMU(_coulomb(all_fmus, "paper")))
    try:
        inst.set(turning.with_parameters({"mu": 0.8}, model=variables.on_floor("paper", "coulomb")))
        inst.set(turning.inputs_at(0.0))
        inst.initialize()
        loop = inst.step_loop(INPUT_NAMES, ["contact_mode", "slip_speed", "phi", "psi_dot"])
        loop.set_inputs([turning.inputs_at(0.0)[n] for n in INPUT_NAMES])
        loop.do_step(0.0, 0.005)
        assert loop.get_outputs()[0] == SLIDING
        state = inst.get_state()

        def rest():
            rows = []
            for k in range(5):
                loop.do_step(0.005 + 0.005 * k, 0.005)
                rows.append(loop.get_outputs().copy())
            return np.array(rows)
        first = rest()
        inst.set_state(state)
        second = rest()
        assert first[0, 0] == SLIDING and first[-1, 0] == ROLLING
        np.testing.assert_array_equal(first, second)
        inst.free_state(state)
        inst.terminate()
    finally:
        inst.free()


# (model, scenario, mu, CVODE's rtol): each stopped at CVODE's step limit (mxstep) before a
# slide's end was found ahead of the slip's zero (floor.STICK_LEAD) and ended by its friction's
# impulse: the solver chattered between tolerance-sized slides. Measured over FMPy's CVODE at
# rtol 1e-3 to 1e-8: the turning manoeuvre at mu 0.3, 0.5, 0.8, 2 and three output intervals,
# FMI 2 and 3, 54 of 240 runs stopped so, none now; 8 drawn manoeuvres (mu 0.3, 0.8) and the
# other scenarios at rtol 1e-3 to 1e-6, 77 of 132 (FMI 3), now 2 of 264 (FMI 2 and 3: the free
# scenario at mu 0.014, rtol 1e-4)
LOOSE_ME = [("free_yoke", "turning", 0.8, 1e-4), ("free_yoke", "turning", 2.0, 1e-3),
            ("paper", "random:1:0", 0.8, 1e-6), ("paper", "random:1:2", 0.3, 1e-6),
            ("free_yoke", "random:1:4", 0.8, 1e-6), ("free_yoke", "random:1:7", 0.8, 1e-6),
            # stopped at mxstep while the slip's nominal was a speed's (variables.SLIP_NOMINAL_FRACTION)
            ("free_yoke", "free", 0.014, 1e-4), ("paper", "random:1:1", 0.014, 1e-4),
            ("free_yoke", "random:1:6", 0.014, 1e-4)]


@pytest.mark.parametrize("model, name, mu, rtol", LOOSE_ME)
def test_model_exchange_at_an_importers_tolerance_runs_through_the_slides(all_fmus, model, name, mu, rtol):
    """Under FMPy's CVODE at an importer's everyday tolerances the slides end where their
    indicator says (no chatter): the run reaches its end, FMI 2 and 3 alike, and the books close
    to the solver's tolerance on the robot's scale of work (3 J). The heading is printed against
    Co-Simulation at rtol 1e-8: measured 3.8e-5 to 0.0091 rad at rtol 1e-6 (the rolling FMUs'
    ME: 4e-4 to 4.6e-3 rad there), 4.2e-4 to 0.34 rad at 1e-4, 2.2 rad at 1e-3 (docs/model.md)."""
    scenario = named(name)
    cs = fmu_engine.simulate_cs(_coulomb(all_fmus, model), scenario, {"mu": mu}, rtol=1e-8)
    runs = [fmu_engine.simulate_me(_coulomb(all_fmus, model, version), scenario, {"mu": mu}, rtol=rtol)
            for version in (2, 3)]
    for me in runs:
        assert me.time[-1] == pytest.approx(scenario.t_end)
        print(f"{model} {name} mu {mu} rtol {rtol}: heading {np.max(np.abs(me['phi'] - cs['phi'])):.3g} rad "
              f"from CS, balance {np.ptp(_balance(me)):.3g} J")
        assert np.ptp(_balance(me)) < 1e3 * rtol * 3.0
    np.testing.assert_array_equal(runs[0]["phi"], runs[1]["phi"])


# Where the directional derivatives are taken on the Coulomb floor, one mode each: the start
# values that put the FMU in it (rolling: mu 100, the cone holds it; sliding: slipping; flight:
# above the floor, rising), then the point (the rolling FMUs' test_fmu_state.X0 and these floor
# states) set with SetContinuousStates, the mode held. Every floor state away from 0, off the
# mode's own manifold too (a rolling state that slips, a slide with a vertical speed), so that
# no term of the derivatives vanishes at the point.
FLOOR_STARTS = {
    ROLLING: ({"mu": 100.0}, {"Y": 0.151, "Y_dot": 0.05, "slip_x": 0.01, "slip_z": -0.02, "friction_work": 0.3}),
    # the slide began along (0.8, -0.6) and its slip has turned since: the anchor is not d
    SLIDING: ({"slip_x": 0.04, "slip_z": -0.03},
              {"Y": 0.1505, "Y_dot": 0.02, "slip_x": 0.01, "slip_z": 0.05, "friction_work": 0.3}),
    FLIGHT: ({"Y": 0.2, "Y_dot": 0.3, "slip_x": 0.04, "slip_z": -0.03},
             {"Y": 0.2, "Y_dot": 0.3, "slip_x": 0.04, "slip_z": -0.03, "friction_work": 0.3}),
}


# (FMI version, servo, the motors' limits of test_fmu_state.LIMITS): the servo with ideal and
# with saturated motors and the plain torques through FMI 3; FMI 2's layer (the same C behind
# it) with the ideal servo
DERIVATIVE_CASES = [(3, True, "unlimited"), (3, True, "saturated"), (3, False, "unlimited"), (2, True, "unlimited")]


@pytest.mark.parametrize("version, servo, limits", DERIVATIVE_CASES)
@pytest.mark.parametrize("mode", list(FLOOR_STARTS))
@pytest.mark.parametrize("model", ROBOTS)
def test_directional_derivatives_in_each_mode_match_finite_differences(all_fmus, model, mode, version, servo, limits):
    """GetDirectionalDerivative (and FMI 3's adjoint) of every derivative and Float64 output,
    the floor's indicators among them, in the mode the FMU is in, against central differences
    with a Richardson step of the values it gives there (the mode held, as between events)."""
    from test_fmu_state import LIMITS, X0, MEInstance
    table = variables.on_floor(model, "coulomb")
    motor_set, psi_dot_ref = LIMITS[limits]
    start, point = FLOOR_STARTS[mode]
    me = MEInstance(_coulomb(all_fmus, model, version), {"servo": servo, **motor_set, **start}, table)
    assert me.get(["contact_mode"])[0] == mode
    x0 = np.array([{**X0, **point}[n] for n in me.state_names])
    nx = len(x0)
    u0 = {"T_s": 0.01, "T_p": -0.02, "psi_dot_ref": psi_dot_ref, "beta_ref": 0.2}
    outputs = [v.name for v in table.slot_members("output") if v.type == "Float64"] + ["Y"]
    unknown_names = [f"der({n})" for n in me.state_names] + outputs
    unknowns = [me.vr[n] for n in unknown_names]
    knowns = me.states + [me.vr[n] for n in u0]
    u_vec = np.array(list(u0.values()))

    def evaluate(x, u):
        me.set_continuous_states(list(x))
        me.set(dict(zip(u0, u)))
        return me.get(unknown_names)

    def finite_difference(direction, eps=1e-5):
        def central(h):
            return (evaluate(x0 + h * direction[:nx], u_vec + h * direction[nx:])
                    - evaluate(x0 - h * direction[:nx], u_vec - h * direction[nx:])) / (2 * h)
        return (4 * central(eps / 2) - central(eps)) / 3

    def analytic(seed):
        me.set_continuous_states(list(x0))
        me.set(dict(zip(u0, u_vec)))
        return me.directional(unknowns, knowns, list(seed))

    J = np.column_stack([analytic(np.eye(len(knowns))[j]) for j in range(len(knowns))])
    fd = np.column_stack([finite_difference(np.eye(len(knowns))[j]) for j in range(len(knowns))])
    scale = np.maximum(np.max(np.abs(fd), axis=1, keepdims=True), 1.0)
    worst = np.unravel_index(np.argmax(np.abs(J - fd) / scale), J.shape)
    assert np.all(np.abs(J - fd) <= 1e-7 * scale), (
        f"{unknown_names[worst[0]]} along {(me.state_names + list(u0))[worst[1]]}: "
        f"{J[worst]:.10g} against {fd[worst]:.10g}")
    assert np.any(J[unknown_names.index("der(slip_x)")] != 0.0) == (mode == SLIDING or mode == FLIGHT)
    if version == 3:
        w = np.random.default_rng(5).normal(size=len(unknowns))
        me.set_continuous_states(list(x0))
        me.set(dict(zip(u0, u_vec)))
        adj = np.array(me.fmpy.getAdjointDerivative(unknowns, knowns, list(w), len(knowns)))
        np.testing.assert_allclose(adj, J.T @ w, rtol=1e-12, atol=1e-12)
    me.terminate()
    me.free()


@pytest.mark.parametrize("version", [2, 3])
def test_in_initialization_mode_the_outputs_are_those_of_the_mode_the_start_is_in(all_fmus, version):
    """A robot dropped from 0.5 m, rising at 0.3 m/s: before ExitInitializationMode its outputs,
    derivatives and their partial derivatives are already flight's (they were rolling's: the
    floor pushing with the weight, der(Y_dot) = 0), and the same after it."""
    table = variables.on_floor("paper", "coulomb")
    inst = fmi.Instance(_coulomb(all_fmus, "paper", version), "me", name="init")
    inst.enter_initialization_mode()
    inst.set({"Y": 0.5, "Y_dot": 0.3})
    names = ["contact_mode", "normal_force", "der(Y_dot)", "der(Y)", "event_contact"]
    g = table.by_name["g"].start
    expected = [2.0, 0.0, -g, 0.3, 0.5 - table.by_name["R_s"].start + 1e-12]
    np.testing.assert_allclose(inst.get(names), expected, rtol=1e-12, atol=1e-15)
    vr = {v.name: v.vr for v in table.variables}
    d = inst.fmpy.getDirectionalDerivative([vr["event_contact"], vr["der(Y_dot)"]], [vr["Y"]], [1.0])
    np.testing.assert_allclose(d, [1.0, 0.0], atol=1e-15)
    inst.exit_initialization_mode()
    inst.enter_continuous_time_mode()
    np.testing.assert_allclose(inst.get(names), expected, rtol=1e-12, atol=1e-15)
    inst.terminate()
    inst.free()
