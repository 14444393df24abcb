"""The cross-check's error budget: what each judged discrepancy MuJoCo - FMU is made
of, as far as it is measured.

- MuJoCo's step error: of the run at h and of the finest level, each against the
  extrapolated reference (crosscheck.ladder), and what remains in the reference after the
  extrapolation (its error estimate);
- the FMU's own solver error: its run at the cross-check's rtol against one at
  rtol / FMU_RTOL_FACTOR;
- the contact's compliance, which does not shrink with the step the way the step error
  does: MuJoCo's slip at every level (the largest over every step, and the distance slipped,
  integrated over the samples), and where the ball left the floor (lift-off: the intervals,
  with the FMU's pull impulse or MuJoCo's time without contact force).

What the discrepancy holds beyond the two numerical errors is the contact's and the models'
difference, which the ladder cannot tell apart."""
from __future__ import annotations

import numpy as np

from . import ladder as ladder_mod


def error_budget(lad, m: dict, fmu, fmu_fine, rtols, dom: dict) -> dict:
    """metrics.json's `error_budget` (SI). lad: the ladder; m: metrics.measure of the FMU
    against its reference; fmu, fmu_fine: the FMU at rtols[0] and rtols[1]; dom: the domain."""
    est = lad.estimate
    signals = {}
    for s, e in est.signals.items():
        if e.tolerance is None:
            continue
        signals[s] = {
            "tolerance": e.tolerance,
            "discrepancy": m["max_abs_error"][s],
            "mujoco_step_error_at_h": e.level_errors[0],
            "mujoco_step_error_at_finest": e.level_errors[-1],
            "reference_error": e.remaining,
            "fmu_solver_error": float(np.max(np.abs(ladder_mod.difference(fmu[s], fmu_fine[s], s)))),
            "observed_order": e.order,
        }
    contact = {
        "timesteps": list(est.steps),
        "max_slip_speed": [float(np.max(r["slip_speed_max"])) for r in lad.levels],
        "slip_distance": est.slip_distances,
        "slip_distance_extrapolated": est.compliance_slip,
        "lift_off": dom["lift_off_detail"],
    }
    return {"signals": signals, "fmu_rtol": list(rtols), "contact": contact}
