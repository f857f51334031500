/*
 * ilc_fmi2.c -- the FMI 2.0 co-simulation interface of the native ILC controller.
 *
 * Compiled against the official FMI 2.0 headers (fmi2Functions.h, shipped in sources/). One
 * instance owns one Controller (ilc_controller.c), allocated through the host's allocateMemory;
 * nothing here is global and mutable. The FMI 2.0 state machine: instantiated -> initialization
 * mode -> step mode -> terminated; an fmi2Error puts the instance in the error state, from which
 * fmi2Terminate, fmi2Reset, fmi2SetFMUstate, fmi2Get* and fmi2FreeInstance are accepted. Calls in
 * the wrong state or naming unknown variables are refused with fmi2Error and a logged reason.
 * Errors and warnings are always logged; information (category logAll) after fmi2SetDebugLogging
 * or with loggingOn.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2_common.h"
#include "ilc_controller.h"

#define SET_PHASES (IN(PHASE_INSTANTIATED) | IN(PHASE_INITIALIZATION) | IN(PHASE_STEP))

typedef struct {
    Fmu2Log log; /* the host's logger, the instance name, the categories on */
    fmi2CallbackAllocateMemory allocate;
    fmi2CallbackFreeMemory release;
    Phase phase;
    double start_time;
    Controller *ctl;
} Instance;

/* ------------------------------------------------------------------ logging */
static void emit(const Instance *in, fmi2Status status, int category, const char *message)
{
    fmu2_emit(&in->log, status, category, message);
}

/* the controller's messages: 0 information, 1 warning, 3 error */
static void controller_log(void *env, int status, const char *message)
{
    const Instance *in = (const Instance *)env;
    if (status >= 3) {
        emit(in, fmi2Error, CAT_ERROR, message);
    } else if (status == 1) {
        emit(in, fmi2Warning, CAT_WARNING, message);
    } else {
        emit(in, fmi2OK, CAT_ALL, message);
    }
}

static fmi2Status refuse(Instance *in, const char *fmt, ...)
{
    char msg[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    emit(in, fmi2Error, CAT_ERROR, msg);
    return fmi2Error;
}

#define CHECK(c, function, phases)                              \
    Instance *in = (Instance *)(c);                             \
    if (in == NULL) {                                           \
        return fmi2Error;                                       \
    }                                                           \
    if (!fmu2_allowed(&in->log, in->phase, function, phases)) { \
        return fmi2Error;                                       \
    }

/* ------------------------------------------------------------------ inquiry */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    CHECK(c, "fmi2SetDebugLogging", ANY_PHASE)
    return fmu2_set_debug_logging(&in->log, loggingOn, nCategories, categories);
}

/* ------------------------------------------------------------------ life cycle */
fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    Instance *in;
    JsonAllocator alloc;
    const char *name = (instanceName != NULL && instanceName[0] != '\0') ? instanceName : ctl_model_identifier();
    size_t len;
    int k;
    (void)fmuResourceLocation; /* the model is compiled in: no resources are read */
    (void)visible;
    if (functions == NULL) {
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        fmu2_early_error(functions, name, "fmi2Instantiate: this FMU is co-simulation only");
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, ctl_guid()) != 0) {
        fmu2_early_error(functions, name, "fmi2Instantiate: the GUID does not match this binary's; the binary and "
                                     "modelDescription.xml come from different builds");
        return NULL;
    }
    alloc.allocate = functions->allocateMemory ? functions->allocateMemory : calloc;
    alloc.release = functions->freeMemory ? functions->freeMemory : free;
    in = (Instance *)alloc.allocate(1, sizeof(Instance));
    if (in == NULL) {
        fmu2_early_error(functions, name, "fmi2Instantiate: out of memory");
        return NULL;
    }
    in->log.logger = functions->logger;
    in->allocate = alloc.allocate;
    in->release = alloc.release;
    in->log.environment = functions->componentEnvironment;
    for (k = 0; k < N_CATEGORIES; k++) in->log.on[k] = loggingOn != fmi2False;
    len = strlen(name);
    in->log.name = (char *)alloc.allocate(len + 1, 1);
    if (in->log.name != NULL) {
        memcpy(in->log.name, name, len + 1);
        in->ctl = ctl_create(&alloc, controller_log, in);
    }
    if (in->log.name == NULL || in->ctl == NULL) {
        fmu2_early_error(functions, name, "fmi2Instantiate: out of memory");
        if (in->log.name) alloc.release(in->log.name);
        alloc.release(in);
        return NULL;
    }
    in->phase = PHASE_INSTANTIATED;
    return in;
}

void fmi2FreeInstance(fmi2Component c)
{
    Instance *in = (Instance *)c;
    if (in == NULL) {
        return;
    }
    ctl_destroy(in->ctl);
    in->release(in->log.name);
    in->release(in);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    CHECK(c, "fmi2SetupExperiment", IN(PHASE_INSTANTIATED))
    (void)toleranceDefined, (void)tolerance, (void)stopTimeDefined, (void)stopTime;
    if (!isfinite(startTime)) {
        return refuse(in, "fmi2SetupExperiment: startTime is not finite");
    }
    in->start_time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    CHECK(c, "fmi2EnterInitializationMode", IN(PHASE_INSTANTIATED))
    in->phase = PHASE_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    CHECK(c, "fmi2ExitInitializationMode", IN(PHASE_INITIALIZATION))
    if (ctl_initialize(in->ctl, in->start_time) != 0) {
        in->phase = PHASE_ERROR;
        return fmi2Error;
    }
    in->phase = PHASE_STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    CHECK(c, "fmi2Terminate", IN(PHASE_STEP) | IN(PHASE_ERROR))
    if (ctl_terminate(in->ctl, in->phase == PHASE_STEP) != 0) { /* the learning-state file was not written */
        in->phase = PHASE_ERROR;
        return fmi2Error;
    }
    in->phase = PHASE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    CHECK(c, "fmi2Reset", ANY_PHASE)
    in->start_time = 0.0;
    if (ctl_reset(in->ctl) != 0) { /* reset, but the last trial's state file was not written */
        in->phase = PHASE_ERROR;
        return fmi2Error;
    }
    in->phase = PHASE_INSTANTIATED;
    return fmi2OK;
}

/* ------------------------------------------------------------------ get and set */
static const CtlVariable *variable(Instance *in, const char *function, fmi2ValueReference vr, CtlType type)
{
    static const char *const TYPE_NAME[] = {"Real", "Integer", "String"};
    const CtlVariable *v = ctl_variable(vr);
    char msg[256];
    if (v == NULL || v->type != type) {
        snprintf(msg, sizeof msg, "%s: no %s variable has value reference %u", function, TYPE_NAME[type], vr);
        emit(in, fmi2Error, CAT_ERROR, msg);
        return NULL;
    }
    return v;
}

/* may `v` be set now? (inputs in any of SET_PHASES, parameters before step mode) */
static int settable(Instance *in, const char *function, const CtlVariable *v)
{
    char msg[256];
    if (v->causality == CTL_OUTPUT) {
        snprintf(msg, sizeof msg, "%s: %s is an output; it cannot be set", function, v->name);
    } else if (v->causality == CTL_PARAMETER && in->phase == PHASE_STEP) {
        snprintf(msg, sizeof msg, "%s: %s is a fixed parameter; set it before fmi2ExitInitializationMode", function,
                 v->name);
    } else {
        return 1;
    }
    emit(in, fmi2Error, CAT_ERROR, msg);
    return 0;
}

/* may every variable of a get (set = 0) or set call be read or written now? */
static int check_call(Instance *in, const char *fn, const fmi2ValueReference vr[], size_t nvr, CtlType type, int set)
{
    size_t i;
    for (i = 0; i < nvr; i++) {
        const CtlVariable *v = variable(in, fn, vr[i], type);
        if (v == NULL || (set && !settable(in, fn, v))) return 0;
    }
    return 1;
}

/* the Get and Set functions of every type */
static fmi2Status get_values(fmi2Component c, const char *fn, CtlType type, const fmi2ValueReference vr[], size_t nvr,
                             void *values)
{
    CHECK(c, fn, ANY_PHASE)
    if (!check_call(in, fn, vr, nvr, type, 0)) return fmi2Error;
    ctl_get_values(in->ctl, type, vr, nvr, values);
    return fmi2OK;
}

static fmi2Status set_values(fmi2Component c, const char *fn, CtlType type, const fmi2ValueReference vr[], size_t nvr,
                             const void *values)
{
    CHECK(c, fn, SET_PHASES)
    if (!check_call(in, fn, vr, nvr, type, 1)) return fmi2Error; /* the whole call, before any change */
    if (ctl_set_values(in->ctl, type, vr, nvr, values) != 0) return refuse(in, "%s: out of memory", fn);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    return get_values(c, "fmi2GetReal", CTL_REAL, vr, nvr, value);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    return set_values(c, "fmi2SetReal", CTL_REAL, vr, nvr, value);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    return get_values(c, "fmi2GetInteger", CTL_INTEGER, vr, nvr, value);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    return set_values(c, "fmi2SetInteger", CTL_INTEGER, vr, nvr, value);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    CHECK(c, "fmi2GetBoolean", ANY_PHASE)
    (void)value;
    if (nvr > 0) return refuse(in, "fmi2GetBoolean: this FMU has no Boolean variables (value reference %u)", vr[0]);
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    CHECK(c, "fmi2SetBoolean", ANY_PHASE)
    (void)value;
    if (nvr > 0) return refuse(in, "fmi2SetBoolean: this FMU has no Boolean variables (value reference %u)", vr[0]);
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    return get_values(c, "fmi2GetString", CTL_STRING, vr, nvr, (void *)value);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    return set_values(c, "fmi2SetString", CTL_STRING, vr, nvr, value);
}

/* ------------------------------------------------------------------ FMU state */
static CtlSnapshot *checked(Instance *in, const char *function, fmi2FMUstate state)
{
    if (!ctl_snapshot_check(state)) {
        refuse(in, "%s: the FMU state is not one of this FMU's (null or freed)", function);
        return NULL;
    }
    return (CtlSnapshot *)state;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    CtlSnapshot *reuse = NULL, *s;
    CHECK(c, "fmi2GetFMUstate", ANY_PHASE)
    if (state == NULL) return refuse(in, "fmi2GetFMUstate: state is a null pointer");
    if (*state != NULL && (reuse = checked(in, "fmi2GetFMUstate", *state)) == NULL) return fmi2Error;
    s = ctl_snapshot_take(in->ctl, reuse, (int)in->phase);
    if (s == NULL) return refuse(in, "fmi2GetFMUstate: out of memory");
    *state = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    CtlSnapshot *s;
    int phase;
    CHECK(c, "fmi2SetFMUstate", ANY_PHASE)
    if ((s = checked(in, "fmi2SetFMUstate", state)) == NULL) return fmi2Error;
    if (ctl_snapshot_restore(in->ctl, s, &phase) != 0) return fmi2Error;
    in->phase = (Phase)phase;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    CtlSnapshot *s;
    CHECK(c, "fmi2FreeFMUstate", ANY_PHASE)
    if (state == NULL || *state == NULL) return fmi2OK;
    if ((s = checked(in, "fmi2FreeFMUstate", *state)) == NULL) return fmi2Error;
    ctl_snapshot_free(in->ctl, s);
    *state = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    CtlSnapshot *s;
    CHECK(c, "fmi2SerializedFMUstateSize", ANY_PHASE)
    if ((s = checked(in, "fmi2SerializedFMUstateSize", state)) == NULL || size == NULL) return fmi2Error;
    *size = ctl_serialized_size(s);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte serializedState[], size_t size)
{
    CtlSnapshot *s;
    CHECK(c, "fmi2SerializeFMUstate", ANY_PHASE)
    if ((s = checked(in, "fmi2SerializeFMUstate", state)) == NULL) return fmi2Error;
    if (serializedState == NULL || size < ctl_serialized_size(s)) {
        return refuse(in, "fmi2SerializeFMUstate: the buffer is null or too small (%lu bytes needed)",
                      (unsigned long)ctl_serialized_size(s));
    }
    ctl_serialize(s, (unsigned char *)serializedState);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *state)
{
    CtlSnapshot *reuse = NULL, *s;
    CHECK(c, "fmi2DeSerializeFMUstate", ANY_PHASE)
    if (state == NULL || serializedState == NULL) {
        return refuse(in, "fmi2DeSerializeFMUstate: a null pointer");
    }
    if (*state != NULL && (reuse = checked(in, "fmi2DeSerializeFMUstate", *state)) == NULL) return fmi2Error;
    s = ctl_deserialize(in->ctl, (const unsigned char *)serializedState, size, reuse, PHASE_ERROR);
    if (s == NULL) return fmi2Error;
    *state = s;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    CHECK(c, "fmi2GetDirectionalDerivative", ANY_PHASE)
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    return refuse(in, "fmi2GetDirectionalDerivative: not provided (providesDirectionalDerivative=false)");
}

/* ------------------------------------------------------------------ co-simulation */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    CHECK(c, "fmi2SetRealInputDerivatives", ANY_PHASE)
    (void)vr, (void)order, (void)value;
    if (nvr == 0) return fmi2OK;
    return refuse(in, "fmi2SetRealInputDerivatives: the position is sampled, not interpolated "
                      "(canInterpolateInputs=false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    CHECK(c, "fmi2GetRealOutputDerivatives", ANY_PHASE)
    (void)vr, (void)order, (void)value;
    if (nvr == 0) return fmi2OK;
    return refuse(in, "fmi2GetRealOutputDerivatives: not provided (maxOutputDerivativeOrder=0)");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    CHECK(c, "fmi2DoStep", IN(PHASE_STEP))
    (void)noSetFMUStatePriorToCurrentPoint;
    if (ctl_step(in->ctl, currentCommunicationPoint, communicationStepSize) != 0) {
        in->phase = PHASE_ERROR;
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    CHECK(c, "fmi2CancelStep", ANY_PHASE)
    return refuse(in, "fmi2CancelStep: fmi2DoStep always completes before it returns");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    CHECK(c, "fmi2GetStatus", ANY_PHASE)
    (void)s, (void)value;
    return fmi2Discard; /* only meaningful after fmi2Pending, which this FMU never returns */
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    CHECK(c, "fmi2GetRealStatus", ANY_PHASE)
    if (s == fmi2LastSuccessfulTime && value != NULL) {
        *value = ctl_time(in->ctl);
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    CHECK(c, "fmi2GetIntegerStatus", ANY_PHASE)
    (void)s, (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    CHECK(c, "fmi2GetBooleanStatus", ANY_PHASE)
    if (s == fmi2Terminated && value != NULL) {
        *value = fmi2False; /* the controller never asks to stop */
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    CHECK(c, "fmi2GetStringStatus", ANY_PHASE)
    (void)s, (void)value;
    return fmi2Discard;
}
