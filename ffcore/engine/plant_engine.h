/*
 * plant_engine.h -- the built-in stage's equations in C: the one source that ffcore's in-process
 * plant (compiled on the user's machine at first use, loaded with ctypes) and the native
 * StagePlantNative FMU (compiled into the FMU) both run. No FMI and no Python in here.
 *
 *   y = Re(c . z) + d u_now + xf[0],   z' = lam z + b u_now          (modal, exact step)
 *   m xf'' + c_s xf' + k xf = -F(v),   v = y'                        (exact, F held per sub-step)
 *
 * The friction force F (the law of ffcore.friction, generated into plant_physics.h) is decided on
 * the absolute grid t = j * substep_s; the input is delayed through a FIFO of (arrival, value); the
 * clock is an integer count of quanta substep_s / PLANT_TICKS; the measurement is y + noise, then
 * quantization. ffcore/engine/oracle.py does the same operations in the same order in Python (the
 * test oracle and the fallback without a compiler), so the two agree to the last bit: compile with
 * -ffp-contract=off (no fused multiply-add). The modal data come at run time (PlantModal): ffcore
 * passes any model, the native FMU the arrays its generated model_data.h bakes.
 */
#ifndef FFC_PLANT_ENGINE_H
#define FFC_PLANT_ENGINE_H

#include <stddef.h>

#include "plant_physics.h"

/* The in-process library (built with -DPLANT_SHARED_LIBRARY) exports these functions; the FMU,
 * built with -fvisibility=hidden too, exports only its fmi2 functions. */
#if defined(PLANT_SHARED_LIBRARY) && defined(__GNUC__)
#define PLANT_API __attribute__((visibility("default")))
#else
#define PLANT_API
#endif

#define PLANT_ABI_VERSION 1
#define PLANT_TICKS 1073741824LL        /* quanta per friction sub-step, 2^30 */
#define PLANT_MAX_QUANTA 4611686018427387904LL /* 2^62: the clock's range (about 1.5 h at the default sub-step) */

/* Return codes (0 = success). */
enum {
    PLANT_OK = 0,
    PLANT_NONFINITE = 1, /* the state became non-finite during the step just taken */
    PLANT_MEMORY = 2,    /* the allocator returned NULL */
    PLANT_RANGE = 3,     /* the step would take the clock past PLANT_MAX_QUANTA, or d < 1 */
    PLANT_OUTPUT = 4     /* plant_step only: the state is finite, an output is not (past the float range) */
};

/* Memory comes from the host: calloc/free in process, allocateMemory/freeMemory in the FMU. */
typedef struct {
    void *(*allocate)(size_t nobj, size_t size); /* zeroed */
    void (*release)(void *obj);
} PlantAllocator;

/* The linear part in complex modal coordinates, time in seconds: z' = lam z + b u, y = Re(c . z) + d u. */
typedef struct {
    int n;
    const double *lam_re, *lam_im, *b_re, *b_im, *c_re, *c_im;
    double d;
} PlantModal;

/* The modal data and parameters plus what is derived from them once (plant_model_init). */
typedef struct {
    int n;
    double *lam_re, *lam_im, *b_re, *b_im, *c_re, *c_im; /* copies of the modal data */
    double *cl_re, *cl_im;                                /* c * lam: the output's rate */
    double d, cb;                                         /* feedthrough; Re(c . b) */
    PlantParameters p;
    double mass_kg;     /* k / w_n^2 */
    double af[2][2];    /* friction path: xf' = af xf + bf F */
    double bf[2];
    int friction;       /* the law's force is not identically zero (plant_friction_active) */
    double quantum;     /* substep_s / PLANT_TICKS [s] */
    long long delay_ticks;
    PlantAllocator alloc;
} PlantModel;

/* Everything of the state that is not an array (what a snapshot holds beside z and the FIFO). */
typedef struct {
    long long n;        /* time since the start [quanta] */
    long long j;        /* index of the current friction sub-step */
    double xf[2];       /* friction path: displacement [m], velocity [m/s] */
    double u_now;       /* command at the plant input after the delay [m] */
    double force;       /* friction force held over the current sub-step [N] */
    double last_u;      /* the last command given (meaningful when has_last_u) */
    int update_due;     /* the force at the current grid instant is not decided yet */
    int has_last_u;
    long long n_pending; /* delayed command changes waiting in the FIFO */
} PlantScalars;

typedef struct {
    PlantScalars s;
    int n_modes;
    double *z_re, *z_im;       /* modal state, n_modes each */
    long long *pend_at;        /* FIFO (a ring): arrival time [quanta] */
    double *pend_u;            /* ... and the command that arrives */
    long long pend_head, pend_cap;
    PlantAllocator alloc;
} PlantState;

/* Exact transitions over a number of quanta: modal (e, gamma) and friction path (phi, gam). They
 * depend on the duration alone, so a memo cannot change a result; one per state owner. */
#define PLANT_CACHE_SLOTS 32
typedef struct {
    int n;
    long long key[PLANT_CACHE_SLOTS]; /* 0 = empty */
    double *data;                     /* PLANT_CACHE_SLOTS * plant_step_size(n) */
    double *scratch;                  /* for durations that find no free slot */
    PlantAllocator alloc;
} PlantStepCache;

/* ------------------------------------------------------------------ life cycle */
PLANT_API int plant_abi_version(void);
PLANT_API size_t plant_sizeof_scalars(void);
PLANT_API size_t plant_sizeof_parameters(void);

/* alloc NULL: calloc/free. Both return PLANT_OK or PLANT_MEMORY. */
PLANT_API int plant_model_init(PlantModel *m, const PlantModal *modal, const PlantParameters *p,
                               const PlantAllocator *alloc);
PLANT_API void plant_model_release(PlantModel *m);
PLANT_API int plant_state_init(PlantState *st, int n_modes, const PlantAllocator *alloc);
PLANT_API void plant_state_release(PlantState *st);
PLANT_API void plant_state_reset(PlantState *st);                      /* at rest at t = 0 */
PLANT_API int plant_state_copy(PlantState *dst, const PlantState *src); /* same n_modes; deep */
PLANT_API int plant_cache_init(PlantStepCache *cache, int n_modes, const PlantAllocator *alloc);
PLANT_API void plant_cache_release(PlantStepCache *cache);
PLANT_API void plant_cache_clear(PlantStepCache *cache); /* forget every entry (the model changed) */

/* Heap versions for ctypes (NULL when out of memory). */
PLANT_API PlantModel *plant_model_new(const PlantModal *modal, const PlantParameters *p);
PLANT_API void plant_model_free(PlantModel *m);
PLANT_API PlantState *plant_state_new(int n_modes);
PLANT_API void plant_state_free(PlantState *st);
PLANT_API PlantStepCache *plant_cache_new(int n_modes);
PLANT_API void plant_cache_free(PlantStepCache *cache);

/* ------------------------------------------------------------------ checks */
/* The force is held over a sub-step: explicit in the law's slope. The Courant number
 * substep_s * slope / mass must not exceed 1; returns it (the caller words the refusal). */
PLANT_API double plant_courant(const PlantModel *m);
/* Quanta in `duration` seconds: nearest integer (ties to even), as Python's round(). */
PLANT_API long long plant_quanta(const PlantModel *m, double duration);

/* ------------------------------------------------------------------ dynamics */
/* Hold command u for d quanta (d >= 1). */
PLANT_API int plant_advance(const PlantModel *m, PlantState *st, PlantStepCache *cache, double u, long long d);
/* plant_advance, then the outputs after it (position, velocity) into out: one call per master step.
 * PLANT_OUTPUT where the step succeeded but an output is not finite. */
PLANT_API int plant_step(const PlantModel *m, PlantState *st, PlantStepCache *cache, double u, long long d,
                         double out[2]);
/* A whole record from the state st: for k < count, y[k] and v[k] are the true position and velocity
 * at the start of sample k, ym[k] the measurement (noise[k] its noise sample [m], or NULL for none),
 * then u[k] is held for d quanta. Stops at the first failure; *done = samples completed. */
PLANT_API int plant_run(const PlantModel *m, PlantState *st, PlantStepCache *cache, const double *u,
                        long long count, long long d, const double *noise, double *y, double *v, double *ym,
                        long long *done);

/* ------------------------------------------------------------------ outputs */
PLANT_API double plant_position(const PlantModel *m, const PlantState *st); /* true position [m] */
PLANT_API double plant_velocity(const PlantModel *m, const PlantState *st); /* [m/s] */
PLANT_API void plant_outputs(const PlantModel *m, const PlantState *st, double out[2]); /* both */
/* Encoder reading of true position y [m] with the noise sample noise_m [m] (used when noise_std_m > 0):
 * noise, then quantization. */
PLANT_API double plant_measure(const PlantModel *m, double y, double noise_m);
/* The law of plant_physics.h, for tests that compare it with the other renderings. */
PLANT_API double plant_friction(const PlantParameters *p, double v);

/* ------------------------------------------------------------------ snapshots (plain data) */
PLANT_API void plant_state_get(const PlantState *st, PlantScalars *s, double *z_re, double *z_im,
                               long long *pend_at, double *pend_u); /* arrays: n_modes, s->n_pending */
PLANT_API int plant_state_set(PlantState *st, const PlantScalars *s, const double *z_re, const double *z_im,
                              const long long *pend_at, const double *pend_u);

#endif /* FFC_PLANT_ENGINE_H */
