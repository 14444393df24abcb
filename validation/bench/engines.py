"""Benchmark: the paper's turning manoeuvre (servo on) in every engine, for
each model (the paper's SphericalRobot and SphericalRobotFreeYoke), in one
process and one sitting, so that ratios between engines are fair on a shared,
noisy machine. Every speed figure comes with its accuracy against a tight
reference of the same model (a work-precision table).

Engines (the names are the JSON keys, under models/<model key>/engines; each a row of
Bench.rows: an engine of engines.ENGINES with its options, run through the one contract):
  fmu_native       C master (fmu_src/drivers/sr_drive.c) calling fmi3DoStep, 10 ms steps
  fmu_native_1ms   the same at 1 ms steps
  fmu_cs_fmpy      FMI 3.0 Co-Simulation through FMPy, our Python master loop, 10 ms
  fmu_cs_fmpy_1ms  the same at 1 ms
  fmu_me_fmpy      FMI 3.0 Model Exchange through FMPy's CVODE
  mujoco           the model's MJCF at the contact settings of its own cross-check
  scipy_radau      solve_ivp(Radau) on the Python form of the generated equations

and, under models/<model key>/mujoco_runner, the MuJoCo runner's time per step against
mj_step alone on the same model (the ratio);

and the campaign (campaign_bench): the cross-check of drawn robots serial and on a local
Dask cluster, its parallel efficiency and overhead.
"""
from __future__ import annotations

import dataclasses
import json
import os
import platform
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from ..fmu import build
from . import campaign as campaign_bench
from . import identify as identify_bench
from ..model import scenarios
from ..codegen import variables
from ..crosscheck import contact_study, metrics
from ..engines import ENGINES, mujoco, native
from ..engines.contract import Target
from ..model.trajectory import Trajectory

SAMPLE_DT = 0.01           # accuracy is compared on this grid
REFERENCE_RTOL = 1e-11     # the model's FMU, native, at this rtol is its reference...
CHECK_RTOL = 1e-10         # ...checked against scipy Radau at this one
RECORD = ("phi", "theta")
FLOOR_MU = 0.8             # the Coulomb floor's friction in its row (issue 29's speed target)


@dataclasses.dataclass(frozen=True)
class Config:
    t_end: float = 30.0
    repeats: int = 5             # fast engines (native, FMPy CS)
    slow_repeats: int = 3        # engines that take seconds
    rtol: float | None = None    # FMU and solver rtol; None = the FMU's default
    durations: tuple = (7.5, 15.0, 30.0, 60.0)
    instances: tuple = (1, 4, 16, 64)
    precision_rtols: tuple = (1e-4, 1e-6, 1e-8, 1e-10)
    rhs_calls: int = 2_000_000
    check_reference: bool = True
    models: tuple = tuple(variables.MODELS)     # model keys, each in every table
    campaign_robots: int = 20    # the campaign part: robots, each in every model, one scenario (at 6
                                 # the last runs finishing alone dominate the overhead: docs/campaigns.md)
    campaign_scenario: str = "turning"
    campaign_workers: int | None = None          # None: one per core
    engines: bool = True         # False: the campaign part only


QUICK = Config(t_end=6.0, repeats=1, slow_repeats=1, durations=(3.0, 6.0), instances=(1, 2),
               precision_rtols=(1e-4, 1e-6), rhs_calls=100_000, check_reference=False,
               campaign_robots=2, campaign_scenario="straight")


def _median_wall(fn, repeats: int):
    """(median wall time, walls, last result) of `repeats` calls of fn()."""
    walls, result = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = fn()
        walls.append(time.perf_counter() - t0)
    return statistics.median(walls), walls, result


def _angle_error(a, b) -> float:
    return float(np.max(np.abs(metrics.angle_difference(np.asarray(a), np.asarray(b)))))


def _errors(run: Trajectory, ref: Trajectory) -> dict:
    """The heading and wobble errors of a run on the reference's grid (a run at
    a finer step is compared at the reference's samples)."""
    g = run.every(SAMPLE_DT, RECORD)
    if not g.on_grid_of(ref):
        raise RuntimeError("a run did not report on the 10 ms comparison grid")
    return {"max_error_phi_rad": _angle_error(g["phi"], ref["phi"]),
            "max_error_theta_rad": _angle_error(g["theta"], ref["theta"])}


@dataclasses.dataclass(frozen=True)
class Row:
    """One row of the engines table: an engine of the registry with its options."""
    name: str                 # the JSON key
    engine: str               # engines.ENGINES' key
    options: dict             # its options (engines.contract)
    slow: bool = False        # repeated config.slow_repeats times, else config.repeats
    settings: dict = dataclasses.field(default_factory=dict)      # reported beside the figures


class Bench:
    """One model's benchmark: its FMU and drivers in a CMake build folder."""

    def __init__(self, build_dir: Path, fmu3: Path, config: Config, progress=print, *,
                 model: str = "paper", tmp: Path):
        self.build_dir, self.fmu3, self.c = Path(build_dir), Path(fmu3), config
        self.model = variables.model(model).key
        self.target = Target(self.model, fmu=self.fmu3, build_dir=self.build_dir)
        self.say = lambda text: progress(f"{self.model}: {text}")
        self.scenario = dataclasses.replace(scenarios.TURNING, t_end=config.t_end)
        default_rtol = scenarios.parameter_defaults(self.model)["rtol"]
        self.rtol = config.rtol if config.rtol is not None else default_rtol
        self.params = {"rtol": self.rtol}
        self.tmp = Path(tmp) / variables.model(model).identifier

    def run_engine(self, engine: str, params: dict | None = None, scenario=None, **options) -> Trajectory:
        """One run of an engine of the registry on this model's Target, on the comparison grid."""
        return ENGINES[engine](self.target, scenario or self.scenario, params, sample_dt=SAMPLE_DT, **options)

    # -- engines ---------------------------------------------------------
    def rows(self) -> list[Row]:
        """The engines table: each engine of the registry at the settings compared."""
        unzip = self.tmp / "fmu3"
        if not unzip.exists():
            from fmpy import extract
            extract(str(self.fmu3), str(unzip))
        fmu_cs = dict(outputs=list(RECORD), unzip_dir=str(unzip))
        contact = mujoco.CROSSCHECK_CONTACT[self.model]
        return [
            Row("fmu_native", "native", dict(step=0.01, outputs=RECORD), settings={"step_s": 0.01, "rtol": self.rtol}),
            Row("fmu_native_1ms", "native", dict(step=0.001, outputs=RECORD),
                settings={"step_s": 0.001, "rtol": self.rtol}),
            Row("fmu_cs_fmpy", "fmu_cs", dict(step=0.01, **fmu_cs), settings={"step_s": 0.01, "rtol": self.rtol}),
            Row("fmu_cs_fmpy_1ms", "fmu_cs", dict(step=0.001, **fmu_cs), settings={"step_s": 0.001, "rtol": self.rtol}),
            Row("fmu_me_fmpy", "fmu_me", dict(rtol=self.rtol, outputs=list(RECORD)), slow=True,
                settings={"solver": "CVODE (FMPy)", "rtol": self.rtol}),
            # each model's MJCF at the contact of its own cross-check
            Row("mujoco", "mujoco", dict(contact=contact), slow=True,
                settings={"settings": contact_study.crosscheck_case(self.model)}),
            # the FMU's tolerances: atol = rtol on every state
            Row("scipy_radau", "reference", dict(rtol=self.rtol, atol=self.rtol), slow=True,
                settings={"rtol": self.rtol, "atol": self.rtol}),
        ]

    def measure(self, row: Row) -> dict:
        """The row's wall time (median of its repeats; native: of sr_drive's own repeats,
        which time the run without the process start) and its last run."""
        repeats = self.c.slow_repeats if row.slow else self.c.repeats
        params = self.params if row.engine != "mujoco" else None      # rtol is the FMU's solver's
        if row.engine == "native":
            run = self.run_engine("native", params, repeats=repeats, **row.options)
            e = {"wall_s": statistics.median(run.info["wall_s"]), "walls_s": run.info["wall_s"],
                 "solver": run.info["solver"]}
        else:
            wall, walls, run = _median_wall(lambda: self.run_engine(row.engine, params, **row.options), repeats)
            e = {"wall_s": wall, "walls_s": walls}
            if row.engine == "reference":
                e["rhs_evaluations"] = int(run.info["rhs_evaluations"])
        return {**e, **row.settings, "_run": run}

    def reference(self) -> tuple[Trajectory, dict]:
        self.say(f"reference: FMU native at rtol {REFERENCE_RTOL:g}")
        ref = self.run_engine("native", {"rtol": REFERENCE_RTOL}, outputs=RECORD)
        info = {"engine": "fmu_native", "rtol": REFERENCE_RTOL, "wall_s": ref.info["wall_s"][0]}
        if self.c.check_reference:
            self.say(f"reference check: scipy Radau at rtol {CHECK_RTOL:g}")
            rad = self.run_engine("reference", rtol=CHECK_RTOL, atol=CHECK_RTOL * 1e-2)
            info["scipy_radau_rtol"] = CHECK_RTOL
            info["agreement_phi_rad"] = _angle_error(rad["phi"], ref["phi"])
            info["agreement_theta_rad"] = _angle_error(rad["theta"], ref["theta"])
        return ref, info

    def mujoco_runner(self) -> dict:
        """The MuJoCo runner's time per step against mj_step alone on the same model and
        scenario (stepping.time_mj_step: without and with the runner's sensors and
        callback), interleaved run by run.  Each time is the best of the repeats: on a
        shared machine the least disturbed run is the one that measures the code (the
        medians of single 30 s runs moved the ratio between 0.9 and 1.7 at load 7)."""
        contact = mujoco.CROSSCHECK_CONTACT[self.model]
        rows = []
        for _ in range(self.c.slow_repeats):
            run = self.run_engine("mujoco", contact=contact)
            plain, steps = mujoco.stepping.time_mj_step(self.scenario, model=self.model, contact=contact)
            with_runner, _ = mujoco.stepping.time_mj_step(self.scenario, model=self.model, contact=contact,
                                                         runner=True)
            rows.append((run.info["wall_time_s"] / run.info["steps"], plain, with_runner))
        runner, plain, with_runner = (min(column) for column in zip(*rows))
        return {"steps": steps, "timestep_s": contact.timestep, "runner_us_per_step": 1e6 * runner,
                "mj_step_us_per_step": 1e6 * plain, "mj_step_runner_model_us_per_step": 1e6 * with_runner,
                "ratio": runner / plain, "repeats_us_per_step": [[1e6 * t for t in row] for row in rows]}

    # -- work-precision ----------------------------------------------------
    def work_precision(self, ref: dict) -> list[dict]:
        """Wall time against accuracy over rtol: speed ratios at equal rtol
        hide that the engines reach different accuracies with it."""
        rows = []
        for rtol in self.c.precision_rtols:
            run = self.run_engine("native", {"rtol": rtol}, outputs=RECORD, repeats=self.c.repeats)
            rows.append({"engine": "fmu_native", "rtol": rtol, "wall_s": statistics.median(run.info["wall_s"]),
                         **_errors(run, ref)})
            wall, _, run = _median_wall(lambda: self.run_engine("reference", rtol=rtol, atol=rtol), 1)
            rows.append({"engine": "scipy_radau", "rtol": rtol, "wall_s": wall, **_errors(run, ref)})
        return rows

    # -- growth ----------------------------------------------------------
    def duration_scaling(self) -> list[dict]:
        rows = []
        for t_end in self.c.durations:
            # native.simulate itself: without outputs sr_drive keeps no rows (the contract records)
            r, _ = native.simulate(self.build_dir, dataclasses.replace(self.scenario, t_end=t_end), self.params,
                                   step=SAMPLE_DT, repeats=self.c.repeats, model=self.model)
            wall = statistics.median(r["wall_s"])
            rows.append({"t_end_s": t_end, "wall_s": wall, "wall_per_simulated_s": wall / t_end,
                         "solver_steps": r["solver"]["steps"]})
        return rows

    def instance_scaling(self) -> list[dict]:
        rows = []
        t_end = min(self.c.t_end, 10.0)
        for n in self.c.instances:
            threads = min(n, os.cpu_count() or 1)
            args = native.scenario_args(dataclasses.replace(self.scenario, t_end=t_end), self.params,
                                        step=SAMPLE_DT, model=self.model) + ["--instances", str(n),
                                                                             "--threads", str(threads)]
            r = native.run(self.build_dir, "threads", args, model=self.model)
            rows.append({"instances": n, "t_end_s": t_end, "wall_s_one_thread": r["wall_s_one_thread"],
                         "wall_s_per_instance": r["wall_s_one_thread"] / n, "threads": threads,
                         "wall_s_threads": r["wall_s_threads"], "identical": r["identical"]})
        return rows

    # -- all -------------------------------------------------------------
    def coulomb_floor(self) -> dict:
        """The model on the Coulomb floor: its Coulomb FMU under sr_drive (10 ms) on the
        manoeuvre with the ideal servo at mu FLOOR_MU (it slides at each kick; the paper's
        robot hops at 20 s), against itself at REFERENCE_RTOL."""
        key = variables.on_floor(self.model, "coulomb").key
        params = {"rtol": self.rtol, "mu": FLOOR_MU}
        result, run = native.simulate(self.build_dir, self.scenario, params, step=0.01, outputs=RECORD,
                                      repeats=self.c.repeats, model=key)
        _, ref = native.simulate(self.build_dir, self.scenario, {**params, "rtol": REFERENCE_RTOL}, step=0.01,
                                 outputs=RECORD, model=key)
        wall = statistics.median(result["wall_s"])
        return {"identifier": variables.fmu(key).identifier, "mu": FLOOR_MU, "step_s": 0.01, "rtol": self.rtol,
                "wall_s": wall, "walls_s": result["wall_s"], "realtime_factor": self.c.t_end / wall,
                "solver": result["solver"], "reference_rtol": REFERENCE_RTOL, **_errors(run, ref)}

    def run(self) -> dict:
        """This model's part of the figures: reference, engines, rhs cost,
        work-precision, growth, the Coulomb floor."""
        ref, ref_info = self.reference()
        # the MuJoCo runner compiles its C control callback at its first run in a process:
        # here, not inside a timing
        mujoco.control.callback()
        engines = {}
        for row in self.rows():
            self.say(f"{row.name} ...")
            e = self.measure(row)
            run = e.pop("_run")
            e.update(_errors(run, ref))
            e["realtime_factor"] = self.c.t_end / e["wall_s"]
            engines[row.name] = e
        self.say("MuJoCo runner against mj_step alone ...")
        runner = self.mujoco_runner()
        self.say("right-hand-side cost ...")
        rhs = native.rhs_cost(self.build_dir, self.c.rhs_calls, model=self.model)
        rhs.pop("stderr", None)
        self.say("work-precision ...")
        precision = self.work_precision(ref)
        self.say("growth with duration and instances ...")
        return {"identifier": variables.model(self.model).identifier, "rtol": self.rtol,
                "reference": ref_info, "engines": engines, "mujoco_runner": runner, "rhs_cost": rhs, "work_precision": precision,
                "duration_scaling": self.duration_scaling(), "instance_scaling": self.instance_scaling(),
                "coulomb_floor": self.coulomb_floor()}


def machine() -> dict:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import fmpy
    import mujoco
    import scipy
    return {"cpu": cpu, "cores": os.cpu_count(), "system": f"{platform.system()} {platform.release()}",
            "python": platform.python_version(), "fmpy": fmpy.__version__, "mujoco": mujoco.__version__,
            "scipy": scipy.__version__}


def targets(r: dict) -> list[dict]:
    """The issues' targets, as figures measured in this run, for the models run:
    native >= 1000x real time for each (with its heading error against the
    converged run beside it), the MuJoCo runner within 1.5x of mj_step alone for
    each, and the paper's model's comparisons of the engines."""
    rows = []
    for key, m in r["models"].items():
        e = m["engines"]
        nat = e["fmu_native"]
        rows.append((f"{key}: fmu_native realtime factor", nat["realtime_factor"], ">=", 1000.0,
                     f"max heading error against the converged run at rtol {m['reference']['rtol']:g}: "
                     f"{nat['max_error_phi_rad']:.2e} rad"))
        fl = m["coulomb_floor"]
        rows.append((f"{key}: fmu_native on the Coulomb floor (mu {fl['mu']:g}) realtime factor", fl["realtime_factor"],
                     ">=", 1000.0, f"max heading error against its run at rtol {fl['reference_rtol']:g}: "
                                   f"{fl['max_error_phi_rad']:.2e} rad"))
        mr = m["mujoco_runner"]
        rows.append((f"{key}: MuJoCo runner time per step / mj_step alone", mr["ratio"], "<=", 1.5,
                     f"{mr['runner_us_per_step']:.1f} us against {mr['mj_step_us_per_step']:.1f} us per step"))
        if key != variables.PAPER.key:
            continue
        cs = e["fmu_cs_fmpy"]
        rows += [
            (f"{key}: fmu_native max heading error [rad]", nat["max_error_phi_rad"], "<", 1e-6, None),
            (f"{key}: fmu_cs_fmpy (10 ms) speed-up over mujoco", e["mujoco"]["wall_s"] / cs["wall_s"], ">=", 10.0, None),
            (f"{key}: fmu_cs_fmpy (10 ms) speed-up over scipy_radau", e["scipy_radau"]["wall_s"] / cs["wall_s"],
             ">=", 20.0, None),
            (f"{key}: mujoco heading error / fmu_cs_fmpy heading error",
             e["mujoco"]["max_error_phi_rad"] / max(cs["max_error_phi_rad"], 1e-300), ">", 1.0, None),
            (f"{key}: scipy_radau heading error / fmu_cs_fmpy heading error",
             e["scipy_radau"]["max_error_phi_rad"] / max(cs["max_error_phi_rad"], 1e-300), ">", 1.0, None),
            (f"{key}: one rhs evaluation / generated expressions alone", m["rhs_cost"]["rhs_over_expressions"],
             "<=", 2.0, None),
        ]
    if "campaign" in r:
        rows += campaign_bench.targets(r["campaign"])
    test = {">=": lambda a, b: a >= b, ">": lambda a, b: a > b, "<": lambda a, b: a < b,
            "<=": lambda a, b: a <= b}
    return [{"target": f"{name} {sense} {bar:g}", "measured": value, "met": bool(test[sense](value, bar)),
             **({"note": note} if note else {})}
            for name, value, sense, bar, note in rows]


def format_table(r: dict) -> str:
    if not r["models"]:
        return format_campaign(r)
    m = r["machine"]
    models = r["models"]
    lines = [f"Turning manoeuvre, {r['t_end_s']:g} s simulated, rtol {r['rtol']:g}; "
             f"{m['cpu']}, {m['cores']} cores, {m['system']}", ""]
    width = max(len(k) for k in models)
    lines.append(f"{'model':<{width}} {'engine':<17} {'wall [s]':>9} {'x realtime':>11} {'max |d phi| [rad]':>18} "
                 f"{'max |d theta| [rad]':>20}  settings")
    for key, mr in models.items():
        for name, e in mr["engines"].items():
            settings = (f"step {e['step_s']:g} s, rtol {e['rtol']:g}" if "step_s" in e else
                        e.get("settings") or f"rtol {e.get('rtol', float('nan')):g}")
            lines.append(f"{key:<{width}} {name:<17} {e['wall_s']:>9.4f} {e['realtime_factor']:>11.1f} "
                         f"{e['max_error_phi_rad']:>18.2e} {e['max_error_theta_rad']:>20.2e}  {settings}")
    lines += ["", "reference: each model's own FMU, native, at rtol "
              + ", ".join(sorted({f"{mr['reference']['rtol']:g}" for mr in models.values()}))]
    for key, mr in models.items():
        ref = mr["reference"]
        if "agreement_phi_rad" in ref:
            lines.append(f"  {key}: scipy Radau at rtol {ref['scipy_radau_rtol']:g} agrees to "
                         f"{ref['agreement_phi_rad']:.1e} rad (phi), {ref['agreement_theta_rad']:.1e} rad (theta)")
    lines.append("FMU solver work (native, 10 ms):")
    for key, mr in models.items():
        s = mr["engines"]["fmu_native"]["solver"]
        lines.append(f"  {key}: {s['steps']:.0f} steps, {s['rejected']:.0f} rejected, "
                     f"{s['rhs_evaluations']:.0f} rhs evaluations, {s['jacobians']:.0f} Jacobians")
    lines.append(f"on the Coulomb floor (native, 10 ms, the turning manoeuvre with the ideal servo):")
    for key, mr in models.items():
        fl, s = mr["coulomb_floor"], mr["coulomb_floor"]["solver"]
        lines.append(f"  {key}: {fl['identifier']} at mu {fl['mu']:g}: {fl['wall_s']:.4f} s, "
                     f"{fl['realtime_factor']:.0f} x real time, {s['steps']:.0f} steps, {s['rejected']:.0f} rejected; "
                     f"max heading error {fl['max_error_phi_rad']:.2e} rad against rtol {fl['reference_rtol']:g}")
    lines.append("MuJoCo runner, time per step against mj_step alone on the same model (best of "
                 "interleaved repeats):")
    for key, m in models.items():
        mr = m["mujoco_runner"]
        lines.append(f"  {key}: runner {mr['runner_us_per_step']:.2f} us, mj_step {mr['mj_step_us_per_step']:.2f} us "
                     f"(ratio {mr['ratio']:.2f}); mj_step with the runner's sensors and callback "
                     f"{mr['mj_step_runner_model_us_per_step']:.2f} us; {mr['steps']} steps of "
                     f"{1e3 * mr['timestep_s']:g} ms")
    lines.append("one rhs evaluation:")
    for key, mr in models.items():
        c = mr["rhs_cost"]
        lines.append(f"  {key}: {c['ns_rhs']:.0f} ns; generated expressions alone "
                     f"{c['ns_generated_expressions']:.0f} ns (ratio {c['rhs_over_expressions']:.2f}); "
                     f"one Jacobian {c['ns_jacobian']:.0f} ns")
    lines.append("")
    lines.append("work-precision (10 ms grid, atol = rtol):")
    lines.append(f"  {'model':<{width}} {'engine':<12} {'rtol':>7} {'wall [s]':>9} {'max |d phi| [rad]':>18}")
    for key, mr in models.items():
        for w in mr["work_precision"]:
            lines.append(f"  {key:<{width}} {w['engine']:<12} {w['rtol']:>7.0e} {w['wall_s']:>9.4f} "
                         f"{w['max_error_phi_rad']:>18.2e}")
    lines.append("")
    lines.append("growth with simulated duration (native, 10 ms):")
    for key, mr in models.items():
        lines.append(f"  {key}: " + "; ".join(
            f"{d['t_end_s']:g} s -> {d['wall_s']:.3f} s ({1e3 * d['wall_per_simulated_s']:.2f} ms per s)"
            for d in mr["duration_scaling"]))
    lines.append("growth with instances in one process (native, 10 ms, one thread):")
    for key, mr in models.items():
        lines.append(f"  {key}: " + "; ".join(
            f"{d['instances']} -> {d['wall_s_one_thread']:.3f} s ({1e3 * d['wall_s_per_instance']:.1f} ms each)"
            for d in mr["instance_scaling"]))
    if "campaign" in r:
        lines += [""] + campaign_bench.lines(r["campaign"])
    if r.get("identify"):
        lines += [""] + identify_bench.lines(r["identify"])
    lines.append("")
    lines += _target_lines(r)
    return "\n".join(lines)


def _target_lines(r: dict) -> list[str]:
    return ["targets:"] + [f"  [{'met' if t['met'] else 'MISSED'}] {t['target']}: measured {t['measured']:.3g}"
                           + (f" ({t['note']})" if "note" in t else "") for t in r["targets"]]


def format_campaign(r: dict) -> str:
    """The table of a campaign-only run (--campaign-only)."""
    m = r["machine"]
    return "\n".join([f"{m['cpu']}, {m['cores']} cores, {m['system']}", ""] + campaign_bench.lines(r["campaign"])
                     + [""] + _target_lines(r))


def built(fmu_dir: Path) -> tuple[Path, dict]:
    """(its CMake folder, {model key: FMI 3.0 FMU}) of a folder that `build.build` (the
    `build` command) wrote: what the benchmark runs instead of a build of its own. Raises
    FileNotFoundError naming what is missing, ValueError for a build of another kind."""
    fmu_dir = Path(fmu_dir)
    cmake_dir = fmu_dir / "cmake-build"
    fmus = build.fmus_in(fmu_dir)     # "DIR: no DIR/fmi3/..." where an FMU is missing
    needed = [cmake_dir / f"{driver}_{m.identifier}" for m in variables.MODELS.values()
              for driver in ("sr_drive", "sr_rhs_cost")] + [cmake_dir / "CMakeCache.txt"]
    missing = [str(p) for p in needed if not p.is_file()]
    if missing:
        raise FileNotFoundError(f"{fmu_dir}: no {', '.join(missing)} (the C drivers `build` writes)")
    # the figures are of the binaries users get: a Release build without the sanitizers
    cache = dict(line.split("=", 1) for line in (cmake_dir / "CMakeCache.txt").read_text().splitlines()
                 if "=" in line and not line.startswith(("#", "//")))
    kind = (cache.get("CMAKE_BUILD_TYPE:STRING"), cache.get("SR_SANITIZE:BOOL"))
    if kind != ("Release", "OFF"):
        raise ValueError(f"{fmu_dir}: a build of type {kind[0]} with SR_SANITIZE={kind[1]}; the benchmark "
                         "needs a Release build without the sanitizers (`spherical-robot build`)")
    return cmake_dir, fmus


def bench(config: Config = Config(), *, out_dir: Path | None = None, fmu_dir: Path | None = None,
          progress=print) -> dict:
    """Build the FMUs and drivers (Release), or take those `build` wrote into fmu_dir, run
    every engine for each model of config.models, return the figures."""
    work = Path(out_dir) if out_dir else Path(tempfile.mkdtemp(prefix="sr-bench-build-"))
    if fmu_dir is not None:
        cmake_dir, fmus = built(fmu_dir)
    else:
        fmus = {key: paths[3] for key, paths in build.build(work / "fmus").items()}
        cmake_dir = work / "fmus" / "cmake-build"
    tmp = Path(tempfile.mkdtemp(prefix="sr-bench-"))
    try:
        models = {key: Bench(cmake_dir, fmus[key], config, progress, model=key,
                             tmp=tmp).run()
                  for key in config.models if config.engines}
        campaign = campaign_bench.measure({key: fmus[key] for key in config.models}, config.models,
                                          robots=config.campaign_robots, scenario=config.campaign_scenario,
                                          workers=config.campaign_workers, progress=progress)
        identify = identify_bench.measure({key: fmus[key] for key in config.models}, config.models,
                                          t_end=config.t_end, progress=progress) if config.engines else None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        if out_dir is None:
            shutil.rmtree(work, ignore_errors=True)
    # the models share the rtol row of the variable table: one default for all
    result = {"scenario": scenarios.TURNING.name, "t_end_s": config.t_end,
              "rtol": next(iter(models.values()))["rtol"] if models else None, "machine": machine(), "models": models,
              "campaign": campaign}
    if identify:
        result["identify"] = identify
    result["targets"] = targets(result)
    return result


def write_json(result: dict, path: Path) -> None:
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(json.dumps(result, indent=2, default=float) + "\n")
