"""The FMU through FMPy: Co-Simulation by our own master loop (inputs set
before each DoStep, switches on communication points), Model Exchange under
FMPy's CVODE."""
from __future__ import annotations

import fmpy
import numpy as np

from ..fmu import fmi
from ..codegen import variables
from ..model import floor
from ..model.scenarios import INPUT_NAMES, Scenario
from ..model.trajectory import Trajectory
from .contract import Target, on_samples, output_names, step_of


def table_of(fmu_path) -> variables.Model:
    """The variable table of the FMU an archive (or a loaded fmi.FMU) holds, from its modelDescription."""
    md = fmu_path.md if isinstance(fmu_path, fmi.FMU) else fmpy.read_model_description(str(fmu_path))
    return variables.model_of_fmu(md.modelName)


def start_values(table: variables.Model, scenario: Scenario, p: dict) -> dict:
    """The scenario's start values for the FMU of `table`: on the Coulomb floor the hull starts on
    the floor of the run's robot (p's R_s) unless Y is given."""
    return floor.fmu_start(scenario.initial, p) if table.floor == "coulomb" else dict(scenario.initial)


def model_of(fmu_path) -> str:
    """The key of the robot an FMU archive (or a loaded fmi.FMU) holds, on either floor (its
    rolling model's key: paper, free_yoke)."""
    table = table_of(fmu_path)
    return table.base or table.key


def simulate_cs(fmu_path, scenario: Scenario, params: dict | None = None, *, step=0.01,
                rtol=None, outputs=None, unzip_dir=None, warnings: list | None = None) -> Trajectory:
    """Co-Simulation at a fixed communication step; switch times must lie on the grid.
    fmu_path: an archive, or an fmi.FMU already extracted (kept open: what a campaign's
    worker reuses). outputs: default every output of the FMU's model. warnings: a list
    that receives the text of each warning the FMU logs (logStatusWarning: where its model
    leaves its domain, at the solver's own points), with logging on, and the trajectory's
    info["warnings"] holds them too; None: logging off."""
    table = table_of(fmu_path)
    outputs = output_names(table) if outputs is None else outputs
    p = scenario.with_parameters(params or {}, model=table)
    if rtol is not None:
        p["rtol"] = rtol
    n = int(round(scenario.t_end / step))
    scenario.check_grid(step)
    def collect(status, category, text):
        if category == "logStatusWarning":
            warnings.append(text)

    inst = fmi.Instance(fmi.FMU(fmu_path, unzip_dir) if unzip_dir and not isinstance(fmu_path, fmi.FMU)
                        else fmu_path, logging_on=warnings is not None,
                        logger=collect if warnings is not None else None)
    try:
        inst.set(p)
        inst.set(start_values(table, scenario, p))
        inst.set(scenario.inputs_at(0.0))
        inst.initialize()
        loop = inst.step_loop(INPUT_NAMES, outputs)
        rows = np.empty((n + 1, len(outputs)))
        rows[0] = loop.get_outputs()
        # the FMU holds its inputs: set them at the start and at each switch
        switches = scenario.switch_times() + [np.inf]
        next_switch = 0
        loop.set_inputs([scenario.inputs_at(0.0)[name] for name in INPUT_NAMES])
        for k in range(n):
            t = k * step
            if t >= switches[next_switch] - 1e-12:
                while t >= switches[next_switch] - 1e-12:
                    next_switch += 1
                in_force = scenario.inputs_at(t)
                loop.set_inputs([in_force[name] for name in INPUT_NAMES])
            loop.do_step(t, step)
            rows[k + 1] = loop.get_outputs()
        inst.terminate()
    finally:
        inst.free()
    return Trajectory.from_rows(np.arange(n + 1) * step, outputs, rows,
                                None if warnings is None else {"warnings": list(warnings)})


def target_fmu(target: Target, engine: str):
    """The Target's FMU archive, checked to hold the Target's model."""
    path = target.need("fmu", engine)
    held = model_of(path)
    if held != target.model:
        raise ValueError(f"{path} holds the {held} model, the Target the {target.model} model")
    return path


def run_scenario_cs(target: Target, scenario: Scenario, params: dict | None = None, *, sample_dt: float,
                    step: float | None = None, **options) -> Trajectory:
    """The engine contract (engines.contract) of simulate_cs: the Target's FMU at the
    communication step `step` (default sample_dt; it must divide sample_dt), returned
    on the sample grid. options: simulate_cs's rtol, outputs, unzip_dir."""
    step = step_of(step, sample_dt)
    return on_samples(simulate_cs(target_fmu(target, "fmu_cs"), scenario, params, step=step, **options),
                      step, sample_dt)


def run_scenario_me(target: Target, scenario: Scenario, params: dict | None = None, *, sample_dt: float,
                    **options) -> Trajectory:
    """The engine contract of simulate_me: the Target's FMU under CVODE, output every
    sample_dt. options: simulate_me's rtol, outputs."""
    return simulate_me(target_fmu(target, "fmu_me"), scenario, params, output_interval=sample_dt, **options)


def input_table(scenario: Scenario) -> np.ndarray:
    """FMPy input signals: a repeated time marks a discontinuity (value before, then after)."""
    rows, previous = [], 0.0
    for ts in scenario.switch_times():
        rows.append((ts, scenario.inputs_at(previous)))
        rows.append((ts, scenario.inputs_at(ts)))
        previous = ts
    rows = [(0.0, scenario.inputs_at(0.0))] + rows + [(scenario.t_end, scenario.inputs_at(previous))]
    dtype = [("time", np.float64)] + [(n, np.float64) for n in INPUT_NAMES]
    return np.array([(t, *[v[n] for n in INPUT_NAMES]) for t, v in rows], dtype=dtype)


def simulate_me(fmu_path, scenario: Scenario, params: dict | None = None, *, output_interval=0.01,
                rtol=1e-10, outputs=None) -> Trajectory:
    """Model Exchange with FMPy's CVODE. outputs: default every output of the FMU's model."""
    table = table_of(fmu_path)
    outputs = output_names(table) if outputs is None else outputs
    p = scenario.with_parameters(params or {}, model=table)
    start = dict(p)
    start.update(start_values(table, scenario, p))
    res = fmpy.simulate_fmu(fmu_path, fmi_type="ModelExchange", stop_time=scenario.t_end,
                            output_interval=output_interval, relative_tolerance=rtol,
                            start_values=start, input=input_table(scenario), output=list(outputs))
    # FMPy records both sides of an input event at the same time: keep one row per time (the
    # states are continuous across it); and a row at each state event (the Coulomb floor's
    # switches), off the output grid: keep the grid's
    grid = res["time"] / output_interval
    on_grid = np.nonzero(np.abs(grid - np.round(grid)) <= 1e-9 * np.maximum(1.0, grid))[0]
    _, first = np.unique(np.round(grid[on_grid]), return_index=True)
    keep = on_grid[first]
    return Trajectory(res["time"][keep], {name: res[name][keep] for name in outputs})
