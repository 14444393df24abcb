"""Derive the spherical robot's equations of motion from the paper's definitions.

Singhal et al., "Pendulum Actuated Spherical Robot: Dynamic Modeling & Analysis
for Wobble & Precession". Everything below starts from the paper's own
definitions (rotation matrices, centre positions, inertia approximations,
potential energy, the two rolling constraints) and applies the
Lagrange-d'Alembert principle with the multipliers eliminated:

    q  = (X, Z, phi, theta, psi, beta)          generalised coordinates
    u  = (phi_dot, theta_dot, psi_dot, beta_dot) independent velocities
    q_dot = S(q) u                               (the constraints a1, a2)
    S^T [ M_q q_ddot + c(q, q_dot) + dV/dq - Q ] = 0
      =>  M(q) u_dot = f(q, u) + (0, 0, T_s, T_p)

with M = S^T M_q S and f = -S^T (M_q S_dot u + c + dV/dq).  S^T Q = (0, 0, T_s,
T_p) because Q has no X or Z component.

Run as a script to (re)write the generated C and Python files:
    python fmu_src/codegen/derive_equations.py
"""
from __future__ import annotations

import functools
import hashlib
from pathlib import Path

import sympy as sp
from sympy.printing.c import C99CodePrinter
from sympy.printing.numpy import NumPyPrinter

REPO = Path(__file__).resolve().parents[2]
C_HEADER = REPO / "fmu_src" / "model" / "generated" / "sr_equations.h"
C_SOURCE = REPO / "fmu_src" / "model" / "generated" / "sr_equations.c"
PY_MODULE = REPO / "validation" / "generated_equations.py"

# ---------------------------------------------------------------- symbols ---
m_H, m_Y, m_P, R_s, R_p, g = sp.symbols("m_H m_Y m_P R_s R_p g", positive=True)
PARAMETERS = (m_H, m_Y, m_P, R_s, R_p, g)
X, Z, phi, theta, psi, beta = sp.symbols("X Z phi theta psi beta", real=True)
X_dot, Z_dot = sp.symbols("X_dot Z_dot", real=True)
phi_dot, theta_dot, psi_dot, beta_dot = sp.symbols("phi_dot theta_dot psi_dot beta_dot", real=True)
ANGLES = (phi, theta, psi, beta)
U = (phi_dot, theta_dot, psi_dot, beta_dot)
Q = (X, Z, phi, theta, psi, beta)
Q_DOT = (X_dot, Z_dot, phi_dot, theta_dot, psi_dot, beta_dot)


def R_X(a):
    return sp.Matrix([[1, 0, 0], [0, sp.cos(a), -sp.sin(a)], [0, sp.sin(a), sp.cos(a)]])


def R_Y(a):
    return sp.Matrix([[sp.cos(a), 0, sp.sin(a)], [0, 1, 0], [-sp.sin(a), 0, sp.cos(a)]])


def R_Z(a):
    return sp.Matrix([[sp.cos(a), -sp.sin(a), 0], [sp.sin(a), sp.cos(a), 0], [0, 0, 1]])


def time_derivative(expr, coords=Q, rates=Q_DOT):
    """d/dt of an expression in q, along q_dot (chain rule)."""
    return sum((sp.diff(expr, c) * r for c, r in zip(coords, rates)), sp.S.Zero)


def body_angular_velocity(R):
    """omega expressed in the body frame: skew(omega) = R^T R_dot."""
    W = (R.T * R.applyfunc(time_derivative)).applyfunc(sp.simplify)
    return sp.Matrix([W[2, 1], W[0, 2], W[1, 0]])


# ------------------------------------------------- the paper's definitions ---
G_R_Y = R_Y(phi) * R_X(theta)
G_R_P = R_Y(phi) * R_X(theta) * R_X(beta)
G_R_H = R_Y(phi) * R_X(theta) * R_Z(psi)

I_H = sp.Rational(2, 3) * m_H * R_s**2 * sp.eye(3)
I_Y = sp.Rational(1, 4) * sp.diag(m_Y * R_s**2, 2 * m_Y * R_s**2, m_Y * R_s**2)
I_P = sp.Rational(1, 3) * sp.diag(m_P * R_p**2, 0, m_P * R_p**2)

r_hull = sp.Matrix([X, R_s, Z])                       # hull and yoke centre
r_P_rel = G_R_P * sp.Matrix([0, -R_p, 0])             # pendulum COM from centre
r_P = r_hull + r_P_rel
r_contact_to_centre = sp.Matrix([0, R_s, 0])


@functools.lru_cache(maxsize=None)
def angular_velocities():
    """Body-frame angular velocities of yoke, pendulum and hull (paper eqs. 1-3)."""
    return (body_angular_velocity(G_R_Y), body_angular_velocity(G_R_P),
            body_angular_velocity(G_R_H))


@functools.lru_cache(maxsize=None)
def rolling_velocity():
    """Hull centre velocity forced by rolling without slip: v = omega_H x r."""
    w_G = G_R_H * angular_velocities()[2]
    return sp.simplify(w_G.cross(r_contact_to_centre))


def constraint_vectors():
    """a1, a2 with a_i . q_dot = 0 (the paper's eqs. for a1 and a2)."""
    v = rolling_velocity()
    a1 = [sp.expand(sp.diff(X_dot - v[0], r)) for r in Q_DOT]
    a2 = [sp.expand(sp.diff(Z_dot - v[2], r)) for r in Q_DOT]
    return sp.Matrix(a1), sp.Matrix(a2)


@functools.lru_cache(maxsize=None)
def energies():
    """Kinetic and potential energy as functions of (q, q_dot)."""
    w_Y, w_P, w_H = angular_velocities()
    v_hull = sp.Matrix([X_dot, 0, Z_dot])
    v_P = v_hull + r_P_rel.applyfunc(time_derivative)
    K = (sp.Rational(1, 2) * (m_H + m_Y) * (v_hull.T * v_hull)[0]
         + sp.Rational(1, 2) * m_P * (v_P.T * v_P)[0]
         + sp.Rational(1, 2) * ((w_H.T * I_H * w_H)[0] + (w_Y.T * I_Y * w_Y)[0]
                                + (w_P.T * I_P * w_P)[0]))
    # Datum at the sphere centre, as in the paper; the yoke and hull centres
    # sit on it, so only the pendulum contributes.
    V = m_P * g * r_P_rel[1]
    return sp.expand(K), sp.simplify(V)


def velocity_map():
    """S(q) with q_dot = S u, from the rolling constraints."""
    v = rolling_velocity()
    rows = [[sp.diff(v[0], r) for r in U], [sp.diff(v[2], r) for r in U]]
    rows += [[1 if i == j else 0 for j in range(4)] for i in range(4)]
    return sp.Matrix(rows)


def _trig_simplify(expr):
    return sp.trigsimp(sp.expand(expr))


@functools.lru_cache(maxsize=None)
def reduced_dynamics():
    """M(q) (4x4) and f(q, u) (4) of M u_dot = f + (0, 0, T_s, T_p)."""
    K, V = energies()
    S = velocity_map()
    qd_sub = dict(zip(Q_DOT, list(S * sp.Matrix(U))))
    M_q = sp.hessian(K, Q_DOT)
    # c_i = sum_k d2K/dqdot_i dq_k qdot_k - dK/dq_i : every term of
    # d/dt(dK/dqdot_i) - dK/dq_i that does not contain q_ddot.
    p = [sp.diff(K, r) for r in Q_DOT]
    c = sp.Matrix([time_derivative(p_i) - sp.diff(K, q_i) for p_i, q_i in zip(p, Q)])
    dV = sp.Matrix([sp.diff(V, q_i) for q_i in Q])
    S_dot_u = S.applyfunc(time_derivative) * sp.Matrix(U)
    M = (S.T * M_q * S).applyfunc(_trig_simplify)
    rest = (M_q * S_dot_u + c + dV).subs(qd_sub)
    f = (-(S.T * rest)).applyfunc(_trig_simplify)
    return M, f


@functools.lru_cache(maxsize=None)
def reduced_energy():
    K, V = energies()
    S = velocity_map()
    qd_sub = dict(zip(Q_DOT, list(S * sp.Matrix(U))))
    return _trig_simplify(K.subs(qd_sub)), V


# ------------------------------------------------------------ code output ---
def generated_blocks():
    """Every generated function: name -> (inputs, list of (output name, exprs))."""
    M, f = reduced_dynamics()
    K, V = reduced_energy()
    v = rolling_velocity()
    E = K + V
    dM = [M.diff(a) for a in ANGLES]
    df_dq = sp.Matrix([[f[i].diff(a) for a in ANGLES] for i in range(4)])
    df_du = sp.Matrix([[f[i].diff(w) for w in U] for i in range(4)])
    rolling = [v[0], v[2]]
    d_rolling = [[r.diff(s) for s in ANGLES + U] for r in rolling]
    dE = [E.diff(s) for s in ANGLES + U]
    return {
        "sr_eq_dynamics": [("M", list(M)), ("f", list(f))],
        "sr_eq_dynamics_jacobian": [("dM_dq", [e for m in dM for e in m]),
                                    ("df_dq", list(df_dq)), ("df_du", list(df_du))],
        "sr_eq_rolling": [("v", rolling)],
        "sr_eq_rolling_jacobian": [("dv_dx", [e for row in d_rolling for e in row])],
        "sr_eq_energy": [("E", [K, V])],
        "sr_eq_energy_gradient": [("dE_dx", dE)],
    }


DOCS = {
    "sr_eq_dynamics":
        "Reduced dynamics M u_dot = f + (0, 0, T_s, T_p). M: 4x4 row-major, f: 4.",
    "sr_eq_dynamics_jacobian":
        "dM_dq[k*16 + i*4 + j] = dM_ij/dq_k, df_dq[i*4 + k] = df_i/dq_k, "
        "df_du[i*4 + k] = df_i/du_k, with q = (phi, theta, psi, beta).",
    "sr_eq_rolling": "Rolling without slip: v = (X_dot, Z_dot).",
    "sr_eq_rolling_jacobian": "dv_dx[i*8 + k] = dv_i/d(q, u)_k.",
    "sr_eq_energy": "E = (K, V), potential datum at the sphere centre.",
    "sr_eq_energy_gradient": "dE_dx[k] = d(K + V)/d(q, u)_k.",
}


def _cse(outputs):
    flat = [e for _, exprs in outputs for e in exprs]
    repl, reduced = sp.cse(flat, symbols=sp.numbered_symbols("t"), optimizations="basic")
    return repl, reduced


def _used(expr_list, symbols):
    free = set()
    for e in expr_list:
        free |= e.free_symbols
    return [s for s in symbols if s in free]


def _signature_c(name, outputs):
    outs = ", ".join(f"double {o}[{len(e)}]" for o, e in outputs)
    return (f"void {name}(const double p[6], const double q[4], const double u[4], {outs})")


def _header_text(body):
    digest = hashlib.sha256(Path(__file__).read_bytes()).hexdigest()[:16]
    return (f"Generated by fmu_src/codegen/derive_equations.py (source sha256 {digest}).\n"
            "Do not edit: change the derivation and rerun it.")


def emit_c():
    blocks = generated_blocks()
    header_note = _header_text(None)
    h = [f"/* {header_note} */", "#ifndef SR_EQUATIONS_H", "#define SR_EQUATIONS_H", "",
         "/* p = (m_H, m_Y, m_P, R_s, R_p, g), q = (phi, theta, psi, beta),",
         "   u = (phi_dot, theta_dot, psi_dot, beta_dot). */", ""]
    c = [f"/* {header_note} */", '#include <math.h>', '#include "sr_equations.h"', ""]
    printer = C99CodePrinter()
    for name, outputs in blocks.items():
        sig = _signature_c(name, outputs)
        h += [f"/* {DOCS[name]} */", sig + ";", ""]
        repl, reduced = _cse(outputs)
        all_exprs = [e for _, e in repl] + reduced
        c += [sig, "{"]
        for idx, s in enumerate(PARAMETERS):
            if s in _used(all_exprs, [s]):
                c.append(f"    const double {s} = p[{idx}];")
        for idx, s in enumerate(ANGLES):
            if _used(all_exprs, [s]):
                c.append(f"    const double {s} = q[{idx}];")
        for idx, s in enumerate(U):
            if _used(all_exprs, [s]):
                c.append(f"    const double {s} = u[{idx}];")
        unused = [n for n, syms in (("p", PARAMETERS), ("q", ANGLES), ("u", U))
                  if not _used(all_exprs, syms)]
        for n in unused:
            c.append(f"    (void){n};")
        for sym, e in repl:
            c.append(f"    const double {sym} = {printer.doprint(e)};")
        k = 0
        for oname, exprs in outputs:
            for i in range(len(exprs)):
                c.append(f"    {oname}[{i}] = {printer.doprint(reduced[k])};")
                k += 1
        c += ["}", ""]
    h += ["#endif", ""]
    return "\n".join(h), "\n".join(c)


def emit_python():
    blocks = generated_blocks()
    printer = NumPyPrinter({"fully_qualified_modules": False})
    lines = [f'"""{_header_text(None)}', "", "Same expressions as fmu_src/model/generated/sr_equations.c.",
             '"""', "from numpy import cos, sin", ""]
    for name, outputs in blocks.items():
        pyname = name.replace("sr_eq_", "")
        repl, reduced = _cse(outputs)
        lines += ["", f"def {pyname}(p, q, u):", f'    """{DOCS[name]}"""']
        lines.append(f"    {', '.join(str(s) for s in PARAMETERS)} = p")
        lines.append(f"    {', '.join(str(s) for s in ANGLES)} = q")
        lines.append(f"    {', '.join(str(s) for s in U)} = u")
        for sym, e in repl:
            lines.append(f"    {sym} = {printer.doprint(e)}")
        k = 0
        rets = []
        for oname, exprs in outputs:
            items = []
            for _ in exprs:
                items.append(printer.doprint(reduced[k]))
                k += 1
            lines.append(f"    {oname} = [{', '.join(items)}]")
            rets.append(oname)
        lines.append(f"    return {', '.join(rets)}")
        lines.append("")
    text = "\n".join(lines)
    return text.replace("numpy.", "")


def generate():
    """Return {path: text} of every generated file."""
    h, c = emit_c()
    return {C_HEADER: h, C_SOURCE: c, PY_MODULE: emit_python()}


def main():
    for path, text in generate().items():
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
        print(f"wrote {path.relative_to(REPO)}")


if __name__ == "__main__":
    main()
