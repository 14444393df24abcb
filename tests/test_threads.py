"""Instances of either FMI version stepped concurrently from Python threads
(ctypes releases the GIL during each FMI call, so the FMU really runs in
parallel) give bitwise the results of running them one at a time, for every
model. The C master's 64-instance test (test_native_checks.py) covers FMI 3.0
natively."""
import dataclasses
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from fmpy import extract

from spherical_robot.model import scenarios
from spherical_robot.engines import fmu as fmu_engine

INSTANCES = 16
SCENARIO = dataclasses.replace(scenarios.TURNING, t_end=6.0)


def run(fmu, unzip_dir, states, i):
    params = {"m_P": 1.0 + 0.01 * i}
    out = fmu_engine.simulate_cs(fmu, SCENARIO, params, step=0.01, outputs=states, unzip_dir=unzip_dir)
    return np.array([out[n] for n in states])


@pytest.mark.parametrize("version", [2, 3])
def test_instances_on_threads_match_one_at_a_time(model_fmus, model, tmp_path, version):
    fmu, states = model_fmus[version], scenarios.state_names(model.key)
    unzip_dir = extract(str(fmu), str(tmp_path / "fmu"))
    alone = [run(fmu, unzip_dir, states, i) for i in range(INSTANCES)]
    with ThreadPoolExecutor(max_workers=4) as pool:
        together = list(pool.map(lambda i: run(fmu, unzip_dir, states, i), range(INSTANCES)))
    assert not np.array_equal(alone[0], alone[-1]), "different m_P gave equal runs: the check is void"
    for i in range(INSTANCES):
        np.testing.assert_array_equal(together[i], alone[i], err_msg=f"instance {i} differs on threads")
