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
def zig_build(bare_env, tmp_path_factory):
    """`spherical-robot build --platforms all` with the build's tools hidden: what a Python-only
    machine gets, CMake and Ninja from their packages and zig's cc for the host, x86_64-windows-gnu
    and aarch64-linux-gnu.2.17 (one build for the tests below: the host's is theirs too)."""
    out = tmp_path_factory.mktemp("zig-build")
    proc = subprocess.run([sys.executable, "-m", "spherical_robot", "build", "--platforms", "all", "--out", str(out)],
                          env=bare_env, capture_output=True, text=True, timeout=1800)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    # every platform's compiler is zig's wrapper (the host's zig/cc, a cross build's zig-cross/cc)
    for folder, wrapper in (("cmake-build", "/zig/cc"), ("cmake-build-x86_64-windows", "/zig-cross/cc"),
                            ("cmake-build-aarch64-linux", "/zig-cross/cc")):
        cache = (out / folder / "CMakeCache.txt").read_text()
        assert "CMAKE_GENERATOR:INTERNAL=Ninja" in cache and wrapper in cache, (folder, wrapper)
    return out


@pytest.fixture(scope="module")
def zig_fmus(zig_build):
    return {(p.parent.name, p.stem): p for p in zig_build.glob("fmi*/*.fmu")}


@pytest.mark.slow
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


def _master(cmd, args, env=None):
    proc = subprocess.run(cmd + args, capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, f"{' '.join(cmd)} exited with {proc.returncode}: {proc.stderr[-2000:]}"
    return proc.stdout


@pytest.mark.slow
def test_zig_builds_every_platform_and_its_binaries_run_the_manoeuvre_as_gcc_s(zig_build, tmp_path, cmake_build):
    """`build --platforms all` on a Python-only machine (zig_build: no MinGW-w64, no aarch64 GCC):
    the turning manoeuvre through sr_run of each platform (wine, qemu-user) against the gcc-built
    x86_64 Linux binary: aarch64 bit for bit, Windows within 1e-10 of each output's range (its
    C runtime's libm is the UCRT's, not glibc's). The DLLs import KERNEL32 and the UCRT only."""
    from conftest import missing_tool, wine_program
    from spherical_robot.engines import native
    from spherical_robot.fmu import build
    wine = wine_program()
    if wine is None or shutil.which("qemu-aarch64") is None or shutil.which("objdump") is None:
        missing_tool("running zig's cross binaries needs wine64, qemu-user and binutils: apt-get install wine64 qemu-user")
    wine_env = dict(os.environ, WINEPREFIX=str(tmp_path / "wineprefix"), WINEDEBUG="-all")
    win, arm = zig_build / "cmake-build-x86_64-windows", zig_build / "cmake-build-aarch64-linux"
    for key, model in variables.MODELS.items():
        ident = model.identifier
        dll = win / "fmi3" / f"{ident}.dll"
        imports = {line.split(":")[1].strip() for line in subprocess.run(
            ["objdump", "-p", str(dll)], capture_output=True, text=True, check=True).stdout.splitlines()
            if "DLL Name" in line}
        assert "KERNEL32.dll" in imports and all(i == "KERNEL32.dll" or i.startswith("api-ms-win-crt-")
                                                 for i in imports), imports
        args = native.scenario_args(SCENARIOS["turning"], step=0.01, model=key)
        host = _master([str(cmake_build / f"sr_run_{ident}"), str(cmake_build / "fmi3" / f"{ident}.so")], args)
        aarch64 = _master([*build.PLATFORMS["aarch64-linux"].wrapper, str(arm / f"sr_run_{ident}"),
                           str(arm / "fmi3" / f"{ident}.so")], args)
        assert aarch64 == host, f"{ident}: zig's aarch64 binary differs from gcc's x86_64 one"
        windows = _master([wine, str(win / f"sr_run_{ident}.exe"), "Z:" + str(dll).replace("/", "\\")], args,
                          wine_env)
        ref, run = (np.loadtxt(t.splitlines()[1:], delimiter=",") for t in (host, windows))
        assert run.shape == ref.shape == (3001, len(host.splitlines()[0].split(",")))
        worst = float(np.max(np.abs(run - ref) / np.maximum(np.max(np.abs(ref), axis=0), 1e-300)))
        print(f"{ident}: zig's x86_64-windows binary within {worst:.2g} of gcc's x86_64-linux one")
        assert worst <= 1e-10
