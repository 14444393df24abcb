"""FMI 2.0 and FMI 3.0 behind one adapter over FMPy.

The versions differ in FMPy's classes (FMI 2's Model Exchange and Co-Simulation
functions are declared on two classes, FMI 3's all on one base class), in some
function names (fmi2SetReal / fmi3SetFloat64, FMUstate / FMUState, ...), in the
arguments of a few calls (the start time goes to fmi2SetupExperiment or to
fmi3EnterInitializationMode, FMI 3's array calls take nValues, fmi3DoStep
returns four flags, the event update before Continuous-Time Mode) and in the
logger's signature. The FMU engine, the fuzzer and the tests meet these
differences here only.

Two levels: `Functions` calls the functions of a loaded binary on a raw
instance handle and always returns the status (what the fuzzer and the
robustness tests need, who make calls the standard forbids); `Instance` is one
instance with its handle, for masters, and raises `FMICallError` on a status
above Warning unless made with strict=False.
"""
from __future__ import annotations

import ctypes
import math
import shutil
from ctypes import byref, c_bool, c_double, c_uint32, c_void_p
from pathlib import Path
from typing import Callable, Mapping

import numpy as np
from fmpy import calloc, extract, free, read_model_description
from fmpy import fmi2, fmi3
from fmpy.fmi1 import FMICallException
from fmpy.logging import addLoggerProxy

STATUS_NAMES = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
OK, WARNING, DISCARD, ERROR, FATAL = range(5)

# FMI 2.0's names of the functions that FMI 3.0 renamed
FMI2_NAMES = {"SetFloat64": "SetReal", "GetFloat64": "GetReal",
              "GetContinuousStateDerivatives": "GetDerivatives",
              "GetFMUState": "GetFMUstate", "SetFMUState": "SetFMUstate", "FreeFMUState": "FreeFMUstate",
              "SerializedFMUStateSize": "SerializedFMUstateSize", "SerializeFMUState": "SerializeFMUstate",
              "DeserializeFMUState": "DeSerializeFMUstate"}

_FMPY_CLASSES = {(2, "cs"): fmi2.FMU2Slave, (2, "me"): fmi2.FMU2Model,
                 (3, "cs"): fmi3.FMU3Slave, (3, "me"): fmi3.FMU3Model}


def function_name(version: int, name: str) -> str:
    """The full name in `version` of the function FMI 3.0 calls fmi3<name>; a
    function that only FMI 2.0 has goes by its FMI 2.0 name without prefix."""
    return f"fmi{version}{FMI2_NAMES.get(name, name) if version == 2 else name}"


def status_name(status) -> str:
    return STATUS_NAMES[status] if isinstance(status, int) and 0 <= status < len(STATUS_NAMES) else str(status)


class FMICallError(RuntimeError):
    def __init__(self, function: str, status: int):
        super().__init__(f"{function} returned {status_name(status)}")
        self.function, self.status = function, status


class Functions:
    """The FMI functions of one loaded binary, by the names function_name takes,
    as FMPy declared them; a call returns its status also where FMPy raises."""

    def __init__(self, version: int, fmpy_objects):
        self.version = version
        self._objects = list(fmpy_objects)
        self._found = {}

    def function(self, name: str):
        found = self._found.get(name)
        if found is None:
            full = function_name(self.version, name)
            found = next((getattr(o, full) for o in self._objects if hasattr(o, full)), None)
            if found is None:
                raise AttributeError(f"FMPy declares no {full}")
            self._found[name] = found
        return found

    def declared(self, name: str):
        """The C function itself, with the signature FMPy declared, for a caller
        that cannot afford FMPy's wrapper (it looks the function up and logs)."""
        full = function_name(self.version, name)
        for o in self._objects:
            if hasattr(o, full):
                c_function = getattr(o.dll, full)
                if c_function.argtypes is None:
                    raise RuntimeError(f"FMPy has not declared the signature of {full}")
                return c_function
        raise AttributeError(f"FMPy declares no {full}")

    def __call__(self, name: str, *args):
        try:
            return self.function(name)(*args)
        except FMICallException as e:
            return e.status

    def unload(self):
        for o in self._objects:
            o.freeLibrary()

    # the calls whose arguments differ between the versions; all return the status first
    def _sized(self, n: int) -> tuple:
        """FMI 3's array calls also take the number of values."""
        return (n,) if self.version == 3 else ()

    def set_float64(self, c, vrs, values) -> int:
        n = len(vrs)
        return self("SetFloat64", c, (c_uint32 * n)(*vrs), n, (c_double * n)(*map(float, values)), *self._sized(n))

    def get_float64(self, c, vrs) -> tuple[int, np.ndarray]:
        n = len(vrs)
        out = (c_double * n)()
        status = self("GetFloat64", c, (c_uint32 * n)(*vrs), n, out, *self._sized(n))
        return status, np.array(out)

    def set_boolean(self, c, vrs, values) -> int:
        n = len(vrs)
        ctype = ctypes.c_int if self.version == 2 else c_bool      # fmi2Boolean is an int
        return self("SetBoolean", c, (c_uint32 * n)(*vrs), n, (ctype * n)(*map(bool, values)), *self._sized(n))

    def get_boolean(self, c, vrs) -> tuple[int, np.ndarray]:
        n = len(vrs)
        out = ((ctypes.c_int if self.version == 2 else c_bool) * n)()
        status = self("GetBoolean", c, (c_uint32 * n)(*vrs), n, out, *self._sized(n))
        return status, np.array(out, dtype=float)

    def enter_initialization_mode(self, c, start_time: float = 0.0, setup_experiment: bool = True) -> int:
        """FMI 3 takes the start time here, FMI 2 in SetupExperiment, called first
        unless setup_experiment is False (to see the FMU do without it)."""
        if self.version == 3:
            return self("EnterInitializationMode", c, False, 0.0, start_time, False, 0.0)
        if setup_experiment:
            status = self("SetupExperiment", c, False, 0.0, start_time, False, 0.0)
            if status > WARNING:
                return status
        return self("EnterInitializationMode", c)

    def do_step(self, c, t: float, h: float, no_set_state_prior: bool = True) -> tuple[int, float | None]:
        """(status, lastSuccessfulTime, which only FMI 3 returns)."""
        if self.version == 2:
            return self("DoStep", c, t, h, no_set_state_prior), None
        event, terminate, early, last = c_bool(), c_bool(), c_bool(), c_double(math.nan)
        status = self("DoStep", c, t, h, no_set_state_prior, byref(event), byref(terminate), byref(early),
                      byref(last))
        return status, last.value

    def enter_continuous_time_mode(self, c) -> int:
        """From Event Mode: the event update first (one call: the models switch in one), then the mode change."""
        if self.version == 2:
            status = self("NewDiscreteStates", c, byref(fmi2.fmi2EventInfo()))
        else:
            flags = [c_bool() for _ in range(5)]
            status = self("UpdateDiscreteStates", c, *map(byref, flags), byref(c_double()))
        return status if status > WARNING else self("EnterContinuousTimeMode", c)

    def _bytes(self, buffer):
        """fmi2Byte is a char, fmi3Byte an uint8_t: FMPy wants the pointer type exact."""
        return buffer if self.version == 2 else ctypes.cast(buffer, ctypes.POINTER(ctypes.c_uint8))

    def get_fmu_state(self, c) -> tuple[int, c_void_p]:
        state = c_void_p()
        return self("GetFMUState", c, byref(state)), state

    def serialize_fmu_state(self, c, state) -> tuple[int, bytes]:
        size = ctypes.c_size_t()
        status = self("SerializedFMUStateSize", c, state, byref(size))
        if status > WARNING:
            return status, b""
        buffer = ctypes.create_string_buffer(size.value)
        return self("SerializeFMUState", c, state, self._bytes(buffer), size), buffer.raw

    def deserialize_fmu_state(self, c, blob: bytes) -> tuple[int, c_void_p]:
        """(status, state): the state stays NULL unless the FMU made one."""
        state = c_void_p()
        buffer = ctypes.create_string_buffer(blob, len(blob))
        return self("DeserializeFMUState", c, self._bytes(buffer), len(blob), byref(state)), state


class FMU:
    """One FMU archive, extracted: its model description and value references.

    `functions` (loaded on first use) holds every function of the version, of
    both interfaces, for calls on raw handles: how the fuzzer and the tests
    call a function where the standard does not allow it."""

    def __init__(self, path, unzip_dir=None):
        self.path = Path(path)
        self.md = read_model_description(str(path))
        self.version = int(self.md.fmiVersion[0])
        self._owns_unzip_dir = unzip_dir is None
        self.unzip_dir = str(unzip_dir) if unzip_dir else extract(str(path))
        self.resources = Path(self.unzip_dir, "resources")
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.booleans = frozenset(v.name for v in self.md.modelVariables if v.type == "Boolean")
        self.log_categories = frozenset(c.name for c in self.md.logCategories)
        self._functions = None

    def fmpy(self, kind: str, instance_name: str | None = None):
        """A new FMPy object of the interface ("cs" or "me"). It loads the
        library once more, and FMPy's freeInstance unloads it once."""
        # a Co-Simulation-only FMU still exports the Model Exchange functions (they refuse):
        # they are reached through its one binary
        interface = (self.md.coSimulation if kind == "cs" else self.md.modelExchange) or self.md.coSimulation
        return _FMPY_CLASSES[self.version, kind](guid=self.md.guid, unzipDirectory=self.unzip_dir,
                                                 modelIdentifier=interface.modelIdentifier,
                                                 instanceName=instance_name)

    @property
    def functions(self) -> Functions:
        if self._functions is None:
            kinds = ("me", "cs") if self.version == 2 else ("cs",)     # FMI 3's classes share one base
            self._functions = Functions(self.version, [self.fmpy(kind) for kind in kinds])
        return self._functions

    def close(self, unload: bool = True):
        """Remove what was extracted; unload: also the library `functions` loaded
        (not while an instance made through it lives)."""
        if unload and self._functions is not None:
            self._functions.unload()
        if self._owns_unzip_dir:
            shutil.rmtree(self.unzip_dir, ignore_errors=True)


# FMPy's proxy formats the FMI 2 logger's printf-style arguments, which ctypes
# cannot, but forwards to one process-wide Python function, the last one
# installed: every FMI 2 instance with a logger goes through this dispatcher,
# keyed by the instance name. Messages of other instances are printed as FMPy does.
_FMI2_LOGGERS: dict[str, Callable] = {}


def _fmi2_dispatch(env, instance_name, status, category, message):
    logger = _FMI2_LOGGERS.get(instance_name.decode())
    if logger is None:
        fmi2.printLogMessage(env, instance_name, status, category, message)
    else:
        logger(status, category.decode(), message.decode())


_FMI2_LOGGER = fmi2.fmi2CallbackLoggerTYPE(_fmi2_dispatch)


def _fmi2_callbacks():
    callbacks = fmi2.fmi2CallbackFunctions()
    callbacks.logger = _FMI2_LOGGER
    callbacks.allocateMemory = fmi2.fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2.fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(byref(callbacks))
    return callbacks


class Instance:
    """One instance of either version and interface ("cs" or "me").

    fmu: an FMU (shared, left open) or the path of one (extracted for this
    instance and removed by free). logger(status, category, message) receives
    the FMU's messages; instance names must then be unique among the live
    instances. functions: what the calls go through (default: the instance's
    own interface; FMU.functions to reach the other one). strict: a status
    above Warning raises FMICallError; else the calls return it."""

    def __init__(self, fmu, kind: str = "cs", name: str = "instance", *, logging_on: bool = False,
                 logger: Callable[[int, str, str], None] | None = None, functions: Functions | None = None,
                 strict: bool = True):
        self._owns_fmu = not isinstance(fmu, FMU)
        self.fmu = FMU(fmu) if self._owns_fmu else fmu
        self.version, self.kind, self.name, self.strict = self.fmu.version, kind, name, strict
        self.vr = self.fmu.vr
        self.fmpy = self.fmu.fmpy(kind, name)
        self._logger_name = None
        if self.version == 2:
            if logger is not None:
                _FMI2_LOGGERS[name] = logger
                self._logger_name = name
            self.fmpy.instantiate(callbacks=_fmi2_callbacks() if logger else None, loggingOn=logging_on)
        else:
            log = None if logger is None else (
                lambda env, status, category, message: logger(status, category.decode(), message.decode()))
            self.fmpy.instantiate(loggingOn=logging_on, logMessage=log)
        self.component = self.fmpy.component
        self.functions = Functions(self.version, [self.fmpy]) if functions is None else functions
        self.last_successful_time = None      # of the last DoStep (FMI 3 reports it)

    def _result(self, name: str, status: int) -> int:
        if self.strict and status > WARNING:
            raise FMICallError(function_name(self.version, name), status)
        return status

    def call(self, name: str, *args) -> int:
        """function_name(version, name)(this instance, *args)."""
        return self._result(name, self.functions(name, self.component, *args))

    def set(self, values: Mapping) -> int:
        """Set variables by name, Float64 and Boolean; a failing call stops it."""
        floats = {k: v for k, v in values.items() if k not in self.fmu.booleans}
        booleans = {k: v for k, v in values.items() if k in self.fmu.booleans}
        status = OK
        if floats:
            status = self._result("SetFloat64", self.functions.set_float64(
                self.component, [self.vr[k] for k in floats], floats.values()))
        if booleans and status <= WARNING:
            status = self._result("SetBoolean", self.functions.set_boolean(
                self.component, [self.vr[k] for k in booleans], booleans.values()))
        return status

    def try_get(self, names) -> tuple[int, np.ndarray]:
        """The values of names, Float64 and Boolean (as 0.0 and 1.0), in their order."""
        names = list(names)
        floats = [i for i, n in enumerate(names) if n not in self.fmu.booleans]
        values = np.zeros(len(names))
        status, got = self.functions.get_float64(self.component, [self.vr[names[i]] for i in floats])
        status = self._result("GetFloat64", status)
        values[floats] = got
        booleans = [i for i, n in enumerate(names) if n in self.fmu.booleans]
        if booleans and status <= WARNING:
            b_status, got = self.functions.get_boolean(self.component, [self.vr[names[i]] for i in booleans])
            status = max(status, self._result("GetBoolean", b_status))
            values[booleans] = got
        return status, values

    def get(self, names) -> np.ndarray:
        status, values = self.try_get(names)
        if status > WARNING:
            raise FMICallError(function_name(self.version, "GetFloat64"), status)
        return values

    def enter_initialization_mode(self, start_time: float = 0.0, setup_experiment: bool = True) -> int:
        status = self.functions.enter_initialization_mode(self.component, start_time, setup_experiment)
        return self._result("EnterInitializationMode", status)

    def exit_initialization_mode(self) -> int:
        return self.call("ExitInitializationMode")

    def enter_continuous_time_mode(self) -> int:
        return self._result("EnterContinuousTimeMode", self.functions.enter_continuous_time_mode(self.component))

    def initialize(self, start_time: float = 0.0) -> int:
        """Into Initialization Mode and out: to Step Mode (CS) or Continuous-Time Mode (ME)."""
        status = self.enter_initialization_mode(start_time)
        if status <= WARNING:
            status = self.exit_initialization_mode()
        if status <= WARNING and self.kind == "me":
            status = self.enter_continuous_time_mode()
        return status

    def do_step(self, t: float, h: float) -> int:
        status, self.last_successful_time = self.functions.do_step(self.component, t, h)
        return self._result("DoStep", status)

    def terminate(self) -> int:
        return self.call("Terminate")

    def set_continuous_states(self, x) -> int:
        return self.call("SetContinuousStates", (c_double * len(x))(*x), len(x))

    # FMU state: the pointer belongs to the FMU; every getter here fails loudly
    def _value(self, name, result):
        status, value = result
        if status > WARNING:
            raise FMICallError(function_name(self.version, name), status)
        return value

    def get_state(self) -> c_void_p:
        return self._value("GetFMUState", self.functions.get_fmu_state(self.component))

    def set_state(self, state) -> int:
        return self.call("SetFMUState", state)

    def free_state(self, state) -> int:
        return self.call("FreeFMUState", byref(state))

    def serialize_state(self, state) -> bytes:
        return self._value("SerializeFMUState", self.functions.serialize_fmu_state(self.component, state))

    def deserialize_state(self, blob: bytes) -> c_void_p:
        return self._value("DeserializeFMUState", self.functions.deserialize_fmu_state(self.component, blob))

    def step_loop(self, input_names, output_names) -> "StepLoop":
        return StepLoop(self, input_names, output_names)

    def free(self):
        # FMPy's freeInstance also unloads the library (one dlclose per load):
        # a second dlclose here would unload it under other live instances
        self.fmpy.freeInstance()
        if self._logger_name is not None:
            _FMI2_LOGGERS.pop(self._logger_name, None)
        if self._owns_fmu:
            self.fmu.close()


class StepLoop:
    """The calls of a Co-Simulation master loop with their arguments allocated
    once, to the functions FMPy declared but not through FMPy's wrappers, which
    build new ctypes arrays and look the function up on every call: at 10 ms
    steps those cost more than the FMU's own DoStep. The status check is ours."""

    def __init__(self, inst: Instance, input_names, output_names):
        v3, c = inst.version == 3, inst.component
        n_in = len(input_names)
        in_vr = (c_uint32 * n_in)(*[inst.vr[n] for n in input_names])
        # the Float64 outputs first, then the Boolean ones (as 0.0 and 1.0), in output_names' order
        floats = [n for n in output_names if n not in inst.fmu.booleans]
        booleans = [n for n in output_names if n in inst.fmu.booleans]
        n_out, n_bool = len(floats), len(booleans)
        out_vr = (c_uint32 * n_out)(*[inst.vr[n] for n in floats])
        self.in_values = (c_double * n_in)()
        out_values = (c_double * n_out)()
        self._floats = np.ctypeslib.as_array(out_values) if n_out else np.zeros(0)
        self._order = [output_names.index(n) for n in floats + booleans] if booleans else None
        self.outputs = np.zeros(len(output_names)) if booleans else self._floats
        self._set, self._get, self._get_boolean, self._do_step = (
            inst.functions.declared(n) for n in ("SetFloat64", "GetFloat64", "GetBoolean", "DoStep"))
        # the arguments of every call, once: FMI 3 adds the array sizes and DoStep's four output flags
        self._set_args = (c, in_vr, n_in, self.in_values) + ((n_in,) if v3 else ())
        self._get_args = (c, out_vr, n_out, out_values) + ((n_out,) if v3 else ())
        self._bool_values = ((ctypes.c_int if not v3 else c_bool) * n_bool)()
        self._get_boolean_args = (c, (c_uint32 * n_bool)(*[inst.vr[n] for n in booleans]), n_bool,
                                  self._bool_values) + ((n_bool,) if v3 else ())
        self._component = c
        flags = [c_bool() for _ in range(3)] + [c_double()] if v3 else []
        self._flags = flags                     # kept alive for the references below
        self._step_flags = tuple(byref(x) for x in flags)

    @staticmethod
    def _check(function, status):
        if status > WARNING:      # the FMU has logged why
            raise FMICallError(function.__name__, status)

    def set_inputs(self, values):
        self.in_values[:] = values
        self._check(self._set, self._set(*self._set_args))

    def do_step(self, t, h):
        self._check(self._do_step, self._do_step(self._component, t, h, True, *self._step_flags))

    def get_outputs(self) -> np.ndarray:
        """The outputs, in a view that the next call overwrites."""
        self._check(self._get, self._get(*self._get_args))
        if self._order is not None:
            self._check(self._get_boolean, self._get_boolean(*self._get_boolean_args))
            self.outputs[self._order] = np.concatenate([self._floats, np.array(self._bool_values, dtype=float)])
        return self.outputs
