"""Run a scenario through the FMU with FMPy: Co-Simulation by our own master
loop (inputs set before each DoStep, switches on communication points), Model
Exchange with FMPy's CVODE."""
from __future__ import annotations

import shutil

import numpy as np
import fmpy
from fmpy import read_model_description, extract
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from .scenarios import INPUT_NAMES, STATE_NAMES, Scenario

OUTPUT_NAMES = STATE_NAMES + ["X_dot", "Z_dot", "energy", "T_s_applied", "T_p_applied"]


class FMUInstance:
    """A Co-Simulation instance of either FMI version behind one small API."""

    def __init__(self, fmu_path, instance_name="instance", unzip_dir=None):
        self.md = read_model_description(fmu_path)
        self.version = int(self.md.fmiVersion[0])
        self.owns_unzip_dir = unzip_dir is None
        self.unzip_dir = unzip_dir or extract(fmu_path)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        cls = FMU2Slave if self.version == 2 else FMU3Slave
        kw = dict(guid=self.md.guid, unzipDirectory=self.unzip_dir,
                  modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=instance_name)
        self.fmu = cls(**kw)
        self.fmu.instantiate(loggingOn=False)

    def set(self, values: dict):
        for name, value in values.items():
            if isinstance(value, bool):
                self.fmu.setBoolean([self.vr[name]], [value])
            else:
                (self.fmu.setReal if self.version == 2 else self.fmu.setFloat64)([self.vr[name]], [float(value)])

    def get(self, names):
        vrs = [self.vr[n] for n in names]
        return (self.fmu.getReal if self.version == 2 else self.fmu.getFloat64)(vrs)

    def initialize(self, start_time=0.0):
        if self.version == 2:
            self.fmu.setupExperiment(startTime=start_time)
            self.fmu.enterInitializationMode()
        else:
            self.fmu.enterInitializationMode(startTime=start_time)
        self.fmu.exitInitializationMode()

    def do_step(self, t, h):
        self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)

    def free(self):
        self.fmu.terminate()
        self.fmu.freeInstance()
        # fmpy keeps the library loaded: unload it before removing its folder
        self.fmu.freeLibrary()
        if self.owns_unzip_dir:
            shutil.rmtree(self.unzip_dir, ignore_errors=True)


def simulate_cs(fmu_path, scenario: Scenario, params: dict | None = None, *, step=0.01,
                rtol=None, outputs=OUTPUT_NAMES) -> dict[str, np.ndarray]:
    """Co-Simulation at a fixed communication step; switch times must lie on the grid."""
    p = scenario.with_parameters(params or {})
    if rtol is not None:
        p["rtol"] = rtol
    n = int(round(scenario.t_end / step))
    for ts in scenario.switch_times():
        if abs(ts / step - round(ts / step)) > 1e-9:
            raise ValueError(f"input switch at t = {ts} s is not on the communication grid of {step} s")
    inst = FMUInstance(fmu_path)
    try:
        inst.set(p)
        inst.set(scenario.initial)
        inst.set(scenario.inputs_at(0.0))
        inst.initialize()
        rows = np.empty((n + 1, len(outputs)))
        rows[0] = inst.get(outputs)
        for k in range(n):
            t = k * step
            inst.set(scenario.inputs_at(t))
            inst.do_step(t, step)
            rows[k + 1] = inst.get(outputs)
    finally:
        inst.free()
    out = {"time": np.arange(n + 1) * step}
    out.update({name: rows[:, i] for i, name in enumerate(outputs)})
    return out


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
                rtol=1e-10, outputs=OUTPUT_NAMES) -> dict[str, np.ndarray]:
    """Model Exchange with FMPy's CVODE."""
    p = scenario.with_parameters(params or {})
    start = dict(p)
    start.update(scenario.initial)
    res = fmpy.simulate_fmu(fmu_path, fmi_type="ModelExchange", stop_time=scenario.t_end,
                            output_interval=output_interval, relative_tolerance=rtol,
                            start_values=start, input=input_table(scenario), output=list(outputs))
    # FMPy records both sides of an input event at the same time: keep one
    # row per time (the states are continuous across it)
    _, keep = np.unique(res["time"], return_index=True)
    out = {"time": res["time"][keep]}
    out.update({name: res[name][keep] for name in outputs})
    return out
