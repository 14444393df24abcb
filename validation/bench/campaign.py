"""The campaign's benchmark: one campaign run twice, in a serial loop in this process and on a
local Dask cluster of K worker processes; runs per second of each, the parallel efficiency and
the campaign's own overhead, with the numbers behind them.

- efficiency = serial wall / (K x cluster wall): 1 when K workers finish K times sooner;
- run slowdown = the runs' own times on the cluster over the serial loop's: 1 on idle cores,
  more when the workers compete with other load (efficiency = 1 / (slowdown x (1 + overhead)),
  up to the serial loop's FMU loading);
- overhead = the workers' time not spent simulating, K x cluster wall - sum of the runs' own
  times (each measured inside its task, FMU loading left out), over that sum: scheduling,
  sending the FMUs and the rows, loading the FMUs (also given alone) and the workers' idle time
  at the end of the campaign. The cluster's start (processes, imports) is timed separately and
  not counted: a campaign on an existing cluster does not pay it.
"""
from __future__ import annotations

import os
import time

from ..campaign import runs as campaign, cluster

SEED = 20261217


def measure(fmus: dict, models, *, robots: int, scenario: str, workers: int | None = None, progress=print) -> dict:
    workers = workers or os.cpu_count() or 1
    progress(f"campaign: {robots} robots x {len(models)} models, {scenario}, serial")
    t0 = time.perf_counter()
    serial = campaign.run(robots, SEED, models, [scenario], fmus, progress=False)
    serial_wall = time.perf_counter() - t0
    progress(f"campaign: the same on a local cluster of {workers} workers")
    t0 = time.perf_counter()
    with cluster.client(workers=workers) as client:
        started = time.perf_counter() - t0
        t0 = time.perf_counter()
        rows = campaign.run(robots, SEED, models, [scenario], fmus, client=client, progress=False)
        wall = time.perf_counter() - t0
        loads = cluster.worker_loads(client)
    same = [campaign.comparable(r) for r in rows] == [campaign.comparable(r) for r in serial]
    simulating = sum(r["run_wall_s"] - (r["load_s"] or 0.0) for r in rows)
    loading = sum(r["load_s"] or 0.0 for r in rows)
    n = len(rows)
    return {"runs": n, "robots": robots, "models": list(models), "scenario": scenario, "workers": workers,
            "failed": sum(campaign.failed(r) for r in rows), "identical_rows": same,
            "serial_wall_s": serial_wall, "serial_runs_per_s": n / serial_wall,
            "serial_simulating_s": sum(r["run_wall_s"] for r in serial),
            "cluster_start_s": started, "cluster_wall_s": wall, "cluster_runs_per_s": n / wall,
            "cluster_simulating_s": simulating, "fmu_loading_s": loading, "fmu_loads": sum(loads.values()),
            "speed_up": serial_wall / wall, "efficiency": serial_wall / (workers * wall),
            "overhead": (workers * wall - simulating) / simulating,
            # > 1 where the workers' runs are slower than the serial loop's: cores shared with other load
            "run_slowdown": simulating / sum(r["run_wall_s"] for r in serial),
            "loading_overhead": loading / simulating}


def lines(c: dict) -> list[str]:
    return [f"campaign: {c['runs']} runs ({c['robots']} robots x {', '.join(c['models'])}, {c['scenario']}, "
            f"cross-check), {c['failed']} failed, rows identical serial and on the cluster: {c['identical_rows']}",
            f"  serial loop, one process: {c['serial_wall_s']:.2f} s, {c['serial_runs_per_s']:.3f} runs/s",
            f"  local cluster, {c['workers']} workers: {c['cluster_wall_s']:.2f} s, {c['cluster_runs_per_s']:.3f} runs/s "
            f"(speed-up {c['speed_up']:.2f}; cluster start {c['cluster_start_s']:.1f} s, not counted)",
            f"  parallel efficiency = {c['serial_wall_s']:.2f} / ({c['workers']} x {c['cluster_wall_s']:.2f}) = "
            f"{100 * c['efficiency']:.1f} %",
            f"  overhead = ({c['workers']} x {c['cluster_wall_s']:.2f} - {c['cluster_simulating_s']:.2f} s simulating) / "
            f"{c['cluster_simulating_s']:.2f} = {100 * c['overhead']:.1f} % (of it FMU loading: {c['fmu_loads']} loads, "
            f"{c['fmu_loading_s']:.3f} s = {100 * c['loading_overhead']:.2f} %)",
            f"  the runs themselves on the cluster: {c['cluster_simulating_s']:.2f} s against {c['serial_simulating_s']:.2f} s "
            f"serially (x {c['run_slowdown']:.2f}; above 1 when the cores are shared with other load); efficiency = "
            f"1 / (slowdown x (1 + overhead)) = {100 / (c['run_slowdown'] * (1 + c['overhead'])):.1f} %"]


def targets(c: dict) -> list[tuple]:
    return [(f"campaign parallel efficiency on {c['workers']} workers", c["efficiency"], ">=", 0.8, None),
            ("campaign overhead / runs' time", c["overhead"], "<", 0.05,
             f"FMU loading {100 * c['loading_overhead']:.2f} %")]
