"""The heading-control system: the paper's robot and the heading controller, wired by SSP.

`write_ssp` packs the FMI 2.0 FMUs of SphericalRobot and SphericalRobotController into
HeadingControl.ssp: the connections from the two variable tables (the robot's measured
outputs to the controller's inputs of the same names, the controller's commands to the
robot's servo references), every parameter of both at its table default with the robot's
servo on, the heading reference phi_ref, and a DefaultExperiment (the controller table's
stop time). FMI 2.0: the version more SSP engines import.

`run` is `spherical-robot system`: the package through the project's master (master.py,
ecos's Jacobi order) at a fixed communication step, default the controller's sample step,
and what it writes: system.csv, system.png, report.md, system.rrd."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from . import closed_loop, loops, master
from ..fmu import ssp
from ..codegen import variables
from ..model.scenarios import parameter_defaults
from ..model.trajectory import Trajectory, amplitude

NAME = "HeadingControl"
ROBOT, CONTROLLER = "robot", "controller"       # the components' names in the system
FMI_VERSION = 2
PHI_REF_DEG = math.degrees(closed_loop.HEADING_CHANGE)   # the heading reference the package holds
SAMPLE_STEP = closed_loop.STEP


def components(fmus: dict, version: int = FMI_VERSION) -> list[ssp.Component]:
    """The system's components from a build's {model key: {version: path}}."""
    return [ssp.Component(ROBOT, fmus[variables.PAPER.key][version], variables.PAPER),
            ssp.Component(CONTROLLER, fmus[variables.CONTROLLER.key][version], variables.CONTROLLER)]


def parameters(phi_ref_deg: float = PHI_REF_DEG) -> dict:
    return {ROBOT: {**parameter_defaults(variables.PAPER), "servo": True},
            CONTROLLER: {**parameter_defaults(variables.CONTROLLER), "phi_ref": math.radians(phi_ref_deg)}}


def write_ssp(fmus: dict, out_dir, version: int = FMI_VERSION) -> Path:
    """out_dir/ssp/HeadingControl.ssp from a build's FMUs (of FMI `version`; the build's
    package is FMI 2.0's, an FMI 3.0 one is HeadingControl_fmi3.ssp)."""
    parts = components(fmus, version)
    name = NAME if version == FMI_VERSION else f"{NAME}_fmi{version}"
    return ssp.write(Path(out_dir) / "ssp" / f"{name}.ssp", NAME, parts, ssp.connections_between(*parts),
                     parameters(), stop_time=variables.CONTROLLER.stop_time,
                     description="the paper's spherical robot under the heading controller with wobble damping")


def record(system: ssp.System) -> dict:
    """What the system run records: every output of both, the robot's servo references
    (the commands in force over the next step) and the controller's heading reference."""
    for name in (ROBOT, CONTROLLER):
        if name not in system.fmus:
            raise ValueError(f"{system.name} has no component {name!r} (it has {sorted(system.fmus)}): "
                             f"`system` runs the {NAME} package that `spherical-robot build` writes")
    outputs = {m: [v.name for v in m.variables if v.causality == "output"]
               for m in (variables.PAPER, variables.CONTROLLER)}
    return {ROBOT: outputs[variables.PAPER] + list(variables.COMMANDS),
            CONTROLLER: outputs[variables.CONTROLLER] + ["phi_ref"]}


def simulate(ssp_path, *, phi_ref_deg: float | None = None, step: float = SAMPLE_STEP,
             stop_time: float | None = None) -> Trajectory:
    """The package through the project's master; phi_ref_deg: over the package's phi_ref."""
    if phi_ref_deg is not None and not math.isfinite(phi_ref_deg):
        raise ValueError(f"phi_ref = {phi_ref_deg!r} deg: expected a finite heading")
    override = {} if phi_ref_deg is None else {CONTROLLER: {"phi_ref": math.radians(phi_ref_deg)}}
    with ssp.read(ssp_path) as system:
        trajectory = master.run(system, step=step, stop_time=stop_time, parameters=override, record=record(system))
        robot = {**parameter_defaults(variables.PAPER), **system.parameters.get(ROBOT, {})}
    trajectory.info["geometry"] = {k: float(robot[k]) for k in ("R_s", "R_p")}     # to draw the robot
    return trajectory


def robot_run(run: Trajectory) -> Trajectory:
    """The robot's signals of a system run, by their own names (what the 3D scene draws)."""
    prefix = f"{ROBOT}."
    return Trajectory(run.time, {k[len(prefix):]: v for k, v in run.signals.items() if k.startswith(prefix)})


def heading_error(run: Trajectory) -> np.ndarray:
    """phi_ref - phi, wrapped to [-pi, pi) as the controller wraps it."""
    e = run[f"{CONTROLLER}.phi_ref"] - run[f"{ROBOT}.phi"]
    return (e + math.pi) % (2 * math.pi) - math.pi


def measures(run: Trajectory) -> dict:
    t, theta = run.time, run[f"{ROBOT}.theta"]
    start = max(t[0], t[-1] - closed_loop.WINDOW)      # a shorter run: all of it
    last = t >= start - 1e-9
    return {"phi_ref_deg": math.degrees(run[f"{CONTROLLER}.phi_ref"][-1]),
            "phi_end_deg": math.degrees(run[f"{ROBOT}.phi"][-1]),
            "heading_error_end_deg": math.degrees(heading_error(run)[-1]),
            "max_abs_heading_error_last_window_deg": math.degrees(np.max(np.abs(heading_error(run)[last]))),
            "wobble_amplitude_last_window_deg": math.degrees(amplitude(t, theta, start, t[-1])),
            "max_abs_beta_ref_deg": math.degrees(np.max(np.abs(run[f"{CONTROLLER}.beta_ref"]))),
            "window_s": [float(start), float(t[-1])]}


PANELS = (  # (title, [(signal, label)], unit, factor from SI)
    ("Heading", [(f"{ROBOT}.phi", "phi"), (f"{CONTROLLER}.phi_ref", "phi_ref")], "deg", 180 / math.pi),
    ("Wobble", [(f"{ROBOT}.theta", "theta")], "deg", 180 / math.pi),
    ("Pendulum: controller command and angle", [(f"{CONTROLLER}.beta_ref", "beta_ref (controller)"),
                                                (f"{ROBOT}.beta", "beta (robot)")], "deg", 180 / math.pi),
    ("Speed: controller command and spin rate", [(f"{CONTROLLER}.psi_dot_ref", "psi_dot_ref (controller)"),
                                                 (f"{ROBOT}.psi_dot", "psi_dot (robot)")], "rad/s", 1.0),
)


def figure(run: Trajectory, path) -> Path:
    from ..report.figures import plt, save
    fig, axes = plt.subplots(3, 2, figsize=(11, 10), constrained_layout=True)
    for ax, (title, series, unit, k) in zip(axes.flat, PANELS):
        for signal, label in series:
            ax.plot(run.time, run[signal] * k, label=label)
        ax.set(title=title, xlabel="t [s]", ylabel=f"[{unit}]")
        ax.grid(True, alpha=0.3)
        ax.legend()
    ax = axes.flat[4]
    ax.plot(run[f"{ROBOT}.X"], run[f"{ROBOT}.Z"])
    ax.set(title="Path of the hull centre", xlabel="X [m]", ylabel="Z [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    axes.flat[5].axis("off")
    save(fig, path, f"{NAME}: the robot under the heading controller")
    return Path(path)


def _loops_text(ssp_path) -> str:
    with ssp.read(ssp_path) as package:
        found = loops.algebraic_loops(package)
    return "none" if not found else "; ".join(" -> ".join(c) for c in found)


def report(ssp_path, run: Trajectory, m: dict, step: float) -> str:
    window = "{:g}-{:g} s".format(*m["window_s"])
    return "\n".join([
        f"# {NAME}: the robot under the heading controller",
        "",
        f"Package `{Path(ssp_path).name}`, run by the project's master (FMPy, Co-Simulation) at a "
        f"fixed communication step of {step:g} s from {run.time[0]:g} s to {run.time[-1]:g} s.",
        "Coupling: Jacobi, in ecos's order: both FMUs step from t_k with the inputs set at t_k; then the "
        "connected outputs are read at t_k + h and the inputs set from them, so the robot steps over "
        "[t_k, t_k + h) with the command the controller gave right after its own step to t_k "
        "(docs/system.md).",
        "",
        f"Algebraic loops (the FMUs' declared direct feedthrough around the connections): "
        f"{_loops_text(ssp_path)}.",
        "",
        "| measure | value |", "|---|---|",
        f"| heading reference phi_ref | {m['phi_ref_deg']:.3f} deg |",
        f"| heading phi at the end | {m['phi_end_deg']:.3f} deg |",
        f"| heading error phi_ref - phi at the end | {m['heading_error_end_deg']:.4f} deg |",
        f"| largest heading error over {window} | {m['max_abs_heading_error_last_window_deg']:.4f} deg |",
        f"| wobble amplitude (half theta's peak-to-peak) over {window} | "
        f"{m['wobble_amplitude_last_window_deg']:.4f} deg |",
        f"| largest beta_ref | {m['max_abs_beta_ref_deg']:.3f} deg |",
        "",
        "![heading, wobble, commands, path](system.png)",
        "",
        "Files: `system.csv` (every recorded signal, SI units, `component.name`), `system.png`, "
        "`system.rrd` (open with `spherical-robot view system.rrd`).",
        ""])


def log_rerun(path, run: Trajectory, summary: str, png: Path) -> Path:
    """The run as a Rerun recording: the 3D robot, one plot per panel, the summary and the figure."""
    from ..crosscheck import rerun_log
    from ..report.recording import recording
    path = Path(path)
    robot = robot_run(run)
    R = run.info["geometry"]
    plots = [rrb.TimeSeriesView(origin=f"signals/{i}", name=f"{title} [{unit}]")
             for i, (title, _, unit, _) in enumerate(PANELS)]
    blueprint = rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(rrb.Spatial3DView(origin="world", name=f"3D: {NAME}"),
                         rrb.Tabs(rrb.TextDocumentView(origin="summary", name="summary"),
                                  rrb.Spatial2DView(origin="figures/system", name="figure")),
                         row_shares=[3, 2]),
            rrb.Grid(*plots, grid_columns=2), column_shares=[2, 3]),
        rrb.TimePanel(timeline=rerun_log.TIMELINE), collapse_panels=False)
    with recording(path, "spherical_robot_system", blueprint) as rec:
        times = rr.TimeColumn(rerun_log.TIMELINE, duration=rerun_log.seconds_to_ns(run.time))
        for i, (_, series, unit, k) in enumerate(PANELS):
            for j, (signal, label) in enumerate(series):
                entity = f"signals/{i}/{signal}"
                rec.log(entity, rr.SeriesLines(names=f"{label} [{unit}]",
                                               widths=rerun_log.WIDE_LINE if j == 0 else rerun_log.NARROW_LINE),
                        static=True)
                rec.send_columns(entity, indexes=[times], columns=rr.Scalars.columns(scalars=run[signal] * k),
                                 strict=True)
        rerun_log.log_robots(rec, {ROBOT: robot}, {ROBOT: rerun_log.ENGINE_COLORS["fmu"]}, {ROBOT: np.zeros(3)},
                             robot.time, float(R["R_s"]), float(R["R_p"]), labels={ROBOT: "SphericalRobot"})
        rec.log("summary", rr.TextDocument(rerun_log.viewer_markdown(summary), media_type=rr.MediaType.MARKDOWN),
                static=True)
        rec.log("figures/system", rr.EncodedImage(path=png), static=True)
    return path


def run(ssp_path, out_dir, *, phi_ref_deg: float | None = None, step: float = SAMPLE_STEP,
        stop_time: float | None = None) -> dict:
    """`spherical-robot system`: the run and its files under out_dir; returns the measures."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    trajectory = simulate(ssp_path, phi_ref_deg=phi_ref_deg, step=step, stop_time=stop_time)
    trajectory.write_csv(out / "system.csv")
    png = figure(trajectory, out / "system.png")
    m = measures(trajectory)
    text = report(ssp_path, trajectory, m, step)
    (out / "report.md").write_text(text)
    log_rerun(out / "system.rrd", trajectory, text, png)
    return m
