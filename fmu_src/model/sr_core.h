/* What the core's files (sr_instance.c, sr_values.c, sr_state.c) share and
   the FMI layers never see: the instance itself and the helpers that more
   than one of them needs. */
#ifndef SR_CORE_H
#define SR_CORE_H

#include "sr_instance.h"
#include "sr_log.h"
#include "sr_model.h"
#include "sr_rosenbrock.h"

/* Everything an FMU state saves: plain data without padding, copied with
   memcpy so that serialized bytes are fully defined. */
typedef struct {
    unsigned phase;
    int dirty;                  /* dx and y must be recomputed before use */
    double time;
    double parameter[SR_P_COUNT];
    double input[SR_NU];
    double step_input[SR_NU];   /* inputs of the last DoStep: a change is a discontinuity */
    double x[SR_NX];
    double dx[SR_NX];           /* at (time, x, input), valid when !dirty */
    double y[SR_NY];            /* outputs, last good values */
    SR_SolverMemory solver;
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
   physics. */
SR_Status sr_check_all_values(SR_Instance *inst);

/* FreeInstance frees the states the master did not. */
void sr_free_all_fmu_states(SR_Instance *inst);

#endif
