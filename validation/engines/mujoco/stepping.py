"""Stepping: the runner, a scenario through MuJoCo sampled on the FMU's grid, with no
Python between two steps.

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
* the feed-forward terms are explicit ``<motor>`` actuators: ``T_s_motor`` =
  T_s_in, ``T_p_motor`` = T_p_in, and ``T_p_gravity`` = tau_g, which the control
  callback (control.py, C) sets in every step from the step's own state, so that it
  cancels the pendulum's gravity torque on beta in that step exactly.
With ``servo=False`` the servo actuators get zero gains, tau_g is 0 and the motors
carry T_s_in, T_p_in only.  The reported ``T_s_applied`` / ``T_p_applied`` are
MuJoCo's actuator generalized forces on psi / beta evaluated at the sample's state,
i.e. exactly the servo law's value there.

The free-yoke model's yoke-pitch spring and damper, the generalised force
``Q = -k_alpha alpha - d_alpha alpha_dot`` on alpha alone, is a torque ``Q n`` on
the yoke (n: kinematics.yoke_pitch_axis), which the control callback applies through
xfrc_applied in every step.  Explicit, so a large damper needs a small step: on the
turning manoeuvre at 0.5 ms, d_alpha = 30 N.m.s/rad runs and 60 diverges (simulate
raises on MuJoCo's instability warning), k_alpha up to 2e5 N.m/rad runs.

How it runs: ``mujoco.rollout`` steps in C, chunk after chunk of whole sample
intervals (about 1 % of the run, at least RECORD_CHUNK_STEPS steps, one progress
report each), with the inputs as a control sequence and the control law in the C
callback; after every step it records the state and MuJoCo's sensors of that step
(RECORDED: the contact's force, position and relative velocity, the bodies' poses and
velocities, the actuator forces on psi and beta, the kinetic energy), from which every
signal and measure is computed afterwards with numpy.  mj_step evaluates the sensors
of a step at its start state, with the step's controls, so the sensors recorded after
step n + 1 are those of the state after step n: a sample's are the first record of the
interval it starts (the last sample's from one mj_forward after the last step), and an
interval's per-step measures are its nsub records, what the Python runner read from
the contact's efc rows after each mj_step.

Sampling: every ``sample_dt`` (which must be an integer multiple of the
timestep, otherwise ``ValueError``); t = 0 and t = t_end are included.  Time is
counted in integer steps, so input discontinuities (e.g. a step at t = 5 s) happen
at exactly the same step for every run.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from typing import Callable, Mapping, Sequence

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from ...model.scenarios import INPUT_NAMES, Scenario
from ...model.trajectory import Trajectory
from ..contract import Target
from . import control
from .kinematics import Indices, initialize, yxz_angles_of, yxz_rates_of, quat_to_mat
from .mjcf import CROSSCHECK_CONTACT, ContactSettings, RobotParameters, build_spec, model_key

#: the motor that carries the servo's gravity feed-forward (set by the control callback)
FEEDFORWARD_ACTUATOR = "T_p_gravity"
#: a chunk of the rollout has at least this many steps (fewer, more progress reports,
#: cost Python per chunk; about 1 % of the run otherwise)
RECORD_CHUNK_STEPS = 1000

_G = mujoco.mjtObj
_S = mujoco.mjtSensor
#: the contact sensor's data fields (in MuJoCo's order of them) and their sizes: the
#: contact force and the hull's velocity relative to the floor, both in the contact
#: frame (normal first), and the contact point
CONTACT_FIELDS = {"found": 1, "force": 3, "pos": 3, "linvel": 3}
_CONTACT_AT = dict(zip(CONTACT_FIELDS, np.cumsum([0, *CONTACT_FIELDS.values()])))
#: the sensors the runner records at every step: name -> (type, object type, object name).
#: The joints' positions and velocities are in the recorded states instead (rollout keeps
#: them anyway; a sensor costs MuJoCo ~0.1 us a step)
RECORDED = {
    "contact": (_S.mjSENS_CONTACT, _G.mjOBJ_GEOM, "floor"),    # and the hull's geom (runner_model)
    "centre": (_S.mjSENS_FRAMEPOS, _G.mjOBJ_XBODY, "hull"),
    "centre_vel": (_S.mjSENS_FRAMELINVEL, _G.mjOBJ_XBODY, "hull"),
    "hull_angvel": (_S.mjSENS_FRAMEANGVEL, _G.mjOBJ_XBODY, "hull"),
    "hull_quat": (_S.mjSENS_FRAMEQUAT, _G.mjOBJ_XBODY, "hull"),
    "pendulum_com": (_S.mjSENS_FRAMEPOS, _G.mjOBJ_BODY, "pendulum"),    # BODY: the inertial frame
    "kinetic": (_S.mjSENS_E_KINETIC, _G.mjOBJ_UNKNOWN, ""),
    "T_s_applied": (_S.mjSENS_JOINTACTFRC, _G.mjOBJ_JOINT, "psi"),
    "T_p_applied": (_S.mjSENS_JOINTACTFRC, _G.mjOBJ_JOINT, "beta"),
}
#: the free yoke's angles are its orientation's (the equivalent model's are joints)
RECORDED_FREE_YOKE = {
    "yoke_quat": (_S.mjSENS_FRAMEQUAT, _G.mjOBJ_XBODY, "yoke"),
    "yoke_angvel": (_S.mjSENS_FRAMEANGVEL, _G.mjOBJ_XBODY, "yoke"),
}

_OUTPUT_KEYS = ("phi", "theta", "psi", "beta", "X", "Z", "phi_dot", "theta_dot", "psi_dot",
                "beta_dot", "X_dot", "Z_dot", "T_s_applied", "T_p_applied", "energy", "slip_speed",
                "hull_psi", "Y", "energy_full", "normal_force", "tangential_force", "slip_speed_max",
                "normal_force_min", "contact_lost_steps")
_YOKE_PITCH_KEYS = ("alpha", "alpha_dot")      # the free-yoke model's
_FULLPHYSICS = mujoco.mjtState.mjSTATE_FULLPHYSICS.value


# ---------------------------------------------------------------------------
# the runner's model
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class RunnerModel:
    """A model built for the runner, and where its recordings are."""
    m: mujoco.MjModel
    ix: Indices
    feedforward: int                 # actuator id of T_p_gravity
    owned: tuple                     # actuator ids the callback drives (control.CALLBACK_ACTUATORS)
    sensors: dict                    # name -> slice of sensordata
    numeric: slice                   # control.NUMERIC in numeric_data
    qpos: int                        # where qpos and qvel start in a mjSTATE_FULLPHYSICS state
    qvel: int

    def set_numeric(self, **values) -> None:
        data = self.m.numeric_data[self.numeric]
        for name, value in values.items():
            data[control.NUMERIC.index(name)] = value


def runner_model(params: RobotParameters, model: str, contact: ContactSettings, servo: bool) -> RunnerModel:
    """build_spec's model with what the runner adds: the feed-forward motor, the
    control callback's numeric and userdata, the recorded sensors."""
    model = model_key(model)
    level_yoke = model == "paper"
    spec = build_spec(params, model, contact)
    a = spec.add_actuator(name=FEEDFORWARD_ACTUATOR, target="beta", trntype=mujoco.mjtTrn.mjTRN_JOINT)
    a.set_to_motor()
    # the motors' limits (control.py): a constant torque, and gains on the velocity and the
    # position, each force = ctrl (1, qdot or q)
    if params.motors_limited:       # the callback gives the motors their whole law (control.py)
        for name in ("psi_dot_servo", "beta_servo"):
            spec.actuator(name).gainprm[0] = 0.0
            spec.actuator(name).biasprm[0:3] = [0.0, 0.0, 0.0]
    for name, joint, gain in control.LIMIT_ACTUATORS:
        a = spec.add_actuator(name=name, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        a.gaintype = mujoco.mjtGain.mjGAIN_AFFINE if gain else mujoco.mjtGain.mjGAIN_FIXED
        a.biastype = mujoco.mjtBias.mjBIAS_NONE
        a.gainprm[0:3] = {None: [1.0, 0.0, 0.0], "q": [0.0, 1.0, 0.0], "qdot": [0.0, 0.0, 1.0]}[gain]
    spec.nuserdata = len(control.USERDATA)
    spec.add_numeric(name=control.NUMERIC_NAME, data=[0.0] * len(control.NUMERIC))
    recorded = {**RECORDED, **({} if level_yoke else RECORDED_FREE_YOKE)}
    for name, (kind, objtype, objname) in recorded.items():
        s = spec.add_sensor(name=name, type=kind, objtype=objtype, objname=objname)
        if kind == _S.mjSENS_CONTACT:
            s.reftype, s.refname = _G.mjOBJ_GEOM, "hull"
            fields = [int(getattr(mujoco.mjtConDataField, f"mjCONDATA_{f.upper()}")) for f in CONTACT_FIELDS]
            s.intprm = [sum(1 << f for f in fields), 0, 1]       # (data fields, reduce: none, num: 1)
    m = spec.compile()
    ix = Indices(m, model)
    sensors = {name: slice(int(m.sensor(name).adr[0]), int(m.sensor(name).adr[0] + m.sensor(name).dim[0]))
               for name in recorded}
    num = m.numeric(control.NUMERIC_NAME)
    qpos = mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_TIME.value)      # the state: time, qpos, qvel, ...
    owned = tuple(m.actuator(FEEDFORWARD_ACTUATOR if n == "feedforward" else n).id
                  for n in control.CALLBACK_ACTUATORS)
    rm = RunnerModel(m, ix, m.actuator(FEEDFORWARD_ACTUATOR).id, owned, sensors,
                     slice(int(num.adr[0]), int(num.adr[0]) + len(control.NUMERIC)), qpos, qpos + m.nq)
    spring = not level_yoke and (params.k_alpha != 0.0 or params.d_alpha != 0.0)
    rm.set_numeric(layout=control.LAYOUT_VERSION, enabled=0.0, servo=float(servo), pitch_spring=float(spring),
                   k_alpha=params.k_alpha, d_alpha=params.d_alpha, pendulum=ix.pend,
                   beta_joint=m.joint("beta").id, feedforward=rm.feedforward, yoke=ix.yoke,
                   limits=float(params.motors_limited), T_s_max=params.T_s_max, T_p_max=params.T_p_max,
                   psi_dot_max=params.psi_dot_max, beta_dot_ref_max=params.beta_dot_ref_max,
                   k_psi_dot=params.k_psi_dot, k_beta=params.k_beta, d_beta=params.d_beta,
                   psi_dof=ix.v_psi, beta_qpos=ix.q_beta, beta_dof=ix.v_beta, a_T_s=ix.a_Ts, a_T_p=ix.a_Tp,
                   a_psi=ix.a_psi, a_beta=ix.a_beta,
                   **{n: m.actuator(n).id for n, _, _ in control.LIMIT_ACTUATORS})
    return rm


# ---------------------------------------------------------------------------
# inputs
# ---------------------------------------------------------------------------

Schedule = Sequence[tuple[float, Mapping[str, float]]]


def schedule_of(inputs: Schedule | Mapping[str, float] | None) -> tuple:
    """The inputs as a schedule ((t_switch, {name: value}), ...) as Scenario.schedule:
    a mapping is constant inputs from t = 0."""
    if inputs is None:
        return ()
    if callable(inputs):
        raise TypeError(f"inputs must be a schedule ((t_switch, {{input: value}}), ...) or a mapping of "
                        f"constant inputs, not the function {inputs!r}: the runner sets them per step "
                        "without calling Python")
    pairs = ((0.0, inputs),) if isinstance(inputs, Mapping) else inputs
    schedule = tuple((float(t), dict(change)) for t, change in pairs)
    unknown = sorted({name for _, change in schedule for name in change} - set(INPUT_NAMES))
    if unknown:
        raise ValueError(f"unknown inputs {unknown}: the inputs are {INPUT_NAMES}")
    return schedule


def input_columns(schedule: tuple, t: np.ndarray) -> dict[str, np.ndarray]:
    """Each input at the times t, as Scenario.inputs_at: 0 until a switch, a switch
    applies from t >= t_switch - 1e-12 on, later entries over earlier ones."""
    columns = {name: np.zeros(len(t)) for name in INPUT_NAMES}
    for t_switch, change in schedule:
        on = t >= t_switch - 1e-12
        for name, value in change.items():
            columns[name][on] = value
    return columns


def switch_steps(schedule: tuple, dt: float, n: int) -> list[int]:
    """The steps in (0, n) at which an input switches: the first step n with n dt >=
    t_switch - 1e-12 (input_columns' rule at the steps' start times)."""
    out = set()
    for t_switch, _ in schedule:
        k = max(0, int(math.floor((t_switch - 1e-12) / dt)))
        while k * dt < t_switch - 1e-12:
            k += 1
        while k > 0 and (k - 1) * dt >= t_switch - 1e-12:
            k -= 1
        if 0 < k < n:
            out.add(k)
    return sorted(out)


def _controls(ix: Indices, nu: int, owned: tuple, schedule: tuple, servo: bool,
              t: np.ndarray) -> np.ndarray:
    """The control sequence of the steps starting at the times t: (len(t), nu). The ctrl of
    the actuators the callback drives (owned: a runner model's feed-forward motor and motor
    limits) is NaN: only the callback replaces it (control.py)."""
    u = input_columns(schedule, t)
    ctrl = np.zeros((len(t), nu))
    ctrl[:, ix.a_Ts] = u["T_s"]
    ctrl[:, ix.a_Tp] = u["T_p"]
    if servo:
        ctrl[:, ix.a_psi] = u["psi_dot_ref"]
        ctrl[:, ix.a_beta] = u["beta_ref"]
    ctrl[:, list(owned)] = np.nan
    return ctrl


# ---------------------------------------------------------------------------
# signals from the recordings
# ---------------------------------------------------------------------------

def _contact(rm: RunnerModel, rows: np.ndarray, field: str) -> np.ndarray:
    """A field of the contact sensor's records (n, its size); all 0 without contact."""
    at = rm.sensors["contact"].start + _CONTACT_AT[field]
    return rows[:, at:at + CONTACT_FIELDS[field]]


def _step_measures(rm: RunnerModel, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per recorded step: the slip speed at the contact (its tangential relative
    velocity; -1 without contact) and the normal force (0 without contact), what the
    Python runner read from the contact's efc rows."""
    v = _contact(rm, rows, "linvel")
    slip = np.hypot(v[:, 1], v[:, 2])
    slip[_contact(rm, rows, "found")[:, 0] <= 0.0] = -1.0
    return slip, _contact(rm, rows, "force")[:, 0]


def _interval_measures(rm: RunnerModel, rows: np.ndarray, nsub: int) -> tuple[np.ndarray, ...]:
    """Of each interval's nsub records (the states at the start of its steps): max slip,
    min normal force, steps without contact force."""
    slip, fn = _step_measures(rm, rows)
    slip, fn = slip.reshape(-1, nsub), fn.reshape(-1, nsub)
    return (np.maximum(slip.max(axis=1), 0.0), fn.min(axis=1), np.count_nonzero(fn <= 0.0, axis=1))


def _unwrap_to(x: np.ndarray, x0: float) -> np.ndarray:
    """x made continuous, its first value within pi of x0."""
    x = np.unwrap(x)
    return x + 2.0 * math.pi * round((x0 - x[0]) / (2.0 * math.pi))


def sample_signals(rm: RunnerModel, states: np.ndarray, rows: np.ndarray, params: RobotParameters,
                   initial: Mapping[str, float]) -> dict[str, np.ndarray]:
    """The signals at the samples from their states (mjSTATE_FULLPHYSICS) and records,
    one row a sample."""
    col = lambda name: rows[:, rm.sensors[name]]
    qpos = lambda adr: states[:, rm.qpos + adr]
    qvel = lambda adr: states[:, rm.qvel + adr]
    ix = rm.ix
    out = {}
    centre, v_c, w_h = col("centre"), col("centre_vel"), col("hull_angvel")
    if ix.level_yoke:
        out["phi"], out["theta"] = qpos(ix.q["phi"]), qpos(ix.q["theta"])
        out["phi_dot"], out["theta_dot"] = qvel(ix.v["phi"]), qvel(ix.v["theta"])
    else:
        R = quat_to_mat(col("yoke_quat"))
        phi, out["theta"], alpha = yxz_angles_of(R)
        out["phi"] = _unwrap_to(phi, float(initial.get("phi", 0.0)))
        out["alpha"] = _unwrap_to(alpha, float(initial.get("alpha", 0.0)))
        out["phi_dot"], out["theta_dot"], out["alpha_dot"] = yxz_rates_of(phi, out["theta"], col("yoke_angvel"))
    out["psi"], out["psi_dot"] = qpos(ix.q_psi), qvel(ix.v_psi)
    out["beta"], out["beta_dot"] = qpos(ix.q_beta), qvel(ix.v_beta)
    for name in ("T_s_applied", "T_p_applied"):
        out[name] = col(name)[:, 0]
    out["X"], out["Y"], out["Z"] = centre.T
    out["X_dot"], out["Z_dot"] = v_c[:, 0], v_c[:, 2]
    hull_psi = yxz_angles_of(quat_to_mat(col("hull_quat")))[2]
    out["hull_psi"] = _unwrap_to(hull_psi, out["psi"][0] + (out["alpha"][0] if "alpha" in out else 0.0))
    g = params.g
    K = col("kinetic")[:, 0]
    V = params.m_P * g * (col("pendulum_com")[:, 1] - centre[:, 1])
    out["energy"] = K + V
    out["energy_full"] = K + V + params.m_total * g * (centre[:, 1] - params.R_s)
    # slip at the contact point, or below the centre where there is none
    found, force, pos = (_contact(rm, rows, "found")[:, 0] > 0.0, _contact(rm, rows, "force"),
                         _contact(rm, rows, "pos"))
    below = centre - np.array([0.0, params.R_s, 0.0])
    arm = np.where(found[:, None], pos, below) - centre
    out["slip_speed"] = np.linalg.norm(v_c + np.cross(w_h, arm), axis=1)
    out["normal_force"] = force[:, 0]
    out["tangential_force"] = np.hypot(force[:, 1], force[:, 2])
    return out


# ---------------------------------------------------------------------------
# simulation
# ---------------------------------------------------------------------------

def _check_warnings(m, d, n0: int, dt: float, state: np.ndarray | None) -> None:
    """rollout stops at MuJoCo's first warning (and a state it reset reads t = 0): raise
    naming the warning and the time by which it came (n0: the chunk's first step)."""
    raised = np.flatnonzero(d.warning.number)
    if not len(raised):
        return
    steps = 0
    if state is not None:      # the records repeat the last state from the warning on
        t_expected = (n0 + 1 + np.arange(state.shape[0])) * dt
        ok = np.abs(state[:, 0] - t_expected) <= 1e-9 * max(1.0, float(t_expected[-1]))
        steps = int(np.argmin(ok)) if not ok.all() else state.shape[0]
    when = (n0 + steps + 1) * dt
    names = {mujoco.mjtWarning(int(i)).name for i in raised}
    if "mjWARN_BADQACC" in names:
        raise RuntimeError(f"MuJoCo's simulation became unstable before t = {when:g} s (its accelerations "
                           "were not finite and it reset the state)")
    if "mjWARN_BADCTRL" in names:
        raise RuntimeError(f"the MuJoCo control callback did not run (before t = {when:g} s the feed-forward "
                           "motor kept its NaN control): another mjcb_control replaced it in this process")
    raise RuntimeError(f"MuJoCo warned {sorted(names)} before t = {when:g} s, which stops the rollout")


def simulate(params: RobotParameters | None = None, t_end: float = 1.0,
             inputs: Schedule | Mapping[str, float] | None = None, *,
             servo: bool = True, initial: Mapping[str, float] | None = None,
             model: str = "paper", contact: ContactSettings | None = None,
             sample_dt: float = 0.01, progress: Callable[[float], None] | None = None,
             ) -> Trajectory:
    """Simulate the robot in MuJoCo and return signals sampled every ``sample_dt``.

    params   -- RobotParameters (masses, radii, g, servo gains, yoke-pitch spring
                and damper); default RobotParameters()
    t_end    -- end time [s], an integer multiple of sample_dt
    inputs   -- the FMU inputs ``T_s``, ``T_p``, ``psi_dot_ref``, ``beta_ref``:
                a schedule ((t_switch, {input: value}), ...) as Scenario.schedule
                (missing inputs are 0; a switch applies from the first step that
                starts at t >= t_switch), or a mapping of constant inputs; None = all zero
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
    progress -- optional callable(fraction in (0, 1]), called once per chunk (about
                100 times for a long run)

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
    Its ``info``: ``wall_time_s`` (from the initial state to the signals, without
    building the model) and ``steps`` (MuJoCo steps).
    """
    model = model_key(model)
    params = RobotParameters() if params is None else params
    contact = CROSSCHECK_CONTACT[model] if contact is None else contact
    schedule = schedule_of(inputs)
    initial = dict(initial or {})
    p = params if servo else replace(params, k_psi_dot=0.0, k_beta=0.0, d_beta=0.0)
    control.install()          # first: it refuses another process-wide callback before anything runs under it
    rm = runner_model(p, model, contact, servo)
    m = rm.m
    d = mujoco.MjData(m)

    dt = m.opt.timestep
    nsub = int(round(sample_dt / dt))
    if nsub < 1 or abs(nsub * dt - sample_dt) > 1e-9 * sample_dt:
        raise ValueError(f"sample_dt={sample_dt} is not an integer multiple of timestep={dt}")
    nsamp = int(round(t_end / sample_dt))
    if abs(nsamp * sample_dt - t_end) > 1e-9 * max(1.0, t_end):
        raise ValueError(f"t_end={t_end} is not an integer multiple of sample_dt={sample_dt}")

    initialize(m, d, params, model, initial)        # the callback is off (enabled = 0) meanwhile
    rm.set_numeric(enabled=1.0, alpha_ref=float(initial.get("alpha", 0.0)))

    t0 = time.perf_counter()
    samples = np.empty((nsamp + 1, m.nsensordata))       # the records at the samples
    sample_states = np.empty((nsamp + 1, mujoco.mj_stateSize(m, _FULLPHYSICS)))
    # the interval measures; sample 0 ends no interval (its own values alone, as below)
    smax, fmin, lost = np.zeros(nsamp + 1), np.full(nsamp + 1, math.inf), np.zeros(nsamp + 1)
    # a chunk: whole sample intervals, about 1 % of the run, at least RECORD_CHUNK_STEPS steps
    per_chunk = max(1, nsamp // 100, -(-RECORD_CHUNK_STEPS // nsub))
    nstate = mujoco.mj_stateSize(m, _FULLPHYSICS)
    state0 = np.empty((1, nstate))
    mujoco.mj_getState(m, d, state0[0], _FULLPHYSICS)
    sample_states[0] = state0[0]
    warmstart = d.qacc_warmstart.copy()[None, :]
    buffers = {}           # (state, records) of a chunk's length, reused chunk after chunk
    k = 0
    # the inputs are constant between switches: a chunk's control sequence is its segments' rows repeated
    switches = switch_steps(schedule, dt, nsamp * nsub)
    with mj_rollout.Rollout(nthread=0) as runner:
        while k < nsamp:
            n_int = min(per_chunk, nsamp - k)
            n0, nstep = k * nsub, n_int * nsub
            if nstep not in buffers:
                buffers[nstep] = np.empty((1, nstep, nstate)), np.empty((1, nstep, m.nsensordata))
            state, rows = buffers[nstep]
            cuts = [n0, *(n for n in switches if n0 < n < n0 + nstep), n0 + nstep]
            segments = _controls(rm.ix, m.nu, rm.owned, schedule, servo, np.array(cuts[:-1]) * dt)
            ctrl = np.repeat(segments, np.diff(cuts), axis=0)[None]
            runner.rollout(m, d, state0, ctrl, nstep=nstep, initial_warmstart=warmstart, state=state,
                           sensordata=rows)
            _check_warnings(m, d, n0, dt, state[0])
            samples[k:k + n_int] = rows[0, ::nsub]
            sample_states[k + 1:k + n_int + 1] = state[0, nsub - 1::nsub]      # the state after each interval
            smax[k + 1:k + n_int + 1], fmin[k + 1:k + n_int + 1], lost[k + 1:k + n_int + 1] = \
                _interval_measures(rm, rows[0], nsub)
            # the next chunk goes on from this one's end: its state, warm start and the
            # callback's last alpha (rollout clears userdata)
            state0 = state[0, -1:].copy()
            warmstart = d.qacc_warmstart.copy()[None, :]
            if d.userdata[control.USERDATA.index("memory_set")]:
                rm.set_numeric(alpha_ref=float(d.userdata[control.USERDATA.index("alpha_last")]))
            k += n_int
            if progress is not None:
                progress(k / nsamp)
    # the last sample: its record is what the next step's forward pass would compute
    n = nsamp * nsub
    d.ctrl[:] = _controls(rm.ix, m.nu, rm.owned, schedule, servo, np.array([n * dt]))[0]
    mujoco.mj_forward(m, d)
    _check_warnings(m, d, n, dt, None)
    samples[nsamp] = d.sensordata

    out = sample_signals(rm, sample_states, samples, params, initial)
    # an interval's records are the states at the start of its steps; its end, the sample, is
    # the next interval's first record: the sample's own values join the interval's, as the
    # Python runner's did
    out["slip_speed_max"] = np.maximum(smax, out["slip_speed"])
    out["normal_force_min"] = np.minimum(fmin, out["normal_force"])
    out["contact_lost_steps"] = lost
    keys = _OUTPUT_KEYS if rm.ix.level_yoke else _OUTPUT_KEYS + _YOKE_PITCH_KEYS
    # k * sample_dt is the time of sample k up to rounding (it is k * nsub steps)
    return Trajectory(np.arange(nsamp + 1) * sample_dt, {key: out[key] for key in keys},
                      {"wall_time_s": time.perf_counter() - t0, "steps": n})


def simulate_scenario(scenario: Scenario, params: Mapping | None = None, model: str = "paper",
                      **options) -> Trajectory:
    """simulate() on a scenario with the model's FMU parameter values (the
    scenario's with `params` over them); options: those of simulate()."""
    model = model_key(model)
    values = scenario.with_parameters(dict(params or {}), model=model)
    return simulate(RobotParameters.from_values(values), scenario.t_end, scenario.schedule,
                    servo=bool(values["servo"]), initial=scenario.initial, model=model, **options)


def run_scenario(target: Target, scenario: Scenario, params: dict | None = None, *, sample_dt: float,
                 **options) -> Trajectory:
    """The engine contract (engines.contract) of simulate_scenario: the MJCF of the
    Target's model. options: simulate's contact, progress."""
    return simulate_scenario(scenario, params, model=target.model, sample_dt=sample_dt, **options)


def time_mj_step(scenario: Scenario, params: Mapping | None = None, model: str = "paper",
                 contact: ContactSettings | None = None, *, runner: bool = False) -> tuple[float, int]:
    """(seconds per step, steps) of mj_step alone on the scenario: the baseline of the
    runner's time per step.  The model of build_model (runner=False: what the MJCF says,
    no sensors, no callback) or the runner's (runner=True: its sensors and control
    callback), from the runner's initial state, the inputs set in ctrl at each switch and
    held by mujoco.mj_step(nstep) in C in between (without the runner, no feed-forward
    and no yoke-pitch spring: the same steps, not the same motion)."""
    model = model_key(model)
    values = scenario.with_parameters(dict(params or {}), model=model)
    params = RobotParameters.from_values(values)
    servo = bool(values["servo"])
    contact = CROSSCHECK_CONTACT[model] if contact is None else contact
    p = params if servo else replace(params, k_psi_dot=0.0, k_beta=0.0, d_beta=0.0)
    if runner:
        control.install()
        rm = runner_model(p, model, contact, servo)
        m, ix, owned = rm.m, rm.ix, rm.owned
    else:
        m = build_spec(p, model, contact).compile()
        ix, owned = Indices(m, model), ()
    d = mujoco.MjData(m)
    initialize(m, d, params, model, scenario.initial)
    if runner:
        rm.set_numeric(enabled=1.0, alpha_ref=float(scenario.initial.get("alpha", 0.0)))
    dt = m.opt.timestep
    n = int(round(scenario.t_end / dt))
    edges = sorted({0, n, *(int(round(t / dt)) for t in scenario.switch_times())})
    ctrl = _controls(ix, m.nu, owned, schedule_of(scenario.schedule), servo, np.array(edges[:-1]) * dt)
    t0 = time.perf_counter()
    for row, a, b in zip(ctrl, edges[:-1], edges[1:]):
        d.ctrl[:] = row
        mujoco.mj_step(m, d, nstep=b - a)
    wall = time.perf_counter() - t0
    _check_warnings(m, d, n, dt, None)
    return wall / n, n
