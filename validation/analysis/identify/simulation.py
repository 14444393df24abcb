"""The FMU running the record's inputs at given parameter and start values, over and over: one
extracted FMU and one instance for the whole fit, reset between runs (fmiReset), the outputs
read at the record's sample times.

Co-Simulation (the default): our master loop, one DoStep from sample to sample, the inputs of a
sample held over its step and set only where they change (computing and setting them at every
step doubled a run: 0.59 s against 0.29 s for 30 s of the free yoke, docs/identify.md). Model Exchange (FMI 3.0): scipy's Radau on the FMU's derivatives, its
Jacobian from the FMU's directional derivatives, restarted where an input changes.

A run the FMU refuses (a parameter it rejects, a step it discards) raises SimulationFailed with
the FMU's last message: the fit treats it as a step too far."""
from __future__ import annotations

import itertools
from ctypes import c_double, c_uint32

import numpy as np
from scipy.integrate import solve_ivp

from ...codegen import variables
from ...errors import InvalidValue
from ...fmu import fmi
from ...model.scenarios import INPUT_NAMES, state_names

INTERFACES = ("cs", "me")
_instances = itertools.count()


class SimulationFailed(RuntimeError):
    """The FMU refused a run: the message says what it logged."""


class Simulator:
    """fmu_path: an FMU archive of the record's model; time: the sample times; inputs: (samples,
    4) in INPUT_NAMES order; outputs: the variables to read at the samples; base: every
    parameter and start value to set (the model's defaults with the user's values over them).
    run(values, n) -> (n, outputs) at the first n samples, values over base."""

    def __init__(self, fmu_path, time, inputs, outputs, base: dict, interface: str = "cs"):
        if interface not in INTERFACES:
            raise ValueError(f"interface = {interface!r}: expected one of {', '.join(INTERFACES)}")
        self.time, self.inputs, self.outputs = np.asarray(time, float), np.asarray(inputs, float), list(outputs)
        self.base, self.interface = dict(base), interface
        # Model Exchange: scipy's Radau at the FMU's own tolerance (its rtol parameter, atol = rtol)
        self.rtol = float(self.base["rtol"])
        # the samples where the inputs change: only there does the master set them
        self.changes = np.flatnonzero(np.r_[True, np.any(np.diff(self.inputs, axis=0) != 0, axis=1)])
        self.fmu = fmi.FMU(fmu_path)
        if interface == "me" and self.fmu.version != 3:
            self.fmu.close()
            raise InvalidValue("interface", interface, f"an FMI 3.0 FMU for Model Exchange (Radau takes its directional "
                                                       f"derivatives); {fmu_path} is FMI {self.fmu.version}.0")
        self.messages: list[str] = []
        self.inst = fmi.Instance(self.fmu, interface, name=f"identify-{next(_instances)}", logger=self._log)
        self.runs = 0
        self._fresh = True

    def _log(self, status, category, message):
        if status > fmi.WARNING:
            self.messages.append(message)

    def close(self):
        self.inst.free()
        self.fmu.close(unload=False)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _start(self, values: dict):
        """Reset (but for the first run), set every parameter and start value, initialize."""
        if not self._fresh:
            self.inst.call("Reset")
        self._fresh = False
        self.messages.clear()
        self.inst.set({**self.base, **values})
        self.inst.set(dict(zip(INPUT_NAMES, self.inputs[0])))
        self.inst.initialize(float(self.time[0]))

    def run(self, values: dict, n: int | None = None) -> np.ndarray:
        """The outputs at the first n samples (all by default) with values over base."""
        n = len(self.time) if n is None else n
        self.runs += 1
        try:
            self._start(values)
            rows = self._cs(n) if self.interface == "cs" else self._me(n)
        except (fmi.FMICallError, ArithmeticError, ValueError) as e:
            why = self.messages[-1] if self.messages else str(e)
            raise SimulationFailed(f"the FMU refused the run at {_named(values)}: {why}") from None
        bad = ~np.isfinite(rows)
        if bad.any():       # an output the FMU returned without complaint, but not a number
            k, j = map(int, np.argwhere(bad)[0])
            raise SimulationFailed(f"the FMU returned {self.outputs[j]} = {rows[k, j]} at t = {self.time[k]:g} s "
                                   f"with {_named(values)}")
        return rows

    def _cs(self, n: int) -> np.ndarray:
        loop = self.inst.step_loop(INPUT_NAMES, self.outputs)
        rows = np.empty((n, len(self.outputs)))
        rows[0] = loop.get_outputs()
        time, inputs = self.time, self.inputs
        change = set(self.changes[self.changes < n].tolist())
        for k in range(n - 1):
            if k in change:
                loop.set_inputs(inputs[k])
            loop.do_step(time[k], time[k + 1] - time[k])
            rows[k + 1] = loop.get_outputs()
        return rows

    def _me(self, n: int) -> np.ndarray:
        me = _ModelExchange(self.inst)
        x = me.states()
        rows = np.empty((n, len(self.outputs)))
        edges = [int(k) for k in self.changes if k < n - 1] + [n - 1]
        rows[0] = me.outputs(self.time[0], x, self.inputs[0], self.outputs)
        for a, b in zip(edges[:-1], edges[1:]):
            u = self.inputs[a]
            me.set_inputs(u)
            t = self.time[a:b + 1]
            sol = solve_ivp(me.derivatives, (t[0], t[-1]), x, method="Radau", t_eval=t, jac=me.jacobian,
                            rtol=self.rtol, atol=self.rtol)
            if sol.status != 0:
                raise ArithmeticError(f"Radau stopped at t = {sol.t[-1]:g} s: {sol.message}")
            for j in range(1, len(t)):
                rows[a + j] = me.outputs(t[j], sol.y[:, j], u, self.outputs)
            x = sol.y[:, -1]
        return rows


class _ModelExchange:
    """The calls of the Model Exchange loop on the declared C functions (FMPy's wrappers build
    arrays and look the function up on every call, a large part of a derivative's cost)."""

    def __init__(self, inst: fmi.Instance):
        names = state_names(_model_of(inst))
        self.n = n = len(names)
        f, c = inst.functions, inst.component
        self._c, self._inst = c, inst
        self._set_time, self._set_x, self._get_dx, self._dd = (
            f.declared(k) for k in ("SetTime", "SetContinuousStates", "GetContinuousStateDerivatives",
                                    "GetDirectionalDerivative"))
        self._x, self._dx = (c_double * n)(), (c_double * n)()
        self._state_vr = [(c_uint32 * 1)(inst.vr[s]) for s in names]      # one known per column
        self._der_vr = (c_uint32 * n)(*[inst.vr[f"der({s})"] for s in names])
        self._seed, self._column = (c_double * 1)(1.0), (c_double * n)()
        self._get_x = f.declared("GetContinuousStates")

    def _check(self, status, what):
        if status > fmi.WARNING:
            raise fmi.FMICallError(what, status)

    def states(self) -> np.ndarray:
        self._check(self._get_x(self._c, self._x, self.n), "fmi3GetContinuousStates")
        return np.array(self._x)

    def set_inputs(self, u):
        self._inst.set(dict(zip(INPUT_NAMES, map(float, u))))

    def _at(self, t, x):
        self._check(self._set_time(self._c, t), "fmi3SetTime")
        self._x[:] = x
        self._check(self._set_x(self._c, self._x, self.n), "fmi3SetContinuousStates")

    def derivatives(self, t, x) -> np.ndarray:
        self._at(t, x)
        self._check(self._get_dx(self._c, self._dx, self.n), "fmi3GetContinuousStateDerivatives")
        return np.array(self._dx)

    def jacobian(self, t, x) -> np.ndarray:
        self._at(t, x)
        J = np.empty((self.n, self.n))
        for j in range(self.n):
            self._check(self._dd(self._c, self._der_vr, self.n, self._state_vr[j], 1,
                                 self._seed, 1, self._column, self.n), "fmi3GetDirectionalDerivative")
            J[:, j] = self._column
        return J

    def outputs(self, t, x, u, names) -> np.ndarray:
        self._at(t, x)
        return self._inst.get(names)


def _model_of(inst: fmi.Instance) -> str:
    return variables.model_of_fmu(inst.fmu.md.modelName).key


def _named(values: dict) -> str:
    return ", ".join(f"{k} = {v:.6g}" for k, v in values.items()) or "the start values"
