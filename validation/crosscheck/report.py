"""The cross-check's summary in Markdown: settings, the discrepancy table, the verdict."""
from __future__ import annotations

import numpy as np

from ..codegen import variables
from ..engines.mujoco import CROSSCHECK_CONTACT, MJCF_NAMES, MODEL_FILES, mujoco
from . import metrics, verdict
from .contact_study import crosscheck_case, file_name
from .run import SAMPLE_DT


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


def step_text(h: float) -> str:
    return f"{h * 1e3:g} ms"


def _value(v, s) -> str:
    return "n/a" if v is None else metrics.display(v, s)


def markdown(scenario, model, params, contact, m, walls, figures, mujoco_overrides, mj,
             viewer: bool = False) -> str:
    """model: the FMU's (interface key); m: the cross-check's metrics (crosscheck.assess);
    figures: the paths of the figures, beside the report; mj: the reference (MuJoCo
    extrapolated; forces, slip and energy of its finest level). viewer: the summary shown
    inside the Rerun recording, where the figures are logged as images (figures/<name>)
    and a link to a file beside the report would not resolve."""
    ref, dom, budget = m["reference"], m["domain"], m["error_budget"]
    steps = ref["timesteps"]
    mjcf = f"{MJCF_NAMES[model]} model `{MODEL_FILES[model].name}`"
    rtol, rtol_fine = budget["fmu_rtol"]
    lines = [f"# Cross-check: {scenario.name} ({variables.model(model).identifier} FMU, "
             f"{MJCF_NAMES[model]} MuJoCo model)", "",
             scenario.description, "",
             "## Settings", "",
             f"- FMU: Co-Simulation, embedded RODASP at rtol = {rtol:g}, communication step "
             f"{SAMPLE_DT} s (wall {walls['fmu_wall_s']:.2f} s); its own solver error measured "
             f"against a run at rtol = {rtol_fine:g} (wall {walls['fmu_fine_wall_s']:.2f} s)",
             f"- MuJoCo {mujoco.__version__}: {mjcf}, {contact_line(contact)}",
             f"- MuJoCo's ladder: steps {', '.join(step_text(h) for h in steps)} (wall "
             + ", ".join(f"{w:.2f}" for w in ref["mujoco_wall_s"]) + f" s; the ladder {walls['mujoco_wall_s']:.2f} s); "
             f"the reference is {ref['method']}",
             "- parameters (both engines): " + ", ".join(f"{k} = {v}" for k, v in params.items()),
             *([f"- **MuJoCo only, deliberately different**: {mujoco_overrides}"] if mujoco_overrides else []),
             "",
             f"**Verdict: {verdict.LABELS[m['verdict']].strip('*')}**" + (
                 " against the tolerances below, the reference's error within "
                 f"{ref['fraction']:g} of each." if m["verdict"] == verdict.PASS else ":"), ""]
    lines += [f"- {r}" for r in m["verdict_reasons"]] + ([""] if m["verdict_reasons"] else [])
    lines += ["## Discrepancy MuJoCo - FMU", "",
              f"MuJoCo extrapolated to a zero step from its finest two steps "
              f"({step_text(steps[-2])}, {step_text(steps[-1])}).", "",
              "| signal | max abs | RMS | tolerance | reference error | verdict |", "|---|---|---|---|---|---|"]
    for s in m["errors"]:
        tol = m["tolerances"].get(s)
        if tol is None:
            check, tol_txt, ref_txt = "", "", ""
        else:
            check = "pass" if m["checks"][s] else "**over**"
            tol_txt = metrics.display(tol, s)
            ref_txt = _value(ref["error_estimate"][s], s) + ("" if ref["trusted"][s] else " **untrusted**")
        lines.append(f"| {s} | {metrics.display(m['max_abs_error'][s], s)} | "
                     f"{metrics.display(m['rms_error'][s], s)} | {tol_txt} | {ref_txt} | {check} |")
    lines += ["", "## Error budget", "",
              "Each judged discrepancy against what it could be made of: MuJoCo's step error (of the run "
              f"at {step_text(steps[0])} and of the finest, {step_text(steps[-1])}, against the extrapolation), "
              "what is left of it after the extrapolation (the reference's error), and the FMU's own "
              f"solver error (rtol {rtol:g} against {rtol_fine:g}). The rest is the contact's and the "
              "models' difference, which the ladder cannot separate (the slip and lift-off below).", "",
              f"| signal | tolerance | discrepancy | MuJoCo step error at {step_text(steps[0])} | "
              f"at {step_text(steps[-1])} | reference error | observed order | FMU solver error |",
              "|---|---|---|---|---|---|---|---|"]
    for s, b in budget["signals"].items():
        order = b["observed_order"]
        lines.append(f"| {s} | {metrics.display(b['tolerance'], s)} | {metrics.display(b['discrepancy'], s)} | "
                     f"{metrics.display(b['mujoco_step_error_at_h'], s)} | "
                     f"{metrics.display(b['mujoco_step_error_at_finest'], s)} | {_value(b['reference_error'], s)} | "
                     f"{'n/a' if order is None else f'{order:.2f}'} | {metrics.display(b['fmu_solver_error'], s)} |")
    judged = list(budget["signals"])
    lines += ["", "### The ladder", "",
              "| step | " + " | ".join(f"MuJoCo - FMU {s}" for s in judged)
              + " | max slip [m/s] | slip distance [m] | MuJoCo wall [s] |",
              "|---|" + "---|" * (len(judged) + 3)]
    contact_budget = budget["contact"]
    for k, h in enumerate(steps):
        lines.append(f"| {step_text(h)} | "
                     + " | ".join(metrics.display(ref["discrepancy_per_level"][s][k], s) for s in judged)
                     + f" | {contact_budget['max_slip_speed'][k]:.3e} | {contact_budget['slip_distance'][k]:.3e} | "
                     f"{ref['mujoco_wall_s'][k]:.2f} |")
    lines += ["", "Observed orders, from the differences of successive levels (p = log2 of their ratio): "
              + "; ".join(f"{s} " + ", ".join("n/a" if p is None else f"{p:.2f}" for p in ref["observed_orders"][s])
                          for s in judged) + f" (expected {ref['expected_order']:g}). The slip distance is "
              "integrated over the samples (the ~1 ms slip peaks at the servo kicks fall between them; the "
              "maximum is over every step).", ""]
    source = {"fmu": "the FMU's normal_force output, at the samples"
                     + (" and, in a lift-off, at the embedded solver's points (its warnings)"
                        if dom.get("fmu_points") == "solver" else ""),
              "mujoco": "MuJoCo's contact (the FMU's trajectory has no normal_force), the minimum over every step"}
    lines += ["### Domain: the floor's normal force", "",
              f"- normal force min {dom['normal_force_min']:.3f} N, from {source[dom['source']]}",
              f"- friction ratio max {dom['friction_ratio_max']:.3g}, from "
              + ("the FMU's friction_ratio output" if dom["friction_ratio_source"] == "fmu"
                 else "MuJoCo's contact force at the samples (tangential / normal)")]
    if dom["lift_off_detail"]:
        for d in dom["lift_off_detail"]:
            impulse = "unknown (still pulling at the end)" if d["pull_impulse"] is None else f"{d['pull_impulse']:.3e} N.s"
            what = (f"the FMU's floor pulls, pull impulse {impulse}, normal force down to "
                    f"{d['normal_force_min']:.3f} N (at the {'solver' if d.get('at') == 'solver' else 'sample'}'s "
                    "points)" if d["by"] == "fmu" else
                    f"MuJoCo's contact has no force for {d['no_contact_s'] * 1e3:g} ms (at {step_text(steps[-1])})")
            lines.append(f"- lift-off {d['start']:g}-{d['end']:g} s: {what}")
    elif dom.get("floor") == "coulomb":
        flights = dom.get("flight", [])
        lines += [f"- MuJoCo's contact has no force for {d['no_contact_s'] * 1e3:.3g} ms in {d['start']:g}-{d['end']:g} s "
                  f"(at {step_text(steps[-1])}); the FMU " + ("leaves the floor there too" if d.get("fmu_flies")
                                                              else "stays on the floor (it slides or rolls)")
                  for d in flights]
        if not flights:
            lines.append("- MuJoCo's contact keeps its force throughout")
    else:
        lines.append("- no lift-off: the floor pushes throughout, in both engines")
    lines += [f"- slip at {d['start']:g} s: rolling needs friction_ratio {d['friction_ratio']:.3g} > mu = {d['mu']:g} "
              "(the FMU's warning; it keeps rolling)" for d in dom.get("slip", [])]
    lines += ["",
              f"- MuJoCo contact slip speed: max {m['max_slip_speed']:.3e} m/s over every MuJoCo step "
              f"({step_text(steps[-1])}), RMS {m['rms_slip_speed']:.3e} m/s over the "
              f"{SAMPLE_DT * 1e3:g} ms samples",
              f"- MuJoCo energy balance drift (E - E0 - actuator work, at {step_text(steps[-1])}): "
              f"{m['mujoco_energy_drift']:.3e} J"
              + (" (the work is integrated from the 10 ms samples, which miss the ~1 ms servo "
                 "transients: with torques acting this figure is an upper bound, not MuJoCo's drift)"
                 if any(np.any(mj[k] != 0) for k in ("T_s_applied", "T_p_applied")) else ""),
              f"- FMU energy balance drift: {m['fmu_energy_drift']:.3e} J", ""]
    if viewer:
        lines += ["## Figures", "",
                  "In this recording as images, in the tabs beside this summary: "
                  + ", ".join(f"`figures/{f.stem}`" for f in figures) + ".", ""]
    else:
        lines += ["## Figures", ""] + [f"![{f.stem}]({f.name})" for f in figures] + [""]
    if contact == CROSSCHECK_CONTACT[model]:
        lines += ["## Why these contact settings", "",
                  f"The ladder starts at `{crosscheck_case(model)}`, the coarsest setting of MuJoCo's "
                  f"contact convergence study of this model that meets its bar: `spherical-robot contact-study "
                  f"--model {model.replace('_', '-')} --out DIR` measures the study (the tests re-derive it; "
                  f"the development machine's table is docs/{file_name(model)} in the source).", ""]
    return "\n".join(lines)
