"""What a campaign writes besides its rows: report.md and its HTML twin (pass rates, the worst
runs with the command that reruns each, histograms, discrepancy against each parameter),
the figures and campaign.rrd (the same plots in Rerun).

The documents are built once as a list of blocks and written as Markdown and as HTML.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..report import document
from ..report.recording import document_recording
from . import runs as campaign
from ..model import population
from ..codegen.variables import name_of
from ..crosscheck import metrics
from ..crosscheck.run import SAMPLE_DT

VERDICTS = ("pass", "fail", "inconclusive", "outside_domain")
WORST = 5                 # runs listed as the worst
ERRORS = 10               # failed runs listed with their error
BINS = 20
MODEL_COLORS = {"paper": (31, 119, 180), "free_yoke": (214, 39, 40)}


def judged(rows) -> list[str]:
    """The signals with a tolerance in any of the rows' models, in SIGNALS order."""
    models = {r["model"] for r in rows}
    return [s for s in campaign.SIGNALS if any(s in metrics.MODEL_TOLERANCES[m] for m in models)]


def ratio(row: dict, signal: str):
    """max |discrepancy| / tolerance of a row's signal, None where not measured or not judged."""
    tol = metrics.MODEL_TOLERANCES[row["model"]].get(signal)
    value = row[f"max_{signal}"]
    return None if tol is None or not campaign.finite(value) else value / tol


def summary(rows) -> list[dict]:
    """Per model and scenario: runs, and how many of them passed, failed (a discrepancy over
    its tolerance), were inconclusive (MuJoCo's reference not accurate enough), left the model's
    domain (lift-off) or failed to run."""
    out = []
    for model in dict.fromkeys(r["model"] for r in rows):
        for scenario in dict.fromkeys(r["scenario"] for r in rows):
            group = [r for r in rows if r["model"] == model and r["scenario"] == scenario]
            if not group:
                continue
            count = {v: sum(r["verdict"] == v for r in group) for v in VERDICTS}
            out.append({"model": model, "scenario": scenario, "runs": len(group), "passed": count["pass"],
                        "over_the_bar": count["fail"], "inconclusive": count["inconclusive"],
                        "outside_domain": count["outside_domain"],
                        "errors": sum(r["error"] is not None for r in group),
                        "pass_rate": count["pass"] / len(group)})
    return out


def worst(rows, k: int = WORST) -> list[dict]:
    measured = [r for r in rows if campaign.finite(r["worst_ratio"])]
    return sorted(measured, key=lambda r: -r["worst_ratio"])[:k]


def histogram_file(signal: str) -> str:
    return f"histogram_{signal}.png"


def histograms(rows, out: Path) -> dict:
    """One histogram per judged signal (histogram_<signal>.png): max |discrepancy| / tolerance
    of each run, bars per model side by side on shared bin edges, the tolerance at 1;
    {(model, signal): (counts, edges)}."""
    from ..report.figures import plt, save
    data = {}
    for s in judged(rows):
        values = {m: [x for x in (ratio(r, s) for r in rows if r["model"] == m) if x is not None]
                  for m in dict.fromkeys(r["model"] for r in rows)}
        every = [x for v in values.values() for x in v]
        edges = np.linspace(0.0, max(every + [1.0]) * 1.05, BINS + 1)
        fig, ax = plt.subplots(figsize=(7.0, 4.0), constrained_layout=True)
        shown = [m for m, v in values.items() if v]
        width = np.diff(edges) / max(len(shown), 1)
        for k, m in enumerate(shown):
            counts, _ = np.histogram(values[m], edges)
            data[m, s] = (counts, edges)
            ax.bar(edges[:-1] + k * width, counts, width=width, align="edge", label=f"{name_of(m)} ({len(values[m])} runs)",
                   color=np.array(MODEL_COLORS[m]) / 255, edgecolor="white", linewidth=0.5)
        ax.axvline(1.0, color="k", lw=1.2, ls="--", label="tolerance")
        ax.set_xticks(edges[::2])
        ax.tick_params(axis="x", labelrotation=45, labelsize=7)
        ax.set_xlabel(f"max |d {s}| / its tolerance (bin edges)")
        ax.set_ylabel("runs")
        ax.legend(fontsize=8)
        save(fig, out / histogram_file(s), f"Discrepancy of {s}: runs per bin")
    return data


def against_parameters(rows, path: Path) -> dict:
    """The worst ratio of each run against each drawn parameter; {parameter: {model: (x, y)}}."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    names = population.PARAMETERS
    data = {}
    cols = 4
    fig, axes = plt.subplots(math.ceil(len(names) / cols), cols, figsize=(3.2 * cols, 2.8 * math.ceil(len(names) / cols)),
                             squeeze=False)
    for ax, name in zip(axes.flat, names):
        data[name] = {}
        for m in dict.fromkeys(r["model"] for r in rows):
            got = [(r[name], r["worst_ratio"]) for r in rows if r["model"] == m and campaign.finite(r["worst_ratio"])]
            if got:
                x, y = map(np.array, zip(*got))
                data[name][m] = (x, y)
                ax.scatter(x, y, s=8, label=name_of(m), color=np.array(MODEL_COLORS[m]) / 255)
        ax.axhline(1.0, color="k", lw=1, ls="--")
        ax.set_xlabel(f"{name} [{_unit(name)}]")
        ax.set_ylabel("worst max|d| / tol")
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[len(names):]:
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return data


def _unit(name: str) -> str:
    from ..codegen import variables
    return variables.PAPER.by_name[name].unit


def _fmt(value, signal=None) -> str:
    if value is None:
        return ""
    if signal is not None:
        return metrics.display(value, signal)
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def _motors_text(meta: dict) -> str:
    """The motor set and the --set values of a campaign, in words."""
    limits = meta.get("limits")
    text = ("the paper's ideal motors" if limits is None else
            "the plausible set scaled to each robot" if limits == "scaled" else f"the motor set {limits}")
    sets = meta.get("sets") or {}
    text += f"; set for every run: {', '.join(f'{k} = {v:g}' for k, v in sets.items())}" if sets else ""
    if meta.get("floor", "rolling") == "coulomb":
        text += "; on the Coulomb floor (the robots' Coulomb FMUs: sliding, lift-off and landings)"
    draws = meta.get("draws") or []
    return text + (f"; drawn for each robot: {', '.join(f'{n} in [{lo:g}, {hi:g}]' for n, lo, hi in draws)}"
                   if draws else "")


def blocks(rows, meta: dict, pictures: dict) -> list[tuple]:
    """The report: ("h", text), ("p", text), ("table", header, rows), ("code", text), ("img", name, file)."""
    out = [("h1", f"Campaign: {meta['n']} robots, seed {meta['seed']}"),
           ("p", f"Models {', '.join(name_of(m) for m in meta['models'])}; scenarios "
                 f"{', '.join(meta['scenarios'])}; {len(rows)} runs on {meta['where']} in "
                 f"{meta['wall_s']:.1f} s wall ({sum(r['run_wall_s'] or 0 for r in rows):.1f} s of runs)"
                 + (f", resumed with {meta['resumed']} runs already finished. " if meta.get("resumed") else ". ")
                 + f"Motors: {_motors_text(meta)}. "
                 + "Each run is the cross-check (FMU against MuJoCo at the validated settings); a run passes "
                 "when every discrepancy is within its model's tolerance."),
           ("h2", "Pass rate"),
           ("p", "Each run's verdict is the cross-check's: MuJoCo at a ladder of steps extrapolated to a zero "
                 "step; inconclusive where MuJoCo's reference cannot be made accurate enough, outside the "
                 "domain where the robot lifts off or, with mu set, where rolling needs more friction than mu "
                 "(docs/crosscheck.md). An inconclusive run counts against the pass rate."),
           ("table", ("model", "scenario", "runs", "passed", "over the bar", "inconclusive", "outside the domain",
                      "failed to run", "pass rate"),
            [(name_of(s["model"]), s["scenario"], s["runs"], s["passed"], s["over_the_bar"], s["inconclusive"],
              s["outside_domain"], s["errors"], f"{100 * s['pass_rate']:.1f} %") for s in summary(rows)]),
           ("h2", "Robots drawn"),
           ("p", "Uniform in each range, robot i from the generator seeded (seed, i); the servo gains are the "
                 "defaults scaled by the robot's inertias (docs/campaigns.md)."),
           ("table", ("parameter", "low", "high", "unit", "what"),
            [(k, f"{r.low:g}", f"{r.high:g}", r.unit, r.description) for k, r in population.RANGES.items()])]
    outside = [r for r in rows if r["verdict"] == "outside_domain"]
    if outside:
        out.append(("h2", "Outside the model's domain"))
        out.append(("p", "The lift-off is the first where the FMU warns that its floor would have to pull "
                         "(logStatusWarning, at the points it watches: the embedded solver's, which a pull of "
                         "about a millisecond does not escape) or MuJoCo's ball leaves the floor; the smallest "
                         f"normal force is the FMU's, at the {SAMPLE_DT * 1e3:g} ms samples and, in a lift-off, "
                         "at the solver's points (docs/crosscheck.md, the domain)."))
        out.append(("table", ("run", "model", "scenario", "robot", "lift-off at [s]",
                              "FMU's smallest normal force [N]"),
                    [(r["run"], name_of(r["model"]), r["scenario"], r["robot"], _fmt(r["lift_off_start"]),
                      _fmt(r["normal_force_min"])) for r in outside]))
    inconclusive = [r for r in rows if r["verdict"] == "inconclusive"]
    if inconclusive:
        out.append(("h2", "Inconclusive runs"))
        out += [("p", f"run {r['run']} ({name_of(r['model'])}, {r['scenario']}, robot {r['robot']}): "
                      f"{r['verdict_reason']}") for r in inconclusive]
    out.append(("h2", f"The {WORST} worst runs (largest max |discrepancy| / tolerance)"))
    for r in worst(rows):
        signals = metrics.MODEL_SIGNALS[r["model"]]
        out.append(("h3", f"run {r['run']}: {name_of(r['model'])}, {r['scenario']}, robot {r['robot']}: "
                          f"{r['worst_signal']} at {r['worst_ratio']:.2f} x its tolerance "
                          f"({'passed' if r['passed'] else 'over the bar'})"))
        out.append(("table", ("", *signals, "max slip"),
                    [("max abs", *[_fmt(r[f"max_{s}"], s) for s in signals], f"{r['max_slip_speed']:.2e} m/s")]))
        out.append(("table", population.PARAMETERS, [tuple(f"{r[k]:.6g}" for k in population.PARAMETERS)]))
        out.append(("code", campaign.command(r)))
    errors = [r for r in rows if r["error"]]
    out.append(("h2", f"Runs that failed to run: {len(errors)}"))
    for r in errors[:ERRORS]:
        out.append(("p", f"run {r['run']} ({name_of(r['model'])}, {r['scenario']}, robot {r['robot']}): "
                         f"{r['error']}"))
        out.append(("code", campaign.command(r)))
    out.append(("h2", "Histograms"))
    for name, picture in pictures.items():
        if name.startswith("histogram_"):
            out.append(("img", name, picture))
    out.append(("h2", "Discrepancy against each parameter"))
    out.append(("img", "against_parameters", pictures["against_parameters"]))
    return out


def write(rows, out: Path, meta: dict) -> dict:
    """results.parquet, report.md, report.html, the figures, campaign.rrd under out."""
    out.mkdir(parents=True, exist_ok=True)
    campaign.write_parquet(rows, out / "results.parquet")
    histograms(rows, out)
    pictures = {Path(histogram_file(s)).stem: out / histogram_file(s) for s in judged(rows)}
    pictures["against_parameters"] = out / "against_parameters.png"
    against_parameters(rows, pictures["against_parameters"])
    parts = blocks(rows, meta, pictures)
    text = document.from_parts(parts)
    (out / "report.md").write_text(text)
    title = f"campaign seed {meta['seed']}"
    (out / "report.html").write_text(document.page(text, out, title))
    titles = {name: f"histogram {name.removeprefix('histogram_')}" for name in pictures}
    titles["against_parameters"] = "against each parameter"
    document_recording(out / "campaign.rrd", "spherical_robot_campaign", text,
                       {name: (titles[name], png) for name, png in pictures.items()})
    return {"summary": summary(rows), "worst": worst(rows, 1)}
