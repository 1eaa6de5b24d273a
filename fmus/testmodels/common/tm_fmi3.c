/* tm_fmi3.c -- the FMI 3.0 functions (Model Exchange and Co-Simulation) of a test model, on tm_core.c. */
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "tm.h"

#define ANY 0xFFFFu
#define LIVE (TM_M(TM_INSTANTIATED) | TM_M(TM_INIT) | TM_M(TM_EVENT) | TM_M(TM_CONT) | TM_M(TM_STEP))
#define KIND_ONLY(k, fn)                                                                          \
    if (c->kind != (k)) {                                                                            \
        tm_log(c, TM_ERROR, "logStatusError", "%s is not a function of this interface type", fn);    \
        return fmi3Error;                                                                            \
    }
#define GET(fn, modes)                          \
    TmInstance *c = (TmInstance *)instance;     \
    if (!c) return fmi3Error;                   \
    if (!tm_in(c, fn, modes)) return fmi3Error
#define UNSUPPORTED(fn)     \
    GET(fn, ANY);           \
    return unsupported(c, fn)

typedef void (*Log3)(fmi3InstanceEnvironment, fmi3Status, fmi3String, fmi3String);

void tm_emit(TmInstance *c, TmStatus status, const char *category, const char *message) {
    Log3 log = (Log3)c->logger;
    if (log) log(c->env, (fmi3Status)status, category, message);
}

static fmi3Status unsupported(TmInstance *c, const char *fn) {
    tm_log(c, TM_ERROR, "logStatusError", "%s is not supported by %s", fn, TM_MODEL_NAME);
    return fmi3Error;
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t n, const fmi3String categories[]) {
    GET("fmi3SetDebugLogging", ANY);
    (void)n;
    (void)categories;
    c->logging = loggingOn;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage) {
    (void)resourcePath;
    (void)visible;
    return tm_new(instanceName, instantiationToken, TM_ME, 3, loggingOn, instanceEnvironment, (void (*)(void))logMessage);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    TmInstance *c;
    (void)resourcePath;
    (void)visible;
    (void)eventModeUsed; /* hasEventMode="false": events are handled inside doStep */
    (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    c = tm_new(instanceName, instantiationToken, TM_CS, 3, loggingOn, instanceEnvironment, (void (*)(void))logMessage);
    if (c) c->early_return_allowed = earlyReturnAllowed;
    return c;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)instanceEnvironment; (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError", "Scheduled Execution is not supported");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) { tm_free((TmInstance *)instance); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    GET("fmi3EnterInitializationMode", TM_M(TM_INSTANTIATED));
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    return (fmi3Status)tm_enter_init(c, startTime);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    GET("fmi3ExitInitializationMode", TM_M(TM_INIT));
    return (fmi3Status)tm_exit_init(c);
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    GET("fmi3EnterEventMode", TM_M(TM_EVENT) | TM_M(TM_CONT));
    KIND_ONLY(TM_ME, "fmi3EnterEventMode"); /* CS: hasEventMode="false" */
    c->mode = TM_EVENT;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    GET("fmi3Terminate", TM_M(TM_EVENT) | TM_M(TM_CONT) | TM_M(TM_STEP));
    c->mode = TM_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    GET("fmi3Reset", ANY);
    tm_reset(c);
    return fmi3OK;
}

#define GETTER(Name, api, ctype)                                                                             \
    fmi3Status fmi3Get##Name(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, ctype values[], \
                             size_t nValues) {                                                               \
        GET("fmi3Get" #Name, ANY);                                                                           \
        return (fmi3Status)tm_get(c, vr, nvr, api, (void *)values, nValues);                                 \
    }                                                                                                        \
    fmi3Status fmi3Set##Name(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,                \
                             const ctype values[], size_t nValues) {                                         \
        GET("fmi3Set" #Name, LIVE);                                                                          \
        return (fmi3Status)tm_set(c, vr, nvr, api, (const void *)values, nValues);                           \
    }

GETTER(Float32, TM_F32, fmi3Float32)
GETTER(Float64, TM_F64, fmi3Float64)
GETTER(Int8, TM_I8, fmi3Int8)
GETTER(UInt8, TM_U8, fmi3UInt8)
GETTER(Int16, TM_I16, fmi3Int16)
GETTER(UInt16, TM_U16, fmi3UInt16)
GETTER(Int32, TM_I32, fmi3Int32)
GETTER(UInt32, TM_U32, fmi3UInt32)
GETTER(Int64, TM_I64, fmi3Int64)
GETTER(UInt64, TM_U64, fmi3UInt64)
GETTER(Boolean, TM_BOOL, fmi3Boolean)
GETTER(String, TM_STR, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, size_t sizes[],
                         fmi3Binary values[], size_t nValues) {
    (void)vr; (void)nvr; (void)sizes; (void)values; (void)nValues;
    UNSUPPORTED("fmi3GetBinary");
}
fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const size_t sizes[],
                         const fmi3Binary values[], size_t nValues) {
    (void)vr; (void)nvr; (void)sizes; (void)values; (void)nValues;
    UNSUPPORTED("fmi3SetBinary");
}
fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    (void)vr; (void)nvr; (void)values;
    UNSUPPORTED("fmi3GetClock");
}
fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
    (void)vr; (void)nvr; (void)values;
    UNSUPPORTED("fmi3SetClock");
}
fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference vr, size_t *n) {
    (void)vr; (void)n;
    UNSUPPORTED("fmi3GetNumberOfVariableDependencies");
}
fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
    (void)dependencyKinds; (void)nDependencies;
    UNSUPPORTED("fmi3GetVariableDependencies");
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *state) {
    GET("fmi3GetFMUState", ANY);
    *state = tm_state_get(c, *state);
    return *state ? fmi3OK : fmi3Error;
}
fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState state) {
    GET("fmi3SetFMUState", ANY);
    if (!state) return fmi3Error;
    tm_state_set(c, state);
    return fmi3OK;
}
fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *state) {
    GET("fmi3FreeFMUState", ANY);
    if (state) {
        free(*state);
        *state = NULL;
    }
    return fmi3OK;
}
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState state, size_t *size) {
    GET("fmi3SerializedFMUStateSize", ANY);
    (void)state;
    *size = tm_state_size();
    return fmi3OK;
}
fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState state, fmi3Byte bytes[], size_t size) {
    GET("fmi3SerializeFMUState", ANY);
    if (!state || size != tm_state_size()) return fmi3Error;
    memcpy(bytes, state, size);
    return fmi3OK;
}
fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte bytes[], size_t size, fmi3FMUState *state) {
    GET("fmi3DeserializeFMUState", ANY);
    if (size != tm_state_size()) {
        tm_log(c, TM_ERROR, "logStatusError", "serialized state has %zu bytes, expected %zu", size, tm_state_size());
        return fmi3Error;
    }
    *state = malloc(size);
    if (!*state) return fmi3Error;
    memcpy(*state, bytes, size);
    return fmi3OK;
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    UNSUPPORTED("fmi3GetDirectionalDerivative");
}
fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    UNSUPPORTED("fmi3GetAdjointDerivative");
}
fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) { UNSUPPORTED("fmi3EnterConfigurationMode"); }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) { UNSUPPORTED("fmi3ExitConfigurationMode"); }
fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    (void)vr; (void)nvr; (void)intervals; (void)qualifiers;
    UNSUPPORTED("fmi3GetIntervalDecimal");
}
fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions; (void)qualifiers;
    UNSUPPORTED("fmi3GetIntervalFraction");
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 shifts[]) {
    (void)vr; (void)nvr; (void)shifts;
    UNSUPPORTED("fmi3GetShiftDecimal");
}
fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    UNSUPPORTED("fmi3GetShiftFraction");
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[]) {
    (void)vr; (void)nvr; (void)intervals;
    UNSUPPORTED("fmi3SetIntervalDecimal");
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    UNSUPPORTED("fmi3SetIntervalFraction");
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[]) {
    (void)vr; (void)nvr; (void)shifts;
    UNSUPPORTED("fmi3SetShiftDecimal");
}
fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    UNSUPPORTED("fmi3SetShiftFraction");
}
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    GET("fmi3EvaluateDiscreteStates", ANY);
    return fmi3OK;
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    GET("fmi3UpdateDiscreteStates", TM_M(TM_EVENT));
    c->values_changed = c->nominals_changed = false;
    tm_model_event_update(c);
    *discreteStatesNeedUpdate = fmi3False;
    *terminateSimulation = c->terminate;
    *nominalsOfContinuousStatesChanged = c->nominals_changed;
    *valuesOfContinuousStatesChanged = c->values_changed;
    *nextEventTimeDefined = c->next_event_defined;
    *nextEventTime = c->next_event_time;
    return fmi3OK;
}

/* -- Model Exchange ------------------------------------------------------------------------------ */
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    GET("fmi3EnterContinuousTimeMode", TM_M(TM_EVENT));
    KIND_ONLY(TM_ME, "fmi3EnterContinuousTimeMode");
    c->mode = TM_CONT;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    GET("fmi3CompletedIntegratorStep", TM_M(TM_CONT));
    KIND_ONLY(TM_ME, "fmi3CompletedIntegratorStep");
    (void)noSetFMUStatePriorToCurrentPoint;
    *enterEventMode = tm_model_step_completed(c);
    *terminateSimulation = c->terminate;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    GET("fmi3SetTime", TM_M(TM_EVENT) | TM_M(TM_CONT));
    KIND_ONLY(TM_ME, "fmi3SetTime");
    c->time = time;
    return fmi3OK;
}

static fmi3Status check_n(TmInstance *c, const char *fn, size_t n, size_t expected) {
    if (n == expected) return fmi3OK;
    tm_log(c, TM_ERROR, "logStatusError", "%s: %zu values, the model has %zu", fn, n, expected);
    return fmi3Error;
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 x[], size_t nx) {
    GET("fmi3SetContinuousStates", TM_M(TM_CONT) | TM_M(TM_EVENT));
    KIND_ONLY(TM_ME, "fmi3SetContinuousStates");
    if (check_n(c, "fmi3SetContinuousStates", nx, TM_NX) != fmi3OK) return fmi3Error;
    if (nx) tm_model_set_x(c, x);
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 dx[], size_t nx) {
    GET("fmi3GetContinuousStateDerivatives", LIVE);
    if (check_n(c, "fmi3GetContinuousStateDerivatives", nx, TM_NX) != fmi3OK) return fmi3Error;
    tm_model_calculate(c);
    if (nx) tm_model_get_dx(c, dx);
    return fmi3OK;
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 z[], size_t nz) {
    GET("fmi3GetEventIndicators", LIVE);
    if (check_n(c, "fmi3GetEventIndicators", nz, TM_NZ) != fmi3OK) return fmi3Error;
    tm_model_calculate(c);
    if (nz) tm_model_get_z(c, z);
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t nx) {
    GET("fmi3GetContinuousStates", LIVE);
    if (check_n(c, "fmi3GetContinuousStates", nx, TM_NX) != fmi3OK) return fmi3Error;
    if (nx) tm_model_get_x(c, x);
    return fmi3OK;
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nx) {
    size_t i;
    GET("fmi3GetNominalsOfContinuousStates", LIVE);
    if (check_n(c, "fmi3GetNominalsOfContinuousStates", nx, TM_NX) != fmi3OK) return fmi3Error;
    for (i = 0; i < nx; i++) nominals[i] = 1.0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *n) {
    GET("fmi3GetNumberOfEventIndicators", ANY);
    *n = TM_NZ;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *n) {
    GET("fmi3GetNumberOfContinuousStates", ANY);
    *n = TM_NX;
    return fmi3OK;
}

/* -- Co-Simulation ------------------------------------------------------------------------------- */
fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    GET("fmi3EnterStepMode", TM_M(TM_EVENT) | TM_M(TM_STEP));
    KIND_ONLY(TM_CS, "fmi3EnterStepMode");
    c->mode = TM_STEP;
    return fmi3OK;
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
    (void)vr; (void)nvr; (void)orders; (void)values; (void)nValues;
    UNSUPPORTED("fmi3GetOutputDerivatives");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime) {
    TmStatus s;
    GET("fmi3DoStep", TM_M(TM_STEP));
    KIND_ONLY(TM_CS, "fmi3DoStep");
    (void)noSetFMUStatePriorToCurrentPoint;
    s = tm_do_step(c, currentCommunicationPoint, communicationStepSize);
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = c->cs_terminated;
    /* a model that stops inside the step returns early only if the importer allows it; otherwise it
     * reports terminateSimulation at the step's end with its state frozen at the stop time */
    *earlyReturn = c->cs_terminated && c->early_return_allowed &&
                   c->last_successful_time < currentCommunicationPoint + communicationStepSize;
    *lastSuccessfulTime = c->last_successful_time;
    return (fmi3Status)s;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference; (void)activationTime;
    UNSUPPORTED("fmi3ActivateModelPartition");
}
