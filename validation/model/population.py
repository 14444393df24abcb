"""The robots a campaign draws: the ranges (one table), the draw and the servo gains' scaling.

Each robot is drawn from its own generator, seeded by (campaign seed, robot index), so a
robot does not depend on how many others are drawn, in which order, or on which worker.

The servo gains follow the robot so that its loops keep the default robot's time constants
(about 1 ms, docs/campaigns.md). Linearised about rest and taken one axis at a time:

- the speed loop, T_s = k_psi_dot (psi_dot_ref - psi_dot), acts on the hull's spin while the
  robot rolls, inertia I_psi = I_H + m R_s^2 (m every mass: the whole robot moves with the
  hull's contact point), I_H = 2/3 m_H R_s^2: time constant I_psi / k_psi_dot;
- the pendulum loop, T_p = k_beta (beta_ref - beta) - d_beta beta_dot (gravity cancelled by
  the feed-forward), acts on the pendulum about its hinge, I_beta = 4/3 m_P R_p^2 (the
  paper's pendulum inertia m_P R_p^2 / 3 plus m_P R_p^2 to the hinge): I_beta s^2 + d_beta s
  + k_beta, heavily damped at the defaults, so its poles are near -d_beta / I_beta (the fast
  one) and -k_beta / d_beta (the slow one).

Scaling each gain by the robot's inertia over the default robot's keeps all three time
constants (1.08 ms, 0.27 ms, 0.1 s for the defaults) and the damping ratio.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .scenarios import parameter_defaults


@dataclass(frozen=True)
class Range:
    low: float
    high: float
    unit: str
    description: str


# The one table of what a campaign varies: uniform in [low, high]. R_p is drawn as a fraction
# of R_s (the pendulum stays inside the hull); the gains are derived (speed_inertia, ...).
RANGES = {
    "m_H": Range(0.3, 1.2, "kg", "hull mass"),
    "m_Y": Range(0.2, 0.8, "kg", "yoke mass"),
    "m_P": Range(0.5, 2.0, "kg", "pendulum mass"),
    "R_s": Range(0.10, 0.25, "m", "hull radius"),
    "R_p/R_s": Range(0.4, 0.8, "", "pendulum centre of mass distance as a fraction of R_s"),
}
# the drawn names and the parameters they give (the FMU's names)
DRAWN = ("m_H", "m_Y", "m_P", "R_s", "R_p/R_s")
GAINS = ("k_psi_dot", "k_beta", "d_beta")
PARAMETERS = ("m_H", "m_Y", "m_P", "R_s", "R_p") + GAINS


def speed_inertia(p: dict) -> float:
    """I_psi = I_H + m R_s^2: the hull's spin while rolling, what the speed loop drives."""
    m = p["m_H"] + p["m_Y"] + p["m_P"]
    return (2.0 / 3.0 * p["m_H"] + m) * p["R_s"] ** 2


def pendulum_inertia(p: dict) -> float:
    """I_beta = 4/3 m_P R_p^2: the pendulum about its hinge, what the pendulum loop drives."""
    return 4.0 / 3.0 * p["m_P"] * p["R_p"] ** 2


def time_constants(p: dict) -> dict:
    """What the scaling keeps: the speed loop's time constant, the pendulum loop's fast and
    slow time constants [s] and its damping ratio."""
    i_psi, i_beta = speed_inertia(p), pendulum_inertia(p)
    return {"speed_loop_s": i_psi / p["k_psi_dot"],
            "pendulum_fast_s": i_beta / p["d_beta"],
            "pendulum_slow_s": p["d_beta"] / p["k_beta"],
            "pendulum_damping_ratio": p["d_beta"] / (2.0 * float(np.sqrt(p["k_beta"] * i_beta)))}


def scaled_gains(p: dict, model: str = "paper") -> dict:
    """The default gains scaled by this robot's inertias over the default robot's."""
    d = parameter_defaults(model)
    speed, pendulum = speed_inertia(p) / speed_inertia(d), pendulum_inertia(p) / pendulum_inertia(d)
    return {"k_psi_dot": d["k_psi_dot"] * speed, "k_beta": d["k_beta"] * pendulum,
            "d_beta": d["d_beta"] * pendulum}


def draw(seed: int, index: int, model: str = "paper") -> dict:
    """Robot `index` of the campaign `seed`: its FMU parameters (PARAMETERS), the gains scaled."""
    if seed < 0 or index < 0:
        raise ValueError(f"seed {seed}, index {index}: expected integers >= 0")
    rng = np.random.default_rng([seed, index])
    u = {name: float(RANGES[name].low + (RANGES[name].high - RANGES[name].low) * rng.random())
         for name in DRAWN}
    p = {"m_H": u["m_H"], "m_Y": u["m_Y"], "m_P": u["m_P"], "R_s": u["R_s"], "R_p": u["R_p/R_s"] * u["R_s"]}
    p.update(scaled_gains(p, model))
    return p
