"""The FMI test suite again, against the AddressSanitizer + UBSan build of
both FMUs: a child pytest with the sanitizer runtimes preloaded
(build.sanitizer_env) and SR_SANITIZE=1, which makes conftest build the
instrumented binaries. Any sanitizer report aborts the child."""
import subprocess
import sys
from pathlib import Path

from spherical_robot import build

REPO = Path(__file__).resolve().parent.parent

SUITE = ["tests/test_fmi_robustness.py", "tests/test_fmu_state.py", "tests/test_agreement.py",
         "tests/test_physics.py"]
REPORTS = ("AddressSanitizer", "LeakSanitizer", "UndefinedBehaviorSanitizer", "runtime error:")


def test_fmi_suite_passes_under_address_and_undefined_behaviour_sanitizers():
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *SUITE],
                          cwd=REPO, env=build.sanitizer_env(), capture_output=True, text=True,
                          timeout=1200)
    out = proc.stdout + proc.stderr
    summary = out.strip().splitlines()[-1] if out.strip() else "(no output)"
    print(f"sanitizer suite: {summary}")
    for marker in REPORTS:
        assert marker not in out, f"sanitizer report:\n{out[-8000:]}"
    assert proc.returncode == 0, f"the suite failed under the sanitizers:\n{out[-8000:]}"
    assert " passed" in summary
