"""The contact study: the turning manoeuvre at MuJoCo contact settings from
MuJoCo's defaults to stiff contact and small steps, each setting's discrepancy
to the FMU, and the coarsest setting that meets the bar (BASE_STEP_BAR), which is
the one the cross-check's ladder starts from (engines.mujoco.CROSSCHECK_CONTACT). Each model has its own
study: the FMU decides which (the free-yoke FMU against the free-yoke MJCF)."""
from __future__ import annotations

import dataclasses
import math

from ..model import scenarios
from ..engines import fmu as fmu_engine
from ..engines.mujoco import CROSSCHECK_CONTACT, MJCF_NAMES, ContactSettings
from . import metrics
from .run import run_engines

# The step ladder at the stiffest contact, per model. The free-yoke model's
# discrepancy is first order in the step (its free body hardly slips), so its
# ladder starts coarser and has a step between 0.5 and 0.2 ms.
STEP_LADDER = {"paper": (1e-3, 5e-4, 1e-4, 5e-5),
               "free_yoke": (2e-3, 1e-3, 5e-4, 2.5e-4, 1e-4, 5e-5)}


def cases(model: str = "paper") -> dict[str, ContactSettings]:
    """Two ladders: contact stiffness at a 0.2 ms step (soft -> stiff solref),
    then the step size at the stiffest contact (the model's STEP_LADDER and
    0.2 ms, the stiffness ladder's last row), in order of decreasing step."""
    C = ContactSettings
    grip = dict(cone="elliptic", impratio=100.0, friction=(100.0, 0.0, 0.0))
    ladder = {
        "MuJoCo default contact, dt 2 ms": C.mujoco_default(),
        "MuJoCo default contact, dt 0.2 ms": C.mujoco_default(timestep=2e-4),
        "elliptic, mu 100, solref 0.02, dt 0.2 ms": C(integrator="implicitfast", timestep=2e-4,
                                                        solref=(0.02, 1.0), **grip),
        "discrete, solref 2e-3, dt 0.2 ms": C(timestep=2e-4, solref=(2e-3, 1.0)),
    }
    # the stiffest contact, largest step first; its 0.2 ms row ends the stiffness ladder too
    steps = sorted(set(STEP_LADDER[model]) | {2e-4}, reverse=True)
    ladder.update({f"discrete, solref 1e-6, dt {dt * 1e3:g} ms": C(timestep=dt) for dt in steps})
    return ladder


def crosscheck_case(model: str = "paper") -> str:
    """The study's name of the setting the cross-check runs for the model."""
    for label, contact in cases(model).items():
        if contact == CROSSCHECK_CONTACT[model]:
            return label
    raise LookupError(f"the cross-check's contact setting of the {model} model is not in its study")


# the paper's model's (bench.py names the setting its MuJoCo runs at)
CROSSCHECK_CASE = crosscheck_case("paper")


def file_name(model: str = "paper") -> str:
    """Where `contact-study` writes the model's study (and docs/ holds it)."""
    return "contact_study.md" if model == "paper" else f"contact_study_{model}.md"


# The bar a single run must meet to be the cross-check's setting: the step h its ladder
# starts from (crosscheck.ladder), not a tolerance (the verdict is the ladder's, against
# metrics.MODEL_TOLERANCES). It is the bar the cross-check judged single runs by before
# the ladder; the steps it picks (1 ms, 0.5 ms) are in the ladder's asymptotic range
# (observed orders 0.97-1.6 from h, docs/crosscheck.md) and the cheapest that are.
_BASE = {"phi": math.radians(1.0), "theta": math.radians(0.3), "X": 0.02, "Z": 0.02}
BASE_STEP_BAR = {"paper": _BASE, "free_yoke": {**_BASE, "alpha": math.radians(0.5)}}


def judged_signals(model: str) -> list[str]:
    """The signals with a bar, in the order the tables show them."""
    return [s for s in metrics.MODEL_SIGNALS[model] if s in BASE_STEP_BAR[model]]


def run(fmu_path, params: dict | None = None, settings: dict | None = None, progress=False) -> list[dict]:
    """The turning manoeuvre at every setting (default: the FMU's model's cases()):
    discrepancy to the FMU, slip, MuJoCo's wall time."""
    model = fmu_engine.model_of(fmu_path)
    rows = []
    for label, contact in (cases(model) if settings is None else settings).items():
        fmu, mj, walls = run_engines(fmu_path, scenarios.TURNING, dict(params or {}),
                                     contact=contact, progress=progress)
        m = metrics.measure(fmu, mj, model, tolerances=BASE_STEP_BAR[model])
        rows.append({"label": label, "model": model, "contact": dataclasses.asdict(contact),
                     "max_abs_error": m["max_abs_error"], "max_slip_speed": m["max_slip_speed"],
                     "rms_slip_speed": m["rms_slip_speed"], "passed": m["passed"],
                     "mujoco_wall_s": walls["mujoco_wall_s"]})
    return rows


def coarsest_passing(rows: list[dict]) -> str | None:
    """The setting with the largest step that meets the bar, of those the cheapest
    (MuJoCo wall time): the step sets the cost, and the step decides where wall
    times measured on a busy machine would not."""
    passing = [r for r in rows if r["passed"]]
    if not passing:
        return None
    return min(passing, key=lambda r: (-r["contact"]["timestep"], r["mujoco_wall_s"]))["label"]


def table(rows: list[dict]) -> str:
    signals = judged_signals(rows[0]["model"]) if rows else []
    head = " | ".join(f"d {s}" for s in signals).replace("d phi", "max abs d phi", 1)
    lines = [f"| MuJoCo contact setting | {head} | max slip [m/s] | "
             "RMS slip [m/s] | meets bar | MuJoCo wall [s] |", "|---|" + "---|" * (len(signals) + 4)]
    for r in rows:
        errors = " | ".join(metrics.display(r["max_abs_error"][s], s) for s in signals)
        lines.append(f"| {r['label']} | {errors} | {r['max_slip_speed']:.2e} | {r['rms_slip_speed']:.2e} | "
                     f"{'yes' if r['passed'] else 'no'} | {r['mujoco_wall_s']:.2f} |")
    return "\n".join(lines)


def document(rows: list[dict]) -> str:
    """The study in Markdown, as docs/ holds it (file_name(model))."""
    model = rows[0]["model"]
    tolerances = BASE_STEP_BAR[model]
    bar = ", ".join(f"{metrics.display(tolerances[s], s, 'g')} {s}" for s in judged_signals(model))
    return (f"# MuJoCo contact convergence study (turning manoeuvre, {MJCF_NAMES[model]} model)\n\n"
            f"Discrepancy MuJoCo - FMU over the {scenarios.TURNING.t_end:g} s, bar: {bar}.\n\n"
            f"{table(rows)}\n\nCoarsest setting that meets the bar: **{coarsest_passing(rows)}**.\n")
