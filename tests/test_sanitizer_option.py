"""`pytest --sanitize` really tests the instrumented binaries: without this check a
second CI pass that silently used the plain build would pass and prove nothing."""
import os
import subprocess
import zipfile


def _links_asan(fmu, tmp_path) -> bool:
    """Whether the binary inside the archive (the one FMPy loads) needs the ASan runtime."""
    with zipfile.ZipFile(fmu) as z:
        (name,) = [n for n in z.namelist() if n.startswith("binaries/") and n.endswith(".so")]
        binary = z.extract(name, tmp_path / fmu.parent.name)
    out = subprocess.run(["ldd", binary], capture_output=True, text=True, check=True).stdout
    return "libasan" in out


def test_the_session_tests_the_build_it_says(all_fmus, sanitized, tmp_path):
    for fmus in all_fmus.values():      # every model's
        for fmu in fmus.values():
            assert _links_asan(fmu, tmp_path) == sanitized, (fmu, sanitized)
    assert ("libasan" in os.environ.get("LD_PRELOAD", "")) == sanitized
