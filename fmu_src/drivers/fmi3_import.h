/* Load an FMI 3.0 binary (dlopen, LoadLibrary on Windows) and resolve the functions a
   Co-Simulation master needs, the way an importing tool does: the drivers
   test and time the shared library itself, not the model sources. */
#ifndef SR_FMI3_IMPORT_H
#define SR_FMI3_IMPORT_H

#include <stddef.h>
#include "fmi3FunctionTypes.h"

typedef struct {
    void *library;
    fmi3InstantiateCoSimulationTYPE *instantiate_co_simulation;
    fmi3FreeInstanceTYPE *free_instance;
    fmi3SetDebugLoggingTYPE *set_debug_logging;
    fmi3EnterInitializationModeTYPE *enter_initialization_mode;
    fmi3ExitInitializationModeTYPE *exit_initialization_mode;
    fmi3SetFloat64TYPE *set_float64;
    fmi3GetFloat64TYPE *get_float64;
    fmi3SetBooleanTYPE *set_boolean;
    fmi3GetBooleanTYPE *get_boolean;
    fmi3DoStepTYPE *do_step;
    fmi3TerminateTYPE *terminate;
} SR_Fmi3Api;

/* Returns 0 on success; otherwise writes why to error and returns -1. */
int sr_fmi3_load(const char *binary_path, SR_Fmi3Api *api, char *error, size_t error_size);
void sr_fmi3_unload(SR_Fmi3Api *api);

#endif
