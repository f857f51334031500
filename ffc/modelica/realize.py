"""Numerics of the exchange: state space -> poles, zeros, gain; exact step responses.

:func:`zpk_from_ss` never goes through polynomial coefficients in rad/s (the
paper's 10th-order denominator spans about 1e48, see docs/design/model.md): it
balances the state space, scales time by a power of ten near the geometric
mean of the pole magnitudes, takes the poles as eigenvalues and the zeros as
transmission zeros (:func:`ffcore.model.transmission_zeros`), and fits the
gain k of G(s) = k prod(s - z)/prod(s - p) at a few points of the scaled
s-plane, refusing the model when the fits disagree (the zeros would then not
describe it). A transfer function given as coefficients (MSL's
``TransferFunction(b, a)``) reaches it as the library's own companion-form
equations; its eigenvalues are then as accurate as the roots of those
coefficients can be, the limit of that form itself (docs/design/modelica.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ffcore.model import clean_conjugates, transmission_zeros

__all__ = ["zpk_from_ss", "step_response", "ZPK", "balance", "GAIN_CONSISTENCY"]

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


@dataclass(frozen=True)
class ZPK:
    """Poles and zeros [rad/s], gain k (s in rad/s), and how they were computed."""

    poles: np.ndarray
    zeros: np.ndarray
    gain: float
    time_scale: float
    gain_spread: float


def zpk_from_ss(A, B, C, D, *, zeros=None) -> ZPK:
    """Poles, zeros and gain of a SISO state space in seconds (see module doc).

    `zeros` [rad/s], when given, are taken instead of the transmission zeros of
    (A, B, C, D) (a descriptor model's zeros, computed where their structure
    is exact; the gain fit below still checks them).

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
    # B and C to unit size (powers of two; zeros unchanged, the gain divided back): a companion form from
    # coefficients in rad/s has B ~ a_n ~ 1e45 and C ~ 1/a_n, which ruins the Rosenbrock pencil's scaling
    beta = _pow2(np.max(np.abs(Bs)))
    gamma = _pow2(np.max(np.abs(Cb)))
    Bs, Cb, D = Bs * beta, Cb * gamma, D * beta * gamma
    poles = clean_conjugates(np.linalg.eigvals(As))
    zeros = (transmission_zeros(As, Bs.ravel(), Cb.ravel(), D) if zeros is None
             else clean_conjugates(np.asarray(zeros, dtype=complex) / w0))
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
    gain = k.real * w0 ** (poles.size - zeros.size) / (beta * gamma)
    return ZPK(poles * w0, zeros * w0, float(gain), w0, spread)


def _pow2(x: float) -> float:
    return float(2.0 ** -np.round(np.log2(x))) if x > 0 and np.isfinite(x) else 1.0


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
