/*
 * plant_engine.c -- the built-in stage's equations; see plant_engine.h.
 *
 * Every operation follows ffcore/engine/oracle.py in the same order (sums run over the modes from
 * the first, products are rounded before they are added), so that the compiled plant and the
 * Python one give the same doubles. Compile with -ffp-contract=off.
 */
#include "plant_engine.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define PLANT_PI 3.141592653589793 /* == Python's math.pi */

/* doubles per cached transition: e (re, im), gamma (re, im) per mode, then phi (4) and gam (2) */
#define STEP_SIZE(n) (4 * (size_t)(n) + 6)

static void *default_allocate(size_t nobj, size_t size)
{
    return calloc(nobj, size);
}

static void default_release(void *obj)
{
    free(obj);
}

static PlantAllocator pick(const PlantAllocator *alloc)
{
    PlantAllocator a;
    if (alloc != NULL && alloc->allocate != NULL && alloc->release != NULL) {
        return *alloc;
    }
    a.allocate = default_allocate;
    a.release = default_release;
    return a;
}

PLANT_API int plant_abi_version(void)
{
    return PLANT_ABI_VERSION;
}

PLANT_API size_t plant_sizeof_scalars(void)
{
    return sizeof(PlantScalars);
}

PLANT_API size_t plant_sizeof_parameters(void)
{
    return sizeof(PlantParameters);
}

PLANT_API double plant_friction(const PlantParameters *p, double v)
{
    return plant_friction_force(p, v);
}

/* ------------------------------------------------------------------ model */
/* The modes' loops in two parts: the per-mode products in a loop of independent lanes (which the compiler
 * vectorises: SSE2/NEON round each lane as the scalar operation does, so the doubles do not change), the
 * sums over the modes after it, from the first term on, in the modes' order (a chunk of terms at a time). */
#define PLANT_CHUNK 16

/* acc + t[0] + ... + t[len - 1], or t[0] + ... + t[len - 1] when `first` (from the sum's first term on) */
static inline double sum_terms(double acc, const double *t, int len, int first)
{
    int i;
    if (first) {
        acc = t[0];
    } else {
        acc = acc + t[0];
    }
    for (i = 1; i < len; i++) {
        acc = acc + t[i];
    }
    return acc;
}

/* sum over the modes of Re(x_i y_i), from the first term on */
static double re_dot(int n, const double *restrict xr, const double *restrict xi, const double *restrict yr,
                     const double *restrict yi)
{
    double t[PLANT_CHUNK], acc = 0.0;
    int i0, i;
    if (n == 0) {
        return 0.0;
    }
    for (i0 = 0; i0 < n; i0 += PLANT_CHUNK) {
        int len = n - i0 < PLANT_CHUNK ? n - i0 : PLANT_CHUNK;
        for (i = 0; i < len; i++) {
            t[i] = xr[i0 + i] * yr[i0 + i] - xi[i0 + i] * yi[i0 + i];
        }
        acc = sum_terms(acc, t, len, i0 == 0);
    }
    return acc;
}

PLANT_API int plant_model_init(PlantModel *m, const PlantModal *modal, const PlantParameters *p,
                               const PlantAllocator *alloc)
{
    int i, n = modal->n;
    double wn, *buf;
    memset(m, 0, sizeof *m);
    m->alloc = pick(alloc);
    m->n = n;
    buf = (double *)m->alloc.allocate(8 * (size_t)(n > 0 ? n : 1), sizeof(double));
    if (buf == NULL) {
        return PLANT_MEMORY;
    }
    m->lam_re = buf;
    m->lam_im = buf + n;
    m->b_re = buf + 2 * n;
    m->b_im = buf + 3 * n;
    m->c_re = buf + 4 * n;
    m->c_im = buf + 5 * n;
    m->cl_re = buf + 6 * n;
    m->cl_im = buf + 7 * n;
    for (i = 0; i < n; i++) {
        m->lam_re[i] = modal->lam_re[i];
        m->lam_im[i] = modal->lam_im[i];
        m->b_re[i] = modal->b_re[i];
        m->b_im[i] = modal->b_im[i];
        m->c_re[i] = modal->c_re[i];
        m->c_im[i] = modal->c_im[i];
        m->cl_re[i] = m->c_re[i] * m->lam_re[i] - m->c_im[i] * m->lam_im[i];
        m->cl_im[i] = m->c_re[i] * m->lam_im[i] + m->c_im[i] * m->lam_re[i];
    }
    m->d = modal->d;
    m->cb = re_dot(n, m->c_re, m->c_im, m->b_re, m->b_im);
    m->p = *p;
    wn = 2 * PLANT_PI * p->servo_bandwidth_hz;
    m->mass_kg = p->servo_stiffness_n_m / (wn * wn);
    m->af[0][0] = 0.0;
    m->af[0][1] = 1.0;
    m->af[1][0] = -(wn * wn);
    m->af[1][1] = (-2.0 * p->servo_damping) * wn;
    m->bf[0] = 0.0;
    m->bf[1] = -1.0 / m->mass_kg;
    m->friction = plant_friction_active(p);
    m->quantum = p->substep_s / (double)PLANT_TICKS;
    m->delay_ticks = llrint(p->input_delay_s / m->quantum);
    return PLANT_OK;
}

PLANT_API void plant_model_release(PlantModel *m)
{
    if (m->lam_re != NULL) {
        m->alloc.release(m->lam_re);
    }
    m->lam_re = NULL;
}

PLANT_API double plant_courant(const PlantModel *m)
{
    return plant_friction_slope(&m->p) * m->p.substep_s / m->mass_kg;
}

PLANT_API long long plant_quanta(const PlantModel *m, double duration)
{
    return llrint(duration / m->quantum);
}

/* ------------------------------------------------------------------ state */
PLANT_API int plant_state_init(PlantState *st, int n_modes, const PlantAllocator *alloc)
{
    memset(st, 0, sizeof *st);
    st->alloc = pick(alloc);
    st->n_modes = n_modes;
    st->z_re = (double *)st->alloc.allocate(2 * (size_t)(n_modes > 0 ? n_modes : 1), sizeof(double));
    if (st->z_re == NULL) {
        return PLANT_MEMORY;
    }
    st->z_im = st->z_re + n_modes;
    plant_state_reset(st);
    return PLANT_OK;
}

PLANT_API void plant_state_release(PlantState *st)
{
    if (st->z_re != NULL) {
        st->alloc.release(st->z_re);
    }
    if (st->pend_at != NULL) {
        st->alloc.release(st->pend_at);
    }
    if (st->pend_u != NULL) {
        st->alloc.release(st->pend_u);
    }
    st->z_re = st->z_im = NULL;
    st->pend_at = NULL;
    st->pend_u = NULL;
    st->pend_cap = st->pend_head = 0;
}

PLANT_API void plant_state_reset(PlantState *st)
{
    int i;
    memset(&st->s, 0, sizeof st->s);
    st->s.update_due = 1; /* the friction force at t = 0 is not yet decided */
    for (i = 0; i < st->n_modes; i++) {
        st->z_re[i] = 0.0;
        st->z_im[i] = 0.0;
    }
    st->pend_head = 0;
}

/* room for `need` entries, the ring unrolled to start at 0 */
static int fifo_reserve(PlantState *st, long long need)
{
    long long cap = st->pend_cap ? st->pend_cap : 8, k;
    long long *at;
    double *u;
    if (need <= st->pend_cap) {
        return PLANT_OK;
    }
    while (cap < need) {
        cap *= 2;
    }
    at = (long long *)st->alloc.allocate((size_t)cap, sizeof(long long));
    u = (double *)st->alloc.allocate((size_t)cap, sizeof(double));
    if (at == NULL || u == NULL) {
        if (at != NULL) {
            st->alloc.release(at);
        }
        if (u != NULL) {
            st->alloc.release(u);
        }
        return PLANT_MEMORY;
    }
    for (k = 0; k < st->s.n_pending; k++) {
        long long idx = (st->pend_head + k) % st->pend_cap;
        at[k] = st->pend_at[idx];
        u[k] = st->pend_u[idx];
    }
    if (st->pend_at != NULL) {
        st->alloc.release(st->pend_at);
        st->alloc.release(st->pend_u);
    }
    st->pend_at = at;
    st->pend_u = u;
    st->pend_cap = cap;
    st->pend_head = 0;
    return PLANT_OK;
}

PLANT_API int plant_state_copy(PlantState *dst, const PlantState *src)
{
    long long k;
    int i;
    if (dst == src) {
        return PLANT_OK;
    }
    if (fifo_reserve(dst, src->s.n_pending) != PLANT_OK) {
        return PLANT_MEMORY;
    }
    dst->s = src->s;
    for (i = 0; i < src->n_modes && i < dst->n_modes; i++) {
        dst->z_re[i] = src->z_re[i];
        dst->z_im[i] = src->z_im[i];
    }
    dst->pend_head = 0;
    for (k = 0; k < src->s.n_pending; k++) {
        long long idx = (src->pend_head + k) % src->pend_cap;
        dst->pend_at[k] = src->pend_at[idx];
        dst->pend_u[k] = src->pend_u[idx];
    }
    return PLANT_OK;
}

PLANT_API void plant_state_get(const PlantState *st, PlantScalars *s, double *z_re, double *z_im,
                               long long *pend_at, double *pend_u)
{
    long long k;
    int i;
    *s = st->s;
    for (i = 0; i < st->n_modes; i++) {
        z_re[i] = st->z_re[i];
        z_im[i] = st->z_im[i];
    }
    for (k = 0; k < st->s.n_pending; k++) {
        long long idx = (st->pend_head + k) % st->pend_cap;
        pend_at[k] = st->pend_at[idx];
        pend_u[k] = st->pend_u[idx];
    }
}

PLANT_API int plant_state_set(PlantState *st, const PlantScalars *s, const double *z_re, const double *z_im,
                              const long long *pend_at, const double *pend_u)
{
    long long k;
    int i;
    if (fifo_reserve(st, s->n_pending) != PLANT_OK) {
        return PLANT_MEMORY;
    }
    st->s = *s;
    for (i = 0; i < st->n_modes; i++) {
        st->z_re[i] = z_re[i];
        st->z_im[i] = z_im[i];
    }
    st->pend_head = 0;
    for (k = 0; k < s->n_pending; k++) {
        st->pend_at[k] = pend_at[k];
        st->pend_u[k] = pend_u[k];
    }
    return PLANT_OK;
}

/* ------------------------------------------------------------------ heap versions (ctypes) */
PLANT_API PlantModel *plant_model_new(const PlantModal *modal, const PlantParameters *p)
{
    PlantModel *m = (PlantModel *)calloc(1, sizeof(PlantModel));
    if (m != NULL && plant_model_init(m, modal, p, NULL) != PLANT_OK) {
        free(m);
        m = NULL;
    }
    return m;
}

PLANT_API void plant_model_free(PlantModel *m)
{
    if (m != NULL) {
        plant_model_release(m);
        free(m);
    }
}

PLANT_API PlantState *plant_state_new(int n_modes)
{
    PlantState *st = (PlantState *)calloc(1, sizeof(PlantState));
    if (st != NULL && plant_state_init(st, n_modes, NULL) != PLANT_OK) {
        free(st);
        st = NULL;
    }
    return st;
}

PLANT_API void plant_state_free(PlantState *st)
{
    if (st != NULL) {
        plant_state_release(st);
        free(st);
    }
}

PLANT_API PlantStepCache *plant_cache_new(int n_modes)
{
    PlantStepCache *c = (PlantStepCache *)calloc(1, sizeof(PlantStepCache));
    if (c != NULL && plant_cache_init(c, n_modes, NULL) != PLANT_OK) {
        free(c);
        c = NULL;
    }
    return c;
}

PLANT_API void plant_cache_free(PlantStepCache *cache)
{
    if (cache != NULL) {
        plant_cache_release(cache);
        free(cache);
    }
}

/* ------------------------------------------------------------------ exact steps */
PLANT_API int plant_cache_init(PlantStepCache *cache, int n_modes, const PlantAllocator *alloc)
{
    memset(cache, 0, sizeof *cache);
    cache->alloc = pick(alloc);
    cache->n = n_modes;
    cache->data = (double *)cache->alloc.allocate((PLANT_CACHE_SLOTS + 1) * STEP_SIZE(n_modes), sizeof(double));
    if (cache->data == NULL) {
        return PLANT_MEMORY;
    }
    cache->scratch = cache->data + PLANT_CACHE_SLOTS * STEP_SIZE(n_modes);
    return PLANT_OK;
}

PLANT_API void plant_cache_release(PlantStepCache *cache)
{
    if (cache->data != NULL) {
        cache->alloc.release(cache->data);
    }
    cache->data = cache->scratch = NULL;
}

PLANT_API void plant_cache_clear(PlantStepCache *cache)
{
    int i;
    for (i = 0; i < PLANT_CACHE_SLOTS; i++) {
        cache->key[i] = 0;
    }
}

/* Smith's complex division (a / b), as oracle.py writes it */
static void cdiv(double ar, double ai, double br, double bi, double *qr, double *qi)
{
    if (fabs(br) >= fabs(bi)) {
        double rat = bi / br;
        double scl = 1.0 / (br + bi * rat);
        *qr = (ar + ai * rat) * scl;
        *qi = (ai - ar * rat) * scl;
    } else {
        double rat = br / bi;
        double scl = 1.0 / (bi + br * rat);
        *qr = (ar * rat + ai) * scl;
        *qi = (ai * rat - ar) * scl;
    }
}

static double norm1_3(double a[3][3])
{
    double best = 0.0;
    int i, j;
    for (j = 0; j < 3; j++) {
        double s = 0.0;
        for (i = 0; i < 3; i++) {
            s = s + fabs(a[i][j]);
        }
        if (s > best) {
            best = s;
        }
    }
    return best;
}

static void matmul3(double a[3][3], double b[3][3], double out[3][3])
{
    double r[3][3];
    int i, j, k;
    for (i = 0; i < 3; i++) {
        for (j = 0; j < 3; j++) {
            double s = 0.0;
            for (k = 0; k < 3; k++) {
                s = s + a[i][k] * b[k][j];
            }
            r[i][j] = s;
        }
    }
    memcpy(out, r, sizeof r);
}

/* exp(a) of a 3x3 matrix: scaling and squaring with a Taylor series, summed until every entry
 * of the term is below 1e-18 of the sum's entry (entrywise, so that tiny entries such as the
 * friction path's gam[0] ~ tau^2 / 2m are as accurate as the large ones) */
static void expm3(double a[3][3], double out[3][3])
{
    double scaled[3][3], term[3][3], sum[3][3];
    double norm = norm1_3(a), scale = 1.0;
    int s = 0, i, j, k, done;
    while (norm * scale > 0.5) {
        scale = scale * 0.5;
        s++;
    }
    for (i = 0; i < 3; i++) {
        for (j = 0; j < 3; j++) {
            scaled[i][j] = a[i][j] * scale;
            term[i][j] = (i == j) ? 1.0 : 0.0;
            sum[i][j] = term[i][j];
        }
    }
    for (k = 1; k <= 40; k++) {
        matmul3(term, scaled, term);
        done = 1;
        for (i = 0; i < 3; i++) {
            for (j = 0; j < 3; j++) {
                term[i][j] = term[i][j] / (double)k;
                sum[i][j] = sum[i][j] + term[i][j];
                done = done && fabs(term[i][j]) <= 1e-18 * fabs(sum[i][j]);
            }
        }
        if (done) {
            break;
        }
    }
    for (i = 0; i < s; i++) {
        matmul3(sum, sum, sum);
    }
    memcpy(out, sum, sizeof sum);
}

/* out: e_re[n] e_im[n] g_re[n] g_im[n] phi[4] gam[2] */
static void step_compute(const PlantModel *m, long long ticks, double *out)
{
    int i, j, n = m->n;
    double tau = (double)ticks * m->quantum;
    double *e_re = out, *e_im = out + n, *g_re = out + 2 * n, *g_im = out + 3 * n, *fr = out + 4 * n;
    for (i = 0; i < n; i++) {
        /* e = exp(lam tau); gamma = (e - 1) / lam * b */
        double x = m->lam_re[i] * tau, y = m->lam_im[i] * tau;
        double ex = exp(x), qr, qi;
        e_re[i] = ex * cos(y);
        e_im[i] = ex * sin(y);
        cdiv(e_re[i] - 1.0, e_im[i], m->lam_re[i], m->lam_im[i], &qr, &qi);
        g_re[i] = qr * m->b_re[i] - qi * m->b_im[i];
        g_im[i] = qr * m->b_im[i] + qi * m->b_re[i];
    }
    if (m->friction) {
        /* friction path: expm([[af tau, bf tau], [0, 0]]) */
        double a[3][3], e[3][3];
        memset(a, 0, sizeof a);
        for (i = 0; i < 2; i++) {
            for (j = 0; j < 2; j++) {
                a[i][j] = m->af[i][j] * tau;
            }
            a[i][2] = m->bf[i] * tau;
        }
        expm3(a, e);
        fr[0] = e[0][0];
        fr[1] = e[0][1];
        fr[2] = e[1][0];
        fr[3] = e[1][1];
        fr[4] = e[0][2];
        fr[5] = e[1][2];
    } else {
        for (i = 0; i < 6; i++) {
            fr[i] = 0.0;
        }
    }
}

static const double *step_for(const PlantModel *m, PlantStepCache *cache, long long ticks)
{
    unsigned long long h = ((unsigned long long)ticks * 0x9E3779B97F4A7C15ULL) >> 59; /* 5 bits: 32 slots */
    int probe;
    for (probe = 0; probe < PLANT_CACHE_SLOTS; probe++) {
        int slot = (int)((h + (unsigned long long)probe) % PLANT_CACHE_SLOTS);
        double *data = cache->data + (size_t)slot * STEP_SIZE(cache->n);
        if (cache->key[slot] == ticks) {
            return data;
        }
        if (cache->key[slot] == 0) {
            step_compute(m, ticks, data);
            cache->key[slot] = ticks;
            return data;
        }
    }
    step_compute(m, ticks, cache->scratch);
    return cache->scratch;
}

/* ------------------------------------------------------------------ outputs */
static double lin_rate(const PlantModel *m, const PlantState *st, double u)
{
    /* Re(c . (lam z + b u)) = Re(cl . z) + cb u */
    return re_dot(m->n, m->cl_re, m->cl_im, st->z_re, st->z_im) + m->cb * u;
}

PLANT_API double plant_position(const PlantModel *m, const PlantState *st)
{
    return (re_dot(m->n, m->c_re, m->c_im, st->z_re, st->z_im) + m->d * st->s.u_now) + st->s.xf[0];
}

PLANT_API double plant_velocity(const PlantModel *m, const PlantState *st)
{
    return lin_rate(m, st, st->s.u_now) + st->s.xf[1];
}

PLANT_API void plant_outputs(const PlantModel *m, const PlantState *st, double out[2])
{
    out[0] = plant_position(m, st);
    out[1] = plant_velocity(m, st);
}

PLANT_API double plant_measure(const PlantModel *m, double y, double noise_m)
{
    const PlantParameters *p = &m->p;
    if (p->noise_std_m > 0) {
        y = y + noise_m;
    }
    if (p->quantization_m > 0) {
        /* numpy.round: half to even, which nearbyint gives in the default rounding mode */
        y = p->quantization_m * nearbyint(y / p->quantization_m);
    }
    return y;
}

/* ------------------------------------------------------------------ dynamics */
static int state_finite(const PlantState *st)
{
    int i, ok = isfinite(st->s.xf[0]) && isfinite(st->s.xf[1]);
    for (i = 0; i < st->n_modes; i++) {
        ok = ok && isfinite(st->z_re[i]) && isfinite(st->z_im[i]);
    }
    return ok;
}

/* The modal step z <- e z + gamma u over every mode (e, gamma of the transition tr). */
static void modal_step(int n, const double *tr, double *restrict z_re, double *restrict z_im, double un)
{
    const double *restrict e_re = tr, *restrict e_im = tr + n, *restrict g_re = tr + 2 * n, *restrict g_im = tr + 3 * n;
    int i;
    for (i = 0; i < n; i++) {
        double zr = z_re[i], zi = z_im[i];
        z_re[i] = (e_re[i] * zr - e_im[i] * zi) + g_re[i] * un;
        z_im[i] = (e_re[i] * zi + e_im[i] * zr) + g_im[i] * un;
    }
}

/* modes [0, len) of modal_step_rate's chunk: the step, and the rate's terms into t */
static inline void modal_chunk(int len, const double *restrict e_re, const double *restrict e_im,
                        const double *restrict g_re, const double *restrict g_im, const double *restrict cl_re,
                        const double *restrict cl_im, double *restrict z_re, double *restrict z_im, double un,
                        double *restrict t)
{
    int i;
    for (i = 0; i < len; i++) {
        double zr = z_re[i], zi = z_im[i];
        double nr = (e_re[i] * zr - e_im[i] * zi) + g_re[i] * un;
        double ni = (e_re[i] * zi + e_im[i] * zr) + g_im[i] * un;
        z_re[i] = nr;
        z_im[i] = ni;
        t[i] = cl_re[i] * nr - cl_im[i] * ni;
    }
}

/* The modal step that also returns Re(cl . z) of the new z, the friction law's velocity term at the grid
 * instant the step ends on: the same products as re_dot's, summed in its order, each chunk's terms
 * computed in the step's own (vectorised) loop. */
static double modal_step_rate(const PlantModel *m, PlantState *st, const double *tr, double un)
{
    const int n = m->n;
    double t[PLANT_CHUNK], acc = 0.0;
    int i0;
    for (i0 = 0; i0 < n; i0 += PLANT_CHUNK) {
        int len = n - i0 < PLANT_CHUNK ? n - i0 : PLANT_CHUNK;
        modal_chunk(len, tr + i0, tr + n + i0, tr + 2 * n + i0, tr + 3 * n + i0, m->cl_re + i0, m->cl_im + i0,
                    st->z_re + i0, st->z_im + i0, un, t);
        acc = sum_terms(acc, t, len, i0 == 0);
    }
    return acc;
}

PLANT_API int plant_advance(const PlantModel *m, PlantState *st, PlantStepCache *cache, double u, long long d)
{
    PlantScalars *s = &st->s;
    long long n_end, now, j; /* s->n, s->j, s->update_due, s->u_now, s->xf and s->force: in registers over the loop */
    int n = m->n, friction = m->friction, due;
    int have_rate = 0; /* `rate` holds Re(cl . z) of the current z (the last modal step returned it) */
    double rate = 0.0, x0, x1, force, un;
    const double *full = NULL; /* the whole sub-step's transition */
    if (d < 1 || s->n > PLANT_MAX_QUANTA - d || (m->delay_ticks > 0 && s->n > PLANT_MAX_QUANTA - m->delay_ticks)) {
        return PLANT_RANGE;
    }
    if (!s->has_last_u || u != s->last_u) {
        if (m->delay_ticks > 0) {
            long long tail;
            if (fifo_reserve(st, s->n_pending + 1) != PLANT_OK) {
                return PLANT_MEMORY;
            }
            tail = (st->pend_head + s->n_pending) % st->pend_cap;
            st->pend_at[tail] = s->n + m->delay_ticks;
            st->pend_u[tail] = u;
            s->n_pending++;
        } else {
            s->u_now = u;
        }
        s->last_u = u;
        s->has_last_u = 1;
    }
    n_end = s->n + d;
    x0 = s->xf[0];
    x1 = s->xf[1];
    force = s->force;
    now = s->n;
    j = s->j;
    due = s->update_due;
    un = s->u_now;
    for (;;) {
        long long grid = 0, n_next, ticks;
        int on_grid;
        const double *tr;
        while (s->n_pending > 0 && st->pend_at[st->pend_head] <= now) {
            un = st->pend_u[st->pend_head];
            st->pend_head = (st->pend_head + 1) % st->pend_cap;
            s->n_pending--;
        }
        if (friction && due) {
            /* at a grid instant, with the input in force just after it: lin_rate(m, st, u_now) + xf[1] */
            double dot = have_rate ? rate : re_dot(n, m->cl_re, m->cl_im, st->z_re, st->z_im);
            force = plant_friction_force(&m->p, (dot + m->cb * un) + x1);
            due = 0;
        }
        n_next = n_end;
        if (friction) {
            grid = (j + 1) * PLANT_TICKS;
            if (!(n_end < grid)) {
                n_next = grid;
            }
        }
        if (s->n_pending > 0 && st->pend_at[st->pend_head] < n_next) {
            n_next = st->pend_at[st->pend_head];
        }
        on_grid = friction && n_next == grid;
        ticks = n_next - now;
        if (ticks == PLANT_TICKS && full != NULL) { /* a whole sub-step: its transition looked up once per call */
            tr = full;
        } else {
            tr = step_for(m, cache, ticks);
            if (ticks == PLANT_TICKS && tr != cache->scratch) {
                full = tr;
            }
        }
        /* the rate is needed when this step ends on the grid before the call's end (the next force) */
        have_rate = on_grid && n_next < n_end;
        if (have_rate) {
            rate = modal_step_rate(m, st, tr, un);
        } else {
            modal_step(n, tr, st->z_re, st->z_im, un);
        }
        if (friction) {
            const double *fr = tr + 4 * n;
            double y0 = (fr[0] * x0 + fr[1] * x1) + fr[4] * force;
            x1 = (fr[2] * x0 + fr[3] * x1) + fr[5] * force;
            x0 = y0;
        }
        now = n_next;
        if (on_grid) {
            j++;
            due = 1;
        }
        if (now >= n_end) {
            break;
        }
    }
    s->n = now;
    s->j = j;
    s->update_due = due;
    s->u_now = un;
    s->xf[0] = x0;
    s->xf[1] = x1;
    s->force = force;
    return state_finite(st) ? PLANT_OK : PLANT_NONFINITE;
}

PLANT_API int plant_step(const PlantModel *m, PlantState *st, PlantStepCache *cache, double u, long long d,
                         double out[2])
{
    int rc = plant_advance(m, st, cache, u, d);
    plant_outputs(m, st, out);
    if (rc == PLANT_OK && !(isfinite(out[0]) && isfinite(out[1]))) {
        rc = PLANT_OUTPUT; /* a large gain times a large command: C z past the float range */
    }
    return rc;
}

PLANT_API int plant_run(const PlantModel *m, PlantState *st, PlantStepCache *cache, const double *u,
                        long long count, long long d, const double *noise, double *y, double *v, double *ym,
                        long long *done)
{
    long long k;
    int rc = PLANT_OK;
    for (k = 0; k < count; k++) {
        y[k] = plant_position(m, st);
        v[k] = plant_velocity(m, st);
        ym[k] = plant_measure(m, y[k], noise != NULL ? noise[k] : 0.0);
        rc = plant_advance(m, st, cache, u[k], d);
        if (rc != PLANT_OK) {
            break;
        }
    }
    *done = k;
    return rc;
}
