"""`identify`: parameters fitted to a measured record, the FMU simulating.

The record is MuJoCo's free-yoke model of a robot that is not the default one (m_H, m_P, R_p and
k_alpha differ), on the turning manoeuvre, with the noise of ordinary sensors: a yoke IMU's tilts
(theta and the pitch alpha, 0.2 deg) and heading (phi, 0.5 deg) and the wheel encoder's speed
(psi_dot, 0.01 rad/s). MuJoCo's step error is first order in the step, so the data are the
step-halving Richardson extrapolation 2 M(h/2) - M(h) of runs at 0.5 and 0.25 ms, accurate to
well within the noise (checked here against the FMU at the true parameters). MuJoCo costs tens of
seconds: the record is made once per module, 12 s long (the issue's numbers hold there; the 30 s
record at 100 Hz is the benchmark's and the documentation's, docs/identify.md), and the tests
that need it are slow."""
import dataclasses
import json
import math

import numpy as np
import pytest

from spherical_robot import cli
from spherical_robot.analysis import identify
from spherical_robot.analysis.identify import data, example, fit as fitting, simulation
from spherical_robot.engines import fmu as fmu_engine
from spherical_robot.engines import mujoco as mujoco_engine
from spherical_robot.errors import InvalidValue
from spherical_robot.model import scenarios
from spherical_robot.model.trajectory import Trajectory

TRUE = example.ROBOTS["free_yoke"]          # m_H 0.55, m_P 1.15, R_p 0.095, k_alpha 0.2
NOISE = example.SENSOR_NOISE                # tilts 0.2 deg, heading 0.5 deg, wheel speed 0.01 rad/s
RECORD_S = 12.0
STEPS = (5e-4, 2.5e-4)        # MuJoCo's two steps, h and h/2
SEED = example.SEED
SCENARIO = dataclasses.replace(scenarios.TURNING, t_end=RECORD_S)


def inputs_of(time, scenario=SCENARIO) -> dict:
    return {n: np.array([scenario.inputs_at(t)[n] for t in time]) for n in ("psi_dot_ref", "beta_ref")}


@pytest.fixture(scope="module")
def mujoco_record():
    """{signal: values} on the 10 ms grid: Richardson's extrapolation of MuJoCo's two runs."""
    runs = [mujoco_engine.simulate_scenario(
        SCENARIO, TRUE, model="free_yoke", sample_dt=0.01,
        contact=dataclasses.replace(mujoco_engine.CROSSCHECK_CONTACT["free_yoke"], timestep=h)) for h in STEPS]
    coarse, fine = runs
    return Trajectory(fine.time, {s: 2 * fine[s] - coarse[s] for s in NOISE})


@pytest.fixture(scope="module")
def record_csv(mujoco_record, tmp_path_factory):
    """The measured record: MuJoCo's signals with the sensors' noise, and the applied inputs."""
    rng = np.random.default_rng(SEED)
    time = mujoco_record.time
    columns = {s: mujoco_record[s] + rng.normal(0.0, sigma, len(time)) for s, sigma in NOISE.items()}
    path = tmp_path_factory.mktemp("identify") / "turning_free_yoke.csv"
    Trajectory(time, {**columns, **inputs_of(time)}).write_csv(path)
    return path


@pytest.mark.slow
def test_mujoco_record_is_accurate_well_within_the_sensor_noise(mujoco_record, free_yoke_fmus):
    """Richardson's MuJoCo against the FMU at the true parameters (tight rtol): within a
    twentieth of each sensor's noise (measured: 5e-4 deg of heading over 30 s)."""
    fmu = fmu_engine.simulate_cs(free_yoke_fmus[3], SCENARIO, {**TRUE, "rtol": 1e-10}, outputs=list(NOISE))
    for s, sigma in NOISE.items():
        error = float(np.max(np.abs(mujoco_record[s] - fmu[s])))
        assert error < 0.05 * sigma, f"{s}: MuJoCo's extrapolated record is {error:.3g} off the FMU (sigma {sigma:.3g})"


@pytest.fixture(scope="module")
def fitted(record_csv, free_yoke_fmus, tmp_path_factory):
    """The fit from the defaults of the four parameters and the start value X, which none of the
    signals depends on (nothing does: the hull centre's position is cyclic)."""
    out = tmp_path_factory.mktemp("identify-out")
    result = identify.identify(free_yoke_fmus[3], record_csv, list(TRUE) + ["X"], sets={"servo": True}, out=out)
    return result, out


@pytest.mark.slow
def test_the_fit_from_the_defaults_recovers_the_robot(fitted):
    result, _ = fitted
    got = dict(zip(result.names, zip(result.estimate, result.std)))
    for name, true in TRUE.items():
        estimate, std = got[name]
        assert name not in result.reasons, f"{name}: {result.reasons[name]}"
        assert abs(estimate - true) < 3 * std, f"{name} = {estimate:.6g} +- {std:.3g}, true {true}"
        assert std / abs(estimate) < 0.02, f"{name}: relative standard error {std / abs(estimate):.3g}"
    # the weights estimated from the data are the sensors' noise; the residuals are that noise
    for s, sigma in NOISE.items():
        assert result.sigma[s][1] == "estimated"
        assert abs(result.sigma[s][0] / sigma - 1) < 0.1, f"{s}: sigma {result.sigma[s][0]:.3g}, noise {sigma:.3g}"
        assert abs(result.residual_rms[s] / sigma - 1) < 0.1
    assert result.initial_run.shape == result.fitted_run.shape == result.measured.shape


@pytest.mark.slow
def test_a_value_the_signals_cannot_see_is_reported_not_identifiable(fitted):
    result, _ = fitted
    assert "X" in result.reasons and "singular value" in result.reasons["X"]
    assert set(result.reasons) == {"X"}


@pytest.mark.slow
def test_the_fit_writes_its_files(fitted):
    from rrd_reading import Recording
    result, out = fitted
    d = json.loads((out / "fit.json").read_text())
    assert set(d["parameters"]) == set(TRUE) | {"X"}
    for name, p in d["parameters"].items():
        assert {"estimate", "std", "initial"} <= set(p)
    assert d["not_identifiable"] == ["X"] and "X" in d["not_identifiable_reasons"]
    assert d["iterations"] == result.iterations > 0
    assert set(d["residual_rms"]) == set(NOISE)
    assert d["correlation"]["m_H"]["m_H"] == pytest.approx(1.0)
    assert d["correlation"]["X"]["m_H"] is None      # no correlation in a singular direction
    text = (out / "report.md").read_text()
    assert "| m_H |" in text and "**no**" in text
    assert "<table>" in (out / "report.html").read_text()
    for png in ("trajectories.png", "correlation.png"):
        assert (out / png).stat().st_size > 10_000
    rec = Recording(str(out / "identify.rrd"))
    for s in NOISE:
        assert {f"/signals/{s}/measured", f"/signals/{s}/fitted", f"/residuals/{s}/residual"} <= rec.entities()
    times, values = rec.column("/signals/theta/fitted", "Scalars:scalars", timeline="time")
    assert len(times) == len(result.time) and times[-1] == round(RECORD_S * 1e9)


# --- smaller pieces ------------------------------------------------------------------------------

def test_the_noise_estimate_of_a_sampled_wobble():
    """A 1.5 Hz wobble of 25 deg at 100 Hz with 0.2 deg of noise and a step in it: the 4th
    differences' robust spread gives the noise within 5 %."""
    rng = np.random.default_rng(SEED)
    t = np.arange(0, 30, 0.01)
    sigma = math.radians(0.2)
    x = math.radians(25) * np.sin(2 * math.pi * 1.5 * t) + (t > 5) * 0.3 + rng.normal(0, sigma, len(t))
    assert data.noise(x) == pytest.approx(sigma, rel=0.05)


def test_statistics_name_what_the_data_cannot_separate():
    """Two columns that are one (a tiny singular value), two nearly alike (|r| > 0.99) and a
    weak one (relative standard error > 50 %)."""
    rng = np.random.default_rng(SEED)
    a, b, c, d = rng.normal(size=(4, 200))
    u = [fitting.Unknown(n, "parameter", "1", 1.0) for n in ("a", "b", "c", "d")]
    x = np.ones(4)
    J = np.column_stack([a, a, b, c])
    _, _, _, reasons = fitting.statistics(J, 1.0, x, u)
    assert set(reasons) == {"a", "b"} and "singular value" in reasons["a"]
    J = np.column_stack([a, a + 1e-2 * b, c, 1e-3 * d])
    std, corr, _, reasons = fitting.statistics(J, 1.0, x, u)
    assert "correlation" in reasons["a"] and "correlation" in reasons["b"]
    assert "relative standard error" in reasons["d"] and "c" not in reasons


def test_model_exchange_runs_the_record_as_co_simulation_does(fmus):
    """The two interfaces on 6 s of the paper's manoeuvre: the same outputs to 1e-5."""
    scenario = dataclasses.replace(scenarios.TURNING, t_end=6.0)
    time = np.arange(601) * 0.01
    inputs = np.column_stack([inputs_of(time, scenario).get(n, np.zeros(len(time))) for n in scenarios.INPUT_NAMES])
    base = scenario.with_parameters({}, model="paper")
    runs = {}
    for interface in simulation.INTERFACES:
        with simulation.Simulator(fmus[3], time, inputs, ["theta", "phi", "psi_dot"], base, interface) as sim:
            runs[interface] = sim.run({"m_P": 1.1})
            assert np.array_equal(sim.run({"m_P": 1.1}), runs[interface])     # the reset instance repeats itself
    assert np.max(np.abs(runs["cs"] - runs["me"])) < 1e-5


# --- the command and its bad input ---------------------------------------------------------------

@pytest.fixture(scope="module")
def paper_csv(fmus, tmp_path_factory):
    """8 s of the paper's robot with m_P 1.15 kg, heading and tilt with noise."""
    scenario = dataclasses.replace(scenarios.TURNING, t_end=8.0)
    run = fmu_engine.simulate_cs(fmus[3], scenario, {"m_P": 1.15}, outputs=["theta", "phi"])
    rng = np.random.default_rng(SEED)
    path = tmp_path_factory.mktemp("paper") / "paper.csv"
    Trajectory(run.time, {"theta": run["theta"] + rng.normal(0, NOISE["theta"], len(run.time)),
                          "phi": run["phi"] + rng.normal(0, NOISE["phi"], len(run.time)),
                          **inputs_of(run.time, scenario)}).write_csv(path)
    return path


def test_the_command_fits_and_prints(paper_csv, fmus, tmp_path, capsys):
    out = tmp_path / "out"
    status = cli.main(["identify", "--model", "paper", "--data", str(paper_csv), "--fit", "m_P", "--set",
                       "servo=true", "--sigma", f"theta={NOISE['theta']}", "--fmu", str(fmus[3]), "--out", str(out)])
    assert status == 0
    printed = capsys.readouterr().out
    assert "m_P = 1.15" in printed
    d = json.loads((out / "fit.json").read_text())
    p = d["parameters"]["m_P"]
    assert abs(p["estimate"] - 1.15) < 3 * p["std"] and p["initial"] == 1.0
    assert d["sigma"]["theta"] == {"value": NOISE["theta"], "source": "given"}
    assert d["sigma"]["phi"]["source"] == "estimated"


def _csv(path, header, rows):
    path.write_text("\n".join([",".join(header)] + [",".join(map(str, r)) for r in rows]) + "\n")
    return path


BAD_DATA = [
    (["time", "theta", "wobble"], [[0, 0, 0], [0.01, 0, 0]], "'wobble' is neither"),
    (["time", "theta"], [[0, 0], [0.02, 0], [0.01, 0]], "time increasing"),
    (["time", "theta"], [[0, 0], [0.01, 0], [0.01, 0]], "time increasing"),
    (["time", "theta"], [[0, 0], [0.01, "nan"]], "finite values; line 3, column theta"),
    (["time", "theta"], [[0, 0], [0.01, "inf"]], "finite values"),
    (["time", "theta"], [[0, 0], [0.01, "x"]], "numbers; line 3"),
    (["theta", "time"], [[0, 0]], "`time` as the first column"),
    (["time", "psi_dot_ref"], [[0, 1]], "at least one measured output"),
    (["time", "theta"], [[0, 0]], "more measured values than fitted unknowns"),
]


@pytest.mark.parametrize("header, rows, message", BAD_DATA, ids=[m for *_, m in BAD_DATA])
def test_bad_data_is_refused_naming_the_problem(header, rows, message, tmp_path):
    path = _csv(tmp_path / "bad.csv", header, rows)
    with pytest.raises(InvalidValue) as e:
        identify.prepare("paper", path, ["m_P"])
    assert e.value.name == "data" and message in e.value.expected, e.value.expected


BAD_VALUES = [
    ({"fit": ["m_Q"]}, "fit", "a parameter or start value of the model paper"),
    ({"fit": ["k_alpha"]}, "fit", "a parameter or start value of the model paper"),   # the free yoke's
    ({"fit": ["rtol"]}, "fit", "the solver's tolerance"),
    ({"fit": ["servo"]}, "fit", "Boolean"),
    ({"fit": []}, "fit", "one or more of"),
    ({"sets": {"m_H": -0.1}}, "set", "m_H >= 1e-06 kg"),
    ({"sets": {"rtol": 2.0}}, "set", "rtol in [1e-12, 0.1]"),
    ({"sets": {"m_H": math.nan}}, "set", "m_H >= 1e-06 kg"),
    ({"sets": {"wheels": 2.0}}, "set", "a parameter, state or input"),
    ({"sets": {"beta_ref": 0.1}}, "set", "has a column beta_ref"),
    ({"signals": ["alpha"]}, "signals", "a measured column"),
    ({"sigma": {"theta": 0.0}}, "sigma", "> 0"),
    ({"sigma": {"phi": 0.01}}, "sigma", "a signal of the fit"),
]


@pytest.mark.parametrize("options, name, message", BAD_VALUES, ids=[f"{n}-{m}" for _, n, m in BAD_VALUES])
def test_bad_values_are_refused_naming_them(options, name, message, tmp_path):
    noise = np.random.default_rng(SEED).normal(0, 1e-3, 10)
    path = _csv(tmp_path / "good.csv", ["time", "theta", "beta_ref"], [[0.01 * k, noise[k], 0] for k in range(10)])
    options = {"fit": ["m_P"], **options}
    with pytest.raises(InvalidValue) as e:
        identify.prepare("paper", path, options.pop("fit"), **options)
    assert e.value.name == name and message in e.value.expected, e.value.expected


def test_a_constant_signal_without_noise_needs_its_sigma(tmp_path):
    path = _csv(tmp_path / "still.csv", ["time", "theta"], [[0.01 * k, 0] for k in range(10)])
    with pytest.raises(InvalidValue, match="constant and show no noise"):
        identify.prepare("paper", path, ["m_P"])
    assert identify.prepare("paper", path, ["m_P"], sigma={"theta": 0.01}).sigma == {"theta": 0.01}


def test_bad_input_fails_before_any_build_with_status_2(tmp_path, capsys, monkeypatch):
    from spherical_robot.fmu import build
    monkeypatch.setattr(build, "build", lambda *a, **k: pytest.fail("built FMUs for a bad input"))
    path = _csv(tmp_path / "bad.csv", ["time", "theta", "wobble"], [[0, 0, 0], [0.01, 0, 0]])
    for argv, message in ((["--data", str(path), "--fit", "m_P"], "--data"),
                          (["--data", str(path), "--fit", "m_P", "--set", "m_H"], "--set m_H: expected NAME=VALUE"),
                          (["--data", str(path), "--fit", "m_P", "--sigma", "theta=x"], "--sigma theta=x: expected a number"),
                          (["--data", str(path), "--fit", "m_P", "--set", "m_H=-1"], "--set m_H=-1: expected m_H >= 1e-06 kg")):
        assert cli.main(["identify", "--model", "paper", *argv, "--out", str(tmp_path / "out")]) == 2
        assert message in capsys.readouterr().err


# --- crosscheck --explain ------------------------------------------------------------------------

def test_explain_finds_the_parameter_the_reference_was_made_with(fmus):
    """A reference made by the FMU itself with m_P = 1.1 kg (MuJoCo's role): --explain m_P finds
    it and brings the discrepancies within the tolerances; k_beta cannot."""
    from spherical_robot.analysis.identify import explain
    from spherical_robot.crosscheck import metrics
    scenario = scenarios.STRAIGHT
    reference = fmu_engine.simulate_cs(fmus[3], scenario, {"m_P": 1.1})
    tolerances = metrics.MODEL_TOLERANCES["paper"]
    e = explain.explain(fmus[3], "paper", scenario, {}, reference, ["m_P"], tolerances)
    assert e.fit.estimate[0] == pytest.approx(1.1, rel=1e-6) and e.explained
    assert e.before["X"] > tolerances["X"] >= e.after["X"]
    e = explain.explain(fmus[3], "paper", scenario, {}, reference, ["k_psi_dot"], tolerances)
    assert not e.explained     # the servo is off in this scenario: its gain changes nothing
    assert "k_psi_dot" in e.fit.reasons


def test_crosscheck_refuses_a_bad_explain_before_any_build(tmp_path, capsys, monkeypatch):
    from spherical_robot.fmu import build
    monkeypatch.setattr(build, "build", lambda *a, **k: pytest.fail("built FMUs for a bad input"))
    assert cli.main(["crosscheck", "--explain", "m_Q", "--out", str(tmp_path)]) == 2
    assert "--explain m_Q: expected a parameter or start value" in capsys.readouterr().err


@pytest.mark.slow
def test_crosscheck_explains_a_wrong_mujoco_parameter(fmus, tmp_path, capsys):
    """`crosscheck --mujoco-set m_P=1.1 --explain m_P` on the straight run: the check fails, the
    explanation finds MuJoCo's m_P."""
    out = tmp_path / "xc"
    status = cli.main(["crosscheck", "--scenario", "straight", "--fmu", str(fmus[3]), "--mujoco-set", "m_P=1.1",
                       "--explain", "m_P", "--out", str(out)])
    assert status == 1
    assert "every judged discrepancy within its tolerance" in capsys.readouterr().out
    d = json.loads((out / "explain" / "fit.json").read_text())
    assert d["parameters"]["m_P"]["estimate"] == pytest.approx(1.1, rel=1e-4) and d["explained"] is True


def test_a_fit_that_cannot_explain_the_data_exits_1_and_says_why(paper_csv, fmus, tmp_path, capsys):
    """The record holds the servo's references, but the fit runs with the servo off (the FMU's
    default): the columns cannot act, the command warns so before it fits, and the residuals stay
    far above the noise: exit status 1."""
    status = cli.main(["identify", "--model", "paper", "--data", str(paper_csv), "--fit", "m_P",
                       "--sigma", f"theta={NOISE['theta']}", "--fmu", str(fmus[3]), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert "the record's psi_dot_ref, beta_ref columns cannot act: the servo is off" in err
    assert "the fit has not explained the data" in err and "exit status 1" in err
    assert status == 1
