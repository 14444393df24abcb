"""The package as a user installs it: the sdist, a wheel built from that sdist, installed
without extras into a fresh virtual environment, and run from a folder outside the
checkout. This is what `pip install .` gives; it fails if a file that `build`, `simulate`
or `crosscheck` needs is left out of the package, if a path points into the checkout, or
if a runtime import needs SymPy (the fresh environment has none).

The installer is uv where the test extra brought it (.ci/run): the same files from the
wheel's same metadata, in about 2 s from its cache where pip takes 40-60 s to unpack every
dependency again. Without uv, pip."""
import importlib.util
import subprocess
import sys
import tarfile
import venv
import zipfile
from pathlib import Path

import pytest

from spherical_robot.codegen import variables

REPO = Path(__file__).resolve().parent.parent
# one xdist worker runs this file: the sdist and the wheel are built once
pytestmark = pytest.mark.xdist_group("wheel")
# the user's top-level folders and where the package puts them
PACKAGE_FOLDERS = {"fmu_src": "spherical_robot/fmu_src", "mujoco_model": "spherical_robot/mujoco_model",
                   "fmu_src/codegen": "spherical_robot/codegen", "validation": "spherical_robot"}


def _run(cmd, cwd, timeout=900, env=None):
    proc = subprocess.run([str(c) for c in cmd], cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env)
    assert proc.returncode == 0, f"{' '.join(map(str, cmd))} failed ({proc.returncode}):\n" \
                                 f"{proc.stdout[-4000:]}\n{proc.stderr[-4000:]}"
    return proc.stdout


def _uv():
    """The uv binary of the test extra, or None."""
    if importlib.util.find_spec("uv") is None:
        return None
    import uv
    return uv.find_uv_bin()


def _tracked(folder):
    out = subprocess.run(["git", "ls-files", folder], cwd=REPO, capture_output=True, text=True)
    if out.returncode != 0:
        pytest.skip("not a git checkout: cannot list the tracked files")
    return [Path(p) for p in out.stdout.split()]


def _in_wheel(path: Path) -> str:
    """Where a tracked file lands in the wheel (the longest mapped folder wins)."""
    for folder in sorted(PACKAGE_FOLDERS, key=len, reverse=True):
        if path.is_relative_to(folder):
            return f"{PACKAGE_FOLDERS[folder]}/{path.relative_to(folder).as_posix()}"
    raise AssertionError(f"{path} is in no packaged folder")


@pytest.fixture(scope="module")
def dist(tmp_path_factory):
    out = tmp_path_factory.mktemp("dist")
    # `python -m build` makes the sdist, then the wheel from the unpacked sdist
    installer = ["--installer", "uv"] if _uv() else []     # of the isolated build environment
    _run([sys.executable, "-m", "build", *installer, "--outdir", out, REPO], cwd=REPO)
    (wheel,), (sdist,) = out.glob("*.whl"), out.glob("*.tar.gz")
    return wheel, sdist


@pytest.mark.slow
def test_wheel_and_sdist_carry_every_tracked_source_file(dist):
    wheel, sdist = dist
    names = set(zipfile.ZipFile(wheel).namelist())
    for folder in ("fmu_src", "mujoco_model", "validation"):
        for path in _tracked(folder):
            assert _in_wheel(path) in names, f"{path} is missing from the wheel"
    with tarfile.open(sdist) as tar:
        top = tar.getnames()[0].split("/")[0]
        sdist_names = set(tar.getnames())
    for path in _tracked("fmu_src") + _tracked("mujoco_model") + _tracked("validation"):
        assert f"{top}/{path.as_posix()}" in sdist_names, f"{path} is missing from the sdist"


@pytest.mark.slow
def test_installed_wheel_builds_simulates_and_crosschecks_outside_the_checkout(dist, tmp_path, bare_env):
    """On a machine with Python alone: the commands run with every compiler, linker, binutil,
    make, ninja and CMake hidden from PATH (conftest.bare_env), so the build takes CMake,
    Ninja and zig's compiler from the packages the wheel depends on."""
    wheel, _ = dist
    env_dir = tmp_path / "venv"
    py = env_dir / "bin" / "python"
    if uv := _uv():
        _run([uv, "venv", "-q", "--python", sys.executable, env_dir], cwd=tmp_path)
        _run([uv, "pip", "install", "-q", "--python", py, wheel], cwd=tmp_path)
    else:
        venv.create(env_dir, with_pip=True)
        # no bytecode compiled ahead (pip's default compiles every dependency, about half of
        # the install's time here): what runs compiles on import, and the files are the same
        _run([py, "-m", "pip", "install", "-q", "--no-compile", wheel], cwd=tmp_path)
    work = tmp_path / "user"
    work.mkdir()
    cli = env_dir / "bin" / "spherical-robot"
    version = _run([cli, "--version"], cwd=work)
    assert version.startswith("spherical-robot ")
    assert _run([py, "-m", "spherical_robot", "--version"], cwd=work) == version
    # nothing at runtime imports SymPy, and it is not installed without the [dev] extra
    probe = ("import sys, spherical_robot.cli, spherical_robot.crosscheck, spherical_robot.fmu.build;"
             "import importlib.util; print(importlib.util.find_spec('sympy') is None, 'sympy' in sys.modules,"
             " spherical_robot.fmu.build.FMU_SRC)")
    no_sympy, imported, src = _run([py, "-c", probe], cwd=work).split()
    assert (no_sympy, imported) == ("True", "False")
    assert Path(src).is_relative_to(env_dir), f"the C sources come from {src}, not the installed package"

    bare = bare_env
    _run([cli, "build", "--out", "fmus"], cwd=work, env=bare)
    assert "/zig/cc" in (work / "fmus" / "cmake-build" / "CMakeCache.txt").read_text()
    for m in variables.FMUS.values():       # every FMU of the table, the controller too
        for v in (2, 3):
            assert (work / "fmus" / f"fmi{v}" / f"{m.identifier}.fmu").is_file(), m.identifier
    _run([cli, "simulate", "--scenario", "straight", "--fmu", "fmus/fmi3/SphericalRobot.fmu",
          "--out", "sim"], cwd=work, env=bare)
    rows = (work / "sim" / "straight.csv").read_text().splitlines()
    assert rows[0].startswith("time,") and len(rows) == 502  # header + 5 s at 10 ms
    _run([cli, "crosscheck", "--scenario", "rocking", "--fmu", "fmus/fmi3/SphericalRobot.fmu",
          "--out", "cc"], cwd=work, env=bare)
    assert (work / "cc" / "metrics.json").is_file()
    assert (work / "cc" / "crosscheck.rrd").is_file()
