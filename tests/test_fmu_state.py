"""FMU state round trips continue bitwise identically; analytic directional
(and, for FMI 3, adjoint) derivatives match finite differences."""
import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Model
from fmpy.fmi3 import FMU3Model

from spherical_robot import fmu_sim, scenarios

OUT = ["phi", "theta", "psi", "beta", "X", "Z", "psi_dot", "energy", "actuator_work"]


def run_steps(inst, t0, n, h, inputs):
    rows = []
    for k in range(n):
        inst.set(inputs)
        inst.do_step(t0 + k * h, h)
        rows.append(inst.get(OUT))
    return np.array(rows)


@pytest.mark.parametrize("version", [2, 3])
def test_get_set_and_serialize_state_continue_bitwise(fmus, version):
    inst = fmu_sim.FMUInstance(fmus[version])
    inst.set({"servo": True, "theta": 0.05})
    inst.initialize()
    inputs = {"psi_dot_ref": 1.0, "beta_ref": 0.2}
    run_steps(inst, 0.0, 20, 0.1, inputs)
    f = inst.fmu
    get = f.getFMUstate if version == 2 else f.getFMUState
    setst = f.setFMUstate if version == 2 else f.setFMUState
    ser = f.serializeFMUstate if version == 2 else f.serializeFMUState
    state = get()
    blob = ser(state)
    first = run_steps(inst, 2.0, 10, 0.1, inputs)
    setst(state)
    again = run_steps(inst, 2.0, 10, 0.1, inputs)
    np.testing.assert_array_equal(first, again)
    # into a fresh instance, through the serialized bytes
    other = fmu_sim.FMUInstance(fmus[version], instance_name="other")
    other.initialize()
    restored = (other.fmu.deSerializeFMUstate if version == 2 else other.fmu.deserializeFMUState)(blob)
    (other.fmu.setFMUstate if version == 2 else other.fmu.setFMUState)(restored)
    np.testing.assert_array_equal(first, run_steps(other, 2.0, 10, 0.1, inputs))
    inst.free()
    other.free()


class MEInstance:
    def __init__(self, fmu_path):
        md = read_model_description(fmu_path)
        self.version = int(md.fmiVersion[0])
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        cls = FMU2Model if self.version == 2 else FMU3Model
        self.fmu = cls(guid=md.guid, unzipDirectory=extract(fmu_path),
                       modelIdentifier=md.modelExchange.modelIdentifier, instanceName="me")
        self.fmu.instantiate()
        self.states = [self.vr[n] for n in scenarios.STATE_NAMES]
        self.ders = [self.vr[f"der({n})"] for n in scenarios.STATE_NAMES]

    def setreal(self, names, values):
        f = self.fmu.setReal if self.version == 2 else self.fmu.setFloat64
        f([self.vr[n] for n in names], list(values))

    def getreal(self, vrs):
        return np.array((self.fmu.getReal if self.version == 2 else self.fmu.getFloat64)(vrs))

    def start(self, params):
        for name, value in params.items():
            if isinstance(value, bool):
                self.fmu.setBoolean([self.vr[name]], [value])
            else:
                self.setreal([name], [value])
        if self.version == 2:
            self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        if self.version == 2:
            self.fmu.newDiscreteStates()
        else:
            self.fmu.updateDiscreteStates()
        self.fmu.enterContinuousTimeMode()

    def set_states(self, x):
        import ctypes
        arr = (ctypes.c_double * len(x))(*x)
        self.fmu.setContinuousStates(arr, len(x))

    def directional(self, unknowns, knowns, seed):
        return np.array(self.fmu.getDirectionalDerivative(unknowns, knowns, seed))


@pytest.mark.parametrize("version", [2, 3])
def test_directional_derivatives_match_finite_differences(fmus, version):
    me = MEInstance(fmus[version])
    me.start({"servo": True})
    rng = np.random.default_rng(3)
    x0 = np.array([0.3, 0.2, 1.0, -0.3, 0.1, -0.2, 0.4, -0.3, 1.2, 0.5, 0.0])
    u0 = {"T_s": 0.01, "T_p": -0.02, "psi_dot_ref": 1.0, "beta_ref": 0.2}
    me.setreal(list(u0), list(u0.values()))
    outputs = [me.vr[n] for n in ("X_dot", "Z_dot", "energy", "T_s_applied", "T_p_applied", "theta")]
    unknowns = me.ders + outputs
    inputs = [me.vr[n] for n in u0]

    def evaluate(x, u):
        me.set_states(list(x))
        me.setreal(list(u0), list(u))
        return me.getreal(unknowns)

    u_vec = np.array(list(u0.values()))

    def finite_difference(direction, eps=1e-4):
        """Central differences with one Richardson step: error O(eps^4)."""
        def central(h):
            return (evaluate(x0 + h * direction[:11], u_vec + h * direction[11:])
                    - evaluate(x0 - h * direction[:11], u_vec - h * direction[11:])) / (2 * h)
        return (4 * central(eps / 2) - central(eps)) / 3

    for j, known in enumerate(me.states + inputs):
        me.set_states(list(x0))
        me.setreal(list(u0), list(u_vec))
        analytic = me.directional(unknowns, [known], [1.0])
        fd = finite_difference(np.eye(15)[j])
        np.testing.assert_allclose(analytic, fd, rtol=1e-7, atol=1e-7, err_msg=f"known vr {known}")
    # a random seed over all knowns at once
    seed = rng.normal(size=15)
    me.set_states(list(x0))
    me.setreal(list(u0), list(u_vec))
    combined = me.directional(unknowns, me.states + inputs, list(seed))
    np.testing.assert_allclose(combined, finite_difference(seed), rtol=1e-7, atol=1e-7)
    if version == 3:
        me.set_states(list(x0))
        me.setreal(list(u0), list(u_vec))
        w = rng.normal(size=len(unknowns))
        adj = np.array(me.fmu.getAdjointDerivative(unknowns, me.states + inputs, list(w), 15))
        J = np.column_stack([me.directional(unknowns, [k], [1.0]) for k in me.states + inputs])
        np.testing.assert_allclose(adj, J.T @ w, rtol=1e-12, atol=1e-12)
    me.fmu.terminate()
    me.fmu.freeInstance()
