"""The MuJoCo cross-check: one scenario through the FMU and through MuJoCo on the
same parameters and inputs; discrepancies, pass/fail, report, figures, Rerun recording."""
from __future__ import annotations

import dataclasses
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from . import plots, rerun_log, scenarios
from .engines import fmu as fmu_engine, mujoco as mujoco_engine

SIGNALS = ("phi", "theta", "psi_dot", "beta", "X", "Z")
UNITS = {"phi": "rad", "theta": "rad", "psi_dot": "rad/s", "beta": "rad", "X": "m", "Z": "m"}
# The bar for the equivalent model (the issue's, for the default robot's turning
# manoeuvre; the other scenarios are held to the same bar). Signals without an
# entry are reported, not judged.
TOLERANCES = {"phi": math.radians(1.0), "theta": math.radians(0.3), "X": 0.02, "Z": 0.02}
FMU_RTOL = 1e-8
SAMPLE_DT = 0.01
# The study's name of MuJoCo's default contact settings, which the cross-check
# runs: the coarsest setting of the study that meets the bar on the turning
# manoeuvre (tests/test_crosscheck.py re-derives this choice).
CROSSCHECK_CASE = "discrete, solref 1e-6, dt 1 ms"


def study_cases() -> dict[str, mujoco_engine.ContactSettings]:
    """Contact settings from MuJoCo's defaults to stiff contact and small steps.

    Two ladders: contact stiffness at a 0.2 ms step (soft -> stiff solref), then
    the step size at the stiffest contact (1 ms -> 0.05 ms)."""
    C = mujoco_engine.ContactSettings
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



class ProgressBar:
    def __init__(self, label: str, stream=sys.stderr, width: int = 40):
        self.label, self.stream, self.width, self.last = label, stream, width, -1

    def __call__(self, fraction: float) -> None:
        filled = int(round(self.width * min(max(fraction, 0.0), 1.0)))
        if filled == self.last:
            return
        self.last = filled
        self.stream.write(f"\r{self.label} [{'#' * filled}{'.' * (self.width - filled)}] "
                          f"{100 * fraction:5.1f} %")
        if fraction >= 1.0:
            self.stream.write("\n")
        self.stream.flush()


def run_engines(fmu_path, scenario: scenarios.Scenario, params: dict, *, variant="equivalent",
                contact: mujoco_engine.ContactSettings | None = None, progress=True,
                mujoco_overrides: dict | None = None):
    t0 = time.perf_counter()
    fmu = fmu_engine.simulate_cs(fmu_path, scenario, params, step=SAMPLE_DT, rtol=FMU_RTOL)
    fmu_wall = time.perf_counter() - t0
    bar = ProgressBar(f"MuJoCo ({variant}) {scenario.name}") if progress else None
    t0 = time.perf_counter()
    mj = mujoco_engine.simulate_scenario(scenario, {**params, **(mujoco_overrides or {})}, variant=variant,
                                         contact=contact, sample_dt=SAMPLE_DT, progress=bar)
    mj_wall = time.perf_counter() - t0
    if not mj.on_grid_of(fmu):
        raise RuntimeError("the two engines did not report on the same time grid")
    return fmu, mj, {"fmu_wall_s": fmu_wall, "mujoco_wall_s": mj_wall}


def angle_difference(a, b):
    """a - b for angles, in (-pi, pi]: a full turn is no discrepancy."""
    return (a - b + np.pi) % (2 * np.pi) - np.pi


def metrics(fmu: dict, mj: dict, variant: str) -> dict:
    errors = {}
    for s in SIGNALS:
        d = mj[s] - fmu[s]
        if s in ("phi", "theta", "beta"):
            d = angle_difference(mj[s], fmu[s])
        errors[s] = d
    max_abs = {s: float(np.max(np.abs(e))) for s, e in errors.items()}
    rms = {s: float(np.sqrt(np.mean(e**2))) for s, e in errors.items()}
    # MuJoCo's energy balance: E(t) - E(0) - work of its actuators (trapezoid on
    # the samples, so servo transients shorter than a sample blur it)
    power = mj["T_s_applied"] * mj["psi_dot"] + mj["T_p_applied"] * mj["beta_dot"]
    work = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * np.diff(mj["time"]))])
    balance = mj["energy"] - mj["energy"][0] - work
    judged = variant == "equivalent"
    checks = {s: max_abs[s] <= tol for s, tol in TOLERANCES.items()}
    return {
        "errors": errors,
        "max_abs_error": max_abs,
        "rms_error": rms,
        "max_slip_speed": float(np.max(mj.get("slip_speed_max", mj["slip_speed"]))),
        "rms_slip_speed": float(np.sqrt(np.mean(mj["slip_speed"] ** 2))),
        "mujoco_energy_drift": float(np.max(np.abs(balance))),
        "fmu_energy_drift": float(np.max(np.abs(fmu["energy"] - fmu["energy"][0]
                                                - (fmu["actuator_work"] - fmu["actuator_work"][0])))),
        "tolerances": dict(TOLERANCES) if judged else {},
        "checks": checks if judged else {},
        "passed": bool(all(checks.values())) if judged else None,
    }


def _fmt(value, unit):
    if unit == "rad":
        return f"{math.degrees(value):.4f} deg"
    if unit == "rad/s":
        return f"{value:.3e} rad/s"
    return f"{100 * value:.3f} cm"


def report_markdown(scenario, variant, params, contact, m, walls, figures, mujoco_overrides, mj) -> str:
    lines = [f"# Cross-check: {scenario.name} ({variant} MuJoCo model)", "",
             scenario.description, "",
             "## Settings", "",
             f"- FMU: Co-Simulation, embedded RODAS at rtol = {FMU_RTOL:g}, communication step "
             f"{SAMPLE_DT} s (wall {walls['fmu_wall_s']:.2f} s)",
             f"- MuJoCo {mujoco_engine.mujoco.__version__}: `{variant}` model, contact "
             f"{dataclasses.asdict(contact)} (wall {walls['mujoco_wall_s']:.2f} s)",
             "- parameters (both engines): " + ", ".join(f"{k} = {v}" for k, v in params.items()),
             *([f"- **MuJoCo only, deliberately different**: {mujoco_overrides}"] if mujoco_overrides else []),
             "",
             "## Discrepancy MuJoCo - FMU", "",
             "| signal | max abs | RMS | tolerance | verdict |", "|---|---|---|---|---|"]
    for s in SIGNALS:
        tol = m["tolerances"].get(s)
        verdict = "" if tol is None else ("pass" if m["checks"][s] else "**FAIL**")
        tol_txt = "" if tol is None else _fmt(tol, UNITS[s])
        lines.append(f"| {s} | {_fmt(m['max_abs_error'][s], UNITS[s])} | "
                     f"{_fmt(m['rms_error'][s], UNITS[s])} | {tol_txt} | {verdict} |")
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
    lines += ["## Why these contact settings", "",
              f"The cross-check runs at `{CROSSCHECK_CASE}`, the coarsest setting of MuJoCo's "
              "contact convergence study that meets the bar: `spherical-robot contact-study "
              "--out DIR` measures the study (the tests re-derive it; the development machine's "
              "table is docs/contact_study.md in the source).", ""]
    return "\n".join(lines)


def discrepancy_figure(t, m, mj, path):
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(4, 2, figsize=(11, 10), constrained_layout=True)
    for ax, s in zip(axes.flat, SIGNALS):
        e = m["errors"][s]
        scale, unit = ((180 / math.pi, "deg") if UNITS[s] == "rad" else
                       (1.0, "rad/s") if UNITS[s] == "rad/s" else (100.0, "cm"))
        ax.plot(t, e * scale)
        tol = m["tolerances"].get(s)
        if tol:
            ax.axhline(tol * scale, color="r", ls="--", lw=0.8)
            ax.axhline(-tol * scale, color="r", ls="--", lw=0.8)
        ax.set_title(f"MuJoCo - FMU: {s}")
        ax.set_ylabel(unit)
        ax.grid(True, alpha=0.3)
    ax = axes.flat[6]
    ax.semilogy(t, np.maximum(mj.get("slip_speed_max", mj["slip_speed"]), 1e-12))
    ax.set_title("MuJoCo contact slip speed (max per sample)")
    ax.set_ylabel("m/s")
    ax.grid(True, alpha=0.3)
    axes.flat[7].axis("off")
    for ax in axes.flat[:7]:
        ax.set_xlabel("t [s]")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def crosscheck(fmu_path, scenario: scenarios.Scenario, out_dir, params: dict | None = None,
               variant: str = "equivalent", contact: mujoco_engine.ContactSettings | None = None,
               progress: bool = True, mujoco_overrides: dict | None = None) -> dict:
    """Run, judge and report; returns the metrics (without the error arrays).

    mujoco_overrides: parameters given to MuJoCo only, to see that (and how much)
    the check fails when the two sides do not describe the same robot."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    params = dict(params or {})
    contact = contact or mujoco_engine.ContactSettings()
    fmu, mj, walls = run_engines(fmu_path, scenario, params, variant=variant, contact=contact,
                                 progress=progress, mujoco_overrides=mujoco_overrides)
    m = metrics(fmu, mj, variant)
    p = {**scenario.with_parameters(params), "rtol": FMU_RTOL}
    figures = [out / "eight_panels.png", out / "discrepancy.png"]
    plots.eight_panels({"FMU": fmu, f"MuJoCo ({variant})": mj}, figures[0],
                       title=f"{scenario.name}: FMU and MuJoCo")
    discrepancy_figure(fmu["time"], m, mj, figures[1])
    summary = report_markdown(scenario, variant, p, contact, m, walls, figures, mujoco_overrides, mj)
    (out / "report.md").write_text(summary)
    result = {k: v for k, v in m.items() if k != "errors"}
    result.update(scenario=scenario.name, variant=variant, parameters=p,
                  mujoco_overrides=dict(mujoco_overrides or {}),
                  contact=dataclasses.asdict(contact), **walls)
    (out / "metrics.json").write_text(json.dumps(result, indent=2, default=float))
    rerun_log.log_crosscheck(out / "crosscheck.rrd", {"fmu": fmu, "mujoco": mj}, m["errors"],
                             mj["slip_speed"], summary, p, title=f"crosscheck {scenario.name}")
    return result


def contact_study(fmu_path, params: dict | None = None, cases=None, progress=False) -> list[dict]:
    """The turning manoeuvre at every contact setting: discrepancy to the FMU, slip, wall time."""
    cases = study_cases() if cases is None else cases
    rows = []
    for label, contact in cases.items():
        fmu, mj, walls = run_engines(fmu_path, scenarios.TURNING, dict(params or {}),
                                     contact=contact, progress=progress)
        m = metrics(fmu, mj, "equivalent")
        rows.append({"label": label, "contact": dataclasses.asdict(contact),
                     "max_abs_error": m["max_abs_error"], "max_slip_speed": m["max_slip_speed"],
                     "rms_slip_speed": m["rms_slip_speed"], "passed": m["passed"],
                     "mujoco_wall_s": walls["mujoco_wall_s"]})
    return rows


def coarsest_passing(rows: list[dict]) -> str | None:
    """The cheapest setting (MuJoCo wall time) that meets the bar."""
    passing = [r for r in rows if r["passed"]]
    return min(passing, key=lambda r: r["mujoco_wall_s"])["label"] if passing else None


def format_study(rows: list[dict]) -> str:
    lines = ["| MuJoCo contact setting | max abs d phi | d theta | d X | d Z | max slip [m/s] | "
             "RMS slip [m/s] | meets bar | MuJoCo wall [s] |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        e = r["max_abs_error"]
        lines.append(f"| {r['label']} | {math.degrees(e['phi']):.4f} deg | {math.degrees(e['theta']):.4f} deg | "
                     f"{100 * e['X']:.3f} cm | {100 * e['Z']:.3f} cm | {r['max_slip_speed']:.2e} | "
                     f"{r['rms_slip_speed']:.2e} | {'yes' if r['passed'] else 'no'} | "
                     f"{r['mujoco_wall_s']:.2f} |")
    return "\n".join(lines)
