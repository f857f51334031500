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

/* ------------------------------------------------------------------ norm-optimal: the exact LQ solve */
/* out = the tridiagonal matrix (diag, upper, lower) times x; out and x may not overlap */
static void band(const double *restrict diag, const double *restrict upper, const double *restrict lower,
                 const double *restrict x, double *restrict out, size_t nx)
{
    size_t i;
    if (nx < 2) {
        if (nx == 1) out[0] = diag[0] * x[0];
        return;
    }
    out[0] = diag[0] * x[0] + upper[0] * x[1];
    for (i = 1; i + 1 < nx; i++) {
        out[i] = lower[i - 1] * x[i - 1] + diag[i] * x[i] + upper[i] * x[i + 1];
    }
    out[nx - 1] = lower[nx - 2] * x[nx - 2] + diag[nx - 1] * x[nx - 1];
}

/* out = A x, or A^T x when `transposed` (out and x may not overlap) */
static void lq_a(const IlcLqModel *q, const double *restrict x, double *restrict out, int transposed)
{
    size_t j, nnz = q->nnz;
    const int *restrict rows = transposed ? q->cols : q->rows, *restrict cols = transposed ? q->rows : q->cols;
    const double *restrict values = q->values;
    band(q->diag, transposed ? q->lower : q->upper, transposed ? q->upper : q->lower, x, out, q->nx);
    for (j = 0; j < nnz; j++) {
        out[rows[j]] += values[j] * x[cols[j]];
    }
}

size_t ilc_norm_optimal_steps(const IlcHold *h)
{
    return h->active ? (h->fixed ? h->k : h->k + 1) : h->n;
}

size_t ilc_norm_optimal_gains_work(size_t nx)
{
    size_t m = nx + 1;
    return 6 * m * m + 4 * m;
}

/* One step back of the Riccati recursion (ffcore.norm_optimal._riccati), dense, Joseph form:
 * from P (m x m), the transition Ah (m x no, row-major), the input column Bh (m; NULL: no input), the
 * output row Ch (no) and D, to Pn (no x no) = Acl^T P Acl + Ccl Ccl^T + w K K^T (+ wlast on the last
 * diagonal entry), Acl = Ah - Bh K, Ccl = Ch - D K, symmetrised; K (no) and R returned when Bh is given.
 * scratch: acl and t (m x no), pb (m). Returns R (0 without input). */
static double riccati_step(const double *P, size_t m, const double *Ah, const double *Bh, const double *Ch, double D,
                           double w, double wlast, size_t no, double *Pn, double *K, double *acl, double *t,
                           double *pb)
{
    size_t i, j, l;
    double R = 0.0;
    if (Bh != NULL) {
        for (i = 0; i < m; i++) {
            double acc = 0.0;
            for (j = 0; j < m; j++) acc += P[i * m + j] * Bh[j];
            pb[i] = acc;
        }
        R = w + D * D;
        for (i = 0; i < m; i++) R += Bh[i] * pb[i];
        for (j = 0; j < no; j++) {
            double acc = 0.0;
            for (i = 0; i < m; i++) acc += pb[i] * Ah[i * no + j];
            K[j] = (acc + D * Ch[j]) / R;
        }
    }
    for (i = 0; i < m; i++) {
        for (j = 0; j < no; j++) {
            acl[i * no + j] = Bh != NULL ? Ah[i * no + j] - Bh[i] * K[j] : Ah[i * no + j];
        }
    }
    for (i = 0; i < m; i++) { /* t = P Acl */
        for (j = 0; j < no; j++) {
            double acc = 0.0;
            for (l = 0; l < m; l++) acc += P[i * m + l] * acl[l * no + j];
            t[i * no + j] = acc;
        }
    }
    for (i = 0; i < no; i++) {
        double ci = Bh != NULL ? Ch[i] - D * K[i] : Ch[i];
        for (j = 0; j < no; j++) {
            double acc = 0.0, cj = Bh != NULL ? Ch[j] - D * K[j] : Ch[j];
            for (l = 0; l < m; l++) acc += acl[l * no + i] * t[l * no + j];
            acc += ci * cj;
            if (Bh != NULL) acc += w * K[i] * K[j];
            Pn[i * no + j] = acc;
        }
    }
    if (wlast != 0.0) Pn[no * no - 1] += wlast;
    for (i = 0; i < no; i++) {
        for (j = i + 1; j < no; j++) {
            double avg = 0.5 * (Pn[i * no + j] + Pn[j * no + i]);
            Pn[i * no + j] = Pn[j * no + i] = avg;
        }
    }
    return R;
}

size_t ilc_norm_optimal_gains(const IlcLqModel *q, const IlcHold *h, double weight, double *K, double *rinv,
                              double *work)
{
    size_t nx = q->nx, m = nx + 1, n = h->n, steps = ilc_norm_optimal_steps(h), i, j, t;
    int held = h->active && !h->fixed;
    double *P = work, *Pn = P + m * m, *Ah = Pn + m * m, *acl = Ah + m * m, *tt = acl + m * m, *A = tt + m * m;
    double *Bh = A + m * m, *Ch = Bh + m, *pb = Ch + m, *unused = pb + m;
    (void)unused;
    memset(A, 0, nx * nx * sizeof *A);
    for (i = 0; i < nx; i++) {
        A[i * nx + i] = q->diag[i];
        if (i + 1 < nx) {
            A[i * nx + i + 1] = q->upper[i];
            A[(i + 1) * nx + i] = q->lower[i];
        }
    }
    for (j = 0; j < q->nnz; j++) {
        A[q->rows[j] * nx + q->cols[j]] = q->values[j];
    }
    if (held) { /* the augmented tail (x, c): Aa = [[A, B], [0, 1]], Ca = [C, D], stage cost + w c^2 */
        memset(Ah, 0, m * m * sizeof *Ah);
        for (i = 0; i < nx; i++) {
            for (j = 0; j < nx; j++) Ah[i * m + j] = A[i * nx + j];
            Ah[i * m + nx] = q->b[i];
            Ch[i] = q->c[i];
        }
        Ah[nx * m + nx] = 1.0;
        Ch[nx] = q->d;
        memset(P, 0, m * m * sizeof *P);
        for (t = n; t-- > steps;) {
            riccati_step(P, m, Ah, NULL, Ch, 0.0, weight, weight, m, Pn, NULL, acl, tt, pb);
            memcpy(P, Pn, m * m * sizeof *P);
        }
    } else { /* the fixed tail: no input */
        memset(P, 0, nx * nx * sizeof *P);
        for (t = n; t-- > steps;) {
            riccati_step(P, nx, A, NULL, q->c, 0.0, weight, 0.0, nx, Pn, NULL, acl, tt, pb);
            memcpy(P, Pn, nx * nx * sizeof *P);
        }
    }
    for (t = steps; t-- > 0;) {
        double R;
        if (held && t == h->k) { /* c chosen here: A_k = [A; 0], B_k = [B; 1] on the augmented P */
            memset(Ah, 0, m * nx * sizeof *Ah);
            memcpy(Ah, A, nx * nx * sizeof *Ah);
            memcpy(Bh, q->b, nx * sizeof *Bh);
            Bh[nx] = 1.0;
            R = riccati_step(P, m, Ah, Bh, q->c, q->d, weight, 0.0, nx, Pn, K + t * nx, acl, tt, pb);
        } else {
            R = riccati_step(P, nx, A, q->b, q->c, q->d, weight, 0.0, nx, Pn, K + t * nx, acl, tt, pb);
        }
        if (!(R >= weight && isfinite(R))) {
            return t + 1;
        }
        rinv[t] = 1.0 / R;
        memcpy(P, Pn, nx * nx * sizeof *P);
    }
    return 0;
}

/* a . b with four partial sums (the passes' critical path is this reduction) */
static double dot4(const double *a, const double *b, size_t n)
{
    double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
    size_t i = 0;
    for (; i + 4 <= n; i += 4) {
        s0 += a[i] * b[i];
        s1 += a[i + 1] * b[i + 1];
        s2 += a[i + 2] * b[i + 2];
        s3 += a[i + 3] * b[i + 3];
    }
    for (; i < n; i++) {
        s0 += a[i] * b[i];
    }
    return (s0 + s1) + (s2 + s3);
}

void ilc_norm_optimal_update(const IlcLqModel *q, const IlcHold *h, const double *K, const double *rinv,
                             const double *e, double *du, double *work)
{
    size_t nx = q->nx, n = h->n, steps = ilc_norm_optimal_steps(h), i, t;
    int held = h->active && !h->fixed;
    const double *restrict B = q->b, *restrict C = q->c;
    double *restrict s = work, *restrict tmp = work + nx, sc = 0.0, D = q->d;
    memset(s, 0, nx * sizeof *s);
    for (t = n; t-- > steps;) { /* the tail: no input; the held value's costate sums beta */
        sc += dot4(B, s, nx) + D * e[t];
        lq_a(q, s, tmp, 1);
        for (i = 0; i < nx; i++) s[i] = tmp[i] + C[i] * e[t];
    }
    for (t = steps; t-- > 0;) { /* beta_t is kept in du[t] until the forward pass reads it */
        const double *restrict k = K + t * nx;
        double b = dot4(B, s, nx) + D * e[t], et = e[t];
        if (held && t == h->k) {
            b += sc;
        }
        du[t] = b;
        lq_a(q, s, tmp, 1);
        for (i = 0; i < nx; i++) s[i] = tmp[i] + (C[i] * et - k[i] * b);
    }
    memset(s, 0, nx * sizeof *s); /* now x */
    for (t = 0; t < steps; t++) {
        double u = -dot4(K + t * nx, s, nx) - du[t] * rinv[t];
        du[t] = u;
        lq_a(q, s, tmp, 0);
        for (i = 0; i < nx; i++) s[i] = tmp[i] + B[i] * u;
    }
    for (t = steps; t < n; t++) {
        du[t] = held ? du[h->k] : 0.0;
    }
}

static double norm2(const double *x, size_t n)
{
    return sqrt(ilc_dot(x, x, n));
}

double ilc_norm_optimal_residual(const IlcFilter *g, const IlcHold *h, double weight, const double *e,
                                 const double *du, size_t n, double *work)
{
    size_t i, m = ilc_hold_size(h);
    double *x = work, *y = work + n, *r = work + 2 * n, bnorm;
    ilc_filter_adjoint(g, e, x, n);
    ilc_hold_restrict(h, x, r);
    bnorm = norm2(r, m);
    if (bnorm == 0.0) {
        return 0.0;
    }
    ilc_filter_apply(g, du, y, n);
    for (i = 0; i < n; i++) y[i] = e[i] + y[i];
    ilc_filter_adjoint(g, y, x, n);
    ilc_hold_restrict(h, x, r);
    ilc_hold_restrict(h, du, y); /* v = P^T du */
    for (i = 0; i < m; i++) r[i] = r[i] + weight * y[i];
    return norm2(r, m) / bnorm;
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
