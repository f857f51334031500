/*
 * ilc_core.c -- the learning numerics of the native ILC controller; see ilc_core.h.
 *
 * Compile without fused multiply-add (-ffp-contract=off): every product and sum is then rounded
 * as numpy and scipy round it, in the same order.
 */
#include "ilc_core.h"

#include <math.h>
#include <string.h>

/* ------------------------------------------------------------------ filtering */

/* One sample through the cascade (scipy.signal.sosfilt, direct form II transposed). */
static double cascade(const IlcFilter *g, double *zi, double x)
{
    size_t s;
    double x_cur = x;
    for (s = 0; s < g->n_sections; s++) {
        const double *c = g->sos[s];
        double *z = zi + 2 * s;
        double x_new = c[0] * x_cur + z[0];
        z[0] = c[1] * x_cur - c[4] * x_new + z[1];
        z[1] = c[2] * x_cur - c[5] * x_new;
        x_cur = x_new;
    }
    return x_cur;
}

void ilc_filter_apply(const IlcFilter *g, const double *x, double *y, size_t n)
{
    double zi[2 * ILC_MAX_SECTIONS];
    size_t j, shift = g->shift < n ? g->shift : n;
    memset(zi, 0, sizeof zi);
    for (j = 0; j < shift; j++) {
        y[j] = 0.0;
    }
    for (j = 0; j + shift < n; j++) {
        y[j + shift] = g->gain * cascade(g, zi, x[j]);
    }
}

void ilc_filter_adjoint(const IlcFilter *g, const double *e, double *y, size_t n)
{
    double zi[2 * ILC_MAX_SECTIONS];
    size_t j, shift = g->shift < n ? g->shift : n;
    memset(zi, 0, sizeof zi);
    for (j = 0; j < shift; j++) {
        y[n - 1 - j] = 0.0;
    }
    for (j = 0; j + shift < n; j++) { /* sample j of the reversed record is e[n-1-j] */
        y[n - 1 - j - shift] = g->gain * cascade(g, zi, e[n - 1 - j]);
    }
}

/* ------------------------------------------------------------------ sums */

/* numpy's pairwise summation (DOUBLE_pairwise_sum); squares the terms when `square` */
static double pairwise(const double *a, size_t n, int square)
{
#define TERM(i) (square ? a[i] * a[i] : a[i])
    if (n < 8) {
        size_t i;
        double res = 0.0;
        for (i = 0; i < n; i++) {
            res += TERM(i);
        }
        return res;
    }
    if (n <= 128) {
        double r[8], res;
        size_t i, j;
        for (j = 0; j < 8; j++) {
            r[j] = TERM(j);
        }
        for (i = 8; i < n - (n % 8); i += 8) {
            for (j = 0; j < 8; j++) {
                r[j] += TERM(i + j);
            }
        }
        res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for (; i < n; i++) {
            res += TERM(i);
        }
        return res;
    } else {
        size_t n2 = n / 2;
        n2 -= n2 % 8;
        return pairwise(a, n2, square) + pairwise(a + n2, n - n2, square);
    }
#undef TERM
}

double ilc_sum(const double *x, size_t n)
{
    return pairwise(x, n, 0);
}

double ilc_dot(const double *a, const double *b, size_t n)
{
    size_t i;
    double s = 0.0;
    for (i = 0; i < n; i++) {
        s += a[i] * b[i];
    }
    return s;
}

size_t ilc_first_nonfinite(const double *x, size_t n)
{
    size_t i;
    for (i = 0; i < n; i++) {
        if (!isfinite(x[i])) {
            return i;
        }
    }
    return n;
}

/* ------------------------------------------------------------------ the hold map */
IlcHold ilc_hold(size_t n, long hold_from)
{
    IlcHold h;
    h.n = n;
    h.active = hold_from >= 0 && (size_t)hold_from < n;
    h.k = h.active ? (size_t)hold_from : n;
    h.s = h.active ? sqrt((double)(n - h.k)) : 1.0;
    return h;
}

size_t ilc_hold_size(const IlcHold *h)
{
    return h->active ? h->k + 1 : h->n;
}

void ilc_hold_restrict(const IlcHold *h, const double *x, double *v)
{
    if (x != v) {
        memmove(v, x, h->k * sizeof *v);
    }
    if (h->active) {
        v[h->k] = ilc_sum(x + h->k, h->n - h->k) / h->s;
    }
}

void ilc_hold_expand(const IlcHold *h, const double *v, double *x)
{
    size_t i;
    if (h->active) {
        double tail = v[h->k] / h->s;
        for (i = h->k; i < h->n; i++) {
            x[i] = tail;
        }
    }
    if (x != v) {
        memmove(x, v, h->k * sizeof *x);
    }
}

/* ------------------------------------------------------------------ update laws */
void ilc_gradient_update(const IlcFilter *g, const IlcHold *h, double alpha, const double *e, double *du,
                         size_t n)
{
    size_t i;
    double step = -alpha;
    ilc_filter_adjoint(g, e, du, n);
    if (h->active) { /* ffcore.ilc._hold_project: the tail replaced by its mean */
        double mean = ilc_sum(du + h->k, n - h->k) / (double)(n - h->k);
        for (i = h->k; i < n; i++) {
            du[i] = mean;
        }
    }
    for (i = 0; i < n; i++) {
        du[i] = step * du[i];
    }
}

/* ap = (P^T G^T G P + w I) p; x, y: n doubles of scratch */
static void normal_operator(const IlcFilter *g, const IlcHold *h, double weight, const double *p, double *ap,
                            double *x, double *y)
{
    size_t i, m = ilc_hold_size(h);
    ilc_hold_expand(h, p, x);
    ilc_filter_apply(g, x, y, h->n);
    ilc_filter_adjoint(g, y, x, h->n);
    ilc_hold_restrict(h, x, ap);
    for (i = 0; i < m; i++) {
        ap[i] = ap[i] + weight * p[i];
    }
}

IlcSolve ilc_norm_optimal_update(const IlcFilter *g, const IlcHold *h, double weight, double rtol, size_t maxiter,
                                 const double *e, double *du, size_t n, double *work)
{
    size_t i, m = ilc_hold_size(h);
    double *v = work, *r = work + n, *p = work + 2 * n, *ap = work + 3 * n, *x = work + 4 * n, *y = work + 5 * n;
    double bnorm, rr;
    IlcSolve out = {0, 0.0};
    /* b = -P^T G^T e, kept in r (the residual of v = 0) */
    ilc_filter_adjoint(g, e, x, n);
    ilc_hold_restrict(h, x, r);
    for (i = 0; i < m; i++) {
        r[i] = -r[i];
        v[i] = 0.0;
    }
    bnorm = sqrt(ilc_dot(r, r, m));
    if (bnorm != 0.0) {
        memcpy(p, r, m * sizeof *p);
        rr = ilc_dot(r, r, m);
        while ((size_t)out.iterations < maxiter && sqrt(rr) > rtol * bnorm) {
            double pap, a, rr_new, beta;
            normal_operator(g, h, weight, p, ap, x, y);
            pap = ilc_dot(p, ap, m);
            if (pap <= 0.0) { /* A singular along p: stop at the current iterate */
                break;
            }
            a = rr / pap;
            for (i = 0; i < m; i++) {
                v[i] += a * p[i];
                r[i] -= a * ap[i];
            }
            rr_new = ilc_dot(r, r, m);
            beta = rr_new / rr;
            for (i = 0; i < m; i++) {
                p[i] = r[i] + beta * p[i];
            }
            rr = rr_new;
            out.iterations++;
        }
        out.relative_residual = sqrt(rr) / bnorm;
    }
    ilc_hold_expand(h, v, du);
    return out;
}

/* ------------------------------------------------------------------ metrics */
IlcTrialMetrics ilc_trial_metrics(const double *y, const double *ref, double *e, size_t n, double target,
                                  double epsilon, double dt)
{
    IlcTrialMetrics m;
    size_t i, last = n;
    double peak = 0.0;
    for (i = 0; i < n; i++) {
        e[i] = y[i] - ref[i];
        if (fabs(e[i]) > peak) {
            peak = fabs(e[i]);
        }
        if (fabs(y[i] - target) >= epsilon) {
            last = i;
        }
    }
    m.max_abs_error_m = peak;
    m.rms_error_m = sqrt(pairwise(e, n, 1) / (double)n);
    m.error_norm_m = sqrt(ilc_dot(e, e, n));
    if (last == n) { /* never outside the band */
        m.settled = 1;
        m.settle_s = 0.0;
    } else if (last == n - 1) {
        m.settled = 0;
        m.settle_s = 0.0;
    } else {
        m.settled = 1;
        m.settle_s = (double)(last + 1) * dt;
    }
    return m;
}
