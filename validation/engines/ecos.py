"""The FMU in ecos, a second, independent co-simulation engine (the C++ engine of the
`ecospy` package, its own FMI importer fmi4c): a scenario at a fixed communication step,
returned as the same Trajectory as engines.fmu.simulate_cs.

How ecos runs it (ecos 0.7.2, read from its sources): `init` enters Initialization Mode,
sets the parameter set, exits; each `step` then sets what was set since the last step,
calls DoStep(t, h) with t accumulated as t += h, and reads the outputs it was asked for
into a cache that `get_real` answers from. The inputs of a scenario are set before the
step that starts at their switch, as engines.fmu does. ecos discards the status of
DoStep and reports an unknown name in a parameter set only as a log warning, so this
engine checks both itself: every name against the modelDescription, and after every
step the FMU's `time` (a refused step leaves it behind)."""
from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path

import fmpy
import numpy as np

from ..codegen import variables
from ..fmu import ssp
from ..model.scenarios import Scenario
from ..model.trajectory import Trajectory, steps
from .contract import Target, on_samples, step_of
from .fmu import model_of, output_names, target_fmu

INSTANCE = "robot"
# the Debian package of the runtime that ecos's library links to (libtbb.so.12)
RUNTIME_PACKAGE = "libtbb12"


class EcosUnavailable(RuntimeError):
    """ecospy is not installed or its library cannot be loaded."""


class EcosRunError(RuntimeError):
    pass


def ecospy():
    """The ecospy module, or EcosUnavailable saying what to install."""
    try:
        import ecospy as module
    except ModuleNotFoundError as e:
        raise EcosUnavailable("the ecos engine needs the Python package ecospy: pip install ecospy") from e
    except OSError as e:       # its libecosc.so links libtbb.so.12
        raise EcosUnavailable(f"ecospy's library does not load ({e}): apt-get install {RUNTIME_PACKAGE}") from e
    return module


def identifier(instance: str, name: str) -> str:
    """ecos names a variable `instance::name`."""
    return f"{instance}::{name}"


def check_names(fmu_path, names) -> None:
    """Raise naming each variable that the FMU does not have (ecos would only warn)."""
    known = {v.name for v in fmpy.read_model_description(str(fmu_path)).modelVariables}
    unknown = sorted(set(names) - known)
    if unknown:
        raise ValueError(f"{Path(fmu_path).name} has no variables {unknown}")


def parameter_set(values: Mapping[str, Mapping]) -> dict:
    """{instance: {name: value}} as ecos's parameter set: booleans stay booleans, the
    rest are reals (ecos would take a Python int as an Integer)."""
    return {identifier(inst, name): (v if isinstance(v, bool) else float(v))
            for inst, named in values.items() for name, v in named.items()}


def run(sim, n: int, step: float, record: Mapping[str, list[str]], *, start_time: float = 0.0,
        before_step: Callable[[int], None] | None = None, clock: Mapping[str, str] | None = None,
        qualified: bool = True) -> Trajectory:
    """Step an initialized EcosSimulation n times, calling before_step(k) before step k
    (from k h to (k + 1) h), and record the outputs {instance: [name, ...]} at each
    communication point; a signal is named `instance.name` (qualified) or `name`.
    clock: {instance: name of a variable that holds the instance's time}, checked after
    each step (ecos does not report a refused step)."""
    ids = [(inst, name) for inst, names in record.items() for name in names]
    label = (lambda inst, name: f"{inst}.{name}") if qualified else (lambda inst, name: name)
    # a Boolean (the saturation flags) through its own getter, recorded as 0.0 and 1.0
    booleans = {v.name for m in variables.FMUS.values() for v in m.variables if v.type == "Boolean"}
    get = sim.get_real
    readers = [(identifier(inst, name), sim.get_bool if name in booleans else get) for inst, name in ids]

    def get_all():
        return [float(read(key)) for key, read in readers]
    clocks = [(inst, identifier(inst, name)) for inst, name in (clock or {}).items()]
    rows = np.empty((n + 1, len(readers)))
    rows[0] = get_all()
    for k in range(n):
        if before_step is not None:
            before_step(k)
        sim.step()
        expected = start_time + (k + 1) * step
        for inst, key in clocks:
            t = get(key)
            if not abs(t - expected) <= 1e-9 * max(1.0, expected):
                raise EcosRunError(f"ecos: {inst} did not complete the step to t = {expected:.6g} s "
                                   f"(its time is {t!r} s): the FMU refused it; run it in FMPy to see why")
        rows[k + 1] = get_all()
    return Trajectory.from_rows(start_time + np.arange(n + 1) * step, [label(*i) for i in ids], rows)


def simulate(fmu_path, scenario: Scenario, params: dict | None = None, *, step=0.01,
             outputs=None) -> Trajectory:
    """The scenario in ecos at a fixed communication step (switch times on the grid).
    outputs: default every output of the FMU's model."""
    ecos = ecospy()
    model = model_of(fmu_path)
    outputs = output_names(model) if outputs is None else list(outputs)
    scenario.check_grid(step)
    n = int(round(scenario.t_end / step))
    start = scenario.with_parameters(params or {}, model=model)
    start.update(scenario.initial)
    start.update(scenario.inputs_at(0.0))
    check_names(fmu_path, [*start, *outputs, "time"])
    structure = ecos.EcosSimulationStructure()
    structure.add_model(INSTANCE, str(Path(fmu_path).resolve()))
    structure.add_parameter_set("start", parameter_set({INSTANCE: start}))
    sim = ecos.EcosSimulation(structure=structure, step_size=step)
    switch_steps = {int(round(ts / step)) for ts in scenario.switch_times()}

    def set_inputs(k):
        if k in switch_steps:
            for name, value in scenario.inputs_at(k * step).items():
                sim.set_real(identifier(INSTANCE, name), float(value))

    try:
        if not sim.init(parameter_set="start"):
            raise EcosRunError(f"ecos could not initialize {fmu_path}: {ecos.EcosLib.get_last_error()}")
        trajectory = run(sim, n, step, {INSTANCE: outputs}, before_step=set_inputs, clock={INSTANCE: "time"},
                         qualified=False)
        sim.terminate()
    finally:
        sim.free()
        structure.free()
    return trajectory


def run_scenario(target: Target, scenario: Scenario, params: dict | None = None, *, sample_dt: float,
                 step: float | None = None, **options) -> Trajectory:
    """The engine contract (engines.contract) of simulate: the Target's FMU in ecos at the
    communication step `step` (default sample_dt; it must divide sample_dt), on the
    sample grid. options: simulate's outputs."""
    step = step_of(step, sample_dt)
    return on_samples(simulate(target_fmu(target, "ecos"), scenario, params, step=step, **options), step, sample_dt)


def simulate_ssp(ssp_path, *, step: float, stop_time: float | None = None,
                 record: Mapping[str, list[str]] | None = None) -> Trajectory:
    """An SSP package as ecos loads it (its own SSP reader), at the fixed step `step`, from
    the DefaultExperiment's start to stop_time (default its stopTime), its parameter set
    applied in Initialization Mode. record: {component: [output, ...]}, default every output
    of every FMU; signals are named `component.name`, as master.run names them."""
    ecos = ecospy()
    with ssp.read(ssp_path) as system:
        stop = system.stop_time if stop_time is None else stop_time
        if stop is None:
            raise ValueError(f"{ssp_path} has no DefaultExperiment stopTime: give stop_time")
        if len(system.parameter_sets) > 1:
            raise ValueError(f"{ssp_path} binds parameter sets {list(system.parameter_sets)}; ecos applies one")
        if record is None:
            record = {c: output_names(model_of(path)) for c, path in system.fmus.items()}
        for c, names in record.items():
            check_names(system.fmus[c], [*names, "time"])
        components, start = list(system.fmus), system.start_time
        parameter_set = system.parameter_sets[0] if system.parameter_sets else None
    n = steps(start, stop, step)
    # ecos unpacks the package under the temporary folder and leaves it there: give it one of
    # ours for the run, removed after
    unpacked = tempfile.mkdtemp(prefix="sr-ecos-")
    saved = os.environ.get("TMPDIR")
    os.environ["TMPDIR"] = unpacked
    try:
        sim = ecos.EcosSimulation(step_size=step, ssp_path=str(Path(ssp_path).resolve()))
        try:
            if not sim.init(start, parameter_set):
                raise EcosRunError(f"ecos could not initialize {ssp_path}: {ecos.EcosLib.get_last_error()}")
            trajectory = run(sim, n, step, record, start_time=start, clock={c: "time" for c in components})
            sim.terminate()
        finally:
            sim.free()
    finally:
        if saved is None:
            os.environ.pop("TMPDIR", None)
        else:
            os.environ["TMPDIR"] = saved
        shutil.rmtree(unpacked, ignore_errors=True)
    return trajectory
