"""`campaign` and `map`: many runs on Dask."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .common import (add_floor_option, check_workers, fmus_for, model_option, model_options, models_of_args, parse_sets,
                     refuse)


def parse_range(text: str, option: str) -> list[float]:
    """START:STOP:COUNT (COUNT an integer: that many points, both ends included),
    START:STOP:STEP (STEP with a decimal point: START, START+STEP, ... up to STOP, which the
    steps must reach), a comma list (5,10,15) or one value."""
    def number(part):
        try:
            value = float(part)
        except ValueError:
            raise ValueError(f"{option} {text!r}: {part!r} is not a number") from None
        if not math.isfinite(value):
            raise ValueError(f"{option} {text!r}: {part!r} is not finite")
        return value

    parts = text.split(":")
    if len(parts) == 1:
        values = sorted(set(number(p) for p in text.split(",") if p.strip()))
        if not values:
            raise ValueError(f"{option} {text!r}: expected START:STOP:COUNT, START:STOP:STEP, a list or a value")
        gaps = np.diff(values)
        if len(gaps) > 1 and np.ptp(gaps) > 1e-9 * max(1.0, abs(values[-1])):
            raise ValueError(f"{option} {text!r}: a list must be evenly spaced (the heatmap's cells are); "
                             "use START:STOP:COUNT or START:STOP:STEP")
        return values
    if len(parts) != 3:
        raise ValueError(f"{option} {text!r}: expected START:STOP:COUNT or START:STOP:STEP (three fields)")
    start, stop, third = number(parts[0]), number(parts[1]), parts[2].strip()
    if stop < start:
        raise ValueError(f"{option} {text!r}: STOP {stop:g} is below START {start:g}")
    if third.lstrip("+").isdigit():
        count = int(third)
        if count < 1 or (count == 1 and stop != start):
            raise ValueError(f"{option} {text!r}: COUNT {count} must be >= 2 (or 1 with START = STOP)")
        return [float(v) for v in np.linspace(start, stop, count)]
    step = number(third)
    if step <= 0:
        raise ValueError(f"{option} {text!r}: STEP {step:g} must be > 0")
    n = (stop - start) / step
    if abs(n - round(n)) > 1e-9 * max(1.0, n):
        raise ValueError(f"{option} {text!r}: STEP {step:g} does not reach STOP {stop:g} from START {start:g}")
    return [start + k * step for k in range(int(round(n)) + 1)]


def _cluster(args):
    from ..campaign import cluster
    if args.serial:
        import contextlib
        return contextlib.nullcontext(None)
    return cluster.client(args.scheduler, args.workers)


def _where(args, client) -> str:
    """Where the runs went, in the report's words."""
    if client is None:
        return "this process (serial)"
    return args.scheduler or f"a local cluster of {len(client.scheduler_info()['workers'])} worker processes"


CAMPAIGN_FILE = "campaign.json"     # what a campaign is (n, seed, models, scenarios, sets, limits, floor, draws)
DEFINITION = ("n", "seed", "scenarios", "model", "set", "limits", "floor", "draw")


def _draws(items, models, floor) -> list:
    """--draw NAME=LOW:HIGH items: [(name, low, high)], checked (runs.check_draws)."""
    from ..campaign import runs as campaign
    out = []
    for item in items or []:
        name, _, bounds = item.partition("=")
        low, sep, high = bounds.partition(":")
        try:
            out.append((name, float(low), float(high)))
        except ValueError:
            refuse("campaign", f"--draw {item}: expected NAME=LOW:HIGH (e.g. mu=0.3:1.0)")
        if not sep:
            refuse("campaign", f"--draw {item}: expected NAME=LOW:HIGH (e.g. mu=0.3:1.0)")
    return [list(d) for d in campaign.check_draws(out, models, floor)]


def _parameter_sets(items, models, floor="rolling") -> dict:
    """--set NAME=VALUE of a campaign: parameters only (every run of every model)."""
    from ..codegen import variables
    from ..model.scenarios import parameter_defaults
    values = {}
    for m in models:
        values.update(parse_sets(items, variables.on_floor(m, floor)))
    states = [k for k in values if k not in parameter_defaults(models[0])]
    if states:
        refuse("campaign", f"--set {states[0]}: a start value; a campaign sets parameters only")
    return values


def _limits(text):
    """--limits: checked before anything is built (main() names the option of a refusal)."""
    from ..model import motors
    return None if text is None else motors.check_spec(text)


def _definition(args):
    """(out, n, seed, models, scenarios, sets, limits, floor, draws, rows done): a new campaign's
    from its options, or, with --resume DIR, the one DIR holds and the rows its checkpoint has
    finished."""
    import json
    from ..campaign import runs as campaign
    if args.resume:
        given = [f"--{k}" for k in DEFINITION if getattr(args, k) is not None]
        if given:
            raise SystemExit(f"spherical-robot campaign --resume: {', '.join(given)}: the campaign in "
                             f"{args.resume} defines itself ({CAMPAIGN_FILE}); give no definition options")
        out = Path(args.resume)
        try:
            spec = json.loads((out / CAMPAIGN_FILE).read_text())
        except FileNotFoundError:
            refuse("campaign", f"--resume {out}: no {CAMPAIGN_FILE} (not a campaign's folder)")
        checkpoint = out / "results.parquet"
        done = campaign.finished(campaign.read_parquet(checkpoint)) if checkpoint.is_file() else []
        return (out, spec["n"], spec["seed"], spec["models"], spec["scenarios"], spec.get("sets", {}),
                spec.get("limits"), spec.get("floor", "rolling"), spec.get("draws", []), done)
    if args.n is None:
        raise SystemExit("spherical-robot campaign: --n is required (or --resume DIR)")
    args.model = args.model or "paper"
    scenarios = [s.strip() for s in (args.scenarios or "turning").split(",") if s.strip()]
    models = models_of_args(args)
    floor = args.floor or "rolling"
    return (Path(args.out), args.n, 0 if args.seed is None else args.seed, models, scenarios,
            _parameter_sets(args.set, models, floor), _limits(args.limits), floor, _draws(args.draw, models, floor), [])


def _axis(text, models, speeds):
    """--axis NAME=RANGE: a parameter of every model swept across the map in place of the speeds."""
    from ..campaign import maps as wobble_map
    from ..model.scenarios import parameter_defaults
    if text is None:
        return None
    name, _, values = text.partition("=")
    if not values:
        refuse("map", f"--axis {text}: expected NAME=START:STOP:COUNT (or a list, or one value)")
    unknown = [m for m in models if name not in parameter_defaults(m) or name == "servo"]
    if unknown:
        refuse("map", f"--axis {name}: expected a numeric parameter of the model (e.g. T_s_max, T_p_max, mu, m_P)")
    if len(speeds) != 1:
        refuse("map", f"--axis {name}: the axis runs across the map in place of --psi-dot, which then takes "
                      f"one value, not {len(speeds)}")
    try:
        return wobble_map.Axis(name, tuple(parse_range(values, f"--axis {name}")))
    except ValueError as e:
        refuse("map", str(e))


def cmd_campaign(args) -> int:
    import json
    import time
    from ..campaign import runs as campaign, report as campaign_report, cluster
    cluster.require()
    out, n, seed, models, scenarios, sets, limits, floor, draws, done = _definition(args)
    check_workers(args)
    campaign.runs(n, seed, models, scenarios, sets, limits, floor, draws)     # refuses bad input before the build
    out.mkdir(parents=True, exist_ok=True)
    (out / CAMPAIGN_FILE).write_text(json.dumps({"n": n, "seed": seed, "models": models, "scenarios": scenarios,
                                                 "sets": sets, "limits": limits, "floor": floor, "draws": draws}))
    fmus = fmus_for(args, out, every=True)
    t0 = time.perf_counter()
    with _cluster(args) as client:
        where = _where(args, client)
        rows = campaign.run(n, seed, models, scenarios, fmus, sets=sets, limits=limits, floor=floor, draws=draws,
                            client=client, checkpoint=out / "results.parquet", done=done)
    meta = {"n": n, "seed": seed, "models": models, "scenarios": scenarios, "sets": sets, "limits": limits,
            "floor": floor, "draws": draws, "where": where, "wall_s": time.perf_counter() - t0,
            "resumed": len(done)}
    result = campaign_report.write(rows, out, meta)
    for s in result["summary"]:
        print(f"{model_option(s['model'])} {s['scenario']}: {s['passed']}/{s['runs']} passed "
              f"({100 * s['pass_rate']:.1f} %), {s['over_the_bar']} over the bar, {s['inconclusive']} inconclusive, "
              f"{s['outside_domain']} outside the domain, {s['errors']} failed to run")
    if result["worst"]:
        w = result["worst"][0]
        print(f"worst: run {w['run']} ({model_option(w['model'])}, {w['scenario']}): {w['worst_signal']} at "
              f"{w['worst_ratio']:.2f} x its tolerance\n  {campaign.command(w)}")
    print(f"{len(rows)} runs in {meta['wall_s']:.1f} s; wrote {out / 'results.parquet'}, {out / 'report.md'}, "
          f"{out / 'report.html'} and {out / 'campaign.rrd'}")
    return 0


def cmd_map(args) -> int:
    import time
    from ..campaign import cluster, maps as wobble_map
    cluster.require()
    out = Path(args.out)
    models = models_of_args(args)
    try:
        betas = parse_range(args.beta, "--beta")
        speeds = parse_range(args.psi_dot, "--psi-dot")
        if speeds[0] <= 0:
            raise ValueError(f"--psi-dot {args.psi_dot!r}: {speeds[0]:g} rad/s; expected psi_dot_ref > 0 "
                             "(the manoeuvre rolls forward; its turn and wobble need a speed)")
    except ValueError as e:
        raise SystemExit(f"spherical-robot map: {e}")
    axis = _axis(args.axis, models, speeds)
    check_workers(args)
    from ..codegen import variables
    floor = args.floor or "rolling"
    sets = {m: parse_sets(args.set, variables.on_floor(m, floor)) for m in models}
    if args.limits is not None:
        from ..model import motors
        from ..model.scenarios import parameter_defaults
        spec = _limits(args.limits)
        # the motor set for each model's robot (scaled: to the robot --set describes); --set over it
        sets = {m: motors.for_robot(spec, parameter_defaults(m) | sets[m], m) | sets[m] for m in models}
    every = fmus_for(args, out, every=True)
    fmus = {m: every[variables.on_floor(m, floor).key] for m in models}    # each model's FMU on the floor
    t0 = time.perf_counter()
    with _cluster(args) as client:
        where = _where(args, client)
        rows = wobble_map.run(models, betas, speeds, sets, fmus, axis=axis, client=client)
    meta = {"beta": args.beta, "psi_dot": args.psi_dot, "where": where, "wall_s": time.perf_counter() - t0,
            "floor": floor,
            "axis": args.axis.split("=", 1)[1] if args.axis else None,
            "sets": " ".join([f"--set {s}" for s in args.set or []] + ([f"--limits {args.limits}"] if args.limits else []))}
    wobble_map.write(rows, out, models, betas, speeds, meta, axis=axis)
    failed = sum(r["error"] is not None for r in rows)
    print(f"{len(rows)} grid points ({failed} failed) in {meta['wall_s']:.1f} s; wrote {out / 'map.parquet'}, "
          f"{out / 'map.md'}, {out / 'map.html'}, heatmaps and {out / 'map.rrd'}")
    return 0


LIMITS_HELP = ("the motors: 'plausible' (1 N.m each, 20 rad/s, 2 rad/s), 'scaled' (the plausible set's torques "
               "scaled to each robot by m_P g R_p, docs/campaigns.md) or a JSON file of motor limits (default: "
               "the paper's ideal motors)")


def _cluster_options(p):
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


def add_parsers(sub) -> None:
    from ..model.scenarios import SCENARIOS
    p = sub.add_parser("campaign", help="the cross-check for N robots drawn from the documented ranges, on Dask: "
                                        "results.parquet, report.md/.html, campaign.rrd")
    p.add_argument("--n", type=int, help="robots to draw (required unless --resume)")
    p.add_argument("--seed", type=int, help="robot i is drawn from (seed, i) (default 0)")
    p.add_argument("--scenarios",
                   help=f"comma-separated scenarios, of {', '.join(sorted(SCENARIOS))} and random (each run a "
                        "manoeuvre drawn from its seed and robot index: random:SEED:ROBOT) (default turning)")
    p.add_argument("--set", action="extend", nargs="+", metavar="NAME=VALUE",
                   help="a parameter for every run, over the drawn robot and its motor set (e.g. mu=0.8: a run "
                        "whose rolling needs more friction is outside the domain)")
    p.add_argument("--limits", metavar="SET", help=LIMITS_HELP)
    add_floor_option(p)
    p.add_argument("--draw", action="extend", nargs="+", metavar="NAME=LOW:HIGH",
                   help="a parameter drawn for each robot, uniform in [LOW, HIGH], from the run's seed and robot "
                        "(apart from the robot's own draw), e.g. mu=0.3:1.0 with --floor coulomb")
    p.add_argument("--out", default="out/campaign",
                   help="the campaign's folder: results.parquet (rewritten as each run finishes), the reports")
    p.add_argument("--resume", metavar="DIR",
                   help="continue the interrupted campaign in DIR: its definition from DIR/campaign.json, the "
                        "runs finished in DIR/results.parquet kept, the others run")
    _cluster_options(p)
    p.set_defaults(func=cmd_campaign, model=None)       # --model: default paper, none with --resume

    p = sub.add_parser("map", help="wobble and precession over a grid of beta_ref and psi_dot_ref (the turning "
                                   "manoeuvre, FMU only), on Dask: map.parquet, heatmaps, map.md/.html, map.rrd")
    p.add_argument("--beta", required=True, metavar="DEG_RANGE",
                   help="beta_ref on the circle [deg]: START:STOP:COUNT (integer COUNT, ends included), "
                        "START:STOP:STEP (STEP with a decimal point, e.g. 0:20:2.5), a list 5,10,15 or a value")
    p.add_argument("--psi-dot", required=True, metavar="RANGE", help="psi_dot_ref [rad/s], as --beta")
    p.add_argument("--set", action="extend", nargs="+", metavar="NAME=VALUE", help="parameter or start value, every point")
    p.add_argument("--limits", metavar="SET", help=LIMITS_HELP)
    p.add_argument("--axis", metavar="NAME=RANGE",
                   help="a parameter swept across the map in place of psi_dot_ref (--psi-dot then one value), "
                        "e.g. T_s_max=0.1:1.0:10 with --limits plausible: where the motors lose the manoeuvre")
    add_floor_option(p)
    p.add_argument("--out", default="out/map")
    _cluster_options(p)
    p.set_defaults(func=cmd_map)
