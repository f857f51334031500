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

/* The cascade over a record with `ns` sections (a constant where it is inlined: their states in registers
 * across samples), sample j of the input x[j * stride], of the output y[j * stride] (stride -1: reversed) */
#define ILC_CASCADE_REGISTERS 8
static inline void cascade_run(size_t ns, const IlcFilter *g, const double *x, double *y, size_t count,
                               ptrdiff_t stride)
{
    double z0[ILC_CASCADE_REGISTERS], z1[ILC_CASCADE_REGISTERS], gain = g->gain;
    size_t j, s;
    for (s = 0; s < ns; s++) z0[s] = z1[s] = 0.0;
    for (j = 0; j < count; j++) {
        double x_cur = x[(ptrdiff_t)j * stride];
#pragma GCC unroll 8
        for (s = 0; s < ns; s++) {
            const double *c = g->sos[s];
            double x_new = c[0] * x_cur + z0[s];
            z0[s] = c[1] * x_cur - c[4] * x_new + z1[s];
            z1[s] = c[2] * x_cur - c[5] * x_new;
            x_cur = x_new;
        }
        y[(ptrdiff_t)j * stride] = gain * x_cur;
    }
}

/* the cascade over count samples from x to y, each stride apart */
static void cascade_record(const IlcFilter *g, const double *x, double *y, size_t count, ptrdiff_t stride)
{
    double zi[2 * ILC_MAX_SECTIONS];
    size_t j;
    switch (g->n_sections) {
    case 1: cascade_run(1, g, x, y, count, stride); return;
    case 2: cascade_run(2, g, x, y, count, stride); return;
    case 3: cascade_run(3, g, x, y, count, stride); return;
    case 4: cascade_run(4, g, x, y, count, stride); return;
    case 5: cascade_run(5, g, x, y, count, stride); return;
    case 6: cascade_run(6, g, x, y, count, stride); return;
    case 7: cascade_run(7, g, x, y, count, stride); return;
    case 8: cascade_run(8, g, x, y, count, stride); return;
    default: break;
    }
    memset(zi, 0, sizeof zi);
    for (j = 0; j < count; j++) {
        y[(ptrdiff_t)j * stride] = g->gain * cascade(g, zi, x[(ptrdiff_t)j * stride]);
    }
}

void ilc_filter_apply(const IlcFilter *g, const double *x, double *y, size_t n)
{
    size_t j, shift = g->shift < n ? g->shift : n;
    for (j = 0; j < shift; j++) {
        y[j] = 0.0;
    }
    if (shift < n) cascade_record(g, x, y + shift, n - shift, 1);
}

void ilc_filter_adjoint(const IlcFilter *g, const double *e, double *y, size_t n)
{
    size_t j, shift = g->shift < n ? g->shift : n;
    for (j = 0; j < shift; j++) {
        y[n - 1 - j] = 0.0;
    }
    /* sample j of the reversed record is e[n-1-j], its output goes to y[n-1-j-shift] */
    if (shift < n) cascade_record(g, e + n - 1, y + n - 1 - shift, n - shift, -1);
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

/* The passes' two kernels. Both compute, per sample, the costate step s <- A^T s + C e - k b (b = B . s + D e)
 * backwards, then the state step x <- A x + B u (u = -K x - beta / R) forwards, A's products summed in the
 * order of the bands (lower, diagonal, upper), the dot products in their own orders (rounding apart from
 * ffcore's numpy products, as before).
 *
 * The pair kernel: A of 2x2 blocks on the pairs (2j, 2j + 1) and nothing else (every modal realisation of
 * complex poles: the paper's model), nx even, at most 2 ILC_LQ_PAIRS_MAX states. On pair j, A x is
 * P_j x_j + Q_j swap(x_j), the band's two nonzero products; a kernel per number of pairs (inlined with it as
 * a constant) keeps the state in registers across samples, which is what makes it fast: a sample's step
 * is then limited by the dependency chain b -> s -> b (no store and reload of the state between samples).
 * The pairs are written as two doubles that compilers place in one SSE2/NEON register.
 *
 * The band kernel: anything else (the input delay's register and coupling column, real poles off the
 * pairs, dense A): A in three zero-padded bands (one elementwise loop per sample) plus the other nonzeros. */
#define ILC_LQ_PAIRS_MAX 8

typedef struct {
    double l0, l1;
} IlcPair;

static inline IlcPair pair_load(const double *p)
{
    IlcPair v;
    v.l0 = p[0], v.l1 = p[1];
    return v;
}

static inline IlcPair pair_splat(double x)
{
    IlcPair v;
    v.l0 = v.l1 = x;
    return v;
}

static inline IlcPair pair_fma2(IlcPair p, IlcPair x, IlcPair q) /* p x + q swap(x) */
{
    IlcPair v;
    v.l0 = p.l0 * x.l0 + q.l0 * x.l1;
    v.l1 = p.l1 * x.l1 + q.l1 * x.l0;
    return v;
}

static inline IlcPair pair_axpy(IlcPair y, IlcPair a, IlcPair x) /* y + a x */
{
    IlcPair v;
    v.l0 = y.l0 + a.l0 * x.l0, v.l1 = y.l1 + a.l1 * x.l1;
    return v;
}

static inline IlcPair pair_axmy(IlcPair y, IlcPair a, IlcPair x) /* y - a x */
{
    IlcPair v;
    v.l0 = y.l0 - a.l0 * x.l0, v.l1 = y.l1 - a.l1 * x.l1;
    return v;
}

#if defined(__GNUC__)
#define ILC_PREFETCH(p) __builtin_prefetch(p) /* the gains ahead of the passes (an N of 1e5: 8 MB, read twice) */
#else
#define ILC_PREFETCH(p) ((void)0)
#endif
#define ILC_PREFETCH_AHEAD 16 /* samples */

/* A in the pair kernel's form? Then PQ = [P, Q of A^T (the costate pass), P, Q of A (the state pass)] */
static int pair_blocks(const IlcLqModel *q, double *PQ)
{
    size_t i, nx = q->nx;
    double *pb = PQ, *qb = PQ + nx, *pf = PQ + 2 * nx, *qf = PQ + 3 * nx;
    if (q->nnz != 0 || nx % 2 != 0 || nx == 0 || nx > 2 * ILC_LQ_PAIRS_MAX) {
        return 0;
    }
    for (i = 1; i + 1 < nx; i += 2) {
        if (q->upper[i] != 0.0 || q->lower[i] != 0.0) {
            return 0;
        }
    }
    for (i = 0; i < nx; i += 2) { /* the block [[a, b], [c, d]]: a, d on the diagonal, b upper, c lower */
        pb[i] = pf[i] = q->diag[i];
        pb[i + 1] = pf[i + 1] = q->diag[i + 1];
        qf[i] = q->upper[i], qf[i + 1] = q->lower[i]; /* A x = (a x0 + b x1, d x1 + c x0) */
        qb[i] = q->lower[i], qb[i + 1] = q->upper[i]; /* A^T s = (a s0 + c s1, d s1 + b s0) */
    }
    return 1;
}

/* the two passes with `pairs` pairs (a constant where it is inlined); a dot product over the pairs sums the
 * even pairs and the odd pairs apart, then the two, then the lanes */
static inline void pair_passes(size_t pairs, const IlcLqModel *q, const IlcHold *h, const double *K,
                               const double *rinv, const double *e, double *du, const double *PQ)
{
    size_t nx = 2 * pairs, n = h->n, steps = ilc_norm_optimal_steps(h), j, t;
    int held = h->active && !h->fixed;
    const double *B = q->b, *C = q->c, *P = PQ, *Q = PQ + nx;
    double dot = 0.0, sc = 0.0, D = q->d;
    IlcPair x[ILC_LQ_PAIRS_MAX], zero = pair_splat(0.0);
    for (j = 0; j < pairs; j++) x[j] = zero; /* the costate s */
    for (t = n; t-- > steps;) {              /* the tail: no input; the held value's costate sums beta */
        IlcPair et = pair_splat(e[t]), acc[2];
        sc += dot + D * e[t];
        acc[0] = acc[1] = zero;
#pragma GCC unroll 8
        for (j = 0; j < pairs; j++) {
            x[j] = pair_axpy(pair_fma2(pair_load(P + 2 * j), x[j], pair_load(Q + 2 * j)), pair_load(C + 2 * j), et);
            acc[j % 2] = pair_axpy(acc[j % 2], pair_load(B + 2 * j), x[j]);
        }
        dot = (acc[0].l0 + acc[1].l0) + (acc[0].l1 + acc[1].l1);
    }
    for (t = steps; t-- > 0;) { /* beta_t is kept in du[t] until the state pass reads it */
        const double *k = K + t * nx;
        double b = dot + D * e[t];
        IlcPair et = pair_splat(e[t]), bt, acc[2];
        if (held && t == h->k) {
            b += sc;
        }
        du[t] = b;
        bt = pair_splat(b);
        acc[0] = acc[1] = zero;
        ILC_PREFETCH(K + (t > ILC_PREFETCH_AHEAD ? t - ILC_PREFETCH_AHEAD : 0) * nx);
#pragma GCC unroll 8
        for (j = 0; j < pairs; j++) {
            IlcPair v = pair_axpy(pair_fma2(pair_load(P + 2 * j), x[j], pair_load(Q + 2 * j)), pair_load(C + 2 * j), et);
            x[j] = pair_axmy(v, pair_load(k + 2 * j), bt);
            acc[j % 2] = pair_axpy(acc[j % 2], pair_load(B + 2 * j), x[j]);
        }
        dot = (acc[0].l0 + acc[1].l0) + (acc[0].l1 + acc[1].l1);
    }
    P = PQ + 2 * nx, Q = PQ + 3 * nx;
    for (j = 0; j < pairs; j++) x[j] = zero; /* now the state x */
    dot = 0.0;                               /* K_t . x_t */
    for (t = 0; t < steps; t++) {
        const double *k = K + (t + 1 < steps ? t + 1 : t) * nx; /* the next sample's gains */
        double u = -dot - du[t] * rinv[t];
        IlcPair ut = pair_splat(u), acc[2];
        du[t] = u;
        acc[0] = acc[1] = zero;
        ILC_PREFETCH(K + (t + ILC_PREFETCH_AHEAD < steps ? t + ILC_PREFETCH_AHEAD : t) * nx);
#pragma GCC unroll 8
        for (j = 0; j < pairs; j++) {
            x[j] = pair_axpy(pair_fma2(pair_load(P + 2 * j), x[j], pair_load(Q + 2 * j)), pair_load(B + 2 * j), ut);
            acc[j % 2] = pair_axpy(acc[j % 2], pair_load(k + 2 * j), x[j]);
        }
        dot = (acc[0].l0 + acc[1].l0) + (acc[0].l1 + acc[1].l1);
    }
}

/* The band kernel's A (or A^T): out[i] = lo[i] x[i - 1] + di[i] x[i] + up[i] x[i + 1] with x[-1] = x[nx] = 0 */
static void padded_bands(const IlcLqModel *q, int transposed, double *lo, double *di, double *up)
{
    size_t i, nx = q->nx;
    const double *u = transposed ? q->lower : q->upper, *l = transposed ? q->upper : q->lower;
    for (i = 0; i < nx; i++) {
        lo[i] = i > 0 ? l[i - 1] : 0.0;
        di[i] = q->diag[i];
        up[i] = i + 1 < nx ? u[i] : 0.0;
    }
}

/* out = A x + (f g - k h), or A x + f g when k is NULL; x and out padded (x[-1] = x[nx] = 0) */
static void band_step(const IlcLqModel *q, int transposed, const double *restrict lo, const double *restrict di,
                      const double *restrict up, const double *restrict x, const double *restrict f, double g,
                      const double *restrict k, double hv, double *restrict out)
{
    size_t i, j, nx = q->nx;
    const int *rows = transposed ? q->cols : q->rows, *cols = transposed ? q->rows : q->cols;
    for (i = 0; i < nx; i++) {
        out[i] = (lo[i] * x[i - 1] + di[i] * x[i]) + up[i] * x[i + 1];
    }
    for (j = 0; j < q->nnz; j++) {
        out[rows[j]] += q->values[j] * x[cols[j]];
    }
    if (k != NULL) {
        for (i = 0; i < nx; i++) out[i] = out[i] + (f[i] * g - k[i] * hv);
    } else {
        for (i = 0; i < nx; i++) out[i] = out[i] + f[i] * g;
    }
}

static void band_passes(const IlcLqModel *q, const IlcHold *h, const double *K, const double *rinv,
                        const double *e, double *du, double *work)
{
    size_t nx = q->nx, n = h->n, steps = ilc_norm_optimal_steps(h), t;
    int held = h->active && !h->fixed;
    const double *B = q->b, *C = q->c;
    double *lo = work, *di = lo + nx, *up = di + nx, *pa = up + nx, *pb = pa + nx + 2;
    double *s = pa + 1, *sn = pb + 1, *sw, sc = 0.0, D = q->d;
    padded_bands(q, 1, lo, di, up);
    memset(pa, 0, 2 * (nx + 2) * sizeof *pa);
    for (t = n; t-- > steps;) {
        sc += dot4(B, s, nx) + D * e[t];
        band_step(q, 1, lo, di, up, s, C, e[t], NULL, 0.0, sn);
        sw = s, s = sn, sn = sw;
    }
    for (t = steps; t-- > 0;) {
        double b = dot4(B, s, nx) + D * e[t];
        if (held && t == h->k) {
            b += sc;
        }
        du[t] = b;
        band_step(q, 1, lo, di, up, s, C, e[t], K + t * nx, b, sn);
        sw = s, s = sn, sn = sw;
    }
    padded_bands(q, 0, lo, di, up);
    memset(pa, 0, 2 * (nx + 2) * sizeof *pa); /* now x */
    s = pa + 1, sn = pb + 1;
    for (t = 0; t < steps; t++) {
        double u = -dot4(K + t * nx, s, nx) - du[t] * rinv[t];
        du[t] = u;
        band_step(q, 0, lo, di, up, s, B, u, NULL, 0.0, sn);
        sw = s, s = sn, sn = sw;
    }
}

size_t ilc_norm_optimal_update_work(size_t nx)
{
    return ILC_NORM_OPTIMAL_UPDATE_WORK(nx);
}

size_t ilc_norm_optimal_kernel(const IlcLqModel *q)
{
    double PQ[8 * ILC_LQ_PAIRS_MAX];
    return q->nx <= 2 * ILC_LQ_PAIRS_MAX && pair_blocks(q, PQ) ? q->nx / 2 : 0;
}

void ilc_norm_optimal_update(const IlcLqModel *q, const IlcHold *h, const double *K, const double *rinv,
                             const double *e, double *du, double *work)
{
    size_t n = h->n, steps = ilc_norm_optimal_steps(h), t;
    if (pair_blocks(q, work)) {
        switch (q->nx / 2) {
        case 1: pair_passes(1, q, h, K, rinv, e, du, work); break;
        case 2: pair_passes(2, q, h, K, rinv, e, du, work); break;
        case 3: pair_passes(3, q, h, K, rinv, e, du, work); break;
        case 4: pair_passes(4, q, h, K, rinv, e, du, work); break;
        case 5: pair_passes(5, q, h, K, rinv, e, du, work); break;
        case 6: pair_passes(6, q, h, K, rinv, e, du, work); break;
        case 7: pair_passes(7, q, h, K, rinv, e, du, work); break;
        default: pair_passes(ILC_LQ_PAIRS_MAX, q, h, K, rinv, e, du, work); break;
        }
    } else {
        band_passes(q, h, K, rinv, e, du, work);
    }
    for (t = steps; t < n; t++) {
        du[t] = h->active && !h->fixed ? du[h->k] : 0.0;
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
