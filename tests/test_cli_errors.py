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


def _commands():
    from spherical_robot.cli import parser
    sub = parser()._subparsers._group_actions[0]
    return sub.choices


def test_every_command_s_help_shows_its_defaults():
    import argparse
    for name, p in _commands().items():
        text = " ".join(p.format_help().split())
        for action in p._actions:
            if (not action.option_strings or action.default in (None, False, argparse.SUPPRESS)
                    or isinstance(action, argparse._HelpAction)):
                continue
            assert f"default: {action.default}" in text or "default" in (action.help or ""), (name, action.dest)


def test_set_takes_one_or_several_values_after_each_flag_in_every_command():
    """One --set form everywhere: --set A=1 B=2 --set C=3."""
    for name, p in _commands().items():
        if not any("--set" in a.option_strings for a in p._actions):
            continue
        required = [v for a in p._actions if a.required and a.option_strings
                    for v in (a.option_strings[0], a.choices[0] if a.choices else "1")]
        args = p.parse_args(required + ["--set", "m_P=1", "R_s=0.2", "--set", "g=9.8"])
        assert args.set == ["m_P=1", "R_s=0.2", "g=9.8"], name


def test_the_commands_that_run_a_scenario_list_each_on_a_line_of_their_help():
    from spherical_robot.model.scenarios import SCENARIOS
    for name in ("simulate", "crosscheck"):
        lines = _commands()[name].format_help().splitlines()
        for s in SCENARIOS.values():
            assert any(line.startswith(f"  {s.name} ") and s.description in line for line in lines), (name, s.name)
        assert any(line.startswith("  random:SEED:INDEX ") for line in lines), name


def test_a_build_folder_configured_from_other_sources_is_configured_afresh(tmp_path):
    """An --out folder used again after a reinstall: CMake refuses a cache made from another
    fmu_src, so the build forgets it (its own folder) and keeps one made from this fmu_src."""
    from spherical_robot.fmu import build
    folder = tmp_path / "cmake-build"
    (folder / "CMakeFiles").mkdir(parents=True)
    cache = folder / "CMakeCache.txt"
    cache.write_text(f"CMAKE_HOME_DIRECTORY:INTERNAL={build.FMU_SRC}\n")
    build._forget_other_sources(folder)
    assert cache.is_file() and (folder / "CMakeFiles").is_dir()
    cache.write_text(f"CMAKE_HOME_DIRECTORY:INTERNAL={tmp_path / 'other-venv' / 'fmu_src'}\n")
    build._forget_other_sources(folder)
    assert not cache.exists() and not (folder / "CMakeFiles").exists()


def test_a_failed_cmake_step_is_a_message_not_a_traceback(tmp_path, monkeypatch):
    from spherical_robot.fmu import build
    sources = tmp_path / "fmu_src"
    sources.mkdir()
    (sources / "CMakeLists.txt").write_text('cmake_minimum_required(VERSION 3.16)\nproject(x C)\n'
                                            'message(FATAL_ERROR "planted")\n')
    monkeypatch.setattr(build, "FMU_SRC", sources)
    with pytest.raises(SystemExit, match=r"spherical-robot build: CMake's configure step in .*cmake-build failed "
                                         r"\(its errors are above; --verbose shows its whole output\)"):
        cli.main(["build", "--out", str(tmp_path / "out")])
