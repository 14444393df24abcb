"""The tools the build runs: CMake, the build tool CMake drives, and the host's C compiler --
each the system's where it has one, else the one a Python package of the installation brings,
so that a machine with Python and nothing else builds the FMUs (docs/fmu_archives.md#what-a-build-needs).

In order, each:
- CMake: `cmake` on PATH, else the `cmake` package's (PyPI);
- the build tool: the generator `CMAKE_GENERATOR` names where it is set, else `make` on PATH
  (CMake's default generator), else Ninja: `ninja` on PATH, else the `ninja` package's;
- the C compiler: `CC` where it is set (`CC=zig` forces zig's), else `cc` or `gcc` on PATH, else
  zig's clang from the `ziglang` package, for the host's CPU and glibc 2.17 (the oldest the
  binaries promise, fmu_archives.md), with `-ffp-contract=off`: no fused multiply-adds that gcc
  would not make (it gives gcc's trajectories bit for bit, tests/test_toolchain.py).

zig is driven through small wrapper scripts written into the build folder (CMake takes one
program as the compiler, not a command with arguments).
"""
from __future__ import annotations

import os
import platform
import shutil
import stat
from dataclasses import dataclass
from pathlib import Path

ZIG = "zig"
#: zig's flags for the host's binaries: glibc 2.17 as the system's gcc builds are checked
#: against (glibc_baseline), and no contraction into fused multiply-adds
ZIG_CFLAGS = ("-ffp-contract=off",)


@dataclass(frozen=True)
class Tools:
    """What a configure runs: `cmake` (a path), the `configure` arguments that choose the
    generator and the compiler, and in words which `compiler` and `generator` they are."""
    cmake: str
    configure: tuple
    compiler: str
    generator: str


def _package_program(module: str, attribute: str, name: str) -> str | None:
    try:
        package = __import__(module)
    except ImportError:
        return None
    folder = getattr(package, attribute, None)
    if folder is None:
        return None
    path = Path(folder) / (name + (".exe" if os.name == "nt" else ""))
    return str(path) if path.is_file() else None


def cmake() -> str:
    """CMake: the system's on PATH, else the cmake package's."""
    found = shutil.which("cmake") or _package_program("cmake", "CMAKE_BIN_DIR", "cmake")
    if found is None:
        raise FileNotFoundError("no CMake: neither cmake on PATH nor the cmake package (pip install cmake)")
    return found


def ninja() -> str | None:
    return shutil.which("ninja") or _package_program("ninja", "BIN_DIR", "ninja")


def zig() -> str | None:
    """zig's driver from the ziglang package, or None where it is not installed."""
    try:
        import ziglang
    except ImportError:
        return None
    path = Path(ziglang.__file__).parent / ("zig.exe" if os.name == "nt" else "zig")
    return str(path) if path.is_file() else None


def zig_target() -> str:
    """zig's target for the host's binaries: its CPU, Linux, glibc 2.17."""
    machine = {"amd64": "x86_64", "arm64": "aarch64"}.get(platform.machine().lower(), platform.machine().lower())
    return f"{machine}-linux-gnu.2.17"


def _wrapper(folder: Path, name: str, argv: list[str]) -> str:
    """A shell script in folder that runs argv and its own arguments."""
    import shlex
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    path.write_text("#!/bin/sh\nexec " + " ".join(shlex.quote(a) for a in argv) + ' "$@"\n')
    path.chmod(path.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
    return str(path)


def compiler_choice(env=None) -> str:
    """"system" (CC, or cc or gcc on PATH) or "zig" (CC=zig, or no system compiler)."""
    env = os.environ if env is None else env
    cc = env.get("CC")
    if cc:
        return ZIG if cc == ZIG else "system"
    return "system" if (shutil.which("cc") or shutil.which("gcc")) else ZIG


def zig_cc(target: str) -> list[str]:
    """zig's cc for `target` with its flags, as a command; FileNotFoundError without ziglang."""
    program = zig()
    if program is None:
        raise FileNotFoundError("no C compiler: neither CC, cc nor gcc, nor the ziglang package "
                                "(pip install ziglang)")
    return [program, "cc", "-target", target, *ZIG_CFLAGS]


def compiler_command(env=None) -> list[str]:
    """The host's C compiler as a command (compiler_choice's): the system's program, or zig's
    driver with its target and flags. What compiles a single file outside CMake (the MuJoCo
    runner's control callback)."""
    env = os.environ if env is None else env
    if compiler_choice(env) == ZIG:
        return zig_cc(zig_target())
    cc = env.get("CC") or "cc"
    path = shutil.which(cc) or (shutil.which("gcc") if "CC" not in env else None)
    if path is None:
        raise FileNotFoundError(f"no C compiler: {cc!r} (from CC) is not on PATH")
    return [path]


def _zig_wrappers(folder: Path, target: str) -> list[str]:
    """The configure options that make zig's cc for `target` (and its ar, ranlib) CMake's."""
    command = zig_cc(target)
    cc = _wrapper(folder, "cc", command)
    ar = _wrapper(folder, "ar", [command[0], "ar"])
    ranlib = _wrapper(folder, "ranlib", [command[0], "ranlib"])
    return [f"-DCMAKE_C_COMPILER={cc}", f"-DCMAKE_AR={ar}", f"-DCMAKE_RANLIB={ranlib}"]


def zig_cross(build_dir: Path, target: str, system: str, processor: str, toolchain_file: Path) -> list[str]:
    """The configure options of a cross build with zig's cc for `target` (fmu_src/toolchains/zig.cmake)."""
    return [f"-DCMAKE_TOOLCHAIN_FILE={toolchain_file}", f"-DSR_ZIG_SYSTEM={system}",
            f"-DSR_ZIG_PROCESSOR={processor}", *_zig_wrappers(Path(build_dir).resolve() / "zig-cross", target)]


def generator(env=None) -> tuple[str, list[str]]:
    """(the generator in words, the configure options that choose it): CMAKE_GENERATOR's, else
    make's, else Ninja's."""
    env = os.environ if env is None else env
    if env.get("CMAKE_GENERATOR"):
        return env["CMAKE_GENERATOR"], []
    if shutil.which("make"):
        return "Unix Makefiles", []
    program = ninja()
    if program is None:
        raise FileNotFoundError("no build tool: neither make nor ninja on PATH, nor the ninja package "
                                "(pip install ninja)")
    return "Ninja", ["-G", "Ninja", f"-DCMAKE_MAKE_PROGRAM={program}"]


def host(build_dir: Path, env=None) -> Tools:
    """The tools of a host build into build_dir (zig's wrappers go to build_dir/zig)."""
    env = os.environ if env is None else env
    name, configure = generator(env)
    choice = compiler_choice(env)
    if choice == ZIG:
        # CC=zig would be taken by CMake for the compiler's name: the wrapper is it
        configure += _zig_wrappers(Path(build_dir).resolve() / "zig", zig_target())
        compiler = f"zig cc {zig_target()} ({zig()})"
    else:
        compiler = env.get("CC") or shutil.which("cc") or shutil.which("gcc")
    return Tools(cmake(), tuple(configure), compiler, name)


def environment(env=None) -> dict:
    """The environment CMake runs in: CC=zig taken out (its wrapper is the compiler then)."""
    env = dict(os.environ if env is None else env)
    if env.get("CC") == ZIG:
        del env["CC"]
    return env

