"""What ends a fuzz run or is reported, and the checks every status and every
returned Float64 value get."""
from __future__ import annotations

import math

from ..fmu.fmi import STATUS_NAMES


class FuzzFinding(Exception):
    """A check failed; the message names the call, the variable and the value.
    key groups findings of one kind (function and check), for keep_going;
    whole_run: the finding is about the run, not about its last calls."""

    def __init__(self, message: str, key=None, whole_run: bool = False):
        super().__init__(message)
        self.key = key or message
        self.whole_run = whole_run


class FuzzFailure(Exception):
    """run() stopped at a finding; report holds the seed, the call index, the
    last calls and the statistics up to the finding."""

    def __init__(self, report: dict):
        super().__init__(report["finding"])
        self.report = report


def check_status(function: str, status, *, pending_allowed: bool = False) -> None:
    """An FMI function returns one of the standard's statuses."""
    top = 5 if pending_allowed else 4
    if not isinstance(status, int) or not 0 <= status <= top:
        raise FuzzFinding(f"{function} returned {status!r}, which is not an FMI status",
                          (function, "status"))


def check_finite(function: str, status: int, names, values, context: str = "") -> None:
    """Float64 values returned with OK or Warning are finite. With Discard or
    Error the standard leaves the outputs undefined, so they are not checked."""
    if status > 1:
        return
    for name, value in zip(names, values):
        if not math.isfinite(value):
            # one kind per variable, but not per sensitivity (there are hundreds)
            what = "sensitivity" if name.startswith("sensitivity") else name.split(" (vr")[0]
            raise FuzzFinding(f"{function} returned {STATUS_NAMES[status]} with {name} = {value!r}, "
                              f"which is not finite{context}", (function, what, "not finite" + context))
