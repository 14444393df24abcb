"""The sanitizers around a fuzz run: whether this process runs under them, the
environment that also turns LeakSanitizer on, the check for memory the FMU
leaked, and the callback that reports a finding before a sanitizer ends the
process."""
from __future__ import annotations

import ctypes
import os
import re
import sys
import tempfile
from ctypes import c_int
from pathlib import Path

from ..fmu import build
from ..codegen import variables


def under_sanitizer() -> bool:
    return "libasan" in os.environ.get("LD_PRELOAD", "")


def leak_check_enabled() -> bool:
    """LeakSanitizer runs when ASAN_OPTIONS says detect_leaks=1 (the last setting wins)."""
    found = re.findall(r"detect_leaks=(\w+)", os.environ.get("ASAN_OPTIONS", ""))
    return under_sanitizer() and bool(found) and found[-1] in ("1", "true")


def fuzz_env(base: dict | None = None) -> dict:
    """build.sanitizer_env() with LeakSanitizer on, but without its check at
    exit: the interpreter's own memory is not ours to check, so a run checks
    once at its end and keeps only leaks the FMU allocated (fmu_leaks)."""
    env = build.sanitizer_env(base)
    env["ASAN_OPTIONS"] += ":detect_leaks=1:leak_check_at_exit=0"
    return env


def fmu_leaks(identifiers=None) -> list[str]:
    """LeakSanitizer's reports of memory allocated in the binary of an FMU
    (of the models with these identifiers, default every model) and no longer
    reachable. The libraries must still be loaded, so that the report can name
    them. Python's own allocations (reported too, as the interpreter keeps
    pointers where LeakSanitizer does not look) are left out."""
    try:
        check = ctypes.CDLL(None).__lsan_do_recoverable_leak_check
    except AttributeError:
        return []
    check.restype = c_int
    sys.stderr.flush()
    with tempfile.TemporaryFile() as tmp:       # the report goes to fd 2
        saved = os.dup(2)
        os.dup2(tmp.fileno(), 2)
        try:
            found = check()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        tmp.seek(0)
        text = tmp.read().decode("utf-8", "replace")
    if not found:
        return []
    binaries = [f"{name}.so" for name in identifiers or (m.identifier for m in variables.FMUS.values())]
    blocks = re.split(r"\n(?=(?:Direct|Indirect) leak of)", text)
    return ["\n".join(b.strip().splitlines()[:6]) for b in blocks
            if "leak of" in b and any(binary in b for binary in binaries)]


def death_callback(report=None):
    """A sanitizer report ends the process inside the FMU call, before Python
    could print anything; ASan and UBSan call this callback first, so the
    report names the seed, the call index and the last calls. report=None
    removes it again (a leak report at exit comes after the interpreter has
    gone). Returns the callback, which must be kept alive."""
    callback = ctypes.CFUNCTYPE(None)(report) if report else ctypes.CFUNCTYPE(None)()
    for lib in os.environ.get("LD_PRELOAD", "").split():
        if "san" not in Path(lib).name:
            continue
        try:
            setter = ctypes.CDLL(lib).__sanitizer_set_death_callback
        except (OSError, AttributeError):
            continue
        setter.argtypes = [ctypes.CFUNCTYPE(None)]
        setter.restype = None
        setter(callback)
    return callback
