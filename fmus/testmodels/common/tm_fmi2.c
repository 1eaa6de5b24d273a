/* tm_fmi2.c -- the FMI 2.0 functions (Model Exchange and Co-Simulation) of a test model, on tm_core.c. */
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "tm.h"

#define ANY 0xFFFFu
#define LIVE (TM_M(TM_INSTANTIATED) | TM_M(TM_INIT) | TM_M(TM_EVENT) | TM_M(TM_CONT) | TM_M(TM_STEP))
#define ME_ONLY(fn)                                                                        \
    if (c->kind != TM_ME) {                                                                \
        tm_log(c, TM_ERROR, "logStatusError", "%s is a Model Exchange function", fn);      \
        return fmi2Error;                                                                  \
    }
#define CS_ONLY(fn)                                                                        \
    if (c->kind != TM_CS) {                                                                \
        tm_log(c, TM_ERROR, "logStatusError", "%s is a Co-Simulation function", fn);       \
        return fmi2Error;                                                                  \
    }
#define GET(fn, modes)                          \
    TmInstance *c = (TmInstance *)comp;         \
    if (!c) return fmi2Error;                   \
    if (!tm_in(c, fn, modes)) return fmi2Error

void tm_emit(TmInstance *c, TmStatus status, const char *category, const char *message) {
    const fmi2CallbackFunctions *cb = (const fmi2CallbackFunctions *)c->env;
    if (cb && cb->logger) cb->logger(cb->componentEnvironment, c->name, (fmi2Status)status, category, "%s", message);
}

static fmi2Status unsupported(TmInstance *c, const char *fn) {
    tm_log(c, TM_ERROR, "logStatusError", "%s is not supported by %s", fn, TM_MODEL_NAME);
    return fmi2Error;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t n, const fmi2String categories[]) {
    GET("fmi2SetDebugLogging", ANY);
    (void)n;
    (void)categories;
    c->logging = loggingOn != 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    fmi2CallbackFunctions *cb = (fmi2CallbackFunctions *)calloc(1, sizeof(fmi2CallbackFunctions));
    TmInstance *c;
    (void)fmuResourceLocation;
    (void)visible;
    if (!cb) return NULL;
    if (functions) *cb = *functions;
    c = tm_new(instanceName, fmuGUID, fmuType == fmi2CoSimulation ? TM_CS : TM_ME, 2, loggingOn != 0, cb, NULL);
    if (!c) free(cb);
    return c;
}

void fmi2FreeInstance(fmi2Component comp) {
    TmInstance *c = (TmInstance *)comp;
    if (!c) return;
    free(c->env);
    tm_free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    GET("fmi2SetupExperiment", TM_M(TM_INSTANTIATED));
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    c->start_time = c->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
    GET("fmi2EnterInitializationMode", TM_M(TM_INSTANTIATED));
    return (fmi2Status)tm_enter_init(c, c->start_time);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    GET("fmi2ExitInitializationMode", TM_M(TM_INIT));
    return (fmi2Status)tm_exit_init(c);
}

fmi2Status fmi2Terminate(fmi2Component comp) {
    GET("fmi2Terminate", TM_M(TM_EVENT) | TM_M(TM_CONT) | TM_M(TM_STEP));
    c->mode = TM_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp) {
    GET("fmi2Reset", ANY);
    tm_reset(c);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    GET("fmi2GetReal", ANY);
    return (fmi2Status)tm_get(c, vr, nvr, TM_F64, value, nvr);
}
fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    GET("fmi2GetInteger", ANY);
    return (fmi2Status)tm_get(c, vr, nvr, TM_I32, value, nvr);
}
fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    GET("fmi2GetBoolean", ANY);
    return (fmi2Status)tm_get(c, vr, nvr, (TmType)TM_API_BOOL_INT, value, nvr);
}
fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    GET("fmi2GetString", ANY);
    return (fmi2Status)tm_get(c, vr, nvr, TM_STR, (void *)value, nvr);
}
fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    GET("fmi2SetReal", LIVE);
    return (fmi2Status)tm_set(c, vr, nvr, TM_F64, value, nvr);
}
fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    GET("fmi2SetInteger", LIVE);
    return (fmi2Status)tm_set(c, vr, nvr, TM_I32, value, nvr);
}
fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    GET("fmi2SetBoolean", LIVE);
    return (fmi2Status)tm_set(c, vr, nvr, (TmType)TM_API_BOOL_INT, value, nvr);
}
fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    GET("fmi2SetString", LIVE);
    return (fmi2Status)tm_set(c, vr, nvr, TM_STR, value, nvr);
}

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *state) {
    GET("fmi2GetFMUstate", ANY);
    *state = tm_state_get(c, *state);
    return *state ? fmi2OK : fmi2Error;
}
fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate state) {
    GET("fmi2SetFMUstate", ANY);
    if (!state) return fmi2Error;
    tm_state_set(c, state);
    return fmi2OK;
}
fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *state) {
    GET("fmi2FreeFMUstate", ANY);
    if (state) {
        free(*state);
        *state = NULL;
    }
    return fmi2OK;
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate state, size_t *size) {
    GET("fmi2SerializedFMUstateSize", ANY);
    (void)state;
    *size = tm_state_size();
    return fmi2OK;
}
fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    GET("fmi2SerializeFMUstate", ANY);
    if (!state || size != tm_state_size()) return fmi2Error;
    memcpy(bytes, state, size);
    return fmi2OK;
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    GET("fmi2DeSerializeFMUstate", ANY);
    if (size != tm_state_size()) {
        tm_log(c, TM_ERROR, "logStatusError", "serialized state has %zu bytes, expected %zu", size, tm_state_size());
        return fmi2Error;
    }
    if (!*state) *state = malloc(size);
    if (!*state) return fmi2Error;
    memcpy(*state, bytes, size);
    return fmi2OK;
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference vU[], size_t nU,
                                        const fmi2ValueReference vK[], size_t nK, const fmi2Real dvK[], fmi2Real dvU[]) {
    GET("fmi2GetDirectionalDerivative", ANY);
    (void)vU; (void)nU; (void)vK; (void)nK; (void)dvK; (void)dvU;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}

/* -- Model Exchange ------------------------------------------------------------------------------ */
fmi2Status fmi2EnterEventMode(fmi2Component comp) {
    GET("fmi2EnterEventMode", TM_M(TM_EVENT) | TM_M(TM_CONT));
    ME_ONLY("fmi2EnterEventMode");
    c->mode = TM_EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component comp, fmi2EventInfo *info) {
    GET("fmi2NewDiscreteStates", TM_M(TM_EVENT));
    ME_ONLY("fmi2NewDiscreteStates");
    c->values_changed = c->nominals_changed = false;
    tm_model_event_update(c);
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = c->terminate;
    info->nominalsOfContinuousStatesChanged = c->nominals_changed;
    info->valuesOfContinuousStatesChanged = c->values_changed;
    info->nextEventTimeDefined = c->next_event_defined;
    info->nextEventTime = c->next_event_time;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component comp) {
    GET("fmi2EnterContinuousTimeMode", TM_M(TM_EVENT));
    ME_ONLY("fmi2EnterContinuousTimeMode");
    c->mode = TM_CONT;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component comp, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    GET("fmi2CompletedIntegratorStep", TM_M(TM_CONT));
    ME_ONLY("fmi2CompletedIntegratorStep");
    (void)noSetFMUStatePriorToCurrentPoint;
    *enterEventMode = tm_model_step_completed(c);
    *terminateSimulation = c->terminate;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component comp, fmi2Real time) {
    GET("fmi2SetTime", TM_M(TM_EVENT) | TM_M(TM_CONT));
    ME_ONLY("fmi2SetTime");
    c->time = time;
    return fmi2OK;
}

static fmi2Status check_n(TmInstance *c, const char *fn, size_t n, size_t expected) {
    if (n == expected) return fmi2OK;
    tm_log(c, TM_ERROR, "logStatusError", "%s: %zu values, the model has %zu", fn, n, expected);
    return fmi2Error;
}

fmi2Status fmi2SetContinuousStates(fmi2Component comp, const fmi2Real x[], size_t nx) {
    GET("fmi2SetContinuousStates", TM_M(TM_CONT) | TM_M(TM_EVENT));
    ME_ONLY("fmi2SetContinuousStates");
    if (check_n(c, "fmi2SetContinuousStates", nx, TM_NX) != fmi2OK) return fmi2Error;
    if (nx) tm_model_set_x(c, x);
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component comp, fmi2Real dx[], size_t nx) {
    GET("fmi2GetDerivatives", LIVE);
    if (check_n(c, "fmi2GetDerivatives", nx, TM_NX) != fmi2OK) return fmi2Error;
    tm_model_calculate(c);
    if (nx) tm_model_get_dx(c, dx);
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component comp, fmi2Real z[], size_t nz) {
    GET("fmi2GetEventIndicators", LIVE);
    if (check_n(c, "fmi2GetEventIndicators", nz, TM_NZ) != fmi2OK) return fmi2Error;
    tm_model_calculate(c);
    if (nz) tm_model_get_z(c, z);
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component comp, fmi2Real x[], size_t nx) {
    GET("fmi2GetContinuousStates", LIVE);
    if (check_n(c, "fmi2GetContinuousStates", nx, TM_NX) != fmi2OK) return fmi2Error;
    if (nx) tm_model_get_x(c, x);
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component comp, fmi2Real nominals[], size_t nx) {
    size_t i;
    GET("fmi2GetNominalsOfContinuousStates", LIVE);
    if (check_n(c, "fmi2GetNominalsOfContinuousStates", nx, TM_NX) != fmi2OK) return fmi2Error;
    for (i = 0; i < nx; i++) nominals[i] = 1.0;
    return fmi2OK;
}

/* -- Co-Simulation ------------------------------------------------------------------------------- */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    GET("fmi2SetRealInputDerivatives", ANY);
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    GET("fmi2GetRealOutputDerivatives", ANY);
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives");
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    TmStatus s;
    GET("fmi2DoStep", TM_M(TM_STEP));
    CS_ONLY("fmi2DoStep");
    (void)noSetFMUStatePriorToCurrentPoint;
    s = tm_do_step(c, currentCommunicationPoint, communicationStepSize);
    if (s == TM_OK && c->cs_terminated) return fmi2Discard; /* stopped early: see fmi2GetBooleanStatus */
    return (fmi2Status)s;
}

fmi2Status fmi2CancelStep(fmi2Component comp) {
    GET("fmi2CancelStep", TM_M(TM_STEP));
    return unsupported(c, "fmi2CancelStep");
}

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value) {
    GET("fmi2GetStatus", TM_M(TM_STEP));
    (void)s;
    (void)value;
    return unsupported(c, "fmi2GetStatus");
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value) {
    GET("fmi2GetRealStatus", TM_M(TM_STEP));
    CS_ONLY("fmi2GetRealStatus");
    if (s != fmi2LastSuccessfulTime) return unsupported(c, "fmi2GetRealStatus (other than fmi2LastSuccessfulTime)");
    *value = c->last_successful_time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Integer *value) {
    GET("fmi2GetIntegerStatus", TM_M(TM_STEP));
    (void)s;
    (void)value;
    return unsupported(c, "fmi2GetIntegerStatus");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value) {
    GET("fmi2GetBooleanStatus", TM_M(TM_STEP));
    CS_ONLY("fmi2GetBooleanStatus");
    if (s != fmi2Terminated) return unsupported(c, "fmi2GetBooleanStatus (other than fmi2Terminated)");
    *value = c->cs_terminated;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value) {
    GET("fmi2GetStringStatus", TM_M(TM_STEP));
    (void)s;
    (void)value;
    return unsupported(c, "fmi2GetStringStatus");
}
