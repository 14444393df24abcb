/* The FMI 3.0 functions, each one call-sequence check (the phases FMI 3.0
   allows, see sr_instance.h) and one dispatch to the core. What is FMI 3's
   own: the fmi3Instance is the instance, fmi3Boolean is a C99 bool, array
   lengths come with the arrays, DoStep answers through its arguments, and
   most of the standard's optional features are refused by the core. */
#include "fmi3Functions.h"
#include "sr_instance.h"

#define BEGIN(phases) SR_BEGIN(instance, fmi3Error, phases, SR_ANY_INTERFACE)
#define BEGIN_ME(phases) SR_BEGIN(instance, fmi3Error, phases, SR_MODEL_EXCHANGE)

static void forward(const SR_Logger *logger, const char *instance_name, SR_Status status,
                    const char *category, const char *message)
{
    (void)instance_name;    /* the FMI 3 logger knows its instance by the environment */
    const fmi3LogMessageCallback log = (fmi3LogMessageCallback)logger->callback;
    log(logger->environment, (fmi3Status)status, category, message);
}

/* What the three Instantiate functions have in common. */
static SR_Instantiation request(SR_InterfaceType type, fmi3String instanceName, fmi3String instantiationToken,
                                fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                fmi3LogMessageCallback logMessage)
{
    const SR_Instantiation rq = {
        .interface_type = type,
        .instance_name = instanceName,
        .instantiation_token = instantiationToken,
        .boolean_type = SR_BOOLEAN_C99,
        .logging_on = loggingOn,
        .logger = {forward, (SR_AnyFunction)logMessage, instanceEnvironment},
    };
    return rq;
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)resourcePath; (void)visible;
    const SR_Instantiation rq = request(SR_MODEL_EXCHANGE, instanceName, instantiationToken, loggingOn,
                                        instanceEnvironment, logMessage);
    return sr_instantiate(__func__, &rq);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    (void)resourcePath; (void)visible; (void)earlyReturnAllowed; (void)requiredIntermediateVariables;
    (void)intermediateUpdate;
    SR_Instantiation rq = request(SR_CO_SIMULATION, instanceName, instantiationToken, loggingOn,
                                  instanceEnvironment, logMessage);
    rq.event_mode_used = eventModeUsed;
    rq.n_required_intermediate_variables = nRequiredIntermediateVariables;
    return sr_instantiate(__func__, &rq);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)resourcePath; (void)visible; (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    const SR_Instantiation rq = request(SR_SCHEDULED_EXECUTION, instanceName, instantiationToken, loggingOn,
                                        instanceEnvironment, logMessage);
    return sr_instantiate(__func__, &rq);
}

void fmi3FreeInstance(fmi3Instance instance) { sr_free_instance(instance); }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    BEGIN(SR_PHASE_ANY);
    return (fmi3Status)sr_set_debug_logging(inst, loggingOn, nCategories, categories);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    BEGIN(SR_PHASE_INSTANTIATED);
    (void)stopTimeDefined; (void)stopTime;
    const SR_Experiment experiment = {.tolerance_defined = toleranceDefined, .tolerance = tolerance,
                                      .start_time = startTime};
    return (fmi3Status)sr_enter_initialization_mode(inst, &experiment);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    BEGIN(SR_PHASE_INITIALIZATION);
    return (fmi3Status)sr_exit_initialization_mode(inst);
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    BEGIN(SR_PHASE_MODEL_EXCHANGE);
    return (fmi3Status)sr_enter_event_mode(inst);
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    BEGIN(SR_PHASE_RUNNING);
    return (fmi3Status)sr_terminate(inst);
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    BEGIN(SR_PHASE_ANY);
    return (fmi3Status)sr_reset(inst);
}

/* ------------------------------------------------------------ get / set --- */

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues)
{
    BEGIN(SR_PHASE_INIT_OR_AFTER);
    return (fmi3Status)sr_get_float64(inst, valueReferences, nValueReferences, values, nValues);
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues)
{
    BEGIN(SR_PHASE_NOT_TERMINATED);
    return (fmi3Status)sr_set_float64(inst, valueReferences, nValueReferences, values, nValues);
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Boolean values[], size_t nValues)
{
    BEGIN(SR_PHASE_INIT_OR_AFTER);
    return (fmi3Status)sr_get_boolean(inst, valueReferences, nValueReferences, values, nValues);
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Boolean values[], size_t nValues)
{
    BEGIN(SR_PHASE_NOT_TERMINATED);
    return (fmi3Status)sr_set_boolean(inst, valueReferences, nValueReferences, values, nValues);
}

/* The types the model has no variables of. */
#define NO_VARIABLES_GET(NAME, TYPE, TYPE_NAME)                                                 \
    fmi3Status NAME(fmi3Instance instance, const fmi3ValueReference valueReferences[],          \
                    size_t nValueReferences, TYPE values[], size_t nValues)                     \
    {                                                                                           \
        BEGIN(SR_PHASE_INIT_OR_AFTER);                                                              \
        (void)values; (void)nValues;                                                            \
        return (fmi3Status)sr_no_variables_of_type(inst, TYPE_NAME, valueReferences, nValueReferences); \
    }
#define NO_VARIABLES_SET(NAME, TYPE, TYPE_NAME)                                                 \
    fmi3Status NAME(fmi3Instance instance, const fmi3ValueReference valueReferences[],          \
                    size_t nValueReferences, const TYPE values[], size_t nValues)               \
    {                                                                                           \
        BEGIN(SR_PHASE_NOT_TERMINATED);                                                                      \
        (void)values; (void)nValues;                                                            \
        return (fmi3Status)sr_no_variables_of_type(inst, TYPE_NAME, valueReferences, nValueReferences); \
    }

NO_VARIABLES_GET(fmi3GetFloat32, fmi3Float32, "Float32")
NO_VARIABLES_GET(fmi3GetInt8, fmi3Int8, "Int8")
NO_VARIABLES_GET(fmi3GetUInt8, fmi3UInt8, "UInt8")
NO_VARIABLES_GET(fmi3GetInt16, fmi3Int16, "Int16")
NO_VARIABLES_GET(fmi3GetUInt16, fmi3UInt16, "UInt16")
NO_VARIABLES_GET(fmi3GetInt32, fmi3Int32, "Int32")
NO_VARIABLES_GET(fmi3GetUInt32, fmi3UInt32, "UInt32")
NO_VARIABLES_GET(fmi3GetInt64, fmi3Int64, "Int64")
NO_VARIABLES_GET(fmi3GetUInt64, fmi3UInt64, "UInt64")
NO_VARIABLES_GET(fmi3GetString, fmi3String, "String")
NO_VARIABLES_SET(fmi3SetFloat32, fmi3Float32, "Float32")
NO_VARIABLES_SET(fmi3SetInt8, fmi3Int8, "Int8")
NO_VARIABLES_SET(fmi3SetUInt8, fmi3UInt8, "UInt8")
NO_VARIABLES_SET(fmi3SetInt16, fmi3Int16, "Int16")
NO_VARIABLES_SET(fmi3SetUInt16, fmi3UInt16, "UInt16")
NO_VARIABLES_SET(fmi3SetInt32, fmi3Int32, "Int32")
NO_VARIABLES_SET(fmi3SetUInt32, fmi3UInt32, "UInt32")
NO_VARIABLES_SET(fmi3SetInt64, fmi3Int64, "Int64")
NO_VARIABLES_SET(fmi3SetUInt64, fmi3UInt64, "UInt64")
NO_VARIABLES_SET(fmi3SetString, fmi3String, "String")

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    BEGIN(SR_PHASE_INIT_OR_AFTER);
    (void)valueSizes; (void)values; (void)nValues;
    return (fmi3Status)sr_no_variables_of_type(inst, "Binary", valueReferences, nValueReferences);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const size_t valueSizes[], const fmi3Binary values[],
                         size_t nValues)
{
    BEGIN(SR_PHASE_NOT_TERMINATED);
    (void)valueSizes; (void)values; (void)nValues;
    return (fmi3Status)sr_no_variables_of_type(inst, "Binary", valueReferences, nValueReferences);
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Clock values[])
{
    BEGIN(SR_PHASE_ANY);
    (void)values;
    return (fmi3Status)sr_no_variables_of_type(inst, "Clock", valueReferences, nValueReferences);
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Clock values[])
{
    BEGIN(SR_PHASE_ANY);
    (void)values;
    return (fmi3Status)sr_no_variables_of_type(inst, "Clock", valueReferences, nValueReferences);
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    BEGIN(SR_PHASE_ANY);
    const SR_Dependency *known;
    size_t n;
    const SR_Status st = sr_variable_dependencies(inst, valueReference, SR_ANY_LENGTH, nDependencies != NULL,
                                                  &known, &n);
    if (st == SR_STATUS_OK) *nDependencies = n;
    return (fmi3Status)st;
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies)
{
    BEGIN(SR_PHASE_ANY);
    const SR_Dependency *known;
    size_t n;
    const int arrays = elementIndicesOfDependent && independents && elementIndicesOfIndependents && dependencyKinds;
    const SR_Status st = sr_variable_dependencies(inst, dependent, nDependencies, arrays, &known, &n);
    if (st != SR_STATUS_OK) return (fmi3Status)st;
    for (size_t i = 0; i < n; i++) {
        elementIndicesOfDependent[i] = 0;           /* every variable is a scalar */
        independents[i] = known[i].vr;
        elementIndicesOfIndependents[i] = 0;
        dependencyKinds[i] = known[i].kind == SR_DEPENDENCY_CONSTANT ? fmi3Constant : fmi3Dependent;
    }
    return fmi3OK;
}

/* ------------------------------------------------------------- FMU state --- */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    BEGIN(SR_PHASE_ANY);
    return (fmi3Status)sr_get_fmu_state(inst, FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    BEGIN(SR_PHASE_ANY);
    return (fmi3Status)sr_set_fmu_state(inst, FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    BEGIN(SR_PHASE_ANY);
    return (fmi3Status)sr_free_fmu_state(inst, FMUState);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    BEGIN(SR_PHASE_ANY);
    return (fmi3Status)sr_serialized_fmu_state_size(inst, FMUState, size);
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size)
{
    BEGIN(SR_PHASE_ANY);
    return (fmi3Status)sr_serialize_fmu_state(inst, FMUState, serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    BEGIN(SR_PHASE_ANY);
    return (fmi3Status)sr_deserialize_fmu_state(inst, serializedState, size, FMUState);
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                        const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                        size_t nSensitivity)
{
    BEGIN(SR_PHASE_INIT_OR_AFTER);
    return (fmi3Status)sr_get_directional_derivative(inst, unknowns, nUnknowns, knowns, nKnowns, seed, nSeed,
                                                     sensitivity, nSensitivity);
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                    const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                    size_t nSensitivity)
{
    BEGIN(SR_PHASE_INIT_OR_AFTER);
    return (fmi3Status)sr_get_adjoint_derivative(inst, unknowns, nUnknowns, knowns, nKnowns, seed, nSeed,
                                                 sensitivity, nSensitivity);
}

/* -------------------------------------------- configuration and clocks --- */

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance)
{
    BEGIN(SR_PHASE_ANY);
    return (fmi3Status)sr_not_supported(inst, SR_NO_CONFIGURATION_MODE);
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance)
{
    BEGIN(SR_PHASE_ANY);
    return (fmi3Status)sr_not_supported(inst, SR_NO_CONFIGURATION_MODE);
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[])
{
    BEGIN(SR_PHASE_ANY);
    (void)intervals; (void)qualifiers;
    return (fmi3Status)sr_no_variables_of_type(inst, "Clock", valueReferences, nValueReferences);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[])
{
    BEGIN(SR_PHASE_ANY);
    (void)counters; (void)resolutions; (void)qualifiers;
    return (fmi3Status)sr_no_variables_of_type(inst, "Clock", valueReferences, nValueReferences);
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[])
{
    BEGIN(SR_PHASE_ANY);
    (void)shifts;
    return (fmi3Status)sr_no_variables_of_type(inst, "Clock", valueReferences, nValueReferences);
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    BEGIN(SR_PHASE_ANY);
    (void)counters; (void)resolutions;
    return (fmi3Status)sr_no_variables_of_type(inst, "Clock", valueReferences, nValueReferences);
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[])
{
    BEGIN(SR_PHASE_ANY);
    (void)intervals;
    return (fmi3Status)sr_no_variables_of_type(inst, "Clock", valueReferences, nValueReferences);
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[])
{
    BEGIN(SR_PHASE_ANY);
    (void)counters; (void)resolutions;
    return (fmi3Status)sr_no_variables_of_type(inst, "Clock", valueReferences, nValueReferences);
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[])
{
    BEGIN(SR_PHASE_ANY);
    (void)shifts;
    return (fmi3Status)sr_no_variables_of_type(inst, "Clock", valueReferences, nValueReferences);
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[])
{
    BEGIN(SR_PHASE_ANY);
    (void)counters; (void)resolutions;
    return (fmi3Status)sr_no_variables_of_type(inst, "Clock", valueReferences, nValueReferences);
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance)
{
    BEGIN(SR_PHASE_EVENT | SR_PHASE_STEP);
    return (fmi3Status)sr_evaluate_discrete_states(inst);
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime)
{
    BEGIN(SR_PHASE_EVENT);
    const SR_EventUpdate out = {discreteStatesNeedUpdate, terminateSimulation, nominalsOfContinuousStatesChanged,
                                valuesOfContinuousStatesChanged, nextEventTimeDefined, nextEventTime};
    return (fmi3Status)sr_update_discrete_states(inst, &out);
}

/* ------------------------------------------------------- Model Exchange --- */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{
    BEGIN_ME(SR_PHASE_EVENT);
    return (fmi3Status)sr_enter_continuous_time_mode(inst);
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    BEGIN_ME(SR_PHASE_CONTINUOUS_TIME);
    (void)noSetFMUStatePriorToCurrentPoint;
    return (fmi3Status)sr_completed_integrator_step(inst, enterEventMode, terminateSimulation);
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    BEGIN_ME(SR_PHASE_MODEL_EXCHANGE);
    return (fmi3Status)sr_set_time(inst, time);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    BEGIN_ME(SR_PHASE_CONTINUOUS_TIME);
    return (fmi3Status)sr_set_continuous_states(inst, continuousStates, nContinuousStates);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates)
{
    BEGIN_ME(SR_PHASE_INITIALIZATION | SR_PHASE_MODEL_EXCHANGE | SR_PHASE_TERMINATED);
    return (fmi3Status)sr_get_derivatives(inst, derivatives, nContinuousStates);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators)
{
    BEGIN_ME(SR_PHASE_INITIALIZATION | SR_PHASE_MODEL_EXCHANGE | SR_PHASE_TERMINATED);
    return (fmi3Status)sr_get_event_indicators(inst, eventIndicators, nEventIndicators);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    BEGIN_ME(SR_PHASE_INITIALIZATION | SR_PHASE_MODEL_EXCHANGE | SR_PHASE_TERMINATED);
    return (fmi3Status)sr_get_continuous_states(inst, continuousStates, nContinuousStates);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates)
{
    BEGIN_ME(SR_PHASE_ANY);
    return (fmi3Status)sr_get_nominals_of_continuous_states(inst, nominals, nContinuousStates);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{
    BEGIN(SR_PHASE_ANY);
    return (fmi3Status)sr_get_number_of_event_indicators(inst, nEventIndicators);
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{
    BEGIN(SR_PHASE_ANY);
    return (fmi3Status)sr_get_number_of_continuous_states(inst, nContinuousStates);
}

/* -------------------------------------------------------- Co-Simulation --- */

fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    BEGIN(SR_PHASE_EVENT);
    return (fmi3Status)sr_not_supported(inst, SR_NO_CO_SIMULATION_EVENT_MODE);
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues)
{
    BEGIN(SR_PHASE_ANY);
    (void)valueReferences; (void)orders; (void)values; (void)nValues;
    return (fmi3Status)sr_no_values_supported(inst, SR_NO_OUTPUT_DERIVATIVES, nValueReferences);
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    BEGIN(SR_PHASE_STEP);
    (void)noSetFMUStatePriorToCurrentPoint;
    const SR_StepOutcome out = {eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime};
    return (fmi3Status)sr_do_step(inst, currentCommunicationPoint, communicationStepSize, &out);
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    BEGIN(SR_PHASE_ANY);
    (void)clockReference; (void)activationTime;
    return (fmi3Status)sr_not_supported(inst, SR_NO_SCHEDULED_EXECUTION);
}
