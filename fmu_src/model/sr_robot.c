/* A robot behind the core: sr_hooks.h's hooks over the continuous dynamics
   (sr_model.c) and the embedded RODASP (sr_rosenbrock.c). */
/* MinGW: its own C99 printf family (%zu, %g as glibc prints them), not msvcrt's; the
   define must precede the first standard header. */
#if defined(__MINGW32__) && !defined(__USE_MINGW_ANSI_STDIO)
#define __USE_MINGW_ANSI_STDIO 1
#endif
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "sr_hooks.h"

/* Work bound of one DoStep: a call that needs more steps than this is
   reported as not meeting rtol instead of hanging the master. */
#define SR_MAX_SOLVER_STEPS 200000L

SR_ModelStatus sr_model_update(SR_Data *d)
{
    double dx[SR_NX];
    SR_Eval ev;
    const SR_ModelStatus st = sr_derivatives(d->parameter, d->input, d->x, dx, &ev);
    if (st != SR_OK) return st;
    double y[SR_NY];
    sr_outputs(d->parameter, d->input, d->x, &ev, y);
    sr_flag_outputs(&d->memory.flags, ev.saturated, y);
    /* finite states can still overflow the energy (psi_dot = 1e300) */
    for (int i = 0; i < SR_NY; i++) {
        if (!isfinite(y[i])) return SR_NONFINITE;
    }
    memcpy(d->dx, dx, sizeof(dx));
    memcpy(d->y, y, sizeof(y));
    return SR_OK;
}

SR_ModelStatus sr_model_start(SR_Data *d)
{
    sr_hold_flags(d->parameter, d->input, d->x, &d->memory.flags);
    memset(&d->memory.solver, 0, sizeof(d->memory.solver));
    d->memory.lifting_off = 0.0;
    d->memory.slipping = 0.0;
    d->memory.lift_off_start = d->memory.lift_off_min = d->memory.lift_off_impulse = 0.0;
    d->memory.watched = d->memory.watched_time = d->memory.watched_normal_force = 0.0;
    return SR_OK;
}

/* The next free text of w, or NULL where it is full (the warning then counted as dropped). */
static char *next_warning(SR_Warnings *w)
{
    if (w->count >= SR_MAX_WARNINGS) {
        w->dropped += 1;
        return NULL;
    }
    return w->text[w->count++];
}

/* The integral of max(-N, 0) over [t0, t1] with N linear between the two points: the
   floor's pull between two points watched, a triangle where N changes sign. */
static double pull_between(double t0, double n0, double t1, double n1)
{
    const double dt = t1 - t0;
    if (!(dt > 0.0) || (n0 >= 0.0 && n1 >= 0.0)) return 0.0;
    if (n0 < 0.0 && n1 < 0.0) return -0.5 * (n0 + n1) * dt;
    const double pull = n0 < 0.0 ? -n0 : -n1, push = n0 < 0.0 ? n1 : n0;
    return 0.5 * pull * dt * pull / (pull + push);
}

/* Where the model holds: it keeps the hull on the floor and rolling without slip whatever
   force that takes. At each point watched (sr_model_accepted's, and in a Co-Simulation step
   each point the embedded solver accepts) a warning when the normal force the rolling needs
   turns negative (the floor would have to pull: the real robot lifts off) and, with mu > 0
   and the hull pressed on the floor, when the friction ratio turns above mu (the real
   robot slips). Once per excursion: at its first point, with the time and the value; and
   at a lift-off's end (the first point that pushes again) one more, with how long, how
   deep and how hard the floor pulled at the points watched (a master's communication
   points miss a pull of a millisecond), handed back for the core to log (sr_hooks.h: the
   call's status stays OK, the values are the model's, valid as such). */
static void watch_contact(SR_Warnings *w, SR_ModelMemory *m, const double p[SR_P_COUNT], double t,
                          double normal_force, double friction_ratio)
{
    const int lifting_off = normal_force < 0.0;
    char *text;
    if (m->watched != 0.0 && t >= m->watched_time) {
        m->lift_off_impulse += pull_between(m->watched_time, m->watched_normal_force, t, normal_force);
    }
    m->watched = 1.0;
    m->watched_time = t;
    m->watched_normal_force = normal_force;
    if (lifting_off && m->lifting_off == 0.0) {
        /* the pull since the last point that pushed belongs to this lift-off */
        m->lift_off_start = t;
        m->lift_off_min = normal_force;
        if ((text = next_warning(w)) != NULL) {
            snprintf(text, sizeof(w->text[0]), "at t = %.9g s normal_force = %.6g N < 0: rolling on the floor "
                     "needs the floor to pull the hull down; the real robot would lift off here (the model "
                     "keeps it on the floor)", t, normal_force);
        }
    } else if (lifting_off) {
        m->lift_off_min = fmin(m->lift_off_min, normal_force);
    } else if (m->lifting_off != 0.0) {
        if ((text = next_warning(w)) != NULL) {
            snprintf(text, sizeof(w->text[0]), "at t = %.9g s normal_force = %.6g N >= 0 again: the floor pulled "
                     "the hull from t = %.9g s for %.6g s, down to %.6g N, pull impulse %.6g N.s (at the "
                     "points the FMU watched)", t, normal_force, m->lift_off_start, t - m->lift_off_start,
                     m->lift_off_min, m->lift_off_impulse);
        }
    }
    if (!lifting_off) m->lift_off_impulse = 0.0;
    const double mu = p[SR_P_mu];
    const int slipping = mu > 0.0 && !lifting_off && friction_ratio > mu;
    if (slipping && m->slipping == 0.0 && (text = next_warning(w)) != NULL) {
        snprintf(text, sizeof(w->text[0]), "at t = %.9g s friction_ratio = %.6g > mu = %g: rolling "
                 "without slip needs more friction than the floor's; the real robot would slip here "
                 "(the model keeps it rolling)", t, friction_ratio, mu);
    }
    m->lifting_off = lifting_off ? 1.0 : 0.0;
    m->slipping = slipping ? 1.0 : 0.0;
}

void sr_model_accepted(SR_Data *d, SR_Warnings *warnings)
{
    watch_contact(warnings, &d->memory, d->parameter, d->time, d->y[SR_Y_normal_force],
                  d->y[SR_Y_friction_ratio]);
}

/* What the solver's callbacks see of a Co-Simulation step. */
typedef struct {
    SR_Data *d;             /* at the step's start time, the inputs held */
    SR_Warnings *warnings;  /* the step report's */
} StepContext;

static SR_ModelStatus rhs_cb(void *ctx, const double x[SR_NX], double dx[SR_NX])
{
    const SR_Data *d = ((const StepContext *)ctx)->d;
    SR_Eval ev;
    return sr_derivatives(d->parameter, d->input, x, dx, &ev);
}

static SR_ModelStatus jac_cb(void *ctx, const double x[SR_NX], double J[SR_NX * SR_NX])
{
    const SR_Data *d = ((const StepContext *)ctx)->d;
    return sr_jacobian(d->parameter, d->input, x, J, NULL);
}

/* Each point the solver passes through and has evaluated (the span's start, with the step's
   inputs, and the end of each accepted step but the last, which the core shows
   sr_model_accepted once it is up to date). */
static int observe_cb(void *ctx, double t, const double x[SR_NX], const double dx[SR_NX])
{
    const StepContext *c = ctx;
    double F[3];
    sr_contact_force(c->d->parameter, x, &dx[SR_X_phi_dot], F);
    watch_contact(c->warnings, &c->d->memory, c->d->parameter, c->d->time + t, F[1], sr_friction_ratio(F));
    return 0;
}

int sr_model_step(SR_Data *next, double h, SR_StepReport *report)
{
    const double current_time = next->time;
    SR_SolverSettings settings;
    sr_solver_settings(next->tolerance, next->parameter_given[SR_P_rtol] != 0.0, next->parameter[SR_P_rtol],
                       current_time, SR_MAX_SOLVER_STEPS, &settings);
    /* inputs jump between communication points: the solver restarts there
       with a small step rather than one sized for the smooth part before */
    SR_ModelMemory *m = &next->memory;
    if (memcmp(m->step_input, next->input, sizeof(next->input)) != 0) {
        m->solver.h = 0.0;
        memcpy(m->step_input, next->input, sizeof(next->input));
    }
    SR_ModelStatus mst;
    const double steps_before = m->solver.n_steps;
    StepContext ctx = {next, &report->warnings};
    const SR_SolverStatus st = sr_rosenbrock_integrate(rhs_cb, jac_cb, observe_cb, &ctx, next->x, h,
                                                       &settings, &m->solver, &mst, NULL);
    if (st != SR_SOLVER_OK) {
        const char *why =
            st == SR_SOLVER_MAX_STEPS ? "the embedded solver exceeded its work limit" :
            st == SR_SOLVER_STEP_TOO_SMALL ? "the embedded solver could not meet rtol" :
            "the model could not be evaluated";
        char model[512] = "";
        /* the solver does not say at which stage state it failed */
        if (mst != SR_OK) sr_explain_failure(mst, next->parameter, NULL, model, sizeof(model));
        snprintf(report->text, sizeof(report->text), "%s%s%s (rtol = %g)", why, mst != SR_OK ? ": " : "",
                 model, settings.rtol);
        return -1;
    }
    /* dx and y at the end state are the core's to evaluate (SR_MODEL_UPDATE_AFTER_STEP) */
    next->time = current_time + h;
    sr_hold_flags(next->parameter, next->input, next->x, &next->memory.flags);
    if (report->note_wanted) {
        report->category = SR_LOG_logSolver;
        snprintf(report->text, sizeof(report->text), "reached t = %.17g s in %.0f steps (%.0f rejected in total)",
                 next->time, m->solver.n_steps - steps_before, m->solver.n_rejected);
    }
    return 0;
}

/* A motor's indicator has crossed 0: its flag switches. Nothing else jumps (the torques are
   the continuous clamp; the indicators mark its kinks for the importer's integrator). */
SR_ModelStatus sr_model_event_update(SR_Data *d, int *values_changed)
{
    *values_changed = 0;
    sr_hold_flags(d->parameter, d->input, d->x, &d->memory.flags);
    return SR_OK;
}

int sr_model_check(const double p[SR_P_COUNT], char *why, size_t size)
{
    return sr_check_physical(p, why, size);
}

void sr_model_explain(SR_ModelStatus st, const double p[SR_P_COUNT], const double *x, char *text, size_t size)
{
    sr_explain_failure(st, p, x, text, size);
}

void sr_model_summary(const SR_Data *d, char *text, size_t size)
{
    snprintf(text, size, "energy %.9g J", d->y[SR_Y_energy]);
}

void sr_model_statistics(const SR_Data *d, char *text, size_t size)
{
    const SR_SolverMemory *m = &d->memory.solver;
    snprintf(text, size, "solver statistics: %.0f steps, %.0f rejected, %.0f rhs evaluations, %.0f Jacobians",
             m->n_steps, m->n_rejected, m->n_rhs, m->n_jac);
}

SR_ModelStatus sr_model_jacobians(const SR_Data *d, double J[SR_NX * SR_NX], double Ju[SR_NX * SR_NU],
                                  double Yx[SR_NY * SR_NX], double Yu[SR_NY * SR_NU])
{
    const SR_ModelStatus st = sr_jacobian(d->parameter, d->input, d->x, J, Ju);
    if (st != SR_OK) return st;
    double dx[SR_NX];
    SR_Eval ev;
    const SR_ModelStatus evaluated = sr_derivatives(d->parameter, d->input, d->x, dx, &ev);
    if (evaluated != SR_OK) return evaluated;
    sr_output_jacobian(d->parameter, d->input, d->x, ev.u_dot, J, Ju, Yx, Yu);
    return SR_OK;
}
