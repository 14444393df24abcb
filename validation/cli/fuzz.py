"""`spherical-robot fuzz` and `python -m spherical_robot.fuzz`: the options, and
the run in this process or, with --sanitize, in one under the sanitizer runtimes."""
from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

from .. import fuzz
from ..fmu import build
from .common import fmu_options
from ..codegen import variables
from ..fuzz.checks import FuzzFailure
from ..fuzz.report import format_failure, format_summary
from ..fuzz.runner import DEFAULT_CALL_TIMEOUT_S, DEFAULT_CALLS, default_fmus, run
from ..fuzz.sanitizers import fuzz_env, under_sanitizer


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--calls", type=int, default=DEFAULT_CALLS, help="number of FMI calls")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--model", choices=fmu_options(),
                   help="the model whose FMUs to fuzz (default: every model, the controller too, one run "
                        "each, same seed and calls)")
    p.add_argument("--sanitize", action="store_true",
                   help="fuzz the AddressSanitizer/UBSan build (re-runs itself with the runtimes preloaded)")
    p.add_argument("--fmu-dir", help="use DIR/fmi2 and DIR/fmi3, every model's FMUs (built there if one is "
                                     "missing; default: out/fuzz or out/fuzz-sanitize in the working directory)")
    p.add_argument("--versions", default="2,3", help="FMI versions to fuzz, e.g. 3 or 2,3")
    p.add_argument("--call-timeout", type=float, default=DEFAULT_CALL_TIMEOUT_S,
                   help="seconds one FMI call may take before it counts as a hang")
    p.add_argument("--trace-from", type=int, metavar="K", help="print every call from index K on (replay)")
    p.add_argument("--no-leak-check", action="store_true",
                   help="with --sanitize: leave LeakSanitizer off (its check at the end takes about 10 s)")
    p.add_argument("--keep-going", action="store_true",
                   help="go on after a finding and report the first of each kind at the end")
    p.add_argument("--quiet", action="store_true", help="no progress lines")


def command(args) -> int:
    versions = tuple(sorted({int(v) for v in str(args.versions).split(",")}))
    if not set(versions) <= {2, 3}:
        raise SystemExit(f"--versions {args.versions}: expected 2, 3 or 2,3")
    model = args.model
    if args.sanitize and not under_sanitizer():
        # the runtimes must be loaded before the interpreter starts: build, then run again under them
        fmus = default_fmus(True, args.fmu_dir)
        cmd = [sys.executable, "-m", "spherical_robot.fuzz", "--calls", str(args.calls), "--seed", str(args.seed),
               "--sanitize", "--fmu-dir", str(Path(fmus["paper"][2]).parents[1]), "--versions", args.versions,
               "--call-timeout", str(args.call_timeout)]
        if model is not None:
            cmd += ["--model", model]
        if args.trace_from is not None:
            cmd += ["--trace-from", str(args.trace_from)]
        cmd += ["--keep-going"] * args.keep_going + ["--quiet"] * args.quiet
        env = build.sanitizer_env() if args.no_leak_check else fuzz_env()
        rc = subprocess.call(cmd, env=env)
        return rc if rc >= 0 else 128 - rc
    fmus = default_fmus(args.sanitize, args.fmu_dir)
    keys = [variables.fmu(model).key] if model else list(variables.FMUS)
    # every model, one run each: a finding in one does not keep the others from being fuzzed
    return max(_fuzz_one(args, versions, variables.FMUS[key], fmus[key]) for key in keys)


def _fuzz_one(args, versions, model: variables.Model, fmus: dict) -> int:
    which = "sanitizer build" if under_sanitizer() else "build"
    print(f"fuzz: {model.identifier}, seed {args.seed}, {args.calls} calls, FMI "
          f"{' and '.join(map(str, versions))}, {which} in {Path(fmus[versions[0]]).parents[1]}", flush=True)
    try:
        stats = run(args.calls, args.seed, versions, fmus, call_timeout_s=args.call_timeout,
                    progress=None if args.quiet else True, trace_from=args.trace_from,
                    keep_going=args.keep_going)
    except FuzzFailure as e:
        print(format_failure(e.report), flush=True)
        print(format_summary(e.report, failures=1), flush=True)
        return 1
    for finding in stats["findings"]:
        print(format_failure(finding) + f"\nfuzz: this kind of finding occurred {finding['count']} times",
              flush=True)
    failures = sum(f["count"] for f in stats["findings"])
    print(format_summary(stats, failures), flush=True)
    if stats["findings"]:
        print(f"fuzz: {len(stats['findings'])} kinds of findings", flush=True)
    return 1 if failures else 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m spherical_robot.fuzz",
                                     description=fuzz.__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(parser)
    return command(parser.parse_args(argv))


def add_parsers(sub) -> None:
    p = sub.add_parser("fuzz", help="random FMI call sequences against both FMUs: fails on a crash, sanitizer "
                                    "report, leak, hang or non-finite output")
    add_arguments(p)
    p.set_defaults(func=command)
