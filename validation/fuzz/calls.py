"""One FMI call of a fuzz run: made under the watchdog, counted, its status
and log messages checked, and recorded for the trace and the report of a finding."""
from __future__ import annotations

import collections
import sys
import time

from fmpy import fmi2, fmi3

from ..fmu import fmi
from .checks import FuzzFinding, check_status
from .heap import calloc, free
from .instances import Instance
from .report import format_record
from .values import LOG_CATEGORIES
from .watchdog import Watchdog

# calls that change an instance when they return OK or Warning: Set*, DoStep, Enter*, Exit*, ...
CHANGING = tuple(f"fmi{v}{f}" for v in (2, 3) for f in ("Instantiate", "Set", "DoStep", "Enter", "Exit",
                                                          "Reset", "Terminate", "DeSerialize", "Deserialize",
                                                          "Update", "NewDiscrete"))


class Caller:
    """Makes the calls of a run on fmus ({version: fmi.FMU}); on_hang(finding)
    is called from the watchdog just before it ends the process."""

    def __init__(self, fmus: dict, *, call_timeout_s: float, on_hang, trace_from: int | None = None,
                 out=sys.stdout):
        self.fmus = fmus
        self.trace_from = trace_from
        self.out = out
        self.fatal = set()              # versions whose library returned Fatal: nothing more to call there
        self.index = 0                  # fuzz calls made so far
        self.cleanup_calls = 0
        self.cleaning_up = False
        self.functions = collections.defaultdict(collections.Counter)
        self.statuses = collections.Counter()
        self.log_messages = 0
        self.slowest = []               # [(seconds, call description)], longest first
        self.recent = collections.deque(maxlen=20)
        self.seconds = collections.Counter()    # time spent per function
        self.last_instance = None
        self._log_problem = None
        # the callbacks the instances are made with, alive as long as the run
        self.logger2 = fmi2.fmi2CallbackLoggerTYPE(self._on_log2)
        self.logger3 = fmi3.fmi3LogMessageCallback(self._on_log3)
        self.allocate = fmi2.fmi2CallbackAllocateMemoryTYPE(lambda n, size: calloc(n, size))
        self.deallocate = fmi2.fmi2CallbackFreeMemoryTYPE(lambda p: free(p))
        self.clock_update = fmi3.fmi3ClockUpdateCallback(lambda env: None)
        self.lock_preemption = fmi3.fmi3LockPreemptionCallback(lambda: None)
        self.watchdog = Watchdog(call_timeout_s, on_hang)

    def __call__(self, target, name: str, *args, log=(), kind: str = "status"):
        """Call the function `name` (as fmi.function_name takes it) of target, an
        Instance or a version (for the functions without an instance), under the
        watchdog; count it and check its status. kind: "status" (returns an FMI
        status), "pointer" (Instantiate), "string" or "void"."""
        on_instance = isinstance(target, Instance)
        version = target.version if on_instance else target
        full = fmi.function_name(version, name)
        record = [self.index, target.label if on_instance else f"FMI{version}", full, log, None]
        self.recent.append(record)
        self.last_instance = target if on_instance else None
        tracing = self.trace_from is not None and self.index >= self.trace_from
        if tracing:     # before the call: a crash leaves this as the last line
            print("call " + format_record(record), file=self.out, flush=True)
        self._log_problem = None
        self.watchdog.arm()
        t0 = time.perf_counter()
        result = self.fmus[version].functions(name, *args)
        seconds = time.perf_counter() - t0
        self.watchdog.disarm()
        if self.cleaning_up:
            self.cleanup_calls += 1
        else:
            self.index += 1
        if kind == "status":
            record[4] = result
            check_status(full, result, pending_allowed=full == "fmi2DoStep")
            self.functions[full][fmi.STATUS_NAMES[result]] += 1
            self.statuses[fmi.STATUS_NAMES[result]] += 1
            if result == fmi.FATAL:
                self.fatal.add(version)
        elif kind == "pointer":
            record[4] = "NULL" if not result else "instance"
            self.functions[full][record[4]] += 1
        elif kind == "string":
            record[4] = result
            self.functions[full]["string"] += 1
        else:
            record[4] = "void"
            self.functions[full]["void"] += 1
        if tracing:
            print(f"  -> {fmi.status_name(record[4])}", file=self.out, flush=True)
        self.seconds[full] += seconds
        if on_instance and isinstance(result, int) and result <= 1 and full.startswith(CHANGING):
            target.history.append(record)
            target.discarded = False
        if on_instance and result == fmi.DISCARD and full.endswith("DoStep"):
            target.discarded = True
        if len(self.slowest) < 5 or seconds > self.slowest[-1][0]:
            self.slowest.append((seconds, format_record(record)))
            self.slowest.sort(key=lambda s: -s[0])
            del self.slowest[5:]
        if self._log_problem:
            raise FuzzFinding(f"{full}: {self._log_problem}", (full, "log message"))
        return result

    def _on_log2(self, env, instance_name, status, category, message):
        self._on_log(2, status, category, message)

    def _on_log3(self, env, status, category, message):
        self._on_log(3, status, category, message)

    def _on_log(self, version, status, category, message):
        # an exception would not cross the C callback: note the problem, the call raises it
        self.log_messages += 1
        text = message.decode("utf-8", "replace") if message else ""
        cat = category.decode("utf-8", "replace") if category else None
        problem = None
        if not 0 <= status <= 4:
            problem = f"log message with status {status}, not an FMI status"
        elif cat not in LOG_CATEGORIES:
            problem = f"log message in category {cat!r}, not one of the declared log categories"
        elif version == 2 and "%" in text.replace("%%", ""):
            problem = "unescaped % in an FMI 2 log message (the logger takes a printf format)"
        if problem and self._log_problem is None:
            self._log_problem = f"{problem}: {text!r}"

    def close(self):
        self.watchdog.close()
