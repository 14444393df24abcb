"""The importer's tolerance drives the embedded Co-Simulation solver where it is defined, unless
the importer set the parameter rtol itself (docs/solver.md#the-importers-tolerance): through FMPy,
FMI 2 (fmi2SetupExperiment) and FMI 3 (fmi3EnterInitializationMode) alike."""
import fmpy
import numpy as np
import pytest

from spherical_robot.engines import fmu as fmu_engine
from spherical_robot.fmu import fmi
from spherical_robot.model.scenarios import TURNING


def _run(path, tolerance=None, rtol=None, log=None):
    start = TURNING.with_parameters({} if rtol is None else {"rtol": rtol})
    if rtol is None:
        del start["rtol"]           # not set: the FMU's default stands
    return fmpy.simulate_fmu(path, stop_time=8.0, output_interval=0.01, relative_tolerance=tolerance,
                             start_values=start, input=fmu_engine.input_table(TURNING), output=["phi", "theta"],
                             debug_logging=log is not None,
                             logger=(lambda *a: log.append((a[-3], a[-1].decode()))) if log is not None else None)


@pytest.mark.parametrize("version", [2, 3])
def test_the_importers_tolerance_is_the_solvers_unless_rtol_is_set(model_fmus, version):
    path = model_fmus[version]
    default = _run(path)                              # FMPy passes the DefaultExperiment's 1e-6, rtol's default
    fine = _run(path, tolerance=1e-10)
    fine_by_rtol = _run(path, rtol=1e-10)             # rtol set: FMPy's 1e-6 tolerance does not override it
    coarse_by_rtol = _run(path, tolerance=1e-10, rtol=1e-6)   # rtol set wins over the importer's 1e-10
    for name in ("phi", "theta"):
        assert np.array_equal(fine[name], fine_by_rtol[name]), name
        assert np.array_equal(default[name], coarse_by_rtol[name]), name
        assert not np.array_equal(default[name], fine[name]), name
    # and the finer tolerance is the more accurate: against rtol 1e-12
    finest = _run(path, rtol=1e-12)
    assert np.abs(fine["phi"] - finest["phi"]).max() < 0.1 * np.abs(default["phi"] - finest["phi"]).max()


def test_a_tolerance_that_is_not_one_is_ignored_with_a_warning(model_fmus):
    log = []
    ignored = _run(model_fmus[3], tolerance=2.0, log=log)
    assert any(status == fmi.WARNING and "tolerance = 2 ignored: expected 0 < tolerance < 1" in text
               for status, text in log)
    assert np.array_equal(ignored["phi"], _run(model_fmus[3])["phi"])
