/* MinGW: its own C99 printf family (%zu, %g as glibc prints them), not msvcrt's; the
   define must precede the first standard header. */
#if defined(__MINGW32__) && !defined(__USE_MINGW_ANSI_STDIO)
#define __USE_MINGW_ANSI_STDIO 1
#endif
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "sr_model.h"
#include "sr_linalg.h"
#include "sr_equations.h"

static int servo_on(const double p[SR_P_COUNT]) { return p[SR_P_servo] != 0.0; }

/* 0 is no limit: the paper's ideal motors, whose torques are the law's bit for bit */
static int slew_limited(const double p[SR_P_COUNT]) { return p[SR_P_beta_dot_ref_max] > 0.0; }
static int torque_limited(const double p[SR_P_COUNT])
{
    return p[SR_P_T_s_max] > 0.0 || p[SR_P_T_p_max] > 0.0;
}

/* The torques asked of the motors: with servo = false the inputs alone, else the inputs
   plus the paper's inner loops (the generated sr_eq_servo, or sr_eq_servo_slewed with the
   pendulum loop's slew limit). */
static void asked_torques(const double p[SR_P_COUNT], const double in[SR_NU],
                          const double x[SR_NX], double T[2])
{
    if (!servo_on(p)) {
        T[0] = in[SR_IN_T_s];
        T[1] = in[SR_IN_T_p];
    } else if (slew_limited(p)) {
        sr_eq_servo_slewed(p, in, &x[SR_X_phi], &x[SR_X_phi_dot], T);
    } else {
        sr_eq_servo(p, in, &x[SR_X_phi], &x[SR_X_phi_dot], T);
    }
}

void sr_motor_torques(const double p[SR_P_COUNT], const double in[SR_NU],
                          const double x[SR_NX], double T[2], double saturated[2])
{
    double asked[2];
    asked_torques(p, in, x, asked);
    if (torque_limited(p)) {
        sr_eq_motor_limits(p, asked, &x[SR_X_phi_dot], T, saturated);
    } else {
        T[0] = asked[0];
        T[1] = asked[1];
        saturated[0] = saturated[1] = 0.0;
    }
}

void sr_motor_indicators(const double p[SR_P_COUNT], const double in[SR_NU], const double x[SR_NX],
                         double z[SR_MOTOR_INDICATORS])
{
    double asked[2];
    asked_torques(p, in, x, asked);
    sr_eq_motor_indicators(p, asked, &x[SR_X_phi_dot], z);
}

void sr_hold_flags(const double p[SR_P_COUNT], const double in[SR_NU], const double x[SR_NX],
                   SR_HeldFlags *flags)
{
    double T[2];
    sr_motor_torques(p, in, x, T, flags->saturated);
    flags->held = 1.0;
}

void sr_flag_outputs(const SR_HeldFlags *flags, const double evaluated[2], double y[SR_NY])
{
    const double *f = flags->held != 0.0 ? flags->saturated : evaluated;
    y[SR_Y_T_s_saturated] = f[0];
    y[SR_Y_T_p_saturated] = f[1];
}

/* dT[j*SR_NX + k] = d T_j / d x_k, dTu[j*SR_NU + k] = d T_j / d in_k of asked_torques: the
   generated servo Jacobian, whose columns are (q, u), spread over the state. */
static void asked_torque_jacobian(const double p[SR_P_COUNT], const double in[SR_NU],
                                  const double x[SR_NX], double dT[2 * SR_NX],
                                  double dTu[2 * SR_NU])
{
    memset(dT, 0, 2 * SR_NX * sizeof(double));
    memset(dTu, 0, 2 * SR_NU * sizeof(double));
    if (!servo_on(p)) {
        dTu[0 * SR_NU + SR_IN_T_s] = 1.0;
        dTu[1 * SR_NU + SR_IN_T_p] = 1.0;
        return;
    }
    double dT_dx[2 * 2 * SR_NQ];
    if (slew_limited(p)) {
        sr_eq_servo_slewed_jacobian(p, in, &x[SR_X_phi], &x[SR_X_phi_dot], dT_dx, dTu);
    } else {
        sr_eq_servo_jacobian(p, in, &x[SR_X_phi], &x[SR_X_phi_dot], dT_dx, dTu);
    }
    for (int j = 0; j < 2; j++) {
        for (int k = 0; k < SR_NQ; k++) {
            dT[j * SR_NX + SR_X_phi + k] = dT_dx[j * 2 * SR_NQ + k];
            dT[j * SR_NX + SR_X_phi_dot + k] = dT_dx[j * 2 * SR_NQ + SR_NQ + k];
        }
    }
}

/* The same of motor_torques: the chain rule through sr_eq_motor_limits_jacobian, whose
   speed line adds a term in the rates. */
void sr_motor_torque_jacobian(const double p[SR_P_COUNT], const double in[SR_NU],
                              const double x[SR_NX], double dT[2 * SR_NX], double dTu[2 * SR_NU])
{
    asked_torque_jacobian(p, in, x, dT, dTu);
    if (!torque_limited(p)) return;
    double asked[2], dA[2 * SR_NX], dAu[2 * SR_NU], dT_dT_raw[4], dT_du[2 * SR_NQ];
    asked_torques(p, in, x, asked);
    memcpy(dA, dT, sizeof(dA));
    memcpy(dAu, dTu, sizeof(dAu));
    sr_eq_motor_limits_jacobian(p, asked, &x[SR_X_phi_dot], dT_dT_raw, dT_du);
    for (int j = 0; j < 2; j++) {
        for (int k = 0; k < SR_NX; k++) {
            dT[j * SR_NX + k] = dT_dT_raw[j * 2] * dA[k] + dT_dT_raw[j * 2 + 1] * dA[SR_NX + k];
        }
        for (int k = 0; k < SR_NQ; k++) dT[j * SR_NX + SR_X_phi_dot + k] += dT_du[j * SR_NQ + k];
        for (int k = 0; k < SR_NU; k++) {
            dTu[j * SR_NU + k] = dT_dT_raw[j * 2] * dAu[k] + dT_dT_raw[j * 2 + 1] * dAu[SR_NU + k];
        }
    }
}

static int all_finite(const double *v, int n)
{
    for (int i = 0; i < n; i++) if (!isfinite(v[i])) return 0;
    return 1;
}

/* Near the coordinates' singularity the equations stay finite but lose their meaning
   (the rates of the two angles that turn about one axis grow without bound), so the
   state is refused before Cholesky would call M singular or anything overflows:
   |cos theta| < 1e-6 is theta within 5.7e-5 deg of +-90 deg. */
#define SR_COORDINATE_MARGIN 1e-6

int sr_at_coordinate_singularity(const double x[SR_NX])
{
#if SR_EQ_HAS_COORDINATE_SINGULARITY
    double margin[1];
    sr_eq_coordinate_margin(&x[SR_X_phi], margin);
    return !(fabs(margin[0]) >= SR_COORDINATE_MARGIN);
#else
    (void)x;
    return 0;
#endif
}

SR_ModelStatus sr_derivatives(const double p[SR_P_COUNT], const double in[SR_NU],
                              const double x[SR_NX], double dx[SR_NX], SR_Eval *ev)
{
    const double *q = &x[SR_X_phi];
    const double *u = &x[SR_X_phi_dot];
    if (sr_at_coordinate_singularity(x)) return all_finite(x, SR_NX) ? SR_COORDINATES : SR_NONFINITE;
    sr_eq_dynamics(p, q, u, ev->M, ev->f);
    sr_eq_rolling(p, q, u, ev->v_rolling);
    sr_motor_torques(p, in, x, ev->T_applied, ev->saturated);
    double rhs[SR_NQ];
    for (int i = 0; i < SR_NQ; i++) rhs[i] = ev->f[i];
    rhs[SR_Q_psi] = ev->f[SR_Q_psi] + ev->T_applied[0];
    rhs[SR_Q_beta] = ev->f[SR_Q_beta] + ev->T_applied[1];
    if (sr_spd_solve(SR_NQ, ev->M, rhs, ev->u_dot) != 0) {
        /* a solver stage that overflowed is not a singular mass matrix */
        return all_finite(x, SR_NX) ? SR_SINGULAR : SR_NONFINITE;
    }
    /* a state this law does not move (the Coulomb floor's, where the robot rolls) stays */
    memset(dx, 0, SR_NX * sizeof(double));
    for (int i = 0; i < SR_NQ; i++) dx[SR_X_phi + i] = u[i];
    dx[SR_X_X] = ev->v_rolling[0];
    dx[SR_X_Z] = ev->v_rolling[1];
    for (int i = 0; i < SR_NQ; i++) dx[SR_X_phi_dot + i] = ev->u_dot[i];
    dx[SR_X_actuator_work] = ev->T_applied[0] * x[SR_X_psi_dot] + ev->T_applied[1] * x[SR_X_beta_dot];
    return all_finite(dx, SR_NX) ? SR_OK : SR_NONFINITE;
}

SR_ModelStatus sr_jacobian(const double p[SR_P_COUNT], const double in[SR_NU],
                           const double x[SR_NX], double J[SR_NX * SR_NX], double *Ju)
{
    double dx[SR_NX];
    SR_Eval ev;
    const SR_ModelStatus st = sr_derivatives(p, in, x, dx, &ev);
    if (st != SR_OK) return st;
    const double *q = &x[SR_X_phi];
    const double *u = &x[SR_X_phi_dot];
    enum { NQ = SR_NQ, NQ2 = SR_NQ * SR_NQ };
    double dM_dq[NQ * NQ2], df_dq[NQ2], df_du[NQ2], dv_dx[2 * 2 * NQ], dT[2 * SR_NX], dTu[2 * SR_NU];
    sr_eq_dynamics_jacobian(p, q, u, dM_dq, df_dq, df_du);
    sr_eq_rolling_jacobian(p, q, u, dv_dx);
    sr_motor_torque_jacobian(p, in, x, dT, dTu);
    memset(J, 0, SR_NX * SR_NX * sizeof(double));
    for (int i = 0; i < NQ; i++) J[(SR_X_phi + i) * SR_NX + SR_X_phi_dot + i] = 1.0;
    for (int r = 0; r < 2; r++) {
        for (int k = 0; k < NQ; k++) {
            J[(SR_X_X + r) * SR_NX + SR_X_phi + k] = dv_dx[r * 2 * NQ + k];
            J[(SR_X_X + r) * SR_NX + SR_X_phi_dot + k] = dv_dx[r * 2 * NQ + NQ + k];
        }
    }
    /* d u_dot/dx_k = M^-1 (df/dx_k + B dT/dx_k - dM/dx_k u_dot): one Cholesky solve with a
       right-hand side per angle and rate (nothing else of the state enters u_dot, and each
       column's solve is the same arithmetic whatever the others) and, for Ju, per input. */
    enum { NC = 2 * NQ };
    double R[NQ * (NC + SR_NU)];
    const int nrhs = NC + (Ju ? SR_NU : 0);
    memset(R, 0, sizeof(R));
    for (int i = 0; i < NQ; i++) {
        for (int k = 0; k < NQ; k++) {
            double dMa = 0.0;
            for (int j = 0; j < NQ; j++) dMa += dM_dq[k * NQ2 + i * NQ + j] * ev.u_dot[j];
            R[i * nrhs + k] = df_dq[i * NQ + k] - dMa;
            R[i * nrhs + NQ + k] = df_du[i * NQ + k];
        }
    }
    /* B: T_s acts on psi, T_p on beta */
    const int torque_row[2] = {SR_Q_psi, SR_Q_beta};
    for (int j = 0; j < 2; j++) {
        for (int k = 0; k < NQ; k++) {
            R[torque_row[j] * nrhs + k] += dT[j * SR_NX + SR_X_phi + k];
            R[torque_row[j] * nrhs + NQ + k] += dT[j * SR_NX + SR_X_phi_dot + k];
        }
        if (Ju) {
            for (int k = 0; k < SR_NU; k++) R[torque_row[j] * nrhs + NC + k] += dTu[j * SR_NU + k];
        }
    }
    if (sr_spd_solve_many(NQ, ev.M, R, nrhs) != 0) return SR_SINGULAR;
    for (int i = 0; i < NQ; i++) {
        for (int k = 0; k < NQ; k++) {
            J[(SR_X_phi_dot + i) * SR_NX + SR_X_phi + k] = R[i * nrhs + k];
            J[(SR_X_phi_dot + i) * SR_NX + SR_X_phi_dot + k] = R[i * nrhs + NQ + k];
        }
    }
    /* actuator power T_s psi_dot + T_p beta_dot */
    const double psi_dot = x[SR_X_psi_dot], beta_dot = x[SR_X_beta_dot];
    for (int k = 0; k < SR_NX; k++) {
        J[SR_X_actuator_work * SR_NX + k] = dT[k] * psi_dot + dT[SR_NX + k] * beta_dot;
    }
    J[SR_X_actuator_work * SR_NX + SR_X_psi_dot] += ev.T_applied[0];
    J[SR_X_actuator_work * SR_NX + SR_X_beta_dot] += ev.T_applied[1];
    if (Ju) {
        memset(Ju, 0, SR_NX * SR_NU * sizeof(double));
        for (int i = 0; i < NQ; i++) {
            for (int k = 0; k < SR_NU; k++) Ju[(SR_X_phi_dot + i) * SR_NU + k] = R[i * nrhs + NC + k];
        }
        for (int k = 0; k < SR_NU; k++) {
            Ju[SR_X_actuator_work * SR_NU + k] = dTu[k] * psi_dot + dTu[SR_NU + k] * beta_dot;
        }
    }
    return all_finite(J, SR_NX * SR_NX) ? SR_OK : SR_NONFINITE;
}

double sr_energy(const double p[SR_P_COUNT], const double x[SR_NX])
{
    double E[2];
    sr_eq_energy(p, &x[SR_X_phi], &x[SR_X_phi_dot], E);
    return E[0] + E[1];
}

/* F = G u_dot + h, from sr_eq_contact's G and h */
static void contact_force_of(const double G[3 * SR_NQ], const double h[3], const double u_dot[SR_NQ],
                             double F[3])
{
    for (int i = 0; i < 3; i++) {
        double s = h[i];
        for (int j = 0; j < SR_NQ; j++) s += G[i * SR_NQ + j] * u_dot[j];
        F[i] = s;
    }
}

void sr_contact_force(const double p[SR_P_COUNT], const double x[SR_NX],
                      const double u_dot[SR_NQ], double F[3])
{
    double G[3 * SR_NQ], h[3];
    sr_eq_contact(p, &x[SR_X_phi], &x[SR_X_phi_dot], G, h);
    contact_force_of(G, h, u_dot, F);
}

/* sqrt, not hypot: sqrt is correctly rounded everywhere, while the hypot of the glibc 2.17
   baseline (toolchains/glibc-2.17.h) rounds differently on x86_64 and aarch64, and the
   binaries give the same bits on both */
static double tangential_of(const double F[3])
{
    return sqrt(F[0] * F[0] + F[2] * F[2]);
}

double sr_friction_ratio(const double F[3])
{
    const double tangential = tangential_of(F);
    /* false for N <= 0 (and for a NaN): the cap */
    return tangential < SR_FRICTION_RATIO_MAX * F[1] ? tangential / F[1] : SR_FRICTION_RATIO_MAX;
}

void sr_outputs(const double p[SR_P_COUNT], const double in[SR_NU], const double x[SR_NX], const SR_Eval *ev,
                double y[SR_NY])
{
    sr_motor_indicators(p, in, x, &y[SR_Y_event_T_s_upper]);
    y[SR_Y_X_dot] = ev->v_rolling[0];
    y[SR_Y_Z_dot] = ev->v_rolling[1];
    y[SR_Y_energy] = sr_energy(p, x);
    y[SR_Y_T_s_applied] = ev->T_applied[0];
    y[SR_Y_T_p_applied] = ev->T_applied[1];
    double F[3];
    sr_contact_force(p, x, ev->u_dot, F);
    y[SR_Y_normal_force] = F[1];
    y[SR_Y_friction_ratio] = sr_friction_ratio(F);
    y[SR_Y_T_s_saturated] = ev->saturated[0];
    y[SR_Y_T_p_saturated] = ev->saturated[1];
}

/* F = G(q) u_dot + h(q, u): dF/dx = dG/dq u_dot + G du_dot/dx + dh/dx, dF/din = G du_dot/din. */
void sr_contact_force_jacobian(const double p[SR_P_COUNT], const double x[SR_NX],
                                   const double u_dot[SR_NQ], const double J[SR_NX * SR_NX],
                                   const double Ju[SR_NX * SR_NU], double F[3],
                                   double dF[3 * SR_NX], double dFu[3 * SR_NU])
{
    enum { NQ = SR_NQ };
    double G[3 * NQ], h[3], dG_dq[NQ * 3 * NQ], dh_dx[3 * 2 * NQ];
    const double *q = &x[SR_X_phi], *u = &x[SR_X_phi_dot];
    sr_eq_contact(p, q, u, G, h);
    sr_eq_contact_jacobian(p, q, u, dG_dq, dh_dx);
    contact_force_of(G, h, u_dot, F);
    for (int i = 0; i < 3; i++) {
        const double *Gi = &G[i * NQ];
        for (int k = 0; k < SR_NX; k++) {
            double s = 0.0;
            for (int j = 0; j < NQ; j++) s += Gi[j] * J[(SR_X_phi_dot + j) * SR_NX + k];
            dF[i * SR_NX + k] = s;
        }
        for (int k = 0; k < NQ; k++) {
            double s = dh_dx[i * 2 * NQ + k];
            for (int j = 0; j < NQ; j++) s += dG_dq[k * 3 * NQ + i * NQ + j] * u_dot[j];
            dF[i * SR_NX + SR_X_phi + k] += s;
            dF[i * SR_NX + SR_X_phi_dot + k] += dh_dx[i * 2 * NQ + NQ + k];
        }
        for (int k = 0; k < SR_NU; k++) {
            double s = 0.0;
            for (int j = 0; j < NQ; j++) s += Gi[j] * Ju[(SR_X_phi_dot + j) * SR_NU + k];
            dFu[i * SR_NU + k] = s;
        }
    }
}

/* d(F_t / N) = (F_x dF_x + F_z dF_z) / (F_t N) - F_t dN / N^2 */
void sr_friction_ratio_derivative(const double F[3], const double *dF, int n, double *out)
{
    const double tangential = tangential_of(F), N = F[1];
    const int smooth = tangential > 0.0 && tangential < SR_FRICTION_RATIO_MAX * N;
    for (int k = 0; k < n; k++) {
        out[k] = smooth ? (F[0] * dF[k] + F[2] * dF[2 * n + k]) / (tangential * N)
                              - tangential * dF[n + k] / (N * N)
                        : 0.0;
    }
}

void sr_output_jacobian(const double p[SR_P_COUNT], const double in[SR_NU],
                        const double x[SR_NX], const double u_dot[SR_NQ],
                        const double J[SR_NX * SR_NX], const double Ju[SR_NX * SR_NU],
                        double Yx[SR_NY * SR_NX], double Yu[SR_NY * SR_NU])
{
    enum { NQ = SR_NQ };
    double dv[2 * 2 * NQ], dE[2 * NQ], dT[2 * SR_NX], dTu[2 * SR_NU];
    sr_eq_rolling_jacobian(p, &x[SR_X_phi], &x[SR_X_phi_dot], dv);
    sr_eq_energy_gradient(p, &x[SR_X_phi], &x[SR_X_phi_dot], dE);
    sr_motor_torque_jacobian(p, in, x, dT, dTu);
    memset(Yx, 0, SR_NY * SR_NX * sizeof(double));
    memset(Yu, 0, SR_NY * SR_NU * sizeof(double));
    for (int k = 0; k < NQ; k++) {
        Yx[SR_Y_X_dot * SR_NX + SR_X_phi + k] = dv[k];
        Yx[SR_Y_X_dot * SR_NX + SR_X_phi_dot + k] = dv[NQ + k];
        Yx[SR_Y_Z_dot * SR_NX + SR_X_phi + k] = dv[2 * NQ + k];
        Yx[SR_Y_Z_dot * SR_NX + SR_X_phi_dot + k] = dv[3 * NQ + k];
        Yx[SR_Y_energy * SR_NX + SR_X_phi + k] = dE[k];
        Yx[SR_Y_energy * SR_NX + SR_X_phi_dot + k] = dE[NQ + k];
    }
    for (int j = 0; j < 2; j++) {
        for (int k = 0; k < SR_NX; k++) Yx[(SR_Y_T_s_applied + j) * SR_NX + k] = dT[j * SR_NX + k];
        for (int k = 0; k < SR_NU; k++) Yu[(SR_Y_T_s_applied + j) * SR_NU + k] = dTu[j * SR_NU + k];
    }
    double F[3], dF[3 * SR_NX], dFu[3 * SR_NU];
    sr_contact_force_jacobian(p, x, u_dot, J, Ju, F, dF, dFu);
    memcpy(&Yx[SR_Y_normal_force * SR_NX], &dF[SR_NX], SR_NX * sizeof(double));
    memcpy(&Yu[SR_Y_normal_force * SR_NU], &dFu[SR_NU], SR_NU * sizeof(double));
    sr_friction_ratio_derivative(F, dF, SR_NX, &Yx[SR_Y_friction_ratio * SR_NX]);
    sr_friction_ratio_derivative(F, dFu, SR_NU, &Yu[SR_Y_friction_ratio * SR_NU]);
    sr_motor_indicator_jacobian(p, in, x, &Yx[SR_Y_event_T_s_upper * SR_NX], &Yu[SR_Y_event_T_s_upper * SR_NU]);
}

/* the chain rule through the torques asked */
void sr_motor_indicator_jacobian(const double p[SR_P_COUNT], const double in[SR_NU], const double x[SR_NX],
                                 double dz[SR_MOTOR_INDICATORS * SR_NX], double dzu[SR_MOTOR_INDICATORS * SR_NU])
{
    enum { NQ = SR_NQ };
    double asked[2], dA[2 * SR_NX], dAu[2 * SR_NU], dz_dT_raw[2 * SR_MOTOR_INDICATORS],
           dz_du[SR_MOTOR_INDICATORS * NQ];
    asked_torques(p, in, x, asked);
    asked_torque_jacobian(p, in, x, dA, dAu);
    sr_eq_motor_indicators_jacobian(p, asked, &x[SR_X_phi_dot], dz_dT_raw, dz_du);
    for (int j = 0; j < SR_MOTOR_INDICATORS; j++) {
        double *row = &dz[j * SR_NX], *row_u = &dzu[j * SR_NU];
        for (int k = 0; k < SR_NX; k++) row[k] = dz_dT_raw[j * 2] * dA[k] + dz_dT_raw[j * 2 + 1] * dA[SR_NX + k];
        for (int k = 0; k < NQ; k++) row[SR_X_phi_dot + k] += dz_du[j * NQ + k];
        for (int k = 0; k < SR_NU; k++) row_u[k] = dz_dT_raw[j * 2] * dAu[k] + dz_dT_raw[j * 2 + 1] * dAu[SR_NU + k];
    }
}

int sr_check_physical(const double p[SR_P_COUNT], char *why, size_t why_size)
{
    if (!(p[SR_P_R_p] < p[SR_P_R_s])) {
        snprintf(why, why_size, "R_p = %g m is invalid: expected R_p < R_s = %g m "
                 "(the pendulum must fit inside the hull)", p[SR_P_R_p], p[SR_P_R_s]);
        return -1;
    }
    if (p[SR_P_psi_dot_max] > 0.0 && !(p[SR_P_T_s_max] > 0.0)) {
        snprintf(why, why_size, "psi_dot_max = %g rad/s is invalid with T_s_max = %g N.m: the hull "
                 "motor's torque-speed line runs from T_s_max at rest to 0 at psi_dot_max, so it "
                 "needs T_s_max > 0 (or psi_dot_max = 0, no speed limit)", p[SR_P_psi_dot_max],
                 p[SR_P_T_s_max]);
        return -1;
    }
    if (p[SR_P_beta_dot_ref_max] > 0.0 && !(p[SR_P_d_beta] > 0.0)) {
        snprintf(why, why_size, "beta_dot_ref_max = %g rad/s is invalid with d_beta = %g N.m.s/rad: "
                 "the slew limit clamps the pendulum servo's stiffness term to +-d_beta "
                 "beta_dot_ref_max, so it needs d_beta > 0 (or beta_dot_ref_max = 0, no limit)",
                 p[SR_P_beta_dot_ref_max], p[SR_P_d_beta]);
        return -1;
    }
    return 0;
}

/* A singular M with a hull this much lighter than the rest is the known
   case: at theta = +-90 deg the hull's spin inertia 2/3 m_H R_s^2 falls
   below the Cholesky pivot threshold (sr_linalg.c, relative 1e-12; with the
   default m_Y and m_P, for m_H below about 1e-12 kg). The margin only decides
   which explanation a message gives. */
#define SR_NEGLIGIBLE_HULL_RATIO 1e-9

void sr_explain_failure(SR_ModelStatus st, const double p[SR_P_COUNT], const double x[SR_NX],
                        char *text, size_t size)
{
    if (st == SR_NONFINITE) {
        snprintf(text, size, "the equations produced a non-finite value (a state, input or "
                 "parameter too large for double precision)");
        return;
    }
    if (st == SR_COORDINATES) {
        char where[64] = "theta";
        if (x) snprintf(where, sizeof(where), "theta = %.9g rad", x[SR_X_theta]);
        snprintf(text, size, "the state is at a singularity of the model's coordinates: %s is "
                 "within %.2g deg of +-90 deg, where the drive axis is vertical and phi and alpha "
                 "turn about the same axis, so their rates are not determined", where,
                 asin(SR_COORDINATE_MARGIN) * 180.0 / 3.14159265358979323846);
        return;
    }
    if (st != SR_SINGULAR) {
        snprintf(text, size, "no error");
        return;
    }
    char where[96] = "";
    if (x) snprintf(where, sizeof(where), " at theta = %g rad, beta = %g rad", x[SR_X_theta], x[SR_X_beta]);
    const double m_H = p[SR_P_m_H], others = p[SR_P_m_Y] + p[SR_P_m_P];
    if (m_H < SR_NEGLIGIBLE_HULL_RATIO * others) {
        /* at theta = +-90 deg the spin axis is vertical: spinning the hull
           rolls nothing, so nothing but the hull's own inertia resists psi */
        snprintf(text, size, "singular mass matrix%s: the hull mass m_H = %g kg is negligible "
                 "against m_Y + m_P = %g kg, and at theta = +-90 deg only the hull's own inertia "
                 "2/3 m_H R_s^2 = %g kg m^2 resists its spin psi", where, m_H, others,
                 2.0 / 3.0 * m_H * p[SR_P_R_s] * p[SR_P_R_s]);
    } else {
        snprintf(text, size, "singular mass matrix%s with m_H = %g kg, m_Y = %g kg, m_P = %g kg, "
                 "R_s = %g m, R_p = %g m (not positive definite to working precision)", where, m_H,
                 p[SR_P_m_Y], p[SR_P_m_P], p[SR_P_R_s], p[SR_P_R_p]);
    }
}
