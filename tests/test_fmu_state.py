"""FMU state round trips continue bitwise identically; analytic directional
(and, for FMI 3, adjoint) derivatives match finite differences."""
import numpy as np
import pytest

from spherical_robot import fmi, scenarios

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
    inst = fmi.Instance(fmus[version])
    inst.set({"servo": True, "theta": 0.05})
    inst.initialize()
    inputs = {"psi_dot_ref": 1.0, "beta_ref": 0.2}
    run_steps(inst, 0.0, 20, 0.1, inputs)
    state = inst.get_state()
    blob = inst.serialize_state(state)
    first = run_steps(inst, 2.0, 10, 0.1, inputs)
    inst.set_state(state)
    again = run_steps(inst, 2.0, 10, 0.1, inputs)
    np.testing.assert_array_equal(first, again)
    # into a fresh instance, through the serialized bytes
    other = fmi.Instance(fmus[version], name="other")
    other.initialize()
    other.set_state(other.deserialize_state(blob))
    np.testing.assert_array_equal(first, run_steps(other, 2.0, 10, 0.1, inputs))
    inst.free()
    other.free()


class MEInstance(fmi.Instance):
    """A Model Exchange instance in Continuous-Time Mode, with the derivatives by value reference."""

    def __init__(self, fmu_path, params):
        super().__init__(fmu_path, "me", name="me")
        self.states = [self.vr[n] for n in scenarios.STATE_NAMES]
        self.ders = [self.vr[f"der({n})"] for n in scenarios.STATE_NAMES]
        self.set(params)
        self.initialize()

    def directional(self, unknowns, knowns, seed):
        return np.array(self.fmpy.getDirectionalDerivative(unknowns, knowns, seed))


@pytest.mark.parametrize("version", [2, 3])
def test_directional_derivatives_match_finite_differences(fmus, version):
    me = MEInstance(fmus[version], {"servo": True})
    rng = np.random.default_rng(3)
    x0 = np.array([0.3, 0.2, 1.0, -0.3, 0.1, -0.2, 0.4, -0.3, 1.2, 0.5, 0.0])
    u0 = {"T_s": 0.01, "T_p": -0.02, "psi_dot_ref": 1.0, "beta_ref": 0.2}
    me.set(u0)
    outputs = ["X_dot", "Z_dot", "energy", "T_s_applied", "T_p_applied", "theta"]
    unknown_names = [f"der({n})" for n in scenarios.STATE_NAMES] + outputs
    unknowns = [me.vr[n] for n in unknown_names]
    inputs = [me.vr[n] for n in u0]

    def evaluate(x, u):
        me.set_continuous_states(list(x))
        me.set(dict(zip(u0, u)))
        return me.get(unknown_names)

    u_vec = np.array(list(u0.values()))

    def finite_difference(direction, eps=1e-4):
        """Central differences with one Richardson step: error O(eps^4)."""
        def central(h):
            return (evaluate(x0 + h * direction[:11], u_vec + h * direction[11:])
                    - evaluate(x0 - h * direction[:11], u_vec - h * direction[11:])) / (2 * h)
        return (4 * central(eps / 2) - central(eps)) / 3

    for j, known in enumerate(me.states + inputs):
        me.set_continuous_states(list(x0))
        me.set(dict(zip(u0, u_vec)))
        analytic = me.directional(unknowns, [known], [1.0])
        fd = finite_difference(np.eye(15)[j])
        np.testing.assert_allclose(analytic, fd, rtol=1e-7, atol=1e-7, err_msg=f"known vr {known}")
    # a random seed over all knowns at once
    seed = rng.normal(size=15)
    me.set_continuous_states(list(x0))
    me.set(dict(zip(u0, u_vec)))
    combined = me.directional(unknowns, me.states + inputs, list(seed))
    np.testing.assert_allclose(combined, finite_difference(seed), rtol=1e-7, atol=1e-7)
    if version == 3:
        me.set_continuous_states(list(x0))
        me.set(dict(zip(u0, u_vec)))
        w = rng.normal(size=len(unknowns))
        adj = np.array(me.fmpy.getAdjointDerivative(unknowns, me.states + inputs, list(w), 15))
        J = np.column_stack([me.directional(unknowns, [k], [1.0]) for k in me.states + inputs])
        np.testing.assert_allclose(adj, J.T @ w, rtol=1e-12, atol=1e-12)
    me.terminate()
    me.free()
