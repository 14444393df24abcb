"""`spherical-robot identify`: parameters and start values of a robot model fitted to a measured
record, the FMU simulating (docs/identify.md).

data: reading and checking the CSV, the model-free noise estimate; simulation: the FMU run over
and over on one instance; fit: the residuals, the growing-horizon least squares, the statistics;
report: fit.json, report.md/html, the figures, identify.rrd. identify() is all of it."""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...errors import InvalidValue
from ...model.scenarios import INPUT_NAMES, parameter_defaults, state_names
from . import data, fit as fitting, report
from .fit import NOISE_REACHED, Fit, fittable, relative
from .simulation import INTERFACES, SimulationFailed, Simulator

__all__ = ["identify", "prepare", "run", "Setup", "Fit", "fittable", "relative", "INTERFACES", "NOISE_REACHED",
           "SimulationFailed"]


@dataclass
class Setup:
    """A fit's input, checked (prepare) before any FMU is built or run."""
    model: str
    record: data.Record
    unknowns: list
    signals: list
    sigma: dict
    sets: dict
    data_path: str

    def base(self) -> dict:
        """Every parameter and start value the FMU gets: the defaults, the --set values over them."""
        known = set(parameter_defaults(self.model)) | set(state_names(self.model))
        return {**parameter_defaults(self.model), **{k: v for k, v in self.sets.items() if k in known}}


#: the inputs that act through the servo's loops alone (servo = true)
SERVO_INPUTS = ("psi_dot_ref", "beta_ref")


def inert_inputs(setup: Setup) -> list[str]:
    """The record's input columns that cannot act on the model: the servo's references where it
    runs with the servo off (the FMU's default; --set servo=true runs the paper's loops on them)."""
    if setup.sets.get("servo", parameter_defaults(setup.model)["servo"]):
        return []
    return [n for n in SERVO_INPUTS if n in setup.record.inputs and np.any(setup.record.inputs[n] != 0.0)]


def prepare(model: str, data_path, fit, *, signals=None, sigma: dict | None = None, sets: dict | None = None) -> Setup:
    """The fit's input checked: the model (key or --model value), the record, the names to fit,
    the signals, the weights, the values set. Bad input raises InvalidValue naming it."""
    from ...codegen import variables
    model = variables.model(model).key
    sets = fitting.check_values(model, dict(sets or {}))
    unknown = fitting.unknowns(model, list(fit), sets)
    record = data.read_csv(data_path, model)
    signals = list(record.measured) if not signals else list(signals)
    for s in signals:
        if s not in record.measured:
            raise InvalidValue("signals", s, f"a measured column of {data_path}: {', '.join(record.measured)}")
    if len(set(signals)) != len(signals):
        raise InvalidValue("signals", ",".join(signals), "each signal once")
    sigma = dict(sigma or {})
    for s, v in sigma.items():
        if s not in signals:
            raise InvalidValue("sigma", f"{s}={v}", f"a signal of the fit: {', '.join(signals)}")
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise InvalidValue("sigma", f"{s}={v}", "a standard deviation > 0 in SI units")
    both = [n for n in INPUT_NAMES if n in sets and n in record.inputs]
    if both:
        raise InvalidValue("set", both[0], f"an input the data do not hold; {data_path} has a column {both[0]}")
    p = len(unknown)
    if record.samples * len(signals) <= p:
        raise InvalidValue("data", str(data_path), f"more measured values than fitted unknowns ({p}); the record "
                                                   f"has {record.samples} samples of {len(signals)} signal(s)")
    fitting.check_weights(record, signals, sigma)
    return Setup(model, record, unknown, signals, sigma, sets, str(data_path))


def run(setup: Setup, fmu_path, *, interface: str = "cs", out=None, progress=None) -> Fit:
    """The fit of a prepared setup, fmu_path's FMU (of the setup's model) simulating through
    `interface` ("cs" or "me"); out: a folder for fit.json, report.md, report.html, the figures
    and identify.rrd; progress(fraction, detail)."""
    from ...engines import fmu as fmu_engine
    if interface not in INTERFACES:
        raise InvalidValue("interface", interface, f"one of {', '.join(INTERFACES)}")
    held = fmu_engine.model_of(fmu_path)
    if held != setup.model:
        raise InvalidValue("fmu", str(fmu_path), f"an FMU of the model {setup.model}; it holds {held}")
    inputs = setup.record.input_rows(setup.sets)
    with Simulator(fmu_path, setup.record.time, inputs, setup.signals, setup.base(), interface) as sim:
        result = fitting.fit(sim, setup.record, setup.signals, setup.unknowns, setup.model, setup.sigma, progress)
    if out is not None:
        report.write(result, out, {"data": setup.data_path, "fmu": Path(fmu_path).name, "interface": interface})
    return result


def identify(fmu_path, data_path, fit, *, signals=None, sigma: dict | None = None, sets: dict | None = None,
             interface: str = "cs", out=None, progress=None) -> Fit:
    """prepare() and run(): fit `fit` (names of parameters and start values) to the record in
    data_path (a CSV, see data.read_csv), fmu_path's FMU simulating.

    signals: the measured columns to fit (default: every one the CSV has); sigma: {signal:
    standard deviation in SI} (default: estimated); sets: parameters, start values and
    constant inputs (NAME: value) that differ from the defaults, the fit's initial values too."""
    from ...engines import fmu as fmu_engine
    setup = prepare(fmu_engine.model_of(fmu_path), data_path, fit, signals=signals, sigma=sigma, sets=sets)
    return run(setup, fmu_path, interface=interface, out=out, progress=progress)
