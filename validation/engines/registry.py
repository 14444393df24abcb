"""ENGINES: every engine by name, each the contract's function (engines.contract):

    ENGINES[name](target, scenario, params=None, *, sample_dt, **options) -> Trajectory

  fmu_cs     the Target's FMU, Co-Simulation under our FMPy master loop (fmu.run_scenario_cs)
  fmu_me     the Target's FMU, Model Exchange under FMPy's CVODE (fmu.run_scenario_me)
  native     the FMI 3.0 binary of the Target's build folder under the C master sr_drive
  reference  the model's generated equations under scipy's solve_ivp
  hybrid     the same on the Coulomb floor (rolling, sliding, flight: hybrid.simulate; params' mu > 0)
  ecos       the Target's FMU in ecos (needs the ecospy package)
  mujoco     MuJoCo on the model's MJCF

Importing this module imports every engine's libraries (FMPy, SciPy, MuJoCo): the
package's face (engines/__init__.py) loads it on first use of ENGINES only, so that
`from spherical_robot.engines import fmu` stays light.
"""
from __future__ import annotations

from . import ecos, fmu, hybrid, mujoco, native, reference
from .contract import Engine

ENGINES: dict[str, Engine] = {
    "fmu_cs": fmu.run_scenario_cs,
    "fmu_me": fmu.run_scenario_me,
    "native": native.run_scenario,
    "reference": reference.run_scenario,
    "hybrid": hybrid.run_scenario,
    "ecos": ecos.run_scenario,
    "mujoco": mujoco.run_scenario,
}
