"""The MuJoCo cross-check: the equivalent model meets the turning bar, every
scenario runs and writes its report, and a wrong parameter on one side fails."""
import json
import math

import pytest

from spherical_robot import cli, crosscheck, scenarios
from spherical_robot.crosscheck import contact_study, metrics


@pytest.fixture(scope="module")
def turning(fmu3, tmp_path_factory):
    out = tmp_path_factory.mktemp("turning")
    return out, crosscheck.crosscheck(fmu3, scenarios.TURNING, out, progress=False)


def test_equivalent_model_meets_the_turning_bar(turning):
    out, result = turning
    assert result["passed"] is True
    assert result["max_abs_error"]["phi"] <= metrics.TOLERANCES["phi"]
    assert result["max_abs_error"]["theta"] <= metrics.TOLERANCES["theta"]
    assert result["max_abs_error"]["X"] <= 0.02 and result["max_abs_error"]["Z"] <= 0.02


def test_outputs_are_written(turning):
    out, _ = turning
    written = json.loads((out / "metrics.json").read_text())
    for key in ("max_abs_error", "rms_error", "max_slip_speed", "passed"):
        assert key in written
    assert set(written["max_abs_error"]) == set(metrics.SIGNALS)
    for name in ("report.md", "eight_panels.png", "discrepancy.png", "crosscheck.rrd"):
        assert (out / name).stat().st_size > 1000, name
    report = (out / "report.md").read_text()
    assert "Verdict: PASS" in report and "| phi |" in report


@pytest.mark.parametrize("name", ["straight", "free", "rocking"])
def test_each_scenario_runs(fmu3, tmp_path, name):
    result = crosscheck.crosscheck(fmu3, scenarios.SCENARIOS[name], tmp_path, progress=False)
    assert result["passed"] is True, result["max_abs_error"]
    assert (tmp_path / "report.md").exists()


def test_a_wrong_parameter_on_one_side_fails_the_check(fmu3, tmp_path):
    code = cli.main(["crosscheck", "--scenario", "turning", "--fmu", str(fmu3), "--out", str(tmp_path),
                     "--mujoco-set", "m_P=1.1"])
    assert code == 1
    written = json.loads((tmp_path / "metrics.json").read_text())
    assert written["passed"] is False
    assert written["mujoco_overrides"] == {"m_P": 1.1}


def test_free_yoke_model_is_reported_without_a_pass_mark(fmu3, tmp_path):
    result = crosscheck.crosscheck(fmu3, scenarios.ROCKING, tmp_path, variant="free_yoke", progress=False)
    assert result["passed"] is None
    assert "no pass mark" in (tmp_path / "report.md").read_text()


@pytest.fixture(scope="module")
def study(fmu3):
    return {r["label"]: r for r in contact_study.run(fmu3)}


def _err(study, labels, signal):
    return [study[label]["max_abs_error"][signal] for label in labels]


@pytest.mark.slow
def test_contact_study_converges_towards_the_fmu(study):
    stiffness = ["MuJoCo default contact, dt 0.2 ms", "elliptic, mu 100, solref 0.02, dt 0.2 ms",
                 "discrete, solref 2e-3, dt 0.2 ms", "discrete, solref 1e-6, dt 0.2 ms"]
    steps = ["discrete, solref 1e-6, dt 1 ms", "discrete, solref 1e-6, dt 0.5 ms",
             "discrete, solref 1e-6, dt 0.2 ms", "discrete, solref 1e-6, dt 0.1 ms",
             "discrete, solref 1e-6, dt 0.05 ms"]
    for signal in ("phi", "theta", "X", "Z"):
        e = _err(study, stiffness, signal)
        assert all(a > b for a, b in zip(e, e[1:])), (signal, e)
    for signal in ("phi", "X", "Z"):
        e = _err(study, steps, signal)
        assert all(a > b for a, b in zip(e, e[1:])), (signal, e)
    # theta levels off near 0.06 deg below 0.5 ms: the ball leaves the floor for
    # about 1 ms at t = 20 s (README), which no step size removes
    assert max(_err(study, steps[2:], "theta")) < 0.1 * math.pi / 180
    assert not study["MuJoCo default contact, dt 2 ms"]["passed"]


@pytest.mark.slow
def test_crosscheck_runs_at_the_coarsest_setting_that_meets_the_bar(study, turning):
    coarsest = contact_study.coarsest_passing(list(study.values()))
    assert coarsest == contact_study.CROSSCHECK_CASE
    assert turning[1]["contact"] == study[coarsest]["contact"]
