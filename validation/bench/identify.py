"""The identification's benchmark: the worked example of docs/identify.md for each model (the
robot of identify.example.ROBOTS on the turning manoeuvre, the sensors' noise, the FMU making the
record), fitted from the defaults: the fit's wall time, iterations and runs of the FMU, and how
far each estimate lands from the truth in standard errors. The target: a fit of 3 or 4
parameters to a 30 s record at 100 Hz in under TARGET_S (the figures carry "target_met")."""
from __future__ import annotations

import dataclasses
import tempfile
from pathlib import Path

from ..analysis import identify
from ..analysis.identify import example
from ..model import scenarios

TARGET_S = 30.0


def measure(fmus: dict, models, *, t_end: float = 30.0, progress=print) -> dict:
    """{model: figures} for the models of fmus ({model key: FMI 3.0 FMU})."""
    scenario = dataclasses.replace(scenarios.TURNING, t_end=t_end)
    out = {}
    with tempfile.TemporaryDirectory(prefix="sr-bench-identify-") as tmp:
        for model in models:
            true = example.ROBOTS[model]
            progress(f"identify: {model}, {', '.join(true)} from the defaults, {t_end:g} s at 100 Hz")
            path = Path(tmp) / f"{model}.csv"
            example.record(fmus[model], model, scenario).write_csv(path)
            fit = identify.identify(fmus[model], path, list(true), sets={"servo": True})
            out[model] = {"parameters": len(true), "signals": fit.signals, "samples": len(fit.time),
                          "wall_s": fit.wall_s, "iterations": fit.iterations, "runs": fit.simulations,
                          "stages": len(fit.stages),
                          "estimates": {n: {"true": true[n], "estimate": float(x), "std": float(s),
                                            "error_in_std": float((x - true[n]) / s)}
                                        for n, x, s in zip(fit.names, fit.estimate, fit.std)},
                          "not_identifiable": sorted(fit.reasons), "target_s": TARGET_S,
                          "target_met": fit.wall_s < TARGET_S}
    return out


def lines(r: dict) -> list[str]:
    """The part's lines of the table, its target's verdict in each model's line (the part keeps
    its target to itself: the engines' target list is theirs)."""
    out = ["identification (docs/identify.md's example, fitted from the defaults):"]
    for model, m in r.items():
        est = ", ".join(f"{n} {e['estimate']:.5g} +- {e['std']:.2g} ({e['error_in_std']:+.1f} sd)"
                        for n, e in m["estimates"].items())
        verdict = "met" if m["target_met"] else "MISSED"
        out.append(f"  [{verdict}] {model}: {m['parameters']} parameters, {m['samples']} samples of "
                   f"{', '.join(m['signals'])}: {m['wall_s']:.1f} s (target < {m['target_s']:g} s), {m['iterations']} "
                   f"iterations, {m['runs']} runs in {m['stages']} stages; {est}")
    return out
