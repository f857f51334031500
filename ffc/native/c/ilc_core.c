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
    h.fixed = 0;
    h.s = h.active ? sqrt((double)(n - h.k)) : 1.0;
    return h;
}

IlcHold ilc_hold_fixed(size_t n, long hold_from)
{
    IlcHold h = ilc_hold(n, hold_from);
    h.fixed = h.active;
    return h;
}

size_t ilc_hold_size(const IlcHold *h)
{
    return h->active ? (h->fixed ? h->k : h->k + 1) : h->n;
}

void ilc_hold_restrict(const IlcHold *h, const double *x, double *v)
{
    if (x != v) {
        memmove(v, x, h->k * sizeof *v);
    }
    if (h->active && !h->fixed) {
        v[h->k] = ilc_sum(x + h->k, h->n - h->k) / h->s;
    }
}

void ilc_hold_expand(const IlcHold *h, const double *v, double *x)
{
    size_t i;
    if (h->active) {
        double tail = h->fixed ? 0.0 : v[h->k] / h->s;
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
    if (h->active && h->fixed) { /* ffcore.ilc_methods.HoldMap(fixed=True).project: the tail is not learned */
        for (i = h->k; i < n; i++) {
            du[i] = 0.0;
        }
    } else if (h->active) { /* ffcore.ilc._hold_project: the tail replaced by its mean */
        double mean = ilc_sum(du + h->k, n - h->k) / (double)(n - h->k);
        for (i = h->k; i < n; i++) {
            du[i] = mean;
        }
    }
    for (i = 0; i < n; i++) {
        du[i] = step * du[i];
    }
}

/* out = A v = G P v (n samples); x: n doubles of scratch */
static void op_forward(const IlcFilter *g, const IlcHold *h, const double *v, double *out, double *x)
{
    ilc_hold_expand(h, v, x);
    ilc_filter_apply(g, x, out, h->n);
}

/* out = A^T u = P^T G^T u (hold-size values); x: n doubles of scratch */
static void op_adjoint(const IlcFilter *g, const IlcHold *h, const double *u, double *out, double *x)
{
    ilc_filter_adjoint(g, u, x, h->n);
    ilc_hold_restrict(h, x, out);
}

static double norm2(const double *x, size_t n)
{
    return sqrt(ilc_dot(x, x, n));
}

static double sign(double x)
{
    return x > 0 ? 1.0 : x < 0 ? -1.0 : 0.0;
}

/* Givens rotation (c, s, r) of scipy's lsqr._sym_ortho (S.-C. Choi's SymOrtho) */
static void sym_ortho(double a, double b, double *c, double *s, double *r)
{
    double tau;
    if (b == 0) {
        *c = sign(a), *s = 0.0, *r = fabs(a);
    } else if (a == 0) {
        *c = 0.0, *s = sign(b), *r = fabs(b);
    } else if (fabs(b) > fabs(a)) {
        tau = a / b;
        *s = sign(b) / sqrt(1 + tau * tau);
        *c = *s * tau;
        *r = b / *s;
    } else {
        tau = b / a;
        *c = sign(a) / sqrt(1 + tau * tau);
        *s = *c * tau;
        *r = a / *c;
    }
}

/* LSQR (Paige and Saunders, ACM TOMS 8, 1982) for min ||A v - b||^2 + damp^2 ||v||^2, A = G P, b = -e,
 * from v = 0, as scipy.sparse.linalg.lsqr computes it (same recurrences and stopping tests, atol = btol =
 * rtol, no condition limit, at most maxiter steps), which is what ffcore.ilc_methods.norm_optimal_update
 * calls. Returns the steps taken; v: hold-size values. */
static int lsqr(const IlcFilter *g, const IlcHold *h, double damp, double rtol, size_t maxiter, const double *e,
                double *v, double *work)
{
    const double eps = 2.220446049250313e-16; /* numpy.finfo(float64).eps */
    size_t i, n = h->n, m = ilc_hold_size(h);
    double *u = work, *vv = work + n, *w = work + 2 * n, *t = work + 3 * n, *x = work + 4 * n;
    double anorm = 0.0, acond = 0.0, dampsq = damp * damp, ddnorm = 0.0, res2 = 0.0, xnorm = 0.0, xxnorm = 0.0;
    double z = 0.0, cs2 = -1.0, sn2 = 0.0, bnorm, beta, alfa = 0.0, rhobar, phibar, rnorm, arnorm;
    int itn = 0;
    for (i = 0; i < n; i++) u[i] = -e[i];
    for (i = 0; i < m; i++) v[i] = 0.0;
    bnorm = norm2(u, n);
    beta = bnorm;
    if (beta > 0) {
        for (i = 0; i < n; i++) u[i] = (1 / beta) * u[i];
        op_adjoint(g, h, u, vv, x);
        alfa = norm2(vv, m);
    } else {
        for (i = 0; i < m; i++) vv[i] = 0.0;
    }
    if (alfa > 0) {
        for (i = 0; i < m; i++) vv[i] = (1 / alfa) * vv[i];
    }
    memcpy(w, vv, m * sizeof *w);
    rhobar = alfa;
    phibar = beta;
    rnorm = beta;
    arnorm = alfa * beta;
    if (arnorm == 0) {
        return 0;
    }
    while ((size_t)itn < maxiter) {
        double rhobar1, psi, cs, sn, rho, theta, phi, tau, t1, t2, dk2 = 0.0, delta, gambar, rhs, zbar, gamma;
        double res1, test1, test2, test3, rtol_k;
        int stop = 0;
        itn++;
        op_forward(g, h, vv, t, x);
        for (i = 0; i < n; i++) u[i] = t[i] - alfa * u[i];
        beta = norm2(u, n);
        if (beta > 0) {
            for (i = 0; i < n; i++) u[i] = (1 / beta) * u[i];
            anorm = sqrt(anorm * anorm + alfa * alfa + beta * beta + dampsq);
            op_adjoint(g, h, u, t, x);
            for (i = 0; i < m; i++) vv[i] = t[i] - beta * vv[i];
            alfa = norm2(vv, m);
            if (alfa > 0) {
                for (i = 0; i < m; i++) vv[i] = (1 / alfa) * vv[i];
            }
        }
        if (damp > 0) {
            double cs1, sn1;
            rhobar1 = sqrt(rhobar * rhobar + dampsq);
            cs1 = rhobar / rhobar1;
            sn1 = damp / rhobar1;
            psi = sn1 * phibar;
            phibar = cs1 * phibar;
        } else {
            rhobar1 = rhobar;
            psi = 0.0;
        }
        sym_ortho(rhobar1, beta, &cs, &sn, &rho);
        theta = sn * alfa;
        rhobar = -cs * alfa;
        phi = cs * phibar;
        phibar = sn * phibar;
        tau = sn * phi;
        t1 = phi / rho;
        t2 = -theta / rho;
        for (i = 0; i < m; i++) {
            double dk = (1 / rho) * w[i];
            dk2 += dk * dk;
            v[i] = v[i] + t1 * w[i];
            w[i] = vv[i] + t2 * w[i];
        }
        dk2 = sqrt(dk2);
        ddnorm = ddnorm + dk2 * dk2;
        delta = sn2 * rho;
        gambar = -cs2 * rho;
        rhs = phi - delta * z;
        zbar = rhs / gambar;
        xnorm = sqrt(xxnorm + zbar * zbar);
        gamma = sqrt(gambar * gambar + theta * theta);
        cs2 = gambar / gamma;
        sn2 = theta / gamma;
        z = rhs / gamma;
        xxnorm = xxnorm + z * z;
        acond = anorm * sqrt(ddnorm);
        res1 = phibar * phibar;
        res2 = res2 + psi * psi;
        rnorm = sqrt(res1 + res2);
        arnorm = alfa * fabs(tau);
        test1 = rnorm / bnorm;
        test2 = arnorm / (anorm * rnorm + eps);
        test3 = 1 / (acond + eps);
        t1 = test1 / (1 + anorm * xnorm / bnorm);
        rtol_k = rtol + rtol * anorm * xnorm / bnorm;
        stop = 1 + test3 <= 1 || 1 + test2 <= 1 || 1 + t1 <= 1 || test2 <= rtol || test1 <= rtol_k;
        if (stop) {
            break;
        }
    }
    return itn;
}

IlcSolve ilc_norm_optimal_update(const IlcFilter *g, const IlcHold *h, double weight, double rtol, size_t maxiter,
                                 const double *e, double *du, size_t n, double *work)
{
    size_t i, m = ilc_hold_size(h);
    double *v = work + 5 * n, *x = work, *y = work + n, *r = work + 2 * n, bnorm;
    IlcSolve out = {0, 0.0};
    /* b = P^T G^T e: nothing to correct when it is zero (as _least_squares returns) */
    op_adjoint(g, h, e, r, x);
    bnorm = norm2(r, m);
    if (bnorm == 0.0) {
        memset(du, 0, n * sizeof *du);
        return out;
    }
    out.iterations = lsqr(g, h, sqrt(weight), rtol, maxiter, e, v, work);
    ilc_hold_expand(h, v, du);
    /* the normal equations' relative residual ||P^T G^T (e + G du) + w v|| / ||P^T G^T e|| */
    ilc_filter_apply(g, du, y, n);
    for (i = 0; i < n; i++) y[i] = e[i] + y[i];
    op_adjoint(g, h, y, r, x);
    for (i = 0; i < m; i++) r[i] = r[i] + weight * v[i];
    out.relative_residual = norm2(r, m) / bnorm;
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
