"""The Coulomb floor (model/floor.py, engines/hybrid.py): the free-centre equations reduce to
the rolling model's, and the hybrid model gives the answers that mechanics gives in closed form
(a drop, a landing on a spinning hull, a spinning hull set down), keeps its energy balance
through slides and landings, and equals the rolling floor where nothing slides or lifts."""
from __future__ import annotations

import math

import numpy as np
import pytest

from spherical_robot.engines import ENGINES, hybrid, reference
from spherical_robot.engines.contract import Target
from spherical_robot.errors import InvalidValue
from spherical_robot.model import floor, motors
from spherical_robot.model.floor import FLIGHT, ROLLING, SLIDING
from spherical_robot.model.scenarios import SCENARIOS, Scenario, parameter_defaults

import floor_reference

MODELS = ("paper", "free_yoke")


def _balance(run):
    """energy + friction_work + impact_loss - actuator_work: constant where the books close."""
    return run["energy"] + run["friction_work"] + run["impact_loss"] - run["actuator_work"]


def _random_states(model, count, seed=1):
    law = floor.FloorLaw(model)
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield (law, rng.uniform(-1.2, 1.2, law.n), rng.uniform(-3.0, 3.0, law.n), rng.uniform(-2.0, 2.0, 2))


@pytest.mark.parametrize("model", MODELS)
def test_rolling_on_the_free_centre_is_the_papers_model(model):
    """The free-centre equations with the contact held give the rolling model's u_dot and
    the floor's force G u_dot + h, at random states, torques and (for the free yoke) spring."""
    eqs = reference.Equations(model)
    p = parameter_defaults(model) | {"mu": 0.5, "k_alpha": 3.0, "d_alpha": 0.2}
    for law, q, u, T in _random_states(model, 40):
        M, f = eqs.eq.dynamics(p, q, u)
        rhs = np.array(f)
        rhs[eqs.torque_rows] += T
        u_dot = np.linalg.solve(np.reshape(M, (law.n, law.n)), rhs)
        G, h = eqs.eq.contact(p, q, u)
        F_rolling = np.reshape(G, (3, law.n)) @ u_dot + np.array(h)
        v_dot, F = law.accelerations(ROLLING, p, q, u, T)
        np.testing.assert_allclose(v_dot[floor.CENTRE:], u_dot, rtol=0, atol=1e-12 * np.abs(u_dot).max())
        np.testing.assert_allclose(F, F_rolling, rtol=0, atol=1e-12 * np.abs(F_rolling).max())
        # the centre's acceleration is the rolling velocity's rate, and the contact point stays put
        J, b = law.contact_jacobian(p, q, u)
        np.testing.assert_allclose(J @ v_dot + b, 0.0, atol=1e-11 * np.abs(v_dot).max())
        c = law.rolling_centre_velocity(p, q, u)
        K, V = eqs.eq.energy(p, q, u)
        assert law.energy(p, q, u, c, p["R_s"]) == pytest.approx(K + V, rel=1e-13)


@pytest.mark.parametrize("model", MODELS)
def test_each_mode_keeps_its_constraints_and_friction_law(model):
    p = parameter_defaults(model) | {"mu": 0.4}
    for law, q, u, T in _random_states(model, 20, seed=2):
        v_dot, F = law.accelerations(FLIGHT, p, q, u, T)
        assert not F.any()
        J, b = law.contact_jacobian(p, q, u)
        d = np.array([0.6, -0.8])
        v_dot, F = law.accelerations(SLIDING, p, q, u, T, d)
        assert v_dot[1] == 0.0                                  # on the floor
        assert (J @ v_dot + b)[1] == pytest.approx(0.0, abs=1e-10 * np.abs(v_dot).max())
        np.testing.assert_allclose([F[0], F[2]], -p["mu"] * F[1] * d, rtol=1e-15, atol=1e-15)


def test_a_mode_outside_the_three_is_refused():
    law = floor.FloorLaw("paper")
    p = parameter_defaults("paper")
    with pytest.raises(ValueError, match=r"mode = 7: expected 0 \(rolling\), 1 \(sliding\) or 2 \(flight\)"):
        law.accelerations(7, p, np.zeros(4), np.zeros(4), (0.0, 0.0))


@pytest.mark.parametrize("model", MODELS)
def test_a_dropped_robot_flies_sqrt_2h_over_g_and_lands_losing_m_g_h(model):
    h = 0.05
    p = parameter_defaults(model)
    drop = Scenario("drop", "", 0.3, {"mu": 0.8}, {"Y": p["R_s"] + h}, ())
    run = hybrid.simulate(drop, t_eval=np.linspace(0.0, 0.3, 301), model=model)
    (t_land, before, after, why), = run.info["switches"]
    assert (run.info["start_mode"], before, after, why) == (FLIGHT, FLIGHT, ROLLING, "touchdown")
    assert t_land == pytest.approx(math.sqrt(2 * h / p["g"]), rel=1e-12)
    weight = (p["m_H"] + p["m_Y"] + p["m_P"]) * p["g"]
    assert run["impact_loss"][-1] == pytest.approx(weight * h, rel=1e-12)
    after_landing = run.time > t_land
    assert np.all(run["contact_mode"][after_landing] == ROLLING)
    assert np.abs(run["Y_dot"][after_landing]).max() == 0.0
    np.testing.assert_allclose(run["Y"][after_landing], p["R_s"], rtol=0, atol=0)
    assert run["normal_force"][-1] == pytest.approx(weight, rel=1e-12)
    assert np.ptp(_balance(run)) < 1e-12


def _spin_answer(p, w0, X_dot0):
    """The paper's robot with its hull spinning at psi_dot w0 about the level yoke's axle and
    its centre moving at X_dot0 along X, servo off: the floor's friction is the only
    horizontal force (M X_ddot = F_x) and the only torque on the hull about its centre
    (I_H psi_ddot = R_s F_x); the yoke and pendulum translate with the centre (neither turns
    about z). So the angular momentum about the contact point, I_H w - R_s M X_dot, is kept,
    and the slide ends at w = L / (I_H + M R_s^2), X_dot = -R_s w, after
    M |X_dot_end - X_dot0| / (mu M g) s."""
    I_H = 2.0 / 3.0 * p["m_H"] * p["R_s"] ** 2
    M = p["m_H"] + p["m_Y"] + p["m_P"]
    w_end = (I_H * w0 - p["R_s"] * M * X_dot0) / (I_H + M * p["R_s"] ** 2)
    X_dot_end = -p["R_s"] * w_end
    return w_end, X_dot_end, I_H, M


def test_a_spinning_hull_set_down_slides_then_rolls_as_momentum_about_the_contact_says():
    w0, mu = 10.0, 0.3
    set_down = Scenario("spin", "", 0.5, {"mu": mu}, {"psi_dot": w0, "X_dot": 0.0}, ())
    run = hybrid.simulate(set_down, t_eval=np.linspace(0.0, 0.5, 501))
    p = set_down.with_parameters({})
    w_end, X_dot_end, I_H, M = _spin_answer(p, w0, 0.0)
    (t_stick, before, after, why), = run.info["switches"]
    assert (run.info["start_mode"], before, after, why) == (SLIDING, SLIDING, ROLLING, "stick")
    # the slide's last STICK_LEAD goes in its friction's impulse, which keeps the momentum
    assert t_stick == pytest.approx(abs(X_dot_end) / (mu * p["g"]) - floor.STICK_LEAD, rel=1e-9)
    assert run["psi_dot"][-1] == pytest.approx(w_end, rel=1e-12)
    assert run["X_dot"][-1] == pytest.approx(X_dot_end, rel=1e-12)
    # what the slide dissipated is the kinetic energy it took
    lost = 0.5 * I_H * w0**2 - 0.5 * I_H * w_end**2 - 0.5 * M * X_dot_end**2
    assert run["friction_work"][-1] == pytest.approx(lost, rel=1e-12)
    assert np.ptp(_balance(run)) < 1e-12


def test_a_landing_on_a_spinning_hull_slides_through_the_impulse():
    """Dropped 5 cm with its hull spinning at 20 rad/s: the contact point slides through the
    whole landing (its slip R_s w0 = 3 m/s outlasts what the impulse takes of it), so the
    friction impulse is mu times the normal one, M sqrt(2 g h): X_dot jumps to -mu v and the
    spin by -R_s mu M v / I_H, and the landing takes M g h plus that kinetic energy. The slide
    then ends as the angular momentum about the contact point says."""
    h, w0, mu = 0.05, 20.0, 0.3
    p = parameter_defaults("paper")
    drop = Scenario("spin drop", "", 0.5, {"mu": mu}, {"Y": p["R_s"] + h, "psi_dot": w0}, ())
    run = hybrid.simulate(drop, t_eval=np.linspace(0.0, 0.5, 501))
    p = drop.with_parameters({})
    w_end, X_dot_end, I_H, M = _spin_answer(p, w0, 0.0)
    v = math.sqrt(2 * p["g"] * h)
    w_plus, X_dot_plus = w0 - p["R_s"] * mu * M * v / I_H, -mu * v
    assert p["R_s"] * w_plus + X_dot_plus > 0.0        # still sliding after the impulse
    expected_loss = M * p["g"] * h + 0.5 * I_H * (w0**2 - w_plus**2) - 0.5 * M * X_dot_plus**2
    assert [s[1:] for s in run.info["switches"]] == [(FLIGHT, SLIDING, "touchdown"), (SLIDING, ROLLING, "stick")]
    assert run["impact_loss"][-1] == pytest.approx(expected_loss, rel=1e-12)
    assert run["psi_dot"][-1] == pytest.approx(w_end, rel=1e-12)
    assert np.ptp(_balance(run)) < 1e-12


def test_the_landing_sticks_where_the_cone_holds_it():
    """A slow slip at touchdown stops within the impulse: the contact point rolls at once."""
    law = floor.FloorLaw("paper")
    p = parameter_defaults("paper") | {"mu": 0.8}
    q, u = np.zeros(4), np.array([0.0, 0.0, 0.5, 0.0])
    c = law.rolling_centre_velocity(p, q, u) + np.array([0.01, -1.0, 0.0])
    c_plus, u_plus, P = law.landing(p, q, u, c)
    assert c_plus[1] == 0.0 and P[1] > 0.0
    assert math.hypot(P[0], P[2]) < p["mu"] * P[1]
    np.testing.assert_allclose(law.slip(p, q, u_plus, c_plus), 0.0, atol=1e-15)


@pytest.mark.parametrize("model", MODELS)
def test_slides_that_start_and_stop_on_their_own_keep_the_energy_balance(model):
    """The free scenario (tilted 10 deg, spinning, no torque) on a floor of mu 0.014: rolling
    needs more friction than that every few tenths of a second, so the robot switches from
    rolling to sliding where rolling's friction leaves the cone and back where the slip stops,
    many times; the energy its friction takes is what the books miss."""
    free = SCENARIOS["free"]
    run = hybrid.simulate(free, {"mu": 0.014}, t_eval=np.linspace(0.0, 1.2, 121), model=model)
    whys = [s[3] for s in run.info["switches"]]
    assert whys.count("slip") >= 3 and whys.count("stick") >= 3
    assert run["friction_work"][-1] > 1e-3
    assert np.ptp(_balance(run)) < 1e-9
    sliding = run["contact_mode"] == SLIDING
    assert run.info["start_mode"] == SLIDING and run["slip_speed"][0] == 0.0   # from rest on the floor
    assert np.all(run["slip_speed"][sliding][1:] > 0.0) and np.all(run["slip_speed"][~sliding] < 1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("model, t_end", [("paper", 30.0), ("free_yoke", 8.0)])
def test_where_nothing_slides_or_lifts_the_coulomb_floor_is_the_rolling_floor(model, t_end):
    """The turning manoeuvre with the plausible motors on a floor of mu 100: never off rolling,
    and the states agree with the rolling reference to 1e-9 (measured: 6.5e-11 for the
    paper's model over 30 s, 2.3e-10 for the free yoke's; its test stops after the first
    pendulum step, where its Python takes a second a simulated second)."""
    turning = SCENARIOS["turning"]
    scenario = Scenario(turning.name, "", t_end, turning.parameters, turning.initial, turning.schedule)
    params = {"mu": 100.0} | motors.PLAUSIBLE
    t_eval = np.linspace(0.0, t_end, int(t_end * 20) + 1)
    coulomb = hybrid.simulate(scenario, params, t_eval=t_eval, model=model)
    rolling = reference.simulate(scenario, params, t_eval=t_eval, model=model)
    assert coulomb.info["switches"] == [] and coulomb.info["start_mode"] == ROLLING
    for name in rolling.signals:
        np.testing.assert_allclose(coulomb[name], rolling[name], rtol=0, atol=1e-9, err_msg=name)


#: MuJoCo at the floor's friction, extrapolated to a zero step from its 0.125 and 0.0625 ms runs
#: (its error is first order in the step), against the hybrid model and the rolling reference:
#: the largest difference over the 30 s of heading and wobble [deg] and of X, Z [cm]. Measured:
#: paper 0.0016 deg, 0.0060 deg, 0.0031 cm (the rolling model 0.19 deg); free yoke 0.057 deg,
#: 0.022 deg, 0.15 cm (the rolling model 2.5 deg), where MuJoCo's extrapolation itself moves
#: 0.072 deg from its finest run.
MUJOCO_AGREEMENT = {"paper": (0.005, 0.01, 0.01), "free_yoke": (0.1, 0.05, 0.5)}
ROLLING_OFF = {"paper": 0.1, "free_yoke": 1.0}


@pytest.mark.slow
@floor_reference.GROUP
@pytest.mark.parametrize("model, expected", [
    # (start, switch): the slides at the 0, 5 and 20 s kicks, and the paper's robot's hop at 20 s
    ("paper", [(SLIDING, 0.0), (ROLLING, 0.0182), (SLIDING, 5.0), (ROLLING, 5.0110), (FLIGHT, 20.0),
               (SLIDING, 20.0011), (ROLLING, 20.0113)]),
    ("free_yoke", [(SLIDING, 0.0), (ROLLING, 0.0054), (SLIDING, 5.0), (ROLLING, 5.0107), (SLIDING, 20.0),
                   (ROLLING, 20.0092)]),
])
def test_the_papers_manoeuvre_on_a_real_floor_slides_hops_and_agrees_with_mujoco(model, expected, all_fmus):
    """The ideal servo on a floor of mu 0.8: every pendulum step and the speed loop's start
    kick the contact out of the cone; the paper's robot also leaves the floor for about a
    millisecond at 20 s (where the rolling model's normal force dips to -68 N) and lands
    sliding. The books close to 1e-9 J over it all, and MuJoCo at the same friction follows
    the hybrid model where it leaves the rolling one."""
    from dataclasses import replace

    from spherical_robot.engines import mujoco

    turning = SCENARIOS["turning"]
    run = floor_reference.turning(model)
    got = [(run.info["start_mode"], 0.0)] + [(after, t) for t, _, after, _ in run.info["switches"]]
    assert [m for m, _ in got] == [m for m, _ in expected]
    np.testing.assert_allclose([t for _, t in got], [t for _, t in expected], rtol=0, atol=1e-4)
    assert np.ptp(_balance(run)) < 1e-9
    assert run["friction_work"][-1] > 0.0 and run["impact_loss"][-1] >= 0.0

    base = mujoco.CROSSCHECK_CONTACT[model]
    coarse, fine = (mujoco.simulate_scenario(turning, model=model, sample_dt=0.01,
                                             contact=replace(base, timestep=dt, friction=(0.8, 0.0, 0.0)))
                    for dt in (1.25e-4, 6.25e-5))
    rolling = ENGINES["fmu_cs"](Target(model, fmu=all_fmus[model][3]), turning, {"rtol": 1e-10}, sample_dt=0.01)
    scale = {"phi": math.degrees(1.0), "theta": math.degrees(1.0), "X": 100.0, "Z": 100.0}
    bars = dict(zip(("phi", "theta", "X"), MUJOCO_AGREEMENT[model])) | {"Z": MUJOCO_AGREEMENT[model][2]}
    for name, bar in bars.items():
        zero_step = 2.0 * fine[name] - coarse[name]
        diff = scale[name] * np.abs(run[name] - zero_step).max()
        assert diff < bar, f"{model}: the hybrid model's {name} is {diff:.3g} from MuJoCo's, expected < {bar}"
    heading_off = math.degrees(np.abs(rolling["phi"] - (2.0 * fine["phi"] - coarse["phi"])).max())
    assert heading_off > ROLLING_OFF[model]     # what the rolling floor cannot follow


def test_the_coulomb_floor_refuses_what_it_cannot_run():
    with pytest.raises(InvalidValue, match=r"mu = 0.0: expected the floor's friction coefficient, a finite number > 0"):
        hybrid.simulate(SCENARIOS["straight"], {"mu": 0.0})
    with pytest.raises(InvalidValue, match=r"Y = 0.1: expected a start height >= R_s = 0.15 m"):
        hybrid.simulate(Scenario("low", "", 1.0, {"mu": 0.5}, {"Y": 0.1}, ()))


@pytest.mark.parametrize("model", MODELS)
def test_the_free_centre_jacobian_is_the_derivative_of_the_free_centre_dynamics(model):
    """sr_eq_free_dynamics_jacobian (what the FMU's implicit solver will need on the Coulomb
    floor): dM_c/dq, df_c/dq and df_c/du against central differences at random states."""
    eq = floor.FloorLaw(model).eq
    p = parameter_defaults(model) | {"k_alpha": 3.0, "d_alpha": 0.2}
    for law, q, u, _ in _random_states(model, 10, seed=3):
        m, n = law.m, law.n
        dM, df_dq, df_du = (np.asarray(a) for a in eq.free_dynamics_jacobian(p, q, u))
        dM, df_dq, df_du = dM.reshape(n, m, m), df_dq.reshape(m, n), df_du.reshape(m, n)
        for k in range(n):
            e = np.zeros(n)
            e[k] = h = 1e-6
            (Mp, fp), (Mm, fm) = eq.free_dynamics(p, q + e, u), eq.free_dynamics(p, q - e, u)
            np.testing.assert_allclose(dM[k], (np.reshape(Mp, (m, m)) - np.reshape(Mm, (m, m))) / (2 * h),
                                       rtol=1e-6, atol=1e-8)
            np.testing.assert_allclose(df_dq[:, k], (np.array(fp) - np.array(fm)) / (2 * h), rtol=1e-6, atol=1e-7)
            (_, fp), (_, fm) = eq.free_dynamics(p, q, u + e), eq.free_dynamics(p, q, u - e)
            np.testing.assert_allclose(df_du[:, k], (np.array(fp) - np.array(fm)) / (2 * h), rtol=1e-6, atol=1e-7)
