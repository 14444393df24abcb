/* The FMI 2.0 functions, each one call-sequence check (the phases FMI 2.0
   allows, see sr_instance.h) and one dispatch to the core. What is FMI 2's
   own: the fmi2Component is the instance, fmi2Boolean is an int, the logger
   takes the instance name and a printf format, and a DoStep is asked about
   afterwards with GetXxxStatus. */
#include "fmi2Functions.h"
#include "sr_instance.h"

#define BEGIN(phases) SR_BEGIN(c, fmi2Error, phases, SR_ANY_INTERFACE)
#define BEGIN_ME(phases) SR_BEGIN(c, fmi2Error, phases, SR_MODEL_EXCHANGE)
#define ASK_STATUS_PHASES (SR_PHASE_STEP | SR_PHASE_TERMINATED)

/* The FMI 2 logger takes a printf format: '%' is escaped so that messages
   pass verbatim. */
static void forward(const SR_Logger *logger, const char *instance_name, SR_Status status,
                    const char *category, const char *message)
{
    const fmi2CallbackLogger log = (fmi2CallbackLogger)logger->callback;
    char escaped[2048];
    size_t j = 0;
    for (size_t i = 0; message[i] && j + 2 < sizeof(escaped); i++) {
        if (message[i] == '%') escaped[j++] = '%';
        escaped[j++] = message[i];
    }
    escaped[j] = '\0';
    log(logger->environment, instance_name, (fmi2Status)status, category, escaped);
}

static SR_StatusKind status_kind(fmi2StatusKind s)
{
    switch (s) {
    case fmi2LastSuccessfulTime: return SR_ASK_LAST_SUCCESSFUL_TIME;
    case fmi2Terminated: return SR_ASK_TERMINATED;
    default: return SR_ASK_OTHER;
    }
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    (void)fmuResourceLocation; (void)visible;
    const SR_Instantiation rq = {
        .interface_type = fmuType == fmi2ModelExchange ? SR_MODEL_EXCHANGE :
                          fmuType == fmi2CoSimulation ? SR_CO_SIMULATION : (SR_InterfaceType)0,
        .instance_name = instanceName,
        .instantiation_token = fmuGUID,
        .boolean_type = SR_BOOLEAN_INT,
        .logging_on = loggingOn,
        .logger = {forward, functions ? (SR_AnyFunction)functions->logger : NULL,
                   functions ? functions->componentEnvironment : NULL},
    };
    return sr_instantiate(__func__, &rq);
}

void fmi2FreeInstance(fmi2Component c) { sr_free_instance(c); }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    BEGIN(SR_PHASE_ANY);
    return (fmi2Status)sr_set_debug_logging(inst, loggingOn, nCategories, categories);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    BEGIN(SR_PHASE_INSTANTIATED);
    (void)stopTimeDefined; (void)stopTime;
    const SR_Experiment experiment = {.tolerance_defined = toleranceDefined, .tolerance = tolerance,
                                      .start_time = startTime};
    return (fmi2Status)sr_setup_experiment(inst, &experiment);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    BEGIN(SR_PHASE_INSTANTIATED);
    return (fmi2Status)sr_enter_initialization_mode(inst, NULL);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    BEGIN(SR_PHASE_INITIALIZATION);
    return (fmi2Status)sr_exit_initialization_mode(inst);
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    BEGIN(SR_PHASE_RUNNING);
    return (fmi2Status)sr_terminate(inst);
}

fmi2Status fmi2Reset(fmi2Component c)
{
    BEGIN(SR_PHASE_ANY);
    return (fmi2Status)sr_reset(inst);
}

/* ------------------------------------------------------------ get / set --- */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    BEGIN(SR_PHASE_INIT_OR_AFTER);
    return (fmi2Status)sr_get_float64(inst, vr, nvr, value, nvr);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    BEGIN(SR_PHASE_INIT_OR_AFTER);
    (void)value;
    return (fmi2Status)sr_no_variables_of_type(inst, "Integer", vr, nvr);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    BEGIN(SR_PHASE_INIT_OR_AFTER);
    return (fmi2Status)sr_get_boolean(inst, vr, nvr, value, nvr);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    BEGIN(SR_PHASE_INIT_OR_AFTER);
    (void)value;
    return (fmi2Status)sr_no_variables_of_type(inst, "String", vr, nvr);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    BEGIN(SR_PHASE_NOT_TERMINATED);
    return (fmi2Status)sr_set_float64(inst, vr, nvr, value, nvr);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    BEGIN(SR_PHASE_NOT_TERMINATED);
    (void)value;
    return (fmi2Status)sr_no_variables_of_type(inst, "Integer", vr, nvr);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    BEGIN(SR_PHASE_NOT_TERMINATED);
    return (fmi2Status)sr_set_boolean(inst, vr, nvr, value, nvr);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    BEGIN(SR_PHASE_NOT_TERMINATED);
    (void)value;
    return (fmi2Status)sr_no_variables_of_type(inst, "String", vr, nvr);
}

/* ------------------------------------------------------------- FMU state --- */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    BEGIN(SR_PHASE_ANY);
    return (fmi2Status)sr_get_fmu_state(inst, FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    BEGIN(SR_PHASE_ANY);
    return (fmi2Status)sr_set_fmu_state(inst, FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    BEGIN(SR_PHASE_ANY);
    return (fmi2Status)sr_free_fmu_state(inst, FMUstate);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    BEGIN(SR_PHASE_ANY);
    return (fmi2Status)sr_serialized_fmu_state_size(inst, FMUstate, size);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    BEGIN(SR_PHASE_ANY);
    return (fmi2Status)sr_serialize_fmu_state(inst, FMUstate, (unsigned char *)serializedState, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    BEGIN(SR_PHASE_ANY);
    return (fmi2Status)sr_deserialize_fmu_state(inst, (const unsigned char *)serializedState, size, FMUstate);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    BEGIN(SR_PHASE_INIT_OR_AFTER);
    return (fmi2Status)sr_get_directional_derivative(inst, vUnknown_ref, nUnknown, vKnown_ref, nKnown,
                                                     dvKnown, nKnown, dvUnknown, nUnknown);
}

/* ------------------------------------------------------- Model Exchange --- */

fmi2Status fmi2EnterEventMode(fmi2Component c)
{
    BEGIN_ME(SR_PHASE_MODEL_EXCHANGE);
    return (fmi2Status)sr_enter_event_mode(inst);
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo)
{
    BEGIN_ME(SR_PHASE_EVENT);
    SR_EventUpdate out = {0};   /* no eventInfo: all NULL, which the core rejects */
    if (eventInfo) {
        out.discrete_states_need_update = &eventInfo->newDiscreteStatesNeeded;
        out.terminate_simulation = &eventInfo->terminateSimulation;
        out.nominals_of_continuous_states_changed = &eventInfo->nominalsOfContinuousStatesChanged;
        out.values_of_continuous_states_changed = &eventInfo->valuesOfContinuousStatesChanged;
        out.next_event_time_defined = &eventInfo->nextEventTimeDefined;
        out.next_event_time = &eventInfo->nextEventTime;
    }
    return (fmi2Status)sr_update_discrete_states(inst, &out);
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c)
{
    BEGIN_ME(SR_PHASE_EVENT);
    return (fmi2Status)sr_enter_continuous_time_mode(inst);
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation)
{
    BEGIN_ME(SR_PHASE_CONTINUOUS_TIME);
    (void)noSetFMUStatePriorToCurrentPoint;
    return (fmi2Status)sr_completed_integrator_step(inst, enterEventMode, terminateSimulation);
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time)
{
    BEGIN_ME(SR_PHASE_MODEL_EXCHANGE);
    return (fmi2Status)sr_set_time(inst, time);
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx)
{
    BEGIN_ME(SR_PHASE_CONTINUOUS_TIME);
    return (fmi2Status)sr_set_continuous_states(inst, x, nx);
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx)
{
    BEGIN_ME(SR_PHASE_INITIALIZATION | SR_PHASE_MODEL_EXCHANGE | SR_PHASE_TERMINATED);
    return (fmi2Status)sr_get_derivatives(inst, derivatives, nx);
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni)
{
    BEGIN_ME(SR_PHASE_INITIALIZATION | SR_PHASE_MODEL_EXCHANGE | SR_PHASE_TERMINATED);
    return (fmi2Status)sr_get_event_indicators(inst, eventIndicators, ni);
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    BEGIN_ME(SR_PHASE_INITIALIZATION | SR_PHASE_MODEL_EXCHANGE | SR_PHASE_TERMINATED);
    return (fmi2Status)sr_get_continuous_states(inst, x, nx);
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx)
{
    BEGIN_ME(SR_PHASE_ANY);
    return (fmi2Status)sr_get_nominals_of_continuous_states(inst, x_nominal, nx);
}

/* -------------------------------------------------------- Co-Simulation --- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    BEGIN(SR_PHASE_ANY);
    (void)vr; (void)order; (void)value;
    return (fmi2Status)sr_no_values_supported(inst, SR_NO_INPUT_DERIVATIVES, nvr);
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    BEGIN(SR_PHASE_ANY);
    (void)vr; (void)order; (void)value;
    return (fmi2Status)sr_no_values_supported(inst, SR_NO_OUTPUT_DERIVATIVES, nvr);
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    BEGIN(SR_PHASE_STEP);
    (void)noSetFMUStatePriorToCurrentPoint;
    return (fmi2Status)sr_do_step(inst, currentCommunicationPoint, communicationStepSize, NULL);
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    BEGIN(SR_PHASE_STEP);
    return (fmi2Status)sr_cancel_step(inst);
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    BEGIN(ASK_STATUS_PHASES);
    (void)s; (void)value;
    return (fmi2Status)sr_get_other_status(inst);
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    BEGIN(ASK_STATUS_PHASES);
    return (fmi2Status)sr_get_real_status(inst, status_kind(s), value);
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    BEGIN(ASK_STATUS_PHASES);
    (void)s; (void)value;
    return (fmi2Status)sr_get_other_status(inst);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    BEGIN(ASK_STATUS_PHASES);
    return (fmi2Status)sr_get_boolean_status(inst, status_kind(s), value);
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    BEGIN(ASK_STATUS_PHASES);
    (void)s; (void)value;
    return (fmi2Status)sr_get_other_status(inst);
}
