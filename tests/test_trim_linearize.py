"""The steady turn and the linear models, from the FMU (docs/trim_linearize.md): the FMU
holds the trim, it agrees with the generated Python equations, each matrix matches central
differences of the FMU, the wobble eigenvalue predicts the wobble period, bad input is
refused. For every model."""
import dataclasses
import json
import math

import numpy as np
import pytest
from scipy.optimize import root

from spherical_robot import cli
from spherical_robot.analysis import linearize, trim
from spherical_robot.model import scenarios
from spherical_robot.engines import fmu as fmu_engine
from spherical_robot.engines import reference

# the paper's manoeuvre: psi_dot_ref 1 rad/s, beta 15 deg
PSI_DOT_REF = scenarios.TURNING.inputs_at(0.0)["psi_dot_ref"]
BETA_REF = max(change.get("beta_ref", 0.0) for _, change in scenarios.TURNING.schedule)


@pytest.fixture
def fmu3(model_fmus):
    return model_fmus[3]


@pytest.fixture
def turn(fmu3):
    return trim.trim(fmu3, PSI_DOT_REF, BETA_REF)


def hold(fmu, t: trim.Trim, initial=None, t_end=30.0):
    """The FMU (Co-Simulation, rtol 1e-10) started at the trim state, or at `initial`."""
    scenario = scenarios.Scenario("trim", "held at the trim", t_end, t.parameters, initial or t.state,
                                  ((0.0, t.inputs),))
    return fmu_engine.simulate_cs(fmu, scenario, step=0.01, rtol=1e-10)


def test_the_fmu_started_at_the_trim_turns_steadily(fmu3, turn):
    run = hold(fmu3, turn)
    wobble = np.degrees(np.max(np.abs(run["theta"] - turn.theta)))
    assert wobble < 0.01, f"wobble {wobble:.3g} deg over 30 s"
    assert np.max(np.abs(run["phi_dot"] - turn.phi_dot)) < 1e-6
    assert np.max(np.abs(run["psi_dot"] - turn.psi_dot)) < 1e-6
    # the hull centre runs round a circle of the trim's radius (algebraic circle fit)
    X, Z = run["X"], run["Z"]
    (a, b, c), *_ = np.linalg.lstsq(np.column_stack([X, Z, np.ones_like(X)]), X ** 2 + Z ** 2, rcond=None)
    radius = math.sqrt(c + a ** 2 / 4 + b ** 2 / 4)
    assert radius == pytest.approx(turn.turning_radius, rel=1e-6)
    assert abs(turn.theta) > math.radians(5) and turn.phi_dot < 0      # a turn, towards negative phi


def test_trim_agrees_with_the_generated_equations(model, turn):
    eqs = reference.Equations(model.key)
    names = eqs.state_names
    p = dict(turn.parameters)
    x = np.array([turn.state[n] for n in names])
    dx = eqs.derivatives(x, p, turn.inputs)
    rates = [i for i, n in enumerate(names) if n.endswith("_dot")]
    assert np.max(np.abs(dx[rates])) < 1e-9
    # the same member from the Python equations alone, at the trim's lean
    free = [n for n in ("alpha", "beta") if n in names] + ["phi_dot", "psi_dot"]
    equations = [i for i in rates if names[i] != "phi_dot"]

    def residual(z):
        y = x.copy()
        y[[names.index(n) for n in free]] = z
        return eqs.derivatives(y, p, turn.inputs)[equations]
    guess = [0.0 if n == "alpha" else turn.inputs["beta_ref"] if n == "beta" else
             turn.inputs["psi_dot_ref"] if n == "psi_dot" else 0.8 * turn.phi_dot for n in free]
    sol = root(residual, guess, tol=1e-13)
    assert np.max(np.abs(residual(sol.x))) < 1e-10, sol.message
    np.testing.assert_allclose(sol.x, [turn.state[n] for n in free], rtol=1e-9, atol=1e-12)
    # why the lean is free: the phi row of f (M u_dot = f + B T, no motor acts on phi)
    # vanishes wherever the non-cyclic angles' rates do (and the free yoke is level, as in
    # every steady turn: T_s = 0 there, nothing pitches it), so u_dot = 0 is one equation short
    assert abs(turn.state.get("alpha", 0.0)) < 1e-12
    eq = eqs.eq
    rng = np.random.default_rng(1)
    for _ in range(5):
        q = [rng.uniform(-0.6, 0.6) if n in ("theta", "beta") else 0.0 if n == "alpha" else rng.normal()
             for n in eq.ANGLES]
        u = [rng.normal() if n in trim.TURN_RATES else 0.0 for n in eq.RATES]
        M, f = eq.dynamics(p, q, u)
        assert abs(f[eq.RATES.index("phi_dot")]) < 1e-12 * max(map(abs, f))
        u[eq.RATES.index("theta_dot")] = 0.3
        M, f = eq.dynamics(p, q, u)
        assert abs(f[eq.RATES.index("phi_dot")]) > 1e-6     # and it is no identity


def central_jacobian(me, x, u, unknowns, knowns, eps=1e-4):
    """Central differences of the FMU's values, one Richardson step: error O(eps^4)."""
    xs = me.state_names

    def value(k, h):
        y, v = x.copy(), dict(u)
        if k in xs:
            y[xs.index(k)] += h
        else:
            v[k] += h
        return me.get(y, v, unknowns)

    def central(k, h):
        return (value(k, h) - value(k, -h)) / (2 * h)
    return np.column_stack([(4 * central(k, eps / 2) - central(k, eps)) / 3 for k in knowns])


@pytest.mark.parametrize("at", ["rest", "trim"])
def test_each_matrix_matches_central_differences(fmu3, model, turn, at):
    lin = linearize.linearize(fmu3, turn if at == "trim" else "rest")
    with trim.ModelExchange(fmu3, lin.parameters) as me:
        state = turn.state if at == "trim" else {}
        x = me.full_state(state)
        u = dict(zip(lin.u_names, lin.u0))
        ders = [f"der({n})" for n in lin.x_names]
        fd = central_jacobian(me, x, u, ders + lin.y_names, lin.x_names + lin.u_names)
        # the coordinates left out: nothing the model keeps depends on them
        dropped = central_jacobian(me, x, u, ders + lin.y_names, list(linearize.DROPPED_STATES))
    n, m = len(lin.x_names), len(lin.u_names)
    for name, matrix, block in (("A", lin.A, fd[:n, :n]), ("B", lin.B, fd[:n, n:]),
                                ("C", lin.C, fd[n:, :n]), ("D", lin.D, fd[n:, n:])):
        np.testing.assert_allclose(matrix, block, rtol=1e-7, atol=1e-7, err_msg=name)
    assert np.max(np.abs(dropped)) < 1e-9
    assert lin.A.shape == (n, n) and lin.B.shape == (n, m) and lin.D.shape == (len(lin.y_names), m)
    # an equilibrium but for the heading, whose reference turns at phi_dot
    expected = np.zeros(n)
    expected[lin.x_names.index("phi")] = turn.phi_dot if at == "trim" else 0.0
    np.testing.assert_allclose(lin.x_dot0, expected, atol=1e-9)


def wobble_period(run, theta0):
    th, t = run["theta"] - theta0, run["time"]
    up = np.flatnonzero((th[:-1] < 0) & (th[1:] >= 0))
    crossings = t[up] - th[up] * (t[up + 1] - t[up]) / (th[up + 1] - th[up])
    return np.diff(crossings)


def test_the_wobble_eigenvalue_predicts_the_wobble_period(fmu3, turn):
    lin = linearize.linearize(fmu3, turn)
    ev, vectors = np.linalg.eig(lin.A)
    k = int(np.argmin(np.abs(ev - lin.wobble())))
    v = vectors[:, k] / vectors[lin.x_names.index("theta"), k]
    # a small perturbation along the wobble mode: theta off by 0.1 deg
    initial = dict(turn.state)
    for name, dv in zip(lin.x_names, np.real(v) * math.radians(0.1)):
        initial[name] += dv
    periods = wobble_period(hold(fmu3, turn, initial), turn.theta)
    assert len(periods) > 15
    predicted = linearize.wobble_period(lin)
    assert np.mean(periods) == pytest.approx(predicted, rel=0.02)
    assert np.max(np.abs(periods / predicted - 1)) < 0.02


def test_eigenvalues_name_the_modes(fmu3, model, turn):
    """At rest and at the trim: two zeros (the heading and the family of turns), the wobble
    pair lightly damped, the pendulum and speed loops fast and real."""
    for at in ("rest", turn):
        ev = linearize.linearize(fmu3, at).eigenvalues
        assert np.sum(np.abs(ev) < 1e-8) == 2
        assert np.all(ev.real < 1e-9)                      # nothing grows
        fast = ev[ev.real < -5.0]
        assert np.all(fast.imag == 0.0) and len(fast) >= 3


def test_linear_model_json_reads_in_python_control(fmu3, turn, tmp_path):
    path = tmp_path / "lin.json"
    linearize.linearize(fmu3, turn).write(path)
    d = json.loads(path.read_text())
    for key in ("x_names", "u_names", "y_names", "x0", "u0", "A", "B", "C", "D", "eigenvalues"):
        assert key in d
    ev = np.array([complex(re, im) for re, im in d["eigenvalues"]])
    np.testing.assert_allclose(np.sort_complex(ev), np.sort_complex(np.linalg.eigvals(np.array(d["A"]))),
                               atol=1e-9)
    control = pytest.importorskip("control")
    sys = control.ss(d["A"], d["B"], d["C"], d["D"])
    np.testing.assert_allclose(np.sort_complex(sys.poles()), np.sort_complex(ev), rtol=1e-9, atol=1e-9)


def test_bad_input_is_refused_with_the_value_named(fmus, tmp_path):
    fmu = fmus[3]
    for args, match in (((math.nan, BETA_REF), "psi_dot_ref = nan"), ((1.0, math.inf), "beta_ref = inf"),
                        ((1.0, math.radians(90)), "beta_ref = 90 deg"), (("fast", 0.1), "'fast'")):
        with pytest.raises(ValueError, match=match):
            trim.trim(fmu, *args)
    with pytest.raises(ValueError, match="theta = 89 deg"):
        trim.trim(fmu, 1.0, BETA_REF, theta=math.radians(89))
    with pytest.raises(trim.NoSteadyTurn, match="psi_dot_ref = 1 rad/s, beta_ref = 15 deg, theta = 60 deg"):
        trim.trim(fmu, 1.0, BETA_REF, theta=math.radians(60))
    with pytest.raises(trim.NoSteadyTurn, match="beta_ref = 89 deg"):
        trim.trim(fmu, 1.0, math.radians(89))
    with pytest.raises(ValueError, match="servo = false"):
        trim.trim(fmu, 1.0, BETA_REF, params={"servo": False})
    with pytest.raises(ValueError, match="unknown parameters k_alpha"):
        trim.trim(fmu, 1.0, BETA_REF, params={"k_alpha": 1.0})
    with pytest.raises(ValueError, match="FMI 3.0"):
        linearize.linearize(fmus[2], "rest")
    with pytest.raises(ValueError, match="'level'"):
        linearize.linearize(fmu, "level")
    out = str(tmp_path / "x.json")
    with pytest.raises(SystemExit) as e:
        cli.main(["trim", "--model", "planar", "--psi-dot-ref", "1", "--beta-ref", "15", "--out", out])
    assert e.value.code == 2
    with pytest.raises(SystemExit, match="beta_ref = 95 deg"):
        cli.main(["trim", "--fmu", str(fmu), "--psi-dot-ref", "1", "--beta-ref", "95", "--out", out])
    with pytest.raises(SystemExit, match="needs --psi-dot-ref"):
        cli.main(["linearize", "--fmu", str(fmu), "--at", "trim", "--out", out])


def test_cli_writes_trim_and_linear_model(free_yoke_fmus, tmp_path, capsys):
    fmu = str(free_yoke_fmus[3])
    assert cli.main(["trim", "--model", "free-yoke", "--fmu", fmu, "--psi-dot-ref", "1", "--beta-ref", "15",
                     "--out", str(tmp_path / "trim.json")]) == 0
    t = json.loads((tmp_path / "trim.json").read_text())
    for key in ("theta", "phi_dot", "turning_radius", "speed", "alpha"):
        assert math.isfinite(t[key])
    assert t["speed"] == pytest.approx(t["turning_radius"] * abs(t["phi_dot"]), rel=1e-12)
    assert cli.main(["linearize", "--fmu", fmu, "--at", "trim", "--psi-dot-ref", "1", "--beta-ref", "15",
                     "--out", str(tmp_path / "lin.json")]) == 0
    lin = json.loads((tmp_path / "lin.json").read_text())
    assert lin["trim"]["theta"] == t["theta"] and "alpha" in lin["x_names"]
    assert "wobble mode" in capsys.readouterr().out


def test_the_manoeuvre_wobbles_about_the_trim(fmu3, model, turn):
    """docs/trim_linearize.md: over whole wobble periods of the circle the paper's robot leans
    and turns as its trim does (0.007 deg, 0.6 % measured); the free yoke, whose undamped
    pitch never settles, turns a third faster than its trim (-12.7 against -9.8 deg/s)."""
    m = trim.manoeuvre(fmu3, turn)
    assert m["periods"][2] >= 10
    rate = m["period_phi_rate"] / turn.phi_dot
    if model.key == "paper":
        assert abs(m["period_mean_theta"] - turn.theta) < math.radians(0.02)
        assert rate == pytest.approx(1.0, abs=0.01)
    else:
        assert rate > 1.2
    # the claims' whole window cuts a period: its mean lean is off by a part of the wobble
    assert abs(m["mean_theta"] - m["period_mean_theta"]) > math.radians(0.03)
