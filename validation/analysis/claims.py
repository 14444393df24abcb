"""The paper's claims about its turning manoeuvre, as checks of one trajectory.

Each claim is a function of a run (time, phi, theta, psi_dot) on the manoeuvre:
it measures what the claim is about and says whether the claim holds, with the
numbers. tests/test_paper_claims.py asserts them for the paper's model;
`spherical-robot compare-models` reports them for both models.

The phases come from the scenario's pendulum switches (for TURNING: beta_ref to
15 deg at 5 s, back to 0 at 20 s); each phase after a switch skips SETTLE
seconds of transient.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..model import scenarios, trajectory

SETTLE = 1.0                 # s skipped after a switch (the speed loop and the pendulum settle in ~1 s)
STILL = 1e-9                 # rad: "no wobble, no precession" is zero to round-off
SPEED_FRACTION = 0.99        # of psi_dot_ref: the speed loop holds the commanded speed
MIN_WOBBLE_MEAN = 5.0        # deg: the circle's mean tilt is clearly nonzero
MIN_WOBBLE_STD = 1.0         # deg: ...and theta oscillates about it
MIN_TURN_RATE = 3.0          # deg/s: a real turn
NEAR_CONSTANT = 0.05         # residual std below this fraction of the drift over the window
MIN_RIPPLE = 0.1             # deg: the residual shows a ripple
MIN_PERIODS = (5, 4)         # wobble periods needed to fit a rate on the circle, after it
AVERAGES_OUT = 0.10          # period-averaged phi rate after 20 s below this fraction of the circle's


@dataclasses.dataclass(frozen=True)
class Number:
    label: str
    value: float
    unit: str

    def __str__(self) -> str:
        if self.value == 0.0:
            text = "0"
        elif self.unit in ("", "periods"):
            text = f"{self.value:.4g}" if self.unit == "" else f"{self.value:.0f}"
        elif self.unit == "%":
            text = f"{self.value:.1f}"
        elif abs(self.value) < 1e-3:
            text = f"{self.value:.2e}"
        else:
            text = f"{self.value:.3f}"
        return f"{text} {self.unit}".strip()


@dataclasses.dataclass(frozen=True)
class Claim:
    key: str
    statement: str                   # the paper's claim, in words
    numbers: dict                    # key -> Number: what was measured
    conditions: tuple                # ((how it is judged, met), ...)

    @property
    def holds(self) -> bool:
        return all(met for _, met in self.conditions)

    def __getitem__(self, key: str) -> float:
        return self.numbers[key].value

    def as_dict(self) -> dict:
        return {"key": self.key, "statement": self.statement, "holds": self.holds,
                "numbers": {k: dataclasses.asdict(n) for k, n in self.numbers.items()},
                "conditions": [{"condition": text, "met": bool(met)} for text, met in self.conditions]}


@dataclasses.dataclass(frozen=True)
class Phases:
    """The manoeuvre's windows [s]: straight rolling, the circle, after the circle."""
    t_on: float                      # the pendulum goes to its angle
    t_off: float                     # ...and back to 0
    t_end: float
    psi_dot_ref: float

    @classmethod
    def of(cls, scenario: scenarios.Scenario) -> "Phases":
        switches = [t for t, change in scenario.schedule if "beta_ref" in change and t > 0.0]
        if len(switches) != 2:
            raise ValueError(f"scenario {scenario.name!r} is not the turning manoeuvre: the claims need "
                             f"beta_ref switched on and off, got switches at {switches}")
        t_on, t_off = sorted(switches)
        return cls(t_on, t_off, scenario.t_end, scenario.inputs_at(t_on)["psi_dot_ref"])

    @property
    def straight(self):
        return 0.0, self.t_on

    @property
    def circle(self):
        return self.t_on + SETTLE, self.t_off

    @property
    def after(self):
        return self.t_off + SETTLE, self.t_end


def window(run, a: float, b: float) -> np.ndarray:
    return trajectory.window(run["time"], a, b)


def _span(a, b) -> str:
    return f"{a:g}-{b:g} s"


def period_means(run, a: float, b: float):
    """Mean phi over each full wobble period in [a, b] (periods between upward
    zero crossings of theta - its mean), with the period mid-times."""
    w = window(run, a, b)
    t, th, phi = run["time"][w], run["theta"][w], run["phi"][w]
    th = th - th.mean()
    up = np.where((th[:-1] < 0) & (th[1:] >= 0))[0]
    mids = [(t[i] + t[j]) / 2 for i, j in zip(up[:-1], up[1:])]
    means = [phi[i:j].mean() for i, j in zip(up[:-1], up[1:])]
    return np.array(mids), np.array(means)


def amplitude(run, a: float, b: float, name: str = "theta") -> float:
    """Half the peak-to-peak of a signal over [a, b], in its unit (theta: rad)."""
    return trajectory.amplitude(run["time"], run[name], a, b)


def straight_before_the_turn(run, ph: Phases) -> Claim:
    a, b = ph.straight
    w = window(run, a, b)
    speed_from = a + SETTLE
    n = {"max_theta": Number(f"max |theta|, {_span(a, b)}", float(np.max(np.abs(run["theta"][w]))), "rad"),
         "max_phi": Number(f"max |phi|, {_span(a, b)}", float(np.max(np.abs(run["phi"][w]))), "rad"),
         "min_psi_dot": Number(f"min psi_dot, {_span(speed_from, b)}",
                               float(run["psi_dot"][window(run, speed_from, b)].min()), "rad/s")}
    bar = SPEED_FRACTION * ph.psi_dot_ref
    return Claim("straight", f"Before the pendulum moves ({_span(a, b)}) the robot rolls straight at the "
                 "commanded speed: no wobble, no precession", n,
                 ((f"max |theta| < {STILL:g} rad", n["max_theta"].value < STILL),
                  (f"max |phi| < {STILL:g} rad", n["max_phi"].value < STILL),
                  (f"min psi_dot > {bar:g} rad/s ({SPEED_FRACTION:g} psi_dot_ref)", n["min_psi_dot"].value > bar)))


def wobble_on_the_circle(run, ph: Phases) -> Claim:
    a, b = ph.circle
    th = np.degrees(run["theta"][window(run, a, b)])
    n = {"mean": Number(f"mean theta, {_span(a, b)}", float(th.mean()), "deg"),
         "std": Number(f"std of theta, {_span(a, b)}", float(th.std()), "deg")}
    return Claim("circle_wobble", "On the circle the robot wobbles: theta oscillates about a nonzero mean", n,
                 ((f"|mean theta| > {MIN_WOBBLE_MEAN:g} deg", abs(n["mean"].value) > MIN_WOBBLE_MEAN),
                  (f"std of theta > {MIN_WOBBLE_STD:g} deg", n["std"].value > MIN_WOBBLE_STD)))


def precession_on_the_circle(run, ph: Phases) -> Claim:
    a, b = ph.circle
    w = window(run, a, b)
    t, phi = run["time"][w], np.degrees(run["phi"][w])
    slope, offset = np.polyfit(t, phi, 1)
    residual = float(np.std(phi - (slope * t + offset)))
    bound = NEAR_CONSTANT * abs(slope) * (t[-1] - t[0])
    n = {"rate": Number(f"phi rate (linear fit), {_span(a, b)}", float(slope), "deg/s"),
         "ripple": Number("std of phi about the fit", residual, "deg"),
         "near_constant_bound": Number(f"{NEAR_CONSTANT:g} x |rate| x window", float(bound), "deg")}
    # Sign convention (docs/model.md): with beta = +15 deg the paper's own
    # equations turn the robot towards negative phi; its text says phi "keeps increasing".
    return Claim("circle_precession", "On the circle phi drifts at a near-constant rate with a ripple "
                 "(precession), towards negative phi (the sign of the paper's equations; its text says "
                 "\"increasing\")", n,
                 ((f"|rate| > {MIN_TURN_RATE:g} deg/s", abs(slope) > MIN_TURN_RATE),
                  (f"ripple < {NEAR_CONSTANT:g} x |rate| x window (near-constant rate)", residual < bound),
                  (f"ripple > {MIN_RIPPLE:g} deg", residual > MIN_RIPPLE),
                  ("rate < 0", slope < 0)))


def wobble_grows_after(run, ph: Phases) -> Claim:
    circle, after = amplitude(run, *ph.circle), amplitude(run, *ph.after)
    n = {"circle": Number(f"theta amplitude, {_span(*ph.circle)}", circle, "rad"),
         "after": Number(f"theta amplitude, {_span(*ph.after)}", after, "rad")}
    return Claim("wobble_grows", f"After beta returns to 0 at {ph.t_off:g} s the wobble grows", n,
                 (("amplitude after > amplitude on the circle", after > circle),))


def heading_averages_out_after(run, ph: Phases) -> Claim:
    t_c, m_c = period_means(run, *ph.circle)
    t_a, m_a = period_means(run, *ph.after)
    fits = len(t_c) >= 2 and len(t_a) >= 2
    rate_c = math.degrees(np.polyfit(t_c, m_c, 1)[0]) if fits else math.nan
    rate_a = math.degrees(np.polyfit(t_a, m_a, 1)[0]) if fits else math.nan
    n = {"rate_circle": Number(f"period-averaged phi rate, {_span(*ph.circle)}", rate_c, "deg/s"),
         "rate_after": Number(f"period-averaged phi rate, {_span(*ph.after)}", rate_a, "deg/s"),
         "ratio": Number("|rate after| / |rate on the circle|", 100 * abs(rate_a) / abs(rate_c), "%"),
         "periods_circle": Number("wobble periods on the circle", len(t_c), "periods"),
         "periods_after": Number("wobble periods after", len(t_a), "periods")}
    return Claim("heading_averages_out", f"After {ph.t_off:g} s the net change of phi averages out to zero "
                 "over the wobble periods", n,
                 ((f">= {MIN_PERIODS[0]} periods on the circle, >= {MIN_PERIODS[1]} after",
                   len(t_c) >= MIN_PERIODS[0] and len(t_a) >= MIN_PERIODS[1]),
                  (f"|rate after| < {100 * AVERAGES_OUT:g} % of |rate on the circle|",
                   bool(abs(rate_a) < AVERAGES_OUT * abs(rate_c)))))


CLAIMS = (straight_before_the_turn, wobble_on_the_circle, precession_on_the_circle, wobble_grows_after,
          heading_averages_out_after)


def evaluate(run, scenario: scenarios.Scenario = scenarios.TURNING) -> dict[str, Claim]:
    """Every claim on a run of the manoeuvre, by key, in the paper's order."""
    ph = Phases.of(scenario)
    return {c.key: c for c in (claim(run, ph) for claim in CLAIMS)}
