/*
 * fmi2_common.h -- what the two FMI 2.0 FMUs share: the stage plant (stage_fmi2.c) and the ILC
 * controller (ilc_fmi2.c) both compile fmi2_common.c.
 *
 * The FMI 2.0 co-simulation states and the check of a call against the states it is allowed in; the
 * log categories, and the call of the host's logger (errors and warnings always, information after
 * fmi2SetDebugLogging or with loggingOn); fmi2SetDebugLogging's work; the error of an instantiation
 * that fails before there is an instance. No state of its own: everything lives in the caller's
 * instance (Fmu2Log).
 */
#ifndef FFC_FMI2_COMMON_H
#define FFC_FMI2_COMMON_H

#include <stddef.h>

#include "fmi2Functions.h"

typedef enum { PHASE_INSTANTIATED = 0, PHASE_INITIALIZATION, PHASE_STEP, PHASE_TERMINATED, PHASE_ERROR } Phase;
#define IN(p) (1u << (p))
#define ANY_PHASE (IN(PHASE_INSTANTIATED) | IN(PHASE_INITIALIZATION) | IN(PHASE_STEP) | IN(PHASE_TERMINATED) | \
                   IN(PHASE_ERROR))

enum { CAT_ERROR = 0, CAT_WARNING = 1, CAT_ALL = 2, N_CATEGORIES = 3 };

/* the host's logger and what it is told: the instance's part of it */
typedef struct {
    fmi2CallbackLogger logger; /* NULL: nothing is logged */
    fmi2ComponentEnvironment environment;
    char *name;
    int on[N_CATEGORIES];
} Fmu2Log;

/* message as is (a '%' reaches the logger, which reads a printf format, as "%%") */
void fmu2_emit(const Fmu2Log *log, fmi2Status status, int category, const char *message);
/* the same, formatted (at most 1023 characters) */
void fmu2_logf(const Fmu2Log *log, fmi2Status status, int category, const char *fmt, ...);
/* 1 when phase is one of `phases`, else 0 with "<function> is not allowed in <phase>" logged */
int fmu2_allowed(const Fmu2Log *log, Phase phase, const char *function, unsigned phases);
/* fmi2SetDebugLogging: every category (nCategories 0) or the named ones; an unknown name is an error */
fmi2Status fmu2_set_debug_logging(Fmu2Log *log, fmi2Boolean loggingOn, size_t nCategories,
                                  const fmi2String categories[]);
/* an error of fmi2Instantiate before the instance exists, through the host's callbacks (if any) */
void fmu2_early_error(const fmi2CallbackFunctions *functions, const char *name, const char *message);

#endif /* FFC_FMI2_COMMON_H */
