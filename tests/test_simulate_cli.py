"""`spherical-robot simulate --model paper|free-yoke`: the model's FMU, a CSV of
every output of that model, and the eight panels."""
import csv

import pytest

from spherical_robot import cli
from spherical_robot.codegen import variables
from spherical_robot.engines import fmu as fmu_engine


def _columns(path):
    with open(path, newline="") as f:
        return next(csv.reader(f))


@pytest.mark.parametrize("how", ["--model", pytest.param("--fmu alone", marks=pytest.mark.slow)],
                         ids=["model-option", "fmu-alone"])
def test_simulate_writes_every_output_of_the_model(all_fmus, model, tmp_path, capsys, how):
    fmu = all_fmus[model.key][3]
    args = ["simulate", "--scenario", "free", "--fmu", str(fmu), "--out", str(tmp_path)]
    if how == "--model":
        args += ["--model", variables.name_of(model.key)]
    assert cli.main(args) == 0
    assert _columns(tmp_path / "free.csv") == ["time"] + fmu_engine.output_names(model.key)
    assert (tmp_path / "free.png").stat().st_size > 0
    printed = capsys.readouterr().out
    assert ("alpha =" in printed) == ("alpha" in model.by_name), printed


def test_simulate_refuses_a_model_that_is_not_the_fmu_s(all_fmus, tmp_path):
    with pytest.raises(SystemExit, match="holds the model free-yoke"):
        cli.main(["simulate", "--model", "paper", "--fmu", str(all_fmus["free_yoke"][3]), "--out", str(tmp_path)])


def test_set_takes_the_names_of_the_model(all_fmus, tmp_path):
    """alpha is a start value of the free-yoke model and no name of the paper's."""
    out = tmp_path / "free-yoke"
    assert cli.main(["simulate", "--scenario", "free", "--fmu", str(all_fmus["free_yoke"][3]), "--out", str(out),
                     "--set", "alpha=0.2", "--set", "k_alpha=5"]) == 0
    with open(out / "free.csv", newline="") as f:
        first = next(csv.DictReader(f))
    assert float(first["alpha"]) == 0.2
    with pytest.raises(SystemExit, match="--set alpha: unknown"):
        cli.main(["simulate", "--scenario", "free", "--fmu", str(all_fmus["paper"][3]), "--out",
                  str(tmp_path / "paper"), "--set", "alpha=0.2"])


def test_simulate_builds_the_model_it_is_asked_for(build_calls, tmp_path):
    """No --fmu: one build (build.build, here a copy of the session's) into OUT/fmus, and the
    asked model's FMU from it is run (its CSV has the free yoke's alpha)."""
    assert cli.main(["simulate", "--model", "free-yoke", "--scenario", "free", "--out", str(tmp_path)]) == 0
    assert build_calls == [(tmp_path / "fmus", {})]
    assert "alpha" in _columns(tmp_path / "free.csv")
