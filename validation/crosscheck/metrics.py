"""The discrepancies MuJoCo - FMU on the common grid, and the verdict against the bar."""
from __future__ import annotations

import math

import numpy as np

from ..codegen import variables
from ..model.trajectory import Trajectory

# The signals compared: every model's, and per model (the free-yoke model's yoke pitch too)
SIGNALS = ("phi", "theta", "psi_dot", "beta", "X", "Z")
# the free-yoke model's yoke pitch; a model without it (the paper's) keeps its yoke level, alpha = 0
YOKE_PITCH = "alpha"
MODEL_SIGNALS = {"paper": SIGNALS, "free_yoke": ("phi", "theta", YOKE_PITCH, "psi_dot", "beta", "X", "Z")}
UNITS = {s: variables.FREE_YOKE.by_name[s].unit for s in MODEL_SIGNALS["free_yoke"]}
# The tolerances (issue 19): 0.1 deg of heading, wobble and yoke pitch, 1 cm of position,
# both models, every scenario, judged against MuJoCo extrapolated to a zero step
# (crosscheck.ladder; the reference's own error is held to a fraction of these). The
# paper's model's and the free-yoke model's, which adds the yoke pitch. Signals without
# an entry are reported, not judged.
TOLERANCES = {"phi": math.radians(0.1), "theta": math.radians(0.1), "X": 0.01, "Z": 0.01}
MODEL_TOLERANCES = {"paper": TOLERANCES, "free_yoke": {**TOLERANCES, "alpha": math.radians(0.1)}}
# How the report and the figures show a discrepancy in each SI unit: (unit, factor, format)
DISPLAY = {"rad": ("deg", 180.0 / math.pi, ".4f"), "rad/s": ("rad/s", 1.0, ".3e"), "m": ("cm", 100.0, ".3f")}


def display(value: float, signal: str, fmt: str | None = None) -> str:
    """A discrepancy of `signal` (SI) as the report writes it, e.g. "0.1647 deg"
    (fmt: another format than DISPLAY's)."""
    unit, factor, default_fmt = DISPLAY[UNITS[signal]]
    return f"{factor * value:{fmt or default_fmt}} {unit}"


def angle_difference(a, b):
    """a - b for angles, in (-pi, pi]: a full turn is no discrepancy."""
    return (a - b + np.pi) % (2 * np.pi) - np.pi


def fmu_balance(fmu):
    """energy - actuator_work, plus what the Coulomb floor dissipates where the FMU has it
    (friction_work, impact_loss): constant where the books close."""
    books = np.asarray(fmu["energy"], float) - np.asarray(fmu["actuator_work"], float)
    for dissipated in ("friction_work", "impact_loss"):
        if dissipated in fmu:
            books = books + np.asarray(fmu[dissipated], float)
    return books


def measure(fmu: Trajectory, mj: Trajectory, model: str = "paper", tolerances: dict | None = None) -> dict:
    """Errors of the model's signals, their maxima and RMS, MuJoCo's slip, both
    engines' energy balance, the checks against the model's tolerances (or those
    given) and whether every check holds (`passed`: of these discrepancies alone; the
    cross-check's verdict weighs the reference's error too, crosscheck.verdict).
    model: the FMU's (interface key). mj: a MuJoCo run, or the ladder's reference."""
    errors = {s: angle_difference(mj[s], fmu[s]) if UNITS[s] == "rad" else mj[s] - fmu[s]
              for s in MODEL_SIGNALS[model]}
    max_abs = {s: float(np.max(np.abs(e))) for s, e in errors.items()}
    rms = {s: float(np.sqrt(np.mean(e**2))) for s, e in errors.items()}
    # MuJoCo's energy balance: E(t) - E(0) - work of its actuators (trapezoid on
    # the samples, so servo transients shorter than a sample blur it)
    power = mj["T_s_applied"] * mj["psi_dot"] + mj["T_p_applied"] * mj["beta_dot"]
    work = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * np.diff(mj.time))])
    balance = mj["energy"] - mj["energy"][0] - work
    tolerances = MODEL_TOLERANCES[model] if tolerances is None else tolerances
    checks = {s: max_abs[s] <= tol for s, tol in tolerances.items()}
    # the time up to which every judged discrepancy stays within its tolerance (the run's end
    # where none leaves it): where an inconclusive run's engines still agree
    over = np.zeros(len(fmu.time), bool)
    for s, tol in tolerances.items():
        over |= np.abs(np.asarray(errors[s], float)) > tol
    agree_until = float(fmu.time[-1]) if not over.any() else float(fmu.time[max(int(np.argmax(over)) - 1, 0)])
    return {
        "agree_until_s": agree_until,
        "errors": errors,
        "max_abs_error": max_abs,
        "rms_error": rms,
        "max_slip_speed": float(np.max(mj["slip_speed_max"])),
        "rms_slip_speed": float(np.sqrt(np.mean(mj["slip_speed"] ** 2))),
        "mujoco_energy_drift": float(np.max(np.abs(balance))),
        "fmu_energy_drift": float(np.max(np.abs(fmu_balance(fmu) - fmu_balance(fmu)[0]))),
        "tolerances": dict(tolerances),
        "checks": checks,
        "passed": bool(all(checks.values())),
    }
