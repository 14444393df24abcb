"""ecos, a second co-simulation engine (C++, its own FMI importer), runs every FMU the
project builds through the turning manoeuvre and must give FMPy's Co-Simulation result:
the inputs switch at the same communication points and the FMU is the same, so the only
difference an engine may make is in how it calls the FMU. Tolerance: 1e-9 absolute on
every output, in its SI unit (rad, rad/s, m, m/s, J, N.m), which is also within 1e-9
relative to the output's largest magnitude over the run for every output above 1 in
magnitude (phi, psi, psi_dot, energy, ...). ecos needs Debian's libtbb12 (.ci/run installs it)."""
import math
import re

import numpy as np
import pytest

from spherical_robot.model import scenarios
from spherical_robot.engines import ecos, fmu

TOLERANCE = 1e-9
STEP = 0.01
# what ecos's logger prints of an FMU message above OK (FMI 2: "fmi2Error", FMI 3: "Error");
# the FMU logs Error and Fatal even with logging off, which is how ecos instantiates it
FMU_COMPLAINT = re.compile(r"\] (?:fmi2)?(?:Warning|Discard|Error|Fatal) fmi[23]\w+:.*")



@pytest.fixture
def fmu_complaints(ecospy, capfd):
    """ecos's log at debug level, where it prints the FMU's messages (ecos itself drops
    every status the FMU returns): a function that returns the complaints so far."""
    ecospy.EcosLib.set_log_level("debug")
    yield lambda: FMU_COMPLAINT.findall(capfd.readouterr().out)
    ecospy.EcosLib.set_log_level("info")


@pytest.mark.parametrize("version", [2, 3])
def test_ecos_runs_the_turning_manoeuvre_like_fmpy(fmu_complaints, model_fmus, model, version):
    path = model_fmus[version]
    in_ecos = ecos.simulate(path, scenarios.TURNING, step=STEP)
    assert fmu_complaints() == [], "the FMU refused a call of ecos"
    in_fmpy = fmu.simulate_cs(path, scenarios.TURNING, step=STEP)
    assert in_ecos.on_grid_of(in_fmpy, tolerance=0.0) and len(in_ecos.time) == 3001
    assert list(in_ecos.signals) == fmu.output_names(model.key)
    # not void: the servo reached both references of the schedule and the robot turned
    beta = in_ecos["beta"]
    assert abs(beta[int(19.0 / STEP)] - math.radians(15)) < math.radians(0.5)
    assert abs(beta[-1]) < math.radians(0.5) and in_ecos["phi"][-1] < -2.0
    worst = {name: float(np.max(np.abs(in_ecos[name] - in_fmpy[name]))) for name in in_fmpy.signals}
    name = max(worst, key=worst.get)
    print(f"{model.identifier} FMI {version}: ecos vs FMPy, largest |difference| {worst[name]:.3g} ({name})")
    assert all(np.all(np.isfinite(in_ecos[n])) for n in in_ecos.signals)
    assert worst[name] <= TOLERANCE, {n: w for n, w in worst.items() if w > TOLERANCE}


def test_a_step_the_fmu_refuses_is_an_error_not_a_silent_hold(ecospy, fmus):
    """ecos drops DoStep's status: the engine notices from the FMU's time. A torque of
    1e300 N.m from 0.02 s makes the FMU discard that step (test_fmi_robustness)."""
    overflow = scenarios.Scenario("overflow", "absurd torque", 0.05, {"servo": False}, {},
                                  ((0.0, {"T_s": 0.0}), (0.02, {"T_s": 1e300})))
    with pytest.raises(ecos.EcosRunError, match=r"did not complete the step to t = 0.03 s"):
        ecos.simulate(fmus[3], overflow, step=STEP)


def test_a_name_the_fmu_lacks_is_an_error(ecospy, fmus):
    with pytest.raises(ValueError, match=r"has no variables \['T_x'\]"):
        ecos.simulate(fmus[2], scenarios.TURNING, step=STEP, outputs=["phi", "T_x"])


@pytest.mark.parametrize("version", [2, 3])
def test_what_the_fmu_refuses_reaches_the_log_the_test_reads(fmu_complaints, ecospy, fmus, version):
    """The check above can fail: a fixed parameter set in Step Mode is an Error the FMU logs."""
    structure = ecospy.EcosSimulationStructure()
    structure.add_model(ecos.INSTANCE, str(fmus[version]))
    sim = ecospy.EcosSimulation(structure=structure, step_size=STEP)
    try:
        assert sim.init()
        sim.step()
        sim.set_real(ecos.identifier(ecos.INSTANCE, "m_H"), 2.0)
        sim.step()
        sim.terminate()
    finally:
        sim.free()
        structure.free()
    complaints = fmu_complaints()
    assert len(complaints) == 1 and "m_H (causality parameter, variability fixed) cannot be set" in complaints[0]
