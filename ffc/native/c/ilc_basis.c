/*
 * ilc_basis.c -- the basis law of the native ILC controller; see ilc_basis.h.
 *
 * Compile without fused multiply-add (-ffp-contract=off), as the rest of the controller.
 */
#include "ilc_basis.h"

#include <math.h>
#include <string.h>

/* ------------------------------------------------------------------ the functions */
size_t ilc_basis_size(const IlcBasisSpec *s)
{
    size_t p = 0;
    if (s->families & ILC_BASIS_DERIVATIVES) {
        p += 5 + 1 + s->n_lowpass;
    }
    if (s->families & ILC_BASIS_FIR) {
        p += (size_t)s->taps;
    }
    if (s->families & ILC_BASIS_COMMAND_FIR) {
        p += (size_t)s->taps;
    }
    return p;
}

/* x[k + lag], the record held at its ends (ffcore.basis.shifted) */
static double tap_at(const double *x, size_t n, size_t k, long lag)
{
    long i = (long)k + lag;
    if (i < 0) {
        i = 0;
    } else if (i > (long)n - 1) {
        i = (long)n - 1;
    }
    return x[i];
}

/* velocity, acceleration, jerk, snap at sample k (ffcore.basis.central_differences, same operations) */
static void differences(const double *x, size_t n, size_t k, double dt, double out[4])
{
    double c2 = tap_at(x, n, k, 2), c1 = tap_at(x, n, k, 1), c0 = x[k], m1 = tap_at(x, n, k, -1), m2 = tap_at(x, n, k, -2);
    double dt2 = dt * dt;
    out[0] = (c1 - m1) / (2.0 * dt);
    out[1] = (c1 - 2.0 * c0 + m1) / dt2;
    out[2] = (c2 - 2.0 * c1 + 2.0 * m1 - m2) / (2.0 * dt2 * dt);
    out[3] = (c2 - 4.0 * c1 + 6.0 * c0 - 4.0 * m1 + m2) / (dt2 * dt2);
}

static void taps(const double *x, size_t n, int count, int preview, double *phi, int kind, int *kinds,
                 int *penalised, size_t *col)
{
    int t;
    size_t k;
    for (t = 0; t < count; t++) {
        long lag = (long)preview - t;
        double *c = phi + (*col) * n;
        for (k = 0; k < n; k++) {
            c[k] = tap_at(x, n, k, lag);
        }
        kinds[*col] = kind;
        penalised[*col] = 1;
        (*col)++;
    }
}

/* what function j of x is once the move rests (ffcore.basis._rest_value): x's last sample for position and
 * the taps on y*, else 0 */
static double rest_value(const IlcBasisSpec *s, size_t j, int kind, const double *x, size_t n)
{
    if (kind == ILC_KIND_REFERENCE && !((s->families & ILC_BASIS_DERIVATIVES) && j >= 1 && j < 5)) {
        return x[n - 1];
    }
    return 0.0;
}

/* x = w x + (1 - w) rest, the operations of ffcore.basis._windowed */
static void windowed(const double *w, double rest, double *x, size_t n)
{
    size_t k;
    for (k = 0; k < n; k++) {
        x[k] = w[k] * x[k] + (1.0 - w[k]) * rest;
    }
}

void ilc_basis_build(const IlcBasisSpec *s, const double *ref, const double *cmd, size_t n, double dt, double *phi,
                     int *kinds, int *penalised)
{
    size_t col = 0, k, j;
    if (s->families & ILC_BASIS_DERIVATIVES) {
        double *pos = phi, *sign = phi + 5 * n;
        for (k = 0; k < n; k++) {
            double d[4];
            differences(ref, n, k, dt, d);
            pos[k] = ref[k];
            phi[n + k] = d[0];
            phi[2 * n + k] = d[1];
            phi[3 * n + k] = d[2];
            phi[4 * n + k] = d[3];
            sign[k] = tanh(d[0] / s->band);
        }
        for (j = 0; j < 6; j++) {
            kinds[j] = j < 5 ? ILC_KIND_REFERENCE : ILC_KIND_NONLINEAR;
            penalised[j] = 0;
        }
        col = 6;
        for (j = 0; j < s->n_lowpass; j++) {
            double *c = phi + col * n, z = 0.0, b0 = s->lp_b0[j], a = s->lp_a[j];
            for (k = 0; k < n; k++) { /* scipy.signal.lfilter([b0], [1, -a]): y = z + b0 x; z = a y */
                double y = z + b0 * sign[k];
                z = 0.0 * sign[k] - (-a) * y;
                c[k] = y;
            }
            kinds[col] = ILC_KIND_NONLINEAR;
            penalised[col] = 0;
            col++;
        }
    }
    if (s->families & ILC_BASIS_FIR) {
        taps(ref, n, s->taps, s->preview, phi, ILC_KIND_REFERENCE, kinds, penalised, &col);
    }
    if (s->families & ILC_BASIS_COMMAND_FIR) {
        taps(cmd, n, s->taps, s->preview, phi, ILC_KIND_COMMAND, kinds, penalised, &col);
    }
    if (s->window != NULL) {
        for (j = 0; j < col; j++) {
            if (kinds[j] != ILC_KIND_COMMAND) {
                windowed(s->window, rest_value(s, j, kinds[j], ref, n), phi + j * n, n);
            }
        }
    }
}

/* ------------------------------------------------------------------ the factorization */
static double basis_norm2(const double *x, size_t n)
{
    return sqrt(ilc_dot(x, x, n));
}

/* apply H_j = I - tau v v^T (v = [1; qr[j+1..m-1, j]]) to x[j..m-1] */
static void reflect(const IlcBasisSolver *s, size_t j, double *x)
{
    const double *v = s->qr + j * s->m;
    size_t i;
    double w = x[j];
    if (s->tau[j] == 0.0) {
        return;
    }
    for (i = j + 1; i < s->m; i++) {
        w += v[i] * x[i];
    }
    w *= s->tau[j];
    x[j] -= w;
    for (i = j + 1; i < s->m; i++) {
        x[i] -= w * v[i];
    }
}

/* the stacked, unit-scaled column j of M (n rows of M / scale, then the ridge rows) into out (m) */
static void stacked(const IlcBasisSolver *s, const double *M, size_t j, double *out)
{
    size_t i, r = s->n;
    for (i = 0; i < s->n; i++) {
        out[i] = M[j * s->n + i] / s->scale[j];
    }
    if (s->m > s->n) {
        double rw = sqrt(s->weight);
        size_t f;
        for (f = 0; f < s->p; f++) {
            if (s->penalised[f]) {
                out[r++] = f == j ? rw : 0.0;
            }
        }
    }
}

int ilc_basis_factor(IlcBasisSolver *s, const IlcFilter *g, const double *phi, double rtol)
{
    size_t j, c, i, m = s->m, n = s->n;
    for (j = 0; j < s->p; j++) {
        ilc_filter_apply(g, phi + j * n, s->z + j * n, n);
        s->scale[j] = basis_norm2(s->z + j * n, n);
    }
    for (j = 0; j < s->p; j++) {
        if (!(s->scale[j] > 0)) {
            return (int)(1 + j);
        }
    }
    for (j = 0; j < s->p; j++) {
        stacked(s, s->z, j, s->qr + j * m);
    }
    for (j = 0; j < s->p; j++) { /* LAPACK dgeqr2: the reflection that zeroes column j below the diagonal */
        double *x = s->qr + j * m, alpha = x[j], xnorm = basis_norm2(x + j + 1, m - j - 1), beta;
        if (xnorm == 0.0) {
            s->tau[j] = 0.0;
        } else {
            beta = -copysign(hypot(alpha, xnorm), alpha);
            s->tau[j] = (beta - alpha) / beta;
            for (i = j + 1; i < m; i++) {
                x[i] = x[i] / (alpha - beta);
            }
            x[j] = beta;
        }
        for (c = j + 1; c < s->p; c++) {
            double *y = s->qr + c * m, w = y[j];
            if (s->tau[j] == 0.0) {
                continue;
            }
            for (i = j + 1; i < m; i++) {
                w += x[i] * y[i];
            }
            w *= s->tau[j];
            y[j] -= w;
            for (i = j + 1; i < m; i++) {
                y[i] -= w * x[i];
            }
        }
    }
    for (j = 0; j < s->p; j++) {
        if (!(fabs(s->qr[j * m + j]) >= rtol)) {
            return -(int)(1 + j);
        }
    }
    return 0;
}

static double r_at(const IlcBasisSolver *s, size_t i, size_t j)
{
    return s->qr[j * s->m + i];
}

void ilc_basis_redundancy(const IlcBasisSolver *s, size_t j, double *c)
{
    size_t i, k;
    for (i = j; i-- > 0;) { /* R[:j, :j] c = R[:j, j] */
        double sum = r_at(s, i, j);
        for (k = i + 1; k < j; k++) {
            sum -= r_at(s, i, k) * c[k];
        }
        c[i] = sum / r_at(s, i, i);
    }
}

/* ------------------------------------------------------------------ one trial's step */
/* X: the "iv" regressor (BasisSolver.step): the plant's response to each function of y* estimated from the
 * measured output, G phi(y) (Basis.measured_response); the model's column for the nonlinear ones and for the
 * taps on u* (ffcore.basis_ilc's module docstring: nearly collinear, the data's Jacobian diverged there) */
static void measured_column(const IlcBasisSolver *s, const IlcBasisSpec *spec, const IlcFilter *g, const double *y,
                            double dt, size_t j, double *tmp, double *out)
{
    size_t k, n = s->n;
    int kind = s->kinds[j];
    if (kind == ILC_KIND_NONLINEAR || kind == ILC_KIND_COMMAND) {
        memcpy(out, s->z + j * n, n * sizeof *out);
        return;
    }
    if ((spec->families & ILC_BASIS_DERIVATIVES) && j < 5) {
        for (k = 0; k < n; k++) {
            double d[4];
            if (j == 0) {
                tmp[k] = y[k];
            } else {
                differences(y, n, k, dt, d);
                tmp[k] = d[j - 1];
            }
        }
    } else { /* a tap: its lag from its place in its family */
        size_t first = (spec->families & ILC_BASIS_DERIVATIVES) ? 6 + spec->n_lowpass : 0;
        size_t t = j - first;
        long lag;
        if (t >= (size_t)spec->taps) {
            t -= (size_t)spec->taps;
        }
        lag = (long)spec->preview - (long)t;
        for (k = 0; k < n; k++) {
            tmp[k] = tap_at(y, n, k, lag);
        }
    }
    if (kind == ILC_KIND_REFERENCE) {
        if (spec->window != NULL) {
            windowed(spec->window, rest_value(spec, j, kind, y, n), tmp, n);
        }
        ilc_filter_apply(g, tmp, out, n);
    } else {
        memcpy(out, tmp, n * sizeof *out);
    }
}

int ilc_basis_step(const IlcBasisSolver *s, int estimator, const double *e, const double *y, const IlcFilter *g,
                   const IlcBasisSpec *spec, double dt, double rtol, double *dtheta, double *work, size_t *ipiv)
{
    size_t p = s->p, m = s->m, n = s->n, i, j, k;
    double *xa = work, *lu = work + m * p, *b = lu + p * p, *tmp = b + m;
    /* rhs = -(Q^T [e; 0])[:p] */
    for (i = 0; i < m; i++) {
        b[i] = i < n ? e[i] : 0.0;
    }
    for (j = 0; j < p; j++) {
        reflect(s, j, b);
    }
    for (j = 0; j < p; j++) {
        dtheta[j] = -b[j];
    }
    if (estimator == 0) { /* R d = rhs */
        for (i = p; i-- > 0;) {
            double sum = dtheta[i];
            for (k = i + 1; k < p; k++) {
                sum -= r_at(s, i, k) * dtheta[k];
            }
            dtheta[i] = sum / r_at(s, i, i);
        }
    } else {
        double big = 0.0;
        for (j = 0; j < p; j++) { /* column j of Q^T X_a, X_a = [X S^-1; sqrt(w) E_F] */
            double *x = xa + j * m;
            measured_column(s, spec, g, y, dt, j, tmp, x); /* n values of X_j; stacked and scaled in place */
            for (i = 0; i < n; i++) {
                x[i] = x[i] / s->scale[j];
            }
            if (m > n) {
                size_t r = n, f;
                double rw = sqrt(s->weight);
                for (f = 0; f < p; f++) {
                    if (s->penalised[f]) {
                        x[r++] = f == j ? rw : 0.0;
                    }
                }
            }
            for (k = 0; k < p; k++) {
                reflect(s, k, x);
            }
            for (i = 0; i < p; i++) {
                lu[j * p + i] = x[i];
            }
        }
        for (k = 0; k < p; k++) { /* Gaussian elimination with partial pivoting (LAPACK dgetf2's order) */
            size_t piv = k;
            for (i = k + 1; i < p; i++) {
                if (fabs(lu[k * p + i]) > fabs(lu[k * p + piv])) {
                    piv = i;
                }
            }
            ipiv[k] = piv;
            if (piv != k) {
                for (j = 0; j < p; j++) {
                    double t = lu[j * p + k];
                    lu[j * p + k] = lu[j * p + piv];
                    lu[j * p + piv] = t;
                }
            }
            if (fabs(lu[k * p + k]) > big) {
                big = fabs(lu[k * p + k]);
            }
            if (lu[k * p + k] == 0.0) {
                return (int)(1 + k);
            }
            for (i = k + 1; i < p; i++) {
                lu[k * p + i] /= lu[k * p + k];
            }
            for (j = k + 1; j < p; j++) {
                for (i = k + 1; i < p; i++) {
                    lu[j * p + i] -= lu[k * p + i] * lu[j * p + k];
                }
            }
        }
        for (k = 0; k < p; k++) {
            if (!(fabs(lu[k * p + k]) > rtol * big)) {
                return (int)(1 + k);
            }
        }
        for (k = 0; k < p; k++) { /* P b, then L, then U */
            if (ipiv[k] != k) {
                double t = dtheta[k];
                dtheta[k] = dtheta[ipiv[k]];
                dtheta[ipiv[k]] = t;
            }
        }
        for (i = 0; i < p; i++) {
            for (k = 0; k < i; k++) {
                dtheta[i] -= lu[k * p + i] * dtheta[k];
            }
        }
        for (i = p; i-- > 0;) {
            for (k = i + 1; k < p; k++) {
                dtheta[i] -= lu[k * p + i] * dtheta[k];
            }
            dtheta[i] /= lu[i * p + i];
        }
    }
    for (j = 0; j < p; j++) {
        dtheta[j] = dtheta[j] / s->scale[j];
    }
    return 0;
}
