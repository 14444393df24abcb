/* One FMU instance, independent of the FMI version and of the model behind
   it: creation, the call sequence (phases, interface types, transitions),
   time, initialization, Model Exchange, the Co-Simulation step, and what the
   FMU does not support. Values live in sr_values.c, FMU states in
   sr_state.c; what the model does, behind the hooks of sr_hooks.h. */
/* MinGW: its own C99 printf family (%zu, %g as glibc prints them), not msvcrt's; the
   define must precede the first standard header. */
#if defined(__MINGW32__) && !defined(__USE_MINGW_ANSI_STDIO)
#define __USE_MINGW_ANSI_STDIO 1
#endif
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "sr_core.h"

const char *sr_phase_name(unsigned phase)
{
    switch (phase) {
    case SR_PHASE_INSTANTIATED: return "Instantiated";
    case SR_PHASE_INITIALIZATION: return "Initialization Mode";
    case SR_PHASE_EVENT: return "Event Mode";
    case SR_PHASE_CONTINUOUS_TIME: return "Continuous-Time Mode";
    case SR_PHASE_STEP: return "Step Mode";
    case SR_PHASE_TERMINATED: return "Terminated";
    default: return "unknown";
    }
}

const char *sr_interface_name(SR_InterfaceType type)
{
    switch (type) {
    case SR_MODEL_EXCHANGE: return "Model Exchange";
    case SR_CO_SIMULATION: return "Co-Simulation";
    case SR_SCHEDULED_EXECUTION: return "Scheduled Execution";
    }
    return "unknown";
}

/* The declaration in modelDescription.xml that rules each capability out. */
static const char *unsupported_reason(SR_Unsupported what)
{
    switch (what) {
    case SR_NO_INPUT_DERIVATIVES: return "canInterpolateInputs = false: inputs are held over a step";
    case SR_NO_OUTPUT_DERIVATIVES: return "maxOutputDerivativeOrder = 0";
    case SR_NO_CONFIGURATION_MODE: return "the model has no structural parameters";
    case SR_NO_CO_SIMULATION_EVENT_MODE: return "Co-Simulation event mode (hasEventMode = false)";
    case SR_NO_INTERMEDIATE_UPDATE: return "intermediate variables (providesIntermediateUpdate = false)";
    case SR_NO_SCHEDULED_EXECUTION:
        return SR_PROVIDES_MODEL_EXCHANGE ? "the FMU provides Model Exchange and Co-Simulation only"
                                          : "the FMU provides Co-Simulation only";
    case SR_NO_MODEL_EXCHANGE: return "Model Exchange: the FMU provides Co-Simulation only (it has no continuous states)";
    case SR_NO_DIRECTIONAL_DERIVATIVES: return "partial derivatives (providesDirectionalDerivative(s) = false)";
    }
    return "unknown capability";
}

SR_Status sr_not_supported(SR_Instance *inst, SR_Unsupported what)
{
    return sr_error(&inst->log, "not supported: %s", unsupported_reason(what));
}

SR_Status sr_no_values_supported(SR_Instance *inst, SR_Unsupported what, size_t n_values)
{
    return n_values == 0 ? SR_STATUS_OK : sr_not_supported(inst, what);
}

/* ------------------------------------------------------------ life cycle --- */

static void set_defaults(SR_Data *d)
{
    memset(d, 0, sizeof(*d));
    for (size_t i = 0; i < SR_VARIABLE_COUNT; i++) {
        const SR_Variable *v = &SR_VARIABLES[i];
        switch (v->slot) {
        case SR_SLOT_PARAMETER: d->parameter[v->index] = v->start; break;
        case SR_SLOT_INPUT: d->input[v->index] = v->start; break;
        case SR_SLOT_STATE: d->x[v->index] = v->start; break;
        default: break;
        }
    }
    d->phase = SR_PHASE_INSTANTIATED;
    d->dirty = 1;
}

/* Whether rq asks for what the FMU does not provide, and for what. */
static int asks_unsupported(const SR_Instantiation *rq, SR_Unsupported *what)
{
    if (rq->interface_type == SR_SCHEDULED_EXECUTION) *what = SR_NO_SCHEDULED_EXECUTION;
    else if (rq->interface_type == SR_MODEL_EXCHANGE && !SR_PROVIDES_MODEL_EXCHANGE) *what = SR_NO_MODEL_EXCHANGE;
    else if (rq->event_mode_used) *what = SR_NO_CO_SIMULATION_EVENT_MODE;
    else if (rq->n_required_intermediate_variables > 0) *what = SR_NO_INTERMEDIATE_UPDATE;
    else return 0;
    return 1;
}

SR_Instance *sr_instantiate(const char *function, const SR_Instantiation *rq)
{
    SR_Log log;     /* until there is an instance to log through */
    sr_log_init(&log, &rq->logger, rq->instance_name, rq->logging_on);
    log.function = function;
    SR_Unsupported what;
    if (asks_unsupported(rq, &what)) {
        sr_error(&log, "not supported: %s", unsupported_reason(what));
        return NULL;
    }
    if (rq->interface_type != SR_MODEL_EXCHANGE && rq->interface_type != SR_CO_SIMULATION) {
        sr_error(&log, "the interface type asked for is neither Model Exchange nor Co-Simulation");
        return NULL;
    }
    if (!rq->instantiation_token || strcmp(rq->instantiation_token, SR_INSTANTIATION_TOKEN) != 0) {
        sr_error(&log, "instantiation token (FMI 2: GUID) %s does not match this binary's "
                 SR_INSTANTIATION_TOKEN ": the modelDescription.xml is from another build",
                 rq->instantiation_token ? rq->instantiation_token : "(null)");
        return NULL;
    }
    SR_Instance *inst = calloc(1, sizeof(SR_Instance));
    if (!inst) return NULL;
    const char *name = rq->instance_name ? rq->instance_name : "";
    inst->name = malloc(strlen(name) + 1);
    if (!inst->name) { free(inst); return NULL; }
    strcpy(inst->name, name);
    inst->interface_type = rq->interface_type;
    inst->boolean_type = rq->boolean_type;
    sr_log_init(&inst->log, &rq->logger, inst->name, rq->logging_on);
    inst->log.function = function;
    set_defaults(&inst->d);
    sr_debug(&inst->log, SR_LOG_logEvents, "instantiated a %s instance \"%s\"",
             sr_interface_name(inst->interface_type), inst->name);
    return inst;
}

void sr_free_instance(SR_Instance *inst)
{
    if (!inst) return;
    sr_free_all_fmu_states(inst);
    free(inst->name);
    free(inst);
}

int sr_begin(SR_Instance *inst, const char *function, unsigned phases, unsigned interfaces)
{
    if (!inst) return 0;
    inst->log.function = function;
    const unsigned phase = inst->d.phase;
    if (!(phase & phases)) {
        char allowed[256] = "";
        for (unsigned bit = 1; bit <= SR_PHASE_TERMINATED; bit <<= 1) {
            if (!(phases & bit)) continue;
            if (allowed[0]) strncat(allowed, ", ", sizeof(allowed) - strlen(allowed) - 1);
            strncat(allowed, sr_phase_name(bit), sizeof(allowed) - strlen(allowed) - 1);
        }
        sr_error(&inst->log, "must not be called in %s (allowed in: %s); the call was ignored",
                 sr_phase_name(phase), allowed[0] ? allowed : "no phase");
        return 0;
    }
    if (!(inst->interface_type & interfaces)) {
        sr_error(&inst->log, "a %s function, called on a %s instance in %s; the call was ignored",
                 sr_interface_name((SR_InterfaceType)interfaces), sr_interface_name(inst->interface_type),
                 sr_phase_name(phase));
        return 0;
    }
    return 1;
}

SR_Status sr_set_debug_logging(SR_Instance *inst, int on, size_t n, const char *const categories[])
{
    return sr_log_set_categories(&inst->log, on, n, categories);
}

SR_Status sr_reset(SR_Instance *inst)
{
    set_defaults(&inst->d);
    return SR_STATUS_OK;
}

/* ------------------------------------------------------------ evaluation --- */

/* Recompute dx and y of d if dirty. On failure they keep their last good
   values and d stays dirty. The core's alone: the model's hooks are handed
   d up to date where they need it (sr_hooks.h), they never ask for it. */
static SR_ModelStatus update(SR_Data *d)
{
    if (!d->dirty) return SR_OK;
    const SR_ModelStatus st = sr_model_update(d);
    if (st == SR_OK) d->dirty = 0;
    return st;
}

/* What a hook handed back to warn of (logStatusWarning, while logging is on): the call's
   status stays what it is, the values are the model's. */
static void log_warnings(const SR_Instance *inst, const SR_Warnings *w)
{
    for (int i = 0; i < w->count && i < SR_MAX_WARNINGS; i++) sr_report(&inst->log, SR_STATUS_WARNING, "%s", w->text[i]);
    if (w->dropped > 0) {
        sr_report(&inst->log, SR_STATUS_WARNING, "%d more warnings in this call were not logged (at most %d)",
                  w->dropped, SR_MAX_WARNINGS);
    }
}

static void clear_warnings(SR_Warnings *w)
{
    w->count = 0;
    w->dropped = 0;
}

/* The instance's data as a point of the trajectory the importer accepted, where it can be
   evaluated (one that cannot is reported where its values are asked for): the model's to
   watch (sr_model_accepted), what it warns of logged. */
static void watch(SR_Instance *inst)
{
    if (update(&inst->d) != SR_OK) return;
    SR_Warnings w;
    clear_warnings(&w);
    sr_model_accepted(&inst->d, &w);
    log_warnings(inst, &w);
}

SR_Status sr_evaluate(SR_Instance *inst)
{
    const SR_ModelStatus st = update(&inst->d);
    if (st == SR_OK) return SR_STATUS_OK;
    char why[512];
    sr_model_explain(st, inst->d.parameter, inst->d.x, why, sizeof(why));
    return sr_discard(&inst->log, "cannot evaluate the model: %s; returning the last good values", why);
}

/* -------------------------------------------------------- initialization --- */

static SR_Status set_up(SR_Instance *inst, const SR_Experiment *e)
{
    if (!e) return sr_error(&inst->log, "NULL experiment");
    if (!isfinite(e->start_time)) {
        return sr_error(&inst->log, "startTime = %g is invalid: expected a finite value", e->start_time);
    }
    /* the importer's tolerance is the embedded solver's where rtol is not set (sr_hooks.h,
       docs/solver.md); one outside 0 < tolerance < 1 is not a relative tolerance: ignored */
    inst->d.tolerance = 0.0;
    if (e->tolerance_defined) {
        if (isfinite(e->tolerance) && e->tolerance > 0.0 && e->tolerance < 1.0) {
            inst->d.tolerance = e->tolerance;
            sr_debug(&inst->log, SR_LOG_logEvents, "tolerance %g: the embedded solver's relative tolerance "
                     "unless the parameter rtol is set", e->tolerance);
        } else {
            sr_report(&inst->log, SR_STATUS_WARNING, "tolerance = %g ignored: expected 0 < tolerance < 1; "
                      "the embedded solver uses the parameter rtol", e->tolerance);
        }
    }
    inst->d.time = e->start_time;
    return SR_STATUS_OK;
}

SR_Status sr_setup_experiment(SR_Instance *inst, const SR_Experiment *experiment)
{
    return set_up(inst, experiment);
}

SR_Status sr_enter_initialization_mode(SR_Instance *inst, const SR_Experiment *experiment)
{
    if (experiment) {
        const SR_Status st = set_up(inst, experiment);
        if (st != SR_STATUS_OK) return st;
    }
    inst->d.phase = SR_PHASE_INITIALIZATION;
    inst->d.dirty = 1;
    sr_debug(&inst->log, SR_LOG_logEvents, "entered Initialization Mode at t = %g s", inst->d.time);
    return SR_STATUS_OK;
}

SR_Status sr_exit_initialization_mode(SR_Instance *inst)
{
    const SR_Status checked = sr_check_all_values(inst);
    if (checked != SR_STATUS_OK) return checked;
    /* on a copy, so that a start that cannot be evaluated changes nothing */
    SR_Data start;
    memcpy(&start, &inst->d, sizeof(start));
    const SR_ModelStatus started = sr_model_start(&start);
    start.dirty = 1;
    const SR_ModelStatus st = started != SR_OK ? started : update(&start);
    if (st != SR_OK) {
        char why[512];
        sr_model_explain(st, start.parameter, start.x, why, sizeof(why));
        return sr_error(&inst->log, "the start state cannot be evaluated: %s; the instance stays in "
                        "Initialization Mode", why);
    }
    start.phase = inst->interface_type == SR_CO_SIMULATION ? SR_PHASE_STEP : SR_PHASE_EVENT;
    memcpy(&inst->d, &start, sizeof(start));
    watch(inst);        /* the start state, up to date */
    char summary[256];
    sr_model_summary(&inst->d, summary, sizeof(summary));
    sr_debug(&inst->log, SR_LOG_logEvents, "initialized: %s", summary);
    return SR_STATUS_OK;
}

SR_Status sr_terminate(SR_Instance *inst)
{
    inst->d.phase = SR_PHASE_TERMINATED;
    sr_debug(&inst->log, SR_LOG_logEvents, "terminated at t = %g s", inst->d.time);
    if (inst->interface_type == SR_CO_SIMULATION) {
        char statistics[256];
        sr_model_statistics(&inst->d, statistics, sizeof(statistics));
        sr_debug(&inst->log, SR_LOG_logSolver, "%s", statistics);
    }
    return SR_STATUS_OK;
}

/* ------------------------------------------------------- model exchange --- */

SR_Status sr_enter_event_mode(SR_Instance *inst)
{
    inst->d.phase = SR_PHASE_EVENT;
    return SR_STATUS_OK;
}

SR_Status sr_enter_continuous_time_mode(SR_Instance *inst)
{
    inst->d.phase = SR_PHASE_CONTINUOUS_TIME;
    /* where the importer's integration (re)starts, after an event its inputs set: a point
       for the model to watch, as CompletedIntegratorStep's */
    watch(inst);
    return SR_STATUS_OK;
}

SR_Status sr_update_discrete_states(SR_Instance *inst, const SR_EventUpdate *out)
{
    if (!out || !out->discrete_states_need_update || !out->terminate_simulation ||
        !out->nominals_of_continuous_states_changed || !out->values_of_continuous_states_changed ||
        !out->next_event_time_defined || !out->next_event_time) {
        return sr_error(&inst->log, "NULL output argument");
    }
    int values_changed = 0;
#if SR_NZ > 0
    const SR_Status evaluated = sr_evaluate(inst);
    if (evaluated != SR_STATUS_OK) return evaluated;
    /* on a copy, so that an update that fails changes nothing */
    SR_Data next;
    memcpy(&next, &inst->d, sizeof(next));
    const SR_ModelStatus st = sr_model_event_update(&next, &values_changed);
    if (st != SR_OK) {
        char why[512];
        sr_model_explain(st, next.parameter, next.x, why, sizeof(why));
        return sr_discard(&inst->log, "the event at t = %.17g s cannot be resolved: %s", next.time, why);
    }
    next.dirty = 1;
    memcpy(&inst->d, &next, sizeof(next));
    const SR_Status updated = sr_evaluate(inst);
    if (updated != SR_STATUS_OK) return updated;
#endif
    sr_write_boolean(inst, out->discrete_states_need_update, 0, 0);
    sr_write_boolean(inst, out->terminate_simulation, 0, 0);
    sr_write_boolean(inst, out->nominals_of_continuous_states_changed, 0, 0);
    sr_write_boolean(inst, out->values_of_continuous_states_changed, 0, values_changed);
    sr_write_boolean(inst, out->next_event_time_defined, 0, 0);
    *out->next_event_time = 0.0;
    return SR_STATUS_OK;
}

SR_Status sr_evaluate_discrete_states(SR_Instance *inst)
{
    (void)inst;     /* no discrete states */
    return SR_STATUS_OK;
}

SR_Status sr_completed_integrator_step(SR_Instance *inst, void *enter_event_mode, void *terminate_simulation)
{
    if (!enter_event_mode || !terminate_simulation) return sr_error(&inst->log, "NULL output argument");
    watch(inst);        /* the point the importer's integrator accepted */
    sr_write_boolean(inst, enter_event_mode, 0, 0);
    sr_write_boolean(inst, terminate_simulation, 0, 0);
    return SR_STATUS_OK;
}

SR_Status sr_set_time(SR_Instance *inst, double time)
{
    if (!isfinite(time)) return sr_error(&inst->log, "time = %g is invalid: expected a finite value", time);
    inst->d.time = time;
    return SR_STATUS_OK;
}

/* The model's n continuous states, in a non-NULL array. */
static int state_vector_valid(SR_Instance *inst, const void *p, size_t n)
{
    if (n == SR_NX && p) return 1;
    sr_error(&inst->log, "%zu states passed%s, the model has %d", n, p ? "" : " in a NULL array", SR_NX);
    return 0;
}

SR_Status sr_set_continuous_states(SR_Instance *inst, const double x[], size_t n)
{
    if (!state_vector_valid(inst, x, n)) return SR_STATUS_ERROR;
    for (size_t i = 0; i < n; i++) {
        if (!isfinite(x[i])) {
            return sr_error(&inst->log, "state %zu = %g is invalid: expected a finite value; the "
                            "states were not changed", i, x[i]);
        }
    }
    memcpy(inst->d.x, x, SR_NX * sizeof(double));
    inst->d.dirty = 1;
    return SR_STATUS_OK;
}

SR_Status sr_get_continuous_states(SR_Instance *inst, double x[], size_t n)
{
    if (!state_vector_valid(inst, x, n)) return SR_STATUS_ERROR;
    memcpy(x, inst->d.x, SR_NX * sizeof(double));
    return SR_STATUS_OK;
}

SR_Status sr_get_derivatives(SR_Instance *inst, double dx[], size_t n)
{
    if (!state_vector_valid(inst, dx, n)) return SR_STATUS_ERROR;
    const SR_Status st = sr_evaluate(inst);
    if (st != SR_STATUS_OK) return st;
    memcpy(dx, inst->d.dx, SR_NX * sizeof(double));
    return SR_STATUS_OK;
}

SR_Status sr_get_nominals_of_continuous_states(SR_Instance *inst, double nominal[], size_t n)
{
    if (!state_vector_valid(inst, nominal, n)) return SR_STATUS_ERROR;
    for (size_t i = 0; i < n; i++) nominal[i] = SR_STATE_NOMINALS[i];
    return SR_STATUS_OK;
}

SR_Status sr_get_event_indicators(SR_Instance *inst, double indicators[], size_t n)
{
    if (n != SR_NZ) return sr_error(&inst->log, "%zu requested, the model has %d", n, SR_NZ);
#if SR_NZ > 0
    if (!indicators) return sr_error(&inst->log, "NULL output argument");
    const SR_Status st = sr_evaluate(inst);
    if (st != SR_STATUS_OK) return st;
    for (size_t i = 0; i < n; i++) indicators[i] = inst->d.y[SR_Y_INDICATORS + i];
#else
    (void)indicators;
#endif
    return SR_STATUS_OK;
}

SR_Status sr_get_number_of_continuous_states(SR_Instance *inst, size_t *n)
{
    if (!n) return sr_error(&inst->log, "NULL output argument");
    *n = SR_NX;
    return SR_STATUS_OK;
}

SR_Status sr_get_number_of_event_indicators(SR_Instance *inst, size_t *n)
{
    if (!n) return sr_error(&inst->log, "NULL output argument");
    *n = SR_NZ;
    return SR_STATUS_OK;
}

/* -------------------------------------------------------- co-simulation --- */

/* A step that the model cannot take: a Discard that names it. */
static SR_Status discard_step(SR_Instance *inst, double current_time, double h, const char *why)
{
    return sr_discard(&inst->log, "the step from t = %.17g s by %g s was discarded: %s; outputs hold the "
                      "values at t = %.17g s", current_time, h, why, current_time);
}

/* The step itself: the model works on a copy, which replaces the
   instance's data only when the whole step succeeded. The core brings the
   copy up to date around the model's step where the model asks for it
   (sr_hooks.h, sr_model_step) and logs what the step hands back. */
static SR_Status step(SR_Instance *inst, double current_time, double h)
{
    SR_Data *d = &inst->d;
    if (!isfinite(h) || !(h > 0.0)) {
        return sr_error(&inst->log, "communicationStepSize = %g is invalid: expected a finite value > 0; "
                        "the FMU state was not changed", h);
    }
    const double tol = 1e-9 * fmax(1.0, fabs(d->time));
    if (!isfinite(current_time) || fabs(current_time - d->time) > tol) {
        return sr_error(&inst->log, "currentCommunicationPoint = %.17g is invalid: expected the FMU's current "
                        "time %.17g; the FMU state was not changed", current_time, d->time);
    }
    if (!isfinite(current_time + h)) {
        /* each finite, the step's end is not: no time to report as lastSuccessfulTime */
        return sr_error(&inst->log, "communicationStepSize = %g is invalid at currentCommunicationPoint = %.17g: "
                        "expected a step whose end t + h is finite, not one that overflows; the FMU state was "
                        "not changed", h, current_time);
    }
    SR_Data next;
    memcpy(&next, d, sizeof(next));
    next.time = current_time;
    if (SR_MODEL_UPDATE_BEFORE_STEP) {
        const SR_ModelStatus st = update(&next);
        if (st != SR_OK) {
            char why[512];
            sr_model_explain(st, next.parameter, next.x, why, sizeof(why));
            return discard_step(inst, current_time, h, why);
        }
    }
    SR_StepReport report;
    /* a note only where it could be logged: sr_debug passes nothing below
       Error while debug logging is off */
    report.note_wanted = inst->log.debug_on;
    report.category = SR_LOG_logEvents;
    report.text[0] = '\0';
    clear_warnings(&report.warnings);
    if (sr_model_step(&next, h, &report) != 0) return discard_step(inst, current_time, h, report.text);
    next.dirty = 1;
    if (SR_MODEL_UPDATE_AFTER_STEP) {
        const SR_ModelStatus st = update(&next);
        if (st != SR_OK) {
            char model[512];
            sr_model_explain(st, next.parameter, next.x, model, sizeof(model));
            snprintf(report.text, sizeof(report.text), "the model could not be evaluated: %s", model);
            return discard_step(inst, current_time, h, report.text);
        }
        sr_model_accepted(&next, &report.warnings);     /* the step's end, up to date */
    }
    /* what the step warns of, once it is taken (a discarded one is dropped with its memory) */
    log_warnings(inst, &report.warnings);
    if (report.text[0]) sr_debug(&inst->log, report.category, "%s", report.text);
    memcpy(d, &next, sizeof(next));
    return SR_STATUS_OK;
}

SR_Status sr_do_step(SR_Instance *inst, double current_time, double h, const SR_StepOutcome *out)
{
    if (out && (!out->event_handling_needed || !out->terminate_simulation || !out->early_return ||
                !out->last_successful_time)) {
        return sr_error(&inst->log, "NULL output argument");
    }
    const SR_Status st = step(inst, current_time, h);
    if (out) {
        sr_write_boolean(inst, out->event_handling_needed, 0, 0);
        sr_write_boolean(inst, out->terminate_simulation, 0, 0);
        sr_write_boolean(inst, out->early_return, 0, 0);
        *out->last_successful_time = inst->d.time;
    }
    return st;
}

SR_Status sr_get_other_status(SR_Instance *inst)
{
    return sr_discard(&inst->log, "not available: no asynchronous step is pending (DoStep never returns Pending)");
}

SR_Status sr_get_real_status(SR_Instance *inst, SR_StatusKind kind, double *value)
{
    if (kind != SR_ASK_LAST_SUCCESSFUL_TIME) return sr_get_other_status(inst);
    if (!value) return sr_error(&inst->log, "NULL output argument");
    *value = inst->d.time;
    return SR_STATUS_OK;
}

SR_Status sr_get_boolean_status(SR_Instance *inst, SR_StatusKind kind, void *value)
{
    if (kind != SR_ASK_TERMINATED) return sr_get_other_status(inst);
    if (!value) return sr_error(&inst->log, "NULL output argument");
    sr_write_boolean(inst, value, 0, 0);    /* the model never asks to terminate */
    return SR_STATUS_OK;
}

SR_Status sr_cancel_step(SR_Instance *inst)
{
    return sr_error(&inst->log, "no step is in progress (DoStep never returns Pending)");
}
