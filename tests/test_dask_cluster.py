"""A real Dask cluster, as a user starts one: `dask scheduler` and two `dask worker` processes on
127.0.0.1. A campaign and a map through --scheduler give exactly the rows of a serial run and of
a local cluster; a task that raises on one worker ends as failed rows (not retried), a worker
killed in the middle of a campaign has its runs retried on the others (all rows complete)."""
import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from spherical_robot.campaign import runs as campaign, maps as wobble_map
from spherical_robot import cli
from spherical_robot.codegen import variables

import dask_faults

# one xdist worker runs this file, in order: one cluster, and its worker killed by the last test
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("dask-cluster")]
MODELS = list(variables.MODELS)
N, SEED, SCENARIOS = 2, 11, ["straight"]
BETAS, SPEEDS = [0.0, 10.0], [1.0]
TESTS = Path(__file__).parent           # the workers import the faults from here (dask_faults)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def scheduler(tmp_path_factory):
    """tcp://127.0.0.1:PORT of a scheduler with the workers `one` and `two`; every process
    started here is stopped at the end, also when a test fails."""
    dask = Path(sys.executable).with_name("dask")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    logs = tmp_path_factory.mktemp("dask")
    started = []

    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")])}

    def start(*args, log):
        started.append(subprocess.Popen([str(dask), *args], stdout=open(logs / log, "w"), stderr=subprocess.STDOUT,
                                        cwd=logs, env=env, start_new_session=True))
    try:
        start("scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard", "--dashboard-address", "127.0.0.1:0",
              log="scheduler.log")
        for name in ("one", "two"):
            start("worker", address, "--host", "127.0.0.1", "--name", name, "--nthreads", "1", "--no-dashboard",
                  "--local-directory", str(logs / name), log=f"{name}.log")
        from dask.distributed import Client
        with Client(address, timeout="60s") as c:
            c.wait_for_workers(2, timeout=120)
        yield {"address": address, "logs": logs}
    finally:
        for p in started:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in started:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()


@pytest.fixture(scope="session")
def fmu_dir(all_fmus):
    return all_fmus["paper"][3].parent.parent


def _campaign(fmu_dir, out, *where):
    args = ["campaign", "--n", str(N), "--seed", str(SEED), "--model", "all", "--scenarios", ",".join(SCENARIOS)]
    assert cli.main(args + ["--out", str(out), "--fmu-dir", str(fmu_dir), *where]) == 0
    return [campaign.comparable(r) for r in campaign.read_parquet(out / "results.parquet")]


def _map(fmu_dir, out, *where):
    args = ["map", "--model", "all", "--beta", ",".join(map(str, BETAS)), "--psi-dot", ",".join(map(str, SPEEDS))]
    assert cli.main(args + ["--out", str(out), "--fmu-dir", str(fmu_dir), *where]) == 0
    return [wobble_map.comparable(r) for r in campaign.read_parquet(out / "map.parquet")]


def _fmus(fmu_dir):
    return {k: fmu_dir / "fmi3" / f"{m.identifier}.fmu" for k, m in variables.MODELS.items()}


@pytest.fixture(scope="module")
def serial(fmu_dir):
    """The campaign's rows run serially, in this process: what the cluster's must match."""
    return campaign.run(N, SEED, MODELS, SCENARIOS, _fmus(fmu_dir), progress=False)


def test_campaign_and_map_on_the_cluster_give_the_serial_and_local_rows(scheduler, fmu_dir, tmp_path):
    address = scheduler["address"]
    on_cluster = _campaign(fmu_dir, tmp_path / "cluster", "--scheduler", address)
    assert on_cluster == _campaign(fmu_dir, tmp_path / "serial", "--serial")
    assert on_cluster == _campaign(fmu_dir, tmp_path / "local", "--workers", "2")
    assert all(r["passed"] for r in on_cluster) and len(on_cluster) == N * len(MODELS)
    workers = {r["worker"] for r in campaign.read_parquet(tmp_path / "cluster" / "results.parquet")}
    assert workers <= set(_addresses(address))
    grid = _map(fmu_dir, tmp_path / "map-cluster", "--scheduler", address)
    assert grid == _map(fmu_dir, tmp_path / "map-serial", "--serial")
    assert len(grid) == len(BETAS) * len(SPEEDS) * len(MODELS) and not any(r["error"] for r in grid)


def _addresses(scheduler):
    from dask.distributed import Client
    with Client(scheduler) as c:
        return list(c.scheduler_info()["workers"])


def test_a_task_that_raises_on_one_worker_is_a_failed_row(scheduler, fmu_dir, serial):
    fmus = _fmus(fmu_dir)
    from dask.distributed import Client
    with Client(scheduler["address"]) as c:
        rows = campaign.run(N, SEED, MODELS, SCENARIOS, fmus, client=c, progress=False, task=dask_faults.raises_on_two)
    assert [r["run"] for r in rows] == [r["run"] for r in serial]
    failed = [r for r in rows if r["error"]]
    assert failed, "worker two ran none of the runs"
    for r, s in zip(rows, serial):
        if r["error"]:
            assert "injected fault on worker two" in r["error"] and "not retried" in r["error"]
            assert r["passed"] is None and r["m_H"] == s["m_H"]
        else:
            assert campaign.comparable(r) == campaign.comparable(s)


def test_a_worker_killed_during_a_campaign_has_its_runs_retried(scheduler, fmu_dir, serial):
    fmus = _fmus(fmu_dir)
    from dask.distributed import Client
    with Client(scheduler["address"]) as c:
        rows = campaign.run(N, SEED, MODELS, SCENARIOS, fmus, client=c, progress=False, task=dask_faults.kills_worker_one_once)
        c.wait_for_workers(2, timeout=120)       # the nanny's new worker, for the tests after this one
    assert (scheduler["logs"] / "one" / "killed-once").is_file(), "worker one ran none of the runs"
    assert [campaign.comparable(r) for r in rows] == [campaign.comparable(s) for s in serial]
    assert not any(r["error"] for r in rows)
