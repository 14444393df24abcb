"""The measured record a fit reads: a CSV with a `time` column, measured outputs and the inputs
that were applied, all SI with the variable table's names, checked before anything runs; and
the model-free noise estimate that weights the first fit.

Every problem is an InvalidValue naming the file and what was expected: an unknown column, a
time that does not increase, a value that is not finite, an empty file."""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...codegen import variables
from ...errors import InvalidValue
from ...model.scenarios import INPUT_NAMES
from ...model.trajectory import TIME

# The noise estimate: the 4th difference of a signal sampled well above its bandwidth is its
# noise (the smooth part: (2 pi f dt)^4 of it, 6e-5 for a 1.5 Hz wobble at 100 Hz), with the
# variance of white noise multiplied by C(8, 4) = 70; the median absolute deviation (x 1.4826
# for a Gaussian) ignores the samples at an input step, where the smooth part does not vanish.
DIFFERENCE_ORDER = 4
DIFFERENCE_GAIN = math.comb(2 * DIFFERENCE_ORDER, DIFFERENCE_ORDER)
MAD_TO_SIGMA = 1.4826


def outputs(model: str) -> list[str]:
    """The model's outputs (what can be measured), in the variable table's order."""
    return [v.name for v in variables.model(model).variables if v.causality == "output"]


@dataclass
class Record:
    """time [s] (increasing), measured outputs and applied inputs on it, by name, SI."""
    path: str
    time: np.ndarray
    measured: dict
    inputs: dict

    @property
    def samples(self) -> int:
        return len(self.time)

    def input_rows(self, given: dict | None = None) -> np.ndarray:
        """The inputs (INPUT_NAMES order) at each sample, held until the next one: the
        column where the CSV has one, else the value given (--set), else 0."""
        given = given or {}
        return np.column_stack([self.inputs.get(n, np.full(self.samples, float(given.get(n, 0.0))))
                                for n in INPUT_NAMES])


def _bad(path, expected: str) -> InvalidValue:
    return InvalidValue("data", str(path), expected)


def read_csv(path, model: str) -> Record:
    """The record in path for the model (its key or --model value), checked."""
    path = Path(path)
    key = variables.model(model).key
    try:
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
    except OSError as e:
        raise _bad(path, f"a readable CSV file ({e.strerror})") from None
    if not rows or not rows[0]:
        raise _bad(path, "a CSV whose first row names the columns, `time` first")
    header = [h.strip() for h in rows[0]]
    if header[0] != TIME:
        raise _bad(path, f"`{TIME}` as the first column, not {header[0]!r}")
    known_outputs, known = outputs(key), set(outputs(key)) | set(INPUT_NAMES)
    for name in header[1:]:
        if name not in known:
            raise _bad(path, f"columns named after outputs or inputs of the model {variables.name_of(key)}; "
                             f"{name!r} is neither (outputs: {', '.join(known_outputs)}; inputs: "
                             f"{', '.join(INPUT_NAMES)})")
    repeated = sorted({n for n in header if header.count(n) > 1})
    if repeated:
        raise _bad(path, f"each column once; {', '.join(repeated)} appears more than once")
    body = [r for r in rows[1:] if any(c.strip() for c in r)]
    if not body:
        raise _bad(path, "samples below the header; the file has none")
    values = np.empty((len(body), len(header)))
    for i, row in enumerate(body):
        line = i + 2      # the header is line 1
        if len(row) != len(header):
            raise _bad(path, f"{len(header)} values a row, as the header has; line {line} has {len(row)}")
        for j, text in enumerate(row):
            try:
                values[i, j] = float(text)
            except ValueError:
                raise _bad(path, f"numbers; line {line}, column {header[j]} holds {text!r}") from None
    bad = ~np.isfinite(values)
    if bad.any():
        i, j = map(int, np.argwhere(bad)[0])
        raise _bad(path, f"finite values; line {i + 2}, column {header[j]} is {values[i, j]!r} "
                         f"({int(bad.sum())} such values in all)")
    time = values[:, 0]
    steps = np.diff(time)
    if (steps <= 0).any():
        i = int(np.flatnonzero(steps <= 0)[0]) + 1
        raise _bad(path, f"time increasing from row to row; line {i + 2} has t = {time[i]!r} s after "
                         f"t = {time[i - 1]!r} s")
    measured = {n: values[:, j] for j, n in enumerate(header) if j and n in known_outputs}
    inputs = {n: values[:, j] for j, n in enumerate(header) if j and n in INPUT_NAMES}
    if not measured:
        raise _bad(path, f"at least one measured output of the model {variables.name_of(key)} "
                         f"({', '.join(known_outputs)}); the file has only {', '.join(header)}")
    return Record(str(path), time, measured, inputs)


def noise(values) -> float:
    """An estimate of a signal's measurement noise (standard deviation, its unit) from the
    signal alone: the robust spread of its 4th differences (see DIFFERENCE_ORDER); 0 for a
    signal too short to tell or without noise."""
    d = np.diff(np.asarray(values, float), DIFFERENCE_ORDER)
    if len(d) < 2:
        return 0.0
    return float(MAD_TO_SIGMA * np.median(np.abs(d - np.median(d))) / math.sqrt(DIFFERENCE_GAIN))
