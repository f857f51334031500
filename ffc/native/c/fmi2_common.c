/*
 * fmi2_common.c -- what the FMI 2.0 FMUs share; see fmi2_common.h.
 */
#include "fmi2_common.h"

#include <stdarg.h>
#include <stdio.h>
#include <string.h>

static const char *const PHASE_NAME[] = {"the instantiated state", "initialization mode", "step mode",
                                         "the terminated state", "the error state"};
static const char *const CATEGORY[] = {"logStatusError", "logStatusWarning", "logAll"};

void fmu2_emit(const Fmu2Log *log, fmi2Status status, int category, const char *message)
{
    char buf[4096];
    size_t i, j;
    if (log->logger == NULL || !(status >= fmi2Warning || log->on[category])) {
        return;
    }
    for (i = 0, j = 0; message[i] != '\0' && j + 2 < sizeof buf; i++) { /* the logger reads a printf format */
        buf[j++] = message[i];
        if (message[i] == '%') {
            buf[j++] = '%';
        }
    }
    buf[j] = '\0';
    log->logger(log->environment, log->name, status, CATEGORY[category], buf);
}

void fmu2_logf(const Fmu2Log *log, fmi2Status status, int category, const char *fmt, ...)
{
    char msg[1024];
    va_list ap;
    if (log->logger == NULL || !(status >= fmi2Warning || log->on[category])) {
        return;
    }
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    fmu2_emit(log, status, category, msg);
}

int fmu2_allowed(const Fmu2Log *log, Phase phase, const char *function, unsigned phases)
{
    if (phases & IN(phase)) {
        return 1;
    }
    fmu2_logf(log, fmi2Error, CAT_ERROR, "%s is not allowed in %s", function, PHASE_NAME[phase]);
    return 0;
}

fmi2Status fmu2_set_debug_logging(Fmu2Log *log, fmi2Boolean loggingOn, size_t nCategories,
                                  const fmi2String categories[])
{
    size_t i;
    int k;
    if (nCategories == 0) {
        for (k = 0; k < N_CATEGORIES; k++) log->on[k] = loggingOn != fmi2False;
        return fmi2OK;
    }
    for (i = 0; i < nCategories; i++) {
        int found = 0;
        for (k = 0; k < N_CATEGORIES; k++) {
            if (categories[i] != NULL && strcmp(categories[i], CATEGORY[k]) == 0) {
                log->on[k] = loggingOn != fmi2False;
                found = 1;
            }
        }
        if (!found) {
            fmu2_logf(log, fmi2Error, CAT_ERROR, "fmi2SetDebugLogging: unknown log category '%s'; expected one of "
                      "logStatusError, logStatusWarning, logAll", categories[i] ? categories[i] : "(null)");
            return fmi2Error;
        }
    }
    return fmi2OK;
}

void fmu2_early_error(const fmi2CallbackFunctions *functions, const char *name, const char *message)
{
    if (functions != NULL && functions->logger != NULL) {
        functions->logger(functions->componentEnvironment, name, fmi2Error, CATEGORY[CAT_ERROR], message);
    }
}
