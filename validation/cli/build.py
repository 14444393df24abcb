"""`build` (the FMUs and the SSP package) and `system` (an SSP package through the project's master)."""
from __future__ import annotations

from pathlib import Path




def cmd_build(args) -> int:
    from ..fmu import build
    try:
        fmus = build.build(Path(args.out), quiet=not args.verbose, platforms=args.platforms)
    except (build.MissingToolchain, build.BuildFailed, build.glibc_baseline.GlibcBaselineError, ValueError) as e:
        raise SystemExit(f"spherical-robot build: {e}")
    for paths in fmus.values():
        for v, p in paths.items():
            print(f"FMI {v}.0: {p}")
    from ..cosim import system
    print(f"SSP: {system.write_ssp(fmus, Path(args.out))}")
    return 0


def cmd_system(args) -> int:
    from ..cosim import master, system
    from ..fmu.fmi import FMICallError
    try:
        m = system.run(args.ssp, args.out, phi_ref_deg=args.phi_ref, step=args.step, stop_time=args.stop)
    except (ValueError, master.MasterError, FileNotFoundError, FMICallError) as e:
        raise SystemExit(f"spherical-robot system: {e}")
    print(f"{system.NAME}: heading {m['phi_end_deg']:.3f} deg for phi_ref {m['phi_ref_deg']:.3f} deg "
          f"(error {m['heading_error_end_deg']:.4f} deg); wobble amplitude over "
          "{:g}-{:g} s ".format(*m["window_s"]) + f"{m['wobble_amplitude_last_window_deg']:.4f} deg")
    print(f"wrote {Path(args.out) / 'report.md'}, system.csv, system.png, system.rrd")
    return 0


def add_parsers(sub) -> None:
    from ..cosim.system import NAME as SYSTEM, PHI_REF_DEG, SAMPLE_STEP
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
