"""The cross-check's discrepancy report as a Rerun recording (``.rrd``).

:func:`log_crosscheck` writes one recording that a person opens in the Rerun
viewer (``spherical-robot view crosscheck.rrd`` or :func:`view`):

- ``signals/<signal>/<engine>``: the time series of both engines for phi,
  theta, psi_dot, beta, X, Z (angles in degrees, psi_dot in rad/s, X and Z
  in metres; the unit is in each series' name),
- ``discrepancy/<signal>``: MuJoCo - FMU on the common grid, same units,
- ``mujoco/slip_speed``: MuJoCo's contact slip speed [m/s],
- ``world/...``: a 3D scene (Y up) with both robots, each a hull with a spin
  marker, the yoke, the pendulum and the path of its contact point, over a
  ground grid,
- ``summary``: the markdown report,

all on the ``sim_time`` duration timeline (seconds), plus a default
blueprint laying out the 3D view, the summary and one plot per signal.

Written against rerun-sdk 0.41 (``rr.Scalars``, ``rr.SeriesLines``,
``rr.TimeColumn``, ``RecordingStream.send_columns``, ``rerun.blueprint``).
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
import uuid
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from ..rotations import rot_x, rot_y
from ..trajectory import Trajectory
from .metrics import SIGNALS, UNITS

TIMELINE = "sim_time"
STATES = ("phi", "theta", "psi", "beta", "X", "Z")      # what the 3D scene needs
# display unit and factor from SI per signal: angles in degrees, the rest in SI
# (metres, as the 3D scene)
DISPLAY = {s: ("deg", 180.0 / math.pi) if UNITS[s] == "rad" else (UNITS[s], 1.0) for s in UNITS}
ENGINE_LABELS = {"fmu": "FMU", "mujoco": "MuJoCo"}
ENGINE_COLORS = {"fmu": (31, 119, 180), "mujoco": (255, 127, 14)}
_PALETTE = [(44, 160, 44), (214, 39, 40), (148, 103, 189), (140, 86, 75),
            (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207)]
MAX_3D_FRAMES = 1000


# ---------------------------------------------------------------- rotations

def _quat_axis(axis: int, a) -> np.ndarray:
    """Unit quaternions (x, y, z, w) for rotations by a about a coordinate axis."""
    a = np.asarray(a, dtype=float)
    q = np.zeros(a.shape + (4,))
    q[..., axis] = np.sin(a / 2)
    q[..., 3] = np.cos(a / 2)
    return q


def _quat_mul(p, q) -> np.ndarray:
    """Hamilton product p q of (x, y, z, w) quaternions: the rotation p after q."""
    px, py, pz, pw = np.moveaxis(p, -1, 0)
    qx, qy, qz, qw = np.moveaxis(q, -1, 0)
    return np.stack([pw * qx + px * qw + py * qz - pz * qy,
                     pw * qy - px * qz + py * qw + pz * qx,
                     pw * qz + px * qy - py * qx + pz * qw,
                     pw * qw - px * qx - py * qy - pz * qz], -1)


def quat_from_matrix(m) -> np.ndarray:
    """(x, y, z, w) of rotation matrices (..., 3, 3) (for checks)."""
    m = np.asarray(m, dtype=float)
    w = np.sqrt(np.maximum(0.0, 1.0 + m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2])) / 2
    x = np.sqrt(np.maximum(0.0, 1.0 + m[..., 0, 0] - m[..., 1, 1] - m[..., 2, 2])) / 2
    y = np.sqrt(np.maximum(0.0, 1.0 - m[..., 0, 0] + m[..., 1, 1] - m[..., 2, 2])) / 2
    z = np.sqrt(np.maximum(0.0, 1.0 - m[..., 0, 0] - m[..., 1, 1] + m[..., 2, 2])) / 2
    x = np.copysign(x, m[..., 2, 1] - m[..., 1, 2])
    y = np.copysign(y, m[..., 0, 2] - m[..., 2, 0])
    z = np.copysign(z, m[..., 1, 0] - m[..., 0, 1])
    return np.stack([x, y, z, w], -1)


def body_quaternions(phi, theta, psi, beta) -> dict[str, np.ndarray]:
    """Orientations (x, y, z, w) of hull R_Y(phi) R_X(theta) R_Z(psi), yoke
    R_Y(phi) R_X(theta) and pendulum R_Y(phi) R_X(theta + beta)."""
    q_heading = _quat_axis(1, phi)
    yoke = _quat_mul(q_heading, _quat_axis(0, theta))
    return {
        "yoke": yoke,
        "hull": _quat_mul(yoke, _quat_axis(2, psi)),
        "pendulum": _quat_mul(q_heading, _quat_axis(0, np.asarray(theta) + np.asarray(beta))),
    }


def pendulum_mass_position(run: dict, R_s: float, R_p: float) -> np.ndarray:
    """World position of the pendulum mass, centre + R_Y(phi) R_X(theta + beta) (0, -R_p, 0)."""
    centre = np.stack([run["X"], np.full_like(run["X"], R_s), run["Z"]], -1)
    r = rot_y(run["phi"]) @ rot_x(np.asarray(run["theta"]) + np.asarray(run["beta"]))
    return centre + r @ np.array([0.0, -R_p, 0.0])


# ---------------------------------------------------------------- helpers

def _engine_label(engine: str) -> str:
    return ENGINE_LABELS.get(engine, engine)


def _engine_colors(engines) -> dict[str, tuple]:
    colors, spare = {}, iter(_PALETTE)
    for e in engines:
        colors[e] = ENGINE_COLORS.get(e) or next(spare)
    return colors


def _check_inputs(runs, errors, slip_speed, params) -> dict[str, Trajectory]:
    """The runs as trajectories (which checks each run's lengths), on one grid,
    with what the recording draws; errors and slip_speed on that grid."""
    if not runs:
        raise ValueError("log_crosscheck: no runs given")
    for key in ("R_s", "R_p"):
        if key not in params:
            raise ValueError(f"log_crosscheck: params lacks {key!r} (needed to draw the robot)")
    trajectories = {engine: Trajectory.of(run) for engine, run in runs.items()}
    first, grid = next(iter(trajectories.items()))
    needed = set(SIGNALS) | set(STATES)
    for engine, run in trajectories.items():
        missing = sorted(needed - set(run))
        if missing:
            raise ValueError(f"log_crosscheck: run {engine!r} lacks {missing}")
        if not run.on_grid_of(grid):
            raise ValueError(f"log_crosscheck: run {engine!r} is not on the time grid of {first!r}")
    t = grid.time
    for k, v in errors.items():
        if np.shape(v) != t.shape:
            raise ValueError(f"log_crosscheck: errors[{k!r}] has shape {np.shape(v)}, expected {t.shape}")
    if slip_speed is not None and np.shape(slip_speed) != t.shape:
        raise ValueError(f"log_crosscheck: slip_speed has shape {np.shape(slip_speed)}, expected {t.shape}")
    return trajectories


def seconds_to_ns(t) -> np.ndarray:
    """Seconds as timedelta64[ns], rounded: rr.TimeColumn(duration=float seconds)
    truncates t * 1e9, which puts e.g. 2.05 s at 2.049999999 s."""
    return np.round(np.asarray(t, dtype=float) * 1e9).astype(np.int64).astype("timedelta64[ns]")


def frame_indices(n: int, max_frames: int = MAX_3D_FRAMES) -> np.ndarray:
    """At most max_frames evenly strided sample indices, first and last included."""
    if n <= max_frames:
        return np.arange(n)
    stride = math.ceil((n - 1) / (max_frames - 1))
    idx = np.arange(0, n, stride)
    if idx[-1] != n - 1:
        idx = np.append(idx, n - 1)
    return idx


def _circle(radius: float, plane: str, n: int = 64) -> np.ndarray:
    a = np.linspace(0.0, 2 * np.pi, n + 1)
    c, s, z = radius * np.cos(a), radius * np.sin(a), np.zeros_like(a)
    cols = {"xy": (c, s, z), "xz": (c, z, s), "yz": (z, c, s)}[plane]
    return np.stack(cols, -1)


def _nice_step(span: float) -> float:
    raw = max(span, 1e-9) / 10
    mag = 10 ** math.floor(math.log10(raw))
    return min((m * mag for m in (1, 2, 5, 10) if m * mag >= raw), default=raw)


def _ground_grid(xs, zs, margin: float) -> tuple[list[np.ndarray], float]:
    x0, x1 = float(np.min(xs)) - margin, float(np.max(xs)) + margin
    z0, z1 = float(np.min(zs)) - margin, float(np.max(zs)) + margin
    step = _nice_step(max(x1 - x0, z1 - z0))
    x0, x1 = math.floor(x0 / step) * step, math.ceil(x1 / step) * step
    z0, z1 = math.floor(z0 / step) * step, math.ceil(z1 / step) * step
    lines = [np.array([[x, 0.0, z0], [x, 0.0, z1]]) for x in np.arange(x0, x1 + step / 2, step)]
    lines += [np.array([[x0, 0.0, z], [x1, 0.0, z]]) for z in np.arange(z0, z1 + step / 2, step)]
    return lines, step


def _signal_view_name(signal: str) -> str:
    return f"{signal} [{DISPLAY[signal][0]}]"


def make_blueprint(signals=SIGNALS, engines=("fmu", "mujoco")) -> rrb.Blueprint:
    """3D view over the summary on the left; a grid of plots on the right:
    one per signal (all engines), one with every discrepancy, one with the slip speed."""
    plots = [rrb.TimeSeriesView(origin=f"signals/{s}", name=_signal_view_name(s)) for s in signals]
    plots.append(rrb.TimeSeriesView(origin="discrepancy", name="discrepancy MuJoCo - FMU"))
    plots.append(rrb.TimeSeriesView(origin="mujoco/slip_speed", name="MuJoCo slip speed [m/s]"))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(origin="world", name="3D: " + " vs ".join(_engine_label(e) for e in engines),
                                  line_grid=rrb.LineGrid3D(visible=False)),
                rrb.TextDocumentView(origin="summary", name="summary"),
                row_shares=[3, 2],
            ),
            rrb.Grid(*plots, grid_columns=2),
            column_shares=[2, 3],
        ),
        rrb.TimePanel(timeline=TIMELINE),
        collapse_panels=False,
    )


# ---------------------------------------------------------------- logging

def log_crosscheck(path, runs: dict[str, Trajectory], errors: dict[str, np.ndarray],
                   slip_speed: np.ndarray, summary_markdown: str, params: dict,
                   title: str = "crosscheck", *, separation: float = 0.0,
                   max_frames: int = MAX_3D_FRAMES) -> Path:
    """Write the cross-check as a Rerun recording at path and return the path.

    runs: {"fmu": run, "mujoco": run}, trajectories (or mappings with "time")
    on one grid with phi, theta, psi, beta, X, Z, psi_dot, ... (radians,
    metres, SI). errors: {signal: mujoco - fmu} on that grid.
    slip_speed: MuJoCo's contact slip speed [m/s] on that grid. params: at
    least R_s and R_p [m]. The two robots are overlaid in distinct colours;
    separation > 0 [m] shifts each further engine by that much along world z
    (side by side). The 3D scene is subsampled to at most max_frames frames;
    the time series keep every sample.
    """
    path = Path(path)
    runs = _check_inputs(runs, errors, slip_speed, params)
    t = next(iter(runs.values())).time
    R_s, R_p = float(params["R_s"]), float(params["R_p"])
    engines = list(runs)
    colors = _engine_colors(engines)
    path.parent.mkdir(parents=True, exist_ok=True)

    rec = rr.RecordingStream("spherical_robot_crosscheck", recording_id=uuid.uuid4())
    try:
        # the blueprint goes into the same file, as a store of kind "blueprint"
        rec.save(path, default_blueprint=make_blueprint(SIGNALS, engines))
        rec.send_recording_name(title)
        times = rr.TimeColumn(TIMELINE, duration=seconds_to_ns(t))

        # --- time series, one column each
        for s in SIGNALS:
            unit, k = DISPLAY[s]
            for e in engines:
                entity = f"signals/{s}/{e}"
                rec.log(entity, rr.SeriesLines(names=f"{_engine_label(e)} {s} [{unit}]",
                                               colors=colors[e], widths=1.5), static=True)
                rec.send_columns(entity, indexes=[times],
                                 columns=rr.Scalars.columns(scalars=np.asarray(runs[e][s], float) * k),
                                 strict=True)
        ordered = [s for s in SIGNALS if s in errors] + [s for s in errors if s not in SIGNALS]
        for i, s in enumerate(ordered):
            unit, k = DISPLAY.get(s, ("SI", 1.0))
            entity = f"discrepancy/{s}"
            rec.log(entity, rr.SeriesLines(names=f"{s} MuJoCo - FMU [{unit}]",
                                           colors=_PALETTE[i % len(_PALETTE)], widths=1.5), static=True)
            rec.send_columns(entity, indexes=[times],
                             columns=rr.Scalars.columns(scalars=np.asarray(errors[s], float) * k),
                             strict=True)
        if slip_speed is not None:
            rec.log("mujoco/slip_speed", rr.SeriesLines(names="MuJoCo contact slip speed [m/s]",
                                                        colors=ENGINE_COLORS["mujoco"], widths=1.5),
                    static=True)
            rec.send_columns("mujoco/slip_speed", indexes=[times],
                             columns=rr.Scalars.columns(scalars=np.asarray(slip_speed, float)),
                             strict=True)

        # --- 3D scene
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Y_UP, static=True)
        offsets = {e: np.array([0.0, 0.0, i * separation]) for i, e in enumerate(engines)}
        all_x = np.concatenate([np.asarray(runs[e]["X"]) + offsets[e][0] for e in engines])
        all_z = np.concatenate([np.asarray(runs[e]["Z"]) + offsets[e][2] for e in engines])
        grid, _ = _ground_grid(all_x, all_z, margin=2 * max(R_s, R_p))
        rec.log("world/ground", rr.LineStrips3D(grid, colors=(120, 120, 120),
                                                radii=rr.components.Radius.ui_points(0.75)), static=True)
        idx = frame_indices(len(t), max_frames)
        frame_times = rr.TimeColumn(TIMELINE, duration=seconds_to_ns(t[idx]))
        thin = 0.04 * R_s
        for e in engines:
            run = {k: np.asarray(runs[e][k], dtype=float) for k in STATES}
            c = colors[e]
            base = f"world/{e}"
            rec.log(base, rr.Transform3D(translation=offsets[e]), static=True)
            # the contact point's path on the ground (every sample, static)
            contact = np.stack([run["X"], np.zeros_like(run["X"]), run["Z"]], -1)
            centre = np.stack([run["X"], np.full_like(run["X"], R_s), run["Z"]], -1)
            rec.log(f"{base}/trajectory", rr.LineStrips3D([contact], colors=c,
                                                          radii=rr.components.Radius.ui_points(1.5),
                                                          labels=f"{_engine_label(e)} contact path"),
                    static=True)
            q = body_quaternions(run["phi"][idx], run["theta"][idx], run["psi"][idx], run["beta"][idx])
            translation = centre[idx]
            # hull: a wireframe sphere and a meridian + spoke that turn with psi
            rec.log(f"{base}/hull", rr.Ellipsoids3D(half_sizes=[[R_s, R_s, R_s]], colors=c,
                                                    fill_mode=rr.components.FillMode.MajorWireframe,
                                                    line_radii=0.25 * thin,
                                                    labels=_engine_label(e), show_labels=False),
                    static=True)
            rec.log(f"{base}/hull/spin_marker",
                    rr.LineStrips3D([_circle(R_s, "xz"), np.array([[0.0, 0, 0], [R_s, 0, 0]])],
                                    colors=c, radii=0.6 * thin),
                    rr.Points3D([[R_s, 0.0, 0.0]], colors=c, radii=1.5 * thin), static=True)
            # yoke: the axle along its z and a cross bar along its x
            rec.log(f"{base}/yoke", rr.Boxes3D(half_sizes=[[thin, thin, 0.95 * R_s], [0.6 * R_s, thin, thin]],
                                               colors=c, fill_mode=rr.components.FillMode.Solid),
                    static=True)
            # pendulum: rod from the centre down its -y to the mass, a ball at the mass
            rec.log(f"{base}/pendulum", rr.LineStrips3D([np.array([[0.0, 0, 0], [0, -R_p, 0]])],
                                                        colors=c, radii=thin), static=True)
            rec.log(f"{base}/pendulum/mass", rr.Points3D([[0.0, -R_p, 0.0]], colors=c,
                                                         radii=max(0.15 * R_s, 3 * thin)), static=True)
            for part in ("hull", "yoke", "pendulum"):
                rec.send_columns(f"{base}/{part}", indexes=[frame_times],
                                 columns=rr.Transform3D.columns(translation=translation, quaternion=q[part]),
                                 strict=True)

        # --- the report
        rec.log("summary", rr.TextDocument(summary_markdown, media_type=rr.MediaType.MARKDOWN), static=True)
        rec.flush()
    finally:
        # closes the file sink: writes the footer (chunk manifest) and closes the file
        rec.disconnect()
    return path


# ---------------------------------------------------------------- viewing

def rerun_executable() -> str:
    """The `rerun` CLI shipped with the wheel: beside sys.executable first, else on PATH."""
    bindir = Path(sys.executable).parent
    for name in ("rerun", "rerun.exe"):
        candidate = bindir / name
        if candidate.is_file() and os.access(candidate, os.X_OK):
            return str(candidate)
    found = shutil.which("rerun")
    if found:
        return found
    raise FileNotFoundError(f"no `rerun` executable beside {sys.executable} nor on PATH; "
                            "install rerun-sdk (pip install 'rerun-sdk>=0.41')")


def viewer_command(path, web: bool = False) -> list[str]:
    """The command line that opens the recording: `rerun PATH [--web-viewer]`."""
    cmd = [rerun_executable(), str(Path(path))]
    if web:
        cmd.append("--web-viewer")
    return cmd


def view(path, web: bool = False) -> int:
    """Open the recording in the viewer shipped with the wheel (native, or the web
    viewer with web=True) and return its exit code."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"no Rerun recording at {p} (write one with `spherical-robot crosscheck`)")
    return subprocess.call(viewer_command(p, web))
