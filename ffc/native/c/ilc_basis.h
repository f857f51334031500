/*
 * ilc_basis.h -- the basis law of the native ILC controller: the corrective filter u = u* + Phi theta.
 *
 * The C of ffcore/basis.py (the functions) and ffcore/basis_ilc.py (theta by least squares through the
 * model, or by instrumental variables), in the same order of operations where it decides the result:
 *
 *   functions   position, velocity, acceleration, jerk, snap of y* (central differences, the record held
 *               at its ends), the Coulomb terms tanh(v / band) and its first-order low-passes
 *               y = z + b0 x, z = a y (scipy.signal.lfilter's recursion), FIR taps on y* and on u*;
 *               with a rest window w (ffcore.basis.rest_window), every function but the taps on u* is
 *               w phi + (1 - w) rest, rest = y*'s last sample for position and the taps on y*, else 0
 *   scaling     each column of Z = G Phi to unit 2-norm
 *   solve       Householder QR of A = [Z S^-1; sqrt(w) E_F] (LAPACK's dgeqr2 reflections); a function is
 *               redundant when |R_jj| < rtol; "ls": R d = -Q^T [e; 0]; "iv": (Q^T X_a) d = -Q^T [e; 0]
 *               by Gaussian elimination with partial pivoting
 *
 * ffcore factors with LAPACK and multiplies with BLAS: the two agree to rounding of the conditioning
 * (the controller test ties the commands to 1e-12 m). No allocation here: the caller owns every array
 * (column-major, column j of an n-row array at [j * n]).
 */
#ifndef FFC_ILC_BASIS_H
#define FFC_ILC_BASIS_H

#include <stddef.h>

#include "ilc_core.h"

enum { ILC_BASIS_DERIVATIVES = 1, ILC_BASIS_FIR = 2, ILC_BASIS_COMMAND_FIR = 4 };
enum { ILC_KIND_REFERENCE = 0, ILC_KIND_COMMAND = 1, ILC_KIND_NONLINEAR = 2 };

typedef struct {
    unsigned families;      /* ILC_BASIS_* bits */
    int taps, preview;      /* each FIR family: lags preview, preview - 1, ..., preview - taps + 1 */
    double band;            /* Coulomb terms' tanh band [m/s] */
    size_t n_lowpass;       /* low-passed Coulomb terms */
    const double *lp_b0;    /* y[k] = b0 x[k] + a y[k-1] */
    const double *lp_a;
    const double *window;   /* n: the rest window, or NULL for none */
} IlcBasisSpec;

/* number of functions p */
size_t ilc_basis_size(const IlcBasisSpec *s);

/* phi: n * p; kinds, penalised: p (penalised: the FIR families' functions). cmd may be NULL without
 * the command-fir family. */
void ilc_basis_build(const IlcBasisSpec *s, const double *ref, const double *cmd, size_t n, double dt, double *phi,
                     int *kinds, int *penalised);

typedef struct {
    size_t n, p, m;        /* m = n + (number of ridge rows) */
    double weight;
    double *z;             /* n * p: G Phi, the model's response to each function */
    double *scale;         /* p: ||Z_j|| */
    double *qr;            /* m * p: R above the diagonal, the reflections below (LAPACK layout) */
    double *tau;           /* p */
    const int *penalised;  /* p */
    const int *kinds;      /* p */
} IlcBasisSolver;

/* Z, its scales and the factorization. Returns 0; or 1 + j when function j is the first that is zero on
 * the trial (its model response is zero; every scale is computed, so the caller can list them all); or
 * -(1 + j) when function j is the first redundant one (|R_jj| < rtol). */
int ilc_basis_factor(IlcBasisSolver *s, const IlcFilter *g, const double *phi, double rtol);

/* The coefficients c (j values) of the redundant function j in terms of the functions before it, on
 * the unit-scaled columns. */
void ilc_basis_redundancy(const IlcBasisSolver *s, size_t j, double *c);

/* dtheta (p, the functions' units) from the trial's error e (n). estimator 0: "ls"; 1: "iv", which also
 * needs the measured output y, and the filter g and the spec s to form the data's regressor. work:
 * m * p + p * p + m + n doubles, ipiv: p. Returns 0, or 1 + j when the "iv" system is singular at
 * pivot j (|pivot| <= rtol * the largest). */
int ilc_basis_step(const IlcBasisSolver *s, int estimator, const double *e, const double *y, const IlcFilter *g,
                   const IlcBasisSpec *spec, double dt, double rtol, double *dtheta, double *work, size_t *ipiv);

#endif /* FFC_ILC_BASIS_H */
