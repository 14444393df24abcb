"""`crosscheck --explain NAME,...`: which values of the named parameters (or start values) would
make the FMU follow MuJoCo's reference, and whether they bring every judged discrepancy within
its tolerance.

The cross-check's reference (MuJoCo extrapolated to a zero step) is the record, its judged
signals the measurements, each weighted by its tolerance; the fit starts from the parameters the
FMU ran with. A discrepancy that a parameter explains is a robot the two sides describe
differently (`--mujoco-set m_P=1.1` is found again as m_P = 1.1); one that no parameter explains
is a difference of the models or of the engines."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...errors import InvalidValue
from ...model.scenarios import INPUT_NAMES, Scenario, state_names
from ...model.trajectory import Trajectory
from . import fit as fitting, report
from .data import Record
from .simulation import Simulator


@dataclass
class Explanation:
    fit: fitting.Fit
    tolerances: dict        # {signal: tolerance, SI}
    before: dict            # {signal: max |MuJoCo - FMU|} at the values the FMU ran with
    after: dict             # the same with the fitted values

    @property
    def explained(self) -> bool:
        """Every judged discrepancy within its tolerance with the fitted values."""
        return all(self.after[s] <= tol for s, tol in self.tolerances.items())

    def to_dict(self) -> dict:
        return {"explained": self.explained, "tolerances": self.tolerances, "max_abs_before": self.before,
                "max_abs_after": self.after}


def check_names(model: str, names) -> list:
    """The names --explain takes (those --fit does), as InvalidValues of --explain."""
    try:
        return fitting.unknowns(model, list(names), {})
    except InvalidValue as e:
        raise InvalidValue("explain", e.value, e.expected) from None


def explain(fmu_path, model: str, scenario: Scenario, params: dict, reference: Trajectory, names,
            tolerances: dict, *, out=None, progress=None) -> Explanation:
    """Fit `names` of the FMU (its model's key) to the reference run of the scenario, the FMU
    starting from the scenario's parameters with params over them; tolerances: {signal: SI},
    the signals judged and their weights. out: the fit's files (as identify writes them)."""
    values = scenario.with_parameters(params, model=model)
    signals = [s for s in tolerances if s in reference.signals]
    base = {**values, **{k: v for k, v in scenario.initial.items() if k in state_names(model)}}
    unknown = fitting.unknowns(model, list(names), base)
    time = reference.time
    inputs = {n: np.array([scenario.inputs_at(t)[n] for t in time]) for n in INPUT_NAMES}
    record = Record("the cross-check's MuJoCo reference", time, {s: np.asarray(reference[s]) for s in signals},
                    inputs)
    with Simulator(fmu_path, time, record.input_rows(), signals, base) as sim:
        result = fitting.fit(sim, record, signals, unknown, model, {s: tolerances[s] for s in signals}, progress)
    def worst(run):
        d = result.difference(run)
        return {s: float(np.max(np.abs(d[:, j]))) for j, s in enumerate(signals)}
    explanation = Explanation(result, {s: float(tolerances[s]) for s in signals}, worst(result.initial_run),
                              worst(result.fitted_run))
    if out is not None:
        report.write(result, out, {"data": record.path, "fmu": Path(fmu_path).name, "interface": "cs",
                                   **explanation.to_dict()})
    return explanation
