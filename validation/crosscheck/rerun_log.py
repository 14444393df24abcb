"""The cross-check's discrepancy report as a Rerun recording (``.rrd``).

:func:`log_crosscheck` writes one recording that a person opens in the Rerun
viewer (``spherical-robot view crosscheck.rrd`` or :func:`view`):

- ``signals/<signal>/<engine>``: the time series of both engines for phi,
  theta, psi_dot, beta, X, Z (angles in degrees, psi_dot in rad/s, X and Z
  in metres; the unit is in each series' name), or the signals asked for,
- ``discrepancy/<signal>``: MuJoCo - FMU (or the difference named) on the
  common grid, same units,
- ``mujoco/slip_speed``: MuJoCo's contact slip speed [m/s], when given,
- ``world/...``: a 3D scene (Y up) with both robots, each a hull with a spin
  marker, the yoke (pitched by alpha where the run has the yoke pitch), the
  pendulum and the path of its contact point, over a ground grid,
- ``summary``: the markdown report,

all on the ``sim_time`` duration timeline (seconds), plus a default
blueprint laying out the 3D view, the summary and one plot per signal.

A run is a :class:`RunRecording` (its inputs checked, its layout, its logging
under an entity prefix); :func:`write` puts one run at the root of a file, or
several, each under its prefix (``paper/turning/...``), behind a text they open
on (the validation report's verdict table, at ``verdicts``).

Written against rerun-sdk 0.41 (``rr.Scalars``, ``rr.SeriesLines``,
``rr.TimeColumn``, ``RecordingStream.send_columns``, ``rerun.blueprint``).
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from ..codegen import variables
from ..model.rotations import rot_x, rot_y, rot_z
from ..model.trajectory import Trajectory
from ..report.recording import recording, viewer_markdown
from .metrics import SIGNALS, YOKE_PITCH

TIMELINE = "sim_time"
STATES = ("phi", "theta", "psi", "beta", "X", "Z")      # what the 3D scene needs
# The yoke pitch (YOKE_PITCH) is optional: a model without it keeps its yoke
# level; its series is drawn for the runs that have it.
# display unit and factor from SI per variable of every model: angles in
# degrees, the rest in SI (metres, as the 3D scene)
DISPLAY = {v.name: ("deg", 180.0 / math.pi) if v.unit == "rad" else (v.unit, 1.0)
           for m in variables.MODELS.values() for v in m.variables}
ENGINE_LABELS = {"fmu": "FMU", "mujoco": "MuJoCo"}
ENGINE_COLORS = {"fmu": (31, 119, 180), "mujoco": (255, 127, 14)}
COLOR_NAMES = {(31, 119, 180): "blue", (255, 127, 14): "orange", (44, 160, 44): "green",
               (214, 39, 40): "red", (148, 103, 189): "purple"}
# The first run's lines are wide and drawn first, the others narrow on top, so that
# where the runs agree both stay visible (the first as a halo around the others)
WIDE_LINE, NARROW_LINE = 4.0, 1.5
SLIP_MAX_COLOR = (214, 39, 40)
_PALETTE = [(44, 160, 44), (214, 39, 40), (148, 103, 189), (140, 86, 75),
            (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207)]
MAX_3D_FRAMES = 1000
CROSSCHECK_DIFFERENCE = "MuJoCo - FMU"     # what the discrepancy series are
COVER = "verdicts"     # the entity of the text a recording of several runs opens on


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


def body_quaternions(phi, theta, psi, beta, alpha=0.0) -> dict[str, np.ndarray]:
    """Orientations (x, y, z, w) of yoke R_Y(phi) R_X(theta) R_Z(alpha), hull
    yoke R_Z(psi) and pendulum yoke R_X(beta) (docs/free_yoke.md); alpha = 0, the
    paper's level yoke, makes the pendulum R_Y(phi) R_X(theta + beta)."""
    yoke = _quat_mul(_quat_mul(_quat_axis(1, phi), _quat_axis(0, theta)), _quat_axis(2, alpha))
    return {
        "yoke": yoke,
        "hull": _quat_mul(yoke, _quat_axis(2, psi)),
        "pendulum": _quat_mul(yoke, _quat_axis(0, beta)),
    }


def pendulum_mass_position(run: dict, R_s: float, R_p: float) -> np.ndarray:
    """World position of the pendulum mass, centre + R_Y(phi) R_X(theta) R_Z(alpha) R_X(beta)
    (0, -R_p, 0), alpha = 0 where the run has no yoke pitch."""
    centre = np.stack([run["X"], np.full_like(run["X"], R_s), run["Z"]], -1)
    r = rot_y(run["phi"]) @ rot_x(run["theta"]) @ rot_z(run.get(YOKE_PITCH, 0.0)) @ rot_x(run["beta"])
    return centre + r @ np.array([0.0, -R_p, 0.0])


# ---------------------------------------------------------------- helpers

def _engine_label(engine: str) -> str:
    return ENGINE_LABELS.get(engine, engine)


def _engine_colors(engines) -> dict[str, tuple]:
    colors, spare = {}, iter(_PALETTE)
    for e in engines:
        colors[e] = ENGINE_COLORS.get(e) or next(spare)
    return colors


def _check_inputs(runs, errors, slip_speed, params, signals) -> dict[str, Trajectory]:
    """The runs as trajectories (which checks each run's lengths), on one grid,
    with what the recording draws (the yoke pitch only where a model has it);
    errors and slip_speed on that grid."""
    if not runs:
        raise ValueError("log_crosscheck: no runs given")
    for key in ("R_s", "R_p"):
        if key not in params:
            raise ValueError(f"log_crosscheck: params lacks {key!r} (needed to draw the robot)")
    trajectories = {engine: Trajectory.of(run) for engine, run in runs.items()}
    first, grid = next(iter(trajectories.items()))
    needed = (set(signals) - {YOKE_PITCH}) | set(STATES)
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


def discrepancy_groups(signals) -> dict[str, list[str]]:
    """The discrepancy signals by display unit, in order of first appearance: one view each."""
    groups: dict[str, list[str]] = {}
    for s in signals:
        groups.setdefault(DISPLAY.get(s, ("SI", 1.0))[0], []).append(s)
    return groups


def discrepancy_view_name(difference: str, unit: str) -> str:
    return f"discrepancy {difference} [{unit}]"


def slip_view_name(sample_dt: float | None, interval_max: bool) -> str:
    dt = f"{sample_dt * 1e3:g} ms" if sample_dt else "sample"
    if interval_max:
        return f"MuJoCo slip speed [m/s]: max over every MuJoCo step of each {dt} interval (red), at the samples"
    return f"MuJoCo slip speed [m/s] at the {dt} samples"


def _color_name(c) -> str:
    return COLOR_NAMES.get(tuple(c), "rgb" + str(tuple(c)))


def view_3d_name(engines, colors=None, offsets=None) -> str:
    """The 3D view's title, a legend: each engine's colour and where it is drawn."""
    parts = []
    for e in engines:
        text = _engine_label(e)
        if colors:
            text += f" ({_color_name(colors[e])}"
            shift = None if offsets is None else offsets[e]
            if shift is not None and np.any(shift):
                text += ", drawn " + ", ".join(f"{v:+.2g} m along {axis}" for axis, v in zip("XYZ", shift) if v)
            text += ")"
        parts.append(text)
    return "3D: " + " vs ".join(parts)


def run_layout(signals=SIGNALS, engines=("fmu", "mujoco"), difference=CROSSCHECK_DIFFERENCE,
               slip: bool = True, *, discrepancy_signals=None, discrepancy_ranges=None,
               figures=(), slip_title: str | None = None, title_3d: str | None = None,
               prefix: str = "", name: str | None = None) -> rrb.Horizontal:
    """3D view over the summary (and the figures, in tabs) on the left; a grid of
    plots on the right: one per signal (all engines), one per unit of the
    discrepancies (discrepancy_signals: those logged, default signals), one with
    the slip speed (slip: MuJoCo's slip is in the recording).
    discrepancy_ranges: {unit: (lo, hi)}, the y range of that view (room for the legend);
    figures: the names of the images logged under figures/. prefix: the run's
    entity path ("" or e.g. "paper/turning/"), name: the container's (a tab's) title."""
    plots = [rrb.TimeSeriesView(origin=f"{prefix}signals/{s}", name=_signal_view_name(s)) for s in signals]
    for unit, group in discrepancy_groups(signals if discrepancy_signals is None else discrepancy_signals).items():
        rng = (discrepancy_ranges or {}).get(unit)
        plots.append(rrb.TimeSeriesView(
            origin=f"{prefix}discrepancy", name=discrepancy_view_name(difference, unit),
            contents=[f"+ /{prefix}discrepancy/{s}/**" for s in group],
            axis_y=rrb.ScalarAxis(range=rng) if rng else None,
            plot_legend=rrb.PlotLegend(corner=rrb.Corner2D.LeftTop)))
    if slip:
        plots.append(rrb.TimeSeriesView(origin=f"{prefix}mujoco/slip_speed",
                                        name=slip_title or slip_view_name(None, False)))
    report = rrb.TextDocumentView(origin=f"{prefix}summary", name="summary")
    if figures:
        report = rrb.Tabs(report, *[rrb.Spatial2DView(origin=f"{prefix}figures/{f}", name=f"figure: {f}")
                                    for f in figures])
    return rrb.Horizontal(
        rrb.Vertical(
            rrb.Spatial3DView(origin=f"{prefix}world", name=title_3d or view_3d_name(engines),
                              line_grid=rrb.LineGrid3D(visible=False)),
            report,
            row_shares=[3, 2],
        ),
        rrb.Grid(*plots, grid_columns=2),
        column_shares=[2, 3], name=name,
    )


def _blueprint(contents) -> rrb.Blueprint:
    return rrb.Blueprint(contents, rrb.TimePanel(timeline=TIMELINE), collapse_panels=False)


def make_blueprint(*args, **kwargs) -> rrb.Blueprint:
    """The blueprint of a recording of one run: run_layout's (same arguments)."""
    return _blueprint(run_layout(*args, **kwargs))


# ---------------------------------------------------------------- logging

def log_robots(rec, runs: dict[str, Trajectory], colors: dict, offsets: dict, t, R_s: float, R_p: float,
               max_frames: int = MAX_3D_FRAMES, labels: dict | None = None, prefix: str = "") -> None:
    """The 3D scene under world/: a ground grid and each run's robot (hull with a spin
    marker, yoke, pendulum, the contact point's path, its name over it) in its colour,
    shifted by its offset, subsampled to at most max_frames frames. labels: {run: name},
    default the engine's label; prefix: the entity path it goes under (a run of several)."""
    engines = list(runs)
    rec.log(f"{prefix}world", rr.ViewCoordinates.RIGHT_HAND_Y_UP, static=True)
    all_x = np.concatenate([np.asarray(runs[e]["X"]) + offsets[e][0] for e in engines])
    all_z = np.concatenate([np.asarray(runs[e]["Z"]) + offsets[e][2] for e in engines])
    grid, _ = _ground_grid(all_x, all_z, margin=2 * max(R_s, R_p))
    rec.log(f"{prefix}world/ground", rr.LineStrips3D(grid, colors=(120, 120, 120),
                                            radii=rr.components.Radius.ui_points(0.75)), static=True)
    idx = frame_indices(len(t), max_frames)
    frame_times = rr.TimeColumn(TIMELINE, duration=seconds_to_ns(t[idx]))
    thin = 0.04 * R_s
    for e in engines:
        run = {k: np.asarray(runs[e][k], dtype=float) for k in STATES}
        alpha = np.asarray(runs[e][YOKE_PITCH], dtype=float)[idx] if YOKE_PITCH in runs[e] else 0.0
        c = colors[e]
        label = (labels or {}).get(e) or _engine_label(e)
        base = f"{prefix}world/{e}"
        rec.log(base, rr.Transform3D(translation=offsets[e]), static=True)
        # the contact point's path on the ground (every sample, static)
        contact = np.stack([run["X"], np.zeros_like(run["X"]), run["Z"]], -1)
        centre = np.stack([run["X"], np.full_like(run["X"], R_s), run["Z"]], -1)
        rec.log(f"{base}/trajectory", rr.LineStrips3D([contact], colors=c,
                                                      radii=rr.components.Radius.ui_points(1.5),
                                                      labels=f"{label} contact path"),
                static=True)
        q = body_quaternions(run["phi"][idx], run["theta"][idx], run["psi"][idx], run["beta"][idx], alpha)
        translation = centre[idx]
        # hull: a wireframe sphere and a meridian + spoke that turn with psi
        rec.log(f"{base}/hull", rr.Ellipsoids3D(half_sizes=[[R_s, R_s, R_s]], colors=c,
                                                fill_mode=rr.components.FillMode.MajorWireframe,
                                                line_radii=0.25 * thin,
                                                labels=label, show_labels=False),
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
        # the engine's name over its robot, upright whatever the robot does
        name = label + (f" (+{offsets[e][2]:.2g} m in Z)" if offsets[e][2] else "")
        rec.log(f"{base}/name", rr.Points3D([[0.0, 1.6 * R_s, 0.0]], colors=c, radii=0.5 * thin,
                                            labels=name, show_labels=True), static=True)
        rec.send_columns(f"{base}/name", indexes=[frame_times],
                         columns=rr.Transform3D.columns(translation=translation), strict=True)


class RunRecording:
    """One run as a recording shows it: its entities (`log`, under an entity prefix)
    and its layout (`layout`); the inputs are checked when it is made.

    runs: {"fmu": run, "mujoco": run}, trajectories (or mappings with "time")
    on one grid with phi, theta, psi, beta, X, Z, psi_dot, ... (radians,
    metres, SI). errors: {signal: mujoco - fmu} on that grid.
    slip_speed: MuJoCo's contact slip speed [m/s] on that grid, or None (no
    MuJoCo run). params: at least R_s and R_p [m]. signals: the series to plot
    (every run must have them but the yoke pitch, drawn where a run has it);
    difference: what errors are, e.g. "MuJoCo - FMU". A run with the yoke pitch
    alpha draws its yoke pitched. The robots are drawn in distinct colours, each
    with its name over it; separation > 0 [m] shifts each further engine by that
    much along world z (side by side; the 3D view's title says so), 0 overlays
    them. The 3D scene is subsampled to at most max_frames frames; the time
    series keep every sample. The first run's lines are wide, the others'
    narrow on top of them.
    slip_speed_max: MuJoCo's slip speed, the maximum over every MuJoCo step of
    the interval ending at each sample (what the summary's maximum is), or None.
    tolerances: {signal: tolerance (SI)}, drawn as +- lines in the discrepancy views
    (one view per unit). figures: {name: PNG path}, logged as images under
    figures/<name>. Relative image links are left out of the logged summary (the
    viewer cannot resolve them).
    """

    def __init__(self, runs: dict[str, Trajectory], errors: dict[str, np.ndarray],
                 slip_speed: np.ndarray, summary_markdown: str, params: dict, *, separation: float = 0.0,
                 max_frames: int = MAX_3D_FRAMES, signals=SIGNALS,
                 difference: str = CROSSCHECK_DIFFERENCE, slip_speed_max: np.ndarray | None = None,
                 tolerances: dict | None = None, figures: dict | None = None):
        runs = _check_inputs(runs, errors, slip_speed, params, signals)
        t = next(iter(runs.values())).time
        if slip_speed_max is not None and np.shape(slip_speed_max) != t.shape:
            raise ValueError(f"log_crosscheck: slip_speed_max has shape {np.shape(slip_speed_max)}, expected {t.shape}")
        tolerances = dict(tolerances or {})
        figures = {str(k): Path(v) for k, v in (figures or {}).items()}
        sample_dt = float(t[1] - t[0]) if len(t) > 1 else None
        R_s, R_p = float(params["R_s"]), float(params["R_p"])
        engines = list(runs)
        colors = _engine_colors(engines)
        offsets = {e: np.array([0.0, 0.0, i * separation]) for i, e in enumerate(engines)}
        ordered = [s for s in signals if s in errors] + [s for s in errors if s not in signals]
        ranges = {}
        for unit, group in discrepancy_groups(ordered).items():
            k = DISPLAY.get(group[0], ("SI", 1.0))[1]
            big = max([float(np.max(np.abs(errors[s]))) * k for s in group]
                      + [tolerances[s] * k for s in group if s in tolerances] + [1e-12])
            # the data and the tolerance lines in the lower 55 %, the legend (top left) above them
            ranges[unit] = (-1.1 * big, 1.1 * big * 1.45 / 0.55)
        self.runs, self.errors, self.t, self.signals, self.engines, self.ordered = (
            runs, errors, t, signals, engines, ordered)
        self.tolerances, self.colors, self.offsets, self.difference = tolerances, colors, offsets, difference
        self.slip_speed, self.slip_speed_max, self.sample_dt = slip_speed, slip_speed_max, sample_dt
        self.R_s, self.R_p, self.max_frames, self.figures = R_s, R_p, max_frames, figures
        self.summary_markdown, self.ranges = summary_markdown, ranges

    def layout(self, prefix: str = "", name: str | None = None) -> rrb.Horizontal:
        """The run's views, their entities under prefix (as logged by `log`)."""
        return run_layout(self.signals, self.engines, self.difference, slip=self.slip_speed is not None,
                          discrepancy_signals=self.ordered, discrepancy_ranges=self.ranges,
                          figures=list(self.figures),
                          slip_title=slip_view_name(self.sample_dt, self.slip_speed_max is not None),
                          title_3d=view_3d_name(self.engines, self.colors, self.offsets), prefix=prefix, name=name)

    def log(self, rec: rr.RecordingStream, prefix: str = "") -> None:
        """Log the run into rec, every entity under prefix ("" or e.g. "paper/turning/")."""
        runs, errors, t, signals, engines, ordered = (self.runs, self.errors, self.t, self.signals,
                                                      self.engines, self.ordered)
        tolerances, colors, offsets, difference = self.tolerances, self.colors, self.offsets, self.difference
        slip_speed, slip_speed_max, sample_dt = self.slip_speed, self.slip_speed_max, self.sample_dt
        R_s, R_p, max_frames, figures = self.R_s, self.R_p, self.max_frames, self.figures
        times = rr.TimeColumn(TIMELINE, duration=seconds_to_ns(t))

        # --- time series, one column each
        for s in signals:
            unit, k = DISPLAY[s]
            for e in [e for e in engines if s in runs[e]]:
                entity = f"{prefix}signals/{s}/{e}"
                wide = e == engines[0] and len(engines) > 1
                rec.log(entity, rr.SeriesLines(names=f"{_engine_label(e)} {s} [{unit}]"
                                               + (" (wide)" if wide else ""),
                                               colors=colors[e], widths=WIDE_LINE if wide else NARROW_LINE),
                        static=True)
                rec.send_columns(entity, indexes=[times],
                                 columns=rr.Scalars.columns(scalars=np.asarray(runs[e][s], float) * k),
                                 strict=True)
        ends = rr.TimeColumn(TIMELINE, duration=seconds_to_ns([t[0], t[-1]]))
        for i, s in enumerate(ordered):
            unit, k = DISPLAY.get(s, ("SI", 1.0))
            entity = f"{prefix}discrepancy/{s}"
            color = _PALETTE[i % len(_PALETTE)]
            rec.log(entity, rr.SeriesLines(names=f"{s} {difference} [{unit}]", colors=color,
                                           widths=NARROW_LINE, aggregation_policy="MinMax"), static=True)
            rec.send_columns(entity, indexes=[times],
                             columns=rr.Scalars.columns(scalars=np.asarray(errors[s], float) * k),
                             strict=True)
            if s in tolerances:        # +- the tolerance, thin lines in the signal's colour
                for side, sign in (("upper", 1.0), ("lower", -1.0)):
                    rec.log(f"{entity}/tolerance_{side}",
                            rr.SeriesLines(names=f"{s} tolerance {'+' if sign > 0 else '-'}"
                                           f"{tolerances[s] * k:g} {unit}", colors=color, widths=0.75),
                            static=True)
                    rec.send_columns(f"{entity}/tolerance_{side}", indexes=[ends],
                                     columns=rr.Scalars.columns(scalars=[sign * tolerances[s] * k] * 2),
                                     strict=True)
        if slip_speed_max is not None:
            rec.log(prefix + "mujoco/slip_speed/interval_max",
                    rr.SeriesLines(names=f"max over every MuJoCo step of each "
                                   f"{(sample_dt or 0) * 1e3:g} ms interval [m/s]",
                                   colors=SLIP_MAX_COLOR, widths=WIDE_LINE / 2, aggregation_policy="Max"),
                    static=True)
            rec.send_columns(prefix + "mujoco/slip_speed/interval_max", indexes=[times],
                             columns=rr.Scalars.columns(scalars=np.asarray(slip_speed_max, float)),
                             strict=True)
        if slip_speed is not None:
            rec.log(prefix + "mujoco/slip_speed/sample",
                    rr.SeriesLines(names=f"at the {(sample_dt or 0) * 1e3:g} ms samples [m/s]",
                                   colors=ENGINE_COLORS["mujoco"], widths=NARROW_LINE, aggregation_policy="Max"),
                    static=True)
            rec.send_columns(prefix + "mujoco/slip_speed/sample", indexes=[times],
                             columns=rr.Scalars.columns(scalars=np.asarray(slip_speed, float)),
                             strict=True)

        # --- 3D scene
        log_robots(rec, runs, colors, offsets, t, R_s, R_p, max_frames, prefix=prefix)

        # --- the report
        rec.log(f"{prefix}summary", rr.TextDocument(viewer_markdown(self.summary_markdown), media_type=rr.MediaType.MARKDOWN),
                static=True)
        for name, png in figures.items():
            rec.log(f"{prefix}figures/{name}", rr.EncodedImage(path=png), static=True)


def write(path, runs: dict[str, RunRecording], title: str, cover: str | None = None) -> Path:
    """One recording at path holding runs, {entity prefix: run}, and return the path.
    A single run at the root (prefix "") opens on its layout; otherwise each run's
    entities lie under its prefix (e.g. "paper/turning/") and the recording opens on
    the markdown `cover` (at COVER) in a tab beside a tab per run, named by its prefix."""
    path = Path(path)
    if not runs:
        raise ValueError("rerun_log.write: no runs given")
    if list(runs) == [""] and cover is None:
        contents = runs[""].layout()
    else:
        if "" in runs or cover is None:
            raise ValueError("rerun_log.write: several runs need a prefix each and a cover")
        contents = rrb.Tabs(rrb.TextDocumentView(origin=COVER, name=COVER),
                            *[run.layout(prefix, name=prefix.strip("/").replace("/", " / "))
                              for prefix, run in runs.items()], active_tab=0)
    with recording(path, "spherical_robot_crosscheck", _blueprint(contents), name=title) as rec:
        if cover is not None:
            rec.log(COVER, rr.TextDocument(viewer_markdown(cover), media_type=rr.MediaType.MARKDOWN), static=True)
        for prefix, run in runs.items():
            run.log(rec, prefix)
    return path


def log_crosscheck(path, runs: dict[str, Trajectory], errors: dict[str, np.ndarray],
                   slip_speed: np.ndarray, summary_markdown: str, params: dict,
                   title: str = "crosscheck", **options) -> Path:
    """Write one run as a Rerun recording at path and return the path; the
    arguments but path and title are RunRecording's."""
    return write(path, {"": RunRecording(runs, errors, slip_speed, summary_markdown, params, **options)}, title)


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


# The viewer's own default is every interface (0.0.0.0): a recording is served to this
# machine only unless the user asks otherwise.
DEFAULT_BIND = "127.0.0.1"


def viewer_command(path, web: bool = False, bind: str = DEFAULT_BIND) -> list[str]:
    """The command line that opens the recording: `rerun PATH --bind ADDRESS [--web-viewer]`
    (the address every server the viewer starts listens on)."""
    cmd = [rerun_executable(), str(Path(path)), "--bind", bind]
    if web:
        cmd.append("--web-viewer")
    return cmd


def view(path, web: bool = False, bind: str = DEFAULT_BIND) -> int:
    """Open the recording in the viewer shipped with the wheel (native, or the web
    viewer with web=True), its servers bound to `bind`, and return its exit code."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"no Rerun recording at {p} (write one with `spherical-robot crosscheck`)")
    return subprocess.call(viewer_command(p, web, bind))
