"""The Coulomb floor: the hull on a rigid, flat floor that pushes but never pulls, with Coulomb
friction `mu` and plastic landings -- the law beside the paper's rolling, as one piece that every
engine of the hybrid model calls (docs/model.md#the-coulomb-floor).

The robot is the rolling model with its hull centre free (derive_equations.free_centre_dynamics):

    M_c(q) v_dot = f_c(q, u) + B (T_s, T_p) + J(q)^T F,     v = (X_dot, Y_dot, Z_dot, u)

with F = (F_x, N, F_z) the floor's force at the contact point, straight below the centre (a
sphere on a flat floor), and J v = (s_x, Y_dot, s_z) that point's velocity: its slip s = the
centre's velocity less the rolling velocity (the generated `rolling`), and its normal velocity
Y_dot. The floor's three modes say what F is:

- ROLLING: the contact point does not move: J v_dot + b = 0 (b = J_dot v), F unknown. With
  (s, Y_dot) = 0 this is the paper's model exactly.
- SLIDING: the contact point slides on the floor: Y_ddot = 0, F = N (-mu d_x, 1, -mu d_z) with
  d the slip's direction; N unknown.
- FLIGHT: no contact, F = 0.

The switches, each the zero of an indicator (`indicators`), and the mode after them (`settle`,
`start_slide`, `landing`):
rolling -> sliding where the friction rolling needs reaches mu N; contact -> flight where N
reaches 0; sliding -> rolling where the slip stops (its component along the direction it had
when the slide began crosses zero) and rolling's friction lies inside the cone (else the slide
goes on in the direction the friction then pulls); flight -> contact at touchdown (Y = R_s) with
the plastic landing's impulse (`landing`): it stops the contact point's normal velocity and, where
the friction cone holds it, its slip; otherwise the contact point slides through the impulse
(Darboux-Keller: the impulse integrated along the normal impulse, the friction against the slip
as it turns).

Limits of the law: a rigid, flat, level floor; one point of contact; no rolling resistance, no
restitution, one friction coefficient for sliding and sticking.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from ..codegen import variables
from ..errors import InvalidValue
from . import equations

ROLLING, SLIDING, FLIGHT = 0, 1, 2
#: [m/s] the slip below which a slide's friction keeps to the direction the slide began in
#: (friction_direction); far below any slip that matters, far above the solvers' rounding
SLIP_SCALE = 1e-7
#: a slide whose slip, where it stops along the slide's direction, is slower than STICK_SPEED
#: [m/s], or that its friction would stop within STICK_TIME [s], sticks (slip_stopped); else
#: the slip has turned and the slide goes on along it
STICK_SPEED = 1e-7
STICK_TIME = 4e-5
#: [s] a slide's stop indicator is the slip along the slide's first direction STICK_LEAD from
#: now: the slide ends that much early, where slip_stopped finds it gone with a margin of 2, and
#: no solver follows the slip into the SLIP_SCALE band, where the friction's direction turns
#: within 1e-7 m/s (a stiffness that drove CVODE to its step limit at loose tolerances)
STICK_LEAD = 0.5 * STICK_TIME
MODES = ("rolling", "sliding", "flight")
#: what ends each mode: the names of its indicators (FloorLaw.indicators), in that order
INDICATORS = {ROLLING: ("lift_off", "slip"), SLIDING: ("lift_off", "stick"), FLIGHT: ("touchdown",)}
CENTRE = 3      # v[:3] is the hull centre's velocity, v[3:] the angles' rates u


#: the states the Coulomb FMUs add to the rolling model's (the variable table's)
FLOOR_STATES = tuple(name for name, *_ in variables.COULOMB_STATES)


def fmu_start(initial: dict, p: dict) -> dict:
    """A scenario's start values for a Coulomb FMU: the hull on the floor (Y = R_s of the
    run's robot, p) unless Y is given, as the reference starts it (hybrid.HybridModel.start)."""
    return {"Y": p["R_s"], **initial}


def start_height(initial, R_s: float) -> float:
    """The hull centre's start height Y of the start values `initial` (R_s, on the floor, unless
    given): at or above the floor, and with no vertical speed where it starts on the floor; else
    refused, naming the value. Every engine that drops the robot starts it so."""
    Y = float(initial.get("Y", R_s))
    if not Y >= R_s:
        raise InvalidValue("Y", Y, f"a start height >= R_s = {R_s!r} m (the hull above the floor)")
    if Y == R_s and initial.get("Y_dot", 0.0) != 0.0:
        raise InvalidValue("Y_dot", initial["Y_dot"], "0 for a hull that starts on the floor (Y = R_s)")
    return Y


def rolling_start(initial: dict, p: dict) -> dict:
    """A scenario's start values for MuJoCo's twin, whose robot starts with its contact point at
    rest (on the floor, or above it: a drop, `Y` and `Y_dot` kept): the Coulomb floor's other
    states dropped where they say just that (no slip, no work yet); any other value is refused,
    naming it."""
    at_rest = {"slip_x": 0.0, "slip_z": 0.0, "friction_work": 0.0}
    for name, value in at_rest.items():
        if name in initial and initial[name] != value:
            raise InvalidValue(name, initial[name], f"{value!r} (MuJoCo's robot starts with its contact point "
                               "at rest: a slip at the start is the FMU's and the reference's only)")
    start_height(initial, p["R_s"])
    return {k: v for k, v in initial.items() if k not in at_rest}


class FloorLaw:
    """One model's Coulomb floor over its generated equations (a key of equations: paper,
    free_yoke). Every function takes the parameters `p` (a mapping by the variable table's
    names, `mu` among them), the angles q, their rates u, the centre's velocity c = (X_dot,
    Y_dot, Z_dot) and, where forces act, the motors' torques T = (T_s, T_p)."""

    def __init__(self, model: str):
        self.eq = equations.of(model)
        self.n = len(self.eq.ANGLES)
        self.m = self.n + CENTRE
        # B: T_s acts on psi, T_p on beta
        self.torque_rows = [CENTRE + self.eq.ANGLES.index(a) for a in ("psi", "beta")]

    # ------------------------------------------------------------ kinematics ---
    def contact_jacobian(self, p, q, u):
        """(J, b): the contact point's velocity (s_x, Y_dot, s_z) = J v, its rate J v_dot + b."""
        n = self.n
        dv = np.reshape(np.asarray(self.eq.rolling_jacobian(p, q, u), dtype=float), (2, 2 * n))
        J = np.zeros((3, self.m))
        J[0, 0] = J[1, 1] = J[2, 2] = 1.0
        J[0, CENTRE:], J[2, CENTRE:] = -dv[0, n:], -dv[1, n:]
        # the rolling velocity is linear in u, so its rate is dv/dq u + dv/du u_dot
        b = np.array([-dv[0, :n] @ u, 0.0, -dv[1, :n] @ u])
        return J, b

    def slip(self, p, q, u, c):
        """The contact point's slip (s_x, s_z) [m/s]: the centre's velocity less rolling's."""
        v = self.eq.rolling(p, q, u)
        return np.array([c[0] - v[0], c[2] - v[1]])

    def rolling_centre_velocity(self, p, q, u, Y_dot=0.0):
        """The centre's velocity (X_dot, Y_dot, Z_dot) with the contact point not sliding."""
        v = self.eq.rolling(p, q, u)
        return np.array([v[0], Y_dot, v[1]])

    # ------------------------------------------------------------- dynamics ---
    def _dynamics(self, p, q, u, T):
        """(M_c as a matrix, f_c + B T)."""
        M, f = self.eq.free_dynamics(p, q, u)
        rhs = np.array(f, dtype=float)
        rhs[self.torque_rows] += T
        return np.reshape(np.asarray(M, dtype=float), (self.m, self.m)), rhs

    def accelerations(self, mode, p, q, u, T, direction=None):
        """(v_dot, F) in `mode`: the accelerations of v = (X_dot, Y_dot, Z_dot, u) and the
        floor's force (F_x, N, F_z) [N]. SLIDING needs the slip's direction (a unit 2-vector
        (d_x, d_z)); the caller gives it from the slip, or where the slip is zero from
        where the slide begins."""
        M, rhs = self._dynamics(p, q, u, T)
        m = self.m
        if mode == FLIGHT:
            return np.linalg.solve(M, rhs), np.zeros(3)
        J, b = self.contact_jacobian(p, q, u)
        if mode == ROLLING:
            K = np.zeros((m + 3, m + 3))
            K[:m, :m], K[:m, m:], K[m:, :m] = M, -J.T, J
            x = np.linalg.solve(K, np.concatenate([rhs, -b]))
            v_dot, F = x[:m], x[m:]
            v_dot[1] = 0.0      # Y stays on the floor exactly, not to the solve's rounding
            return v_dot, F
        if mode != SLIDING:
            raise ValueError(f"mode = {mode!r}: expected {ROLLING} (rolling), {SLIDING} (sliding) or {FLIGHT} (flight)")
        w = np.array([-p["mu"] * direction[0], 1.0, -p["mu"] * direction[1]])   # F = N w
        K = np.zeros((m + 1, m + 1))
        K[:m, :m], K[:m, m], K[m, :m] = M, -(J.T @ w), J[1]
        x = np.linalg.solve(K, np.concatenate([rhs, [-b[1]]]))
        v_dot = x[:m]
        v_dot[1] = 0.0
        return v_dot, x[m] * w

    @staticmethod
    def friction_direction(s, anchor):
        """The direction d of a slide's friction -mu N d: the slip's, (s + SLIP_SCALE anchor)
        normalised, with `anchor` the direction the slide began in (slide_direction). A slide
        starts from zero slip, where s / |s| has no direction and a solver's perturbations of
        the state would turn it at will; with the anchor the law is smooth there and keeps to
        s / |s| within SLIP_SCALE / |s| once the slip is under way."""
        d = np.asarray(s, dtype=float) + SLIP_SCALE * np.asarray(anchor, dtype=float)
        return d / math.hypot(*d)

    @staticmethod
    def friction_needed(F):
        """|(F_x, F_z)|: the friction force a contact carries."""
        return math.hypot(F[0], F[2])

    # ------------------------------------------------------------ the modes ---
    def indicators(self, mode, p, q, u, c, Y, F, anchor, slip_rate=None):
        """The functions whose zero (falling through it) ends `mode`, by name: rolling:
        normal force N and cone margin mu N - |F_t|; sliding: N and the slip along `anchor`
        (the slip's direction when the slide began) STICK_LEAD from now, with `slip_rate` the
        slip's rate (s_x, s_z) [m/s2]; flight: the height above the floor Y - R_s."""
        if mode == ROLLING:
            return {"lift_off": F[1], "slip": p["mu"] * F[1] - self.friction_needed(F)}
        if mode == SLIDING:
            ahead = self.slip(p, q, u, c) + STICK_LEAD * np.asarray(slip_rate, dtype=float)
            return {"lift_off": F[1], "stick": float(ahead @ anchor)}
        return {"touchdown": Y - p["R_s"]}

    def slip_rate(self, p, q, u, v_dot):
        """The slip's rate (s_x, s_z) [m/s2] at the accelerations v_dot of (X_dot, Y_dot, Z_dot, u)."""
        J, b = self.contact_jacobian(p, q, u)
        a = J @ v_dot + b
        return np.array([a[0], a[2]])

    def slip_stopped(self, p, q, u, c, T, anchor):
        """(stopped, d) where a slide's slip has stopped along `anchor` (its indicator's zero):
        d the friction's direction along what is left of the slip; stopped where that is below
        STICK_SPEED, or where the friction sliding along d would stop it within STICK_TIME.
        What is left is then the solver's error, not a slip that has turned: following it
        would chatter from one tolerance-sized slide to the next."""
        s = self.slip(p, q, u, c)
        speed = math.hypot(*s)
        d = self.friction_direction(s, anchor)
        if not speed > STICK_SPEED:
            return True, d
        deceleration = -float(self.slip_acceleration(p, q, u, T, d) @ d)
        return deceleration * STICK_TIME >= speed, d

    def settle(self, p, q, u, c, T, stick_speed):
        """(mode, direction) of a robot on the floor (Y = R_s, Y_dot = 0): sliding where the
        contact point slides faster than stick_speed [m/s], else rolling where rolling's
        friction lies in the cone, else sliding in the direction friction then pulls
        against; flight where the floor would have to pull."""
        s = self.slip(p, q, u, c)
        speed = math.hypot(*s)
        if speed > stick_speed:
            return self._slide(p, q, u, T, s / speed)
        _, F = self.accelerations(ROLLING, p, q, u, T)
        if F[1] <= 0.0:
            return FLIGHT, None
        if self.friction_needed(F) <= p["mu"] * F[1]:
            return ROLLING, None
        return self.start_slide(p, q, u, T)

    def start_slide(self, p, q, u, T):
        """(mode, direction) where rolling's friction leaves the cone: sliding from zero slip
        (slide_direction), or flight where sliding's normal force is not positive."""
        _, F = self.accelerations(ROLLING, p, q, u, T)
        guess = -np.array([F[0], F[2]]) / self.friction_needed(F)
        return self._slide(p, q, u, T, self.slide_direction(p, q, u, T, guess))

    def _slide(self, p, q, u, T, direction):
        _, F = self.accelerations(SLIDING, p, q, u, T, direction)
        return (FLIGHT, None) if F[1] <= 0.0 else (SLIDING, direction)

    def slip_acceleration(self, p, q, u, T, direction):
        """The slip's rate (s_x, s_z) [m/s2] sliding with friction against `direction`."""
        v_dot, _ = self.accelerations(SLIDING, p, q, u, T, direction)
        return self.slip_rate(p, q, u, v_dot)

    def slide_direction(self, p, q, u, T, guess):
        """The direction d a slide starts in from zero slip: one whose friction -mu N d makes
        the slip grow along d (the friction opposes the slip from its first instant), where
        the slip's direction is stable (a slip turned a little off d turns back). Of those
        the nearest to `guess`, the direction rolling's friction pulls against at the cone's
        edge (itself the answer where the contact's inverse inertia is isotropic in the
        floor's plane, and where rolling's friction is at the cone's edge). The angle's
        candidates are the sign changes of a_s(d) x d over 72 angles, each refined with brentq."""
        def d_of(angle):
            return np.array([math.cos(angle), math.sin(angle)])

        def turn(angle):
            d = d_of(angle)
            a = self.slip_acceleration(p, q, u, T, d)
            return d[0] * a[1] - d[1] * a[0], a @ d

        angles = np.linspace(0.0, 2.0 * math.pi, 73)
        values = [turn(a)[0] for a in angles]
        candidates = []
        for a0, a1, v0, v1 in zip(angles[:-1], angles[1:], values[:-1], values[1:]):
            # stable: the slip's acceleration turns d back towards the root from either side
            if v0 > 0.0 >= v1 or (v0 == 0.0 and v1 < 0.0):
                root = a0 if v0 == 0.0 else brentq(lambda a: turn(a)[0], a0, a1, xtol=1e-14)
                if turn(root)[1] > 0.0:
                    candidates.append(d_of(root))
        # none where the friction rolling needs is at the cone's edge itself (a switch found
        # by its indicator): there every friction in the cone holds the slip, and the slip
        # grows from the excess as the force rolling needs passes the edge, first along guess
        return max(candidates, key=lambda d: d @ guess) if candidates else np.asarray(guess, dtype=float)

    # -------------------------------------------------------------- landing ---
    def landing(self, p, q, u, c):
        """The plastic landing at touchdown: (c_plus, u_plus, P), the velocities after it and the
        floor's impulse (P_x, P_n, P_z) [N.s]. Plastic: the contact point's normal velocity goes
        to zero and stays there; the friction impulse stops its slip where the cone holds
        (|P_t| <= mu P_n), else the contact point slides through the impulse and the friction
        follows the slip as it turns and stops (Darboux-Keller, integrated along P_n)."""
        return self._impulse(p, q, u, c, landing=True)

    def stick(self, p, q, u, c):
        """The end of a slide (slip_stopped): (c_plus, u_plus, P), the impulse that stops the
        slip its friction would take within STICK_TIME: that friction's impulse, so that the
        angular momentum about the contact point is the slide's to the end."""
        return self._impulse(p, q, u, c, landing=False)

    def _impulse(self, p, q, u, c, landing):
        mu = p["mu"]
        M, _ = self._dynamics(p, q, u, (0.0, 0.0))
        J, _ = self.contact_jacobian(p, q, u)
        MinvJT = np.linalg.solve(M, J.T)
        W = J @ MinvJT                          # the contact's inverse inertia (Delassus)
        v = np.concatenate([c, u])
        w0 = J @ v                              # (s_x, Y_dot, s_z) before; Y_dot < 0 in a landing
        P = -np.linalg.solve(W, w0)             # the impulse that stops the contact point
        if landing and not (P[1] >= 0.0 and math.hypot(P[0], P[2]) <= mu * P[1]):
            P = self._sliding_impulse(W, w0, mu)
        v_plus = v + MinvJT @ P
        v_plus[1] = 0.0
        return v_plus[:CENTRE], v_plus[CENTRE:], P

    @staticmethod
    def _sliding_impulse(W, w0, mu):
        """Darboux-Keller: d(w)/dP_n = W (-mu d_x, 1, -mu d_z), d the slip's direction, from w0
        until the normal velocity w[1] reaches zero. Where the slip stops on the way and the
        cone can hold it, the rest of the compression sticks."""
        P = np.zeros(3)
        w = np.array(w0, dtype=float)
        for _ in range(100000):
            s = np.array([w[0], w[2]])
            speed = math.hypot(*s)
            if speed <= 1e-9 * (1.0 + abs(w0[1])):
                # the slip stopped: stick for the rest where the cone holds
                rest = -np.linalg.solve(W, np.array([0.0, w[1], 0.0]))
                if rest[1] >= 0.0 and math.hypot(rest[0], rest[2]) <= mu * rest[1]:
                    return P + rest
                # else: the slip restarts the way the contact pulls it
                d = np.array([W[0, 1], W[2, 1]])
                d = d / max(math.hypot(*d), 1e-300)
            else:
                d = s / speed
            dw = W @ np.array([-mu * d[0], 1.0, -mu * d[1]])
            if dw[1] <= 0.0:
                raise ArithmeticError("the landing's normal impulse does not stop the contact "
                                      f"point (dY_dot/dP_n = {dw[1]!r} with mu = {mu!r})")
            # a step that ends the compression, or stops the slip, or turns the slip's
            # direction by at most 1e-3 rad (none where the slip only shrinks or grows)
            h = -w[1] / dw[1]
            ds = np.array([dw[0], dw[2]])
            rate = math.hypot(*ds)
            if speed > 0.0 and rate > 0.0:
                along = -(s @ ds) / rate**2       # where the slip would be smallest
                if 0.0 < along < h:
                    h = along
                turning = abs(s[0] * ds[1] - s[1] * ds[0]) / speed
                if turning > 0.0:
                    h = min(h, 1e-3 * speed / turning)
            P += h * np.array([-mu * d[0], 1.0, -mu * d[1]])
            w = w + h * dw
            if w[1] >= -1e-15 * (1.0 + abs(w0[1])):
                return P
        raise ArithmeticError("the landing's impulse did not converge in 100000 steps")

    # --------------------------------------------------------------- energy ---
    def energy(self, p, q, u, c, Y):
        """K + V [J]: the potential's datum the sphere centre on the floor, as the rolling
        model's energy output (the same value wherever the robot rolls)."""
        M, _ = self._dynamics(p, q, u, (0.0, 0.0))
        v = np.concatenate([c, u])
        _, V = self.eq.energy(p, q, u)
        weight = (p["m_H"] + p["m_Y"] + p["m_P"]) * p["g"]
        return 0.5 * v @ M @ v + V + weight * (Y - p["R_s"])
