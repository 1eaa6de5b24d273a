/* fmi3.c -- thin FMI 3.0 wrapper (Model Exchange and Co-Simulation) around instance.c.
 * Every model in fmus/ is built with this file for FMI 3; the model itself is in model.c. */
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "instance.h"

#define ALL_MODES 0xFFFFu
#define RUNNING (QF_M(QF_INSTANTIATED) | QF_M(QF_INIT) | QF_M(QF_EVENT) | QF_M(QF_CONTINUOUS) | QF_M(QF_STEP))
#define AFTER_INIT (QF_M(QF_EVENT) | QF_M(QF_CONTINUOUS) | QF_M(QF_STEP) | QF_M(QF_TERMINATED) | QF_M(QF_FAILED))

#define INSTANCE(fn, allowed)                                   \
    QfInstance *c = (QfInstance *)instance;                     \
    if (!c) return fmi3Error;                                   \
    if (qf_check_mode(c, fn, (allowed)) != QF_OK) return fmi3Error

typedef struct {
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
} Env3;

static void forward_log3(void *p, const char *name, int status, const char *category, const char *message) {
    const Env3 *e = (const Env3 *)p;
    (void)name;
    if (e && e->log) e->log(e->env, (fmi3Status)status, category, message);
}

static fmi3Status unsupported(QfInstance *c, const char *fn) {
    qf_log(c, QF_ERROR, "logStatusError", "%s is not supported by this FMU", fn);
    return fmi3Error;
}

static QfInstance *instantiate(fmi3String name, fmi3String token, int is_cs, fmi3Boolean loggingOn,
                               fmi3InstanceEnvironment env, fmi3LogMessageCallback log) {
    Env3 *e = (Env3 *)calloc(1, sizeof(Env3));
    QfInstance *c;
    if (!e) return NULL;
    e->env = env;
    e->log = log;
    c = qf_new(name, token, is_cs, loggingOn ? 1 : 0, forward_log3, e);
    if (!c) {
        free(e);
        return NULL;
    }
    c->wrapper_env = e;
    return c;
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    INSTANCE("fmi3SetDebugLogging", ALL_MODES);
    (void)nCategories;
    (void)categories;
    c->logging_on = loggingOn ? 1 : 0;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)resourcePath;
    (void)visible;
    return instantiate(instanceName, instantiationToken, 0, loggingOn, instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)resourcePath; (void)visible; (void)eventModeUsed; (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables; (void)nRequiredIntermediateVariables; (void)intermediateUpdate;
    return instantiate(instanceName, instantiationToken, 1, loggingOn, instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                               "Scheduled Execution is not supported by this FMU");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    QfInstance *c = (QfInstance *)instance;
    if (!c) return;
    free(c->wrapper_env);
    qf_free(c);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    INSTANCE("fmi3EnterInitializationMode", QF_M(QF_INSTANTIATED));
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    return (fmi3Status)qf_enter_init(c, startTime);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    INSTANCE("fmi3ExitInitializationMode", QF_M(QF_INIT));
    return (fmi3Status)qf_exit_init(c);
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    INSTANCE("fmi3EnterEventMode", QF_M(QF_EVENT) | QF_M(QF_CONTINUOUS));
    c->mode = QF_EVENT;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    INSTANCE("fmi3Terminate", QF_M(QF_EVENT) | QF_M(QF_CONTINUOUS) | QF_M(QF_STEP) | QF_M(QF_FAILED));
    return (fmi3Status)qf_terminate(c);
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    INSTANCE("fmi3Reset", ALL_MODES);
    return (fmi3Status)qf_reset(c);
}

/* -- values ------------------------------------------------------------------------------ */
/* The table entries of FMI 3 variables vr[0..n) when the model declares arrays (ModelInfo.n_fmi3),
 * into *idx (malloc'ed; the caller frees it). */
static int expand(QfInstance *c, const fmi3ValueReference vr[], size_t n, size_t nValues, unsigned **idx) {
    const ModelInfo *m = c->info;
    size_t i, k = 0, total = 0;
    unsigned j;
    for (i = 0; i < n; i++) {
        if (vr[i] >= m->n_fmi3) {
            qf_log(c, QF_ERROR, "logStatusError", "unknown value reference %u", vr[i]);
            return QF_ERROR;
        }
        total += m->fmi3_count[vr[i]];
    }
    if (total != nValues) {
        qf_log(c, QF_ERROR, "logStatusError", "nValues is %u, the variables have %u values", (unsigned)nValues,
               (unsigned)total);
        return QF_ERROR;
    }
    *idx = (unsigned *)malloc((total ? total : 1) * sizeof(unsigned));
    if (!*idx) return QF_ERROR;
    for (i = 0; i < n; i++)
        for (j = 0; j < m->fmi3_count[vr[i]]; j++) (*idx)[k++] = m->fmi3_first[vr[i]] + j;
    return QF_OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          fmi3Float64 values[], size_t nValues) {
    unsigned *idx;
    int status;
    INSTANCE("fmi3GetFloat64", ALL_MODES);
    if (c->info->n_fmi3) {
        if (expand(c, valueReferences, nValueReferences, nValues, &idx) != QF_OK) return fmi3Error;
        status = qf_get(c, idx, nValues, values);
        free(idx);
        return (fmi3Status)status;
    }
    if (nValues != nValueReferences) return unsupported(c, "fmi3GetFloat64 with nValues != nValueReferences (no arrays)");
    return (fmi3Status)qf_get(c, valueReferences, nValueReferences, values);
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          const fmi3Float64 values[], size_t nValues) {
    unsigned *idx;
    int status;
    INSTANCE("fmi3SetFloat64", RUNNING);
    if (c->info->n_fmi3) {
        if (expand(c, valueReferences, nValueReferences, nValues, &idx) != QF_OK) return fmi3Error;
        status = qf_set(c, idx, nValues, values);
        free(idx);
        return (fmi3Status)status;
    }
    if (nValues != nValueReferences) return unsupported(c, "fmi3SetFloat64 with nValues != nValueReferences (no arrays)");
    return (fmi3Status)qf_set(c, valueReferences, nValueReferences, values);
}

#define NO_VARIABLES(fn, type, qual)                                                                    \
    fmi3Status fn(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, \
                  qual type values[], size_t nValues) {                                                 \
        INSTANCE(#fn, ALL_MODES);                                                                      \
        (void)valueReferences; (void)values; (void)nValues;                                            \
        return nValueReferences == 0 ? fmi3OK : unsupported(c, #fn " (the model has only Float64 variables)"); \
    }
NO_VARIABLES(fmi3GetFloat32, fmi3Float32, )
NO_VARIABLES(fmi3GetInt8, fmi3Int8, )
NO_VARIABLES(fmi3GetUInt8, fmi3UInt8, )
NO_VARIABLES(fmi3GetInt16, fmi3Int16, )
NO_VARIABLES(fmi3GetUInt16, fmi3UInt16, )
NO_VARIABLES(fmi3GetInt32, fmi3Int32, )
NO_VARIABLES(fmi3GetUInt32, fmi3UInt32, )
NO_VARIABLES(fmi3GetInt64, fmi3Int64, )
NO_VARIABLES(fmi3GetUInt64, fmi3UInt64, )
NO_VARIABLES(fmi3GetBoolean, fmi3Boolean, )
NO_VARIABLES(fmi3GetString, fmi3String, )
NO_VARIABLES(fmi3SetFloat32, fmi3Float32, const)
NO_VARIABLES(fmi3SetInt8, fmi3Int8, const)
NO_VARIABLES(fmi3SetUInt8, fmi3UInt8, const)
NO_VARIABLES(fmi3SetInt16, fmi3Int16, const)
NO_VARIABLES(fmi3SetUInt16, fmi3UInt16, const)
NO_VARIABLES(fmi3SetInt32, fmi3Int32, const)
NO_VARIABLES(fmi3SetUInt32, fmi3UInt32, const)
NO_VARIABLES(fmi3SetInt64, fmi3Int64, const)
NO_VARIABLES(fmi3SetUInt64, fmi3UInt64, const)
NO_VARIABLES(fmi3SetBoolean, fmi3Boolean, const)
NO_VARIABLES(fmi3SetString, fmi3String, const)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    INSTANCE("fmi3GetBinary", ALL_MODES);
    (void)valueReferences; (void)valueSizes; (void)values; (void)nValues;
    return nValueReferences == 0 ? fmi3OK : unsupported(c, "fmi3GetBinary");
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    INSTANCE("fmi3SetBinary", ALL_MODES);
    (void)valueReferences; (void)valueSizes; (void)values; (void)nValues;
    return nValueReferences == 0 ? fmi3OK : unsupported(c, "fmi3SetBinary");
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Clock values[]) {
    INSTANCE("fmi3GetClock", ALL_MODES);
    (void)valueReferences; (void)values;
    return nValueReferences == 0 ? fmi3OK : unsupported(c, "fmi3GetClock");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Clock values[]) {
    INSTANCE("fmi3SetClock", ALL_MODES);
    (void)valueReferences; (void)values;
    return nValueReferences == 0 ? fmi3OK : unsupported(c, "fmi3SetClock");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    INSTANCE("fmi3GetNumberOfVariableDependencies", ALL_MODES);
    (void)valueReference; (void)nDependencies;
    return unsupported(c, "fmi3GetNumberOfVariableDependencies (see ModelStructure)");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    INSTANCE("fmi3GetVariableDependencies", ALL_MODES);
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
    (void)dependencyKinds; (void)nDependencies;
    return unsupported(c, "fmi3GetVariableDependencies (see ModelStructure)");
}

/* -- FMU state --------------------------------------------------------------------------- */
fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    INSTANCE("fmi3GetFMUState", ALL_MODES);
    if (!FMUState) return fmi3Error;
    qf_state_free(*FMUState);
    *FMUState = qf_state_get(c);
    return *FMUState ? fmi3OK : fmi3Error;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    INSTANCE("fmi3SetFMUState", ALL_MODES);
    return (fmi3Status)qf_state_set(c, FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    INSTANCE("fmi3FreeFMUState", ALL_MODES);
    if (FMUState) {
        qf_state_free(*FMUState);
        *FMUState = NULL;
    }
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    INSTANCE("fmi3SerializedFMUStateSize", ALL_MODES);
    (void)FMUState;
    *size = qf_state_size(c);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size) {
    INSTANCE("fmi3SerializeFMUState", ALL_MODES);
    return (fmi3Status)qf_state_serialize(c, FMUState, (char *)serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    void *s;
    INSTANCE("fmi3DeserializeFMUState", ALL_MODES);
    s = qf_state_deserialize(c, (const char *)serializedState, size);
    if (!s) return fmi3Error;
    qf_state_free(*FMUState);
    *FMUState = s;
    return fmi3OK;
}

/* -- derivatives ------------------------------------------------------------------------- */
fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    INSTANCE("fmi3GetDirectionalDerivative", ALL_MODES);
    if (!c->info->directional) return unsupported(c, "fmi3GetDirectionalDerivative");
    if (nSeed != nKnowns || nSensitivity != nUnknowns) { /* every variable of the model is a scalar */
        qf_log(c, QF_ERROR, "logStatusError", "fmi3GetDirectionalDerivative: nSeed = %u and nSensitivity = %u must equal "
               "nKnowns = %u and nUnknowns = %u (scalar variables)", (unsigned)nSeed, (unsigned)nSensitivity,
               (unsigned)nKnowns, (unsigned)nUnknowns);
        return fmi3Error;
    }
    return (fmi3Status)qf_directional(c, unknowns, nUnknowns, knowns, nKnowns, seed, sensitivity);
}

/* -- not provided ------------------------------------------------------------------------ */
fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    INSTANCE("fmi3GetAdjointDerivative", ALL_MODES);
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
    (void)sensitivity; (void)nSensitivity;
    return unsupported(c, "fmi3GetAdjointDerivative");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    INSTANCE("fmi3EnterConfigurationMode", ALL_MODES);
    return unsupported(c, "fmi3EnterConfigurationMode (no structural parameters)");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    INSTANCE("fmi3ExitConfigurationMode", ALL_MODES);
    return unsupported(c, "fmi3ExitConfigurationMode (no structural parameters)");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[]) {
    INSTANCE("fmi3GetIntervalDecimal", ALL_MODES);
    (void)valueReferences; (void)nValueReferences; (void)intervals; (void)qualifiers;
    return unsupported(c, "fmi3GetIntervalDecimal (no clocks)");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    INSTANCE("fmi3GetIntervalFraction", ALL_MODES);
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions; (void)qualifiers;
    return unsupported(c, "fmi3GetIntervalFraction (no clocks)");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[]) {
    INSTANCE("fmi3GetShiftDecimal", ALL_MODES);
    (void)valueReferences; (void)nValueReferences; (void)shifts;
    return unsupported(c, "fmi3GetShiftDecimal (no clocks)");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    INSTANCE("fmi3GetShiftFraction", ALL_MODES);
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    return unsupported(c, "fmi3GetShiftFraction (no clocks)");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[]) {
    INSTANCE("fmi3SetIntervalDecimal", ALL_MODES);
    (void)valueReferences; (void)nValueReferences; (void)intervals;
    return unsupported(c, "fmi3SetIntervalDecimal (no clocks)");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[]) {
    INSTANCE("fmi3SetIntervalFraction", ALL_MODES);
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    return unsupported(c, "fmi3SetIntervalFraction (no clocks)");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[]) {
    INSTANCE("fmi3SetShiftDecimal", ALL_MODES);
    (void)valueReferences; (void)nValueReferences; (void)shifts;
    return unsupported(c, "fmi3SetShiftDecimal (no clocks)");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[]) {
    INSTANCE("fmi3SetShiftFraction", ALL_MODES);
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    return unsupported(c, "fmi3SetShiftFraction (no clocks)");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    INSTANCE("fmi3EvaluateDiscreteStates", ALL_MODES);
    return fmi3OK; /* no discrete states */
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    INSTANCE("fmi3UpdateDiscreteStates", QF_M(QF_EVENT) | QF_M(QF_STEP));
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (nominalsOfContinuousStatesChanged) *nominalsOfContinuousStatesChanged = fmi3False;
    if (valuesOfContinuousStatesChanged) *valuesOfContinuousStatesChanged = fmi3False;
    if (nextEventTimeDefined) *nextEventTimeDefined = fmi3False;
    if (nextEventTime) *nextEventTime = 0.0;
    return fmi3OK;
}

/* -- Model Exchange ---------------------------------------------------------------------- */
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    INSTANCE("fmi3EnterContinuousTimeMode", QF_M(QF_EVENT));
    c->mode = QF_CONTINUOUS;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    INSTANCE("fmi3CompletedIntegratorStep", QF_M(QF_CONTINUOUS));
    (void)noSetFMUStatePriorToCurrentPoint;
    *enterEventMode = fmi3False;
    *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    INSTANCE("fmi3SetTime", QF_M(QF_EVENT) | QF_M(QF_CONTINUOUS));
    return (fmi3Status)qf_set_time(c, time);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    INSTANCE("fmi3SetContinuousStates", QF_M(QF_EVENT) | QF_M(QF_CONTINUOUS));
    return (fmi3Status)qf_set_states(c, continuousStates, nContinuousStates);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    INSTANCE("fmi3GetContinuousStateDerivatives", QF_M(QF_INIT) | AFTER_INIT);
    return (fmi3Status)qf_get_derivatives(c, derivatives, nContinuousStates);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
    INSTANCE("fmi3GetEventIndicators", ALL_MODES);
    (void)eventIndicators;
    return nEventIndicators == 0 ? fmi3OK : unsupported(c, "fmi3GetEventIndicators (no event indicators)");
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates) {
    INSTANCE("fmi3GetContinuousStates", QF_M(QF_INIT) | AFTER_INIT);
    return (fmi3Status)qf_get_states(c, continuousStates, nContinuousStates);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates) {
    INSTANCE("fmi3GetNominalsOfContinuousStates", ALL_MODES);
    return (fmi3Status)qf_get_nominals(c, nominals, nContinuousStates);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    INSTANCE("fmi3GetNumberOfEventIndicators", ALL_MODES);
    *nEventIndicators = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    INSTANCE("fmi3GetNumberOfContinuousStates", ALL_MODES);
    *nContinuousStates = c->info->nx;
    return fmi3OK;
}

/* -- Co-Simulation ----------------------------------------------------------------------- */
fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    INSTANCE("fmi3EnterStepMode", QF_M(QF_EVENT) | QF_M(QF_STEP));
    if (!c->is_cs) return unsupported(c, "fmi3EnterStepMode in Model Exchange");
    c->mode = QF_STEP;
    return fmi3OK;
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues) {
    INSTANCE("fmi3GetOutputDerivatives", ALL_MODES);
    (void)valueReferences; (void)nValueReferences; (void)orders; (void)values; (void)nValues;
    return unsupported(c, "fmi3GetOutputDerivatives");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    int status;
    INSTANCE("fmi3DoStep", QF_M(QF_STEP));
    (void)noSetFMUStatePriorToCurrentPoint;
    status = qf_do_step(c, currentCommunicationPoint, communicationStepSize);
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = c->v[0];
    return (fmi3Status)status;
}

/* -- Scheduled Execution ----------------------------------------------------------------- */
fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    INSTANCE("fmi3ActivateModelPartition", ALL_MODES);
    (void)clockReference; (void)activationTime;
    return unsupported(c, "fmi3ActivateModelPartition");
}
