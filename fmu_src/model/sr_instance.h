/* The FMU core as the fmi2/ and fmi3/ layers see it: an opaque instance and
   one function for each thing an FMI function does. The core owns the life
   cycle (phase transitions, time), every check of an argument (NULL
   pointers, counts, values, value references) and every message; a layer
   checks its version's call sequence with sr_begin, translates its types and
   dispatches to one function here. Messages name the FMI function of the
   last sr_begin (the layer's __func__) and the phase. No global mutable
   state: everything lives in the instance. */
#ifndef SR_INSTANCE_H
#define SR_INSTANCE_H

#include <stddef.h>
#include "sr_log.h"

typedef struct SR_Instance SR_Instance;

/* Bits, so that sr_begin can take the set of interfaces a function serves. */
typedef enum {
    SR_MODEL_EXCHANGE = 1 << 0,
    SR_CO_SIMULATION = 1 << 1,
    SR_SCHEDULED_EXECUTION = 1 << 2     /* asked for by FMI 3 importers; not provided */
} SR_InterfaceType;
#define SR_ANY_INTERFACE (SR_MODEL_EXCHANGE | SR_CO_SIMULATION)

typedef enum {
    SR_PHASE_INSTANTIATED = 1 << 0,
    SR_PHASE_INITIALIZATION = 1 << 1,
    SR_PHASE_EVENT = 1 << 2,            /* ME event mode (FMI 3: also CS with event mode) */
    SR_PHASE_CONTINUOUS_TIME = 1 << 3,  /* ME */
    SR_PHASE_STEP = 1 << 4,             /* CS step mode / stepComplete */
    SR_PHASE_TERMINATED = 1 << 5
} SR_Phase;

/* Sets of phases that both versions' call sequences use. */
#define SR_PHASE_ANY 0x3f
#define SR_PHASE_INIT_OR_BEFORE (SR_PHASE_INSTANTIATED | SR_PHASE_INITIALIZATION)
#define SR_PHASE_RUNNING (SR_PHASE_EVENT | SR_PHASE_CONTINUOUS_TIME | SR_PHASE_STEP)
#define SR_PHASE_MODEL_EXCHANGE (SR_PHASE_EVENT | SR_PHASE_CONTINUOUS_TIME)
#define SR_PHASE_INIT_OR_AFTER (SR_PHASE_INITIALIZATION | SR_PHASE_RUNNING | SR_PHASE_TERMINATED)
#define SR_PHASE_NOT_TERMINATED (SR_PHASE_INIT_OR_BEFORE | SR_PHASE_RUNNING)

/* How the importer's Booleans are stored (fmi2Boolean is an int, fmi3Boolean
   a C99 bool): arrays and output arguments of Booleans are passed as void *
   and read and written in the instance's representation. */
typedef enum { SR_BOOLEAN_INT, SR_BOOLEAN_C99 } SR_BooleanType;

/* ------------------------------------------------------------ life cycle --- */

typedef struct {
    SR_InterfaceType interface_type;    /* 0: the importer asked for none we know */
    const char *instance_name;
    const char *instantiation_token;    /* FMI 2: the GUID */
    SR_BooleanType boolean_type;
    int logging_on;
    int event_mode_used;                /* FMI 3 Co-Simulation: not supported */
    size_t n_required_intermediate_variables;   /* FMI 3 Co-Simulation: not supported */
    SR_Logger logger;
} SR_Instantiation;

/* A new instance in Instantiated, or NULL with the reason logged through
   request->logger. function: the FMI function's __func__. */
SR_Instance *sr_instantiate(const char *function, const SR_Instantiation *request);
void sr_free_instance(SR_Instance *inst);      /* NULL: nothing */

/* Every FMI function on an instance starts here. Returns 0 for a NULL inst;
   else records function (the layer's __func__) for every message of the
   call, and returns 1 if the instance's phase is one of phases and its
   interface one of interfaces, else 0 with an Error logged and nothing
   else changed. */
int sr_begin(SR_Instance *inst, const char *function, unsigned phases, unsigned interfaces);

/* The first statement of a layer's FMI function: declares inst from the
   function's handle and returns error unless sr_begin lets the call go on. */
#define SR_BEGIN(handle, error, phases, interfaces)                          \
    SR_Instance *const inst = (handle);                                      \
    if (!sr_begin(inst, __func__, (phases), (interfaces))) return (error)

SR_Status sr_set_debug_logging(SR_Instance *inst, int on, size_t n, const char *const categories[]);

/* The experiment as FMI 2 SetupExperiment or FMI 3 EnterInitializationMode
   give it. The tolerance is noted only: the embedded solver uses rtol. */
typedef struct {
    int tolerance_defined;
    double tolerance;
    double start_time;          /* the stop time is of no concern to the model */
} SR_Experiment;

SR_Status sr_setup_experiment(SR_Instance *inst, const SR_Experiment *experiment);
/* experiment: NULL to start as set up before (FMI 2), else set up now (FMI 3). */
SR_Status sr_enter_initialization_mode(SR_Instance *inst, const SR_Experiment *experiment);
/* Checks every value against the variable table and the parameters against
   physics, evaluates the start state, then enters Step Mode (CS) or Event
   Mode (ME); on Error the instance stays in Initialization Mode. */
SR_Status sr_exit_initialization_mode(SR_Instance *inst);
/* Enter Terminated; the solver's work counters go to logSolver, so that an
   importer can see what a run cost without a profiler. */
SR_Status sr_terminate(SR_Instance *inst);
SR_Status sr_reset(SR_Instance *inst);

/* ---------------------------------------------------------------- values --- */

/* Get and set by value reference through the variable table. n_values is the
   length of values (FMI 3 passes it; FMI 2: n_vr): every variable is a
   scalar. A Set changes all values or, on Error, none. */
SR_Status sr_get_float64(SR_Instance *inst, const unsigned vr[], size_t n_vr, double values[],
                         size_t n_values);
SR_Status sr_set_float64(SR_Instance *inst, const unsigned vr[], size_t n_vr, const double values[],
                         size_t n_values);
SR_Status sr_get_boolean(SR_Instance *inst, const unsigned vr[], size_t n_vr, void *values,
                         size_t n_values);
SR_Status sr_set_boolean(SR_Instance *inst, const unsigned vr[], size_t n_vr, const void *values,
                         size_t n_values);
/* Get or Set of a type the model has no variables of (type_name: the
   version's name of it): OK for no values, else an Error naming what the
   first value reference is. */
SR_Status sr_no_variables_of_type(SR_Instance *inst, const char *type_name, const unsigned vr[],
                                  size_t n_vr);

/* d unknown / d known along seed: unknowns are derivatives, outputs or
   states, knowns states or inputs. n_seed and n_sensitivity are the arrays'
   lengths (FMI 2: n_known and n_unknown). The adjoint gives
   sensitivity = seed^T d unknown / d known. */
SR_Status sr_get_directional_derivative(SR_Instance *inst, const unsigned unknown[], size_t n_unknown,
                                        const unsigned known[], size_t n_known, const double seed[],
                                        size_t n_seed, double sensitivity[], size_t n_sensitivity);
SR_Status sr_get_adjoint_derivative(SR_Instance *inst, const unsigned unknown[], size_t n_unknown,
                                    const unsigned known[], size_t n_known, const double seed[],
                                    size_t n_seed, double sensitivity[], size_t n_sensitivity);

/* What the unknown vr depends on, as modelDescription.xml declares it for the instance's phase
   (up to Initialization Mode its InitialUnknown list, after it its Output, derivative or event
   indicator list): *n_known knowns from *known, 0 where vr is no unknown of the phase (a
   parameter, an input). n_arrays is the length of the importer's arrays, which must be *n_known
   (SR_ANY_LENGTH where it asks for the count only); arrays_given: they (or the count's pointer)
   are not NULL. */
#define SR_ANY_LENGTH ((size_t)-1)
SR_Status sr_variable_dependencies(SR_Instance *inst, unsigned vr, size_t n_arrays, int arrays_given,
                                   const SR_Dependency **known, size_t *n_known);

/* -------------------------------------------------------- model exchange --- */

SR_Status sr_enter_event_mode(SR_Instance *inst);
SR_Status sr_enter_continuous_time_mode(SR_Instance *inst);

/* Where an event update's answers go (FMI 2 fmi2EventInfo, FMI 3 the
   arguments of UpdateDiscreteStates): Booleans in the instance's
   representation. The model has no events, no discrete states and never asks
   to stop, so every answer is false. */
typedef struct {
    void *discrete_states_need_update;
    void *terminate_simulation;
    void *nominals_of_continuous_states_changed;
    void *values_of_continuous_states_changed;
    void *next_event_time_defined;
    double *next_event_time;
} SR_EventUpdate;

SR_Status sr_update_discrete_states(SR_Instance *inst, const SR_EventUpdate *out);
SR_Status sr_evaluate_discrete_states(SR_Instance *inst);
/* enter_event_mode, terminate_simulation: Booleans, answered false. */
SR_Status sr_completed_integrator_step(SR_Instance *inst, void *enter_event_mode,
                                       void *terminate_simulation);
SR_Status sr_set_time(SR_Instance *inst, double time);
SR_Status sr_set_continuous_states(SR_Instance *inst, const double x[], size_t n);
SR_Status sr_get_continuous_states(SR_Instance *inst, double x[], size_t n);
SR_Status sr_get_derivatives(SR_Instance *inst, double dx[], size_t n);
SR_Status sr_get_nominals_of_continuous_states(SR_Instance *inst, double nominal[], size_t n);
SR_Status sr_get_event_indicators(SR_Instance *inst, double indicators[], size_t n);
SR_Status sr_get_number_of_continuous_states(SR_Instance *inst, size_t *n);
SR_Status sr_get_number_of_event_indicators(SR_Instance *inst, size_t *n);

/* --------------------------------------------------------- co-simulation --- */

/* Where FMI 3 DoStep's answers go: Booleans in the instance's
   representation, then the time reached (the step's end, or where a rejected
   or discarded step left the instance). */
typedef struct {
    void *event_handling_needed;
    void *terminate_simulation;
    void *early_return;
    double *last_successful_time;
} SR_StepOutcome;

/* Advance from current_time by h with the inputs held. On Discard or Error
   the instance is left exactly as before the call. out: NULL where the
   version asks afterwards (FMI 2 GetRealStatus). */
SR_Status sr_do_step(SR_Instance *inst, double current_time, double h, const SR_StepOutcome *out);

/* FMI 2 asks about a DoStep with GetXxxStatus. DoStep never returns Pending,
   so the last successful time (a Real) and whether the model asks to
   terminate (a Boolean: never) are all there is to know; anything else is a
   Discard, as FMI 2 prescribes for a status that is not available. */
typedef enum { SR_ASK_LAST_SUCCESSFUL_TIME, SR_ASK_TERMINATED, SR_ASK_OTHER } SR_StatusKind;

SR_Status sr_get_real_status(SR_Instance *inst, SR_StatusKind kind, double *value);
SR_Status sr_get_boolean_status(SR_Instance *inst, SR_StatusKind kind, void *value);
SR_Status sr_get_other_status(SR_Instance *inst);     /* GetStatus, GetIntegerStatus, GetStringStatus */
SR_Status sr_cancel_step(SR_Instance *inst);

/* ------------------------------------------------------ not supported --- */

/* Capabilities the modelDescription.xml does not claim: calls asking for them
   are an Error saying which declaration rules them out. Those taking values
   (input or output derivatives) accept none. */
typedef enum {
    SR_NO_INPUT_DERIVATIVES,        /* canInterpolateInputs = false */
    SR_NO_OUTPUT_DERIVATIVES,       /* maxOutputDerivativeOrder = 0 */
    SR_NO_CONFIGURATION_MODE,       /* no structural parameters */
    SR_NO_CO_SIMULATION_EVENT_MODE, /* hasEventMode = false */
    SR_NO_INTERMEDIATE_UPDATE,      /* providesIntermediateUpdate = false */
    SR_NO_SCHEDULED_EXECUTION,      /* Model Exchange and Co-Simulation only */
    SR_NO_MODEL_EXCHANGE,           /* a model without continuous states: Co-Simulation only */
    SR_NO_DIRECTIONAL_DERIVATIVES   /* providesDirectionalDerivative(s) = false */
} SR_Unsupported;

SR_Status sr_not_supported(SR_Instance *inst, SR_Unsupported what);
SR_Status sr_no_values_supported(SR_Instance *inst, SR_Unsupported what, size_t n_values);

/* ------------------------------------------------------------- FMU state --- */

/* Every state handed out stays on the instance's list until FreeFMUState,
   or FreeInstance, frees it; a pointer not on the list (freed, foreign,
   garbage from the master) is rejected instead of dereferenced. */
SR_Status sr_get_fmu_state(SR_Instance *inst, void **state);
SR_Status sr_set_fmu_state(SR_Instance *inst, const void *state);
SR_Status sr_free_fmu_state(SR_Instance *inst, void **state);
SR_Status sr_serialized_fmu_state_size(SR_Instance *inst, const void *state, size_t *size);
SR_Status sr_serialize_fmu_state(SR_Instance *inst, const void *state, unsigned char *buffer,
                                 size_t size);
SR_Status sr_deserialize_fmu_state(SR_Instance *inst, const unsigned char *buffer, size_t size,
                                   void **state);

#endif
