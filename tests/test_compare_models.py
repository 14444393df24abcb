"""`spherical-robot compare-models`: both FMUs on the turning manoeuvre, the
paper's claims judged on each (by spherical_robot.analysis.claims, the functions
test_paper_claims asserts), the figures and the Rerun recording."""
import json

import numpy as np
import pytest

from spherical_robot.crosscheck import rerun_log
from spherical_robot.analysis import claims, comparison
from spherical_robot import cli
from spherical_robot.model import motors as motor_sets, scenarios
from spherical_robot.codegen import variables
from spherical_robot.engines import fmu as fmu_engine
from rrd_reading import Recording, matrix_from_quaternion, rx, ry, rz

# one xdist worker runs this file: the comparison and the verdicts once
pytestmark = pytest.mark.xdist_group("compare-models")

pytest.importorskip("rerun")


@pytest.fixture(scope="module")
def fmu_dir(fmu3):
    """The session's build folder: fmi3/<Identifier>.fmu of every model."""
    return fmu3.parent.parent


@pytest.fixture(scope="module")
def compared(fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("compare") / "turning"
    assert cli.main(["compare-models", "--scenario", "turning", "--out", str(out),
                     "--fmu-dir", str(fmu_dir)]) == 0
    return out


@pytest.fixture(scope="module")
def verdicts(fmu_dir):
    """The claims on each model's own run at the settings test_paper_claims uses."""
    return {key: claims.evaluate(fmu_engine.simulate_cs(fmu_dir / "fmi3" / f"{m.identifier}.fmu",
                                                        scenarios.TURNING, step=0.01, rtol=1e-8))
            for key, m in variables.MODELS.items()}


def test_outputs_are_written(compared):
    for name in ("report.md", "comparison.json", "eight_panels.png", "models.png", "comparison.rrd"):
        assert (compared / name).stat().st_size > 0, name
    for name in ("eight_panels.png", "models.png"):
        assert (compared / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    report = (compared / "report.md").read_text()
    assert "![models](models.png)" in report and "![eight_panels](eight_panels.png)" in report


def _row(report: str, label: str) -> list[str]:
    """The cells of the report's table row that starts with label (Markdown escapes |)."""
    start = "| " + label.replace("|", "\\|") + " |"
    rows = [line for line in report.splitlines() if line.startswith(start)]
    assert rows, f"no row {label!r} in the report"
    return [c.strip() for c in rows[0][len(start):].strip(" |").split(" | ")]


def test_the_report_names_each_claim_with_both_models_numbers(compared, verdicts):
    report = (compared / "report.md").read_text()
    paper, free = verdicts["paper"], verdicts["free_yoke"]
    for key, claim in paper.items():
        assert f"### {key}" in report and claim.statement in report
        for nk, number in claim.numbers.items():
            assert _row(report, number.label) == [str(number), str(free[key].numbers[nk])], (key, nk)
        for i, (text, met) in enumerate(claim.conditions):
            assert _row(report, f"condition: {text}") == [
                "met" if m else "**not met**" for m in (met, free[key].conditions[i][1])]


def test_which_claims_hold_for_the_free_yoke(compared, verdicts):
    """The finding (docs/free_yoke.md): every claim holds for the paper's model;
    for the free yoke all but one: after 20 s its heading keeps turning at about
    half the circle's rate instead of averaging out."""
    paper, free = verdicts["paper"], verdicts["free_yoke"]
    assert all(c.holds for c in paper.values())
    assert [k for k, c in free.items() if not c.holds] == ["heading_averages_out"]
    c = free["heading_averages_out"]
    assert c["rate_after"] < -5.0 and 40.0 < c["ratio"] < 55.0, (c["rate_after"], c["ratio"])
    assert free["circle_precession"]["rate"] < paper["circle_precession"]["rate"] - 2.0
    report = (compared / "report.md").read_text()
    assert "For `SphericalRobotFreeYoke` 4 of 5 claims hold; **heading_averages_out** does not" in report
    assert _row(report, "**heading_averages_out**: " + c.statement) == ["holds", "**does not hold**"]
    saved = json.loads((compared / "comparison.json").read_text())
    assert [d["holds"] for d in saved["claims"]["free_yoke"]] == [c.holds for c in free.values()]


def test_how_far_the_robots_part(compared):
    robots = json.loads((compared / "comparison.json").read_text())["robots"]
    free = robots["free_yoke"]
    # the yoke swings: about +-18 deg on the circle (the MuJoCo free-yoke run's figure, issue 10)
    low, high = free["alpha_range_deg"]["5-20 s"]
    assert low < -15.0 and high > 15.0
    assert robots["paper"]["alpha_range_deg"] is None
    assert free["heading_difference_deg_at"]["5.0"] == 0.0
    assert abs(free["heading_difference_deg_at"]["30.0"]) > 90.0
    assert free["centre_distance_end_m"] > 1.0


def test_the_recording_shows_both_robots_and_the_yoke_pitch(compared):
    rec = Recording(compared / "comparison.rrd")
    entities = rec.entities()
    labels = [m.identifier for m in variables.MODELS.values()]
    for label in labels:
        for part in ("hull", "yoke", "pendulum", "trajectory"):
            assert f"/world/{label}/{part}" in entities
        for s in ("phi", "theta", "psi_dot", "beta", "X", "Z"):
            assert f"/signals/{s}/{label}" in entities
    assert "/signals/alpha/SphericalRobotFreeYoke" in entities and "/signals/alpha/SphericalRobot" not in entities
    assert not any(e.startswith("/mujoco") for e in entities)
    # the report less its relative image links (the figures are images in the recording)
    report = (compared / "report.md").read_text()
    assert rec.static["/summary"]["TextDocument:text"] == [rerun_log.viewer_markdown(report)]
    assert "](eight_panels.png)" in report and "](eight_panels.png)" not in rerun_log.viewer_markdown(report)
    assert rec.static["/figures/eight_panels"]["EncodedImage:media_type"] == ["image/png"]
    # the free yoke's yoke is drawn pitched by its alpha
    _, alpha = rec.column("/signals/alpha/SphericalRobotFreeYoke", "Scalars:scalars")
    _, phi = rec.column("/signals/phi/SphericalRobotFreeYoke", "Scalars:scalars")
    _, theta = rec.column("/signals/theta/SphericalRobotFreeYoke", "Scalars:scalars")
    frame_times, q = rec.column("/world/SphericalRobotFreeYoke/yoke", "Transform3D:quaternion")
    assert len(alpha) == 3001 and len(frame_times) <= 1000       # the 3D scene is subsampled
    sample = np.round(frame_times / 1e7).astype(int)               # 10 ms samples
    frame = int(np.argmax(np.abs(alpha[sample])))
    i = sample[frame]
    assert abs(alpha[i]) > 15.0
    yoke = ry(np.radians(phi[i])) @ rx(np.radians(theta[i])) @ rz(np.radians(alpha[i]))
    np.testing.assert_allclose(matrix_from_quaternion(q[frame]), yoke, atol=2e-6)
    _, d_phi = rec.column("/discrepancy/phi", "Scalars:scalars")
    assert abs(d_phi[-1]) > 90.0 and comparison.DIFFERENCE in rec.static["/discrepancy/phi"]["SeriesLines:names"][0]


def test_another_scenario_has_no_claims_to_judge(fmu_dir, tmp_path):
    assert cli.main(["compare-models", "--scenario", "straight", "--out", str(tmp_path),
                     "--fmu-dir", str(fmu_dir)]) == 0
    report = (tmp_path / "report.md").read_text()
    assert "`straight` has none to judge" in report
    assert json.loads((tmp_path / "comparison.json").read_text())["claims"] == {}


def test_a_folder_without_the_fmus_is_refused(tmp_path, capsys):
    assert cli.main(["compare-models", "--out", str(tmp_path / "out"), "--fmu-dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "SphericalRobotFreeYoke.fmu" in err and "spherical-robot build" in err


@pytest.fixture(scope="module")
def compared_with_limits(fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("compare") / "limits"
    assert cli.main(["compare-models", "--scenario", "turning", "--out", str(out), "--fmu-dir", str(fmu_dir),
                     "--limits", "plausible"]) == 0
    return out


def test_with_a_motor_set_the_lift_off_at_20_s_goes(compared_with_limits):
    """The plausible motor set (issue 22): the claims judged with it, both robots also run with
    ideal motors; the paper's robot, whose ideal servo makes the floor pull at 20 s (the FMU's
    warning, at the solver's own points), needs no pull with the limits."""
    result = json.loads((compared_with_limits / "comparison.json").read_text())
    motors, limits = result["motor_limits"], motor_sets.PLAUSIBLE
    paper = motors[variables.PAPER.key]
    assert paper["lift_offs"]["ideal"] and 19.99 < paper["lift_offs"]["ideal"][0]["start"] < 20.01
    assert paper["lift_offs"]["ideal"][0]["normal_force_min"] < 0
    for key, row in motors.items():
        assert row["lift_offs"]["limited"] == [], key
        assert row["peak_T_s_N_m"]["limited"] <= limits["T_s_max"] * (1 + 1e-12) < row["peak_T_s_N_m"]["ideal"]
        assert row["peak_T_p_N_m"]["limited"] <= limits["T_p_max"] * (1 + 1e-12) < row["peak_T_p_N_m"]["ideal"]
        assert row["saturated_s"]["T_s"] > 0 and row["saturated_s"]["T_p"] > 0
        assert result["parameters"][key]["T_s_max"] == limits["T_s_max"]
    report = (compared_with_limits / "report.md").read_text()
    assert "## The motors' limits" in report and "the lift-off goes with the limits" in report


def test_a_motor_set_that_is_not_one_is_refused_by_name(tmp_path, capsys):
    bad = tmp_path / "motors.json"
    bad.write_text('{"T_s_max": 1.0, "T_max": 2.0}')
    assert cli.main(["compare-models", "--out", str(tmp_path / "out"), "--limits", str(bad)]) == 2
    err = capsys.readouterr().err
    assert f"--limits {bad}" in err and "'T_max'" in err, err


@pytest.mark.parametrize("limits", [[], ["--limits", "plausible"]], ids=["ideal", "plausible"])
def test_the_claims_on_the_coulomb_floor(fmu_dir, tmp_path, limits):
    """compare-models --floor coulomb --set mu=0.8: both robots' Coulomb FMUs, with the ideal
    servo (which slides at every kick and, for the paper's robot, hops at 20 s) and with the
    plausible motors: the claims that hold on the rolling floor hold here too, every one for
    the paper's model and all but heading_averages_out for the free yoke."""
    out = tmp_path / "floor"
    assert cli.main(["compare-models", "--floor", "coulomb", "--set", "mu=0.8", "--out", str(out),
                     "--fmu-dir", str(fmu_dir), *limits]) == 0
    result = json.loads((out / "comparison.json").read_text())
    assert result["floor"] == "coulomb"
    assert all(p["mu"] == 0.8 for p in result["parameters"].values())
    holds = {key: [c["key"] for c in v if not c["holds"]] for key, v in result["claims"].items()}
    assert holds == {"paper": [], "free_yoke": ["heading_averages_out"]}
    report = (out / "report.md").read_text()
    assert "`SphericalRobotCoulomb`" in report and "`SphericalRobotFreeYokeCoulomb`" in report
