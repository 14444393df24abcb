"""The engines that run a scenario, each returning a Trajectory on the same sample grid:

- `fmu`: the FMU through FMPy, Co-Simulation by our own master loop, Model Exchange under FMPy's CVODE
- `ecos`: the FMU, or an SSP package, in ecos (the `ecospy` package), a second co-simulation engine
- `native`: the FMU's FMI 3.0 binary under the C master sr_drive
- `reference`: the generated equations in Python, under scipy's solve_ivp
- `hybrid`: the same on the Coulomb floor (model/floor.py), event-driven
- `mujoco`: MuJoCo, an independent physics engine, on the MJCF models

One contract (`contract`): `ENGINES[name](target, scenario, params=None, *, sample_dt,
**options) -> Trajectory`, with `Target` naming what is run (the model, its FMU archive,
its CMake build folder); `ENGINES` is in `registry`, loaded here on first use.
"""


def __getattr__(name):
    # lazy: the registry imports every engine's libraries (MuJoCo, SciPy, FMPy), which
    # `from spherical_robot.engines import fmu` should not load
    if name == "ENGINES":
        from .registry import ENGINES
        return ENGINES
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
