"""The validation report: every scenario of the cross-check for the chosen models
(`spherical-robot report`), each run by crosscheck.check() into DIR/<model>/<scenario>/,
then one verdict table over them in DIR/index.md and DIR/index.html (the same page,
self-contained: the figures embedded), and DIR/validation.rrd with every run under its
own entity path (<model>/<scenario>/...), opening on the verdict table."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .. import __version__
from ..codegen.variables import name_of as model_folder
from ..codegen import variables
from ..engines.mujoco import mujoco
from ..model.scenarios import SCENARIOS, Scenario
from . import check, metrics, rerun_log, verdict
from ..report import document as html
from ..report.progress import ProgressBar

INDEX, PAGE, RECORDING = "index.md", "index.html", "validation.rrd"
FIGURES = ("eight_panels.png", "discrepancy.png", "convergence.png")     # what check() draws into each run's folder
RUN_FILES = ("report.md", "metrics.json", "crosscheck.rrd")


@dataclass
class Entry:
    """One run of the report: its model (key), scenario and metrics (metrics.json's)."""
    model: str
    scenario: Scenario
    result: dict

    @property
    def folder(self) -> str:
        """The run's folder, relative to the report's (and its entity path in the recording)."""
        return f"{model_folder(self.model)}/{self.scenario.name}"

    @property
    def heading(self) -> str:
        return f"{self.scenario.name}: {model_folder(self.model)}"


def judged_signals(entries) -> list[str]:
    """The signals with a tolerance in any run, in the order of the models' signal lists."""
    found = {s for e in entries for s in e.result["tolerances"]}
    return [s for s in metrics.UNITS if s in found]


def cell(result: dict, signal: str) -> str:
    """A discrepancy against its tolerance and the reference's error: "0.0646 deg <= 0.1000 deg
    (ref 0.0028 deg)", bold and FAIL when over it, the reference's error marked untrusted
    where it is too large to decide."""
    if signal not in result["tolerances"]:
        return "n/a"
    error, tol = result["max_abs_error"][signal], result["tolerances"][signal]
    ref = result["reference"]
    u = ref["error_estimate"][signal]
    ref_txt = f" (ref {'n/a' if u is None else metrics.display(u, signal)}" + (
        "" if ref["trusted"][signal] else " untrusted") + ")"
    if result["checks"][signal]:
        return f"{metrics.display(error, signal)} <= {metrics.display(tol, signal)}{ref_txt}"
    return f"**{metrics.display(error, signal)} > {metrics.display(tol, signal)} FAIL**{ref_txt}"


def table(entries, anchors: bool = True) -> list[str]:
    """The verdict table; anchors: each scenario links to its run's section."""
    signals = judged_signals(entries)
    # the verdict first: a wide table scrolls (in the viewer too)
    lines = ["| scenario | model | verdict | " + " | ".join(f"{s} (max abs, tolerance, reference error)" for s in signals)
             + " | MuJoCo steps [ms] | lift-off [s] | MuJoCo slip speed max [m/s] "
               "| energy balance drift MuJoCo / FMU [J] |",
             "|" + "---|" * (len(signals) + 7)]
    for e in entries:
        r = e.result
        name = f"[{e.scenario.name}](#{html.slug(e.heading)})" if anchors else e.scenario.name
        steps = ", ".join(f"{h * 1e3:g}" for h in r["reference"]["timesteps"])
        lift = ", ".join(f"{a:g}-{b:g}" for a, b in r["domain"]["lift_off"]) or "none"
        lines.append(f"| {name} | {model_folder(e.model)} | {verdict.LABELS[r['verdict']]} | "
                     + " | ".join(cell(r, s) for s in signals)
                     + f" | {steps} | {lift} | {r['max_slip_speed']:.3e} | "
                       f"{r['mujoco_energy_drift']:.3e} / {r['fmu_energy_drift']:.3e} |")
    return lines


def counts(entries) -> str:
    """"4 runs: 2 pass, 1 fail (...), 1 inconclusive (...)": every verdict that occurs."""
    parts = []
    for v in verdict.VERDICTS:
        named = [e.heading for e in entries if e.result["verdict"] == v]
        if named:
            parts.append(f"{len(named)} {v.replace('_', ' ')}"
                         + ("" if v == verdict.PASS else f" ({', '.join(named)})"))
    return f"{len(entries)} runs: " + ", ".join(parts)


def markdown(entries, viewer: bool = False) -> str:
    """The report's page. viewer: the text the recording opens on, where each run is a
    tab and a link to a file beside the report would not resolve (no links, no images)."""
    lines = ["# Validation: the FMUs against MuJoCo", "",
             counts(entries)
             + f". spherical-robot {__version__}, MuJoCo {mujoco.__version__}; each run as "
             "`spherical-robot crosscheck --model MODEL --scenario SCENARIO` runs it.", "",
             "## Verdicts", "",
             *table(entries, anchors=not viewer), "",
             "Each discrepancy is the largest |MuJoCo - FMU| over the run against its tolerance, MuJoCo "
             "extrapolated to a zero step from its ladder of steps; the reference error is what the "
             "extrapolation leaves (a run passes when every discrepancy is within its tolerance and every "
             "reference error within a quarter of it; an untrusted reference at the finest step makes the "
             "run inconclusive, a failure or an inconclusive run where the ball lifts off is outside the "
             "domain). The slip is MuJoCo's, the maximum over every step of its finest level; the energy "
             "balance drift is max |E - E0 - actuator work| of each engine (MuJoCo's work integrated from "
             "the 10 ms samples: with torques acting, an upper bound).", ""]
    if viewer:
        lines += ["Each run is a tab beside this one (named model / scenario): its 3D view, signals, "
                  "discrepancies, summary and figures.", ""]
        return "\n".join(lines)
    for e in entries:
        r = e.result
        why = [f"- {x}" for x in r["verdict_reasons"]]
        lines += [f"## {e.heading}", "",
                  f"{e.scenario.description}. **Verdict: {verdict.LABELS[r['verdict']].strip('*')}** "
                  f"({variables.model(e.model).identifier} FMU against the MuJoCo model `{r['mujoco_model']}`).", "",
                  *(why + [""] if why else []),
                  "Files: " + ", ".join(f"[{name}]({e.folder}/{name})" for name in RUN_FILES)
                  + f" (the recording: `spherical-robot view {e.folder}/crosscheck.rrd`)", "",
                  *[f"![{e.heading}: {Path(f).stem}]({e.folder}/{f})" for f in FIGURES], ""]
    return "\n".join(lines)


def report(fmus: dict, out_dir, models=None, scenarios=None, progress: bool = True,
           mujoco_overrides: dict | None = None, workers: int = 1) -> dict:
    """Run every scenario (default SCENARIOS) for every model (keys; default those
    of fmus, {model key: FMU path}) into out_dir and write the report; returns
    {"passed": all passed, "verdict": the worst run's, "runs": [metrics of each run], "paths": {...}}.
    mujoco_overrides: parameters given to MuJoCo only, in every run (shows a failing report);
    workers: processes for each run's ladder (crosscheck.check)."""
    out = Path(out_dir)
    models = list(models or fmus)
    scenarios = list(scenarios or SCENARIOS.values())
    missing = [m for m in models if m not in fmus]
    if missing:
        raise ValueError(f"report: no FMU given for the model(s) {', '.join(missing)}; have {', '.join(fmus)}")
    if not scenarios:
        raise ValueError("report: no scenario given")
    plan = [(m, s) for m in models for s in scenarios]
    total = sum(s.t_end for _, s in plan)
    bar = ProgressBar("report") if progress else None
    entries, recordings, done = [], {}, 0.0
    for model, scenario in plan:
        detail = f"{model_folder(model)}/{scenario.name}"

        def step(fraction, _done=done, _t=scenario.t_end, _detail=detail):
            if bar:
                bar((_done + fraction * _t) / total, _detail)
        step(0.0)
        entry = Entry(model, scenario, {})
        entry.result, recordings[entry.folder + "/"] = check(
            fmus[model], scenario, out / entry.folder, progress=step, mujoco_overrides=mujoco_overrides,
            workers=workers)
        entries.append(entry)
        done += scenario.t_end
    if bar:
        bar(1.0, "done")
    text = markdown(entries)
    (out / INDEX).write_text(text)
    (out / PAGE).write_text(html.page(text, out, title="Validation: the FMUs against MuJoCo"))
    rerun_log.write(out / RECORDING, recordings, title="validation", cover=markdown(entries, viewer=True))
    passed = all(e.result["passed"] for e in entries)
    return {"passed": passed, "verdict": verdict.worst(e.result["verdict"] for e in entries),
            "runs": [e.result for e in entries],
            "paths": {"index": out / INDEX, "page": out / PAGE, "recording": out / RECORDING},
            "table": "\n".join(table(entries))}
