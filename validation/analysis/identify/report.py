"""What a fit writes: fit.json, report.md and report.html (the estimates table, the residuals,
the stages, the figures), the figures (measured against the initial and the fitted runs with the
residuals below; the correlation matrix) and identify.rrd (the same signals as time series, the
report and the figures)."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ...codegen import variables
from ...report import document, figures
from . import fit as fitting
from .fit import Fit, relative

APP = "spherical_robot_identify"
TIMELINE = "time"
COLORS = {"measured": (120, 120, 120), "initial": (230, 150, 30), "fitted": (30, 110, 220), "residual": (200, 40, 40)}


def display(unit: str) -> tuple[str, float]:
    """(display unit, factor) of an SI unit: deg for rad, as the variable table says."""
    u = variables.UNIT_BY_NAME[unit]
    return u.display if u.display else (unit, 1.0)


def _unit_of(fit: Fit, signal: str) -> str:
    return variables.model(fit.model).by_name[signal].unit


def _g(v, unit="") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{v:.6g}{' ' + unit if unit and unit != '1' else ''}"


def trajectories_figure(fit: Fit, path) -> Path:
    """One row per signal: measured, initial and fitted runs; beside it, fitted - measured."""
    import matplotlib.pyplot as plt
    n = len(fit.signals)
    fig, axes = plt.subplots(n, 2, figsize=(12, 2.6 * n + 0.6), squeeze=False, constrained_layout=True,
                             gridspec_kw={"width_ratios": [3, 2]})
    t = fit.time
    for j, s in enumerate(fit.signals):
        name, k = display(_unit_of(fit, s))
        a, b = axes[j]
        a.plot(t, k * fit.measured[:, j], ".", ms=1.5, color=np.array(COLORS["measured"]) / 255, label="measured")
        a.plot(t, k * fit.initial_run[:, j], color=np.array(COLORS["initial"]) / 255, lw=1.0, label="initial")
        a.plot(t, k * fit.fitted_run[:, j], color=np.array(COLORS["fitted"]) / 255, lw=1.0, label="fitted")
        a.set_ylabel(f"{s} [{name}]")
        b.plot(t, k * fit.residuals[:, j], ".", ms=1.5, color=np.array(COLORS["residual"]) / 255)
        sigma = k * fit.sigma[s][0]
        b.axhline(sigma, color="k", lw=0.6, ls="--")
        b.axhline(-sigma, color="k", lw=0.6, ls="--")
        b.set_ylabel(f"fitted - measured [{name}]")
        for ax in (a, b):
            ax.grid(True, alpha=0.3)
    axes[0, 0].legend(loc="best", markerscale=6)
    axes[0, 1].set_title("residuals (dashed: +- sigma)")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    figures.save(fig, path, "measured, initial and fitted")
    return Path(path)


def correlation_figure(fit: Fit, path) -> Path:
    import matplotlib.pyplot as plt
    p = len(fit.names)
    fig, ax = plt.subplots(figsize=(1.2 * p + 2.4, 1.0 * p + 1.6), constrained_layout=True)
    c = np.nan_to_num(fit.correlation, nan=0.0)
    im = ax.imshow(c, vmin=-1, vmax=1, cmap="RdBu_r")
    ax.set_xticks(range(p), fit.names, rotation=45, ha="right")
    ax.set_yticks(range(p), fit.names)
    for i in range(p):
        for j in range(p):
            v = fit.correlation[i, j]
            ax.text(j, i, "-" if not np.isfinite(v) else f"{v:+.3f}", ha="center", va="center",
                    color="white" if abs(c[i, j]) > 0.6 else "black", fontsize=9)
    fig.colorbar(im, ax=ax, shrink=0.8)
    figures.save(fig, path, "correlation of the estimates")
    return Path(path)


def parts(fit: Fit, meta: dict, pictures: dict) -> list:
    """The report as document parts."""
    model = variables.name_of(fit.model)
    rows = []
    for u, x, s in zip(fit.unknowns, fit.estimate, fit.std):
        rel = relative(s, x, u)
        why = fit.reasons.get(u.name)
        rows.append([u.name, u.kind, u.unit, _g(u.initial), _g(float(x)), _g(float(s)),
                     f"{100 * rel:.3g} %" if math.isfinite(rel) else "-",
                     "yes" if why is None else f"**no**: {why}"])
    signal_rows = []
    for s, ratio in fit.residual_over_noise().items():
        name, k = display(_unit_of(fit, s))
        value, source = fit.sigma[s]
        signal_rows.append([s, name, f"{k * value:.4g} ({source})", f"{k * fit.noise[s]:.4g}",
                            f"{k * fit.residual_rms[s]:.4g}", "-" if ratio is None else f"{ratio:.3g}"])
    stage_rows = [[i + 1, f"{st.horizon - fit.time[0]:.3g}", st.samples, st.iterations, st.evaluations,
                   f"{st.cost:.6g}", "yes" if st.reweighted else ""] for i, st in enumerate(fit.stages)]
    out = [("h1", f"Identification: {model}"),
           ("p", f"Data `{meta['data']}`: {len(fit.time)} samples, t = {fit.time[0]:g} to {fit.time[-1]:g} s; "
                 f"signals {', '.join(f'`{s}`' for s in fit.signals)}; the FMU `{meta['fmu']}` "
                 f"({meta['interface'].upper()}). {fit.iterations} iterations in {len(fit.stages)} stages, "
                 f"{fit.simulations} runs of the FMU, {fit.wall_s:.1f} s."),
           ("h2", "Estimates"),
           ("table", ["name", "kind", "unit", "initial", "estimate", "standard error", "relative", "identifiable"],
            rows),
           ("p", "Standard errors from the Jacobian at the optimum scaled by the residual variance (the "
                 f"weighted residuals' is {fit.chi2_per_dof:.4g} per degree of freedom: 1 where the weights are "
                 "estimated from the residuals). Not identifiable: a "
                 "parameter in the direction of a tiny singular value, correlated beyond |r| = 0.99 with "
                 "another, or with a relative standard error above 50 %."),
           ("h2", "Signals"),
           ("table", ["signal", "unit", "sigma (weight)", "noise in the data", "residual RMS", "RMS / noise"],
            signal_rows),
           ("p", "The noise in the data is estimated from each signal alone (its 4th differences); a residual "
                 "RMS near it means the fitted model explains the data down to their noise."
                 + ("" if not fit.unexplained() else
                    f" **The residuals of {', '.join(fit.unexplained())} stay above {fitting.NOISE_REACHED:g} times "
                    "the noise: the fit has not explained the data (a local minimum, or a model that does not "
                    "describe them); its estimates and standard errors do not hold.**")),
           ("img", "measured, initial and fitted", pictures["trajectories"]),
           ("h2", "Correlation"),
           ("img", "correlation matrix", pictures["correlation"]),
           ("h2", "Stages"),
           ("table", ["stage", "horizon [s]", "samples", "iterations", "runs", "cost", "reweighted"], stage_rows),
           ("p", "Each stage fits the record up to a second past where the model at the previous estimate "
                 "leaves the data; the last fits the whole record (docs/identify.md)."),
           ("p", "Files: `fit.json`, `report.md`, `report.html`, `trajectories.png`, `correlation.png`, "
                 "`identify.rrd` (open with `spherical-robot view identify.rrd`).")]
    return out


def write_json(fit: Fit, path, meta: dict) -> Path:
    Path(path).write_text(json.dumps({**fit.to_dict(), **meta}, indent=2) + "\n")
    return Path(path)


def recording(fit: Fit, path, text: str, pictures: dict) -> Path:
    """identify.rrd: per signal the measured, initial and fitted runs and the residuals as time
    series (display units), the report and the figures."""
    import rerun as rr
    import rerun.blueprint as rrb
    from ...report.recording import recording as recording_file
    views = []
    for s in fit.signals:
        name, _ = display(_unit_of(fit, s))
        views += [rrb.TimeSeriesView(origin=f"signals/{s}", name=f"{s} [{name}]"),
                  rrb.TimeSeriesView(origin=f"residuals/{s}", name=f"{s}: fitted - measured [{name}]")]
    blueprint = rrb.Blueprint(
        rrb.Horizontal(rrb.Tabs(rrb.TextDocumentView(origin="report", name="report"),
                                *[rrb.Spatial2DView(origin=f"figures/{k}", name=k) for k in pictures]),
                       rrb.Grid(*views, grid_columns=2), column_shares=[2, 3]),
        rrb.TimePanel(timeline=TIMELINE), collapse_panels=False)
    with recording_file(path, APP, blueprint, name=f"identify {variables.name_of(fit.model)}") as rec:
        times = rr.TimeColumn(TIMELINE, duration=fit.time)
        for j, s in enumerate(fit.signals):
            _, k = display(_unit_of(fit, s))
            series = {f"signals/{s}/measured": fit.measured[:, j], f"signals/{s}/initial": fit.initial_run[:, j],
                      f"signals/{s}/fitted": fit.fitted_run[:, j], f"residuals/{s}/residual": fit.residuals[:, j]}
            for entity, values in series.items():
                kind = entity.rsplit("/", 1)[1]
                rec.log(entity, rr.SeriesLines(names=kind, colors=COLORS[kind]), static=True)
                rec.send_columns(entity, indexes=[times], columns=rr.Scalars.columns(scalars=k * np.asarray(values)))
        rec.log("report", rr.TextDocument(_viewer_text(text), media_type=rr.MediaType.MARKDOWN), static=True)
        for key, png in pictures.items():
            rec.log(f"figures/{key}", rr.EncodedImage(path=png), static=True)
    return Path(path)


def _viewer_text(markdown: str) -> str:
    """The viewer cannot show an image by a relative path: the figures are logged as images."""
    import re
    return re.sub(r"!\[([^\]]*)\]\([^)]*\)", r"*\1 (in the figures tabs)*", markdown)


def write(fit: Fit, out, meta: dict) -> dict:
    """Every file of a fit under out; returns their paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    pictures = {"trajectories": trajectories_figure(fit, out / "trajectories.png"),
                "correlation": correlation_figure(fit, out / "correlation.png")}
    text = document.from_parts(parts(fit, meta, pictures))
    files = {"fit.json": write_json(fit, out / "fit.json", meta)}
    (out / "report.md").write_text(text)
    (out / "report.html").write_text(document.page(text, out, f"identify {variables.name_of(fit.model)}"))
    files.update({"report.md": out / "report.md", "report.html": out / "report.html", **pictures})
    files["identify.rrd"] = recording(fit, out / "identify.rrd", text, pictures)
    return files
