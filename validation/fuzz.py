"""Fuzz the FMU's FMI interface: random FMI 2.0/3.0 call sequences with random values.

Every fuzz call is one FMI function on one of one to three live instances
(Co-Simulation and Model Exchange, FMI 2.0 and FMI 3.0), mostly in an order
the standard allows and sometimes not, with value references valid and
invalid and values drawn from ordinary ones and from 0, negative, huge, tiny,
NaN and +-Inf. Pointers and buffers are always valid and of the size passed:
the standard lets an FMU crash on anything else. A run fails on

  - a crash or a sanitizer report: the sanitizer build aborts the process
    (tests/test_fuzz.py runs this module in a subprocess and also looks for
    the reports' text),
  - a hang: one FMI call taking longer than call_timeout_s ends the process,
  - a Float64 value returned with status OK or Warning that is not finite,
  - a status that is not an FMI status, and a few contracts cheap to check
    on the way (log messages, lastSuccessfulTime, freed FMU states, the
    number of states, Instantiate's NULL on bad arguments),
  - with LeakSanitizer on (fuzz_env(), which --sanitize uses): memory the
    FMU allocated and did not free by the end of the run, when every
    instance has been freed.

A run is deterministic for its seed, calls and versions (the FMU is, and all
choices come from one random.Random), so a finding replays exactly:

    python -m spherical_robot.fuzz --calls 20000 --seed 1 [--sanitize] [--fmu-dir DIR]
    python -m spherical_robot.fuzz ... --trace-from K   # print every call from index K on
    python -m spherical_robot.fuzz ... --keep-going     # the first finding of each kind, all in one run

The CLI's `spherical-robot fuzz` takes the same arguments.
"""
from __future__ import annotations

import argparse
import collections
import ctypes
import faulthandler
import math
import os
import random
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from ctypes import POINTER, byref, c_bool, c_char, c_char_p, c_double, c_int, c_size_t, c_uint, c_void_p
from dataclasses import dataclass, field
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy import fmi2, fmi3
from fmpy.fmi1 import FMICallException

from .codegen import interface

STATUS_NAMES = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
LOG_CATEGORIES = frozenset(name for name, _ in interface.LOG_CATEGORIES)
STATE_NAMES = [v.name for v in interface.slot_members("state")]
NX = len(STATE_NAMES)
VAR_BY_VR = {v.vr: v for v in interface.VARIABLES}
FLOAT_VRS = [v.vr for v in interface.VARIABLES if v.type == "Float64"]
BOOLEAN_VRS = [v.vr for v in interface.VARIABLES if v.type == "Boolean"]
# value references the model does not have: gaps in the table, just past the
# end, far away and the largest unsigned int
INVALID_VRS = [12, 19, 31, 39, 51, 59, 64, 69, 75, 76, 1000, 65535, 2**31, 2**32 - 1]
SETTABLE_SLOTS = ("parameter", "input", "state")
KNOWN_SLOTS = ("state", "input")
UNKNOWN_SLOTS = ("derivative", "output", "state")

# The random values: "ordinary" is a plausible value for the variable at hand.
VALUE_KINDS = ("ordinary", "zero", "negative", "huge", "tiny", "nan", "inf", "-inf")
VALUE_WEIGHTS = (0.72, 0.04, 0.04, 0.04, 0.04, 0.04, 0.04, 0.04)
# step sizes other than ordinary ones: huge steps run into the solver's work
# bound (200000 steps, over 1 s under the sanitizers), so they are rarer, to
# keep a run of the default size fast
STEP_SPECIAL_WEIGHTS = (0.0, 1, 1, 0.25, 1, 1, 1, 1)
MAX_INSTANCES = 3
MAX_STATES = 4          # FMU states held per instance
DEFAULT_CALLS = 20000
DEFAULT_CALL_TIMEOUT_S = 30.0

# The fuzzer's model of an instance's life-cycle phase, used to prefer legal calls.
INST, INIT, EVENT, CT, STEP, TERM = "instantiated", "initialization", "event", "continuous-time", "step", "terminated"
ANY = frozenset((INST, INIT, EVENT, CT, STEP, TERM))
AFTER_INIT = frozenset((INIT, EVENT, CT, STEP, TERM))
SETTABLE = frozenset((INST, INIT, EVENT, CT, STEP))
RUNNING = frozenset((EVENT, CT, STEP))
ME_READ = frozenset((INIT, EVENT, CT, TERM))
ILLEGAL_FACTOR = 0.12   # relative weight of a call the standard does not allow now
# calls that change an instance when they return OK or Warning: Set*, DoStep, Enter*, Exit*, ...
CHANGING = tuple(f"fmi{v}{f}" for v in (2, 3) for f in ("Instantiate", "Set", "DoStep", "Enter", "Exit",
                                                          "Reset", "Terminate", "DeSerialize", "Deserialize",
                                                          "Update", "NewDiscrete"))

# C heap for every array the FMU sees: under the sanitizer, malloc from the
# global scope is ASan's, so an FMU reading or writing past a buffer's end is
# reported (ctypes arrays live in Python's small-object allocator, which would
# hide it).
_LIBC = ctypes.CDLL(None)
_calloc = _LIBC.calloc
_calloc.argtypes = [c_size_t, c_size_t]
_calloc.restype = c_void_p
_free = _LIBC.free
_free.argtypes = [c_void_p]
_free.restype = None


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


def vr_name(vr: int) -> str:
    v = VAR_BY_VR.get(vr)
    return f"{v.name} (vr {vr})" if v else f"vr {vr}"


class _Heap:
    """The arrays of one call, from the C heap (see _calloc); freed on exit."""

    def __init__(self):
        self._blocks = []

    def array(self, ctype, n: int, values=()):
        addr = _calloc(n, ctypes.sizeof(ctype))     # n = 0 still gives a unique pointer
        if not addr:
            raise MemoryError(f"calloc({n}, {ctypes.sizeof(ctype)})")
        self._blocks.append(addr)
        ptr = ctypes.cast(addr, POINTER(ctype))
        for i, v in enumerate(values):
            ptr[i] = v
        return ptr

    def bytes(self, data: bytes, ctype=c_char):
        ptr = self.array(ctype, len(data))
        ctypes.memmove(ptr, data, len(data))
        return ptr

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        for addr in self._blocks:
            _free(addr)
        self._blocks.clear()


class _Library:
    """One FMU binary, loaded once for the whole run. Instances are raw
    handles passed to fmpy's low-level functions, so that several live at once
    (fmpy's freeInstance would also unload the library)."""

    def __init__(self, version: int, fmu_path: Path):
        self.version = version
        self.md = read_model_description(str(fmu_path))
        self.unzip_dir = extract(str(fmu_path))
        kw = dict(guid=self.md.guid, unzipDirectory=self.unzip_dir,
                  modelIdentifier=self.md.coSimulation.modelIdentifier)
        # fmpy splits FMI 2's functions over the ME and CS classes; FMI 3's base class has all
        self.objects = [fmi2.FMU2Model(**kw), fmi2.FMU2Slave(**kw)] if version == 2 else [fmi3.FMU3Slave(**kw)]
        self.resources = Path(self.unzip_dir, "resources")
        self._functions = {}
        self.fatal = False

    def function(self, name: str):
        f = self._functions.get(name)
        if f is None:
            f = next(getattr(o, name) for o in self.objects if hasattr(o, name))
            self._functions[name] = f
        return f

    def call(self, name: str, *args):
        """The function's result: its status even where fmpy raises for > Warning."""
        try:
            return self.function(name)(*args)
        except FMICallException as e:
            return e.status

    def close(self, unload: bool = True):
        """Remove the extracted files; unload: also the library (not while an
        instance lives, as after a finding: the process ends soon anyway)."""
        if unload:
            for o in self.objects:
                o.freeLibrary()
        shutil.rmtree(self.unzip_dir, ignore_errors=True)


@dataclass
class _Instance:
    number: int
    version: int
    kind: str                       # "cs" | "me"
    handle: int
    keepalive: object               # what the FMU keeps pointers to (FMI 2 callbacks)
    phase: str = INST
    time: float = 0.0
    setup_done: bool = False
    x: list = field(default_factory=lambda: [0.0] * NX)
    states: list = field(default_factory=list)   # [[c_void_p, (phase, time, x)]]
    # the calls that changed it (see CHANGING), for the report of a finding:
    # the values behind one are often set long before the last calls
    history: collections.deque = field(default_factory=lambda: collections.deque(maxlen=40))
    # the last DoStep was discarded and nothing changed since: the next one
    # most likely runs into the solver's work bound again (seconds), so a
    # master, and the fuzzer, rather change something first
    discarded: bool = False

    @property
    def label(self) -> str:
        return f"#{self.number} FMI{self.version} {self.kind.upper()}"

    def meta(self):
        return (self.phase, self.time, list(self.x))

    def restore(self, meta):
        self.phase, self.time, x = meta
        self.x = list(x)


@dataclass(frozen=True)
class _Action:
    name: str
    weight: float
    phases: frozenset               # where the standard allows it
    kinds: tuple = ("cs", "me")
    versions: tuple = (2, 3)
    needs: str = ""                 # "state": the instance holds an FMU state


ACTIONS = [
    _Action("free_instance", 0.25, ANY),
    _Action("set_debug_logging", 0.5, ANY),
    _Action("setup_experiment", 1.5, frozenset((INST,)), versions=(2,)),
    _Action("enter_initialization_mode", 2.0, frozenset((INST,))),
    _Action("exit_initialization_mode", 2.5, frozenset((INIT,))),
    _Action("set_float64", 6.0, SETTABLE),
    _Action("get_float64", 6.0, AFTER_INIT),
    _Action("set_boolean", 0.8, frozenset((INST, INIT))),
    _Action("get_boolean", 0.6, AFTER_INIT),
    _Action("other_types", 0.4, AFTER_INIT),
    _Action("do_step", 9.0, frozenset((STEP,)), kinds=("cs",)),
    _Action("get_status", 0.6, frozenset((STEP, TERM)), kinds=("cs",), versions=(2,)),
    _Action("terminate", 0.3, RUNNING),
    _Action("reset", 0.3, ANY),
    _Action("get_fmu_state", 1.0, ANY),
    _Action("set_fmu_state", 1.0, ANY, needs="state"),
    _Action("free_fmu_state", 0.6, ANY, needs="state"),
    _Action("serialize_fmu_state", 0.7, ANY, needs="state"),
    _Action("deserialize_fmu_state", 0.7, ANY),
    _Action("directional_derivative", 1.2, AFTER_INIT),
    _Action("adjoint_derivative", 0.6, AFTER_INIT, versions=(3,)),
    _Action("set_time", 2.5, frozenset((EVENT, CT)), kinds=("me",)),
    _Action("set_continuous_states", 3.0, frozenset((CT,)), kinds=("me",)),
    _Action("get_continuous_states", 2.0, ME_READ, kinds=("me",)),
    _Action("get_derivatives", 4.0, ME_READ, kinds=("me",)),
    _Action("get_nominals", 0.5, ANY, kinds=("me",)),
    _Action("get_event_indicators", 0.3, ME_READ, kinds=("me",)),
    _Action("completed_integrator_step", 2.0, frozenset((CT,)), kinds=("me",)),
    _Action("enter_event_mode", 1.0, frozenset((EVENT, CT)), kinds=("me",)),
    _Action("enter_continuous_time_mode", 1.5, frozenset((EVENT,)), kinds=("me",)),
    _Action("update_discrete_states", 1.0, frozenset((EVENT,)), kinds=("me",)),
    _Action("number_of_states", 0.2, ANY, versions=(3,)),
    _Action("unsupported", 0.3, ANY),
]

INSTANCE_NAMES = [b"fuzz", b"", b"x" * 2000, b"%s%n%d%%", "Kugel-\u00df-\u30ed\u30dc".encode(),
                  b"line\nbreak", b"a\"quoted\"'name'"]
LOG_CATEGORY_CHOICES = sorted(LOG_CATEGORIES) + ["logAll", "", "LOGEVENTS", "logEvents ", "x" * 300,
                                                 "%s%n", "logStatusError\tx"]


class _Watchdog:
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


class Fuzzer:
    def __init__(self, libraries: dict, seed: int, *, call_timeout_s: float = DEFAULT_CALL_TIMEOUT_S,
                 trace_from: int | None = None, out=sys.stdout):
        self.libs = libraries
        self.versions = sorted(libraries)
        self.seed = seed
        self.rng = random.Random(seed)
        self.trace_from = trace_from
        self.out = out
        self.instances: list[_Instance] = []
        self.blobs = {v: collections.deque(maxlen=8) for v in self.versions}   # (bytes, meta)
        self.index = 0                  # fuzz calls made so far
        self.cleanup_calls = 0
        self.cleaning_up = False
        self.functions = collections.defaultdict(collections.Counter)
        self.statuses = collections.Counter()
        self.instantiated = 0
        self.log_messages = 0
        self.slowest = []               # [(seconds, call description)], longest first
        self.recent = collections.deque(maxlen=20)
        self.seconds = collections.Counter()    # time spent per function
        self._last_instance = None
        self.findings = {}              # key: report of its first occurrence (keep_going)
        self.leak_check = leak_check_enabled()     # at the end of the run, see check_leaks
        self.finding_counts = collections.Counter()
        self._numbers = 0
        self._log_problem = None
        self._weights = {}
        self._logger2 = fmi2.fmi2CallbackLoggerTYPE(self._on_log2)
        self._logger3 = fmi3.fmi3LogMessageCallback(self._on_log3)
        self._allocate = fmi2.fmi2CallbackAllocateMemoryTYPE(lambda n, size: _calloc(n, size))
        self._deallocate = fmi2.fmi2CallbackFreeMemoryTYPE(lambda p: _free(p))
        self._noop3 = fmi3.fmi3ClockUpdateCallback(lambda env: None)
        self._lock3 = fmi3.fmi3LockPreemptionCallback(lambda: None)
        self.watchdog = _Watchdog(call_timeout_s, self._report_and_print)
        self._death_callback = _sanitizer_death_callback(
            lambda: self._report_and_print("sanitizer report (above)"))

    # ----------------------------------------------------------- calls ---
    def _fmi(self, inst, name: str, *args, log=(), kind: str = "status"):
        """Make one FMI call under the watchdog, count it and check its status.
        kind: "status" (returns an FMI status), "pointer" (Instantiate), "string" or "void"."""
        on_instance = isinstance(inst, _Instance)
        lib = self.libs[inst.version] if on_instance else self.libs[inst]
        record = [self.index, inst.label if on_instance else f"FMI{inst}", name, log, None]
        self.recent.append(record)
        self._last_instance = inst if on_instance else None
        tracing = self.trace_from is not None and self.index >= self.trace_from
        if tracing:     # before the call: a crash leaves this as the last line
            print("call " + _format_record(record), file=self.out, flush=True)
        self._log_problem = None
        self.watchdog.arm()
        t0 = time.perf_counter()
        result = lib.call(name, *args)
        seconds = time.perf_counter() - t0
        self.watchdog.disarm()
        if self.cleaning_up:
            self.cleanup_calls += 1
        else:
            self.index += 1
        if kind == "status":
            record[4] = result
            check_status(name, result, pending_allowed=name == "fmi2DoStep")
            self.functions[name][STATUS_NAMES[result]] += 1
            self.statuses[STATUS_NAMES[result]] += 1
            if result == 4:
                lib.fatal = True
        elif kind == "pointer":
            record[4] = "NULL" if not result else "instance"
            self.functions[name][record[4]] += 1
        elif kind == "string":
            record[4] = result
            self.functions[name]["string"] += 1
        else:
            record[4] = "void"
            self.functions[name]["void"] += 1
        if tracing:
            print(f"  -> {_format_status(record[4])}", file=self.out, flush=True)
        self.seconds[name] += seconds
        if on_instance and isinstance(result, int) and result <= 1 and name.startswith(CHANGING):
            inst.history.append(record)
            inst.discarded = False
        if on_instance and result == 2 and name.endswith("DoStep"):
            inst.discarded = True
        if len(self.slowest) < 5 or seconds > self.slowest[-1][0]:
            self.slowest.append((seconds, _format_record(record)))
            self.slowest.sort(key=lambda s: -s[0])
            del self.slowest[5:]
        if self._log_problem:
            raise FuzzFinding(f"{name}: {self._log_problem}", (name, "log message"))
        return result

    def _on_log2(self, env, instance_name, status, category, message):
        self._on_log(2, status, category, message)

    def _on_log3(self, env, status, category, message):
        self._on_log(3, status, category, message)

    def _on_log(self, version, status, category, message):
        # an exception would not cross the C callback: note the problem, _fmi raises it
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

    # --------------------------------------------------------- values ---
    def _kind(self, weights=VALUE_WEIGHTS) -> str:
        return self.rng.choices(VALUE_KINDS, weights)[0]

    def _value(self, ordinary, weights=VALUE_WEIGHTS) -> float:
        rng, kind = self.rng, self._kind(weights)
        if kind == "ordinary":
            return ordinary()
        if kind == "zero":
            return rng.choice((0.0, -0.0))
        if kind == "negative":
            return -abs(ordinary()) if rng.random() < 0.5 else -10 ** rng.uniform(-6, 6)
        if kind == "huge":     # exactly 1e300 and the largest double, and overflow's way there
            return rng.choice((1e300, -1e300, sys.float_info.max, -sys.float_info.max,
                               rng.choice((1, -1)) * 10 ** rng.uniform(6, 300)))
        if kind == "tiny":     # the smallest subnormal and normal doubles
            return rng.choice((5e-324, -5e-324, sys.float_info.min, 10 ** rng.uniform(-320, -300)))
        return {"nan": math.nan, "inf": math.inf, "-inf": -math.inf}[kind]

    def _ordinary(self, vr: int) -> float:
        """A plausible value for the variable: near its start value, in its range."""
        rng, v = self.rng, VAR_BY_VR.get(vr)
        if v is None:
            return rng.gauss(0.0, 1.0)
        if v.name == "rtol":
            return 10 ** rng.uniform(-10, -3)
        if v.start:
            return v.start * 10 ** rng.uniform(-0.3, 0.3)
        if v.slot == "state":
            scale = {"rad": 1.5, "m": 10.0, "rad/s": 5.0, "J": 10.0}.get(v.unit, 1.0)
            return rng.uniform(-scale, scale)
        return rng.uniform(-2.0, 2.0)

    def _float_vr(self, slots=None) -> int:
        r = self.rng.random()
        if r < 0.08:
            return self.rng.choice(INVALID_VRS)
        if r < 0.11:
            return self.rng.choice(BOOLEAN_VRS)     # the wrong type
        if slots and r < 0.9:
            return self.rng.choice([v for v in FLOAT_VRS if VAR_BY_VR[v].slot in slots])
        return self.rng.choice(FLOAT_VRS)

    def _count(self) -> int:
        """How many values a get/set passes: mostly one, sometimes none or many."""
        r = self.rng.random()
        if r < 0.05:
            return 0
        if r < 0.65:
            return 1
        if r < 0.95:
            return self.rng.randint(2, 5)
        return self.rng.randint(6, 40)

    def _n_values(self, n: int) -> int:
        """FMI 3's nValues: mostly n (every variable is a scalar), sometimes not."""
        return n if self.rng.random() < 0.95 else max(0, n + self.rng.choice((-1, 1, 3)))

    def _step_size(self) -> float:
        rng, r = self.rng, self.rng.random()
        if r < 0.90:
            return 10 ** rng.uniform(-3, -1)
        if r < 0.93:
            return 10 ** rng.uniform(-1, 0.7)
        return self._value(lambda: 10 ** rng.uniform(-3, -1), STEP_SPECIAL_WEIGHTS)

    # ---------------------------------------------------------- driver ---
    def run_calls(self, calls: int, progress=None, keep_going: bool = False):
        """keep_going: record the first finding of each kind (FuzzFinding.key)
        and go on, to see them all in one long run; else stop at the first."""
        next_progress = time.monotonic() + 5.0
        while self.index < calls:
            try:
                self._one_call()
            except FuzzFinding as e:
                if not keep_going:
                    raise
                if e.key not in self.findings:
                    self.findings[e.key] = self.report(str(e))
                self.finding_counts[e.key] += 1
            if progress and time.monotonic() > next_progress:
                progress(self.index, calls)
                next_progress = time.monotonic() + 5.0

    def _one_call(self):
        rng = self.rng
        live = [i for i in self.instances if not self.libs[i.version].fatal]
        p_new = (1.0, 0.03, 0.015, 0.0)[min(len(live), MAX_INSTANCES)]
        if rng.random() < p_new and any(not self.libs[v].fatal for v in self.versions):
            self._instantiate()
            return
        if not live:                     # every library returned Fatal: nothing more to call
            self.index += 1
            return
        inst = rng.choice(live)
        actions, weights = self._choices(inst)
        action = rng.choices(actions, weights)[0]
        getattr(self, "_a_" + action.name)(inst)

    def _choices(self, inst: _Instance):
        key = (inst.version, inst.kind, inst.phase, bool(inst.states), inst.discarded)
        cached = self._weights.get(key)
        if cached is None:
            actions, weights = [], []
            for a in ACTIONS:
                if inst.version not in a.versions or (a.needs == "state" and not inst.states):
                    continue
                legal = inst.phase in a.phases and inst.kind in a.kinds
                actions.append(a)
                weight = a.weight * (1.0 if legal else ILLEGAL_FACTOR)
                if a.name == "do_step" and inst.discarded:
                    weight *= 0.1
                weights.append(weight)
            cached = self._weights[key] = (actions, weights)
        return cached

    # ----------------------------------------------------- life cycle ---
    def _instantiate(self):
        rng = self.rng
        version = rng.choice([v for v in self.versions if not self.libs[v].fatal])
        kind = rng.choice(("cs", "me"))
        lib = self.libs[version]
        name = rng.choice(INSTANCE_NAMES) if rng.random() < 0.3 else b"fuzz"
        token = lib.md.guid
        if rng.random() < 0.04:
            token = rng.choice(("", "{00000000-0000-0000-0000-000000000000}", token[:-1], token + "x"))
        valid = token == lib.md.guid
        token = token.encode()
        logging_on = rng.random() < 0.15
        visible = rng.random() < 0.5
        self._numbers += 1
        number = self._numbers
        keepalive = None
        if version == 2:
            fmu_type = fmi2.fmi2CoSimulation if kind == "cs" else fmi2.fmi2ModelExchange
            if rng.random() < 0.02:
                fmu_type, valid = rng.choice((2, -1, 99)), False
            callbacks = fmi2.fmi2CallbackFunctions()
            callbacks.logger = self._logger2
            callbacks.allocateMemory = self._allocate
            callbacks.freeMemory = self._deallocate
            callbacks.componentEnvironment = number
            keepalive = callbacks
            handle = self._fmi(version, "fmi2Instantiate", name, fmu_type, token,
                               lib.resources.as_uri().encode(), byref(callbacks), visible, logging_on,
                               log=(("name", name[:40]), ("type", fmu_type), ("token", token),
                                    ("loggingOn", logging_on)), kind="pointer")
        elif kind == "me" and rng.random() < 0.02:
            valid = False
            handle = self._fmi(version, "fmi3InstantiateScheduledExecution", name, token,
                               str(lib.resources).encode(), visible, logging_on, number, self._logger3,
                               self._noop3, self._lock3, self._lock3, log=(("name", name[:40]),),
                               kind="pointer")
        elif kind == "me":
            handle = self._fmi(version, "fmi3InstantiateModelExchange", name, token,
                               str(lib.resources).encode(), visible, logging_on, number, self._logger3,
                               log=(("name", name[:40]), ("token", token), ("loggingOn", logging_on)),
                               kind="pointer")
        else:
            event_mode = rng.random() < 0.03
            n_required = 0 if rng.random() < 0.97 else rng.randint(1, 3)
            valid = valid and not event_mode and not n_required
            with _Heap() as heap:
                required = heap.array(c_uint, n_required, [rng.choice(FLOAT_VRS) for _ in range(n_required)])
                handle = self._fmi(version, "fmi3InstantiateCoSimulation", name, token,
                                   str(lib.resources).encode(), visible, logging_on, event_mode,
                                   rng.random() < 0.5, required, n_required, number, self._logger3,
                                   fmi3.fmi3IntermediateUpdateCallback(),
                                   log=(("name", name[:40]), ("token", token), ("eventModeUsed", event_mode),
                                        ("nRequiredIntermediateVariables", n_required)), kind="pointer")
        if valid and not handle:
            raise FuzzFinding(f"FMI {version} instantiate ({kind}) returned NULL for valid arguments",
                              (version, kind, "instantiate NULL"))
        if not valid and handle:
            raise FuzzFinding(f"FMI {version} instantiate ({kind}) returned an instance for invalid "
                              f"arguments (token {token!r})", (version, kind, "instantiate invalid"))
        if handle:
            self.instantiated += 1
            inst = _Instance(number, version, kind, handle, keepalive)
            inst.history.append(self.recent[-1])
            self.instances.append(inst)

    def _a_free_instance(self, inst, free_states=None):
        if free_states is None:
            free_states = self.rng.random() < 0.8
        if free_states:
            while inst.states:
                self._free_state(inst, inst.states[-1])
        # states still held now are the FMU's to free (the standard: FreeInstance
        # frees all memory the FMU allocated)
        self._fmi(inst, f"fmi{inst.version}FreeInstance", inst.handle, kind="void")
        self.instances.remove(inst)

    def _a_set_debug_logging(self, inst):
        rng = self.rng
        on = rng.random() < 0.6
        cats = [c.encode() for c in rng.sample(LOG_CATEGORY_CHOICES, rng.choice((0, 0, 1, 1, 2, 3)))]
        with _Heap() as heap:
            arr = heap.array(c_char_p, len(cats), cats)
            self._fmi(inst, f"fmi{inst.version}SetDebugLogging", inst.handle, on, len(cats), arr,
                      log=(("loggingOn", on), ("categories", cats)))

    def _start_time(self) -> float:
        return 0.0 if self.rng.random() < 0.6 else self._value(lambda: self.rng.uniform(-10, 100))

    def _a_setup_experiment(self, inst):
        rng = self.rng
        tol_defined, stop_defined = rng.random() < 0.5, rng.random() < 0.5
        tol = self._value(lambda: 10 ** rng.uniform(-10, -2))
        start = self._start_time()
        stop = self._value(lambda: start + rng.uniform(0, 30))
        st = self._fmi(inst, "fmi2SetupExperiment", inst.handle, tol_defined, tol, start, stop_defined, stop,
                       log=(("tolerance", tol if tol_defined else None), ("startTime", start),
                            ("stopTime", stop if stop_defined else None)))
        if st <= 1:
            inst.time, inst.setup_done = start, True

    def _a_enter_initialization_mode(self, inst):
        rng = self.rng
        if inst.version == 2:
            st = self._fmi(inst, "fmi2EnterInitializationMode", inst.handle)
            start = inst.time if inst.setup_done else 0.0
        else:
            tol_defined, stop_defined = rng.random() < 0.5, rng.random() < 0.5
            tol = self._value(lambda: 10 ** rng.uniform(-10, -2))
            start = self._start_time()
            stop = self._value(lambda: start + rng.uniform(0, 30))
            st = self._fmi(inst, "fmi3EnterInitializationMode", inst.handle, tol_defined, tol, start,
                           stop_defined, stop,
                           log=(("tolerance", tol if tol_defined else None), ("startTime", start),
                                ("stopTime", stop if stop_defined else None)))
        if st <= 1:
            inst.phase, inst.time = INIT, start

    def _a_exit_initialization_mode(self, inst):
        if self._fmi(inst, f"fmi{inst.version}ExitInitializationMode", inst.handle) <= 1:
            inst.phase = STEP if inst.kind == "cs" else EVENT

    def _a_terminate(self, inst):
        if self._fmi(inst, f"fmi{inst.version}Terminate", inst.handle) <= 1:
            inst.phase = TERM

    def _a_reset(self, inst):
        if self._fmi(inst, f"fmi{inst.version}Reset", inst.handle) <= 1:
            inst.phase, inst.time, inst.setup_done, inst.x = INST, 0.0, False, [0.0] * NX

    # -------------------------------------------------------- get/set ---
    def _a_set_float64(self, inst):
        n = self._count()
        vrs = [self._float_vr(SETTABLE_SLOTS) for _ in range(n)]
        values = [self._value(lambda vr=vr: self._ordinary(vr)) for vr in vrs]
        with _Heap() as heap:
            vr_arr = heap.array(c_uint, n, vrs)
            if inst.version == 2:
                st = self._fmi(inst, "fmi2SetReal", inst.handle, vr_arr, n, heap.array(c_double, n, values),
                               log=(("vr", vrs), ("values", values)))
            else:
                nv = self._n_values(n)
                st = self._fmi(inst, "fmi3SetFloat64", inst.handle, vr_arr, n,
                               heap.array(c_double, max(n, nv), values), nv,
                               log=(("vr", vrs), ("values", values), ("nValues", nv)))
        if st <= 1:
            for vr, value in zip(vrs, values):
                if VAR_BY_VR[vr].slot == "state":
                    inst.x[STATE_NAMES.index(VAR_BY_VR[vr].name)] = value

    def _a_get_float64(self, inst):
        n = self._count()
        vrs = [self._float_vr() for _ in range(n)]
        with _Heap() as heap:
            vr_arr = heap.array(c_uint, n, vrs)
            if inst.version == 2:
                out = heap.array(c_double, n)
                name = "fmi2GetReal"
                st = self._fmi(inst, name, inst.handle, vr_arr, n, out, log=(("vr", vrs),))
            else:
                nv = self._n_values(n)
                out = heap.array(c_double, max(n, nv))
                name = "fmi3GetFloat64"
                st = self._fmi(inst, name, inst.handle, vr_arr, n, out, nv, log=(("vr", vrs), ("nValues", nv)))
            values = out[:n]
        check_finite(name, st, [vr_name(vr) for vr in vrs], values)
        if st <= 1:
            for vr, value in zip(vrs, values):
                if vr == 0:
                    inst.time = value       # the independent variable: resynchronize
                elif VAR_BY_VR[vr].slot == "state":
                    inst.x[STATE_NAMES.index(VAR_BY_VR[vr].name)] = value

    def _boolean_vrs(self, n):
        rng = self.rng
        return [rng.choice(BOOLEAN_VRS) if rng.random() < 0.8 else
                rng.choice(INVALID_VRS + FLOAT_VRS) for _ in range(n)]

    def _a_set_boolean(self, inst):
        rng = self.rng
        n = rng.choice((1, 1, 1, 1, 0, 2, 9))
        vrs = self._boolean_vrs(n)
        with _Heap() as heap:
            vr_arr = heap.array(c_uint, n, vrs)
            if inst.version == 2:   # fmi2Boolean is an int: any nonzero value is true
                values = [rng.choice((0, 1, 1, 2, -1)) for _ in range(n)]
                self._fmi(inst, "fmi2SetBoolean", inst.handle, vr_arr, n, heap.array(c_int, n, values),
                          log=(("vr", vrs), ("values", values)))
            else:
                values = [rng.random() < 0.5 for _ in range(n)]
                nv = self._n_values(n)
                self._fmi(inst, "fmi3SetBoolean", inst.handle, vr_arr, n, heap.array(c_bool, max(n, nv), values),
                          nv, log=(("vr", vrs), ("values", values), ("nValues", nv)))

    def _a_get_boolean(self, inst):
        n = self.rng.choice((1, 1, 1, 0, 2, 9))
        vrs = self._boolean_vrs(n)
        with _Heap() as heap:
            vr_arr = heap.array(c_uint, n, vrs)
            if inst.version == 2:
                self._fmi(inst, "fmi2GetBoolean", inst.handle, vr_arr, n, heap.array(c_int, n),
                          log=(("vr", vrs),))
            else:
                nv = self._n_values(n)
                self._fmi(inst, "fmi3GetBoolean", inst.handle, vr_arr, n, heap.array(c_bool, max(n, nv)), nv,
                          log=(("vr", vrs), ("nValues", nv)))

    def _a_other_types(self, inst):
        """Getters and setters of types the model has no variables of."""
        rng = self.rng
        n = rng.choice((0, 1, 1, 2))
        vrs = [rng.choice(FLOAT_VRS + INVALID_VRS) for _ in range(n)]
        if inst.version == 2:
            name, ctype = rng.choice((("fmi2GetInteger", c_int), ("fmi2SetInteger", c_int),
                                      ("fmi2GetString", c_char_p), ("fmi2SetString", c_char_p)))
        else:
            name, ctype = rng.choice((("fmi3GetInt32", ctypes.c_int32), ("fmi3SetInt64", ctypes.c_int64),
                                      ("fmi3GetUInt8", ctypes.c_uint8), ("fmi3SetFloat32", ctypes.c_float),
                                      ("fmi3GetString", c_char_p), ("fmi3SetString", c_char_p)))
        values = [b"text" if ctype is c_char_p else 1 for _ in range(n)] if "Set" in name else ()
        with _Heap() as heap:
            args = [inst.handle, heap.array(c_uint, n, vrs), n, heap.array(ctype, n, values)]
            if inst.version == 3:
                args.append(n)
            self._fmi(inst, name, *args, log=(("vr", vrs),))

    # -------------------------------------------------- co-simulation ---
    def _a_do_step(self, inst):
        rng = self.rng
        t = inst.time
        if rng.random() < 0.9:
            current = t
        else:                   # out of order: ahead, behind, beyond the tolerance, nonsense
            current = rng.choice((t + 1e-3, t - 0.01, t + 1e-7 * max(1.0, abs(t)),
                                  self._value(lambda: rng.uniform(-1, 100))))
        h = self._step_size()
        no_set = rng.random() < 0.5
        log = (("currentCommunicationPoint", current), ("communicationStepSize", h))
        if inst.version == 2:
            st = self._fmi(inst, "fmi2DoStep", inst.handle, current, h, no_set, log=log)
            if st <= 1:
                inst.time = current + h
            return
        event, terminate, early = c_bool(), c_bool(), c_bool()
        last = c_double(math.nan)
        st = self._fmi(inst, "fmi3DoStep", inst.handle, current, h, no_set, byref(event), byref(terminate),
                       byref(early), byref(last), log=log)
        check_finite("fmi3DoStep", st, ["lastSuccessfulTime"], [last.value])
        if st <= 1 and last.value != current + h:
            raise FuzzFinding(f"fmi3DoStep returned {STATUS_NAMES[st]} from {current!r} by {h!r} but "
                              f"lastSuccessfulTime = {last.value!r}, not {current + h!r}",
                              ("fmi3DoStep", "lastSuccessfulTime"))
        if st == 2 and abs(last.value - current) > 1e-9 * max(1.0, abs(current)):
            raise FuzzFinding(f"fmi3DoStep returned Discard from {current!r} but lastSuccessfulTime = "
                              f"{last.value!r}: a discarded step must leave the time where it was",
                              ("fmi3DoStep", "lastSuccessfulTime after Discard"))
        if math.isfinite(last.value):
            inst.time = last.value      # the FMU's time, also after a rejected call

    def _a_get_status(self, inst):
        rng = self.rng
        if rng.random() < 0.7:
            kind = rng.choice((fmi2.fmi2LastSuccessfulTime, fmi2.fmi2LastSuccessfulTime, fmi2.fmi2DoStepStatus, 7))
            value = c_double(math.nan)
            st = self._fmi(inst, "fmi2GetRealStatus", inst.handle, kind, byref(value), log=(("kind", kind),))
            if kind == fmi2.fmi2LastSuccessfulTime:
                check_finite("fmi2GetRealStatus", st, ["fmi2LastSuccessfulTime"], [value.value])
                if st <= 1:
                    inst.time = value.value
        else:
            kind = rng.choice((fmi2.fmi2Terminated, fmi2.fmi2PendingStatus))
            name = rng.choice(("fmi2GetBooleanStatus", "fmi2GetStatus", "fmi2GetIntegerStatus"))
            value = c_int()
            self._fmi(inst, name, inst.handle, kind, byref(value), log=(("kind", kind),))

    # ---------------------------------------------------- FMU states ---
    def _state_fn(self, inst, fmi2_name):
        """FMI 2 spells FMUstate, FMI 3 FMUState (and Deserialize without the capital S)."""
        if inst.version == 2:
            return fmi2_name
        return fmi2_name.replace("fmi2", "fmi3").replace("FMUstate", "FMUState").replace("DeSerialize", "Deserialize")

    def _a_get_fmu_state(self, inst):
        reuse = inst.states and (len(inst.states) >= MAX_STATES or self.rng.random() < 0.3)
        entry = self.rng.choice(inst.states) if reuse else [c_void_p(), None]
        st = self._fmi(inst, self._state_fn(inst, "fmi2GetFMUstate"), inst.handle, byref(entry[0]),
                       log=(("reuse", bool(reuse)),))
        if st <= 1 and entry[0]:
            entry[1] = inst.meta()
            if not reuse:
                inst.states.append(entry)

    def _a_set_fmu_state(self, inst):
        entry = self.rng.choice(inst.states)
        st = self._fmi(inst, self._state_fn(inst, "fmi2SetFMUstate"), inst.handle, entry[0],
                       log=(("state", inst.states.index(entry)),))
        if st <= 1:
            inst.restore(entry[1])

    def _free_state(self, inst, entry):
        st = self._fmi(inst, self._state_fn(inst, "fmi2FreeFMUstate"), inst.handle, byref(entry[0]),
                       log=(("state", inst.states.index(entry) if entry in inst.states else None),))
        if st <= 1:
            if entry[0]:
                raise FuzzFinding(f"{self._state_fn(inst, 'fmi2FreeFMUstate')} returned "
                                  f"{STATUS_NAMES[st]} but did not set the state pointer to NULL",
                                  (inst.version, "free state"))
            if entry in inst.states:
                inst.states.remove(entry)

    def _a_free_fmu_state(self, inst):
        if self.rng.random() < 0.1:
            self._free_state(inst, [c_void_p(), None])   # a NULL state: the call is ignored
        else:
            self._free_state(inst, self.rng.choice(inst.states))

    def _a_serialize_fmu_state(self, inst):
        rng = self.rng
        entry = rng.choice(inst.states)
        size = c_size_t()
        st = self._fmi(inst, self._state_fn(inst, "fmi2SerializedFMUstateSize"), inst.handle, entry[0],
                       byref(size))
        if st > 1:
            return
        n = size.value
        if not 0 < n < 1 << 20:
            raise FuzzFinding(f"{self._state_fn(inst, 'fmi2SerializedFMUstateSize')} returned OK with an "
                              f"implausible size of {n} bytes", (inst.version, "serialized size"))
        r = rng.random()
        length = n if r < 0.85 else rng.randint(0, n - 1) if r < 0.92 else n + rng.randint(1, 64)
        with _Heap() as heap:
            buf = heap.array(c_char if inst.version == 2 else ctypes.c_uint8, length)
            st = self._fmi(inst, self._state_fn(inst, "fmi2SerializeFMUstate"), inst.handle, entry[0], buf,
                           length, log=(("size", length), ("needed", n)))
            if st <= 1 and length >= n:
                self.blobs[inst.version].append((ctypes.string_at(buf, n), entry[1]))

    def _a_deserialize_fmu_state(self, inst):
        rng = self.rng
        blobs = self.blobs[inst.version]
        data, meta = rng.choice(blobs) if blobs else (rng.randbytes(rng.randint(0, 400)), None)
        r = rng.random()
        how = "intact"
        if r < 0.10:
            how, data = "truncated", data[:rng.randint(0, max(0, len(data) - 1))]
        elif r < 0.18:
            how, data = "extended", data + rng.randbytes(rng.randint(1, 64))
        elif r < 0.30 and data:
            how, raw = "corrupted", bytearray(data)
            for _ in range(rng.randint(1, 3)):
                raw[rng.randrange(len(raw))] ^= 1 << rng.randrange(8)
            data = bytes(raw)
        elif r < 0.34:
            how, data = "random", rng.randbytes(len(data))
        elif r < 0.37:
            how, data = "empty", b""
        reuse = inst.states and (len(inst.states) >= MAX_STATES or rng.random() < 0.3)
        entry = rng.choice(inst.states) if reuse else [c_void_p(), None]
        with _Heap() as heap:
            buf = heap.bytes(data, c_char if inst.version == 2 else ctypes.c_uint8)
            st = self._fmi(inst, self._state_fn(inst, "fmi2DeSerializeFMUstate"), inst.handle, buf, len(data),
                           byref(entry[0]), log=(("buffer", how), ("size", len(data)), ("reuse", bool(reuse))))
        if st <= 1 and entry[0]:
            entry[1] = meta if meta is not None else inst.meta()
            if not reuse:
                inst.states.append(entry)

    # ------------------------------------------------- derivatives ---
    def _partial_vrs(self, slots, n):
        rng = self.rng
        return [rng.choice([v for v in FLOAT_VRS if VAR_BY_VR[v].slot in slots]) if rng.random() < 0.85 else
                rng.choice(INVALID_VRS + FLOAT_VRS + BOOLEAN_VRS) for _ in range(n)]

    def _partial(self, inst, adjoint: bool):
        rng = self.rng
        nu = rng.choice((0, 1, 1, 2, 3, 5, 11))
        nk = rng.choice((0, 1, 1, 2, 3, 5, 15))
        unknowns, knowns = self._partial_vrs(UNKNOWN_SLOTS, nu), self._partial_vrs(KNOWN_SLOTS, nk)
        n_seed, n_sens = (nu, nk) if adjoint else (nk, nu)
        seed = [self._value(lambda: rng.gauss(0.0, 1.0)) for _ in range(n_seed)]
        if inst.version == 2:
            name = "fmi2GetDirectionalDerivative"
            with _Heap() as heap:
                out = heap.array(c_double, n_sens)
                st = self._fmi(inst, name, inst.handle, heap.array(c_uint, nu, unknowns), nu,
                               heap.array(c_uint, nk, knowns), nk, heap.array(c_double, n_seed, seed), out,
                               log=(("unknowns", unknowns), ("knowns", knowns), ("seed", seed)))
                values = out[:n_sens]
        else:
            name = "fmi3GetAdjointDerivative" if adjoint else "fmi3GetDirectionalDerivative"
            pass_seed, pass_sens = n_seed, n_sens
            if rng.random() < 0.05:
                pass_seed, pass_sens = rng.choice(((n_seed + 1, n_sens), (n_seed, max(0, n_sens - 1)), (0, 0)))
            with _Heap() as heap:
                out = heap.array(c_double, max(n_sens, pass_sens))
                st = self._fmi(inst, name, inst.handle, heap.array(c_uint, nu, unknowns), nu,
                               heap.array(c_uint, nk, knowns), nk,
                               heap.array(c_double, max(n_seed, pass_seed), seed), pass_seed, out, pass_sens,
                               log=(("unknowns", unknowns), ("knowns", knowns), ("seed", seed),
                                    ("nSeed", pass_seed), ("nSensitivity", pass_sens)))
                values = out[:n_sens]
        rows = knowns if adjoint else unknowns
        # garbage in, garbage out, or an FMU that should have said Error: told apart in the report
        if not all(map(math.isfinite, seed)):
            context = " (a seed is not finite)"
        elif max(map(abs, seed), default=0.0) > 1e10:
            context = " (all seeds finite, one beyond 1e10)"
        else:
            context = " (all seeds finite and at most 1e10)"
        check_finite(name, st, [f"sensitivity of {vr_name(vr)}" for vr in rows], values, context)

    def _a_directional_derivative(self, inst):
        self._partial(inst, adjoint=False)

    def _a_adjoint_derivative(self, inst):
        self._partial(inst, adjoint=True)

    # ------------------------------------------------ model exchange ---
    def _nx(self) -> int:
        return NX if self.rng.random() < 0.9 else self.rng.choice([n for n in range(0, NX + 3) if n != NX])

    def _a_set_time(self, inst):
        rng = self.rng
        t = self._value(lambda: inst.time + rng.uniform(0.0, 0.01) if rng.random() < 0.9 else rng.uniform(-10, 10))
        if self._fmi(inst, f"fmi{inst.version}SetTime", inst.handle, t, log=(("time", t),)) <= 1:
            inst.time = t

    def _a_set_continuous_states(self, inst):
        rng = self.rng
        n = self._nx()
        base = inst.x + [0.0] * max(0, n - NX)
        values = [self._value(lambda i=i: base[i] + rng.gauss(0.0, 0.01), (0.94,) + (0.06 / 7,) * 7)
                  for i in range(n)]
        with _Heap() as heap:
            st = self._fmi(inst, f"fmi{inst.version}SetContinuousStates", inst.handle,
                           heap.array(c_double, n, values), n, log=(("x", values),))
        if st <= 1 and n == NX:
            inst.x = values

    def _me_get(self, inst, name, what):
        n = self._nx()
        with _Heap() as heap:
            out = heap.array(c_double, n)
            st = self._fmi(inst, name, inst.handle, out, n, log=(("n", n),))
            values = out[:n]
        check_finite(name, st, [f"{what}[{i}] ({STATE_NAMES[i] if i < NX else '?'})" for i in range(n)], values)
        return st, values

    def _a_get_continuous_states(self, inst):
        st, values = self._me_get(inst, f"fmi{inst.version}GetContinuousStates", "x")
        if st <= 1 and len(values) == NX:
            inst.x = values

    def _a_get_derivatives(self, inst):
        name = "fmi2GetDerivatives" if inst.version == 2 else "fmi3GetContinuousStateDerivatives"
        self._me_get(inst, name, "der")

    def _a_get_nominals(self, inst):
        self._me_get(inst, f"fmi{inst.version}GetNominalsOfContinuousStates", "nominal")

    def _a_get_event_indicators(self, inst):
        n = 0 if self.rng.random() < 0.7 else self.rng.randint(1, 3)
        name = f"fmi{inst.version}GetEventIndicators"
        with _Heap() as heap:
            out = heap.array(c_double, n)
            st = self._fmi(inst, name, inst.handle, out, n, log=(("n", n),))
            check_finite(name, st, [f"indicator[{i}]" for i in range(n)], out[:n])

    def _a_completed_integrator_step(self, inst):
        no_set = self.rng.random() < 0.5
        if inst.version == 2:
            enter, term = c_int(), c_int()
        else:
            enter, term = c_bool(), c_bool()
        self._fmi(inst, f"fmi{inst.version}CompletedIntegratorStep", inst.handle, no_set, byref(enter),
                  byref(term), log=(("noSetFMUStatePriorToCurrentPoint", no_set),))

    def _a_enter_event_mode(self, inst):
        if self._fmi(inst, f"fmi{inst.version}EnterEventMode", inst.handle) <= 1:
            inst.phase = EVENT

    def _a_enter_continuous_time_mode(self, inst):
        if self._fmi(inst, f"fmi{inst.version}EnterContinuousTimeMode", inst.handle) <= 1:
            inst.phase = CT

    def _a_update_discrete_states(self, inst):
        if inst.version == 2:
            info = fmi2.fmi2EventInfo()
            st = self._fmi(inst, "fmi2NewDiscreteStates", inst.handle, byref(info))
            if info.nextEventTimeDefined:
                check_finite("fmi2NewDiscreteStates", st, ["nextEventTime"], [info.nextEventTime])
            return
        flags = [c_bool() for _ in range(5)]
        next_time = c_double()
        st = self._fmi(inst, "fmi3UpdateDiscreteStates", inst.handle, *[byref(f) for f in flags], byref(next_time))
        if flags[4].value:
            check_finite("fmi3UpdateDiscreteStates", st, ["nextEventTime"], [next_time.value])

    def _a_number_of_states(self, inst):
        n = c_size_t(99)
        name = self.rng.choice(("fmi3GetNumberOfContinuousStates", "fmi3GetNumberOfEventIndicators"))
        st = self._fmi(inst, name, inst.handle, byref(n))
        want = NX if name == "fmi3GetNumberOfContinuousStates" else 0
        if st <= 1 and n.value != want:
            raise FuzzFinding(f"{name} returned {n.value}, but the modelDescription declares {want}",
                              (name, "count"))

    def _a_unsupported(self, inst):
        """Functions of features the FMU does not have (clocks, binaries,
        dependencies, input/output derivatives, ...): they must say so, not crash."""
        rng = self.rng
        n = rng.choice((0, 1, 1, 2))
        vr_values = [rng.choice(FLOAT_VRS + INVALID_VRS) for _ in range(n)]
        with _Heap() as heap:
            vrs = heap.array(c_uint, n, vr_values)

            def arr(ctype, values=()):
                return heap.array(ctype, n, values)

            u64 = ctypes.c_uint64
            if inst.version == 2:
                table = {
                    "fmi2GetRealOutputDerivatives": lambda: (vrs, n, arr(c_int, [1] * n), arr(c_double)),
                    "fmi2SetRealInputDerivatives": lambda: (vrs, n, arr(c_int, [1] * n), arr(c_double, [0.5] * n)),
                    "fmi2CancelStep": lambda: (),
                    "fmi2GetStringStatus": lambda: (fmi2.fmi2PendingStatus, byref(c_char_p())),
                }
            else:
                table = {
                    "fmi3GetOutputDerivatives": lambda: (vrs, n, arr(ctypes.c_int32, [1] * n), arr(c_double), n),
                    "fmi3EnterStepMode": lambda: (),
                    "fmi3EvaluateDiscreteStates": lambda: (),
                    "fmi3EnterConfigurationMode": lambda: (),
                    "fmi3ExitConfigurationMode": lambda: (),
                    "fmi3GetClock": lambda: (vrs, n, arr(c_bool)),
                    "fmi3SetClock": lambda: (vrs, n, arr(c_bool, [True] * n)),
                    "fmi3GetIntervalDecimal": lambda: (vrs, n, arr(c_double), arr(c_int)),
                    "fmi3GetIntervalFraction": lambda: (vrs, n, arr(u64), arr(u64), arr(c_int)),
                    "fmi3GetShiftDecimal": lambda: (vrs, n, arr(c_double)),
                    "fmi3GetShiftFraction": lambda: (vrs, n, arr(u64), arr(u64)),
                    "fmi3SetIntervalDecimal": lambda: (vrs, n, arr(c_double, [0.1] * n)),
                    "fmi3SetIntervalFraction": lambda: (vrs, n, arr(u64, [1] * n), arr(u64, [10] * n)),
                    "fmi3SetShiftDecimal": lambda: (vrs, n, arr(c_double, [0.1] * n)),
                    "fmi3SetShiftFraction": lambda: (vrs, n, arr(u64, [1] * n), arr(u64, [10] * n)),
                    "fmi3GetBinary": lambda: (vrs, n, arr(c_size_t), arr(fmi3.fmi3Binary), n),
                    "fmi3SetBinary": lambda: (vrs, n, arr(c_size_t, [1] * n),
                                              arr(fmi3.fmi3Binary, [heap.bytes(b"x", ctypes.c_uint8)] * n), n),
                    "fmi3GetNumberOfVariableDependencies": lambda: (rng.choice(FLOAT_VRS), byref(c_size_t())),
                    "fmi3GetVariableDependencies": lambda: (rng.choice(FLOAT_VRS), arr(c_size_t), arr(c_uint),
                                                            arr(c_size_t), arr(c_int), n),
                    "fmi3ActivateModelPartition": lambda: (rng.choice(FLOAT_VRS + INVALID_VRS),
                                                           self._value(lambda: inst.time)),
                }
            name = rng.choice(sorted(table))
            args = table[name]()
            self._fmi(inst, name, inst.handle, *args, log=(("n", n), ("vr", vr_values)) if args else ())
        if rng.random() < 0.1:      # the functions without an instance
            name, want = rng.choice({2: (("fmi2GetVersion", b"2.0"), ("fmi2GetTypesPlatform", b"default")),
                                     3: (("fmi3GetVersion", b"3.0"),)}[inst.version])
            got = self._fmi(inst, name, kind="string")
            if got != want:
                raise FuzzFinding(f"{name} returned {got!r}, not {want!r}", (name, "value"))

    # --------------------------------------------------------- end ---
    def cleanup(self):
        """Free what is left; these calls are counted apart from the fuzz calls."""
        self.cleaning_up = True
        for inst in list(self.instances):
            if not self.libs[inst.version].fatal:
                self._a_free_instance(inst, free_states=True)
        self.instances.clear()

    def check_leaks(self, keep_going=False):
        """After cleanup: every instance and FMU state was freed, so nothing
        the FMU allocated may be left (FreeInstance frees what the FMU
        allocated, FMU states included)."""
        if not self.leak_check:
            return
        leaks = fmu_leaks()
        if leaks:
            e = FuzzFinding(f"LeakSanitizer: {len(leaks)} leaks of memory the FMU allocated, e.g.\n"
                            + "\n".join(leaks[:3]), ("leak",), whole_run=True)
            if not keep_going:
                raise e
            self.findings[e.key] = self.report(str(e), whole_run=True)
            self.finding_counts[e.key] += len(leaks)

    def close(self):
        self.watchdog.close()
        self._death_callback = _sanitizer_death_callback(None)

    def stats(self) -> dict:
        return {
            "seed": self.seed,
            "calls": self.index,
            "cleanup_calls": self.cleanup_calls,
            "leak_check": self.leak_check,
            "instances": self.instantiated,
            "log_messages": self.log_messages,
            "statuses": {s: self.statuses.get(s, 0) for s in STATUS_NAMES[:5]},
            "functions": {name: dict(c) for name, c in sorted(self.functions.items())},
            "slowest": list(self.slowest),
            "seconds_per_function": dict(self.seconds.most_common()),
            "findings": [{**r, "count": self.finding_counts[k]} for k, r in self.findings.items()],
        }

    def report(self, finding: str, whole_run: bool = False) -> dict:
        """The finding with what replays it: the seed, the index of the call
        that failed (the last one made) and the calls before it."""
        index = self.recent[-1][0] if self.recent else self.index
        if whole_run:
            return {"seed": self.seed, "finding": finding, "index": index, "recent": [], "history": []}
        inst = self._last_instance
        return {"seed": self.seed, "finding": finding, "index": index,
                "recent": [_format_record(r) for r in self.recent],
                "instance": inst.label if inst else None,
                "history": [_format_record(r) for r in inst.history] if inst else []}

    def _report_and_print(self, finding: str):
        """Called from the watchdog or the sanitizer's death callback: the process ends next."""
        print(format_failure(self.report(finding)), file=sys.stderr, flush=True)


def _format_status(status) -> str:
    return STATUS_NAMES[status] if isinstance(status, int) and 0 <= status < len(STATUS_NAMES) else str(status)


def _format_record(record) -> str:
    index, label, name, log, status = record
    args = ", ".join(f"{k}={_short(v)}" for k, v in log)
    result = "" if status is None else f" -> {_format_status(status)}"
    return f"[{index}] {label} {name}({args}){result}"


def _short(v) -> str:
    """Arguments as Python literals, long lists and strings cut."""
    if isinstance(v, list):
        items = ", ".join(_short(x) for x in v[:12])
        return f"[{items}, ... ({len(v)} in all)]" if len(v) > 12 else f"[{items}]"
    if isinstance(v, bytes) and len(v) > 40:
        return repr(v[:40]) + f"... ({len(v)} bytes)"
    return repr(v)


def _sanitizer_death_callback(report=None):
    """A sanitizer report ends the process inside the FMU call, before Python
    could print anything; ASan and UBSan call this callback first, so the
    report names the seed, the call index and the last calls. report=None
    removes it again (a leak report at exit comes after the interpreter has
    gone). Returns the callback, which must be kept alive."""
    callback = ctypes.CFUNCTYPE(None)(report) if report else ctypes.CFUNCTYPE(None)()
    for lib in os.environ.get("LD_PRELOAD", "").split():
        if "san" not in Path(lib).name:
            continue
        try:
            setter = ctypes.CDLL(lib).__sanitizer_set_death_callback
        except (OSError, AttributeError):
            continue
        setter.argtypes = [ctypes.CFUNCTYPE(None)]
        setter.restype = None
        setter(callback)
    return callback


def format_failure(report: dict) -> str:
    k = report["index"]
    lines = [f"fuzz: FINDING at call {k} (seed {report['seed']}): {report['finding']}"]
    if report["recent"]:
        lines.append(f"fuzz: the last {len(report['recent'])} calls, oldest first:")
        lines += [f"  {r}" for r in report["recent"]]
    if report.get("history"):
        lines.append(f"fuzz: the calls that changed {report['instance']} (OK or Warning), oldest first:")
        lines += [f"  {r}" for r in report["history"]]
    lines.append(f"fuzz: replay with --seed {report['seed']} --calls {k + 1} "
                 f"--trace-from {max(0, k - 20)} (and the same --versions and build)")
    return "\n".join(lines)


def format_summary(stats: dict, failures: int = 0) -> str:
    s = stats["statuses"]
    lines = [f"fuzz: {stats['calls']} calls, seed {stats['seed']}, {failures} failures; statuses "
             + ", ".join(f"{name} {s[name]}" for name in STATUS_NAMES[:5])
             + f"; {stats['instances']} instances, {stats['log_messages']} log messages, "
             f"{stats['cleanup_calls']} calls to clean up, leak check {'on' if stats.get('leak_check') else 'off'}"]
    if "seconds" in stats:
        lines[0] += f"; {stats['seconds']:.1f} s"
    lines.append("fuzz: calls per function:")
    for name, counts in stats["functions"].items():
        total = sum(counts.values())
        detail = ", ".join(f"{k} {v}" for k, v in sorted(counts.items(), key=lambda kv: -kv[1]))
        lines.append(f"  {name:38s} {total:7d}  ({detail})")
    if stats.get("seconds_per_function"):
        top = list(stats["seconds_per_function"].items())[:5]
        lines.append("fuzz: time in the FMU, most first: " + ", ".join(f"{n} {t:.2f} s" for n, t in top))
    if stats["slowest"]:
        lines.append("fuzz: slowest calls:")
        lines += [f"  {sec:8.3f} s  {desc}" for sec, desc in stats["slowest"]]
    return "\n".join(lines)


def default_fmus(sanitize: bool, fmu_dir: Path | None = None) -> dict:
    """The FMUs in fmu_dir if there, else built there (default out/fuzz[-sanitize] in the
    working directory)."""
    from . import build
    out = Path(fmu_dir) if fmu_dir else Path("out") / ("fuzz-sanitize" if sanitize else "fuzz")
    paths = {v: out / f"fmi{v}" / f"{build.MODEL_IDENTIFIER}.fmu" for v in (2, 3)}
    if fmu_dir and all(p.exists() for p in paths.values()):
        return paths
    return build.build(out, sanitize=sanitize)


def under_sanitizer() -> bool:
    return "libasan" in os.environ.get("LD_PRELOAD", "")


def leak_check_enabled() -> bool:
    """LeakSanitizer runs when ASAN_OPTIONS says detect_leaks=1 (the last setting wins)."""
    found = re.findall(r"detect_leaks=(\w+)", os.environ.get("ASAN_OPTIONS", ""))
    return under_sanitizer() and bool(found) and found[-1] in ("1", "true")


def fuzz_env(base: dict | None = None) -> dict:
    """sanitizer_env() with LeakSanitizer on, but without its check at exit:
    the interpreter's own memory is not ours to check, so fuzz.run checks
    once at the end of the run and keeps only leaks the FMU allocated."""
    from . import build
    env = build.sanitizer_env(base)
    env["ASAN_OPTIONS"] += ":detect_leaks=1:leak_check_at_exit=0"
    return env


def fmu_leaks() -> list[str]:
    """LeakSanitizer's reports of memory allocated in the FMU's binary and no
    longer reachable. The libraries must still be loaded, so that the report
    can name them. Python's own allocations (reported too, as the interpreter
    keeps pointers where LeakSanitizer does not look) are left out."""
    try:
        check = ctypes.CDLL(None).__lsan_do_recoverable_leak_check
    except AttributeError:
        return []
    check.restype = c_int
    sys.stderr.flush()
    with tempfile.TemporaryFile() as tmp:       # the report goes to fd 2
        saved = os.dup(2)
        os.dup2(tmp.fileno(), 2)
        try:
            found = check()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        tmp.seek(0)
        text = tmp.read().decode("utf-8", "replace")
    if not found:
        return []
    binary = f"{interface.MODEL_IDENTIFIER}.so"
    blocks = re.split(r"\n(?=(?:Direct|Indirect) leak of)", text)
    return ["\n".join(b.strip().splitlines()[:6]) for b in blocks if "leak of" in b and binary in b]


def run(calls: int, seed: int, versions=(2, 3), fmus: dict | None = None, *,
        call_timeout_s: float = DEFAULT_CALL_TIMEOUT_S, progress=None, trace_from: int | None = None,
        keep_going: bool = False) -> dict:
    """Make `calls` random FMI calls; returns the statistics: calls, statuses,
    calls per function and status, the slowest calls. Raises FuzzFailure at
    the first finding, or with keep_going lists the first of each kind under
    "findings". fmus: {version: path}, default: built (with the sanitizers
    when this process runs under them). progress: None, True (print to
    stderr) or a function (calls made, calls)."""
    fmus = fmus or default_fmus(under_sanitizer())
    if progress is True:
        def progress(done, total):
            print(f"fuzz: {done}/{total} calls", file=sys.stderr, flush=True)
    libraries = {v: _Library(v, Path(fmus[v])) for v in versions}
    fuzzer = Fuzzer(libraries, seed, call_timeout_s=call_timeout_s, trace_from=trace_from)
    t0 = time.perf_counter()
    try:
        try:
            fuzzer.run_calls(calls, progress, keep_going)
            fuzzer.cleanup()
            fuzzer.check_leaks(keep_going)
        except FuzzFinding as e:
            raise FuzzFailure({**fuzzer.stats(),
                               **fuzzer.report(str(e), e.whole_run)}) from None
        stats = fuzzer.stats()
        stats["seconds"] = time.perf_counter() - t0
        return stats
    finally:
        fuzzer.close()
        for lib in libraries.values():
            lib.close(unload=not fuzzer.instances)


# ---------------------------------------------------------------- CLI ---
def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--calls", type=int, default=DEFAULT_CALLS, help="number of FMI calls")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--sanitize", action="store_true",
                   help="fuzz the AddressSanitizer/UBSan build (re-runs itself with the runtimes preloaded)")
    p.add_argument("--fmu-dir", help="use DIR/fmi2 and DIR/fmi3 (built there if missing; default: "
                                     "out/fuzz or out/fuzz-sanitize in the working directory)")
    p.add_argument("--versions", default="2,3", help="FMI versions to fuzz, e.g. 3 or 2,3")
    p.add_argument("--call-timeout", type=float, default=DEFAULT_CALL_TIMEOUT_S,
                   help="seconds one FMI call may take before it counts as a hang")
    p.add_argument("--trace-from", type=int, metavar="K", help="print every call from index K on (replay)")
    p.add_argument("--no-leak-check", action="store_true",
                   help="with --sanitize: leave LeakSanitizer off (its check at the end takes about 10 s)")
    p.add_argument("--keep-going", action="store_true",
                   help="go on after a finding and report the first of each kind at the end")
    p.add_argument("--quiet", action="store_true", help="no progress lines")


def command(args) -> int:
    versions = tuple(sorted({int(v) for v in str(args.versions).split(",")}))
    if not set(versions) <= {2, 3}:
        raise SystemExit(f"--versions {args.versions}: expected 2, 3 or 2,3")
    if args.sanitize and not under_sanitizer():
        # the runtimes must be loaded before the interpreter starts: build, then run again under them
        from . import build
        fmus = default_fmus(True, args.fmu_dir)
        cmd = [sys.executable, "-m", "spherical_robot.fuzz", "--calls", str(args.calls), "--seed", str(args.seed),
               "--sanitize", "--fmu-dir", str(Path(fmus[2]).parents[1]), "--versions", args.versions,
               "--call-timeout", str(args.call_timeout)]
        if args.trace_from is not None:
            cmd += ["--trace-from", str(args.trace_from)]
        cmd += ["--keep-going"] * args.keep_going + ["--quiet"] * args.quiet
        env = build.sanitizer_env() if args.no_leak_check else fuzz_env()
        rc = subprocess.call(cmd, env=env)
        return rc if rc >= 0 else 128 - rc
    fmus = default_fmus(args.sanitize, args.fmu_dir)
    which = "sanitizer build" if under_sanitizer() else "build"
    print(f"fuzz: seed {args.seed}, {args.calls} calls, FMI {' and '.join(map(str, versions))}, {which} in "
          f"{Path(fmus[versions[0]]).parents[1]}", flush=True)
    try:
        stats = run(args.calls, args.seed, versions, fmus, call_timeout_s=args.call_timeout,
                    progress=None if args.quiet else True, trace_from=args.trace_from,
                    keep_going=args.keep_going)
    except FuzzFailure as e:
        print(format_failure(e.report), flush=True)
        print(format_summary(e.report, failures=1), flush=True)
        return 1
    for finding in stats["findings"]:
        print(format_failure(finding) + f"\nfuzz: this kind of finding occurred {finding['count']} times",
              flush=True)
    failures = sum(f["count"] for f in stats["findings"])
    print(format_summary(stats, failures), flush=True)
    if stats["findings"]:
        print(f"fuzz: {len(stats['findings'])} kinds of findings", flush=True)
    return 1 if failures else 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m spherical_robot.fuzz", description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(parser)
    return command(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
