"""The MuJoCo cross-check: a scenario through the FMU and through MuJoCo on the
same parameters and inputs (`run`), MuJoCo at a ladder of steps and extrapolated to a
zero step, with the error that remains (`ladder`), the discrepancies (`metrics`), the
error budget (`budget`), the verdict and the domain (`verdict`), the summary (`report`),
the figures (`figures`) and a Rerun recording (`rerun_log`), all written by
crosscheck(); and the study that chose MuJoCo's contact settings (`contact_study`)."""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from ..engines import fmu as fmu_engine
from ..engines.mujoco import CROSSCHECK_CONTACT, MJCF_NAMES, MODEL_FILES, ContactSettings
from ..model import floor
from ..model.scenarios import Scenario, with_start_values
from ..model.trajectory import Trajectory
from ..report.figures import eight_panels
from ..report.progress import ProgressBar
from . import budget, figures, ladder, metrics, report, rerun_log, verdict
from .run import FMU_RTOL, SAMPLE_DT, run_fmu

# how far the recording draws the MuJoCo robot from the FMU's, in hull radii (along world Z)
SEPARATION_RADII = 3.0
# the FMU's rtol and the finer one its own solver error is measured against
FMU_RTOLS = (FMU_RTOL, FMU_RTOL / ladder.FMU_RTOL_FACTOR)


def head(run: Trajectory, n: int) -> Trajectory:
    """The first n samples of a run."""
    return Trajectory(run.time[:n], {k: v[:n] for k, v in run.signals.items()}, run.info)


def assess(fmu: Trajectory, fmu_fine: Trajectory, lad: ladder.Ladder, model: str,
           rtols=FMU_RTOLS, floor: str = "rolling") -> dict:
    """The FMU (at rtols[0]; fmu_fine at rtols[1]) against the ladder's reference: the
    metrics (metrics.measure's, with the error arrays), `reference`, `domain`,
    `error_budget`, `verdict`, `verdict_reasons`, and `passed` (True for a pass only).
    floor: the FMU's (verdict.domain)."""
    est = lad.estimate
    m = metrics.measure(fmu, est.reference, model)
    dom = verdict.domain(fmu, lad.levels[-1], est.steps[-1], floor)
    trusted = {s: est.signal_trusted(s) for s, e in est.signals.items() if e.tolerance is not None}
    # MuJoCo's lift-off is believed where its contact is: not where it slides whatever the
    # step (a soft contact bounces off the floor at every servo kick); the FMU's always, and
    # its slips (rolling needs more friction than mu) too
    lift_off = verdict.domain_left(dom, believe_mujoco=not est.compliance_reasons)
    # the samples up to the first lift-off: a run that fails there fails in the domain
    before = _checks_before(fmu, lad, model, lift_off[0][0]) if lift_off else None
    v = verdict.decide(m["checks"], trusted, bool(lift_off), before)
    flights = verdict.unmatched_flights(dom)
    if v == verdict.FAIL and flights:
        # MuJoCo's reference leaves the Coulomb law where its contact lifts a sliding hull
        # (docs/crosscheck.md#why-mujocos-slides-do-not-converge): a failure is the FMU's only
        # where it comes before the first such flight
        first = _checks_before(fmu, lad, model, flights[0]["start"])
        v = verdict.FAIL if first is not None and verdict.decide(*first) == verdict.FAIL else verdict.INCONCLUSIVE
    reasons = verdict.reasons(v, m, est, verdict.domain_left(dom, not est.compliance_reasons, slips=False),
                              dom["slip"], flights)
    reference = est.summary()
    reference["discrepancy_per_level"] = {
        s: [float(np.max(np.abs(ladder.difference(r[s], fmu[s], s)))) for r in lad.levels]
        for s in est.signals}
    reference["mujoco_wall_s"] = list(lad.walls)
    m.update(reference=reference, domain=dom, verdict=v, verdict_reasons=reasons, passed=v == verdict.PASS,
             error_budget=budget.error_budget(lad, m, fmu, fmu_fine, rtols, dom))
    return m


def _checks_before(fmu: Trajectory, lad: ladder.Ladder, model: str, t: float):
    """(checks, trusted) over the samples up to t, against the ladder's reference made of those
    samples; None where fewer than two."""
    n = int(np.searchsorted(fmu.time, t, side="right"))
    if n < 2:
        return None
    pre = ladder.estimate([head(r, n) for r in lad.levels], lad.estimate.steps, model)
    m_pre = metrics.measure(head(fmu, n), pre.reference, model)
    return m_pre["checks"], {s: pre.signal_trusted(s) for s, e in pre.signals.items() if e.tolerance is not None}


def contact_for(fmu_path, scenario: Scenario, params: dict | None = None,
                contact: ContactSettings | None = None) -> ContactSettings:
    """MuJoCo's contact for the FMU's: the cross-check's setting for its model
    (CROSSCHECK_CONTACT) unless given, with the floor's friction coefficient where the FMU is
    on the Coulomb floor (its mu: the run's, or the table's start), so that both engines'
    floors have the same friction."""
    table = fmu_engine.table_of(fmu_path)
    model = table.base or table.key
    contact = contact or CROSSCHECK_CONTACT[model]
    if table.floor == "coulomb":
        mu = float(scenario.with_parameters(dict(params or {}), model=table)["mu"])
        contact = dataclasses.replace(contact, friction=(mu, *contact.friction[1:]))
    return contact


def judge(fmu_path, scenario: Scenario, params: dict | None = None, contact: ContactSettings | None = None,
          progress=False, mujoco_overrides: dict | None = None, workers: int = 1):
    """The cross-check without its files: (FMU run, ladder, metrics (assess()'s), wall times);
    what check() reports and what a campaign's run records. Arguments as check()'s."""
    table = fmu_engine.table_of(fmu_path)
    model = table.base or table.key
    # start values among the parameters start both engines
    scenario, params = with_start_values(scenario, dict(params or {}), table)
    contact = contact_for(fmu_path, scenario, params, contact)
    (fmu, fmu_fine), fmu_walls = run_fmu(fmu_path, scenario, params, FMU_RTOLS)
    bar = ProgressBar(f"MuJoCo ({model}) {scenario.name}") if progress is True else (progress or None)
    mujoco_scenario = scenario
    if table.floor == "coulomb":    # MuJoCo's twin starts on the floor, rolling
        p = scenario.with_parameters(params, model=table)
        mujoco_scenario = dataclasses.replace(scenario, initial=floor.rolling_start(scenario.initial, p))
    lad = ladder.run(mujoco_scenario, {**params, **(mujoco_overrides or {})}, model, contact, SAMPLE_DT,
                     workers=workers, progress=bar, floor=table.floor)
    walls = {"fmu_wall_s": fmu_walls[0], "fmu_fine_wall_s": fmu_walls[1],
             "mujoco_wall_s": lad.wall_s}
    m = assess(fmu, fmu_fine, lad, model, floor=table.floor)
    if m["verdict"] == verdict.INCONCLUSIVE:
        # how sensitive the FMU's own trajectory is: what the engines' disagreement can be
        # made of where MuJoCo's cannot be pinned down (a chaotic run moves a lot)
        m["fmu_sensitivity"] = sensitivity(fmu_path, scenario, params, fmu)
        s = m["fmu_sensitivity"]
        m["verdict_reasons"].append(
            f"the FMU's own trajectory moves by {metrics.display(s['max_change']['phi'], 'phi')} of heading and "
            f"{metrics.display(s['max_change']['X'], 'X')} of X under a {s['relative_change']:g} relative change "
            f"of {s['parameter']} (its sensitivity)")
    return fmu, lad, m, walls


#: the parameter and the relative change the FMU's sensitivity is measured with
SENSITIVITY = ("m_P", 1e-6)


def sensitivity(fmu_path, scenario: Scenario, params: dict, run: Trajectory) -> dict:
    """The FMU run again with SENSITIVITY's parameter changed by its relative step: the largest
    change of each judged signal over the run."""
    name, rel = SENSITIVITY
    p = scenario.with_parameters(params, model=fmu_engine.table_of(fmu_path))
    (moved,), _ = run_fmu(fmu_path, scenario, {**params, name: p[name] * (1.0 + rel)}, FMU_RTOLS[:1])
    signals = ("phi", "theta", "X", "Z")
    return {"parameter": name, "relative_change": rel,
            "max_change": {s: float(np.max(np.abs(ladder.difference(moved[s], run[s], s)))) for s in signals}}


def crosscheck(fmu_path, scenario: Scenario, out_dir, params: dict | None = None,
               contact: ContactSettings | None = None,
               progress=True, mujoco_overrides: dict | None = None, workers: int = 1) -> dict:
    """Run, judge and report into out_dir: report.md, metrics.json, the figures
    and crosscheck.rrd; returns the metrics (without the error arrays).
    The arguments are check()'s."""
    return check(fmu_path, scenario, out_dir, params, contact, progress, mujoco_overrides, workers)[0]


def check(fmu_path, scenario: Scenario, out_dir, params: dict | None = None,
          contact: ContactSettings | None = None,
          progress=True, mujoco_overrides: dict | None = None,
          workers: int = 1) -> tuple[dict, rerun_log.RunRecording]:
    """crosscheck(), which returns the metrics; this returns them and the run as
    the recording shows it too (the validation report logs it again, with every
    other run, into its own recording).

    The FMU's model picks MuJoCo's: the paper's model runs against the
    equivalent MJCF, the free-yoke model against the free-yoke MJCF; contact:
    default the cross-check's setting for that model (CROSSCHECK_CONTACT), whose
    step h is the ladder's first (crosscheck.ladder: h, h/2, h/4 and finer while needed).

    mujoco_overrides: parameters given to MuJoCo only, to see that (and how much)
    the check fails when the two sides do not describe the same robot.
    progress: True (a bar on stderr), False or a function of MuJoCo's fraction done.
    workers: processes for the ladder's first levels (1: in this process, one after
    the other; what a campaign's worker wants)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    table = fmu_engine.table_of(fmu_path)
    model = table.base or table.key
    # start values among the parameters start both engines
    scenario, params = with_start_values(scenario, dict(params or {}), table)
    contact = contact_for(fmu_path, scenario, params, contact)
    fmu, lad, m, walls = judge(fmu_path, scenario, params, contact, progress, mujoco_overrides, workers)
    mj = lad.estimate.reference
    p = {**scenario.with_parameters(params, model=table), "rtol": FMU_RTOL}
    pictures = [out / "eight_panels.png", out / "discrepancy.png", out / "convergence.png"]
    eight_panels({"FMU": fmu, f"MuJoCo ({MJCF_NAMES[model]}, extrapolated)": mj}, pictures[0],
                         title=f"{scenario.name}: FMU and MuJoCo")
    figures.discrepancy(m, mj, pictures[1])
    figures.convergence(m, pictures[2], title=f"{scenario.name}: MuJoCo's step error")
    summary = report.markdown(scenario, model, p, contact, m, walls, pictures, mujoco_overrides, mj)
    (out / "report.md").write_text(summary)
    result = {k: v for k, v in m.items() if k != "errors"}
    result.update(scenario=scenario.name, model=model, floor=table.floor, fmu_model=table.identifier,
                  mujoco_model=MODEL_FILES[model].name, parameters=p,
                  mujoco_overrides=dict(mujoco_overrides or {}),
                  contact=dataclasses.asdict(contact), **walls)
    (out / "metrics.json").write_text(json.dumps(result, indent=2, default=float))
    # in the viewer: the figures are images in the recording, the MuJoCo robot is
    # drawn beside the FMU's (they would cover each other), the slip both at the
    # samples and as the maximum over every MuJoCo step of each interval (the summary's)
    in_viewer = report.markdown(scenario, model, p, contact, m, walls, pictures, mujoco_overrides, mj,
                                viewer=True)
    recording = rerun_log.RunRecording(
        {"fmu": fmu, "mujoco": mj}, m["errors"], mj["slip_speed"], in_viewer, p,
        separation=SEPARATION_RADII * float(p["R_s"]), slip_speed_max=mj["slip_speed_max"],
        tolerances=m["tolerances"], figures={f.stem: f for f in pictures})
    rerun_log.write(out / "crosscheck.rrd", {"": recording}, title=f"crosscheck {scenario.name}")
    return result, recording
