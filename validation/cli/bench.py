"""`bench`: the engines' speed and accuracy, the campaign's overhead."""
from __future__ import annotations

import sys
from pathlib import Path


from .common import model_options, refuse


def cmd_bench(args) -> int:
    from ..bench import engines as bench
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
        from ..codegen import variables
        config = dataclasses.replace(config, models=(variables.model(args.model).key,))
    if args.campaign_robots is not None:
        if args.campaign_robots < 1:
            raise SystemExit(f"--campaign-robots {args.campaign_robots}: expected a count >= 1")
        config = dataclasses.replace(config, campaign_robots=args.campaign_robots)
    if args.campaign_only:
        config = dataclasses.replace(config, engines=False)
    if args.fmu_dir:
        try:
            bench.built(args.fmu_dir)
        except (FileNotFoundError, ValueError) as e:
            refuse("bench", f"--fmu-dir {e}")
    result = bench.bench(config, fmu_dir=args.fmu_dir, progress=lambda text: print(text, file=sys.stderr))
    print(bench.format_table(result))
    if args.json:
        bench.write_json(result, Path(args.json))
        print(f"figures: {args.json}")
    return 0


def add_parsers(sub) -> None:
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
    p.add_argument("--fmu-dir", metavar="DIR",
                   help="benchmark the FMUs and C drivers `spherical-robot build --out DIR` wrote there "
                        "(default: a Release build of its own, about 20 s)")
    p.add_argument("--campaign-only", action="store_true",
                   help="only the campaign part: serial loop against a local Dask cluster")
    p.set_defaults(func=cmd_bench)
