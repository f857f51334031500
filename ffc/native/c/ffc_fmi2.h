/*
 * ffc_fmi2.h -- the FMI 2.0 co-simulation interface, as ffcore uses it.
 *
 * Written for ffcore from the text of the FMI 2.0 standard (section 2.1:
 * "C header files"; section 4.2: co-simulation). The names, types and
 * calling conventions below are fixed by the standard, so any FMI 2.0 host
 * can call an FMU built with this file, and a host can include this file to
 * call any FMI 2.0 FMU through dlopen/dlsym (each function has a *TYPE
 * typedef for that purpose). Only what a co-simulation FMU needs is here.
 *
 * Define FFC_FMI2_NO_PROTOTYPES before including to get the types only.
 */
#ifndef FFC_FMI2_H
#define FFC_FMI2_H

#include <stddef.h> /* size_t */

#ifdef __cplusplus
extern "C" {
#endif

/* ---------------------------------------------------------------- exporting */
#if defined(_WIN32) || defined(__CYGWIN__)
#define FFC_FMI2_EXPORT __declspec(dllexport)
#elif defined(__GNUC__) || defined(__clang__)
#define FFC_FMI2_EXPORT __attribute__((visibility("default")))
#else
#define FFC_FMI2_EXPORT
#endif

/* ---------------------------------------------------------------- platform types
 * The "default" platform of the standard: these are the types an FMU reports
 * through fmi2GetTypesPlatform() == "default". */
#define FFC_FMI2_TYPES_PLATFORM "default"
#define FFC_FMI2_VERSION "2.0"

typedef void *fmi2Component;            /* one FMU instance */
typedef void *fmi2ComponentEnvironment; /* the host's pointer, handed back to callbacks */
typedef void *fmi2FMUstate;             /* a saved copy of an instance's state */
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;

#define fmi2True 1
#define fmi2False 0

typedef enum {
    fmi2OK = 0,
    fmi2Warning = 1,
    fmi2Discard = 2,
    fmi2Error = 3,
    fmi2Fatal = 4,
    fmi2Pending = 5
} fmi2Status;

typedef enum {
    fmi2ModelExchange = 0,
    fmi2CoSimulation = 1
} fmi2Type;

typedef enum {
    fmi2DoStepStatus = 0,
    fmi2PendingStatus = 1,
    fmi2LastSuccessfulTime = 2,
    fmi2Terminated = 3
} fmi2StatusKind;

/* ---------------------------------------------------------------- callbacks
 * The logger's message is a printf format in the standard; ffcore's FMUs
 * always pass a finished message that contains no '%'. */
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment environment, fmi2String instanceName,
                                   fmi2Status status, fmi2String category, fmi2String message, ...);
typedef void *(*fmi2CallbackAllocateMemory)(size_t nobj, size_t size); /* zeroed, like calloc */
typedef void (*fmi2CallbackFreeMemory)(void *obj);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment environment, fmi2Status status);

typedef struct {
    fmi2CallbackLogger logger;
    fmi2CallbackAllocateMemory allocateMemory;
    fmi2CallbackFreeMemory freeMemory;
    fmi2StepFinished stepFinished;
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

/* ---------------------------------------------------------------- function types
 * Common to model exchange and co-simulation. */
typedef const char *fmi2GetTypesPlatformTYPE(void);
typedef const char *fmi2GetVersionTYPE(void);
typedef fmi2Status fmi2SetDebugLoggingTYPE(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                                           const fmi2String categories[]);
typedef fmi2Component fmi2InstantiateTYPE(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                          fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                                          fmi2Boolean visible, fmi2Boolean loggingOn);
typedef void fmi2FreeInstanceTYPE(fmi2Component c);
typedef fmi2Status fmi2SetupExperimentTYPE(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                                           fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime);
typedef fmi2Status fmi2EnterInitializationModeTYPE(fmi2Component c);
typedef fmi2Status fmi2ExitInitializationModeTYPE(fmi2Component c);
typedef fmi2Status fmi2TerminateTYPE(fmi2Component c);
typedef fmi2Status fmi2ResetTYPE(fmi2Component c);

typedef fmi2Status fmi2GetRealTYPE(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]);
typedef fmi2Status fmi2GetIntegerTYPE(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                      fmi2Integer value[]);
typedef fmi2Status fmi2GetBooleanTYPE(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                      fmi2Boolean value[]);
typedef fmi2Status fmi2GetStringTYPE(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                     fmi2String value[]);
typedef fmi2Status fmi2SetRealTYPE(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                   const fmi2Real value[]);
typedef fmi2Status fmi2SetIntegerTYPE(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                      const fmi2Integer value[]);
typedef fmi2Status fmi2SetBooleanTYPE(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                      const fmi2Boolean value[]);
typedef fmi2Status fmi2SetStringTYPE(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                     const fmi2String value[]);

typedef fmi2Status fmi2GetFMUstateTYPE(fmi2Component c, fmi2FMUstate *state);
typedef fmi2Status fmi2SetFMUstateTYPE(fmi2Component c, fmi2FMUstate state);
typedef fmi2Status fmi2FreeFMUstateTYPE(fmi2Component c, fmi2FMUstate *state);
typedef fmi2Status fmi2SerializedFMUstateSizeTYPE(fmi2Component c, fmi2FMUstate state, size_t *size);
typedef fmi2Status fmi2SerializeFMUstateTYPE(fmi2Component c, fmi2FMUstate state, fmi2Byte serializedState[],
                                             size_t size);
typedef fmi2Status fmi2DeSerializeFMUstateTYPE(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                               fmi2FMUstate *state);
typedef fmi2Status fmi2GetDirectionalDerivativeTYPE(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                                    size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                                    size_t nKnown, const fmi2Real dvKnown[],
                                                    fmi2Real dvUnknown[]);

/* Co-simulation only. */
typedef fmi2Status fmi2SetRealInputDerivativesTYPE(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                   const fmi2Integer order[], const fmi2Real value[]);
typedef fmi2Status fmi2GetRealOutputDerivativesTYPE(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                    const fmi2Integer order[], fmi2Real value[]);
typedef fmi2Status fmi2DoStepTYPE(fmi2Component c, fmi2Real currentCommunicationPoint,
                                  fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint);
typedef fmi2Status fmi2CancelStepTYPE(fmi2Component c);
typedef fmi2Status fmi2GetStatusTYPE(fmi2Component c, const fmi2StatusKind s, fmi2Status *value);
typedef fmi2Status fmi2GetRealStatusTYPE(fmi2Component c, const fmi2StatusKind s, fmi2Real *value);
typedef fmi2Status fmi2GetIntegerStatusTYPE(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value);
typedef fmi2Status fmi2GetBooleanStatusTYPE(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value);
typedef fmi2Status fmi2GetStringStatusTYPE(fmi2Component c, const fmi2StatusKind s, fmi2String *value);

/* ---------------------------------------------------------------- the exported functions */
#ifndef FFC_FMI2_NO_PROTOTYPES
FFC_FMI2_EXPORT fmi2GetTypesPlatformTYPE fmi2GetTypesPlatform;
FFC_FMI2_EXPORT fmi2GetVersionTYPE fmi2GetVersion;
FFC_FMI2_EXPORT fmi2SetDebugLoggingTYPE fmi2SetDebugLogging;
FFC_FMI2_EXPORT fmi2InstantiateTYPE fmi2Instantiate;
FFC_FMI2_EXPORT fmi2FreeInstanceTYPE fmi2FreeInstance;
FFC_FMI2_EXPORT fmi2SetupExperimentTYPE fmi2SetupExperiment;
FFC_FMI2_EXPORT fmi2EnterInitializationModeTYPE fmi2EnterInitializationMode;
FFC_FMI2_EXPORT fmi2ExitInitializationModeTYPE fmi2ExitInitializationMode;
FFC_FMI2_EXPORT fmi2TerminateTYPE fmi2Terminate;
FFC_FMI2_EXPORT fmi2ResetTYPE fmi2Reset;
FFC_FMI2_EXPORT fmi2GetRealTYPE fmi2GetReal;
FFC_FMI2_EXPORT fmi2GetIntegerTYPE fmi2GetInteger;
FFC_FMI2_EXPORT fmi2GetBooleanTYPE fmi2GetBoolean;
FFC_FMI2_EXPORT fmi2GetStringTYPE fmi2GetString;
FFC_FMI2_EXPORT fmi2SetRealTYPE fmi2SetReal;
FFC_FMI2_EXPORT fmi2SetIntegerTYPE fmi2SetInteger;
FFC_FMI2_EXPORT fmi2SetBooleanTYPE fmi2SetBoolean;
FFC_FMI2_EXPORT fmi2SetStringTYPE fmi2SetString;
FFC_FMI2_EXPORT fmi2GetFMUstateTYPE fmi2GetFMUstate;
FFC_FMI2_EXPORT fmi2SetFMUstateTYPE fmi2SetFMUstate;
FFC_FMI2_EXPORT fmi2FreeFMUstateTYPE fmi2FreeFMUstate;
FFC_FMI2_EXPORT fmi2SerializedFMUstateSizeTYPE fmi2SerializedFMUstateSize;
FFC_FMI2_EXPORT fmi2SerializeFMUstateTYPE fmi2SerializeFMUstate;
FFC_FMI2_EXPORT fmi2DeSerializeFMUstateTYPE fmi2DeSerializeFMUstate;
FFC_FMI2_EXPORT fmi2GetDirectionalDerivativeTYPE fmi2GetDirectionalDerivative;
FFC_FMI2_EXPORT fmi2SetRealInputDerivativesTYPE fmi2SetRealInputDerivatives;
FFC_FMI2_EXPORT fmi2GetRealOutputDerivativesTYPE fmi2GetRealOutputDerivatives;
FFC_FMI2_EXPORT fmi2DoStepTYPE fmi2DoStep;
FFC_FMI2_EXPORT fmi2CancelStepTYPE fmi2CancelStep;
FFC_FMI2_EXPORT fmi2GetStatusTYPE fmi2GetStatus;
FFC_FMI2_EXPORT fmi2GetRealStatusTYPE fmi2GetRealStatus;
FFC_FMI2_EXPORT fmi2GetIntegerStatusTYPE fmi2GetIntegerStatus;
FFC_FMI2_EXPORT fmi2GetBooleanStatusTYPE fmi2GetBooleanStatus;
FFC_FMI2_EXPORT fmi2GetStringStatusTYPE fmi2GetStringStatus;
#endif

#ifdef __cplusplus
}
#endif

#endif /* FFC_FMI2_H */
