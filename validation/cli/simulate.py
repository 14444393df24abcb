"""`simulate`: one scenario through one FMU in FMPy."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .common import (SCENARIO_HELP, add_floor_option, fmu_or_build, model_options, scenario_and_parameters,
                     scenario_epilog, scenario_option, table_of_args)


def cmd_simulate(args) -> int:
    from ..report.figures import eight_panels
    from ..engines import fmu as fmu_engine
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    table = table_of_args(args)
    scenario, params = scenario_and_parameters(args.scenario, args.set, table)
    fmu = fmu_or_build(args, out, args.fmi_version, table)
    if args.interface == "cs":
        run = fmu_engine.simulate_cs(fmu, scenario, params, step=args.step)
    else:
        run = fmu_engine.simulate_me(fmu, scenario, params, output_interval=args.step)
    stem = scenario.name.replace(":", "-")        # random:1:3 -> random-1-3.csv: no colon in a file name
    csv_path = out / f"{stem}.csv"
    run.write_csv(csv_path)     # every output of the model: its states (alpha too), energy, ...
    png = out / f"{stem}.png"
    eight_panels({f"{table.identifier} ({args.interface.upper()}, FMI "
                          f"{args.fmi_version})": run}, png, title=f"{scenario.name}: {scenario.description}")
    k = {t: int(round(t / (run["time"][1] - run["time"][0]))) for t in (5.0, 20.0, scenario.t_end)
         if t <= scenario.t_end}
    for t, i in k.items():
        alpha = f"alpha = {np.degrees(run['alpha'][i]):8.3f} deg, " if "alpha" in run.signals else ""
        print(f"t = {t:5.1f} s: phi = {np.degrees(run['phi'][i]):9.3f} deg, "
              f"theta = {np.degrees(run['theta'][i]):8.3f} deg, {alpha}X = {run['X'][i]:7.3f} m, "
              f"Z = {run['Z'][i]:7.3f} m")
    if table.floor == "coulomb":
        modes = run["contact_mode"]
        switches = int(np.count_nonzero(np.diff(modes)))
        print(f"on the Coulomb floor (mu = {scenario.with_parameters(params, model=table)['mu']:g}): "
              f"{switches} changes of contact_mode between samples, friction_work = {run['friction_work'][-1]:.6g} J, "
              f"impact_loss = {run['impact_loss'][-1]:.6g} J")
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
    add_floor_option(p)
    p.add_argument("--fmi-version", type=int, choices=(2, 3), default=3)
    p.add_argument("--interface", choices=("cs", "me"), default="cs")
    p.add_argument("--step", type=float, default=0.01, help="communication step / output interval [s]")
    p.add_argument("--set", action="extend", nargs="+", metavar="NAME=VALUE", help="parameter or start value")
    p.set_defaults(func=cmd_simulate)
