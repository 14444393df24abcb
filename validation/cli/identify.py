"""`identify`: parameters and start values fitted to a measured record, the FMU simulating. Its
option parsing raises InvalidValue as the library does: main() names the option, exit status 2."""
from __future__ import annotations

import math
import sys
from pathlib import Path

from ..errors import InvalidValue
from .common import fmu_or_build, model_option, model_options


#: the exit status of a fit whose residuals stay above identify.NOISE_REACHED times the data's
#: noise (docs/identify.md); 2 is bad input, 0 a fit that explains the data
UNEXPLAINED = 1


def _pairs(items, option: str) -> dict:
    """NAME=VALUE items (repeated options, each maybe several) as {name: text}."""
    out = {}
    for item in [i for group in items or [] for i in (group if isinstance(group, list) else [group])]:
        if "=" not in item:
            raise InvalidValue(option.lstrip("-"), item, "NAME=VALUE")
        name, text = item.split("=", 1)
        out[name.strip()] = text.strip()
    return out


def _number(option: str, name: str, text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise InvalidValue(option.lstrip("-"), f"{name}={text}", "a number") from None


def _sets(items) -> dict:
    values = {}
    for name, text in _pairs(items, "--set").items():
        if name == "servo":
            if text.lower() not in ("true", "false", "1", "0"):
                raise InvalidValue("set", f"servo={text}", "true or false")
            values[name] = text.lower() in ("true", "1")
        else:
            values[name] = _number("--set", name, text)
    return values


def _names(text) -> list[str]:
    return [n.strip() for n in (text or "").split(",") if n.strip()]


def cmd_identify(args) -> int:
    from ..analysis import identify
    from ..codegen import variables
    from ..report.progress import ProgressBar
    model = variables.model(args.model).key
    sigma = {name: _number("--sigma", name, text) for name, text in _pairs(args.sigma, "--sigma").items()}
    # everything is checked before a minute of building
    setup = identify.prepare(model, args.data, _names(args.fit), signals=_names(args.signals), sigma=sigma,
                             sets=_sets(args.set))
    inert = identify.inert_inputs(setup)
    if inert:
        print(f"spherical-robot identify: warning: the record's {', '.join(inert)} column{'s' if len(inert) > 1 else ''} "
              "cannot act: the servo is off (servo = false, the FMU's default); --set servo=true runs the "
              "paper's inner loops on them", file=sys.stderr)
    out = Path(args.out)
    fmu = fmu_or_build(args, out, args.fmi_version, model)
    try:
        result = identify.run(setup, fmu, interface=args.interface, out=out, progress=ProgressBar("identify"))
    except identify.SimulationFailed as e:     # at an estimate the fit reached: the fit cannot go on
        print(f"\nspherical-robot identify: {e}", file=sys.stderr)
        return 1
    print(f"{model_option(model)}: {result.iterations} iterations, {result.simulations} runs, {result.wall_s:.1f} s")
    width = max(len(n) for n in result.names)
    for u, x, s in zip(result.unknowns, result.estimate, result.std):
        rel = f"{100 * identify.relative(s, x, u):.3g} %" if math.isfinite(s) else "-"
        why = result.reasons.get(u.name)
        print(f"  {u.name:<{width}} = {x:.6g} +- {s:.3g} {u.unit} ({rel}; initial {u.initial:g})"
              + (f"  NOT IDENTIFIABLE: {why}" if why else ""))
    for s, ratio in result.residual_over_noise().items():
        print(f"  residual RMS {s}: {result.residual_rms[s]:.4g} (SI)"
              + ("" if ratio is None else f", {ratio:.3g} x the data's noise"))
    print(f"wrote {out / 'fit.json'}, {out / 'report.md'}, {out / 'report.html'}, figures and {out / 'identify.rrd'}")
    if result.unexplained():
        print(f"spherical-robot identify: the residuals of {', '.join(result.unexplained())} stay above "
              f"{identify.NOISE_REACHED:g} times the data's noise: the fit has not explained the data (a local "
              "minimum, or a model that does not describe them); exit status 1", file=sys.stderr)
        return UNEXPLAINED
    return 0


def add_parsers(sub) -> None:
    p = sub.add_parser("identify", help="fit parameters and start values to a measured record (CSV), the FMU "
                                        "simulating: estimates, standard errors, correlations, identifiability")
    p.add_argument("--model", choices=model_options(), required=True)
    p.add_argument("--data", required=True, metavar="FILE.csv",
                   help="a `time` column [s], measured outputs and the applied inputs (T_s, T_p, psi_dot_ref, "
                        "beta_ref), SI units, the variable table's names")
    p.add_argument("--fit", required=True, metavar="NAME[,NAME...]",
                   help="parameters (any Float64 parameter but rtol) and start values to fit")
    p.add_argument("--signals", metavar="NAME[,NAME...]", help="the measured columns to fit (default: all)")
    p.add_argument("--sigma", action="append", nargs="+", metavar="NAME=VALUE",
                   help="a signal's noise (standard deviation, SI); default: estimated from the data and the residuals")
    p.add_argument("--set", action="extend", nargs="+", metavar="NAME=VALUE",
                   help="a parameter, start value or constant input (one the data have no column of); the fit "
                        "starts from it")
    p.add_argument("--interface", choices=("cs", "me"), default="cs",
                   help="cs: the FMU's own solver, a DoStep per sample (default); me: scipy's Radau on the "
                        "FMU's derivatives (FMI 3.0)")
    p.add_argument("--fmu", help="an FMU of the model (default: build them under OUT/fmus)")
    p.add_argument("--fmi-version", type=int, choices=(2, 3), default=3)
    p.add_argument("--out", required=True, metavar="DIR")
    p.set_defaults(func=cmd_identify)
