"""Faults injected into a campaign's tasks on a real Dask cluster (tests/test_dask_cluster.py):
the workers import this module (their PYTHONPATH holds tests/), as a user's workers import
their own task code."""
import os
import signal
from pathlib import Path

from spherical_robot.campaign import runs as campaign


def raises_on_two(shipped, spec):
    """A task whose exception escapes it on the worker named `two`."""
    from dask.distributed import get_worker
    if get_worker().name == "two":
        raise RuntimeError("injected fault on worker two")
    return campaign.run_one(shipped, spec)


def kills_worker_one_once(shipped, spec):
    """The first task on the worker named `one` kills that worker process (its nanny starts
    another); a marker file beside the worker's folder says it happened."""
    from dask.distributed import get_worker
    worker = get_worker()
    marker = Path(worker.local_directory).parents[1] / "killed-once"    # LOGS/one/dask-scratch-space/worker-*
    if worker.name == "one" and not marker.exists():
        marker.write_text(str(os.getpid()))
        os.kill(os.getpid(), signal.SIGKILL)
    return campaign.run_one(shipped, spec)
