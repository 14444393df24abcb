"""The source FMU builds on a Mac: every FMU's C sources (the archive's sources/, as `fmpy
compile` takes them) compile and link warning-free with clang for x86_64-macos and
aarch64-macos (zig's `cc`, from the ziglang wheel of the test extra, with its macOS headers
and libSystem stubs; the link fails on any symbol they do not define). The build mirrors
fmpy's CMake project (fmpy/c-code/CMakeLists.txt): the source files, language and
preprocessor definitions of the build configuration fmpy reads, the include folders sources/
and fmpy's c-code (the FMI headers of the fmpy wheel), one shared library; with fmpy's
warnings (`--all-warnings`) and with the project's, in one compile (WARNINGS). The dylib stays
in the test's folder: no FMU ships a macOS binary that nothing here has run."""
import re
import subprocess
import zipfile
from pathlib import Path

import fmpy
import pytest
from fmpy import read_model_description

from spherical_robot.fmu import build
from spherical_robot.codegen import variables

MAC_TARGETS = ("x86_64-macos", "aarch64-macos")
MACH_O_CPU = {"x86_64-macos": 0x01000007, "aarch64-macos": 0x0100000C}   # CPU_TYPE_X86_64, _ARM64
# The warnings: fmu_src/CMakeLists.txt's SR_WARNINGS (less -Werror, so that every warning is
# listed), which hold those of `fmpy compile --all-warnings` (fmpy's CMakeLists.txt), so that
# one compile answers for both. The FMI headers come in with a plain -I, as fmpy's CMake project
# includes them, so that their own warnings show (clang's -Wpedantic and -Wstrict-prototypes flag
# the callbacks that the standard's fmi3FunctionTypes.h declares without a prototype, `()`): the
# FMU's sources must give none; the headers may (the project's build includes them as system
# headers, where they are not warnings).
def _cmake_flags(path: Path, pattern: str) -> tuple[str, ...]:
    (flags,) = re.findall(pattern, path.read_text())
    return tuple(flags.split())


FMPY_WARNINGS = _cmake_flags(build.fmi_headers_dir() / "CMakeLists.txt",
                             r"FMI_MODEL_IDENTIFIER\} PRIVATE (-W[^)]*)\)")
WARNINGS = tuple(f for f in _cmake_flags(build.FMU_SRC / "CMakeLists.txt", r"set\(SR_WARNINGS ([^)]*)\)")
                 if f != "-Werror")
STANDARD = {"C89": "c89", "C90": "c90", "C99": "c99", "C11": "c11", "C17": "c17"}
EVERY_FMU = tuple(variables.FMUS.values())


def test_the_fmi_headers_are_the_fmpy_wheel_s():
    headers = build.fmi_headers_dir()
    assert headers == Path(fmpy.__file__).parent / "c-code"
    assert {"fmi2Functions.h", "fmi3Functions.h"} <= {p.name for p in headers.iterdir()}


def test_the_warnings_hold_fmpy_s():
    assert set(FMPY_WARNINGS) == {"-Wall", "-Wextra", "-Wpedantic"} and set(FMPY_WARNINGS) < set(WARNINGS)


@pytest.mark.slow
@pytest.mark.parametrize("target", MAC_TARGETS)
@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("model", EVERY_FMU, ids=[m.key for m in EVERY_FMU])
def test_the_source_fmu_compiles_and_links_warning_free_for_macos(all_fmus, model, version, target, zig, tmp_path):
    fmu = all_fmus[model.key][version]
    with zipfile.ZipFile(fmu) as z:
        z.extractall(tmp_path / "fmu")
        shipped = {n.split("/", 1)[1] for n in z.namelist() if n.startswith("sources/")}
    # the importer's FMI headers are used, not a copy in the archive
    assert not {h for h in shipped if h.startswith("fmi") and h.endswith("Functions.h")}
    sources = tmp_path / "fmu" / "sources"
    (config,) = read_model_description(str(fmu)).buildConfigurations
    (files,) = config.sourceFileSets
    assert config.modelIdentifier == model.identifier and len(files.sourceFiles) > 5
    assert set(files.sourceFiles) <= shipped
    options = [f"-std={STANDARD[files.language]}"] if files.language else []   # fmpy: CMAKE_C_STANDARD
    options += [f"-D{d.name}={d.value}" if d.value is not None else f"-D{d.name}"
                for d in files.preprocessorDefinitions]
    options += ["-I", str(build.fmi_headers_dir()), "-I", str(sources)]
    options += [arg for d in files.includeDirectories for arg in ("-I", str(sources / d))]
    dylib = tmp_path / f"{model.identifier}.dylib"
    proc = subprocess.run([*zig, "-target", target, "-shared", "-fPIC", "-O2", *WARNINGS, *options,
                           *(str(sources / f) for f in files.sourceFiles), "-o", str(dylib)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-4000:]
    warned = set(re.findall(r"^(.+?):\d+:\d+: warning:", proc.stderr, re.M))
    ours = {w for w in warned if Path(w).parent != build.fmi_headers_dir()}
    assert not ours, proc.stderr[-4000:]
    header = dylib.read_bytes()[:8]     # a 64-bit Mach-O file of the target's CPU
    assert header[:4] == b"\xcf\xfa\xed\xfe"
    assert int.from_bytes(header[4:8], "little") == MACH_O_CPU[target]
