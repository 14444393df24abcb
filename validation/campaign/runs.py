"""A parameter campaign: the cross-check (FMU against MuJoCo, each at its validated
settings) for many drawn robots, each model and scenario, on Dask or in this process.

One row per run (`COLUMNS`): which run (seed, robot, model, scenario), the robot's
parameters, the motor set and the floor's friction it ran with (`limits`, the values of
motors.NAMES, `mu`) and every other parameter the campaign set (`sets`), every
discrepancy's maximum and RMS, MuJoCo's slip, both energy balances, the verdict, the
domain (the FMU's smallest normal force and largest friction ratio, where it lifts off
or would slip), the error of a failed run, and where and how long it ran (`WALL_COLUMNS`,
the only columns that differ between two runs of one campaign).
"""
from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..codegen import variables
from ..errors import InvalidValue
from ..report.progress import ProgressBar
from . import cluster, table
from .table import Table
from ..model import motors, population
from ..crosscheck import metrics
from ..crosscheck import judge
from ..engines.mujoco import CROSSCHECK_CONTACT
from ..model import scenarios as scenario_table
from ..model.scenarios import RANDOM, SCENARIOS

SIGNALS = metrics.MODEL_SIGNALS["free_yoke"]          # every model's signals are among these
KEY_COLUMNS = ("run", "seed", "robot", "model", "scenario")
RESULT_COLUMNS = (tuple(f"max_{s}" for s in SIGNALS) + tuple(f"rms_{s}" for s in SIGNALS)
                  + tuple(f"reference_error_{s}" for s in SIGNALS)
                  + ("max_slip_speed", "rms_slip_speed", "mujoco_energy_drift", "fmu_energy_drift",
                     "worst_signal", "worst_ratio", "verdict", "verdict_reason", "finest_step",
                     "fmu_normal_force_min", "normal_force_min", "lift_off_start", "fmu_friction_ratio_max",
                     "slip_start", "passed", "error"))
WALL_COLUMNS = ("fmu_wall_s", "mujoco_wall_s", "load_s", "run_wall_s", "worker")
#: what each run ran with besides the drawn robot: the motor set (its name or file, and the
#: values of its limits, 0 for none), the floor (rolling or coulomb) and its friction
#: coefficient (set or drawn), the other --set values
SETTING_COLUMNS = ("limits",) + motors.NAMES + ("floor", "mu", "sets")
COLUMNS = KEY_COLUMNS + population.PARAMETERS + SETTING_COLUMNS + RESULT_COLUMNS + WALL_COLUMNS
TABLE = Table(COLUMNS, {"run": "int64", "seed": "int64", "robot": "int64", "model": "string", "scenario": "string",
                        "limits": "string", "floor": "string", "sets": "string",
                        "worst_signal": "string", "verdict": "string", "verdict_reason": "string",
                        "passed": "bool_", "error": "string", "worker": "string"},
              WALL_COLUMNS)
#: the parameters a row records in a column of its own (what --set writes elsewhere goes to `sets`)
PARAMETER_COLUMNS = population.PARAMETERS + motors.NAMES + ("mu",)


@dataclass(frozen=True)
class Run:
    run: int
    seed: int
    robot: int
    model: str            # interface key
    scenario: str
    sets: tuple = ()      # ((name, value), ...): parameters set for every run, over the drawn ones
    limits: str | None = None   # a motor set (motors.check_spec's), or None: the ideal motors
    floor: str = "rolling"      # variables.FLOORS: the FMU it runs is the model's on this floor
    draws: tuple = ()     # ((name, low, high), ...): parameters drawn per robot, uniform in [low, high]

    @property
    def fmu_key(self) -> str:
        """The FMU it runs: its model's on its floor (a key of variables.FMUS)."""
        return variables.on_floor(self.model, self.floor).key


#: the draws' random streams are apart from the robot's (population.draw), so that drawing mu
#: leaves every robot as it was
DRAW_STREAM = 0x6d75


def check_draws(draws, models, floor: str = "rolling") -> tuple:
    """((name, low, high), ...) of --draw, checked: parameters of every model on the floor, low
    <= high, both within the variable table's range."""
    out = []
    for name, low, high in draws:
        for m in models:
            table = variables.on_floor(m, floor)
            v = table.by_name.get(name)
            if v is None or v.causality != "parameter" or v.type != "Float64":
                raise InvalidValue("draw", name, f"a numeric parameter of {table.identifier}")
            inside = [(v.min is None or x >= v.min) and (v.max is None or x <= v.max) for x in (low, high)]
            if not (math.isfinite(low) and math.isfinite(high) and low <= high and all(inside)):
                raise InvalidValue(f"draw {name}", f"{low!r}:{high!r}",
                                   f"LOW:HIGH with LOW <= HIGH inside {name}'s range [{v.min!r}, {v.max!r}]")
        out.append((name, float(low), float(high)))
    return tuple(out)


def runs(n: int, seed: int, models, scenarios, sets: dict | None = None, limits: str | None = None,
         floor: str = "rolling", draws=()) -> list[Run]:
    """Robot by robot, every model and scenario of each: the campaign's runs in row order.
    sets: parameters over the drawn ones and the motor set (every run); limits: a motor set
    (motors.check_spec's: plausible, scaled to each robot, or a JSON file); floor: the FMUs'
    (variables.FLOORS); draws: ((name, low, high), ...), parameters drawn per robot."""
    if floor not in variables.FLOORS:
        raise InvalidValue("floor", floor, f"one of {', '.join(variables.FLOORS)}")
    draws = check_draws(draws, models, floor)
    both = sorted({name for name, *_ in draws} & set(sets or {}))
    if both:
        raise InvalidValue("draw", both[0], "a parameter either drawn (--draw) or set (--set), not both")
    if n < 1:
        raise InvalidValue("n", n, "a count >= 1")
    if seed < 0:
        raise InvalidValue("seed", seed, "an integer >= 0")
    unknown = [s for s in scenarios if s not in SCENARIOS and s != RANDOM]
    if unknown or not scenarios:
        raise InvalidValue("scenarios", ",".join(scenarios), f"a list of {', '.join(sorted(SCENARIOS))}, {RANDOM}")
    if limits is not None:
        motors.check_spec(limits)
    settings = tuple(sorted((sets or {}).items()))
    out = []
    for robot in range(n):
        for model in models:
            for scenario in scenarios:
                out.append(Run(len(out), seed, robot, model, scenario, settings, limits, floor, draws))
    return out


def scenario_name(scenario: str, seed: int, robot: int) -> str:
    """The scenario a run runs: one of SCENARIOS, or for the family `random` the manoeuvre
    drawn for its seed and robot (random:SEED:ROBOT)."""
    return f"{RANDOM}:{seed}:{robot}" if scenario == RANDOM else scenario


def scenario_of(spec: Run):
    return scenario_table.named(scenario_name(spec.scenario, spec.seed, spec.robot))


def parameters_of(spec: Run) -> dict:
    """What the run gives the FMU and MuJoCo over the scenario's: the drawn robot, its motor
    set, the campaign's --set values over both."""
    p = population.draw(spec.seed, spec.robot, spec.model)
    if spec.limits is not None:
        p.update(motors.for_robot(spec.limits, p, spec.model))
    for index, (name, low, high) in enumerate(spec.draws):
        p[name] = float(np.random.default_rng([spec.seed, spec.robot, DRAW_STREAM, index]).uniform(low, high))
    p.update(dict(spec.sets))
    return p


def empty_row(spec: Run) -> dict:
    row = dict.fromkeys(COLUMNS)
    row.update({k: getattr(spec, k) for k in KEY_COLUMNS})
    p = parameters_of(spec)
    defaults = scenario_of(spec).with_parameters({}, model=variables.fmu(spec.fmu_key))
    row.update({k: float(p.get(k, defaults[k])) for k in PARAMETER_COLUMNS})
    row["limits"] = spec.limits
    row["floor"] = spec.floor
    others = {k: v for k, v in spec.sets if k not in PARAMETER_COLUMNS}
    row["sets"] = " ".join(f"{k}={v!r}" for k, v in others.items()) or None
    return row


def run_one(shipped: dict, spec: Run) -> dict:
    """One cross-check: its row; a failure (the FMU refusing the robot, MuJoCo diverging)
    is the row's error, with passed left empty."""
    t0 = time.perf_counter()
    row = empty_row(spec)
    row["worker"] = cluster.where()
    try:
        loads = cluster.loads()
        fmu = cluster.fmu(shipped, spec.fmu_key)
        row["load_s"] = time.perf_counter() - t0 if cluster.loads() > loads else 0.0
        params = parameters_of(spec)
        # the cross-check itself: MuJoCo's ladder, the extrapolated reference, the verdict
        _, lad, m, walls = judge(fmu, scenario_of(spec), params)
        for s in metrics.MODEL_SIGNALS[spec.model]:
            row[f"max_{s}"], row[f"rms_{s}"] = m["max_abs_error"][s], m["rms_error"][s]
            row[f"reference_error_{s}"] = m["reference"]["error_estimate"].get(s)
        for k in ("max_slip_speed", "rms_slip_speed", "mujoco_energy_drift", "fmu_energy_drift", "passed",
                  "verdict"):
            row[k] = m[k]
        row["verdict_reason"] = "; ".join(m["verdict_reasons"]) or None
        row["finest_step"] = float(m["reference"]["timesteps"][-1])
        dom = m["domain"]
        row["normal_force_min"] = dom["normal_force_min"]
        row["fmu_normal_force_min"] = dom["normal_force_min"] if dom["source"] == "fmu" else None
        row["lift_off_start"] = dom["lift_off"][0][0] if dom["lift_off"] else None
        row["fmu_friction_ratio_max"] = dom["friction_ratio_max"] if dom["friction_ratio_source"] == "fmu" else None
        row["slip_start"] = dom["slip"][0]["start"] if dom["slip"] else None
        ratios = {s: m["max_abs_error"][s] / tol for s, tol in m["tolerances"].items()}
        row["worst_signal"] = max(ratios, key=ratios.get)
        row["worst_ratio"] = ratios[row["worst_signal"]]
        row["fmu_wall_s"], row["mujoco_wall_s"] = walls["fmu_wall_s"], walls["mujoco_wall_s"]
    except Exception as e:
        row["error"] = cluster.failure(e)
    row["run_wall_s"] = time.perf_counter() - t0
    return row


def lost(spec: Run, error: BaseException) -> dict:
    """The row of a run whose task did not come back (its exception escaped, its workers died)."""
    return TABLE.lost(empty_row(spec), error)


def cost(spec: Run) -> float:
    """MuJoCo's steps: what a run's time goes by (the FMU takes a few per cent of it)."""
    return scenario_of(spec).t_end / CROSSCHECK_CONTACT[spec.model].timestep


def failed(row: dict) -> bool:
    return row["error"] is not None


def run(n: int, seed: int, models, scenarios, fmus: dict, *, sets: dict | None = None, limits: str | None = None,
        floor: str = "rolling", draws=(), client=None, progress=True, task=run_one, checkpoint: Path | None = None,
        done: list[dict] = ()) -> list[dict]:
    """Every run's row, in run order. fmus: {FMU key: FMI 3.0 archive}, the runs' FMUs among
    them (the models' on the floor); sets, limits, floor, draws: runs()'s;
    client: a Dask client (None: one after the other in this process). checkpoint: a Parquet
    file rewritten with every row finished so far as each one finishes (what resume()
    continues from); done: rows of an earlier, interrupted run of the same campaign, kept as
    they are (finished()'s)."""
    specs = runs(n, seed, models, scenarios, sets, limits, floor, draws)
    rows = {r["run"]: r for r in done}
    for r in rows.values():
        if r["run"] >= len(specs) or any(r[k] != getattr(specs[r["run"]], k) for k in KEY_COLUMNS):
            raise InvalidValue("done", f"run {r['run']}", f"a row of this campaign (n {n}, seed {seed}, models "
                                                            f"{', '.join(models)}, scenarios {', '.join(scenarios)})")
    todo = [s for s in specs if s.run not in rows]
    shipped = cluster.blobs({key: fmus[key] for key in dict.fromkeys(s.fmu_key for s in specs)})
    bar = None
    if progress:
        bar = ProgressBar("campaign", len(todo)).tick if todo else None

    def keep(i, row):
        rows[todo[i].run] = row
        if checkpoint is not None:
            write_checkpoint([rows[k] for k in sorted(rows)], checkpoint)

    cluster.execute(task, todo, shipped, lost, client=client, progress=bar, failed=failed, cost=cost,
                    on_result=keep)
    return [rows[s.run] for s in specs]


def write_checkpoint(rows: list[dict], path: Path) -> None:
    """The rows so far, written whole then renamed over the file: a campaign killed while
    writing leaves the previous checkpoint, never a torn one."""
    path = Path(path)
    partial = path.with_name(path.name + ".partial")
    TABLE.write(rows, partial)
    os.replace(partial, path)


def finished(rows: list[dict]) -> list[dict]:
    """The rows of an interrupted campaign that need not run again: all but those whose task
    never came back (its worker died with the campaign)."""
    return [r for r in rows if not (r["error"] or "").endswith(cluster.LOST)]


comparable = TABLE.comparable
write_parquet = TABLE.write
read_parquet = table.read


def command(row: dict, out: str | None = None) -> str:
    """The crosscheck command that reruns this row's robot (floats written to round-trip exactly),
    with its motor set's values, its friction and the campaign's other --set values."""
    from ..codegen.variables import name_of
    scenario = scenario_name(row["scenario"], row["seed"], row["robot"])
    floor = row.get("floor") or "rolling"
    defaults = scenario_table.named(scenario).with_parameters({}, model=variables.on_floor(row["model"], floor))
    settings = [k for k in motors.NAMES + ("mu",) if row[k] != defaults[k]]
    sets = " ".join(f"--set {k}={row[k]!r}" for k in population.PARAMETERS + tuple(settings))
    if row.get("sets"):
        sets += " " + " ".join(f"--set {item}" for item in row["sets"].split())
    out = out or f"out/campaign-run-{row['run']}"
    on_floor = " --floor coulomb" if floor == "coulomb" else ""
    return (f"spherical-robot crosscheck --model {name_of(row['model'])}{on_floor} --scenario {scenario} "
            f"{sets} --out {out}")


def finite(value) -> bool:
    return value is not None and math.isfinite(value)
