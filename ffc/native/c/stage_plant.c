/*
 * stage_plant.c -- ffcore's built-in physical stage in C; see stage_plant.h.
 *
 * Every operation follows ffcore/plant.py (PlantState.advance, _friction_update,
 * PhysicalPlant._step) in the same order, so that the two agree to rounding.
 * Compile with -ffp-contract=off (no fused multiply-add) to keep that order.
 */
#include "stage_plant.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define PLANT_PI 3.141592653589793 /* == Python's math.pi */

void plant_format_double(double x, char buf[PLANT_NUM_LEN])
{
    int prec;
    for (prec = 15; prec <= 17; prec++) {
        snprintf(buf, PLANT_NUM_LEN, "%.*g", prec, x);
        if (strtod(buf, NULL) == x) {
            return;
        }
    }
}

/* ------------------------------------------------------------------ configuration */
int plant_configure(PlantConfig *cfg, const PlantParameters *p, char *msg, size_t len)
{
    double wn, slope, courant;
    char h[PLANT_NUM_LEN];
    memset(cfg, 0, sizeof *cfg);
    cfg->p = *p;
    wn = 2 * PLANT_PI * p->servo_bandwidth_hz;
    cfg->mass_kg = p->servo_stiffness_n_m / (wn * wn);
    cfg->af[0][0] = 0.0;
    cfg->af[0][1] = 1.0;
    cfg->af[1][0] = -(wn * wn);
    cfg->af[1][1] = -2 * p->servo_damping * wn;
    cfg->bf[0] = 0.0;
    cfg->bf[1] = -1.0 / cfg->mass_kg;
    cfg->friction = p->coulomb_n > 0 || p->stribeck_n > 0 || p->viscous_n_s_m > 0;
    /* the force is held over a sub-step: explicit in the friction slope dF/dv */
    slope = (p->coulomb_n + p->stribeck_n) / p->stick_velocity_m_s + p->viscous_n_s_m;
    courant = slope * p->substep_s / cfg->mass_kg;
    if (courant > 1.0) {
        plant_format_double(p->substep_s, h);
        snprintf(msg, len,
                 "substep_s = %s s is too long for the friction slope %.3g N s/m on a %.3g kg stage "
                 "(needs substep_s * slope / mass <= 1, here %.3g); shorten substep_s or widen "
                 "stick_velocity_m_s",
                 h, slope, cfg->mass_kg, courant);
        return -1;
    }
    return 0;
}

/* ------------------------------------------------------------------ state */
void plant_start(PlantState *st)
{
    memset(st, 0, sizeof *st);
    st->pending = NULL;
    st->update_due = 1; /* the friction force at t = 0 is not yet decided */
}

void plant_release(PlantState *st, const PlantAllocator *alloc)
{
    if (st->pending != NULL) {
        alloc->release(st->pending);
    }
    st->pending = NULL;
    st->n_pending = 0;
    st->cap_pending = 0;
}

int plant_copy(PlantState *dst, const PlantState *src, const PlantAllocator *alloc)
{
    PlantPending *buf = NULL;
    if (src->n_pending > 0) {
        buf = (PlantPending *)alloc->allocate(src->n_pending, sizeof(PlantPending));
        if (buf == NULL) {
            return -1;
        }
        memcpy(buf, src->pending, src->n_pending * sizeof(PlantPending));
    }
    plant_release(dst, alloc);
    *dst = *src;
    dst->pending = buf;
    dst->cap_pending = src->n_pending;
    return 0;
}

void plant_cache_clear(PlantStepCache *cache)
{
    int i;
    for (i = 0; i < PLANT_CACHE_SLOTS; i++) {
        cache->slot[i].used = 0;
    }
    cache->count = 0;
}

void plant_cache_adopt(PlantStepCache *cache, const PlantConfig *cfg)
{
    int i, j, same = 1;
    for (i = 0; i < 2; i++) {
        for (j = 0; j < 2; j++) {
            same = same && cache->af[i][j] == cfg->af[i][j];
        }
        same = same && cache->bf[i] == cfg->bf[i];
    }
    if (!same) {
        plant_cache_clear(cache);
        memcpy(cache->af, cfg->af, sizeof cache->af);
        memcpy(cache->bf, cfg->bf, sizeof cache->bf);
    }
}

static int pending_push(PlantState *st, const PlantAllocator *alloc, double time, double value)
{
    if (st->n_pending == st->cap_pending) {
        size_t cap = st->cap_pending ? 2 * st->cap_pending : 8;
        PlantPending *buf = (PlantPending *)alloc->allocate(cap, sizeof(PlantPending));
        if (buf == NULL) {
            return -1;
        }
        if (st->n_pending > 0) {
            memcpy(buf, st->pending, st->n_pending * sizeof(PlantPending));
        }
        if (st->pending != NULL) {
            alloc->release(st->pending);
        }
        st->pending = buf;
        st->cap_pending = cap;
    }
    st->pending[st->n_pending].time = time;
    st->pending[st->n_pending].value = value;
    st->n_pending++;
    return 0;
}

static double pending_pop(PlantState *st)
{
    double value = st->pending[0].value;
    st->n_pending--;
    if (st->n_pending > 0) {
        memmove(st->pending, st->pending + 1, st->n_pending * sizeof(PlantPending));
    }
    return value;
}

/* ------------------------------------------------------------------ exact steps */

/* numpy's complex division (Smith's method), so that gamma rounds as in ffcore */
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
            s += fabs(a[i][j]);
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
                s += a[i][k] * b[k][j];
            }
            r[i][j] = s;
        }
    }
    memcpy(out, r, sizeof r);
}

/* exp(a) of a 3x3 matrix: scaling and squaring with a Taylor series (to below 1e-17 relative). */
static void expm3(double a[3][3], double out[3][3])
{
    double scaled[3][3], term[3][3], sum[3][3];
    double norm = norm1_3(a), scale = 1.0;
    int s = 0, i, j, k;
    while (norm * scale > 0.5) {
        scale *= 0.5;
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
        for (i = 0; i < 3; i++) {
            for (j = 0; j < 3; j++) {
                term[i][j] /= k;
                sum[i][j] += term[i][j];
            }
        }
        if (norm1_3(term) <= 1e-18 * norm1_3(sum)) {
            break;
        }
    }
    for (i = 0; i < s; i++) {
        matmul3(sum, sum, sum);
    }
    memcpy(out, sum, sizeof sum);
}

static void step_compute(PlantStep *s, const PlantConfig *cfg, double tau)
{
    double m[3][3], e[3][3];
    int i, j;
    for (i = 0; i < PLANT_N; i++) {
        /* e = exp(lam tau); gamma = (e - 1) / lam * b */
        double x = PLANT_LAM_RE[i] * tau, y = PLANT_LAM_IM[i] * tau;
        double ex = exp(x), qr, qi;
        s->e_re[i] = ex * cos(y);
        s->e_im[i] = ex * sin(y);
        cdiv(s->e_re[i] - 1.0, s->e_im[i], PLANT_LAM_RE[i], PLANT_LAM_IM[i], &qr, &qi);
        s->g_re[i] = qr * PLANT_B_RE[i] - qi * PLANT_B_IM[i];
        s->g_im[i] = qr * PLANT_B_IM[i] + qi * PLANT_B_RE[i];
    }
    /* friction path: expm([[Af tau, Bf tau], [0, 0]]) */
    memset(m, 0, sizeof m);
    for (i = 0; i < 2; i++) {
        for (j = 0; j < 2; j++) {
            m[i][j] = cfg->af[i][j] * tau;
        }
        m[i][2] = cfg->bf[i] * tau;
    }
    expm3(m, e);
    for (i = 0; i < 2; i++) {
        for (j = 0; j < 2; j++) {
            s->phi[i][j] = e[i][j];
        }
        s->gam[i] = e[i][2];
    }
}

static const PlantStep *step_for(PlantStepCache *cache, const PlantConfig *cfg, double tau)
{
    long long key = (long long)nearbyint(tau * 1e15);
    unsigned long long h = ((unsigned long long)key * 0x9E3779B97F4A7C15ULL) >> 58;
    int probe;
    for (probe = 0; probe < PLANT_CACHE_SLOTS; probe++) {
        PlantStep *s = &cache->slot[(h + (unsigned long long)probe) % PLANT_CACHE_SLOTS];
        if (s->used && s->key == key) {
            return s;
        }
        if (!s->used) {
            if (cache->count >= PLANT_CACHE_FILL) {
                break;
            }
            step_compute(s, cfg, tau);
            s->key = key;
            s->used = 1;
            cache->count++;
            return s;
        }
    }
    step_compute(&cache->scratch, cfg, tau);
    return &cache->scratch;
}

/* ------------------------------------------------------------------ outputs */
static double lin_rate(const PlantState *st, double u)
{
    /* Re(c . (lam z + b u)) */
    double acc = 0.0;
    int i;
    for (i = 0; i < PLANT_N; i++) {
        double zr = PLANT_LAM_RE[i] * st->z_re[i] - PLANT_LAM_IM[i] * st->z_im[i];
        double zi = PLANT_LAM_RE[i] * st->z_im[i] + PLANT_LAM_IM[i] * st->z_re[i];
        zr = zr + PLANT_B_RE[i] * u;
        zi = zi + PLANT_B_IM[i] * u;
        acc += PLANT_C_RE[i] * zr - PLANT_C_IM[i] * zi;
    }
    return acc;
}

double plant_position(const PlantState *st)
{
    double acc = 0.0;
    int i;
    for (i = 0; i < PLANT_N; i++) {
        acc += PLANT_C_RE[i] * st->z_re[i] - PLANT_C_IM[i] * st->z_im[i];
    }
    return acc + PLANT_D * st->u_now + st->xf[0];
}

double plant_velocity(const PlantState *st)
{
    return lin_rate(st, st->u_now) + st->xf[1];
}

static unsigned long long mix64(unsigned long long z)
{
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

#define PLANT_GOLDEN 0x9E3779B97F4A7C15ULL

double plant_noise(unsigned long long seed, unsigned long long trial, unsigned long long k)
{
    /* SplitMix64 (Steele, Lea and Flood 2014) from a state keyed by (seed, trial); sample k uses
     * outputs 2k+1 and 2k+2 and the cosine branch of Box-Muller. Counter based: no stream state. */
    unsigned long long key = mix64(mix64(seed * PLANT_GOLDEN + 1ULL) ^ mix64(trial * PLANT_GOLDEN + 2ULL));
    unsigned long long r1 = mix64(key + (2ULL * k + 1ULL) * PLANT_GOLDEN);
    unsigned long long r2 = mix64(key + (2ULL * k + 2ULL) * PLANT_GOLDEN);
    double u1 = ((double)(r1 >> 11) + 1.0) * (1.0 / 9007199254740992.0); /* (0, 1] */
    double u2 = (double)(r2 >> 11) * (1.0 / 9007199254740992.0);        /* [0, 1) */
    return sqrt(-2.0 * log(u1)) * cos(2.0 * PLANT_PI * u2);
}

double plant_measured(const PlantState *st, const PlantConfig *cfg)
{
    double y = plant_position(st);
    const PlantParameters *p = &cfg->p;
    if (p->noise_std_m > 0) {
        y = y + p->noise_std_m * plant_noise(p->noise_seed, p->trial, (unsigned long long)st->sample);
    }
    if (p->quantization_m > 0) {
        /* numpy.round: half to even, which nearbyint gives in the default rounding mode */
        y = p->quantization_m * nearbyint(y / p->quantization_m);
    }
    return y;
}

/* ------------------------------------------------------------------ dynamics */
static void friction_update(PlantState *st, const PlantConfig *cfg)
{
    const PlantParameters *p = &cfg->p;
    double v = lin_rate(st, st->u_now) + st->xf[1];
    double r = v / p->stribeck_velocity_m_s;
    double level = p->coulomb_n + p->stribeck_n * exp(-(r * r));
    st->force = level * tanh(v / p->stick_velocity_m_s) + p->viscous_n_s_m * v;
}

int plant_advance(PlantState *st, const PlantConfig *cfg, PlantStepCache *cache, const PlantAllocator *alloc,
                  double u, double duration, char *msg, size_t len)
{
    const PlantParameters *p = &cfg->p;
    double t_end, h, tol;
    int i, friction = cfg->friction;
    char num[PLANT_NUM_LEN];
    if (!(duration > 0 && isfinite(duration))) {
        plant_format_double(duration, num);
        snprintf(msg, len, "duration must be a positive finite number [s], got %s", num);
        return -1;
    }
    if (!isfinite(u)) {
        plant_format_double(u, num);
        snprintf(msg, len, "command must be finite, got %s", num);
        return -1;
    }
    if (!st->has_last_u || u != st->last_u) {
        if (p->input_delay_s > 0) {
            if (pending_push(st, alloc, st->t + p->input_delay_s, u) != 0) {
                snprintf(msg, len, "out of memory for the input delay queue (%lu entries)",
                         (unsigned long)st->n_pending);
                return -1;
            }
        } else {
            st->u_now = u;
        }
        st->last_u = u;
        st->has_last_u = 1;
    }
    t_end = st->t + duration;
    h = p->substep_s;
    tol = 1e-9 * h; /* times closer than this are the same instant */
    for (;;) {
        double grid, t_next, tau;
        while (st->n_pending > 0 && st->pending[0].time <= st->t + tol) {
            st->u_now = pending_pop(st);
        }
        if (friction && st->update_due) {
            /* at a grid instant, with the input in force just after it */
            friction_update(st, cfg);
            st->update_due = 0;
        }
        grid = friction ? (double)(st->j + 1) * h : INFINITY;
        t_next = (t_end < grid - tol) ? t_end : grid;
        if (st->n_pending > 0 && st->pending[0].time < t_next - tol) {
            t_next = st->pending[0].time;
        }
        tau = t_next - st->t;
        if (tau > tol) {
            const PlantStep *s = step_for(cache, cfg, tau);
            for (i = 0; i < PLANT_N; i++) {
                double zr = s->e_re[i] * st->z_re[i] - s->e_im[i] * st->z_im[i];
                double zi = s->e_re[i] * st->z_im[i] + s->e_im[i] * st->z_re[i];
                st->z_re[i] = zr + s->g_re[i] * st->u_now;
                st->z_im[i] = zi + s->g_im[i] * st->u_now;
            }
            if (friction) {
                double x0 = s->phi[0][0] * st->xf[0] + s->phi[0][1] * st->xf[1];
                double x1 = s->phi[1][0] * st->xf[0] + s->phi[1][1] * st->xf[1];
                st->xf[0] = x0 + s->gam[0] * st->force;
                st->xf[1] = x1 + s->gam[1] * st->force;
            }
        }
        st->t = t_next;
        if (friction && t_next == grid) {
            st->j++;
            st->update_due = 1;
        }
        if (st->t >= t_end - tol) {
            if (st->t < t_end) {
                st->t = t_end;
            }
            break;
        }
    }
    {
        int finite = isfinite(st->xf[0]) && isfinite(st->xf[1]);
        for (i = 0; i < PLANT_N; i++) {
            finite = finite && isfinite(st->z_re[i]) && isfinite(st->z_im[i]);
        }
        if (!finite) {
            plant_format_double(st->t, num);
            snprintf(msg, len, "the plant state became non-finite at t = %s s", num);
            return -1;
        }
    }
    return 0;
}
