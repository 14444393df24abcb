"""The cross-check's summary in Markdown: settings, the discrepancy table, the verdict."""
from __future__ import annotations

import dataclasses

import numpy as np

from ..engines.mujoco import ContactSettings, mujoco
from . import metrics
from .contact_study import CROSSCHECK_CASE
from .run import FMU_RTOL, SAMPLE_DT


def markdown(scenario, variant, params, contact, m, walls, figures, mujoco_overrides, mj) -> str:
    """m: metrics.measure's result; figures: the paths of the figures, beside the report."""
    lines = [f"# Cross-check: {scenario.name} ({variant} MuJoCo model)", "",
             scenario.description, "",
             "## Settings", "",
             f"- FMU: Co-Simulation, embedded RODAS at rtol = {FMU_RTOL:g}, communication step "
             f"{SAMPLE_DT} s (wall {walls['fmu_wall_s']:.2f} s)",
             f"- MuJoCo {mujoco.__version__}: `{variant}` model, contact "
             f"{dataclasses.asdict(contact)} (wall {walls['mujoco_wall_s']:.2f} s)",
             "- parameters (both engines): " + ", ".join(f"{k} = {v}" for k, v in params.items()),
             *([f"- **MuJoCo only, deliberately different**: {mujoco_overrides}"] if mujoco_overrides else []),
             "",
             "## Discrepancy MuJoCo - FMU", "",
             "| signal | max abs | RMS | tolerance | verdict |", "|---|---|---|---|---|"]
    for s in metrics.SIGNALS:
        tol = m["tolerances"].get(s)
        verdict = "" if tol is None else ("pass" if m["checks"][s] else "**FAIL**")
        tol_txt = "" if tol is None else metrics.display(tol, s)
        lines.append(f"| {s} | {metrics.display(m['max_abs_error'][s], s)} | "
                     f"{metrics.display(m['rms_error'][s], s)} | {tol_txt} | {verdict} |")
    lines += ["",
              f"- MuJoCo contact slip speed: max {m['max_slip_speed']:.3e} m/s, "
              f"RMS {m['rms_slip_speed']:.3e} m/s",
              f"- MuJoCo energy balance drift (E - E0 - actuator work): {m['mujoco_energy_drift']:.3e} J"
              + (" (the work is integrated from the 10 ms samples, which miss the ~1 ms servo "
                 "transients: with torques acting this figure is an upper bound, not MuJoCo's drift)"
                 if any(np.any(mj[k] != 0) for k in ("T_s_applied", "T_p_applied")) else ""),
              f"- FMU energy balance drift: {m['fmu_energy_drift']:.3e} J", ""]
    if m["passed"] is None:
        lines.append("**Verdict: no pass mark.** The free-yoke model drops the paper's assumption that "
                     "the yoke's x axis stays level; the table is a finding, not a test.")
    else:
        lines.append(f"**Verdict: {'PASS' if m['passed'] else 'FAIL'}** against the tolerances above.")
    lines += ["", "## Figures", ""] + [f"![{f.stem}]({f.name})" for f in figures] + [""]
    if contact == ContactSettings():
        lines += ["## Why these contact settings", "",
                  f"The cross-check runs at `{CROSSCHECK_CASE}`, the coarsest setting of MuJoCo's "
                  "contact convergence study that meets the bar: `spherical-robot contact-study "
                  "--out DIR` measures the study (the tests re-derive it; the development machine's "
                  "table is docs/contact_study.md in the source).", ""]
    return "\n".join(lines)
