"""The MuJoCo cross-check: each model's FMU against its MJCF (the paper's against the
equivalent model, the free-yoke FMU against the free-yoke model) meets the turning bar,
every scenario runs and writes its report, a wrong parameter on one side fails, and
each model's contact study picks the setting the cross-check runs."""
import dataclasses
import json
import math

import pytest

from spherical_robot import cli, crosscheck
from spherical_robot.model import scenarios
from spherical_robot.codegen import variables
from spherical_robot.crosscheck import contact_study, metrics
from spherical_robot.crosscheck.run import run_engines
from spherical_robot.engines import mujoco as mujoco_engine

MODELS = list(variables.MODELS)      # every model's key, each against its own MJCF


@pytest.fixture(scope="session")
def fmu3_of(all_fmus):
    """Each robot model's FMI 3.0 FMU, by the model's key (the controller has no MuJoCo twin)."""
    return {key: all_fmus[key][3] for key in MODELS}


@pytest.fixture(scope="module", params=MODELS)
def turning(request, fmu3_of, tmp_path_factory):
    out = tmp_path_factory.mktemp(f"turning_{request.param}")
    return request.param, out, crosscheck.crosscheck(fmu3_of[request.param], scenarios.TURNING, out,
                                                     progress=False)


def test_each_model_meets_the_turning_bar(turning):
    model, out, result = turning
    assert result["model"] == model
    assert result["passed"] is True, result["max_abs_error"]
    assert result["max_abs_error"]["phi"] <= math.radians(1.0)
    assert result["max_abs_error"]["theta"] <= math.radians(0.3)
    assert result["max_abs_error"]["X"] <= 0.02 and result["max_abs_error"]["Z"] <= 0.02
    if model == "free_yoke":
        assert result["tolerances"]["alpha"] == pytest.approx(math.radians(0.5))
        assert result["max_abs_error"]["alpha"] <= math.radians(0.5)


def test_outputs_are_written(turning):
    model, out, _ = turning
    written = json.loads((out / "metrics.json").read_text())
    for key in ("max_abs_error", "rms_error", "max_slip_speed", "passed", "model", "mujoco_model"):
        assert key in written
    assert set(written["max_abs_error"]) == set(metrics.MODEL_SIGNALS[model])
    assert ("alpha" in written["max_abs_error"]) == (model == "free_yoke")
    assert written["mujoco_model"] == mujoco_engine.MODEL_FILES[model].name
    assert written["contact"] == json.loads(json.dumps(dataclasses.asdict(mujoco_engine.CROSSCHECK_CONTACT[model])))
    for name in ("report.md", "eight_panels.png", "discrepancy.png", "crosscheck.rrd"):
        assert (out / name).stat().st_size > 1000, name
    report = (out / "report.md").read_text()
    assert "Verdict: PASS" in report and "| phi |" in report
    assert ("| alpha |" in report) == (model == "free_yoke")


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("name", ["straight", "free", "rocking"])
def test_each_scenario_runs(fmu3_of, tmp_path, model, name):
    result = crosscheck.crosscheck(fmu3_of[model], scenarios.SCENARIOS[name], tmp_path, progress=False)
    assert result["passed"] is True, result["max_abs_error"]
    assert (tmp_path / "report.md").exists()


def test_the_yoke_pitch_spring_and_damper_act_in_mujoco_too(fmu3_of):
    """k_alpha and d_alpha on both sides: the check passes; on the MuJoCo side only it fails."""
    spring = {"k_alpha": 2.0, "d_alpha": 0.05}
    for params, overrides, passes in ((spring, {}, True), ({}, spring, False)):
        fmu, mj, _ = run_engines(fmu3_of["free_yoke"], scenarios.TURNING, params, progress=False,
                                 mujoco_overrides=overrides)
        m = metrics.measure(fmu, mj, "free_yoke")
        assert m["passed"] is passes, (params, overrides, m["max_abs_error"])
        if not passes:
            assert m["max_abs_error"]["alpha"] > 10 * math.radians(0.5)


@pytest.mark.parametrize("model", [key.replace("_", "-") for key in MODELS])
def test_a_wrong_parameter_on_one_side_fails_the_check(fmu3_of, tmp_path, model):
    code = cli.main(["crosscheck", "--model", model, "--scenario", "turning",
                     "--fmu", str(fmu3_of[model.replace("-", "_")]), "--out", str(tmp_path),
                     "--mujoco-set", "m_P=1.1"])
    assert code == 1
    written = json.loads((tmp_path / "metrics.json").read_text())
    assert written["passed"] is False
    assert written["mujoco_overrides"] == {"m_P": 1.1}


def test_the_fmu_must_hold_the_model(fmu3_of, tmp_path):
    with pytest.raises(SystemExit, match="holds the model paper"):
        cli.main(["crosscheck", "--model", "free-yoke", "--fmu", str(fmu3_of["paper"]), "--out", str(tmp_path)])
    with pytest.raises(SystemExit, match="k_alpha: unknown"):
        cli.main(["crosscheck", "--fmu", str(fmu3_of["paper"]), "--out", str(tmp_path), "--set", "k_alpha=1"])


@pytest.fixture(scope="module")
def studies(fmu3_of):
    return {model: {r["label"]: r for r in contact_study.run(fmu)} for model, fmu in fmu3_of.items()}


def _err(study, labels, signal):
    return [study[label]["max_abs_error"][signal] for label in labels]


STIFFNESS = ["MuJoCo default contact, dt 0.2 ms", "elliptic, mu 100, solref 0.02, dt 0.2 ms",
             "discrete, solref 2e-3, dt 0.2 ms", "discrete, solref 1e-6, dt 0.2 ms"]


@pytest.mark.slow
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
@pytest.mark.parametrize("model", MODELS)
def test_crosscheck_runs_at_the_coarsest_setting_that_meets_the_bar(studies, model):
    study = studies[model]
    coarsest = contact_study.coarsest_passing(list(study.values()))
    assert coarsest == contact_study.crosscheck_case(model)
    assert study[coarsest]["contact"] == dataclasses.asdict(mujoco_engine.CROSSCHECK_CONTACT[model])


def test_the_recording_agrees_with_the_summary_and_metrics(turning):
    """The slip maximum in the recording (per-interval maximum over every MuJoCo step),
    the summary and metrics.json are one number; the figures are images in the
    recording and its summary links to no file; the MuJoCo robot is drawn beside the FMU's."""
    import re
    import numpy as np
    from rrd_reading import Recording
    from spherical_robot.crosscheck import SEPARATION_RADII
    model, out, _ = turning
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
    for name in ("eight_panels", "discrepancy"):
        assert rec.static[f"/figures/{name}"]["EncodedImage:media_type"] == ["image/png"]
    R_s = written["parameters"]["R_s"]
    np.testing.assert_allclose(rec.static["/world/mujoco"]["Transform3D:translation"],
                               [[0, 0, SEPARATION_RADII * R_s]])
    np.testing.assert_allclose(rec.static["/world/fmu"]["Transform3D:translation"], [[0, 0, 0]])
    for s, tol in written["tolerances"].items():
        _, upper = rec.column(f"/discrepancy/{s}/tolerance_upper", "Scalars:scalars")
        assert upper[0] == pytest.approx(tol * (180 / math.pi if s in ("phi", "theta", "alpha") else 1))


def test_the_report_reads_well(turning):
    model, out, _ = turning
    report = (out / "report.md").read_text()
    assert "RODASP" in report and "RODAS " not in report
    assert "{'timestep'" not in report and "integrator discrete, step " in report
    step = mujoco_engine.CROSSCHECK_CONTACT[model].timestep * 1e3
    assert f"step {step:g} ms" in report


def test_the_study_row_of_the_crosscheck_setting_is_the_crosscheck(turning, fmu3_of):
    """The contact study's row of the cross-check's setting runs exactly what the
    cross-check runs: the same numbers, to the last bit."""
    model, _, result = turning
    label = contact_study.crosscheck_case(model)
    (row,) = contact_study.run(fmu3_of[model], settings={label: mujoco_engine.CROSSCHECK_CONTACT[model]})
    assert row["max_abs_error"] == result["max_abs_error"]
    assert row["max_slip_speed"] == result["max_slip_speed"]


@pytest.mark.parametrize("model", MODELS)
def test_the_study_rows_are_in_order_of_step(model):
    """The stiffness ladder at 0.2 ms, then the stiffest contact from the largest step to the smallest."""
    rows = list(contact_study.cases(model).items())
    stiffest = [c.timestep for label, c in rows if label.startswith("discrete, solref 1e-6")]
    assert stiffest == sorted(stiffest, reverse=True) and 2e-4 in stiffest
    assert [label for label, _ in rows[:4]] == ["MuJoCo default contact, dt 2 ms", *STIFFNESS[:3]]
