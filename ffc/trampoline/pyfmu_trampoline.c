/*
 * pyfmu_trampoline.c -- lets a plain C host (fmusim, the FMU Compliance Checker, Ecos, ...) run a
 * pythonfmu FMU. Written for ffcore; see ffc/trampoline/__init__.py and docs/design/c_hosts.md.
 *
 * pythonfmu's binary calls the Python C API but does not link libpython: it runs only in a process
 * that already has Python's symbols in its global scope. This library takes the place of that binary
 * in binaries/<platform>/ (the original sits beside it, renamed) and, at the first fmi2Instantiate:
 *
 *   1. if the process has no initialised Python (a C host): opens the libpython the FMU was built
 *      with, RTLD_GLOBAL (so Python's own extension modules, loaded later, find its symbols) and
 *      RTLD_NODELETE, and initialises the interpreter as the build interpreter would start
 *      (isolated configuration, `executable` = the build interpreter, so its virtual environment
 *      and site-packages are found; no signal handlers, so the host keeps Ctrl-C); then releases
 *      the GIL: pythonfmu takes it with PyGILState_Ensure in every call, from any thread.
 *      A Python host (fmpy) already has an initialised interpreter: nothing is done.
 *   2. opens pythonfmu's binary RTLD_LOCAL and forwards every FMI 2.0 function to it.
 *
 * Teardown. The interpreter is never finalised: it lives until the process ends, and at exit() no
 * Python code runs after the destructors of the libraries Python loaded (libgfortran, OpenBLAS);
 * pythonfmu's PyState is released once, before its destructors run (see load()).
 * pythonfmu's own binary (0.7, with PythonFMU PR #213) finalises only an interpreter it started
 * itself, which it never does here because the interpreter already runs. Same idea as #213 --
 * initialise once, keep it alive for the process, finalise (here: never) from one place -- taken
 * one step further, since a finalisation inside exit() is what aborted.
 *
 * Build (ffc/trampoline/__init__.py does it): a C99 compiler, -fPIC -shared, the FMI 2.0 headers
 * (fmpy's c-code), Python.h of the build interpreter (for PyConfig only: libpython is never linked,
 * its functions are looked up with dlsym), -ldl -lpthread, and trampoline_config.h defining
 * FFC_LIBPYTHON, FFC_PYTHON_EXECUTABLE and FFC_REAL_BINARY.
 */
#define _GNU_SOURCE
#include <Python.h>

#include <dlfcn.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "trampoline_config.h"

/* ------------------------------------------------------------------ the real binary's functions */
#define FFC_FMI2_FUNCTIONS(X) \
    X(fmi2SetDebugLogging) X(fmi2Instantiate) X(fmi2FreeInstance) X(fmi2SetupExperiment) \
    X(fmi2EnterInitializationMode) X(fmi2ExitInitializationMode) X(fmi2Terminate) X(fmi2Reset) \
    X(fmi2GetReal) X(fmi2GetInteger) X(fmi2GetBoolean) X(fmi2GetString) \
    X(fmi2SetReal) X(fmi2SetInteger) X(fmi2SetBoolean) X(fmi2SetString) \
    X(fmi2GetFMUstate) X(fmi2SetFMUstate) X(fmi2FreeFMUstate) X(fmi2SerializedFMUstateSize) \
    X(fmi2SerializeFMUstate) X(fmi2DeSerializeFMUstate) X(fmi2GetDirectionalDerivative) \
    X(fmi2SetRealInputDerivatives) X(fmi2GetRealOutputDerivatives) X(fmi2DoStep) X(fmi2CancelStep) \
    X(fmi2GetStatus) X(fmi2GetRealStatus) X(fmi2GetIntegerStatus) X(fmi2GetBooleanStatus) \
    X(fmi2GetStringStatus)

#define FFC_FIELD(name) name##TYPE *name;
static struct { FFC_FMI2_FUNCTIONS(FFC_FIELD) } real;
#undef FFC_FIELD

static void *real_handle;
static void (*real_reset)(void);

static void reset_pythonfmu(void) {
    if (real_reset) real_reset(); /* drops pythonfmu's PyState (the interpreter it did not start stays) */
}
static char load_error[2048];
static pthread_once_t load_once = PTHREAD_ONCE_INIT;

static void fail(const char *what, const char *detail) {
    snprintf(load_error, sizeof load_error, "%s%s%s", what, detail ? ": " : "", detail ? detail : "");
}

/* Start the interpreter of the build environment unless the process already runs one. */
static int start_python(void) {
    int (*is_initialized)(void) = (int (*)(void))dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    if (is_initialized && is_initialized()) return 1; /* a Python host: use its interpreter */

    void *py = dlopen(FFC_LIBPYTHON, RTLD_NOW | RTLD_GLOBAL | RTLD_NODELETE);
    if (!py) {
        fail("this FMU runs Python code and was built with the Python library " FFC_LIBPYTHON
             ", which cannot be loaded (rebuild the FMU on this machine, or run it from Python)", dlerror());
        return 0;
    }
#define FFC_PY(name) __typeof__(&name) p_##name = (__typeof__(&name))dlsym(py, #name); \
    if (!p_##name) { fail("the Python library " FFC_LIBPYTHON " has no " #name, NULL); return 0; }
    FFC_PY(Py_IsInitialized) FFC_PY(PyConfig_InitIsolatedConfig) FFC_PY(PyConfig_SetBytesString)
    FFC_PY(Py_InitializeFromConfig) FFC_PY(PyStatus_Exception) FFC_PY(PyConfig_Clear) FFC_PY(PyEval_SaveThread)
#undef FFC_PY
    if (p_Py_IsInitialized()) return 1;

    PyConfig config;
    p_PyConfig_InitIsolatedConfig(&config);
    config.install_signal_handlers = 0; /* the host owns SIGINT */
    config.parse_argv = 0;
    config.site_import = 1;
    PyStatus status = p_PyConfig_SetBytesString(&config, &config.executable, FFC_PYTHON_EXECUTABLE);
    if (!p_PyStatus_Exception(status)) status = p_Py_InitializeFromConfig(&config);
    p_PyConfig_Clear(&config);
    if (p_PyStatus_Exception(status)) {
        fail("Python (" FFC_PYTHON_EXECUTABLE ") could not start",
             status.err_msg ? status.err_msg : "no reason given");
        return 0;
    }
    (void)p_PyEval_SaveThread(); /* release the GIL; the thread state is never restored (see teardown) */
    return 1;
}

static void load(void) {
    if (!start_python()) return;
    Dl_info self;
    if (!dladdr((void *)&load, &self) || !self.dli_fname) {
        fail("cannot find the folder of this FMU's binary", NULL);
        return;
    }
    char path[4096];
    const char *slash = strrchr(self.dli_fname, '/');
    int dir = slash ? (int)(slash - self.dli_fname) : 0;
    if (snprintf(path, sizeof path, "%.*s%s" FFC_REAL_BINARY, dir, self.dli_fname, slash ? "/" : "")
            >= (int)sizeof path) {
        fail("the path of this FMU's binary is too long", self.dli_fname);
        return;
    }
    real_handle = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!real_handle) {
        fail("cannot load pythonfmu's binary", dlerror());
        return;
    }
#define FFC_RESOLVE(name) real.name = (name##TYPE *)dlsym(real_handle, #name); \
    if (!real.name) { fail("pythonfmu's binary " FFC_REAL_BINARY " has no " #name, NULL); return; }
    FFC_FMI2_FUNCTIONS(FFC_RESOLVE)
#undef FFC_RESOLVE
    /* pythonfmu's teardown releases its static std::shared_ptr<PyState> twice: the C++ static destructor
     * (run by exit() or dlclose through __cxa_finalize) frees the control block, then its
     * __attribute__((destructor)) assigns nullptr to the destroyed shared_ptr and decrements the freed
     * block (a heap corruption that aborts later, e.g. in libgfortran's close handler). Releasing it
     * once, through pythonfmu's own finalizePythonInterpreter(), before either runs leaves both with a
     * null pointer. atexit() from this library is registered against it (__dso_handle): it runs at
     * exit() before pythonfmu's static destructors (registered earlier), and at dlclose of this
     * library before unload() closes pythonfmu's binary. */
    real_reset = (void (*)(void))dlsym(real_handle, "finalizePythonInterpreter");
    if (real_reset) atexit(reset_pythonfmu);
    load_error[0] = '\0';
}

__attribute__((destructor)) static void unload(void) {
    if (real_handle) dlclose(real_handle); /* pythonfmu's destructor: nothing to finalise (see above) */
}

/* "file:///a%20b", "file:/a%20b" or "file://localhost/a%20b" -> "file:///a b" (what pythonfmu parses). */
static char *normalise_resources(const char *uri) {
    if (!uri) return NULL;
    const char *p = uri;
    if (strncmp(p, "file:", 5) == 0) {
        p += 5;
        if (strncmp(p, "//", 2) == 0) {
            p += 2;
            if (*p != '/') p = strchr(p, '/') ? strchr(p, '/') : p; /* skip the authority */
        }
    }
    size_t n = strlen(p);
    char *out = malloc(n + 8);
    if (!out) return NULL;
    char *o = out + sprintf(out, "file://");
    for (; *p; ++p) {
        unsigned hex;
        if (p[0] == '%' && p[1] && p[2] && sscanf(p + 1, "%2x", &hex) == 1) {
            *o++ = (char)hex;
            p += 2;
        } else {
            *o++ = *p;
        }
    }
    *o = '\0';
    return out;
}

/* ------------------------------------------------------------------ the FMI 2.0 functions */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    pthread_once(&load_once, load);
    if (load_error[0] || !real.fmi2Instantiate) {
        if (functions && functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError", "%s",
                              load_error[0] ? load_error : "pythonfmu's binary is not loaded");
        return NULL;
    }
    char *resources = normalise_resources(fmuResourceLocation);
    fmi2Component c = real.fmi2Instantiate(instanceName, fmuType, fmuGUID,
                                           resources ? resources : fmuResourceLocation, functions, visible,
                                           loggingOn);
    free(resources);
    return c;
}

void fmi2FreeInstance(fmi2Component c) {
    if (c) real.fmi2FreeInstance(c);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    return real.fmi2SetDebugLogging(c, loggingOn, nCategories, categories);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    return real.fmi2SetupExperiment(c, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return real.fmi2EnterInitializationMode(c); }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return real.fmi2ExitInitializationMode(c); }
fmi2Status fmi2Terminate(fmi2Component c) { return real.fmi2Terminate(c); }
fmi2Status fmi2Reset(fmi2Component c) { return real.fmi2Reset(c); }

#define FFC_GETSET(name, type) \
    fmi2Status name(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, type value[]) { \
        return real.name(c, vr, nvr, value); \
    }
FFC_GETSET(fmi2GetReal, fmi2Real)
FFC_GETSET(fmi2GetInteger, fmi2Integer)
FFC_GETSET(fmi2GetBoolean, fmi2Boolean)
FFC_GETSET(fmi2GetString, fmi2String)
FFC_GETSET(fmi2SetReal, const fmi2Real)
FFC_GETSET(fmi2SetInteger, const fmi2Integer)
FFC_GETSET(fmi2SetBoolean, const fmi2Boolean)
FFC_GETSET(fmi2SetString, const fmi2String)
#undef FFC_GETSET

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { return real.fmi2GetFMUstate(c, s); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { return real.fmi2SetFMUstate(c, s); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { return real.fmi2FreeFMUstate(c, s); }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *size) {
    return real.fmi2SerializedFMUstateSize(c, s, size);
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte bytes[], size_t size) {
    return real.fmi2SerializeFMUstate(c, s, bytes, size);
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *s) {
    return real.fmi2DeSerializeFMUstate(c, bytes, size, s);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    return real.fmi2GetDirectionalDerivative(c, vUnknown_ref, nUnknown, vKnown_ref, nKnown, dvKnown, dvUnknown);
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    return real.fmi2SetRealInputDerivatives(c, vr, nvr, order, value);
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    return real.fmi2GetRealOutputDerivatives(c, vr, nvr, order, value);
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    return real.fmi2DoStep(c, currentCommunicationPoint, communicationStepSize, noSetFMUStatePriorToCurrentPoint);
}
fmi2Status fmi2CancelStep(fmi2Component c) { return real.fmi2CancelStep(c); }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    return real.fmi2GetStatus(c, s, value);
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    return real.fmi2GetRealStatus(c, s, value);
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    return real.fmi2GetIntegerStatus(c, s, value);
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    return real.fmi2GetBooleanStatus(c, s, value);
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    return real.fmi2GetStringStatus(c, s, value);
}
