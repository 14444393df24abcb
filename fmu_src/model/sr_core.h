/* What the core's files (sr_instance.c, sr_values.c, sr_state.c) share and
   the FMI layers never see: the instance itself, the helpers that more
   than one of them needs, and the hooks through which the core drives the
   model behind it. The model is the variable table's: its header
   (SR_MODEL_HEADER, generated) defines SR_ModelMemory, and one source
   implements the hooks (sr_robot.c for the robots, sr_controller.c for the
   heading controller). */
#ifndef SR_CORE_H
#define SR_CORE_H

#include <stddef.h>
#include "sr_instance.h"
#include "sr_log.h"
#include "sr_status.h"
#include "sr_variables.h"
#include SR_MODEL_HEADER

/* Everything an FMU state saves: plain data without padding, copied with
   memcpy so that serialized bytes are fully defined. */
typedef struct {
    unsigned phase;
    int dirty;                  /* dx and y must be recomputed before use */
    double time;
    double parameter[SR_ARRAY_LENGTH(SR_P_COUNT)];
    double input[SR_ARRAY_LENGTH(SR_NU)];
    double x[SR_ARRAY_LENGTH(SR_NX)];
    double dx[SR_ARRAY_LENGTH(SR_NX)];   /* at (time, x, input), valid when !dirty */
    double y[SR_ARRAY_LENGTH(SR_NY)];    /* outputs, last good values */
    SR_ModelMemory memory;      /* the model's own, between calls */
} SR_Data;

struct SR_StateNode;

struct SR_Instance {
    SR_Data d;
    SR_InterfaceType interface_type;
    SR_BooleanType boolean_type;
    char *name;
    SR_Log log;                     /* names the FMI function of the last sr_begin */
    struct SR_StateNode *states;    /* FMU states handed out and not yet freed */
};

const char *sr_phase_name(unsigned phase);
const char *sr_interface_name(SR_InterfaceType type);

/* Recompute dx and y of d if dirty. On failure they keep their last good
   values and d stays dirty. */
SR_ModelStatus sr_update(SR_Data *d);
/* sr_update of the instance; a failure is a Discard that says why. */
SR_Status sr_evaluate(SR_Instance *inst);

/* Booleans in the instance's representation (SR_BooleanType). */
int sr_read_boolean(const SR_Instance *inst, const void *values, size_t i);
void sr_write_boolean(const SR_Instance *inst, void *values, size_t i, int value);

/* ExitInitializationMode's check of every value against the variable table
   (the same check and message as Set's), then of the parameters against
   each other (sr_model_check). */
SR_Status sr_check_all_values(SR_Instance *inst);

/* FreeInstance frees the states the master did not. */
void sr_free_all_fmu_states(SR_Instance *inst);

/* ------------------------------------------- the model behind the core --- */

/* dx and y at (time, parameters, inputs, x, memory); the core keeps d->dirty.
   On failure they keep their last values. */
SR_ModelStatus sr_model_update(SR_Data *d);
/* A run starts at d->time (ExitInitializationMode, before the first update). */
void sr_model_start(SR_Data *d);
/* Advance next from next->time by h (> 0, finite: checked) with the inputs
   held: OK with next at next->time + h and up to date, else a Discard logged
   through log that says why (the core then drops next). */
SR_Status sr_model_step(const SR_Log *log, SR_Data *next, double h);
/* The parameters against each other (each one's range is the table's): 0,
   else -1 with the reason in why. */
int sr_model_check(const double p[SR_ARRAY_LENGTH(SR_P_COUNT)], char *why, size_t size);
/* What a failed update or step means, in words; x: NULL where the state that
   failed is not known. */
void sr_model_explain(SR_ModelStatus st, const double p[SR_ARRAY_LENGTH(SR_P_COUNT)], const double *x,
                      char *text, size_t size);
/* One line on d once initialized (logEvents) and, at Terminate of a
   Co-Simulation instance, on what the run cost (logSolver). */
void sr_model_summary(const SR_Data *d, char *text, size_t size);
void sr_model_statistics(const SR_Data *d, char *text, size_t size);
#if SR_PROVIDES_DIRECTIONAL_DERIVATIVES
/* J = d dx/dx, Ju = d dx/d in, Yx = d y/dx, Yu = d y/d in, row-major. */
SR_ModelStatus sr_model_jacobians(const SR_Data *d, double J[SR_NX * SR_NX], double Ju[SR_NX * SR_NU],
                                  double Yx[SR_NY * SR_NX], double Yu[SR_NY * SR_NU]);
#endif

#endif
