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
T_p) because Q has no X or Z component.  The paper's inner loops (servo = true)
are derived here too, their gravity feed-forward from the same potential V.

Parameters and inputs are the variable table's (interface.py): the generated
code reads them by the table's names, so no second list of them exists.

Run as a module to (re)write the generated C and Python files:
    python -m spherical_robot.codegen.derive_equations
"""
from __future__ import annotations

import functools
import hashlib
from dataclasses import dataclass
from pathlib import Path

import sympy as sp
from sympy.printing.c import C99CodePrinter
from sympy.printing.numpy import NumPyPrinter

from . import interface

REPO = Path(__file__).resolve().parents[2]
C_HEADER = REPO / "fmu_src" / "model" / "generated" / "sr_equations.h"
C_SOURCE = REPO / "fmu_src" / "model" / "generated" / "sr_equations.c"
PY_MODULE = REPO / "validation" / "generated_equations.py"

# ---------------------------------------------------------------- symbols ---
def _table_symbol(v):
    """A variable of the table as a symbol, with the sign its bounds give it
    (SymPy simplifies sqrt(R_s**2) and the like only for a positive R_s)."""
    if v.type == "Boolean" or v.min is None or v.min < 0:
        return sp.Symbol(v.name, real=True)
    if v.min > 0 or v.open_bounds:
        return sp.Symbol(v.name, positive=True)
    return sp.Symbol(v.name, nonnegative=True)


# name -> symbol, in the table's order: the C reads p[SR_P_<name>] and
# in[SR_IN_<name>], the Python p["<name>"] and inputs["<name>"]
PARAMETER = {v.name: _table_symbol(v) for v in interface.slot_members("parameter")}
INPUT = {v.name: _table_symbol(v) for v in interface.slot_members("input")}
m_H, m_Y, m_P, R_s, R_p, g = (PARAMETER[n] for n in ("m_H", "m_Y", "m_P", "R_s", "R_p", "g"))
k_psi_dot, k_beta, d_beta = (PARAMETER[n] for n in ("k_psi_dot", "k_beta", "d_beta"))
T_s_in, T_p_in, psi_dot_ref, beta_ref = (INPUT[n] for n in ("T_s", "T_p", "psi_dot_ref", "beta_ref"))
X, Z, phi, theta, psi, beta = sp.symbols("X Z phi theta psi beta", real=True)
X_dot, Z_dot = sp.symbols("X_dot Z_dot", real=True)
phi_dot, theta_dot, psi_dot, beta_dot = sp.symbols("phi_dot theta_dot psi_dot beta_dot", real=True)
ANGLES = (phi, theta, psi, beta)
U = (phi_dot, theta_dot, psi_dot, beta_dot)
Q = (X, Z, phi, theta, psi, beta)
Q_DOT = (X_dot, Z_dot, phi_dot, theta_dot, psi_dot, beta_dot)


def check_state_layout():
    """The C model passes &x[SR_X_phi] and &x[SR_X_phi_dot] as q and u: the
    table's states must hold ANGLES and U each in one run, in this order."""
    names = [v.name for v in interface.slot_members("state")]
    for block in (ANGLES, U):
        i = names.index(str(block[0]))
        if names[i:i + len(block)] != [str(s) for s in block]:
            raise ValueError(f"the table's states {names} do not hold {block} in one run")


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
    return sp.expand(K), sp.simplify(pendulum_potential(G_R_P))


def pendulum_potential(rotation):
    """V for a pendulum whose orientation is `rotation` (G_R_P). Datum at the
    sphere centre, as in the paper; the yoke and hull centres sit on it, so only
    the pendulum contributes."""
    return m_P * g * (rotation * sp.Matrix([0, -R_p, 0]))[1]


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


# ------------------------------------------------------------ inner loops ---
def gravity_feedforward(V=None, hinge=beta):
    """tau_g = dV/d(hinge): the motor torque that holds the pendulum against
    gravity, whose generalised force on the hinge is -dV/d(hinge). Derived from
    the potential, so a model with another pendulum kinematics (a yoke that
    pitches) gets its own feed-forward from the same line. V defaults to this
    model's potential."""
    if V is None:
        V = energies()[1]
    return sp.simplify(sp.diff(V, hinge))


@functools.lru_cache(maxsize=None)
def servo_torques():
    """(T_s, T_p) with servo = true, the paper's inner loops on top of the inputs:

        T_s = T_s_in + k_psi_dot (psi_dot_ref - psi_dot)
        T_p = T_p_in + (tau_g + k_beta (beta_ref - beta) - d_beta beta_dot)

    Built unevaluated and printed in this order (Block.as_written), so that C
    and Python add the terms in the order the law is written and as the FMU
    always has: the servo's part first, then onto the input. .doit() gives the
    ordinary SymPy expressions (for differentiating)."""
    T_s = sp.Add(T_s_in, k_psi_dot * (psi_dot_ref - psi_dot), evaluate=False)
    loop = sp.Add(gravity_feedforward(), k_beta * (beta_ref - beta), -d_beta * beta_dot,
                  evaluate=False)
    T_p = sp.Add(T_p_in, sp.UnevaluatedExpr(loop), evaluate=False)
    return T_s, T_p


# ------------------------------------------------------------ code output ---
@dataclass(frozen=True)
class Block:
    """One generated function."""
    doc: str
    outputs: list             # (name, exprs): a list is an array; one expression, a scalar (Python only)
    args: tuple = ("p", "q", "u")
    c: bool = True            # emitted in C as well as in Python
    as_written: bool = False  # terms printed in the order they were built, without CSE


def generated_blocks():
    """Every generated function: name -> Block."""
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
    T = servo_torques()
    T_eval = [t.doit() for t in T]
    dT_dx = [t.diff(s) for t in T_eval for s in ANGLES + U]
    dT_din = [t.diff(s) for t in T_eval for s in INPUT.values()]
    return {
        "sr_eq_dynamics": Block(
            "Reduced dynamics M u_dot = f + (0, 0, T_s, T_p). M: 4x4 row-major, f: 4.",
            [("M", list(M)), ("f", list(f))]),
        "sr_eq_dynamics_jacobian": Block(
            "dM_dq[k*16 + i*4 + j] = dM_ij/dq_k, df_dq[i*4 + k] = df_i/dq_k, "
            "df_du[i*4 + k] = df_i/du_k, with q = (phi, theta, psi, beta).",
            [("dM_dq", [e for m in dM for e in m]), ("df_dq", list(df_dq)),
             ("df_du", list(df_du))]),
        "sr_eq_rolling": Block("Rolling without slip: v = (X_dot, Z_dot).", [("v", rolling)]),
        "sr_eq_rolling_jacobian": Block("dv_dx[i*8 + k] = dv_i/d(q, u)_k.",
                                        [("dv_dx", [e for row in d_rolling for e in row])]),
        "sr_eq_energy": Block("E = (K, V), potential datum at the sphere centre.", [("E", [K, V])]),
        "sr_eq_energy_gradient": Block("dE_dx[k] = d(K + V)/d(q, u)_k.", [("dE_dx", dE)]),
        "sr_eq_servo": Block(
            "Motor torques T = (T_s, T_p) with servo = true: the inputs plus the paper's inner "
            "loops (speed loop on T_s; PD and gravity feed-forward on T_p). With servo = false "
            "the torques are the inputs alone.",
            [("T", list(T))], args=("p", "in", "q", "u"), as_written=True),
        "sr_eq_servo_jacobian": Block(
            "dT_dx[j*8 + k] = dT_j/d(q, u)_k, dT_din[j*4 + k] = dT_j/din_k (inputs in the "
            "table's order) of the servo torques.",
            [("dT_dx", dT_dx), ("dT_din", dT_din)], args=("p", "in", "q", "u")),
        "sr_eq_gravity_feedforward": Block(
            "tau_g = dV/dbeta, the gravity feed-forward in the servo's T_p, alone.",
            [("tau_g", gravity_feedforward())], args=("p", "q"), c=False),
    }


def _flat(outputs):
    return [e for _, exprs in outputs for e in (exprs if isinstance(exprs, list) else [exprs])]


def _cse(block):
    flat = _flat(block.outputs)
    if block.as_written:
        return [], flat
    return sp.cse(flat, symbols=sp.numbered_symbols("t"), optimizations="basic")


def _used(expr_list, symbols):
    free = set()
    for e in expr_list:
        free |= e.free_symbols
    return [s for s in symbols if s in free]


def _arg_symbols(arg):
    """(symbol, C element, Python element) of each value an argument carries."""
    if arg == "p":
        return [(s, f"p[SR_P_{interface._c_ident(n)}]", f'p["{n}"]') for n, s in PARAMETER.items()]
    if arg == "in":
        return [(s, f"in[SR_IN_{interface._c_ident(n)}]", f'inputs["{n}"]') for n, s in INPUT.items()]
    syms = ANGLES if arg == "q" else U
    return [(s, f"{arg}[{i}]", None) for i, s in enumerate(syms)]


C_ARG = {"p": "const double p[SR_P_COUNT]", "in": "const double in[SR_IN_COUNT]",
         "q": "const double q[4]", "u": "const double u[4]"}
PY_ARG = {"p": "p", "in": "inputs", "q": "q", "u": "u"}


def _signature_c(name, block):
    args = [C_ARG[a] for a in block.args]
    args += [f"double {o}[{len(e)}]" for o, e in block.outputs]
    return f"void {name}({', '.join(args)})"


def _header_text(body):
    digest = hashlib.sha256(Path(__file__).read_bytes()).hexdigest()[:16]
    return (f"Generated by fmu_src/codegen/derive_equations.py (source sha256 {digest}).\n"
            "Do not edit: change the derivation and rerun it.")


class _SumsAsWritten:
    """Printer mixin: a sum prints its terms in the order they were built, since
    the grouping of the additions is what changes the rounding. Products print
    their factors in SymPy's order, as in every other block, so that the torque
    and its Jacobian multiply m_P g R_p alike."""

    def _print_Add(self, expr, order=None):
        return super()._print_Add(expr, order="none")


class _CAsWritten(_SumsAsWritten, C99CodePrinter):
    pass


class _PythonAsWritten(_SumsAsWritten, NumPyPrinter):
    pass


def _printers(block):
    if block.as_written:
        return _CAsWritten(), _PythonAsWritten({"fully_qualified_modules": False})
    return C99CodePrinter(), NumPyPrinter({"fully_qualified_modules": False})


def emit_c():
    blocks = {n: b for n, b in generated_blocks().items() if b.c}
    header_note = _header_text(None)
    h = [f"/* {header_note} */", "#ifndef SR_EQUATIONS_H", "#define SR_EQUATIONS_H", "",
         '#include "sr_variables.h"', "",
         "/* p: the parameters, indexed by the variable table's SR_P_*; in: the inputs, SR_IN_*;",
         "   q = (phi, theta, psi, beta), u = (phi_dot, theta_dot, psi_dot, beta_dot). */", ""]
    c = [f"/* {header_note} */", '#include <math.h>', '#include "sr_equations.h"', ""]
    for name, block in blocks.items():
        printer = _printers(block)[0]
        sig = _signature_c(name, block)
        h += [f"/* {block.doc} */", sig + ";", ""]
        repl, reduced = _cse(block)
        all_exprs = [e for _, e in repl] + reduced
        c += [sig, "{"]
        unused = []
        for arg in block.args:
            values = [(s, el) for s, el, _ in _arg_symbols(arg) if _used(all_exprs, [s])]
            c += [f"    const double {s} = {el};" for s, el in values]
            if not values:
                unused.append(arg)
        c += [f"    (void){arg};" for arg in unused]
        for sym, e in repl:
            c.append(f"    const double {sym} = {printer.doprint(e)};")
        k = 0
        for oname, exprs in block.outputs:
            for i in range(len(exprs)):
                c.append(f"    {oname}[{i}] = {printer.doprint(reduced[k])};")
                k += 1
        c += ["}", ""]
    h += ["#endif", ""]
    return "\n".join(h), "\n".join(c)


def emit_python():
    blocks = generated_blocks()
    lines = [f'"""{_header_text(None)}', "",
             "Same expressions as fmu_src/model/generated/sr_equations.c (gravity_feedforward: Python",
             "only). p: a mapping from the variable table's parameter names to values (a scenario's",
             "parameters, a dataclass's vars()); inputs: one from its input names; q = (phi, theta,",
             "psi, beta), u = (phi_dot, theta_dot, psi_dot, beta_dot). Arrays are flat lists laid out",
             "as in C; a function with one scalar result returns it alone.",
             '"""', "from numpy import cos, sin", ""]
    for name, block in blocks.items():
        printer = _printers(block)[1]
        pyname = name.replace("sr_eq_", "")
        repl, reduced = _cse(block)
        all_exprs = [e for _, e in repl] + reduced
        lines += ["", f"def {pyname}({', '.join(PY_ARG[a] for a in block.args)}):",
                  f'    """{block.doc}"""']
        for arg in block.args:
            values = _arg_symbols(arg)
            if arg in ("q", "u"):
                lines.append(f"    {', '.join(str(s) for s, _, _ in values)} = {arg}")
                continue
            used = [(s, el) for s, _, el in values if _used(all_exprs, [s])]
            if used:
                lines.append(f"    {', '.join(str(s) for s, _ in used)} = "
                             f"{', '.join(el for _, el in used)}")
        for sym, e in repl:
            lines.append(f"    {sym} = {printer.doprint(e)}")
        k = 0
        rets = []
        for oname, exprs in block.outputs:
            if isinstance(exprs, list):
                items = [printer.doprint(e) for e in reduced[k:k + len(exprs)]]
                lines.append(f"    {oname} = [{', '.join(items)}]")
                k += len(exprs)
            else:
                lines.append(f"    {oname} = {printer.doprint(reduced[k])}")
                k += 1
            rets.append(oname)
        lines.append(f"    return {', '.join(rets)}")
        lines.append("")
    text = "\n".join(lines)
    return text.replace("numpy.", "")


def generate():
    """Return {path: text} of every generated file."""
    check_state_layout()
    h, c = emit_c()
    return {C_HEADER: h, C_SOURCE: c, PY_MODULE: emit_python()}


def main():
    for path, text in generate().items():
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
        print(f"wrote {path.relative_to(REPO)}")


if __name__ == "__main__":
    main()
