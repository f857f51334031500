/*
 * ilc_controller.h -- ffcore's feedforward + ILC controller in C, independent of the FMI version.
 *
 * One co-simulation run is one trial, exactly as the Python controller (fmu_src/ffcore_ilc_controller.py):
 * at initialization the command of the trial to be played is read from the learning-state file (or is
 * the initial design, generated into controller_data.h); every step records the measured position
 * and outputs the next command sample; after the trial's last sample the update law (Algorithm 1 or
 * norm-optimal ILC) computes the next trial's command, and the learning-state file is rewritten
 * atomically. ilc_fmi2.c and ilc_fmi3.c map the FMI calls onto these functions; they own the FMI
 * state machine.
 *
 * Memory and files: everything the controller needs is allocated once by ctl_create (through the
 * host's allocator), which also starts the thread that writes the learning-state file (ilc_writer.h);
 * ctl_initialize reads the learning-state file and sizes the history; ctl_step allocates nothing and
 * touches no file: at the trial's last sample it computes the update and hands the next trial's state
 * to the writer thread, which writes the file atomically after the step has returned. A failed write
 * is reported (an error naming the file and the system's reason, and -1) by the first of: a ctl_step
 * after the trial's end that finds it failed, ctl_terminate, ctl_reset, ctl_initialize, and
 * ctl_destroy (logged only); ctl_terminate, ctl_reset, ctl_initialize and ctl_destroy wait for the
 * write, so the file is on disk when they return. FMU states (snapshots) are allocated when the host
 * asks for one.
 */
#ifndef FFC_ILC_CONTROLLER_H
#define FFC_ILC_CONTROLLER_H

#include <stddef.h>

#include "ilc_json.h"

typedef enum { CTL_REAL = 0, CTL_INTEGER = 1, CTL_STRING = 2 } CtlType;
typedef enum { CTL_INPUT = 0, CTL_OUTPUT = 1, CTL_PARAMETER = 2 } CtlCausality;

/* one variable of the FMU; the value reference is its index in the table */
typedef struct {
    const char *name;
    CtlType type;
    CtlCausality causality;
    double real_start;
    int integer_start;
    const char *string_start;
    int baked;              /* fixed at generation: only the start value is accepted */
    const char *flag;       /* the ffc export-fmu option that sets a baked parameter */
    int flag_reciprocal;    /* the option takes 1 / value (--sample-rate for sample_period_s) */
} CtlVariable;

/* status 0: information, 1: warning, 3: error; the message is complete (no printf directives) */
typedef void (*CtlLog)(void *env, int status, const char *message);

typedef struct Controller Controller;
typedef struct CtlSnapshot CtlSnapshot;

const char *ctl_guid(void);
const char *ctl_model_identifier(void);
size_t ctl_variable_count(void);
const CtlVariable *ctl_variable(size_t vr); /* NULL when there is no such value reference */
double ctl_sample_period(void);             /* [s] */

/* NULL when out of memory */
Controller *ctl_create(const JsonAllocator *a, CtlLog log, void *env);
void ctl_destroy(Controller *c);
/* back to the start values, uninitialized (after the state file being written, if any: -1 when that failed, logged) */
int ctl_reset(Controller *c);

double ctl_get_real(const Controller *c, size_t vr);
int ctl_get_integer(const Controller *c, size_t vr);
const char *ctl_get_string(const Controller *c, size_t vr);
/* the caller checks the value reference, the type and whether the variable may be set now */
void ctl_set_real(Controller *c, size_t vr, double x);
void ctl_set_integer(Controller *c, size_t vr, int x);
int ctl_set_string(Controller *c, size_t vr, const char *s); /* -1: out of memory */
/* The same for n variables of one type, values an array of double, int or const char * as `type` says
 * (what both FMI layers' get and set functions of every type do). Set: 0, or -1 out of memory (a string;
 * the ones before it are set). */
void ctl_get_values(const Controller *c, CtlType type, const unsigned int vr[], size_t n, void *values);
int ctl_set_values(Controller *c, CtlType type, const unsigned int vr[], size_t n, const void *values);

/* Check the parameters (every problem is logged) and read the learning-state file: 0, or -1 (logged).
 * start_time [s] is the time of sample 0. */
int ctl_initialize(Controller *c, double start_time);
/* One sample: 0, or -1 with the reason logged (a step off the sample grid, a failed trial end). */
int ctl_step(Controller *c, double current_time, double step_size);
/* At termination: waits for the state file being written; 0, or -1 when writing it failed (logged).
 * in_step: log a warning when the trial is incomplete. */
int ctl_terminate(Controller *c, int in_step);
/* time of the next sample [s] */
double ctl_time(const Controller *c);

/* FMU states: `phase` is the caller's (its FMI state), stored with the snapshot. */
CtlSnapshot *ctl_snapshot_take(Controller *c, CtlSnapshot *reuse, int phase); /* NULL: out of memory */
int ctl_snapshot_restore(Controller *c, const CtlSnapshot *s, int *phase);    /* -1: refused (logged) */
void ctl_snapshot_free(Controller *c, CtlSnapshot *s);
int ctl_snapshot_check(const void *s); /* 1 when s looks like one of this FMU's snapshots */
size_t ctl_serialized_size(const CtlSnapshot *s);
void ctl_serialize(const CtlSnapshot *s, unsigned char *buf);
/* NULL: refused (logged); the stored phase must be in 0..max_phase */
CtlSnapshot *ctl_deserialize(Controller *c, const unsigned char *buf, size_t size, CtlSnapshot *reuse,
                             int max_phase);

#endif /* FFC_ILC_CONTROLLER_H */
