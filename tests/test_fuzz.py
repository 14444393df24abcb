"""The bounded fuzz test (validation/fuzz/): random FMI call sequences
against the AddressSanitizer/UBSan build must give no crash, sanitizer
report, leak, hang or non-finite output. The other tests show that each of
these checks can fail, so that a passing fuzz run means something."""
import math
import re
import subprocess
import sys
import textwrap

import pytest

from spherical_robot.fuzz import checks, runner, sanitizers

# about 30 s of fuzzing on 2 cores with the sanitizer build, plus about 10 s
# for the leak check at the end; `python -m spherical_robot.fuzz --sanitize
# --calls 1000000` is the longer run by hand
FUZZ_CALLS = 200_000
FUZZ_SEED = 1
SANITIZER_TEXT = ("AddressSanitizer", "runtime error", "LeakSanitizer")


def _summary(stdout: str):
    """The fuzzer's summary line and the number of calls it names."""
    for line in stdout.splitlines():
        m = re.match(r"fuzz: (\d+) calls, seed", line)
        if m:
            return line, int(m.group(1))
    return "fuzz: no summary line", 0


@pytest.mark.slow
def test_fuzz_the_sanitizer_build(sanitizer_build, capsys):
    # a subprocess: the sanitizer runtimes must be preloaded, and a report aborts the process
    cmd = [sys.executable, "-m", "spherical_robot.fuzz", "--calls", str(FUZZ_CALLS), "--seed", str(FUZZ_SEED),
           "--fmu-dir", str(sanitizer_build["dir"]), "--quiet"]
    r = subprocess.run(cmd, env=sanitizers.fuzz_env(), capture_output=True, text=True, timeout=1800)
    output = r.stdout + r.stderr
    summary, calls = _summary(r.stdout)
    with capsys.disabled():         # the call count belongs in the CI log
        print(f"\n{summary}")
    reports = [text for text in SANITIZER_TEXT if text in output]
    assert r.returncode == 0 and not reports and calls >= FUZZ_CALLS, (
        f"{summary}\nexit status {r.returncode}, sanitizer text {reports}; replay: "
        f"python -m spherical_robot.fuzz --sanitize --seed {FUZZ_SEED} --calls {FUZZ_CALLS}\n{output[-8000:]}")


def test_the_value_and_status_checks_can_fail():
    with pytest.raises(checks.FuzzFinding, match=r"fmi3GetFloat64 returned OK with energy \(vr 72\) = nan"):
        checks.check_finite("fmi3GetFloat64", 0, ["energy (vr 72)"], [1.0, math.nan][1:])
    for bad in (math.inf, -math.inf):
        with pytest.raises(checks.FuzzFinding, match="Warning .* not finite"):
            checks.check_finite("fmi2GetReal", 1, ["X (vr 24)", "Z (vr 25)"], [0.0, bad])
    checks.check_finite("fmi2GetReal", 0, ["X", "Z"], [1e300, -5e-324])    # finite: fine
    checks.check_finite("fmi2GetReal", 2, ["X"], [math.nan])               # Discard: undefined outputs
    checks.check_finite("fmi2GetReal", 3, ["X"], [math.nan])               # Error: likewise
    with pytest.raises(checks.FuzzFinding, match="not an FMI status"):
        checks.check_status("fmi3DoStep", 5)
    with pytest.raises(checks.FuzzFinding, match="not an FMI status"):
        checks.check_status("fmi2DoStep", -1, pending_allowed=True)
    checks.check_status("fmi2DoStep", 5, pending_allowed=True)


def _python_under_sanitizers(code: str, timeout=60):
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env=sanitizers.fuzz_env(),
                          capture_output=True, text=True, timeout=timeout)


def test_an_overflow_of_a_fuzz_buffer_is_reported():
    """The buffers the fuzzer hands the FMU come from the sanitizer's heap, and
    a report ends the process with the fuzzer's note of the last calls."""
    r = _python_under_sanitizers("""
        import ctypes
        from spherical_robot.fuzz.heap import Heap
        from spherical_robot.fuzz.sanitizers import death_callback
        callback = death_callback(lambda: print("fuzz: FINDING (death callback)", flush=True))
        with Heap() as heap:
            ctypes.memset(heap.array(ctypes.c_double, 2), 0, 17)
        print("not reached")
    """)
    assert r.returncode != 0 and "heap-buffer-overflow" in r.stderr, r.stderr[-3000:]
    assert "fuzz: FINDING (death callback)" in r.stdout and "not reached" not in r.stdout


def test_a_hanging_call_ends_the_process():
    r = _python_under_sanitizers("""
        import ctypes
        from spherical_robot.fuzz.watchdog import Watchdog
        watchdog = Watchdog(0.3, lambda finding: print("fuzz: FINDING", finding, flush=True))
        watchdog.arm()
        ctypes.CDLL(None).sleep(20)     # a C call that does not return in time
        print("not reached")
    """)
    assert r.returncode == 1 and "fuzz: FINDING hang" in r.stdout and "not reached" not in r.stdout, r.stdout


@pytest.mark.slow
def test_a_leak_in_the_fmu_is_found(sanitizer_build):
    """An instance the master never frees is memory the FMU allocated and
    nobody can reach: the leak check must find it (and nothing of Python's)."""
    r = _python_under_sanitizers(f"""
        from pathlib import Path
        from fmpy import fmi3
        from spherical_robot import fmi
        from spherical_robot.fuzz import runner, sanitizers
        fmu = fmi.FMU(Path({str(sanitizer_build['fmus'][3])!r}))
        f = runner.Fuzzer({{3: fmu}}, 0)
        handle = fmu.functions("InstantiateCoSimulation", b"leak", fmu.md.guid.encode(), b"", False, False,
                               False, False, None, 0, None, f.call.logger3, fmi3.fmi3IntermediateUpdateCallback())
        assert handle
        handle = None                   # lost: never freed
        print("found", len(sanitizers.fmu_leaks()), flush=True)
    """, timeout=120)
    # the instance's few blocks (component, instance, name), not the interpreter's hundreds
    found = re.search(r"found (\d+)", r.stdout)
    assert found and 1 <= int(found.group(1)) <= 5, r.stdout + r.stderr[-3000:]


def test_runs_are_reproducible_and_reach_every_interface(fmus):
    """The same seed gives the same calls (what makes a finding replayable),
    on CS and ME instances of both FMI versions."""
    a, b = (runner.run(3000, 7, fmus=fmus, keep_going=True) for _ in range(2))
    for key in ("calls", "statuses", "functions", "instances"):
        assert a[key] == b[key], key
    assert [f["index"] for f in a["findings"]] == [f["index"] for f in b["findings"]]
    for name in ("fmi2DoStep", "fmi3DoStep", "fmi2SetContinuousStates", "fmi3SetContinuousStates"):
        assert a["functions"][name].get("OK", 0) > 0, name
    assert a["calls"] >= 3000
