"""The fuzzer's model of each live instance: its life-cycle phase (to prefer
the calls the standard allows now), time and states (to make ordinary values
ordinary), the FMU states it holds, and the calls that changed it (for the
report of a finding)."""
from __future__ import annotations

import collections
from dataclasses import dataclass, field

INST, INIT, EVENT, CT, STEP, TERM = "instantiated", "initialization", "event", "continuous-time", "step", "terminated"
ANY = frozenset((INST, INIT, EVENT, CT, STEP, TERM))
AFTER_INIT = frozenset((INIT, EVENT, CT, STEP, TERM))
SETTABLE = frozenset((INST, INIT, EVENT, CT, STEP))
RUNNING = frozenset((EVENT, CT, STEP))
ME_READ = frozenset((INIT, EVENT, CT, TERM))


@dataclass
class Instance:
    number: int
    version: int
    kind: str                       # "cs" | "me"
    handle: int
    keepalive: object               # what the FMU keeps pointers to (FMI 2 callbacks)
    phase: str = INST
    time: float = 0.0
    setup_done: bool = False
    x: list = field(default_factory=list)     # the states: the model's number of them, 0 at first
    states: list = field(default_factory=list)   # [[c_void_p, (phase, time, x)]]
    # the calls that changed it (see calls.CHANGING), for the report of a
    # finding: the values behind one are often set long before the last calls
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
