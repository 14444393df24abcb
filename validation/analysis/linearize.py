"""A, B, C, D of a model at rest or at a steady turn, from the FMU's own directional
derivatives (fmi3GetDirectionalDerivative, Model Exchange).

The coordinates: a steady turn is no equilibrium in the cyclic coordinates (psi, X, Z
and the actuator work grow or rotate), but nothing depends on them, so they are left out
and the model is an equilibrium in the rest (the state derivatives do not depend on
them; the test checks that the FMU's Jacobian columns of them are zero). phi is cyclic
too but kept: it is the heading a controller steers, an integrator of phi_dot (one zero
eigenvalue, the heading mode). In a turn its reference moves, phi(t) = phi_dot* t, and
the linear model holds for the deviation from it (x_dot0 says so: it is nonzero for phi
only). The outputs are the kept states and the outputs that are neither cyclic nor in
the world frame: X_dot and Z_dot, which rotate with phi, are left out; so is friction_ratio,
a magnitude over the normal force, whose derivative does not exist at rest (the tangential
force is 0 there) and holds only for tiny deviations at a turn (the tangential force, 0.05 N at
the default trim, changes by 0.3 N with 1e-4 rad of beta).
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from fmpy import read_model_description

from . import trim as trim_module
from ..codegen import variables
from ..engines import fmu as fmu_engine
from ..model.scenarios import INPUT_NAMES, state_names

HEADING = "phi"
DROPPED_STATES = tuple(n for n in trim_module.CYCLIC if n != HEADING)
WORLD_FRAME_OUTPUTS = ("X_dot", "Z_dot")
NOT_LINEARIZED = ("friction_ratio",)


def x_names(model: str) -> list[str]:
    return [n for n in state_names(model) if n not in DROPPED_STATES]


def y_names(model: str) -> list[str]:
    """The linear model's outputs: the states kept, then every Float64 output but those in the
    world frame and friction_ratio (the saturation flags are Booleans: no derivative)."""
    booleans = {v.name for v in variables.model(model).variables if v.type == "Boolean"}
    others = [n for n in fmu_engine.output_names(model) if n not in state_names(model)
              and n not in WORLD_FRAME_OUTPUTS + NOT_LINEARIZED and n not in booleans]
    return x_names(model) + others


@dataclass
class LinearModel:
    model: str
    at: str                   # rest | trim
    x_names: list
    u_names: list
    y_names: list
    x0: np.ndarray
    u0: np.ndarray
    x_dot0: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    parameters: dict
    trim: dict | None = None

    @property
    def eigenvalues(self) -> np.ndarray:
        """Sorted by real part, then imaginary part."""
        ev = np.linalg.eigvals(self.A)
        return ev[np.lexsort((ev.imag, ev.real))]

    def wobble(self) -> complex:
        """The wobble mode: the eigenvalue with positive imaginary part whose eigenvector
        moves theta most (relative to its largest angle component)."""
        ev, vec = np.linalg.eig(self.A)
        angles = [i for i, n in enumerate(self.x_names) if not n.endswith("_dot")]
        theta = self.x_names.index("theta")
        best, share = None, -1.0
        for k in np.flatnonzero(ev.imag > 1e-9):
            v = np.abs(vec[angles, k])
            s = abs(vec[theta, k]) / v.max()
            # among modes that move theta as much, the slower one: the pendulum loop's is fast
            if s > share + 1e-9 or (abs(s - share) <= 1e-9 and abs(ev[k]) < abs(best)):
                best, share = ev[k], s
        if best is None:
            raise ValueError("the linear model has no oscillatory mode")
        return complex(best)

    def to_dict(self) -> dict:
        d = {"model": self.model.replace("_", "-"), "at": self.at, "x_names": self.x_names,
             "u_names": self.u_names, "y_names": self.y_names, "x0": self.x0.tolist(),
             "u0": self.u0.tolist(), "x_dot0": self.x_dot0.tolist(),
             "A": self.A.tolist(), "B": self.B.tolist(), "C": self.C.tolist(), "D": self.D.tolist(),
             "eigenvalues": [[float(e.real), float(e.imag)] for e in self.eigenvalues],
             "parameters": self.parameters}
        if self.trim is not None:
            d["trim"] = self.trim
        return d

    def write(self, path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=2) + "\n")


def linearize(fmu_path, at="rest", params: dict | None = None) -> LinearModel:
    """The linear model of an FMI 3.0 FMU at rest (every state 0, servo on, references 0)
    or at a steady turn (a trim.Trim). params: parameter overrides (servo is always on;
    with a Trim its parameters are used)."""
    model = fmu_engine.model_of(fmu_path)
    if not read_model_description(str(fmu_path)).fmiVersion.startswith("3"):
        raise ValueError(f"{fmu_path}: an FMI 3.0 FMU is needed (fmi3GetDirectionalDerivative)")
    if isinstance(at, trim_module.Trim):
        if at.model != model:
            raise ValueError(f"the trim is of the model {at.model}, the FMU {fmu_path} holds {model}")
        point, state, inputs, params = "trim", at.state, at.inputs, at.parameters
    elif at == "rest":
        point, state, inputs = "rest", {}, {}
    else:
        raise ValueError(f"at = {at!r}: expected 'rest' or a trim.Trim")
    xs, ys = x_names(model), y_names(model)
    with trim_module.ModelExchange(fmu_path, params) as me:
        x = me.full_state(state)
        u = {n: float(inputs.get(n, 0.0)) for n in INPUT_NAMES}
        ders = [f"der({n})" for n in xs]
        J = me.jacobian(x, u, ders + ys, xs + INPUT_NAMES)
        x_dot0 = me.get(x, u, ders)
        parameters = dict(me.parameters)
    n = len(xs)
    return LinearModel(model, point, xs, list(INPUT_NAMES), ys,
                       np.array([x[state_names(model).index(k)] for k in xs]),
                       np.array([u[k] for k in INPUT_NAMES]), x_dot0,
                       J[:n, :n], J[:n, n:], J[n:, :n], J[n:, n:], parameters,
                       at.to_dict() if point == "trim" else None)


def wobble_period(lin: LinearModel) -> float:
    """2 pi / the wobble eigenvalue's imaginary part [s]."""
    return 2 * math.pi / lin.wobble().imag
