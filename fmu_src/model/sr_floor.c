/* The Coulomb floor's law (sr_floor.h; validation/model/floor.py is its Python twin, and
   tests/test_floor_fmu.py holds the two to each other). */
#include <math.h>
#include <string.h>
#include "sr_floor.h"
#include "sr_linalg.h"
#include "sr_equations.h"

enum { NV = SR_NQ + 3, CENTRE = 3 };   /* v = (X_dot, Y_dot, Z_dot, u) */

static int all_finite(const double *v, int n)
{
    for (int i = 0; i < n; i++) if (!isfinite(v[i])) return 0;
    return 1;
}

/* M g: the potential of the centre's height is M g (Y - R_s) */
static double weight_of(const double p[SR_P_COUNT])
{
    return (p[SR_P_m_H] + p[SR_P_m_Y] + p[SR_P_m_P]) * p[SR_P_g];
}

/* The contact point's velocity J v = (slip_x, Y_dot, slip_z) and its rate J v_dot + b: the
   rolling velocity is linear in u, so its rate is dv/dq u + dv/du u_dot. */
static void contact_jacobian(const double p[SR_P_COUNT], const double *q, const double *u,
                             double J[3 * NV], double b[3])
{
    double dv[2 * 2 * SR_NQ];
    sr_eq_rolling_jacobian(p, q, u, dv);
    memset(J, 0, 3 * NV * sizeof(double));
    J[0 * NV + 0] = J[1 * NV + 1] = J[2 * NV + 2] = 1.0;
    b[0] = b[1] = b[2] = 0.0;
    for (int k = 0; k < SR_NQ; k++) {
        J[0 * NV + CENTRE + k] = -dv[0 * 2 * SR_NQ + SR_NQ + k];
        J[2 * NV + CENTRE + k] = -dv[1 * 2 * SR_NQ + SR_NQ + k];
        b[0] -= dv[0 * 2 * SR_NQ + k] * u[k];
        b[2] -= dv[1 * 2 * SR_NQ + k] * u[k];
    }
}

/* v = (the centre's velocity: rolling's plus the slip, Y_dot; u) */
static void velocities(const double p[SR_P_COUNT], const double x[SR_NX], double v[NV])
{
    double rolling[2];
    sr_eq_rolling(p, &x[SR_X_phi], &x[SR_X_phi_dot], rolling);
    v[0] = rolling[0] + x[SR_X_slip_x];
    v[1] = x[SR_X_Y_dot];
    v[2] = rolling[1] + x[SR_X_slip_z];
    for (int k = 0; k < SR_NQ; k++) v[CENTRE + k] = x[SR_X_phi_dot + k];
}

/* The free centre's momentum M_c v at x, with M_c and v: what its kinetic energy
   K = v^T M_c v / 2 and K's gradient are made of. */
static void free_momentum(const double p[SR_P_COUNT], const double x[SR_NX], double M[NV * NV], double v[NV],
                          double Mv[NV])
{
    double f[NV];
    sr_eq_free_dynamics(p, &x[SR_X_phi], &x[SR_X_phi_dot], M, f);
    velocities(p, x, v);
    for (int i = 0; i < NV; i++) {
        Mv[i] = 0.0;
        for (int j = 0; j < NV; j++) Mv[i] += M[i * NV + j] * v[j];
    }
}

/* M_c and f_c + B T, with T the motors' torques at x */
static void free_dynamics(const double p[SR_P_COUNT], const double in[SR_NU], const double x[SR_NX],
                          double M[NV * NV], double rhs[NV], SR_Eval *ev)
{
    sr_eq_free_dynamics(p, &x[SR_X_phi], &x[SR_X_phi_dot], M, rhs);
    sr_motor_torques(p, in, x, ev->T_applied, ev->saturated);
    rhs[CENTRE + SR_Q_psi] += ev->T_applied[0];
    rhs[CENTRE + SR_Q_beta] += ev->T_applied[1];
}

/* The direction d of a slide's friction -mu N d: (s + SR_SLIP_SCALE anchor) normalised. A
   slide starts from zero slip, where s / |s| has no direction and a solver's perturbations
   would turn it at will; with the anchor the law is smooth there and keeps to s / |s| within
   SR_SLIP_SCALE / |s| once the slip is under way. Returns the length it was normalised by. */
static double friction_direction(const double s[2], const double anchor[2], double d[2])
{
    d[0] = s[0] + SR_SLIP_SCALE * anchor[0];
    d[1] = s[1] + SR_SLIP_SCALE * anchor[1];
    const double n = hypot(d[0], d[1]);
    d[0] /= n;
    d[1] /= n;
    return n;
}

/* Sliding: Y_ddot = 0 with F = N (-mu d_x, 1, -mu d_z), N unknown; v_dot = M^-1 (rhs + J^T w N). */
static SR_ModelStatus slide_accelerations(const double M[NV * NV], const double rhs[NV], const double J[3 * NV],
                                          double mu, const double d[2], double v_dot[NV], double F[3])
{
    const double w[3] = {-mu * d[0], 1.0, -mu * d[1]};
    double B[NV * 2];
    for (int j = 0; j < NV; j++) {
        B[j * 2] = rhs[j];
        B[j * 2 + 1] = J[0 * NV + j] * w[0] + J[1 * NV + j] * w[1] + J[2 * NV + j] * w[2];
    }
    if (sr_spd_solve_many(NV, M, B, 2) != 0) return SR_SINGULAR;
    /* the normal row of J is e_Y and its bias 0: Y_ddot = a_Y + N g_Y = 0 */
    const double g_Y = B[1 * 2 + 1];
    if (!(g_Y > 0.0)) return SR_SINGULAR;
    const double N = -B[1 * 2] / g_Y;
    for (int j = 0; j < NV; j++) v_dot[j] = B[j * 2] + N * B[j * 2 + 1];
    v_dot[1] = 0.0;     /* Y stays on the floor exactly, not to the solve's rounding */
    for (int i = 0; i < 3; i++) F[i] = N * w[i];
    return SR_OK;
}

/* Rolling's indicators from its floor force F. */
static void rolling_indicators(double mu, const double F[3], double z[2])
{
    z[0] = F[1];
    z[1] = mu * F[1] - hypot(F[0], F[2]);
}

/* Rolling: the paper's model, its own reduced dynamics (the slip and Y_dot stay 0, so the
   friction does no work); the force its rolling needs only where asked for (force). */
static SR_ModelStatus rolling_derivatives(const double p[SR_P_COUNT], const double in[SR_NU], const double x[SR_NX],
                                          double dx[SR_NX], SR_FloorEval *ev, int force)
{
    const double s[2] = {x[SR_X_slip_x], x[SR_X_slip_z]};
    const SR_ModelStatus st = sr_derivatives(p, in, x, dx, &ev->rolling);
    if (st != SR_OK) return st;
    dx[SR_X_X] += s[0];
    dx[SR_X_Z] += s[1];
    dx[SR_X_Y] = x[SR_X_Y_dot];
    ev->centre[0] = ev->rolling.v_rolling[0] + s[0];
    ev->centre[1] = x[SR_X_Y_dot];
    ev->centre[2] = ev->rolling.v_rolling[1] + s[1];
    if (!force) return SR_OK;
    sr_contact_force(p, x, ev->rolling.u_dot, ev->F);
    rolling_indicators(p[SR_P_mu], ev->F, ev->z);
    dx[SR_X_friction_work] = -(ev->F[0] * s[0] + ev->F[2] * s[1]);
    return all_finite(dx, SR_NX) && all_finite(ev->z, 2) ? SR_OK : SR_NONFINITE;
}

SR_ModelStatus sr_floor_rates(const double p[SR_P_COUNT], const double in[SR_NU], const double x[SR_NX],
                              const SR_Contact *contact, double dx[SR_NX])
{
    SR_FloorEval ev;
    if (contact->mode == SR_ROLLING) {
        memset(dx, 0, SR_NX * sizeof(double));
        return rolling_derivatives(p, in, x, dx, &ev, 0);
    }
    return sr_floor_derivatives(p, in, x, contact, dx, &ev);
}

SR_ModelStatus sr_floor_indicators(const double p[SR_P_COUNT], const double in[SR_NU], const double x[SR_NX],
                                   const SR_Contact *contact, const double dx[SR_NX], double z[2])
{
    if (contact->mode == SR_ROLLING) {
        double F[3];
        sr_contact_force(p, x, &dx[SR_X_phi_dot], F);
        rolling_indicators(p[SR_P_mu], F, z);
        return all_finite(z, 2) ? SR_OK : SR_NONFINITE;
    }
    if (contact->mode == SR_FLIGHT) {
        z[0] = x[SR_X_Y] - p[SR_P_R_s] + SR_TOUCHDOWN_MARGIN;
        z[1] = 1.0;
        return SR_OK;
    }
    double rates[SR_NX];
    SR_FloorEval ev;
    const SR_ModelStatus st = sr_floor_derivatives(p, in, x, contact, rates, &ev);
    z[0] = ev.z[0];
    z[1] = ev.z[1];
    return st;
}

/* The free centre off rolling (sliding or in flight) at x, solved: what the rates and their
   Jacobian are both made of. */
typedef struct {
    double M[NV * NV], rhs[NV];   /* M_c and f_c + B T */
    double J[3 * NV], b[3];       /* the contact point's velocity J v and its rate's bias */
    double v_dot[NV];
    double F[3];                  /* the floor's force (0 in flight) */
    double d[2], d_norm;          /* sliding: the friction's direction and what it was normalised by */
} FreeCentre;

static SR_ModelStatus solve_free_centre(const double p[SR_P_COUNT], const double in[SR_NU], const double x[SR_NX],
                                        const SR_Contact *contact, FreeCentre *fc, SR_Eval *rolling)
{
    if (sr_at_coordinate_singularity(x)) return all_finite(x, SR_NX) ? SR_COORDINATES : SR_NONFINITE;
    free_dynamics(p, in, x, fc->M, fc->rhs, rolling);
    contact_jacobian(p, &x[SR_X_phi], &x[SR_X_phi_dot], fc->J, fc->b);
    fc->F[0] = fc->F[1] = fc->F[2] = 0.0;
    fc->d[0] = fc->d[1] = 0.0;
    fc->d_norm = 1.0;
    if (contact->mode == SR_FLIGHT) {
        if (sr_spd_solve(NV, fc->M, fc->rhs, fc->v_dot) != 0) return all_finite(x, SR_NX) ? SR_SINGULAR : SR_NONFINITE;
        return SR_OK;
    }
    const double s[2] = {x[SR_X_slip_x], x[SR_X_slip_z]};
    fc->d_norm = friction_direction(s, contact->anchor, fc->d);
    const SR_ModelStatus st = slide_accelerations(fc->M, fc->rhs, fc->J, p[SR_P_mu], fc->d, fc->v_dot, fc->F);
    if (st != SR_OK) return all_finite(x, SR_NX) ? st : SR_NONFINITE;
    return SR_OK;
}

SR_ModelStatus sr_floor_derivatives(const double p[SR_P_COUNT], const double in[SR_NU],
                                    const double x[SR_NX], const SR_Contact *contact,
                                    double dx[SR_NX], SR_FloorEval *ev)
{
    const double s[2] = {x[SR_X_slip_x], x[SR_X_slip_z]};
    memset(dx, 0, SR_NX * sizeof(double));
    if (contact->mode == SR_ROLLING) return rolling_derivatives(p, in, x, dx, ev, 1);
    FreeCentre fc;
    const SR_ModelStatus st = solve_free_centre(p, in, x, contact, &fc, &ev->rolling);
    if (st != SR_OK) return st;
    const double *J = fc.J, *b = fc.b, *v_dot = fc.v_dot;
    double v[NV];
    velocities(p, x, v);
    for (int i = 0; i < 3; i++) ev->F[i] = fc.F[i];
    if (contact->mode == SR_FLIGHT) {
        ev->z[0] = x[SR_X_Y] - p[SR_P_R_s] + SR_TOUCHDOWN_MARGIN;
        ev->z[1] = 1.0;
    } else {
        ev->z[0] = ev->F[1];
    }
    for (int k = 0; k < SR_NQ; k++) {
        dx[SR_X_phi + k] = x[SR_X_phi_dot + k];
        dx[SR_X_phi_dot + k] = v_dot[CENTRE + k];
    }
    dx[SR_X_X] = v[0];
    dx[SR_X_Y] = v[1];
    dx[SR_X_Z] = v[2];
    dx[SR_X_Y_dot] = v_dot[1];
    double a[3];
    for (int i = 0; i < 3; i++) {
        a[i] = b[i];
        for (int j = 0; j < NV; j++) a[i] += J[i * NV + j] * v_dot[j];
    }
    dx[SR_X_slip_x] = a[0];
    dx[SR_X_slip_z] = a[2];
    if (contact->mode == SR_SLIDING) {
        /* the slip along the slide's first direction SR_STICK_LEAD from now (floor.py's indicators) */
        const double *anchor = contact->anchor;
        ev->z[1] = (s[0] + SR_STICK_LEAD * a[0]) * anchor[0] + (s[1] + SR_STICK_LEAD * a[2]) * anchor[1]
                   + SR_STICK_MARGIN;
    }
    dx[SR_X_actuator_work] = ev->rolling.T_applied[0] * x[SR_X_psi_dot] + ev->rolling.T_applied[1] * x[SR_X_beta_dot];
    /* the friction's power, exactly: energy + friction_work + impact_loss - actuator_work holds */
    dx[SR_X_friction_work] = -(ev->F[0] * s[0] + ev->F[2] * s[1]);
    for (int i = 0; i < 3; i++) ev->centre[i] = v[i];
    return all_finite(dx, SR_NX) && all_finite(ev->z, 2) ? SR_OK : SR_NONFINITE;
}

/* d dx/d(x, in) sliding or in flight. With y = v_dot the slide's accelerations solve
       M y = rhs + g N,  y_Y = 0,  g = J^T w,  w = (-mu d_x, 1, -mu d_z),
   so along each state k that enters (the angles, the rates, the slip) and each input
       M dy = drhs - dM y + N dg + g dN,  dy_Y = 0:
   one solve with M for every k and for g, then dN from the normal row. Flight is the same
   with N = 0 and no constraint. The slip's rates b + J y need rolling's second derivatives
   (sr_eq_rolling_rate_jacobian); the friction's direction d = (s + SLIP_SCALE anchor) / n
   turns with the slip as dd/ds = (I - d d^T) / n. The inputs enter through the torques alone. */
static SR_ModelStatus free_centre_jacobian(const double p[SR_P_COUNT], const double in[SR_NU],
                                           const double x[SR_NX], const SR_Contact *contact,
                                           double Jx[SR_NX * SR_NX], double *Ju, SR_FloorJacobian *fj)
{
    /* the known columns c: q, u, slip (NC), then the inputs (to NK); the right-hand sides R
       hold them with g between (G): the solver's Jacobian solves the states' and g alone, as
       wide as before the inputs joined */
    enum { NQ = SR_NQ, NC = 2 * SR_NQ + 2, NK = NC + SR_NU, G = NC, NR = NK + 1 };
    const double *q = &x[SR_X_phi], *u = &x[SR_X_phi_dot];
    const double mu = p[SR_P_mu];
    const double s[2] = {x[SR_X_slip_x], x[SR_X_slip_z]};
    const int sliding = contact->mode == SR_SLIDING;
    const int nk = Ju || fj ? NK : NC, nr = nk + 1;
    int column[NC];
    for (int k = 0; k < NQ; k++) {
        column[k] = SR_X_phi + k;
        column[NQ + k] = SR_X_phi_dot + k;
    }
    column[2 * NQ] = SR_X_slip_x;
    column[2 * NQ + 1] = SR_X_slip_z;

    FreeCentre fc;
    SR_Eval ev;
    const SR_ModelStatus st = solve_free_centre(p, in, x, contact, &fc, &ev);
    if (st != SR_OK) return st;
    const double *M = fc.M, *J = fc.J, *y = fc.v_dot, *F = fc.F, *d = fc.d;
    double dd[2][2] = {{0.0, 0.0}, {0.0, 0.0}};
    if (sliding) {
        for (int i = 0; i < 2; i++) {
            for (int l = 0; l < 2; l++) dd[i][l] = ((i == l ? 1.0 : 0.0) - d[i] * d[l]) / fc.d_norm;
        }
    }
    const double N = F[1];
    const double w[3] = {-mu * d[0], 1.0, -mu * d[1]};

    double dM[NQ * NV * NV], df_dq[NV * NQ], df_du[NV * NQ], dv[2 * 2 * NQ], dA[2 * NQ * NQ], dc[2 * 2 * NQ];
    double dT[2 * SR_NX], dTu[2 * SR_NU];
    sr_eq_free_dynamics_jacobian(p, q, u, dM, df_dq, df_du);
    sr_eq_rolling_jacobian(p, q, u, dv);
    sr_eq_rolling_rate_jacobian(p, q, u, dA, dc);
    sr_motor_torque_jacobian(p, in, x, dT, dTu);

    const int contact_row[2] = {0, 2};
    double R[NV * NR];
    memset(R, 0, sizeof(R));
    for (int j = 0; j < NV; j++) {
        for (int m = 0; m < NQ; m++) {
            double dMy = 0.0;
            for (int i = 0; i < NV; i++) dMy += dM[m * NV * NV + j * NV + i] * y[i];
            R[j * nr + m] = df_dq[j * NQ + m] - dMy;
            R[j * nr + NQ + m] = df_du[j * NQ + m];
        }
        for (int i = 0; i < 3; i++) R[j * nr + G] += J[i * NV + j] * w[i];
    }
    const int torque_row[2] = {CENTRE + SR_Q_psi, CENTRE + SR_Q_beta};
    for (int t = 0; t < 2; t++) {
        for (int c = 0; c < 2 * NQ; c++) R[torque_row[t] * nr + c] += dT[t * SR_NX + column[c]];
        for (int k = 0; k < nk - NC; k++) R[torque_row[t] * nr + G + 1 + k] += dTu[t * SR_NU + k];
    }
    if (sliding) {
        /* N dg: the columns of J turn with q (dJ[i][CENTRE + k] / dq_m = -dA_{r k m}, r the
           rolling row of contact row i), and w with the slip */
        for (int r = 0; r < 2; r++) {
            const double wr = w[contact_row[r]];
            for (int k = 0; k < NQ; k++) {
                for (int m = 0; m < NQ; m++) R[(CENTRE + k) * nr + m] -= N * wr * dA[r * NQ * NQ + k * NQ + m];
            }
        }
        for (int l = 0; l < 2; l++) {
            const double dw[3] = {-mu * dd[0][l], 0.0, -mu * dd[1][l]};
            for (int j = 0; j < NV; j++) {
                double dg = 0.0;
                for (int i = 0; i < 3; i++) dg += J[i * NV + j] * dw[i];
                R[j * nr + 2 * NQ + l] += N * dg;
            }
        }
    }
    if (sr_spd_solve_many(NV, M, R, nr) != 0) return SR_SINGULAR;
    double dN[NK];
    for (int c = 0; c < nk; c++) {
        const int rc = c < NC ? c : c + 1;
        dN[c] = 0.0;
        if (sliding) {
            dN[c] = -R[1 * nr + rc] / R[1 * nr + G];
            for (int j = 0; j < NV; j++) R[j * nr + rc] += R[j * nr + G] * dN[c];
            R[1 * nr + rc] = 0.0;   /* as y_Y = 0 exactly */
        }
    }

    memset(Jx, 0, SR_NX * SR_NX * sizeof(double));
    if (Ju) memset(Ju, 0, SR_NX * SR_NU * sizeof(double));
    if (fj) memset(fj, 0, sizeof(*fj));
    for (int k = 0; k < NQ; k++) Jx[(SR_X_phi + k) * SR_NX + SR_X_phi_dot + k] = 1.0;
    Jx[SR_X_Y * SR_NX + SR_X_Y_dot] = 1.0;
    Jx[SR_X_X * SR_NX + SR_X_slip_x] = 1.0;
    Jx[SR_X_Z * SR_NX + SR_X_slip_z] = 1.0;
    const int centre_row[2] = {SR_X_X, SR_X_Z}, slip_row[2] = {SR_X_slip_x, SR_X_slip_z};
    for (int r = 0; r < 2; r++) {
        for (int c = 0; c < 2 * NQ; c++) Jx[centre_row[r] * SR_NX + column[c]] = dv[r * 2 * NQ + c];
    }
    for (int c = 0; c < nk; c++) {
        /* column c of d dx: a state's in Jx, an input's in Ju; the same of F and z in fj */
        const int state = c < NC, rc = state ? c : c + 1;
        double *out = state ? &Jx[column[c]] : (Ju ? &Ju[c - NC] : NULL);
        const int stride = state ? SR_NX : SR_NU;
        double *dF = fj ? (state ? &fj->dF[column[c]] : &fj->dFu[c - NC]) : NULL;
        double *dz = fj ? (state ? &fj->dz[column[c]] : &fj->dzu[c - NC]) : NULL;
        double da[2];
        /* the slip's rate a_i = b_i + J_i y, b_i = -c_r(q, u) */
        for (int r = 0; r < 2; r++) {
            const int i = contact_row[r];
            da[r] = 0.0;
            for (int j = 0; j < NV; j++) da[r] += J[i * NV + j] * R[j * nr + rc];
            if (c < 2 * NQ) da[r] -= dc[r * 2 * NQ + c];
            if (c < NQ) {
                for (int k = 0; k < NQ; k++) da[r] -= dA[r * NQ * NQ + k * NQ + c] * y[CENTRE + k];
            }
        }
        /* F = N w: w turns with the slip */
        double dw[3] = {0.0, 0.0, 0.0};
        if (c >= 2 * NQ && c < NC) {
            dw[0] = -mu * dd[0][c - 2 * NQ];
            dw[2] = -mu * dd[1][c - 2 * NQ];
        }
        /* the friction's power -(F_x s_x + F_z s_z) */
        double dP = 0.0;
        for (int r = 0; r < 2; r++) {
            const int i = contact_row[r];
            dP -= (dN[c] * w[i] + N * dw[i]) * s[r];
        }
        if (c >= 2 * NQ && c < NC) dP -= F[contact_row[c - 2 * NQ]];
        if (out) {
            for (int k = 0; k < NQ; k++) out[(SR_X_phi_dot + k) * stride] = R[(CENTRE + k) * nr + rc];
            out[SR_X_Y_dot * stride] = R[1 * nr + rc];
            for (int r = 0; r < 2; r++) out[slip_row[r] * stride] = da[r];
            out[SR_X_friction_work * stride] = dP;
        }
        if (fj && sliding) {
            for (int i = 0; i < 3; i++) dF[i * stride] = dN[c] * w[i] + N * dw[i];
            /* event_contact is N; event_slip the slip along the anchor SR_STICK_LEAD from now */
            dz[0] = dN[c];
            dz[stride] = contact->anchor[0] * ((c == 2 * NQ ? 1.0 : 0.0) + SR_STICK_LEAD * da[0])
                         + contact->anchor[1] * ((c == 2 * NQ + 1 ? 1.0 : 0.0) + SR_STICK_LEAD * da[1]);
        }
    }
    if (fj) {
        memcpy(fj->F, F, sizeof(fj->F));
        if (!sliding) fj->dz[0 * SR_NX + SR_X_Y] = 1.0;    /* flight's touchdown: Y - R_s */
    }
    /* the actuator's power T_s psi_dot + T_p beta_dot */
    for (int k = 0; k < SR_NX; k++) {
        Jx[SR_X_actuator_work * SR_NX + k] = dT[k] * x[SR_X_psi_dot] + dT[SR_NX + k] * x[SR_X_beta_dot];
    }
    Jx[SR_X_actuator_work * SR_NX + SR_X_psi_dot] += ev.T_applied[0];
    Jx[SR_X_actuator_work * SR_NX + SR_X_beta_dot] += ev.T_applied[1];
    if (Ju) {
        for (int k = 0; k < SR_NU; k++) {
            Ju[SR_X_actuator_work * SR_NU + k] = dTu[k] * x[SR_X_psi_dot] + dTu[SR_NU + k] * x[SR_X_beta_dot];
        }
    }
    if (Ju && !all_finite(Ju, SR_NX * SR_NU)) return SR_NONFINITE;
    return all_finite(Jx, SR_NX * SR_NX) ? SR_OK : SR_NONFINITE;
}

/* Rolling: sr_jacobian's rows of the rolling states, the centre's slip and Y_dot, and the
   friction's power -(F_x s_x + F_z s_z) with rolling's force F = G u_dot + h. */
static SR_ModelStatus rolling_jacobian(const double p[SR_P_COUNT], const double in[SR_NU],
                                       const double x[SR_NX], double J[SR_NX * SR_NX], double *Ju,
                                       SR_FloorJacobian *fj)
{
    double ju[SR_NX * SR_NU], dx[SR_NX];
    SR_FloorJacobian local;
    if (!Ju) Ju = ju;
    if (!fj) fj = &local;
    SR_Eval ev;
    SR_ModelStatus st = sr_jacobian(p, in, x, J, Ju);
    if (st == SR_OK) st = sr_derivatives(p, in, x, dx, &ev);
    if (st != SR_OK) return st;
    J[SR_X_X * SR_NX + SR_X_slip_x] = 1.0;
    J[SR_X_Z * SR_NX + SR_X_slip_z] = 1.0;
    J[SR_X_Y * SR_NX + SR_X_Y_dot] = 1.0;
    memset(fj, 0, sizeof(*fj));
    double *F = fj->F, *dF = fj->dF, *dFu = fj->dFu;
    sr_contact_force_jacobian(p, x, ev.u_dot, J, Ju, F, dF, dFu);
    const double s[2] = {x[SR_X_slip_x], x[SR_X_slip_z]};
    for (int k = 0; k < SR_NX; k++) J[SR_X_friction_work * SR_NX + k] = -(dF[k] * s[0] + dF[2 * SR_NX + k] * s[1]);
    J[SR_X_friction_work * SR_NX + SR_X_slip_x] -= F[0];
    J[SR_X_friction_work * SR_NX + SR_X_slip_z] -= F[2];
    for (int k = 0; k < SR_NU; k++) Ju[SR_X_friction_work * SR_NU + k] = -(dFu[k] * s[0] + dFu[2 * SR_NU + k] * s[1]);
    /* event_contact N, event_slip mu N - |F_t| */
    const double mu = p[SR_P_mu], tangential = hypot(F[0], F[2]);
    for (int k = 0; k < SR_NX + SR_NU; k++) {
        const int state = k < SR_NX;
        const int c = state ? k : k - SR_NX, n = state ? SR_NX : SR_NU;
        const double *d = state ? dF : dFu;
        double *dz = state ? fj->dz : fj->dzu;
        dz[c] = d[n + c];
        dz[n + c] = mu * d[n + c] - (tangential > 0.0 ? (F[0] * d[c] + F[2] * d[2 * n + c]) / tangential : 0.0);
    }
    return all_finite(J, SR_NX * SR_NX) && all_finite(Ju, SR_NX * SR_NU) ? SR_OK : SR_NONFINITE;
}

SR_ModelStatus sr_floor_jacobian(const double p[SR_P_COUNT], const double in[SR_NU],
                                 const double x[SR_NX], const SR_Contact *contact,
                                 double J[SR_NX * SR_NX], double *Ju, SR_FloorJacobian *fj)
{
    if (contact->mode == SR_ROLLING) return rolling_jacobian(p, in, x, J, Ju, fj);
    return free_centre_jacobian(p, in, x, contact, J, Ju, fj);
}

void sr_floor_energy_gradient(const double p[SR_P_COUNT], const double x[SR_NX], double dE[SR_NX])
{
    enum { NQ = SR_NQ };
    const double *q = &x[SR_X_phi], *u = &x[SR_X_phi_dot];
    double M[NV * NV], v[NV], Mv[NV], dM[NQ * NV * NV], df_dq[NV * NQ], df_du[NV * NQ];
    double dv[2 * 2 * NQ], dV[NQ];
    free_momentum(p, x, M, v, Mv);
    sr_eq_free_dynamics_jacobian(p, q, u, dM, df_dq, df_du);
    sr_eq_rolling_jacobian(p, q, u, dv);
    sr_eq_potential_gradient(p, q, u, dV);
    memset(dE, 0, SR_NX * sizeof(double));
    /* K = v^T M v / 2 with v = (rolling's velocity + slip, Y_dot, u) */
    for (int m = 0; m < NQ; m++) {
        double vdMv = 0.0;
        for (int i = 0; i < NV; i++) {
            for (int j = 0; j < NV; j++) vdMv += v[i] * dM[m * NV * NV + i * NV + j] * v[j];
        }
        dE[SR_X_phi + m] = 0.5 * vdMv + Mv[0] * dv[m] + Mv[2] * dv[2 * NQ + m] + dV[m];
        dE[SR_X_phi_dot + m] = Mv[CENTRE + m] + Mv[0] * dv[NQ + m] + Mv[2] * dv[2 * NQ + NQ + m];
    }
    dE[SR_X_slip_x] = Mv[0];
    dE[SR_X_Y_dot] = Mv[1];
    dE[SR_X_slip_z] = Mv[2];
    dE[SR_X_Y] = weight_of(p);
}

double sr_floor_energy(const double p[SR_P_COUNT], const double x[SR_NX])
{
    /* on the floor without slip the free-centre energy is the rolling model's (and its
       evaluation a fraction of M_c's) */
    if (x[SR_X_Y] == p[SR_P_R_s] && x[SR_X_Y_dot] == 0.0 && x[SR_X_slip_x] == 0.0 && x[SR_X_slip_z] == 0.0) {
        return sr_energy(p, x);
    }
    double M[NV * NV], v[NV], Mv[NV], E[2];
    free_momentum(p, x, M, v, Mv);
    double K = 0.0;
    for (int i = 0; i < NV; i++) K += 0.5 * v[i] * Mv[i];
    sr_eq_energy(p, &x[SR_X_phi], &x[SR_X_phi_dot], E);
    return K + E[1] + weight_of(p) * (x[SR_X_Y] - p[SR_P_R_s]);
}

/* ------------------------------------------------------------ the switches --- */

static SR_ModelStatus evaluate(const double p[SR_P_COUNT], const double in[SR_NU], const double x[SR_NX],
                               int mode, const double anchor[2], SR_FloorEval *ev)
{
    SR_Contact c = {(double)mode, {anchor ? anchor[0] : 0.0, anchor ? anchor[1] : 0.0}};
    double dx[SR_NX];
    return sr_floor_derivatives(p, in, x, &c, dx, ev);
}

/* sliding along d from x, or flight where sliding's normal force is not positive */
static SR_ModelStatus slide(const double p[SR_P_COUNT], const double in[SR_NU], const double x[SR_NX],
                            const double d[2], SR_Contact *contact)
{
    SR_FloorEval ev;
    const SR_ModelStatus st = evaluate(p, in, x, SR_SLIDING, d, &ev);
    if (st != SR_OK) return st;
    contact->mode = ev.F[1] <= 0.0 ? SR_FLIGHT : SR_SLIDING;
    contact->anchor[0] = contact->mode == SR_SLIDING ? d[0] : 0.0;
    contact->anchor[1] = contact->mode == SR_SLIDING ? d[1] : 0.0;
    return SR_OK;
}

/* (a_s x d, a_s . d) with a_s the slip's acceleration sliding against d = (cos, sin)(angle)
   from zero slip */
static SR_ModelStatus turn(const double p[SR_P_COUNT], const double in[SR_NU], const double x[SR_NX],
                           double angle, double out[2])
{
    const double d[2] = {cos(angle), sin(angle)};
    SR_Contact c = {SR_SLIDING, {d[0], d[1]}};
    double dx[SR_NX];
    SR_FloorEval ev;
    const SR_ModelStatus st = sr_floor_derivatives(p, in, x, &c, dx, &ev);
    if (st != SR_OK) return st;
    const double a[2] = {dx[SR_X_slip_x], dx[SR_X_slip_z]};
    out[0] = d[0] * a[1] - d[1] * a[0];
    out[1] = a[0] * d[0] + a[1] * d[1];
    return SR_OK;
}

/* The direction a slide starts in from zero slip (floor.py's slide_direction): one whose
   friction makes the slip grow along it, where the slip's direction is stable; of those the
   nearest to guess (the direction rolling's friction pulls against at the cone's edge). The
   candidates are the sign changes of a_s(d) x d over 72 angles, each refined by bisection. */
#define SR_SLIDE_ANGLES 72
static SR_ModelStatus slide_direction(const double p[SR_P_COUNT], const double in[SR_NU], const double x[SR_NX],
                                      const double guess[2], double d[2])
{
    const double two_pi = 6.283185307179586;
    double values[SR_SLIDE_ANGLES + 1][2];
    for (int i = 0; i <= SR_SLIDE_ANGLES; i++) {
        const SR_ModelStatus st = turn(p, in, x, two_pi * i / SR_SLIDE_ANGLES, values[i]);
        if (st != SR_OK) return st;
    }
    double best = -HUGE_VAL;
    d[0] = guess[0];
    d[1] = guess[1];
    for (int i = 0; i < SR_SLIDE_ANGLES; i++) {
        const double v0 = values[i][0], v1 = values[i + 1][0];
        if (!((v0 > 0.0 && v1 <= 0.0) || (v0 == 0.0 && v1 < 0.0))) continue;
        double lo = two_pi * i / SR_SLIDE_ANGLES, hi = two_pi * (i + 1) / SR_SLIDE_ANGLES, root = lo;
        double at[2] = {values[i][0], values[i][1]};
        if (v0 != 0.0) {
            if (v1 == 0.0) {
                root = hi;
            } else {
                /* a_s x d falls through zero in (lo, hi) */
                for (int it = 0; it < 60 && hi - lo > 1e-14; it++) {
                    const double mid = 0.5 * (lo + hi);
                    const SR_ModelStatus st = turn(p, in, x, mid, at);
                    if (st != SR_OK) return st;
                    if (at[0] > 0.0) lo = mid; else hi = mid;
                }
                root = 0.5 * (lo + hi);
            }
            const SR_ModelStatus st = turn(p, in, x, root, at);
            if (st != SR_OK) return st;
        }
        if (!(at[1] > 0.0)) continue;
        const double c[2] = {cos(root), sin(root)};
        const double along = c[0] * guess[0] + c[1] * guess[1];
        if (along > best) {
            best = along;
            d[0] = c[0];
            d[1] = c[1];
        }
    }
    return SR_OK;
}

/* Rolling's friction has left the cone at x (zero slip): sliding, or flight. */
static SR_ModelStatus start_slide(const double p[SR_P_COUNT], const double in[SR_NU], const double x[SR_NX],
                                  SR_Contact *contact)
{
    SR_FloorEval ev;
    SR_ModelStatus st = evaluate(p, in, x, SR_ROLLING, NULL, &ev);
    if (st != SR_OK) return st;
    const double t = hypot(ev.F[0], ev.F[2]);
    const double guess[2] = {t > 0.0 ? -ev.F[0] / t : 1.0, t > 0.0 ? -ev.F[2] / t : 0.0};
    double d[2];
    st = slide_direction(p, in, x, guess, d);
    if (st != SR_OK) return st;
    return slide(p, in, x, d, contact);
}

/* On the floor (Y = R_s, Y_dot = 0): sliding where the contact point slides faster than
   stick_speed; else, its slip gone (what that takes of the energy in *loss), rolling where
   rolling's friction lies in the cone, else sliding where it then pulls; flight where the
   floor would have to pull. */
static SR_ModelStatus settle(const double p[SR_P_COUNT], const double in[SR_NU], double x[SR_NX],
                             double stick_speed, SR_Contact *contact, double *loss, int *values_changed)
{
    const double speed = hypot(x[SR_X_slip_x], x[SR_X_slip_z]);
    if (speed > stick_speed) {
        const double d[2] = {x[SR_X_slip_x] / speed, x[SR_X_slip_z] / speed};
        return slide(p, in, x, d, contact);
    }
    if (speed > 0.0) {
        const double before = sr_floor_energy(p, x);
        x[SR_X_slip_x] = x[SR_X_slip_z] = 0.0;
        *loss += before - sr_floor_energy(p, x);
        *values_changed = 1;
    }
    SR_FloorEval ev;
    const SR_ModelStatus st = evaluate(p, in, x, SR_ROLLING, NULL, &ev);
    if (st != SR_OK) return st;
    contact->anchor[0] = contact->anchor[1] = 0.0;
    if (ev.F[1] <= 0.0) {
        contact->mode = SR_FLIGHT;
        return SR_OK;
    }
    if (hypot(ev.F[0], ev.F[2]) <= p[SR_P_mu] * ev.F[1]) {
        contact->mode = SR_ROLLING;
        return SR_OK;
    }
    return start_slide(p, in, x, contact);
}

/* Darboux-Keller: d(w)/dP_n = W (-mu d_x, 1, -mu d_z), d the slip's direction, from w0 until the
   normal velocity w[1] reaches zero; where the slip stops on the way and the cone holds it, the
   rest of the compression sticks (floor.py's _sliding_impulse). */
static SR_ModelStatus sliding_impulse(const double W[9], const double w0[3], double mu, double P[3])
{
    double w[3] = {w0[0], w0[1], w0[2]};
    P[0] = P[1] = P[2] = 0.0;
    const double scale = 1.0 + fabs(w0[1]);
    for (long it = 0; it < 100000; it++) {
        const double s[2] = {w[0], w[2]};
        const double speed = hypot(s[0], s[1]);
        double d[2];
        if (speed <= 1e-9 * scale) {
            /* the slip stopped: stick for the rest where the cone holds */
            double A[9], rest[3] = {0.0, -w[1], 0.0};
            int pivot[3];
            memcpy(A, W, sizeof(A));
            if (sr_lu_factor(A, 3, pivot) != 0) return SR_IMPACT;
            sr_lu_solve(A, 3, pivot, rest);
            if (rest[1] >= 0.0 && hypot(rest[0], rest[2]) <= mu * rest[1]) {
                for (int i = 0; i < 3; i++) P[i] += rest[i];
                return SR_OK;
            }
            /* else the slip restarts the way the contact pulls it */
            const double n = fmax(hypot(W[0 * 3 + 1], W[2 * 3 + 1]), 1e-300);
            d[0] = W[0 * 3 + 1] / n;
            d[1] = W[2 * 3 + 1] / n;
        } else {
            d[0] = s[0] / speed;
            d[1] = s[1] / speed;
        }
        const double e[3] = {-mu * d[0], 1.0, -mu * d[1]};
        double dw[3];
        for (int i = 0; i < 3; i++) dw[i] = W[i * 3 + 0] * e[0] + W[i * 3 + 1] * e[1] + W[i * 3 + 2] * e[2];
        if (!(dw[1] > 0.0)) return SR_IMPACT;
        /* a step that ends the compression, or stops the slip, or turns its direction by at
           most 1e-3 rad */
        double h = -w[1] / dw[1];
        const double ds[2] = {dw[0], dw[2]};
        const double rate = hypot(ds[0], ds[1]);
        if (speed > 0.0 && rate > 0.0) {
            const double along = -(s[0] * ds[0] + s[1] * ds[1]) / (rate * rate);
            if (along > 0.0 && along < h) h = along;
            const double turning = fabs(s[0] * ds[1] - s[1] * ds[0]) / speed;
            if (turning > 0.0) h = fmin(h, 1e-3 * speed / turning);
        }
        for (int i = 0; i < 3; i++) {
            P[i] += h * e[i];
            w[i] += h * dw[i];
        }
        if (w[1] >= -1e-15 * scale) return SR_OK;
    }
    return SR_IMPACT;
}

/* The floor's impulse at x (Y = R_s) that stops the contact point: the plastic landing where
   `landing` (its normal velocity and, where the cone holds it, its slip; else it slides through
   the impulse), or the end of a slide (the slip that its friction would take within
   SR_STICK_TIME: that friction's impulse, so that the angular momentum about the contact point
   is the slide's to the end). */
static SR_ModelStatus contact_impulse(const double p[SR_P_COUNT], double x[SR_NX], int landing)
{
    double M[NV * NV], f[NV], J[3 * NV], b[3], v[NV], B[NV * 3], W[9], LU[9], w0[3], P[3];
    int pivot[3];
    sr_eq_free_dynamics(p, &x[SR_X_phi], &x[SR_X_phi_dot], M, f);
    contact_jacobian(p, &x[SR_X_phi], &x[SR_X_phi_dot], J, b);
    velocities(p, x, v);
    for (int j = 0; j < NV; j++) {
        for (int i = 0; i < 3; i++) B[j * 3 + i] = J[i * NV + j];
    }
    if (sr_spd_solve_many(NV, M, B, 3) != 0) return SR_SINGULAR;     /* B = M^-1 J^T */
    for (int i = 0; i < 3; i++) {
        w0[i] = 0.0;
        for (int j = 0; j < NV; j++) w0[i] += J[i * NV + j] * v[j];
        for (int k = 0; k < 3; k++) {
            double s = 0.0;
            for (int j = 0; j < NV; j++) s += J[i * NV + j] * B[j * 3 + k];
            W[i * 3 + k] = s;   /* the contact's inverse inertia (Delassus) */
        }
    }
    memcpy(LU, W, sizeof(LU));
    if (sr_lu_factor(LU, 3, pivot) != 0) return SR_SINGULAR;
    for (int i = 0; i < 3; i++) P[i] = -w0[i];
    sr_lu_solve(LU, 3, pivot, P);
    const double mu = p[SR_P_mu];
    if (landing && !(P[1] >= 0.0 && hypot(P[0], P[2]) <= mu * P[1])) {
        const SR_ModelStatus st = sliding_impulse(W, w0, mu, P);
        if (st != SR_OK) return st;
    }
    for (int j = 0; j < NV; j++) v[j] += B[j * 3 + 0] * P[0] + B[j * 3 + 1] * P[1] + B[j * 3 + 2] * P[2];
    for (int k = 0; k < SR_NQ; k++) x[SR_X_phi_dot + k] = v[CENTRE + k];
    double rolling[2];
    sr_eq_rolling(p, &x[SR_X_phi], &x[SR_X_phi_dot], rolling);
    x[SR_X_slip_x] = v[0] - rolling[0];
    x[SR_X_slip_z] = v[2] - rolling[1];
    x[SR_X_Y_dot] = 0.0;
    return all_finite(x, SR_NX) ? SR_OK : SR_NONFINITE;
}

/* Touchdown at x: on the floor, the landing's impulse, then the mode it lands in. */
static SR_ModelStatus touchdown(const double p[SR_P_COUNT], const double in[SR_NU], double x[SR_NX],
                                SR_Contact *contact, double *impact_loss)
{
    const double before = sr_floor_energy(p, x);
    x[SR_X_Y] = p[SR_P_R_s];
    const SR_ModelStatus st = contact_impulse(p, x, 1);
    if (st != SR_OK) return st;
    double loss = 0.0;
    int changed = 0;
    const SR_ModelStatus settled = settle(p, in, x, SR_STICK_SPEED, contact, &loss, &changed);
    if (settled != SR_OK) return settled;
    *impact_loss += before - sr_floor_energy(p, x);
    return SR_OK;
}

/* Where a slide's slip has stopped along the slide's direction (its indicator's zero): the slip
   is gone (*stopped) where it is below SR_STICK_SPEED, or where the friction sliding along what is
   left of it, d, would stop it within SR_STICK_TIME (floor.py's slip_stopped). What is left is
   then the solver's error, not a slip that has turned: following it would chatter from one
   tolerance-sized slide to the next. */
static SR_ModelStatus slip_stopped(const double p[SR_P_COUNT], const double in[SR_NU], const double x[SR_NX],
                                   const SR_Contact *contact, double d[2], int *stopped)
{
    const double s[2] = {x[SR_X_slip_x], x[SR_X_slip_z]};
    const double speed = hypot(s[0], s[1]);
    friction_direction(s, contact->anchor, d);
    *stopped = !(speed > SR_STICK_SPEED);
    if (*stopped) return SR_OK;
    const SR_Contact along = {SR_SLIDING, {d[0], d[1]}};
    double dx[SR_NX];
    SR_FloorEval ev;
    const SR_ModelStatus st = sr_floor_derivatives(p, in, x, &along, dx, &ev);
    if (st != SR_OK) return st;
    const double deceleration = -(dx[SR_X_slip_x] * d[0] + dx[SR_X_slip_z] * d[1]);
    *stopped = deceleration * SR_STICK_TIME >= speed;
    return SR_OK;
}

SR_ModelStatus sr_floor_switch(const double p[SR_P_COUNT], const double in[SR_NU],
                               double x[SR_NX], SR_Contact *contact, double *impact_loss,
                               int *values_changed)
{
    double dx[SR_NX];
    SR_FloorEval ev;
    SR_ModelStatus st = sr_floor_derivatives(p, in, x, contact, dx, &ev);
    if (st != SR_OK) return st;
    if (ev.z[0] > 0.0 && ev.z[1] > 0.0) return SR_OK;
    const int mode = (int)contact->mode;
    if (mode == SR_FLIGHT) {
        *values_changed = 1;
        return touchdown(p, in, x, contact, impact_loss);
    }
    if (ev.z[0] <= 0.0) {       /* the floor would have to pull: lift-off */
        contact->mode = SR_FLIGHT;
        contact->anchor[0] = contact->anchor[1] = 0.0;
        return SR_OK;
    }
    if (mode == SR_ROLLING) return start_slide(p, in, x, contact);
    /* sliding, and the slip has stopped along the slide's direction */
    double d[2];
    int stopped = 0;
    st = slip_stopped(p, in, x, contact, d, &stopped);
    if (st != SR_OK) return st;
    if (!stopped) {
        /* the slip has turned: slide on along it */
        contact->anchor[0] = d[0];
        contact->anchor[1] = d[1];
        return SR_OK;
    }
    /* the last of the slip goes at once, by its friction's impulse; what that takes of the
       energy is the friction's */
    const double before = sr_floor_energy(p, x);
    st = contact_impulse(p, x, 0);
    if (st != SR_OK) return st;
    x[SR_X_friction_work] += before - sr_floor_energy(p, x);
    *values_changed = 1;
    return settle(p, in, x, HUGE_VAL, contact, &x[SR_X_friction_work], values_changed);
}

SR_ModelStatus sr_floor_start(const double p[SR_P_COUNT], const double in[SR_NU],
                              double x[SR_NX], SR_Contact *contact, double *impact_loss)
{
    const double Y = x[SR_X_Y], R_s = p[SR_P_R_s];
    contact->mode = SR_FLIGHT;
    contact->anchor[0] = contact->anchor[1] = 0.0;
    if (!(Y >= R_s)) return isfinite(Y) ? SR_BELOW_FLOOR : SR_NONFINITE;
    if (Y > R_s || x[SR_X_Y_dot] > 0.0) return SR_OK;
    if (x[SR_X_Y_dot] < 0.0) return touchdown(p, in, x, contact, impact_loss);
    double loss = 0.0;
    int changed = 0;
    return settle(p, in, x, 0.0, contact, &loss, &changed);
}
