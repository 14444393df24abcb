"""Weighted nonlinear least squares of parameters and start values to a record, the FMU
simulating; the standard errors, correlations and identifiability at the optimum.

The residual of signal s at sample k is (y_s(t_k) - measured_s(t_k)) / sigma_s (an angle's
difference wrapped to half a turn either way: a heading measured in (-180, 180] deg is the FMU's
continuous phi). The fit starts from the defaults (or --set), where the wobble's phase over a
long record is far from the data's: minimised over the whole record at once it meets the local
minima where the phase has slipped by whole periods. So the fit grows its horizon: a stage
fits the record up to WINDOW past the time where the model at the current estimate leaves the
data (its weighted residual, smoothed, above DEPARTURE); the next stage starts from that
estimate and looks again; the last stage is the whole record, once the model follows the data
to its end. Each stage starts with the wobble's phase in its basin. The stages before the last
pull weakly towards the initial values (PRIOR_WIDTH): where a short record cannot tell the
unknowns apart they stay near the start, not at a bound.

Weights: sigma_s as given (--sigma), else estimated: first from the signal's own noise
(data.noise, model-free), then from the residuals at the optimum (their RMS, with the degrees of
freedom counted), refitting while an estimate moves by more than REWEIGHT_TOLERANCE.

Statistics at the optimum: the Jacobian J of the weighted residuals over the whole record, the
residual variance s^2 = |r|^2 / (N - p), the covariance s^2 (J^T J)^-1 (a pseudo-inverse where J
is rank-deficient), standard errors and correlations from it. A parameter is not identifiable
where the data cannot separate it: it takes part in the direction of a tiny singular value of
J with its columns scaled to relative changes, or correlates with another beyond
MAX_CORRELATION, or its relative standard error exceeds MAX_RELATIVE_STD."""
from __future__ import annotations

import math
import time as clock
from collections import OrderedDict
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy.optimize import least_squares

from ...codegen import variables
from ...errors import InvalidValue
from ...model.scenarios import INPUT_NAMES, parameter_defaults, state_names
from .data import Record, noise
from .simulation import SimulationFailed, Simulator

WINDOW = 1.0                # s past a departure: each stage sees about a wobble period more
DEPARTURE = 5.0             # the RMS weighted residual (in sigmas) where a model has left the data
SMOOTHING = 0.1             # s: the residual's RMS is averaged over this before it is compared
PRIOR_WIDTH = 1.0           # the early stages' pull to the initial values: a change by the initial
                            # value costs as much as one sample one sigma off
FIRST_STEP = 0.1            # the first stage's first move: a tenth of each initial value
FD_STEP = 1e-5              # relative forward-difference step: the FMU's outputs are smooth at it
                            # (the quotient is within 3e-4 of the derivative, docs/identify.md)
STAGE_EVALUATIONS = 30      # least_squares' runs per stage before it moves on
STAGE_XTOL, FINAL_XTOL = 1e-2, 1e-4     # a stage ends at a step this small against its standard errors
STAGE_FTOL, FINAL_FTOL = 1e-4, 1e-8     # or a cost this little lower (relative)
REWEIGHT_TOLERANCE = 0.1    # refit while an estimated sigma moves by more than this fraction
MAX_REWEIGHTS = 3
NOISE_REACHED = 1.5         # a residual RMS above this many times the data's noise: the fit has not
                            # explained the data (a local minimum, or a model that does not describe them)
MAX_CORRELATION = 0.99
MAX_RELATIVE_STD = 0.5
TINY_SINGULAR_VALUE = 1e-8  # of the relative-scaled Jacobian, against its largest: numerically singular
IN_DIRECTION = 0.3          # a parameter takes part in a singular direction with this share of it
NOT_FITTABLE = {"rtol": "the solver's tolerance, not a property of the robot"}


@dataclass
class Unknown:
    """One fitted value: a parameter or a state's start value."""
    name: str
    kind: str               # "parameter" | "start value"
    unit: str
    initial: float
    lower: float = -math.inf
    upper: float = math.inf

    @property
    def scale(self) -> float:
        """Its size, for steps: the initial value, 1 (SI) where that is 0."""
        return abs(self.initial) or 1.0


def relative(std: float, x: float, u: Unknown) -> float:
    """A standard error relative to the estimate; to the initial value (or 1 in SI) where the
    estimate is 0, so that a value known to be near 0 is not taken for an unknown one."""
    return float(std) / (abs(float(x)) if x else u.scale)


def range_text(v: variables.Var) -> str:
    """The variable table's range of a variable, as a condition: `m_H >= 1e-06 kg`, `rtol in
    [1e-12, 0.1] 1` (its bounds are accepted values)."""
    lo, hi = v.min, v.max
    if lo is not None and hi is not None:
        return f"{v.name} in [{lo:g}, {hi:g}] {v.unit}"
    if lo is not None:
        return f"{v.name} >= {lo:g} {v.unit}"
    if hi is not None:
        return f"{v.name} <= {hi:g} {v.unit}"
    return f"{v.name} a finite number in {v.unit}"


def in_range(v: variables.Var, value: float) -> bool:
    if not math.isfinite(value):
        return False
    if v.min is not None and value < v.min:
        return False
    return not (v.max is not None and value > v.max)


def check_values(model: str, values: dict) -> dict:
    """values (--set: parameters, start values, constant inputs) checked against the variable
    table: known names, numbers in the table's range."""
    table = variables.model(model)
    known = list(parameter_defaults(model)) + state_names(model) + INPUT_NAMES
    out = {}
    for name, value in values.items():
        if name not in known:
            raise InvalidValue("set", name, f"a parameter, state or input of the model {variables.name_of(table.key)} "
                                            f"({', '.join(known)})")
        v = table.by_name[name]
        if v.type == "Boolean":
            out[name] = bool(value)
            continue
        value = float(value)
        if not in_range(v, value):
            raise InvalidValue("set", f"{name}={value:g}", f"{range_text(v)} (the variable table's range)")
        out[name] = value
    return out


def fittable(model: str) -> list[str]:
    """What --fit takes: the Float64 parameters of the table (NOT_FITTABLE aside), then the
    states' start values."""
    table = variables.model(model)
    return ([v.name for v in table.slot_members("parameter") if v.type == "Float64" and v.name not in NOT_FITTABLE]
            + state_names(model))


def unknowns(model: str, names, given: dict) -> list[Unknown]:
    """The values to fit, by name; initial: given (checked with check_values) or the table's start."""
    table = variables.model(model)
    allowed = fittable(model)
    if not names:
        raise InvalidValue("fit", "", f"one or more of {', '.join(allowed)}")
    out = []
    for name in names:
        if name in NOT_FITTABLE:
            raise InvalidValue("fit", name, f"a property of the robot; {name} is {NOT_FITTABLE[name]}")
        if name not in allowed:
            why = " (servo is a Boolean switch)" if name == "servo" else ""
            raise InvalidValue("fit", name, f"a parameter or start value of the model {variables.name_of(table.key)}"
                                            f"{why}: {', '.join(allowed)}")
        if any(u.name == name for u in out):
            raise InvalidValue("fit", name, "each name once")
        v = table.by_name[name]
        kind = "start value" if name in state_names(model) else "parameter"
        out.append(Unknown(name, kind, v.unit, float(given.get(name, v.start)),
                           -math.inf if v.min is None else v.min, math.inf if v.max is None else v.max))
    return out


def _wrap(d: np.ndarray) -> np.ndarray:
    return (d + math.pi) % (2 * math.pi) - math.pi


@dataclass
class Stage:
    horizon: float          # s from the record's start
    samples: int
    iterations: int         # least_squares' Jacobians
    evaluations: int        # its residual evaluations (runs), rejected steps included
    cost: float             # half the sum of squared weighted residuals at its end
    reweighted: bool = False


@dataclass
class Fit:
    """The result: estimates and their statistics, the runs it compares, how it got there."""
    model: str
    unknowns: list
    estimate: np.ndarray
    std: np.ndarray
    correlation: np.ndarray
    singular_values: np.ndarray      # of the relative-scaled Jacobian, largest first
    reasons: dict                    # {name: why it is not identifiable}
    signals: list
    sigma: dict                      # {signal: (value, "given" | "estimated")}
    noise: dict                      # {signal: the model-free noise estimate}
    residual_rms: dict               # {signal: RMS of y - measured, SI}
    chi2_per_dof: float
    stages: list
    iterations: int
    simulations: int
    wall_s: float
    time: np.ndarray = field(repr=False, default=None)
    measured: np.ndarray = field(repr=False, default=None)
    initial_run: np.ndarray = field(repr=False, default=None)
    fitted_run: np.ndarray = field(repr=False, default=None)
    residuals: np.ndarray = field(repr=False, default=None)     # fitted - measured, angles wrapped

    @property
    def names(self) -> list[str]:
        return [u.name for u in self.unknowns]

    def difference(self, run: np.ndarray) -> np.ndarray:
        """run - measured, angles wrapped (run: rows of the signals at the samples)."""
        table = variables.model(self.model).by_name
        d = np.asarray(run, float) - self.measured[:len(run)]
        angle = [j for j, s in enumerate(self.signals) if table[s].unit == "rad"]
        d[:, angle] = _wrap(d[:, angle])
        return d

    def residual_over_noise(self) -> dict:
        """{signal: residual RMS / the noise estimated from the data alone}: near 1 where the model
        explains the data down to their noise (None where the data show no noise)."""
        return {s: _number(self.residual_rms[s] / self.noise[s]) if self.noise[s] else None for s in self.signals}

    def unexplained(self) -> list[str]:
        """The signals whose residuals stay above NOISE_REACHED times their noise."""
        return [s for s, v in self.residual_over_noise().items() if v is not None and v > NOISE_REACHED]

    def values(self) -> dict:
        return dict(zip(self.names, map(float, self.estimate)))

    def to_dict(self) -> dict:
        n = self.names
        return {
            "model": variables.name_of(self.model),
            "parameters": {u.name: {"estimate": float(x), "std": _number(s), "initial": u.initial, "unit": u.unit,
                                    "kind": u.kind, "relative_std": _number(relative(s, x, u)),
                                    "identifiable": u.name not in self.reasons,
                                    **({"reason": self.reasons[u.name]} if u.name in self.reasons else {})}
                           for u, x, s in zip(self.unknowns, self.estimate, self.std)},
            "correlation": {a: {b: _number(self.correlation[i, j]) for j, b in enumerate(n)}
                            for i, a in enumerate(n)},
            "residual_rms": {s: float(v) for s, v in self.residual_rms.items()},
            "not_identifiable": [name for name in n if name in self.reasons],
            "not_identifiable_reasons": dict(self.reasons),
            "iterations": self.iterations,
            "simulations": self.simulations,
            "wall_s": self.wall_s,
            "sigma": {s: {"value": float(v), "source": src} for s, (v, src) in self.sigma.items()},
            "residual_over_noise": self.residual_over_noise(),
            "unexplained": self.unexplained(),
            "chi2_per_dof": self.chi2_per_dof,
            "singular_values": [float(v) for v in self.singular_values],
            "samples": int(len(self.time)), "signals": list(self.signals),
            "stages": [asdict(s) for s in self.stages],
        }


def _number(v):
    """A float for JSON; None for what is not finite (JSON has no NaN)."""
    v = float(v)
    return v if math.isfinite(v) else None


class Problem:
    """The weighted residuals of the unknowns over the first n samples, and their Jacobian;
    the last few runs kept (least_squares asks for the residuals and then the Jacobian at the
    same point, the statistics for the whole record at the optimum)."""
    KEEP = 8

    def __init__(self, sim: Simulator, record: Record, signals, sigma, unknown: list[Unknown], model: str):
        self.sim, self.unknowns = sim, unknown
        self.measured = np.column_stack([record.measured[s] for s in signals])
        table = variables.model(model)
        self.angle = np.array([table.by_name[s].unit == "rad" for s in signals])
        self.sigma = np.asarray(sigma, float)
        self.n = len(record.time)
        self._runs: OrderedDict = OrderedDict()

    def values(self, x) -> dict:
        return {u.name: float(v) for u, v in zip(self.unknowns, x)}

    def run(self, x, n: int | None = None) -> np.ndarray | None:
        """The outputs over the first n samples (self.n by default), None where the FMU refuses."""
        n = self.n if n is None else n
        key = tuple(np.asarray(x, float))
        held = self._runs.get(key)
        if held is None or (held is not False and len(held) < n):
            try:
                held = self.sim.run(self.values(x), n)
            except SimulationFailed:
                held = False
            self._runs[key] = held
            while len(self._runs) > self.KEEP:
                self._runs.popitem(last=False)
        return None if held is False else held[:n]

    def difference(self, y: np.ndarray) -> np.ndarray:
        """y - measured over y's samples, angles wrapped."""
        d = y - self.measured[:len(y)]
        d[:, self.angle] = _wrap(d[:, self.angle])
        return d

    def residuals(self, x) -> np.ndarray:
        """The weighted residuals over the first n samples, NaN where the FMU refuses the run
        (least_squares then shrinks its step)."""
        y = self.run(x)
        if y is None:
            return np.full(self.n * len(self.sigma), np.nan)
        return (self.difference(y) / self.sigma).ravel()

    def jacobian(self, x) -> np.ndarray:
        """Forward differences, one run per unknown; backwards where the forward run is out of
        bounds or refused."""
        x = np.asarray(x, float)
        r0 = self.residuals(x)
        J = np.empty((len(r0), len(x)))
        for i, u in enumerate(self.unknowns):
            h = FD_STEP * max(abs(x[i]), u.scale)
            for step in (h, -h):
                xi = x.copy()
                xi[i] += step
                if not u.lower < xi[i] < u.upper:
                    continue
                r = self.residuals(xi)
                if np.all(np.isfinite(r)):
                    J[:, i] = (r - r0) / step
                    break
            else:
                raise SimulationFailed(f"the FMU refuses every run near {u.name} = {x[i]:.6g} {u.unit}: "
                                       "no finite difference")
        return J


def departure(problem: Problem, x, time: np.ndarray, after: float | None = None) -> float | None:
    """The first time (after `after`, if given) the model at x leaves the data: where the RMS of
    the weighted residuals over the signals, averaged over SMOOTHING, first exceeds DEPARTURE;
    None where it never does."""
    y = problem.run(x, len(time))
    if y is None:
        why = problem.sim.messages[-1] if problem.sim.messages else "it refused the run"
        raise SimulationFailed(f"the FMU cannot run the record at {_named(problem.values(x))}: {why}")
    e = np.sqrt(np.mean((problem.difference(y) / problem.sigma) ** 2, axis=1))
    dt = float(np.median(np.diff(time))) if len(time) > 1 else 1.0
    width = max(1, int(round(SMOOTHING / dt)))
    smooth = np.convolve(e, np.ones(width) / width, mode="same")
    k = np.flatnonzero((smooth > DEPARTURE) & (time > (-math.inf if after is None else after + 1e-9)))
    return float(time[k[0]]) if len(k) else None


def _named(values: dict) -> str:
    return ", ".join(f"{k} = {v:.6g}" for k, v in values.items())


def check_weights(record: Record, signals, sigma_given: dict) -> dict:
    """{signal: its noise estimated from the data alone}, or an InvalidValue for a signal whose
    weight neither --sigma nor the data can give (constant and without noise)."""
    noise_of = {s: noise(record.measured[s]) for s in signals}
    for s in signals:
        if s not in sigma_given and not noise_of[s] and not np.ptp(record.measured[s]):
            raise InvalidValue("sigma", s, f"a value for {s}: its data are constant and show no noise, so nothing "
                                           "in them says how much a residual weighs")
    return noise_of


def _floor(sigma: float, values) -> float:
    """A noise of 0 (exact data) would weigh the signal infinitely: at least 1e-9 of its range."""
    return max(sigma, 1e-9 * float(np.ptp(values)), 1e-300)


def fit(sim: Simulator, record: Record, signals: list, unknown: list[Unknown], model: str,
        sigma_given: dict | None = None, progress=None) -> Fit:
    """Fit the unknowns to the record's signals, sim running the FMU. progress(fraction, detail)
    if given."""
    started = clock.perf_counter()
    sigma_given = dict(sigma_given or {})
    p, time = len(unknown), record.time
    t0, t_end = float(time[0]), float(time[-1])
    noise_of = check_weights(record, signals, sigma_given)
    sigma = {s: (float(sigma_given[s]), "given") if s in sigma_given else
             (_floor(noise_of[s], record.measured[s]), "estimated") for s in signals}
    problem = Problem(sim, record, signals, [sigma[s][0] for s in signals], unknown, model)
    x0 = np.array([u.initial for u in unknown])
    x = x0.copy()
    lower, upper = np.array([u.lower for u in unknown]), np.array([u.upper for u in unknown])
    prior_scale = PRIOR_WIDTH * np.array([u.scale for u in unknown])
    step = FIRST_STEP * np.array([u.scale for u in unknown])
    stages, iterations = [], 0
    initial_run = problem.run(x0, len(time))
    if initial_run is None:
        why = sim.messages[-1] if sim.messages else "it refused the run"
        raise InvalidValue("set", _named(problem.values(x0)), f"values the FMU runs the record with ({why})")

    def run_stage(horizon: float, final: bool, reweighted=False):
        """least_squares over the samples up to horizon, from x, in z = (x - x_start) / step:
        its first trust region (radius 1 at z = 0) is a move of `step`, the last stage's
        standard errors (with a fixed scale x itself sets the first radius: at the precision of
        these data, steps rejected one after the other, a run each)."""
        nonlocal x, iterations, step
        problem.n = max(int(np.searchsorted(time, horizon + 1e-9)), min(len(time), p // len(signals) + 2))
        if progress:
            progress(0.95 * (horizon - t0) / (t_end - t0), f"horizon {horizon - t0:.3g} of {t_end - t0:.3g} s, "
                                                            f"{iterations} iterations")
        start = x.copy()

        def fun(z):
            xz = start + z * step
            r = problem.residuals(xz)
            return r if final else np.r_[r, (xz - x0) / prior_scale]

        def jac(z):
            J = problem.jacobian(start + z * step)
            return (J if final else np.vstack([J, np.diag(1 / prior_scale)])) * step
        res = least_squares(fun, np.zeros(p), jac=jac, bounds=((lower - start) / step, (upper - start) / step),
                            method="trf", max_nfev=STAGE_EVALUATIONS, xtol=FINAL_XTOL if final else STAGE_XTOL,
                            ftol=FINAL_FTOL if final else STAGE_FTOL, gtol=1e-12)
        x = start + res.x * step
        s2 = 2 * res.cost / max(1, len(res.fun) - p)
        std = statistics(res.jac / step, s2, x, unknown)[0]
        # the next stage's unit move: these standard errors, at most a move by the scale (a
        # value the data hardly see has a huge one)
        scale = np.array([u.scale for u in unknown])
        step = np.where(np.isfinite(std) & (std > 0), np.minimum(std, scale), step)
        iterations += int(res.njev)
        stages.append(Stage(float(horizon), problem.n, int(res.njev), int(res.nfev), float(res.cost), reweighted))

    # the horizon grows to WINDOW past where the model leaves the data, again from each
    # estimate, until the model follows the data to the end
    horizon = None
    while True:
        t = departure(problem, x, time, after=horizon)
        horizon = t_end if t is None or t + WINDOW >= t_end - WINDOW / 2 else t + WINDOW
        run_stage(horizon, final=horizon >= t_end)
        if horizon >= t_end:
            break
    # the weights the data call for: the residuals' own spread at the optimum
    problem.n = len(time)
    for _ in range(MAX_REWEIGHTS):
        d = problem.difference(problem.run(x))
        dof = max(1.0, len(time) - p / len(signals))      # each signal carries its share of the unknowns
        moved = False
        for j, s in enumerate(signals):
            if sigma[s][1] == "estimated":
                new = _floor(float(np.sqrt(np.sum(d[:, j] ** 2) / dof)), record.measured[s])
                moved = moved or abs(new / sigma[s][0] - 1) > REWEIGHT_TOLERANCE
                sigma[s] = (new, "estimated")
        problem.sigma = np.array([sigma[s][0] for s in signals])
        if not moved:
            break
        run_stage(t_end, final=True, reweighted=True)
    problem.n = len(time)
    J = problem.jacobian(x)
    r = problem.residuals(x)
    s2 = float(np.dot(r, r)) / max(1, len(r) - p)
    std, corr, sv, reasons = statistics(J, s2, x, unknown)
    fitted_run = problem.run(x)
    d = problem.difference(fitted_run)
    if progress:
        progress(1.0, f"{iterations} iterations, {sim.runs} runs")
    return Fit(model, unknown, x, std, corr, sv, reasons, list(signals), sigma, noise_of,
               {s: float(np.sqrt(np.mean(d[:, j] ** 2))) for j, s in enumerate(signals)}, s2, stages, iterations,
               sim.runs, clock.perf_counter() - started, time, problem.measured, initial_run, fitted_run, d)


def statistics(J: np.ndarray, s2: float, x: np.ndarray, unknown: list[Unknown]):
    """(standard errors, correlation matrix, singular values of the relative-scaled Jacobian,
    {name: why it is not identifiable}) at x, J the Jacobian of the weighted residuals and s2
    the residual variance."""
    scale = np.array([relative(1.0, v, u) ** -1 for v, u in zip(x, unknown)])     # what `relative` divides by
    Js = J * scale                       # d r / d (relative change)
    _, sv, Vt = np.linalg.svd(Js, full_matrices=False)
    keep = sv > TINY_SINGULAR_VALUE * sv[0] if sv[0] > 0 else np.zeros(len(sv), bool)
    inv = np.where(keep, 1.0 / np.where(keep, sv, 1.0) ** 2, 0.0)
    cov = s2 * (Vt.T * inv) @ Vt * np.outer(scale, scale)
    var = np.diag(cov).copy()
    names = [u.name for u in unknown]
    reasons: dict[str, list[str]] = {n: [] for n in names}
    for k in np.flatnonzero(~keep):
        v = Vt[k]
        members = [i for i in range(len(v)) if abs(v[i]) >= IN_DIRECTION]
        what = " ".join(f"{v[i]:+.2f} {names[i]}" for i in members)
        for i in members:
            reasons[names[i]].append(
                f"a singular value {sv[k] / sv[0]:.1e} of the largest, direction {what} (relative changes): the "
                "data cannot separate them" if sv[0] > 0 else "the data do not depend on it (a zero Jacobian)")
            var[i] = math.inf
    std = np.sqrt(np.maximum(var, 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        d = np.sqrt(np.diag(cov))
        corr = cov / np.outer(d, d)
    corr[~np.isfinite(corr)] = np.nan
    # a value in a singular direction has no correlation: the pseudo-inverse left that direction
    # out, and what remains of its row says nothing
    for i in np.flatnonzero(~np.isfinite(var)):
        corr[i, :] = corr[:, i] = np.nan
        corr[i, i] = 1.0
    for i in range(len(names)):
        for j in range(len(names)):
            if i != j and abs(corr[i, j]) > MAX_CORRELATION:
                reasons[names[i]].append(f"correlation {corr[i, j]:+.4f} with {names[j]} (|r| > {MAX_CORRELATION:g})")
        rel = relative(std[i], x[i], unknown[i])
        if not rel <= MAX_RELATIVE_STD:
            reasons[names[i]].append(f"relative standard error {100 * rel:.3g} % (> {100 * MAX_RELATIVE_STD:g} %)"
                                     if math.isfinite(rel) else "no finite relative standard error")
    return std, corr, sv, {n: "; ".join(r) for n, r in reasons.items() if r}
