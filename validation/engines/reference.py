"""Python reference: the same SymPy-derived equations, solved with scipy's solve_ivp.

Radau by default, as the paper's authors used MATLAB's stiff ode15s. Used by
the tests (an independent integrator and language) and the benchmarks.
"""
from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from ..model import equations
from ..codegen import variables
from ..model.scenarios import Scenario
from ..model.trajectory import Trajectory, steps
from .contract import Target


class Equations:
    """One model's generated equations over its state vector, laid out as the variable
    table's states: q and u are runs of it (derive_equations checks that)."""

    def __init__(self, model: str = "paper"):
        self.model = variables.model(model)
        self.eq = equations.of(self.model.key)
        self.state_names = [v.name for v in self.model.slot_members("state")]
        ix = {name: i for i, name in enumerate(self.state_names)}
        n = len(self.eq.ANGLES)
        self.n = n
        self.q = slice(ix[self.eq.ANGLES[0]], ix[self.eq.ANGLES[0]] + n)
        self.u = slice(ix[self.eq.RATES[0]], ix[self.eq.RATES[0]] + n)
        self.xz = [ix["X"], ix["Z"]]
        self.work = ix["actuator_work"]
        # B: T_s acts on psi, T_p on beta
        self.torque_rows = [self.eq.ANGLES.index("psi"), self.eq.ANGLES.index("beta")]

    def asked_torques(self, p: dict, inputs: dict, q, u) -> tuple[float, float]:
        """The inputs alone, or with servo = true the generated inner loops on top of them
        (with the pendulum loop's slew limit where beta_dot_ref_max > 0), as the C's."""
        if not p["servo"]:
            return inputs["T_s"], inputs["T_p"]
        if p["beta_dot_ref_max"] > 0.0:
            return tuple(self.eq.servo_slewed(p, inputs, q, u))
        return tuple(self.eq.servo(p, inputs, q, u))

    def motor_torques(self, p: dict, inputs: dict, q, u) -> tuple[float, float]:
        """The torques the motors give: those asked, within the generated motor limits."""
        asked = self.asked_torques(p, inputs, q, u)
        if p["T_s_max"] > 0.0 or p["T_p_max"] > 0.0:
            T, _ = self.eq.motor_limits(p, asked, u)
            return tuple(T)
        return asked

    def derivatives(self, x, p: dict, inputs: dict):
        q, u = x[self.q], x[self.u]
        M, f = self.eq.dynamics(p, q, u)
        v = self.eq.rolling(p, q, u)
        T = self.motor_torques(p, inputs, q, u)
        rhs = np.array(f, dtype=float)
        rhs[self.torque_rows] += T
        dx = np.empty(len(x))
        dx[self.q] = u
        dx[self.xz] = v
        dx[self.u] = np.linalg.solve(np.reshape(M, (self.n, self.n)), rhs)
        dx[self.work] = T[0] * u[self.torque_rows[0]] + T[1] * u[self.torque_rows[1]]
        return dx

    def contact_force(self, x, p: dict, inputs: dict) -> np.ndarray:
        """The floor's force on the robot (F_x, N, F_z) [N] at x with the inputs held: the
        generated G u_dot + h (the FMU's normal_force is N), u_dot from the dynamics."""
        G, h = self.eq.contact(p, x[self.q], x[self.u])
        u_dot = self.derivatives(x, p, inputs)[self.u]
        return np.reshape(np.asarray(G, dtype=float), (3, self.n)) @ u_dot + np.asarray(h, dtype=float)

    def energy(self, x, p: dict) -> float:
        E = self.eq.energy(p, x[self.q], x[self.u])
        return E[0] + E[1]


def simulate(scenario: Scenario, params: dict | None = None, *, t_eval=None, rtol=1e-10,
             atol=1e-12, method="Radau", model: str = "paper") -> Trajectory:
    """Integrate the scenario segment by segment (inputs switch between segments)."""
    eqs = Equations(model)
    p = scenario.with_parameters(params or {}, model=model)
    x = np.array([float(scenario.initial.get(n, 0.0)) for n in eqs.state_names])
    if t_eval is None:
        t_eval = np.linspace(0.0, scenario.t_end, int(round(scenario.t_end / 0.01)) + 1)
    t_eval = np.asarray(t_eval, dtype=float)
    edges = [0.0] + scenario.switch_times() + [scenario.t_end]
    ts, xs, nfev = [], [], 0
    for a, b in zip(edges[:-1], edges[1:]):
        inputs = scenario.inputs_at(a)
        last = b == edges[-1]
        mask = (t_eval >= a) & ((t_eval <= b) if last else (t_eval < b))
        # b is always evaluated: the next segment starts from the state there
        seg_t = np.union1d(t_eval[mask], [b])
        sol = solve_ivp(lambda t, y: eqs.derivatives(y, p, inputs), (a, b), x, method=method,
                        t_eval=seg_t, rtol=rtol, atol=atol)
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed on [{a}, {b}] s: {sol.message}")
        nfev += sol.nfev
        keep = np.isin(sol.t, t_eval[mask])
        ts.append(sol.t[keep])
        xs.append(sol.y[:, keep])
        x = sol.y[:, -1]
    X = np.concatenate(xs, axis=1)
    signals = dict(zip(eqs.state_names, X))
    signals["energy"] = np.array([eqs.energy(X[:, k], p) for k in range(X.shape[1])])
    return Trajectory(np.concatenate(ts), signals, {"rhs_evaluations": nfev})



def run_scenario(target: Target, scenario: Scenario, params: dict | None = None, *, sample_dt: float,
                 **options) -> Trajectory:
    """The engine contract (engines.contract) of simulate: the Target's model's generated
    equations, evaluated on the sample grid. options: simulate's rtol, atol, method."""
    t_eval = np.arange(steps(0.0, scenario.t_end, sample_dt) + 1) * sample_dt
    return simulate(scenario, params, t_eval=t_eval, model=target.model, **options)
