"""A fuzz run: which instance and which action come next, going on after a
finding (keep_going), freeing what is left at the end and the leak check, the
statistics and the report of a finding; run() for a run of a size and seed."""
from __future__ import annotations

import collections
import random
import sys
import time
from pathlib import Path

from ..fmu import build, fmi
from ..codegen import variables
from . import sanitizers
from .actions import ACTIONS, Actions
from .calls import Caller
from .checks import FuzzFailure, FuzzFinding
from .instances import Instance
from .report import format_failure, format_record
from .values import Table, Values

MAX_INSTANCES = 3
ILLEGAL_FACTOR = 0.12   # relative weight of a call the standard does not allow now
DEFAULT_CALLS = 20000
DEFAULT_CALL_TIMEOUT_S = 30.0


class Fuzzer:
    """fmus: {version: fmi.FMU}, of one model. Every choice comes from one
    random.Random(seed), so a run replays exactly."""

    def __init__(self, fmus: dict, seed: int, *, call_timeout_s: float = DEFAULT_CALL_TIMEOUT_S,
                 trace_from: int | None = None, out=sys.stdout):
        self.versions = sorted(fmus)
        self.seed = seed
        self.rng = random.Random(seed)
        tables = {v: Table.of(fmu) for v, fmu in fmus.items()}
        self.table = tables[self.versions[0]]
        if {t.model.key for t in tables.values()} != {self.table.model.key}:
            raise ValueError(f"the FMUs of one fuzz run must be of one model, not "
                             f"{sorted(t.model.identifier for t in tables.values())}")
        self.model = self.table.model
        self.call = Caller(fmus, call_timeout_s=call_timeout_s, on_hang=self._report_and_print,
                           trace_from=trace_from, out=out)
        self.actions = Actions(self.call, Values(self.rng, self.table))
        self.findings = {}              # key: report of its first occurrence (keep_going)
        self.finding_counts = collections.Counter()
        self.leak_check = sanitizers.leak_check_enabled()     # at the end of the run, see check_leaks
        self._weights = {}
        self._death_callback = sanitizers.death_callback(
            lambda: self._report_and_print("sanitizer report (above)"))

    def run_calls(self, calls: int, progress=None, keep_going: bool = False):
        """keep_going: record the first finding of each kind (FuzzFinding.key)
        and go on, to see them all in one long run; else stop at the first."""
        next_progress = time.monotonic() + 5.0
        while self.call.index < calls:
            try:
                self._one_call()
            except FuzzFinding as e:
                if not keep_going:
                    raise
                if e.key not in self.findings:
                    self.findings[e.key] = self.report(str(e))
                self.finding_counts[e.key] += 1
            if progress and time.monotonic() > next_progress:
                progress(self.call.index, calls)
                next_progress = time.monotonic() + 5.0

    def _one_call(self):
        rng = self.rng
        live = [i for i in self.actions.instances if i.version not in self.call.fatal]
        p_new = (1.0, 0.03, 0.015, 0.0)[min(len(live), MAX_INSTANCES)]
        if rng.random() < p_new and any(v not in self.call.fatal for v in self.versions):
            self.actions.instantiate()
            return
        if not live:                     # every library returned Fatal: count the call not made
            self.call.index += 1
            return
        inst = rng.choice(live)
        actions, weights = self._choices(inst)
        action = rng.choices(actions, weights)[0]
        getattr(self.actions, action.name)(inst)

    def _choices(self, inst: Instance):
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

    def cleanup(self):
        """Free what is left; these calls are counted apart from the fuzz calls."""
        self.call.cleaning_up = True
        for inst in list(self.actions.instances):
            if inst.version not in self.call.fatal:
                self.actions.free_instance(inst, free_states=True)
        self.actions.instances.clear()

    def check_leaks(self, keep_going=False):
        """After cleanup: every instance and FMU state was freed, so nothing
        the FMU allocated may be left (FreeInstance frees what the FMU
        allocated, FMU states included)."""
        if not self.leak_check:
            return
        leaks = sanitizers.fmu_leaks([self.model.identifier])
        if leaks:
            e = FuzzFinding(f"LeakSanitizer: {len(leaks)} leaks of memory the FMU allocated, e.g.\n"
                            + "\n".join(leaks[:3]), ("leak",), whole_run=True)
            if not keep_going:
                raise e
            self.findings[e.key] = self.report(str(e), whole_run=True)
            self.finding_counts[e.key] += len(leaks)

    def close(self):
        self.call.close()
        self._death_callback = sanitizers.death_callback(None)

    def stats(self) -> dict:
        c = self.call
        return {
            "model": self.model.key,
            "identifier": self.model.identifier,
            "seed": self.seed,
            "calls": c.index,
            "cleanup_calls": c.cleanup_calls,
            "leak_check": self.leak_check,
            "instances": self.actions.instantiated,
            "log_messages": c.log_messages,
            "statuses": {s: c.statuses.get(s, 0) for s in fmi.STATUS_NAMES[:5]},
            "functions": {name: dict(counts) for name, counts in sorted(c.functions.items())},
            "slowest": list(c.slowest),
            "seconds_per_function": dict(c.seconds.most_common()),
            "findings": [{**r, "count": self.finding_counts[k]} for k, r in self.findings.items()],
        }

    def report(self, finding: str, whole_run: bool = False) -> dict:
        """The finding with what replays it: the seed, the index of the call
        that failed (the last one made) and the calls before it."""
        c = self.call
        index = c.recent[-1][0] if c.recent else c.index
        replay = {"model": self.model.key, "identifier": self.model.identifier, "seed": self.seed}
        if whole_run:
            return {**replay, "finding": finding, "index": index, "recent": [], "history": []}
        inst = c.last_instance
        return {**replay, "finding": finding, "index": index,
                "recent": [format_record(r) for r in c.recent],
                "instance": inst.label if inst else None,
                "history": [format_record(r) for r in inst.history] if inst else []}

    def _report_and_print(self, finding: str):
        """Called from the watchdog or the sanitizer's death callback: the process ends next."""
        print(format_failure(self.report(finding)), file=sys.stderr, flush=True)


def default_fmus(sanitize: bool, fmu_dir: Path | None = None) -> dict:
    """Every model's FMUs, {model key: {version: path}}: those in fmu_dir if all are there,
    else built there (default out/fuzz[-sanitize] in the working directory)."""
    out = Path(fmu_dir) if fmu_dir else Path("out") / ("fuzz-sanitize" if sanitize else "fuzz")
    paths = {m.key: {v: out / f"fmi{v}" / f"{m.identifier}.fmu" for v in (2, 3)}
             for m in variables.FMUS.values()}
    if fmu_dir and all(p.exists() for model in paths.values() for p in model.values()):
        return paths
    return build.build(out, sanitize=sanitize)


def run(calls: int, seed: int, versions=(2, 3), fmus: dict | None = None, *, model: str = "paper",
        call_timeout_s: float = DEFAULT_CALL_TIMEOUT_S, progress=None, trace_from: int | None = None,
        keep_going: bool = False) -> dict:
    """Make `calls` random FMI calls on one model's FMUs; returns the statistics:
    calls, statuses, calls per function and status, the slowest calls. Raises
    FuzzFailure at the first finding, or with keep_going lists the first of
    each kind under "findings". fmus: {version: path} of one model, default:
    the FMUs of `model` (paper | free-yoke), built (with the sanitizers when
    this process runs under them). progress: None, True (print to stderr) or
    a function (calls made, calls)."""
    fmus = fmus or default_fmus(sanitizers.under_sanitizer())[variables.fmu(model).key]
    if progress is True:
        def progress(done, total):
            print(f"fuzz: {done}/{total} calls", file=sys.stderr, flush=True)
    opened = {v: fmi.FMU(fmus[v]) for v in versions}
    fuzzer = Fuzzer(opened, seed, call_timeout_s=call_timeout_s, trace_from=trace_from)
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
        for fmu in opened.values():
            # not while an instance lives, as after a finding: the process ends soon anyway
            fmu.close(unload=not fuzzer.actions.instances)
