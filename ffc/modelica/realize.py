"""Numerics of the exchange: transfer function -> state space, state space -> poles/zeros/gain.

Both directions avoid polynomial root finding on raw coefficients in rad/s
(the paper's 10th-order denominator spans about 1e48, see docs/design/model.md):

* :func:`tf_to_ss` scales time first (s' = s / w0, w0 a power of two, so the
  rescaling of the coefficients is exact), forms the controllable companion
  matrix of the monic scaled polynomial and balances it
  (:func:`scipy.linalg.matrix_balance`). Its eigenvalues are then accurate to
  about the conditioning of the roots with respect to the coefficients: that
  is the limit of the TransferFunction form itself, and a reason to exchange
  models as sections or state space instead (see docs/design/modelica.md for the
  numbers on the paper's model).
* :func:`zpk_from_ss` balances the state space, scales time by a power of ten
  near the geometric mean of the pole magnitudes, takes the poles as
  eigenvalues and the zeros as transmission zeros
  (:func:`ffcore.model.transmission_zeros`), and fits the gain k of
  G(s) = k prod(s - z)/prod(s - p) at a few points of the scaled s-plane.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ffcore.model import clean_conjugates, transmission_zeros

__all__ = ["tf_to_ss", "zpk_from_ss", "step_response", "ZPK", "balance", "GAIN_CONSISTENCY"]

#: largest relative spread of the gain fitted at different points before the zeros are called unreliable
GAIN_CONSISTENCY = 1e-6


def balance(A, B, C):
    """Diagonal similarity (powers of two) that balances A; returns A, B, C transformed."""
    A = np.asarray(A, dtype=float)
    if A.size == 0:
        return A, np.asarray(B, dtype=float), np.asarray(C, dtype=float)
    _, (scale, _perm) = sla.matrix_balance(A, permute=False, separate=True)
    Ab = A * (1.0 / scale)[:, None] * scale[None, :]
    return Ab, np.asarray(B, dtype=float) / scale[:, None], np.asarray(C, dtype=float) * scale[None, :]


def tf_to_ss(b, a):
    """State space (in seconds) of b(s)/a(s), coefficients in descending powers of s.

    Returns
    -------
    A, B, C, D : ndarray
        dx/dt = A x + B u, y = C x + D u; A is n x n (n = len(a) - 1), B n x 1,
        C 1 x n, D 1 x 1. A = w0 A' with A' the balanced companion matrix in
        scaled time.

    Raises
    ------
    ValueError
        a[0] is zero, the numerator has a higher degree than the denominator,
        or a coefficient is not finite.
    """
    b = np.atleast_1d(np.asarray(b, dtype=float))
    a = np.atleast_1d(np.asarray(a, dtype=float))
    if b.ndim != 1 or a.ndim != 1 or a.size == 0 or b.size == 0:
        raise ValueError(f"b and a must be non-empty vectors, got shapes {b.shape} and {a.shape}")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise ValueError("b and a must be finite")
    if a[0] == 0.0:
        raise ValueError(f"a[1] must be non-zero (the leading denominator coefficient), got a = {a.tolist()}")
    if b.size > a.size:
        raise ValueError(f"the numerator has degree {b.size - 1} but the denominator only {a.size - 1}: "
                         "the transfer function is improper")
    n = a.size - 1
    b = np.concatenate([np.zeros(a.size - b.size), b])
    if n == 0:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.array([[b[0] / a[0]]])
    # w0: geometric mean of the root magnitudes from the last non-zero coefficient, a power of two
    nz = np.flatnonzero(a)
    m = int(nz[-1])
    w0 = 1.0 if m == 0 else float(2.0 ** np.round(np.log2(abs(a[m] / a[0])) / m))
    powers = w0 ** np.arange(n + 1)            # exact: w0 is a power of two
    alpha = a / (a[0] * powers)               # monic in s'
    beta = b / (a[0] * powers)                # same scaling: b(s)/a(s) = beta(s')/alpha(s')
    d = beta[0]
    r = beta[1:] - d * alpha[1:]
    Ac = np.zeros((n, n))
    Ac[0, :] = -alpha[1:]
    Ac[1:, :-1] = np.eye(n - 1)
    Bc = np.zeros((n, 1))
    Bc[0, 0] = 1.0
    Ab, Bb, Cb = balance(Ac, Bc, r.reshape(1, n))
    return w0 * Ab, w0 * Bb, Cb, np.array([[d]])


@dataclass(frozen=True)
class ZPK:
    """Poles and zeros [rad/s], gain k (s in rad/s), and how they were computed."""

    poles: np.ndarray
    zeros: np.ndarray
    gain: float
    time_scale: float
    gain_spread: float


def zpk_from_ss(A, B, C, D) -> ZPK:
    """Poles, zeros and gain of a SISO state space in seconds (see module doc).

    Raises
    ------
    ValueError
        The model has no states, or the gain fitted at different points
        disagrees by more than :data:`GAIN_CONSISTENCY` (the zeros are then
        not trustworthy: say so rather than write a wrong model).
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.asarray(B, dtype=float).reshape(-1, 1)
    C = np.asarray(C, dtype=float).reshape(1, -1)
    D = float(np.asarray(D, dtype=float).reshape(()))
    n = A.shape[0]
    if n == 0:
        raise ValueError("the model has no dynamics (no states): a pole/zero model needs at least one pole")
    Ab, Bb, Cb = balance(A, B, C)
    ev = np.linalg.eigvals(Ab)
    mags = np.abs(ev)[np.abs(ev) > 0]
    w0 = float(10.0 ** np.round(np.log10(np.exp(np.mean(np.log(mags)))))) if mags.size else 1.0
    As, Bs = Ab / w0, Bb / w0
    poles = clean_conjugates(np.linalg.eigvals(As))
    zeros = transmission_zeros(As, Bs.ravel(), Cb.ravel(), D)
    # gain k' of G(s') = k' prod(s' - z')/prod(s' - p') from a few points of the scaled plane
    pts = np.array([0.3, 1.0, 3.0]) * (1 + 1j) * max(1.0, float(np.max(np.abs(poles))) / 3)
    ks = []
    for s in pts:
        g = (Cb @ np.linalg.solve(s * np.eye(n) - As, Bs))[0, 0] + D
        r = np.prod(s - zeros) / np.prod(s - poles)
        ks.append(g / r)
    ks = np.array(ks)
    k = complex(np.median(ks.real), np.median(ks.imag))
    spread = float(np.max(np.abs(ks - k)) / abs(k)) if abs(k) > 0 else float("inf")
    if not np.isfinite(spread) or spread > GAIN_CONSISTENCY or abs(k.imag) > GAIN_CONSISTENCY * abs(k):
        raise ValueError(f"the gain fitted at different frequencies disagrees (relative spread {spread:.3g} > "
                         f"{GAIN_CONSISTENCY:g}): the computed zeros do not describe the model; it may be "
                         "numerically ill-conditioned or have zeros at infinity that were cut")
    gain = k.real * w0 ** (poles.size - zeros.size)
    return ZPK(poles * w0, zeros * w0, float(gain), w0, spread)


def step_response(A, B, C, D, t_s) -> np.ndarray:
    """Exact unit-step response of a state space in seconds at times `t_s` (matrix exponential per instant).

    Time is scaled by a power of ten near the largest eigenvalue magnitude so that
    the exponentials are taken of well-scaled matrices.
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.asarray(B, dtype=float).reshape(-1, 1)
    C = np.asarray(C, dtype=float).reshape(1, -1)
    D = float(np.asarray(D, dtype=float).reshape(()))
    n = A.shape[0]
    t = np.atleast_1d(np.asarray(t_s, dtype=float))
    if n == 0:
        return np.full(t.shape, D)
    Ab, Bb, Cb = balance(A, B, C)
    w = float(10.0 ** np.round(np.log10(max(float(np.max(np.abs(np.linalg.eigvals(Ab)))), 1e-300))))
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = Ab / w
    M[:n, n] = Bb[:, 0] / w
    return np.array([float(Cb[0] @ sla.expm(M * (ti * w))[:n, n]) + D for ti in t])
