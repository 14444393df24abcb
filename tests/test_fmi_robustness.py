"""Robustness of the FMU at its FMI 2.0 and 3.0 interfaces.

Illegal call sequences, invalid parameters, non-finite inputs, bad
communication steps, singular configurations, a solver that cannot meet its
tolerance, corrupted serialized FMU states and the logger: each is rejected
with the right status and a message that says what was wrong, and leaves the
instance exactly (bitwise) as it was. The tests talk to the FMU through fmpy's
low-level classes so that they see every status and every log message.

Every test runs for every model (SphericalRobot and SphericalRobotFreeYoke): the
variables each model has come from its variable table. Where the models behave
differently, at theta = 90 deg, the expectation follows the model's equations
(see "4. singularities").
"""
from __future__ import annotations

import ctypes
import itertools
import math
import re
import threading
import time
from dataclasses import dataclass

import numpy as np
import pytest
from conftest import model_params

from spherical_robot.model import equations
from spherical_robot.fmu import fmi
from spherical_robot.codegen import variables

OK, WARNING, DISCARD, ERROR = fmi.OK, fmi.WARNING, fmi.DISCARD, fmi.ERROR
STATUS_NAME = dict(enumerate(fmi.STATUS_NAMES[:5]))
VERSIONS = [2, 3]
versions = pytest.mark.parametrize("version", VERSIONS)


# ------------------------------------------------ the models' variables ---
def names_of(model: variables.Model, slot: str) -> list[str]:
    """The model's variables of a slot of its table (state, input, output: the
    outputs that are not states, parameter), in the table's order."""
    return [v.name for v in model.slot_members(slot)]


def float_parameters(model: variables.Model) -> list[str]:
    return [v.name for v in model.slot_members("parameter") if v.type == "Float64"]


def tunable_parameters(model: variables.Model) -> list[str]:
    return [v.name for v in model.slot_members("parameter") if v.variability == "tunable"]


NON_FINITE = [math.nan, math.inf, -math.inf]

# What the tests expect of each Float64 parameter of any model (the table must
# not have one they do not know, test_parameter_table_is_covered): how a message
# states its allowed range (the initialization check and the setter word it
# differently, "> 0" or "(0, inf)": either names the range), values outside it,
# and for the tunable ones a value inside it that Step Mode takes.
NON_NEGATIVE = r">= ?0\b|\[0, inf\]"
# a mass or length: the smallest the FMU takes, its declared min
POSITIVE = {n: rf">= {variables.PAPER.by_name[n].min:g}\b" for n in ("m_H", "m_Y", "m_P", "R_s", "R_p")}
ALLOWED_RANGE = {**POSITIVE,
                 "g": NON_NEGATIVE, "k_psi_dot": NON_NEGATIVE, "k_beta": NON_NEGATIVE,
                 "d_beta": NON_NEGATIVE, "rtol": r"\[1e-12, 0\.1\]", "k_alpha": NON_NEGATIVE,
                 "d_alpha": NON_NEGATIVE, "mu": NON_NEGATIVE, "T_s_max": NON_NEGATIVE,
                 "T_p_max": NON_NEGATIVE, "psi_dot_max": NON_NEGATIVE, "beta_dot_ref_max": NON_NEGATIVE}
OUT_OF_RANGE = {**{n: (0.0, -1.0, 9e-7) for n in ("m_H", "m_Y", "m_P", "R_s", "R_p")}, "g": (-9.81,),
                **{n: (-1.0,) for n in ("k_psi_dot", "k_beta", "d_beta", "k_alpha", "d_alpha", "mu", "T_s_max",
                                        "T_p_max", "psi_dot_max", "beta_dot_ref_max")},
                "rtol": (0.0, 9e-13, 0.11, 1.0, 1.5, -1.0)}
IN_RANGE = {"k_psi_dot": 10.0, "k_beta": 0.0, "d_beta": 5.0, "rtol": 1e-8, "k_alpha": 2.0, "d_alpha": 0.1,
            "mu": 0.5, "T_s_max": 2.0, "T_p_max": 1.5, "psi_dot_max": 30.0, "beta_dot_ref_max": 3.0}

# A running instance: servo on, moving, so that every state and output matters
# (the free-yoke model's yoke pitch too).
RUN_START = {"servo": True, "theta": 0.1, "theta_dot": 0.3, "psi_dot": 0.5}
YOKE_PITCH_START = {"alpha": 0.05, "alpha_dot": -0.1}
RUN_INPUTS = {"T_s": 0.01, "T_p": -0.02, "psi_dot_ref": 1.0, "beta_ref": 0.2}
H = 0.05          # communication step
WARM_UP = 4       # steps before the bad call, so that the solver has a memory
CONTINUE = 8      # steps compared after it


def run_start(model: variables.Model) -> dict:
    return {**RUN_START, **{n: x for n, x in YOKE_PITCH_START.items() if n in model.by_name}}


def running(robot):
    """The robot started (initialized) from run_start."""
    return robot.start(**run_start(robot.model))


# ------------------------------------------------------------------ logging ---
@dataclass(frozen=True)
class Message:
    status: int
    category: str
    text: str

    def __str__(self):
        return f"[{STATUS_NAME.get(self.status, self.status)} {self.category}] {self.text}"


def assert_finite(what, values):
    """Behaviour 7: whatever the FMU returns with status OK is a finite number."""
    values = np.atleast_1d(np.asarray(values, dtype=float))
    assert np.all(np.isfinite(values)), f"{what} returned OK with non-finite values {values}"


# ------------------------------------------------------------ the instance ---
class Robot(fmi.Instance):
    """One FMU instance (Co-Simulation or Model Exchange) of either FMI version.

    Calls return the FMI status instead of raising, and reach the functions of
    both interfaces (a Co-Simulation instance must refuse Model Exchange
    calls); the FMU's log messages are collected in `log` (all of them) and
    handed out by `take_log` (new ones)."""

    _names = itertools.count()

    def __init__(self, fmu: fmi.FMU, kind="CS", logging_on=True):
        self.log: list[Message] = []
        self._taken = 0
        self.model = variables.model_of_fmu(fmu.md.modelName)
        self.states = names_of(self.model, "state")
        self.outputs = names_of(self.model, "output")
        # everything an importer can observe of a running Co-Simulation instance
        self.observed = ["time"] + self.states + self.outputs
        super().__init__(fmu, kind.lower(), f"robot{next(self._names)}", logging_on=logging_on,
                         logger=lambda status, category, text: self.log.append(Message(status, category, text)),
                         functions=fmu.functions, strict=False)
        self.closed = False

    def take_log(self):
        new = self.log[self._taken:]
        self._taken = len(self.log)
        return new

    # ---- values
    def set(self, **values):
        """Set Float64 and Boolean variables by name; Error stops at the first failing call."""
        return super().set(values)

    def try_get(self, *names):
        status, values = super().try_get(names)
        if status == OK:
            assert_finite(f"Get{names}", values)
        return status, values

    def get(self, *names):
        status, values = self.try_get(*names)
        assert status == OK, f"Get{names} returned {STATUS_NAME[status]}: {self.take_log()}"
        return values

    def value(self, name):
        return float(self.get(name)[0])

    # ---- life cycle
    def enter_init(self, start_time=0.0):
        """fmi2SetupExperiment + fmi2EnterInitializationMode, or fmi3EnterInitializationMode."""
        return super().enter_initialization_mode(start_time)

    def enter_initialization_mode(self, start_time=0.0):
        """EnterInitializationMode alone: without FMI 2's SetupExperiment."""
        return super().enter_initialization_mode(start_time, setup_experiment=False)

    def exit_init(self):
        status = self.exit_initialization_mode()
        if status == OK and self.kind == "me":
            status = self.enter_continuous_time_mode()
        return status

    def start(self, **values):
        """Set start values and initialize (Model Exchange: into Continuous-Time
        Mode); any status but OK fails the test."""
        for what, call in (("Set", lambda: self.set(**values)), ("EnterInitializationMode", self.enter_init),
                           ("ExitInitializationMode", self.exit_init)):
            status = call()
            assert status == OK, f"{what}: {STATUS_NAME[status]}: {self.take_log()}"
        return self

    def do_step(self, t, h):
        status = super().do_step(t, h)
        if status == OK and self.version == 3:
            assert_finite("DoStep lastSuccessfulTime", self.last_successful_time)
        return status

    def set_debug_logging(self, on, categories=()):
        array = (ctypes.c_char_p * len(categories))(*[c.encode() for c in categories])
        return self.call("SetDebugLogging", bool(on), len(categories), array)

    # ---- Model Exchange
    def set_time(self, t):
        return self.call("SetTime", t)

    def set_states(self, x):
        return self.set_continuous_states(x)

    def _vector(self, name, n):
        out = (ctypes.c_double * n)()
        status = self.call(name, out, n)
        if status == OK:
            assert_finite(name, list(out))
        return status, np.array(out)

    def try_states(self):
        return self._vector("GetContinuousStates", len(self.states))

    def try_derivatives(self):
        return self._vector("GetContinuousStateDerivatives", len(self.states))

    # ---- FMU state
    def get_state(self):
        status, state = self.functions.get_fmu_state(self.component)
        assert status == OK, self.take_log()
        return state

    def free_state(self, state):
        assert super().free_state(state) == OK, self.take_log()

    def serialize(self):
        """The current FMU state, serialized."""
        state = self.get_state()
        status, blob = self.functions.serialize_fmu_state(self.component, state)
        assert status == OK, self.take_log()
        self.free_state(state)
        return blob

    def deserialize(self, blob):
        """(status, state): the state is NULL unless the status is OK."""
        return self.functions.deserialize_fmu_state(self.component, blob)

    def close(self):
        if self.closed:
            return
        self.closed = True
        self.free()


# ----------------------------------------------------------------- fixtures ---
@pytest.fixture(scope="module")
def extracted(all_fmus):
    """Every model's FMUs, extracted once per module: {model key: {version: fmi.FMU}}."""
    out = {key: {v: fmi.FMU(paths[v]) for v in VERSIONS} for key, paths in all_fmus.items()}
    yield out
    for fmus in out.values():
        for fmu in fmus.values():
            fmu.close()


@pytest.fixture
def unzipped(extracted, model):
    """The test's model's FMUs, extracted: {version: fmi.FMU}."""
    return extracted[model.key]


@pytest.fixture
def make(unzipped):
    """make(version, kind="CS", logging_on=True) -> a new Robot of the test's model, freed
    after the test, whose messages must all be of categories the modelDescription declares."""
    made = []

    def factory(version, kind="CS", logging_on=True):
        made.append(Robot(unzipped[version], kind, logging_on))
        return made[-1]

    yield factory
    for robot in made:
        robot.close()
    for robot in made:
        undeclared = {m.category for m in robot.log} - robot.fmu.log_categories
        assert not undeclared, f"log categories not in modelDescription.xml: {undeclared}"


# ------------------------------------------------------------------ helpers ---
def assert_reported(status, log, expected, *patterns):
    """The call returned `expected` and logged a message of that status that
    matches every regular expression in patterns (case-insensitive)."""
    shown = "\n  ".join(map(str, log)) or "(no messages)"
    assert status == expected, (f"returned {STATUS_NAME.get(status, status)} instead of "
                                f"{STATUS_NAME[expected]}; log:\n  {shown}")
    texts = [m.text for m in log if m.status == expected]
    assert any(all(re.search(p, t, re.I) for p in patterns) for t in texts), \
        f"no {STATUS_NAME[expected]} message matches all of {patterns}; log:\n  {shown}"


def names_value(name, value):
    """Regex: the message says `name = value`, value written as C's %g writes it."""
    return rf"\b{re.escape(name)} = {re.escape(f'{value:g}')}(?![\d.])"


def called_in(version, function, state):
    """Regexes: the message names the version's function (given by its FMI 3.0
    name; with or without prefix) and the current state."""
    prefix = f"fmi{version}"
    return rf"\b({prefix})?{fmi.function_name(version, function).removeprefix(prefix)}\b", rf"\bin {state}\b"


def assert_ok(robot, status, what):
    assert status == OK, f"{what} returned {STATUS_NAME.get(status, status)}: {robot.take_log()}"


def observe(robot, phase):
    """Everything an importer can see of the instance, bitwise: the observed
    values (where Get is allowed) and the serialized FMU state."""
    values = None if phase == "Instantiated" else robot.get(*robot.observed).tobytes()
    return values, robot.serialize()


def run(robot, bad_call=None, at=None, start=None):
    """The standard run: start values (default run_start), initialization, WARM_UP + CONTINUE steps,
    Terminate. When the run reaches phase `at` (Instantiated, Initialization
    Mode, Step Mode after WARM_UP steps, Terminated), bad_call(robot, t) is made.

    Returns the bad call's status, its log messages, whether it changed what
    `observe` sees, and the observed values after every step and at the end."""
    t = 0.0
    start = run_start(robot.model) if start is None else start
    outcome = dict(status=None, log=[], changed=False)

    def checkpoint(phase):
        if phase == at:
            before = observe(robot, phase)
            robot.take_log()
            outcome["status"] = bad_call(robot, t)
            outcome["log"] = robot.take_log()
            outcome["changed"] = observe(robot, phase) != before

    checkpoint("Instantiated")
    assert_ok(robot, robot.set(**start, **RUN_INPUTS), "Set")
    assert_ok(robot, robot.enter_init(), "EnterInitializationMode")
    checkpoint("Initialization Mode")
    assert_ok(robot, robot.exit_init(), "ExitInitializationMode")
    rows = []
    for k in range(WARM_UP + CONTINUE):
        if k == WARM_UP:
            checkpoint("Step Mode")
        assert_ok(robot, robot.do_step(t, H), f"DoStep at t = {t}")
        t = (k + 1) * H
        rows.append(robot.get(*robot.observed))
    assert_ok(robot, robot.terminate(), "Terminate")
    checkpoint("Terminated")
    rows.append(robot.get(*robot.observed))
    return outcome["status"], outcome["log"], outcome["changed"], np.array(rows)


def assert_rejected_without_trace(make, version, at, bad_call, *patterns, expected=ERROR,
                                  start=None):
    """bad_call, made in phase `at` of the standard run, returns `expected` with a
    message matching patterns, and leaves no trace: right after it the instance
    (time, states, outputs, FMU state) is bitwise unchanged, and the run goes on
    bitwise like that of a reference instance that never saw the call."""
    status, log, changed, rows = run(make(version), bad_call, at, start)
    assert_reported(status, log, expected, *patterns)
    assert not changed, "the rejected call changed the instance's values or FMU state"
    _, _, _, reference = run(make(version), start=start)
    np.testing.assert_array_equal(rows, reference,
                                  err_msg="the run did not continue as if the call had not happened")


def within(seconds, robot, call):
    """(result, seconds taken) of call(); fails instead of hanging when the call
    takes longer (the instance is then leaked: the call may still be using it)."""
    result = []
    worker = threading.Thread(target=lambda: result.append(call()), daemon=True)
    start = time.perf_counter()
    worker.start()
    worker.join(seconds)
    elapsed = time.perf_counter() - start
    if worker.is_alive():
        robot.closed = True
        pytest.fail(f"the call did not return within {seconds} s")
    assert result, "the call raised (see the thread's traceback above)"
    return result[0], elapsed


def case_params(cases, known_failures=()):
    """pytest params (version, case) for the cases of each version; the
    (version, case id) pairs in known_failures are strict xfails, with reason."""
    known = dict(known_failures)
    params = []
    for version in VERSIONS:
        for case in cases:
            if version not in case.get("versions", VERSIONS):
                continue
            reason = known.get((version, case["id"]))
            marks = [pytest.mark.xfail(strict=True, reason=reason)] if reason else []
            params.append(pytest.param(version, case, id=f"fmi{version}-{case['id']}", marks=marks))
    return params


# ------------------------------------------------------ 1. call sequence ---
def _cs_only(name, phase):
    fn = "GetContinuousStates" if name == "states" else "GetContinuousStateDerivatives"
    call = (lambda r, t: r.try_states()[0]) if name == "states" else (lambda r, t: r.try_derivatives()[0])
    return dict(id=f"{fn} of a Co-Simulation instance in {phase}", phase=phase, call=call, function=fn)


ILLEGAL_CALLS = [
    dict(id="DoStep before initialization", phase="Instantiated", function="DoStep",
         call=lambda r, t: r.do_step(0.0, H)),
    dict(id="DoStep in Initialization Mode", phase="Initialization Mode", function="DoStep",
         call=lambda r, t: r.do_step(0.0, H)),
    dict(id="ExitInitializationMode without Enter", phase="Instantiated",
         function="ExitInitializationMode", call=lambda r, t: r.call("ExitInitializationMode")),
    dict(id="EnterInitializationMode twice", phase="Initialization Mode",
         function="EnterInitializationMode", call=lambda r, t: r.enter_initialization_mode()),
    dict(id="EnterInitializationMode in Step Mode", phase="Step Mode",
         function="EnterInitializationMode", call=lambda r, t: r.enter_initialization_mode(t)),
    dict(id="SetupExperiment in Step Mode", phase="Step Mode", function="SetupExperiment", versions=[2],
         call=lambda r, t: r.call("SetupExperiment", False, 0.0, 0.0, False, 0.0)),
    dict(id="Terminate before initialization", phase="Instantiated", function="Terminate",
         call=lambda r, t: r.terminate()),
    dict(id="Set of the fixed parameter m_H in Step Mode", phase="Step Mode", function="SetFloat64",
         call=lambda r, t: r.set(m_H=1.0)),
    dict(id="DoStep after Terminate", phase="Terminated", function="DoStep",
         call=lambda r, t: r.do_step(t, H)),
    dict(id="SetFloat64 of an input after Terminate", phase="Terminated", function="SetFloat64",
         call=lambda r, t: r.set(T_s=1.0)),
] + [_cs_only(name, phase) for name in ("states", "derivatives")
     for phase in ("Instantiated", "Initialization Mode", "Step Mode", "Terminated")]



@pytest.mark.parametrize("version, case", case_params(ILLEGAL_CALLS))
def test_illegal_call_is_an_error_that_leaves_no_trace(make, version, case):
    assert_rejected_without_trace(make, version, case["phase"], case["call"],
                                  *called_in(version, case["function"], case["phase"]))


@versions
def test_model_exchange_call_sequence_is_checked(make, version):
    me = make(version, "ME")
    assert_ok(me, me.set(**run_start(me.model)), "Set")
    assert_ok(me, me.enter_init(), "EnterInitializationMode")
    me.take_log()
    assert_reported(me.call("EnterContinuousTimeMode"), me.take_log(), ERROR,
                    *called_in(version, "EnterContinuousTimeMode", "Initialization Mode"))
    assert_reported(me.set_time(1.0), me.take_log(), ERROR,
                    *called_in(version, "SetTime", "Initialization Mode"))
    # the instance is still in Initialization Mode and goes on normally
    assert_ok(me, me.exit_init(), "ExitInitializationMode")
    status, x = me.try_states()
    assert_ok(me, status, "GetContinuousStates")
    np.testing.assert_array_equal(x, [run_start(me.model).get(n, 0.0) for n in me.states])


# --------------------------------------------------------- 2. parameters ---
def _out_of_range(names):
    return [pytest.param(n, x, id=f"{n}={x:g}") for n in names for x in OUT_OF_RANGE[n]]


@versions
def test_parameter_table_is_covered(unzipped, model, version):
    """The expectations above cover every Float64 parameter the modelDescription declares,
    and those parameters are the table's, with the declared bounds."""
    md_vars = {v.name: v for v in unzipped[version].md.modelVariables}
    declared = {n for n, v in md_vars.items() if v.causality == "parameter" and v.type != "Boolean"}
    assert declared == set(float_parameters(model))
    assert declared <= set(ALLOWED_RANGE) and declared <= set(OUT_OF_RANGE), declared - set(ALLOWED_RANGE)
    assert {n for n in declared if md_vars[n].variability == "tunable"} == set(tunable_parameters(model))
    assert set(tunable_parameters(model)) <= set(IN_RANGE)
    table = model.by_name
    for name in declared:
        assert float(md_vars[name].min) == table[name].min, name
        assert (md_vars[name].max is None) == (table[name].max is None), name
    assert float(md_vars["rtol"].max) == table["rtol"].max == variables.LARGEST_RTOL


def test_the_expectations_name_only_parameters_of_a_model():
    """No stale entry: every parameter the expectations name is some model's."""
    known = {n for m in variables.MODELS.values() for n in float_parameters(m)}
    assert set(ALLOWED_RANGE) == set(OUT_OF_RANGE) == known
    assert set(IN_RANGE) == {n for m in variables.MODELS.values() for n in tunable_parameters(m)}


@versions
@pytest.mark.parametrize("model, name, value", model_params(lambda m: _out_of_range(float_parameters(m))))
def test_out_of_range_parameter_is_rejected_at_exit_initialization(make, version, name, value):
    robot = make(version)
    assert_ok(robot, robot.set(**{name: value}), "Set")   # checked as a set, at ExitInitializationMode
    assert_ok(robot, robot.enter_init(), "EnterInitializationMode")
    robot.take_log()
    assert_reported(robot.exit_init(), robot.take_log(), ERROR, "ExitInitializationMode",
                    names_value(name, value), ALLOWED_RANGE[name])


def _declared_bounds(model):
    """Every declared bound of every Float64 parameter: (name, bound)."""
    return [pytest.param(v.name, bound, id=f"{v.name}={bound:g}") for v in model.slot_members("parameter")
            if v.type == "Float64" for bound in (v.min, v.max) if bound is not None]


@versions
@pytest.mark.parametrize("model, name, value", model_params(_declared_bounds))
def test_every_declared_bound_is_accepted(make, version, name, value):
    """A parameter dialog offers only what the FMU takes (issue 32, item 4): each declared min
    and max passes ExitInitializationMode, the others at their defaults (R_s at its smallest
    with R_p below it: the parameters against each other stay sr_check_physical's)."""
    robot = make(version)
    values = {name: value, **({"R_p": variables.SMALLEST_LENGTH} if name == "R_s" else {})}
    assert_ok(robot, robot.set(**values), "Set")
    assert_ok(robot, robot.enter_init(), "EnterInitializationMode")
    assert_ok(robot, robot.exit_init(), "ExitInitializationMode")


@versions
@pytest.mark.parametrize("r_p", [0.15, 0.2], ids=["R_p=R_s", "R_p>R_s"])
def test_pendulum_outside_the_hull_is_rejected_at_exit_initialization(make, version, r_p):
    robot = make(version)
    assert_ok(robot, robot.set(R_s=0.15, R_p=r_p), "Set")
    assert_ok(robot, robot.enter_init(), "EnterInitializationMode")
    robot.take_log()
    assert_reported(robot.exit_init(), robot.take_log(), ERROR, names_value("R_p", r_p), r"R_p < R_s")


# motor sets without meaning (issue 22): each limit in range alone, refused together
MEANINGLESS_MOTOR_SETS = {
    "psi_dot_max without T_s_max": ({"psi_dot_max": 10.0}, names_value("psi_dot_max", 10.0) + r".*needs T_s_max > 0"),
    "beta_dot_ref_max without d_beta": ({"beta_dot_ref_max": 2.0, "d_beta": 0.0},
                                        names_value("beta_dot_ref_max", 2.0) + r".*needs d_beta > 0"),
}


@versions
@pytest.mark.parametrize("case", list(MEANINGLESS_MOTOR_SETS))
def test_a_meaningless_motor_set_is_rejected_at_exit_initialization(make, version, case):
    values, why = MEANINGLESS_MOTOR_SETS[case]
    robot = make(version)
    assert_ok(robot, robot.set(**values), "Set")
    assert_ok(robot, robot.enter_init(), "EnterInitializationMode")
    robot.take_log()
    assert_reported(robot.exit_init(), robot.take_log(), ERROR, why)


@versions
@pytest.mark.parametrize("case", list(MEANINGLESS_MOTOR_SETS))
def test_a_meaningless_motor_set_is_rejected_in_step_mode_and_not_stored(make, version, case):
    values, why = MEANINGLESS_MOTOR_SETS[case]
    robot = running(make(version))
    before = {n: robot.value(n) for n in values}
    robot.take_log()
    assert_reported(robot.set(**values), robot.take_log(), ERROR, why, "the value was not changed")
    assert {n: robot.value(n) for n in values} == before


@versions
@pytest.mark.parametrize("model, name", model_params(lambda m: [(n,) for n in float_parameters(m)]))
@pytest.mark.parametrize("value", NON_FINITE, ids=["nan", "inf", "-inf"])
def test_non_finite_parameter_is_rejected_at_set(make, unzipped, version, name, value):
    robot = make(version)
    start = float(next(v.start for v in unzipped[version].md.modelVariables if v.name == name))
    robot.take_log()
    assert_reported(robot.set(**{name: value}), robot.take_log(), ERROR, names_value(name, value), "finite")
    assert_ok(robot, robot.enter_init(), "EnterInitializationMode")
    assert_reported(robot.set(**{name: value}), robot.take_log(), ERROR, names_value(name, value), "finite")
    assert robot.value(name) == start, "the rejected value was stored"


@versions
@pytest.mark.parametrize("model, name, value", model_params(lambda m: _out_of_range(tunable_parameters(m))))
def test_tunable_parameter_out_of_range_in_step_mode_is_rejected_at_once(make, version, name, value):
    def bad_call(robot, t):
        previous = robot.value(name)
        status = robot.set(**{name: value})
        assert robot.value(name) == previous, "the rejected value was stored"
        return status

    assert_rejected_without_trace(make, version, "Step Mode", bad_call, names_value(name, value),
                                  ALLOWED_RANGE[name])


@versions
def test_tunable_parameters_can_be_changed_in_step_mode(make, version):
    """The control for the test above: values in range are taken."""
    robot = running(make(version))
    new = {n: IN_RANGE[n] for n in tunable_parameters(robot.model)}
    assert_ok(robot, robot.set(**new), "Set")
    np.testing.assert_array_equal(robot.get(*new), list(new.values()))
    assert_ok(robot, robot.do_step(0.0, H), "DoStep")


# ------------------------------------------------------ 3. inputs, steps ---
@versions
@pytest.mark.parametrize("model, name", model_params(lambda m: [(n,) for n in names_of(m, "input")]))
@pytest.mark.parametrize("value", NON_FINITE, ids=["nan", "inf", "-inf"])
def test_non_finite_input_is_rejected_without_trace(make, version, name, value):
    assert_rejected_without_trace(make, version, "Step Mode", lambda r, t: r.set(**{name: value}),
                                  names_value(name, value), "finite")


BAD_STEPS = [  # (id, currentCommunicationPoint from the FMU's time t, communicationStepSize, argument named)
    ("h=0", lambda t: t, 0.0, "communicationStepSize"),
    ("h<0", lambda t: t, -H, "communicationStepSize"),
    ("h=nan", lambda t: t, math.nan, "communicationStepSize"),
    ("h=inf", lambda t: t, math.inf, "communicationStepSize"),
    ("t ahead", lambda t: t + H, H, "currentCommunicationPoint"),
    ("t behind", lambda t: t - H, H, "currentCommunicationPoint"),
    ("t slightly off", lambda t: t + 1e-6, H, "currentCommunicationPoint"),
    ("t=nan", lambda t: math.nan, H, "currentCommunicationPoint"),
    ("t=inf", lambda t: math.inf, H, "currentCommunicationPoint"),
]


@versions
@pytest.mark.parametrize("point, h, argument", [s[1:] for s in BAD_STEPS], ids=[s[0] for s in BAD_STEPS])
def test_bad_do_step_arguments_are_rejected_without_trace(make, version, point, h, argument):
    assert_rejected_without_trace(make, version, "Step Mode", lambda r, t: r.do_step(point(t), h),
                                  "DoStep", argument)


@versions
def test_a_step_whose_end_time_overflows_is_rejected_without_trace(make, version):
    """From t = 1e308 a step of 1e308 ends at inf (found by the fuzzer: the step returned OK with
    lastSuccessfulTime = inf): an Error that names the step size, the FMU state unchanged."""
    robot = make(version)
    assert_ok(robot, robot.enter_init(start_time=1e308), "EnterInitializationMode")
    assert_ok(robot, robot.exit_init(), "ExitInitializationMode")
    before = robot.serialize()
    robot.take_log()
    assert_reported(robot.do_step(1e308, 1e308), robot.take_log(), ERROR, "DoStep",
                    names_value("communicationStepSize", 1e308), "overflows")
    assert robot.serialize() == before


def _continuous_time(make, version):
    me = running(make(version, "ME"))
    assert_ok(me, me.set(**RUN_INPUTS), "Set")
    me.take_log()
    return me


def _me_observation(me):
    status_x, x = me.try_states()
    status_dx, dx = me.try_derivatives()
    assert status_x == status_dx == OK, me.take_log()
    return me.get("time", *me.outputs).tobytes(), x.tobytes(), dx.tobytes(), me.serialize()


@versions
@pytest.mark.parametrize("value", NON_FINITE, ids=["nan", "inf", "-inf"])
def test_model_exchange_rejects_non_finite_states_and_time(make, version, value):
    me = _continuous_time(make, version)
    before = _me_observation(me)
    x = np.frombuffer(before[1])
    for i in range(len(me.states)):
        bad = x.copy()
        bad[i] = value
        assert_reported(me.set_states(list(bad)), me.take_log(), ERROR, "SetContinuousStates", "finite")
        assert _me_observation(me) == before, f"state {i} = {value}: the instance changed"
    assert_reported(me.set_time(value), me.take_log(), ERROR, "SetTime", names_value("time", value), "finite")
    assert _me_observation(me) == before, f"SetTime({value}): the instance changed"
    # the control: finite values are taken
    assert_ok(me, me.set_time(0.5), "SetTime")
    assert me.value("time") == 0.5


# --------------------------------------- 4. singularities, bounded work ---
TUMBLE = {"theta": 1.5, "theta_dot": 20.0}    # servo off: reaches theta = 90 deg within ms
STEP_DEADLINE = 60.0                           # s: far beyond any DoStep of these tests


# Where each model cannot be evaluated at theta = 90 deg, and what the message must say.
#
# The paper's model: its mass matrix stays regular there, unless the hull has
# negligible mass (the spin axis is vertical there, so only the hull's own inertia
# resists its spin): the FMU's handling of a singular configuration, which default
# parameters never reach. The message must say what is singular, where, and the
# parameter that makes it so (not theta = 90 deg as the cause).
# (the hull at its smallest declared mass, the pendulum heavy enough that the hull's spin
# inertia falls below the Cholesky's pivot tolerance)
SINGULAR_HULL = {"m_H": variables.SMALLEST_MASS, "m_P": 1e7}
SINGULAR_MESSAGE = ("singular mass matrix", names_value("theta", math.pi / 2),
                    names_value("m_H", variables.SMALLEST_MASS), "negligible")
# The free-yoke model: theta = +-90 deg is a singularity of its coordinates (phi and
# alpha turn about one axis there) with any parameters; the message names the
# configuration: the angle, its value where known, and why it is singular.
COORDINATE_MESSAGE = ("singularity of the model's coordinates", r"\btheta\b", r"\+-90 deg", r"phi and alpha")


def has_coordinate_singularity(model: variables.Model) -> bool:
    """Whether the model's generated equations guard a singularity of its coordinates."""
    return hasattr(equations.of(model.key), "coordinate_margin")


def singular_at_90_deg(model: variables.Model) -> tuple[dict, tuple]:
    """(parameters, message patterns): the parameters with which the model cannot be
    evaluated at theta = 90 deg, and what its message says there."""
    if has_coordinate_singularity(model):
        where = rf"\btheta = {re.escape(f'{math.pi / 2:.9g}')} rad"   # the C's %.9g
        return {}, COORDINATE_MESSAGE + (where,)
    return SINGULAR_HULL, SINGULAR_MESSAGE


@versions
def test_do_step_whose_result_would_overflow_is_discarded(make, version):
    """A finite but absurd input torque drives the states past the double
    range within the step: DoStep returns Discard (never OK with Inf or NaN,
    never a hang), says why, and the instance keeps the last good values.
    (Default parameters away from theta = 90 deg never make the model fail, see
    below, so this is how a step meets a model failure.)"""
    robot = running(make(version))
    assert_ok(robot, robot.do_step(0.0, H), "DoStep")
    assert_ok(robot, robot.set(T_s=1e300), "Set")
    before = observe(robot, "Step Mode")
    robot.take_log()
    status, _ = within(STEP_DEADLINE, robot, lambda: robot.do_step(H, H))
    assert_reported(status, robot.take_log(), DISCARD, "DoStep", "discarded", "non-finite")
    assert observe(robot, "Step Mode") == before, "the failed step changed the instance"


@versions
def test_exit_initialization_at_a_singular_configuration_is_an_error(make, model, version):
    parameters, message = singular_at_90_deg(model)
    robot = make(version)
    assert_ok(robot, robot.set(theta=math.pi / 2, **parameters), "Set")
    assert_ok(robot, robot.enter_init(), "EnterInitializationMode")
    robot.take_log()
    assert_reported(robot.exit_init(), robot.take_log(), ERROR, "ExitInitializationMode", *message)


def _at_theta_90_deg(me):
    """Model Exchange: the states set to theta = 90 deg (from a good state)."""
    x = me.try_states()[1]
    x[me.states.index("theta")] = math.pi / 2
    assert_ok(me, me.set_states(list(x)), "SetContinuousStates")


@versions
def test_model_exchange_at_a_singular_configuration_is_discarded_with_the_last_good_values(make, model,
                                                                                          version):
    parameters, message = singular_at_90_deg(model)
    me = make(version, "ME").start(theta=1.0, **parameters)
    assert_ok(me, me.try_derivatives()[0], "GetDerivatives at theta = 1 rad")
    good_outputs = me.get(*me.outputs)
    _at_theta_90_deg(me)
    me.take_log()
    assert_reported(me.try_derivatives()[0], me.take_log(), DISCARD,
                    fmi.function_name(version, "GetContinuousStateDerivatives"), *message)
    status, outputs = me.try_get(*me.outputs)
    assert status in (OK, DISCARD), STATUS_NAME[status]
    np.testing.assert_array_equal(outputs, good_outputs, err_msg="outputs are not the last good values")
    assert np.all(np.isfinite(outputs))


# Rolling slowly onto its side, the pendulum hanging straight down (beta = -theta),
# servo off: theta reaches +90 deg (or -90 deg) at t = 0.1 s, slowly enough that the
# solver cannot step over the point.
ONTO_ITS_SIDE = {sign: {"theta": sign * (math.pi / 2 - 1e-4), "beta": -sign * (math.pi / 2 - 1e-4),
                        "theta_dot": sign * 1e-3, "beta_dot": -sign * 1e-3} for sign in (1, -1)}
SIDES = pytest.mark.parametrize("sign", [1, -1], ids=["+90deg", "-90deg"])


@versions
@SIDES
@pytest.mark.parametrize("model", model_params(where=lambda m: not has_coordinate_singularity(m)))
def test_rolling_onto_its_side_steps_through_theta_90_deg(make, version, sign):
    """Without a singularity of the coordinates (the paper's model, whose mass
    matrix stays regular at theta = +-90 deg) the run goes through: OK, finite,
    and it conserves the energy (servo off, no input)."""
    robot = make(version).start(**ONTO_ITS_SIDE[sign])
    e0, t = robot.value("energy"), 0.0
    for _ in range(4):
        assert_ok(robot, robot.do_step(t, 0.05), f"DoStep at t = {t:g} s")
        t += 0.05
        assert abs(robot.value("energy") - e0) <= 1e-9 * abs(e0)
    assert sign * (robot.value("theta") - sign * math.pi / 2) > 5e-5, "theta did not pass 90 deg"


@versions
# the discarded step takes about a second (the solver's work bound): -90 deg with the slow tests
@pytest.mark.parametrize("sign", [1, pytest.param(-1, marks=pytest.mark.slow)], ids=["+90deg", "-90deg"])
@pytest.mark.parametrize("model", model_params(where=has_coordinate_singularity))
def test_rolling_onto_its_side_is_discarded_at_the_coordinate_singularity(make, version, sign):
    """With one (the free-yoke model) the step that reaches theta = +-90 deg
    returns Discard, before anything is NaN, says why (the configuration), and
    leaves the instance at the last good values, all finite; it never hangs."""
    robot = make(version).start(**ONTO_ITS_SIDE[sign])
    assert_ok(robot, robot.do_step(0.0, 0.05), "DoStep to t = 0.05 s")
    before = observe(robot, "Step Mode")
    robot.take_log()
    status, seconds = within(STEP_DEADLINE, robot, lambda: robot.do_step(0.05, 0.05))
    assert_reported(status, robot.take_log(), DISCARD, "DoStep", "discarded", *COORDINATE_MESSAGE)
    assert observe(robot, "Step Mode") == before, "the discarded step changed the instance"
    assert_finite("the last good values", robot.get(*robot.observed))
    print(f"FMI {version}: the step onto theta = {90 * sign} deg discarded after {seconds:.2f} s")


@versions
def test_tumbling_through_theta_90_deg_never_returns_garbage(make, version):
    """Whatever the FMU makes of theta = 90 deg: a step returns OK with finite
    values that conserve the energy (servo off, no input: conservative), or
    Discard/Error leaving the instance unchanged; it never hangs."""
    robot = make(version).start(**TUMBLE)
    e0, t = robot.value("energy"), 0.0
    for _ in range(5):
        before = observe(robot, "Step Mode")
        status, _ = within(STEP_DEADLINE, robot, lambda: robot.do_step(t, 0.1))
        if status != OK:
            assert status in (DISCARD, ERROR), STATUS_NAME[status]
            assert observe(robot, "Step Mode") == before, "the failed step changed the instance"
            break
        t += 0.1
        energy = robot.value("energy")
        assert abs(energy - e0) < 1e-4 * abs(e0), f"energy {e0} J -> {energy} J at t = {t:g} s"


@versions
def test_solver_work_is_bounded(make, model, version):
    """rtol at its smallest (1e-12) and a communication step of 1000 s: the step is discarded
    after a bounded amount of work, not a hang, and leaves no trace."""
    timing = {}

    def bad_call(robot, t):
        status, timing["s"] = within(STEP_DEADLINE, robot, lambda: robot.do_step(t, 1000.0))
        return status

    assert_rejected_without_trace(make, version, "Step Mode", bad_call, r"work limit|could not meet rtol",
                                  expected=DISCARD, start={**run_start(model), "rtol": variables.SMALLEST_RTOL})
    print(f"FMI {version}: DoStep with rtol = {variables.SMALLEST_RTOL:g} over 1000 s discarded after "
          f"{timing['s']:.2f} s")
    assert timing["s"] < 20.0, f"the discarded step took {timing['s']:.1f} s"


# ------------------------------------------------------- 5. FMU state ---
def _flip(offset):
    return lambda blob: blob[:offset] + bytes([blob[offset] ^ 0xFF]) + blob[offset + 1:]


# Offsets into the serialized state: a header of magic (uint32), version
# (uint32), payload size and checksum (uint64 each), then the payload.
CORRUPTIONS = [
    ("truncated", lambda blob: blob[:-1], r"size|bytes"),
    ("extended", lambda blob: blob + b"\0", r"size|bytes"),
    ("payload byte", _flip(100), r"checksum"),
    ("last byte", lambda blob: _flip(len(blob) - 1)(blob), r"checksum"),
    ("magic", _flip(0), r"magic"),
    ("version", _flip(4), r"version"),
    ("payload size field", _flip(8), r"size|bytes|version"),
    ("checksum field", _flip(16), r"checksum"),
]


@versions
@pytest.mark.parametrize("corrupt, pattern", [c[1:] for c in CORRUPTIONS], ids=[c[0] for c in CORRUPTIONS])
def test_corrupted_serialized_state_is_rejected_without_trace(make, version, corrupt, pattern):
    intact = {}

    def bad_call(robot, t):
        intact["blob"] = robot.serialize()
        status, state = robot.deserialize(corrupt(intact["blob"]))
        if status == OK:    # accepted: do not leak it (the test fails on the status)
            robot.free_state(state)
        return status

    assert_rejected_without_trace(make, version, "Step Mode", bad_call, "Deserialize", pattern)
    # the control: the same buffer intact is accepted
    robot = make(version)
    status, state = robot.deserialize(intact["blob"])
    assert_ok(robot, status, "DeserializeFMUState of the intact buffer")
    robot.free_state(state)


# --------------------------------------------------------- 6. logging ---
def _categories(log):
    return {m.category for m in log}


@versions
def test_messages_carry_the_declared_categories(make, unzipped, model, version):
    declared = unzipped[version].log_categories
    robot = make(version)
    run(robot, lambda r, t: r.set(m_H=1.0), at="Step Mode")       # events, solver and an error
    me = make(version, "ME").start(theta=1.0, **singular_at_90_deg(model)[0])     # a discard
    _at_theta_90_deg(me)
    assert me.try_derivatives()[0] == DISCARD
    log = robot.log + me.log
    assert _categories(log) <= declared
    assert {"logEvents", "logSolver", "logStatusError", "logStatusDiscard"} <= _categories(log)
    for message in log:
        if message.status == ERROR:
            assert message.category == "logStatusError", message
        if message.status == DISCARD:
            assert message.category == "logStatusDiscard", message


@versions
def test_set_debug_logging_switches_a_category_on_and_off(make, version):
    robot = make(version, logging_on=False)
    assert robot.take_log() == [], "logging off: no message at instantiation"
    assert_ok(robot, robot.set_debug_logging(True, ["logEvents"]), "SetDebugLogging")
    running(robot)
    assert "logEvents" in _categories(robot.take_log()), "logEvents on: no message at initialization"
    assert_ok(robot, robot.set_debug_logging(True, ["logSolver"]), "SetDebugLogging")
    assert_ok(robot, robot.do_step(0.0, H), "DoStep")
    assert "logSolver" in _categories(robot.take_log()), "logSolver on: no message at DoStep"
    assert_ok(robot, robot.set_debug_logging(False, ["logSolver"]), "SetDebugLogging")
    assert_ok(robot, robot.do_step(H, H), "DoStep")
    assert "logSolver" not in _categories(robot.take_log()), "logSolver off: still logged"
    # Errors are reported whatever the settings
    assert_ok(robot, robot.set_debug_logging(False, []), "SetDebugLogging")
    assert_reported(robot.set(m_H=1.0), robot.take_log(), ERROR, "m_H")


@versions
def test_set_debug_logging_enables_only_the_named_categories(make, version):
    """FMI: loggingOn = true with categories: only debug messages of those categories."""
    robot = make(version, logging_on=False)
    assert_ok(robot, robot.set_debug_logging(True, ["logEvents"]), "SetDebugLogging")
    running(robot)
    assert_ok(robot, robot.do_step(0.0, H), "DoStep")
    log = robot.take_log()
    assert "logEvents" in _categories(log)
    assert _categories(log) == {"logEvents"}, [str(m) for m in log]


@versions
def test_set_debug_logging_off_for_one_category_keeps_the_others(make, version):
    """FMI: loggingOn = false with categories: those categories only are switched off."""
    robot = running(make(version))
    robot.take_log()
    assert_ok(robot, robot.set_debug_logging(False, ["logSolver"]), "SetDebugLogging")
    assert_ok(robot, robot.do_step(0.0, H), "DoStep")
    assert_ok(robot, robot.terminate(), "Terminate")
    log = robot.take_log()
    assert "logSolver" not in _categories(log)
    assert "logEvents" in _categories(log), f"Terminate logged nothing under logEvents: {log}"


@versions
def test_unknown_log_category_is_an_error(make, version):
    robot = make(version)
    robot.take_log()
    assert_reported(robot.set_debug_logging(True, ["logEverything"]), robot.take_log(), ERROR,
                    "SetDebugLogging", "logEverything")
