"""Every Linux binary of every FMU loads on glibc 2.17 (manylinux2014): it asks for no symbol
version above GLIBC_2.17 and names no library besides libc, libm and the loader
(validation/fmu/glibc_baseline.py reads `readelf`; fmu_src/toolchains/glibc-2.17.h pins the
math functions). The x86_64 binaries come from the session's default build, the aarch64 ones from
the cross build (`--platforms`, conftest.cross_build). A second, independent check links an
executable against each binary with zig's glibc 2.17 (`zig cc -target <arch>-linux-gnu.2.17`):
its linker refuses a library that needs a symbol glibc 2.17 does not have. Both checks are
shown to fail: on planted readelf lines, and on a build with the pinning off
(SR_GLIBC_BASELINE=OFF: pow@GLIBC_2.29, wherever this machine's glibc is 2.29 or newer)."""
import os
import re
import subprocess
import zipfile
from pathlib import Path

import pytest
from conftest import missing_tool

from spherical_robot.fmu import build, glibc_baseline
from spherical_robot.codegen import variables

AARCH64 = "aarch64-linux"
# binaries/<folder> -> the platform, for the Linux platforms (FMI 2 linux64, FMI 3 <arch>-linux)
LINUX_FOLDERS = {p.folders[v]: name for name, p in build.PLATFORMS.items() if p.suffix == ".so"
                 for v in p.folders}
MACHINE = {build.HOST: "Advanced Micro Devices X86-64", AARCH64: "AArch64"}   # readelf -h
ZIG_TARGET = {build.HOST: "x86_64-linux-gnu.2.17", AARCH64: "aarch64-linux-gnu.2.17"}
EVERY_FMU = tuple(variables.FMUS.values())
# the tests that link with zig, on one xdist worker: zig's cache of a target's libc and
# compiler_rt is built by the first link, and two workers at once each built it (44 s each)
ZIG = pytest.mark.xdist_group("zig")


def _linux_binaries(fmu: Path, tmp_path: Path) -> dict[str, Path]:
    """Every ELF file under binaries/ of the archive, extracted: {binaries folder: path}."""
    found = {}
    with zipfile.ZipFile(fmu) as z:
        for name in z.namelist():
            if name.startswith("binaries/") and z.read(name)[:4] == b"\x7fELF":
                z.extract(name, tmp_path / fmu.stem)
                found[name.split("/")[1]] = tmp_path / fmu.stem / name
    return found


def _check_archive(fmu: Path, expected: set, tmp_path: Path) -> dict[str, Path]:
    binaries = _linux_binaries(fmu, tmp_path)
    assert set(binaries) == expected, f"{fmu.name}: ELF binaries in {sorted(binaries)}"
    for folder, path in binaries.items():
        text = glibc_baseline.readelf(path)
        assert re.search(r"Machine:\s+(.+)", text).group(1).strip() == MACHINE[LINUX_FOLDERS[folder]]
        # not void: readelf listed the libraries and the versioned imports
        assert "Shared library: [libc.so.6]" in text and re.search(r"UND\s+\w+@GLIBC_2\.", text)
        assert glibc_baseline.violations(text) == [], f"{fmu.name} binaries/{folder}"
    return binaries


@pytest.mark.parametrize("version", [2, 3])
def test_every_linux_binary_of_the_default_build_loads_on_glibc_2_17(every_fmus, version, sanitized,
                                                                     tmp_path):
    if sanitized:
        pytest.skip("the sanitizer build links its runtimes (libasan, libubsan): for this machine only")
    _check_archive(every_fmus[version], {build.PLATFORMS[build.HOST].folders[version]}, tmp_path)


def _require_aarch64():
    why = build.missing_toolchain(AARCH64)
    if why:
        missing_tool(why)


@pytest.mark.slow
@pytest.mark.parametrize("model", EVERY_FMU, ids=[m.key for m in EVERY_FMU])
@pytest.mark.parametrize("version", [2, 3])
def test_every_linux_binary_of_the_cross_build_loads_on_glibc_2_17(cross_build, model, version, tmp_path):
    _require_aarch64()
    expected = {p.folders[version] for p in build.PLATFORMS.values()
                if p.suffix == ".so" and version in p.folders}
    assert (version == 3) == (build.PLATFORMS[AARCH64].folders[3] in expected)
    _check_archive(cross_build["fmus"][model.key][version], expected, tmp_path)


def _zig_link(zig, platform: str, library: Path, tmp_path: Path) -> subprocess.CompletedProcess:
    """Link an executable against the library with zig's glibc 2.17 for the platform: lld
    refuses a symbol version the library needs and glibc 2.17 lacks
    (--no-allow-shlib-undefined)."""
    main = tmp_path / "main.c"
    main.write_text("int main(void) { return 0; }\n")
    # -O2: at zig cc's default (Debug) its first link for a target also builds a UBSan runtime
    # and a debug compiler_rt (43 s here, against 11 s; the same symbol check either way)
    return subprocess.run([*zig, "-O2", "-target", ZIG_TARGET[platform], str(main), str(library), "-lm",
                           "-o", str(tmp_path / f"main-{platform}")],
                          capture_output=True, text=True, timeout=300)


@ZIG
@pytest.mark.parametrize("version", [2, 3])
def test_zig_links_the_default_build_s_binaries_against_glibc_2_17(every_fmus, version, sanitized, zig,
                                                                  tmp_path):
    if sanitized:
        pytest.skip("the sanitizer build links its runtimes: for this machine only")
    for folder, library in _linux_binaries(every_fmus[version], tmp_path).items():
        proc = _zig_link(zig, LINUX_FOLDERS[folder], library, tmp_path)
        assert proc.returncode == 0, f"binaries/{folder}: {proc.stderr[-2000:]}"


@ZIG
@pytest.mark.slow
@pytest.mark.parametrize("model", EVERY_FMU, ids=[m.key for m in EVERY_FMU])
def test_zig_links_the_aarch64_binaries_against_glibc_2_17(cross_build, model, zig, tmp_path):
    _require_aarch64()
    library = _linux_binaries(cross_build["fmus"][model.key][3], tmp_path)[build.PLATFORMS[AARCH64].folders[3]]
    proc = _zig_link(zig, AARCH64, library, tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]


# the check fails where it should

# readelf -W -h -d -V --dyn-syms of a binary that loads on glibc 2.17 (excerpt)
GOOD = """\
  Machine:                           Advanced Micro Devices X86-64
 0x0000000000000001 (NEEDED)             Shared library: [libm.so.6]
 0x0000000000000001 (NEEDED)             Shared library: [libc.so.6]
Symbol table '.dynsym' contains 4 entries:
   Num:    Value          Size Type    Bind   Vis      Ndx Name
     0: 0000000000000000     0 NOTYPE  LOCAL  DEFAULT  UND 
     1: 0000000000000000     0 FUNC    GLOBAL DEFAULT  UND free@GLIBC_2.2.5 (2)
     2: 0000000000000000     0 FUNC    GLOBAL DEFAULT  UND pow@GLIBC_2.2.5 (3)
     3: 0000000000000000     0 FUNC    GLOBAL DEFAULT  UND memcpy@GLIBC_2.14 (4)
Version needs section '.gnu.version_r' contains 2 entries:
  000000: Version: 1  File: libm.so.6  Cnt: 1
  0x0010:   Name: GLIBC_2.2.5  Flags: none  Version: 3
  0x0020: Version: 1  File: libc.so.6  Cnt: 2
  0x0030:   Name: GLIBC_2.14  Flags: none  Version: 4
  0x0040:   Name: GLIBC_2.2.5  Flags: none  Version: 2
"""
PLANTED_SYMBOL = "    12: 0000000000000000     0 FUNC    GLOBAL DEFAULT  UND pow@GLIBC_2.29 (5)\n"
PLANTED_LIBRARY = " 0x0000000000000001 (NEEDED)             Shared library: [libfoo.so]\n"


def test_the_check_names_a_planted_symbol_version_and_library():
    assert glibc_baseline.violations(GOOD) == []
    (symbol,) = glibc_baseline.violations(GOOD + PLANTED_SYMBOL)
    assert "GLIBC_2.29 (pow)" in symbol
    (library,) = glibc_baseline.violations(PLANTED_LIBRARY + GOOD)
    assert "libfoo.so" in library
    assert len(glibc_baseline.violations(PLANTED_LIBRARY + GOOD + PLANTED_SYMBOL)) == 2
    # a version need without a symbol line, a private or foreign version, 2.18 (just above)
    for need, name in (("GLIBC_2.18", "GLIBC_2.18"), ("GLIBC_PRIVATE", "GLIBC_PRIVATE"),
                       ("GCC_3.0", "GCC_3.0")):
        found = glibc_baseline.violations(GOOD + f"  0x0050:   Name: {need}  Flags: none  Version: 6\n")
        assert [v for v in found if name in v], (need, found)
    assert glibc_baseline.violations(GOOD.replace("GLIBC_2.14", "GLIBC_2.17")) == []
    # a text without a dynamic section (readelf read nothing) is no pass
    assert glibc_baseline.violations("") != []


def test_the_check_fails_on_lines_planted_in_a_built_binary_s_output(fmus, sanitized, tmp_path):
    if sanitized:
        pytest.skip("the sanitizer build links its runtimes: for this machine only")
    (library,) = _linux_binaries(fmus[3], tmp_path).values()
    text = glibc_baseline.readelf(library)
    assert glibc_baseline.violations(text) == []
    lines = text.splitlines(keepends=True)
    at = next(i for i, line in enumerate(lines) if "(NEEDED)" in line)
    planted = "".join(lines[:at] + [PLANTED_LIBRARY] + lines[at:]) + PLANTED_SYMBOL
    found = glibc_baseline.violations(planted)
    assert len(found) == 2 and "libfoo.so" in found[0] and "GLIBC_2.29 (pow)" in found[1], found


@pytest.fixture(scope="session")
def unpinned_library(tmp_path_factory):
    """The paper model's FMI 3 library built with SR_GLIBC_BASELINE=OFF (what the build made
    before the pinning): on a glibc of 2.29 or newer it needs pow@GLIBC_2.29."""
    out = tmp_path_factory.mktemp("unpinned")
    model = variables.FMUS["paper"].identifier
    subprocess.run(["cmake", "-S", str(build.FMU_SRC), "-B", str(out), "-DCMAKE_BUILD_TYPE=Release",
                    f"-DFMI_HEADERS_DIR={build.fmi_headers_dir()}", "-DSR_GLIBC_BASELINE=OFF"],
                   check=True, capture_output=True)
    subprocess.run(["cmake", "--build", str(out), "-j", str(os.cpu_count() or 2), "--target", f"{model}_fmi3"],
                   check=True, capture_output=True)
    library = out / "fmi3" / f"{model}.so"
    if not glibc_baseline.violations(glibc_baseline.readelf(library)):
        pytest.skip("this machine's glibc is older than 2.29: the unpinned build loads on 2.17 too")
    return library


@ZIG
@pytest.mark.slow
def test_the_unpinned_build_fails_both_checks(unpinned_library, zig, tmp_path):
    found = glibc_baseline.violations(glibc_baseline.readelf(unpinned_library))
    assert any("GLIBC_2.29 (pow)" in v for v in found), found
    with pytest.raises(glibc_baseline.GlibcBaselineError, match=r"GLIBC_2\.29 \(pow\)"):
        glibc_baseline.check([unpinned_library])
    proc = _zig_link(zig, build.HOST, unpinned_library, tmp_path)
    assert proc.returncode != 0 and "pow@GLIBC_2.29" in proc.stderr, proc.stderr


@pytest.mark.slow
def test_build_refuses_binaries_that_break_the_baseline_before_any_archive(unpinned_library, monkeypatch,
                                                                           tmp_path):
    monkeypatch.setattr(build, "build_binaries", lambda *a, **k: {
        m.key: {v: unpinned_library for v in (2, 3)} for m in variables.FMUS.values()})
    with pytest.raises(glibc_baseline.GlibcBaselineError, match=r"GLIBC_2\.29 \(pow\)"):
        build.build(tmp_path)
    assert not (tmp_path / "fmi2").exists() and not (tmp_path / "fmi3").exists()
