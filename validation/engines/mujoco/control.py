"""The runner's control law in C: MuJoCo's control callback (mjcb_control), so that no
Python runs between two steps.

What it does, in every forward pass of a model built by stepping.runner_model (it
returns at once for any other model, and while the model's `enabled` is 0):

* the servo's gravity feed-forward: the ctrl of the motor ``T_p_gravity`` on the
  pendulum hinge is set to tau_g = -axis . ((c - a) x m_P gravity), minus the
  pendulum's gravity torque about its hinge (c its centre of mass, a and axis the
  hinge's anchor and axis, all of MuJoCo's kinematics of this pass).  That is the
  FMU's feed-forward term by definition (the generated gravity_feedforward is this
  torque of the FMU's model: m_P g R_p sin(theta + beta) for the paper's, with the
  yoke pitch alpha for the free yoke), computed from MuJoCo's own state, so that one
  source covers both models.  With the servo off it is 0.
* the free-yoke model's yoke-pitch spring and damper: the torque
  (-k_alpha alpha - d_alpha alpha_dot) n on the yoke through xfrc_applied, with alpha
  the YXZ third angle of the yoke (unwrapped against the last one, so that the spring
  sees the FMU's continuous alpha), alpha_dot = n . omega_yoke and n the yoke-pitch
  axis (kinematics.yoke_pitch_axis: (R02, 0, R22) / (R02^2 + R22^2)).
* the motors' limits (the FMU's T_s_max, T_p_max, psi_dot_max, beta_dot_ref_max; off
  while all are 0).  With limits, runner_model zeroes the gains of the servo actuators
  (``psi_dot_servo``, ``beta_servo``, whose ctrl still carries the references) and the
  callback gives each joint the motor's whole law, beside the input motor (and the
  feed-forward on beta), through its own actuators: a motor (``*_limited``, force =
  ctrl) for the constant part and affine gains on the velocity (``*_limited_slope``,
  force = ctrl qdot) and, on beta, the position (``beta_limited_stiffness``, force =
  ctrl q).  Within the limits their ctrls are the servo's gains (-k_psi_dot; -k_beta,
  -d_beta), which MuJoCo integrates implicitly as it does the servo actuators' (the same
  trajectory to 1e-16 on a test hinge); at a limit, the limit's own (0 on a flat limit,
  -T_s_max/psi_dot_max on the speed line).  MuJoCo's discrete integrator leaves out an
  actuator's negative damping (measured: a servo's kv "cancelled" by an affine gain of
  +kv still damps the step), so the law cannot be had by cancelling the servo's gains,
  nor by a force range (actuatorfrcrange, which the MJCF sets as a guard), which would
  keep the servo's damping in the implicit step of a motor that at its limit has none.
  The regime (within, at the upper or the lower limit) is the step's start's; the FMU
  switches within a step, a first-order difference the cross-check's ladder measures.

MuJoCo runs the callback after the velocity stage and before the actuators, so it sees
the state of the step and its forces enter that step, as the Python runner's controls
set before mj_step did; it writes only its own outputs (overwrites, never adds), so a
second forward pass at the same state gives the same controls.  The integrators the
cross-check runs (discrete, implicitfast) make one forward pass per step; rk4 makes four,
one per stage, so there the controls follow the state within the step, where the Python
runner held them at the step's start.

Parameters and memory live in the model and the data, not in the process: the model's
numeric ``spherical_robot_control`` holds the layout NUMERIC (what to do, the gains,
where the bodies, joint and actuator are); the data's userdata holds the callback's
memory USERDATA (the last alpha).  mujoco.rollout clears userdata at the start of each
call (MuJoCo 4.2; earlier versions leave it), so the runner writes the last alpha of a
chunk into the numeric's ``alpha_ref`` before the next, and the callback unwraps against
it while its memory is unset.

The callback pointer itself is MuJoCo's, process-global: install() puts this one there
(idempotently, under a lock) and refuses if another callback is installed; the runner
checks after every chunk that it ran (the feed-forward motor's ctrl is NaN in the
control sequence and only the callback replaces it: if anything else took the pointer,
MuJoCo's bad-control warning stops the rollout and the runner raises).  Concurrent runs
in threads share it safely: it reads its model and writes its own data only.

The source is compiled at first use in each process with the build's C compiler
(fmu/toolchain.py: $CC, else cc or gcc, else zig's from the ziglang package) against the headers of the installed MuJoCo wheel, so that the struct layout is
that of the library that runs it; it calls no MuJoCo function (it reads mjModel and
mjData fields only) and so needs no linking against libmujoco.
"""
from __future__ import annotations

import ctypes
import functools
import subprocess
import tempfile
import threading
from pathlib import Path

import mujoco

from ...errors import MissingDependency
from ...fmu import toolchain

NUMERIC_NAME = "spherical_robot_control"
#: the numeric's fields, in order (the C source gets their indices from here)
#: the actuators that carry the motors' limits (name, joint, what their gain multiplies: None
#: for a motor, force = ctrl), added by stepping.runner_model and driven by the callback
LIMIT_ACTUATORS = (("psi_limited", "psi", None), ("psi_limited_slope", "psi", "qdot"),
                   ("beta_limited", "beta", None), ("beta_limited_slope", "beta", "qdot"),
                   ("beta_limited_stiffness", "beta", "q"))
NUMERIC = ("layout", "enabled", "servo", "pitch_spring", "k_alpha", "d_alpha", "alpha_ref",
           "pendulum", "beta_joint", "feedforward", "yoke",
           # the motors' limits: what they are, the servo's gains, where the joints and actuators are
           "limits", "T_s_max", "T_p_max", "psi_dot_max", "beta_dot_ref_max", "k_psi_dot", "k_beta",
           "d_beta", "psi_dof", "beta_qpos", "beta_dof", "a_T_s", "a_T_p", "a_psi", "a_beta",
           *(name for name, _, _ in LIMIT_ACTUATORS))
#: the numeric's fields that hold the ids of the actuators the callback drives (their ctrl in
#: a control sequence is NaN: only the callback replaces it)
CALLBACK_ACTUATORS = ("feedforward", *(name for name, _, _ in LIMIT_ACTUATORS))
#: the data's userdata: the callback's memory (memory_set = 0 after a reset or rollout's start)
USERDATA = ("memory_set", "alpha_last")
#: raised when the source's layout changes: a model of another layout is left alone
LAYOUT_VERSION = 2.0

_SOURCE = r"""
#include <math.h>
#include <string.h>
#include <mujoco/mujoco.h>

%(defines)s

static const mjtNum* sr_numeric(const mjModel* m)
{
    for (int i = 0; i < m->nnumeric; i++) {
        if (strcmp(m->names + m->name_numericadr[i], "%(name)s") == 0) {
            if (m->numeric_size[i] != SR_NUMERIC_SIZE) return 0;
            const mjtNum* p = m->numeric_data + m->numeric_adr[i];
            return p[SR_LAYOUT] == %(layout)r ? p : 0;
        }
    }
    return 0;
}

/* The hull motor's upper limit at the speed w as c + s w (s: the line's slope, 0 off it):
   T_max in the direction of w falling to 0 at w_0 (0: no line); the lower limit at w is
   minus the upper at -w. */
static void sr_driving_limit(mjtNum T_max, mjtNum w_0, mjtNum w, mjtNum* c, mjtNum* s)
{
    if (w_0 <= 0.0 || w <= 0.0) { *c = T_max; *s = 0.0; }
    else if (w >= w_0) { *c = 0.0; *s = 0.0; }
    else { *c = T_max; *s = -T_max/w_0; }
}

/* With limits, the motors' whole law: the servo actuators' gains are 0 (runner_model), and
   each joint's torque is the callback's actuators' c + s qdot (+ k q on beta), besides the
   input motor (and the feed-forward on beta): the law's own gains where the motor is within
   its limits, the limit's where not. */
static void sr_motor_limits(const mjModel* m, mjData* d, const mjtNum* p, mjtNum tau_g)
{
    mjtNum* u = d->ctrl;
    const int psi_c = (int)p[SR_PSI_LIMITED], psi_s = (int)p[SR_PSI_LIMITED_SLOPE];
    const int beta_c = (int)p[SR_BETA_LIMITED], beta_s = (int)p[SR_BETA_LIMITED_SLOPE];
    const int beta_k = (int)p[SR_BETA_LIMITED_STIFFNESS];
    u[psi_c] = u[psi_s] = u[beta_c] = u[beta_s] = u[beta_k] = 0.0;
    if (p[SR_LIMITS] == 0.0) return;
    const int servo = p[SR_SERVO] != 0.0;

    /* hull: asked = T_in + kv (ref - w) */
    const mjtNum T_s_max = p[SR_T_S_MAX], w_0 = p[SR_PSI_DOT_MAX];
    const mjtNum w = d->qvel[(int)p[SR_PSI_DOF]];
    const mjtNum kv = servo ? p[SR_K_PSI_DOT] : 0.0;
    const mjtNum T_s_in = u[(int)p[SR_A_T_S]];
    const mjtNum ref_s = servo ? u[(int)p[SR_A_PSI]] : 0.0;
    mjtNum c = T_s_in + kv*ref_s, s = -kv;          /* asked = c + s w */
    if (T_s_max > 0.0) {
        mjtNum uc, us, lc, ls;
        sr_driving_limit(T_s_max, w_0, w, &uc, &us);
        sr_driving_limit(T_s_max, w_0, -w, &lc, &ls);     /* lower = -lc + ls w */
        const mjtNum asked = c + s*w;
        if (asked > uc + us*w) { c = uc; s = us; }
        else if (asked < -lc + ls*w) { c = -lc; s = ls; }
    }
    u[psi_c] = c - T_s_in;
    u[psi_s] = s;

    /* pendulum: asked = T_in + tau_g + stiffness - kd beta_dot, stiffness = kp (ref - beta)
       clamped to +-kd beta_dot_ref_max */
    const mjtNum b = d->qpos[(int)p[SR_BETA_QPOS]], bd = d->qvel[(int)p[SR_BETA_DOF]];
    const mjtNum kp = servo ? p[SR_K_BETA] : 0.0, kd = servo ? p[SR_D_BETA] : 0.0;
    const mjtNum ref_p = servo ? u[(int)p[SR_A_BETA]] : 0.0;
    const mjtNum T_p_in = u[(int)p[SR_A_T_P]];
    mjtNum c_p = kp*ref_p, k_p = -kp, s_p = -kd;     /* beyond T_in + tau_g: c_p + k_p beta + s_p beta_dot */
    const mjtNum bound = kd*p[SR_BETA_DOT_REF_MAX];
    const mjtNum stiffness = kp*(ref_p - b);
    if (servo && p[SR_BETA_DOT_REF_MAX] > 0.0 && (stiffness > bound || stiffness < -bound)) {
        c_p = stiffness > bound ? bound : -bound;
        k_p = 0.0;
    }
    const mjtNum T_p_max = p[SR_T_P_MAX];
    const mjtNum asked_p = T_p_in + tau_g + c_p + k_p*b + s_p*bd;
    if (T_p_max > 0.0 && (asked_p > T_p_max || asked_p < -T_p_max)) {
        c_p = (asked_p > 0.0 ? T_p_max : -T_p_max) - T_p_in - tau_g;
        k_p = s_p = 0.0;
    }
    u[beta_c] = c_p;
    u[beta_k] = k_p;
    u[beta_s] = s_p;
}

void sr_control(const mjModel* m, mjData* d)
{
    const mjtNum* p = sr_numeric(m);
    if (!p || p[SR_ENABLED] == 0.0 || m->nuserdata < SR_USERDATA_SIZE) return;

    /* the servo's gravity feed-forward: minus the pendulum's gravity torque about its hinge */
    mjtNum tau_g = 0.0;
    if (p[SR_SERVO] != 0.0) {
        int b = (int)p[SR_PENDULUM], j = (int)p[SR_BETA_JOINT];
        const mjtNum *c = d->xipos + 3*b, *a = d->xanchor + 3*j, *n = d->xaxis + 3*j;
        const mjtNum *g = m->opt.gravity, mass = m->body_mass[b];
        mjtNum r[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
        mjtNum F[3] = {mass*g[0], mass*g[1], mass*g[2]};
        mjtNum T[3] = {r[1]*F[2] - r[2]*F[1], r[2]*F[0] - r[0]*F[2], r[0]*F[1] - r[1]*F[0]};
        tau_g = -(n[0]*T[0] + n[1]*T[1] + n[2]*T[2]);
    }
    d->ctrl[(int)p[SR_FEEDFORWARD]] = tau_g;

    sr_motor_limits(m, d, p, tau_g);

    /* the free yoke's pitch spring and damper, a torque about the yoke-pitch axis */
    if (p[SR_PITCH_SPRING] != 0.0) {
        int y = (int)p[SR_YOKE];
        const mjtNum* R = d->xmat + 9*y;
        const mjtNum two_pi = 2.0*3.14159265358979323846;
        mjtNum raw = atan2(R[3], R[4]);
        mjtNum ref = d->userdata[SR_MEMORY_SET] != 0.0 ? d->userdata[SR_ALPHA_LAST] : p[SR_ALPHA_REF];
        /* nearbyint rounds half to even, as Python's round() of the Python runner */
        mjtNum alpha = raw + two_pi*nearbyint((ref - raw)/two_pi);
        d->userdata[SR_ALPHA_LAST] = alpha;
        d->userdata[SR_MEMORY_SET] = 1.0;
        mjtNum c2 = R[2]*R[2] + R[8]*R[8];
        mjtNum nx = R[2]/c2, nz = R[8]/c2;
        const mjtNum* w = d->cvel + 6*y;              /* angular velocity, world frame */
        mjtNum alpha_dot = nx*w[0] + nz*w[2];
        mjtNum tau = -p[SR_K_ALPHA]*alpha - p[SR_D_ALPHA]*alpha_dot;
        mjtNum* f = d->xfrc_applied + 6*y;
        f[3] = tau*nx;
        f[4] = 0.0;
        f[5] = tau*nz;
    }
}
"""


def source() -> str:
    """The C source, its indices from NUMERIC and USERDATA."""
    defines = [f"#define SR_{name.upper()} {i}" for i, name in enumerate(NUMERIC)]
    defines += [f"#define SR_NUMERIC_SIZE {len(NUMERIC)}"]
    defines += [f"#define SR_{name.upper()} {i}" for i, name in enumerate(USERDATA)]
    defines += [f"#define SR_USERDATA_SIZE {len(USERDATA)}"]
    return _SOURCE % {"defines": "\n".join(defines), "name": NUMERIC_NAME, "layout": LAYOUT_VERSION}


def _compiler() -> list[str]:
    """The build's C compiler (fmu/toolchain.py: CC, else cc or gcc, else zig's)."""
    try:
        return toolchain.compiler_command()
    except FileNotFoundError as e:
        raise MissingDependency(f"the MuJoCo runner compiles its control callback with a C compiler: {e}; "
                                "install one (apt-get install gcc, or pip install ziglang) or set CC") from None


@functools.cache
def _library() -> ctypes.CDLL:
    """The compiled callback, loaded; compiled once per process (functools.cache: the
    library is immutable once built)."""
    include = Path(mujoco.__file__).parent / "include"
    if not (include / "mujoco" / "mujoco.h").is_file():
        raise MissingDependency(f"the MuJoCo runner compiles against the mujoco wheel's headers, expected at "
                                f"{include / 'mujoco' / 'mujoco.h'} (mujoco {mujoco.__version__}); reinstall mujoco")
    with tempfile.TemporaryDirectory(prefix="sr-mjcb-") as tmp:
        c_file, so_file = Path(tmp) / "sr_control.c", Path(tmp) / "sr_control.so"
        c_file.write_text(source())
        cmd = [*_compiler(), "-O2", "-std=c99", "-shared", "-fPIC", f"-I{include}", str(c_file), "-o",
               str(so_file), "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"compiling the MuJoCo control callback failed ({' '.join(cmd)} exited with "
                               f"{proc.returncode}):\n{proc.stderr[-4000:]}")
        # loaded, the library stays mapped after its file is removed
        return ctypes.CDLL(str(so_file))


# one compile and one install at a time: runs started in threads (the ladder's) would
# otherwise compile twice and see each other's library as "another callback"
_lock = threading.RLock()


def callback():
    """The ctypes function of the compiled callback (what install() puts in MuJoCo)."""
    with _lock:
        return _library().sr_control


def install() -> None:
    """Make this callback MuJoCo's mjcb_control, unless another one is installed."""
    with _lock:
        fn = callback()
        current = mujoco.get_mjcb_control()
        if current is None:
            mujoco.set_mjcb_control(fn)
        elif current is not fn:
            raise RuntimeError(f"another MuJoCo control callback is installed in this process ({current!r}); "
                               "the MuJoCo runner needs its own (spherical_robot.engines.mujoco.control): "
                               "mujoco.set_mjcb_control(None) first")
