import os

import pytest

from spherical_robot import build

# SR_SANITIZE=1: the session tests the AddressSanitizer/UBSan build instead
# (run through build.sanitizer_env(), which preloads the runtimes).
SANITIZED = os.environ.get("SR_SANITIZE") == "1"


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    """Both FMUs, built once per test session from the sources in fmu_src/."""
    return build.build(tmp_path_factory.mktemp("fmus"), sanitize=SANITIZED)


@pytest.fixture(scope="session")
def fmu2(fmus):
    return fmus[2]


@pytest.fixture(scope="session")
def fmu3(fmus):
    return fmus[3]


@pytest.fixture(scope="session")
def cmake_build(fmus):
    """The CMake folder of the session's build: the libraries and the C drivers."""
    return fmus[3].parent.parent / "cmake-build"
