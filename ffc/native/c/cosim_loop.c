/*
 * cosim_loop.c -- the stepping loop of ffc.cosim.run_trial in C, for FMUs whose FMI functions are native code.
 *
 * ffc.cosim compiles this file once per process (ffc/cosim/native_loop.py) and hands it the FMUs'
 * own function pointers and instances, as fmpy loaded them. Per sample k (t_k = k h), exactly the
 * calls of the Python loop, in its order:
 *
 *   y_k = plant output;  controller input <- y_k;  u_k = controller output;  plant input <- u_k;
 *   doStep(t_k, h) on the plant, then on the controller;  e_k = controller tracking error
 *
 * It stops at the first call that returns more than Warning (fmi2Discard / fmi3Discard and worse,
 * where fmpy would raise), at a non-finite plant output, or at an FMI 3.0 doStep asking to
 * terminate, and reports which FMU, which call and which sample; the Python side turns that into
 * the same FMUError the Python loop raises. Compiled against the official FMI headers.
 *
 * With a non-null `ns`, each sample's calls are timed (CLOCK_MONOTONIC, POSIX; ns[k] in nanoseconds)
 * for benchmarks/bench_native_controller.py; where there is no such clock, ns is left untouched.
 */
#if !defined(_WIN32)
#define _POSIX_C_SOURCE 200809L
#endif
#include <math.h>
#include <stddef.h>
#include <time.h>

#include "fmi2FunctionTypes.h"
#include "fmi3FunctionTypes.h"

#if defined(_WIN32)
#define LOOP_EXPORT __declspec(dllexport)
#else
#define LOOP_EXPORT __attribute__((visibility("default")))
#endif

/* one FMU as the loop calls it */
typedef struct {
    int version;    /* 2 or 3 */
    void *instance; /* fmi2Component / fmi3Instance */
    void *get_real; /* fmi2GetReal / fmi3GetFloat64 */
    void *set_real; /* fmi2SetReal / fmi3SetFloat64 */
    void *do_step;  /* fmi2DoStep / fmi3DoStep */
} LoopFmu;

enum { LOOP_DONE = 0, LOOP_FAILED = 1, LOOP_NONFINITE = 2, LOOP_TERMINATE = 3 };
enum { CALL_GET = 0, CALL_SET = 1, CALL_STEP = 2 };

typedef struct {
    int code;    /* LOOP_* */
    long sample; /* where it stopped (the next sample to run when LOOP_DONE) */
    int fmu;     /* 0 plant, 1 controller */
    int call;    /* CALL_* */
    int status;  /* the FMI status returned */
} LoopResult;

static int get(const LoopFmu *f, unsigned vr, double *x)
{
    if (f->version == 2) {
        fmi2ValueReference r = vr;
        return (int)((fmi2GetRealTYPE *)f->get_real)((fmi2Component)f->instance, &r, 1, x);
    } else {
        fmi3ValueReference r = vr;
        return (int)((fmi3GetFloat64TYPE *)f->get_real)((fmi3Instance)f->instance, &r, 1, x, 1);
    }
}

static int set(const LoopFmu *f, unsigned vr, double x)
{
    if (f->version == 2) {
        fmi2ValueReference r = vr;
        return (int)((fmi2SetRealTYPE *)f->set_real)((fmi2Component)f->instance, &r, 1, &x);
    } else {
        fmi3ValueReference r = vr;
        return (int)((fmi3SetFloat64TYPE *)f->set_real)((fmi3Instance)f->instance, &r, 1, &x, 1);
    }
}

/* the status; *terminate set when an FMI 3.0 FMU asks to end the simulation */
static int step(const LoopFmu *f, double t, double h, int *terminate)
{
    *terminate = 0;
    if (f->version == 2) {
        return (int)((fmi2DoStepTYPE *)f->do_step)((fmi2Component)f->instance, t, h, fmi2True);
    } else {
        fmi3Boolean event = fmi3False, term = fmi3False, early = fmi3False;
        fmi3Float64 last = t;
        int status = (int)((fmi3DoStepTYPE *)f->do_step)((fmi3Instance)f->instance, t, h, fmi3True, &event, &term,
                                                           &early, &last);
        *terminate = term ? 1 : 0;
        return status;
    }
}

static double now_ns(void)
{
#if defined(CLOCK_MONOTONIC)
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec * 1e9 + (double)t.tv_nsec;
#else
    return 0.0;
#endif
}

#define CALL(expr, which, kind)                          \
    do {                                                 \
        int s_ = (expr);                                 \
        if (s_ > 1) {                                    \
            r.code = LOOP_FAILED;                        \
            r.fmu = (which);                             \
            r.call = (kind);                             \
            r.status = s_;                               \
            return r;                                    \
        }                                                \
    } while (0)

/* samples k = k0 .. k1-1; y, u, e (and ns, when not null) indexed by k */
LOOP_EXPORT LoopResult ffc_cosim_loop(const LoopFmu *plant, const LoopFmu *ctl, unsigned plant_input,
                                      unsigned plant_output, unsigned ctl_input, unsigned ctl_output,
                                      unsigned ctl_error, long k0, long k1, double h, double *y, double *u,
                                      double *e, double *ns)
{
    LoopResult r = {LOOP_DONE, 0, 0, 0, 0};
    long k;
    int terminate;
    double t0 = 0.0;
    for (k = k0; k < k1; k++) {
        double tk = (double)k * h;
        r.sample = k;
        if (ns != NULL) {
            t0 = now_ns();
        }
        CALL(get(plant, plant_output, &y[k]), 0, CALL_GET);
        CALL(set(ctl, ctl_input, y[k]), 1, CALL_SET);
        CALL(get(ctl, ctl_output, &u[k]), 1, CALL_GET);
        CALL(set(plant, plant_input, u[k]), 0, CALL_SET);
        CALL(step(plant, tk, h, &terminate), 0, CALL_STEP);
        if (terminate) {
            r.code = LOOP_TERMINATE;
            r.fmu = 0;
            return r;
        }
        CALL(step(ctl, tk, h, &terminate), 1, CALL_STEP);
        if (terminate) {
            r.code = LOOP_TERMINATE;
            r.fmu = 1;
            return r;
        }
        CALL(get(ctl, ctl_error, &e[k]), 1, CALL_GET);
        if (ns != NULL) {
            ns[k] = now_ns() - t0;
        }
        if (!isfinite(y[k])) {
            r.code = LOOP_NONFINITE;
            r.fmu = 0;
            return r;
        }
    }
    r.sample = k1;
    return r;
}

/*
 * The open-loop drive of ffc.cosim.drive: one FMU, a given input record. Per sample k (t_k = k h),
 * the Python loop's calls in its order:
 *
 *   y_k = output;  stop if y_k is not finite;  input <- u_k;  doStep(t_k, h)
 *
 * Stops as ffc_cosim_loop does (fmu is always 0); r.sample is where it stopped.
 */
LOOP_EXPORT LoopResult ffc_drive_loop(const LoopFmu *fmu, unsigned input, unsigned output, long k0, long k1,
                                      double h, const double *u, double *y)
{
    LoopResult r = {LOOP_DONE, 0, 0, 0, 0};
    long k;
    int terminate;
    for (k = k0; k < k1; k++) {
        r.sample = k;
        CALL(get(fmu, output, &y[k]), 0, CALL_GET);
        if (!isfinite(y[k])) {
            r.code = LOOP_NONFINITE;
            return r;
        }
        CALL(set(fmu, input, u[k]), 0, CALL_SET);
        CALL(step(fmu, (double)k * h, h, &terminate), 0, CALL_STEP);
        if (terminate) {
            r.code = LOOP_TERMINATE;
            return r;
        }
    }
    r.sample = k1;
    return r;
}
