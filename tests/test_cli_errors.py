"""Bad command-line input fails at once with a message that names the value, before any FMU
is built (each case would otherwise spend a minute building, or end in a traceback)."""
import pytest

from spherical_robot import cli

CASES = [
    (["map", "--beta", "5,1,12", "--psi-dot", "1"], "evenly spaced"),
    (["map", "--beta", "0:10:3", "--psi-dot", "0"], "psi_dot_ref > 0"),
    (["map", "--beta", "5:1:3", "--psi-dot", "1"], "below START"),
    (["trim", "--psi-dot-ref", "nan", "--beta-ref", "15"], "psi_dot_ref = nan"),
    (["trim", "--psi-dot-ref", "1", "--beta-ref", "95"], "beta_ref = 95 deg"),
    (["trim", "--psi-dot-ref", "1"], "--beta-ref"),
    (["linearize", "--at", "rest", "--psi-dot-ref", "1"], "--at trim only"),
    (["linearize", "--at", "trim", "--beta-ref", "15"], "--psi-dot-ref"),
    (["heading-change", "--step", "0.03"], "whole number of 0.03 s steps"),
    (["heading-change", "--step", "0"], "step = 0.0 s"),
    (["heading-change", "--step", "nan"], "step = nan s"),
    (["campaign", "--n", "2", "--workers", "0"], "--workers 0"),
    (["system", "--ssp", "/nonexistent.ssp", "--stop", "inf"], "/nonexistent.ssp"),
]


@pytest.mark.parametrize("argv, message", CASES, ids=[" ".join(a) for a, _ in CASES])
def test_bad_input_fails_at_once_naming_it(argv, message, tmp_path, capsys, monkeypatch):
    from spherical_robot.fmu import build
    monkeypatch.setattr(build, "build", lambda *a, **k: pytest.fail("built FMUs for a bad input"))
    out = ["--out", str(tmp_path / ("x.json" if argv[0] in ("trim", "linearize") else "out"))]
    try:
        status = cli.main(argv + out)
    except SystemExit as e:
        status, text = 1, str(e.code)
    else:
        text = capsys.readouterr().err
    assert status != 0
    assert message in text + capsys.readouterr().err


def test_the_sample_grid_refuses_a_stop_time_that_is_not_finite(tmp_path):
    from spherical_robot.model.trajectory import steps
    for stop in (float("inf"), float("nan"), 0.0):
        with pytest.raises(ValueError, match="stop_time"):
            steps(0.0, stop, 0.01)
    assert steps(0.0, 1.0, 0.01) == 100
