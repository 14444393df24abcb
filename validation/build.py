"""Build the FMI 2.0 and FMI 3.0 FMUs of every model: CMake for the binaries, then the archives.

Each archive holds modelDescription.xml, the Linux binary, the C sources (a
source FMU: `fmpy compile` rebuilds it) and, for FMI 3.0, buildDescription.xml;
and what a tool expects besides: the generated documentation, the licence text
and an icon drawn from the model's geometry (icon.py).
The models are the variable table's (codegen/interface.py): SphericalRobot, the
paper's, and SphericalRobotFreeYoke, whose yoke may pitch.
"""
from __future__ import annotations

import os
import platform
import subprocess
import zipfile
from pathlib import Path

import fmpy

from . import icon, resources
from .codegen import interface  # the variable table: one source of truth

FMU_SRC = resources.fmu_src()
BINARY_DIR = {2: "linux64", 3: "x86_64-linux"}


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
    out = subprocess.DEVNULL if quiet else None
    subprocess.run(["cmake", "-S", str(FMU_SRC), "-B", str(build_dir),
                    f"-DFMI_HEADERS_DIR={fmi_headers_dir()}", f"-DCMAKE_BUILD_TYPE={build_type}",
                    f"-DSR_SANITIZE={'ON' if sanitize else 'OFF'}"],
                   check=True, stdout=out)
    subprocess.run(["cmake", "--build", str(build_dir), "-j", str(os.cpu_count() or 2)],
                   check=True, stdout=out)
    return {m.key: {v: build_dir / f"fmi{v}" / f"{m.identifier}.so" for v in (2, 3)}
            for m in interface.MODELS.values()}


def _source_files(model: interface.Model, version: int) -> list[Path]:
    rel = interface.COMMON_SOURCES + interface.LAYER_SOURCES[version] + interface.COMMON_HEADERS
    generated = interface.GENERATED_SOURCES + interface.GENERATED_HEADERS
    return [FMU_SRC / r for r in rel] + [FMU_SRC / model.generated_dir / g for g in generated]


def package(model: interface.Model, version: int, binary: Path, fmu_path: Path) -> Path:
    """Write one FMU archive."""
    fmu_path.parent.mkdir(parents=True, exist_ok=True)
    generated = FMU_SRC / model.generated_dir
    with zipfile.ZipFile(fmu_path, "w", zipfile.ZIP_DEFLATED) as z:
        z.write(generated / f"fmi{version}" / "modelDescription.xml", "modelDescription.xml")
        z.write(binary, f"binaries/{BINARY_DIR[version]}/{model.identifier}.so")
        for src in _source_files(model, version):
            z.write(src, f"sources/{src.name}")
        if version == 3:
            z.write(generated / "fmi3" / "buildDescription.xml", "sources/buildDescription.xml")
        for name in interface.DOCUMENTATION_IN_ARCHIVE[version]:
            z.write(generated / "documentation" / "index.html", name)
        z.write(FMU_SRC / interface.LICENSE_COPY, interface.LICENSE_IN_ARCHIVE[version])
        z.writestr(interface.ICON_IN_ARCHIVE[version], icon.draw(model))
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
          quiet: bool = True) -> dict[str, dict[int, Path]]:
    """Build every model's FMUs into out_dir/fmi2/<model>.fmu and out_dir/fmi3/<model>.fmu;
    returns {model key: {version: fmu path}}."""
    out_dir = Path(out_dir)
    build_dir = Path(build_dir) if build_dir else out_dir / "cmake-build"
    binaries = build_binaries(build_dir, sanitize=sanitize, quiet=quiet)
    return {m.key: {v: package(m, v, binaries[m.key][v], out_dir / f"fmi{v}" / f"{m.identifier}.fmu")
                    for v in (2, 3)}
            for m in interface.MODELS.values()}
