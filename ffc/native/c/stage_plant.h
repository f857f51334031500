/*
 * stage_plant.h -- ffcore's built-in physical stage in C (no FMI in here).
 *
 * The same method and the same order of operations as ffcore.plant.PlantState:
 *   y = Re(c . z) + d u_now + xf[0],   z' = lam z + b u_now       (modal, exact step)
 *   m xf'' + c_s xf' + k xf = -F(v),   v = y'                     (exact, F held per sub-step)
 * with the friction force F updated on the absolute grid t = j * substep_s,
 * the input delayed through a FIFO of (arrival time, value), and the
 * measurement y + noise, then quantization. The linear part's modal data
 * (PLANT_N, PLANT_LAM_RE, ...) come from the generated model_data.h.
 */
#ifndef FFC_STAGE_PLANT_H
#define FFC_STAGE_PLANT_H

#include <stddef.h>

#include "model_data.h"

/* Memory comes from the host (the FMU's allocateMemory/freeMemory). */
typedef struct {
    void *(*allocate)(size_t nobj, size_t size); /* zeroed */
    void (*release)(void *obj);
} PlantAllocator;

/* The run-time parameters, SI units (the names of ffcore.plant.PlantParams). */
typedef struct {
    double coulomb_n, stribeck_n, stribeck_velocity_m_s, viscous_n_s_m, stick_velocity_m_s;
    double servo_stiffness_n_m, servo_bandwidth_hz, servo_damping;
    double input_delay_s, quantization_m, noise_std_m, substep_s;
    unsigned long long noise_seed, trial;
} PlantParameters;

/* Parameters plus what is derived from them once, at initialization. */
typedef struct {
    PlantParameters p;
    double mass_kg;  /* k / w_n^2 */
    double af[2][2]; /* friction path: xf' = af xf + bf F */
    double bf[2];
    int friction;    /* coulomb_n, stribeck_n or viscous_n_s_m > 0 */
} PlantConfig;

typedef struct {
    double time, value; /* the delayed command `value` takes effect at `time` [s] */
} PlantPending;

/* Exact transition over one duration tau: modal (e, gamma) and friction (phi, gam). */
typedef struct {
    long long key; /* nearbyint(tau * 1e15), as ffcore keys its cache */
    int used;
    double e_re[PLANT_N], e_im[PLANT_N], g_re[PLANT_N], g_im[PLANT_N];
    double phi[2][2], gam[2];
} PlantStep;

/* Memo of exact steps with ffcore's semantics: an entry is computed from the first duration seen
 * with its key and never replaced; once PLANT_CACHE_FILL entries exist, new keys are computed
 * afresh every time. So the result of a step never depends on what was evicted. */
#define PLANT_CACHE_SLOTS 64
#define PLANT_CACHE_FILL 48
typedef struct {
    PlantStep slot[PLANT_CACHE_SLOTS]; /* open addressing, linear probing */
    PlantStep scratch;                 /* for keys that no longer fit */
    int count;
    double af[2][2], bf[2];            /* the friction path the entries were computed for */
} PlantStepCache;

/* Everything that determines the future (ffcore's PlantState.snapshot()), plus the sample counter. */
typedef struct {
    double t;    /* time since initialization [s] */
    long long j; /* index of the current friction sub-step */
    double z_re[PLANT_N], z_im[PLANT_N];
    double xf[2];  /* friction path: displacement [m], velocity [m/s] */
    double u_now;  /* command at the plant input after the delay [m] */
    PlantPending *pending; /* FIFO, oldest first */
    size_t n_pending, cap_pending;
    double force;  /* friction force held over the current sub-step [N] */
    int update_due;
    int has_last_u;
    double last_u;
    long long sample; /* communication points passed: the index of the measurement noise */
} PlantState;

/* Derive the configuration; 0 on success, else -1 and a message (the parameters' ranges are
 * checked by the caller; this checks what depends on several of them). */
int plant_configure(PlantConfig *cfg, const PlantParameters *p, char *msg, size_t len);

void plant_start(PlantState *st);                               /* at rest at t = 0 (no allocation) */
void plant_release(PlantState *st, const PlantAllocator *alloc); /* frees the pending FIFO */
int plant_copy(PlantState *dst, const PlantState *src, const PlantAllocator *alloc); /* deep; 0 ok */
void plant_cache_clear(PlantStepCache *cache);
/* Keep the entries if they were computed for this configuration's friction path, else clear. */
void plant_cache_adopt(PlantStepCache *cache, const PlantConfig *cfg);

/* Hold command u for duration seconds; 0 on success, else -1 and a message. */
int plant_advance(PlantState *st, const PlantConfig *cfg, PlantStepCache *cache, const PlantAllocator *alloc,
                  double u, double duration, char *msg, size_t len);

double plant_position(const PlantState *st); /* true position [m] */
double plant_velocity(const PlantState *st); /* [m/s] */
double plant_measured(const PlantState *st, const PlantConfig *cfg); /* encoder reading at this sample [m] */

/* x with the fewest significant digits (15 to 17) that read back as x, for messages. */
#define PLANT_NUM_LEN 32
void plant_format_double(double x, char buf[PLANT_NUM_LEN]);

/* The k-th standard normal of the measurement noise for (seed, trial): SplitMix64 + Box-Muller. */
double plant_noise(unsigned long long seed, unsigned long long trial, unsigned long long k);

#endif /* FFC_STAGE_PLANT_H */
