"""The cross-check's figures: its discrepancies, and the comparison of the models (heading,
wobble, yoke pitch). The eight panels of a run are report.figures'."""
from __future__ import annotations

import numpy as np

from ..report.figures import plt, save
from . import metrics

def models(runs: dict, path, title: str = "", averages: dict | None = None) -> None:
    """Runs of different models on one manoeuvre: heading, heading less the
    first run's, wobble and yoke pitch (of the runs that have it: the paper's
    model keeps its yoke level). runs: {label: Trajectory} on one grid;
    averages: {label: (times, period-averaged phi)} marked on the heading."""
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), constrained_layout=True)
    (heading, difference), (wobble, pitch) = axes
    first, base = next(iter(runs.items()))
    for label, r in runs.items():
        line, = heading.plot(r["time"], np.degrees(r["phi"]), label=label)
        if averages and label in averages:
            t, mean = averages[label]
            heading.plot(t, np.degrees(mean), "o", ms=3, color=line.get_color(),
                         label=f"{label}: mean over each wobble period")
        if label != first:
            difference.plot(r["time"], np.degrees(r["phi"] - base["phi"]), color=line.get_color(),
                            label=f"{label} - {first}")
        wobble.plot(r["time"], np.degrees(r["theta"]), color=line.get_color(), label=label)
        if metrics.YOKE_PITCH in r:
            pitch.plot(r["time"], np.degrees(r[metrics.YOKE_PITCH]), color=line.get_color(), label=label)
    for ax, name, ylabel in ((heading, "Heading phi", "phi [deg]"),
                             (difference, f"Heading difference to {first}", "d phi [deg]"),
                             (wobble, "Wobble theta", "theta [deg]"),
                             (pitch, "Yoke pitch alpha (the paper's yoke stays level)", "alpha [deg]")):
        ax.set_title(name)
        ax.set_xlabel("t [s]")
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    save(fig, path, title)


def discrepancy(m: dict, mj, path) -> None:
    """MuJoCo - FMU of every signal compared (the model's: m["errors"]) with its
    tolerance band, and MuJoCo's slip; m: metrics.measure's result, mj: MuJoCo's
    trajectory."""
    t = mj.time
    signals = list(m["errors"])
    fig, axes = plt.subplots(4, 2, figsize=(11, 10), constrained_layout=True)
    for ax, s in zip(axes.flat, signals):
        unit, scale, _ = metrics.DISPLAY[metrics.UNITS[s]]
        ax.plot(t, m["errors"][s] * scale)
        tol = m["tolerances"].get(s)
        if tol:
            ax.axhline(tol * scale, color="r", ls="--", lw=0.8)
            ax.axhline(-tol * scale, color="r", ls="--", lw=0.8)
        ax.set_title(f"MuJoCo - FMU: {s}")
        ax.set_ylabel(unit)
        ax.grid(True, alpha=0.3)
    ax = axes.flat[len(signals)]
    ax.semilogy(t, np.maximum(mj["slip_speed_max"], 1e-12))
    ax.set_title("MuJoCo contact slip speed (max per sample)")
    ax.set_ylabel("m/s")
    ax.grid(True, alpha=0.3)
    for ax in axes.flat[len(signals) + 1:]:
        ax.axis("off")
    for ax in axes.flat[:len(signals) + 1]:
        ax.set_xlabel("t [s]")
    save(fig, path)


def convergence(m: dict, path, title: str = "") -> None:
    """MuJoCo's step error, one panel per judged signal, log axes against the step: the
    discrepancy of each level to the FMU, the difference between successive levels (at
    the coarser one's step) with its fitted slope (the observed order), and as lines the
    discrepancy of the extrapolated reference, its error estimate, the tolerance and the
    fraction of it the reference's error is held to. m: the cross-check's metrics."""
    from .ladder import REFERENCE_FRACTION, fitted_order
    ref = m["reference"]
    signals = [s for s in m["tolerances"] if s in ref["level_differences"]]
    steps_ms = np.array(ref["timesteps"]) * 1e3
    cols = 2
    rows = (len(signals) + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(11, 3.4 * rows), constrained_layout=True, squeeze=False)
    for ax, s in zip(axes.flat, signals):
        unit, scale, _ = metrics.DISPLAY[metrics.UNITS[s]]

        def positive(x, y):
            x, y = np.asarray(x, float), np.asarray(y, float) * scale
            keep = y > 0
            return x[keep], y[keep]
        shown = []           # every value drawn, for the y range (log axes need a span)
        x, y = positive(steps_ms, ref["discrepancy_per_level"][s])
        ax.loglog(x, y, "o-", label="MuJoCo(h) - FMU")
        shown += list(y)
        diffs = ref["level_differences"][s]
        x, y = positive(steps_ms[:len(diffs)], diffs)
        shown += list(y)
        ax.loglog(x, y, "s", label="MuJoCo(h) - MuJoCo(h/2)")
        p = fitted_order(ref["timesteps"][:len(diffs)], diffs)
        if p is not None and len(x) >= 2:
            c = np.exp(np.mean(np.log(y) - p * np.log(x)))
            xs = np.array([x.min(), x.max()])
            ax.loglog(xs, c * xs ** p, "--", color="C1", lw=0.8, label="fitted slope (in the title)")
        lines = [(value * scale, style, label) for value, style, label in (
            (m["max_abs_error"][s], dict(color="C2"), "extrapolated - FMU"),
            (ref["error_estimate"][s], dict(color="C2", ls=":"), "reference error estimate"),
            (m["tolerances"][s], dict(color="r", ls="--", lw=0.8), "tolerance"),
            (REFERENCE_FRACTION * m["tolerances"][s], dict(color="r", ls=":", lw=0.8),
             f"{REFERENCE_FRACTION:g} x tolerance")) if value and value > 0]
        shown += [v for v, _, _ in lines]
        # the range first: a horizontal line alone would make the log axis singular
        ax.set_ylim(min(shown) / 3, max(shown) * 3)
        ax.set_autoscaley_on(False)
        for value, style, label in lines:
            ax.axhline(value, label=label, **style)
        order = ref["observed_order"][s]
        ax.set_title(f"{s}: observed order {'n/a' if order is None else f'{order:.2f}'}"
                     + ("" if p is None or len(x) < 2 else f", fitted slope {p:.2f}"))
        ax.set_xlabel("MuJoCo step [ms]")
        ax.set_xticks(steps_ms, [f"{h:g}" for h in steps_ms])
        ax.minorticks_off()
        ax.set_ylabel(f"max abs [{unit}]")
        ax.grid(True, which="both", alpha=0.3)
    # one legend for every panel, below them (a legend inside would cover the points)
    legend = {}
    for ax in axes.flat[:len(signals)]:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            legend.setdefault(label, handle)
    fig.legend(list(legend.values()), list(legend), loc="outside lower center", ncol=4, fontsize=8)
    for ax in axes.flat[len(signals):]:
        ax.axis("off")
    save(fig, path, title)
