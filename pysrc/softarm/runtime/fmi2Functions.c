/*
 * fmi2Functions.c -- the FMI 2.0 API (Model Exchange and Co-Simulation) on
 * top of the version-independent instance (instance.h, snapshot.h).
 *
 * Compile with instance.c, variables.c, solver.c, snapshot.c and the model's
 * model.c. The function names carry no prefix, as FMI 2.0 requires for
 * binaries (source-code FMUs linked statically may define
 * FMI2_FUNCTION_PREFIX; FMPy's copy of fmi2Functions.h ignores it).
 */
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "instance.h"
#include "snapshot.h"

/* Every function starts with the instance and the modes it may be called in. */
#define BEGIN(function, modes)                            \
    Instance *inst = (Instance *)c;                       \
    if (!inst) return fmi2Error;                          \
    if (!rt_allowed(inst, function, modes)) return fmi2Error

#define ME_ONLY(function) \
    if (!rt_interface_is(inst, function, RT_MODEL_EXCHANGE)) return fmi2Error
#define CS_ONLY(function) \
    if (!rt_interface_is(inst, function, RT_CO_SIMULATION)) return fmi2Error

/* The FMI 2 logger takes a printf format: escape '%' in the message. */
static void log_fmi2(const void *env, const char *instance_name, RtStatus status,
                     const char *category, const char *message) {
    const fmi2CallbackFunctions *f = (const fmi2CallbackFunctions *)env;
    char escaped[2100];
    size_t i = 0, j = 0;
    while (message[i] && j + 2 < sizeof escaped) {
        if (message[i] == '%') escaped[j++] = '%';
        escaped[j++] = message[i++];
    }
    escaped[j] = '\0';
    f->logger(f->componentEnvironment, instance_name, (fmi2Status)status, category, escaped);
}

/* ---- common functions ---- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    BEGIN("fmi2SetDebugLogging", ALL_MODES);
    return (fmi2Status)rt_set_debug_logging(inst, loggingOn, nCategories, categories);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    RtAllocator alloc;
    (void)visible;
    if (!functions || !functions->allocateMemory || !functions->freeMemory) {
        if (functions && functions->logger)
            functions->logger(functions->componentEnvironment, instanceName ? instanceName : "",
                              fmi2Error, "logStatusError",
                              "fmi2Instantiate: allocateMemory and freeMemory are required");
        return NULL;
    }
    if (fmuType != fmi2ModelExchange && fmuType != fmi2CoSimulation) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, instanceName ? instanceName : "",
                              fmi2Error, "logStatusError", "fmi2Instantiate: unknown fmuType");
        return NULL;
    }
    alloc.calloc = functions->allocateMemory;
    alloc.free = functions->freeMemory;
    return rt_instantiate(&MODEL_INFO, instanceName,
                          fmuType == fmi2CoSimulation ? RT_CO_SIMULATION : RT_MODEL_EXCHANGE,
                          fmuGUID, fmuResourceLocation, alloc,
                          functions->logger ? log_fmi2 : NULL, functions, sizeof *functions,
                          loggingOn);
}

void fmi2FreeInstance(fmi2Component c) { rt_free((Instance *)c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined,
                               fmi2Real stopTime) {
    BEGIN("fmi2SetupExperiment", MODE_INSTANTIATED);
    return (fmi2Status)rt_setup_experiment(inst, toleranceDefined, tolerance, startTime,
                                           stopTimeDefined, stopTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    BEGIN("fmi2EnterInitializationMode", MODE_INSTANTIATED);
    return (fmi2Status)rt_enter_initialization(inst);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    BEGIN("fmi2ExitInitializationMode", MODE_INITIALIZATION);
    return (fmi2Status)rt_exit_initialization(
        inst, inst->interface == RT_CO_SIMULATION ? MODE_STEP : MODE_EVENT);
}

fmi2Status fmi2Terminate(fmi2Component c) {
    BEGIN("fmi2Terminate", MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_STEP);
    return (fmi2Status)rt_terminate(inst);
}

fmi2Status fmi2Reset(fmi2Component c) {
    BEGIN("fmi2Reset", ALL_MODES);
    return (fmi2Status)rt_reset(inst);
}

/* ---- getting and setting variable values ---- */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    size_t i;
    BEGIN("fmi2GetReal", MODE_GET);
    if (!rt_arrays_given(inst, "fmi2GetReal", nvr, vr, value)) return fmi2Error;
    for (i = 0; i < nvr; i++)
        if (rt_get(inst, vr[i], MODEL_REAL, &value[i])) return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    size_t i;
    double v;
    BEGIN("fmi2GetInteger", MODE_GET);
    if (!rt_arrays_given(inst, "fmi2GetInteger", nvr, vr, value)) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        if (rt_get(inst, vr[i], MODEL_INTEGER, &v)) return fmi2Error;
        value[i] = (fmi2Integer)v;
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    size_t i;
    double v;
    BEGIN("fmi2GetBoolean", MODE_GET);
    if (!rt_arrays_given(inst, "fmi2GetBoolean", nvr, vr, value)) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        if (rt_get(inst, vr[i], MODEL_BOOLEAN, &v)) return fmi2Error;
        value[i] = v != 0.0 ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    BEGIN("fmi2GetString", MODE_GET);
    (void)value;
    if (nvr == 0) return fmi2OK;
    return (fmi2Status)rt_error(inst, "fmi2GetString: the model has no String variables "
                                      "(value reference %u)",
                                vr ? vr[0] : 0u);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    size_t i;
    BEGIN("fmi2SetReal", MODES_SET);
    if (!rt_arrays_given(inst, "fmi2SetReal", nvr, vr, value)) return fmi2Error;
    for (i = 0; i < nvr; i++)
        if (rt_set(inst, vr[i], MODEL_REAL, value[i])) return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    size_t i;
    BEGIN("fmi2SetInteger", MODES_SET);
    if (!rt_arrays_given(inst, "fmi2SetInteger", nvr, vr, value)) return fmi2Error;
    for (i = 0; i < nvr; i++)
        if (rt_set(inst, vr[i], MODEL_INTEGER, (double)value[i])) return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    size_t i;
    BEGIN("fmi2SetBoolean", MODES_SET);
    if (!rt_arrays_given(inst, "fmi2SetBoolean", nvr, vr, value)) return fmi2Error;
    for (i = 0; i < nvr; i++)
        if (rt_set(inst, vr[i], MODEL_BOOLEAN, value[i] ? 1.0 : 0.0)) return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    BEGIN("fmi2SetString", MODES_SET);
    (void)value;
    if (nvr == 0) return fmi2OK;
    return (fmi2Status)rt_error(inst, "fmi2SetString: the model has no String variables "
                                      "(value reference %u)",
                                vr ? vr[0] : 0u);
}

/* ---- FMU state ---- */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    BEGIN("fmi2GetFMUstate", ALL_MODES & ~MODE_ERROR);
    return (fmi2Status)snapshot_get(inst, (Snapshot **)FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    BEGIN("fmi2SetFMUstate", ALL_MODES);
    return (fmi2Status)snapshot_set(inst, (const Snapshot *)FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    BEGIN("fmi2FreeFMUstate", ALL_MODES);
    return (fmi2Status)snapshot_free(inst, (Snapshot **)FMUstate);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    BEGIN("fmi2SerializedFMUstateSize", ALL_MODES);
    (void)FMUstate;
    if (!size) return (fmi2Status)rt_error(inst, "fmi2SerializedFMUstateSize: size is NULL");
    *size = snapshot_serialized_size(inst->model);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size) {
    BEGIN("fmi2SerializeFMUstate", ALL_MODES);
    return (fmi2Status)snapshot_serialize(inst, (const Snapshot *)FMUstate,
                                          (unsigned char *)serializedState, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    BEGIN("fmi2DeSerializeFMUstate", ALL_MODES);
    return (fmi2Status)snapshot_deserialize(inst, (const unsigned char *)serializedState, size,
                                            (Snapshot **)FMUstate);
}

/* ---- directional derivatives ---- */

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    BEGIN("fmi2GetDirectionalDerivative", MODES_DERIVATIVES);
    if (!rt_arrays_given(inst, "fmi2GetDirectionalDerivative", nUnknown, vUnknown_ref, dvUnknown) ||
        !rt_arrays_given(inst, "fmi2GetDirectionalDerivative", nKnown, vKnown_ref, dvKnown))
        return fmi2Error;
    return (fmi2Status)rt_partial_derivatives(inst, "fmi2GetDirectionalDerivative", vUnknown_ref,
                                              nUnknown, vKnown_ref, nKnown, dvKnown, dvUnknown, 0);
}

/* ---- Model Exchange ---- */

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    BEGIN("fmi2EnterEventMode", MODE_EVENT | MODE_CONTINUOUS_TIME);
    ME_ONLY("fmi2EnterEventMode");
    inst->mode = MODE_EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo) {
    BEGIN("fmi2NewDiscreteStates", MODE_EVENT);
    ME_ONLY("fmi2NewDiscreteStates");
    if (!eventInfo) return (fmi2Status)rt_error(inst, "fmi2NewDiscreteStates: eventInfo is NULL");
    /* The model has no discrete states and no events. */
    eventInfo->newDiscreteStatesNeeded = fmi2False;
    eventInfo->terminateSimulation = fmi2False;
    eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    eventInfo->valuesOfContinuousStatesChanged = fmi2False;
    eventInfo->nextEventTimeDefined = fmi2False;
    eventInfo->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    BEGIN("fmi2EnterContinuousTimeMode", MODE_EVENT);
    ME_ONLY("fmi2EnterContinuousTimeMode");
    inst->mode = MODE_CONTINUOUS_TIME;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode,
                                       fmi2Boolean *terminateSimulation) {
    BEGIN("fmi2CompletedIntegratorStep", MODE_CONTINUOUS_TIME);
    ME_ONLY("fmi2CompletedIntegratorStep");
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!enterEventMode || !terminateSimulation)
        return (fmi2Status)rt_error(inst, "fmi2CompletedIntegratorStep: NULL output argument");
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    BEGIN("fmi2SetTime", MODE_EVENT | MODE_CONTINUOUS_TIME);
    ME_ONLY("fmi2SetTime");
    return (fmi2Status)rt_set_time(inst, time);
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    BEGIN("fmi2SetContinuousStates", MODE_CONTINUOUS_TIME);
    ME_ONLY("fmi2SetContinuousStates");
    if (!rt_arrays_given(inst, "fmi2SetContinuousStates", nx, x, x)) return fmi2Error;
    return (fmi2Status)rt_set_states(inst, x, nx);
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    BEGIN("fmi2GetDerivatives", MODES_ME_GET);
    ME_ONLY("fmi2GetDerivatives");
    if (!rt_arrays_given(inst, "fmi2GetDerivatives", nx, derivatives, derivatives)) return fmi2Error;
    return (fmi2Status)rt_get_derivatives(inst, derivatives, nx);
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    BEGIN("fmi2GetEventIndicators", MODES_ME_GET);
    ME_ONLY("fmi2GetEventIndicators");
    (void)eventIndicators;
    return (fmi2Status)rt_check_count(inst, "fmi2GetEventIndicators", "event indicators", ni, 0);
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    BEGIN("fmi2GetContinuousStates", MODES_ME_GET);
    ME_ONLY("fmi2GetContinuousStates");
    if (!rt_arrays_given(inst, "fmi2GetContinuousStates", nx, x, x)) return fmi2Error;
    return (fmi2Status)rt_get_states(inst, x, nx);
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    size_t i;
    BEGIN("fmi2GetNominalsOfContinuousStates", MODES_ME_GET | MODE_INSTANTIATED);
    ME_ONLY("fmi2GetNominalsOfContinuousStates");
    if (!rt_arrays_given(inst, "fmi2GetNominalsOfContinuousStates", nx, x_nominal, x_nominal) ||
        rt_check_count(inst, "fmi2GetNominalsOfContinuousStates", "states", nx,
                       (size_t)inst->model->nx))
        return fmi2Error;
    for (i = 0; i < nx; i++) x_nominal[i] = 1.0;
    return fmi2OK;
}

/* ---- Co-Simulation ---- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    BEGIN("fmi2SetRealInputDerivatives", ALL_MODES);
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return (fmi2Status)rt_unsupported(inst, "fmi2SetRealInputDerivatives",
                                      "inputs are held constant over a step "
                                      "(canInterpolateInputs = false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    BEGIN("fmi2GetRealOutputDerivatives", ALL_MODES);
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return (fmi2Status)rt_unsupported(inst, "fmi2GetRealOutputDerivatives",
                                      "maxOutputDerivativeOrder = 0");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    BEGIN("fmi2DoStep", MODE_STEP);
    CS_ONLY("fmi2DoStep");
    (void)noSetFMUStatePriorToCurrentPoint;
    return (fmi2Status)rt_do_step(inst, currentCommunicationPoint, communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    BEGIN("fmi2CancelStep", ALL_MODES);
    return (fmi2Status)rt_unsupported(inst, "fmi2CancelStep",
                                      "fmi2DoStep never returns fmi2Pending");
}

/* Status queries: only the last successful time and "terminated" exist for
 * a synchronous FMU; the others are answered with fmi2Discard. */
static fmi2Status no_status(Instance *inst, const char *function) {
    rt_log(inst, RT_DISCARD, LOG_STATUS_DISCARD,
           "%s: this status is not available (fmi2DoStep is synchronous)", function);
    return fmi2Discard;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    BEGIN("fmi2GetStatus", MODE_STEP | MODE_TERMINATED | MODE_ERROR);
    CS_ONLY("fmi2GetStatus");
    (void)s;
    (void)value;
    return no_status(inst, "fmi2GetStatus");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    BEGIN("fmi2GetRealStatus", MODE_STEP | MODE_TERMINATED | MODE_ERROR);
    CS_ONLY("fmi2GetRealStatus");
    if (s != fmi2LastSuccessfulTime || !value) return no_status(inst, "fmi2GetRealStatus");
    *value = inst->time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    BEGIN("fmi2GetIntegerStatus", MODE_STEP | MODE_TERMINATED | MODE_ERROR);
    CS_ONLY("fmi2GetIntegerStatus");
    (void)s;
    (void)value;
    return no_status(inst, "fmi2GetIntegerStatus");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    BEGIN("fmi2GetBooleanStatus", MODE_STEP | MODE_TERMINATED | MODE_ERROR);
    CS_ONLY("fmi2GetBooleanStatus");
    if (s != fmi2Terminated || !value) return no_status(inst, "fmi2GetBooleanStatus");
    *value = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    BEGIN("fmi2GetStringStatus", MODE_STEP | MODE_TERMINATED | MODE_ERROR);
    CS_ONLY("fmi2GetStringStatus");
    (void)s;
    (void)value;
    return no_status(inst, "fmi2GetStringStatus");
}
