/*
 * fmi3Functions.c -- the FMI 3.0 API (Model Exchange and Co-Simulation; no
 * Scheduled Execution, no clocks) on top of the version-independent instance
 * (instance.h, snapshot.h).
 *
 * Compile with instance.c, variables.c, solver.c, snapshot.c and the model's
 * model.c. Binaries export the plain names; a static build may define
 * FMI3_FUNCTION_PREFIX before this file is compiled.
 */
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "instance.h"
#include "snapshot.h"

#define BEGIN(function, modes)                            \
    Instance *inst = (Instance *)instance;                \
    if (!inst) return fmi3Error;                          \
    if (!rt_allowed(inst, function, modes)) return fmi3Error

#define ME_ONLY(function) \
    if (!rt_interface_is(inst, function, RT_MODEL_EXCHANGE)) return fmi3Error
#define CS_ONLY(function) \
    if (!rt_interface_is(inst, function, RT_CO_SIMULATION)) return fmi3Error

typedef struct {
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback log_message;
} Fmi3Logger;

static void log_fmi3(const void *env, const char *instance_name, RtStatus status,
                     const char *category, const char *message) {
    const Fmi3Logger *logger = (const Fmi3Logger *)env;
    (void)instance_name;
    logger->log_message(logger->environment, (fmi3Status)status, category, message);
}


/* All variables are scalars: nValues must equal nValueReferences. */
static int scalar_counts(Instance *inst, const char *function, size_t n_refs, size_t n_values) {
    if (n_refs == n_values) return 1;
    rt_error(inst, "%s: %lu values for %lu value references (all variables are scalars)",
             function, (unsigned long)n_values, (unsigned long)n_refs);
    return 0;
}

static void *allocate(size_t count, size_t size) { return calloc(count, size); }

static Instance *instantiate(fmi3String instanceName, RtInterface interface,
                             fmi3String instantiationToken, fmi3String resourcePath,
                             fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                             fmi3LogMessageCallback logMessage) {
    RtAllocator alloc;
    Fmi3Logger logger;
    alloc.calloc = allocate;
    alloc.free = free;
    logger.environment = instanceEnvironment;
    logger.log_message = logMessage;
    return rt_instantiate(&MODEL_INFO, instanceName, interface, instantiationToken, resourcePath,
                          alloc, logMessage ? log_fmi3 : NULL, &logger, sizeof logger,
                          loggingOn);
}

/* ---- common functions ---- */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    BEGIN("fmi3SetDebugLogging", ALL_MODES);
    return (fmi3Status)rt_set_debug_logging(inst, loggingOn, nCategories, categories);
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)visible;
    return instantiate(instanceName, RT_MODEL_EXCHANGE, instantiationToken, resourcePath,
                       loggingOn, instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    Instance *inst;
    /* No early return and no intermediate updates: each step runs to its end. */
    (void)visible;
    (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    inst = instantiate(instanceName, RT_CO_SIMULATION, instantiationToken, resourcePath,
                       loggingOn, instanceEnvironment, logMessage);
    if (inst) inst->event_mode_used = eventModeUsed != 0;
    return inst;
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    (void)clockUpdate;
    (void)lockPreemption;
    (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: this FMU supports Model Exchange and "
                   "Co-Simulation only");
    (void)instanceName;
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) { rt_free((Instance *)instance); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    BEGIN("fmi3EnterInitializationMode", MODE_INSTANTIATED);
    if (rt_setup_experiment(inst, toleranceDefined, tolerance, startTime, stopTimeDefined,
                            stopTime))
        return fmi3Error;
    return (fmi3Status)rt_enter_initialization(inst);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    int next;
    BEGIN("fmi3ExitInitializationMode", MODE_INITIALIZATION);
    next = (inst->interface == RT_CO_SIMULATION && !inst->event_mode_used) ? MODE_STEP
                                                                            : MODE_EVENT;
    return (fmi3Status)rt_exit_initialization(inst, next);
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    BEGIN("fmi3EnterEventMode", MODE_CONTINUOUS_TIME | MODE_STEP);
    if (inst->interface == RT_CO_SIMULATION && !inst->event_mode_used)
        return (fmi3Status)rt_error(inst, "fmi3EnterEventMode: the instance was created with "
                                          "eventModeUsed = false");
    inst->mode = MODE_EVENT;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    BEGIN("fmi3Terminate", MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_STEP);
    return (fmi3Status)rt_terminate(inst);
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    BEGIN("fmi3Reset", ALL_MODES);
    return (fmi3Status)rt_reset(inst);
}

/* ---- getting and setting variable values ---- */

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues) {
    size_t i;
    BEGIN("fmi3GetFloat64", MODE_GET);
    if (!scalar_counts(inst, "fmi3GetFloat64", nValueReferences, nValues) ||
        !rt_arrays_given(inst, "fmi3GetFloat64", nValueReferences, valueReferences, values))
        return fmi3Error;
    for (i = 0; i < nValueReferences; i++)
        if (rt_get(inst, valueReferences[i], MODEL_REAL, &values[i])) return fmi3Error;
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Int32 values[], size_t nValues) {
    size_t i;
    double v;
    BEGIN("fmi3GetInt32", MODE_GET);
    if (!scalar_counts(inst, "fmi3GetInt32", nValueReferences, nValues) ||
        !rt_arrays_given(inst, "fmi3GetInt32", nValueReferences, valueReferences, values))
        return fmi3Error;
    for (i = 0; i < nValueReferences; i++) {
        if (rt_get(inst, valueReferences[i], MODEL_INTEGER, &v)) return fmi3Error;
        values[i] = (fmi3Int32)v;
    }
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Boolean values[], size_t nValues) {
    size_t i;
    double v;
    BEGIN("fmi3GetBoolean", MODE_GET);
    if (!scalar_counts(inst, "fmi3GetBoolean", nValueReferences, nValues) ||
        !rt_arrays_given(inst, "fmi3GetBoolean", nValueReferences, valueReferences, values))
        return fmi3Error;
    for (i = 0; i < nValueReferences; i++) {
        if (rt_get(inst, valueReferences[i], MODEL_BOOLEAN, &v)) return fmi3Error;
        values[i] = v != 0.0;
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues) {
    size_t i;
    BEGIN("fmi3SetFloat64", MODES_SET);
    if (!scalar_counts(inst, "fmi3SetFloat64", nValueReferences, nValues) ||
        !rt_arrays_given(inst, "fmi3SetFloat64", nValueReferences, valueReferences, values))
        return fmi3Error;
    for (i = 0; i < nValueReferences; i++)
        if (rt_set(inst, valueReferences[i], MODEL_REAL, values[i])) return fmi3Error;
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Int32 values[], size_t nValues) {
    size_t i;
    BEGIN("fmi3SetInt32", MODES_SET);
    if (!scalar_counts(inst, "fmi3SetInt32", nValueReferences, nValues) ||
        !rt_arrays_given(inst, "fmi3SetInt32", nValueReferences, valueReferences, values))
        return fmi3Error;
    for (i = 0; i < nValueReferences; i++)
        if (rt_set(inst, valueReferences[i], MODEL_INTEGER, (double)values[i])) return fmi3Error;
    return fmi3OK;
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Boolean values[], size_t nValues) {
    size_t i;
    BEGIN("fmi3SetBoolean", MODES_SET);
    if (!scalar_counts(inst, "fmi3SetBoolean", nValueReferences, nValues) ||
        !rt_arrays_given(inst, "fmi3SetBoolean", nValueReferences, valueReferences, values))
        return fmi3Error;
    for (i = 0; i < nValueReferences; i++)
        if (rt_set(inst, valueReferences[i], MODEL_BOOLEAN, values[i] ? 1.0 : 0.0))
            return fmi3Error;
    return fmi3OK;
}

/* The model has no variables of the other FMI 3 types: any value reference
 * given to these functions is an error. */
static fmi3Status no_such_type(Instance *inst, const char *function, const char *type,
                               const fmi3ValueReference valueReferences[], size_t n) {
    if (n == 0) return fmi3OK;
    return (fmi3Status)rt_error(inst, "%s: the model has no %s variables (value reference %u)",
                                function, type, valueReferences ? valueReferences[0] : 0u);
}

#define UNUSED_GET(Type, CType)                                                              \
    fmi3Status fmi3Get##Type(fmi3Instance instance, const fmi3ValueReference valueReferences[], \
                             size_t nValueReferences, CType values[], size_t nValues) {         \
        BEGIN("fmi3Get" #Type, MODE_GET);                                                      \
        (void)values;                                                                           \
        (void)nValues;                                                                          \
        return no_such_type(inst, "fmi3Get" #Type, #Type, valueReferences, nValueReferences);  \
    }
#define UNUSED_SET(Type, CType)                                                              \
    fmi3Status fmi3Set##Type(fmi3Instance instance, const fmi3ValueReference valueReferences[], \
                             size_t nValueReferences, const CType values[], size_t nValues) {   \
        BEGIN("fmi3Set" #Type, MODES_SET);                                                     \
        (void)values;                                                                           \
        (void)nValues;                                                                          \
        return no_such_type(inst, "fmi3Set" #Type, #Type, valueReferences, nValueReferences);  \
    }

UNUSED_GET(Float32, fmi3Float32)
UNUSED_GET(Int8, fmi3Int8)
UNUSED_GET(UInt8, fmi3UInt8)
UNUSED_GET(Int16, fmi3Int16)
UNUSED_GET(UInt16, fmi3UInt16)
UNUSED_GET(UInt32, fmi3UInt32)
UNUSED_GET(Int64, fmi3Int64)
UNUSED_GET(UInt64, fmi3UInt64)
UNUSED_GET(String, fmi3String)
UNUSED_SET(Float32, fmi3Float32)
UNUSED_SET(Int8, fmi3Int8)
UNUSED_SET(UInt8, fmi3UInt8)
UNUSED_SET(Int16, fmi3Int16)
UNUSED_SET(UInt16, fmi3UInt16)
UNUSED_SET(UInt32, fmi3UInt32)
UNUSED_SET(Int64, fmi3Int64)
UNUSED_SET(UInt64, fmi3UInt64)
UNUSED_SET(String, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, size_t valueSizes[], fmi3Binary values[],
                         size_t nValues) {
    BEGIN("fmi3GetBinary", MODE_GET);
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return no_such_type(inst, "fmi3GetBinary", "Binary", valueReferences, nValueReferences);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
    BEGIN("fmi3SetBinary", MODES_SET);
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return no_such_type(inst, "fmi3SetBinary", "Binary", valueReferences, nValueReferences);
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Clock values[]) {
    BEGIN("fmi3GetClock", ALL_MODES);
    (void)values;
    return no_such_type(inst, "fmi3GetClock", "Clock", valueReferences, nValueReferences);
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Clock values[]) {
    BEGIN("fmi3SetClock", ALL_MODES);
    (void)values;
    return no_such_type(inst, "fmi3SetClock", "Clock", valueReferences, nValueReferences);
}

/* ---- variable dependencies ---- */

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance,
                                               fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    BEGIN("fmi3GetNumberOfVariableDependencies", ALL_MODES);
    (void)valueReference;
    (void)nDependencies;
    return (fmi3Status)rt_unsupported(inst, "fmi3GetNumberOfVariableDependencies",
                                      "the dependencies are listed in modelDescription.xml");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    BEGIN("fmi3GetVariableDependencies", ALL_MODES);
    (void)dependent;
    (void)elementIndicesOfDependent;
    (void)independents;
    (void)elementIndicesOfIndependents;
    (void)dependencyKinds;
    (void)nDependencies;
    return (fmi3Status)rt_unsupported(inst, "fmi3GetVariableDependencies",
                                      "the dependencies are listed in modelDescription.xml");
}

/* ---- FMU state ---- */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    BEGIN("fmi3GetFMUState", ALL_MODES & ~MODE_ERROR);
    return (fmi3Status)snapshot_get(inst, (Snapshot **)FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    BEGIN("fmi3SetFMUState", ALL_MODES);
    return (fmi3Status)snapshot_set(inst, (const Snapshot *)FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    BEGIN("fmi3FreeFMUState", ALL_MODES);
    return (fmi3Status)snapshot_free(inst, (Snapshot **)FMUState);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState,
                                      size_t *size) {
    BEGIN("fmi3SerializedFMUStateSize", ALL_MODES);
    (void)FMUState;
    if (!size) return (fmi3Status)rt_error(inst, "fmi3SerializedFMUStateSize: size is NULL");
    *size = snapshot_serialized_size(inst->model);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size) {
    BEGIN("fmi3SerializeFMUState", ALL_MODES);
    return (fmi3Status)snapshot_serialize(inst, (const Snapshot *)FMUState,
                                          (unsigned char *)serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *FMUState) {
    BEGIN("fmi3DeserializeFMUState", ALL_MODES);
    return (fmi3Status)snapshot_deserialize(inst, (const unsigned char *)serializedState, size,
                                            (Snapshot **)FMUState);
}

/* ---- partial derivatives ---- */

static fmi3Status partial_derivatives(Instance *inst, const char *function,
                                      const fmi3ValueReference unknowns[], size_t nUnknowns,
                                      const fmi3ValueReference knowns[], size_t nKnowns,
                                      const fmi3Float64 seed[], size_t nSeed,
                                      fmi3Float64 sensitivity[], size_t nSensitivity,
                                      int adjoint) {
    size_t seeds = adjoint ? nUnknowns : nKnowns, sensitivities = adjoint ? nKnowns : nUnknowns;
    if (nSeed != seeds || nSensitivity != sensitivities)
        return (fmi3Status)rt_error(inst, "%s: %lu seeds and %lu sensitivities given, %lu and "
                                          "%lu expected (all variables are scalars)",
                                    function, (unsigned long)nSeed, (unsigned long)nSensitivity,
                                    (unsigned long)seeds, (unsigned long)sensitivities);
    if (!rt_arrays_given(inst, function, nUnknowns, unknowns, unknowns) ||
        !rt_arrays_given(inst, function, nKnowns, knowns, knowns) ||
        !rt_arrays_given(inst, function, nSeed, seed, seed) ||
        !rt_arrays_given(inst, function, nSensitivity, sensitivity, sensitivity))
        return fmi3Error;
    return (fmi3Status)rt_partial_derivatives(inst, function, unknowns, nUnknowns, knowns,
                                              nKnowns, seed, sensitivity, adjoint);
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[],
                                        size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity) {
    BEGIN("fmi3GetDirectionalDerivative", MODES_DERIVATIVES);
    return partial_derivatives(inst, "fmi3GetDirectionalDerivative", unknowns, nUnknowns, knowns,
                               nKnowns, seed, nSeed, sensitivity, nSensitivity, 0);
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity) {
    BEGIN("fmi3GetAdjointDerivative", MODES_DERIVATIVES);
    return partial_derivatives(inst, "fmi3GetAdjointDerivative", unknowns, nUnknowns, knowns,
                               nKnowns, seed, nSeed, sensitivity, nSensitivity, 1);
}

/* ---- configuration mode and clocks: not supported ---- */

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    BEGIN("fmi3EnterConfigurationMode", ALL_MODES);
    return (fmi3Status)rt_unsupported(inst, "fmi3EnterConfigurationMode",
                                      "the model has no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    BEGIN("fmi3ExitConfigurationMode", ALL_MODES);
    return (fmi3Status)rt_unsupported(inst, "fmi3ExitConfigurationMode",
                                      "the model has no structural parameters");
}

#define NO_CLOCKS(function) \
    BEGIN(function, ALL_MODES); \
    return (fmi3Status)rt_unsupported(inst, function, "the model has no clocks")

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)intervals;
    (void)qualifiers;
    NO_CLOCKS("fmi3GetIntervalDecimal");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance,
                                   const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[],
                                   fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    (void)qualifiers;
    NO_CLOCKS("fmi3GetIntervalFraction");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)shifts;
    NO_CLOCKS("fmi3GetShiftDecimal");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[],
                                fmi3UInt64 resolutions[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    NO_CLOCKS("fmi3GetShiftFraction");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)intervals;
    NO_CLOCKS("fmi3SetIntervalDecimal");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance,
                                   const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    NO_CLOCKS("fmi3SetIntervalFraction");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)shifts;
    NO_CLOCKS("fmi3SetShiftDecimal");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    NO_CLOCKS("fmi3SetShiftFraction");
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference;
    (void)activationTime;
    NO_CLOCKS("fmi3ActivateModelPartition");
}

/* ---- discrete states (there are none) ---- */

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    BEGIN("fmi3EvaluateDiscreteStates",
          MODE_INITIALIZATION | MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_STEP);
    return fmi3OK;
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    BEGIN("fmi3UpdateDiscreteStates", MODE_EVENT);
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (nominalsOfContinuousStatesChanged) *nominalsOfContinuousStatesChanged = fmi3False;
    if (valuesOfContinuousStatesChanged) *valuesOfContinuousStatesChanged = fmi3False;
    if (nextEventTimeDefined) *nextEventTimeDefined = fmi3False;
    if (nextEventTime) *nextEventTime = 0.0;
    return fmi3OK;
}

/* ---- Model Exchange ---- */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    BEGIN("fmi3EnterContinuousTimeMode", MODE_EVENT);
    ME_ONLY("fmi3EnterContinuousTimeMode");
    inst->mode = MODE_CONTINUOUS_TIME;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance,
                                       fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation) {
    BEGIN("fmi3CompletedIntegratorStep", MODE_CONTINUOUS_TIME);
    ME_ONLY("fmi3CompletedIntegratorStep");
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!enterEventMode || !terminateSimulation)
        return (fmi3Status)rt_error(inst, "fmi3CompletedIntegratorStep: NULL output argument");
    *enterEventMode = fmi3False;
    *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    BEGIN("fmi3SetTime", MODE_EVENT | MODE_CONTINUOUS_TIME);
    ME_ONLY("fmi3SetTime");
    return (fmi3Status)rt_set_time(inst, time);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    BEGIN("fmi3SetContinuousStates", MODE_CONTINUOUS_TIME);
    ME_ONLY("fmi3SetContinuousStates");
    if (!rt_arrays_given(inst, "fmi3SetContinuousStates", nContinuousStates, continuousStates,
                      continuousStates))
        return fmi3Error;
    return (fmi3Status)rt_set_states(inst, continuousStates, nContinuousStates);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    BEGIN("fmi3GetContinuousStateDerivatives", MODES_ME_GET);
    ME_ONLY("fmi3GetContinuousStateDerivatives");
    if (!rt_arrays_given(inst, "fmi3GetContinuousStateDerivatives", nContinuousStates, derivatives,
                      derivatives))
        return fmi3Error;
    return (fmi3Status)rt_get_derivatives(inst, derivatives, nContinuousStates);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[],
                                  size_t nEventIndicators) {
    BEGIN("fmi3GetEventIndicators", MODES_ME_GET);
    ME_ONLY("fmi3GetEventIndicators");
    (void)eventIndicators;
    return (fmi3Status)rt_check_count(inst, "fmi3GetEventIndicators", "event indicators",
                                      nEventIndicators, 0);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    BEGIN("fmi3GetContinuousStates", MODES_ME_GET);
    ME_ONLY("fmi3GetContinuousStates");
    if (!rt_arrays_given(inst, "fmi3GetContinuousStates", nContinuousStates, continuousStates,
                      continuousStates))
        return fmi3Error;
    return (fmi3Status)rt_get_states(inst, continuousStates, nContinuousStates);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates) {
    size_t i;
    BEGIN("fmi3GetNominalsOfContinuousStates", MODES_ME_GET | MODE_INSTANTIATED);
    ME_ONLY("fmi3GetNominalsOfContinuousStates");
    if (!rt_arrays_given(inst, "fmi3GetNominalsOfContinuousStates", nContinuousStates, nominals,
                      nominals) ||
        rt_check_count(inst, "fmi3GetNominalsOfContinuousStates", "states", nContinuousStates,
                       (size_t)inst->model->nx))
        return fmi3Error;
    for (i = 0; i < nContinuousStates; i++) nominals[i] = 1.0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    BEGIN("fmi3GetNumberOfEventIndicators", ALL_MODES);
    if (!nEventIndicators)
        return (fmi3Status)rt_error(inst, "fmi3GetNumberOfEventIndicators: NULL argument");
    *nEventIndicators = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    BEGIN("fmi3GetNumberOfContinuousStates", ALL_MODES);
    if (!nContinuousStates)
        return (fmi3Status)rt_error(inst, "fmi3GetNumberOfContinuousStates: NULL argument");
    *nContinuousStates = (size_t)inst->model->nx;
    return fmi3OK;
}

/* ---- Co-Simulation ---- */

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    BEGIN("fmi3EnterStepMode", MODE_EVENT);
    CS_ONLY("fmi3EnterStepMode");
    inst->mode = MODE_STEP;
    return fmi3OK;
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[],
                                    fmi3Float64 values[], size_t nValues) {
    BEGIN("fmi3GetOutputDerivatives", ALL_MODES);
    (void)valueReferences;
    (void)nValueReferences;
    (void)orders;
    (void)values;
    (void)nValues;
    return (fmi3Status)rt_unsupported(inst, "fmi3GetOutputDerivatives",
                                      "maxOutputDerivativeOrder = 0");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    fmi3Status status;
    BEGIN("fmi3DoStep", MODE_STEP);
    CS_ONLY("fmi3DoStep");
    (void)noSetFMUStatePriorToCurrentPoint;
    status = (fmi3Status)rt_do_step(inst, currentCommunicationPoint, communicationStepSize);
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = inst->time;
    return status;
}
