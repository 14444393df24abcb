"""The project's own co-simulation master: the FMUs of an SSP system (ssp.read) in
Co-Simulation through FMPy, at a fixed communication step h.

Coupling order: Jacobi, as ecos (0.7.2, fixed_step_algorithm and simulation.cpp) does it,
call for call, so that both give the same trajectory:

- Initialization: every FMU enters Initialization Mode and gets its parameter values; then
  one sweep per FMU (two for two FMUs), each reading every connected output and setting,
  at the next sweep, the connected inputs from it (the last sweep's values are not set).
  Every FMU exits Initialization Mode; the connected outputs are read and the inputs set
  from them.
- Step k, from t_k to t_k + h: every FMU steps from t_k with the inputs set at t_k; then
  every connected output is read (at t_k + h, before any input changes) and every
  connected input is set from it. No FMU sees another's output of the same step: the
  robot steps over [t_k, t_k + h) with the controller's output read right after the
  controller's step to t_k, that is, from the robot's outputs at t_(k-1).
- The recorded values at t_k are read after the inputs are set at t_k.
- t accumulates as t += h (as ecos passes it to DoStep); the trajectory's time is k h.
"""
from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..fmu import fmi
from ..fmu.ssp import System
from ..model.trajectory import Trajectory, steps


class MasterError(RuntimeError):
    pass


def _outputs(inst: fmi.Instance) -> list[str]:
    return [v.name for v in inst.fmu.md.modelVariables if v.causality == "output"]


def run(system: System, *, step: float, stop_time: float | None = None,
        parameters: Mapping[str, Mapping] | None = None, record: Mapping[str, list[str]] | None = None
        ) -> Trajectory:
    """The system from its start time to stop_time (default its DefaultExperiment's) at
    the communication step `step`. parameters: {component: {name: value}} over the SSP's
    own (applied with them, in Initialization Mode). record: {component: [output, ...]},
    default every output of every FMU; signals are named `component.name`."""
    stop = system.stop_time if stop_time is None else stop_time
    if stop is None:
        raise MasterError(f"{system.name} has no DefaultExperiment stopTime: give stop_time")
    n = steps(system.start_time, stop, step)
    values = {c: dict(v) for c, v in system.parameters.items()}
    for c, v in (parameters or {}).items():
        if c not in system.fmus:
            raise ValueError(f"parameters for {c!r}, which is not a component of {system.name} ({sorted(system.fmus)})")
        values.setdefault(c, {}).update(v)
    instances = {}
    try:
        for name, path in system.fmus.items():
            instances[name] = fmi.Instance(str(path), "cs", name)
        record = record or {name: _outputs(inst) for name, inst in instances.items()}
        for name, names in record.items():
            unknown = sorted(set(names) - set(instances[name].vr))
            if unknown:
                raise ValueError(f"{name} has no variables {unknown}")
        for c in system.connections:
            for element, connector in ((c.start_element, c.start_connector), (c.end_element, c.end_connector)):
                if element not in instances or connector not in instances[element].vr:
                    raise ValueError(f"{system.name}: connection {c}: no variable {connector!r} in {element!r}")

        def read_connected() -> dict:
            """{(sink component, input): the value of its source output now}."""
            return {(c.end_element, c.end_connector):
                    float(instances[c.start_element].get([c.start_connector])[0]) for c in system.connections}

        def set_connected(pending: dict):
            for (element, connector), value in pending.items():
                instances[element].set({connector: value})

        def sample():
            return [float(v) for name, names in record.items() for v in instances[name].get(names)]

        for name, inst in instances.items():
            inst.enter_initialization_mode(system.start_time)
            inst.set(values.get(name, {}))
        pending = {}
        for _ in instances:        # ecos: the last sweep's values are read but not set
            set_connected(pending)
            pending = read_connected()
        for inst in instances.values():
            inst.exit_initialization_mode()
        set_connected(read_connected())
        rows = np.empty((n + 1, sum(len(v) for v in record.values())))
        rows[0] = sample()
        t = system.start_time
        for k in range(n):
            for name, inst in instances.items():
                try:
                    inst.do_step(t, step)
                except fmi.FMICallError as e:
                    raise MasterError(f"{name}: the step from t = {t:.6g} s by {step} s failed: {e}") from e
            t += step
            set_connected(read_connected())
            rows[k + 1] = sample()
        for inst in instances.values():
            inst.terminate()
    finally:
        for inst in instances.values():
            inst.free()
    names = [f"{name}.{v}" for name, vs in record.items() for v in vs]
    return Trajectory.from_rows(system.start_time + np.arange(n + 1) * step, names, rows)
