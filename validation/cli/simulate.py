"""`simulate`: one scenario through one FMU in FMPy."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .common import (SCENARIO_HELP, fmu_or_build, model_of_args, model_options, scenario_and_parameters,
                     scenario_epilog, scenario_option)


def cmd_simulate(args) -> int:
    from ..report.figures import eight_panels
    from ..engines import fmu as fmu_engine
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    model = model_of_args(args)
    scenario, params = scenario_and_parameters(args.scenario, args.set, model)
    fmu = fmu_or_build(args, out, args.fmi_version, model)
    if args.interface == "cs":
        run = fmu_engine.simulate_cs(fmu, scenario, params, step=args.step)
    else:
        run = fmu_engine.simulate_me(fmu, scenario, params, output_interval=args.step)
    stem = scenario.name.replace(":", "-")        # random:1:3 -> random-1-3.csv: no colon in a file name
    csv_path = out / f"{stem}.csv"
    run.write_csv(csv_path)     # every output of the model: its states (alpha too), energy, ...
    png = out / f"{stem}.png"
    from ..codegen import variables
    eight_panels({f"{variables.model(model).identifier} ({args.interface.upper()}, FMI "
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


def add_parsers(sub) -> None:
    p = sub.add_parser("simulate", help="run a scenario through the FMU with FMPy: CSV and the paper's eight panels",
                       epilog=scenario_epilog())
    p.add_argument("--scenario", type=scenario_option, default="turning", help=SCENARIO_HELP + " (default turning)")
    p.add_argument("--out", default="out/simulate")
    p.add_argument("--model", choices=model_options(),
                   help="the model to run (default: paper, or the model of --fmu)")
    p.add_argument("--fmu", help="an FMU to run (default: build one)")
    p.add_argument("--fmi-version", type=int, choices=(2, 3), default=3)
    p.add_argument("--interface", choices=("cs", "me"), default="cs")
    p.add_argument("--step", type=float, default=0.01, help="communication step / output interval [s]")
    p.add_argument("--set", action="extend", nargs="+", metavar="NAME=VALUE", help="parameter or start value")
    p.set_defaults(func=cmd_simulate)
