"""What the fuzzer does to an instance: the actions, where the standard allows
each, and one method per action that makes its FMI call (or a few) with random
arguments and follows what the call did to the fuzzer's model of the instance."""
from __future__ import annotations

import collections
import ctypes
import math
from ctypes import byref, c_bool, c_char, c_char_p, c_double, c_int, c_size_t, c_uint, c_void_p
from dataclasses import dataclass

from fmpy import fmi2, fmi3

from ..fmu import fmi
from .calls import Caller
from .checks import FuzzFinding, check_finite
from .heap import Heap
from .instances import (AFTER_INIT, ANY, CT, EVENT, INIT, INST, ME_READ, RUNNING, SETTABLE, STEP, TERM, Instance)
from .values import INSTANCE_NAMES, KNOWN_SLOTS, LOG_CATEGORY_CHOICES, SETTABLE_SLOTS, UNKNOWN_SLOTS, Values

MAX_STATES = 4          # FMU states held per instance


@dataclass(frozen=True)
class Action:
    name: str
    weight: float
    phases: frozenset               # where the standard allows it
    kinds: tuple = ("cs", "me")
    versions: tuple = (2, 3)
    needs: str = ""                 # "state": the instance holds an FMU state


ACTIONS = [
    Action("free_instance", 0.25, ANY),
    Action("set_debug_logging", 0.5, ANY),
    Action("setup_experiment", 1.5, frozenset((INST,)), versions=(2,)),
    Action("enter_initialization_mode", 2.0, frozenset((INST,))),
    Action("exit_initialization_mode", 2.5, frozenset((INIT,))),
    Action("set_float64", 6.0, SETTABLE),
    Action("get_float64", 6.0, AFTER_INIT),
    Action("set_boolean", 0.8, frozenset((INST, INIT))),
    Action("get_boolean", 0.6, AFTER_INIT),
    Action("other_types", 0.4, AFTER_INIT),
    Action("do_step", 9.0, frozenset((STEP,)), kinds=("cs",)),
    Action("get_status", 0.6, frozenset((STEP, TERM)), kinds=("cs",), versions=(2,)),
    Action("terminate", 0.3, RUNNING),
    Action("reset", 0.3, ANY),
    Action("get_fmu_state", 1.0, ANY),
    Action("set_fmu_state", 1.0, ANY, needs="state"),
    Action("free_fmu_state", 0.6, ANY, needs="state"),
    Action("serialize_fmu_state", 0.7, ANY, needs="state"),
    Action("deserialize_fmu_state", 0.7, ANY),
    Action("directional_derivative", 1.2, AFTER_INIT),
    Action("adjoint_derivative", 0.6, AFTER_INIT, versions=(3,)),
    Action("set_time", 2.5, frozenset((EVENT, CT)), kinds=("me",)),
    Action("set_continuous_states", 3.0, frozenset((CT,)), kinds=("me",)),
    Action("get_continuous_states", 2.0, ME_READ, kinds=("me",)),
    Action("get_derivatives", 4.0, ME_READ, kinds=("me",)),
    Action("get_nominals", 0.5, ANY, kinds=("me",)),
    Action("get_event_indicators", 0.3, ME_READ, kinds=("me",)),
    Action("completed_integrator_step", 2.0, frozenset((CT,)), kinds=("me",)),
    Action("enter_event_mode", 1.0, frozenset((EVENT, CT)), kinds=("me",)),
    Action("enter_continuous_time_mode", 1.5, frozenset((EVENT,)), kinds=("me",)),
    Action("update_discrete_states", 1.0, frozenset((EVENT,)), kinds=("me",)),
    Action("number_of_states", 0.2, ANY, versions=(3,)),
    Action("unsupported", 0.3, ANY),
]


class Actions:
    """The actions on the live instances of a run; every argument comes from
    values, whose random.Random is rng."""

    def __init__(self, call: Caller, values: Values):
        self.call = call
        self.values = values
        self.table = values.table
        self.rng = values.rng
        self.instances: list[Instance] = []
        self.blobs = {v: collections.deque(maxlen=8) for v in call.fmus}   # serialized states: (bytes, meta)
        self.instantiated = 0
        self._numbers = 0

    # ----------------------------------------------------- life cycle ---
    def instantiate(self):
        rng = self.rng
        version = rng.choice([v for v in sorted(self.call.fmus) if v not in self.call.fatal])
        kind = rng.choice(("cs", "me"))
        fmu = self.call.fmus[version]
        name = rng.choice(INSTANCE_NAMES) if rng.random() < 0.3 else b"fuzz"
        token = fmu.md.guid
        if rng.random() < 0.04:
            token = rng.choice(("", "{00000000-0000-0000-0000-000000000000}", token[:-1], token + "x"))
        # a model without Model Exchange (the table says) refuses an ME instance
        valid = token == fmu.md.guid and (kind == "cs" or self.table.model.model_exchange)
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
            callbacks.logger = self.call.logger2
            callbacks.allocateMemory = self.call.allocate
            callbacks.freeMemory = self.call.deallocate
            callbacks.componentEnvironment = number
            keepalive = callbacks
            handle = self.call(version, "Instantiate", name, fmu_type, token,
                               fmu.resources.as_uri().encode(), byref(callbacks), visible, logging_on,
                               log=(("name", name[:40]), ("type", fmu_type), ("token", token),
                                    ("loggingOn", logging_on)), kind="pointer")
        elif kind == "me" and rng.random() < 0.02:
            valid = False
            handle = self.call(version, "InstantiateScheduledExecution", name, token,
                               str(fmu.resources).encode(), visible, logging_on, number, self.call.logger3,
                               self.call.clock_update, self.call.lock_preemption, self.call.lock_preemption,
                               log=(("name", name[:40]),), kind="pointer")
        elif kind == "me":
            handle = self.call(version, "InstantiateModelExchange", name, token,
                               str(fmu.resources).encode(), visible, logging_on, number, self.call.logger3,
                               log=(("name", name[:40]), ("token", token), ("loggingOn", logging_on)),
                               kind="pointer")
        else:
            event_mode = rng.random() < 0.03
            n_required = 0 if rng.random() < 0.97 else rng.randint(1, 3)
            valid = valid and not event_mode and not n_required
            with Heap() as heap:
                required = heap.array(c_uint, n_required,
                                      [rng.choice(self.table.float_vrs) for _ in range(n_required)])
                handle = self.call(version, "InstantiateCoSimulation", name, token,
                                   str(fmu.resources).encode(), visible, logging_on, event_mode,
                                   rng.random() < 0.5, required, n_required, number, self.call.logger3,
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
            inst = Instance(number, version, kind, handle, keepalive, x=[0.0] * self.table.nx)
            inst.history.append(self.call.recent[-1])
            self.instances.append(inst)

    def free_instance(self, inst, free_states=None):
        if free_states is None:
            free_states = self.rng.random() < 0.8
        if free_states:
            while inst.states:
                self._free_state(inst, inst.states[-1])
        # states still held now are the FMU's to free (the standard: FreeInstance
        # frees all memory the FMU allocated)
        self.call(inst, "FreeInstance", inst.handle, kind="void")
        self.instances.remove(inst)

    def set_debug_logging(self, inst):
        rng = self.rng
        on = rng.random() < 0.6
        cats = [c.encode() for c in rng.sample(LOG_CATEGORY_CHOICES, rng.choice((0, 0, 1, 1, 2, 3)))]
        with Heap() as heap:
            arr = heap.array(c_char_p, len(cats), cats)
            self.call(inst, "SetDebugLogging", inst.handle, on, len(cats), arr,
                      log=(("loggingOn", on), ("categories", cats)))

    def setup_experiment(self, inst):
        rng = self.rng
        tol_defined, stop_defined = rng.random() < 0.5, rng.random() < 0.5
        tol = self.values.value(lambda: 10 ** rng.uniform(-10, -2))
        start = self.values.start_time()
        stop = self.values.value(lambda: start + rng.uniform(0, 30))
        st = self.call(inst, "SetupExperiment", inst.handle, tol_defined, tol, start, stop_defined, stop,
                       log=(("tolerance", tol if tol_defined else None), ("startTime", start),
                            ("stopTime", stop if stop_defined else None)))
        if st <= 1:
            inst.time, inst.setup_done = start, True

    def enter_initialization_mode(self, inst):
        rng = self.rng
        if inst.version == 2:
            st = self.call(inst, "EnterInitializationMode", inst.handle)
            start = inst.time if inst.setup_done else 0.0
        else:
            tol_defined, stop_defined = rng.random() < 0.5, rng.random() < 0.5
            tol = self.values.value(lambda: 10 ** rng.uniform(-10, -2))
            start = self.values.start_time()
            stop = self.values.value(lambda: start + rng.uniform(0, 30))
            st = self.call(inst, "EnterInitializationMode", inst.handle, tol_defined, tol, start,
                           stop_defined, stop,
                           log=(("tolerance", tol if tol_defined else None), ("startTime", start),
                                ("stopTime", stop if stop_defined else None)))
        if st <= 1:
            inst.phase, inst.time = INIT, start

    def exit_initialization_mode(self, inst):
        if self.call(inst, "ExitInitializationMode", inst.handle) <= 1:
            inst.phase = STEP if inst.kind == "cs" else EVENT

    def terminate(self, inst):
        if self.call(inst, "Terminate", inst.handle) <= 1:
            inst.phase = TERM

    def reset(self, inst):
        if self.call(inst, "Reset", inst.handle) <= 1:
            inst.phase, inst.time, inst.setup_done, inst.x = INST, 0.0, False, [0.0] * self.table.nx

    # -------------------------------------------------------- get/set ---
    def set_float64(self, inst):
        n = self.values.count()
        vrs = [self.values.float_vr(SETTABLE_SLOTS) for _ in range(n)]
        values = [self.values.value(lambda vr=vr: self.values.ordinary(vr)) for vr in vrs]
        with Heap() as heap:
            vr_arr = heap.array(c_uint, n, vrs)
            if inst.version == 2:
                st = self.call(inst, "SetFloat64", inst.handle, vr_arr, n, heap.array(c_double, n, values),
                               log=(("vr", vrs), ("values", values)))
            else:
                nv = self.values.n_values(n)
                st = self.call(inst, "SetFloat64", inst.handle, vr_arr, n,
                               heap.array(c_double, max(n, nv), values), nv,
                               log=(("vr", vrs), ("values", values), ("nValues", nv)))
        if st <= 1:
            for vr, value in zip(vrs, values):
                self.table.set_state(inst.x, vr, value)

    def get_float64(self, inst):
        n = self.values.count()
        vrs = [self.values.float_vr() for _ in range(n)]
        with Heap() as heap:
            vr_arr = heap.array(c_uint, n, vrs)
            if inst.version == 2:
                out = heap.array(c_double, n)
                st = self.call(inst, "GetFloat64", inst.handle, vr_arr, n, out, log=(("vr", vrs),))
            else:
                nv = self.values.n_values(n)
                out = heap.array(c_double, max(n, nv))
                st = self.call(inst, "GetFloat64", inst.handle, vr_arr, n, out, nv,
                               log=(("vr", vrs), ("nValues", nv)))
            values = out[:n]
        check_finite(fmi.function_name(inst.version, "GetFloat64"), st, [self.table.vr_name(vr) for vr in vrs],
                     values)
        if st <= 1:
            for vr, value in zip(vrs, values):
                if vr == 0:
                    inst.time = value       # the independent variable: resynchronize
                else:
                    self.table.set_state(inst.x, vr, value)

    def set_boolean(self, inst):
        rng = self.rng
        n = rng.choice((1, 1, 1, 1, 0, 2, 9))
        vrs = self.values.boolean_vrs(n)
        with Heap() as heap:
            vr_arr = heap.array(c_uint, n, vrs)
            if inst.version == 2:   # fmi2Boolean is an int: any nonzero value is true
                values = [rng.choice((0, 1, 1, 2, -1)) for _ in range(n)]
                self.call(inst, "SetBoolean", inst.handle, vr_arr, n, heap.array(c_int, n, values),
                          log=(("vr", vrs), ("values", values)))
            else:
                values = [rng.random() < 0.5 for _ in range(n)]
                nv = self.values.n_values(n)
                self.call(inst, "SetBoolean", inst.handle, vr_arr, n, heap.array(c_bool, max(n, nv), values),
                          nv, log=(("vr", vrs), ("values", values), ("nValues", nv)))

    def get_boolean(self, inst):
        n = self.rng.choice((1, 1, 1, 0, 2, 9))
        vrs = self.values.boolean_vrs(n)
        with Heap() as heap:
            vr_arr = heap.array(c_uint, n, vrs)
            if inst.version == 2:
                self.call(inst, "GetBoolean", inst.handle, vr_arr, n, heap.array(c_int, n),
                          log=(("vr", vrs),))
            else:
                nv = self.values.n_values(n)
                self.call(inst, "GetBoolean", inst.handle, vr_arr, n, heap.array(c_bool, max(n, nv)), nv,
                          log=(("vr", vrs), ("nValues", nv)))

    def other_types(self, inst):
        """Getters and setters of types the model has no variables of."""
        rng = self.rng
        n = rng.choice((0, 1, 1, 2))
        vrs = [rng.choice(self.table.float_vrs + self.table.invalid_vrs) for _ in range(n)]
        if inst.version == 2:
            name, ctype = rng.choice((("GetInteger", c_int), ("SetInteger", c_int),
                                      ("GetString", c_char_p), ("SetString", c_char_p)))
        else:
            name, ctype = rng.choice((("GetInt32", ctypes.c_int32), ("SetInt64", ctypes.c_int64),
                                      ("GetUInt8", ctypes.c_uint8), ("SetFloat32", ctypes.c_float),
                                      ("GetString", c_char_p), ("SetString", c_char_p)))
        values = [b"text" if ctype is c_char_p else 1 for _ in range(n)] if "Set" in name else ()
        with Heap() as heap:
            args = [inst.handle, heap.array(c_uint, n, vrs), n, heap.array(ctype, n, values)]
            if inst.version == 3:
                args.append(n)
            self.call(inst, name, *args, log=(("vr", vrs),))

    # -------------------------------------------------- co-simulation ---
    def do_step(self, inst):
        rng = self.rng
        t = inst.time
        if rng.random() < 0.9:
            current = t
        else:                   # out of order: ahead, behind, beyond the tolerance, nonsense
            current = rng.choice((t + 1e-3, t - 0.01, t + 1e-7 * max(1.0, abs(t)),
                                  self.values.value(lambda: rng.uniform(-1, 100))))
        h = self.values.step_size()
        no_set = rng.random() < 0.5
        log = (("currentCommunicationPoint", current), ("communicationStepSize", h))
        if inst.version == 2:
            st = self.call(inst, "DoStep", inst.handle, current, h, no_set, log=log)
            if st <= 1:
                inst.time = current + h
            return
        event, terminate, early = c_bool(), c_bool(), c_bool()
        last = c_double(math.nan)
        st = self.call(inst, "DoStep", inst.handle, current, h, no_set, byref(event), byref(terminate),
                       byref(early), byref(last), log=log)
        check_finite("fmi3DoStep", st, ["lastSuccessfulTime"], [last.value])
        if st <= 1 and last.value != current + h:
            raise FuzzFinding(f"fmi3DoStep returned {fmi.STATUS_NAMES[st]} from {current!r} by {h!r} but "
                              f"lastSuccessfulTime = {last.value!r}, not {current + h!r}",
                              ("fmi3DoStep", "lastSuccessfulTime"))
        if st == 2 and abs(last.value - current) > 1e-9 * max(1.0, abs(current)):
            raise FuzzFinding(f"fmi3DoStep returned Discard from {current!r} but lastSuccessfulTime = "
                              f"{last.value!r}: a discarded step must leave the time where it was",
                              ("fmi3DoStep", "lastSuccessfulTime after Discard"))
        if math.isfinite(last.value):
            inst.time = last.value      # the FMU's time, also after a rejected call

    def get_status(self, inst):
        rng = self.rng
        if rng.random() < 0.7:
            kind = rng.choice((fmi2.fmi2LastSuccessfulTime, fmi2.fmi2LastSuccessfulTime, fmi2.fmi2DoStepStatus, 7))
            value = c_double(math.nan)
            st = self.call(inst, "GetRealStatus", inst.handle, kind, byref(value), log=(("kind", kind),))
            if kind == fmi2.fmi2LastSuccessfulTime:
                check_finite("fmi2GetRealStatus", st, ["fmi2LastSuccessfulTime"], [value.value])
                if st <= 1:
                    inst.time = value.value
        else:
            kind = rng.choice((fmi2.fmi2Terminated, fmi2.fmi2PendingStatus))
            name = rng.choice(("GetBooleanStatus", "GetStatus", "GetIntegerStatus"))
            value = c_int()
            self.call(inst, name, inst.handle, kind, byref(value), log=(("kind", kind),))

    # ---------------------------------------------------- FMU states ---
    def get_fmu_state(self, inst):
        reuse = inst.states and (len(inst.states) >= MAX_STATES or self.rng.random() < 0.3)
        entry = self.rng.choice(inst.states) if reuse else [c_void_p(), None]
        st = self.call(inst, "GetFMUState", inst.handle, byref(entry[0]),
                       log=(("reuse", bool(reuse)),))
        if st <= 1 and entry[0]:
            entry[1] = inst.meta()
            if not reuse:
                inst.states.append(entry)

    def set_fmu_state(self, inst):
        entry = self.rng.choice(inst.states)
        st = self.call(inst, "SetFMUState", inst.handle, entry[0],
                       log=(("state", inst.states.index(entry)),))
        if st <= 1:
            inst.restore(entry[1])

    def _free_state(self, inst, entry):
        st = self.call(inst, "FreeFMUState", inst.handle, byref(entry[0]),
                       log=(("state", inst.states.index(entry) if entry in inst.states else None),))
        if st <= 1:
            if entry[0]:
                raise FuzzFinding(f"{fmi.function_name(inst.version, 'FreeFMUState')} returned "
                                  f"{fmi.STATUS_NAMES[st]} but did not set the state pointer to NULL",
                                  (inst.version, "free state"))
            if entry in inst.states:
                inst.states.remove(entry)

    def free_fmu_state(self, inst):
        if self.rng.random() < 0.1:
            self._free_state(inst, [c_void_p(), None])   # a NULL state: the call is ignored
        else:
            self._free_state(inst, self.rng.choice(inst.states))

    def serialize_fmu_state(self, inst):
        rng = self.rng
        entry = rng.choice(inst.states)
        size = c_size_t()
        st = self.call(inst, "SerializedFMUStateSize", inst.handle, entry[0],
                       byref(size))
        if st > 1:
            return
        n = size.value
        if not 0 < n < 1 << 20:
            raise FuzzFinding(f"{fmi.function_name(inst.version, 'SerializedFMUStateSize')} returned OK with an "
                              f"implausible size of {n} bytes", (inst.version, "serialized size"))
        r = rng.random()
        length = n if r < 0.85 else rng.randint(0, n - 1) if r < 0.92 else n + rng.randint(1, 64)
        with Heap() as heap:
            buf = heap.array(c_char if inst.version == 2 else ctypes.c_uint8, length)
            st = self.call(inst, "SerializeFMUState", inst.handle, entry[0], buf,
                           length, log=(("size", length), ("needed", n)))
            if st <= 1 and length >= n:
                self.blobs[inst.version].append((ctypes.string_at(buf, n), entry[1]))

    def deserialize_fmu_state(self, inst):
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
        with Heap() as heap:
            buf = heap.bytes(data, c_char if inst.version == 2 else ctypes.c_uint8)
            st = self.call(inst, "DeserializeFMUState", inst.handle, buf, len(data),
                           byref(entry[0]), log=(("buffer", how), ("size", len(data)), ("reuse", bool(reuse))))
        if st <= 1 and entry[0]:
            entry[1] = meta if meta is not None else inst.meta()
            if not reuse:
                inst.states.append(entry)

    # ------------------------------------------------- derivatives ---
    def _partial(self, inst, adjoint: bool):
        rng = self.rng
        nu = rng.choice((0, 1, 1, 2, 3, 5, 11))
        nk = rng.choice((0, 1, 1, 2, 3, 5, 15))
        unknowns, knowns = self.values.partial_vrs(UNKNOWN_SLOTS, nu), self.values.partial_vrs(KNOWN_SLOTS, nk)
        n_seed, n_sens = (nu, nk) if adjoint else (nk, nu)
        seed = [self.values.value(lambda: rng.gauss(0.0, 1.0)) for _ in range(n_seed)]
        if inst.version == 2:
            name = "GetDirectionalDerivative"
            with Heap() as heap:
                out = heap.array(c_double, n_sens)
                st = self.call(inst, name, inst.handle, heap.array(c_uint, nu, unknowns), nu,
                               heap.array(c_uint, nk, knowns), nk, heap.array(c_double, n_seed, seed), out,
                               log=(("unknowns", unknowns), ("knowns", knowns), ("seed", seed)))
                values = out[:n_sens]
        else:
            name = "GetAdjointDerivative" if adjoint else "GetDirectionalDerivative"
            pass_seed, pass_sens = n_seed, n_sens
            if rng.random() < 0.05:
                pass_seed, pass_sens = rng.choice(((n_seed + 1, n_sens), (n_seed, max(0, n_sens - 1)), (0, 0)))
            with Heap() as heap:
                out = heap.array(c_double, max(n_sens, pass_sens))
                st = self.call(inst, name, inst.handle, heap.array(c_uint, nu, unknowns), nu,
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
        check_finite(fmi.function_name(inst.version, name), st,
                     [f"sensitivity of {self.table.vr_name(vr)}" for vr in rows], values, context)

    def directional_derivative(self, inst):
        self._partial(inst, adjoint=False)

    def adjoint_derivative(self, inst):
        self._partial(inst, adjoint=True)

    # ------------------------------------------------ model exchange ---
    def set_time(self, inst):
        rng = self.rng
        t = self.values.value(lambda: inst.time + rng.uniform(0.0, 0.01) if rng.random() < 0.9 else rng.uniform(-10, 10))
        if self.call(inst, "SetTime", inst.handle, t, log=(("time", t),)) <= 1:
            inst.time = t

    def set_continuous_states(self, inst):
        rng = self.rng
        n = self.values.nx()
        nx = self.table.nx
        base = inst.x + [0.0] * max(0, n - nx)
        values = [self.values.value(lambda i=i: base[i] + rng.gauss(0.0, 0.01), (0.94,) + (0.06 / 7,) * 7)
                  for i in range(n)]
        with Heap() as heap:
            st = self.call(inst, "SetContinuousStates", inst.handle,
                           heap.array(c_double, n, values), n, log=(("x", values),))
        if st <= 1 and n == nx:
            inst.x = values

    def _me_get(self, inst, name, what):
        n = self.values.nx()
        with Heap() as heap:
            out = heap.array(c_double, n)
            st = self.call(inst, name, inst.handle, out, n, log=(("n", n),))
            values = out[:n]
        check_finite(fmi.function_name(inst.version, name), st,
                     [f"{what}[{i}] ({self.table.state_names[i] if i < self.table.nx else '?'})"
                      for i in range(n)], values)
        return st, values

    def get_continuous_states(self, inst):
        st, values = self._me_get(inst, "GetContinuousStates", "x")
        if st <= 1 and len(values) == self.table.nx:
            inst.x = values

    def get_derivatives(self, inst):
        self._me_get(inst, "GetContinuousStateDerivatives", "der")

    def get_nominals(self, inst):
        self._me_get(inst, "GetNominalsOfContinuousStates", "nominal")

    def get_event_indicators(self, inst):
        # mostly the declared count, else a wrong one (which the FMU must refuse, not read past)
        nz = self.table.nz
        n = nz if self.rng.random() < 0.7 else self.rng.choice([k for k in range(4) if k != nz])
        name = "GetEventIndicators"
        with Heap() as heap:
            out = heap.array(c_double, n)
            st = self.call(inst, name, inst.handle, out, n, log=(("n", n),))
            check_finite(fmi.function_name(inst.version, name), st, [f"indicator[{i}]" for i in range(n)], out[:n])

    def completed_integrator_step(self, inst):
        no_set = self.rng.random() < 0.5
        if inst.version == 2:
            enter, term = c_int(), c_int()
        else:
            enter, term = c_bool(), c_bool()
        self.call(inst, "CompletedIntegratorStep", inst.handle, no_set, byref(enter),
                  byref(term), log=(("noSetFMUStatePriorToCurrentPoint", no_set),))

    def enter_event_mode(self, inst):
        if self.call(inst, "EnterEventMode", inst.handle) <= 1:
            inst.phase = EVENT

    def enter_continuous_time_mode(self, inst):
        if self.call(inst, "EnterContinuousTimeMode", inst.handle) <= 1:
            inst.phase = CT

    def update_discrete_states(self, inst):
        if inst.version == 2:
            info = fmi2.fmi2EventInfo()
            st = self.call(inst, "NewDiscreteStates", inst.handle, byref(info))
            if info.nextEventTimeDefined:
                check_finite("fmi2NewDiscreteStates", st, ["nextEventTime"], [info.nextEventTime])
            return
        flags = [c_bool() for _ in range(5)]
        next_time = c_double()
        st = self.call(inst, "UpdateDiscreteStates", inst.handle, *[byref(f) for f in flags], byref(next_time))
        if flags[4].value:
            check_finite("fmi3UpdateDiscreteStates", st, ["nextEventTime"], [next_time.value])

    def number_of_states(self, inst):
        n = c_size_t(99)
        name = self.rng.choice(("GetNumberOfContinuousStates", "GetNumberOfEventIndicators"))
        st = self.call(inst, name, inst.handle, byref(n))
        want = self.table.nx if name == "GetNumberOfContinuousStates" else self.table.nz
        if st <= 1 and n.value != want:
            full = fmi.function_name(3, name)
            raise FuzzFinding(f"{full} returned {n.value}, but the modelDescription declares {want}",
                              (full, "count"))

    def unsupported(self, inst):
        """Functions of features the FMU does not have (clocks, binaries, input/output
        derivatives, ...): they must say so, not crash; and the dependency queries, with
        counts drawn at random (a wrong one is an Error)."""
        rng = self.rng
        n = rng.choice((0, 1, 1, 2))
        float_vrs, invalid_vrs = self.table.float_vrs, self.table.invalid_vrs
        vr_values = [rng.choice(float_vrs + invalid_vrs) for _ in range(n)]
        with Heap() as heap:
            vrs = heap.array(c_uint, n, vr_values)

            def arr(ctype, values=()):
                return heap.array(ctype, n, values)

            u64 = ctypes.c_uint64
            if inst.version == 2:
                table = {
                    "GetRealOutputDerivatives": lambda: (vrs, n, arr(c_int, [1] * n), arr(c_double)),
                    "SetRealInputDerivatives": lambda: (vrs, n, arr(c_int, [1] * n), arr(c_double, [0.5] * n)),
                    "CancelStep": lambda: (),
                    "GetStringStatus": lambda: (fmi2.fmi2PendingStatus, byref(c_char_p())),
                }
            else:
                table = {
                    "GetOutputDerivatives": lambda: (vrs, n, arr(ctypes.c_int32, [1] * n), arr(c_double), n),
                    "EnterStepMode": lambda: (),
                    "EvaluateDiscreteStates": lambda: (),
                    "EnterConfigurationMode": lambda: (),
                    "ExitConfigurationMode": lambda: (),
                    "GetClock": lambda: (vrs, n, arr(c_bool)),
                    "SetClock": lambda: (vrs, n, arr(c_bool, [True] * n)),
                    "GetIntervalDecimal": lambda: (vrs, n, arr(c_double), arr(c_int)),
                    "GetIntervalFraction": lambda: (vrs, n, arr(u64), arr(u64), arr(c_int)),
                    "GetShiftDecimal": lambda: (vrs, n, arr(c_double)),
                    "GetShiftFraction": lambda: (vrs, n, arr(u64), arr(u64)),
                    "SetIntervalDecimal": lambda: (vrs, n, arr(c_double, [0.1] * n)),
                    "SetIntervalFraction": lambda: (vrs, n, arr(u64, [1] * n), arr(u64, [10] * n)),
                    "SetShiftDecimal": lambda: (vrs, n, arr(c_double, [0.1] * n)),
                    "SetShiftFraction": lambda: (vrs, n, arr(u64, [1] * n), arr(u64, [10] * n)),
                    "GetBinary": lambda: (vrs, n, arr(c_size_t), arr(fmi3.fmi3Binary), n),
                    "SetBinary": lambda: (vrs, n, arr(c_size_t, [1] * n),
                                              arr(fmi3.fmi3Binary, [heap.bytes(b"x", ctypes.c_uint8)] * n), n),
                    "GetNumberOfVariableDependencies": lambda: (rng.choice(float_vrs), byref(c_size_t())),
                    "GetVariableDependencies": lambda: (rng.choice(float_vrs), arr(c_size_t), arr(c_uint),
                                                            arr(c_size_t), arr(c_int), n),
                    "ActivateModelPartition": lambda: (rng.choice(float_vrs + invalid_vrs),
                                                           self.values.value(lambda: inst.time)),
                }
            name = rng.choice(sorted(table))
            args = table[name]()
            self.call(inst, name, inst.handle, *args, log=(("n", n), ("vr", vr_values)) if args else ())
        if rng.random() < 0.1:      # the functions without an instance
            name, want = rng.choice({2: (("GetVersion", b"2.0"), ("GetTypesPlatform", b"default")),
                                     3: (("GetVersion", b"3.0"),)}[inst.version])
            got = self.call(inst, name, kind="string")
            if got != want:
                full = fmi.function_name(inst.version, name)
                raise FuzzFinding(f"{full} returned {got!r}, not {want!r}", (full, "value"))
