"""The MuJoCo cross-check: a scenario through the FMU and through MuJoCo on the
same parameters and inputs (`run`), the discrepancies and the verdict
(`metrics`), the summary (`report`), the figures (`figures`) and a Rerun
recording (`rerun_log`), all written by crosscheck(); and the study that chose
MuJoCo's contact settings (`contact_study`)."""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from ..engines import fmu as fmu_engine
from ..engines.mujoco import CROSSCHECK_CONTACT, MJCF_NAMES, MODEL_FILES, ContactSettings
from ..model.scenarios import Scenario
from ..report.figures import eight_panels
from . import figures, metrics, report, rerun_log
from .run import FMU_RTOL, run_engines

# how far the recording draws the MuJoCo robot from the FMU's, in hull radii (along world Z)
SEPARATION_RADII = 3.0


def crosscheck(fmu_path, scenario: Scenario, out_dir, params: dict | None = None,
               contact: ContactSettings | None = None,
               progress=True, mujoco_overrides: dict | None = None) -> dict:
    """Run, judge and report into out_dir: report.md, metrics.json, the figures
    and crosscheck.rrd; returns the metrics (without the error arrays).
    The arguments are check()'s."""
    return check(fmu_path, scenario, out_dir, params, contact, progress, mujoco_overrides)[0]


def check(fmu_path, scenario: Scenario, out_dir, params: dict | None = None,
          contact: ContactSettings | None = None,
          progress=True, mujoco_overrides: dict | None = None) -> tuple[dict, rerun_log.RunRecording]:
    """crosscheck(), which returns the metrics; this returns them and the run as
    the recording shows it too (the validation report logs it again, with every
    other run, into its own recording).

    The FMU's model picks MuJoCo's: the paper's model runs against the
    equivalent MJCF, the free-yoke model against the free-yoke MJCF; contact:
    default the cross-check's setting for that model (CROSSCHECK_CONTACT).

    mujoco_overrides: parameters given to MuJoCo only, to see that (and how much)
    the check fails when the two sides do not describe the same robot.
    progress: True (a bar on stderr), False or a function of MuJoCo's fraction done."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    params = dict(params or {})
    model = fmu_engine.model_of(fmu_path)
    contact = contact or CROSSCHECK_CONTACT[model]
    fmu, mj, walls = run_engines(fmu_path, scenario, params, contact=contact,
                                 progress=progress, mujoco_overrides=mujoco_overrides)
    m = metrics.measure(fmu, mj, model)
    p = {**scenario.with_parameters(params, model=model), "rtol": FMU_RTOL}
    pictures = [out / "eight_panels.png", out / "discrepancy.png"]
    eight_panels({"FMU": fmu, f"MuJoCo ({MJCF_NAMES[model]})": mj}, pictures[0],
                         title=f"{scenario.name}: FMU and MuJoCo")
    figures.discrepancy(m, mj, pictures[1])
    summary = report.markdown(scenario, model, p, contact, m, walls, pictures, mujoco_overrides, mj)
    (out / "report.md").write_text(summary)
    result = {k: v for k, v in m.items() if k != "errors"}
    result.update(scenario=scenario.name, model=model, mujoco_model=MODEL_FILES[model].name, parameters=p,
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
