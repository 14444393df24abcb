"""The bounded fuzz test (validation/fuzz/): random FMI call sequences
against the AddressSanitizer/UBSan build of every model's FMUs must give no
crash, sanitizer report, leak, hang or non-finite output. The other tests
show that each of these checks can fail, so that a passing fuzz run means
something, and that the fuzzer's values are the fuzzed model's."""
import math
import re
import subprocess
import sys
import textwrap

import pytest

from spherical_robot.fmu import fmi
from spherical_robot.codegen import variables
from spherical_robot.fuzz import checks, runner, sanitizers
from spherical_robot.fuzz.values import Table

# per model, about 30 s of fuzzing on 2 cores with the sanitizer build, plus
# about 10 s for the leak check at the end; `python -m spherical_robot.fuzz
# --sanitize --calls 1000000` is the longer run by hand
FUZZ_CALLS = 200_000
FUZZ_SEED = 1
SANITIZER_TEXT = ("AddressSanitizer", "runtime error", "LeakSanitizer")


def _summaries(stdout: str) -> dict:
    """{model identifier: (the fuzzer's summary line for it, the number of calls it names)}."""
    found = {}
    for line in stdout.splitlines():
        m = re.match(r"fuzz: (\d+) calls on (\w+), seed", line)
        if m:
            found[m.group(2)] = (line, int(m.group(1)))
    return found


@pytest.mark.slow
@pytest.mark.parametrize("key", list(variables.FMUS))
def test_fuzz_the_sanitizer_build(sanitizer_build, capsys, key):
    """`python -m spherical_robot.fuzz --model M` for every FMU, one test each (so that the
    workers share them; with no --model the command fuzzes every FMU in turn)."""
    # a subprocess: the sanitizer runtimes must be preloaded, and a report aborts the process
    cmd = [sys.executable, "-m", "spherical_robot.fuzz", "--calls", str(FUZZ_CALLS), "--seed", str(FUZZ_SEED),
           "--fmu-dir", str(sanitizer_build["dir"]), "--quiet", "--model", variables.name_of(key)]
    r = subprocess.run(cmd, env=sanitizers.fuzz_env(), capture_output=True, text=True, timeout=3600)
    output = r.stdout + r.stderr
    summaries = _summaries(r.stdout)
    with capsys.disabled():         # the call counts belong in the CI log
        for line, _ in summaries.values():
            print(f"\n{line}")
    reports = [text for text in SANITIZER_TEXT if text in output]
    short = [m.identifier for m in [variables.FMUS[key]] if summaries.get(m.identifier, ("", 0))[1] < FUZZ_CALLS]
    assert r.returncode == 0 and not reports and not short, (
        f"{[line for line, _ in summaries.values()]}\nexit status {r.returncode}, sanitizer text {reports}, "
        f"models without {FUZZ_CALLS} calls {short}; replay: python -m spherical_robot.fuzz --sanitize "
        f"--seed {FUZZ_SEED} --calls {FUZZ_CALLS} --model {variables.name_of(key)}\n{output[-8000:]}")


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
        from spherical_robot.fmu import fmi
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


def test_runs_are_reproducible_and_reach_every_interface(model_fmus):
    """The same seed gives the same calls (what makes a finding replayable),
    on CS and ME instances of both FMI versions, for every model."""
    # 5000 calls: with 3000, 4 of the 20 runs of seeds 1-10 on the two models left one
    # version's SetContinuousStates without an OK (no ME instance reached Continuous-Time Mode);
    # with the motor limits' four parameters (and ordinary values of a parameter that is off at
    # 0 either off or in range), 2 of those 20 at 5000 calls (paper seed 3, free yoke seed 10);
    # with the motors' event indicators (the robots' nz 0 -> 4: other draws), 1 of 20 at 5000 and
    # at 8000 calls (free yoke seed 7: one ME instance reached Continuous-Time Mode, none set its
    # states). So the reach is over two seeds' runs, each 5000 calls.
    a, b = (runner.run(5000, 7, fmus=model_fmus, keep_going=True) for _ in range(2))
    for key in ("calls", "statuses", "functions", "instances"):
        assert a[key] == b[key], key
    assert [f["index"] for f in a["findings"]] == [f["index"] for f in b["findings"]]
    c = runner.run(5000, 8, fmus=model_fmus, keep_going=True)
    for name in ("fmi2DoStep", "fmi3DoStep", "fmi2SetContinuousStates", "fmi3SetContinuousStates"):
        assert a["functions"][name].get("OK", 0) + c["functions"][name].get("OK", 0) > 0, name
    assert a["calls"] >= 5000


def test_the_fuzzer_s_value_references_are_the_model_s(every_fmus, fmu_model):
    """Valid and invalid value references come from the fuzzed model's table: the
    FMU takes every valid one and refuses every invalid one (the ends of the gaps of
    its own table among them)."""
    model = fmu_model
    fmu = fmi.FMU(every_fmus[3])
    table = Table.of(fmu)
    assert table.model == model and table.nx == fmu.md.numberOfContinuousStates
    assert not set(table.invalid_vrs) & set(table.var_by_vr)
    inst = fmi.Instance(fmu, strict=False)
    inst.enter_initialization_mode()        # where every variable may be read
    try:
        for vr in table.float_vrs:
            assert inst.functions.get_float64(inst.component, [vr])[0] == fmi.OK, table.vr_name(vr)
        for vr in table.invalid_vrs:
            assert inst.functions.get_float64(inst.component, [vr])[0] == fmi.ERROR, vr
    finally:
        inst.free()
        fmu.close()
    # each model's table is its own: a value reference valid in one is invalid in another
    others = [Table(m) for m in variables.FMUS.values() if m != model]
    assert all(set(t.var_by_vr) != set(table.var_by_vr) for t in others)


def test_one_run_fuzzes_one_model(all_fmus):
    fmus = {2: fmi.FMU(all_fmus["paper"][2]), 3: fmi.FMU(all_fmus["free_yoke"][3])}
    try:
        with pytest.raises(ValueError, match="one model"):
            runner.Fuzzer(fmus, 0)
    finally:
        for fmu in fmus.values():
            fmu.close()
