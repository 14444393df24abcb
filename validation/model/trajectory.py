"""What every engine returns and every consumer reads: sample times and named signals on them."""
from __future__ import annotations

import csv
from collections.abc import Mapping
from pathlib import Path

import numpy as np

TIME = "time"


class Trajectory(Mapping):
    """`time` [s] and signals of the same length, by name, in SI units.

    A mapping, so that `trajectory["time"]` and `trajectory["phi"]` read alike
    (as in FMPy's results) and a plot or a check takes any engine's run.
    `info` holds what the engine measured about the run (wall time, solver
    work): figures, not signals."""

    def __init__(self, time, signals: Mapping, info: Mapping | None = None):
        self.time = np.asarray(time, dtype=float)
        if self.time.ndim != 1 or len(self.time) == 0:
            raise ValueError(f"a trajectory's time must be a non-empty 1-D array, not of shape {self.time.shape}")
        if TIME in signals:
            raise ValueError(f"{TIME!r} is the time of the samples, not a signal")
        self.signals = {name: np.asarray(values) for name, values in signals.items()}
        for name, values in self.signals.items():
            if values.shape != self.time.shape:
                raise ValueError(f"signal {name!r} has shape {values.shape}, the time {self.time.shape}")
        self.info = dict(info or {})

    @classmethod
    def of(cls, run: Mapping) -> "Trajectory":
        """run itself, or the trajectory of a mapping with a "time" entry."""
        if isinstance(run, cls):
            return run
        if TIME not in run:
            raise ValueError(f"a trajectory needs {TIME!r}; got {sorted(run)}")
        return cls(run[TIME], {name: values for name, values in run.items() if name != TIME})

    @classmethod
    def from_rows(cls, time, names, rows, info: Mapping | None = None) -> "Trajectory":
        """From a table of samples, one row a time, one column a name."""
        rows = np.asarray(rows, dtype=float)
        return cls(time, {name: rows[:, i] for i, name in enumerate(names)}, info)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.time if name == TIME else self.signals[name]

    def __iter__(self):
        yield TIME
        yield from self.signals

    def __len__(self) -> int:
        return 1 + len(self.signals)

    def __repr__(self) -> str:
        return (f"Trajectory({len(self.time)} samples, t = {self.time[0]:g} .. {self.time[-1]:g} s, "
                f"signals {list(self.signals)})")

    def on_grid_of(self, other: "Trajectory", tolerance: float = 1e-9) -> bool:
        """The two trajectories are sampled at the same times."""
        return len(self.time) == len(other.time) and bool(np.max(np.abs(self.time - other.time)) <= tolerance)

    def every(self, dt: float, names=None) -> "Trajectory":
        """The samples at 0, dt, 2 dt, ... of a trajectory recorded on a finer, regular grid."""
        stride = int(round(dt / (self.time[1] - self.time[0])))
        time = self.time[::stride]
        if np.max(np.abs(time - np.arange(len(time)) * dt)) > 1e-9:
            raise ValueError(f"the trajectory's grid does not hold the times of a {dt:g} s grid")
        names = list(self.signals) if names is None else names
        return Trajectory(time, {name: self.signals[name][::stride] for name in names}, self.info)

    def write_csv(self, path, names=None) -> None:
        """A CSV with a `time` column and one column per signal (all by default)."""
        names = list(self.signals) if names is None else list(names)
        with open(path, "w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow([TIME] + names)
            for k, t in enumerate(self.time):
                writer.writerow([f"{t:.6f}"] + [f"{self.signals[n][k]:.12g}" for n in names])

    @classmethod
    def read_csv(cls, path, info: Mapping | None = None) -> "Trajectory":
        """A CSV with a header row whose first column is `time`. The names are read as
        written (numpy's names=True would drop the dot of `robot.phi`)."""
        with open(path, newline="") as f:
            names = next(csv.reader(f))
        if names[:1] != [TIME]:
            raise ValueError(f"{path}: the first column is {names[:1]}, expected {TIME!r}")
        data = np.loadtxt(Path(path), delimiter=",", skiprows=1, ndmin=2)
        return cls(data[:, 0], {name: data[:, i] for i, name in enumerate(names) if i > 0}, info)


def steps(start: float, stop: float, step: float) -> int:
    """The number of fixed communication steps from start to stop, or a ValueError where the
    step is not finite and positive or does not divide the run (both engines, one grid)."""
    if not (step > 0 and np.isfinite(step)):
        raise ValueError(f"step = {step!r} s: expected a finite communication step > 0")
    if not (np.isfinite(stop) and stop > start):
        raise ValueError(f"stop_time = {stop!r} s: expected a finite time after the start, {start} s")
    n = int(round((stop - start) / step))
    if n < 1 or abs(start + n * step - stop) > 1e-9 * max(1.0, abs(stop)):
        raise ValueError(f"the run from {start} s to {stop} s is not a whole number of {step} s steps")
    return n


def window(time, start: float, end: float) -> np.ndarray:
    """The samples in [start, end], a grid's rounding (1e-9 s) included."""
    time = np.asarray(time)
    return (time >= start - 1e-9) & (time <= end + 1e-9)


def amplitude(time, values, start: float, end: float) -> float:
    """Half the peak-to-peak of a signal over [start, end], in the signal's unit (the wobble
    amplitude of theta: radians), or a ValueError where no sample lies there."""
    w = window(time, start, end)
    if not w.any():
        raise ValueError(f"no samples in [{start}, {end}] s")
    x = np.asarray(values)[w]
    return float((x.max() - x.min()) / 2)
