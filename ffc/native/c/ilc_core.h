/*
 * ilc_core.h -- the learning numerics of the native ILC controller: no FMI, no I/O, no allocation.
 *
 * Every function works on caller-owned arrays, so the controller allocates all its memory once at
 * instantiation. The operations follow ffcore's Python in the same order (ffcore/filters.py,
 * ffcore/ilc.py, ffcore/ilc_methods.py, ffcore/metrics.py), so the two agree to rounding:
 *
 *   G x      the model as second-order sections (scipy.signal.sosfilt's direct form II transposed),
 *            then the gain, then the delay of `shift` samples              DigitalFilter.apply_causal
 *   G^T e    the same filter on the time-reversed record, reversed back    DigitalFilter.adjoint
 *   sums     numpy's pairwise summation (blocks of 8 accumulators, halving above 128 values)
 *   hold     the correction held constant from sample k (ILCOptions.hold_from): Algorithm 1 replaces
 *            the tail of G^T e by its mean; norm-optimal works on v with du = P v,
 *            P = [I_k, 1/sqrt(n-k) 1] (HoldMap)
 *   norm-optimal  the exact finite-horizon LQ solve of ffcore/norm_optimal.py: the Riccati gains once
 *            (ilc_norm_optimal_gains, O(n nx^3), at initialization), then per update one backward pass
 *            for the costate and one forward pass for du (ilc_norm_optimal_update, O(n nx) with A
 *            sparse: the model's real modal realisation, ffcore.norm_optimal.LQRealisation)
 *
 * Cost: one filter pass is O(n * sections); Algorithm 1 is one adjoint pass; norm-optimal is the two
 * passes of the LQ recursion (about 10 nx flops per sample).
 */
#ifndef FFC_ILC_CORE_H
#define FFC_ILC_CORE_H

#include <stddef.h>

/* H(z) = gain * z^-shift * prod_i (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2) */
typedef struct {
    size_t n_sections;
    const double (*sos)[6]; /* scipy's layout b0 b1 b2 a0 a1 a2, a0 = 1 */
    double gain;
    size_t shift;
} IlcFilter;

/* scratch of a filter pass: 2 doubles per section */
#define ILC_MAX_SECTIONS 64

/* The correction held constant from sample k on (active only when 0 < k < n). */
typedef struct {
    size_t n, k;
    int active;
    int fixed; /* the tail from k is not learned (ffcore.ilc_methods.HoldMap(fixed=True)): P = [I_k; 0] */
    double s;  /* sqrt(n - k) */
} IlcHold;

/* G as x[t+1] = A x[t] + B u[t], y[t] = C x[t] + D u[t], x[0] = 0, with A as three bands and the other
 * nonzeros (ffcore.norm_optimal.LQRealisation.bands: the real 2x2 modal blocks are tridiagonal; the input
 * delay's shift register and its coupling column are the rest) */
typedef struct {
    size_t nx;
    const double *diag, *upper, *lower; /* A[i][i] (nx), A[i][i+1] and A[i+1][i] (nx - 1 each) */
    size_t nnz;
    const int *rows, *cols; /* and A[rows[j]][cols[j]] = values[j] */
    const double *values;
    const double *b, *c;
    double d;
} IlcLqModel;

typedef struct {
    double max_abs_error_m, rms_error_m, error_norm_m; /* of e = y - y* */
    int settled;                                        /* |y - target| < epsilon from some sample on */
    double settle_s;                                    /* (first such sample) * dt, when settled */
} IlcTrialMetrics;

/* y[0..n-1] = G x (the record at rest before sample 0); x and y may not overlap */
void ilc_filter_apply(const IlcFilter *g, const double *x, double *y, size_t n);
/* y[0..n-1] = G^T e, the adjoint on the finite record (time reversal of the same pass) */
void ilc_filter_adjoint(const IlcFilter *g, const double *e, double *y, size_t n);

double ilc_sum(const double *x, size_t n);                 /* numpy's np.sum order */
double ilc_dot(const double *a, const double *b, size_t n); /* sequential */

IlcHold ilc_hold(size_t n, long hold_from); /* hold_from < 0: none */
IlcHold ilc_hold_fixed(size_t n, long hold_from); /* the same with the tail fixed (not a coordinate) */
size_t ilc_hold_size(const IlcHold *h);     /* free coordinates: k + 1, or n */
void ilc_hold_restrict(const IlcHold *h, const double *x, double *v); /* v = P^T x */
void ilc_hold_expand(const IlcHold *h, const double *v, double *x);   /* x = P v */

/* Algorithm 1, eq. (8): du = -alpha (G^T e with its tail from k replaced by its mean) */
void ilc_gradient_update(const IlcFilter *g, const IlcHold *h, double alpha, const double *e, double *du,
                         size_t n);

/* samples with an input of their own: k + 1 (held tail), k (fixed tail), n (no hold) */
size_t ilc_norm_optimal_steps(const IlcHold *h);
/* doubles of scratch ilc_norm_optimal_gains needs for a model of nx states */
size_t ilc_norm_optimal_gains_work(size_t nx);
/* The Riccati gains of du = argmin ||e + G du||^2 + weight ||du||^2 with du held (or fixed) from h->k
 * (ffcore.norm_optimal.norm_optimal_gains): K (steps x nx, row t = K_t) and rinv (steps, 1 / R_t).
 * Returns 0, or t + 1 where R_t >= weight failed (an overflow: the recursion lost definiteness). */
size_t ilc_norm_optimal_gains(const IlcLqModel *q, const IlcHold *h, double weight, double *K, double *rinv,
                              double *work);
/* du from e with those gains: one backward (costate) and one forward pass, no allocation. work:
 * ILC_NORM_OPTIMAL_UPDATE_WORK(nx) doubles (a macro for array sizes; also the function below). */
#define ILC_NORM_OPTIMAL_UPDATE_WORK(nx) (5 * (nx) + 4)
size_t ilc_norm_optimal_update_work(size_t nx);
/* the passes' kernel for q: its number of pairs (the pair kernel, with the state in registers), 0 (the band kernel) */
size_t ilc_norm_optimal_kernel(const IlcLqModel *q);
void ilc_norm_optimal_update(const IlcLqModel *q, const IlcHold *h, const double *K, const double *rinv,
                             const double *e, double *du, double *work);
/* the normal equations' relative residual ||P^T G^T (e + G du) + w P^T du|| / ||P^T G^T e|| (0 when
 * P^T G^T e = 0), by filtering with G: the check ffcore.ilc_methods.norm_optimal_update reports. work: 3 n */
double ilc_norm_optimal_residual(const IlcFilter *g, const IlcHold *h, double weight, const double *e,
                                 const double *du, size_t n, double *work);

/* max |e|, rms(e), ||e||_2 of e = y - ref (written to e), and the settling of y into |y - target| < epsilon */
IlcTrialMetrics ilc_trial_metrics(const double *y, const double *ref, double *e, size_t n, double target,
                                  double epsilon, double dt);

/* index of the first non-finite value of x, or n */
size_t ilc_first_nonfinite(const double *x, size_t n);

#endif /* FFC_ILC_CORE_H */
