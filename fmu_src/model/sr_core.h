/* What the core's files (sr_instance.c, sr_values.c, sr_state.c) share and
   the FMI layers never see: the instance itself and the helpers that more
   than one of them needs. The model behind the core, its data and the hooks
   through which the core drives it, is sr_hooks.h's. */
#ifndef SR_CORE_H
#define SR_CORE_H

#include <stddef.h>
#include "sr_hooks.h"
#include "sr_instance.h"
#include "sr_log.h"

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

/* dx and y of the instance brought up to date (sr_model_update if dirty); a
   failure is a Discard that says why, and they keep their last good values. */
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

#endif
