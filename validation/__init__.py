"""spherical_robot: the reference FMU of a pendulum-actuated spherical robot (Singhal, Modi,
Gupta, Vachhani, Ghag, "Pendulum Actuated Spherical Robot: Dynamic Modeling & Analysis for
Wobble & Precession"), its build, and its cross-check against MuJoCo."""

# The one place the version is written: pyproject.toml reads it from here (dynamic version),
# the CLI's --version and the FMUs' modelDescription (generationTool, version) from here.
__version__ = "0.2.0"
