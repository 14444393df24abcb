"""The paper's model against the physical robot (`spherical-robot compare-models`).

Both FMUs, SphericalRobot (the paper's level yoke) and SphericalRobotFreeYoke
(the yoke pitches about the drive axis), run one scenario on the same inputs
and parameters. compare() writes report.md (the paper's claims judged on each
model, with the numbers, and how far the robots part), comparison.json, the
figures and a Rerun recording, comparison.rrd (both robots in 3D, heading,
wobble, yoke pitch)."""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from . import claims
from ..codegen import variables
from ..crosscheck import figures, metrics, rerun_log, verdict
from ..report.figures import eight_panels
from ..crosscheck.run import FMU_RTOL, SAMPLE_DT
from ..engines import fmu as fmu_engine
from ..model.scenarios import Scenario

BASE = variables.PAPER.key                  # the differences are each model less the paper's
SIGNALS = ("phi", "theta", metrics.YOKE_PITCH, "psi_dot", "beta", "X", "Z")
DIFFERENCE = f"{variables.FREE_YOKE.key} - {BASE}"


def _phases(scenario: Scenario):
    """The turning manoeuvre's phases, or None: the paper's claims are about that manoeuvre."""
    try:
        return claims.Phases.of(scenario)
    except ValueError:
        return None


#: the communication step with a motor set: the servo's transients, which the limits are about
#: (the floor's pull at 20 s lasts about a millisecond), need the outputs at 1 ms
LIMITS_STEP = 0.001


def compare(fmus: dict, scenario: Scenario, out_dir, params: dict | None = None,
            limits: dict | None = None, floor: str = "rolling") -> dict:
    """Run both models (fmus: {model key: FMI 3.0 FMU}, each the model's on `floor`: its
    rolling FMU or its Coulomb one) and write the report, comparison.json, the figures and
    comparison.rrd into out_dir; returns the figures of comparison.json. limits: a motor set
    (model.motors), under which the claims are judged, each robot also run without it for the
    section on the motors."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    params = dict(params or {})
    step = LIMITS_STEP if limits else SAMPLE_DT
    runs, walls, ideal = {}, {}, {}
    warned = {key: {"ideal": [], "limited": []} for key in variables.MODELS}
    for key in variables.MODELS:
        t0 = time.perf_counter()
        runs[key] = fmu_engine.simulate_cs(fmus[key], scenario, {**params, **(limits or {})}, step=step,
                                           rtol=FMU_RTOL, warnings=warned[key]["limited"] if limits else None)
        walls[key] = time.perf_counter() - t0
        if limits:
            ideal[key] = fmu_engine.simulate_cs(fmus[key], scenario, params, step=step, rtol=FMU_RTOL,
                                                warnings=warned[key]["ideal"])
    motors = _motors(runs, ideal, limits, warned) if limits else None
    phases = _phases(scenario)
    verdicts = {key: claims.evaluate(run, scenario) for key, run in runs.items()} if phases else {}
    robots = _robots(runs, scenario)
    tables = {key: variables.on_floor(key, floor) for key in runs}
    p = {key: {**scenario.with_parameters({**params, **(limits or {})}, model=tables[key]), "rtol": FMU_RTOL}
         for key in runs}
    result = {"scenario": scenario.name, "floor": floor, "communication_step_s": step, "rtol": FMU_RTOL,
              "motor_limits": motors,
              "fmus": {key: str(path) for key, path in fmus.items()}, "wall_s": walls, "parameters": p,
              "claims": {key: [c.as_dict() for c in v.values()] for key, v in verdicts.items()},
              "robots": robots}
    (out / "comparison.json").write_text(json.dumps(result, indent=2, default=float) + "\n")

    labels = {key: tables[key].identifier for key in runs}
    by_label = {labels[key]: run for key, run in runs.items()}
    pictures = [out / "eight_panels.png", out / "models.png"]
    eight_panels(by_label, pictures[0], title=f"{scenario.name}: the paper's model and the free yoke")
    # the means the heading claim is judged on, on the circle and after it
    averages = ({labels[key]: tuple(np.concatenate(pair) for pair in zip(claims.period_means(run, *phases.circle),
                                                                         claims.period_means(run, *phases.after)))
                 for key, run in runs.items()} if phases else None)
    figures.models(by_label, pictures[1], title=f"{scenario.name}: heading, wobble, yoke pitch",
                   averages=averages)
    summary = markdown(scenario, labels, p, verdicts, robots, walls, pictures, step, motors)
    (out / "report.md").write_text(summary)
    base = runs[BASE]
    # plain differences: phi is a continuous state, a wrapped difference would hide whole turns
    differences = {s: run[s] - base[s] for key, run in runs.items() if key != BASE for s in metrics.SIGNALS}
    rerun_log.log_crosscheck(out / "comparison.rrd", by_label, differences, None, summary, p[BASE],
                             title=f"compare-models {scenario.name}", signals=SIGNALS, difference=DIFFERENCE,
                             figures={f.stem: f for f in pictures})
    return result


def _motors(runs: dict, ideal: dict, limits: dict, warned: dict) -> dict:
    """What the motor set changes, per robot: the peak torques and the smallest normal force
    with the limits and without (ideal), the lift-offs the FMU warned of, and how long each
    motor is saturated."""
    dt = float(next(iter(runs.values())).time[1] - next(iter(runs.values())).time[0])
    rows = {}
    for key, run in runs.items():
        rows[key] = {
            "limits": dict(limits),
            "peak_T_s_N_m": {"ideal": float(np.max(np.abs(ideal[key]["T_s_applied"]))),
                             "limited": float(np.max(np.abs(run["T_s_applied"])))},
            "peak_T_p_N_m": {"ideal": float(np.max(np.abs(ideal[key]["T_p_applied"]))),
                             "limited": float(np.max(np.abs(run["T_p_applied"])))},
            "saturated_s": {m: float(np.sum(run[f"{m}_saturated"]) * dt) for m in ("T_s", "T_p")},
            "min_normal_force_N": {"ideal": float(np.min(ideal[key]["normal_force"])),
                                   "limited": float(np.min(run["normal_force"]))},
            "min_normal_force_at_s": {"ideal": float(ideal[key].time[np.argmin(ideal[key]["normal_force"])]),
                                      "limited": float(run.time[np.argmin(run["normal_force"])])},
            "lift_offs": {case: verdict.fmu_warned_lift_off(texts, run.time[-1]) for case, texts in warned[key].items()},
        }
    return rows


def _motors_section(labels: dict, motors: dict) -> list[str]:
    keys = list(labels)
    limits = next(iter(motors.values()))["limits"]
    head = "| | " + " | ".join(f"`{labels[k]}`" for k in keys) + " |"
    lines = ["## The motors' limits", "",
             "The claims above are judged with the motor set " + ", ".join(f"{k} = {v:g}" for k, v in limits.items())
             + "; each robot is also run without limits (the paper's ideal motors, `ideal`). Outputs at every "
             f"communication point ({LIMITS_STEP * 1e3:g} ms).", "",
             head.replace("| |", "| figure |", 1), "|---|" + "---|" * len(keys)]

    def cell(k, field, fmt):
        return f"{fmt.format(motors[k][field]['ideal'])} ideal, {fmt.format(motors[k][field]['limited'])} limited"
    lines.append("| peak hull torque abs(T_s) | " + " | ".join(cell(k, "peak_T_s_N_m", "{:.3g} N.m") for k in keys) + " |")
    lines.append("| peak pendulum torque abs(T_p) | " + " | ".join(cell(k, "peak_T_p_N_m", "{:.3g} N.m") for k in keys) + " |")
    lines.append("| time saturated (T_s, T_p) | " + " | ".join(
        "{:.3f} s, {:.3f} s".format(motors[k]["saturated_s"]["T_s"], motors[k]["saturated_s"]["T_p"]) for k in keys) + " |")
    lines.append("| smallest normal force at the communication points (at) | " + " | ".join(
        "{:.3g} N ({:.3f} s) ideal, {:.3g} N ({:.3f} s) limited".format(
            motors[k]["min_normal_force_N"]["ideal"], motors[k]["min_normal_force_at_s"]["ideal"],
            motors[k]["min_normal_force_N"]["limited"], motors[k]["min_normal_force_at_s"]["limited"]) for k in keys) + " |")

    def warned(found):
        return ("none" if not found else ", ".join(f"{w['start']:.6f}-{w['end']:.6f} s, down to "
                                                   f"{w['normal_force_min']:.3g} N" for w in found))
    lines.append("| lift-offs the FMU warned of (at its solver's points) | " + " | ".join(
        f"{warned(motors[k]['lift_offs']['ideal'])} ideal; {warned(motors[k]['lift_offs']['limited'])} limited"
        for k in keys) + " |")
    for k in keys:
        lifts = motors[k]["lift_offs"]
        lines.append("")
        lines.append(f"`{labels[k]}`: " + (
            "with ideal motors the floor would have to pull (the FMU warns of a normal force below 0: the real "
            "robot would lift off); with these it need not: the lift-off goes with the limits."
            if lifts["ideal"] and not lifts["limited"] else
            "the floor would have to pull even with these limits: the robot would still lift off."
            if lifts["limited"] else "the floor never has to pull, with ideal motors or these."))
    return lines + [""]


def _sample(run, t: float) -> int:
    return int(np.argmin(np.abs(run.time - t)))


def _range_deg(run, name: str, a: float, b: float) -> list[float]:
    x = np.degrees(run[name][claims.window(run, a, b)])
    return [float(x.min()), float(x.max())]


def _robots(runs: dict, scenario: Scenario) -> dict:
    """How each robot moved, at the input switches and the end, and how far apart they end up."""
    times = sorted(set(scenario.switch_times()) | {scenario.t_end})
    intervals = list(zip([0.0] + times[:-1], times))
    base = runs[BASE]
    rows = {}
    for key, run in runs.items():
        centre = np.stack([run["X"], run["Z"]], -1)
        pitch = metrics.YOKE_PITCH
        row = {"phi_deg_at": {t: float(np.degrees(run["phi"][_sample(run, t)])) for t in times},
               "X_Z_end_m": centre[-1].tolist(),
               "max_abs_theta_deg": float(np.degrees(np.max(np.abs(run["theta"])))),
               "alpha_range_deg": ({f"{a:g}-{b:g} s": _range_deg(run, pitch, a, b) for a, b in intervals}
                                   if pitch in run else None)}
        if key != BASE:
            d_phi = np.degrees(run["phi"] - base["phi"])
            distance = np.hypot(run["X"] - base["X"], run["Z"] - base["Z"])
            row.update(heading_difference_deg_at={t: float(d_phi[_sample(run, t)]) for t in times},
                       max_abs_heading_difference_deg=float(np.max(np.abs(d_phi))),
                       centre_distance_end_m=float(distance[-1]), max_centre_distance_m=float(np.max(distance)))
        rows[key] = row
    return rows


def _md(text: str) -> str:
    """Text for a Markdown table cell: a | would end the cell."""
    return text.replace("|", "\\|")


def _claims_section(labels, verdicts) -> list[str]:
    """The verdicts per claim and model, then each claim's numbers and conditions."""
    keys = list(labels)
    head = "| | " + " | ".join(f"`{labels[k]}`" for k in keys) + " |"
    rule = "|---|" + "---|" * len(keys)
    first = next(iter(verdicts.values()))
    lines = ["## The paper's claims", ""]
    for key in (k for k in keys if k != BASE):
        failed = [c for c in verdicts[key].values() if not c.holds]
        lines.append(f"For `{labels[key]}` {len(first) - len(failed)} of {len(first)} claims hold"
                     + ("; " + "; ".join(
                         f"**{c.key}** does not (not met: " + ", ".join(t for t, met in c.conditions if not met)
                         + "; measured: " + ", ".join(f"{n.label} {n}" for n in c.numbers.values()) + ")"
                         for c in failed) if failed else "") + ".")
    lines += ["", head.replace("| |", "| claim |", 1), rule]
    for ck, c in first.items():
        lines.append(f"| **{ck}**: {_md(c.statement)} | " + " | ".join(
            "holds" if verdicts[k][ck].holds else "**does not hold**" for k in keys) + " |")
    for ck, c in first.items():
        lines += ["", f"### {ck}", "", c.statement, "", head.replace("| |", "| measured |", 1), rule]
        for nk, n in c.numbers.items():
            lines.append(f"| {_md(n.label)} | " + " | ".join(_md(str(verdicts[k][ck].numbers[nk])) for k in keys) + " |")
        for i, (text, _) in enumerate(c.conditions):
            lines.append(f"| condition: {_md(text)} | " + " | ".join(
                "met" if verdicts[k][ck].conditions[i][1] else "**not met**" for k in keys) + " |")
    return lines + [""]


def markdown(scenario, labels, params, verdicts, robots, walls, pictures, step=SAMPLE_DT, motors=None) -> str:
    keys = list(labels)
    head = "| | " + " | ".join(f"`{labels[k]}`" for k in keys) + " |"
    rule = "|---|" + "---|" * len(keys)
    lines = [f"# The paper's model and the free yoke: {scenario.name}", "", scenario.description, "",
             "## Settings", "",
             f"- both FMUs (FMI 3.0): Co-Simulation, embedded RODASP at rtol = {FMU_RTOL:g}, communication "
             f"step {step:g} s, the same inputs (wall " + ", ".join(f"{labels[k]} {walls[k]:.2f} s" for k in keys) + ")",
             "- parameters (both models): " + ", ".join(f"{k} = {v}" for k, v in params[BASE].items())]
    for key in keys:
        extra = {k: v for k, v in params[key].items() if k not in params[BASE]}
        if extra:
            lines.append(f"- `{labels[key]}` only: " + ", ".join(f"{k} = {v}" for k, v in extra.items()))
    lines.append("")
    if verdicts:
        lines += _claims_section(labels, verdicts)
    else:
        lines += ["## The paper's claims", "", f"The paper's claims are about the turning manoeuvre; "
                  f"`{scenario.name}` has none to judge.", ""]
    if motors:
        lines += _motors_section(labels, motors)
    lines += ["## How the two robots move", "", head.replace("| |", "| figure |", 1), rule]
    times = list(robots[BASE]["phi_deg_at"])
    for t in times:
        lines.append(f"| heading phi at {t:g} s | " + " | ".join(f"{robots[k]['phi_deg_at'][t]:.2f} deg" for k in keys) + " |")
    lines.append("| hull centre (X, Z) at the end | " + " | ".join(
        "({:.3f}, {:.3f}) m".format(*robots[k]["X_Z_end_m"]) for k in keys) + " |")
    lines.append("| max abs theta | " + " | ".join(f"{robots[k]['max_abs_theta_deg']:.2f} deg" for k in keys) + " |")
    for window in next((r["alpha_range_deg"] for r in robots.values() if r["alpha_range_deg"]), {}):
        lines.append(f"| yoke pitch alpha, {window} | " + " | ".join(
            "{:.2f} .. {:.2f} deg".format(*robots[k]["alpha_range_deg"][window]) if robots[k]["alpha_range_deg"]
            else "0 (level by the model)" for k in keys) + " |")
    lines.append("")
    for key in (k for k in keys if k != BASE):
        r = robots[key]
        lines.append(f"`{labels[key]}` less `{labels[BASE]}`: heading " + ", ".join(
            f"{d:+.2f} deg at {t:g} s" for t, d in r["heading_difference_deg_at"].items())
            + f" (max {r['max_abs_heading_difference_deg']:.2f} deg); the hull centres end "
              f"{r['centre_distance_end_m']:.3f} m apart (max {r['max_centre_distance_m']:.3f} m).")
    lines += ["", "## Figures", ""] + [f"![{f.stem}]({f.name})" for f in pictures] + [
        "", "The Rerun recording `comparison.rrd` (`spherical-robot view comparison.rrd`) shows both robots "
        "in 3D, the heading, wobble and yoke pitch, and the differences.", ""]
    return "\n".join(lines)
