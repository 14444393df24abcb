import os
import sys

import pytest

from spherical_robot import build
from spherical_robot.codegen import interface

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
def all_fmus(request, sanitized, tmp_path_factory):
    """Every model's FMI 2.0 and 3.0 FMUs, {model key: {version: path}}, from one build per
    test session of the sources in fmu_src/ (the sanitizer build under --sanitize); the
    per-model fixtures below are views of it."""
    if sanitized:
        return request.getfixturevalue("sanitizer_build")["all"]
    return build.build(tmp_path_factory.mktemp("fmus"))


@pytest.fixture(scope="session")
def fmu_dir(all_fmus):
    """The session build's folder, as `build --out DIR` writes it (what --fmu-dir takes)."""
    return all_fmus["paper"][3].parent.parent


@pytest.fixture(scope="session")
def fmus(all_fmus):
    """The paper's FMUs {version: path}: for what only the paper's model claims."""
    return all_fmus["paper"]


@pytest.fixture(scope="session")
def free_yoke_fmus(all_fmus):
    """The free-yoke model's FMUs (SphericalRobotFreeYoke), {2: path, 3: path}."""
    return all_fmus["free_yoke"]


# A test that asks for `model` (or `model_fmus`) runs once per model; a test whose
# parameters depend on the model parametrizes "model" itself with model_params().
MODELS = tuple(interface.MODELS.values())


def _id(value) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def model_params(cases_of=None, where=None, slow=()) -> list:
    """pytest params over every model (where(model) is true, if given): (model,) or, with
    cases_of(model) -> [case, ...], (model, *case) for each case of each model. A case is
    a tuple of arguments or a pytest.param with an id; the ids start with the model's key.
    The models whose keys are in slow are marked slow (without cases_of)."""
    models = [m for m in MODELS if where is None or where(m)]
    assert models, "no model is selected: the tests would be void"
    if cases_of is None:
        return [pytest.param(m, id=m.key, marks=[pytest.mark.slow] if m.key in slow else [])
                for m in models]
    params = []
    for m in models:
        for case in cases_of(m):
            if not hasattr(case, "values"):
                case = pytest.param(*case, id="-".join(map(_id, case)))
            params.append(pytest.param(m, *case.values, marks=case.marks, id=f"{m.key}-{case.id}"))
    return params


@pytest.fixture(params=model_params())
def model(request) -> interface.Model:
    """Each model of the variable table (interface.Model), one test per model."""
    return request.param


@pytest.fixture
def model_fmus(all_fmus, model):
    """The FMUs of the test's model, {version: path}."""
    return all_fmus[model.key]


@pytest.fixture(scope="session")
def fmu2(fmus):
    return fmus[2]


@pytest.fixture(scope="session")
def fmu3(fmus):
    return fmus[3]


@pytest.fixture(scope="session")
def cmake_build(all_fmus):
    """The CMake folder of the session's build: every model's libraries and C drivers."""
    return all_fmus["paper"][3].parent.parent / "cmake-build"
