"""What every command shares: the --model values, --set parsing, the FMUs a command runs
(given or built), and the exception that says which option was wrong."""
from __future__ import annotations

import sys
from pathlib import Path


def model_option(key: str) -> str:
    """The --model value that names a model (paper, free-yoke)."""
    from ..codegen.variables import name_of
    return name_of(key)


def model_options() -> list[str]:
    from ..codegen import variables
    return [model_option(key) for key in variables.MODELS]


def fmu_options() -> list[str]:
    """Every FMU's --model value, the controller's too (for what applies to any FMU)."""
    from ..codegen import variables
    return [model_option(key) for key in variables.FMUS]


def scenario_option(text: str) -> str:
    """--scenario's type: a scenario's name or random:SEED:INDEX, checked (argparse says why)."""
    import argparse
    from ..errors import InvalidValue
    from ..model import scenarios
    try:
        scenarios.named(text)
    except InvalidValue as e:
        raise argparse.ArgumentTypeError(f"{text!r}: expected {e.expected}") from None
    return text


def scenario_epilog() -> str:
    """The scenarios, one a line, for the --help of the commands that run one."""
    from ..model import scenarios
    lines = [f"  {s.name:<18} {s.description} ({s.t_end:g} s)" for s in scenarios.SCENARIOS.values()]
    lines.append(f"  {'random:SEED:INDEX':<18} {scenarios.RANDOM_DESCRIPTION} ({scenarios.RANDOM_T_END:g} s)")
    return "scenarios:\n" + "\n".join(lines)


SCENARIO_HELP = ("the manoeuvre: turning (the paper's), straight, free, rocking (docs/model.md#scenarios) or "
                 "random:SEED:INDEX, a drawn one (docs/campaigns.md#drawn-manoeuvres)")


FLOOR_HELP = ("the floor: rolling (the paper's: it never lets go nor slides) or coulomb (sliding with the friction "
              "coefficient mu, lift-off, flight and plastic landings: the FMUs SphericalRobotCoulomb, "
              "SphericalRobotFreeYokeCoulomb, docs/model.md#the-coulomb-floor-lifting-off-flying-landing-and-sliding); "
              "default rolling, or the floor of --fmu")


def add_floor_option(p) -> None:
    from ..codegen import variables
    p.add_argument("--floor", choices=variables.FLOORS, help=FLOOR_HELP)


def table_of_args(args):
    """The FMU's variable table the command runs: --model (or --fmu's) on --floor (or --fmu's);
    they must agree with --fmu."""
    from ..codegen import variables
    from ..engines import fmu as fmu_engine
    model = model_of_args(args)
    floor = getattr(args, "floor", None)
    if getattr(args, "fmu", None):
        held = fmu_engine.table_of(args.fmu)
        if floor not in (None, held.floor):
            raise SystemExit(f"--floor {floor}: the FMU {args.fmu} is on the {held.floor} floor ({held.identifier})")
        return held
    return variables.on_floor(model, floor or "rolling")


def parse_sets(items, model="paper"):
    """--set NAME=VALUE items: parameters and start values of the model (a robot's key or an
    FMU's table)."""
    from ..model.scenarios import parameter_defaults, state_names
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


def scenario_and_parameters(name, sets, model: str = "paper"):
    """The named scenario with --set start values applied, and the --set parameters."""
    from ..model import scenarios
    return scenarios.with_start_values(scenarios.named(name), parse_sets(sets, model), model)


def fmu_or_build(args, out: Path, version: int = 3, model="paper") -> Path:
    """--fmu if given, else every model's FMUs built under OUT/fmus and the path of this
    model's (a robot's key, or an FMU's table: a floor's), of this version."""
    from ..fmu import build
    from ..codegen import variables
    key = model.key if isinstance(model, variables.Model) else variables.model(model).key
    return Path(args.fmu) if args.fmu else build.build(out / "fmus")[key][version]


def model_of_args(args) -> str:
    """The model key of --model, or of the --fmu given (default the paper's); they must agree."""
    from ..codegen import variables
    from ..engines import fmu as fmu_engine
    chosen = variables.model(args.model).key if args.model else None
    if args.fmu:
        held = fmu_engine.model_of(args.fmu)
        if chosen not in (None, held):
            raise SystemExit(f"--model {args.model}: the FMU {args.fmu} holds the model {model_option(held)}")
        return held
    return chosen or "paper"


def models_of_args(args) -> list[str]:
    """--model paper|free-yoke|all: the interface keys."""
    from ..codegen import variables
    return list(variables.MODELS) if args.model == "all" else [variables.model(args.model).key]


def refuse(command: str, why: str):
    """Ends the command with exit status 2 (its input is unusable or missing; 1 is a failed
    check), saying why on stderr after the command's name."""
    print(f"spherical-robot {command}: {why}", file=sys.stderr)
    raise SystemExit(2)


def fmus_for(args, out: Path, every: bool = False) -> dict:
    """{model: FMI 3.0 FMU} (the robots, or every FMU, the controller too): those in --fmu-dir,
    else built once under OUT/fmus."""
    from ..fmu import build
    from ..codegen import variables
    if args.fmu_dir:
        try:
            return build.fmus_in(args.fmu_dir, variables.FMUS if every else None)
        except FileNotFoundError as e:
            refuse(args.command, f"--fmu-dir {e} (write them with `spherical-robot build --out DIR`)")
    return {key: paths[3] for key, paths in build.build(out / "fmus").items()}


def check_workers(args) -> None:
    if args.workers is not None and args.workers < 1:
        raise SystemExit(f"--workers {args.workers}: expected a count >= 1")
