"""The documentation's examples run as they are written: docs/interface.md's loop with one's
own torques, on the session's FMU, prints what the page says it prints."""
import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _example(page: Path, heading: str) -> str:
    """The first python block after `heading` in page."""
    text = page.read_text()
    after = text[text.index(heading):]
    return re.search(r"```python\n(.*?)```", after, re.S).group(1)


def test_the_own_torques_example_runs_and_prints_what_the_page_says(fmus, tmp_path):
    page = REPO / "docs" / "interface.md"
    code = _example(page, "## Driving the FMU with your own torques")
    assert '"DIR/fmi3/SphericalRobot.fmu"' in code
    script = tmp_path / "example.py"
    script.write_text(code.replace("DIR/fmi3/SphericalRobot.fmu", str(fmus[3])))
    printed = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, check=True,
                             cwd=tmp_path).stdout.strip()
    assert f"It prints `{printed}`" in page.read_text()
