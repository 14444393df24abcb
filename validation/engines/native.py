"""The C drivers built beside the FMU (fmu_src/drivers/): sr_drive, a C
Co-Simulation master that loads the FMI 3.0 binary with dlopen, and
sr_rhs_cost, the right-hand-side cost benchmark. Each prints one JSON object.

The scenario is passed on the command line, so validation/model/scenarios.py stays
its only definition."""
from __future__ import annotations

import json
import subprocess
import tempfile
from pathlib import Path

from ..codegen import variables
from ..model.scenarios import Scenario
from ..model.trajectory import Trajectory
from . import fmu as fmu_engine
from .contract import Target, on_samples, output_names, step_of


class DriverError(RuntimeError):
    pass


def binary(build_dir: Path, model: str = "paper") -> Path:
    """The FMI 3.0 shared library of a model in a CMake build folder."""
    return Path(build_dir) / "fmi3" / f"{variables.fmu(model).identifier}.so"


def scenario_args(scenario: Scenario, params: dict | None = None, *, step: float,
                  t_end: float | None = None, model: str = "paper") -> list[str]:
    """sr_drive options that run `scenario` (parameters, start values, input switches)."""
    t_end = scenario.t_end if t_end is None else t_end
    args = ["--step", repr(step), "--stop", repr(t_end)]
    table = variables.fmu(model)
    values = scenario.with_parameters(params or {}, model=table)
    values.update(fmu_engine.start_values(table, scenario, values))
    for name, value in values.items():
        text = ("true" if value else "false") if isinstance(value, bool) else repr(float(value))
        args += ["--set", f"{name}={text}"]
    scenario.check_grid(step)
    for t_switch, change in sorted(scenario.schedule, key=lambda s: s[0]):
        for name, value in change.items():
            args += ["--at", f"{t_switch!r}:{name}={float(value)!r}"]
    return args


def run(build_dir: Path, command: str, args: list[str] = (), *, wrapper: list[str] = (),
        env: dict | None = None, timeout: float = 600, model: str = "paper") -> dict:
    """Run `sr_drive BINARY command args` (optionally under `wrapper`, e.g.
    valgrind); returns its JSON. Raises DriverError with its stderr when it
    fails, so that a failed check says why."""
    build_dir = Path(build_dir)
    driver = build_dir / f"sr_drive_{variables.fmu(model).identifier}"
    cmd = [*wrapper, str(driver), str(binary(build_dir, model)), command, *args]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout)
    if proc.returncode != 0:
        raise DriverError(f"{' '.join(cmd)} exited with {proc.returncode}:\n"
                          f"{proc.stdout[-2000:]}\n{proc.stderr[-6000:]}")
    return _json(proc.stdout, cmd, proc.stderr)


def simulate(build_dir: Path, scenario: Scenario, params: dict | None = None, *, step: float,
             outputs=(), repeats: int = 1, model: str = "paper") -> tuple[dict, Trajectory | None]:
    """The scenario under sr_drive, `repeats` times: its JSON (wall times,
    solver work) and the trajectory of `outputs` (None without outputs: a long
    run then keeps no rows)."""
    args = scenario_args(scenario, params, step=step, model=model) + ["--repeat", str(repeats)]
    if not outputs:
        return run(build_dir, "run", args, model=model), None
    with tempfile.TemporaryDirectory(prefix="sr-drive-") as tmp:
        csv = Path(tmp) / "trajectory.csv"
        result = run(build_dir, "run", args + ["--record", ",".join(outputs), "--out", str(csv)], model=model)
        return result, Trajectory.read_csv(csv)


def run_scenario(target: Target, scenario: Scenario, params: dict | None = None, *, sample_dt: float,
                 step: float | None = None, outputs=None, repeats: int = 1) -> Trajectory:
    """The engine contract (engines.contract) of simulate: the Target's build folder's
    sr_drive at the communication step `step` (default sample_dt; it must divide
    sample_dt), recording `outputs` (default every output of the model), on the sample
    grid; its info holds sr_drive's JSON (wall_s of each repeat, solver work)."""
    step = step_of(step, sample_dt)
    build_dir = target.need("build_dir", "native")
    outputs = output_names(target.model) if outputs is None else list(outputs)
    if not outputs:
        raise ValueError("outputs = (): the native engine returns a trajectory of at least one output "
                         "(native.simulate runs without recording)")
    result, run = simulate(build_dir, scenario, params, step=step, outputs=outputs, repeats=repeats,
                           model=target.model)
    run = on_samples(run, step, sample_dt)
    return Trajectory(run.time, run.signals, {**run.info, **result})


def rhs_cost(build_dir: Path, calls: int = 2_000_000, model: str = "paper") -> dict:
    cmd = [str(Path(build_dir) / f"sr_rhs_cost_{variables.model(model).identifier}"), "--calls", str(calls)]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise DriverError(f"{' '.join(cmd)} exited with {proc.returncode}: {proc.stderr}")
    return _json(proc.stdout, cmd, proc.stderr)


def _json(stdout: str, cmd, stderr: str) -> dict:
    try:
        result = json.loads(stdout.strip().splitlines()[-1])
    except (IndexError, json.JSONDecodeError) as exc:
        raise DriverError(f"{' '.join(map(str, cmd))} printed no JSON ({exc}):\n{stdout}\n{stderr}") from exc
    result["stderr"] = stderr
    return result
