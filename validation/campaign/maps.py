"""Wobble and precession maps: the paper's manoeuvre over a grid of pendulum angle beta_ref and
speed psi_dot_ref, through the FMU only, on Dask or in this process.

Each grid point is the turning manoeuvre (scenarios.TURNING's switch times) with its psi_dot_ref
and its beta_ref on the circle. On the circle (claims.Phases.circle, after the settling time) it
measures the mean precession rate (a line fitted to phi), the turning radius (a circle fitted to the hull
centre's path), the wobble amplitude (half the peak-to-peak of theta) and frequency
(from the upward zero crossings of theta minus its mean); after beta returns to 0
(claims.Phases.after) the residual wobble amplitude and the heading drift (a line fitted to phi).
"""
from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path

import numpy as np

from ..analysis import claims
from ..report import document
from ..report.recording import document_recording
from ..report.progress import ProgressBar
from . import cluster
from .table import Table
from ..crosscheck import verdict
from ..crosscheck.run import FMU_RTOL, SAMPLE_DT
from ..engines import fmu as fmu_engine
from ..model.scenarios import TURNING, Scenario, state_names

# what a grid point measures: (column, unit, description); the one list the heatmaps follow
MEASURES = (
    ("precession_deg_s", "deg/s", "mean precession rate on the circle"),
    ("radius_m", "m", "turning radius on the circle (inf: no precession)"),
    ("wobble_amplitude_deg", "deg", "wobble amplitude on the circle"),
    ("wobble_frequency_hz", "Hz", "wobble frequency on the circle (empty: under two periods)"),
    ("residual_wobble_deg", "deg", "wobble amplitude after beta returns to 0"),
    ("heading_drift_deg_s", "deg/s", "heading drift after beta returns to 0"),
    ("normal_force_min_N", "N", "the FMU's smallest normal force: below 0 the floor would have to pull, the real "
                                "robot lifts off (at the samples and, in a lift-off, the embedded solver's points)"),
)
STILL_RATE = 1e-9            # rad/s: below this the robot does not precess (radius inf)
WALL_COLUMNS = ("wall_s", "worker")
COLUMNS = (("point", "model", "beta_deg", "psi_dot_ref", "axis", "axis_value") + tuple(m[0] for m in MEASURES)
           + ("error",) + WALL_COLUMNS)
ANNOTATED_CELLS = 64     # a heatmap with at most this many cells writes each cell's value
TABLE = Table(COLUMNS, {"point": "int64", "model": "string", "axis": "string", "error": "string",
                        "worker": "string"}, WALL_COLUMNS)


@dataclasses.dataclass(frozen=True)
class Axis:
    """A parameter swept across the map in place of psi_dot_ref (held at one value): its name
    (the variable table's) and values, e.g. a motor's torque limit."""
    name: str
    values: tuple


def manoeuvre(beta_deg: float, psi_dot_ref: float, base: Scenario = TURNING) -> Scenario:
    """The turning manoeuvre with this speed and, on the circle, this pendulum angle."""
    schedule = []
    for t, change in base.schedule:
        change = dict(change)
        if "psi_dot_ref" in change:
            change["psi_dot_ref"] = psi_dot_ref
        if change.get("beta_ref", 0.0) != 0.0:
            change["beta_ref"] = math.radians(beta_deg)
        schedule.append((t, change))
    return dataclasses.replace(base, name=f"{base.name} beta {beta_deg:g} deg psi_dot_ref {psi_dot_ref:g} rad/s",
                               schedule=tuple(schedule))


def _rate(run, a, b) -> float:
    w = claims.window(run, a, b)
    return float(np.polyfit(run["time"][w], run["phi"][w], 1)[0])


def _frequency(run, a, b):
    w = claims.window(run, a, b)
    t, th = run["time"][w], run["theta"][w]
    th = th - th.mean()
    up = np.where((th[:-1] < 0) & (th[1:] >= 0))[0]
    if len(up) < 3:
        return None
    # the crossing times, interpolated between the samples
    tc = t[up] - th[up] * (t[up + 1] - t[up]) / (th[up + 1] - th[up])
    return float((len(tc) - 1) / (tc[-1] - tc[0]))


def _radius(run, a, b) -> float:
    """The radius of the circle fitted to the hull centre's path (least squares on
    x^2 + z^2 = cx x + cz z + c: the wobble's ripple averages out over the window)."""
    w = claims.window(run, a, b)
    x, z = run["X"][w], run["Z"][w]
    (cx, cz, c), *_ = np.linalg.lstsq(np.column_stack([x, z, np.ones_like(x)]), x**2 + z**2, rcond=None)
    return float(math.sqrt(c + (cx**2 + cz**2) / 4))


def measure(run, scenario: Scenario) -> dict:
    ph = claims.Phases.of(scenario)
    a, b = ph.circle
    rate = _rate(run, a, b)
    return {"precession_deg_s": math.degrees(rate),
            "radius_m": _radius(run, a, b) if abs(rate) > STILL_RATE else math.inf,
            "wobble_amplitude_deg": math.degrees(claims.amplitude(run, a, b)),
            "wobble_frequency_hz": _frequency(run, a, b),
            "residual_wobble_deg": math.degrees(claims.amplitude(run, *ph.after)),
            "heading_drift_deg_s": math.degrees(_rate(run, *ph.after)),
            "normal_force_min_N": verdict.fmu_normal_force_min(run)}


@dataclasses.dataclass(frozen=True)
class Point:
    point: int
    model: str
    beta_deg: float
    psi_dot_ref: float
    parameters: tuple          # ((name, value), ...): --set, parameters and start values, the axis's
    axis: str | None = None
    axis_value: float | None = None


def points(models, betas, speeds, sets: dict, axis: Axis | None = None) -> list[Point]:
    """sets: {model: {name: value}}; axis: swept instead of the speeds (one speed then)."""
    if axis is not None and len(speeds) != 1:
        raise ValueError(f"with an axis ({axis.name}) psi_dot_ref takes one value, not {len(speeds)}")
    out = []
    for model in models:
        for beta in betas:
            for speed in speeds:
                for value in (axis.values if axis else (None,)):
                    values = dict(sets[model]) | ({axis.name: float(value)} if axis else {})
                    out.append(Point(len(out), model, float(beta), float(speed), tuple(sorted(values.items())),
                                     axis.name if axis else None, None if value is None else float(value)))
    return out


def _row(p: Point) -> dict:
    row = dict.fromkeys(COLUMNS)
    row.update(point=p.point, model=p.model, beta_deg=p.beta_deg, psi_dot_ref=p.psi_dot_ref, axis=p.axis,
               axis_value=p.axis_value)
    return row


def run_point(shipped: dict, p: Point) -> dict:
    t0 = time.perf_counter()
    row = _row(p)
    try:
        row["worker"] = cluster.where()
        values = dict(p.parameters)
        scenario = manoeuvre(p.beta_deg, p.psi_dot_ref)
        initial = {k: v for k, v in values.items() if k in state_names(p.model)}
        params = {k: v for k, v in values.items() if k not in initial}
        if initial:
            scenario = dataclasses.replace(scenario, initial={**scenario.initial, **initial})
        # with its warnings: the lift-offs at the solver's points (the smallest normal force)
        run = fmu_engine.simulate_cs(cluster.fmu(shipped, p.model), scenario, params, step=SAMPLE_DT,
                                     rtol=params.get("rtol", FMU_RTOL), warnings=[])
        row.update(measure(run, scenario))
    except Exception as e:
        row["error"] = cluster.failure(e)
    row["wall_s"] = time.perf_counter() - t0
    return row


def lost(p: Point, error: BaseException) -> dict:
    return TABLE.lost(_row(p), error)


def run(models, betas, speeds, sets: dict, fmus: dict, *, axis: Axis | None = None, client=None, progress=True,
        task=run_point) -> list[dict]:
    grid = points(models, betas, speeds, sets, axis)
    shipped = cluster.blobs({m: fmus[m] for m in models})
    bar = ProgressBar("map", len(grid)).tick if progress else None
    return cluster.execute(task, grid, shipped, lost, client=client, progress=bar,
                           failed=lambda r: r["error"] is not None)


comparable = TABLE.comparable


def grid_of(rows, model: str, column: str, betas, speeds, across: str = "psi_dot_ref") -> np.ndarray:
    """[beta, speed] values of one measure (nan where a run failed or it has no value); across:
    the column the second index runs along (axis_value for a map with an axis)."""
    values = np.full((len(betas), len(speeds)), np.nan)
    index = {(r["beta_deg"], r[across]): r for r in rows if r["model"] == model}
    for i, b in enumerate(betas):
        for j, s in enumerate(speeds):
            v = index[float(b), float(s)][column]
            if v is not None and math.isfinite(v):
                values[i, j] = v
    return values


def write(rows, out: Path, models, betas, speeds, meta: dict, axis: Axis | None = None) -> dict:
    """map.parquet, one heatmap PNG per measure (a panel per model), map.md, map.html, map.rrd;
    with an axis, its values run across the heatmaps in place of the speeds."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from ..codegen.variables import name_of
    out.mkdir(parents=True, exist_ok=True)
    TABLE.write(rows, out / "map.parquet")
    pictures = {}
    across, xs = ("axis_value", list(axis.values)) if axis else ("psi_dot_ref", list(speeds))
    if axis:
        from ..codegen import variables
        unit = variables.model(models[0]).by_name[axis.name].unit
        x_label = f"{axis.name} [{unit}]" + (f" (psi_dot_ref {speeds[0]:g} rad/s)" if speeds else "")
    else:
        x_label = "psi_dot_ref [rad/s]"
    for column, unit, description in MEASURES:
        fig, axes = plt.subplots(1, len(models), figsize=(4.6 * len(models), 3.6), squeeze=False)
        for ax, model in zip(axes[0], models):
            g = grid_of(rows, model, column, betas, xs, across)
            image = ax.imshow(g, origin="lower", aspect="auto", cmap="viridis",
                              extent=_extent(xs) + _extent(betas))
            if g.size <= ANNOTATED_CELLS and np.isfinite(g).any():      # each cell's value, where they fit
                middle = float(np.nanmean(g))
                for (i, j), value in np.ndenumerate(g):
                    if np.isfinite(value):
                        ax.text(xs[j], betas[i], f"{value:.3g}", ha="center", va="center", fontsize=6,
                                color="white" if value < middle else "black")
            ax.set_xlabel(x_label)
            ax.set_ylabel("beta_ref [deg]")
            ax.set_title(f"{name_of(model)}: {description}", fontsize=8)
            fig.colorbar(image, ax=ax, label=unit)
        fig.tight_layout()
        pictures[column] = out / f"{column}.png"
        fig.savefig(pictures[column], dpi=100)
        plt.close(fig)
    failed = [r for r in rows if r["error"]]
    parts = [("h1", f"Wobble and precession map: {', '.join(name_of(m) for m in models)}"),
             ("p", f"beta_ref {meta['beta']} deg ({len(betas)} values) by "
                   + (f"{axis.name} {meta.get('axis', '')} ({len(xs)} values) at psi_dot_ref {meta['psi_dot']} rad/s"
                      if axis else f"psi_dot_ref {meta['psi_dot']} rad/s ({len(speeds)} values)")
                   + f", the turning manoeuvre's switch times; {len(rows)} runs "
                   f"({len(failed)} failed) on {meta['where']} in {meta['wall_s']:.1f} s wall. "
                   f"Settings: {meta['sets'] or 'the defaults'}"
                   + ("; on the Coulomb floor (the robots' Coulomb FMUs)." if meta.get("floor") == "coulomb" else ".")),
             ("table", ("measure", "unit", "what"), [m for m in MEASURES])]
    for r in failed[:10]:
        parts.append(("p", f"point {r['point']} ({name_of(r['model'])}, beta {r['beta_deg']:g} deg, "
                           f"psi_dot_ref {r['psi_dot_ref']:g} rad/s): {r['error']}"))
    for column, _, description in MEASURES:
        parts += [("h2", description), ("img", column, pictures[column])]
    text = document.from_parts(parts)
    (out / "map.md").write_text(text)
    (out / "map.html").write_text(document.page(text, out, "wobble and precession map"))
    # each heatmap as the figure draws it: the inputs on labelled axes, the colour scale with its unit
    document_recording(out / "map.rrd", "spherical_robot_map", text,
                       {column: (f"{column} [{unit}]", pictures[column]) for column, unit, _ in MEASURES})
    return pictures


def _extent(values) -> list[float]:
    values = list(values)
    half = (values[1] - values[0]) / 2 if len(values) > 1 else 0.5
    return [values[0] - half, values[-1] + half]
