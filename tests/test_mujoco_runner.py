"""The MuJoCo runner (engines/mujoco/stepping.py: mujoco.rollout with the control law
in a C callback, every signal from the recorded sensors afterwards) against the runner
it replaced, kept here as the reference: Python sets the controls before every mj_step
and reads the contact's efc rows after it (python_stepping, the runner of a12b95d,
unchanged but for the names it imports).  The two must agree to floating-point
reordering: the same physics, the same per-step measures.

No timings here: `spherical-robot bench` prints the runner's time per step against
mj_step alone.
"""
from __future__ import annotations

import dataclasses
import math
import threading

import mujoco
import numpy as np
import pytest

from spherical_robot.engines import mujoco as ms
from spherical_robot.engines.mujoco import control, stepping
from spherical_robot.model import equations, scenarios
from spherical_robot.model.trajectory import Trajectory


def python_stepping(scenario: scenarios.Scenario, params: dict | None = None, model: str = "paper",
                    contact: ms.ContactSettings | None = None, sample_dt: float = 0.01) -> Trajectory:
    """The per-step Python runner: controls (feed-forward from the generated
    gravity_feedforward, yoke-pitch spring and damper as xfrc_applied) set before every
    step, the per-step contact monitor from efc_vel / efc_force after it, the signals at
    each sample from mj_forward."""
    model = ms.model_key(model)
    values = scenario.with_parameters(dict(params or {}), model=model)
    params = ms.RobotParameters.from_values(values)
    servo, initial, inputs, t_end = bool(values["servo"]), scenario.initial, scenario.inputs_at, scenario.t_end
    contact = ms.CROSSCHECK_CONTACT[model] if contact is None else contact
    p = params if servo else dataclasses.replace(params, k_psi_dot=0.0, k_beta=0.0, d_beta=0.0)
    m = ms.build_model(p, model, contact)
    d = mujoco.MjData(m)
    ix = ms.Indices(m, model)
    level_yoke = ix.level_yoke
    eq = equations.of(model)
    dt = m.opt.timestep
    nsub = int(round(sample_dt / dt))
    nsamp = int(round(t_end / sample_dt))
    ms.initialize(m, d, params, model, initial)
    keys = stepping._OUTPUT_KEYS if level_yoke else stepping._OUTPUT_KEYS + stepping._YOKE_PITCH_KEYS
    out = {k: np.zeros(nsamp + 1) for k in keys}
    by_name = vars(params)
    qpos, qvel, ctrl = d.qpos, d.qvel, d.ctrl
    if level_yoke:
        q_theta = ix.q["theta"]
    else:
        qf, vf = ix.q_free, ix.v_free
        spring = params.k_alpha != 0.0 or params.d_alpha != 0.0
        yoke_torque = d.xfrc_applied[ix.yoke, 3:6]
        R_hull = np.zeros(9)
    two_pi = 2.0 * math.pi
    alpha_last = [float((initial or {}).get("alpha", 0.0))]

    def yoke_angles():
        w0, x0, y0, z0 = qpos[qf + 3], qpos[qf + 4], qpos[qf + 5], qpos[qf + 6]
        h = 0.5 * qpos[ix.q_psi]
        c, s = math.cos(h), -math.sin(h)
        w, x, y, z = w0 * c - z0 * s, x0 * c + y0 * s, y0 * c - x0 * s, z0 * c + w0 * s
        st = 2.0 * (w * x - y * z)
        theta = math.asin(st if -1.0 < st < 1.0 else (1.0 if st > 0 else -1.0))
        raw = math.atan2(2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z))
        alpha = raw + two_pi * round((alpha_last[0] - raw) / two_pi)
        alpha_last[0] = alpha
        return theta, alpha, 2.0 * (x * z + w * y), 1.0 - 2.0 * (x * x + y * y)

    def set_controls(t):
        u = inputs(t)
        Tp = float(u.get("T_p", 0.0))
        if not level_yoke and (servo or spring):
            theta, alpha, R02, R22 = yoke_angles()
        if servo:
            beta = qpos[ix.q_beta]
            if level_yoke:
                Tp += eq.gravity_feedforward(by_name, (0.0, qpos[q_theta], 0.0, beta))
            else:
                Tp += eq.gravity_feedforward(by_name, (0.0, theta, alpha, 0.0, beta))
            ctrl[ix.a_psi] = float(u.get("psi_dot_ref", 0.0))
            ctrl[ix.a_beta] = float(u.get("beta_ref", 0.0))
        ctrl[ix.a_Ts] = float(u.get("T_s", 0.0))
        ctrl[ix.a_Tp] = Tp
        if not level_yoke and spring:
            nx, _, nz = ms.yoke_pitch_axis(R02, R22)
            mujoco.mju_quat2Mat(R_hull, qpos[qf + 3:qf + 7])
            wx, wy, wz = qvel[vf + 3], qvel[vf + 4], qvel[vf + 5] - qvel[ix.v_psi]
            alpha_dot = (nx * (R_hull[0] * wx + R_hull[1] * wy + R_hull[2] * wz)
                         + nz * (R_hull[6] * wx + R_hull[7] * wy + R_hull[8] * wz))
            tau = -params.k_alpha * alpha - params.d_alpha * alpha_dot
            yoke_torque[0], yoke_torque[1], yoke_torque[2] = tau * nx, 0.0, tau * nz

    omega, K_tmp = np.zeros(6), np.zeros(m.nv)

    def record(k, t):
        set_controls(t)
        mujoco.mj_forward(m, d)
        if level_yoke:
            phi, theta = qpos[ix.q["phi"]], qpos[ix.q["theta"]]
            phid, thd = qvel[ix.v["phi"]], qvel[ix.v["theta"]]
        else:
            phi, theta, alpha = ms.yxz_angles(d.xmat[ix.yoke].reshape(3, 3))
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, ix.yoke, omega, 0)
            phid, thd, alphad = ms.yxz_rates(phi, theta, omega[:3])
            out["alpha"][k], out["alpha_dot"][k] = alpha, alphad
        out["phi"][k], out["theta"][k], out["phi_dot"][k], out["theta_dot"][k] = phi, theta, phid, thd
        out["psi"][k], out["psi_dot"][k] = qpos[ix.q_psi], qvel[ix.v_psi]
        out["beta"][k], out["beta_dot"][k] = qpos[ix.q_beta], qvel[ix.v_beta]
        out["hull_psi"][k] = ms.yxz_angles(d.xmat[ix.hull].reshape(3, 3))[2]
        centre = d.xpos[ix.hull].copy()
        out["X"][k], out["Y"][k], out["Z"][k] = centre
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, ix.hull, omega, 0)
        w_h, v_c = omega[:3].copy(), omega[3:].copy()
        out["X_dot"][k], out["Z_dot"][k] = v_c[0], v_c[2]
        out["T_s_applied"][k], out["T_p_applied"][k] = d.qfrc_actuator[ix.v_psi], d.qfrc_actuator[ix.v_beta]
        mujoco.mj_mulM(m, d, K_tmp, qvel)
        K = 0.5 * float(np.dot(qvel, K_tmp))
        V = params.m_P * params.g * (d.xipos[ix.pend][1] - centre[1])
        out["energy"][k] = K + V
        out["energy_full"][k] = K + V + params.m_total * params.g * (centre[1] - params.R_s)
        pc, fn, ft = centre - np.array([0.0, params.R_s, 0.0]), 0.0, 0.0
        for i in range(d.ncon):
            con = d.contact[i]
            if {con.geom1, con.geom2} == {ix.floor_geom, ix.hull_geom}:
                pc, f6 = con.pos.copy(), np.zeros(6)
                mujoco.mj_contactForce(m, d, i, f6)
                fn, ft = f6[0], math.hypot(f6[1], f6[2])
                break
        out["slip_speed"][k] = float(np.linalg.norm(v_c + np.cross(w_h, pc - centre)))
        out["normal_force"][k], out["tangential_force"][k] = fn, ft

    elliptic = m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    inv2mu = 1.0 / (2.0 * float(m.geom_friction[ix.hull_geom, 0]))

    def monitor():      # the hull-floor contact's efc rows are the models' only ones
        if d.nefc == 0:
            return -1.0, 0.0
        ev, ef = d.efc_vel, d.efc_force
        if elliptic:
            return math.hypot(ev[1], ev[2]), ef[0]
        return math.hypot(ev[0] - ev[1], ev[2] - ev[3]) * inv2mu, ef[0] + ef[1] + ef[2] + ef[3]

    record(0, 0.0)
    out["slip_speed_max"][0], out["normal_force_min"][0] = out["slip_speed"][0], out["normal_force"][0]
    n = 0
    for k in range(1, nsamp + 1):
        smax, fmin, lost = 0.0, math.inf, 0
        for _ in range(nsub):
            set_controls(n * dt)
            mujoco.mj_step(m, d)
            n += 1
            sl, fn = monitor()
            lost += sl < 0.0 or fn <= 0.0
            smax, fmin = max(smax, sl), min(fmin, fn)
        assert not d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number
        record(k, n * dt)
        out["slip_speed_max"][k] = max(smax, out["slip_speed"][k])
        out["normal_force_min"][k] = min(fmin, out["normal_force"][k])
        out["contact_lost_steps"][k] = lost

    def unwrap_to(x, x0):
        x = np.unwrap(x)
        return x + two_pi * round((x0 - x[0]) / two_pi)

    alpha0 = 0.0
    if not level_yoke:
        out["phi"] = unwrap_to(out["phi"], float((initial or {}).get("phi", 0.0)))
        out["alpha"] = unwrap_to(out["alpha"], float((initial or {}).get("alpha", 0.0)))
        alpha0 = out["alpha"][0]
    out["hull_psi"] = unwrap_to(out["hull_psi"], out["psi"][0] + alpha0)
    return Trajectory(np.arange(nsamp + 1) * sample_dt, out, {"steps": n})


ANGLES = ("phi", "theta", "psi", "beta", "alpha", "hull_psi")


def assert_same_run(new: Trajectory, ref: Trajectory, angle_bar: float, label: str, rel: float = 1e-9) -> dict:
    """Every signal of the two runs alike: angles to angle_bar [rad], the rest to `rel`
    of the signal's largest value, the steps without contact exactly."""
    assert list(new.signals) == list(ref.signals) and new.on_grid_of(ref, tolerance=0.0)
    worst = {}
    for name in ref.signals:
        diff = float(np.max(np.abs(new[name] - ref[name])))
        scale = float(np.max(np.abs(ref[name])))
        worst[name] = diff
        bar = angle_bar if name in ANGLES else rel * max(scale, 1e-300) + 1e-15
        assert diff <= bar, f"{label}: {name} differs by {diff:.3e} (largest value {scale:.3e}), expected <= {bar:.1e}"
    np.testing.assert_array_equal(new["contact_lost_steps"], ref["contact_lost_steps"], err_msg=label)
    print(f"\n[runner] {label}: largest differences " + ", ".join(
        f"{name} {worst[name]:.1e}" for name in ("phi", "theta", "alpha", "slip_speed_max", "normal_force_min")
        if name in worst) + f"; contact lost {ref['contact_lost_steps'].sum():.0f} steps in both")
    return worst


TURNING_6S = dataclasses.replace(scenarios.TURNING, t_end=6.0)      # the servo transients at 0 and 5 s


@pytest.mark.parametrize("model, params", [("paper", {}), ("free_yoke", {"k_alpha": 2.0, "d_alpha": 0.05})])
def test_the_runner_is_the_python_stepping_runner(model, params):
    """The turning manoeuvre's first 6 s at the cross-check's contact, the free yoke with
    its pitch spring and damper on: the same trajectory and per-step measures to rounding
    (measured: heading 1.3e-15 rad for the paper's model, 1.6e-11 rad for the free yoke,
    slip maxima 2e-16 m/s; over the whole 30 s at the cross-check's settings, 4.3e-13 and
    1.3e-10 rad)."""
    assert_same_run(ms.simulate_scenario(TURNING_6S, params, model=model),
                    python_stepping(TURNING_6S, params, model=model), 1e-9, f"{model}, turning 6 s")


def test_contact_loss_and_pyramidal_cone_as_the_python_runner():
    """MuJoCo's default contact (pyramidal cone, implicitfast, 2 ms): the ball hops after the
    servo transients, 81 steps without contact force; the per-step measures the same.  The
    impacts amplify rounding: the rates differ by 1.1e-9 of their largest value (7e-9
    rad/s of 6.6), hence 1e-8 here."""
    contact = ms.ContactSettings.mujoco_default()
    ref = python_stepping(TURNING_6S, model="paper", contact=contact)
    assert ref["contact_lost_steps"].sum() > 50
    assert_same_run(ms.simulate_scenario(TURNING_6S, model="paper", contact=contact), ref, 1e-9,
                    "paper, MuJoCo's default contact", rel=1e-8)


def test_servo_off_and_a_finer_sample_grid_as_the_python_runner():
    sc = dataclasses.replace(scenarios.STRAIGHT, t_end=1.0)
    contact = ms.ContactSettings(timestep=5e-4)
    assert_same_run(ms.simulate_scenario(sc, model="free_yoke", contact=contact, sample_dt=0.005),
                    python_stepping(sc, model="free_yoke", contact=contact, sample_dt=0.005), 1e-12,
                    "free yoke, servo off, 5 ms samples")


#: servo off, a torque larger than the pendulum's m_P g R_p = 0.88 N.m: the yoke and
#: pendulum loop over, alpha passes -pi at 0.19 s and -40 rad by 0.8 s
FLIP = scenarios.Scenario("flip", "", 0.8, {"servo": False}, {}, ((0.0, {"T_s": 3.0}),))


def test_the_yoke_pitch_stays_continuous_across_chunks():
    """The spring sees the FMU's continuous alpha: the callback unwraps it against the
    last one, carried over the chunks of the rollout (1000 steps each here, 0.5 s)."""
    params = {"k_alpha": 0.05, "d_alpha": 0.01}
    new = ms.simulate_scenario(FLIP, params, model="free_yoke")
    assert new["alpha"].min() < -10 * math.pi
    assert_same_run(new, python_stepping(FLIP, params, model="free_yoke"), 1e-9, "free yoke looping over")


def test_chunking_does_not_change_the_run(monkeypatch):
    """Chunks of one sample interval against the default ones: bit for bit (each chunk
    starts from the last one's state, warm start and alpha)."""
    sc = dataclasses.replace(scenarios.TURNING, t_end=0.5)
    params = {"k_alpha": 2.0, "d_alpha": 0.05}
    default = ms.simulate_scenario(sc, params, model="free_yoke")
    seen = []
    monkeypatch.setattr(stepping, "RECORD_CHUNK_STEPS", 1)
    fine = ms.simulate_scenario(sc, params, model="free_yoke", progress=seen.append)
    assert len(seen) == 50 and seen[-1] == 1.0
    for name in default.signals:
        np.testing.assert_array_equal(fine[name], default[name], err_msg=name)


def test_parallel_runs_are_the_serial_ones():
    """Runs in threads (rollout releases the GIL; the callback reads its model and writes
    its data only): each the same as alone, bit for bit."""
    cases = [("paper", {}), ("free_yoke", {"k_alpha": 2.0}), ("paper", {"m_P": 1.3}), ("free_yoke", {"d_alpha": 0.1})]
    sc = dataclasses.replace(scenarios.TURNING, t_end=0.3)
    serial = [ms.simulate_scenario(sc, p, model=model) for model, p in cases]
    parallel = [None] * len(cases)

    def run(i):
        model, p = cases[i]
        parallel[i] = ms.simulate_scenario(sc, p, model=model)

    threads = [threading.Thread(target=run, args=(i,)) for i in range(len(cases))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for (model, p), a, b in zip(cases, serial, parallel):
        for name in a.signals:
            np.testing.assert_array_equal(a[name], b[name], err_msg=f"{model} {p} {name}")


def test_another_control_callback_is_refused():
    """MuJoCo's control callback is process-global: the runner does not run under another one."""
    def other(m, d):
        pass

    ms.simulate_scenario(dataclasses.replace(scenarios.TURNING, t_end=0.02))     # installs its own
    previous = mujoco.get_mjcb_control()
    mujoco.set_mjcb_control(other)
    try:
        with pytest.raises(RuntimeError, match="another MuJoCo control callback is installed"):
            ms.simulate_scenario(dataclasses.replace(scenarios.TURNING, t_end=0.02))
    finally:
        mujoco.set_mjcb_control(previous)


def test_a_run_whose_callback_did_not_run_is_an_error(monkeypatch, tmp_path):
    """If the pointer is taken after install(), the feed-forward motor keeps its NaN
    control: MuJoCo warns and the runner raises instead of returning a run without the law."""
    monkeypatch.chdir(tmp_path)      # MuJoCo logs the warning to MUJOCO_LOG.TXT in the working folder
    ms.simulate_scenario(dataclasses.replace(scenarios.TURNING, t_end=0.02))
    previous = mujoco.get_mjcb_control()
    monkeypatch.setattr(control, "install", lambda: mujoco.set_mjcb_control(None))
    try:
        with pytest.raises(RuntimeError, match="control callback did not run"):
            ms.simulate_scenario(dataclasses.replace(scenarios.TURNING, t_end=0.02))
    finally:
        mujoco.set_mjcb_control(previous)


def test_inputs_are_a_schedule_not_a_function():
    with pytest.raises(TypeError, match="schedule"):
        ms.simulate(None, 0.1, lambda t: {"T_s": 0.1})
    with pytest.raises(ValueError, match="unknown inputs \\['T_x'\\]"):
        ms.simulate(None, 0.1, {"T_x": 0.1})
    # a mapping is constant inputs, the same as a schedule switching at 0
    a = ms.simulate(None, 0.1, {"T_s": 0.05}, servo=False)
    b = ms.simulate(None, 0.1, ((0.0, {"T_s": 0.05}),), servo=False)
    np.testing.assert_array_equal(a["psi_dot"], b["psi_dot"])


def test_the_feed_forward_is_the_generated_one():
    """The callback's tau_g (minus the pendulum's gravity torque about its hinge, from
    MuJoCo's kinematics) is the generated gravity_feedforward of each model, to rounding,
    at random states; MuJoCo's own gravcomp is not that law (it lifts the pendulum's
    weight off every joint: 9.81 N on the equivalent model's Y, not on beta alone)."""
    rng = np.random.default_rng(4)
    P = ms.RobotParameters()
    for model in ("paper", "free_yoke"):
        rm = stepping.runner_model(P, model, ms.CROSSCHECK_CONTACT[model], True)
        d = mujoco.MjData(rm.m)
        eq = equations.of(model)
        control.install()
        for _ in range(10):
            q = dict(zip(eq.ANGLES, rng.uniform(-1.2, 1.2, len(eq.ANGLES))))
            rm.set_numeric(enabled=0.0)
            ms.initialize(rm.m, d, P, model, q, settle_height=False)
            rm.set_numeric(enabled=1.0)
            mujoco.mj_forward(rm.m, d)
            expected = eq.gravity_feedforward(vars(P), [q[n] for n in eq.ANGLES])
            assert abs(d.ctrl[rm.feedforward] - expected) < 1e-14, (model, q, d.ctrl[rm.feedforward], expected)
    spec = ms.build_spec(P, "paper")
    spec.body("pendulum").gravcomp = 1.0
    spec.joint("beta").actgravcomp = True
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    assert d.qfrc_gravcomp[m.joint("Y").dofadr[0]] == pytest.approx(P.m_P * P.g)
