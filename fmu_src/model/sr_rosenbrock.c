#include <math.h>
#include <string.h>
#include "sr_rosenbrock.h"
#include "sr_linalg.h"

/* RODASP coefficients (Steinebach 1995; method 3 of Hairer's rodas.f): the
   RODAS scheme with extra order conditions for the Prothero-Robinson model,
   i.e. for stiff components that follow slow ones, as beta_dot and psi_dot
   do under the servo loops. Measured on the turning manoeuvre (rtol 1e-6,
   10 ms communication steps): as many steps as the original RODAS
   coefficients and half the heading error. Converted from the
   (alpha, gamma) form to the formulation
   W k_i = f(x + sum a_ij k_j) + sum c_ij k_j / h, W = I/(gamma h) - J.
   The last two stages are stiffly accurate: x_new = x + a5.k + k5 + k6,
   error = k6. */
static const double GAMMA = 0.25;
static const double A[5][4] = {
    {0, 0, 0, 0},
    {3.0, 0, 0, 0},
    {1.831036793486783, 0.4955183967433912, 0, 0},
    {2.304376582692643, -0.05249275245744431, -1.176798761832767, 0},
    {-7.170454962423422, -4.741636671481977, -16.31002631330972, -1.062004044111399},
};
static const double C[6][5] = {
    {0, 0, 0, 0, 0},
    {-12.0, 0, 0, 0, 0},
    {-8.791795173947133, -2.207865586973566, 0, 0, 0},
    {10.81793056857202, 6.780270611428506, 19.53485944642405, 0, 0},
    {34.19095006749804, 15.49671153726025, 54.74760875964147, 14.16005392148532, 0},
    {34.62605830930668, 15.30084976114537, 56.99955578662687, 18.40807009793091, -5.714285714285711},
};

typedef struct {
    double J[SR_NX * SR_NX];
    double W[SR_NX * SR_NX];
    int pivot[SR_NX];
    double k[6][SR_NX];
    double xs[SR_NX];
    double fs[SR_NX];
    double x_new[SR_NX];
} Work;

/* One RODAS step of size h from x. Returns the scaled error norm (> 1:
   reject), or a negative value when the model failed at a stage. */
static double rodas_step(SR_RhsFn rhs, void *ctx, const double x[SR_NX], const double f0[SR_NX],
                         double h, const SR_SolverSettings *s, Work *w, SR_SolverMemory *mem,
                         SR_ModelStatus *model_status)
{
    const int n = s->n;
    const double inv_gh = 1.0 / (GAMMA * h);
    for (int i = 0; i < n * n; i++) w->W[i] = -w->J[i];
    for (int i = 0; i < n; i++) w->W[i * n + i] += inv_gh;
    if (sr_lu_factor(w->W, n, w->pivot) != 0) { *model_status = SR_SINGULAR; return -1.0; }
    /* the states past n stay as they are at every stage */
    memcpy(w->xs, x, sizeof(w->xs));

    for (int stage = 0; stage < 6; stage++) {
        const double *fx;
        if (stage == 0) {
            fx = f0;
        } else {
            /* stage point: x + sum a_ij k_j; stage 6 adds k5 on top of stage 5's */
            if (stage < 5) {
                for (int i = 0; i < n; i++) {
                    double v = x[i];
                    for (int j = 0; j < stage; j++) v += A[stage][j] * w->k[j][i];
                    w->xs[i] = v;
                }
            } else {
                for (int i = 0; i < n; i++) w->xs[i] += w->k[4][i];
            }
            const SR_ModelStatus st = rhs(ctx, w->xs, w->fs);
            mem->n_rhs += 1;
            if (st != SR_OK) { *model_status = st; return -1.0; }
            fx = w->fs;
        }
        double *kk = w->k[stage];
        for (int i = 0; i < n; i++) {
            double v = 0.0;
            for (int j = 0; j < stage; j++) v += C[stage][j] * w->k[j][i];
            kk[i] = fx[i] + v / h;
        }
        sr_lu_solve(w->W, n, w->pivot, kk);
    }
    double err = 0.0;
    memcpy(w->x_new, x, sizeof(w->x_new));
    for (int i = 0; i < n; i++) {
        w->x_new[i] = w->xs[i] + w->k[5][i];
        const double scale = s->atol[i] + s->rtol * fmax(fabs(x[i]), fabs(w->x_new[i]));
        const double e = w->k[5][i] / scale;
        err += e * e;
    }
    err = sqrt(err / n);
    if (!isfinite(err)) { *model_status = SR_NONFINITE; return -1.0; }
    return err;
}

SR_SolverStatus sr_rosenbrock_integrate(SR_RhsFn rhs, SR_JacFn jac, SR_ObserveFn observe, void *ctx,
                                        double x_io[SR_NX], double span,
                                        const SR_SolverSettings *s,
                                        SR_SolverMemory *mem,
                                        SR_ModelStatus *model_status, double *t_reached)
{
    Work w;
    double x[SR_NX], f0[SR_NX];
    memcpy(x, x_io, sizeof(x));
    *model_status = SR_OK;
    double t = 0.0;
    /* a restart (first call, or after an input jump) probes with a small step */
    double h = mem->h > 0.0 ? mem->h : fmin(span, 1e-4);
    long steps = 0;
    int have_f0 = 0, have_jac = 0, last_rejected = 0;
    /* ends within round-off of span count as reaching it */
    const double t_eps = 64.0 * 2.220446049250313e-16 * fmax(span, 1.0);

    while (span - t > t_eps) {
        if (steps++ >= s->max_steps) return SR_SOLVER_MAX_STEPS;
        if (!have_f0) {
            SR_ModelStatus st = rhs(ctx, x, f0);
            mem->n_rhs += 1;
            if (st != SR_OK) { *model_status = st; return SR_SOLVER_MODEL_FAILURE; }
            have_f0 = 1;
            if (observe && observe(ctx, t, x, f0) != 0) {
                mem->h = h;
                memcpy(x_io, x, sizeof(x));
                if (t_reached) *t_reached = t;
                return SR_SOLVER_STOPPED;
            }
        }
        if (!have_jac) {
            SR_ModelStatus st = jac(ctx, x, w.J);
            mem->n_jac += 1;
            if (st != SR_OK) { *model_status = st; return SR_SOLVER_MODEL_FAILURE; }
            have_jac = 1;
        }
        const double remaining = span - t;
        const int last = h >= remaining;
        const double h_used = last ? remaining : h;
        const double err = rodas_step(rhs, ctx, x, f0, h_used, s, &w, mem, model_status);
        if (err >= 0.0 && err <= 1.0) {
            memcpy(x, w.x_new, sizeof(x));
            t = last ? span : t + h_used;
            mem->n_steps += 1;
            have_f0 = have_jac = 0;
            double fac = 0.9 * pow(fmax(err, 1e-10), -0.25);
            fac = fmin(fmax(fac, 0.2), last_rejected ? 1.0 : 6.0);
            /* a step clipped to reach span says nothing about the natural size */
            if (!last || h_used >= h) h = h_used * fac;
            last_rejected = 0;
        } else {
            mem->n_rejected += 1;
            const double fac = err < 0.0 ? 0.25 : fmax(0.2, 0.9 * pow(err, -0.25));
            h = h_used * fac;
            last_rejected = 1;
            if (h < s->h_min) {
                return err < 0.0 ? SR_SOLVER_MODEL_FAILURE : SR_SOLVER_STEP_TOO_SMALL;
            }
        }
    }
    mem->h = h;
    *model_status = SR_OK;
    memcpy(x_io, x, sizeof(x));
    if (t_reached) *t_reached = span;
    return SR_SOLVER_OK;
}

SR_SolverStatus sr_rosenbrock_step(SR_RhsFn rhs, SR_JacFn jac, void *ctx, const double x[SR_NX], double h,
                                   double x_out[SR_NX], const SR_SolverSettings *s,
                                   SR_SolverMemory *mem, SR_ModelStatus *model_status)
{
    Work w;
    double f0[SR_NX];
    *model_status = rhs(ctx, x, f0);
    mem->n_rhs += 1;
    if (*model_status != SR_OK) return SR_SOLVER_MODEL_FAILURE;
    *model_status = jac(ctx, x, w.J);
    mem->n_jac += 1;
    if (*model_status != SR_OK) return SR_SOLVER_MODEL_FAILURE;
    if (rodas_step(rhs, ctx, x, f0, h, s, &w, mem, model_status) < 0.0) return SR_SOLVER_MODEL_FAILURE;
    *model_status = SR_OK;
    memcpy(x_out, w.x_new, sizeof(w.x_new));
    return SR_SOLVER_OK;
}

void sr_solver_settings(double importer_tolerance, int rtol_given, double rtol, double start_time,
                        long max_steps, SR_SolverSettings *s)
{
    s->n = SR_NX;
    s->rtol = importer_tolerance > 0.0 && !rtol_given ? importer_tolerance : rtol;
    for (int i = 0; i < SR_NX; i++) s->atol[i] = s->rtol;
    s->max_steps = max_steps;
    s->h_min = 1e-14 * fmax(1.0, fabs(start_time));
}
