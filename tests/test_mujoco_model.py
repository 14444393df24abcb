"""Checks of the MuJoCo engine of the cross-check (validation/engines/mujoco/).

Run:  .venv/bin/python -m pytest tests/test_mujoco_model.py -s   (-s prints the numbers)
Where a check needs the paper's model with ideal rolling as its reference, that
is the FMU (test_agreement.py: the scipy reference's trajectory to 1e-6 rad).
"""
from __future__ import annotations

import math
from dataclasses import replace

import mujoco
import numpy as np
import pytest

from spherical_robot.model import equations, scenarios
from spherical_robot.engines import fmu as fmu_engine, mujoco as ms, reference
from spherical_robot.engines.mujoco import ContactSettings, RobotParameters, build_model, simulate
from spherical_robot.model.rotations import rot_x, rot_y, rot_z

P = RobotParameters()
# The 0.1 ms step these checks were written at, ten times finer than the
# cross-check's default: the bars below are the soft contact's error there.
FINE = ContactSettings(timestep=1e-4)
TURNING_INPUTS = scenarios.TURNING.schedule


def _report(msg: str) -> None:
    print("\n[mujoco-check] " + msg)


def _interp_zero_crossings(t, x):
    i = np.where((x[:-1] < 0.0) & (x[1:] >= 0.0))[0]
    return t[i] - x[i] * (t[i + 1] - t[i]) / (x[i + 1] - x[i])


# ---------------------------------------------------------------------------
# model structure
# ---------------------------------------------------------------------------

def test_joint_names_and_only_hull_collides():
    for model in ("paper", "free_yoke"):
        m = build_model(P, model)
        names = {m.joint(i).name for i in range(m.njnt)}
        expected = {"psi", "beta"} | ({"X", "Y", "Z", "phi", "theta"} if model == "paper" else {"hull_free"})
        assert names == expected
        colliding = [m.geom(i).name for i in range(m.ngeom)
                     if m.geom_contype[i] or m.geom_conaffinity[i]]
        assert sorted(colliding) == ["floor", "hull"]
        assert all(m.geom_condim[m.geom(n).id] == 3 for n in colliding)
        np.testing.assert_allclose(m.opt.gravity, [0.0, -P.g, 0.0])


def _assert_bodies_at(d, RY, psi, beta, centre):
    """MuJoCo's bodies where the model's matrices put them, to 1e-12: yoke G_R_Y = RY, hull
    G_R_Y R_Z(psi), pendulum G_R_Y R_X(beta) with its centre of mass at centre + G_R_P (0, -R_p, 0)."""
    np.testing.assert_allclose(d.body("yoke").xmat.reshape(3, 3), RY, atol=1e-12)
    np.testing.assert_allclose(d.body("hull").xmat.reshape(3, 3), RY @ rot_z(psi), atol=1e-12)
    np.testing.assert_allclose(d.body("pendulum").xmat.reshape(3, 3), RY @ rot_x(beta), atol=1e-12)
    np.testing.assert_allclose(d.body("hull").xpos, centre, atol=1e-12)
    np.testing.assert_allclose(d.body("pendulum").xipos,
                               np.array(centre) + RY @ rot_x(beta) @ [0.0, -P.R_p, 0.0], atol=1e-12)


def test_equivalent_kinematics_are_the_papers():
    """MuJoCo composes phi then theta as G_R_Y = R_Y(phi) R_X(theta) (not R_X R_Y),
    hull = G_R_Y R_Z(psi), pendulum = G_R_Y R_X(beta), COM at centre + G_R_P (0,-R_p,0),
    and the hinge qpos ARE the paper's angles."""
    m = build_model(P, "paper")
    d = mujoco.MjData(m)
    rng = np.random.default_rng(1)
    for _ in range(20):
        X, Y, Z = rng.uniform(-1, 1), P.R_s + rng.uniform(-1e-3, 1e-3), rng.uniform(-1, 1)
        phi, th, psi, be = rng.uniform(-3, 3, 4)
        for n, v in zip(("X", "Y", "Z", "phi", "theta", "psi", "beta"), (X, Y, Z, phi, th, psi, be)):
            d.qpos[m.joint(n).qposadr[0]] = v
        mujoco.mj_forward(m, d)
        RY = rot_y(phi) @ rot_x(th)
        _assert_bodies_at(d, RY, psi, be, (X, Y, Z))
    # the other order would be wrong: make sure the test can tell
    assert np.abs(rot_y(0.7) @ rot_x(-0.4) - rot_x(-0.4) @ rot_y(0.7)).max() > 0.1


def test_equivalent_velocities_are_paper_rates():
    """Hull angular velocity from MuJoCo == omega of G_R_H = R_Y(phi)R_X(theta)R_Z(psi)
    for the hinge velocities (paper's eq. for H_omega_H, expressed in H)."""
    m = build_model(P, "paper")
    d = mujoco.MjData(m)
    phi, th, psi, be = 0.4, -0.3, 1.2, 0.2
    phid, thd, psid, bed = 0.7, -0.5, 2.0, 0.3
    for n, v in zip(("phi", "theta", "psi", "beta"), (phi, th, psi, be)):
        d.qpos[m.joint(n).qposadr[0]] = v
    for n, v in zip(("phi", "theta", "psi", "beta"), (phid, thd, psid, bed)):
        d.qvel[m.joint(n).dofadr[0]] = v
    mujoco.mj_forward(m, d)
    res = np.zeros(6)
    mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, m.body("hull").id, res, 1)   # local frame
    w_paper = np.array([thd * math.cos(psi) + phid * math.cos(th) * math.sin(psi),
                        phid * math.cos(psi) * math.cos(th) - thd * math.sin(psi),
                        psid - phid * math.sin(th)])
    np.testing.assert_allclose(res[:3], w_paper, atol=1e-12)
    mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, m.body("pendulum").id, res, 1)
    w_p = np.array([bed + thd, phid * math.cos(be + th), -phid * math.sin(be + th)])
    np.testing.assert_allclose(res[:3], w_p, atol=1e-12)


def test_build_model_overwrites_every_parameter():
    p = RobotParameters(m_H=1.1, m_Y=0.7, m_P=0.3, R_s=0.21, R_p=0.05, g=9.0,
                        k_psi_dot=7.0, k_beta=11.0, d_beta=3.0)
    c = ContactSettings(timestep=5e-4, cone="pyramidal", impratio=3.0, noslip_iterations=4,
                        solref=(0.003, 0.9), solimp=(0.8, 0.9, 0.002, 0.4, 3.0),
                        friction=(2.0, 0.01, 0.001), integrator="implicitfast")
    for model in ("paper", "free_yoke"):
        m = build_model(p, model, c)
        b = lambda n: m.body(n).id
        np.testing.assert_allclose(m.body_mass[[b("hull"), b("yoke"), b("pendulum")]], [1.1, 0.7, 0.3])
        np.testing.assert_allclose(m.body_inertia[b("hull")], [2 / 3 * 1.1 * 0.21**2] * 3)
        np.testing.assert_allclose(m.body_inertia[b("yoke")], np.array([0.25, 0.5, 0.25]) * 0.7 * 0.21**2)
        a = 0.3 * 0.05**2
        np.testing.assert_allclose(m.body_inertia[b("pendulum")], [a / 3, ms.PENDULUM_AXIAL_INERTIA_EPS * a, a / 3])
        np.testing.assert_allclose(m.body_ipos[b("pendulum")], [0.0, -0.05, 0.0])
        np.testing.assert_allclose(m.body_ipos[[b("hull"), b("yoke")]], 0.0)
        np.testing.assert_allclose(m.geom_size[m.geom("hull").id, 0], 0.21)
        np.testing.assert_allclose(m.opt.gravity, [0, -9.0, 0])
        assert m.opt.timestep == 5e-4 and m.opt.impratio == 3.0 and m.opt.noslip_iterations == 4
        assert m.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL
        assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        for g in ("hull", "floor"):
            gid = m.geom(g).id
            np.testing.assert_allclose(m.geom_friction[gid], [2.0, 0.01, 0.001])
            np.testing.assert_allclose(m.geom_solref[gid], [0.003, 0.9])
            np.testing.assert_allclose(m.geom_solimp[gid], [0.8, 0.9, 0.002, 0.4, 3.0])
        av, ab = m.actuator("psi_dot_servo").id, m.actuator("beta_servo").id
        np.testing.assert_allclose([m.actuator_gainprm[av, 0], m.actuator_biasprm[av, 2]], [7.0, -7.0])
        np.testing.assert_allclose(m.actuator_gainprm[ab, 0], 11.0)
        np.testing.assert_allclose(m.actuator_biasprm[ab, :3], [0.0, -11.0, -3.0])
        assert not m.actuator_ctrllimited.any() and not m.actuator_forcelimited.any()
    d = mujoco.MjData(m := build_model(p, "paper", c))
    mujoco.mj_forward(m, d)
    assert abs(d.body("hull").xpos[1] - 0.21) < 1e-12   # qpos0(Y) = R_s


def test_zero_pendulum_inertia_is_rejected_hence_epsilon():
    spec = mujoco.MjSpec.from_file(str(ms.MODEL_FILES["paper"]))
    spec.body("pendulum").inertia = [0.0027, 0.0, 0.0027]
    with pytest.raises(Exception):
        spec.compile()


def test_initial_state_and_angle_extraction():
    init = dict(phi=0.5, theta=-0.2, psi=0.8, beta=0.1, X=0.3, Z=-0.4,
                phi_dot=0.3, theta_dot=-0.4, psi_dot=2.0, beta_dot=0.5)
    pitch = dict(alpha=-0.35, alpha_dot=0.7)
    for model, start in (("paper", init), ("free_yoke", init), ("free_yoke", {**init, **pitch})):
        r = simulate(P, 0.0, None, servo=False, initial=start, model=model, contact=FINE)
        for k, v in start.items():
            assert abs(r[k][0] - v) < 1e-9, (model, k, r[k][0], v)
        if model == "free_yoke":
            assert abs(r["alpha"][0] - start.get("alpha", 0.0)) < 1e-12
        # rolling at t = 0: X_dot = -R_s w_z, Z_dot = R_s w_x of the hull (the paper's
        # constraint equations; the free-yoke model's hull turns at alpha_dot + psi_dot)
        phi, th, thd = start["phi"], start["theta"], start["theta_dot"]
        spin = start["psi_dot"] + start.get("alpha_dot", 0.0)
        assert abs(r["X_dot"][0] - P.R_s * (thd * math.sin(phi) - spin * math.cos(phi) * math.cos(th))) < 1e-9
        assert abs(r["Z_dot"][0] - P.R_s * (thd * math.cos(phi) + spin * math.sin(phi) * math.cos(th))) < 1e-9
        assert r["slip_speed"][0] < 1e-6     # (contact point sits pen/2 below R_s)
    R = rot_y(0.3) @ rot_x(-0.7) @ rot_z(1.1)
    np.testing.assert_allclose(ms.yxz_angles(R), (0.3, -0.7, 1.1), atol=1e-12)
    with pytest.raises(ValueError, match="alpha"):     # the paper's model has no yoke pitch
        simulate(P, 0.0, None, initial=pitch, model="paper", contact=FINE)


def _generator(axis: int) -> np.ndarray:
    """K with d/da R_axis(a) = R_axis(a) K."""
    K = np.zeros((3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    K[i, j], K[j, i] = -1.0, 1.0
    return K


def _omega(chain, rates) -> np.ndarray:
    """World angular velocity of R = prod rot_i(a_i) for the rates of the a_i:
    vee(R_dot R^T), R_dot by the product rule (independent of the engine's formulas)."""
    rot = {0: rot_x, 1: rot_y, 2: rot_z}
    mats = [rot[axis](a) for axis, a in chain]
    R = np.linalg.multi_dot(mats + [np.eye(3)])
    R_dot = np.zeros((3, 3))
    for k, ((axis, _), rate) in enumerate(zip(chain, rates)):
        R_dot += rate * np.linalg.multi_dot(mats[:k + 1] + [_generator(axis)] + mats[k + 1:] + [np.eye(3)])
    W = R_dot @ R.T
    return np.array([W[2, 1], W[0, 2], W[1, 0]])


def test_free_yoke_kinematics_are_the_fmus():
    """The free-yoke MJCF's joint layout gives the FMU's rotations: with the hull's free
    joint at G_R_H = G_R_Y R_Z(psi) and the hinges at psi, beta, the yoke is
    G_R_Y = R_Y(phi) R_X(theta) R_Z(alpha) and the pendulum G_R_Y R_X(beta); the
    extraction returns the FMU's angles and rates; the body velocities are those of the
    FMU's rotation matrices; all to 1e-12."""
    m = build_model(P, "free_yoke")
    d = mujoco.MjData(m)
    q_free, v_free = m.joint("hull_free").qposadr[0], m.joint("hull_free").dofadr[0]
    rng = np.random.default_rng(2)
    for _ in range(20):
        X, Y, Z = rng.uniform(-1, 1), P.R_s + rng.uniform(-1e-3, 1e-3), rng.uniform(-1, 1)
        phi, psi, alpha, be = rng.uniform(-3, 3, 4)
        th = rng.uniform(-1.4, 1.4)
        RY = rot_y(phi) @ rot_x(th) @ rot_z(alpha)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, (RY @ rot_z(psi)).ravel())
        d.qpos[q_free:q_free + 7] = [X, Y, Z, *quat]
        d.qpos[m.joint("psi").qposadr[0]] = psi
        d.qpos[m.joint("beta").qposadr[0]] = be
        mujoco.mj_forward(m, d)
        _assert_bodies_at(d, RY, psi, be, (X, Y, Z))
        np.testing.assert_allclose(ms.yxz_angles(d.body("yoke").xmat.reshape(3, 3)), (phi, th, alpha), atol=1e-12)
        # velocities: the engine's start state from the FMU's rates, against vee(R_dot R^T)
        rates = dict(zip(("phi_dot", "theta_dot", "alpha_dot", "psi_dot", "beta_dot"), rng.uniform(-2, 2, 5)))
        ms.initialize(m, d, P, "free_yoke", dict(phi=phi, theta=th, alpha=alpha, psi=psi, beta=be, **rates),
                      settle_height=False)
        phid, thd, ad, psid, bed = rates.values()
        yoke = [(1, phi), (0, th), (2, alpha)]
        expect = {"yoke": _omega(yoke, (phid, thd, ad)),
                  "hull": _omega(yoke + [(2, psi)], (phid, thd, ad, psid)),
                  "pendulum": _omega(yoke + [(0, be)], (phid, thd, ad, bed))}
        res = np.zeros(6)
        for body, w in expect.items():
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, m.body(body).id, res, 0)
            np.testing.assert_allclose(res[:3], w, atol=1e-12, err_msg=body)
        np.testing.assert_allclose(ms.yxz_rates(phi, th, expect["yoke"]), (phid, thd, ad), atol=1e-12)
        # rolling, as the issue defines it: X_dot = -R_s w_z, Z_dot = R_s w_x of the hull
        np.testing.assert_allclose(d.qvel[v_free:v_free + 3:2], P.R_s * np.array([-expect["hull"][2], expect["hull"][0]]),
                                   atol=1e-12)
    # the yoke's other orders would be wrong: make sure the test can tell
    assert np.abs(rot_y(0.7) @ rot_x(-0.4) @ rot_z(1.0) - rot_y(0.7) @ rot_z(1.0) @ rot_x(-0.4)).max() > 0.1


def test_yoke_pitch_torque_is_the_fmus_generalised_force_on_alpha():
    """The torque Q n (n = yoke_pitch_axis) on the yoke does virtual work Q on alpha and
    none on phi, theta, psi, beta: MuJoCo's generalised force of it, against the
    MuJoCo velocity of each FMU rate alone."""
    m = build_model(P, "free_yoke")
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    rate_names = equations.of("free_yoke").RATES
    for _ in range(10):
        angles = dict(zip(("phi", "theta", "alpha", "psi", "beta"), (*rng.uniform(-3, 3, 1), rng.uniform(-1.4, 1.4),
                                                                   *rng.uniform(-3, 3, 3))))
        ms.initialize(m, d, P, "free_yoke", angles, settle_height=False)
        R = d.body("yoke").xmat.reshape(3, 3)
        n = np.array(ms.yoke_pitch_axis(R[0, 2], R[2, 2]))
        qfrc = np.zeros(m.nv)
        mujoco.mj_applyFT(m, d, np.zeros(3), 0.7 * n, d.body("yoke").xipos, m.body("yoke").id, qfrc)
        for name in rate_names:
            ms.initialize(m, d, P, "free_yoke", {**angles, name: 1.0}, settle_height=False)
            power = float(qfrc @ d.qvel)
            assert abs(power - (0.7 if name == "alpha_dot" else 0.0)) < 1e-12, (name, power)


# ---------------------------------------------------------------------------
# dynamics checks
# ---------------------------------------------------------------------------

def test_rolling_from_rest_constant_torque():
    """Servo off, T_s constant, T_p = 0 (the pendulum is not excited by rolling about z):
    psi_ddot = T_s / ((2/3 m_H + m_H + m_Y + m_P) R_s^2) and X_dot = -R_s psi_dot."""
    Ts = 0.05
    expect = Ts / ((2 / 3 * P.m_H + P.m_total) * P.R_s**2)
    r = simulate(P, 0.5, {"T_s": Ts}, servo=False, sample_dt=0.01, contact=FINE)
    t = r.time
    acc0 = r["psi_dot"][1] / t[1]
    acc_fit = np.polyfit(t, r["psi_dot"], 1)[0]
    rel = r["X_dot"][1:] / (-P.R_s * r["psi_dot"][1:])
    _report(f"rolling: psi_ddot(0..10ms) = {acc0:.6f}, fit 0..0.5 s = {acc_fit:.6f}, paper {expect:.6f} "
            f"(rel err {acc0 / expect - 1:+.2e}); X_dot/(-R psi_dot) in [{rel.min():.6f}, {rel.max():.6f}]; "
            f"max |phi|,|theta| = {np.abs(r['phi']).max():.1e}, {np.abs(r['theta']).max():.1e}; "
            f"max slip {r['slip_speed_max'].max():.1e} m/s")
    assert abs(acc0 / expect - 1) < 0.02
    assert abs(acc_fit / expect - 1) < 0.02
    assert np.all(np.abs(rel - 1) < 1e-3)
    assert np.abs(r["phi"]).max() < 1e-9 and np.abs(r["theta"]).max() < 1e-9
    assert np.abs(r["Z_dot"]).max() < 1e-9
    # the same with the servo on and k_psi_dot = 0 (the pendulum held by the beta servo)
    r2 = simulate(replace(P, k_psi_dot=0.0), 0.1, {"T_s": Ts}, servo=True, sample_dt=0.01,
                  contact=FINE)
    assert abs(r2["psi_dot"][1] / r2.time[1] / expect - 1) < 0.02


def test_free_yoke_rolling_initial_acceleration():
    """Free yoke at rest, T_s on hull vs yoke: planar 2-DOF (hull roll angle, yoke pitch)
    with M = [[I_H + m R^2, -m_P R R_p], [-m_P R R_p, I_Yz + I_Pz + m_P R_p^2]], Q = T_s (1, -1)."""
    Ts = 0.05
    R, Rp = P.R_s, P.R_p
    M = np.array([[2 / 3 * P.m_H * R**2 + P.m_total * R**2, -P.m_P * R * Rp],
                  [-P.m_P * R * Rp, 0.25 * P.m_Y * R**2 + P.m_P * Rp**2 / 3 + P.m_P * Rp**2]])
    acc = np.linalg.solve(M, [Ts, -Ts])
    expect_rel = acc[0] - acc[1]
    r = simulate(P, 0.002, {"T_s": Ts}, servo=False, model="free_yoke", sample_dt=0.001,
                 contact=FINE)
    got = r["psi_dot"][1] / r.time[1]
    _report(f"free yoke: psi_rel_ddot(0) = {got:.4f} vs planar model {expect_rel:.4f}; "
            f"yoke pitch accel {r['alpha_dot'][1] / r.time[1]:.4f} vs {acc[1]:.4f}")
    assert abs(got / expect_rel - 1) < 0.01
    assert abs(r["alpha_dot"][1] / r.time[1] / acc[1] - 1) < 0.01


def test_free_yoke_pitch_oscillation_with_spring_and_damper():
    """Zero torques, at rest but for the yoke pitch: the yoke and pendulum swing about the
    drive axis while the hull rolls under them (docs/free_yoke.md), with the yoke-pitch
    spring and damper  J_eff alpha_ddot + d_alpha alpha_dot + (m_P g R_p + k_alpha) alpha = 0,
    J_eff = J - (m_P R_p R_s)^2 / A: MuJoCo's frequency and decay rate at the cross-check's
    contact setting, and without the spring (the analytic 9.5528 rad/s)."""
    J = 0.25 * P.m_Y * P.R_s**2 + 4 / 3 * P.m_P * P.R_p**2
    A = (5 / 3 * P.m_H + P.m_Y + P.m_P) * P.R_s**2
    J_eff = J - (P.m_P * P.R_p * P.R_s)**2 / A
    for k, d in ((0.0, 0.0), (0.5, 0.01)):
        r = simulate(replace(P, k_alpha=k, d_alpha=d), 4.0, None, servo=False, model="free_yoke",
                     initial={"alpha": math.radians(1.0)}, sample_dt=0.001)
        sigma = d / (2 * J_eff)
        omega = math.sqrt((P.m_P * P.g * P.R_p + k) / J_eff - sigma**2)
        w = 2 * math.pi / np.diff(_interp_zero_crossings(r.time, r["alpha"])).mean()
        a = r["alpha"]
        peaks = np.where((a[1:-1] > a[:-2]) & (a[1:-1] >= a[2:]))[0] + 1
        decay = -np.polyfit(r.time[peaks], np.log(a[peaks]), 1)[0]
        _report(f"yoke pitch, k_alpha {k}, d_alpha {d}: omega {w:.5f} vs {omega:.5f} rad/s, "
                f"decay {decay:.5f} vs {sigma:.5f} 1/s")
        assert abs(w / omega - 1) < 1e-3
        assert abs(decay - sigma) < 5e-3 * max(sigma, 1.0)


def test_an_unstable_simulation_is_an_error(tmp_path, monkeypatch):
    """The yoke-pitch damper is explicit: far too large a d_alpha for the step makes
    MuJoCo reset its state, which simulate reports instead of returning the reset run."""
    monkeypatch.chdir(tmp_path)      # MuJoCo logs the warning to MUJOCO_LOG.TXT in the working folder
    sc = scenarios.Scenario("turning, 6 s", "", 6.0, scenarios.TURNING.parameters, {}, scenarios.TURNING.schedule)
    with pytest.raises(RuntimeError, match="unstable"):
        ms.simulate_scenario(sc, {"d_alpha": 60.0}, model="free_yoke")
    assert np.isfinite(ms.simulate_scenario(sc, {"d_alpha": 30.0}, model="free_yoke")["alpha"]).all()


def test_rocking_frequency():
    """beta held by the servo, theta0 = 2 deg: omega^2 = m_P g R_p / I_contact."""
    Ic = (2 / 3 * P.m_H * P.R_s**2 + 0.25 * P.m_Y * P.R_s**2 + P.m_P * P.R_p**2 / 3
          + (P.m_H + P.m_Y) * P.R_s**2 + P.m_P * (P.R_s - P.R_p)**2)
    w_expect = math.sqrt(P.m_P * P.g * P.R_p / Ic)
    r = simulate(P, 4.0, None, servo=True, initial={"theta": math.radians(2.0)}, sample_dt=0.001,
                 contact=ContactSettings(timestep=1e-4))
    zc = _interp_zero_crossings(r.time, r["theta"])
    w = 2 * math.pi / np.diff(zc).mean()
    amp = np.abs(r["theta"]).max()
    _report(f"rocking: omega = {w:.5f} rad/s vs formula {w_expect:.5f} ({w / w_expect - 1:+.2e}); "
            f"amplitude {math.degrees(amp):.4f} deg after 4 s; max |beta| {np.abs(r['beta']).max():.1e} rad; "
            f"max slip {r['slip_speed_max'].max():.1e} m/s")
    assert abs(w / w_expect - 1) < 0.01
    assert abs(math.degrees(amp) - 2.0) < 0.01
    # the free-yoke model: the yoke may pitch, but nothing pitches it here
    rf = simulate(P, 4.0, None, servo=True, initial={"theta": math.radians(2.0)}, sample_dt=0.001,
                  model="free_yoke", contact=ContactSettings(timestep=1e-4))
    wf = 2 * math.pi / np.diff(_interp_zero_crossings(rf.time, rf["theta"])).mean()
    assert abs(wf / w_expect - 1) < 0.01


def paper_model(fmu_path, scenario):
    """The scenario through the FMU: the paper's model, with ideal rolling."""
    return fmu_engine.simulate_cs(fmu_path, scenario, step=0.01, rtol=1e-10)


@pytest.fixture(scope="module")
def free_motion(fmu3):
    init = {"theta": math.radians(10.0), "psi_dot": 5.0, "phi_dot": 0.5}
    ideal = paper_model(fmu3, scenarios.Scenario("free motion", "", 5.0, {"servo": False}, init))
    runs = {(v, dt): simulate(P, 5.0, None, servo=False, initial=init, model=v,
                              contact=ContactSettings(timestep=dt))
            for v in ("paper", "free_yoke") for dt in (2e-4, 1e-4)}
    return ideal, runs


def test_free_motion_energy_and_slip(free_motion):
    ideal, runs = free_motion
    K0 = ideal["energy"][0] - P.m_P * P.g * (-P.R_p * math.cos(math.radians(10.0)))
    lines = [f"ideal (FMU): energy drift {ideal['energy'][-1] - ideal['energy'][0]:+.1e} J, "
             f"phi(5) {math.degrees(ideal['phi'][-1]):.4f}, theta(5) {math.degrees(ideal['theta'][-1]):.4f} deg"]
    for (v, dt), r in runs.items():
        dE = r["energy_full"] - r["energy_full"][0]
        lines.append(f"{v:10s} dt {dt:.0e}: dE(5 s) {dE[-1]:+.2e} J (max |dE| {np.abs(dE).max():.1e}, K0 {K0:.3f} J), "
                     f"slip max {r['slip_speed_max'].max():.1e} m/s, phi(5) {math.degrees(r['phi'][-1]):.4f}, "
                     f"theta(5) {math.degrees(r['theta'][-1]):.4f}, |yoke pitch| max "
                     f"{math.degrees(np.abs(r.get('alpha', 0.0)).max()):.3f} deg, wall {r.info['wall_time_s']:.2f} s")
        assert np.abs(dE).max() < 2e-3 * K0
        assert r["contact_lost_steps"].sum() == 0
        if v == "paper":
            assert r["slip_speed_max"].max() < 1e-3
            # converging towards the ideal-rolling solution
            assert abs(math.degrees(r["phi"][-1] - ideal["phi"][-1])) < 0.05
            assert abs(math.degrees(r["theta"][-1] - ideal["theta"][-1])) < 0.05
        else:
            assert r["slip_speed_max"].max() < 1e-6
    _report("free motion (theta0 10 deg, psi_dot0 5, phi_dot0 0.5, zero torques, 5 s):\n  " + "\n  ".join(lines))
    assert abs(ideal["energy"][-1] - ideal["energy"][0]) < 1e-8
    # first-order convergence of the equivalent model's error
    e2 = abs(runs[("paper", 2e-4)]["phi"][-1] - ideal["phi"][-1])
    e1 = abs(runs[("paper", 1e-4)]["phi"][-1] - ideal["phi"][-1])
    assert e1 < 0.7 * e2


def normal_force_needed(run, k):
    """The floor's normal force [N] that ideal rolling needs at sample k of a
    turning manoeuvre of the paper's model, with the inputs of that time on.
    The centre stays at height R_s and the hull's and yoke's centres of mass
    are there, so N - m g = m_P d2/dt2 (-R_p cos(theta + beta)); the
    accelerations are the generated equations' (engines.reference)."""
    sc = scenarios.TURNING
    x = np.array([run[name][k] for name in scenarios.STATE_NAMES])
    dx = dict(zip(scenarios.STATE_NAMES, reference.Equations().derivatives(x, sc.with_parameters({}), sc.inputs_at(run.time[k]))))
    a = run["theta"][k] + run["beta"][k]
    a_dot = run["theta_dot"][k] + run["beta_dot"][k]
    a_ddot = dx["theta_dot"] + dx["beta_dot"]
    return P.m_total * P.g + P.m_P * P.R_p * (math.cos(a) * a_dot**2 + math.sin(a) * a_ddot)


# the tests of the turning runs: one xdist worker runs them (the runs once)
TURNING_RUNS = pytest.mark.xdist_group("mujoco-turning")


@pytest.fixture(scope="module")
def turning(fmu3):
    ideal = paper_model(fmu3, scenarios.TURNING)
    default = simulate(P, 30.0, TURNING_INPUTS, contact=FINE)
    mj_default = simulate(P, 30.0, TURNING_INPUTS, contact=ContactSettings.mujoco_default())
    free = simulate(P, 30.0, TURNING_INPUTS, model="free_yoke", contact=FINE)
    return ideal, default, mj_default, free


@pytest.mark.slow
@TURNING_RUNS
def test_turning_manoeuvre(turning):
    ideal, r, mjd, free = turning
    idx = [int(round(t / 0.01)) for t in (5, 10, 20, 30)]
    deg = lambda a: np.round(np.degrees(a[idx]), 3).tolist()
    t = r.time
    pre = t < 20.0 - 1e-9
    e_phi = np.degrees(np.abs(r["phi"] - ideal["phi"]))
    e_th = np.degrees(np.abs(r["theta"] - ideal["theta"]))
    quiet = (t > 0.5) & ((t < 5) | (t > 5.5)) & ((t < 20) | (t > 20.5))
    pull = normal_force_needed(ideal, idx[2])
    _report("turning manoeuvre (phi, theta in deg at t = 5, 10, 20, 30 s):\n"
            f"  ideal rolling   phi {deg(ideal['phi'])} theta {deg(ideal['theta'])}; normal force "
            f"needed right after the step back at 20 s {pull:.1f} N (tensile!)\n"
            f"  MuJoCo 0.1 ms   phi {deg(r['phi'])} theta {deg(r['theta'])}; max |dphi| <20 s {e_phi[pre].max():.4f}, "
            f"all {e_phi.max():.4f}; max |dtheta| <20 s {e_th[pre].max():.4f}, all {e_th.max():.4f}; "
            f"slip quiet {r['slip_speed_max'][quiet].max():.1e}, max {r['slip_speed_max'].max():.1e} m/s; "
            f"contact lost {r['contact_lost_steps'].sum()} steps; wall {r.info['wall_time_s']:.2f} s\n"
            f"  MuJoCo default  phi {deg(mjd['phi'])} theta {deg(mjd['theta'])}; slip max "
            f"{mjd['slip_speed_max'].max():.2f} m/s; wall {mjd.info['wall_time_s']:.2f} s\n"
            f"  free yoke       phi {deg(free['phi'])} theta {deg(free['theta'])} yoke pitch "
            f"{deg(free['alpha'])}; slip max {free['slip_speed_max'].max():.1e}; wall {free.info['wall_time_s']:.2f} s")
    # the fine contact reproduces ideal rolling before the lift-off at t = 20 s ...
    assert e_phi[pre].max() < 0.02 and e_th[pre].max() < 0.02
    # ... and stay within 0.1 deg afterwards (the paper's bilateral contact needs a
    # tensile normal force right after the beta step at 20 s; MuJoCo's ball hops ~1.4 ms)
    assert e_phi.max() < 0.1 and e_th.max() < 0.1
    assert pull < 0.0
    assert r["slip_speed_max"][quiet].max() < 2e-5
    # turning direction with the stated conventions: beta = +15 deg, psi_dot = +1 -> phi decreases
    assert r["phi"][idx[2]] < -2.0 and ideal["phi"][idx[2]] < -2.0
    # MuJoCo's out-of-the-box contact creeps by tens of degrees of heading
    assert abs(math.degrees(mjd["phi"][idx[2]] - ideal["phi"][idx[2]])) > 10.0
    # the physical (free-yoke) model turns noticeably more
    assert abs(free["phi"][idx[2]]) > abs(r["phi"][idx[2]]) + math.radians(10)


@pytest.mark.slow
@TURNING_RUNS
def test_servo_law_reproduced(turning):
    """MuJoCo's motor torques are each FMU's servo law (the generated equations), the
    free-yoke model's with its exact gravity feed-forward, which the paper's
    m_P g R_p sin(theta + beta) is not."""
    _, r, _, free = turning
    inputs = {name: np.array([scenarios.TURNING.inputs_at(t)[name] for t in r.time]) for name in scenarios.INPUT_NAMES}
    for model, s in (("paper", r), ("free_yoke", free)):
        eq = equations.of(model)
        Ts, Tp = eq.servo(vars(P), inputs, [s[n] for n in eq.ANGLES], [s[n] for n in eq.RATES])
        np.testing.assert_allclose(s["T_s_applied"], Ts, atol=1e-9)
        np.testing.assert_allclose(s["T_p_applied"], Tp, atol=1e-9)
    paper_feed_forward = P.m_P * P.g * P.R_p * np.sin(free["theta"] + free["beta"])
    exact = eq.gravity_feedforward(vars(P), [free[n] for n in eq.ANGLES])      # eq: the free-yoke model's
    assert np.abs(exact - paper_feed_forward).max() > 1e-3
    # servo tracking: psi_dot -> 1, beta -> 15 deg during the turn
    i10 = int(round(10 / 0.01))
    assert abs(r["psi_dot"][i10] - 1.0) < 1e-3
    assert abs(math.degrees(r["beta"][i10]) - 15.0) < 0.05


def test_sampling_times_and_errors():
    seen = []
    r = simulate(P, 0.3, None, sample_dt=0.01, progress=seen.append, contact=FINE)
    np.testing.assert_allclose(r.time, np.arange(31) * 0.01, rtol=0, atol=1e-12)
    assert r.time[0] == 0.0 and abs(r.time[-1] - 0.3) < 1e-12
    assert r.info["steps"] == 3000
    assert seen and seen[-1] == 1.0 and all(0 < a <= 1 for a in seen)
    with pytest.raises(ValueError):
        simulate(P, 0.3, None, sample_dt=0.01, contact=ContactSettings(timestep=3e-4))
    with pytest.raises(ValueError):
        simulate(P, 0.305, None, sample_dt=0.01, contact=FINE)
    # a drop starts above the floor (Y, Y_dot); below it, or moving vertically on it, is refused
    with pytest.raises(ValueError, match="Y = 0.1"):
        simulate(P, 0.1, None, initial={"Y": 0.1}, contact=FINE)
    with pytest.raises(ValueError, match="Y_dot"):
        simulate(P, 0.1, None, initial={"Y_dot": -1.0}, contact=FINE)
    with pytest.raises(ValueError, match="slip_x"):
        simulate(P, 0.1, None, initial={"slip_x": 0.1}, contact=FINE)
    dropped = simulate(P, 0.1, None, initial={"Y": P.R_s + 0.01}, contact=FINE)
    assert dropped["Y"][0] == pytest.approx(P.R_s + 0.01) and dropped["normal_force"][0] == 0.0


def test_servo_off_ignores_references():
    r = simulate(P, 0.2, {"psi_dot_ref": 1.0, "beta_ref": 0.3}, servo=False, contact=FINE)
    assert np.abs(r["psi_dot"]).max() < 1e-9 and np.abs(r["beta"]).max() < 1e-9
    assert np.abs(r["T_s_applied"]).max() == 0.0 and np.abs(r["T_p_applied"]).max() == 0.0


def test_at_rest_stays_at_rest():
    for v in ("paper", "free_yoke"):
        r = simulate(P, 1.0, None, model=v, contact=FINE)
        for k in ("phi", "theta", "psi", "beta", "X", "Z", *(("alpha",) if v == "free_yoke" else ())):
            assert np.abs(r[k]).max() < 1e-9, (v, k)
        assert abs(r["Y"][-1] - r["Y"][0]) < 1e-9 and abs(r["Y"][0] - P.R_s) < 1e-5
        np.testing.assert_allclose(r["normal_force"], P.m_total * P.g, rtol=1e-6)
