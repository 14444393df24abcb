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


def fmu_options() -> list[str]:
    """Every FMU's --model value, the controller's too (for what applies to any FMU)."""
    from .codegen import interface
    return [model_option(key) for key in interface.FMUS]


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
    from . import system
    print(f"SSP: {system.write_ssp(fmus, Path(args.out))}")
    return 0


def cmd_system(args) -> int:
    from . import master, ssp, system
    from .fmi import FMICallError
    try:
        m = system.run(args.ssp, args.out, phi_ref_deg=args.phi_ref, step=args.step, stop_time=args.stop)
    except (ValueError, master.MasterError, FileNotFoundError, FMICallError) as e:
        raise SystemExit(f"spherical-robot system: {e}")
    print(f"{system.NAME}: heading {m['phi_end_deg']:.3f} deg for phi_ref {m['phi_ref_deg']:.3f} deg "
          f"(error {m['heading_error_end_deg']:.4f} deg); wobble amplitude over "
          "{:g}-{:g} s ".format(*m["window_s"]) + f"{m['wobble_amplitude_last_window_deg']:.4f} deg")
    print(f"wrote {Path(args.out) / 'report.md'}, system.csv, system.png, system.rrd")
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
    fmus = _fmus_for(args, out)
    scenarios = [SCENARIOS[name] for name in dict.fromkeys(args.scenario or SCENARIOS)]   # each once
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
    if args.campaign_robots is not None:
        if args.campaign_robots < 1:
            raise SystemExit(f"--campaign-robots {args.campaign_robots}: expected a count >= 1")
        config = dataclasses.replace(config, campaign_robots=args.campaign_robots)
    if args.campaign_only:
        config = dataclasses.replace(config, engines=False)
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
    fmus = _fmus_for(args, out)
    comparison.compare(fmus, SCENARIOS[args.scenario], out)
    print((out / "report.md").read_text())
    print(f"wrote {out / 'report.md'}, {out / 'comparison.json'}, figures and {out / 'comparison.rrd'}")
    return 0


def cmd_controller_design(args) -> int:
    from . import heading_design
    fmus = _fmus_for(args, Path(args.out), every=True)
    print(heading_design.design(fmus["paper"]).report())
    return 0


def cmd_heading_change(args) -> int:
    from . import closed_loop, master
    from .codegen import interface
    out = Path(args.out)
    args.step = closed_loop.STEP if args.step is None else args.step
    try:
        master.steps(0.0, closed_loop.T_END, args.step)      # before a minute of building
    except ValueError as e:
        raise SystemExit(f"spherical-robot heading-change: --step {args.step}: {e}") from None
    fmus = _fmus_for(args, out, every=True)
    keys = [interface.model(args.model).key] if args.model else list(interface.MODELS)
    met = True
    for key in keys:
        try:
            result = closed_loop.heading_change(fmus[key], fmus["controller"], step=args.step)
        except ValueError as e:
            raise SystemExit(f"spherical-robot heading-change: {e}") from None
        print(result.report())
        out.mkdir(parents=True, exist_ok=True)
        result.closed.write_csv(out / f"heading_change_{key}.csv")
        met = met and result.meets_target()
    print(f"wrote {', '.join(str(out / f'heading_change_{k}.csv') for k in keys)}")
    return 0 if met else 1

def _parameters_only(args, model: str) -> dict:
    from .scenarios import state_names
    values = _parse_sets(args.set, model)
    starts = [k for k in values if k in state_names(model)]
    if starts:
        raise SystemExit(f"--set {starts[0]}: a start value; the operating point sets the states itself")
    return values


def _trim_options(args):
    """The trim options, checked before anything is built: (psi_dot_ref, beta_ref [rad], theta [rad])."""
    import math
    from . import trim
    given = [f"--{n.replace('_', '-')}" for n in ("psi_dot_ref", "beta_ref", "theta") if getattr(args, n) is not None]
    if getattr(args, "at", "trim") == "rest":
        if given:
            raise SystemExit(f"spherical-robot linearize --at rest: {', '.join(given)} apply to --at trim only")
        return None
    if args.psi_dot_ref is None or args.beta_ref is None:
        raise SystemExit("a steady turn needs --psi-dot-ref (rad/s) and --beta-ref (deg)")
    try:
        return trim.check_references(args.psi_dot_ref, math.radians(args.beta_ref),
                                     None if args.theta is None else math.radians(args.theta))
    except ValueError as e:
        raise SystemExit(f"spherical-robot {args.command}: {e}") from None


def _operating_point(args, fmu, model: str):
    """The trim of the trim options (--psi-dot-ref, --beta-ref in degrees, --theta)."""
    import math
    from . import trim
    theta = None if args.theta is None else math.radians(args.theta)
    try:
        return trim.trim(fmu, args.psi_dot_ref, math.radians(args.beta_ref), theta=theta,
                         params=_parameters_only(args, model))
    except ValueError as e:      # NoSteadyTurn included
        raise SystemExit(f"spherical-robot {args.command}: {e}") from None


def _with_fmu(args, work):
    """work(fmu, model) on --fmu, or on the model's FMI 3.0 FMU built in a temporary folder."""
    import tempfile
    model = _model(args)
    _trim_options(args)       # a bad option fails now, not after a minute of building
    if args.fmu:
        return work(Path(args.fmu), model)
    with tempfile.TemporaryDirectory(prefix="spherical-robot-") as tmp:
        return work(_fmu_or_build(args, Path(tmp), 3, model), model)


def cmd_trim(args) -> int:
    import math

    def work(fmu, model):
        t = _operating_point(args, fmu, model)
        if args.compare:
            from .trim import manoeuvre
            m = manoeuvre(fmu, t)
            t.extra["manoeuvre"] = m
            a, b = m["window"]
            print(f"the manoeuvre (pendulum to beta_ref at {m['t_on']:g} s), circle {a:g}-{b:g} s, over "
                  f"{m['periods'][2]} whole wobble periods: mean theta = {math.degrees(m['period_mean_theta']):.4f} "
                  f"deg, phi rate = {math.degrees(m['period_phi_rate']):.4f} deg/s (over the whole window: "
                  f"{math.degrees(m['mean_theta']):.4f} deg, {math.degrees(m['phi_rate']):.4f} deg/s); wobble "
                  f"amplitude {math.degrees(m['wobble_amplitude']):.3f} deg")
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        t.write(out)
        alpha = f", alpha = {math.degrees(t.alpha):.4f} deg" if t.alpha is not None else ""
        radius = "straight" if math.isinf(t.turning_radius) else f"{t.turning_radius:.4f} m"
        print(f"steady turn of {model_option(model)} at psi_dot_ref = {t.psi_dot_ref:g} rad/s, beta_ref = "
              f"{math.degrees(t.beta_ref):g} deg: theta = {math.degrees(t.theta):.4f} deg{alpha}, phi_dot = "
              f"{t.phi_dot:.6f} rad/s ({math.degrees(t.phi_dot):.4f} deg/s), speed = {t.speed:.5f} m/s, "
              f"turning radius {radius}; residual {t.residual:.1e} rad/s2")
        print(f"wrote {out}")
        return 0
    return _with_fmu(args, work)


def cmd_linearize(args) -> int:
    from . import linearize

    def work(fmu, model):
        at = _operating_point(args, fmu, model) if args.at == "trim" else "rest"
        try:
            lin = linearize.linearize(fmu, at, params=_parameters_only(args, model) if at == "rest" else None)
        except ValueError as e:
            raise SystemExit(f"spherical-robot linearize: {e}") from None
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        lin.write(out)
        print(f"{model_option(model)} at {args.at}: {len(lin.x_names)} states ({', '.join(lin.x_names)}), "
              f"inputs {', '.join(lin.u_names)}")
        for e in lin.eigenvalues:
            print(f"  eigenvalue {e.real:14.6f} {e.imag:+12.6f}j")
        w = lin.wobble()
        print(f"wobble mode {w.real:.6f} {w.imag:+.6f}j: period {linearize.wobble_period(lin):.5f} s")
        print(f"wrote {out}")
        return 0
    return _with_fmu(args, work)


def _trim_arguments(p, required: bool):
    p.add_argument("--model", choices=model_options(), help="the model (default: paper, or the model of --fmu)")
    p.add_argument("--fmu", help="an FMU of that model (default: build the FMI 3.0 one in a temporary folder)")
    p.add_argument("--psi-dot-ref", type=float, required=required, metavar="W",
                   help="speed-loop reference [rad/s]")
    p.add_argument("--beta-ref", type=float, required=required, metavar="B",
                   help="pendulum reference [deg], |B| < 90")
    p.add_argument("--theta", type=float, metavar="DEG",
                   help="the lean [deg] that picks the steady turn among the family at these references "
                        "(default: the turn the paper's manoeuvre wobbles about)")
    p.add_argument("--set", action="append", metavar="NAME=VALUE", help="parameter (servo stays on)")
    p.add_argument("--out", required=True, metavar="FILE.json")
    if required:
        p.add_argument("--compare", action="store_true",
                       help="also run the paper's manoeuvre at these references (Co-Simulation) and print "
                            "its mean lean and turn rate on the circle next to the trim's")


def _models(args) -> list[str]:
    """--model paper|free-yoke|all: the interface keys."""
    from .codegen import interface
    return list(interface.MODELS) if args.model == "all" else [interface.model(args.model).key]


def _fmus_for(args, out: Path, every: bool = False) -> dict:
    """{model: FMI 3.0 FMU} (the robots, or every FMU, the controller too): those in --fmu-dir,
    else built once under OUT/fmus."""
    from . import build, comparison
    from .codegen import interface
    if args.fmu_dir:
        try:
            return comparison.fmus_in(args.fmu_dir, interface.FMUS if every else None)
        except FileNotFoundError as e:
            print(f"spherical-robot {args.command}: {e}", file=sys.stderr)
            raise SystemExit(2) from None      # 2: the command's input is missing (1: a check failed)
    return {key: paths[3] for key, paths in build.build(out / "fmus").items()}


def _check_workers(args) -> None:
    if args.workers is not None and args.workers < 1:
        raise SystemExit(f"--workers {args.workers}: expected a count >= 1")


def _cluster(args):
    from . import cluster
    if args.serial:
        import contextlib
        return contextlib.nullcontext(None)
    return cluster.client(args.scheduler, args.workers)


def _where(args, client) -> str:
    """Where the runs went, in the report's words."""
    if client is None:
        return "this process (serial)"
    return args.scheduler or f"a local cluster of {len(client.scheduler_info()['workers'])} worker processes"


def cmd_campaign(args) -> int:
    import time
    from . import campaign, campaign_report, cluster
    cluster.require()
    out = Path(args.out)
    models = _models(args)
    scenarios = [s.strip() for s in args.scenarios.split(",") if s.strip()]
    _check_workers(args)
    try:
        campaign.runs(args.n, args.seed, models, scenarios)
    except ValueError as e:
        raise SystemExit(f"spherical-robot campaign: {e}")
    fmus = _fmus_for(args, out)
    t0 = time.perf_counter()
    with _cluster(args) as client:
        where = _where(args, client)
        rows = campaign.run(args.n, args.seed, models, scenarios, fmus, client=client)
    meta = {"n": args.n, "seed": args.seed, "models": models, "scenarios": scenarios, "where": where,
            "wall_s": time.perf_counter() - t0}
    result = campaign_report.write(rows, out, meta)
    for s in result["summary"]:
        print(f"{model_option(s['model'])} {s['scenario']}: {s['passed']}/{s['runs']} passed "
              f"({100 * s['pass_rate']:.1f} %), {s['over_the_bar']} over the bar, {s['errors']} failed to run")
    if result["worst"]:
        w = result["worst"][0]
        print(f"worst: run {w['run']} ({model_option(w['model'])}, {w['scenario']}): {w['worst_signal']} at "
              f"{w['worst_ratio']:.2f} x its tolerance\n  {campaign.command(w)}")
    print(f"{len(rows)} runs in {meta['wall_s']:.1f} s; wrote {out / 'results.parquet'}, {out / 'report.md'}, "
          f"{out / 'report.html'} and {out / 'campaign.rrd'}")
    return 0


def cmd_map(args) -> int:
    import time
    from . import cluster, wobble_map
    cluster.require()
    out = Path(args.out)
    models = _models(args)
    try:
        betas = wobble_map.parse_range(args.beta, "--beta")
        speeds = wobble_map.parse_range(args.psi_dot, "--psi-dot")
        if speeds[0] <= 0:
            raise ValueError(f"--psi-dot {args.psi_dot!r}: {speeds[0]:g} rad/s; expected psi_dot_ref > 0 "
                             "(the manoeuvre rolls forward; its turn and wobble need a speed)")
    except ValueError as e:
        raise SystemExit(f"spherical-robot map: {e}")
    _check_workers(args)
    sets = {m: _parse_sets(args.set, m) for m in models}
    fmus = _fmus_for(args, out)
    t0 = time.perf_counter()
    with _cluster(args) as client:
        where = _where(args, client)
        rows = wobble_map.run(models, betas, speeds, sets, fmus, client=client)
    meta = {"beta": args.beta, "psi_dot": args.psi_dot, "where": where, "wall_s": time.perf_counter() - t0,
            "sets": " ".join(f"--set {s}" for s in args.set or [])}
    wobble_map.write(rows, out, models, betas, speeds, meta)
    failed = sum(r["error"] is not None for r in rows)
    print(f"{len(rows)} grid points ({failed} failed) in {meta['wall_s']:.1f} s; wrote {out / 'map.parquet'}, "
          f"{out / 'map.md'}, {out / 'map.html'}, heatmaps and {out / 'map.rrd'}")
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
    p.add_argument("--out", default="out", help="writes OUT/fmi2/MODEL.fmu and OUT/fmi3/MODEL.fmu for "
                   "SphericalRobot, SphericalRobotFreeYoke and SphericalRobotController, and "
                   "OUT/ssp/HeadingControl.ssp (the robot and the controller, FMI 2.0)")
    p.add_argument("--verbose", action="store_true", help="show the compiler output")
    p.add_argument("--platforms", default="host",
                   help="host (default: x86_64-linux), all, or a comma-separated list of "
                        "x86_64-linux, x86_64-windows, aarch64-linux (cross-compiled with MinGW-w64 "
                        "and aarch64 GCC; aarch64 in the FMI 3.0 FMUs only)")
    p.set_defaults(func=cmd_build)

    from .system import NAME as SYSTEM, PHI_REF_DEG, SAMPLE_STEP
    p = sub.add_parser("system", help=f"run an SSP package ({SYSTEM}.ssp from build) with the project's master: "
                                      "CSV, figure, report.md, Rerun recording")
    p.add_argument("--ssp", required=True, help=f"the package, e.g. OUT/ssp/{SYSTEM}.ssp")
    p.add_argument("--phi-ref", type=float, default=None,
                   help=f"heading reference [deg] (default: the package's, {PHI_REF_DEG:g} deg from build)")
    p.add_argument("--step", type=float, default=SAMPLE_STEP,
                   help=f"communication step [s] (default {SAMPLE_STEP:g}, the controller's sample step)")
    p.add_argument("--stop", type=float, default=None, help="stop time [s] (default: the package's DefaultExperiment)")
    p.add_argument("--out", required=True, help="writes OUT/report.md, system.csv, system.png, system.rrd")
    p.set_defaults(func=cmd_system)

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
    p.add_argument("--campaign-robots", type=int,
                   help="robots of the campaign part, each in every model (default: bench.Config's, "
                        "fewer with --quick)")
    p.add_argument("--campaign-only", action="store_true",
                   help="only the campaign part: serial loop against a local Dask cluster")
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("compare-models", help="the paper's model and the free yoke on one scenario: which of "
                                              "the paper's claims hold for each, figures, a Rerun recording")
    p.add_argument("--scenario", choices=sorted(SCENARIOS), default="turning")
    p.add_argument("--out", default="out/compare-models")
    p.add_argument("--fmu-dir", help="a folder holding fmi3/SphericalRobot.fmu and fmi3/SphericalRobotFreeYoke.fmu "
                                     "(default: build them under OUT/fmus)")
    p.set_defaults(func=cmd_compare_models)

    p = sub.add_parser("controller-design", help="the heading controller's gains from the paper's robot FMU's "
                                                 "linear model: model, poles, gains, margins")
    p.add_argument("--out", default="out/controller", help="builds the FMUs under OUT/fmus unless --fmu-dir")
    p.add_argument("--fmu-dir", help="a folder holding every FMU (fmi3/<model>.fmu), as build writes it")
    p.set_defaults(func=cmd_controller_design)

    p = sub.add_parser("heading-change", help="a robot and the controller FMU in a closed loop (FMPy): a 90 deg "
                                              "heading change, settling time and wobble against the open loop")
    p.add_argument("--model", choices=model_options(), help="the robot (default: both, one after the other)")
    p.add_argument("--out", default="out/heading-change", help="writes OUT/heading_change_<model>.csv")
    p.add_argument("--fmu-dir", help="a folder holding every FMU (fmi3/<model>.fmu), as build writes it")
    p.add_argument("--step", type=float, help="communication step [s] (default: the controller's sample_step)")
    p.set_defaults(func=cmd_heading_change)

    p = sub.add_parser("trim", help="the steady turn at psi_dot_ref and beta_ref, solved from the FMU (Model "
                                    "Exchange): theta, phi_dot, turning radius, speed as JSON")
    _trim_arguments(p, required=True)
    p.set_defaults(func=cmd_trim)

    p = sub.add_parser("linearize", help="A, B, C, D at rest or at a steady turn, from the FMU's directional "
                                         "derivatives (FMI 3.0 Model Exchange), as JSON")
    p.add_argument("--at", choices=("rest", "trim"), default="rest")
    _trim_arguments(p, required=False)
    p.set_defaults(func=cmd_linearize)

    def cluster_options(p):
        p.add_argument("--model", choices=model_options() + ["all"], default="paper",
                       help="the model, or all (each robot or grid point runs in every model)")
        p.add_argument("--fmu-dir", help="a folder holding fmi3/SphericalRobot.fmu and "
                                         "fmi3/SphericalRobotFreeYoke.fmu (default: build them under OUT/fmus)")
        where = p.add_mutually_exclusive_group()
        where.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                           help="run on this Dask cluster as it is (dask-jobqueue, dask-kubernetes: its address)")
        where.add_argument("--workers", type=int, metavar="K",
                           help="a local cluster of K worker processes on 127.0.0.1 (default: one per core)")
        where.add_argument("--serial", action="store_true", help="one run after the other in this process")

    p = sub.add_parser("campaign", help="the cross-check for N robots drawn from the documented ranges, on Dask: "
                                        "results.parquet, report.md/.html, campaign.rrd")
    p.add_argument("--n", type=int, required=True, help="robots to draw")
    p.add_argument("--seed", type=int, default=0, help="robot i is drawn from (seed, i)")
    p.add_argument("--scenarios", default="turning",
                   help=f"comma-separated scenarios, of {', '.join(sorted(SCENARIOS))} (default turning)")
    p.add_argument("--out", default="out/campaign")
    cluster_options(p)
    p.set_defaults(func=cmd_campaign)

    p = sub.add_parser("map", help="wobble and precession over a grid of beta_ref and psi_dot_ref (the turning "
                                   "manoeuvre, FMU only), on Dask: map.parquet, heatmaps, map.md/.html, map.rrd")
    p.add_argument("--beta", required=True, metavar="DEG_RANGE",
                   help="beta_ref on the circle [deg]: START:STOP:COUNT (integer COUNT, ends included), "
                        "START:STOP:STEP (STEP with a decimal point, e.g. 0:20:2.5), a list 5,10,15 or a value")
    p.add_argument("--psi-dot", required=True, metavar="RANGE", help="psi_dot_ref [rad/s], as --beta")
    p.add_argument("--set", action="append", metavar="NAME=VALUE", help="parameter or start value, every point")
    p.add_argument("--out", default="out/map")
    cluster_options(p)
    p.set_defaults(func=cmd_map)

    from .fuzz.cli import add_arguments as fuzz_arguments
    p = sub.add_parser("fuzz", help="random FMI call sequences against both FMUs: fails on a crash, sanitizer "
                                    "report, leak, hang or non-finite output")
    fuzz_arguments(p)
    p.set_defaults(func=cmd_fuzz)

    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except SystemExit as e:
        if isinstance(e.code, int):      # an exit status chosen after printing why: main returns it
            return e.code
        raise


if __name__ == "__main__":
    sys.exit(main())
