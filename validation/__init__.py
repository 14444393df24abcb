"""spherical_robot: the reference FMU of a pendulum-actuated spherical robot (Singhal, Modi,
Gupta, Vachhani, Ghag, "Pendulum Actuated Spherical Robot: Dynamic Modeling & Analysis for
Wobble & Precession"), its build, and its cross-check against MuJoCo."""
from importlib.metadata import PackageNotFoundError, version as _version

try:
    __version__ = _version("spherical-robot")
except PackageNotFoundError:  # imported from a checkout that was never installed
    __version__ = "0+unknown"
