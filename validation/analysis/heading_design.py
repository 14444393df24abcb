"""The heading controller's gains, designed from the robot FMU's own linear model.

The model: `linearize` at the straight roll (trim at psi_dot_ref = speed, beta_ref = 0) of
the paper's FMU, states (phi, theta, beta, phi_dot, theta_dot, psi_dot, beta_dot), input
beta_ref. It is reduced before the design:
  - psi_dot is the speed loop's, and the free yoke's alpha, alpha_dot move only with it:
    no kept state depends on them (checked), so they are left out;
  - der(phi_dot) = c theta_dot is the model's only row in phi_dot (c = A[phi_dot, theta_dot]),
    so phi_dot - c theta is a first integral that no input moves (an uncontrollable zero
    eigenvalue); from straight rolling it is 0, and phi_dot = c theta eliminates phi_dot.
That leaves x = (phi, theta, beta, theta_dot, beta_dot) with the pendulum loop inside.

The controller measures y = (phi, theta, theta_dot) only, so the law is static output
feedback beta_ref = K y (K = (-k_phi, k_theta, k_theta_dot) for phi_ref = 0). K minimises
the LQR cost E[integral of x'Qx + R beta_ref^2] over initial states of unit covariance
(the output-feedback LQR of Levine and Athans: J = trace P, A_cl' P + P A_cl + Q + C'K'RKC
= 0), with Bryson's weights: 1/x_max^2 for the tolerated deviations BRYSON (beta and
beta_dot unweighted: the servo's), R = 1/beta_max^2.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import linalg, optimize, signal

from . import linearize as linearize_module
from . import trim as trim_module
from ..codegen import variables

INPUT = "beta_ref"
REDUCED = ("phi", "theta", "beta", "theta_dot", "beta_dot")
MEASURED = ("phi", "theta", "theta_dot")        # the controller's inputs, but psi_dot
# Bryson's rule: the deviations tolerated [rad, rad/s]; the input's is the controller's limit
BRYSON = {"phi": math.radians(5.0), "theta": math.radians(5.0), "theta_dot": math.radians(20.0)}
GAIN_NAMES = ("k_phi", "k_theta", "k_theta_dot")     # the controller table's, in MEASURED's order
STABILITY = 1e-6        # [1/s] the search's closed loops keep every pole left of -STABILITY
# Nelder-Mead from these (K on MEASURED): the cost is not convex in K, the best is kept
STARTS = ((0.5, 0.5, 0.1), (1.0, 1.0, 0.2), (0.5, 0.0, 0.1), (2.0, 0.5, 0.5))


def reduce(lin: linearize_module.LinearModel):
    """(A_r, b_r, C_r, c) of the reduced model (module docstring): REDUCED states, input
    beta_ref, outputs MEASURED; c is the heading rate per tilt of the first integral."""
    ix = {n: i for i, n in enumerate(lin.x_names)}
    A, b = lin.A, lin.B[:, lin.u_names.index(INPUT)]
    row = A[ix["phi_dot"]]
    c = row[ix["theta_dot"]]
    others = np.delete(row, ix["theta_dot"])
    if np.abs(others).max() > 1e-9 * abs(c) or abs(b[ix["phi_dot"]]) > 1e-9 * abs(c):
        raise ValueError(f"der(phi_dot) is not c theta_dot alone: row {row}, input {b[ix['phi_dot']]}")
    kept = [ix[n] for n in REDUCED]
    dropped = [ix[n] for n in lin.x_names if n not in REDUCED and n != "phi_dot"]
    coupling = np.abs(A[np.ix_(kept, dropped)]).max() if dropped else 0.0
    if coupling > 0.0:      # psi_dot, and the free yoke's alpha at the straight roll: none
        raise ValueError(f"the states {[lin.x_names[j] for j in dropped]} left out enter the kept ones "
                         f"(|A| up to {coupling:g}): the reduction would not be exact")
    S = np.zeros((len(lin.x_names), len(REDUCED)))      # full x from the reduced one
    for j, n in enumerate(REDUCED):
        S[ix[n], j] = 1.0
    S[ix["phi_dot"], REDUCED.index("theta")] = c
    P = S.T.copy()
    P[:, ix["phi_dot"]] = 0.0                           # picks the reduced states
    C = np.zeros((len(MEASURED), len(REDUCED)))
    for i, n in enumerate(MEASURED):
        C[i, REDUCED.index(n)] = 1.0
    return P @ A @ S, P @ b, C, float(c)


def weights(beta_max: float):
    Q = np.diag([1.0 / BRYSON[n] ** 2 if n in BRYSON else 0.0 for n in REDUCED])
    return Q, 1.0 / beta_max ** 2


def cost(K, A, b, C, Q, R) -> float:
    """trace P of the output-feedback LQR; inf where A + b K C is not stable."""
    Acl = A + np.outer(b, K) @ C
    if np.linalg.eigvals(Acl).real.max() > -STABILITY:
        return math.inf
    P = linalg.solve_continuous_lyapunov(Acl.T, -(Q + R * C.T @ np.outer(K, K) @ C))
    return float(np.trace(P))


def margins(A, b, K, C, omega=np.logspace(-3, 3, 60001)):
    """The loop broken at beta_ref, L(jw) = -K C (jw I - A)^-1 b (closed loop 1 / (1 + L)):
    (gain margins, phase margin). Gain margins: the factors (below 1: a reduction) that move
    L onto -1 where its phase crosses 180 deg, the nearest to 1 on either side (nan: none);
    phase margin [deg]: the least angle between L and -1 where |L| = 1."""
    n = len(A)
    L = np.array([-(K @ C @ np.linalg.solve(1j * w * np.eye(n) - A, b)) for w in omega])
    up, down = math.inf, 0.0
    for k in np.flatnonzero((np.diff(np.sign(L.imag)) != 0) & (L.real[:-1] < 0)):
        factor = 1.0 / abs(L[k])
        if factor > 1.0:
            up = min(up, factor)
        else:
            down = max(down, factor)
    pm = math.inf
    for k in np.flatnonzero(np.diff(np.sign(np.abs(L) - 1.0)) != 0):
        pm = min(pm, 180.0 - abs(math.degrees(np.angle(L[k]))))
    return (up if math.isfinite(up) else math.nan, down if down > 0 else math.nan), pm


def sampled_radius(A, b, K, C, T: float, delay: bool) -> float:
    """The spectral radius of the loop sampled every T with a zero-order hold: the law at
    the sample instants (delay False: Gauss-Seidel, the controller's feedthrough), or one
    sample late (delay True: a Jacobi master)."""
    Ad, Bd, *_ = signal.cont2discrete((A, b[:, None], np.eye(len(A)), np.zeros((len(A), 1))), T, "zoh")
    if not delay:
        return float(np.abs(np.linalg.eigvals(Ad + Bd @ (K @ C)[None, :])).max())
    # the state and the command held from the previous sample
    M = np.block([[Ad, Bd], [(K @ C)[None, :], np.zeros((1, 1))]])
    return float(np.abs(np.linalg.eigvals(M)).max())


@dataclass
class Design:
    speed: float
    c: float                       # phi_dot per theta at the straight roll
    A: np.ndarray
    b: np.ndarray
    C: np.ndarray
    K: np.ndarray                  # on MEASURED
    cost: float
    open_poles: np.ndarray
    closed_poles: np.ndarray       # of the reduced model
    full_closed_poles: np.ndarray  # of the whole linear model (psi_dot and phi_dot back in)
    gain_margins: tuple           # (up, down) factors, nan where none
    phase_margin: float
    wobble_open: complex = 0j
    gains: dict = field(default_factory=dict)
    sample_step: float = 0.0
    sampled: dict = field(default_factory=dict)    # {"no delay": radius, "one step late": radius}

    def report(self) -> str:
        def poles(ev):
            return ", ".join(f"{e.real:.4g}{e.imag:+.4g}j" if abs(e.imag) > 1e-9 else f"{e.real:.4g}"
                             for e in ev)
        def zeta(e):
            return -e.real / abs(e) if abs(e) > 0 else 1.0
        cl = [e for e in self.closed_poles if e.imag > 1e-9]
        gm = " and ".join(f"{g:.3g} ({20 * math.log10(g):+.1f} dB)" for g in self.gain_margins
                          if not math.isnan(g)) or "none"
        return "\n".join([
            f"linear model at the straight roll, psi_dot = {self.speed:g} rad/s; phi_dot = {self.c:.6g} theta",
            f"open-loop poles (reduced): {poles(self.open_poles)}",
            f"wobble: {self.wobble_open.real:.3g}{self.wobble_open.imag:+.4g}j 1/s "
            f"(period {2 * math.pi / self.wobble_open.imag:.4g} s)",
            f"Bryson: " + ", ".join(f"{n} {math.degrees(v):g}" for n, v in BRYSON.items()) + " (deg, deg/s)",
            "gains: " + ", ".join(f"{n} = {v:.4g}" for n, v in self.gains.items()),
            f"closed-loop poles (reduced): {poles(self.closed_poles)}",
            "damping ratios: " + ", ".join(f"{zeta(e):.3f} at {abs(e):.3g} rad/s" for e in cl),
            f"closed-loop poles (whole linear model): {poles(self.full_closed_poles)}",
            f"margins at beta_ref (reduced model): gain {gm}, phase {self.phase_margin:.1f} deg",
            f"sampled every {self.sample_step:g} s (zero-order hold), spectral radius: " +
            ", ".join(f"{k} {r:.6f} (slowest pole {math.log(r) / self.sample_step:.4g} 1/s)"
                      for k, r in self.sampled.items())])


def design(robot_fmu, speed: float | None = None, beta_max: float | None = None) -> Design:
    """Gains for the robot FMU (FMI 3.0) at psi_dot = speed; defaults: the controller table's."""
    table = {v.name: v.start for v in variables.CONTROLLER.slot_members("parameter")}
    speed = table["speed"] if speed is None else speed
    beta_max = table["beta_max"] if beta_max is None else beta_max
    lin = linearize_module.linearize(robot_fmu, trim_module.trim(robot_fmu, speed, 0.0))
    A, b, C, c = reduce(lin)
    Q, R = weights(beta_max)
    best = None
    for k0 in STARTS:
        r = optimize.minimize(cost, k0, args=(A, b, C, Q, R), method="Nelder-Mead",
                              options=dict(xatol=1e-7, fatol=1e-10, maxiter=8000))
        if math.isfinite(r.fun) and (best is None or r.fun < best.fun):
            best = r
    if best is None:
        raise RuntimeError("no start of the search stabilises the reduced model")
    K = best.x
    ix = {n: i for i, n in enumerate(lin.x_names)}
    Cf = np.zeros((len(MEASURED), len(lin.x_names)))
    for i, n in enumerate(MEASURED):
        Cf[i, ix[n]] = 1.0
    bf = lin.B[:, lin.u_names.index(INPUT)]

    def sort(ev):
        return ev[np.lexsort((ev.imag, ev.real))]
    gm, pm = margins(A, b, K, C)
    gains = dict(zip(GAIN_NAMES, (float(-K[0]), float(K[1]), float(K[2]))))   # k_phi acts on -phi
    T = table["sample_step"]
    sampled = {label: sampled_radius(A, b, K, C, T, delay)
               for label, delay in (("no delay", False), ("one step late", True))}
    return Design(speed, c, A, b, C, K, best.fun, sort(np.linalg.eigvals(A)),
                  sort(np.linalg.eigvals(A + np.outer(b, K) @ C)),
                  sort(np.linalg.eigvals(lin.A + np.outer(bf, K) @ Cf)), gm, pm, lin.wobble(), gains,
                  T, sampled)
