import os
import sys

import pytest

from spherical_robot import build

# `pytest --sanitize` runs the session against the AddressSanitizer + UBSan build of both
# FMUs. The runtimes must be loaded before the interpreter starts, so the option re-executes
# pytest under build.sanitizer_env(); any sanitizer report then aborts the run.


def pytest_addoption(parser):
    parser.addoption("--sanitize", action="store_true",
                     help="test the AddressSanitizer/UBSan build of the FMUs (pytest re-executes "
                          "itself with the sanitizer runtimes preloaded)")


def _runtimes_preloaded() -> bool:
    return "libasan" in os.environ.get("LD_PRELOAD", "")


def pytest_configure(config):
    if not config.getoption("--sanitize") or _runtimes_preloaded():
        return
    # the captured file descriptors would swallow the new process's output
    capture = config.pluginmanager.getplugin("capturemanager")
    if capture is not None:
        capture.stop_global_capturing()
    sys.stdout.flush()
    sys.stderr.flush()
    args = [sys.executable, "-m", "pytest", *config.invocation_params.args]
    os.chdir(config.invocation_params.dir)
    os.execve(sys.executable, args, build.sanitizer_env())


@pytest.fixture(scope="session")
def sanitized(request) -> bool:
    """True when the session runs against the sanitizer build (`pytest --sanitize`)."""
    return bool(request.config.getoption("--sanitize"))


@pytest.fixture(scope="session")
def sanitizer_build(tmp_path_factory):
    """Both FMUs and the C drivers compiled with -fsanitize=address,undefined, built once
    per session for every test that needs them."""
    out = tmp_path_factory.mktemp("sanitized")
    fmus = build.build(out, sanitize=True)
    return {"fmus": fmus["paper"], "all": fmus, "dir": out, "cmake": out / "cmake-build"}


@pytest.fixture(scope="session")
def fmus(request, sanitized, tmp_path_factory):
    """Both FMUs, built once per test session from the sources in fmu_src/ (the sanitizer
    build under --sanitize)."""
    if sanitized:
        return request.getfixturevalue("sanitizer_build")["fmus"]
    return build.build(tmp_path_factory.mktemp("fmus"))["paper"]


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


@pytest.fixture(scope="session")
def free_yoke_fmu3(fmus):
    """The free-yoke model's FMI 3.0 FMU: build.build writes every model's beside the paper's
    (the sanitizer build's under --sanitize)."""
    from spherical_robot.codegen import interface
    path = fmus[3].parent / f"{interface.FREE_YOKE.identifier}.fmu"
    assert path.is_file(), path
    return path
