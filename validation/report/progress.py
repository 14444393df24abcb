"""The one progress bar: a line of stderr, `label [#####.....]  50.0 % detail`, redrawn in place,
for a fraction done (a long run) or a count of finished tasks (a campaign)."""
from __future__ import annotations

import sys


class ProgressBar:
    """bar(fraction, detail) draws the fraction done; bar.tick(failed) counts one finished task
    of `total` (and the failed among them)."""

    def __init__(self, label: str, total: int | None = None, stream=None, width: int = 40):
        # sys.stderr as it is now, not as it was at import (a test's capture, closed since)
        stream = sys.stderr if stream is None else stream
        self.label, self.total, self.stream, self.width, self.last = label, total, stream, width, None
        self.done = self.failed = 0

    def __call__(self, fraction: float, detail: str = "") -> None:
        filled = int(round(self.width * min(max(fraction, 0.0), 1.0)))
        if (filled, detail) == self.last:
            return
        width = len(self.last[1]) if self.last else 0
        self.last = filled, detail
        # the spaces wipe a longer detail of the line before
        self.stream.write(f"\r{self.label} [{'#' * filled}{'.' * (self.width - filled)}] "
                          f"{100 * fraction:5.1f} % {detail:<{width}}")
        if fraction >= 1.0:
            self.stream.write("\n")
        self.stream.flush()

    def tick(self, failed: bool = False) -> None:
        if not self.total:
            raise ValueError(f"ProgressBar({self.label!r}).tick: total = {self.total!r}; expected a count >= 1")
        self.done += 1
        self.failed += bool(failed)
        self(self.done / self.total, f"{self.done}/{self.total} runs finished, {self.failed} failed")
