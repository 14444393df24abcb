"""MuJoCo's step error, measured: the cross-check's reference is MuJoCo run at a ladder
of steps h, h/2, h/4, ... (h: the model's CROSSCHECK_CONTACT step) and extrapolated to
h -> 0, with an estimate of the error that remains.

With M_k the run at h_k = h / 2^k and the differences D_k = M_k - M_{k+1} (per sample):

- the observed order of a signal, from the max norms d_k = max |D_k| of successive
  levels: p_k = log2(d_k / d_{k+1});
- Richardson's extrapolation with the *expected* order p = EXPECTED_ORDER (MuJoCo's
  discrete integrator is first order): R_k = M_{k+1} + D'_k / (2^p - 1), with D'_k =
  M_{k+1} - M_k; from the last two levels, R = R_{n-2};
- the error left in R: the change of the extrapolation between the last two pairs,
  u = max |R_{n-2} - R_{n-3}|. For an error c1 h + c2 h^2 (h the coarsest of the last
  three levels) this is 3 times the error left in R (3/8 c2 h^2 against c2 h^2 / 8): an
  estimate on the safe side;
- the error of each level against the reference, max |M_k - R|.

The extrapolation takes the expected order, not the observed one: p from two max norms is
noisy (p near 0 makes 1 / (2^p - 1) blow up), and an order far from the expected one means
that the ladder is not in its asymptotic range, where no extrapolation is right. The
observed order is the check instead: where the step error matters (the finest pair's
difference above REFERENCE_FRACTION of the tolerance) an order outside ORDER_RANGE makes
the signal's reference untrusted, as does u above REFERENCE_FRACTION of the tolerance.
An untrusted signal makes the ladder refine (one more level, up to h / FINEST_DIVISOR,
or h / LIFT_OFF_FINEST_DIVISOR where every level's ball leaves the floor somewhere); at
the finest level it makes the verdict inconclusive, or outside the domain where the ball
left the floor (crosscheck.verdict).

What the ladder cannot see is an error that does not shrink with the step. The contact's
compliance is one (a soft contact converges, at first order, to a robot that slides: with
solref 0.02 the paper's model's ladder converges to 42.6 deg of heading off the FMU), so
the distance MuJoCo's ball slips, extrapolated to a zero step, is held to
REFERENCE_FRACTION of the position tolerance too (COMPLIANCE_SIGNALS); a reference that
slides more is untrusted in every signal, and refining it would not help.

The constants below are the ladder's one place; docs/crosscheck.md gives the measured
orders and errors."""
from __future__ import annotations

import dataclasses
import math
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
import multiprocessing

import numpy as np

from ..engines import mujoco as mujoco_engine
from ..model.scenarios import Scenario, state_names
from ..model.trajectory import Trajectory
from . import metrics

#: MuJoCo's discrete integrator is first order in the step (the free-yoke contact study:
#: every discrepancy proportional to the step within 10 % from 2 ms to 0.05 ms)
EXPECTED_ORDER = 1.0
#: the first levels, as divisors of h: three levels give two extrapolations, whose change is
#: the remaining error, and two differences, whose ratio is the observed order
FIRST_DIVISORS = (1, 2, 4)
#: the ladder halves the step again while a signal's reference is untrusted, down to h / 16
FINEST_DIVISOR = 16
#: ... but only down to h / 8 where MuJoCo's ball leaves the floor at every level run: a
#: finer step does not keep on the floor a ball that jumps off it (a robot outside the
#: FMU's domain), while a short bounce that converges (the paper's robot at 20 s) has
#: converged by h / 8 on every robot measured (docs/crosscheck.md)
LIFT_OFF_FINEST_DIVISOR = 8
#: the reference is accurate enough where its remaining error is within this fraction of the
#: tolerance (so that it can neither pass nor fail a run on its own)
REFERENCE_FRACTION = 0.25
#: the observed orders accepted, within a factor 2 of the expected one
ORDER_RANGE = (0.5 * EXPECTED_ORDER, 2.0 * EXPECTED_ORDER)
#: the FMU's own solver error: the run at its rtol against one at rtol / FMU_RTOL_FACTOR
FMU_RTOL_FACTOR = 100.0
#: differences at or below this (SI: rad, m) are round-off, not a step error: no order from them
ROUND_OFF = 1e-12
#: the contact's compliance, which the ladder cannot see (it measures what shrinks with the
#: step): the distance MuJoCo's ball slips over the run, extrapolated to a zero step like the
#: signals, is held to REFERENCE_FRACTION of the smallest of these signals' tolerances
COMPLIANCE_SIGNALS = ("X", "Z")


def difference(a, b, signal: str) -> np.ndarray:
    """a - b of a signal's samples; for an angle in (-pi, pi] (a full turn is none)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return metrics.angle_difference(a, b) if metrics.UNITS.get(signal) == "rad" else a - b


def extrapolate(coarse, fine, signal: str = "", order: float = EXPECTED_ORDER) -> np.ndarray:
    """Richardson's extrapolation of two runs at steps h and h/2 (samples of one signal):
    fine + (fine - coarse) / (2^order - 1)."""
    fine = np.asarray(fine, float)
    return fine + difference(fine, coarse, signal) / (2.0 ** order - 1.0)


def observed_order(d_coarse: float, d_fine: float) -> float | None:
    """log2 of the ratio of two successive differences' max norms; None where either is
    round-off (no step error to measure)."""
    if d_coarse <= ROUND_OFF or d_fine <= ROUND_OFF:
        return None
    return math.log2(d_coarse / d_fine)


def fitted_order(steps, differences) -> float | None:
    """The slope of log d_k against log h_k (least squares), d_k the difference between
    the levels at h_k and h_k / 2: the figure's fitted line. None below two usable points."""
    pts = [(math.log(h), math.log(d)) for h, d in zip(steps, differences) if d > ROUND_OFF]
    if len(pts) < 2:
        return None
    x, y = np.array(pts).T
    return float(np.polyfit(x, y, 1)[0])


def extrapolated_signals(model: str) -> list[str]:
    """What the reference extrapolates: the model's states (the judged signals among them);
    the rest (forces, slip, energy) is the finest level's."""
    return state_names(model)


@dataclass
class SignalEstimate:
    """One signal's ladder: SI values, per level or per pair of levels."""
    tolerance: float | None
    differences: list[float]            # max |M_k - M_{k+1}|, one per pair
    orders: list[float | None]          # p_k from successive differences
    level_errors: list[float]           # max |M_k - R|, one per level
    remaining: float | None             # max |R_{n-2} - R_{n-3}|: the reference's error
    reasons: list[str] = field(default_factory=list)   # why it is untrusted (empty: trusted)

    @property
    def order(self) -> float | None:
        """The observed order of the finest three levels."""
        return self.orders[-1] if self.orders else None

    @property
    def trusted(self) -> bool:
        return not self.reasons


def judge_signal(signal: str, tolerance: float | None, differences: list[float],
                 level_errors: list[float], remaining: float | None) -> SignalEstimate:
    """A signal's estimate and, for a judged one (a tolerance), the reasons its reference
    is not accurate enough: the remaining error over REFERENCE_FRACTION of the tolerance,
    or, where the finest step error matters, an order outside ORDER_RANGE."""
    orders = [observed_order(a, b) for a, b in zip(differences, differences[1:])]
    e = SignalEstimate(tolerance, differences, orders, level_errors, remaining)
    if tolerance is None:
        return e
    bar = REFERENCE_FRACTION * tolerance
    if remaining is None:
        e.reasons.append(f"{signal}: fewer than three levels, no estimate of the reference's error")
        return e
    if remaining > bar:
        e.reasons.append(f"{signal}: the reference's remaining error {metrics.display(remaining, signal)} "
                         f"exceeds {REFERENCE_FRACTION:g} of the tolerance ({metrics.display(bar, signal)})")
    if differences[-1] > bar:
        p = e.order
        lo, hi = ORDER_RANGE
        if p is None or not lo <= p <= hi:
            e.reasons.append(f"{signal}: observed order {'none' if p is None else f'{p:.2f}'} outside "
                             f"[{lo:g}, {hi:g}] where the step error matters "
                             f"({metrics.display(differences[-1], signal)} between the finest levels)")
    return e


def slip_distance(run: Trajectory) -> float:
    """The distance MuJoCo's ball slips over a run [m]: its slip speed integrated over the
    samples (the ~1 ms peaks at the servo kicks fall between them)."""
    return float(np.trapezoid(run["slip_speed"], run.time))


def compliance(levels: list[Trajectory], tolerances: dict) -> tuple[list[float], float | None, list[str]]:
    """The slip distance of each level, its extrapolation to a zero step (the part that does
    not shrink with the step, >= 0) and the reason the reference is untrusted for it (empty:
    within REFERENCE_FRACTION of the smallest COMPLIANCE_SIGNALS tolerance, or no slip
    recorded)."""
    if not all("slip_speed" in r for r in levels):
        return [], None, []
    slips = [slip_distance(r) for r in levels]
    left = max(0.0, float(extrapolate(slips[-2], slips[-1])))
    judged = [tolerances[s] for s in COMPLIANCE_SIGNALS if s in tolerances]
    if not judged:
        return slips, left, []
    bar = REFERENCE_FRACTION * min(judged)
    if left <= bar:
        return slips, left, []
    return slips, left, [f"contact: MuJoCo's ball slips {left:.3g} m over the run in the limit of a zero step "
                         f"(the contact's compliance, which no step removes), more than {REFERENCE_FRACTION:g} "
                         f"of the position tolerance ({bar:.3g} m)"]


@dataclass
class Estimate:
    """The ladder's outcome: the steps, each signal's estimate, the reference trajectory,
    the slip distance per level and its zero-step limit with the reasons it is too large."""
    steps: list[float]
    signals: dict[str, SignalEstimate]
    reference: Trajectory
    slip_distances: list[float] = field(default_factory=list)
    compliance_slip: float | None = None
    compliance_reasons: list[str] = field(default_factory=list)

    @property
    def step_trusted(self) -> bool:
        """Every signal's step error is accurately removed (what a finer level can improve)."""
        return all(e.trusted for e in self.signals.values())

    @property
    def trusted(self) -> bool:
        return self.step_trusted and not self.compliance_reasons

    def signal_trusted(self, signal: str) -> bool:
        return self.signals[signal].trusted and not self.compliance_reasons

    @property
    def reasons(self) -> list[str]:
        return [r for e in self.signals.values() for r in e.reasons] + self.compliance_reasons

    def summary(self) -> dict:
        """metrics.json's `reference`: method, steps, observed orders, error estimates (SI)."""
        judged = {s: e for s, e in self.signals.items() if e.tolerance is not None}
        return {
            "method": (f"Richardson extrapolation of the finest two of {len(self.steps)} MuJoCo steps "
                       f"(h/2^k) with the expected order {EXPECTED_ORDER:g}; error estimate: the change "
                       "of the extrapolation between the last two pairs of levels"),
            "timesteps": list(self.steps),
            "expected_order": EXPECTED_ORDER,
            "observed_order": {s: e.order for s, e in judged.items()},
            "observed_orders": {s: e.orders for s, e in judged.items()},
            "error_estimate": {s: e.remaining for s, e in judged.items()},
            "level_differences": {s: e.differences for s, e in judged.items()},
            "level_errors": {s: e.level_errors for s, e in judged.items()},
            "fraction": REFERENCE_FRACTION,
            "finest_divisor": FINEST_DIVISOR,
            "lift_off_finest_divisor": LIFT_OFF_FINEST_DIVISOR,
            "trusted": {s: self.signal_trusted(s) for s in judged},
            "slip_distance": self.slip_distances,
            "compliance_slip": self.compliance_slip,
            "reasons": self.reasons,
        }


def estimate(levels: list[Trajectory], steps: list[float], model: str,
             tolerances: dict | None = None, floor: str = "rolling") -> Estimate:
    """The ladder's estimate from its runs (coarsest first, each step half the one before)
    on one grid. tolerances: default the model's (metrics.MODEL_TOLERANCES). floor: the FMU's
    (variables.FLOORS); on the Coulomb floor MuJoCo's slip is the robot's, which the FMU has
    too, not the contact's compliance: its slip distances are kept, not held to a bar."""
    if len(levels) < 2 or len(levels) != len(steps):
        raise ValueError(f"a ladder needs two levels or more, one step each; got {len(levels)}, {len(steps)}")
    for level in levels[1:]:
        if not level.on_grid_of(levels[0]):
            raise ValueError("the ladder's levels are not on one time grid")
    tolerances = metrics.MODEL_TOLERANCES[model] if tolerances is None else tolerances
    finest = levels[-1]
    signals = {}
    extrapolated = {}
    for s in dict.fromkeys([*metrics.MODEL_SIGNALS[model], *extrapolated_signals(model)]):
        if s not in finest:
            continue
        pairs = list(zip(levels, levels[1:]))
        diffs = [float(np.max(np.abs(difference(a[s], b[s], s)))) for a, b in pairs]
        R = [extrapolate(a[s], b[s], s) for a, b in pairs]
        extrapolated[s] = R[-1]
        remaining = float(np.max(np.abs(difference(R[-1], R[-2], s)))) if len(R) >= 2 else None
        errors = [float(np.max(np.abs(difference(m[s], R[-1], s)))) for m in levels]
        if s in metrics.MODEL_SIGNALS[model]:
            signals[s] = judge_signal(s, tolerances.get(s), diffs, errors, remaining)
    reference = Trajectory(finest.time, {**finest.signals, **extrapolated},
                           {**finest.info, "timesteps": list(steps)})
    slips, left, reasons = compliance(levels, tolerances)
    return Estimate(list(steps), signals, reference, slips, left, reasons if floor == "rolling" else [])


# --------------------------------------------------------------------------- running

def leaves_the_floor(level: Trajectory) -> bool:
    """Whether MuJoCo's contact has no force in some step of this level's run."""
    return "contact_lost_steps" in level.signals and bool(np.any(np.asarray(level["contact_lost_steps"]) > 0))


def _simulate(scenario: Scenario, params: dict, model: str, contact, timestep: float,
              sample_dt: float, progress=None) -> tuple[Trajectory, float]:
    """One level: MuJoCo at `timestep` (the runner the cross-check has always called)."""
    t0 = time.perf_counter()
    run = mujoco_engine.simulate_scenario(scenario, params, model=model,
                                          contact=dataclasses.replace(contact, timestep=timestep),
                                          sample_dt=sample_dt, progress=progress)
    return run, time.perf_counter() - t0


def _pool(workers: int):
    # spawn: a fork of a process with threads (a Dask worker, the recording's) may hang
    return ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))


@dataclass
class Ladder:
    """The runs of a ladder and its estimate. walls: MuJoCo's wall time per level [s] (in
    processes they overlap); wall_s: the ladder's, from its first run's start to its last's end."""
    levels: list[Trajectory]
    walls: list[float]
    estimate: Estimate
    wall_s: float | None = None

    @property
    def steps(self) -> list[float]:
        return self.estimate.steps


def run(scenario: Scenario, params: dict, model: str, contact, sample_dt: float, *,
        tolerances: dict | None = None, workers: int = 1, progress=None,
        first=FIRST_DIVISORS, finest: int = FINEST_DIVISOR, floor: str = "rolling") -> Ladder:
    """MuJoCo at contact's step divided by each of `first` (default h, h/2, h/4), then
    halved again while a judged signal's reference is untrusted, down to h / finest.

    params: MuJoCo's parameters (the mujoco_overrides already applied). workers: processes
    for the first levels (1: one after the other, in this process: what a campaign's worker
    wants); a refinement is one run, decided by the levels before it. progress: a function
    of the fraction of the MuJoCo steps planned so far that are done (a refinement adds to
    the plan, so the fraction can step back), or None."""
    t0 = time.perf_counter()
    h = contact.timestep
    divisors = list(first)
    if len(divisors) < 2 or any(b != 2 * a for a, b in zip(divisors, divisors[1:])):
        raise ValueError(f"the ladder's divisors must double from level to level, not {divisors}")
    levels, walls = [], []
    planned, done = float(sum(divisors)), [0.0]

    def report(fraction_of_level: float, k: int) -> None:
        if progress:     # 1.0 only once everything is done
            progress(min(0.999, (done[0] + fraction_of_level * k) / planned))

    def level_done(run_k, wall, k):
        levels.append(run_k)
        walls.append(wall)
        done[0] += k
        report(0.0, 0)

    if workers > 1:
        with _pool(min(workers, len(divisors))) as pool:
            futures = [pool.submit(_simulate, scenario, params, model, contact, h / k, sample_dt)
                       for k in divisors]
            for k, f in zip(divisors, futures):
                level_done(*f.result(), k)
    else:
        for k in divisors:
            level_done(*_simulate(scenario, params, model, contact, h / k, sample_dt,
                                  lambda f, _k=k: report(f, _k)), k)
    est = estimate(levels, [h / k for k in divisors], model, tolerances, floor)
    # a finer step removes step error, not the contact's compliance, nor a lift-off outside the
    # FMU's domain (on the Coulomb floor a hop is the FMU's too: the ladder refines it as any other)
    def finest_now():
        lifts_off = floor == "rolling" and all(map(leaves_the_floor, levels))
        return min(finest, LIFT_OFF_FINEST_DIVISOR) if lifts_off else finest
    while not est.step_trusted and 2 * divisors[-1] <= finest_now():
        k = 2 * divisors[-1]
        divisors.append(k)
        planned += k
        level_done(*_simulate(scenario, params, model, contact, h / k, sample_dt,
                              lambda f, _k=k: report(f, _k)), k)
        est = estimate(levels, [h / k for k in divisors], model, tolerances, floor)
    if progress:
        progress(1.0)
    return Ladder(levels, walls, est, time.perf_counter() - t0)
