"""Stepping: the runner, a scenario through MuJoCo sampled on the FMU's grid.

Servo implementation (``servo=True``) -- reproduces the FMU's law
    T_s = T_s_in + k_psi_dot (psi_dot_ref - psi_dot)
    T_p = T_p_in + tau_g + k_beta (beta_ref - beta) - d_beta beta_dot
with tau_g the model's exact gravity torque about the pendulum hinge (the
generated gravity_feedforward: m_P g R_p sin(theta + beta) in the paper's
model, m_P g R_p (sin theta cos beta + cos alpha cos theta sin beta) in the
free-yoke model).
With the default gains the closed loops have time constants of ~0.3-1 ms
(d_beta / I_beta ~ 3700 1/s, k_psi_dot / I_psi ~ 1000-5000 1/s), so an explicit
velocity feedback is unstable for timesteps above ~0.5 ms.  Therefore:

* the velocity-feedback terms are MuJoCo actuators whose force depends on the
  joint velocity -- ``psi_dot_servo`` (``<velocity kv=k_psi_dot>``, ctrl =
  psi_dot_ref) and ``beta_servo`` (``<position kp=k_beta kv=d_beta>``, ctrl =
  beta_ref).  MuJoCo's implicit integrators treat d(actuator force)/d(qvel)
  implicitly, so the damping stays stable at any timestep.
* the feed-forward terms are explicit ``<motor>`` actuators whose ctrl is set
  before every single step from the current state: ``T_s_motor`` = T_s_in and
  ``T_p_motor`` = T_p_in + tau_g.  The gravity
  feed-forward is evaluated with the same state as MuJoCo's own gravity in that
  step (it cancels the pendulum's gravity torque on beta exactly).
With ``servo=False`` the servo actuators get zero gains and the motors carry
T_s_in, T_p_in only.  The reported ``T_s_applied`` / ``T_p_applied`` are MuJoCo's
actuator generalized forces on psi / beta evaluated at the sample's state,
i.e. exactly the servo law's value there.

The free-yoke model's yoke-pitch spring and damper, the generalised force
``Q = -k_alpha alpha - d_alpha alpha_dot`` on alpha alone, is a torque
``Q n`` on the yoke (n: kinematics.yoke_pitch_axis), applied through
xfrc_applied before every step.  Explicit, so a large damper needs a small
step: on the turning manoeuvre at 0.5 ms, d_alpha = 30 N.m.s/rad runs and 60
diverges (simulate raises on MuJoCo's instability warning), k_alpha up to
2e5 N.m/rad runs.

Sampling: every ``sample_dt`` (which must be an integer multiple of the
timestep, otherwise ``ValueError``) the state is recorded after
``mj_forward``; t = 0 and t = t_end are included.  Time is counted in integer
steps, so input discontinuities (e.g. a step at t = 5 s) happen at exactly the
same step for every run.
"""
from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Callable, Mapping

import mujoco
import numpy as np

from ...model import equations
from ...model.scenarios import Scenario
from ...model.trajectory import Trajectory
from .kinematics import Indices, initial_keys, initialize, yoke_pitch_axis, yxz_angles, yxz_rates
from .mjcf import CROSSCHECK_CONTACT, ContactSettings, RobotParameters, build_model, model_key

_OUTPUT_KEYS = ("phi", "theta", "psi", "beta", "X", "Z", "phi_dot", "theta_dot", "psi_dot",
                "beta_dot", "X_dot", "Z_dot", "T_s_applied", "T_p_applied", "energy", "slip_speed",
                "hull_psi", "Y", "energy_full", "normal_force", "tangential_force", "slip_speed_max",
                "normal_force_min", "contact_lost_steps")
_YOKE_PITCH_KEYS = ("alpha", "alpha_dot")      # the free-yoke model's


def _zero_inputs(t: float) -> dict:
    return {}


def simulate(params: RobotParameters | None = None, t_end: float = 1.0,
             inputs: Callable[[float], Mapping[str, float]] | None = None, *,
             servo: bool = True, initial: Mapping[str, float] | None = None,
             model: str = "paper", contact: ContactSettings | None = None,
             sample_dt: float = 0.01, progress: Callable[[float], None] | None = None,
             ) -> Trajectory:
    """Simulate the robot in MuJoCo and return signals sampled every ``sample_dt``.

    params   -- RobotParameters (masses, radii, g, servo gains, yoke-pitch spring
                and damper); default RobotParameters()
    t_end    -- end time [s], an integer multiple of sample_dt
    inputs   -- callable t -> mapping with any of ``T_s``, ``T_p``, ``psi_dot_ref``,
                ``beta_ref`` (the FMU inputs; missing keys are 0), evaluated at the
                start of every step (t = n * timestep); None = all zero
    servo    -- True: the FMU's servo law (module docstring); False: T_s = T_s_in,
                T_p = T_p_in (references ignored)
    initial  -- start values of the model's states (the FMU's names: phi, theta,
                psi, beta, X, Z and their rates; the free-yoke model also alpha,
                alpha_dot), default 0 = at rest, upright; X_dot, Z_dot follow from
                the rolling constraints, the centre height is the static contact
                equilibrium
    model    -- the FMU's model: "paper" (the equivalent MJCF, the paper's
                kinematics) or "free_yoke" / "free-yoke" (the physical MJCF)
    contact  -- ContactSettings; default CROSSCHECK_CONTACT[model] (the cross-check's)
    sample_dt-- output interval, an integer multiple of contact.timestep
    progress -- optional callable(fraction in (0, 1]), called about 100 times

    Returned signals (length n+1, time = 0, sample_dt, ..., t_end):
      phi, theta, psi, beta, X, Z, phi_dot, theta_dot, psi_dot, beta_dot,
      X_dot, Z_dot            -- the FMU model's coordinates.  For free_yoke:
                                 phi, theta and alpha from the YXZ decomposition
                                 of the yoke orientation; psi, psi_dot = hull
                                 relative to yoke (the motor/servo coordinate);
                                 beta relative to the yoke; X, Z, X_dot, Z_dot of
                                 the hull centre.
      alpha, alpha_dot         -- the yoke pitch (free_yoke only)
      T_s_applied, T_p_applied -- generalized forces of the actuators on psi, beta
      energy                   -- K + V with the paper's V = m_P g y_pend_rel
                                 (datum at the sphere centre; no yoke-pitch spring)
      energy_full              -- K + V_paper + m_total g (Y - R_s): includes the
                                 potential of the centre height (soft contact)
      slip_speed               -- |v_centre + w_hull x (p_contact - centre)|
      hull_psi                 -- hull's own YXZ third angle (= psi + alpha)
      Y                        -- centre height
      normal_force, tangential_force -- contact force components on the hull [N]
      slip_speed_max, normal_force_min -- max slip / min normal force over every
                                 step of the interval ending at the sample (the
                                 samples alone miss ~1 ms servo transients)
      contact_lost_steps       -- steps of that interval without contact force
    Its ``info``: ``wall_time_s`` and ``steps`` (MuJoCo steps).
    """
    model = model_key(model)
    params = RobotParameters() if params is None else params
    contact = CROSSCHECK_CONTACT[model] if contact is None else contact
    if inputs is None:
        inputs = _zero_inputs
    p = params if servo else replace(params, k_psi_dot=0.0, k_beta=0.0, d_beta=0.0)
    m = build_model(p, model, contact)
    d = mujoco.MjData(m)
    ix = Indices(m, model)
    level_yoke = ix.level_yoke
    eq = equations.of(model)

    dt = m.opt.timestep
    nsub = int(round(sample_dt / dt))
    if nsub < 1 or abs(nsub * dt - sample_dt) > 1e-9 * sample_dt:
        raise ValueError(f"sample_dt={sample_dt} is not an integer multiple of timestep={dt}")
    nsamp = int(round(t_end / sample_dt))
    if abs(nsamp * sample_dt - t_end) > 1e-9 * max(1.0, t_end):
        raise ValueError(f"t_end={t_end} is not an integer multiple of sample_dt={sample_dt}")

    initialize(m, d, params, model, initial)
    keys = _OUTPUT_KEYS if level_yoke else _OUTPUT_KEYS + _YOKE_PITCH_KEYS
    out = {k: np.zeros(nsamp + 1) for k in keys}

    by_name = vars(params)  # the generated feed-forward reads m_P, g, R_p by name
    qpos, qvel, ctrl = d.qpos, d.qvel, d.ctrl
    a_Ts, a_Tp, a_psi, a_beta = ix.a_Ts, ix.a_Tp, ix.a_psi, ix.a_beta
    q_beta = ix.q_beta
    if level_yoke:
        q_theta = ix.q["theta"]
    else:
        qf, vf, q_psi, v_psi = ix.q_free, ix.v_free, ix.q_psi, ix.v_psi
        k_alpha, d_alpha = params.k_alpha, params.d_alpha
        spring = k_alpha != 0.0 or d_alpha != 0.0
        yoke_torque = d.xfrc_applied[ix.yoke, 3:6]
        R_hull = np.zeros(9)
    sin, cos, asin, atan2 = math.sin, math.cos, math.asin, math.atan2
    two_pi = 2.0 * math.pi
    # the yoke pitch unwrapped from call to call (atan2 gives it in (-pi, pi]),
    # so that the spring sees the FMU's continuous alpha
    alpha_last = [float((initial or {}).get("alpha", 0.0))]

    def yoke_angles():
        """theta, alpha and the yoke's R02, R22 from qpos (MuJoCo's body frames
        are those of the previous step until mj_step's own forward pass)."""
        # yoke quaternion = hull quaternion * (rotation by -psi about z)
        w0, x0, y0, z0 = qpos[qf + 3], qpos[qf + 4], qpos[qf + 5], qpos[qf + 6]
        h = 0.5 * qpos[q_psi]
        c, s = cos(h), -sin(h)
        w = w0 * c - z0 * s
        x = x0 * c + y0 * s
        y = y0 * c - x0 * s
        z = z0 * c + w0 * s
        st = 2.0 * (w * x - y * z)          # sin(theta) = -R[1,2]
        theta = asin(st if -1.0 < st < 1.0 else (1.0 if st > 0 else -1.0))
        raw = atan2(2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z))
        alpha = raw + two_pi * round((alpha_last[0] - raw) / two_pi)
        alpha_last[0] = alpha
        return theta, alpha, 2.0 * (x * z + w * y), 1.0 - 2.0 * (x * x + y * y)

    def set_controls(t: float):
        u = inputs(t)
        Ts = float(u.get("T_s", 0.0))
        Tp = float(u.get("T_p", 0.0))
        if not level_yoke and (servo or spring):
            theta, alpha, R02, R22 = yoke_angles()
        if servo:
            beta = qpos[q_beta]
            # the exact gravity torque about the pendulum hinge (phi, psi do not enter)
            if level_yoke:
                Tp += eq.gravity_feedforward(by_name, (0.0, qpos[q_theta], 0.0, beta))
            else:
                Tp += eq.gravity_feedforward(by_name, (0.0, theta, alpha, 0.0, beta))
            ctrl[a_psi] = float(u.get("psi_dot_ref", 0.0))
            ctrl[a_beta] = float(u.get("beta_ref", 0.0))
        ctrl[a_Ts] = Ts
        ctrl[a_Tp] = Tp
        if not level_yoke and spring:
            # alpha_dot = n . omega_yoke, omega_yoke = R_hull (omega_hull_local - psi_dot e_z)
            nx, _, nz = yoke_pitch_axis(R02, R22)
            mujoco.mju_quat2Mat(R_hull, qpos[qf + 3:qf + 7])
            wx, wy, wz = qvel[vf + 3], qvel[vf + 4], qvel[vf + 5] - qvel[v_psi]
            alpha_dot = (nx * (R_hull[0] * wx + R_hull[1] * wy + R_hull[2] * wz)
                         + nz * (R_hull[6] * wx + R_hull[7] * wy + R_hull[8] * wz))
            tau = -k_alpha * alpha - d_alpha * alpha_dot
            yoke_torque[0], yoke_torque[1], yoke_torque[2] = tau * nx, 0.0, tau * nz

    omega = np.zeros(6)
    K_tmp = np.zeros(m.nv)
    R_s, g = params.R_s, params.g
    m_tot = params.m_total

    def record(k: int, t: float):
        set_controls(t)
        mujoco.mj_forward(m, d)
        if level_yoke:
            qa, va = ix.q, ix.v
            phi, theta = qpos[qa["phi"]], qpos[qa["theta"]]
            phid, thd = qvel[va["phi"]], qvel[va["theta"]]
        else:
            phi, theta, alpha = yxz_angles(d.xmat[ix.yoke].reshape(3, 3))
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, ix.yoke, omega, 0)
            phid, thd, alphad = yxz_rates(phi, theta, omega[:3])
            out["alpha"][k], out["alpha_dot"][k] = alpha, alphad
        out["phi"][k], out["theta"][k] = phi, theta
        out["phi_dot"][k], out["theta_dot"][k] = phid, thd
        out["psi"][k] = qpos[ix.q_psi]
        out["psi_dot"][k] = qvel[ix.v_psi]
        out["beta"][k] = qpos[ix.q_beta]
        out["beta_dot"][k] = qvel[ix.v_beta]
        out["hull_psi"][k] = yxz_angles(d.xmat[ix.hull].reshape(3, 3))[2]
        centre = d.xpos[ix.hull].copy()
        out["X"][k], out["Y"][k], out["Z"][k] = centre
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, ix.hull, omega, 0)
        w_h, v_c = omega[:3].copy(), omega[3:].copy()
        out["X_dot"][k], out["Z_dot"][k] = v_c[0], v_c[2]
        out["T_s_applied"][k] = d.qfrc_actuator[ix.v_psi]
        out["T_p_applied"][k] = d.qfrc_actuator[ix.v_beta]
        # energy
        mujoco.mj_mulM(m, d, K_tmp, qvel)
        K = 0.5 * float(np.dot(qvel, K_tmp))
        V = params.m_P * g * (d.xipos[ix.pend][1] - centre[1])
        out["energy"][k] = K + V
        out["energy_full"][k] = K + V + m_tot * g * (centre[1] - R_s)
        # slip at the contact point
        pc = None
        fn = ft = 0.0
        for i in range(d.ncon):
            con = d.contact[i]
            if {con.geom1, con.geom2} == {ix.floor_geom, ix.hull_geom}:
                pc = con.pos.copy()
                f6 = np.zeros(6)
                mujoco.mj_contactForce(m, d, i, f6)
                fn = f6[0]
                ft = math.hypot(f6[1], f6[2])
                break
        if pc is None:
            pc = centre - np.array([0.0, R_s, 0.0])
        out["slip_speed"][k] = float(np.linalg.norm(v_c + np.cross(w_h, pc - centre)))
        out["normal_force"][k] = fn
        out["tangential_force"][k] = ft

    # per-step contact monitor.  The hull-floor contact is the only constraint of
    # the models, so its rows are efc rows 0..: elliptic = (normal, t1, t2),
    # pyramidal = 4 edges J_n +- mu J_t.  mj_step leaves efc_vel / efc_force of
    # the state at the start of the step, i.e. every step's state is seen once.
    elliptic = m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    mu = float(m.geom_friction[ix.hull_geom, 0])
    inv2mu = 1.0 / (2.0 * mu)
    hypot = math.hypot

    def monitor():
        if d.nefc == 0:
            return -1.0, 0.0
        ev, ef = d.efc_vel, d.efc_force
        if elliptic:
            return hypot(ev[1], ev[2]), ef[0]
        return hypot(ev[0] - ev[1], ev[2] - ev[3]) * inv2mu, ef[0] + ef[1] + ef[2] + ef[3]

    bad_qacc = mujoco.mjtWarning.mjWARN_BADQACC
    t0 = time.perf_counter()
    step = mujoco.mj_step
    record(0, 0.0)
    out["slip_speed_max"][0] = out["slip_speed"][0]
    out["normal_force_min"][0] = out["normal_force"][0]
    n = 0
    report_every = max(1, nsamp // 100)
    for k in range(1, nsamp + 1):
        smax, fmin, lost = 0.0, math.inf, 0
        for _ in range(nsub):
            set_controls(n * dt)
            step(m, d)
            n += 1
            sl, fn = monitor()
            if sl < 0.0 or fn <= 0.0:
                lost += 1
            if sl > smax:
                smax = sl
            if fn < fmin:
                fmin = fn
        if d.warning[bad_qacc].number:
            raise RuntimeError(f"MuJoCo's simulation became unstable before t = {n * dt:g} s (its "
                               "accelerations were not finite and it reset the state)")
        record(k, n * dt)
        out["slip_speed_max"][k] = max(smax, out["slip_speed"][k])
        out["normal_force_min"][k] = min(fmin, out["normal_force"][k])
        out["contact_lost_steps"][k] = lost
        if progress is not None and (k % report_every == 0 or k == nsamp):
            progress(k / nsamp)

    def unwrap_to(x: np.ndarray, x0: float) -> np.ndarray:   # continuous, x[0] near x0
        x = np.unwrap(x)
        return x + two_pi * round((x0 - x[0]) / two_pi)

    alpha0 = 0.0
    if not level_yoke:
        out["phi"] = unwrap_to(out["phi"], float((initial or {}).get("phi", 0.0)))
        out["alpha"] = unwrap_to(out["alpha"], float((initial or {}).get("alpha", 0.0)))
        alpha0 = out["alpha"][0]
    out["hull_psi"] = unwrap_to(out["hull_psi"], out["psi"][0] + alpha0)
    # k * sample_dt is the time of sample k up to rounding (it is k * nsub steps)
    return Trajectory(np.arange(nsamp + 1) * sample_dt, out,
                      {"wall_time_s": time.perf_counter() - t0, "steps": n})


def simulate_scenario(scenario: Scenario, params: Mapping | None = None, model: str = "paper",
                      **options) -> Trajectory:
    """simulate() on a scenario with the model's FMU parameter values (the
    scenario's with `params` over them); options: those of simulate()."""
    model = model_key(model)
    values = scenario.with_parameters(dict(params or {}), model=model)
    return simulate(RobotParameters.from_values(values), scenario.t_end, scenario.inputs_at,
                    servo=bool(values["servo"]), initial=scenario.initial, model=model, **options)
