"""The cross-check's two engines on one scenario, one parameter set and one sample grid."""
from __future__ import annotations

import time

from ..engines import fmu as fmu_engine, mujoco as mujoco_engine
from ..model.scenarios import Scenario
from ..report.progress import ProgressBar

FMU_RTOL = 1e-8
SAMPLE_DT = 0.01


def run_engines(fmu_path, scenario: Scenario, params: dict, *,
                contact: mujoco_engine.ContactSettings | None = None, progress=True,
                mujoco_overrides: dict | None = None):
    """(FMU trajectory, MuJoCo trajectory, wall times): MuJoCo runs the MJCF of
    the FMU's model. contact: default the cross-check's for that model. progress:
    True (a bar on stderr), False, or a function of MuJoCo's fraction done.
    mujoco_overrides: parameters given to MuJoCo only, over `params`."""
    model = fmu_engine.model_of(fmu_path)
    t0 = time.perf_counter()
    fmu = fmu_engine.simulate_cs(fmu_path, scenario, params, step=SAMPLE_DT, rtol=FMU_RTOL)
    fmu_wall = time.perf_counter() - t0
    bar = ProgressBar(f"MuJoCo ({model}) {scenario.name}") if progress is True else (progress or None)
    t0 = time.perf_counter()
    mj = mujoco_engine.simulate_scenario(scenario, {**params, **(mujoco_overrides or {})}, model=model,
                                         contact=contact, sample_dt=SAMPLE_DT, progress=bar)
    mj_wall = time.perf_counter() - t0
    if not mj.on_grid_of(fmu):
        raise RuntimeError("the two engines did not report on the same time grid")
    return fmu, mj, {"fmu_wall_s": fmu_wall, "mujoco_wall_s": mj_wall}


def run_fmu(fmu_path, scenario: Scenario, params: dict, rtols=(FMU_RTOL,)):
    """The FMU at each rtol on the cross-check's grid: ([trajectory per rtol], [wall per rtol])."""
    runs, walls = [], []
    for rtol in rtols:
        t0 = time.perf_counter()
        # with its warnings: the lift-offs at the embedded solver's points (verdict.fmu_lift_off)
        runs.append(fmu_engine.simulate_cs(fmu_path, scenario, params, step=SAMPLE_DT, rtol=rtol, warnings=[]))
        walls.append(time.perf_counter() - t0)
    return runs, walls
