"""The Coulomb floor's reference: the robot with its hull centre free, rolling, sliding and flying
on the floor law of model/floor.py, integrated mode by mode with scipy's solve_ivp, each switch
found as the zero of its indicator (an event-driven hybrid model, no penalty spring).

The state: the angles q, the centre (X, Y, Z), the rates u, the centre's velocity (X_dot, Y_dot,
Z_dot), the motors' work and the friction's; the landings' loss jumps at touchdown and is kept
beside it. The trajectory has these, and energy (K + V), contact_mode (0 rolling, 1 sliding,
2 flight), slip_speed, normal_force and impact_loss, so that energy + friction_work +
impact_loss - actuator_work stays at its start value.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from ..errors import InvalidValue
from ..model import floor
from ..model.floor import FLIGHT, ROLLING, SLIDING
from ..model.scenarios import Scenario
from ..model.trajectory import Trajectory, steps
from .contract import Target
from .reference import Equations

MAX_SWITCHES = 100000


class HybridModel:
    """One model (paper, free_yoke) on the Coulomb floor: its state layout and its right-hand
    side per mode."""

    def __init__(self, model: str = "paper"):
        self.rolling = Equations(model)
        self.law = floor.FloorLaw(self.rolling.model.key)
        eq = self.law.eq
        n = self.law.n
        self.n = n
        self.state_names = (list(eq.ANGLES) + ["X", "Y", "Z"] + list(eq.RATES)
                            + ["X_dot", "Y_dot", "Z_dot", "actuator_work", "friction_work"])
        self.q = slice(0, n)
        self.centre = slice(n, n + 3)
        self.u = slice(n + 3, 2 * n + 3)
        self.c = slice(2 * n + 3, 2 * n + 6)
        self.work = 2 * n + 6
        self.friction = 2 * n + 7
        self.Y = n + 1

    def start(self, scenario: Scenario, p: dict) -> np.ndarray:
        """The start state: the scenario's start values; the centre on the floor (Y = R_s)
        unless Y is given, and rolling there unless X_dot or Z_dot is given."""
        initial = scenario.initial
        x = np.array([float(initial.get(name, 0.0)) for name in self.state_names])
        x[self.Y] = floor.start_height(initial, p["R_s"])
        on_floor = x[self.Y] == p["R_s"]
        rolling = self.law.rolling_centre_velocity(p, x[self.q], x[self.u], x[self.c][1])
        for i, name in enumerate(("X_dot", "Y_dot", "Z_dot")):
            if name not in initial:
                x[self.c.start + i] = rolling[i] if on_floor else 0.0
        return x

    def torques(self, p, inputs, x):
        return self.rolling.motor_torques(p, inputs, x[self.q], x[self.u])

    def direction(self, p, x, anchor):
        """(the friction's direction, the slip speed) of a slide along `anchor`."""
        s = self.law.slip(p, x[self.q], x[self.u], x[self.c])
        return self.law.friction_direction(s, anchor), math.hypot(*s)

    def evaluate(self, mode, p, inputs, x, anchor):
        """(dx, F, slip speed) in `mode`."""
        T = self.torques(p, inputs, x)
        d, speed = self.direction(p, x, anchor) if mode == SLIDING else (None, 0.0)
        v_dot, F = self.law.accelerations(mode, p, x[self.q], x[self.u], T, d)
        dx = np.empty_like(x)
        dx[self.q] = x[self.u]
        dx[self.centre] = x[self.c]
        dx[self.u] = v_dot[floor.CENTRE:]
        dx[self.c] = v_dot[:floor.CENTRE]
        rows = self.rolling.torque_rows
        u = x[self.u]
        dx[self.work] = T[0] * u[rows[0]] + T[1] * u[rows[1]]
        dx[self.friction] = p["mu"] * F[1] * speed if mode == SLIDING else 0.0
        return dx, F, speed

    def energy(self, p, x) -> float:
        return self.law.energy(p, x[self.q], x[self.u], x[self.c], x[self.Y])

    def on_floor(self, p, x):
        """x with the centre exactly on the floor, at rest in the normal."""
        x = x.copy()
        x[self.Y] = p["R_s"]
        x[self.c.start + 1] = 0.0
        return x


def _event(fn, direction=-1.0):
    fn.terminal = True
    fn.direction = direction
    return fn


def simulate(scenario: Scenario, params: dict | None = None, *, t_eval=None, rtol=1e-10, atol=1e-12,
             method="Radau", model: str = "paper", max_step=np.inf) -> Trajectory:
    """The scenario on the Coulomb floor (params' mu > 0, the friction coefficient). info: the
    mode at the start, the switches [(t, from mode, to mode, why)], the right-hand side's
    evaluations."""
    hm = HybridModel(model)
    p = scenario.with_parameters(params or {}, model=model)
    if not p["mu"] > 0.0 or not math.isfinite(p["mu"]):
        raise InvalidValue("mu", p["mu"], "the floor's friction coefficient, a finite number > 0")
    if t_eval is None:
        t_eval = np.linspace(0.0, scenario.t_end, int(round(scenario.t_end / 0.01)) + 1)
    t_eval = np.asarray(t_eval, dtype=float)
    x = hm.start(scenario, p)
    edges = [0.0] + scenario.switch_times() + [scenario.t_end]
    inputs = scenario.inputs_at(0.0)
    if x[hm.Y] > p["R_s"]:
        mode, anchor = FLIGHT, None
    else:
        mode, anchor = hm.law.settle(p, x[hm.q], x[hm.u], x[hm.c], hm.torques(p, inputs, x), floor.STICK_SPEED)
        x = hm.on_floor(p, x)
    start_mode = mode
    switches, nfev = [], 0
    impact_loss = 0.0
    samples = {"t": [], "x": [], "mode": [], "anchor": [], "impact_loss": []}

    def record(ts, xs, mode, anchor):
        for k, t in enumerate(ts):
            if samples["t"] and t <= samples["t"][-1]:
                continue        # a sample at an event's time, kept from before the switch
            samples["t"].append(t)
            samples["x"].append(xs[:, k])
            samples["mode"].append(mode)
            samples["anchor"].append(anchor)
            samples["impact_loss"].append(impact_loss)

    if t_eval[0] == 0.0:
        record([0.0], x[:, None], mode, anchor)
    t = 0.0
    for a, b in zip(edges[:-1], edges[1:]):
        inputs = scenario.inputs_at(a)
        if a > 0.0 and mode != FLIGHT:
            # the inputs jump, and the contact force with them: out of the cone, or below zero
            T = hm.torques(p, inputs, x)
            if mode == ROLLING:
                new, new_anchor = hm.law.settle(p, x[hm.q], x[hm.u], x[hm.c], T, np.inf)
            else:
                N = hm.evaluate(SLIDING, p, inputs, x, anchor)[1][1]
                new, new_anchor = (FLIGHT, None) if N <= 0.0 else (SLIDING, anchor)
            if new != mode:
                switches.append((t, mode, new, "input switch"))
            mode, anchor = new, new_anchor
        while t < b:
            cache = {}

            def evaluate(x_, mode=mode, anchor=anchor):
                key = x_.tobytes()
                if key not in cache:
                    cache.clear()
                    cache[key] = hm.evaluate(mode, p, inputs, x_, anchor)
                return cache[key]

            def indicator(x_, name, mode=mode, anchor=anchor):
                dx, F, _ = evaluate(x_) if mode != FLIGHT else (None, None, None)
                rate = None
                if mode == SLIDING:
                    rate = hm.law.slip_rate(p, x_[hm.q], x_[hm.u], np.concatenate([dx[hm.c], dx[hm.u]]))
                return hm.law.indicators(mode, p, x_[hm.q], x_[hm.u], x_[hm.c], x_[hm.Y], F, anchor, rate)[name]

            names = floor.INDICATORS[mode]
            events = [_event(lambda _t, x_, name=name: indicator(x_, name)) for name in names]
            last = b == edges[-1]
            recorded = samples["t"][-1] if samples["t"] else -np.inf
            mask = (t_eval >= t) & (t_eval > recorded) & ((t_eval <= b) if last else (t_eval < b))
            # b is always evaluated: the next segment starts from the state there
            sol = solve_ivp(lambda _t, x_: evaluate(x_)[0], (t, b), x, method=method,
                            t_eval=np.union1d(t_eval[mask], [b]),
                            events=events, rtol=rtol, atol=atol, max_step=max_step)
            nfev += sol.nfev
            if sol.status < 0:
                raise RuntimeError(f"solve_ivp failed on [{t}, {b}] s in {floor.MODES[mode]}: {sol.message}")
            if len(sol.t):
                keep = np.isin(sol.t, t_eval[mask])
                record(sol.t[keep], sol.y[:, keep], mode, anchor)
            if sol.status == 0:
                t, x = b, sol.y[:, -1]
                break
            which = next(i for i, te in enumerate(sol.t_events) if len(te))
            t, x = float(sol.t_events[which][0]), sol.y_events[which][0].copy()
            why = names[which]
            old = mode
            if why == "lift_off":
                mode, anchor = FLIGHT, None
            elif why == "slip":
                mode, anchor = hm.law.start_slide(p, x[hm.q], x[hm.u], hm.torques(p, inputs, x))
            elif why == "stick":
                stopped, direction = hm.law.slip_stopped(p, x[hm.q], x[hm.u], x[hm.c], hm.torques(p, inputs, x),
                                                         anchor)
                if not stopped:
                    anchor = direction      # the slip turned: slide on along it
                    switches.append((t, old, SLIDING, "slide turned"))
                    _check_switches(switches, t)
                    continue
                # the last of the slip goes at once, by its friction's impulse; what that
                # takes of the energy is the slide's friction's to take
                before = hm.energy(p, x)
                # the impulse's rates; the centre's velocity their rolling one, exactly (not to
                # the impulse's rounding)
                _, x[hm.u], _ = hm.law.stick(p, x[hm.q], x[hm.u], x[hm.c])
                x[hm.c] = hm.law.rolling_centre_velocity(p, x[hm.q], x[hm.u], 0.0)
                x[hm.friction] += before - hm.energy(p, x)
                mode, anchor = hm.law.settle(p, x[hm.q], x[hm.u], x[hm.c], hm.torques(p, inputs, x), np.inf)
            else:   # touchdown
                before = hm.energy(p, x)
                x[hm.Y] = p["R_s"]
                c_plus, u_plus, _ = hm.law.landing(p, x[hm.q], x[hm.u], x[hm.c])
                x[hm.c], x[hm.u] = c_plus, u_plus
                impact_loss += before - hm.energy(p, x)
                mode, anchor = hm.law.settle(p, x[hm.q], x[hm.u], x[hm.c], hm.torques(p, inputs, x), floor.STICK_SPEED)
            if mode != FLIGHT:
                x = hm.on_floor(p, x)
            switches.append((t, old, mode, why))
            _check_switches(switches, t)
    info = {"rhs_evaluations": nfev, "start_mode": start_mode, "switches": switches}
    return _trajectory(hm, p, scenario, samples, info)


def _check_switches(switches, t):
    if len(switches) > MAX_SWITCHES:
        raise RuntimeError(f"more than {MAX_SWITCHES} mode switches by t = {t} s: the contact chatters")


def _trajectory(hm, p, scenario, samples, info):
    X = np.array(samples["x"]).T
    signals = dict(zip(hm.state_names, X))
    modes = np.array(samples["mode"])
    signals["contact_mode"] = modes.astype(float)
    signals["impact_loss"] = np.array(samples["impact_loss"])
    energy, normal, slip = [], [], []
    for k, t in enumerate(samples["t"]):
        x = X[:, k]
        inputs = scenario.inputs_at(t)
        _, F, _ = hm.evaluate(modes[k], p, inputs, x, samples["anchor"][k])
        energy.append(hm.energy(p, x))
        normal.append(F[1])
        slip.append(math.hypot(*hm.law.slip(p, x[hm.q], x[hm.u], x[hm.c])))
    signals["energy"] = np.array(energy)
    signals["normal_force"] = np.array(normal)
    signals["slip_speed"] = np.array(slip)
    return Trajectory(np.array(samples["t"]), signals, info)


def run_scenario(target: Target, scenario: Scenario, params: dict | None = None, *, sample_dt: float,
                 **options) -> Trajectory:
    """The engine contract (engines.contract) of simulate: the Target's model on the Coulomb
    floor (params' mu > 0), evaluated on the sample grid. options: simulate's rtol, atol, method."""
    t_eval = np.arange(steps(0.0, scenario.t_end, sample_dt) + 1) * sample_dt
    return simulate(scenario, params, t_eval=t_eval, model=target.model, **options)
