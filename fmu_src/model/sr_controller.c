/* The heading controller behind the core: the law (a pure function) and
   sr_hooks.h's hooks, which sample it.

   beta_ref = clip(h + k_theta theta + k_theta_dot theta_dot, beta_min, beta_max)
   h = clip(k_phi s e, beta_min, beta_max), e = phi_ref - phi wrapped to [-pi, pi],
   s = clip(psi_dot / speed, 0, 1), psi_dot_ref = speed.
   The heading term saturates on its own first: a large heading error then still leaves the
   tilt and wobble terms room, instead of a turn at the limit that nothing damps.

   Sampling: the law is due at the sample instants start + k sample_step. While
   due, the outputs follow the inputs (an update after every Set), so that a
   master that sets the inputs at a communication point and then gets the
   outputs applies the law at that point without delay; DoStep takes the
   sample (the outputs then hold) and moves the clock to the first instant
   after the communication point. Between instants the outputs hold. */
/* MinGW: its own C99 printf family (%zu, %g as glibc prints them), not msvcrt's; the
   define must precede the first standard header. */
#if defined(__MINGW32__) && !defined(__USE_MINGW_ANSI_STDIO)
#define __USE_MINGW_ANSI_STDIO 1
#endif
#include <math.h>
#include <stdio.h>
#include "sr_hooks.h"

#define SR_TWO_PI 6.283185307179586476925286766559

/* An instant within this fraction of a sample step counts as reached: the
   communication points a master computes as k h carry rounding errors. */
#define SR_SAMPLE_TOLERANCE 1e-9

static double clip(double value, double low, double high)
{
    return value < low ? low : value > high ? high : value;
}

SR_ModelStatus sr_controller_law(const double p[SR_P_COUNT], const double in[SR_NU], double y[SR_NY])
{
    /* remainder: the nearest multiple of 2 pi taken off, |e| <= pi */
    const double e = remainder(in[SR_IN_phi_ref] - in[SR_IN_phi], SR_TWO_PI);
    const double s = clip(in[SR_IN_psi_dot] / p[SR_P_speed], 0.0, 1.0);
    const double heading = p[SR_P_k_phi] * s * e;
    /* an overflow to +-inf saturates like any large command; 0 inf or inf - inf is none */
    if (isnan(heading)) return SR_NONFINITE;
    const double raw = clip(heading, p[SR_P_beta_min], p[SR_P_beta_max]) +
                       p[SR_P_k_theta] * in[SR_IN_theta] + p[SR_P_k_theta_dot] * in[SR_IN_theta_dot];
    if (isnan(raw)) return SR_NONFINITE;
    y[SR_Y_beta_ref] = clip(raw, p[SR_P_beta_min], p[SR_P_beta_max]);
    y[SR_Y_psi_dot_ref] = p[SR_P_speed];
    return SR_OK;
}

/* Whether the sample instant the clock waits for has come at d->time. */
static int sample_due(const SR_Data *d)
{
    const SR_ModelMemory *m = &d->memory;
    return (d->time - m->start) / d->parameter[SR_P_sample_step] >= m->next - SR_SAMPLE_TOLERANCE;
}

SR_ModelStatus sr_model_update(SR_Data *d)
{
    if (!sample_due(d)) return SR_OK;     /* the outputs hold */
    return sr_controller_law(d->parameter, d->input, d->y);
}

SR_ModelStatus sr_model_start(SR_Data *d)
{
    d->memory.start = d->time;
    d->memory.next = 0.0;
    d->memory.n_samples = 0.0;
    d->memory.warned_off_grid = 0.0;
    return SR_OK;
}

int sr_model_step(SR_Data *next, double h, SR_StepReport *report)
{
    /* next is up to date (SR_MODEL_UPDATE_BEFORE_STEP): y holds the law at the
       inputs set at this communication point where a sample is due */
    SR_ModelMemory *m = &next->memory;
    if (sample_due(next)) {
        const double T = next->parameter[SR_P_sample_step];
        m->next = floor((next->time - m->start) / T + SR_SAMPLE_TOLERANCE) + 1.0;
        m->n_samples += 1.0;
        if (report->note_wanted) {
            report->category = SR_LOG_logEvents;
            snprintf(report->text, sizeof(report->text), "sampled at t = %.17g s: beta_ref = %g rad; next sample "
                     "at %.17g s", next->time, next->y[SR_Y_beta_ref], m->start + m->next * T);
        }
    }
    /* a sample instant strictly inside the step is taken late, at the step's end, or skipped
       where the step spans more than one: the master's step is not on the sample grid */
    const double T = next->parameter[SR_P_sample_step];
    const double due = m->start + m->next * T;
    if (m->warned_off_grid == 0.0 && due < next->time + h - SR_SAMPLE_TOLERANCE * T) {
        m->warned_off_grid = 1.0;
        SR_Warnings *w = &report->warnings;
        if (w->count < SR_MAX_WARNINGS) {
            const double inside = floor((next->time + h - due) / T - SR_SAMPLE_TOLERANCE) + 1.0;
            snprintf(w->text[w->count++], sizeof(w->text[0]), "the communication step [%.9g, %.9g] s holds "
                     "%.0f sample instant%s of sample_step = %g s inside it (the first at %.9g s): the controller "
                     "samples at communication points only, so it samples late%s; a master step that is a "
                     "multiple of %g s and lands on its instants keeps the sampling (warned once)",
                     next->time, next->time + h, inside, inside > 1.0 ? "s" : "", T, due,
                     inside > 1.0 ? " and skips samples" : "", T);
        } else {
            w->dropped++;
        }
    }
    next->time += h;
    return 0;
}

void sr_model_accepted(SR_Data *d, SR_Warnings *warnings)
{
    (void)d; (void)warnings;    /* nothing to watch: the law holds everywhere */
}

int sr_model_check(const double p[SR_P_COUNT], char *why, size_t size)
{
    (void)p; (void)why; (void)size;     /* beta_min <= 0 <= beta_max: the table's ranges */
    return 0;
}

void sr_model_explain(SR_ModelStatus st, const double p[SR_P_COUNT], const double *x, char *text, size_t size)
{
    (void)x;
    if (st == SR_NONFINITE) {
        snprintf(text, size, "the law is not a number: its terms k_phi s e, k_theta theta and k_theta_dot "
                 "theta_dot overflow (k_phi = %g, k_theta = %g, k_theta_dot = %g s)",
                 p[SR_P_k_phi], p[SR_P_k_theta], p[SR_P_k_theta_dot]);
    } else {
        snprintf(text, size, "no error");
    }
}

void sr_model_summary(const SR_Data *d, char *text, size_t size)
{
    snprintf(text, size, "psi_dot_ref = %g rad/s, beta_ref = %g rad", d->y[SR_Y_psi_dot_ref], d->y[SR_Y_beta_ref]);
}

void sr_model_statistics(const SR_Data *d, char *text, size_t size)
{
    snprintf(text, size, "%.0f samples", d->memory.n_samples);
}
