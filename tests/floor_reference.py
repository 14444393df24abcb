"""The Coulomb floor's Python reference on the paper's manoeuvre (engines/hybrid.py, turning
with the ideal servo on mu 0.8, the 10 ms grid), computed once per test process for the tests
that hold MuJoCo (tests/test_floor.py) and the FMUs (tests/test_floor_fmu.py) to it: 7 s and
15 s of Radau at rtol 1e-10. The tests that use it share one xdist group (GROUP), so that one
worker computes it."""
import functools

import numpy as np
import pytest

from spherical_robot.engines import hybrid
from spherical_robot.model.scenarios import SCENARIOS

MU = 0.8
GROUP = pytest.mark.xdist_group("floor-reference")


@functools.lru_cache(maxsize=None)
def turning(model: str):
    return hybrid.simulate(SCENARIOS["turning"], {"mu": MU}, t_eval=np.arange(3001) * 0.01, model=model)
