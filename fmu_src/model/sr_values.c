/* Values by value reference, through the generated variable table: Get,
   Set, the range check that Set and ExitInitializationMode share, and the
   partial derivatives. */
/* MinGW: its own C99 printf family (%zu, %g as glibc prints them), not msvcrt's; the
   define must precede the first standard header. */
#if defined(__MINGW32__) && !defined(__USE_MINGW_ANSI_STDIO)
#define __USE_MINGW_ANSI_STDIO 1
#endif
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "sr_core.h"

/* ------------------------------------------------------------ variables --- */

static const char *type_name(SR_VarType type) { return type == SR_BOOLEAN ? "Boolean" : "Float64"; }

/* The variable vr of type, or NULL with an Error logged. */
static const SR_Variable *lookup(SR_Instance *inst, unsigned vr, SR_VarType type)
{
    const SR_Variable *v = sr_variable(vr);
    if (!v) {
        sr_error(&inst->log, "unknown value reference %u", vr);
        return NULL;
    }
    if (v->type != type) {
        sr_error(&inst->log, "variable %s (value reference %u) is a %s", v->name, vr, type_name(v->type));
        return NULL;
    }
    return v;
}

SR_Status sr_no_variables_of_type(SR_Instance *inst, const char *type, const unsigned vr[], size_t n_vr)
{
    if (n_vr == 0) return SR_STATUS_OK;
    if (!vr) return sr_error(&inst->log, "NULL array for %zu value references", n_vr);
    const SR_Variable *v = sr_variable(vr[0]);
    if (!v) return sr_error(&inst->log, "unknown value reference %u: the model has no %s variables", vr[0], type);
    return sr_error(&inst->log, "variable %s (value reference %u) is a %s: the model has no %s variables",
                    v->name, vr[0], type_name(v->type), type);
}

int sr_read_boolean(const SR_Instance *inst, const void *values, size_t i)
{
    if (inst->boolean_type == SR_BOOLEAN_INT) return ((const int *)values)[i] != 0;
    return ((const _Bool *)values)[i] != 0;
}

void sr_write_boolean(const SR_Instance *inst, void *values, size_t i, int value)
{
    if (inst->boolean_type == SR_BOOLEAN_INT) ((int *)values)[i] = value != 0;
    else ((_Bool *)values)[i] = value != 0;
}

static double value_of(const SR_Data *d, const SR_Variable *v)
{
    switch (v->slot) {
    case SR_SLOT_TIME: return d->time;
    case SR_SLOT_PARAMETER: return d->parameter[v->index];
    case SR_SLOT_INPUT: return d->input[v->index];
    case SR_SLOT_STATE: return d->x[v->index];
    case SR_SLOT_DERIVATIVE: return d->dx[v->index];
    case SR_SLOT_OUTPUT: return d->y[v->index];
    }
    return 0.0;
}

static double *slot_ptr(SR_Data *d, const SR_Variable *v)
{
    switch (v->slot) {
    case SR_SLOT_PARAMETER: return &d->parameter[v->index];
    case SR_SLOT_INPUT: return &d->input[v->index];
    case SR_SLOT_STATE: return &d->x[v->index];
    default: return NULL;
    }
}

/* ----------------------------------------------------------- the check --- */

static int in_range(const SR_Variable *v, double value)
{
    /* the declared bounds are accepted values: min <= value <= max (variables.py) */
    return isfinite(value) && value >= v->min && value <= v->max;
}

/* "a finite value >= 1e-06", "a finite value in [1e-12, 0.1]", ...: the declared range in words. */
static void describe_range(const SR_Variable *v, char *text, size_t size)
{
    const int low = isfinite(v->min), high = isfinite(v->max);
    if (low && high) {
        snprintf(text, size, "a finite value in [%g, %g]", v->min, v->max);
    } else if (low || high) {
        snprintf(text, size, "a finite value %s %g", low ? ">=" : "<=", low ? v->min : v->max);
    } else {
        snprintf(text, size, "a finite value");
    }
}

/* The one message for a value outside its variable's range; consequence
   says what became of the call. */
static SR_Status reject_value(SR_Instance *inst, const SR_Variable *v, double value, const char *consequence)
{
    char range[96];
    describe_range(v, range, sizeof(range));
    const int has_unit = strcmp(v->unit, "1") != 0;
    return sr_error(&inst->log, "%s = %g%s%s is invalid: expected %s; %s", v->name, value,
                    has_unit ? " " : "", has_unit ? v->unit : "", range, consequence);
}

SR_Status sr_check_all_values(SR_Instance *inst)
{
    const SR_Data *d = &inst->d;
    for (size_t i = 0; i < SR_VARIABLE_COUNT; i++) {
        const SR_Variable *v = &SR_VARIABLES[i];
        if (!v->settable_start) continue;
        const double value = value_of(d, v);
        if (!in_range(v, value)) return reject_value(inst, v, value, "the instance stays in Initialization Mode");
    }
    char why[256];
    if (sr_model_check(d->parameter, why, sizeof(why)) != 0) {
        return sr_error(&inst->log, "%s; the instance stays in Initialization Mode", why);
    }
    return SR_STATUS_OK;
}

/* ----------------------------------------------------------- get / set --- */

/* values holds n_values elements for n_vr value references. */
static int arrays_valid(SR_Instance *inst, const unsigned vr[], size_t n_vr, const void *values, size_t n_values)
{
    if (n_vr != n_values) {
        sr_error(&inst->log, "%zu value references but %zu values: every variable of the model is a scalar",
                 n_vr, n_values);
        return 0;
    }
    if (n_vr > 0 && (!vr || !values)) {
        sr_error(&inst->log, "NULL array for %zu values", n_vr);
        return 0;
    }
    return 1;
}

/* evaluate_first: a Float64 Get brings a dirty instance up to date whatever
   it asks for, so that a model that cannot be evaluated is reported (Discard,
   last good values) at the first Get; the one Boolean is a parameter. */
static SR_Status get_values(SR_Instance *inst, const unsigned vr[], size_t n_vr, SR_VarType type,
                            void *values, size_t n_values, int evaluate_first)
{
    if (!arrays_valid(inst, vr, n_vr, values, n_values)) return SR_STATUS_ERROR;
    for (size_t i = 0; i < n_vr; i++) {
        if (!lookup(inst, vr[i], type)) return SR_STATUS_ERROR;
    }
    SR_Status status = SR_STATUS_OK;
    if (evaluate_first && inst->d.dirty) status = sr_evaluate(inst);
    for (size_t i = 0; i < n_vr; i++) {
        const double value = value_of(&inst->d, sr_variable(vr[i]));
        if (type == SR_BOOLEAN) sr_write_boolean(inst, values, i, value != 0.0);
        else ((double *)values)[i] = value;
    }
    return status;
}

SR_Status sr_get_float64(SR_Instance *inst, const unsigned vr[], size_t n_vr, double values[], size_t n_values)
{
    return get_values(inst, vr, n_vr, SR_FLOAT64, values, n_values, 1);
}

SR_Status sr_get_boolean(SR_Instance *inst, const unsigned vr[], size_t n_vr, void *values, size_t n_values)
{
    return get_values(inst, vr, n_vr, SR_BOOLEAN, values, n_values, 0);
}

/* May v be set now? Before and during initialization: parameters, inputs and
   exact start values; afterwards inputs, and tunable parameters outside
   Continuous-Time Mode. */
static int settable(const SR_Instance *inst, const SR_Variable *v)
{
    const unsigned ph = inst->d.phase;
    if (ph & SR_PHASE_INIT_OR_BEFORE) return v->settable_start;
    if (v->causality == SR_CAUSALITY_INPUT) return (ph & SR_PHASE_RUNNING) != 0;
    if (v->causality == SR_CAUSALITY_PARAMETER && v->variability == SR_TUNABLE)
        return (ph & (SR_PHASE_EVENT | SR_PHASE_STEP)) != 0;
    return 0;
}

static double value_at(const SR_Instance *inst, SR_VarType type, const void *values, size_t i)
{
    if (type == SR_BOOLEAN) return sr_read_boolean(inst, values, i) ? 1.0 : 0.0;
    return ((const double *)values)[i];
}

/* All or nothing: every value is checked before any is stored. */
static SR_Status set_values(SR_Instance *inst, const unsigned vr[], size_t n_vr, SR_VarType type,
                            const void *values, size_t n_values)
{
    if (!arrays_valid(inst, vr, n_vr, values, n_values)) return SR_STATUS_ERROR;
    /* Before ExitInitializationMode only finiteness is checked: the ranges
       are checked there, all together and against physics (R_p < R_s),
       so that parameters may be set in any order. Once running there is no
       later point where a range would be checked. */
    const int check_range = !(inst->d.phase & SR_PHASE_INIT_OR_BEFORE);
    for (size_t i = 0; i < n_vr; i++) {
        const SR_Variable *v = lookup(inst, vr[i], type);
        if (!v) return SR_STATUS_ERROR;
        if (!settable(inst, v)) {
            return sr_error(&inst->log, "%s (causality %s, variability %s) cannot be set in %s; the value was not changed",
                            v->name, SR_CAUSALITY_NAMES[v->causality], SR_VARIABILITY_NAMES[v->variability],
                            sr_phase_name(inst->d.phase));
        }
        const double value = value_at(inst, type, values, i);
        if (!isfinite(value) || (check_range && !in_range(v, value))) {
            return reject_value(inst, v, value, "the value was not changed");
        }
    }
    /* once running, the parameters together must still mean something (a motor set, the
       pendulum inside the hull): the values are stored, checked and, refused, taken back */
    SR_Data *d = &inst->d;
    double parameter[SR_ARRAY_LENGTH(SR_P_COUNT)], input[SR_ARRAY_LENGTH(SR_NU)];
    memcpy(parameter, d->parameter, sizeof(parameter));
    memcpy(input, d->input, sizeof(input));
    for (size_t i = 0; i < n_vr; i++) {
        *slot_ptr(d, sr_variable(vr[i])) = value_at(inst, type, values, i);
    }
    char why[256];
    if (check_range && sr_model_check(d->parameter, why, sizeof(why)) != 0) {
        memcpy(d->parameter, parameter, sizeof(parameter));
        memcpy(d->input, input, sizeof(input));
        return sr_error(&inst->log, "%s; the value was not changed", why);
    }
    /* what the importer set, against what it defaults to (rtol against its tolerance) */
    for (size_t i = 0; i < n_vr; i++) {
        const SR_Variable *v = sr_variable(vr[i]);
        if (v->slot == SR_SLOT_PARAMETER) d->parameter_given[v->index] = 1.0;
    }
    if (n_vr > 0) d->dirty = 1;
    return SR_STATUS_OK;
}

SR_Status sr_set_float64(SR_Instance *inst, const unsigned vr[], size_t n_vr, const double values[], size_t n_values)
{
    return set_values(inst, vr, n_vr, SR_FLOAT64, values, n_values);
}

SR_Status sr_set_boolean(SR_Instance *inst, const unsigned vr[], size_t n_vr, const void *values, size_t n_values)
{
    return set_values(inst, vr, n_vr, SR_BOOLEAN, values, n_values);
}

/* ------------------------------------------------- partial derivatives --- */

#if SR_PROVIDES_DIRECTIONAL_DERIVATIVES
static SR_Status partial_derivative(SR_Instance *inst, const unsigned unknown[], size_t n_unknown,
                                    const unsigned known[], size_t n_known, const double seed[],
                                    size_t n_seed, double sensitivity[], size_t n_sensitivity, int adjoint)
{
    const size_t want_seed = adjoint ? n_unknown : n_known;
    const size_t want_sensitivity = adjoint ? n_known : n_unknown;
    if (n_seed != want_seed || n_sensitivity != want_sensitivity) {
        return sr_error(&inst->log, "nSeed = %zu and nSensitivity = %zu are invalid: expected %zu and %zu",
                        n_seed, n_sensitivity, want_seed, want_sensitivity);
    }
    if ((n_unknown && !unknown) || (n_known && !known) || !seed || !sensitivity) {
        return sr_error(&inst->log, "NULL array argument");
    }
    for (size_t i = 0; i < n_seed; i++) {
        if (!isfinite(seed[i])) return sr_error(&inst->log, "seed[%zu] = %g is invalid: expected a finite value", i, seed[i]);
    }
    const SR_Data *d = &inst->d;
    double J[SR_NX * SR_NX], Ju[SR_NX * SR_NU], Yx[SR_NY * SR_NX], Yu[SR_NY * SR_NU];
    const SR_ModelStatus st = sr_model_jacobians(d, J, Ju, Yx, Yu);
    if (st != SR_OK) {
        char why[512];
        sr_model_explain(st, d->parameter, d->x, why, sizeof(why));
        return sr_discard(&inst->log, "cannot evaluate the partial derivatives: %s", why);
    }
    /* validate everything first */
    for (size_t i = 0; i < n_unknown; i++) {
        const SR_Variable *v = lookup(inst, unknown[i], SR_FLOAT64);
        if (!v) return SR_STATUS_ERROR;
        if (v->slot != SR_SLOT_DERIVATIVE && v->slot != SR_SLOT_OUTPUT && v->slot != SR_SLOT_STATE) {
            return sr_error(&inst->log, "unknown %s is not a derivative or an output", v->name);
        }
    }
    for (size_t j = 0; j < n_known; j++) {
        const SR_Variable *v = lookup(inst, known[j], SR_FLOAT64);
        if (!v) return SR_STATUS_ERROR;
        if (v->slot != SR_SLOT_STATE && v->slot != SR_SLOT_INPUT) {
            return sr_error(&inst->log, "known %s is not a continuous state or an input", v->name);
        }
    }
    for (size_t i = 0; i < n_sensitivity; i++) sensitivity[i] = 0.0;
    for (size_t i = 0; i < n_unknown; i++) {
        const SR_Variable *u = sr_variable(unknown[i]);
        for (size_t j = 0; j < n_known; j++) {
            const SR_Variable *k = sr_variable(known[j]);
            const int wrt_state = k->slot == SR_SLOT_STATE;
            double partial = 0.0;
            if (u->slot == SR_SLOT_DERIVATIVE) {
                partial = wrt_state ? J[u->index * SR_NX + k->index] : Ju[u->index * SR_NU + k->index];
            } else if (u->slot == SR_SLOT_OUTPUT) {
                partial = wrt_state ? Yx[u->index * SR_NX + k->index] : Yu[u->index * SR_NU + k->index];
            } else {
                partial = (wrt_state && u->index == k->index) ? 1.0 : 0.0;
            }
            if (adjoint) sensitivity[j] += partial * seed[i];
            else sensitivity[i] += partial * seed[j];
        }
    }
    for (size_t i = 0; i < n_sensitivity; i++) {
        if (!isfinite(sensitivity[i])) {
            return sr_discard(&inst->log, "sensitivity[%zu] is not finite (a seed too large for the partial "
                              "derivatives, or a state where they overflow); the results are not valid", i);
        }
    }
    return SR_STATUS_OK;
}
#else
/* The modelDescription does not claim them: every call is refused. */
static SR_Status partial_derivative(SR_Instance *inst, const unsigned unknown[], size_t n_unknown,
                                    const unsigned known[], size_t n_known, const double seed[],
                                    size_t n_seed, double sensitivity[], size_t n_sensitivity, int adjoint)
{
    (void)unknown; (void)n_unknown; (void)known; (void)n_known; (void)seed; (void)n_seed;
    (void)sensitivity; (void)n_sensitivity; (void)adjoint;
    return sr_not_supported(inst, SR_NO_DIRECTIONAL_DERIVATIVES);
}
#endif

SR_Status sr_get_directional_derivative(SR_Instance *inst, const unsigned unknown[], size_t n_unknown,
                                        const unsigned known[], size_t n_known, const double seed[],
                                        size_t n_seed, double sensitivity[], size_t n_sensitivity)
{
    return partial_derivative(inst, unknown, n_unknown, known, n_known, seed, n_seed, sensitivity,
                              n_sensitivity, 0);
}

SR_Status sr_get_adjoint_derivative(SR_Instance *inst, const unsigned unknown[], size_t n_unknown,
                                    const unsigned known[], size_t n_known, const double seed[],
                                    size_t n_seed, double sensitivity[], size_t n_sensitivity)
{
    return partial_derivative(inst, unknown, n_unknown, known, n_known, seed, n_seed, sensitivity,
                              n_sensitivity, 1);
}

/* --------------------------------------------------------- dependencies --- */

SR_Status sr_variable_dependencies(SR_Instance *inst, unsigned vr, size_t n_arrays, int arrays_given,
                                   const SR_Dependency **known, size_t *n_known)
{
    const SR_Variable *v = sr_variable(vr);
    if (!v) return sr_error(&inst->log, "unknown value reference %u", vr);
    const SR_DependsPhase phase = (inst->d.phase & SR_PHASE_INIT_OR_BEFORE) ? SR_DEPENDS_INITIAL : SR_DEPENDS_RUNNING;
    const SR_DependencyRun run = v->dependencies[phase];
    if (n_arrays != SR_ANY_LENGTH && n_arrays != (size_t)run.count) {
        return sr_error(&inst->log, "nDependencies = %zu, but %s (value reference %u) depends on %d knowns %s "
                        "(the number GetNumberOfVariableDependencies gives)", n_arrays, v->name, vr, run.count,
                        phase == SR_DEPENDS_INITIAL ? "in Initialization Mode" : "after initialization");
    }
    if (n_arrays == SR_ANY_LENGTH && !arrays_given) return sr_error(&inst->log, "NULL pointer for the count");
    if (n_arrays != SR_ANY_LENGTH && run.count > 0 && !arrays_given) {
        return sr_error(&inst->log, "NULL array for the %d dependencies of %s", run.count, v->name);
    }
    *known = &SR_DEPENDENCIES[run.first];
    *n_known = (size_t)run.count;
    return SR_STATUS_OK;
}
