/*
 * ilc_state.h -- the learning-state file ffcore.learning/1, read and written in C.
 *
 * The same file as ffcore.session.LearningSession's (so a campaign may switch between the Python
 * and the native controller), one JSON object:
 *
 *   {"schema": "ffcore.learning/1",
 *    "fingerprint": {...},          everything the trials depend on (SessionConfig.fingerprint())
 *    "trial": 3,                    the trial to be played next (0 = the initial command)
 *    "command_m": [u_0, ...],       its command, one value per sample [m]
 *    "history": [{"trial": 0, "settle_s": 0.00087 or null, "max_abs_error_m": ..., "rms_error_m": ...,
 *                 "error_norm_m": ..., "update_max_m": ...}, ...],   one summary per finished trial
 *    "theta": [...]}                the basis law's coefficients of that command (that law only)
 *
 * Reading refuses, with a message naming the file and the value: unreadable or truncated text, a
 * wrong schema, a fingerprint that differs from this controller's (the first differing field in
 * sorted order, its value there and here, and the list of all differing fields, as ffcore words it),
 * a command of the wrong length or with a non-finite value, a malformed trial or history.
 * Writing is atomic: a temporary file in the same folder (created exclusively, mode 0666 less the
 * umask, as Python's open() would), flushed and synced, then renamed over the file; on any failure
 * the temporary file is removed and the old file is untouched. Missing parent folders are created.
 */
#ifndef FFC_ILC_STATE_H
#define FFC_ILC_STATE_H

#include <stddef.h>

#include "ilc_json.h"

#define CTL_STATE_SCHEMA "ffcore.learning/1"

typedef struct {
    long long trial;
    int settled;     /* settle_s is a number (else null: not settled) */
    double settle_s; /* [s] */
    double max_abs_error_m, rms_error_m, error_norm_m, update_max_m;
} CtlSummary;

/* A state read from a file: the command goes into the caller's n doubles; the history is allocated
 * with room for `spare` more entries. */
typedef struct {
    long long trial;
    CtlSummary *history;
    size_t n_history, cap_history;
} CtlStateRead;

/* 0: read; 1: there is no file at `path` (nothing changed); -1: refused, the reason in msg. With
 * n_theta > 0 (the basis law) the file must also hold "theta", n_theta finite numbers, read into theta. */
int ctl_state_read(const char *path, const JsonValue *fingerprint, double *command, size_t n, double *theta,
                   size_t n_theta, size_t spare, const JsonAllocator *a, CtlStateRead *out, char *msg, size_t msg_len);

/* 0: written; -1: not written (the old file untouched), the reason in msg. n_theta > 0: "theta" is written
 * after the history. */
int ctl_state_write(const char *path, const JsonValue *fingerprint, long long trial, const double *command,
                    size_t n, const CtlSummary *history, size_t n_history, const double *theta, size_t n_theta,
                    char *msg, size_t msg_len);

#endif /* FFC_ILC_STATE_H */
