"""The one contract of the engines: a scenario in, a Trajectory on the sample grid out.

    engine(target, scenario, params=None, *, sample_dt, **options) -> Trajectory

- ``target``: a Target, what is run: the model (its key), and the artefacts the engines
  that need one take -- the FMU archive (FMPy, ecos) or the CMake build folder of the
  FMUs and their C drivers (native). One Target serves every engine, so that a loop over
  engines passes the same one to each; an engine that needs an artefact the Target lacks
  raises naming it.
- ``scenario``, ``params``: the Scenario and the parameter values over its own (the
  variable table's names), as every engine's simulate already takes them.
- ``sample_dt``: the grid of the returned Trajectory, 0, sample_dt, ..., t_end; an
  engine stepping finer (a communication or MuJoCo step) returns every sample_dt-th sample.
- ``options``: the engine's own settings (a step, a tolerance, the signals to record,
  MuJoCo's contact ...), by keyword; each engine's run_scenario says which it takes.
  The Trajectory's ``info`` holds the engine's figures (wall times, solver work).

Why a Target and not the artefact itself: the engines differ in what they load (an FMU,
a build folder, nothing), and a campaign or the benchmark holds all of them for a model;
naming them in one frozen value keeps one signature for all, and the model's key beside
them lets the engines that load nothing (the reference, MuJoCo) know what to run.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

from ..codegen import variables
from ..model.scenarios import Scenario
from ..model.trajectory import Trajectory


@dataclass(frozen=True)
class Target:
    """What an engine runs: ``model`` (a key of variables.MODELS, or a name the CLI
    takes: free-yoke), with the FMU archive and the CMake build folder where there are."""
    model: str = variables.PAPER.key
    fmu: Path | None = None           # an FMU archive of the model (FMI 2.0 or 3.0)
    build_dir: Path | None = None     # a CMake build folder with the model's FMI 3.0 binary and sr_drive

    def __post_init__(self):
        object.__setattr__(self, "model", variables.model(self.model).key)
        for name in ("fmu", "build_dir"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, Path(value))

    def need(self, name: str, engine: str) -> Path:
        """The artefact `name` ("fmu" or "build_dir"), or a ValueError naming the engine that needs it."""
        value = getattr(self, name)
        if value is None:
            what = {"fmu": "an FMU archive", "build_dir": "a CMake build folder"}[name]
            raise ValueError(f"the {engine} engine needs {what} (Target.{name}): {self!r} has none")
        return value


class Engine(Protocol):
    """What every engine of engines.ENGINES is (the module docstring says what it takes)."""

    def __call__(self, target: Target, scenario: Scenario, params: dict | None = None, *,
                 sample_dt: float, **options) -> Trajectory: ...


def output_names(model: str | variables.Model = "paper") -> list[str]:
    """Every output of a model (a robot's key, or an FMU's table), in the variable table's
    order: what the FMU engines record by default."""
    table = model if isinstance(model, variables.Model) else variables.model(model)
    return [v.name for v in table.variables if v.causality == "output"]


def step_of(step: float | None, sample_dt: float) -> float:
    """An engine's fixed step: sample_dt by default; a step must divide sample_dt."""
    if step is None:
        return sample_dt
    n = round(sample_dt / step) if step > 0 else 0
    if not (n >= 1 and abs(n * step - sample_dt) <= 1e-9 * sample_dt):
        raise ValueError(f"step = {step!r} s: expected a step that divides sample_dt = {sample_dt!r} s")
    return step


def on_samples(run: Trajectory, step: float, sample_dt: float) -> Trajectory:
    """A run recorded at every `step`, at the sample grid (every sample_dt-th sample)."""
    return run if step == sample_dt else run.every(sample_dt)
