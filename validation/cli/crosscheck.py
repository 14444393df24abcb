"""`crosscheck`, `report`, `contact-study` and `view`: the FMU against MuJoCo, and its recordings."""
from __future__ import annotations

import json
import sys
from pathlib import Path


from .common import (add_floor_option, fmu_or_build, fmus_for, model_of_args, model_option, model_options, parse_sets,
                     refuse, scenario_and_parameters, scenario_epilog, scenario_option, table_of_args, SCENARIO_HELP)

# The exit status of each verdict (crosscheck.verdict.VERDICTS): 2 is the CLI's own, bad input.
# A report of several runs exits with its worst verdict's (verdict.worst: fail, inconclusive,
# outside_domain, pass).
EXIT_STATUS = {"pass": 0, "fail": 1, "inconclusive": 3, "outside_domain": 4}
WHY = {"fail": "a discrepancy exceeds its tolerance",
       "inconclusive": "MuJoCo's reference is not accurate enough to decide (see report.md)",
       "outside_domain": "the run leaves the FMU's domain: the ball lifts off the floor"}


def _status_text() -> str:
    return ("Exit status: " + ", ".join(f"{code} {v}" for v, code in EXIT_STATUS.items())
            + ", 2 bad input (docs/crosscheck.md, the verdicts).")


def _workers(text: str) -> int:
    import argparse
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: a number of processes >= 1")
    return n


def cmd_crosscheck(args) -> int:
    from .. import crosscheck
    out = Path(args.out)
    model = model_of_args(args)
    table = table_of_args(args)
    scenario, params = scenario_and_parameters(args.scenario, args.set, table)
    explain = _explain_names(args, model)
    fmu = fmu_or_build(args, out, model=table)
    mujoco_only = parse_sets(args.mujoco_set, model)
    result, recording = crosscheck.check(fmu, scenario, out, params, mujoco_overrides=mujoco_only,
                                         workers=args.workers)
    print((out / "report.md").read_text())
    print(f"wrote {out / 'metrics.json'}, {out / 'report.md'}, figures and {out / 'crosscheck.rrd'}")
    if explain:
        _explain(fmu, model, scenario, params, recording.runs["mujoco"], explain, result["tolerances"],
                 out / "explain")
    v = result["verdict"]
    if v != "pass":
        print(f"cross-check {v.upper().replace('_', ' ')}: {WHY[v]}", file=sys.stderr)
    return EXIT_STATUS[v]


def _explain_names(args, model: str) -> list[str]:
    """--explain's names, checked before anything is built."""
    if not args.explain:
        return []
    from ..analysis.identify import explain
    names = [n.strip() for n in args.explain.split(",") if n.strip()]
    explain.check_names(model, names)
    return names


def _explain(fmu, model, scenario, params, reference, names, tolerances, out: Path) -> None:
    """The FMU's named values fitted to MuJoCo's reference, printed; its files under out."""
    from ..analysis.identify import explain
    from ..analysis.identify.report import display
    from ..codegen import variables
    from ..report.progress import ProgressBar
    from ..analysis.identify import SimulationFailed
    try:
        e = explain.explain(fmu, model, scenario, params, reference, names, tolerances, out=out,
                            progress=ProgressBar("explain"))
    except SimulationFailed as error:     # the cross-check's verdict stands; the explanation could not go on
        print(f"\nexplain: {error}", file=sys.stderr)
        return
    f = e.fit
    print(f"explain: {', '.join(names)} fitted to MuJoCo's reference ({f.iterations} iterations, {f.wall_s:.1f} s):")
    for u, x, s in zip(f.unknowns, f.estimate, f.std):
        why = f.reasons.get(u.name)
        print(f"  {u.name} = {x:.6g} +- {s:.3g} {u.unit} (the FMU ran with {u.initial:g})"
              + (f", not identifiable: {why}" if why else ""))
    for signal, tol in e.tolerances.items():
        name, k = display(variables.model(model).by_name[signal].unit)
        print(f"  max |FMU - MuJoCo| of {signal}: {k * e.before[signal]:.4g} -> {k * e.after[signal]:.4g} {name} "
              f"(tolerance {k * tol:.4g} {name})")
    print("explain: the fitted values bring every judged discrepancy within its tolerance" if e.explained else
          "explain: no values of these bring every judged discrepancy within its tolerance")
    print(f"wrote {out / 'fit.json'}, {out / 'report.md'}, {out / 'report.html'} and {out / 'identify.rrd'}")


def cmd_report(args) -> int:
    from ..codegen import variables
    from ..crosscheck import overview
    from ..model.scenarios import SCENARIOS
    out = Path(args.out)
    models = list(variables.MODELS) if args.model == "all" else [variables.model(args.model).key]
    fmus = fmus_for(args, out)
    scenarios = [SCENARIOS[name] for name in dict.fromkeys(args.scenario or SCENARIOS)]   # each once
    # every chosen model must have the parameter (a MuJoCo-only one of one model is refused)
    mujoco_only = [parse_sets(args.mujoco_set, m) for m in models][0]
    result = overview.report(fmus, out, models, scenarios, mujoco_overrides=mujoco_only, workers=args.workers)
    print(result["table"])
    paths = result["paths"]
    print(f"wrote {paths['index']}, {paths['page']}, {paths['recording']} and a folder per run under {out}")
    if not result["passed"]:
        named = [f"{r['scenario']} ({model_option(r['model'])}): {r['verdict']}" for r in result["runs"]
                 if r["verdict"] != "pass"]
        print(f"report: {result['verdict'].upper().replace('_', ' ')}: {', '.join(named)}", file=sys.stderr)
    return EXIT_STATUS[result["verdict"]]


def cmd_contact_study(args) -> int:
    from ..crosscheck import contact_study
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    model = model_of_args(args)
    fmu = fmu_or_build(args, out, model=model)
    rows = contact_study.run(fmu, progress=True)
    text = contact_study.document(rows)
    path = out / contact_study.file_name(model)
    path.write_text(text)
    path.with_suffix(".json").write_text(json.dumps(rows, indent=2, default=float))
    print(text)
    return 0


def cmd_view(args) -> int:
    from ..crosscheck import rerun_log
    try:
        return rerun_log.view(args.recording, web=args.web, bind=args.bind)
    except FileNotFoundError as e:
        refuse("view", str(e))


def add_parsers(sub) -> None:
    from ..model.scenarios import SCENARIOS
    p = sub.add_parser("crosscheck", help="run a scenario through the FMU and MuJoCo; report the discrepancies",
                       epilog=_status_text() + "\n\n" + scenario_epilog())
    p.add_argument("--scenario", type=scenario_option, default="turning", help=SCENARIO_HELP + " (default turning)")
    p.add_argument("--out", default="out/crosscheck")
    p.add_argument("--model", choices=model_options(),
                   help="the FMU's model and its MuJoCo model: paper (spherical_robot.xml, the "
                        "equivalent model) or free-yoke (spherical_robot_free_yoke.xml); default: "
                        "paper, or the model of --fmu")
    p.add_argument("--fmu", help="the FMU to check, of that model (default: build one)")
    add_floor_option(p)
    p.add_argument("--set", action="extend", nargs="+", metavar="NAME=VALUE",
                   help="parameter or start value, applied to both engines (on the Coulomb floor mu is "
                        "MuJoCo's friction too)")
    p.add_argument("--mujoco-set", action="extend", nargs="+", metavar="NAME=VALUE",
                   help="parameter given to MuJoCo only: shows how the check reacts to a wrong model")
    p.add_argument("--workers", type=_workers, default=1, metavar="N",
                   help="processes for MuJoCo's ladder of steps (default 1: one run after the other)")
    p.add_argument("--explain", metavar="NAME[,NAME...]",
                   help="then fit these parameters or start values of the FMU to MuJoCo's reference: which "
                        "values would explain the discrepancy (OUT/explain/, as identify writes it)")
    p.set_defaults(func=cmd_crosscheck)

    p = sub.add_parser("report", help="every scenario of the cross-check for the chosen models: one verdict "
                                      "table (OUT/index.md, OUT/index.html) and one recording (OUT/validation.rrd); "
                                      "exit status that of its worst verdict",
                       epilog=_status_text() + " A report exits with its worst run's: fail, inconclusive, "
                                               "outside_domain, pass.")
    p.add_argument("--out", default="out/report", help="the report's folder (default out/report)")
    p.add_argument("--model", choices=[*model_options(), "all"], default="all",
                   help="the models to check, each against its MuJoCo model (default: all)")
    p.add_argument("--scenario", action="append", choices=sorted(SCENARIOS),
                   help="only this scenario (repeatable; default: every scenario)")
    p.add_argument("--fmu-dir", help="a folder holding fmi3/SphericalRobot.fmu and fmi3/SphericalRobotFreeYoke.fmu "
                                     "(default: build them under OUT/fmus)")
    p.add_argument("--mujoco-set", action="extend", nargs="+", metavar="NAME=VALUE",
                   help="parameter given to MuJoCo only, in every run: shows how the report reacts to a wrong model")
    p.add_argument("--workers", type=_workers, default=1, metavar="N",
                   help="processes for each run's ladder of MuJoCo steps (default 1)")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("contact-study", help="MuJoCo contact settings vs discrepancy to the FMU (turning)")
    p.add_argument("--out", default="out/contact-study")
    p.add_argument("--model", choices=model_options(), help="whose study (as crosscheck)")
    p.add_argument("--fmu", help="the FMU to check, of that model (default: build one)")
    p.set_defaults(func=cmd_contact_study)

    p = sub.add_parser("view", help="open a cross-check recording in the Rerun viewer")
    p.add_argument("recording", help="an .rrd file, e.g. out/crosscheck/crosscheck.rrd")
    p.add_argument("--web", action="store_true", help="use the web viewer in a browser")
    p.add_argument("--bind", default="127.0.0.1", metavar="ADDRESS",
                   help="address the viewer's servers listen on (default 127.0.0.1: this machine "
                        "only; 0.0.0.0 for every interface)")
    p.set_defaults(func=cmd_view)
