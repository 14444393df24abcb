/* A robot on the Coulomb floor behind the core: sr_hooks.h's hooks over the floor's law
   (sr_floor.c) and the embedded RODASP (sr_rosenbrock.c), with the floor's switches as events:
   Model Exchange hands the importer the indicators and switches in the event update,
   Co-Simulation finds each switch inside DoStep and restarts the solver there. */
/* MinGW: its own C99 printf family (%zu, %g as glibc prints them), not msvcrt's; the
   define must precede the first standard header. */
#if defined(__MINGW32__) && !defined(__USE_MINGW_ANSI_STDIO)
#define __USE_MINGW_ANSI_STDIO 1
#endif
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "sr_hooks.h"

/* Work bounds of one DoStep: solver steps per segment between events, events per DoStep and
   events in a row without time passing (more is a contact that chatters: a Zeno switching
   the floor's law cannot resolve), switches at one instant, the iterations locating one
   event (each halves its bracket at least every other one). */
#define SR_MAX_SOLVER_STEPS 50000L      /* over the whole DoStep: a sliding step costs eight rolling ones */
#define SR_MAX_EVENTS_PER_STEP 1000L
#define SR_MAX_EVENTS_AT_ONE_TIME 20L
#define SR_MAX_SWITCHES_AT_ONCE 8
#define SR_MAX_LOCATE_ITERATIONS 200

static const char *const MODE_NAMES[3] = {"rolling", "sliding", "flight"};

static const char *mode_name(double mode)
{
    const int m = (int)mode;
    return m >= 0 && m < 3 ? MODE_NAMES[m] : "unknown";
}

/* The contact d is evaluated in: its mode once the run has started; before (Initialization
   Mode) the mode its start values start in (sr_floor_start on a copy: a landing's impulse at
   the start is ExitInitializationMode's), so that the outputs an importer reads there are that
   mode's, a dropped robot's in flight; rolling where the start cannot start, as
   ExitInitializationMode then says. */
static SR_Contact contact_of(const SR_Data *d)
{
    if (d->memory.flags.held != 0.0) return d->memory.contact;
    double x[SR_NX], loss = 0.0;
    memcpy(x, d->x, sizeof(x));
    SR_Contact c;
    if (sr_floor_start(d->parameter, d->input, x, &c, &loss) != SR_OK) {
        c.mode = SR_ROLLING;
        c.anchor[0] = c.anchor[1] = 0.0;
    }
    return c;
}

static void outputs(const SR_Data *d, const SR_Contact *contact, const SR_FloorEval *ev, double y[SR_NY])
{
    const double *p = d->parameter, *x = d->x;
    const double N = ev->F[1];
    y[SR_Y_X_dot] = ev->centre[0];
    y[SR_Y_Z_dot] = ev->centre[2];
    y[SR_Y_energy] = sr_floor_energy(p, x);
    y[SR_Y_T_s_applied] = ev->rolling.T_applied[0];
    y[SR_Y_T_p_applied] = ev->rolling.T_applied[1];
    y[SR_Y_normal_force] = N;
    /* capped at SR_FRICTION_RATIO_MAX as the rolling FMUs' ratio is; 0 where the floor does not
       push (flight), where their cap stands for a contact that would have to pull */
    const double tangential = hypot(ev->F[0], ev->F[2]);
    y[SR_Y_friction_ratio] = !(N > 0.0) ? 0.0
                             : tangential < SR_FRICTION_RATIO_MAX * N ? tangential / N : SR_FRICTION_RATIO_MAX;
    sr_flag_outputs(&d->memory.flags, ev->rolling.saturated, y);
    y[SR_Y_slip_speed] = hypot(x[SR_X_slip_x], x[SR_X_slip_z]);
    y[SR_Y_contact_mode] = contact->mode;
    y[SR_Y_impact_loss] = d->memory.impact_loss;
    /* the floor's indicators, then the motors' (one run, sr_model.h) */
    y[SR_Y_event_contact] = ev->z[0];
    y[SR_Y_event_slip] = ev->z[1];
    sr_motor_indicators(p, d->input, x, &y[SR_Y_event_T_s_upper]);
}

typedef char indicators_are_the_floors_then_the_motors[(SR_Y_INDICATORS == SR_Y_event_contact &&
    SR_Y_event_slip == SR_Y_event_contact + 1 && SR_Y_event_T_s_upper == SR_Y_event_contact + 2 &&
    SR_NZ == 2 + SR_MOTOR_INDICATORS) ? 1 : -1];

typedef char torques_are_a_run[SR_Y_T_p_applied == SR_Y_T_s_applied + 1 ? 1 : -1];

/* outputs()'s rows differentiated; the discrete outputs' rows are 0 (they change at events) */
SR_ModelStatus sr_model_jacobians(const SR_Data *d, double J[SR_NX * SR_NX], double Ju[SR_NX * SR_NU],
                                  double Yx[SR_NY * SR_NX], double Yu[SR_NY * SR_NU])
{
    const double *p = d->parameter, *in = d->input, *x = d->x;
    const SR_Contact contact = contact_of(d);
    SR_FloorJacobian fj;
    const SR_ModelStatus st = sr_floor_jacobian(p, in, x, &contact, J, Ju, &fj);
    if (st != SR_OK) return st;
    memset(Yx, 0, SR_NY * SR_NX * sizeof(double));
    memset(Yu, 0, SR_NY * SR_NU * sizeof(double));
    /* the centre's velocity, rolling's plus the slip in every mode, is der(X), der(Z) */
    memcpy(&Yx[SR_Y_X_dot * SR_NX], &J[SR_X_X * SR_NX], SR_NX * sizeof(double));
    memcpy(&Yx[SR_Y_Z_dot * SR_NX], &J[SR_X_Z * SR_NX], SR_NX * sizeof(double));
    sr_floor_energy_gradient(p, x, &Yx[SR_Y_energy * SR_NX]);
    double dT[2 * SR_NX], dTu[2 * SR_NU];
    sr_motor_torque_jacobian(p, in, x, dT, dTu);
    memcpy(&Yx[SR_Y_T_s_applied * SR_NX], dT, sizeof(dT));
    memcpy(&Yu[SR_Y_T_s_applied * SR_NU], dTu, sizeof(dTu));
    memcpy(&Yx[SR_Y_normal_force * SR_NX], &fj.dF[SR_NX], SR_NX * sizeof(double));
    memcpy(&Yu[SR_Y_normal_force * SR_NU], &fj.dFu[SR_NU], SR_NU * sizeof(double));
    /* 0 in flight (F = 0) and where capped, as the ratio's own rule says */
    sr_friction_ratio_derivative(fj.F, fj.dF, SR_NX, &Yx[SR_Y_friction_ratio * SR_NX]);
    sr_friction_ratio_derivative(fj.F, fj.dFu, SR_NU, &Yu[SR_Y_friction_ratio * SR_NU]);
    /* |s|: its kink at s = 0 taken as 0, as friction_ratio's */
    const double s = hypot(x[SR_X_slip_x], x[SR_X_slip_z]);
    if (s > 0.0) {
        Yx[SR_Y_slip_speed * SR_NX + SR_X_slip_x] = x[SR_X_slip_x] / s;
        Yx[SR_Y_slip_speed * SR_NX + SR_X_slip_z] = x[SR_X_slip_z] / s;
    }
    for (int i = 0; i < 2; i++) {
        memcpy(&Yx[(SR_Y_event_contact + i) * SR_NX], &fj.dz[i * SR_NX], SR_NX * sizeof(double));
        memcpy(&Yu[(SR_Y_event_contact + i) * SR_NU], &fj.dzu[i * SR_NU], SR_NU * sizeof(double));
    }
    sr_motor_indicator_jacobian(p, in, x, &Yx[SR_Y_event_T_s_upper * SR_NX], &Yu[SR_Y_event_T_s_upper * SR_NU]);
    for (int i = 0; i < SR_NY * SR_NX; i++) if (!isfinite(Yx[i])) return SR_NONFINITE;
    for (int i = 0; i < SR_NY * SR_NU; i++) if (!isfinite(Yu[i])) return SR_NONFINITE;
    return SR_OK;
}

SR_ModelStatus sr_model_update(SR_Data *d)
{
    double dx[SR_NX], y[SR_NY];
    SR_FloorEval ev;
    const SR_Contact contact = contact_of(d);
    const SR_ModelStatus st = sr_floor_derivatives(d->parameter, d->input, d->x, &contact, dx, &ev);
    if (st != SR_OK) return st;
    outputs(d, &contact, &ev, y);
    for (int i = 0; i < SR_NY; i++) {
        if (!isfinite(y[i])) return SR_NONFINITE;
    }
    memcpy(d->dx, dx, sizeof(dx));
    memcpy(d->y, y, sizeof(y));
    return SR_OK;
}

SR_ModelStatus sr_model_start(SR_Data *d)
{
    memset(&d->memory, 0, sizeof(d->memory));
    const SR_ModelStatus st = sr_floor_start(d->parameter, d->input, d->x, &d->memory.contact,
                                             &d->memory.impact_loss);
    sr_hold_flags(d->parameter, d->input, d->x, &d->memory.flags);
    return st;
}

void sr_model_accepted(SR_Data *d, SR_Warnings *warnings)
{
    (void)d;    /* the floor's law covers what the rolling robots warn of */
    (void)warnings;
}

/* Switch where an indicator is 0 or below at d (the event's state), until every one is
   positive: a switch can land in a mode that ends at once (a landing at the cone's edge). */
static SR_ModelStatus switch_modes(SR_Data *d, int *values_changed, int *switched)
{
    SR_ModelMemory *m = &d->memory;
    for (int i = 0; i < SR_MAX_SWITCHES_AT_ONCE; i++) {
        const SR_Contact before = m->contact;
        int changed = 0;
        const SR_ModelStatus st = sr_floor_switch(d->parameter, d->input, d->x, &m->contact,
                                                  &m->impact_loss, &changed);
        if (st != SR_OK) return st;
        if (!changed && memcmp(&before, &m->contact, sizeof(before)) == 0) return SR_OK;
        *values_changed |= changed;
        *switched = 1;
        m->n_events += 1.0;
    }
    return SR_OK;
}

SR_ModelStatus sr_model_event_update(SR_Data *d, int *values_changed)
{
    int switched = 0;
    *values_changed = 0;
    const SR_ModelStatus st = switch_modes(d, values_changed, &switched);
    if (st == SR_OK) sr_hold_flags(d->parameter, d->input, d->x, &d->memory.flags);
    return st;
}

/* What the solver's callbacks see of a Co-Simulation step: the data at the step's start
   (inputs held, the contact of the segment under way), and the last point the solver
   passed through, where an event's bracket begins. */
typedef struct {
    const SR_Data *d;
    int at_start;           /* observe stopped the solver where it started: a switch is due */
    double t_last;
    double x_last[SR_NX];
} StepContext;

static SR_ModelStatus rhs_cb(void *ctx, const double x[SR_NX], double dx[SR_NX])
{
    const SR_Data *d = ((const StepContext *)ctx)->d;
    return sr_floor_rates(d->parameter, d->input, x, &d->memory.contact, dx);
}

/* The states that move while the hull rolls: the rolling model's, which come first (the floor's
   stay at Y = R_s, no vertical speed, no slip, its friction doing no work). The solver then
   works on the rolling model's size: a rolling step costs what the rolling FMU's does. */
enum { N_ROLLING = SR_X_Y };
typedef char floor_states_come_last[(SR_X_Y == SR_NX - 5 && SR_X_Y_dot > SR_X_Y && SR_X_slip_x > SR_X_Y &&
                                      SR_X_slip_z > SR_X_Y && SR_X_friction_work > SR_X_Y) ? 1 : -1];

static int moving_states(const SR_Contact *contact)
{
    return contact->mode == SR_ROLLING ? N_ROLLING : SR_NX;
}

/* rolling: the block of the rolling states, which is rolling's sr_jacobian's (the floor's rows
   need the contact force's derivatives, which the solver does not) */
static SR_ModelStatus jac_cb(void *ctx, const double x[SR_NX], double J[SR_NX * SR_NX])
{
    const SR_Data *d = ((const StepContext *)ctx)->d;
    const int n = moving_states(&d->memory.contact);
    const SR_ModelStatus st = n == SR_NX ? sr_floor_jacobian(d->parameter, d->input, x, &d->memory.contact, J, NULL, NULL)
                                         : sr_jacobian(d->parameter, d->input, x, J, NULL);
    if (st != SR_OK || n == SR_NX) return st;
    /* the first n rows and columns, at stride n (in place: row i moves to an earlier place) */
    for (int i = 0; i < n; i++) {
        for (int k = 0; k < n; k++) J[i * n + k] = J[i * SR_NX + k];
    }
    return SR_OK;
}

/* min over the mode's indicators at x (dx there: NULL where not known): the first to fall
   through 0 ends the mode */
static SR_ModelStatus lowest_indicator_at(const SR_Data *d, const double x[SR_NX], const double *dx, double *g)
{
    double rates[SR_NX], z[2];
    if (!dx) {
        const SR_ModelStatus st = sr_floor_rates(d->parameter, d->input, x, &d->memory.contact, rates);
        if (st != SR_OK) return st;
        dx = rates;
    }
    const SR_ModelStatus st = sr_floor_indicators(d->parameter, d->input, x, &d->memory.contact, dx, z);
    *g = fmin(z[0], z[1]);
    return st;
}

static SR_ModelStatus lowest_indicator(const SR_Data *d, const double x[SR_NX], double *g)
{
    return lowest_indicator_at(d, x, NULL, g);
}

/* Stop at the first accepted point past an event, or at the segment's start where an
   indicator is not positive there (the inputs have jumped: the switch comes first). */
static int observe_cb(void *ctx, double t, const double x[SR_NX], const double dx[SR_NX])
{
    StepContext *c = ctx;
    double g;
    if (lowest_indicator_at(c->d, x, dx, &g) == SR_OK && !(g > 0.0)) {
        c->at_start = !(t > 0.0);
        return 1;
    }
    c->t_last = t;
    memcpy(c->x_last, x, sizeof(c->x_last));
    return 0;
}

/* The event between (ctx->t_last, x_last), where every indicator is positive, and span_end,
   where one is not: Illinois on the fraction theta of the step from x_last, each trial that
   step (sr_rosenbrock_step), to `resolution` seconds; the state at the bracket's far side
   (the indicator through 0) into x, the event's time from the segment's start into *t_event. */
static SR_ModelStatus locate(StepContext *c, double span_end, double resolution, const SR_SolverSettings *settings,
                             SR_SolverMemory *mem, double x[SR_NX], double *t_event)
{
    const double H = span_end - c->t_last;
    double a = 0.0, b = 1.0, fa, fb, xb[SR_NX], xt[SR_NX];
    SR_ModelStatus st = lowest_indicator(c->d, c->x_last, &fa);
    if (st != SR_OK) return st;
    if (sr_rosenbrock_step(rhs_cb, jac_cb, c, c->x_last, H, xb, settings, mem, &st) != SR_SOLVER_OK) return st;
    st = lowest_indicator(c->d, xb, &fb);
    if (st != SR_OK) return st;
    int side = 0;
    for (int it = 0; it < SR_MAX_LOCATE_ITERATIONS && (b - a) * H > resolution && fb < 0.0; it++) {
        double theta = b - fb * (b - a) / (fb - fa);
        if (!(theta > a && theta < b)) theta = 0.5 * (a + b);
        if (sr_rosenbrock_step(rhs_cb, jac_cb, c, c->x_last, theta * H, xt, settings, mem, &st) != SR_SOLVER_OK) {
            return st;
        }
        double ft;
        st = lowest_indicator(c->d, xt, &ft);
        if (st != SR_OK) return st;
        if (ft > 0.0) {
            a = theta;
            fa = ft;
            if (side == 1) fb *= 0.5;
            side = 1;
        } else {
            b = theta;
            fb = ft;
            memcpy(xb, xt, sizeof(xb));
            if (side == -1) fa *= 0.5;
            side = -1;
        }
    }
    memcpy(x, xb, sizeof(xb));
    *t_event = c->t_last + b * H;
    return SR_OK;
}

static int step_failed(SR_StepReport *report, double t, const char *what, SR_ModelStatus st, const SR_Data *d)
{
    char model[512] = "";
    if (st != SR_OK) sr_explain_failure(st, d->parameter, d->x, model, sizeof(model));
    snprintf(report->text, sizeof(report->text), "at t = %.17g s in %s: %s%s%s", t, mode_name(d->memory.contact.mode),
             what, st != SR_OK ? ": " : "", model);
    return -1;
}

int sr_model_step(SR_Data *next, double h, SR_StepReport *report)
{
    const double start_time = next->time;
    SR_SolverSettings settings;
    sr_solver_settings(next->tolerance, next->parameter_given[SR_P_rtol] != 0.0, next->parameter[SR_P_rtol],
                       start_time, SR_MAX_SOLVER_STEPS, &settings);
    const double resolution = 1e-12 * fmax(1.0, fabs(start_time + h));
    SR_ModelMemory *m = &next->memory;
    if (memcmp(m->step_input, next->input, sizeof(next->input)) != 0) {
        m->solver.h = 0.0;
        memcpy(m->step_input, next->input, sizeof(next->input));
    }
    const double steps_before = m->solver.n_steps, events_before = m->n_events;
    double t = 0.0, t_previous_event = -HUGE_VAL;
    long events_at_one_time = 0;
    int switch_due = 0;     /* an indicator is at or below 0 where the segment starts */
    for (long segment = 0;; segment++) {
        if (switch_due) {
            /* an event here, or the inputs have jumped: the switch, which leaves every indicator positive */
            int changed = 0, switched = 0;
            double g;
            SR_ModelStatus st = switch_modes(next, &changed, &switched);
            if (st != SR_OK) return step_failed(report, start_time + t, "the floor's switch failed", st, next);
            st = lowest_indicator(next, next->x, &g);
            if (st != SR_OK) return step_failed(report, start_time + t, "the model could not be evaluated", st, next);
            if (!(g > 0.0)) {
                return step_failed(report, start_time + t, "the contact chatters: its switches end where they "
                                   "begin", SR_OK, next);
            }
            m->solver.h = 0.0;    /* the right-hand side jumps here */
            switch_due = 0;
        }
        if (segment > SR_MAX_EVENTS_PER_STEP) {
            return step_failed(report, start_time + t, "the contact chatters: more events in one step than "
                               "the work limit allows", SR_OK, next);
        }
        if (!(h - t > resolution)) break;
        StepContext ctx;
        ctx.d = next;
        ctx.at_start = 0;
        ctx.t_last = 0.0;
        memcpy(ctx.x_last, next->x, sizeof(ctx.x_last));
        double x[SR_NX], reached = 0.0, span_end;
        memcpy(x, next->x, sizeof(x));
        SR_ModelStatus mst;
        settings.n = moving_states(&m->contact);
        settings.max_steps = SR_MAX_SOLVER_STEPS - (long)(m->solver.n_steps - steps_before);
        const SR_SolverStatus sst = settings.max_steps <= 0 ? SR_SOLVER_MAX_STEPS : sr_rosenbrock_integrate(rhs_cb, jac_cb, observe_cb, &ctx, x, h - t, &settings,
                                                            &m->solver, &mst, &reached);
        SR_ModelStatus st;
        double g;
        if (sst == SR_SOLVER_STOPPED && ctx.at_start) {
            switch_due = 1;
            continue;
        }
        if (sst == SR_SOLVER_OK) {
            st = lowest_indicator(next, x, &g);
            if (st != SR_OK) return step_failed(report, start_time + h, "the model could not be evaluated", st, next);
            if (g > 0.0) {
                memcpy(next->x, x, sizeof(x));
                break;
            }
            span_end = h - t;
        } else if (sst == SR_SOLVER_STOPPED) {
            span_end = reached;
        } else {
            const char *why =
                sst == SR_SOLVER_MAX_STEPS ? "the embedded solver exceeded its work limit" :
                sst == SR_SOLVER_STEP_TOO_SMALL ? "the embedded solver could not meet rtol" :
                "the model could not be evaluated";
            return step_failed(report, start_time + t, why, mst, next);
        }
        double t_event = 0.0;
        st = locate(&ctx, span_end, resolution, &settings, &m->solver, x, &t_event);
        if (st != SR_OK) return step_failed(report, start_time + t, "the event could not be located", st, next);
        memcpy(next->x, x, sizeof(x));
        t += t_event;
        events_at_one_time = t - t_previous_event <= resolution ? events_at_one_time + 1 : 0;
        t_previous_event = t;
        if (events_at_one_time > SR_MAX_EVENTS_AT_ONE_TIME) {
            return step_failed(report, start_time + t, "the contact chatters: its switches repeat without "
                               "time passing", SR_OK, next);
        }
    }
    next->time = start_time + h;
    sr_hold_flags(next->parameter, next->input, next->x, &next->memory.flags);
    if (report->note_wanted) {
        report->category = SR_LOG_logSolver;
        snprintf(report->text, sizeof(report->text), "reached t = %.17g s in %.0f steps (%.0f rejected in total), "
                 "%.0f events, now %s", next->time, m->solver.n_steps - steps_before, m->solver.n_rejected,
                 m->n_events - events_before, mode_name(m->contact.mode));
    }
    return 0;
}

int sr_model_check(const double p[SR_P_COUNT], char *why, size_t size)
{
    return sr_check_physical(p, why, size);
}

void sr_model_explain(SR_ModelStatus st, const double p[SR_P_COUNT], const double *x, char *text, size_t size)
{
    if (st == SR_BELOW_FLOOR) {
        char where[64] = "Y";
        if (x) snprintf(where, sizeof(where), "Y = %.9g m", x[SR_X_Y]);
        snprintf(text, size, "%s is below R_s = %.9g m: the hull would be inside the floor (Y = R_s is on "
                 "the floor, above it the robot drops)", where, p[SR_P_R_s]);
    } else if (st == SR_IMPACT) {
        snprintf(text, size, "the landing's impulse cannot be found with mu = %g: the contact point's fall "
                 "does not stop along the friction cone's edge", p[SR_P_mu]);
    } else {
        sr_explain_failure(st, p, x, text, size);
    }
}

void sr_model_summary(const SR_Data *d, char *text, size_t size)
{
    snprintf(text, size, "energy %.9g J, %s", d->y[SR_Y_energy], mode_name(d->memory.contact.mode));
}

void sr_model_statistics(const SR_Data *d, char *text, size_t size)
{
    const SR_SolverMemory *m = &d->memory.solver;
    snprintf(text, size, "solver statistics: %.0f steps, %.0f rejected, %.0f rhs evaluations, %.0f Jacobians, "
             "%.0f events", m->n_steps, m->n_rejected, m->n_rhs, m->n_jac, d->memory.n_events);
}
