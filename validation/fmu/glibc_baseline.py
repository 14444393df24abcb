"""The glibc baseline of the Linux FMU binaries: glibc 2.17 (manylinux2014, RHEL/CentOS 7).

A Linux binary loads where its C library has every symbol version it asks for, and every
shared library it names. So each binary of every FMU (x86_64 and aarch64) may ask for no
GLIBC_ version above 2.17 and name no library besides libc, libm and the dynamic loader.
fmu_src/toolchains/glibc-2.17.h pins the math functions glibc versioned anew; this module
reads what a binary needs (`readelf`, which reads the ELF files of any architecture) and says
what breaks the baseline. build.build() checks every Linux binary it makes with it, and
tests/test_glibc_baseline.py every binary of every built FMU.
"""
from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

BASELINE = (2, 17)
# the C library, the math library and the loaders of x86_64 and aarch64
ALLOWED_LIBRARIES = frozenset({"libc.so.6", "libm.so.6", "ld-linux-x86-64.so.2", "ld-linux-aarch64.so.1"})
# the headers (Machine), the dynamic section (NEEDED), the version needs and the dynamic symbols
READELF_ARGS = ("-W", "-h", "-d", "-V", "--dyn-syms")

_GLIBC = re.compile(r"GLIBC_(\d+)\.(\d+)(?:\.(\d+))?")


class GlibcBaselineError(RuntimeError):
    """A Linux binary needs a glibc symbol version newer than 2.17, or a library beyond libc
    and libm."""


def _version(name: str) -> tuple[int, int, int] | None:
    m = _GLIBC.fullmatch(name)
    return tuple(int(x or 0) for x in m.groups()) if m else None


def _too_new(name: str) -> bool:
    """A version a glibc 2.17 does not have: a GLIBC_ version above 2.17, or any other name
    (GLIBC_PRIVATE, GCC_3.0 of libgcc_s, ...)."""
    v = _version(name)
    return v is None or v > (*BASELINE, 0)


def violations(text: str) -> list[str]:
    """What the `readelf -W -h -d -V --dyn-syms` output of one binary needs beyond the
    baseline: one line per library that is not libc, libm or the loader, and one per symbol
    version newer than 2.17 (naming the symbols that ask for it). A text without a NEEDED
    entry is a violation too: that is no dynamically linked library, or readelf read nothing."""
    found = []
    needed = re.findall(r"\(NEEDED\)\s+Shared library: \[([^\]]+)\]", text)
    if not needed:
        found.append("no NEEDED entry: not a dynamically linked library, or readelf read nothing")
    found += [f"needs {lib}: only {', '.join(sorted(ALLOWED_LIBRARIES))} may be named"
              for lib in sorted(set(needed) - ALLOWED_LIBRARIES)]
    # the version needs (.gnu.version_r) and the undefined symbols' versions (pow@GLIBC_2.29 (3))
    versions = set(re.findall(r"\bName: (\S+)\s+Flags:", text))
    symbols: dict[str, set[str]] = {}
    for line in text.splitlines():
        m = re.search(r"\bUND\s+([^\s@]+)@(\S+)", line)
        if m:
            version = m.group(2).lstrip("@")
            symbols.setdefault(version, set()).add(m.group(1))
            versions.add(version)
    for v in sorted(versions):
        if _too_new(v):
            users = ", ".join(sorted(symbols.get(v, ()))) or "no symbol listed"
            found.append(f"needs {v} ({users}): above the baseline GLIBC_{BASELINE[0]}.{BASELINE[1]}")
    return found


def readelf(path: Path) -> str:
    """`readelf -W -h -d -V --dyn-syms` of one binary (binutils' readelf reads every architecture)."""
    exe = shutil.which("readelf")
    if exe is None:
        raise GlibcBaselineError("checking the glibc baseline needs readelf: apt-get install binutils")
    return subprocess.run([exe, *READELF_ARGS, str(path)], capture_output=True, text=True,
                          check=True).stdout


def check(paths) -> None:
    """Raise GlibcBaselineError naming each binary of paths that breaks the baseline."""
    bad = {Path(p): violations(readelf(Path(p))) for p in paths}
    bad = {p: v for p, v in bad.items() if v}
    if bad:
        raise GlibcBaselineError(
            "the Linux binaries must load on glibc 2.17 (fmu_src/toolchains/glibc-2.17.h pins the "
            "functions glibc versioned anew; a function with no version at or below 2.17 cannot be "
            "used): " + "; ".join(f"{p.name}: {', '.join(v)}" for p, v in bad.items()))
