/* fmi2.c -- thin FMI 2.0 wrapper (Model Exchange and Co-Simulation) around instance.c.
 * Every model in fmus/ is built with this file for FMI 2; the model itself is in model.c. */
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "instance.h"

#define ALL_MODES 0xFFFFu
#define RUNNING (QF_M(QF_INSTANTIATED) | QF_M(QF_INIT) | QF_M(QF_EVENT) | QF_M(QF_CONTINUOUS) | QF_M(QF_STEP))
#define AFTER_INIT (QF_M(QF_EVENT) | QF_M(QF_CONTINUOUS) | QF_M(QF_STEP) | QF_M(QF_TERMINATED) | QF_M(QF_FAILED))

#define INSTANCE(fn, allowed)                                   \
    QfInstance *c = (QfInstance *)comp;                         \
    if (!c) return fmi2Error;                                   \
    if (qf_check_mode(c, fn, (allowed)) != QF_OK) return fmi2Error

static void forward_log2(void *env, const char *name, int status, const char *category, const char *message) {
    const fmi2CallbackFunctions *cb = (const fmi2CallbackFunctions *)env;
    if (cb && cb->logger) cb->logger(cb->componentEnvironment, name, (fmi2Status)status, category, "%s", message);
}

static fmi2Status unsupported(QfInstance *c, const char *fn) {
    qf_log(c, QF_ERROR, "logStatusError", "%s is not supported by this FMU", fn);
    return fmi2Error;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    INSTANCE("fmi2SetDebugLogging", ALL_MODES);
    (void)nCategories;
    (void)categories;
    c->logging_on = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    fmi2CallbackFunctions *cb = (fmi2CallbackFunctions *)calloc(1, sizeof(fmi2CallbackFunctions));
    QfInstance *c;
    (void)fmuResourceLocation;
    (void)visible;
    if (!cb) return NULL;
    if (functions) *cb = *functions;
    c = qf_new(instanceName, fmuGUID, fmuType == fmi2CoSimulation, loggingOn ? 1 : 0, forward_log2, cb);
    if (!c) {
        free(cb);
        return NULL;
    }
    c->wrapper_env = cb;
    return c;
}

void fmi2FreeInstance(fmi2Component comp) {
    QfInstance *c = (QfInstance *)comp;
    if (!c) return;
    free(c->wrapper_env);
    qf_free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    INSTANCE("fmi2SetupExperiment", QF_M(QF_INSTANTIATED));
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    c->v[0] = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
    INSTANCE("fmi2EnterInitializationMode", QF_M(QF_INSTANTIATED));
    return (fmi2Status)qf_enter_init(c, c->v[0]);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    INSTANCE("fmi2ExitInitializationMode", QF_M(QF_INIT));
    return (fmi2Status)qf_exit_init(c);
}

fmi2Status fmi2Terminate(fmi2Component comp) {
    INSTANCE("fmi2Terminate", QF_M(QF_EVENT) | QF_M(QF_CONTINUOUS) | QF_M(QF_STEP) | QF_M(QF_FAILED));
    return (fmi2Status)qf_terminate(c);
}

fmi2Status fmi2Reset(fmi2Component comp) {
    INSTANCE("fmi2Reset", ALL_MODES);
    return (fmi2Status)qf_reset(c);
}

/* -- values ------------------------------------------------------------------------------ */
fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    INSTANCE("fmi2GetReal", ALL_MODES);
    return (fmi2Status)qf_get(c, vr, nvr, value);
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    INSTANCE("fmi2SetReal", RUNNING);
    return (fmi2Status)qf_set(c, vr, nvr, value);
}

#define NO_VARIABLES(fn, type, qual)                                                            \
    fmi2Status fn(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, qual type value[]) { \
        INSTANCE(#fn, ALL_MODES);                                                              \
        (void)vr;                                                                              \
        (void)value;                                                                           \
        return nvr == 0 ? fmi2OK : unsupported(c, #fn " (the model has only Real variables)"); \
    }
NO_VARIABLES(fmi2GetInteger, fmi2Integer, )
NO_VARIABLES(fmi2GetBoolean, fmi2Boolean, )
NO_VARIABLES(fmi2GetString, fmi2String, )
NO_VARIABLES(fmi2SetInteger, fmi2Integer, const)
NO_VARIABLES(fmi2SetBoolean, fmi2Boolean, const)
NO_VARIABLES(fmi2SetString, fmi2String, const)

/* -- FMU state --------------------------------------------------------------------------- */
fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate) {
    INSTANCE("fmi2GetFMUstate", ALL_MODES);
    if (!FMUstate) return fmi2Error;
    qf_state_free(*FMUstate);
    *FMUstate = qf_state_get(c);
    return *FMUstate ? fmi2OK : fmi2Error;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate FMUstate) {
    INSTANCE("fmi2SetFMUstate", ALL_MODES);
    return (fmi2Status)qf_state_set(c, FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate) {
    INSTANCE("fmi2FreeFMUstate", ALL_MODES);
    if (FMUstate) {
        qf_state_free(*FMUstate);
        *FMUstate = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate FMUstate, size_t *size) {
    INSTANCE("fmi2SerializedFMUstateSize", ALL_MODES);
    (void)FMUstate;
    *size = qf_state_size(c);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    INSTANCE("fmi2SerializeFMUstate", ALL_MODES);
    return (fmi2Status)qf_state_serialize(c, FMUstate, serializedState, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    void *s;
    INSTANCE("fmi2DeSerializeFMUstate", ALL_MODES);
    s = qf_state_deserialize(c, serializedState, size);
    if (!s) return fmi2Error;
    qf_state_free(*FMUstate);
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    INSTANCE("fmi2GetDirectionalDerivative", ALL_MODES);
    if (!c->info->directional) return unsupported(c, "fmi2GetDirectionalDerivative");
    return (fmi2Status)qf_directional(c, vUnknown_ref, nUnknown, vKnown_ref, nKnown, dvKnown, dvUnknown);
}

/* -- Model Exchange ---------------------------------------------------------------------- */
fmi2Status fmi2EnterEventMode(fmi2Component comp) {
    INSTANCE("fmi2EnterEventMode", QF_M(QF_EVENT) | QF_M(QF_CONTINUOUS));
    c->mode = QF_EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component comp, fmi2EventInfo *info) {
    INSTANCE("fmi2NewDiscreteStates", QF_M(QF_EVENT));
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component comp) {
    INSTANCE("fmi2EnterContinuousTimeMode", QF_M(QF_EVENT));
    c->mode = QF_CONTINUOUS;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component comp, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    INSTANCE("fmi2CompletedIntegratorStep", QF_M(QF_CONTINUOUS));
    (void)noSetFMUStatePriorToCurrentPoint;
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component comp, fmi2Real time) {
    INSTANCE("fmi2SetTime", QF_M(QF_EVENT) | QF_M(QF_CONTINUOUS));
    return (fmi2Status)qf_set_time(c, time);
}

fmi2Status fmi2SetContinuousStates(fmi2Component comp, const fmi2Real x[], size_t nx) {
    INSTANCE("fmi2SetContinuousStates", QF_M(QF_EVENT) | QF_M(QF_CONTINUOUS));
    return (fmi2Status)qf_set_states(c, x, nx);
}

fmi2Status fmi2GetDerivatives(fmi2Component comp, fmi2Real derivatives[], size_t nx) {
    INSTANCE("fmi2GetDerivatives", QF_M(QF_INIT) | AFTER_INIT);
    return (fmi2Status)qf_get_derivatives(c, derivatives, nx);
}

fmi2Status fmi2GetEventIndicators(fmi2Component comp, fmi2Real eventIndicators[], size_t ni) {
    INSTANCE("fmi2GetEventIndicators", ALL_MODES);
    (void)eventIndicators;
    return ni == 0 ? fmi2OK : unsupported(c, "fmi2GetEventIndicators (the model has no event indicators)");
}

fmi2Status fmi2GetContinuousStates(fmi2Component comp, fmi2Real x[], size_t nx) {
    INSTANCE("fmi2GetContinuousStates", QF_M(QF_INIT) | AFTER_INIT);
    return (fmi2Status)qf_get_states(c, x, nx);
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component comp, fmi2Real x_nominal[], size_t nx) {
    INSTANCE("fmi2GetNominalsOfContinuousStates", ALL_MODES);
    return (fmi2Status)qf_get_nominals(c, x_nominal, nx);
}

/* -- Co-Simulation ----------------------------------------------------------------------- */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    INSTANCE("fmi2SetRealInputDerivatives", ALL_MODES);
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    INSTANCE("fmi2GetRealOutputDerivatives", ALL_MODES);
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives");
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentCommunicationPoint) {
    INSTANCE("fmi2DoStep", QF_M(QF_STEP));
    (void)noSetFMUStatePriorToCurrentCommunicationPoint;
    return (fmi2Status)qf_do_step(c, currentCommunicationPoint, communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component comp) {
    INSTANCE("fmi2CancelStep", ALL_MODES);
    return unsupported(c, "fmi2CancelStep");
}

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value) {
    INSTANCE("fmi2GetStatus", ALL_MODES);
    (void)s; (void)value;
    return fmi2Discard; /* doStep never returns fmi2Pending */
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value) {
    INSTANCE("fmi2GetRealStatus", ALL_MODES);
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = c->v[0];
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Integer *value) {
    INSTANCE("fmi2GetIntegerStatus", ALL_MODES);
    (void)s; (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value) {
    INSTANCE("fmi2GetBooleanStatus", ALL_MODES);
    if (s != fmi2Terminated) return fmi2Discard;
    *value = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value) {
    INSTANCE("fmi2GetStringStatus", ALL_MODES);
    (void)s; (void)value;
    return fmi2Discard;
}
