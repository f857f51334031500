/*
 * ilc_fmi3.c -- the FMI 3.0 co-simulation interface of the native ILC controller.
 *
 * Compiled against the official FMI 3.0 headers (fmi3Functions.h, shipped in sources/). The same
 * controller as ilc_fmi2.c (ilc_controller.c); variables are Float64, Int32 and String scalars
 * with the FMI 2.0 build's value references, plus the independent variable `time` after them.
 * Modes: Instantiated -> Initialization Mode -> (Event Mode, when eventModeUsed; the controller
 * has no events) -> Step Mode -> Terminated. An fmi3Error puts the instance in an error state
 * where only fmi3Get*, fmi3SetFMUState, fmi3Reset and fmi3FreeInstance are accepted (FMI 3.0,
 * 2.2.3). Functions outside co-simulation of these variables return fmi3Error with a reason.
 * FMI 3.0 has no memory callbacks: the instance uses calloc and free. No global mutable state.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "ilc_controller.h"

typedef enum { INSTANTIATED = 0, INITIALIZATION, EVENT, STEP, TERMINATED, FAILED } Mode;
#define IN(m) (1u << (m))
static const char *const MODE_NAME[] = {"the Instantiated state", "Initialization Mode", "Event Mode", "Step Mode",
                                        "the Terminated state",
                                        "the error state left by an earlier fmi3Error (only fmi3Get*, "
                                        "fmi3SetFMUState, fmi3Reset and fmi3FreeInstance are accepted)"};
#define ANY_MODE (IN(INSTANTIATED) | IN(INITIALIZATION) | IN(EVENT) | IN(STEP) | IN(TERMINATED) | IN(FAILED))
#define INPUT_MODES (IN(INSTANTIATED) | IN(INITIALIZATION) | IN(EVENT) | IN(STEP))
#define PARAMETER_MODES (IN(INSTANTIATED) | IN(INITIALIZATION))

static const char *const CATEGORY[] = {"logStatusError", "logStatusWarning", "logAll"};
enum { CAT_ERROR = 0, CAT_WARNING = 1, CAT_ALL = 2, N_CATEGORIES = 3 };

typedef struct {
    char *name;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
    int log_on[N_CATEGORIES];
    int event_mode_used;
    Mode mode;
    double start_time;
    Controller *ctl;
} Instance;

#define VR_TIME ((fmi3ValueReference)ctl_variable_count())

/* ------------------------------------------------------------------ logging and errors */
static void emit(const Instance *in, fmi3Status status, int category, const char *message)
{
    if (in->log != NULL && (status >= fmi3Warning || in->log_on[category])) {
        in->log(in->env, status, CATEGORY[category], message);
    }
}

static void controller_log(void *env, int status, const char *message)
{
    const Instance *in = (const Instance *)env;
    if (status >= 3) {
        emit(in, fmi3Error, CAT_ERROR, message);
    } else if (status == 1) {
        emit(in, fmi3Warning, CAT_WARNING, message);
    } else {
        emit(in, fmi3OK, CAT_ALL, message);
    }
}

/* log an error, enter the error state, return fmi3Error */
static fmi3Status fail(Instance *in, const char *fmt, ...)
{
    char msg[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    emit(in, fmi3Error, CAT_ERROR, msg);
    in->mode = FAILED;
    return fmi3Error;
}

/* a refused call that changes nothing (wrong mode, wrong variable): logged, no state change */
static fmi3Status refuse(Instance *in, const char *fmt, ...)
{
    char msg[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    emit(in, fmi3Error, CAT_ERROR, msg);
    return fmi3Error;
}

static int allowed(Instance *in, const char *fn, unsigned modes)
{
    if (modes & IN(in->mode)) {
        return 1;
    }
    refuse(in, "%s: not allowed in %s", fn, MODE_NAME[in->mode]);
    return 0;
}

#define CHECK(fn, modes)                 \
    Instance *in = (Instance *)instance; \
    if (in == NULL) {                    \
        return fmi3Error;                \
    }                                    \
    if (!allowed(in, fn, modes)) {       \
        return fmi3Error;                \
    }

static fmi3Status not_supported(fmi3Instance instance, const char *fn)
{
    Instance *in = (Instance *)instance;
    if (in == NULL) {
        return fmi3Error;
    }
    return refuse(in, "%s: not supported by this FMU (co-simulation of scalar Float64, Int32 and String variables)",
                  fn);
}

/* ------------------------------------------------------------------ version, logging, instances */
const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    size_t i;
    int k;
    CHECK("fmi3SetDebugLogging", ANY_MODE)
    if (nCategories == 0) {
        for (k = 0; k < N_CATEGORIES; k++) in->log_on[k] = loggingOn;
        return fmi3OK;
    }
    if (categories == NULL) {
        return refuse(in, "fmi3SetDebugLogging: categories is NULL but nCategories = %lu", (unsigned long)nCategories);
    }
    for (i = 0; i < nCategories; i++) {
        for (k = 0; k < N_CATEGORIES; k++) {
            if (categories[i] && strcmp(categories[i], CATEGORY[k]) == 0) break;
        }
        if (k == N_CATEGORIES) {
            return refuse(in, "fmi3SetDebugLogging: unknown log category '%s'; expected logStatusError, "
                              "logStatusWarning or logAll", categories[i] ? categories[i] : "(null)");
        }
    }
    for (i = 0; i < nCategories; i++) {
        for (k = 0; k < N_CATEGORIES; k++) {
            if (strcmp(categories[i], CATEGORY[k]) == 0) in->log_on[k] = loggingOn;
        }
    }
    return fmi3OK;
}

static void early_error(fmi3InstanceEnvironment env, fmi3LogMessageCallback log, const char *msg)
{
    if (log != NULL) {
        log(env, fmi3Error, CATEGORY[CAT_ERROR], msg);
    }
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    static const JsonAllocator ALLOC = {calloc, free};
    char token[128];
    Instance *in;
    const char *name = (instanceName != NULL && instanceName[0] != '\0') ? instanceName : ctl_model_identifier();
    size_t len;
    int k;
    (void)resourcePath, (void)visible, (void)earlyReturnAllowed, (void)requiredIntermediateVariables;
    (void)intermediateUpdate;
    snprintf(token, sizeof token, "{%s}", ctl_guid());
    if (instantiationToken == NULL || strcmp(instantiationToken, token) != 0) {
        early_error(instanceEnvironment, logMessage,
                    "fmi3InstantiateCoSimulation: the instantiationToken does not match this binary's; the binary "
                    "and modelDescription.xml come from different builds");
        return NULL;
    }
    if (nRequiredIntermediateVariables > 0) {
        early_error(instanceEnvironment, logMessage,
                    "fmi3InstantiateCoSimulation: this FMU provides no intermediate update; "
                    "requiredIntermediateVariables must be empty");
        return NULL;
    }
    in = (Instance *)calloc(1, sizeof *in);
    if (in == NULL) {
        early_error(instanceEnvironment, logMessage, "fmi3InstantiateCoSimulation: out of memory");
        return NULL;
    }
    in->env = instanceEnvironment;
    in->log = logMessage;
    for (k = 0; k < N_CATEGORIES; k++) in->log_on[k] = loggingOn;
    in->event_mode_used = eventModeUsed;
    len = strlen(name);
    in->name = (char *)malloc(len + 1);
    if (in->name != NULL) {
        memcpy(in->name, name, len + 1);
        in->ctl = ctl_create(&ALLOC, controller_log, in);
    }
    if (in->name == NULL || in->ctl == NULL) {
        early_error(instanceEnvironment, logMessage, "fmi3InstantiateCoSimulation: out of memory");
        free(in->name);
        free(in);
        return NULL;
    }
    in->mode = INSTANTIATED;
    return in;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    early_error(instanceEnvironment, logMessage, "fmi3InstantiateModelExchange: this FMU is co-simulation only");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    early_error(instanceEnvironment, logMessage, "fmi3InstantiateScheduledExecution: this FMU is co-simulation only");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance)
{
    Instance *in = (Instance *)instance;
    if (in == NULL) {
        return;
    }
    ctl_destroy(in->ctl);
    free(in->name);
    free(in);
}

/* ------------------------------------------------------------------ initialization, modes */
fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    CHECK("fmi3EnterInitializationMode", IN(INSTANTIATED))
    (void)toleranceDefined, (void)tolerance, (void)stopTimeDefined, (void)stopTime;
    if (!isfinite(startTime)) {
        return fail(in, "fmi3EnterInitializationMode: startTime is not finite");
    }
    in->start_time = startTime;
    in->mode = INITIALIZATION;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    CHECK("fmi3ExitInitializationMode", IN(INITIALIZATION))
    if (ctl_initialize(in->ctl, in->start_time) != 0) {
        in->mode = FAILED;
        return fmi3Error;
    }
    in->mode = in->event_mode_used ? EVENT : STEP;
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    CHECK("fmi3EnterEventMode", IN(STEP))
    if (!in->event_mode_used) {
        return refuse(in, "fmi3EnterEventMode: the instance was created with eventModeUsed = false");
    }
    in->mode = EVENT;
    return fmi3OK;
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime)
{
    CHECK("fmi3UpdateDiscreteStates", IN(EVENT))
    if (!discreteStatesNeedUpdate || !terminateSimulation || !nominalsOfContinuousStatesChanged ||
        !valuesOfContinuousStatesChanged || !nextEventTimeDefined || !nextEventTime) {
        return refuse(in, "fmi3UpdateDiscreteStates: an output argument is NULL");
    }
    *discreteStatesNeedUpdate = *terminateSimulation = fmi3False; /* no events */
    *nominalsOfContinuousStatesChanged = *valuesOfContinuousStatesChanged = fmi3False;
    *nextEventTimeDefined = fmi3False;
    *nextEventTime = 0.0;
    return fmi3OK;
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    CHECK("fmi3EnterStepMode", IN(EVENT))
    in->mode = STEP;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    CHECK("fmi3Terminate", IN(EVENT) | IN(STEP))
    if (ctl_terminate(in->ctl, 1) != 0) { /* the learning-state file was not written */
        in->mode = FAILED;
        return fmi3Error;
    }
    in->mode = TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    CHECK("fmi3Reset", ANY_MODE)
    in->start_time = 0.0;
    if (ctl_reset(in->ctl) != 0) { /* reset, but the last trial's state file was not written */
        in->mode = FAILED;
        return fmi3Error;
    }
    in->mode = INSTANTIATED;
    return fmi3OK;
}

/* ------------------------------------------------------------------ variables */
static int check_arrays(Instance *in, const char *fn, const fmi3ValueReference vrs[], size_t nvr, const void *values,
                        size_t nvalues)
{
    if (nvalues != nvr) {
        refuse(in, "%s: nValues = %lu but nValueReferences = %lu (every variable of this FMU is a scalar)", fn,
               (unsigned long)nvalues, (unsigned long)nvr);
        return 0;
    }
    if (nvr > 0 && (vrs == NULL || values == NULL)) {
        refuse(in, "%s: valueReferences or values is NULL", fn);
        return 0;
    }
    return 1;
}

static const CtlVariable *variable(Instance *in, const char *fn, fmi3ValueReference vr, CtlType type)
{
    static const char *const TYPE_NAME[] = {"Float64", "Int32", "String"};
    const CtlVariable *v = ctl_variable(vr);
    if (v == NULL || v->type != type) {
        refuse(in, "%s: value reference %u is not a %s variable of this FMU", fn, vr, TYPE_NAME[type]);
        return NULL;
    }
    return v;
}

static int settable(Instance *in, const char *fn, const CtlVariable *v)
{
    if (v->causality == CTL_OUTPUT) {
        refuse(in, "%s: %s is an output and cannot be set", fn, v->name);
        return 0;
    }
    if (v->causality == CTL_PARAMETER && !(IN(in->mode) & PARAMETER_MODES)) {
        refuse(in, "%s: %s is a fixed parameter; it cannot change in %s", fn, v->name, MODE_NAME[in->mode]);
        return 0;
    }
    return 1;
}

#define VR_ARGS fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences

/* may every variable of a get (settable = 0) or set call be read or written now? (the time is the caller's) */
static int check_call(Instance *in, const char *fn, const fmi3ValueReference vrs[], size_t nvr, const void *values,
                      size_t nvalues, CtlType type, int set)
{
    size_t i;
    if (!check_arrays(in, fn, vrs, nvr, values, nvalues)) return 0;
    for (i = 0; i < nvr; i++) {
        const CtlVariable *v;
        if (type == CTL_REAL && vrs[i] == VR_TIME) {
            if (set) {
                refuse(in, "%s: value reference %u is the independent variable time and cannot be set", fn, vrs[i]);
                return 0;
            }
            continue;
        }
        v = variable(in, fn, vrs[i], type);
        if (v == NULL || (set && !settable(in, fn, v))) return 0;
    }
    return 1;
}

fmi3Status fmi3GetFloat64(VR_ARGS, fmi3Float64 values[], size_t nValues)
{
    size_t i;
    CHECK("fmi3GetFloat64", ANY_MODE)
    if (!check_call(in, "fmi3GetFloat64", valueReferences, nValueReferences, values, nValues, CTL_REAL, 0)) {
        return fmi3Error;
    }
    for (i = 0; i < nValueReferences; i++) {
        values[i] = valueReferences[i] == VR_TIME ? ctl_time(in->ctl) : ctl_get_real(in->ctl, valueReferences[i]);
    }
    return fmi3OK;
}

/* the Get and Set functions of every type but Float64's get (which serves time too) */
static fmi3Status get_values(fmi3Instance instance, const char *fn, CtlType type, const fmi3ValueReference vrs[],
                             size_t nvr, void *values, size_t nvalues)
{
    CHECK(fn, ANY_MODE)
    if (!check_call(in, fn, vrs, nvr, values, nvalues, type, 0)) {
        return fmi3Error;
    }
    ctl_get_values(in->ctl, type, vrs, nvr, values);
    return fmi3OK;
}

static fmi3Status set_values(fmi3Instance instance, const char *fn, CtlType type, const fmi3ValueReference vrs[],
                             size_t nvr, const void *values, size_t nvalues)
{
    CHECK(fn, INPUT_MODES)
    /* the whole call is checked before anything changes */
    if (!check_call(in, fn, vrs, nvr, values, nvalues, type, 1)) {
        return fmi3Error;
    }
    if (ctl_set_values(in->ctl, type, vrs, nvr, values) != 0) {
        return fail(in, "%s: out of memory", fn);
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(VR_ARGS, const fmi3Float64 values[], size_t nValues)
{
    return set_values(instance, "fmi3SetFloat64", CTL_REAL, valueReferences, nValueReferences, values, nValues);
}

fmi3Status fmi3GetInt32(VR_ARGS, fmi3Int32 values[], size_t nValues)
{
    return get_values(instance, "fmi3GetInt32", CTL_INTEGER, valueReferences, nValueReferences, values, nValues);
}

fmi3Status fmi3SetInt32(VR_ARGS, const fmi3Int32 values[], size_t nValues)
{
    return set_values(instance, "fmi3SetInt32", CTL_INTEGER, valueReferences, nValueReferences, values, nValues);
}

fmi3Status fmi3GetString(VR_ARGS, fmi3String values[], size_t nValues)
{
    return get_values(instance, "fmi3GetString", CTL_STRING, valueReferences, nValueReferences, (void *)values,
                      nValues);
}

fmi3Status fmi3SetString(VR_ARGS, const fmi3String values[], size_t nValues)
{
    return set_values(instance, "fmi3SetString", CTL_STRING, valueReferences, nValueReferences, values, nValues);
}

/* ------------------------------------------------------------------ FMU state */
static CtlSnapshot *checked(Instance *in, const char *fn, fmi3FMUState state)
{
    if (!ctl_snapshot_check(state)) {
        refuse(in, "%s: the FMU state is not one of this FMU's (null or freed)", fn);
        return NULL;
    }
    return (CtlSnapshot *)state;
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    CtlSnapshot *reuse = NULL, *s;
    CHECK("fmi3GetFMUState", ANY_MODE)
    if (FMUState == NULL) return refuse(in, "fmi3GetFMUState: FMUState is a null pointer");
    if (*FMUState != NULL && (reuse = checked(in, "fmi3GetFMUState", *FMUState)) == NULL) return fmi3Error;
    s = ctl_snapshot_take(in->ctl, reuse, (int)in->mode);
    if (s == NULL) return refuse(in, "fmi3GetFMUState: out of memory");
    *FMUState = s;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    CtlSnapshot *s;
    int mode;
    CHECK("fmi3SetFMUState", ANY_MODE)
    if ((s = checked(in, "fmi3SetFMUState", FMUState)) == NULL) return fmi3Error;
    if (ctl_snapshot_restore(in->ctl, s, &mode) != 0) return fmi3Error;
    in->mode = (Mode)mode;
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    CtlSnapshot *s;
    CHECK("fmi3FreeFMUState", ANY_MODE)
    if (FMUState == NULL || *FMUState == NULL) return fmi3OK;
    if ((s = checked(in, "fmi3FreeFMUState", *FMUState)) == NULL) return fmi3Error;
    ctl_snapshot_free(in->ctl, s);
    *FMUState = NULL;
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    CtlSnapshot *s;
    CHECK("fmi3SerializedFMUStateSize", ANY_MODE)
    if ((s = checked(in, "fmi3SerializedFMUStateSize", FMUState)) == NULL) return fmi3Error;
    if (size == NULL) return refuse(in, "fmi3SerializedFMUStateSize: size is a null pointer");
    *size = ctl_serialized_size(s);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size)
{
    CtlSnapshot *s;
    CHECK("fmi3SerializeFMUState", ANY_MODE)
    if ((s = checked(in, "fmi3SerializeFMUState", FMUState)) == NULL) return fmi3Error;
    if (serializedState == NULL || size < ctl_serialized_size(s)) {
        return refuse(in, "fmi3SerializeFMUState: the buffer is null or too small (%lu bytes needed)",
                      (unsigned long)ctl_serialized_size(s));
    }
    ctl_serialize(s, serializedState);
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    CtlSnapshot *reuse = NULL, *s;
    CHECK("fmi3DeserializeFMUState", ANY_MODE)
    if (FMUState == NULL || serializedState == NULL) return refuse(in, "fmi3DeserializeFMUState: a null pointer");
    if (*FMUState != NULL && (reuse = checked(in, "fmi3DeserializeFMUState", *FMUState)) == NULL) return fmi3Error;
    s = ctl_deserialize(in->ctl, serializedState, size, reuse, FAILED);
    if (s == NULL) return fmi3Error;
    *FMUState = s;
    return fmi3OK;
}

/* ------------------------------------------------------------------ stepping */
fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime)
{
    CHECK("fmi3DoStep", IN(STEP))
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime) {
        return refuse(in, "fmi3DoStep: an output argument is NULL");
    }
    *eventHandlingNeeded = *terminateSimulation = *earlyReturn = fmi3False;
    if (ctl_step(in->ctl, currentCommunicationPoint, communicationStepSize) != 0) {
        in->mode = FAILED;
        *lastSuccessfulTime = currentCommunicationPoint;
        return fmi3Error;
    }
    *lastSuccessfulTime = ctl_time(in->ctl);
    return fmi3OK;
}

/* ------------------------------------------------------------------ not supported */
#define NOT_SUPPORTED(fn) { return not_supported(instance, #fn); }
#define UNUSED_VR (void)valueReferences, (void)nValueReferences

fmi3Status fmi3GetFloat32(VR_ARGS, fmi3Float32 values[], size_t nValues)
{ UNUSED_VR, (void)values, (void)nValues; NOT_SUPPORTED(fmi3GetFloat32) }
fmi3Status fmi3GetInt8(VR_ARGS, fmi3Int8 values[], size_t nValues)
{ UNUSED_VR, (void)values, (void)nValues; NOT_SUPPORTED(fmi3GetInt8) }
fmi3Status fmi3GetUInt8(VR_ARGS, fmi3UInt8 values[], size_t nValues)
{ UNUSED_VR, (void)values, (void)nValues; NOT_SUPPORTED(fmi3GetUInt8) }
fmi3Status fmi3GetInt16(VR_ARGS, fmi3Int16 values[], size_t nValues)
{ UNUSED_VR, (void)values, (void)nValues; NOT_SUPPORTED(fmi3GetInt16) }
fmi3Status fmi3GetUInt16(VR_ARGS, fmi3UInt16 values[], size_t nValues)
{ UNUSED_VR, (void)values, (void)nValues; NOT_SUPPORTED(fmi3GetUInt16) }
fmi3Status fmi3GetUInt32(VR_ARGS, fmi3UInt32 values[], size_t nValues)
{ UNUSED_VR, (void)values, (void)nValues; NOT_SUPPORTED(fmi3GetUInt32) }
fmi3Status fmi3GetInt64(VR_ARGS, fmi3Int64 values[], size_t nValues)
{ UNUSED_VR, (void)values, (void)nValues; NOT_SUPPORTED(fmi3GetInt64) }
fmi3Status fmi3GetUInt64(VR_ARGS, fmi3UInt64 values[], size_t nValues)
{ UNUSED_VR, (void)values, (void)nValues; NOT_SUPPORTED(fmi3GetUInt64) }
fmi3Status fmi3GetBoolean(VR_ARGS, fmi3Boolean values[], size_t nValues)
{ UNUSED_VR, (void)values, (void)nValues; NOT_SUPPORTED(fmi3GetBoolean) }
fmi3Status fmi3GetBinary(VR_ARGS, size_t valueSizes[], fmi3Binary values[], size_t nValues)
{ UNUSED_VR, (void)valueSizes, (void)values, (void)nValues; NOT_SUPPORTED(fmi3GetBinary) }
fmi3Status fmi3GetClock(VR_ARGS, fmi3Clock values[])
{ UNUSED_VR, (void)values; NOT_SUPPORTED(fmi3GetClock) }

fmi3Status fmi3SetFloat32(VR_ARGS, const fmi3Float32 values[], size_t nValues)
{ UNUSED_VR, (void)values, (void)nValues; NOT_SUPPORTED(fmi3SetFloat32) }
fmi3Status fmi3SetInt8(VR_ARGS, const fmi3Int8 values[], size_t nValues)
{ UNUSED_VR, (void)values, (void)nValues; NOT_SUPPORTED(fmi3SetInt8) }
fmi3Status fmi3SetUInt8(VR_ARGS, const fmi3UInt8 values[], size_t nValues)
{ UNUSED_VR, (void)values, (void)nValues; NOT_SUPPORTED(fmi3SetUInt8) }
fmi3Status fmi3SetInt16(VR_ARGS, const fmi3Int16 values[], size_t nValues)
{ UNUSED_VR, (void)values, (void)nValues; NOT_SUPPORTED(fmi3SetInt16) }
fmi3Status fmi3SetUInt16(VR_ARGS, const fmi3UInt16 values[], size_t nValues)
{ UNUSED_VR, (void)values, (void)nValues; NOT_SUPPORTED(fmi3SetUInt16) }
fmi3Status fmi3SetUInt32(VR_ARGS, const fmi3UInt32 values[], size_t nValues)
{ UNUSED_VR, (void)values, (void)nValues; NOT_SUPPORTED(fmi3SetUInt32) }
fmi3Status fmi3SetInt64(VR_ARGS, const fmi3Int64 values[], size_t nValues)
{ UNUSED_VR, (void)values, (void)nValues; NOT_SUPPORTED(fmi3SetInt64) }
fmi3Status fmi3SetUInt64(VR_ARGS, const fmi3UInt64 values[], size_t nValues)
{ UNUSED_VR, (void)values, (void)nValues; NOT_SUPPORTED(fmi3SetUInt64) }
fmi3Status fmi3SetBoolean(VR_ARGS, const fmi3Boolean values[], size_t nValues)
{ UNUSED_VR, (void)values, (void)nValues; NOT_SUPPORTED(fmi3SetBoolean) }
fmi3Status fmi3SetBinary(VR_ARGS, const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{ UNUSED_VR, (void)valueSizes, (void)values, (void)nValues; NOT_SUPPORTED(fmi3SetBinary) }
fmi3Status fmi3SetClock(VR_ARGS, const fmi3Clock values[])
{ UNUSED_VR, (void)values; NOT_SUPPORTED(fmi3SetClock) }

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{ (void)valueReference, (void)nDependencies; NOT_SUPPORTED(fmi3GetNumberOfVariableDependencies) }
fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies)
{
    (void)dependent, (void)elementIndicesOfDependent, (void)independents, (void)elementIndicesOfIndependents;
    (void)dependencyKinds, (void)nDependencies;
    NOT_SUPPORTED(fmi3GetVariableDependencies)
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity;
    (void)nSensitivity;
    NOT_SUPPORTED(fmi3GetDirectionalDerivative)
}
fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity;
    (void)nSensitivity;
    NOT_SUPPORTED(fmi3GetAdjointDerivative)
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) NOT_SUPPORTED(fmi3EnterConfigurationMode)
fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) NOT_SUPPORTED(fmi3ExitConfigurationMode)

fmi3Status fmi3GetIntervalDecimal(VR_ARGS, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
{ UNUSED_VR, (void)intervals, (void)qualifiers; NOT_SUPPORTED(fmi3GetIntervalDecimal) }
fmi3Status fmi3GetIntervalFraction(VR_ARGS, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[])
{ UNUSED_VR, (void)counters, (void)resolutions, (void)qualifiers; NOT_SUPPORTED(fmi3GetIntervalFraction) }
fmi3Status fmi3GetShiftDecimal(VR_ARGS, fmi3Float64 shifts[])
{ UNUSED_VR, (void)shifts; NOT_SUPPORTED(fmi3GetShiftDecimal) }
fmi3Status fmi3GetShiftFraction(VR_ARGS, fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{ UNUSED_VR, (void)counters, (void)resolutions; NOT_SUPPORTED(fmi3GetShiftFraction) }
fmi3Status fmi3SetIntervalDecimal(VR_ARGS, const fmi3Float64 intervals[])
{ UNUSED_VR, (void)intervals; NOT_SUPPORTED(fmi3SetIntervalDecimal) }
fmi3Status fmi3SetIntervalFraction(VR_ARGS, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{ UNUSED_VR, (void)counters, (void)resolutions; NOT_SUPPORTED(fmi3SetIntervalFraction) }
fmi3Status fmi3SetShiftDecimal(VR_ARGS, const fmi3Float64 shifts[])
{ UNUSED_VR, (void)shifts; NOT_SUPPORTED(fmi3SetShiftDecimal) }
fmi3Status fmi3SetShiftFraction(VR_ARGS, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{ UNUSED_VR, (void)counters, (void)resolutions; NOT_SUPPORTED(fmi3SetShiftFraction) }
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) NOT_SUPPORTED(fmi3EvaluateDiscreteStates)

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) NOT_SUPPORTED(fmi3EnterContinuousTimeMode)
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint, (void)enterEventMode, (void)terminateSimulation;
    NOT_SUPPORTED(fmi3CompletedIntegratorStep)
}
fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) { (void)time; NOT_SUPPORTED(fmi3SetTime) }
fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{ (void)continuousStates, (void)nContinuousStates; NOT_SUPPORTED(fmi3SetContinuousStates) }
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates)
{ (void)derivatives, (void)nContinuousStates; NOT_SUPPORTED(fmi3GetContinuousStateDerivatives) }
fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators)
{ (void)eventIndicators, (void)nEventIndicators; NOT_SUPPORTED(fmi3GetEventIndicators) }
fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates)
{ (void)continuousStates, (void)nContinuousStates; NOT_SUPPORTED(fmi3GetContinuousStates) }
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates)
{ (void)nominals, (void)nContinuousStates; NOT_SUPPORTED(fmi3GetNominalsOfContinuousStates) }
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{ (void)nEventIndicators; NOT_SUPPORTED(fmi3GetNumberOfEventIndicators) }
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{ (void)nContinuousStates; NOT_SUPPORTED(fmi3GetNumberOfContinuousStates) }

fmi3Status fmi3GetOutputDerivatives(VR_ARGS, const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues)
{ UNUSED_VR, (void)orders, (void)values, (void)nValues; NOT_SUPPORTED(fmi3GetOutputDerivatives) }

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{ (void)clockReference, (void)activationTime; NOT_SUPPORTED(fmi3ActivateModelPartition) }
