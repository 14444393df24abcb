"""Checks run through the C masters sr_drive_<model> (fmu_src/drivers/): threads,
instantiate/free cycles, valgrind memcheck on the full manoeuvre and the
AddressSanitizer/UBSan build with leak checking, for every model; the default
rtol's accuracy and the one-hour run of the paper's model."""
import json
import math
import os
import shutil
import subprocess

import numpy as np
import pytest

from spherical_robot.fmu import build
from spherical_robot.model import scenarios
from spherical_robot.engines import native



def turning_10ms(model: str) -> list[str]:
    """sr_drive's arguments for the paper's 30 s manoeuvre at 10 ms steps, with the model's defaults."""
    return native.scenario_args(scenarios.TURNING, step=0.01, model=model)


def threads_6s(model: str) -> list[str]:
    return (native.scenario_args(scenarios.TURNING, step=0.01, t_end=6.0, model=model)
            + ["--instances", "64", "--threads", "8"])


def cycles(count: int):
    return lambda model: ["--count", str(count), "--step", "0.01"]


FREE_HOUR = native.scenario_args(scenarios.FREE, {"rtol": 1e-10}, step=0.01, t_end=3600.0)


def sanitizer_driver_env():
    """The drivers link the sanitizer runtimes themselves; leaks are checked
    at exit, and any report fails the run."""
    return dict(os.environ, ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:halt_on_error=1",
                UBSAN_OPTIONS=build.UBSAN_OPTIONS)


def test_dense_solvers_leave_round_off_residuals(cmake_build):
    proc = subprocess.run([str(cmake_build / "sr_linalg_test")], capture_output=True, text=True)
    r = json.loads(proc.stdout)
    assert r["row_interchanges"] > 0, "no pivoting happened: the test proves nothing about it"
    assert proc.returncode == 0 and r["ok"], r


def test_default_rtol_meets_1e_6_rad_heading_in_few_steps(cmake_build, tmp_path):
    """The 30 s manoeuvre at the default rtol and 10 ms steps, against rtol = 1e-11:
    the heading within 1e-6 rad, and about one solver step per communication step
    (the solver's own step is near 35 ms; a broken LU solve once made it 40,000)."""
    runs = {}
    for label, params in (("default", {}), ("tight", {"rtol": 1e-11})):
        out = tmp_path / f"{label}.csv"
        r = native.run(cmake_build, "run", native.scenario_args(scenarios.TURNING, params, step=0.01)
                       + ["--record", "phi,theta", "--out", str(out)])
        runs[label] = (r, np.genfromtxt(out, delimiter=",", names=True))
    (r, run), (_, ref) = runs["default"], runs["tight"]
    error = np.max(np.abs(run["phi"] - ref["phi"]))
    print(f"default rtol: {r['solver']['steps']:.0f} steps, max heading error {error:.2e} rad")
    assert error < 1e-6
    assert r["solver"]["steps"] <= 1.5 * r["communication_steps"], r["solver"]


def test_64_instances_on_8_threads_match_one_at_a_time(cmake_build, model):
    r = native.run(cmake_build, "threads",
                   native.scenario_args(scenarios.TURNING, step=0.01, t_end=8.0, model=model.key)
                   + ["--instances", "64", "--threads", "8"], model=model.key)
    print(f"threads ({model.identifier}): {r}")
    assert r["instances_distinct"], "instances with different m_P gave equal results: the check is void"
    assert r["identical"], f"{r['differing_instances']} of 64 instances differ when stepped from threads"


def test_10000_instantiate_free_cycles_keep_memory_flat(cmake_build, model):
    r = native.run(cmake_build, "cycles", cycles(10000)(model.key), model=model.key)
    print(f"cycles ({model.identifier}): {r}")
    # one page of slack for the C library's arena bookkeeping
    assert r["private_rss_growth_kb"] <= 4, f"resident memory grew by {r['private_rss_growth_kb']} kB over 10,000 cycles"


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind is not installed")
@pytest.mark.parametrize("command,args_of", [
    ("run", turning_10ms),
    ("cycles", cycles(300)),
], ids=["turning-30s", "cycles"])
def test_valgrind_memcheck_reports_no_errors_or_leaks(cmake_build, model, command, args_of):
    wrapper = ["valgrind", "--error-exitcode=99", "--leak-check=full", "--show-leak-kinds=all",
               "--errors-for-leak-kinds=all", "--track-origins=yes", "-q"]
    r = native.run(cmake_build, command, args_of(model.key), wrapper=wrapper, model=model.key)
    assert r["stderr"].strip() == "", f"valgrind reported:\n{r['stderr']}"


@pytest.mark.parametrize("command,args_of", [
    ("run", turning_10ms),
    ("threads", threads_6s),
    ("cycles", cycles(10000)),
], ids=["turning-30s", "threads", "cycles"])
@pytest.mark.slow
def test_sanitizer_build_of_the_drivers_is_clean(sanitizer_build, model, command, args_of):
    r = native.run(sanitizer_build["cmake"], command, args_of(model.key), env=sanitizer_driver_env(),
                   model=model.key)
    for marker in ("AddressSanitizer", "LeakSanitizer", "runtime error"):
        assert marker not in r["stderr"], r["stderr"]


@pytest.mark.slow
def test_one_hour_of_free_motion_conserves_energy_with_flat_memory(cmake_build):
    r = native.run(cmake_build, "run", FREE_HOUR + ["--energy"])
    rss = r["private_rss_kb"]
    print(f"one hour of free motion: {r['wall_s'][0]:.1f} s wall, {r['solver']['steps']:.0f} steps, "
          f"max |E - E0|/|E0| = {r['energy_drift_max']:.3g}, resident memory {min(rss)}..{max(rss)} kB")
    assert math.isfinite(r["energy_drift_max"]) and r["energy_drift_max"] < 1e-6
    assert len(rss) == 11 and max(rss) - rss[1] <= 4, f"memory grew during the run: {rss} kB"
