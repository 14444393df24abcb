"""`compare-models`, `controller-design`, `heading-change`, `trim` and `linearize`: what the model says."""
from __future__ import annotations

from pathlib import Path


from .common import add_floor_option, fmu_or_build, fmus_for, model_of_args, model_option, model_options, parse_sets


def cmd_compare_models(args) -> int:
    from ..analysis import comparison
    from ..model.scenarios import SCENARIOS
    out = Path(args.out)
    from ..model import motors
    from ..codegen import variables
    from ..model.scenarios import state_names
    limits = motors.load(args.limits) if args.limits else None      # before a minute of building
    floor = args.floor or "rolling"
    params = {}
    for key in variables.MODELS:
        params.update(parse_sets(args.set, variables.on_floor(key, floor)))
    states = [k for k in params if k in state_names(variables.on_floor("paper", floor))]
    if states:
        raise SystemExit(f"spherical-robot compare-models: --set {states[0]}: a start value; compare-models "
                         "sets parameters only")
    every = fmus_for(args, out, every=True)
    fmus = {key: every[variables.on_floor(key, floor).key] for key in variables.MODELS}
    comparison.compare(fmus, SCENARIOS[args.scenario], out, params, limits=limits, floor=floor)
    print((out / "report.md").read_text())
    print(f"wrote {out / 'report.md'}, {out / 'comparison.json'}, figures and {out / 'comparison.rrd'}")
    return 0


def cmd_controller_design(args) -> int:
    from ..analysis import heading_design
    fmus = fmus_for(args, Path(args.out), every=True)
    print(heading_design.design(fmus["paper"]).report())
    return 0


def cmd_heading_change(args) -> int:
    from ..cosim import closed_loop
    from ..model.trajectory import steps
    from ..codegen import variables
    out = Path(args.out)
    args.step = closed_loop.STEP if args.step is None else args.step
    try:
        steps(0.0, closed_loop.T_END, args.step)      # before a minute of building
    except ValueError as e:
        raise SystemExit(f"spherical-robot heading-change: --step {args.step}: {e}") from None
    fmus = fmus_for(args, out, every=True)
    keys = [variables.model(args.model).key] if args.model else list(variables.MODELS)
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
    from ..model.scenarios import state_names
    values = parse_sets(args.set, model)
    starts = [k for k in values if k in state_names(model)]
    if starts:
        raise SystemExit(f"--set {starts[0]}: a start value; the operating point sets the states itself")
    return values


def _trim_options(args):
    """The trim options, checked before anything is built: (psi_dot_ref, beta_ref [rad], theta [rad])."""
    import math
    from ..analysis import trim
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
    from ..analysis import trim
    theta = None if args.theta is None else math.radians(args.theta)
    try:
        return trim.trim(fmu, args.psi_dot_ref, math.radians(args.beta_ref), theta=theta,
                         params=_parameters_only(args, model))
    except ValueError as e:      # NoSteadyTurn included
        raise SystemExit(f"spherical-robot {args.command}: {e}") from None


def _with_fmu(args, work):
    """work(fmu, model) on --fmu, or on the model's FMI 3.0 FMU built in a temporary folder."""
    import tempfile
    model = model_of_args(args)
    _trim_options(args)       # a bad option fails now, not after a minute of building
    if args.fmu:
        return work(Path(args.fmu), model)
    with tempfile.TemporaryDirectory(prefix="spherical-robot-") as tmp:
        return work(fmu_or_build(args, Path(tmp), 3, model), model)


def cmd_trim(args) -> int:
    import math

    def work(fmu, model):
        t = _operating_point(args, fmu, model)
        if args.compare:
            from ..analysis.trim import manoeuvre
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
    from ..analysis import linearize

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
    p.add_argument("--set", action="extend", nargs="+", metavar="NAME=VALUE", help="parameter (servo stays on)")
    p.add_argument("--out", required=True, metavar="FILE.json")
    if required:
        p.add_argument("--compare", action="store_true",
                       help="also run the paper's manoeuvre at these references (Co-Simulation) and print "
                            "its mean lean and turn rate on the circle next to the trim's")


def add_parsers(sub) -> None:
    from ..model.scenarios import SCENARIOS
    p = sub.add_parser("compare-models", help="the paper's model and the free yoke on one scenario: which of "
                                              "the paper's claims hold for each, figures, a Rerun recording")
    p.add_argument("--scenario", choices=sorted(SCENARIOS), default="turning")
    p.add_argument("--out", default="out/compare-models")
    p.add_argument("--fmu-dir", help="a folder holding fmi3/SphericalRobot.fmu and fmi3/SphericalRobotFreeYoke.fmu "
                                     "(default: build them under OUT/fmus)")
    p.add_argument("--limits", metavar="SET", help="judge the claims with a motor set: 'plausible' (the set "
                   "docs/model.md argues) or a JSON file of T_s_max, T_p_max, psi_dot_max, beta_dot_ref_max; "
                   "each robot is also run without it, for the peak torques and the smallest normal force")
    add_floor_option(p)
    p.add_argument("--set", action="extend", nargs="+", metavar="NAME=VALUE",
                   help="a parameter of both robots (e.g. mu=0.8 with --floor coulomb)")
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
