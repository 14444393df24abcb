"""A machine with Python and nothing else (fmu/toolchain.py): with every compiler, linker, make,
ninja and CMake hidden from PATH, the build takes CMake and Ninja from their Python packages and
the C compiler from ziglang, and the FMUs it builds give the system gcc's trajectories bit for
bit (every scenario, both robots, FMI 2 and 3, Co-Simulation and Model Exchange through FMPy)."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from spherical_robot.codegen import variables
from spherical_robot.engines import fmu as fmu_engine
from spherical_robot.fmu import glibc_baseline, toolchain
from spherical_robot.model.scenarios import SCENARIOS

# one xdist worker builds with zig (its first build fills zig's cache for the target)
pytestmark = pytest.mark.xdist_group("zig-build")


def test_the_tools_are_the_system_s_where_it_has_them(bare_path, monkeypatch, tmp_path):
    tools = toolchain.host(tmp_path)
    if shutil.which("make") and shutil.which("gcc"):
        assert (tools.generator, tools.compiler) == ("Unix Makefiles", shutil.which("cc") or shutil.which("gcc"))
    monkeypatch.setenv("PATH", bare_path)
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.delenv("CMAKE_GENERATOR", raising=False)
    assert shutil.which("cmake") is None and shutil.which("gcc") is None and shutil.which("make") is None
    tools = toolchain.host(tmp_path)
    assert tools.generator == "Ninja" and tools.compiler.startswith("zig cc x86_64-linux-gnu.2.17")
    assert tools.cmake.endswith("cmake") and os.access(tools.cmake, os.X_OK)
    wrapper = (tmp_path / "zig" / "cc").read_text()
    assert "-target x86_64-linux-gnu.2.17 -ffp-contract=off" in wrapper
    # CC forces either
    monkeypatch.setenv("CC", "zig")
    assert toolchain.compiler_choice() == "zig" and "CC" not in toolchain.environment()
    monkeypatch.setenv("CC", "/usr/bin/gcc")
    assert toolchain.compiler_choice() == "system" and toolchain.host(tmp_path).compiler == "/usr/bin/gcc"


@pytest.fixture(scope="module")
def zig_fmus(bare_path, tmp_path_factory):
    """`spherical-robot build` with the build's tools hidden: what a Python-only machine gets."""
    out = tmp_path_factory.mktemp("zig-build")
    env = {k: v for k, v in os.environ.items() if k not in ("CC", "CMAKE_GENERATOR")} | {"PATH": bare_path}
    proc = subprocess.run([sys.executable, "-m", "spherical_robot", "build", "--out", str(out)], env=env,
                          capture_output=True, text=True, timeout=1200)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    cache = (out / "cmake-build" / "CMakeCache.txt").read_text()
    assert "CMAKE_GENERATOR:INTERNAL=Ninja" in cache and "/zig/cc" in cache
    return {(p.parent.name, p.stem): p for p in out.glob("fmi*/*.fmu")}


def test_zig_s_binaries_need_glibc_2_17_and_libc_and_libm_only(zig_fmus):
    """The build could not check (no readelf on a machine without binutils): this test does."""
    libraries = sorted((next(iter(zig_fmus.values())).parent.parent / "cmake-build").glob("fmi*/*.so"))
    assert len(libraries) == 2 * len(variables.FMUS)
    glibc_baseline.check(libraries)


@pytest.mark.slow
@pytest.mark.parametrize("key", list(variables.MODELS))
def test_zig_s_fmus_give_gcc_s_trajectories_bit_for_bit(zig_fmus, all_fmus, key):
    ident = variables.MODELS[key].identifier
    for version in (2, 3):
        zig = zig_fmus[f"fmi{version}", ident]
        for scenario in SCENARIOS.values():
            runs = [fmu_engine.simulate_cs(path, scenario, {"rtol": 1e-8}, step=0.01)
                    for path in (all_fmus[key][version], zig)]
            for name in runs[0].signals:
                assert np.array_equal(runs[0][name], runs[1][name]), (key, version, scenario.name, "CS", name)
            runs = [fmu_engine.simulate_me(path, scenario, {}, output_interval=0.01)
                    for path in (all_fmus[key][version], zig)]
            for name in runs[0].signals:
                assert np.array_equal(runs[0][name], runs[1][name]), (key, version, scenario.name, "ME", name)
