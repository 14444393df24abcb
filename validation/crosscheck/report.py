"""The cross-check's summary in Markdown: settings, the discrepancy table, the verdict."""
from __future__ import annotations

import numpy as np

from ..codegen import variables
from ..engines.mujoco import CROSSCHECK_CONTACT, MJCF_NAMES, MODEL_FILES, mujoco
from . import metrics
from .contact_study import crosscheck_case, file_name
from .run import FMU_RTOL, SAMPLE_DT


def contact_line(contact) -> str:
    """MuJoCo's contact setting in words, e.g. "integrator discrete, step 1 ms,
    elliptic cone, friction 100, impratio 100, solref (1e-06, 1), ..."."""
    c = contact
    friction = ", ".join(f"{v:g}" for v in c.friction)
    return (f"integrator {c.integrator}, step {c.timestep * 1e3:g} ms, {c.cone} friction cone, "
            f"friction ({friction}) (sliding, torsional, rolling), impratio {c.impratio:g}, "
            f"solref ({', '.join(f'{v:g}' for v in c.solref)}), "
            f"solimp ({', '.join(f'{v:g}' for v in c.solimp)}), "
            f"solver {c.solver_iterations} iterations to {c.solver_tolerance:g}, "
            + (f"noslip {c.noslip_iterations} iterations to {c.noslip_tolerance:g}, "
               if c.noslip_iterations else "no noslip iterations, ")
            + f"refsafe {'on' if c.refsafe else 'off'}")


def markdown(scenario, model, params, contact, m, walls, figures, mujoco_overrides, mj,
             viewer: bool = False) -> str:
    """model: the FMU's (interface key); m: metrics.measure's result; figures:
    the paths of the figures, beside the report. viewer: the summary shown inside
    the Rerun recording, where the figures are logged as images (figures/<name>)
    and a link to a file beside the report would not resolve."""
    mjcf = f"{MJCF_NAMES[model]} model `{MODEL_FILES[model].name}`"
    lines = [f"# Cross-check: {scenario.name} ({variables.model(model).identifier} FMU, "
             f"{MJCF_NAMES[model]} MuJoCo model)", "",
             scenario.description, "",
             "## Settings", "",
             f"- FMU: Co-Simulation, embedded RODASP at rtol = {FMU_RTOL:g}, communication step "
             f"{SAMPLE_DT} s (wall {walls['fmu_wall_s']:.2f} s)",
             f"- MuJoCo {mujoco.__version__}: {mjcf}, {contact_line(contact)} "
             f"(wall {walls['mujoco_wall_s']:.2f} s)",
             "- parameters (both engines): " + ", ".join(f"{k} = {v}" for k, v in params.items()),
             *([f"- **MuJoCo only, deliberately different**: {mujoco_overrides}"] if mujoco_overrides else []),
             "",
             "## Discrepancy MuJoCo - FMU", "",
             "| signal | max abs | RMS | tolerance | verdict |", "|---|---|---|---|---|"]
    for s in m["errors"]:
        tol = m["tolerances"].get(s)
        verdict = "" if tol is None else ("pass" if m["checks"][s] else "**FAIL**")
        tol_txt = "" if tol is None else metrics.display(tol, s)
        lines.append(f"| {s} | {metrics.display(m['max_abs_error'][s], s)} | "
                     f"{metrics.display(m['rms_error'][s], s)} | {tol_txt} | {verdict} |")
    lines += ["",
              f"- MuJoCo contact slip speed: max {m['max_slip_speed']:.3e} m/s over every MuJoCo step "
              f"({contact.timestep * 1e3:g} ms), RMS {m['rms_slip_speed']:.3e} m/s over the "
              f"{SAMPLE_DT * 1e3:g} ms samples",
              f"- MuJoCo energy balance drift (E - E0 - actuator work): {m['mujoco_energy_drift']:.3e} J"
              + (" (the work is integrated from the 10 ms samples, which miss the ~1 ms servo "
                 "transients: with torques acting this figure is an upper bound, not MuJoCo's drift)"
                 if any(np.any(mj[k] != 0) for k in ("T_s_applied", "T_p_applied")) else ""),
              f"- FMU energy balance drift: {m['fmu_energy_drift']:.3e} J", ""]
    lines.append(f"**Verdict: {'PASS' if m['passed'] else 'FAIL'}** against the tolerances above.")
    if viewer:
        lines += ["", "## Figures", "",
                  "In this recording as images, in the tabs beside this summary: "
                  + ", ".join(f"`figures/{f.stem}`" for f in figures) + ".", ""]
    else:
        lines += ["", "## Figures", ""] + [f"![{f.stem}]({f.name})" for f in figures] + [""]
    if contact == CROSSCHECK_CONTACT[model]:
        lines += ["## Why these contact settings", "",
                  f"The cross-check runs at `{crosscheck_case(model)}`, the coarsest setting of MuJoCo's "
                  f"contact convergence study of this model that meets the bar: `spherical-robot contact-study "
                  f"--model {model.replace('_', '-')} --out DIR` measures the study (the tests re-derive it; "
                  f"the development machine's table is docs/{file_name(model)} in the source).", ""]
    return "\n".join(lines)
