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
      =>  M(q) u_dot = f(q, u) + B (T_s, T_p)

with M = S^T M_q S and f = -S^T (M_q S_dot u + c + dV/dq) + S^T Q_yoke, where B
puts T_s on psi and T_p on beta (S^T Q = Q on the angles because Q has no X or Z
component). The paper's inner loops (servo = true) are derived here too, their
gravity feed-forward from the same potential V.

The same derivation serves both models (Robot below): the paper's, whose yoke
stays level, G_R_Y = R_Y(phi) R_X(theta), and the free-yoke model, whose yoke
may pitch about the drive axis, G_R_Y = R_Y(phi) R_X(theta) R_Z(alpha), with
q = (X, Z, phi, theta, alpha, psi, beta) and a spring and damper on alpha
(Q_yoke = -k_alpha alpha - d_alpha alpha_dot). In both the hull is
G_R_Y R_Z(psi) and the pendulum G_R_Y R_X(beta), and rolling without slip is
X_dot = -R_s w_z, Z_dot = R_s w_x with w the hull's angular velocity in the
world frame.

The floor's force on the robot, which the rolling needs (its normal force and
the friction; the FMU's outputs normal_force and friction_ratio), follows from
the linear momentum balance of hull, yoke and pendulum: F = dp/dt + m g e_Y,
with p linear in u, so F = G(q) u_dot + h(q, u) (Robot.contact_force).

Parameters and inputs are the variable table's (variables.py): the generated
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

from . import dependencies, interface, variables

REPO = Path(__file__).resolve().parents[2]


# ---------------------------------------------------------------- symbols ---
def _table_symbol(v):
    """A variable of the table as a symbol, with the sign its bounds give it
    (SymPy simplifies sqrt(R_s**2) and the like only for a positive R_s)."""
    if v.type == "Boolean" or v.min is None or v.min < 0:
        return sp.Symbol(v.name, real=True)
    if v.min > 0:
        return sp.Symbol(v.name, positive=True)
    return sp.Symbol(v.name, nonnegative=True)


def R_X(a):
    return sp.Matrix([[1, 0, 0], [0, sp.cos(a), -sp.sin(a)], [0, sp.sin(a), sp.cos(a)]])


def R_Y(a):
    return sp.Matrix([[sp.cos(a), 0, sp.sin(a)], [0, 1, 0], [-sp.sin(a), 0, sp.cos(a)]])


def R_Z(a):
    return sp.Matrix([[sp.cos(a), -sp.sin(a), 0], [sp.sin(a), sp.cos(a), 0], [0, 0, 1]])


ROTATION = {"x": R_X, "y": R_Y, "z": R_Z}
AXIS = {"x": 0, "y": 1, "z": 2}


def rotation(chain):
    """R = R_1(a_1) R_2(a_2) ... for chain = ((axis, a_1), (axis, a_2), ...)."""
    R = sp.eye(3)
    for axis, a in chain:
        R = R * ROTATION[axis](a)
    return R


def _is_cos_power(e):
    return e.is_Pow and isinstance(e.base, sp.cos) and e.exp.is_Integer and e.exp >= 2


def _trig_normal_form(expr):
    """expr expanded with every cos(a)^k rewritten cos(a)^(k mod 2) (1 - sin(a)^2)^(k div 2)
    and expanded again: its normal form modulo sin(a)^2 + cos(a)^2 = 1 (a polynomial in the
    sines, each cosine of degree at most 1), which cancels what the kinetic energy's
    squares of rotations leave behind. A second for the free-yoke model's f, where
    trigsimp searched for six minutes for a result that depends on the form of its input
    and on SymPy's version (after CSE, 11-14 % more operations for that model: docs/model.md)."""
    e = sp.expand(expr).replace(
        _is_cos_power, lambda p: p.base ** (p.exp % 2) * (1 - sp.sin(p.base.args[0]) ** 2) ** (p.exp // 2))
    return sp.expand(e)


class Robot:
    """One model's derivation: its symbols, kinematics, energies and reduced dynamics.

    model: the variable table (variables.Model); angles: the names of the angles q
    in the order of the table's states; yoke_pitch: whether the yoke carries the
    pitch alpha about its z axis (the drive axis)."""

    def __init__(self, model, angles, yoke_pitch):
        self.model = model
        self.yoke_pitch = yoke_pitch
        # name -> symbol, in the table's order: the C reads p[SR_P_<name>] and
        # in[SR_IN_<name>], the Python p["<name>"] and inputs["<name>"]
        self.PARAMETER = {v.name: _table_symbol(v) for v in model.slot_members("parameter")}
        self.INPUT = {v.name: _table_symbol(v) for v in model.slot_members("input")}
        P = self.PARAMETER
        self.m_H, self.m_Y, self.m_P, self.R_s, self.R_p, self.g = (
            P[n] for n in ("m_H", "m_Y", "m_P", "R_s", "R_p", "g"))
        self.k_psi_dot, self.k_beta, self.d_beta = (P[n] for n in ("k_psi_dot", "k_beta", "d_beta"))
        self.T_s_in, self.T_p_in, self.psi_dot_ref, self.beta_ref = (
            self.INPUT[n] for n in ("T_s", "T_p", "psi_dot_ref", "beta_ref"))
        self.X, self.Z = sp.symbols("X Z", real=True)
        self.X_dot, self.Z_dot = sp.symbols("X_dot Z_dot", real=True)
        self.ANGLES = tuple(sp.Symbol(n, real=True) for n in angles)
        self.U = tuple(sp.Symbol(f"{n}_dot", real=True) for n in angles)
        self.Q = (self.X, self.Z) + self.ANGLES
        self.Q_DOT = (self.X_dot, self.Z_dot) + self.U
        a = dict(zip(angles, self.ANGLES))
        self.phi, self.theta, self.psi, self.beta = a["phi"], a["theta"], a["psi"], a["beta"]
        u = dict(zip(angles, self.U))
        self.psi_dot, self.beta_dot = u["psi"], u["beta"]
        self.T_RAW = sp.symbols("T_s_raw T_p_raw", real=True)   # the torques asked of the motors
        self.alpha = a.get("alpha")
        self.alpha_dot = u.get("alpha")

        # ------------------------------------- the paper's definitions ---
        # each body's orientation as its chain of rotations about body axes, from which both
        # its matrix and its angular velocity follow
        yoke = (("y", self.phi), ("x", self.theta)) + ((("z", self.alpha),) if yoke_pitch else ())
        self.CHAINS = {"yoke": yoke, "pendulum": yoke + (("x", self.beta),), "hull": yoke + (("z", self.psi),)}
        self.G_R_Y, self.G_R_P, self.G_R_H = map(self.rotation_of, self.CHAINS)
        m_H, m_Y, m_P, R_s, R_p = self.m_H, self.m_Y, self.m_P, self.R_s, self.R_p
        self.I_H = sp.Rational(2, 3) * m_H * R_s**2 * sp.eye(3)
        self.I_Y = sp.Rational(1, 4) * sp.diag(m_Y * R_s**2, 2 * m_Y * R_s**2, m_Y * R_s**2)
        self.I_P = sp.Rational(1, 3) * sp.diag(m_P * R_p**2, 0, m_P * R_p**2)
        self.r_hull = sp.Matrix([self.X, R_s, self.Z])           # hull and yoke centre
        self.r_P_rel = self.G_R_P * sp.Matrix([0, -R_p, 0])      # pendulum COM from centre
        self.r_contact_to_centre = sp.Matrix([0, R_s, 0])

    def time_derivative(self, expr):
        """d/dt of an expression in q, along q_dot (chain rule)."""
        return sum((sp.diff(expr, c) * r for c, r in zip(self.Q, self.Q_DOT)), sp.S.Zero)

    def rotation_of(self, body: str):
        """G_R_<body> of body yoke, pendulum or hull."""
        return rotation(self.CHAINS[body])

    def body_angular_velocity(self, body: str):
        """omega of body yoke, pendulum or hull in its own frame, skew(omega) = R^T R_dot with
        R = rotation_of(body) = R_1(a_1) ... R_k(a_k):
        omega = sum_i (R_{i+1} ... R_k)^T e_i a_i_dot. Successive rotations about one axis
        are one rotation by the sum of their angles (the pendulum's R_X(theta) R_X(beta)
        gives the paper's cos(theta + beta)). This is what simplify makes of R^T R_dot,
        term for term, without its minutes of search on the free-yoke model's chains
        (tests/test_codegen.py checks it against R^T R_dot numerically)."""
        merged = []
        for axis, a in self.CHAINS[body]:
            if merged and merged[-1][0] == axis:
                merged[-1] = (axis, merged[-1][1] + a)
            else:
                merged.append((axis, a))
        w = sp.zeros(3, 1)
        for axis, a in merged:
            w = ROTATION[axis](a).T * w
            w[AXIS[axis]] += self.time_derivative(a)
        return w.applyfunc(sp.expand)

    @functools.cached_property
    def angular_velocities(self):
        """Body-frame angular velocities of yoke, pendulum and hull (paper eqs. 1-3)."""
        return tuple(map(self.body_angular_velocity, self.CHAINS))

    @functools.cached_property
    def rolling_velocity(self):
        """Hull centre velocity forced by rolling without slip: v = omega_H x r, that is
        X_dot = -R_s w_z, Z_dot = R_s w_x with w in the world frame."""
        w_G = self.G_R_H * self.angular_velocities[2]
        return sp.simplify(w_G.cross(self.r_contact_to_centre))

    def constraint_vectors(self):
        """a1, a2 with a_i . q_dot = 0 (the paper's eqs. for a1 and a2)."""
        v = self.rolling_velocity
        a1 = [sp.expand(sp.diff(self.X_dot - v[0], r)) for r in self.Q_DOT]
        a2 = [sp.expand(sp.diff(self.Z_dot - v[2], r)) for r in self.Q_DOT]
        return sp.Matrix(a1), sp.Matrix(a2)

    def pendulum_potential(self, rotation=None):
        """V for a pendulum whose orientation is `rotation` (default G_R_P). Datum at
        the sphere centre, as in the paper; the yoke and hull centres sit on it, so
        only the pendulum contributes."""
        rotation = self.G_R_P if rotation is None else rotation
        return self.m_P * self.g * (rotation * sp.Matrix([0, -self.R_p, 0]))[1]

    @functools.cached_property
    def energies(self):
        """Kinetic and potential energy as functions of (q, q_dot)."""
        return self.kinetic_energy(sp.Matrix([self.X_dot, 0, self.Z_dot])), sp.simplify(self.pendulum_potential())

    def kinetic_energy(self, v_hull):
        """K with the hull centre moving at v_hull (world frame), expanded."""
        w_Y, w_P, w_H = self.angular_velocities
        v_P = v_hull + self.r_P_rel.applyfunc(self.time_derivative)
        K = (sp.Rational(1, 2) * (self.m_H + self.m_Y) * (v_hull.T * v_hull)[0]
             + sp.Rational(1, 2) * self.m_P * (v_P.T * v_P)[0]
             + sp.Rational(1, 2) * ((w_H.T * self.I_H * w_H)[0] + (w_Y.T * self.I_Y * w_Y)[0]
                                    + (w_P.T * self.I_P * w_P)[0]))
        return sp.expand(K)

    @functools.cached_property
    def velocity_map(self):
        """S(q) with q_dot = S u, from the rolling constraints."""
        v = self.rolling_velocity
        n = len(self.U)
        rows = [[sp.diff(v[0], r) for r in self.U], [sp.diff(v[2], r) for r in self.U]]
        rows += [[1 if i == j else 0 for j in range(n)] for i in range(n)]
        return sp.Matrix(rows)

    def yoke_force(self):
        """Generalised forces on the angles besides the motors': the yoke-pitch spring
        and damper about the drive axis (none for the paper's level yoke)."""
        Q = [sp.S.Zero] * len(self.ANGLES)
        if self.yoke_pitch:
            k, d = self.PARAMETER["k_alpha"], self.PARAMETER["d_alpha"]
            Q[self.ANGLES.index(self.alpha)] = -k * self.alpha - d * self.alpha_dot
        return sp.Matrix(Q)

    @functools.cached_property
    def reduced_dynamics(self):
        """M(q) (n x n) and f(q, u) (n) of M u_dot = f + B (T_s, T_p)."""
        K, V = self.energies
        S = self.velocity_map
        qd_sub = dict(zip(self.Q_DOT, list(S * sp.Matrix(self.U))))
        M_q = sp.hessian(K, self.Q_DOT)
        # c_i = sum_k d2K/dqdot_i dq_k qdot_k - dK/dq_i : every term of
        # d/dt(dK/dqdot_i) - dK/dq_i that does not contain q_ddot.
        p = [sp.diff(K, r) for r in self.Q_DOT]
        c = sp.Matrix([self.time_derivative(p_i) - sp.diff(K, q_i) for p_i, q_i in zip(p, self.Q)])
        dV = sp.Matrix([sp.diff(V, q_i) for q_i in self.Q])
        S_dot_u = S.applyfunc(self.time_derivative) * sp.Matrix(self.U)
        M = (S.T * M_q * S).applyfunc(_trig_normal_form)
        rest = (M_q * S_dot_u + c + dV).subs(qd_sub)
        f = (-(S.T * rest)).applyfunc(_trig_normal_form) + self.yoke_force()
        return M, f

    @functools.cached_property
    def free_centre_dynamics(self):
        """M_c (m x m) and f_c (m), m = n + 3, of the robot with its hull centre free:
        M_c v_dot = f_c + B (T_s, T_p) + J^T F, v = (X_dot, Y_dot, Z_dot, u), F the floor's force
        at the contact point (floor.py's modes say what it is; 0 in flight). The Lagrangian is
        the same as the rolling model's, with the centre's height Y and its velocity free and
        gravity acting on every body (V_c = V + (m_H + m_Y + m_P) g (Y - R_s): the same datum,
        the sphere centre on the floor). M_c depends on the angles alone and f_c on (q, u): the
        centre's velocity cancels from the Coriolis terms (a Galilean translation) and its
        position from everything (a flat floor). With the contact held (the rolling and
        normal constraints) this is the rolling model, M = S^T M_c S restricted to Y_dot = 0
        (tests/test_floor.py checks it at random states)."""
        Y_dot = sp.Symbol("Y_dot", real=True)
        centre = (self.X_dot, Y_dot, self.Z_dot)
        velocities = centre + self.U
        K = self.kinetic_energy(sp.Matrix(centre))
        M = sp.hessian(K, velocities).applyfunc(_trig_normal_form)
        # as in reduced_dynamics: the terms of d/dt(dK/dv_i) - dK/dq_i without accelerations;
        # K holds no centre position, so only the angles are differentiated
        coordinates = (None, None, None) + self.ANGLES
        p = [sp.diff(K, r) for r in velocities]
        c = [self.time_derivative(p_i) - (sp.diff(K, q_i) if q_i is not None else 0)
             for p_i, q_i in zip(p, coordinates)]
        V = self.energies[1]
        weight = (self.m_H + self.m_Y + self.m_P) * self.g
        dV = [0, weight, 0] + [sp.diff(V, a) for a in self.ANGLES]
        f = sp.Matrix([-(c_i + dV_i) for c_i, dV_i in zip(c, dV)]).applyfunc(_trig_normal_form)
        f += sp.Matrix([0, 0, 0] + list(self.yoke_force()))
        if any(s in e.free_symbols for e in list(M) + list(f) for s in centre):
            raise ValueError("the free-centre dynamics depend on the centre's velocity")
        return M, f

    @functools.cached_property
    def contact_force(self):
        """(G, h), 3 x n and 3, with the floor's force on the robot F = (F_x, N, F_z) =
        G(q) u_dot + h(q, u) in the world frame (Y up; N, the normal force, positive pushing
        up). The floor is the only body that touches the robot, so its force and gravity
        change the robot's linear momentum p = (m_H + m_Y) v_centre + m_P v_P (the hull's and
        the yoke's centres of mass are the hull centre, at height R_s; the pendulum's is
        r_P_rel from it): F = dp/dt + (m_H + m_Y + m_P) g e_Y. p = G u is linear in the rates,
        with G a function of the angles alone, so dp/dt = G u_dot + (dG/dt) u."""
        v = self.rolling_velocity
        v_centre = sp.Matrix([v[0], 0, v[2]])
        v_P = v_centre + self.r_P_rel.applyfunc(self.time_derivative)
        momentum = (self.m_H + self.m_Y) * v_centre + self.m_P * v_P
        rates = sp.Matrix(self.U)
        G = momentum.jacobian(rates).applyfunc(sp.expand)
        weight = (self.m_H + self.m_Y + self.m_P) * self.g
        h = (G.applyfunc(self.time_derivative) * rates).applyfunc(sp.expand) + sp.Matrix([0, weight, 0])
        return G, h

    @functools.cached_property
    def reduced_energy(self):
        K, V = self.energies
        S = self.velocity_map
        qd_sub = dict(zip(self.Q_DOT, list(S * sp.Matrix(self.U))))
        return _trig_normal_form(K.subs(qd_sub)), V

    # -------------------------------------------------------- inner loops ---
    def gravity_feedforward(self, V=None):
        """tau_g = dV/dbeta: the motor torque that holds the pendulum against gravity,
        whose generalised force on the hinge is -dV/dbeta. Derived from the potential,
        so each model gets its own feed-forward from the same line (with the yoke
        pitched by alpha: m_P g R_p (sin theta cos beta + cos alpha cos theta sin beta)).
        V defaults to this model's potential."""
        if V is None:
            V = self.energies[1]
        return sp.simplify(sp.diff(V, self.beta))

    @functools.cached_property
    def servo_torques(self):
        """(T_s, T_p) with servo = true, the paper's inner loops on top of the inputs:

            T_s = T_s_in + k_psi_dot (psi_dot_ref - psi_dot)
            T_p = T_p_in + (tau_g + k_beta (beta_ref - beta) - d_beta beta_dot)

        Built unevaluated and printed in this order (Block.as_written), so that C
        and Python add the terms in the order the law is written and as the FMU
        always has: the servo's part first, then onto the input. .doit() gives the
        ordinary SymPy expressions (for differentiating)."""
        T_s = sp.Add(self.T_s_in, self.k_psi_dot * (self.psi_dot_ref - self.psi_dot),
                     evaluate=False)
        loop = sp.Add(self.gravity_feedforward(), self.k_beta * (self.beta_ref - self.beta),
                      -self.d_beta * self.beta_dot, evaluate=False)
        T_p = sp.Add(self.T_p_in, sp.UnevaluatedExpr(loop), evaluate=False)
        return T_s, T_p

    # ------------------------------------------------------ the motors' limits ---
    @functools.cached_property
    def slewed_servo_torques(self):
        """(T_s, T_p) of the servo with the pendulum loop's slew limit (beta_dot_ref_max > 0):

            T_p = T_p_in + tau_g + clamp(k_beta (beta_ref - beta), +-d_beta beta_dot_ref_max)
                  - d_beta beta_dot

        Clamped, the loop is a speed loop d_beta (+-beta_dot_ref_max - beta_dot): it drives the
        pendulum toward its reference at beta_dot_ref_max, where the PD alone would ask for
        k_beta/d_beta times the error (10 rad/s per radian with the default gains). A limit on
        the loop, not a filter on the reference: no state is added. T_s is the servo's."""
        v_max = self.PARAMETER["beta_dot_ref_max"]
        stiffness = self.k_beta * (self.beta_ref - self.beta)
        bound = self.d_beta * v_max
        clamped = sp.Piecewise((stiffness, v_max <= 0), (bound, stiffness > bound),
                               (-bound, stiffness < -bound), (stiffness, True))
        T_p = self.T_p_in + self.gravity_feedforward() + clamped - self.d_beta * self.beta_dot
        return self.servo_torques[0].doit(), T_p

    @functools.cached_property
    def motor_bounds(self):
        """((T_max, upper, lower) of the hull motor, of the pendulum motor): the torques each can
        give lie in [lower, upper]; T_max <= 0 is no limit.

        The hull motor has a torque-speed line: in the direction of its speed psi_dot it gives
        at most T_s_max (1 - |psi_dot| / psi_dot_max), nothing beyond the no-load speed, and
        braking (against its speed) the full T_s_max; the pendulum motor +-T_p_max."""
        P = self.PARAMETER
        T_s_max, T_p_max, w_0 = P["T_s_max"], P["T_p_max"], P["psi_dot_max"]

        def driving_fraction(speed):
            """The fraction of T_s_max the hull motor gives in the direction of `speed`."""
            return sp.Piecewise((1, w_0 <= 0), (1, speed <= 0), (0, speed >= w_0), (1 - speed / w_0, True))

        w = self.psi_dot
        return ((T_s_max, T_s_max * driving_fraction(w), -T_s_max * driving_fraction(-w)),
                (T_p_max, T_p_max, -T_p_max))

    @functools.cached_property
    def motor_limits(self):
        """(T, saturated): the torques the motors give, T_raw = (T_s_raw, T_p_raw) asked for
        (input plus servo), within their limits (motor_bounds), and 1 where a motor gives less
        than asked. A limit of 0 is none (T = T_raw exactly)."""
        def clamp(T_raw, T_max, upper, lower):
            limited = sp.Piecewise((T_raw, T_max <= 0), (upper, T_raw > upper), (lower, T_raw < lower),
                                   (T_raw, True))
            saturated = sp.Piecewise((0, T_max <= 0), (1, T_raw > upper), (1, T_raw < lower), (0, True))
            return limited, saturated

        (T_s, sat_s), (T_p, sat_p) = (clamp(T_raw, *bounds) for T_raw, bounds in zip(self.T_RAW, self.motor_bounds))
        return [T_s, T_p], [sat_s, sat_p]

    @functools.cached_property
    def motor_indicators(self):
        """The motors' event indicators, (upper - T_raw, T_raw - lower) of each motor: a motor
        saturates where one falls through 0 and is freed where it rises through it (its
        saturated flag switches there, sr_eq_motor_limits' saturated); 1 where it has no limit."""
        z = []
        for T_raw, (T_max, upper, lower) in zip(self.T_RAW, self.motor_bounds):
            z += [sp.Piecewise((1, T_max <= 0), (upper - T_raw, True)),
                  sp.Piecewise((1, T_max <= 0), (T_raw - lower, True))]
        return z

    def coordinate_margin(self):
        """With the yoke pitch, the coordinates are singular at theta = +-90 deg: R_X(theta)
        turns the yoke's z axis onto the vertical, so phi and alpha turn about one axis.
        cos(theta) measures the distance from there (None: no singularity)."""
        return sp.cos(self.theta) if self.yoke_pitch else None

    def check_state_layout(self):
        """The C model passes &x[SR_X_phi] and &x[SR_X_phi_dot] as q and u: the
        table's states must hold ANGLES and U each in one run, in this order."""
        names = [v.name for v in self.model.slot_members("state")]
        for block in (self.ANGLES, self.U):
            i = names.index(str(block[0]))
            if names[i:i + len(block)] != [str(s) for s in block]:
                raise ValueError(f"the table's states {names} do not hold {block} in one run")

    # -------------------------------------------------------- code output ---
    @functools.cached_property
    def blocks(self):
        """name -> (Block, its common subexpressions as _cse gives them): what emit_c and
        emit_python print, derived once for both."""
        return {name: (block, _cse(block)) for name, block in self.generated_blocks().items()}

    def generated_blocks(self):
        """Every generated function: name -> Block."""
        M, f = self.reduced_dynamics
        K, V = self.reduced_energy
        v = self.rolling_velocity
        E = K + V
        A, U, n = self.ANGLES, self.U, len(self.ANGLES)
        dM = [M.diff(a) for a in A]
        df_dq = sp.Matrix([[f[i].diff(a) for a in A] for i in range(n)])
        df_du = sp.Matrix([[f[i].diff(w) for w in U] for i in range(n)])
        rolling = [v[0], v[2]]
        d_rolling = [[r.diff(s) for s in A + U] for r in rolling]
        # the rolling velocity's rate is A(q) u_dot + c(q, u), A = dv/du, c = (dv/dq) u: its
        # derivatives are what the free centre's Jacobian needs of rolling's second derivatives
        c_rolling = [sum((r.diff(a) * w for a, w in zip(A, U)), sp.Integer(0)) for r in rolling]
        dA_rolling = [r.diff(w).diff(a) for r in rolling for w in U for a in A]
        dc_rolling = [c.diff(s) for c in c_rolling for s in A + U]
        dE = [E.diff(s) for s in A + U]
        dV = [V.diff(a) for a in A]
        G, h = self.contact_force
        dG = [G.diff(a) for a in A]
        d_h = [[h_i.diff(s) for s in A + U] for h_i in h]
        T = self.servo_torques
        T_eval = [t.doit() for t in T]
        dT_dx = [t.diff(s) for t in T_eval for s in A + U]
        dT_din = [t.diff(s) for t in T_eval for s in self.INPUT.values()]
        T_slewed = self.slewed_servo_torques
        dT_slewed_dx = [t.diff(s) for t in T_slewed for s in A + U]
        dT_slewed_din = [t.diff(s) for t in T_slewed for s in self.INPUT.values()]
        T_limited, saturated = self.motor_limits
        dT_limited_dT_raw = [t.diff(s) for t in T_limited for s in self.T_RAW]
        dT_limited_du = [t.diff(s) for t in T_limited for s in U]
        z_motor = self.motor_indicators
        dz_motor_dT_raw = [z.diff(s) for z in z_motor for s in self.T_RAW]
        dz_motor_du = [z.diff(s) for z in z_motor for s in U]
        q_names = ", ".join(str(a) for a in A)
        M_c, f_c = self.free_centre_dynamics
        m = n + 3
        dM_c = [M_c.diff(a) for a in A]
        df_c_dq = sp.Matrix([[f_c[i].diff(a) for a in A] for i in range(m)])
        df_c_du = sp.Matrix([[f_c[i].diff(w) for w in U] for i in range(m)])
        blocks = {
            "sr_eq_dynamics": Block(
                f"Reduced dynamics M u_dot = f + B (T_s, T_p). M: {n}x{n} row-major, f: {n}.",
                [("M", list(M)), ("f", list(f))]),
            "sr_eq_dynamics_jacobian": Block(
                f"dM_dq[k*{n * n} + i*{n} + j] = dM_ij/dq_k, df_dq[i*{n} + k] = df_i/dq_k, "
                f"df_du[i*{n} + k] = df_i/du_k, with q = ({q_names}).",
                [("dM_dq", [e for m in dM for e in m]), ("df_dq", list(df_dq)),
                 ("df_du", list(df_du))]),
            "sr_eq_free_dynamics": Block(
                f"The hull centre free (the Coulomb floor's modes, floor.py): M_c v_dot = f_c + "
                f"B (T_s, T_p) + J^T F with v = (X_dot, Y_dot, Z_dot, {', '.join(str(w) for w in U)}). "
                f"M_c: {m}x{m} row-major, f_c: {m}.", [("M_c", list(M_c)), ("f_c", list(f_c))]),
            "sr_eq_free_dynamics_jacobian": Block(
                f"dM_c_dq[k*{m * m} + i*{m} + j] = dM_c_ij/dq_k, df_c_dq[i*{n} + k] = df_c_i/dq_k, "
                f"df_c_du[i*{n} + k] = df_c_i/du_k, with q = ({q_names}).",
                [("dM_c_dq", [e for mat in dM_c for e in mat]), ("df_c_dq", list(df_c_dq)),
                 ("df_c_du", list(df_c_du))]),
            "sr_eq_rolling": Block("Rolling without slip: v = (X_dot, Z_dot).", [("v", rolling)]),
            "sr_eq_rolling_jacobian": Block(f"dv_dx[i*{2 * n} + k] = dv_i/d(q, u)_k.",
                                            [("dv_dx", [e for row in d_rolling for e in row])]),
            "sr_eq_rolling_rate_jacobian": Block(
                f"dA_dq[i*{n * n} + k*{n} + m] = d^2 v_i/du_k dq_m and dc_dx[i*{2 * n} + k] = "
                f"dc_i/d(q, u)_k with c = (dv/dq) u, of the rolling velocity's rate "
                f"v_dot = A(q) u_dot + c(q, u), A = dv/du (the Coulomb floor's Jacobian off rolling).",
                [("dA_dq", dA_rolling), ("dc_dx", dc_rolling)]),
            "sr_eq_energy": Block("E = (K, V), potential datum at the sphere centre.",
                                  [("E", [K, V])]),
            "sr_eq_energy_gradient": Block("dE_dx[k] = d(K + V)/d(q, u)_k.", [("dE_dx", dE)]),
            "sr_eq_potential_gradient": Block(
                "dV_dq[k] = dV/dq_k (the free centre's energy on the Coulomb floor: K of M_c and "
                "this V).", [("dV_dq", dV)]),
            "sr_eq_contact": Block(
                f"The floor's force on the robot F = G u_dot + h = (F_x, N, F_z), world frame, Y up "
                f"(N: the normal force): G: 3x{n} row-major, h: 3.", [("G", list(G)), ("h", list(h))]),
            "sr_eq_contact_jacobian": Block(
                f"dG_dq[k*{3 * n} + i*{n} + j] = dG_ij/dq_k, dh_dx[i*{2 * n} + k] = dh_i/d(q, u)_k "
                "(G depends on q alone).",
                [("dG_dq", [e for m in dG for e in m]), ("dh_dx", [e for row in d_h for e in row])]),
            "sr_eq_servo": Block(
                "Motor torques T = (T_s, T_p) with servo = true: the inputs plus the paper's inner "
                "loops (speed loop on T_s; PD and gravity feed-forward on T_p). With servo = false "
                "the torques are the inputs alone.",
                [("T", list(T))], args=("p", "in", "q", "u"), as_written=True),
            "sr_eq_servo_jacobian": Block(
                f"dT_dx[j*{2 * n} + k] = dT_j/d(q, u)_k, dT_din[j*4 + k] = dT_j/din_k (inputs in "
                "the table's order) of the servo torques.",
                [("dT_dx", dT_dx), ("dT_din", dT_din)], args=("p", "in", "q", "u")),
            "sr_eq_servo_slewed": Block(
                "Motor torques T = (T_s, T_p) of the servo with the pendulum loop's slew limit "
                "(beta_dot_ref_max > 0; 0 is sr_eq_servo's law): its stiffness term clamped to "
                "+-d_beta beta_dot_ref_max.", [("T", list(T_slewed))], args=("p", "in", "q", "u")),
            "sr_eq_servo_slewed_jacobian": Block(
                f"dT_dx[j*{2 * n} + k] = dT_j/d(q, u)_k, dT_din[j*4 + k] = dT_j/din_k of "
                "sr_eq_servo_slewed.", [("dT_dx", dT_slewed_dx), ("dT_din", dT_slewed_din)],
                args=("p", "in", "q", "u")),
            "sr_eq_motor_limits": Block(
                "The torques the motors give, T = (T_s, T_p), for T_raw asked of them (input plus "
                "servo): clamped to +-T_p_max, and T_s to T_s_max along the hull motor's torque-speed "
                "line (psi_dot_max); saturated[j] = 1 where motor j gives less than asked. A limit "
                "of 0 is none: T = T_raw.", [("T", T_limited), ("saturated", saturated)],
                args=("p", "T_raw", "u")),
            "sr_eq_motor_limits_jacobian": Block(
                f"dT_dT_raw[j*2 + k] = dT_j/dT_raw_k, dT_du[j*{n} + k] = dT_j/du_k of "
                "sr_eq_motor_limits (the speed line's slope; 0 off the limits).",
                [("dT_dT_raw", dT_limited_dT_raw), ("dT_du", dT_limited_du)], args=("p", "T_raw", "u")),
            "sr_eq_motor_indicators": Block(
                "The motors' event indicators z = (upper - T_raw, T_raw - lower) of the hull motor, "
                "then of the pendulum motor, for T_raw asked of them: 0 where a motor's saturated "
                "flag switches; 1 for a motor without a limit.", [("z", self.motor_indicators)],
                args=("p", "T_raw", "u")),
            "sr_eq_motor_indicators_jacobian": Block(
                f"dz_dT_raw[j*2 + k] = dz_j/dT_raw_k, dz_du[j*{n} + k] = dz_j/du_k of sr_eq_motor_indicators.",
                [("dz_dT_raw", dz_motor_dT_raw), ("dz_du", dz_motor_du)], args=("p", "T_raw", "u")),
            "sr_eq_gravity_feedforward": Block(
                "tau_g = dV/dbeta, the gravity feed-forward in the servo's T_p, alone.",
                [("tau_g", self.gravity_feedforward())], args=("p", "q"), c=False),
        }
        margin = self.coordinate_margin()
        if margin is not None:
            blocks["sr_eq_coordinate_margin"] = Block(
                "margin[0] = cos(theta): 0 where the coordinates are singular (theta = +-90 deg, "
                "where phi and alpha turn about one axis).", [("margin", [margin])], args=("q",))
        return blocks

    @property
    def c_header(self):
        return REPO / "fmu_src" / self.model.generated_dir / "sr_equations.h"

    @property
    def c_source(self):
        return REPO / "fmu_src" / self.model.generated_dir / "sr_equations.c"

    @property
    def py_module(self):
        return REPO / "validation" / "model" / "equations" / f"{self.model.key}.py"


PAPER = Robot(variables.PAPER, ("phi", "theta", "psi", "beta"), yoke_pitch=False)
FREE_YOKE = Robot(variables.FREE_YOKE, ("phi", "theta", "alpha", "psi", "beta"), yoke_pitch=True)
ROBOTS = {r.model.key: r for r in (PAPER, FREE_YOKE)}


@dataclass(frozen=True)
class Block:
    """One generated function."""
    doc: str
    outputs: list             # (name, exprs): a list is an array; one expression, a scalar (Python only)
    args: tuple = ("p", "q", "u")
    c: bool = True            # emitted in C as well as in Python
    as_written: bool = False  # terms printed in the order they were built, without CSE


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


def _arg_symbols(robot, arg):
    """(symbol, C element, Python element) of each value an argument carries."""
    if arg == "p":
        return [(s, f"p[SR_P_{interface._c_ident(n)}]", f'p["{n}"]') for n, s in robot.PARAMETER.items()]
    if arg == "in":
        return [(s, f"in[SR_IN_{interface._c_ident(n)}]", f'inputs["{n}"]')
                for n, s in robot.INPUT.items()]
    syms = {"q": robot.ANGLES, "u": robot.U, "T_raw": robot.T_RAW}[arg]
    return [(s, f"{arg}[{i}]", None) for i, s in enumerate(syms)]


C_ARG = {"p": "const double p[SR_P_COUNT]", "in": "const double in[SR_IN_COUNT]",
         "q": "const double q[SR_NQ]", "u": "const double u[SR_NQ]", "T_raw": "const double T_raw[2]"}
PY_ARG = {"p": "p", "in": "inputs", "q": "q", "u": "u", "T_raw": "T_raw"}


def _signature_c(name, block):
    args = [C_ARG[a] for a in block.args]
    args += [f"double {o}[{len(e)}]" for o, e in block.outputs]
    return f"void {name}({', '.join(args)})"


def _header_text():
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


class _PythonPrinter(NumPyPrinter):
    """NumPy's printer, but a Piecewise (the motors' limits) prints as Python's conditional
    expression and a comparison as Python's operator, as the generated functions take
    scalars: the C's ternaries, line for line."""

    def _print_Piecewise(self, expr):
        *branches, (last, cond) = expr.args
        if cond != sp.true:
            raise ValueError(f"a generated Piecewise needs a last branch for True: {expr}")
        text = self._print(last)
        for value, cond in reversed(branches):
            text = f"({self._print(value)} if {self._print(cond)} else {text})"
        return text

    def _print_Relational(self, expr):
        return f"({self._print(expr.lhs)} {expr.rel_op} {self._print(expr.rhs)})"

    def _print_Or(self, expr):
        return "(" + " or ".join(self._print(a) for a in expr.args) + ")"

    def _print_And(self, expr):
        return "(" + " and ".join(self._print(a) for a in expr.args) + ")"

    def _print_Not(self, expr):
        return f"(not {self._print(expr.args[0])})"


class _CAsWritten(_SumsAsWritten, C99CodePrinter):
    pass


class _PythonAsWritten(_SumsAsWritten, _PythonPrinter):
    pass


def _printers(block):
    if block.as_written:
        return _CAsWritten(), _PythonAsWritten({"fully_qualified_modules": False})
    return C99CodePrinter(), _PythonPrinter({"fully_qualified_modules": False})


def emit_c(robot):
    blocks = {n: b for n, b in robot.blocks.items() if b[0].c}
    header_note = _header_text()
    n = len(robot.ANGLES)
    q_names = ", ".join(str(a) for a in robot.ANGLES)
    u_names = ", ".join(str(w) for w in robot.U)
    h = [f"/* {header_note} */", "#ifndef SR_EQUATIONS_H", "#define SR_EQUATIONS_H", "",
         '#include "sr_variables.h"', "",
         "/* p: the parameters, indexed by the variable table's SR_P_*; in: the inputs, SR_IN_*;",
         f"   q = ({q_names}), u = ({u_names}). */", "",
         f"#define SR_NQ {n}"]
    h += [f"#define SR_Q_{a} {i}" for i, a in enumerate(robot.ANGLES)]
    h += ["/* 1: the coordinates have a singularity, sr_eq_coordinate_margin says how far it is */",
          f"#define SR_EQ_HAS_COORDINATE_SINGULARITY {int(robot.coordinate_margin() is not None)}", ""]
    c = [f"/* {header_note} */", '#include <math.h>', '#include "sr_equations.h"', ""]
    for name, (block, (repl, reduced)) in blocks.items():
        printer = _printers(block)[0]
        sig = _signature_c(name, block)
        h += [f"/* {block.doc} */", sig + ";", ""]
        all_exprs = [e for _, e in repl] + reduced
        c += [sig, "{"]
        unused = []
        for arg in block.args:
            values = [(s, el) for s, el, _ in _arg_symbols(robot, arg) if _used(all_exprs, [s])]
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


def emit_python(robot):
    q_names = ", ".join(str(a) for a in robot.ANGLES)
    u_names = ", ".join(str(w) for w in robot.U)
    c_path = f"fmu_src/{robot.model.generated_dir}/sr_equations.c"
    lines = [f'"""{_header_text()}', "",
             f"The {robot.model.identifier} model. Same expressions as {c_path}",
             "(gravity_feedforward: Python only). p: a mapping from the variable table's parameter",
             "names to values (a scenario's parameters, a dataclass's vars()); inputs: one from its",
             f"input names; q = ({q_names}), u = ({u_names}).",
             "Arrays are flat lists laid out as in C; a function with one scalar result returns it alone.",
             '"""', "from numpy import cos, sin", "",
             f"ANGLES = {tuple(str(a) for a in robot.ANGLES)!r}",
             f"RATES = {tuple(str(w) for w in robot.U)!r}", ""]
    for name, (block, (repl, reduced)) in robot.blocks.items():
        printer = _printers(block)[1]
        pyname = name.replace("sr_eq_", "")
        all_exprs = [e for _, e in repl] + reduced
        lines += ["", f"def {pyname}({', '.join(PY_ARG[a] for a in block.args)}):",
                  f'    """{block.doc}"""']
        for arg in block.args:
            values = _arg_symbols(robot, arg)
            if arg in ("q", "u", "T_raw"):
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


def generate(robots=None):
    """Return {path: text} of every generated file (of the given robots, default all)."""
    files = {}
    for robot in robots or ROBOTS.values():
        robot.check_state_layout()
        h, c = emit_c(robot)
        files.update({robot.c_header: h, robot.c_source: c, robot.py_module: emit_python(robot)})
        # the robot on another floor compiles the same equations, beside its own variable table
        for other in variables.FMUS.values():
            if other.base == robot.model.key:
                out = REPO / "fmu_src" / other.generated_dir
                files.update({out / "sr_equations.h": h, out / "sr_equations.c": c})
        # what each unknown depends on, on either floor (the modelDescriptions' dependencies)
        for other in variables.ROBOT_FMUS.values():
            if robot.model.key in (other.key, other.base):
                out = REPO / "fmu_src" / other.generated_dir / dependencies.FILE_NAME
                files[out] = dependencies.emit(robot, other)
    return files


def main():
    for path, text in generate().items():
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
        print(f"wrote {path.relative_to(REPO)}")


if __name__ == "__main__":
    main()
