"""FMU state round trips continue bitwise identically; analytic directional
(and, for FMI 3, adjoint) derivatives match finite differences. For every model."""
import numpy as np
import pytest

from spherical_robot.fmu import fmi
from spherical_robot.model import scenarios
from spherical_robot.engines import fmu as fmu_engine


def run_steps(inst, t0, n, h, inputs, outputs):
    rows = []
    for k in range(n):
        inst.set(inputs)
        inst.do_step(t0 + k * h, h)
        rows.append(inst.get(outputs))
    return np.array(rows)


@pytest.mark.parametrize("version", [2, 3])
def test_get_set_and_serialize_state_continue_bitwise(model_fmus, model, version):
    outputs = fmu_engine.output_names(model.key)      # every state and output of the model
    inst = fmi.Instance(model_fmus[version])
    inst.set({"servo": True, "theta": 0.05})
    inst.initialize()
    inputs = {"psi_dot_ref": 1.0, "beta_ref": 0.2}
    run_steps(inst, 0.0, 20, 0.1, inputs, outputs)
    state = inst.get_state()
    blob = inst.serialize_state(state)
    first = run_steps(inst, 2.0, 10, 0.1, inputs, outputs)
    inst.set_state(state)
    again = run_steps(inst, 2.0, 10, 0.1, inputs, outputs)
    np.testing.assert_array_equal(first, again)
    # into a fresh instance, through the serialized bytes
    other = fmi.Instance(model_fmus[version], name="other")
    other.initialize()
    other.set_state(other.deserialize_state(blob))
    np.testing.assert_array_equal(first, run_steps(other, 2.0, 10, 0.1, inputs, outputs))
    inst.free()
    other.free()


class MEInstance(fmi.Instance):
    """A Model Exchange instance in Continuous-Time Mode, with the derivatives by value reference."""

    def __init__(self, fmu_path, params, model):
        super().__init__(fmu_path, "me", name="me")
        self.state_names = scenarios.state_names(model)
        self.states = [self.vr[n] for n in self.state_names]
        self.set(params)
        self.initialize()

    def directional(self, unknowns, knowns, seed):
        return np.array(self.fmpy.getDirectionalDerivative(unknowns, knowns, seed))


# The point the derivatives are taken at: every state away from 0 (but the
# actuator work, which nothing depends on), the yoke pitch too where the model has one.
X0 = {"phi": 0.3, "theta": 0.2, "alpha": 0.15, "psi": 1.0, "beta": -0.3, "X": 0.1, "Z": -0.2,
      "phi_dot": 0.4, "theta_dot": -0.3, "alpha_dot": -0.25, "psi_dot": 1.2, "beta_dot": 0.5,
      "actuator_work": 0.0}


# The motors' limits at X0 (issue 22): none; every one in force (the hull motor on its speed
# line, asked 40 N.m where the line gives 0.88; the pendulum's slew limit and torque limit); the
# slew limit alone (the torque limits far above what is asked). Each well away from a kink.
LIMITS = {
    "unlimited": ({}, 1.0),
    "saturated": ({"T_s_max": 1.0, "psi_dot_max": 10.0, "T_p_max": 0.5, "beta_dot_ref_max": 2.0}, 2.0),
    "slewed": ({"T_s_max": 100.0, "psi_dot_max": 50.0, "T_p_max": 100.0, "beta_dot_ref_max": 2.0}, 1.0),
}


@pytest.mark.parametrize("limits", list(LIMITS))
@pytest.mark.parametrize("version", [2, 3])
def test_directional_derivatives_match_finite_differences(model_fmus, model, version, limits):
    motor_set, psi_dot_ref = LIMITS[limits]
    me = MEInstance(model_fmus[version], {"servo": True, **motor_set}, model)
    rng = np.random.default_rng(3)
    x0 = np.array([X0[n] for n in me.state_names])
    nx = len(x0)
    u0 = {"T_s": 0.01, "T_p": -0.02, "psi_dot_ref": psi_dot_ref, "beta_ref": 0.2}
    me.set(u0)
    # the Float64 outputs that are not states (the event indicators among them), and one that is
    outputs = [v.name for v in model.slot_members("output") if v.type == "Float64"] + ["theta"]
    unknown_names = [f"der({n})" for n in me.state_names] + outputs
    unknowns = [me.vr[n] for n in unknown_names]
    inputs = [me.vr[n] for n in u0]
    n_known = nx + len(inputs)

    def evaluate(x, u):
        me.set_continuous_states(list(x))
        me.set(dict(zip(u0, u)))
        return me.get(unknown_names)

    u_vec = np.array(list(u0.values()))

    def finite_difference(direction, eps=1e-4):
        """Central differences with one Richardson step: error O(eps^4)."""
        def central(h):
            return (evaluate(x0 + h * direction[:nx], u_vec + h * direction[nx:])
                    - evaluate(x0 - h * direction[:nx], u_vec - h * direction[nx:])) / (2 * h)
        return (4 * central(eps / 2) - central(eps)) / 3

    for j, known in enumerate(me.states + inputs):
        me.set_continuous_states(list(x0))
        me.set(dict(zip(u0, u_vec)))
        analytic = me.directional(unknowns, [known], [1.0])
        fd = finite_difference(np.eye(n_known)[j])
        np.testing.assert_allclose(analytic, fd, rtol=1e-7, atol=1e-7, err_msg=f"known vr {known}")
    # a random seed over all knowns at once
    seed = rng.normal(size=n_known)
    me.set_continuous_states(list(x0))
    me.set(dict(zip(u0, u_vec)))
    combined = me.directional(unknowns, me.states + inputs, list(seed))
    np.testing.assert_allclose(combined, finite_difference(seed), rtol=1e-7, atol=1e-7)
    if version == 3:
        me.set_continuous_states(list(x0))
        me.set(dict(zip(u0, u_vec)))
        w = rng.normal(size=len(unknowns))
        adj = np.array(me.fmpy.getAdjointDerivative(unknowns, me.states + inputs, list(w), n_known))
        J = np.column_stack([me.directional(unknowns, [k], [1.0]) for k in me.states + inputs])
        np.testing.assert_allclose(adj, J.T @ w, rtol=1e-12, atol=1e-12)
    me.terminate()
    me.free()
