"""The fuzzer's random arguments, from the fuzzed model's variable table and one
random.Random: values (ordinary ones and 0, negative, huge, tiny, NaN, +-Inf),
value references valid and invalid, counts, step sizes."""
from __future__ import annotations

import math
import random
import sys

from ..codegen import variables

LOG_CATEGORIES = frozenset(name for name, _ in variables.LOG_CATEGORIES)


class Table:
    """The variables of the fuzzed model, from its variable table."""

    def __init__(self, model: variables.Model):
        self.model = model
        self.state_names = [v.name for v in model.slot_members("state")]
        self.nx = len(self.state_names)
        self.nz = len(model.indicators)     # event indicators (the Coulomb floor's)
        self.var_by_vr = {v.vr: v for v in model.variables}
        self.float_vrs = [v.vr for v in model.variables if v.type == "Float64"]
        self.boolean_vrs = [v.vr for v in model.variables if v.type == "Boolean"]
        self._float_vrs_in = {}         # slots: their Float64 value references (float_vrs_in)
        # value references the model does not have: the ends of its table's gaps, just
        # past the end, far away and the largest unsigned int
        vrs = self.var_by_vr
        self.invalid_vrs = (sorted({vr + d for vr in vrs for d in (-1, 1) if vr + d >= 0} - set(vrs))
                            + [max(vrs) + 2, 1000, 65535, 2**31, 2**32 - 1])

    @classmethod
    def of(cls, fmu) -> "Table":
        """The table of the model an FMU (fmi.FMU) holds, as its modelDescription names it."""
        return cls(variables.model_of_fmu(fmu.md.modelName))

    def vr_name(self, vr: int) -> str:
        v = self.var_by_vr.get(vr)
        return f"{v.name} (vr {vr})" if v else f"vr {vr}"

    def float_vrs_in(self, slots) -> tuple[int, ...]:
        """The Float64 value references of these slots, in table order (kept per slots: a
        tenth of the fuzz calls' time went to building the list anew on every call)."""
        key = tuple(slots)
        found = self._float_vrs_in.get(key)
        if found is None:
            found = self._float_vrs_in[key] = tuple(v for v in self.float_vrs if self.var_by_vr[v].slot in key)
        return found

    def set_state(self, x: list, vr: int, value: float) -> None:
        """x[i] = value if vr is the i-th state."""
        v = self.var_by_vr[vr]
        if v.slot == "state":
            x[self.state_names.index(v.name)] = value


SETTABLE_SLOTS = ("parameter", "input", "state")
KNOWN_SLOTS = ("state", "input")
UNKNOWN_SLOTS = ("derivative", "output", "state")

# "ordinary" is a plausible value for the variable at hand
VALUE_KINDS = ("ordinary", "zero", "negative", "huge", "tiny", "nan", "inf", "-inf")
VALUE_WEIGHTS = (0.72, 0.04, 0.04, 0.04, 0.04, 0.04, 0.04, 0.04)
# step sizes other than ordinary ones: huge steps run into the solver's work
# bound (200000 steps, over 1 s under the sanitizers), so they are rarer, to
# keep a run of the default size fast
STEP_SPECIAL_WEIGHTS = (0.0, 1, 1, 0.25, 1, 1, 1, 1)

INSTANCE_NAMES = [b"fuzz", b"", b"x" * 2000, b"%s%n%d%%", "Kugel-\u00df-\u30ed\u30dc".encode(),
                  b"line\nbreak", b"a\"quoted\"'name'"]
LOG_CATEGORY_CHOICES = sorted(LOG_CATEGORIES) + ["logAll", "", "LOGEVENTS", "logEvents ", "x" * 300,
                                                 "%s%n", "logStatusError\tx"]


class Values:
    """Every random argument of a run; rng is the run's one random.Random, table the
    fuzzed model's."""

    def __init__(self, rng: random.Random, table: Table):
        self.rng = rng
        self.table = table

    def kind(self, weights=VALUE_WEIGHTS) -> str:
        return self.rng.choices(VALUE_KINDS, weights)[0]

    def value(self, ordinary, weights=VALUE_WEIGHTS) -> float:
        """A value of a random kind; ordinary() makes an ordinary one."""
        rng, kind = self.rng, self.kind(weights)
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

    def ordinary(self, vr: int) -> float:
        """A plausible value for the variable: near its start value, in its range."""
        rng, v = self.rng, self.table.var_by_vr.get(vr)
        if v is None:
            return rng.gauss(0.0, 1.0)
        if v.name == "rtol":
            return 10 ** rng.uniform(-10, -3)
        if v.start:
            return v.start * 10 ** rng.uniform(-0.3, 0.3)
        if v.slot == "state":
            scale = {"rad": 1.5, "m": 10.0, "rad/s": 5.0, "J": 10.0}.get(v.unit, 1.0)
            return rng.uniform(-scale, scale)
        if v.slot == "parameter" and v.min is not None and v.min >= 0.0:
            # off at its start 0 (mu, k_alpha, the motor limits): off, or on within its range
            return 0.0 if rng.random() < 0.5 else rng.uniform(0.0, 2.0)
        return rng.uniform(-2.0, 2.0)

    def float_vr(self, slots=None) -> int:
        """Mostly a Float64 variable (of slots, if given), sometimes an invalid
        one or a Boolean (the wrong type)."""
        r, table = self.rng.random(), self.table
        if r < 0.08:
            return self.rng.choice(table.invalid_vrs)
        # a model may have no Booleans or no variable of the slots (the controller: no states)
        if r < 0.11 and table.boolean_vrs:
            return self.rng.choice(table.boolean_vrs)
        if slots and r < 0.9 and table.float_vrs_in(slots):
            return self.rng.choice(table.float_vrs_in(slots))
        return self.rng.choice(table.float_vrs)

    def boolean_vrs(self, n: int) -> list[int]:
        rng, table = self.rng, self.table
        return [rng.choice(table.boolean_vrs) if table.boolean_vrs and rng.random() < 0.8 else
                rng.choice(table.invalid_vrs + table.float_vrs) for _ in range(n)]

    def partial_vrs(self, slots, n: int) -> list[int]:
        """Knowns or unknowns of a partial derivative: mostly of slots."""
        rng, table = self.rng, self.table
        return [rng.choice(table.float_vrs_in(slots)) if table.float_vrs_in(slots) and rng.random() < 0.85 else
                rng.choice(table.invalid_vrs + table.float_vrs + table.boolean_vrs) for _ in range(n)]

    def count(self) -> int:
        """How many values a get/set passes: mostly one, sometimes none or many."""
        r = self.rng.random()
        if r < 0.05:
            return 0
        if r < 0.65:
            return 1
        if r < 0.95:
            return self.rng.randint(2, 5)
        return self.rng.randint(6, 40)

    def n_values(self, n: int) -> int:
        """FMI 3's nValues: mostly n (every variable is a scalar), sometimes not."""
        return n if self.rng.random() < 0.95 else max(0, n + self.rng.choice((-1, 1, 3)))

    def nx(self) -> int:
        """The number of states a Model Exchange call passes: mostly right."""
        nx = self.table.nx
        return nx if self.rng.random() < 0.9 else self.rng.choice([n for n in range(0, nx + 3) if n != nx])

    def step_size(self) -> float:
        rng, r = self.rng, self.rng.random()
        if r < 0.90:
            return 10 ** rng.uniform(-3, -1)
        if r < 0.93:
            return 10 ** rng.uniform(-1, 0.7)
        return self.value(lambda: 10 ** rng.uniform(-3, -1), STEP_SPECIAL_WEIGHTS)

    def start_time(self) -> float:
        return 0.0 if self.rng.random() < 0.6 else self.value(lambda: self.rng.uniform(-10, 100))
