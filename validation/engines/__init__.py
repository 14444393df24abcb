"""The engines that run a scenario, each returning a Trajectory on the same sample grid:

- `fmu`: the FMU through FMPy, Co-Simulation by our own master loop, Model Exchange under FMPy's CVODE
- `ecos`: the FMU, or an SSP package, in ecos (the `ecospy` package), a second co-simulation engine
- `native`: the FMU's FMI 3.0 binary under the C master sr_drive
- `reference`: the generated equations in Python, under scipy's solve_ivp
- `mujoco`: MuJoCo, an independent physics engine, on the MJCF models
"""
