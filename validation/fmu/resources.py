"""Where the package's own files are: the C sources and the MJCF models ship inside the
package (wheel or checkout alike) and are found through importlib.resources, never
through a path relative to a checkout."""
from __future__ import annotations

from importlib.resources import files
from pathlib import Path


def _folder(package: str) -> Path:
    root = files(package)
    if not isinstance(root, Path):
        raise RuntimeError(f"{package} is not installed as files on disk ({root!r}): "
                           "install the spherical-robot wheel instead of importing it from an archive")
    return root


def fmu_src() -> Path:
    """The C sources, CMakeLists.txt and generated modelDescription files."""
    return _folder("spherical_robot.fmu_src")


def mujoco_model(name: str) -> Path:
    """One MJCF file of mujoco_model/."""
    path = _folder("spherical_robot.mujoco_model") / name
    if not path.is_file():
        raise FileNotFoundError(f"no MJCF model {name!r} in {path.parent}")
    return path
