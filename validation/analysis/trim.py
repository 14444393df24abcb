"""The steady turn (trim) of a model, solved from its FMU through FMI Model Exchange.

With the servo on, the speed loop holding psi_dot at psi_dot_ref and the pendulum loop
holding beta at beta_ref, a steady turn keeps every non-cyclic coordinate (theta, beta,
and alpha for the free yoke) and every rate constant: theta_dot = beta_dot = alpha_dot = 0,
phi_dot and psi_dot constant. phi and psi are cyclic (nothing depends on them): they grow
at phi_dot and psi_dot, and the hull centre runs round a circle of radius
R_s psi_dot cos(theta) / |phi_dot|. So the trim is an equilibrium of the reduced state,
found here by scipy's root on the derivatives the FMU reports (der(x) at a state set
with fmiSetContinuousStates), with the FMU's own directional derivatives as Jacobian.

These conditions leave one degree of freedom: der(phi_dot) vanishes identically once
theta_dot = beta_dot = alpha_dot = 0 (the FMU says so; the residual is returned), so for
each (psi_dot_ref, beta_ref) the steady turns are a one-parameter family, one for each
lean theta (theta = -beta_ref with the pendulum hanging vertically: the straight line).
`trim` picks the member by `theta` if given, else the one that the paper's manoeuvre
(pendulum stepped to beta_ref while rolling upright and straight) wobbles about; see
docs/trim_linearize.md.
"""
from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import root

from ..fmu import fmi
from ..codegen import variables
from ..engines import fmu as fmu_engine
from ..model.scenarios import INPUT_NAMES, parameter_defaults, state_names

# The cyclic coordinates: the state derivatives depend on none of them (a steady turn is
# not an equilibrium in them); the actuator work is an integral nothing depends on either.
CYCLIC = ("phi", "psi", "X", "Z", "actuator_work")
# The rates a steady turn keeps at nonzero constant values (those of the cyclic angles).
TURN_RATES = ("phi_dot", "psi_dot")
# beyond this lean the search gives up: no steady turn (the free yoke is singular at 90 deg)
MAX_LEAN = math.radians(85.0)


class NoSteadyTurn(ValueError):
    """No steady turn exists for the references asked for (the message names them)."""


def _named(values: dict) -> str:
    return ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}" for k, v in values.items())


def check_references(psi_dot_ref: float, beta_ref: float, theta: float | None = None):
    """(psi_dot_ref, beta_ref, theta) as floats, or a ValueError naming the one out of range;
    cheap, so a command checks them before it builds an FMU."""
    psi_dot_ref = _finite("psi_dot_ref", psi_dot_ref, "rad/s")
    beta_ref = _finite("beta_ref", beta_ref, "rad")
    if not abs(beta_ref) < math.pi / 2:
        raise ValueError(f"beta_ref = {math.degrees(beta_ref):g} deg: expected |beta_ref| < 90 deg "
                         "(the pendulum below the drive axis)")
    if theta is not None:
        theta = _finite("theta", theta, "rad")
        if not abs(theta) < MAX_LEAN:
            raise ValueError(f"theta = {math.degrees(theta):g} deg: expected |theta| < {math.degrees(MAX_LEAN):g} deg")
    return psi_dot_ref, beta_ref, theta


def _finite(name: str, value, unit: str) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {value!r}: expected a number in {unit}") from None
    if not math.isfinite(value):
        raise ValueError(f"{name} = {value}: expected a finite number in {unit}")
    return value


class ModelExchange:
    """One FMU's Model Exchange instance with the servo on, in Continuous-Time Mode:
    derivatives and outputs at any state and inputs, and their directional derivatives."""

    def __init__(self, fmu_path, params: dict | None = None):
        self.model = fmu_engine.model_of(fmu_path)
        self.state_names = state_names(self.model)
        self.rate_names = [n for n in self.state_names if n.endswith("_dot")]
        p = {**parameter_defaults(self.model), "servo": True, **(params or {})}
        if not p["servo"]:
            raise ValueError("servo = false: a steady turn needs the speed and pendulum loops (servo = true)")
        unknown = sorted(set(p) - set(parameter_defaults(self.model)))
        if unknown:
            raise ValueError(f"unknown parameters {', '.join(unknown)} for the model {self.model}: expected "
                             f"some of {', '.join(parameter_defaults(self.model))}")
        self.parameters = p
        self.inst = fmi.Instance(fmu_path, "me", name=f"trim-{id(self)}")
        try:
            self.inst.set(p)
            self.inst.initialize()
        except fmi.FMICallError as e:
            self.inst.free()      # the instance is ours until __init__ returns
            raise ValueError(f"the FMU refuses these parameters ({_named(p)}): {e}") from None
        self.vr = self.inst.vr

    def close(self):
        self.inst.terminate()
        self.inst.free()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def full_state(self, values: dict) -> np.ndarray:
        return np.array([float(values.get(n, 0.0)) for n in self.state_names])

    def at(self, x, inputs: dict):
        self.inst.set_continuous_states(list(map(float, x)))
        self.inst.set({n: inputs.get(n, 0.0) for n in INPUT_NAMES})

    def get(self, x, inputs: dict, names) -> np.ndarray:
        """The named variables (der(...) for derivatives) at state x and inputs."""
        self.at(x, inputs)
        return self.inst.get(list(names))

    def jacobian(self, x, inputs: dict, unknowns, knowns) -> np.ndarray:
        """d unknowns / d knowns at (x, inputs), one fmi3GetDirectionalDerivative per known."""
        self.at(x, inputs)
        u_vr = [self.vr[n] for n in unknowns]
        return np.column_stack([self.inst.fmpy.getDirectionalDerivative(u_vr, [self.vr[k]], [1.0])
                                for k in knowns]).reshape(len(unknowns), len(knowns))


@dataclass
class Trim:
    """A steady turn, in SI units. state: every state of the FMU at the trim with the
    cyclic ones at 0, a start state for the FMU; inputs: the inputs that hold it."""
    model: str
    psi_dot_ref: float
    beta_ref: float
    theta: float
    phi_dot: float
    psi_dot: float
    beta: float
    speed: float
    turning_radius: float       # inf on a straight line
    state: dict
    inputs: dict
    parameters: dict
    residual: float             # max |der(rate)| at the trim, rad/s2
    alpha: float | None = None
    selection: str = ""
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        d = {"model": variables.model(self.model).key.replace("_", "-"),
             "psi_dot_ref": self.psi_dot_ref, "beta_ref": self.beta_ref,
             "theta": self.theta, "phi_dot": self.phi_dot,
             "turning_radius": None if math.isinf(self.turning_radius) else self.turning_radius,
             "speed": self.speed}
        if self.alpha is not None:
            d["alpha"] = self.alpha
        d.update({"psi_dot": self.psi_dot, "beta": self.beta, "residual": self.residual,
                  "selection": self.selection, "state": self.state, "inputs": self.inputs,
                  "parameters": self.parameters, **self.extra})
        return d

    def write(self, path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=2) + "\n")


class _Family:
    """The steady turns of one model at (psi_dot_ref, beta_ref), by lean theta."""

    def __init__(self, me: ModelExchange, psi_dot_ref: float, beta_ref: float):
        self.me, self.inputs = me, {"psi_dot_ref": psi_dot_ref, "beta_ref": beta_ref}
        names = me.state_names
        self.free = [n for n in names if n not in CYCLIC and not n.endswith("_dot") and n != "theta"]
        self.unknowns = self.free + list(TURN_RATES)          # solved for at a given theta
        self.equations = [f"der({n})" for n in me.rate_names if n != "phi_dot"]
        self.guess = {"beta": beta_ref, "psi_dot": psi_dot_ref}

    def state(self, theta: float, values: dict) -> np.ndarray:
        return self.me.full_state({"theta": theta, **values})

    def solve(self, theta: float, guess: dict) -> tuple[dict, float]:
        """The member at lean theta from a guess: (its unknowns, max |residual|)."""
        def residual(z):
            return self.me.get(self.state(theta, dict(zip(self.unknowns, z))), self.inputs, self.equations)

        def jacobian(z):
            return self.me.jacobian(self.state(theta, dict(zip(self.unknowns, z))), self.inputs,
                                    self.equations, self.unknowns)
        sol = root(residual, [guess[n] for n in self.unknowns], jac=jacobian, method="hybr", tol=1e-13)
        values = dict(zip(self.unknowns, sol.x))
        # judged by the residual of every rate (phi_dot's too), not by root's own verdict,
        # which also reports a tolerance it could not reach at round-off
        every = self.me.get(self.state(theta, values), self.inputs, [f"der({n})" for n in self.me.rate_names])
        res = float(np.max(np.abs(every)))
        return values, res if math.isfinite(res) else math.inf

    def member(self, theta: float) -> tuple[dict, float]:
        """Continued in small steps of lean from the straight line (phi_dot = 0), which keeps
        it on the slow branch (each lean has a second, fast-precessing root)."""
        lean, values = self.straight
        res = math.inf
        n = max(1, int(math.ceil(abs(theta - lean) / math.radians(1.0))))
        for th in np.linspace(lean, theta, n + 1)[1:]:
            values, res = self.solve(th, values)
            if not res < 1e-8:
                break
        return values, res

    @functools.cached_property
    def straight(self) -> tuple[float, dict]:
        """The straight line of the family: phi_dot = 0, lean theta solved for."""
        unknowns = ["theta"] + self.free + ["psi_dot"]

        def residual(z):
            return self.me.get(self.me.full_state(dict(zip(unknowns, z))), self.inputs, self.equations)
        guess = {"theta": -self.inputs["beta_ref"], "alpha": 0.0, **self.guess}
        sol = root(residual, [guess[n] for n in unknowns], method="hybr", tol=1e-13)
        v = dict(zip(unknowns, sol.x))
        return v.pop("theta"), {**v, "phi_dot": 0.0}

    def manoeuvre_lean(self) -> float:
        """The lean of the member that the paper's manoeuvre wobbles about: rolling upright
        and straight at psi_dot_ref, the pendulum steps to beta_ref, then the robot wobbles.

        The step is fast (the pendulum loop's time constants are near 1 ms): the motor's
        torque moves the robot along M^-1 e_beta, the FMU's directional derivative of the
        rates' derivatives with respect to T_p, so d angle / d beta is its ratio, carried
        from beta = 0 to beta_ref (the yoke tilts back as the pendulum swings out). From
        there, at theta_dot = 0 and phi_dot = 0, a wobble carries phi_dot along theta as
        d phi_dot / d theta = d der(phi_dot) / d theta_dot (der(phi_dot) is linear in
        theta_dot, the rest held) until theta_ddot = 0: that lean. Exact for the paper's
        model in the limit of ideal loops and an instant step; an approximation for the free
        yoke, whose pitching breaks that invariant (docs/trim_linearize.md has the numbers)."""
        inputs, me = self.inputs, self.me
        moved = [n for n in self.free if n != "beta"]           # the angles the step tilts: theta (, alpha)
        rates = [f"der({n}_dot)" for n in ["theta"] + moved + ["beta"]]
        base = {"psi_dot": inputs["psi_dot_ref"]}

        def step(beta, angles):
            x = me.full_state({**base, "beta": beta, **dict(zip(["theta"] + moved, angles))})
            column = me.jacobian(x, inputs, rates, ["T_p"])[:, 0]
            return column[:-1] / column[-1]
        after = solve_ivp(step, (0.0, inputs["beta_ref"]), np.zeros(1 + len(moved)), rtol=1e-10, atol=1e-12)
        held = {**base, "beta": inputs["beta_ref"], **dict(zip(moved, after.y[1:, -1]))}
        theta0 = float(after.y[0, -1])

        def x(theta, phi_dot):
            return me.full_state({**held, "theta": theta, "phi_dot": phi_dot})

        def slope(theta, w):
            return me.jacobian(x(theta, w[0]), inputs, ["der(phi_dot)"], ["theta_dot"])[0]

        def balance(theta, w):
            return me.get(x(theta, w[0]), inputs, ["der(theta_dot)"])[0]
        balance.terminal = True
        start = balance(theta0, [0.0])
        if start == 0.0:
            return theta0
        end = math.copysign(MAX_LEAN, start)      # the robot tilts the way theta_ddot points
        sol = solve_ivp(slope, (theta0, end), [0.0], events=balance, rtol=1e-10, atol=1e-12)
        if not sol.t_events[0].size:
            raise NoSteadyTurn(f"no steady turn at psi_dot_ref = {inputs['psi_dot_ref']:g} rad/s, beta_ref = "
                               f"{math.degrees(inputs['beta_ref']):g} deg: the lean finds no balance "
                               f"within {math.degrees(MAX_LEAN):g} deg of upright")
        return float(sol.t_events[0][0])


def trim(fmu_path, psi_dot_ref: float, beta_ref: float, *, theta: float | None = None,
         params: dict | None = None) -> Trim:
    """The steady turn of the FMU's model at psi_dot_ref [rad/s] and beta_ref [rad].

    theta [rad]: the lean of the member of the family of steady turns (default: the one the
    paper's manoeuvre wobbles about, _Family.manoeuvre_lean). params: parameter overrides
    (servo is always on). Raises ValueError for a bad argument, NoSteadyTurn where none
    exists."""
    psi_dot_ref, beta_ref, theta = check_references(psi_dot_ref, beta_ref, theta)
    with ModelExchange(fmu_path, params) as me:
        family = _Family(me, psi_dot_ref, beta_ref)
        chosen = family.manoeuvre_lean() if theta is None else theta
        selection = ("theta given" if theta is not None else
                     "the steady turn the manoeuvre wobbles about (pendulum stepped to beta_ref "
                     "from upright straight rolling)")
        values, res = family.member(chosen)
        refs = (f"psi_dot_ref = {psi_dot_ref:g} rad/s, beta_ref = {math.degrees(beta_ref):g} deg, "
                f"theta = {math.degrees(chosen):g} deg")
        if not res < 1e-8:
            why = ("the root search does not converge" if math.isinf(res) else
                   f"the root search ends with a residual of {res:.3g} rad/s2")
            raise NoSteadyTurn(f"no steady turn at {refs}: nothing balances the lean there ({why})")
        x = family.state(chosen, values)
        state = dict(zip(me.state_names, map(float, x)))
        inputs = {n: 0.0 for n in INPUT_NAMES}
        inputs.update(family.inputs)
        p = me.parameters
        parameters = {k: p[k] for k in parameter_defaults(me.model)}
    values = {k: float(v) for k, v in values.items()}
    speed = abs(p["R_s"] * values["psi_dot"] * math.cos(chosen))
    phi_dot = values["phi_dot"]
    radius = speed / abs(phi_dot) if phi_dot != 0.0 else math.inf
    return Trim(model=me.model, psi_dot_ref=psi_dot_ref, beta_ref=beta_ref, theta=float(chosen), phi_dot=phi_dot,
                psi_dot=values["psi_dot"], beta=values["beta"], speed=speed, turning_radius=radius,
                state=state, inputs=inputs, parameters=parameters, residual=float(res),
                alpha=values.get("alpha"), selection=selection)


def manoeuvre(fmu_path, t: Trim, *, rtol: float = 1e-8) -> dict:
    """The paper's manoeuvre at the trim's references and parameters (straight at
    psi_dot_ref, the pendulum to beta_ref at 5 s and back at 20 s), through the FMU in
    Co-Simulation: the mean lean and the phi rate over the circle (claims' window) next to
    the trim's, and the wobble amplitude there."""
    import dataclasses
    from . import claims
    from ..model import scenarios
    paper = claims.Phases.of(scenarios.TURNING)
    on, off = paper.t_on, paper.t_off
    scenario = dataclasses.replace(scenarios.TURNING, parameters=t.parameters, schedule=(
        (0.0, {"psi_dot_ref": t.psi_dot_ref, "beta_ref": 0.0}), (on, {"beta_ref": t.beta_ref}),
        (off, {"beta_ref": 0.0})))
    run = fmu_engine.simulate_cs(fmu_path, scenario, rtol=rtol)
    phases = claims.Phases.of(scenario)
    wobble = claims.wobble_on_the_circle(run, phases).numbers
    rate = claims.precession_on_the_circle(run, phases).numbers["rate"].value
    a, b = phases.circle
    # over whole wobble periods (upward crossings of theta's mean): a window that cuts a
    # period biases both means by a part of the wobble, which is as large as the turn rate
    w = claims.window(run, a, b)
    time, theta, phi = run["time"][w], run["theta"][w], run["phi"][w]
    up = np.flatnonzero((theta[:-1] < theta.mean()) & (theta[1:] >= theta.mean()))
    if len(up) < 2:      # no wobble to count (a straight line, a damped robot): the whole window
        up = np.array([0, len(time) - 1])
    i, j = up[0], up[-1]
    return {"t_on": on, "window": [a, b], "mean_theta": math.radians(wobble["mean"].value), "phi_rate": math.radians(rate),
            "periods": [float(time[i]), float(time[j]), len(up) - 1],
            "period_mean_theta": float(theta[i:j].mean()),
            "period_phi_rate": float((phi[j] - phi[i]) / (time[j] - time[i])),
            "wobble_amplitude": claims.amplitude(run, a, b),
            "trim_theta": t.theta, "trim_phi_dot": t.phi_dot}
