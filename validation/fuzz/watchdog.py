"""The watchdog of a fuzz run: a call that hangs is a finding."""
from __future__ import annotations

import faulthandler
import os
import sys
import threading
import time


class Watchdog:
    """Ends the process when one FMI call takes longer than limit_s: a hang is
    a finding, and a C function cannot be interrupted from Python. ctypes
    releases the GIL during the call, so this thread runs while the main
    thread waits in the FMU. (faulthandler.dump_traceback_later per call would
    do the same but starts a thread each time: about 40 us a call.)"""

    def __init__(self, limit_s: float, report):
        self.limit_s = limit_s
        self._report = report
        self._deadline = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="fuzz-watchdog", daemon=True)
        self._thread.start()

    def arm(self):
        self._deadline = time.monotonic() + self.limit_s

    def disarm(self):
        self._deadline = None

    def _run(self):
        poll = min(0.2, self.limit_s / 4)
        while not self._stop.wait(poll):
            deadline = self._deadline
            if deadline is not None and time.monotonic() > deadline:
                try:
                    self._report(f"hang: the call has not returned after {self.limit_s:g} s")
                    faulthandler.dump_traceback(all_threads=True)
                finally:
                    sys.stdout.flush()
                    sys.stderr.flush()
                    os._exit(1)

    def close(self):
        self._stop.set()
        self._thread.join()

