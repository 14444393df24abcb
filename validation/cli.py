"""spherical-robot: build the FMUs, simulate the paper's manoeuvre, cross-check with MuJoCo,
benchmark the engines, fuzz the FMI interface."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np


def model_option(key: str) -> str:
    """The --model value that names a model: its key with - for _ (paper, free-yoke)."""
    return key.replace("_", "-")


def model_options() -> list[str]:
    from .codegen import interface
    return [model_option(key) for key in interface.MODELS]


def _parse_sets(items, model: str = "paper"):
    """--set NAME=VALUE items: parameters and start values of the model."""
    from .scenarios import parameter_defaults, state_names
    known = list(parameter_defaults(model)) + state_names(model)
    values = {}
    for item in items or []:
        if "=" not in item:
            raise SystemExit(f"--set {item!r}: expected NAME=VALUE")
        name, text = item.split("=", 1)
        if name not in known:
            raise SystemExit(f"--set {name}: unknown; expected one of {', '.join(known)}")
        if name == "servo":
            if text.lower() not in ("true", "false", "1", "0"):
                raise SystemExit(f"--set servo={text}: expected true or false")
            values[name] = text.lower() in ("true", "1")
            continue
        try:
            values[name] = float(text)
        except ValueError:
            raise SystemExit(f"--set {name}={text}: expected a number") from None
    return values


def _scenario_and_parameters(name, sets, model: str = "paper"):
    """The named scenario with --set start values applied, and the --set parameters."""
    from . import scenarios
    import dataclasses
    values = _parse_sets(sets, model)
    initial = {k: v for k, v in values.items() if k in scenarios.state_names(model)}
    params = {k: v for k, v in values.items() if k not in initial}
    scenario = scenarios.SCENARIOS[name]
    if initial:
        scenario = dataclasses.replace(scenario, initial={**scenario.initial, **initial})
    return scenario, params


def _fmu_or_build(args, out: Path, version: int = 3, model: str = "paper") -> Path:
    """--fmu if given, else every model's FMUs built under OUT/fmus and the path of this
    model's, of this version."""
    from . import build
    from .codegen import interface
    return Path(args.fmu) if args.fmu else build.build(out / "fmus")[interface.model(model).key][version]


def _fmus_of_every_model(args, out: Path, command: str) -> dict | None:
    """{model key: FMI 3.0 FMU}: those of --fmu-dir, else every model's built under OUT/fmus;
    None (after saying why) where --fmu-dir lacks one."""
    from . import build, comparison
    try:
        return (comparison.fmus_in(args.fmu_dir) if args.fmu_dir else
                {key: paths[3] for key, paths in build.build(out / "fmus").items()})
    except FileNotFoundError as e:
        print(f"spherical-robot {command}: {e}", file=sys.stderr)
        return None


def _model(args) -> str:
    """The model key of --model, or of the --fmu given (default the paper's); they must agree."""
    from .codegen import interface
    from .engines import fmu as fmu_engine
    chosen = interface.model(args.model).key if args.model else None
    if args.fmu:
        held = fmu_engine.model_of(args.fmu)
        if chosen not in (None, held):
            raise SystemExit(f"--model {args.model}: the FMU {args.fmu} holds the model {model_option(held)}")
        return held
    return chosen or "paper"


def cmd_build(args) -> int:
    from . import build
    try:
        fmus = build.build(Path(args.out), quiet=not args.verbose, platforms=args.platforms)
    except (build.MissingToolchain, ValueError) as e:
        raise SystemExit(f"spherical-robot build: {e}")
    for paths in fmus.values():
        for v, p in paths.items():
            print(f"FMI {v}.0: {p}")
    return 0


def cmd_simulate(args) -> int:
    from .crosscheck import figures
    from .engines import fmu as fmu_engine
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    model = _model(args)
    scenario, params = _scenario_and_parameters(args.scenario, args.set, model)
    fmu = _fmu_or_build(args, out, args.fmi_version, model)
    if args.interface == "cs":
        run = fmu_engine.simulate_cs(fmu, scenario, params, step=args.step)
    else:
        run = fmu_engine.simulate_me(fmu, scenario, params, output_interval=args.step)
    csv_path = out / f"{scenario.name}.csv"
    run.write_csv(csv_path)     # every output of the model: its states (alpha too), energy, ...
    png = out / f"{scenario.name}.png"
    from .codegen import interface
    figures.eight_panels({f"{interface.model(model).identifier} ({args.interface.upper()}, FMI "
                          f"{args.fmi_version})": run}, png, title=f"{scenario.name}: {scenario.description}")
    k = {t: int(round(t / (run["time"][1] - run["time"][0]))) for t in (5.0, 20.0, scenario.t_end)
         if t <= scenario.t_end}
    for t, i in k.items():
        alpha = f"alpha = {np.degrees(run['alpha'][i]):8.3f} deg, " if "alpha" in run.signals else ""
        print(f"t = {t:5.1f} s: phi = {np.degrees(run['phi'][i]):9.3f} deg, "
              f"theta = {np.degrees(run['theta'][i]):8.3f} deg, {alpha}X = {run['X'][i]:7.3f} m, "
              f"Z = {run['Z'][i]:7.3f} m")
    print(f"wrote {csv_path} and {png}")
    return 0


def cmd_crosscheck(args) -> int:
    from . import crosscheck
    out = Path(args.out)
    model = _model(args)
    scenario, params = _scenario_and_parameters(args.scenario, args.set, model)
    fmu = _fmu_or_build(args, out, model=model)
    mujoco_only = _parse_sets(args.mujoco_set, model)
    result = crosscheck.crosscheck(fmu, scenario, out, params, mujoco_overrides=mujoco_only)
    print((out / "report.md").read_text())
    print(f"wrote {out / 'metrics.json'}, {out / 'report.md'}, figures and {out / 'crosscheck.rrd'}")
    if result["passed"] is False:
        print("cross-check FAILED: a discrepancy exceeds its tolerance", file=sys.stderr)
        return 1
    return 0


def cmd_report(args) -> int:
    from .codegen import interface
    from .crosscheck import overview
    from .scenarios import SCENARIOS
    out = Path(args.out)
    models = list(interface.MODELS) if args.model == "all" else [interface.model(args.model).key]
    fmus = _fmus_of_every_model(args, out, "report")
    if fmus is None:
        return 2
    scenarios = [SCENARIOS[name] for name in (args.scenario or SCENARIOS)]
    # every chosen model must have the parameter (a MuJoCo-only one of one model is refused)
    mujoco_only = [_parse_sets(args.mujoco_set, m) for m in models][0]
    result = overview.report(fmus, out, models, scenarios, mujoco_overrides=mujoco_only)
    print(result["table"])
    paths = result["paths"]
    print(f"wrote {paths['index']}, {paths['page']}, {paths['recording']} and a folder per run under {out}")
    if not result["passed"]:
        failed = [f"{r['scenario']} ({model_option(r['model'])})" for r in result["runs"] if not r["passed"]]
        print(f"report: FAILED: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


def cmd_contact_study(args) -> int:
    from .crosscheck import contact_study
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    model = _model(args)
    fmu = _fmu_or_build(args, out, model=model)
    rows = contact_study.run(fmu, progress=True)
    text = contact_study.document(rows)
    path = out / contact_study.file_name(model)
    path.write_text(text)
    path.with_suffix(".json").write_text(json.dumps(rows, indent=2, default=float))
    print(text)
    return 0


def cmd_view(args) -> int:
    from .crosscheck import rerun_log
    try:
        return rerun_log.view(args.recording, web=args.web, bind=args.bind)
    except FileNotFoundError as e:
        print(f"spherical-robot view: {e}", file=sys.stderr)
        return 2


def cmd_bench(args) -> int:
    from . import bench
    import dataclasses
    config = bench.QUICK if args.quick else bench.Config()
    if args.repeats is not None:
        if args.repeats < 1:
            raise SystemExit(f"--repeats {args.repeats}: expected a count >= 1")
        config = dataclasses.replace(config, repeats=args.repeats, slow_repeats=min(args.repeats, config.slow_repeats))
    if args.rtol is not None:
        if not 0.0 < args.rtol < 1.0:
            raise SystemExit(f"--rtol {args.rtol}: expected a value in (0, 1)")
        config = dataclasses.replace(config, rtol=args.rtol)
    if args.model is not None:
        from .codegen import interface
        config = dataclasses.replace(config, models=(interface.model(args.model).key,))
    result = bench.bench(config, progress=lambda text: print(text, file=sys.stderr))
    print(bench.format_table(result))
    if args.json:
        bench.write_json(result, Path(args.json))
        print(f"figures: {args.json}")
    return 0


def cmd_compare_models(args) -> int:
    from . import comparison
    from .scenarios import SCENARIOS
    out = Path(args.out)
    fmus = _fmus_of_every_model(args, out, "compare-models")
    if fmus is None:
        return 2
    comparison.compare(fmus, SCENARIOS[args.scenario], out)
    print((out / "report.md").read_text())
    print(f"wrote {out / 'report.md'}, {out / 'comparison.json'}, figures and {out / 'comparison.rrd'}")
    return 0


def cmd_fuzz(args) -> int:
    from .fuzz import cli
    return cli.command(args)


def main(argv=None) -> int:
    from . import __version__
    parser = argparse.ArgumentParser(prog="spherical-robot", description=__doc__)
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("build", help="build the FMI 2.0 and FMI 3.0 FMUs")
    p.add_argument("--out", default="out", help="writes OUT/fmi2/MODEL.fmu and OUT/fmi3/MODEL.fmu for SphericalRobot and SphericalRobotFreeYoke")
    p.add_argument("--verbose", action="store_true", help="show the compiler output")
    p.add_argument("--platforms", default="host",
                   help="host (default: x86_64-linux), all, or a comma-separated list of "
                        "x86_64-linux, x86_64-windows, aarch64-linux (cross-compiled with MinGW-w64 "
                        "and aarch64 GCC; aarch64 in the FMI 3.0 FMUs only)")
    p.set_defaults(func=cmd_build)

    from .scenarios import SCENARIOS
    p = sub.add_parser("simulate", help="run a scenario through the FMU with FMPy: CSV and the paper's eight panels")
    p.add_argument("--scenario", choices=sorted(SCENARIOS), default="turning")
    p.add_argument("--out", default="out/simulate")
    p.add_argument("--model", choices=model_options(),
                   help="the model to run (default: paper, or the model of --fmu)")
    p.add_argument("--fmu", help="an FMU to run (default: build one)")
    p.add_argument("--fmi-version", type=int, choices=(2, 3), default=3)
    p.add_argument("--interface", choices=("cs", "me"), default="cs")
    p.add_argument("--step", type=float, default=0.01, help="communication step / output interval [s]")
    p.add_argument("--set", action="append", metavar="NAME=VALUE", help="parameter or start value")
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("crosscheck", help="run a scenario through the FMU and MuJoCo; report the discrepancies")
    p.add_argument("--scenario", choices=sorted(SCENARIOS), default="turning")
    p.add_argument("--out", default="out/crosscheck")
    p.add_argument("--model", choices=model_options(),
                   help="the FMU's model and its MuJoCo model: paper (spherical_robot.xml, the "
                        "equivalent model) or free-yoke (spherical_robot_free_yoke.xml); default: "
                        "paper, or the model of --fmu")
    p.add_argument("--fmu", help="the FMU to check, of that model (default: build one)")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="parameter or start value, applied to both engines")
    p.add_argument("--mujoco-set", action="append", metavar="NAME=VALUE",
                   help="parameter given to MuJoCo only: shows how the check reacts to a wrong model")
    p.set_defaults(func=cmd_crosscheck)

    p = sub.add_parser("report", help="every scenario of the cross-check for the chosen models: one verdict "
                                      "table (OUT/index.md, OUT/index.html) and one recording (OUT/validation.rrd); "
                                      "exit status 1 if any run fails")
    p.add_argument("--out", default="out/report", help="the report's folder (default out/report)")
    p.add_argument("--model", choices=[*model_options(), "all"], default="all",
                   help="the models to check, each against its MuJoCo model (default: all)")
    p.add_argument("--scenario", action="append", choices=sorted(SCENARIOS),
                   help="only this scenario (repeatable; default: every scenario)")
    p.add_argument("--fmu-dir", help="a folder holding fmi3/SphericalRobot.fmu and fmi3/SphericalRobotFreeYoke.fmu "
                                     "(default: build them under OUT/fmus)")
    p.add_argument("--mujoco-set", action="append", metavar="NAME=VALUE",
                   help="parameter given to MuJoCo only, in every run: shows how the report reacts to a wrong model")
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

    p = sub.add_parser("bench", help="the turning manoeuvre in every engine, for both models: speed, accuracy, "
                                     "cost growth")
    p.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    p.add_argument("--quick", action="store_true", help="a short smoke run (6 s manoeuvre, one repeat)")
    p.add_argument("--repeats", type=int, help="repeats per engine (median reported; default 5, slow engines 3)")
    p.add_argument("--rtol", type=float, help="rtol of the FMU and the ODE solvers (default: the FMU's)")
    p.add_argument("--model", choices=model_options(),
                   help="only this model (default: every model, each in every table)")
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("compare-models", help="the paper's model and the free yoke on one scenario: which of "
                                              "the paper's claims hold for each, figures, a Rerun recording")
    p.add_argument("--scenario", choices=sorted(SCENARIOS), default="turning")
    p.add_argument("--out", default="out/compare-models")
    p.add_argument("--fmu-dir", help="a folder holding fmi3/SphericalRobot.fmu and fmi3/SphericalRobotFreeYoke.fmu "
                                     "(default: build them under OUT/fmus)")
    p.set_defaults(func=cmd_compare_models)

    from .fuzz.cli import add_arguments as fuzz_arguments
    p = sub.add_parser("fuzz", help="random FMI call sequences against both FMUs: fails on a crash, sanitizer "
                                    "report, leak, hang or non-finite output")
    fuzz_arguments(p)
    p.set_defaults(func=cmd_fuzz)

    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
