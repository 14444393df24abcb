"""Build the FMI 2.0 and FMI 3.0 FMUs of every model: CMake for the binaries, then the archives.

Each archive holds modelDescription.xml, the binaries of the platforms asked for
(PLATFORMS: the x86_64 Linux host always; Windows x86_64 and Linux aarch64
cross-compiled with the toolchain files in fmu_src/toolchains/), the C sources (a
source FMU: `fmpy compile` rebuilds it) and, for FMI 3.0, buildDescription.xml;
and what a tool expects besides: the generated documentation, the licence text
and an icon drawn from the model's geometry (icon.py).
The models are the variable table's (codegen/variables.py, FMUS): the robots
SphericalRobot, the paper's, and SphericalRobotFreeYoke, whose yoke may pitch, and
SphericalRobotController, the heading controller (Co-Simulation only).
"""
from __future__ import annotations

import os
import platform
import re
import shutil
import subprocess
import zipfile
from dataclasses import dataclass
from pathlib import Path

import fmpy

from . import glibc_baseline, icon, resources, toolchain
from ..codegen import variables  # the variable table: one source of truth

FMU_SRC = resources.fmu_src()


@dataclass(frozen=True)
class Platform:
    """One platform the FMUs can carry a binary for."""
    name: str                   # the FMI 3.0 platform tuple, also the --platforms name
    folders: dict               # {FMI version: binaries/<folder>}; a version left out gets none
    suffix: str                 # of the shared library
    toolchain: str | None       # fmu_src/toolchains/<file>; None: the host compiler
    compiler: str | None        # the cross compiler the toolchain file looks for
    packages: tuple = ()        # the Debian packages that provide it
    sysroot_file: str | None = None   # a file of the target's C library (its -dev package)
    wrapper: tuple = ()         # how this machine runs the target's programs (tests)
    zig: tuple | None = None    # (zig's target, CMake's system, processor) where the cross GCC is missing


HOST = "x86_64-linux"
# The one table of platforms. FMI 2 has no aarch64 platform name that importers look for:
# aarch64 goes in the FMI 3 FMU only.
PLATFORMS = {p.name: p for p in (
    Platform(HOST, {2: "linux64", 3: "x86_64-linux"}, ".so", None, None),
    Platform("x86_64-windows", {2: "win64", 3: "x86_64-windows"}, ".dll", "mingw-w64-x86_64.cmake",
             "x86_64-w64-mingw32-gcc", ("gcc-mingw-w64-x86-64",), wrapper=("wine",),
             zig=("x86_64-windows-gnu", "Windows", "x86_64")),
    Platform("aarch64-linux", {3: "aarch64-linux"}, ".so", "aarch64-linux-gnu.cmake",
             "aarch64-linux-gnu-gcc", ("gcc-aarch64-linux-gnu", "libc6-dev-arm64-cross"),
             sysroot_file="/usr/aarch64-linux-gnu/include/stdio.h",
             wrapper=("qemu-aarch64", "-L", "/usr/aarch64-linux-gnu"),
             zig=("aarch64-linux-gnu.2.17", "Linux", "aarch64")),
)}
BINARY_DIR = PLATFORMS[HOST].folders   # the host's folders (FMI 2 linux64, FMI 3 x86_64-linux)


class MissingToolchain(RuntimeError):
    """A cross compiler (or its C library) is not installed; the message names the Debian packages."""


class BuildFailed(RuntimeError):
    """CMake's configure or build step exited non-zero; the message names the step and the folder."""


def parse_platforms(text: str) -> tuple[str, ...]:
    """--platforms: host, all, or a comma-separated list of PLATFORMS names; the host is
    always built (the drivers and the tests run its binaries)."""
    names = list(PLATFORMS) if text == "all" else [n.strip() for n in text.split(",") if n.strip()]
    names = [HOST if n == "host" else n for n in names]
    unknown = [n for n in names if n not in PLATFORMS]
    if unknown:
        raise ValueError(f"unknown platform {', '.join(unknown)}: expected host, all or a "
                         f"comma-separated list of {', '.join(PLATFORMS)}")
    return tuple(p for p in PLATFORMS if p == HOST or p in names)


def _missing_cross_gcc(p: Platform) -> str | None:
    install = f"apt-get install {' '.join(p.packages)}"
    if shutil.which(p.compiler) is None:
        return f"building for {p.name} needs the cross compiler {p.compiler}: {install}"
    if p.sysroot_file and not Path(p.sysroot_file).exists():
        return f"building for {p.name} needs the target's C library ({p.sysroot_file}): {install}"
    return None


def cross_compiler(name: str) -> str | None:
    """What builds the platform here: "gcc" (its cross GCC, where installed and CC is not zig),
    "zig" (zig's cc for its target, from the ziglang package), None for the host's own build."""
    p = PLATFORMS[name]
    if p.compiler is None:
        return None
    if toolchain.compiler_choice() != toolchain.ZIG and _missing_cross_gcc(p) is None:
        return "gcc"
    return "zig" if p.zig and toolchain.zig() else "gcc"


def missing_toolchain(name: str) -> str | None:
    """Why the platform cannot be built here (naming the Debian packages to install, or
    ziglang), or None: its cross GCC where it is installed, else zig's."""
    p = PLATFORMS[name]
    if cross_compiler(name) != "gcc":
        return None
    why = _missing_cross_gcc(p)
    return f"{why} (or pip install ziglang)" if why and p.zig else why


def build_cross(name: str, build_dir: Path, *, quiet: bool = True) -> dict[str, dict[int, Path]]:
    """Cross-compile every model's binaries (and sr_run) for a platform of PLATFORMS with its
    toolchain file; returns {model key: {version: library path}} for the versions it ships in."""
    p = PLATFORMS[name]
    why = missing_toolchain(name)
    if why:
        raise MissingToolchain(why)
    build_dir.mkdir(parents=True, exist_ok=True)
    if cross_compiler(name) == "zig":
        target = toolchain.zig_cross(build_dir, *p.zig, FMU_SRC / "toolchains" / "zig.cmake")
    else:
        target = [f"-DCMAKE_TOOLCHAIN_FILE={FMU_SRC / 'toolchains' / p.toolchain}"]
    _cmake(build_dir, ["-DCMAKE_BUILD_TYPE=Release", *target], quiet, cross=True)
    return {m.key: {v: build_dir / f"fmi{v}" / f"{m.identifier}{p.suffix}" for v in p.folders}
            for m in variables.FMUS.values()}


def _cmake(build_dir: Path, options: list[str], quiet: bool, cross: bool = False) -> None:
    """Configure and build fmu_src into build_dir with the tools toolchain finds: the host's
    compiler, or for a cross build the generator alone (its compiler is in its options: its
    toolchain file or zig's wrappers)."""
    configure = toolchain.generator()[1] if cross else list(toolchain.host(build_dir).configure)
    cmake = toolchain.cmake()
    out = subprocess.DEVNULL if quiet else None
    env = toolchain.environment()
    _forget_other_sources(Path(build_dir))
    steps = (("configure", [cmake, "-S", str(FMU_SRC), "-B", str(build_dir), *configure,
                            f"-DFMI_HEADERS_DIR={fmi_headers_dir()}", *options]),
             ("build", [cmake, "--build", str(build_dir), "-j", str(os.cpu_count() or 2)]))
    for step, cmd in steps:
        if subprocess.run(cmd, stdout=out, env=env).returncode != 0:
            raise BuildFailed(f"CMake's {step} step in {build_dir} failed (its errors are above"
                              f"{'; --verbose shows its whole output' if quiet else ''})")


def _forget_other_sources(build_dir: Path) -> None:
    """A build folder CMake configured from other sources (another checkout's or installation's
    fmu_src: an --out folder used again after a reinstall) is configured afresh: CMake refuses
    to reuse its cache, and the folder is the build's own."""
    cache = build_dir / "CMakeCache.txt"
    if not cache.is_file():
        return
    found = re.search(r"^CMAKE_HOME_DIRECTORY:INTERNAL=(.*)$", cache.read_text(errors="replace"), re.M)
    if found and Path(found.group(1)).resolve() != Path(FMU_SRC).resolve():
        cache.unlink()
        shutil.rmtree(build_dir / "CMakeFiles", ignore_errors=True)


def fmi_headers_dir() -> Path:
    """The FMI 2.0/3.0 headers shipped in the fmpy wheel."""
    return Path(fmpy.__file__).parent / "c-code"


def build_binaries(build_dir: Path, *, sanitize: bool = False, build_type: str = "Release",
                   quiet: bool = True) -> dict[str, dict[int, Path]]:
    """Configure and build every model's shared libraries and C drivers
    (fmu_src/drivers/, see engines/native.py); returns {model key: {version: library path}}."""
    if platform.system() != "Linux" or platform.machine() != "x86_64":
        raise RuntimeError(f"building is supported on x86_64 Linux only, not "
                           f"{platform.system()} {platform.machine()}")
    build_dir.mkdir(parents=True, exist_ok=True)
    if sanitize and toolchain.compiler_choice() == toolchain.ZIG:
        raise MissingToolchain("the sanitizer build needs gcc and its AddressSanitizer runtime (apt-get install "
                               "gcc); zig's compiler builds the FMUs, not that")
    _cmake(build_dir, [f"-DCMAKE_BUILD_TYPE={build_type}", f"-DSR_SANITIZE={'ON' if sanitize else 'OFF'}"], quiet)
    return {m.key: {v: build_dir / f"fmi{v}" / f"{m.identifier}.so" for v in (2, 3)}
            for m in variables.FMUS.values()}


def _source_files(model: variables.Model, version: int) -> list[Path]:
    return [FMU_SRC / r for r in model.c_sources(version) + model.c_headers()]


def package(model: variables.Model, version: int, binary: Path | dict, fmu_path: Path) -> Path:
    """Write one FMU archive; binary: the host's library, or {platform name: library}."""
    binaries = binary if isinstance(binary, dict) else {HOST: binary}
    fmu_path.parent.mkdir(parents=True, exist_ok=True)
    generated = FMU_SRC / model.generated_dir
    with zipfile.ZipFile(fmu_path, "w", zipfile.ZIP_DEFLATED) as z:
        z.write(generated / f"fmi{version}" / "modelDescription.xml", "modelDescription.xml")
        for name, path in binaries.items():
            p = PLATFORMS[name]
            z.write(path, f"binaries/{p.folders[version]}/{model.identifier}{p.suffix}")
        for src in _source_files(model, version):
            z.write(src, f"sources/{src.name}")
        if version == 3:
            z.write(generated / "fmi3" / "buildDescription.xml", "sources/buildDescription.xml")
        for name in variables.DOCUMENTATION_IN_ARCHIVE[version]:
            z.write(generated / "documentation" / "index.html", name)
        z.write(FMU_SRC / variables.LICENSE_COPY, variables.LICENSE_IN_ARCHIVE[version])
        z.writestr(variables.ICON_IN_ARCHIVE[version], icon.draw(model))
    return fmu_path


UBSAN_OPTIONS = "halt_on_error=1:print_stacktrace=1"


def sanitizer_env(base: dict | None = None) -> dict:
    """Environment for a Python process that loads a sanitizer build
    (SR_SANITIZE=ON): the ASan and UBSan runtimes must come first, and the
    interpreter's own allocations are not ours to leak-check."""
    env = dict(os.environ if base is None else base)
    runtimes = []
    for lib in ("libasan.so", "libubsan.so"):
        path = subprocess.run(["gcc", f"-print-file-name={lib}"], check=True, capture_output=True,
                              text=True).stdout.strip()
        if not os.path.isabs(path):
            raise RuntimeError(f"gcc does not know where {lib} is (got {path!r}): install libasan/libubsan")
        runtimes.append(path)
    env["LD_PRELOAD"] = " ".join(runtimes)
    env["ASAN_OPTIONS"] = "detect_leaks=0:abort_on_error=1"
    env["UBSAN_OPTIONS"] = UBSAN_OPTIONS
    env["SR_SANITIZE"] = "1"
    return env


def build(out_dir: Path, *, build_dir: Path | None = None, sanitize: bool = False,
          quiet: bool = True, platforms: tuple[str, ...] | str = (HOST,)) -> dict[str, dict[int, Path]]:
    """Build every model's FMUs into out_dir/fmi2/<model>.fmu and out_dir/fmi3/<model>.fmu,
    with the binaries of `platforms` (names of PLATFORMS, or "host", "all", a comma-separated
    list; the host's always); cross builds go to out_dir/cmake-build-<platform>. A missing
    cross compiler raises MissingToolchain before anything is built; a Linux binary that would
    not load on glibc 2.17 (glibc_baseline.py) raises GlibcBaselineError before any archive.
    Returns {model key: {version: fmu path}}."""
    out_dir = Path(out_dir)
    names = parse_platforms(platforms) if isinstance(platforms, str) else parse_platforms(",".join(platforms))
    if sanitize and names != (HOST,):
        raise ValueError("the sanitizer build is for the host only")
    missing = [why for why in map(missing_toolchain, names) if why]
    if missing:
        raise MissingToolchain("; ".join(missing))
    build_dir = Path(build_dir) if build_dir else out_dir / "cmake-build"
    binaries = {HOST: build_binaries(build_dir, sanitize=sanitize, quiet=quiet)}
    for name in names[1:]:
        binaries[name] = build_cross(name, out_dir / f"cmake-build-{name}", quiet=quiet)
    # the sanitizer build links its runtimes: for this machine only; zig's target is glibc 2.17
    # itself, and a machine without binutils (the one zig builds for) has no readelf to check with
    zig_unchecked = toolchain.compiler_choice() == toolchain.ZIG and shutil.which("readelf") is None
    if not sanitize and not zig_unchecked:
        glibc_baseline.check(lib for n, b in binaries.items() if PLATFORMS[n].suffix == ".so"
                             for libs in b.values() for lib in libs.values())
    return {m.key: {v: package(m, v, {n: b[m.key][v] for n, b in binaries.items() if v in b[m.key]},
                               out_dir / f"fmi{v}" / f"{m.identifier}.fmu")
                    for v in (2, 3)}
            for m in variables.FMUS.values()}


def fmus_in(fmu_dir, table=None) -> dict[str, Path]:
    """Every model's (or every FMU of `table`'s) FMI 3.0 FMU in a folder as `build` writes it:
    DIR/fmi3/<Identifier>.fmu."""
    table = variables.MODELS if table is None else table
    found = {key: Path(fmu_dir) / "fmi3" / f"{m.identifier}.fmu" for key, m in table.items()}
    missing = [str(p) for p in found.values() if not p.is_file()]
    if missing:
        raise FileNotFoundError(f"{fmu_dir}: no {', '.join(missing)}")
    return found
