"""The FMUs with every platform (`build --platforms all`): Windows x86_64 DLLs from
MinGW-w64 and aarch64 Linux libraries from the cross GCC, checked with objdump (exports,
imports), `fmpy validate` and run through the turning manoeuvre by sr_run, the portable C
master cross-built with them, under wine (win64) and qemu-user (aarch64). aarch64 must
match x86_64-linux bit for bit (-std=c99: no floating-point contraction); win64 within
1e-10 relative (MinGW's libm is not glibc's). The tests of a platform skip, saying which
Debian package to install, where its cross compiler (or the runner) is absent; .ci/run
installs them all."""
import os
import re
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import MODELS, missing_tool, wine_program
from fmpy.validation import validate_fmu

from spherical_robot.fmu import build
from spherical_robot.model import scenarios
from spherical_robot.codegen import variables
from spherical_robot.engines import native

CROSS = [p for p in build.PLATFORMS if p != build.HOST]
WINDOWS, AARCH64 = "x86_64-windows", "aarch64-linux"
# what every Windows has: the C runtime (msvcrt, or the UCRT through its api sets) and KERNEL32
WINDOWS_DLLS = re.compile(r"(kernel32|msvcrt|ucrtbase|api-ms-win-crt-[a-z0-9-]+)\.dll", re.I)
RUNNER_PACKAGE = {WINDOWS: "wine64", AARCH64: "qemu-user"}
# the archive checks take every FMU; the manoeuvre runs (sr_run) are the robots' (MODELS)
EVERY_FMU = tuple(variables.FMUS.values())
# the tests of the cross build: one xdist worker runs them (the build and the wine prefix once)
CROSS_BUILD = pytest.mark.xdist_group("cross-build")


def _declared_functions(version):
    header = (build.fmi_headers_dir() / f"fmi{version}Functions.h").read_text()
    return set(re.findall(rf"FMI{version}_Export\s+fmi{version}\w+TYPE\s+(fmi{version}\w+)\s*;", header))


def _require(platform):
    why = build.missing_toolchain(platform)
    if why:
        missing_tool(why)


# cross_build: the session's build with every platform (conftest.py)


def _extract(fmu, platform, version, model, tmp_path) -> Path:
    p = build.PLATFORMS[platform]
    name = f"binaries/{p.folders[version]}/{model.identifier}{p.suffix}"
    with zipfile.ZipFile(fmu) as z:
        z.extract(name, tmp_path)
    return tmp_path / name


def _objdump(platform):
    triple = {WINDOWS: "x86_64-w64-mingw32", AARCH64: "aarch64-linux-gnu"}[platform]
    return shutil.which(f"{triple}-objdump") or "objdump"


def _dll_exports_and_imports(dll: Path):
    text = subprocess.run([_objdump(WINDOWS), "-p", str(dll)], capture_output=True, text=True,
                          check=True).stdout
    imports = re.findall(r"DLL Name:\s*(\S+)", text)
    table = text.split("[Ordinal/Name Pointer] Table", 1)[1].split("\n\n", 1)[0]
    exports = set(re.findall(r"\[\s*\d+\]\s+(\S+)", table))
    return exports, imports


@pytest.mark.slow
@pytest.mark.parametrize("model", EVERY_FMU, ids=[m.key for m in EVERY_FMU])
@pytest.mark.parametrize("version", [2, 3])
@CROSS_BUILD
def test_dll_exports_exactly_the_version_s_functions_and_imports_only_windows_dlls(
        cross_build, model, version, tmp_path):
    _require(WINDOWS)
    dll = _extract(cross_build["fmus"][model.key][version], WINDOWS, version, model, tmp_path)
    exports, imports = _dll_exports_and_imports(dll)
    declared = _declared_functions(version)
    assert len(declared) > 40
    assert declared <= exports, f"not exported: {declared - exports}"
    assert exports <= declared, f"exports beyond the standard: {exports - declared}"
    assert imports, "objdump found no imports: the check would be void"
    foreign = [d for d in imports if not WINDOWS_DLLS.fullmatch(d)]
    assert not foreign, f"{dll.name} needs DLLs that Windows does not ship: {foreign}"


@pytest.mark.slow
@pytest.mark.parametrize("model", EVERY_FMU, ids=[m.key for m in EVERY_FMU])
@CROSS_BUILD
def test_aarch64_library_exports_the_fmi3_functions_and_needs_only_libc(cross_build, model, tmp_path):
    _require(AARCH64)
    so = _extract(cross_build["fmus"][model.key][3], AARCH64, 3, model, tmp_path)
    text = subprocess.run([_objdump(AARCH64), "-T", "-p", str(so)], capture_output=True, text=True,
                          check=True).stdout
    assert "elf64-littleaarch64" in text
    exported = {f.split()[-1] for f in text.splitlines() if re.search(r"\.text\s", f)}
    declared = _declared_functions(3)
    assert declared == exported, (declared - exported, exported - declared)
    needed = set(re.findall(r"NEEDED\s+(\S+)", text))
    assert needed <= {"libc.so.6", "libm.so.6"}, needed


@pytest.mark.slow
@pytest.mark.parametrize("model", EVERY_FMU, ids=[m.key for m in EVERY_FMU])
@pytest.mark.parametrize("version", [2, 3])
@CROSS_BUILD
def test_fmpy_validate_passes_on_the_multi_platform_archives(cross_build, model, version):
    fmu = cross_build["fmus"][model.key][version]
    with zipfile.ZipFile(fmu) as z:
        folders = {n.split("/")[1] for n in z.namelist() if n.startswith("binaries/")}
    expected = {p.folders[version] for n, p in build.PLATFORMS.items()
                if version in p.folders and not build.missing_toolchain(n)}
    assert folders == expected
    assert validate_fmu(str(fmu)) == []


@pytest.fixture(scope="session")
def wine_env(tmp_path_factory):
    """A fresh wine prefix for the session (about 3 s to create), wine's own chatter off."""
    return dict(os.environ, WINEPREFIX=str(tmp_path_factory.mktemp("wineprefix")), WINEDEBUG="-all")


def _run_master(platform, cross_build, model, binary, wine_env):
    """sr_run of the platform on `binary` through the paper's 30 s turning manoeuvre at 10 ms
    steps: a (time, outputs...) array."""
    args = native.scenario_args(scenarios.TURNING, step=0.01, model=model.key)
    if platform == build.HOST:
        cmd, env = [str(cross_build["out"] / "cmake-build" / f"sr_run_{model.identifier}"), str(binary)], None
    elif platform == WINDOWS:
        wine = wine_program()
        if wine is None:
            missing_tool(f"running the win64 DLL needs wine: apt-get install {RUNNER_PACKAGE[WINDOWS]}")
        exe = cross_build["out"] / f"cmake-build-{WINDOWS}" / f"sr_run_{model.identifier}.exe"
        cmd, env = [wine, str(exe), "Z:" + str(binary).replace("/", "\\")], wine_env
    else:
        wrapper = build.PLATFORMS[AARCH64].wrapper
        if shutil.which(wrapper[0]) is None:
            missing_tool(f"running the aarch64 library needs {wrapper[0]}: apt-get install {RUNNER_PACKAGE[AARCH64]}")
        exe = cross_build["out"] / f"cmake-build-{AARCH64}" / f"sr_run_{model.identifier}"
        cmd, env = [*wrapper, str(exe), str(binary)], None
    proc = subprocess.run(cmd + args, capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, f"{' '.join(cmd)} exited with {proc.returncode}: {proc.stderr[-3000:]}"
    return proc.stdout


@pytest.mark.slow
@pytest.mark.parametrize("model", MODELS, ids=[m.key for m in MODELS])
@pytest.mark.parametrize("platform", CROSS)
@CROSS_BUILD
def test_the_binary_runs_the_turning_manoeuvre_like_x86_64_linux(cross_build, wine_env, model, platform,
                                                                 tmp_path):
    _require(platform)
    fmu = cross_build["fmus"][model.key][3]
    reference = _run_master(build.HOST, cross_build, model, _extract(fmu, build.HOST, 3, model, tmp_path),
                            wine_env)
    text = _run_master(platform, cross_build, model, _extract(fmu, platform, 3, model, tmp_path), wine_env)
    header = reference.splitlines()[0].split(",")
    assert text.splitlines()[0].split(",") == header and len(header) > 10
    ref = np.loadtxt(reference.splitlines()[1:], delimiter=",")
    run = np.loadtxt(text.splitlines()[1:], delimiter=",")
    assert run.shape == ref.shape == (3001, len(header))
    assert np.all(np.isfinite(run))
    assert ref[-1, header.index("phi")] < -2.0, "the manoeuvre did not turn: the comparison is void"
    # relative to each output's magnitude over the run (outputs pass through zero)
    scale = np.maximum(np.max(np.abs(ref), axis=0), 1e-300)
    worst = float(np.max(np.abs(run - ref) / scale))
    print(f"{model.identifier} on {platform}: max |difference| / max |x86_64-linux value| = {worst:.3g}")
    if platform == AARCH64:
        assert text == reference, f"aarch64 differs from x86_64-linux (worst relative {worst:.3g})"
    else:
        assert worst <= 1e-10


# not slow: the table and the error a missing compiler gives

def test_platforms_option_names_host_all_or_a_list():
    assert build.parse_platforms("host") == (build.HOST,)
    assert build.parse_platforms("all") == tuple(build.PLATFORMS)
    assert build.parse_platforms("aarch64-linux") == (build.HOST, AARCH64)
    with pytest.raises(ValueError, match="unknown platform win32"):
        build.parse_platforms("win32")
    assert 2 not in build.PLATFORMS[AARCH64].folders    # aarch64: FMI 3 only


def test_a_missing_cross_compiler_names_the_debian_package(monkeypatch, tmp_path):
    """Without the cross GCC and without zig (ziglang) nothing can build the platform."""
    from spherical_robot.fmu import toolchain
    monkeypatch.setattr(shutil, "which", lambda name: None)
    monkeypatch.setattr(toolchain, "zig", lambda: None)
    with pytest.raises(build.MissingToolchain, match="apt-get install gcc-mingw-w64-x86-64"):
        build.build(tmp_path, platforms="x86_64-windows")
    assert not (tmp_path / "cmake-build").exists(), "it started building before it found out"
    assert "gcc-aarch64-linux-gnu libc6-dev-arm64-cross" in build.missing_toolchain(AARCH64)
