"""The motors as they are (issue 22): the torque limits T_s_max, T_p_max, the hull motor's
torque-speed line psi_dot_max and the pendulum servo's slew limit beta_dot_ref_max, in both
robot FMUs. The applied torque stays within its limit, the energy balance holds with
saturated motors, limits that are never reached change nothing (bit for bit), a motor too
weak for the reference is reported by the saturation outputs and not by a failure, and the
Python reference (the same generated law, another integrator) agrees with the FMU."""
import numpy as np
import pytest

from cs_run import Run
from spherical_robot.codegen import variables
from spherical_robot.engines import reference
from spherical_robot.fmu import fmi
from spherical_robot.model import motors, scenarios

TURNING = scenarios.TURNING
PLAUSIBLE = motors.PLAUSIBLE


def hull_limit(run, p):
    """The hull motor's limits (upper, lower) at the run's psi_dot: T_s_max, in the direction
    of the speed falling to 0 at psi_dot_max."""
    w, T_max, w_0 = run["psi_dot"], p["T_s_max"], p["psi_dot_max"]
    fraction = (lambda s: np.clip(1.0 - s / w_0, 0.0, 1.0)) if w_0 > 0 else (lambda s: np.ones_like(s))
    return T_max * np.where(w > 0, fraction(w), 1.0), -T_max * np.where(w < 0, fraction(-w), 1.0)


@pytest.fixture(scope="module")
def turning_runs(all_fmus):
    """The paper's manoeuvre with the plausible motor set and without limits, both models,
    FMI 3.0 Co-Simulation at 1 ms communication steps (the servo's transients last ~10 ms)."""
    outputs = ["psi_dot", "beta", "beta_dot", "phi", "energy", "actuator_work", "T_s_applied", "T_p_applied",
               "T_s_saturated", "T_p_saturated", "normal_force"]
    return {(key, limited): Run(all_fmus[key][3], TURNING, {"rtol": 1e-9, **(PLAUSIBLE if limited else {})},
                                step=0.001, outputs=outputs)
            for key in variables.MODELS for limited in (False, True)}


@pytest.mark.parametrize("key", list(variables.MODELS))
def test_applied_torque_never_exceeds_its_limit(turning_runs, key):
    run = turning_runs[key, True]
    upper, lower = hull_limit(run, run.p)
    slack = 1e-12 * PLAUSIBLE["T_s_max"]
    assert np.all(run["T_s_applied"] <= upper + slack) and np.all(run["T_s_applied"] >= lower - slack)
    assert np.max(np.abs(run["T_p_applied"])) <= PLAUSIBLE["T_p_max"] * (1 + 1e-12)
    # and the limits bite: the ideal servo asks far more at the speed step and the pendulum steps
    ideal = turning_runs[key, False]
    assert np.max(np.abs(ideal["T_s_applied"])) > 10 * PLAUSIBLE["T_s_max"]
    assert np.max(np.abs(ideal["T_p_applied"])) > 2 * PLAUSIBLE["T_p_max"]     # 2.18 N.m at the 1 ms samples
    for motor in ("T_s", "T_p"):
        saturated = run[f"{motor}_saturated"]
        assert set(np.unique(saturated)) == {0.0, 1.0}, motor
        # saturated exactly where the torque sits at a limit
        at_limit = (np.isclose(run["T_s_applied"], upper, rtol=0, atol=1e-9)
                    | np.isclose(run["T_s_applied"], lower, rtol=0, atol=1e-9)) if motor == "T_s" else \
            np.isclose(np.abs(run["T_p_applied"]), PLAUSIBLE["T_p_max"], rtol=0, atol=1e-9)
        assert np.all(at_limit[saturated == 1.0]), motor
    assert run.statuses == {fmi.OK}


@pytest.mark.parametrize("key", list(variables.MODELS))
def test_energy_balance_with_saturated_motors(turning_runs, key):
    """The energy less the motors' work is constant (the rolling constraint does no work),
    saturated or not: the limited torque is the one that does the work."""
    run = turning_runs[key, True]
    assert np.mean(run["T_s_saturated"]) > 0.0 and np.mean(run["T_p_saturated"]) > 0.0
    drift = run["energy"] - run["actuator_work"] - (run["energy"][0] - run["actuator_work"][0])
    assert np.max(np.abs(drift)) < 1e-6, np.max(np.abs(drift))


@pytest.mark.parametrize("version", [2, 3])
def test_limits_never_reached_change_nothing(model_fmus, model, version):
    """Torque limits far above what the manoeuvre asks take the limited law's path
    (sr_eq_motor_limits and its Jacobian) and give the unlimited trajectory bit for bit. A
    slew limit far above the pendulum's speed takes the slewed servo (sr_eq_servo_slewed),
    whose terms SymPy orders otherwise than sr_eq_servo's as written: the same to rounding."""
    out = ["phi", "theta", "psi_dot", "beta", "X", "Z", "T_s_applied", "T_p_applied", "T_s_saturated",
           "T_p_saturated"]
    ideal = Run(model_fmus[version], TURNING, outputs=out)
    huge = Run(model_fmus[version], TURNING, {"T_s_max": 1e6, "T_p_max": 1e6, "psi_dot_max": 1e6}, outputs=out)
    slewed = Run(model_fmus[version], TURNING, {"beta_dot_ref_max": 1e6}, outputs=out)
    for name in out:
        np.testing.assert_array_equal(huge[name], ideal[name], err_msg=name)
        np.testing.assert_allclose(slewed[name], ideal[name], rtol=0, atol=1e-10, err_msg=name)
    assert not np.any(ideal["T_s_saturated"]) and not np.any(huge["T_p_saturated"])


def test_a_motor_too_weak_is_reported_not_a_failure(model_fmus, model):
    """A hull motor of 1 mN.m cannot spin the robot up to the 1 rad/s reference in 30 s: the
    run completes with every call OK, T_s_saturated is 1 throughout (the torque at +-T_s_max)
    and psi_dot ends far short of the reference (0.57 and 0.46 rad/s)."""
    run = Run(model_fmus[3], TURNING, {"T_s_max": 0.001}, outputs=["psi_dot", "T_s_applied", "T_s_saturated"])
    assert run.statuses == {fmi.OK}
    assert np.all(run["T_s_saturated"][1:] == 1.0)
    np.testing.assert_allclose(np.abs(run["T_s_applied"][1:]), 0.001, rtol=1e-12)
    assert 0.2 < run["psi_dot"][-1] < 0.8, run["psi_dot"][-1]


@pytest.mark.parametrize("key", list(variables.MODELS))
def test_the_python_reference_agrees_with_limits(turning_runs, key):
    """The same generated law (motor_limits, servo_slewed) under scipy's Radau: the FMU's
    trajectory with saturated motors to 1e-6 rad / rad/s over the whole manoeuvre."""
    run = turning_runs[key, True]
    ref = reference.simulate(TURNING, {**PLAUSIBLE}, t_eval=run.time[::100], rtol=1e-10, model=key)
    for name in ("phi", "beta", "psi_dot"):
        np.testing.assert_allclose(ref[name], run[name][::100], rtol=0, atol=1e-6, err_msg=name)


@pytest.mark.parametrize("key", list(variables.MODELS))
def test_the_crosscheck_passes_with_limits(all_fmus, key, tmp_path):
    """MuJoCo's models with the same limits (the runner's callback) against the FMU: the
    paper's manoeuvre with the plausible motor set passes at the tolerances without limits
    (0.1 deg, 1 cm), its ladder's orders near 1."""
    import json
    from spherical_robot import cli
    sets = [a for k, v in PLAUSIBLE.items() for a in ("--set", f"{k}={v}")]
    status = cli.main(["crosscheck", "--scenario", "turning", "--fmu", str(all_fmus[key][3]),
                       "--out", str(tmp_path), *sets])
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert status == 0 and metrics["verdict"] == "pass", metrics["verdict"]
    assert all(v == PLAUSIBLE[k] for k, v in metrics["parameters"].items() if k in PLAUSIBLE)
    assert all(0.7 < p < 1.5 for p in metrics["reference"]["observed_order"].values()), metrics["reference"]


@pytest.mark.parametrize("key", list(variables.ROBOT_FMUS))
@pytest.mark.parametrize("version", [2, 3])
def test_the_saturation_flags_change_at_events_only(all_fmus, key, version):
    """Model Exchange (issue 32, item 5): the flags are discrete Booleans that change where the
    motors' indicators cross 0, in the importer's event handling, and never between two output
    points without an event (FMPy records an event as two rows at one time). With the plausible
    set's torque limits halved, on the paper's manoeuvre, both motors saturate and come free."""
    import fmpy
    from spherical_robot.engines import fmu as fmu_engine
    m = variables.ROBOT_FMUS[key]
    limits = {"T_s_max": 0.5, "T_p_max": 0.5, **({"mu": 0.8} if m.floor == "coulomb" else {})}
    run = fmpy.simulate_fmu(all_fmus[key][version], fmi_type="ModelExchange", stop_time=21.0, output_interval=0.05,
                            start_values=TURNING.with_parameters(limits), input=fmu_engine.input_table(TURNING),
                            output=["T_s_saturated", "T_p_saturated", "event_T_s_upper", "event_T_p_lower"])
    assert run["T_s_saturated"].dtype == bool
    t = run["time"]
    at_event = np.diff(t) == 0
    for flag in ("T_s_saturated", "T_p_saturated"):
        changes = np.diff(run[flag].astype(int)) != 0
        assert changes.any(), flag
        assert not (changes & ~at_event).any(), f"{flag} changes between output points without an event"
    # and without limits the indicators are 1: no event, the flags false (until the 5 s kick: the
    # ideal servo then slides the Coulomb robots)
    free = fmpy.simulate_fmu(all_fmus[key][version], fmi_type="ModelExchange", stop_time=4.0, output_interval=0.05,
                             start_values=TURNING.with_parameters({"mu": 0.8} if m.floor == "coulomb" else {}),
                             input=fmu_engine.input_table(TURNING), output=["T_s_saturated", "event_T_s_upper"])
    assert (free["event_T_s_upper"] == 1.0).all() and not free["T_s_saturated"].any()


@pytest.mark.parametrize("version", [2, 3])
def test_the_flags_are_held_between_communication_points(model_fmus, version):
    """Co-Simulation: a flag is the state's at each communication point and holds there, whatever
    a master sets meanwhile: an input that would saturate the motor shows at the next step's end."""
    inst = fmi.Instance(model_fmus[version], "cs", "held-flags")
    try:
        inst.set({"T_s_max": 0.5})
        inst.initialize()
        assert inst.get(["T_s_saturated"])[0] == 0.0
        inst.set({"T_s": 2.0})              # asks for more than T_s_max
        assert inst.get(["T_s_saturated", "T_s_applied"])[0] == 0.0
        assert inst.get(["event_T_s_upper"])[0] == pytest.approx(0.5 - 2.0)
        inst.do_step(0.0, 0.01)
        assert inst.get(["T_s_saturated"])[0] == 1.0
    finally:
        inst.free()
