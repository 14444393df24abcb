"""Many independent runs on Dask distributed, or one after the other in this process.

The FMUs go to the workers once, as bytes: `execute` scatters them to every worker
(broadcast) and each task receives that one copy; `fmu()` writes and extracts them on
first use in a worker process and keeps the loaded FMU for every later task there
(`loads()` counts the extractions of this process, which tests read on each worker).

Failures: a task's own exception (the simulation's) is the task's business and becomes a
row with its error (campaign.run_one, wobble_map.run_point catch it). What escapes a task
(an exception outside that, a result that cannot be sent back) is not retried: `on_error`
turns it into the failed row. A worker that dies takes its tasks with it and the scheduler
runs them again on the other workers (Dask's rule, up to distributed.scheduler.allowed-failures
times, default 3); a task that outlives that many workers ends as KilledWorker, a failed row.
"""
from __future__ import annotations

import atexit
import contextlib
import hashlib
import logging
import os
import platform
import shutil
import tempfile
from pathlib import Path
from typing import Callable, Iterable

from ..errors import InvalidValue, MissingDependency
from ..fmu import fmi

# per process: {digest: loaded FMU}, and how many FMUs this process has extracted
_LOADED: dict[str, fmi.FMU] = {}
_LOADS = [0]


def blobs(fmu_paths: dict) -> dict:
    """{model: (sha256, bytes)} of each FMU archive: what the workers receive."""
    out = {}
    for model, path in fmu_paths.items():
        data = Path(path).read_bytes()
        out[model] = (hashlib.sha256(data).hexdigest(), data)
    return out


def _close_all() -> None:
    for loaded in _LOADED.values():
        loaded.close(unload=False)
    _LOADED.clear()


def where() -> str:
    """The worker this runs on, or this host when not on a worker."""
    try:
        from dask.distributed import get_worker
        return get_worker().address
    except (ImportError, ValueError):
        return f"serial ({platform.node()})"


def _scratch() -> Path:
    try:
        from dask.distributed import get_worker
        base = Path(get_worker().local_directory)
    except (ImportError, ValueError):
        base = None                 # not on a worker: this process's temporary folder
    path = Path(tempfile.mkdtemp(prefix="sr-fmus-", dir=base))
    atexit.register(shutil.rmtree, path, True)
    return path


def fmu(shipped: dict, model: str) -> fmi.FMU:
    """This process's loaded FMU of `model` from the shipped blobs: extracted and its library
    loaded on the first call, the same object after (the library stays loaded, so an
    instance's load and unload are only reference counts)."""
    digest, data = shipped[model]
    if digest not in _LOADED:
        path = _scratch() / f"{model}-{digest[:12]}.fmu"
        path.write_bytes(data)
        loaded = fmi.FMU(path)
        loaded.functions            # keeps the library loaded for the process's lifetime
        if not _LOADED:
            atexit.register(_close_all)
        _LOADED[digest] = loaded
        _LOADS[0] += 1
    return _LOADED[digest]


def loads() -> int:
    """How many FMUs this process has extracted and loaded."""
    return _LOADS[0]


def require() -> None:
    """Dask and pyarrow are dependencies of the package; say so if an install lacks them."""
    missing = [name for name in ("distributed", "pyarrow") if _absent(name)]
    if missing:
        raise MissingDependency(f"{' and '.join(missing)} not installed; campaigns and maps need them: "
                                "pip install 'dask[distributed]' pyarrow")


def _absent(module: str) -> bool:
    import importlib.util
    return importlib.util.find_spec(module) is None


@contextlib.contextmanager
def client(scheduler: str | None = None, workers: int | None = None):
    """A Dask client: of the cluster at `scheduler` (used as it is), else of a local cluster
    of `workers` processes (default one per core), one thread each, on 127.0.0.1, no dashboard."""
    require()
    from dask.distributed import Client, LocalCluster
    if scheduler:
        with Client(scheduler, timeout="30s") as c:
            yield c
        return
    if workers is not None and workers < 1:
        raise InvalidValue("workers", workers, "a count >= 1")
    n = workers or os.cpu_count() or 1
    with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address="127.0.0.1:0", scheduler_kwargs={"dashboard": False},
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as c:
        yield c


def execute(task: Callable, items: Iterable, shared, on_error: Callable, *, client=None,
            progress: Callable[[bool], None] | None = None, failed: Callable[[object], bool] = lambda r: False,
            cost: Callable[[object], float] | None = None,
            on_result: Callable[[int, object], None] | None = None):
    """[task(shared, item) for item in items], in the items' order: on `client`'s cluster or, with
    no client, in this process. on_error(item, exception) makes the result of a task whose
    exception escaped it; progress(failed) is called as each one finishes, and on_result(index,
    result) (a checkpoint) before it. cost(item): an estimate of a task's time; the costliest are
    submitted first (Dask runs them in that order), so that no long task starts last and leaves
    the other workers idle."""
    items = list(items)
    results = [None] * len(items)

    def finished(i, result):
        results[i] = result
        if on_result:
            on_result(i, result)
        if progress:
            progress(failed(result))

    if client is None:
        for i, item in enumerate(items):
            try:
                result = task(shared, item)
            except Exception as e:                  # as on a worker: the run fails, the campaign goes on
                result = on_error(item, e)
            finished(i, result)
        return results
    from dask.distributed import as_completed
    [everywhere] = client.scatter([shared], broadcast=True, hash=False)
    order = sorted(range(len(items)), key=lambda i: -cost(items[i])) if cost else range(len(items))
    futures = {client.submit(task, everywhere, items[i], pure=False): i for i in order}
    for future in as_completed(futures):
        i = futures[future]
        if future.status == "finished":
            finished(i, future.result())
        else:
            try:
                error = future.exception()
            except Exception as e:                  # cancelled, lost: the reason is the exception
                error = e
            finished(i, on_error(items[i], error))
        future.release()
    return results


def failure(error: BaseException) -> str:
    """A failed run's error text."""
    return f"{type(error).__name__}: {error}"


LOST = " (the task did not return; not retried)"


def lost(error: BaseException) -> str:
    """The error text of a run whose task did not come back."""
    return failure(error) + LOST


def worker_loads(client) -> dict:
    """{worker address: FMUs its process has loaded}."""
    return client.run(loads)
