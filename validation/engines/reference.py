"""Python reference: the same SymPy-derived equations, solved with scipy's solve_ivp.

Radau by default, as the paper's authors used MATLAB's stiff ode15s. Used by
the tests (an independent integrator and language) and the benchmarks.
"""
from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from .. import generated_equations as eq
from ..scenarios import STATE_NAMES, Scenario
from ..trajectory import Trajectory

PHYSICAL = ("m_H", "m_Y", "m_P", "R_s", "R_p", "g")
IX = {name: i for i, name in enumerate(STATE_NAMES)}


def applied_torques(p: dict, inputs: dict, x) -> tuple[float, float]:
    T_s, T_p = inputs["T_s"], inputs["T_p"]
    if p["servo"]:
        T_s += p["k_psi_dot"] * (inputs["psi_dot_ref"] - x[IX["psi_dot"]])
        T_p += (p["m_P"] * p["g"] * p["R_p"] * np.sin(x[IX["theta"]] + x[IX["beta"]])
                + p["k_beta"] * (inputs["beta_ref"] - x[IX["beta"]]) - p["d_beta"] * x[IX["beta_dot"]])
    return T_s, T_p


def derivatives(x, p: dict, inputs: dict):
    phys = [p[k] for k in PHYSICAL]
    q, u = x[0:4], x[6:10]
    M, f = eq.dynamics(phys, q, u)
    v = eq.rolling(phys, q, u)
    T_s, T_p = applied_torques(p, inputs, x)
    rhs = np.array(f) + np.array([0.0, 0.0, T_s, T_p])
    u_dot = np.linalg.solve(np.reshape(M, (4, 4)), rhs)
    return np.concatenate([u, v, u_dot, [T_s * u[2] + T_p * u[3]]])


def energy(x, p: dict) -> float:
    E = eq.energy([p[k] for k in PHYSICAL], x[0:4], x[6:10])
    return E[0] + E[1]


def simulate(scenario: Scenario, params: dict | None = None, *, t_eval=None, rtol=1e-10,
             atol=1e-12, method="Radau") -> Trajectory:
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
    X = np.concatenate(xs, axis=1)
    signals = dict(zip(STATE_NAMES, X))
    signals["energy"] = np.array([energy(X[:, k], p) for k in range(X.shape[1])])
    return Trajectory(np.concatenate(ts), signals, {"rhs_evaluations": nfev})

