"""spherical-robot: build the FMUs, simulate the paper's manoeuvre, cross-check with MuJoCo."""
from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np


def _parse_sets(items):
    values = {}
    for item in items or []:
        if "=" not in item:
            raise SystemExit(f"--set {item!r}: expected NAME=VALUE")
        name, text = item.split("=", 1)
        from .scenarios import PARAMETER_NAMES, STATE_NAMES
        if name not in PARAMETER_NAMES + STATE_NAMES:
            raise SystemExit(f"--set {name}: unknown; expected one of {', '.join(PARAMETER_NAMES + STATE_NAMES)}")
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


def cmd_build(args) -> int:
    from . import fmu_build
    fmus = fmu_build.build(Path(args.out), quiet=not args.verbose)
    for v, p in fmus.items():
        print(f"FMI {v}.0: {p}")
    return 0


def write_csv(path: Path, run: dict, names) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time"] + list(names))
        for k in range(len(run["time"])):
            w.writerow([f"{run['time'][k]:.6f}"] + [f"{run[n][k]:.12g}" for n in names])


def cmd_simulate(args) -> int:
    from . import fmu_build, fmu_sim, plots, scenarios
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fmu = Path(args.fmu) if args.fmu else fmu_build.build(out / "fmus")[args.fmi_version]
    scenario = scenarios.SCENARIOS[args.scenario]
    params = _parse_sets(args.set)
    initial = {k: v for k, v in params.items() if k in scenarios.STATE_NAMES}
    params = {k: v for k, v in params.items() if k not in initial}
    if initial:
        scenario = scenarios.Scenario(scenario.name, scenario.description, scenario.t_end,
                                      scenario.parameters, {**scenario.initial, **initial},
                                      scenario.schedule)
    if args.interface == "cs":
        run = fmu_sim.simulate_cs(fmu, scenario, params, step=args.step)
    else:
        run = fmu_sim.simulate_me(fmu, scenario, params, output_interval=args.step)
    csv_path = out / f"{scenario.name}.csv"
    write_csv(csv_path, run, fmu_sim.OUTPUT_NAMES)
    png = out / f"{scenario.name}.png"
    plots.eight_panels({f"FMU ({args.interface.upper()}, FMI {args.fmi_version})": run}, png,
                       title=f"{scenario.name}: {scenario.description}")
    k = {t: int(round(t / (run["time"][1] - run["time"][0]))) for t in (5.0, 20.0, scenario.t_end)
         if t <= scenario.t_end}
    for t, i in k.items():
        print(f"t = {t:5.1f} s: phi = {np.degrees(run['phi'][i]):9.3f} deg, "
              f"theta = {np.degrees(run['theta'][i]):8.3f} deg, X = {run['X'][i]:7.3f} m, "
              f"Z = {run['Z'][i]:7.3f} m")
    print(f"wrote {csv_path} and {png}")
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="spherical-robot", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("build", help="build the FMI 2.0 and FMI 3.0 FMUs")
    p.add_argument("--out", default="out", help="writes OUT/fmi2/SphericalRobot.fmu and OUT/fmi3/...")
    p.add_argument("--verbose", action="store_true", help="show the compiler output")
    p.set_defaults(func=cmd_build)

    from .scenarios import SCENARIOS
    p = sub.add_parser("simulate", help="run a scenario through the FMU with FMPy: CSV and the paper's eight panels")
    p.add_argument("--scenario", choices=sorted(SCENARIOS), default="turning")
    p.add_argument("--out", default="out/simulate")
    p.add_argument("--fmu", help="an FMU to run (default: build one)")
    p.add_argument("--fmi-version", type=int, choices=(2, 3), default=3)
    p.add_argument("--interface", choices=("cs", "me"), default="cs")
    p.add_argument("--step", type=float, default=0.01, help="communication step / output interval [s]")
    p.add_argument("--set", action="append", metavar="NAME=VALUE", help="parameter or start value")
    p.set_defaults(func=cmd_simulate)

    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
