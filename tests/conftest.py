import fcntl
import hashlib
import json
import os
import shutil
import sys
from pathlib import Path

import fmpy
import pytest

from spherical_robot.fmu import build
from spherical_robot.codegen import variables
from spherical_robot.engines import ecos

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
        return      # an xdist worker (-n) inherits the re-executed controller's environment
    if hasattr(config, "workerinput"):
        raise pytest.UsageError("--sanitize: an xdist worker started without the sanitizer runtimes preloaded")
    # the captured file descriptors would swallow the new process's output
    capture = config.pluginmanager.getplugin("capturemanager")
    if capture is not None:
        capture.stop_global_capturing()
    sys.stdout.flush()
    sys.stderr.flush()
    args = [sys.executable, "-m", "pytest", *config.invocation_params.args]
    os.chdir(config.invocation_params.dir)
    os.execve(sys.executable, args, build.sanitizer_env())


def missing_tool(why: str):
    """A test whose Debian package (cross compiler, wine, qemu-user, libtbb12) is missing
    skips, except where .ci/run installed the packages for the run (it sets
    SR_REQUIRE_TOOLS=1): there the missing tool fails the test."""
    if os.environ.get("SR_REQUIRE_TOOLS") == "1":
        pytest.fail(f"SR_REQUIRE_TOOLS=1 but {why}")
    pytest.skip(why)


@pytest.fixture(scope="session")
def ecospy():
    """The ecospy module (the ecos engine), or a skip (a failure under .ci/run) saying what
    to install."""
    try:
        return ecos.ecospy()
    except ecos.EcosUnavailable as e:
        missing_tool(str(e))


@pytest.fixture(scope="session")
def sanitized(request) -> bool:
    """True when the session runs against the sanitizer build (`pytest --sanitize`)."""
    return bool(request.config.getoption("--sanitize"))


def _sources_key(**options) -> str:
    """A digest of what a build reads: every file of fmu_src/ (path and bytes; no bytecode),
    the FMI headers and the build's options."""
    digest = hashlib.sha256(json.dumps(options, sort_keys=True).encode())
    for root in (build.FMU_SRC, build.fmi_headers_dir()):
        for path in sorted(p for p in Path(root).rglob("*") if p.is_file() and "__pycache__" not in p.parts):
            digest.update(f"{path.relative_to(root)}\0".encode())
            digest.update(path.read_bytes())
    digest.update(fmpy.__version__.encode())
    return digest.hexdigest()[:16]


def _shared_root(tmp_path_factory) -> Path:
    """Where this test session keeps what its xdist workers share: the session's base
    temporary folder (a worker's own is a folder inside it), or SR_BUILD_CACHE where .ci/run
    sets it (then its two passes share one sanitizer build)."""
    if os.environ.get("SR_BUILD_CACHE"):
        root = Path(os.environ["SR_BUILD_CACHE"])
        root.mkdir(parents=True, exist_ok=True)
        return root
    base = tmp_path_factory.getbasetemp()
    return base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base


def shared_build(tmp_path_factory, name: str, **options) -> tuple[Path, dict]:
    """build.build(DIR, **options) once per test session, whichever worker asks first:
    DIR is <shared root>/<name>-<digest of the sources and options>; the others wait on its
    lock and reuse it. Returns (DIR, {model key: {version: FMU path}})."""
    out = _shared_root(tmp_path_factory) / f"{name}-{_sources_key(**options)}"
    done = out / "built.json"
    with open(out.with_suffix(".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)        # released when the file closes
        if not done.is_file():                  # first, or after a failed build: from scratch
            shutil.rmtree(out, ignore_errors=True)
            fmus = build.build(out, **options)
            done.write_text(json.dumps({k: {str(v): str(p) for v, p in f.items()} for k, f in fmus.items()}))
    fmus = {k: {int(v): Path(p) for v, p in f.items()} for k, f in json.loads(done.read_text()).items()}
    return out, fmus


@pytest.fixture(scope="session")
def sanitizer_build(tmp_path_factory):
    """Both FMUs and the C drivers compiled with -fsanitize=address,undefined, built once
    per session (shared by its xdist workers) for every test that needs them."""
    out, fmus = shared_build(tmp_path_factory, "sanitized", sanitize=True)
    return {"fmus": fmus["paper"], "all": fmus, "dir": out, "cmake": out / "cmake-build"}


@pytest.fixture(scope="session")
def all_fmus(request, sanitized, tmp_path_factory):
    """Every model's FMI 2.0 and 3.0 FMUs, {model key: {version: path}}, from one build per
    test session of the sources in fmu_src/ (shared by its xdist workers; the sanitizer
    build under --sanitize); the per-model fixtures below are views of it."""
    if sanitized:
        return request.getfixturevalue("sanitizer_build")["all"]
    return shared_build(tmp_path_factory, "fmus")[1]


@pytest.fixture(scope="session")
def cross_build(tmp_path_factory):
    """Every model's FMUs with every platform whose cross compiler is installed, built once
    (tests/test_cross_platforms.py, tests/test_glibc_baseline.py): {"out": the build folder,
    "fmus": {model key: {version: path}}}; shared by the xdist workers."""
    available = [p for p in build.PLATFORMS if not build.missing_toolchain(p)]
    if available == [build.HOST]:
        missing_tool("; ".join(build.missing_toolchain(p) for p in build.PLATFORMS if p != build.HOST))
    out, fmus = shared_build(tmp_path_factory, "cross", platforms=tuple(available))
    return {"out": out, "fmus": fmus}


@pytest.fixture(scope="session")
def zig() -> list[str]:
    """The command of zig's C compiler driver (`zig cc`, from the ziglang wheel of the test
    extra), or a skip (a failure under .ci/run) saying what to install."""
    try:
        import ziglang
    except ImportError:
        exe = shutil.which("zig")
        if exe is None:
            missing_tool("the test needs zig: pip install ziglang (part of the test extra)")
        return [exe, "cc"]
    return [str(Path(ziglang.__file__).parent / "zig"), "cc"]


@pytest.fixture(scope="session")
def fmu_dir(all_fmus):
    """The session build's folder, as `build --out DIR` writes it (what --fmu-dir takes)."""
    return all_fmus["paper"][3].parent.parent


@pytest.fixture
def build_calls(fmu_dir, monkeypatch):
    """build.build replaced by a copy of the session's build into the folder asked for, for the
    tests of a command's build-it-yourself path (the build itself is every other test's): the
    list of (folder, options) it was called with."""
    calls = []

    def copy_of_the_session_build(out, **options):
        calls.append((Path(out), options))
        shutil.copytree(fmu_dir, out)
        return {key: {v: Path(out) / f"fmi{v}" / f"{m.identifier}.fmu" for v in (2, 3)}
                for key, m in variables.FMUS.items()}
    monkeypatch.setattr(build, "build", copy_of_the_session_build)
    return calls


@pytest.fixture(scope="session")
def fmus(all_fmus):
    """The paper's FMUs {version: path}: for what only the paper's model claims."""
    return all_fmus["paper"]


@pytest.fixture(scope="session")
def free_yoke_fmus(all_fmus):
    """The free-yoke model's FMUs (SphericalRobotFreeYoke), {2: path, 3: path}."""
    return all_fmus["free_yoke"]


# A test that asks for `model` (or `model_fmus`) runs once per robot model (variables.MODELS:
# the FMUs whose role is "robot"); one that asks for `fmu_model` (or `every_fmus`) once per FMU,
# the controller included. A test whose parameters depend on the model parametrizes "model"
# itself with model_params().
MODELS = tuple(variables.MODELS.values())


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
def model(request) -> variables.Model:
    """Each model of the variable table (variables.Model), one test per model."""
    return request.param


@pytest.fixture
def model_fmus(all_fmus, model):
    """The FMUs of the test's model, {version: path}."""
    return all_fmus[model.key]


@pytest.fixture(params=[pytest.param(m, id=m.key) for m in variables.FMUS.values()])
def fmu_model(request) -> variables.Model:
    """Each FMU the project builds (the robots and the controller), one test per FMU: for what
    every FMU must do whatever its role."""
    return request.param


@pytest.fixture
def every_fmus(all_fmus, fmu_model):
    """The FMUs of the test's fmu_model, {version: path}."""
    return all_fmus[fmu_model.key]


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


# The validation report over every scenario and model (`spherical-robot report`): the one run
# of each cross-check that tests/test_crosscheck.py (each model's turning bar, every scenario,
# the outputs, the recording) and tests/test_report.py (the whole report passes) look at. Its
# tests are the xdist group "validation-report", so that one worker runs it, once.
@pytest.fixture(scope="session")
def validation_report(fmu_dir, tmp_path_factory):
    """(exit status, folder) of `spherical-robot report --out DIR --fmu-dir FMU_DIR`: every
    scenario for every robot model, each run by crosscheck.check() into DIR/<model>/<scenario>/
    (what `crosscheck --scenario S --out DIR/<model>/<scenario>` writes), then the verdict
    table and validation.rrd."""
    from spherical_robot import cli
    out = tmp_path_factory.mktemp("validation_report")
    return cli.main(["report", "--out", str(out), "--fmu-dir", str(fmu_dir)]), out


# What a machine with Python and nothing else lacks (issue 31): every compiler, assembler,
# linker and binutil, make, ninja and CMake, by name (cross compilers and their binutils by prefix)
BUILD_TOOLS = ("cc", "c89", "c99", "gcc", "g++", "c++", "cpp", "clang", "ld", "as", "ar", "ranlib", "nm",
               "objdump", "readelf", "strip", "make", "gmake", "ninja", "cmake", "ccmake", "ctest", "cpack",
               "tcc", "zig", "python-zig")
BUILD_TOOL_PREFIXES = ("gcc-", "g++-", "cpp-", "clang-", "ld.", "x86_64-linux-gnu-", "aarch64-linux-gnu-",
                       "x86_64-w64-mingw32-", "i686-w64-mingw32-")


def hidden_build_tools(name: str) -> bool:
    return name in BUILD_TOOLS or name.startswith(BUILD_TOOL_PREFIXES)


@pytest.fixture(scope="session")
def bare_path(tmp_path_factory):
    """A PATH of one folder of links to every program on today's PATH but the build's tools
    (hidden_build_tools): a machine with Python and nothing else."""
    folder = tmp_path_factory.mktemp("bare-path")
    for directory in os.environ.get("PATH", "").split(os.pathsep):
        d = Path(directory)
        if not d.is_dir():
            continue
        for program in d.iterdir():
            link = folder / program.name
            if hidden_build_tools(program.name) or link.exists() or not os.access(program, os.X_OK):
                continue
            link.symlink_to(program)
    return str(folder)


def wine_program() -> str | None:
    """wine (or wine64) as Debian installs it: on PATH, or only in /usr/lib/wine."""
    return (shutil.which("wine") or shutil.which("wine64")
            or next((p for p in ("/usr/lib/wine/wine64", "/usr/lib/wine/wine") if os.access(p, os.X_OK)), None))


@pytest.fixture(scope="session")
def bare_env(bare_path):
    """The environment of a machine with Python alone: bare_path as PATH, no CC or CMAKE_GENERATOR."""
    return {k: v for k, v in os.environ.items() if k not in ("CC", "CMAKE_GENERATOR")} | {"PATH": bare_path}
