"""The contact study: the turning manoeuvre at MuJoCo contact settings from
MuJoCo's defaults to stiff contact and small steps, each setting's discrepancy
to the FMU, and the coarsest setting that meets the bar, which is MuJoCo's
default ContactSettings() and the one the cross-check runs."""
from __future__ import annotations

import dataclasses

from .. import scenarios
from ..engines.mujoco import ContactSettings
from . import metrics
from .run import run_engines

# The study's name of ContactSettings(), the setting the cross-check runs:
# the coarsest that meets the bar on the turning manoeuvre (tests/test_crosscheck.py
# re-derives this choice)
CROSSCHECK_CASE = "discrete, solref 1e-6, dt 1 ms"


def cases() -> dict[str, ContactSettings]:
    """Two ladders: contact stiffness at a 0.2 ms step (soft -> stiff solref),
    then the step size at the stiffest contact (1 ms -> 0.05 ms)."""
    C = ContactSettings
    grip = dict(cone="elliptic", impratio=100.0, friction=(100.0, 0.0, 0.0))
    return {
        "MuJoCo default contact, dt 2 ms": C.mujoco_default(),
        "MuJoCo default contact, dt 0.2 ms": C.mujoco_default(timestep=2e-4),
        "elliptic, mu 100, solref 0.02, dt 0.2 ms": C(integrator="implicitfast", timestep=2e-4,
                                                        solref=(0.02, 1.0), **grip),
        "discrete, solref 2e-3, dt 0.2 ms": C(timestep=2e-4, solref=(2e-3, 1.0)),
        "discrete, solref 1e-6, dt 0.2 ms": C(timestep=2e-4),
        CROSSCHECK_CASE: C(),
        "discrete, solref 1e-6, dt 0.5 ms": C(timestep=5e-4),
        "discrete, solref 1e-6, dt 0.1 ms": C(timestep=1e-4),
        "discrete, solref 1e-6, dt 0.05 ms": C(timestep=5e-5),
    }


def run(fmu_path, params: dict | None = None, settings: dict | None = None, progress=False) -> list[dict]:
    """The turning manoeuvre at every setting (default: cases()): discrepancy
    to the FMU, slip, MuJoCo's wall time."""
    rows = []
    for label, contact in (cases() if settings is None else settings).items():
        fmu, mj, walls = run_engines(fmu_path, scenarios.TURNING, dict(params or {}),
                                     contact=contact, progress=progress)
        m = metrics.measure(fmu, mj, "equivalent")
        rows.append({"label": label, "contact": dataclasses.asdict(contact),
                     "max_abs_error": m["max_abs_error"], "max_slip_speed": m["max_slip_speed"],
                     "rms_slip_speed": m["rms_slip_speed"], "passed": m["passed"],
                     "mujoco_wall_s": walls["mujoco_wall_s"]})
    return rows


def coarsest_passing(rows: list[dict]) -> str | None:
    """The cheapest setting (MuJoCo wall time) that meets the bar."""
    passing = [r for r in rows if r["passed"]]
    return min(passing, key=lambda r: r["mujoco_wall_s"])["label"] if passing else None


def table(rows: list[dict]) -> str:
    lines = ["| MuJoCo contact setting | max abs d phi | d theta | d X | d Z | max slip [m/s] | "
             "RMS slip [m/s] | meets bar | MuJoCo wall [s] |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        errors = " | ".join(metrics.display(r["max_abs_error"][s], s) for s in ("phi", "theta", "X", "Z"))
        lines.append(f"| {r['label']} | {errors} | {r['max_slip_speed']:.2e} | {r['rms_slip_speed']:.2e} | "
                     f"{'yes' if r['passed'] else 'no'} | {r['mujoco_wall_s']:.2f} |")
    return "\n".join(lines)


def document(rows: list[dict]) -> str:
    """The study in Markdown, as docs/contact_study.md holds it."""
    bar = ", ".join(f"{metrics.display(tol, s, 'g')} {s}" for s, tol in metrics.TOLERANCES.items())
    return ("# MuJoCo contact convergence study (turning manoeuvre, equivalent model)\n\n"
            f"Discrepancy MuJoCo - FMU over the {scenarios.TURNING.t_end:g} s, bar: {bar}.\n\n"
            f"{table(rows)}\n\nCoarsest setting that meets the bar: **{coarsest_passing(rows)}**.\n")
