"""Python reference: the same SymPy-derived equations, solved with scipy's solve_ivp.

Radau by default, as the paper's authors used MATLAB's stiff ode15s. Used by
the tests (an independent integrator and language) and the benchmarks.
"""
from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from .equations import paper as eq
from .scenarios import STATE_NAMES, Scenario

IX = {name: i for i, name in enumerate(STATE_NAMES)}
# the generated functions take q = (phi, ..., beta) and u = (phi_dot, ..., beta_dot),
# each one run of the table's states (derive_equations checks that)
Q = slice(IX["phi"], IX["phi"] + 4)
U = slice(IX["phi_dot"], IX["phi_dot"] + 4)


def motor_torques(p: dict, inputs: dict, q, u) -> tuple[float, float]:
    """The inputs alone, or with servo = true the generated inner loops on top of them."""
    if p["servo"]:
        return tuple(eq.servo(p, inputs, q, u))
    return inputs["T_s"], inputs["T_p"]


def derivatives(x, p: dict, inputs: dict):
    q, u = x[Q], x[U]
    M, f = eq.dynamics(p, q, u)
    v = eq.rolling(p, q, u)
    T_s, T_p = motor_torques(p, inputs, q, u)
    rhs = np.array(f) + np.array([0.0, 0.0, T_s, T_p])
    u_dot = np.linalg.solve(np.reshape(M, (4, 4)), rhs)
    return np.concatenate([u, v, u_dot, [T_s * u[2] + T_p * u[3]]])


def energy(x, p: dict) -> float:
    E = eq.energy(p, x[Q], x[U])
    return E[0] + E[1]


def simulate(scenario: Scenario, params: dict | None = None, *, t_eval=None, rtol=1e-10,
             atol=1e-12, method="Radau") -> dict[str, np.ndarray]:
    """Integrate the scenario segment by segment (inputs switch between segments)."""
    p = scenario.with_parameters(params or {})
    x = np.array([float(scenario.initial.get(n, 0.0)) for n in STATE_NAMES])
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
        sol = solve_ivp(lambda t, y: derivatives(y, p, inputs), (a, b), x, method=method,
                        t_eval=seg_t, rtol=rtol, atol=atol)
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed on [{a}, {b}] s: {sol.message}")
        nfev += sol.nfev
        keep = np.isin(sol.t, t_eval[mask])
        ts.append(sol.t[keep])
        xs.append(sol.y[:, keep])
        x = sol.y[:, -1]
    t = np.concatenate(ts)
    X = np.concatenate(xs, axis=1)
    out = {"time": t, "nfev": nfev}
    for i, name in enumerate(STATE_NAMES):
        out[name] = X[i]
    out["energy"] = np.array([energy(X[:, k], p) for k in range(X.shape[1])])
    return out

