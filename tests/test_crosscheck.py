"""The MuJoCo cross-check: each model's FMU against its MJCF (the paper's against the
equivalent model, the free-yoke FMU against the free-yoke model), MuJoCo extrapolated from
its ladder of steps: the default robot passes every scenario at 0.1 deg and 1 cm, a
pendulum 1 % heavier on one side fails, a reference that does not converge is
inconclusive, the outputs hold the reference's error and the domain, and each model's
contact study picks the step the ladder starts from. The ladder's arithmetic and the
verdict logic on synthetic inputs: tests/test_ladder.py."""
import dataclasses
import json
import math

import pytest

from spherical_robot import cli, crosscheck
from spherical_robot.model import scenarios
from spherical_robot.codegen import variables
from spherical_robot.cli.crosscheck import EXIT_STATUS
from spherical_robot.crosscheck import contact_study, ladder, metrics, verdict
from spherical_robot.engines import mujoco as mujoco_engine
from spherical_robot.engines.mujoco import ContactSettings

MODELS = list(variables.MODELS)      # every model's key, each against its own MJCF


@pytest.fixture(scope="session")
def fmu3_of(all_fmus):
    """Each robot model's FMI 3.0 FMU, by the model's key (the controller has no MuJoCo twin)."""
    return {key: all_fmus[key][3] for key in MODELS}


@pytest.fixture(scope="module", params=MODELS)
def straight(request, fmu3_of, tmp_path_factory):
    """A short scenario's cross-check, for what it writes (fast: 5 s, three MuJoCo steps)."""
    out = tmp_path_factory.mktemp(f"straight_{request.param}")
    return request.param, out, crosscheck.crosscheck(fmu3_of[request.param], scenarios.STRAIGHT, out,
                                                     progress=False)


# Every scenario of every model is cross-checked once per session, by the validation report
# (conftest.validation_report: crosscheck.check(), what crosscheck() runs and writes, into a
# folder per run); the tests here read its runs. Under pytest-xdist they stay on the report's
# worker (test_report.py's whole-report test is in the group too).
REPORT = pytest.mark.xdist_group("validation-report")


def report_run(validation_report, model, scenario):
    """The folder of one run of the validation report and its metrics (crosscheck()'s result,
    as metrics.json holds it)."""
    _, folder = validation_report
    out = folder / variables.name_of(model) / scenario
    return out, json.loads((out / "metrics.json").read_text())


@pytest.fixture(params=MODELS)
def turning(request, validation_report):
    """Each model's turning run of the validation report: (model, folder, metrics)."""
    return request.param, *report_run(validation_report, request.param, scenarios.TURNING.name)


@pytest.mark.slow
@REPORT
def test_each_model_passes_turning_at_the_tolerances(turning):
    """The default robot, 0.1 deg and 1 cm, against MuJoCo extrapolated from its ladder
    (docs/crosscheck.md: 0.075 deg of wobble for the paper's model, the contact's part, and
    0.0016 deg of heading for the free-yoke model)."""
    model, out, result = turning
    assert result["model"] == model
    assert result["verdict"] == verdict.PASS and result["passed"] is True, (result["max_abs_error"],
                                                                            result["verdict_reasons"])
    for s in ("phi", "theta", "X", "Z") + (("alpha",) if model == "free_yoke" else ()):
        tol = math.radians(0.1) if s in ("phi", "theta", "alpha") else 0.01
        assert result["tolerances"][s] == pytest.approx(tol)
        assert result["max_abs_error"][s] <= tol
        assert result["reference"]["error_estimate"][s] <= ladder.REFERENCE_FRACTION * tol
    steps = result["reference"]["timesteps"]
    h = mujoco_engine.CROSSCHECK_CONTACT[model].timestep
    assert steps[:3] == [h, h / 2, h / 4]
    for s, p in result["reference"]["observed_order"].items():
        # first order where the step error is above round-off (the free-yoke model: 1.00-1.02)
        assert p is None or 0.8 < p < 1.7, (s, p)
    if model == "free_yoke":
        assert result["domain"]["lift_off"] == [] and steps == [h, h / 2, h / 4]
    else:
        # the paper's model needs the floor to pull when the pendulum steps back at 20 s:
        # MuJoCo's ball leaves it for about 1 ms (a pass: the discrepancy is within the tolerance)
        assert result["domain"]["lift_off"] == [[pytest.approx(20.0), pytest.approx(20.01)]]


def test_outputs_are_written(straight):
    model, out, _ = straight
    written = json.loads((out / "metrics.json").read_text())
    for key in ("max_abs_error", "rms_error", "max_slip_speed", "passed", "model", "mujoco_model",
                "reference", "verdict", "domain", "error_budget", "tolerances"):
        assert key in written
    assert set(written["max_abs_error"]) == set(metrics.MODEL_SIGNALS[model])
    assert ("alpha" in written["max_abs_error"]) == (model == "free_yoke")
    assert written["mujoco_model"] == mujoco_engine.MODEL_FILES[model].name
    assert written["contact"] == json.loads(json.dumps(dataclasses.asdict(mujoco_engine.CROSSCHECK_CONTACT[model])))
    for name in ("report.md", "eight_panels.png", "discrepancy.png", "convergence.png", "crosscheck.rrd"):
        assert (out / name).stat().st_size > 1000, name
    report = (out / "report.md").read_text()
    assert "Verdict: PASS" in report and "| phi |" in report and "## Error budget" in report
    assert ("| alpha |" in report) == (model == "free_yoke")


def test_metrics_hold_the_reference_and_the_domain(straight):
    """reference: the method, the steps, each judged signal's observed order and error
    estimate (SI); domain: the FMU's normal_force and friction_ratio outputs (straight rolling
    on a torque: the floor carries the weight, 19.62 N, friction ratio at most 0.0057 paper,
    0.0068 free yoke, at t = 0)."""
    model, out, result = straight
    written = json.loads((out / "metrics.json").read_text())
    ref = written["reference"]
    h = mujoco_engine.CROSSCHECK_CONTACT[model].timestep
    assert ref["timesteps"] == [h, h / 2, h / 4] and "Richardson" in ref["method"]
    judged = set(metrics.MODEL_TOLERANCES[model])
    assert set(ref["observed_order"]) == set(ref["error_estimate"]) == judged
    # straight rolling: X's step error is first order (0.07 mm at h), the extrapolation
    # leaves less than 1e-7 m of it
    assert ref["observed_order"]["X"] == pytest.approx(1.0, abs=0.05)
    assert ref["error_estimate"]["X"] < 1e-7
    assert written["error_budget"]["signals"]["X"]["mujoco_step_error_at_h"] > 100 * ref["error_estimate"]["X"]
    assert written["verdict"] == verdict.PASS and written["passed"] is True
    assert written["verdict_reasons"] == []
    dom = written["domain"]
    assert dom["source"] == dom["friction_ratio_source"] == "fmu"
    assert dom["lift_off"] == [] and dom["normal_force_min"] > 19.0
    assert 0 < dom["friction_ratio_max"] < 0.01
    assert written["max_slip_speed"] == written["error_budget"]["contact"]["max_slip_speed"][-1]


@pytest.mark.slow
@REPORT
@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("name", [name for name in scenarios.SCENARIOS if name != scenarios.TURNING.name])
def test_each_scenario_passes(validation_report, model, name):
    out, result = report_run(validation_report, model, name)
    assert result["scenario"] == name and result["model"] == model
    assert result["verdict"] == verdict.PASS, (result["max_abs_error"], result["verdict_reasons"])
    assert (out / "report.md").exists()


@pytest.mark.slow
def test_the_yoke_pitch_spring_and_damper_act_in_mujoco_too(fmu3_of, tmp_path):
    """k_alpha and d_alpha on both sides: the check passes; on the MuJoCo side only it fails."""
    spring = {"k_alpha": 2.0, "d_alpha": 0.05}
    for params, overrides, expected in ((spring, {}, verdict.PASS), ({}, spring, verdict.FAIL)):
        result = crosscheck.crosscheck(fmu3_of["free_yoke"], scenarios.TURNING, tmp_path, params,
                                       progress=False, mujoco_overrides=overrides)
        assert result["verdict"] == expected, (params, overrides, result["max_abs_error"])
        if expected == verdict.FAIL:
            assert result["max_abs_error"]["alpha"] > 10 * math.radians(0.5)


@pytest.mark.slow
@pytest.mark.parametrize("model", [key.replace("_", "-") for key in MODELS])
def test_a_pendulum_one_percent_heavier_in_mujoco_fails_the_check(fmu3_of, tmp_path, model):
    """MuJoCo's robot 1 % off the FMU's: a failure, on an accurate reference, before any lift-off."""
    code = cli.main(["crosscheck", "--model", model, "--scenario", "turning",
                     "--fmu", str(fmu3_of[model.replace("-", "_")]), "--out", str(tmp_path),
                     "--mujoco-set", "m_P=1.01"])
    written = json.loads((tmp_path / "metrics.json").read_text())
    assert code == EXIT_STATUS["fail"] == 1, written["verdict_reasons"]
    assert written["verdict"] == verdict.FAIL and written["passed"] is False
    assert written["mujoco_overrides"] == {"m_P": 1.01}
    failing = [s for s, ok in written["checks"].items() if not ok]
    assert failing and all(written["reference"]["trusted"][s] for s in failing)
    assert "**Verdict: FAIL**" in (tmp_path / "report.md").read_text()


# Two broken references, measured (docs/crosscheck.md): MuJoCo's default contact (pyramidal
# cone, friction 1, solref 0.02, implicitfast), whose ladder does not converge (heading
# 180, 58, 78, 52, 45 deg off from 1 ms to 1/16 ms), and the cross-check's contact made soft
# (solref 0.02), whose ladder converges at first order to a robot that slides 1.4 cm over
# the run and turns 42.6 deg less: an error that does not shrink with the step.
# The default contact's ball also leaves the floor at every level (it bounces at the servo's
# kicks), so its ladder stops at h/8 (LIFT_OFF_FINEST_DIVISOR), still inconclusive.
BROKEN = {"does not converge": (ContactSettings.mujoco_default(timestep=1e-3), ladder.LIFT_OFF_FINEST_DIVISOR),
          "slides": (dataclasses.replace(mujoco_engine.CROSSCHECK_CONTACT["paper"], solref=(0.02, 1.0)), 4)}


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(BROKEN))
def test_a_broken_reference_is_inconclusive(fmu3_of, tmp_path, case):
    """Not a pass, not a fail: inconclusive, exit status 3. A ladder that does not converge
    refines to its finest step (h/8 where the ball leaves the floor at every level); one that
    converges to a sliding robot stops at h/4 (a finer step does not remove a slip that does
    not shrink with it)."""
    contact, finest = BROKEN[case]
    result = crosscheck.crosscheck(fmu3_of["paper"], scenarios.TURNING, tmp_path, contact=contact, progress=False)
    assert result["verdict"] == verdict.INCONCLUSIVE and result["passed"] is False, result["verdict_reasons"]
    assert result["reference"]["timesteps"][-1] == contact.timestep / finest
    assert not any(result["reference"]["trusted"].values())
    assert result["reference"]["compliance_slip"] > ladder.REFERENCE_FRACTION * 0.01
    if case == "does not converge":
        assert any("remaining error" in r for r in result["verdict_reasons"])
        assert any(d["by"] == "mujoco" for d in result["domain"]["lift_off_detail"])
    assert EXIT_STATUS[result["verdict"]] == 3


@pytest.mark.slow
def test_the_ladder_in_processes_is_the_serial_ladder():
    """workers > 1 runs the first levels in spawned processes: the same runs, to the bit."""
    contact = mujoco_engine.CROSSCHECK_CONTACT["paper"]
    serial = ladder.run(scenarios.FREE, {}, "paper", contact, 0.01)
    parallel = ladder.run(scenarios.FREE, {}, "paper", contact, 0.01, workers=3)
    assert parallel.steps == serial.steps
    for a, b in zip(serial.levels, parallel.levels):
        assert set(a.signals) == set(b.signals)
        for name in a.signals:
            assert (a[name] == b[name]).all(), name


def test_a_number_of_workers_below_one_is_refused(tmp_path):
    for command in ("crosscheck", "report"):
        with pytest.raises(SystemExit) as e:
            cli.main([command, "--workers", "0", "--out", str(tmp_path)])
        assert e.value.code == 2


def test_the_fmu_must_hold_the_model(fmu3_of, tmp_path):
    with pytest.raises(SystemExit, match="holds the model paper"):
        cli.main(["crosscheck", "--model", "free-yoke", "--fmu", str(fmu3_of["paper"]), "--out", str(tmp_path)])
    with pytest.raises(SystemExit, match="k_alpha: unknown"):
        cli.main(["crosscheck", "--fmu", str(fmu3_of["paper"]), "--out", str(tmp_path), "--set", "k_alpha=1"])


class Studies(dict):
    """{model: {label: row}}: each model's contact study, run when a test first asks for it.
    The tests of one model's study are one xdist group (STUDY[model]): under pytest-xdist the
    two models' studies run once each, on two workers."""

    def __init__(self, fmus):
        super().__init__()
        self.fmus = fmus

    def __missing__(self, model):
        self[model] = {r["label"]: r for r in contact_study.run(self.fmus[model])}
        return self[model]


STUDY = {model: pytest.mark.xdist_group(f"contact-study-{model}") for model in MODELS}


@pytest.fixture(scope="module")
def studies(fmu3_of):
    return Studies(fmu3_of)


def _err(study, labels, signal):
    return [study[label]["max_abs_error"][signal] for label in labels]


STIFFNESS = ["MuJoCo default contact, dt 0.2 ms", "elliptic, mu 100, solref 0.02, dt 0.2 ms",
             "discrete, solref 2e-3, dt 0.2 ms", "discrete, solref 1e-6, dt 0.2 ms"]


@pytest.mark.slow
@STUDY["paper"]
def test_contact_study_converges_towards_the_fmu(studies):
    study = studies["paper"]
    steps = ["discrete, solref 1e-6, dt 1 ms", "discrete, solref 1e-6, dt 0.5 ms",
             "discrete, solref 1e-6, dt 0.2 ms", "discrete, solref 1e-6, dt 0.1 ms",
             "discrete, solref 1e-6, dt 0.05 ms"]
    for signal in ("phi", "theta", "X", "Z"):
        e = _err(study, STIFFNESS, signal)
        assert all(a > b for a, b in zip(e, e[1:])), (signal, e)
    for signal in ("phi", "X", "Z"):
        e = _err(study, steps, signal)
        assert all(a > b for a, b in zip(e, e[1:])), (signal, e)
    # theta levels off near 0.06 deg below 0.5 ms: the ball leaves the floor for
    # about 1 ms at t = 20 s (README), which no step size removes
    assert max(_err(study, steps[2:], "theta")) < 0.1 * math.pi / 180
    assert not study["MuJoCo default contact, dt 2 ms"]["passed"]


@pytest.mark.slow
@STUDY["free_yoke"]
def test_free_yoke_contact_study_converges_at_first_order(studies):
    """Stiffer contact shrinks every discrepancy; at the stiffest contact every
    discrepancy is proportional to the step (the free body hardly slips: what is left
    is the integrator's first-order error), within 10 % from 2 ms to 0.05 ms."""
    study = studies["free_yoke"]
    for signal in ("phi", "theta", "alpha", "X", "Z"):
        e = _err(study, STIFFNESS, signal)
        assert all(a > b for a, b in zip(e, e[1:])), (signal, e)
        rows = [r for r in study.values() if r["label"].startswith("discrete, solref 1e-6")]
        per_step = [r["max_abs_error"][signal] / r["contact"]["timestep"] for r in rows]
        assert max(per_step) < 1.1 * min(per_step), (signal, per_step)
    assert not study["MuJoCo default contact, dt 2 ms"]["passed"]
    assert not study["discrete, solref 1e-6, dt 1 ms"]["passed"]     # the paper's model's setting


@pytest.mark.slow
@pytest.mark.parametrize("model", [pytest.param(m, marks=STUDY[m]) for m in MODELS])
def test_crosscheck_runs_at_the_coarsest_setting_that_meets_the_bar(studies, model):
    study = studies[model]
    coarsest = contact_study.coarsest_passing(list(study.values()))
    assert coarsest == contact_study.crosscheck_case(model)
    assert study[coarsest]["contact"] == dataclasses.asdict(mujoco_engine.CROSSCHECK_CONTACT[model])


def test_the_recording_agrees_with_the_summary_and_metrics(straight):
    """The slip maximum in the recording (per-interval maximum over every MuJoCo step),
    the summary and metrics.json are one number; the figures are images in the
    recording and its summary links to no file; the MuJoCo robot is drawn beside the FMU's."""
    import re
    import numpy as np
    from rrd_reading import Recording
    from spherical_robot.crosscheck import SEPARATION_RADII
    model, out, _ = straight
    written = json.loads((out / "metrics.json").read_text())
    rec = Recording(out / "crosscheck.rrd")
    _, interval_max = rec.column("/mujoco/slip_speed/interval_max", "Scalars:scalars")
    assert float(np.max(interval_max)) == written["max_slip_speed"]
    _, samples = rec.column("/mujoco/slip_speed/sample", "Scalars:scalars")
    assert np.all(interval_max >= samples)
    text = rec.static["/summary"]["TextDocument:text"][0]
    assert f"max {written['max_slip_speed']:.3e} m/s" in text
    assert f"max {written['max_slip_speed']:.3e} m/s" in (out / "report.md").read_text()
    assert not re.search(r"!\[[^\]]*\]\((?![a-z]+:)", text)           # no relative image link
    assert "![eight_panels](eight_panels.png)" in (out / "report.md").read_text()
    for name in ("eight_panels", "discrepancy", "convergence"):
        assert rec.static[f"/figures/{name}"]["EncodedImage:media_type"] == ["image/png"]
    assert "## Error budget" in text
    R_s = written["parameters"]["R_s"]
    np.testing.assert_allclose(rec.static["/world/mujoco"]["Transform3D:translation"],
                               [[0, 0, SEPARATION_RADII * R_s]])
    np.testing.assert_allclose(rec.static["/world/fmu"]["Transform3D:translation"], [[0, 0, 0]])
    for s, tol in written["tolerances"].items():
        _, upper = rec.column(f"/discrepancy/{s}/tolerance_upper", "Scalars:scalars")
        assert upper[0] == pytest.approx(tol * (180 / math.pi if s in ("phi", "theta", "alpha") else 1))


def test_the_report_reads_well(straight):
    model, out, _ = straight
    report = (out / "report.md").read_text()
    assert "RODASP" in report and "RODAS " not in report
    assert "{'timestep'" not in report and "integrator discrete, step " in report
    step = mujoco_engine.CROSSCHECK_CONTACT[model].timestep * 1e3
    assert f"step {step:g} ms" in report
    assert f"steps {step:g} ms, {step / 2:g} ms, {step / 4:g} ms" in report


@pytest.mark.slow
@REPORT
def test_the_study_row_of_the_crosscheck_setting_is_the_crosscheck(turning, fmu3_of):
    """The contact study's row of the cross-check's setting runs exactly what the
    cross-check's first level runs: the same numbers, to the last bit."""
    model, _, result = turning
    label = contact_study.crosscheck_case(model)
    (row,) = contact_study.run(fmu3_of[model], settings={label: mujoco_engine.CROSSCHECK_CONTACT[model]})
    assert row["max_abs_error"] == {s: d[0] for s, d in result["reference"]["discrepancy_per_level"].items()}
    assert row["max_slip_speed"] == result["error_budget"]["contact"]["max_slip_speed"][0]


@pytest.mark.parametrize("model", MODELS)
def test_the_study_rows_are_in_order_of_step(model):
    """The stiffness ladder at 0.2 ms, then the stiffest contact from the largest step to the smallest."""
    rows = list(contact_study.cases(model).items())
    stiffest = [c.timestep for label, c in rows if label.startswith("discrete, solref 1e-6")]
    assert stiffest == sorted(stiffest, reverse=True) and 2e-4 in stiffest
    assert [label for label, _ in rows[:4]] == ["MuJoCo default contact, dt 2 ms", *STIFFNESS[:3]]
