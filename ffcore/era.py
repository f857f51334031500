"""Eigensystem realization (ERA): impulse response -> Hankel -> SVD -> pole/zero model.

The paper's route (Section I): a sine sweep gives the frequency response, an
inverse FFT gives the impulse response, and ERA (Juang, *Applied System
Identification*, 1994, Sec. 5.3; Juang and Pappa, J. Guidance 8(5), 1985)
realizes a discrete state space from it:

    H(0) = [h[i + j + 1]],  H(1) = [h[i + j + 2]],  i < rows, j < cols
    H(0) = U S V^T,   keep r singular values
    A = S_r^-1/2 U_r^T H(1) V_r S_r^-1/2,  B = S_r^1/2 V_r^T e_1,
    C = e_1^T U_r S_r^1/2,                 D = h[0]

The realization is balanced (its Gramians on the Hankel window are both
S_r), so its entries are of order one. The Hankel singular values are
returned for the user to choose the order; :func:`suggest_order` proposes the
largest gap.

Continuous model. The records come from a zero-order-hold input and
synchronous sampling, so the discrete model is the exact ZOH image of a
continuous one. It is inverted by the matrix logarithm of the augmented
matrix (the inverse of the ZOH step in :func:`ffcore.discretize.zoh`):

    [[A, B], [0, 0]] dt = logm([[A_d, B_d], [0, 1]]),   C = C_d,  D = D_d

computed in per-sample time t' = t / dt, where the scaled matrix A dt has
eigenvalues of modulus below pi: no 1e48 polynomial coefficients appear
anywhere (docs/design/model.md). Continuous poles are eig(A dt) / dt (= log(z) / dt);
continuous zeros are the transmission zeros of (A dt, B dt, C, D) / dt. They
are *not* log(discrete zeros) / dt: the ZOH moves zeros and adds sampling
zeros, and the matrix logarithm undoes exactly that.

Relative degree. A strictly proper plant (the paper's stage: 10 poles,
9 zeros) has D = 0; an estimated D_d = h[0] is noise. With
``relative_degree = r >= 1``, D is set to 0 (the pencil then has n - 1
finite zeros when C B != 0) and, for r >= 2, the largest zeros (whole
conjugate pairs) are dropped until at most n - r remain; they are reported
in :attr:`ContinuousRealization.dropped_zeros`. The gain k of
G(s) = k prod(s - z_i) / prod(s - p_i) is fixed from the realization's DC
gain, factor by factor in scaled units. ``relative_degree = 0`` keeps D_d.

Why not python-control's ``eigensys_realization``: it is the same algorithm
(square or rectangular Hankel, full SVD, one order per call), and
tests/test_era.py checks this implementation against it (singular values,
poles, Markov parameters). It is not called because (1) ``import control``
pulls in matplotlib, which ``import ffcore`` must not, and a function-level
import would only hide that; (2) one SVD here serves every order: the order
sweep of the zero confidence reuses the projection U^T H(1) V instead of
refactoring; (3) with ``dt=<float>`` it scales B by dt but not D, so gain and
zeros come out wrong unless the caller undoes it. The realization proper
is a dozen lines (:func:`hankel_svd`, :func:`realize`).

The identification workflow around this (order choice, zero confidence,
the model file) is :mod:`ffcore.sysid`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from scipy.sparse.linalg import ArpackError, ArpackNoConvergence, eigsh

from .checks import integer_at_least, sample_rate
from .errors import IdentificationError
from .frf import FrequencyResponse, _records
from .lazy import fft as sp_fft
from .lazy import signal as sig
from .model import clean_conjugates, transmission_zeros

__all__ = [
    "ImpulseResponse", "HankelSVD", "DiscreteRealization", "ContinuousRealization",
    "impulse_from_frf", "impulse_from_records", "hankel_svd", "suggest_order", "realize",
    "to_continuous", "upper_half", "DELAY_POLE_RADIUS",
]

#: discrete poles with |z| below exp(-2 pi) (continuous |s| above 2 pi fs) are taken for a sample delay
DELAY_POLE_RADIUS = math.exp(-2.0 * math.pi)


# --------------------------------------------------------------------------- results


@dataclass(frozen=True, eq=False)
class ImpulseResponse:
    """Markov parameters h[k]: the output at sample k to a unit pulse at sample 0.

    Attributes
    ----------
    markov : ndarray, shape (M,)
        h[0..M-1] [output unit / input unit]; h[0] is the feedthrough D.
    sample_rate_hz : float
        [Hz]
    source : str
        ``"frf-ifft"`` or ``"records"``.
    dc_extrapolated : bool
        The FRF had no DC bin; H(0) was extrapolated from the two lowest bins.
    tail_ratio : float
        RMS of the last tenth of h over max |h|: a large value means the
        response had not decayed within the record (time aliasing) or noise.
    residual : float
        ``"records"`` only: ||y - h * u|| / ||y|| over the record; NaN otherwise.
    """

    markov: np.ndarray
    sample_rate_hz: float
    source: str
    dc_extrapolated: bool
    tail_ratio: float
    residual: float = math.nan

    @property
    def dt(self) -> float:
        return 1.0 / self.sample_rate_hz


@dataclass(frozen=True, eq=False)
class HankelSVD:
    """The factorization ERA needs, enough to realize any order up to `max_order`.

    Attributes
    ----------
    singular_values : ndarray
        All singular values of H(0), descending (only the `max_order` largest when
        :func:`hankel_svd` was asked for ``leading_only``).
    rows, cols : int
        Hankel shape.
    max_order : int
        Largest order :func:`realize` can build from this factorization.
    u_first_row : ndarray, shape (max_order,)
        First row of U.
    v_first_col : ndarray, shape (max_order,)
        First column of V^T.
    shifted : ndarray, shape (max_order, max_order)
        U^T H(1) V, the shifted Hankel projected on the leading singular vectors.
    feedthrough : float
        h[0].
    sample_rate_hz : float
        [Hz]
    """

    singular_values: np.ndarray
    rows: int
    cols: int
    max_order: int
    u_first_row: np.ndarray
    v_first_col: np.ndarray
    shifted: np.ndarray
    feedthrough: float
    sample_rate_hz: float


@dataclass(frozen=True, eq=False)
class DiscreteRealization:
    """x[k+1] = A x[k] + B u[k],  y[k] = C x[k] + D u[k]  (balanced ERA coordinates).

    Attributes
    ----------
    A, B, C : ndarray
    D : float
    dt : float
        Sample period [s].
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: float
    dt: float

    @property
    def order(self) -> int:
        return self.A.shape[0]

    @property
    def poles(self) -> np.ndarray:
        """Eigenvalues of A (z plane)."""
        return clean_conjugates(np.linalg.eigvals(self.A))

    def freqresp(self, f_hz) -> np.ndarray:
        """C (zI - A)^-1 B + D at z = exp(j 2 pi f dt) [output/input]."""
        z = np.exp(2j * np.pi * np.atleast_1d(np.asarray(f_hz, dtype=float)) * self.dt)
        return _ss_response(self.A, self.B, self.C, self.D, z)

    def markov(self, n: int) -> np.ndarray:
        """h[0..n-1] of the realization."""
        h = np.empty(n)
        h[0] = self.D
        v = self.B.copy()
        for k in range(1, n):
            h[k] = self.C @ v
            v = self.A @ v
        return h


@dataclass(frozen=True, eq=False)
class ContinuousRealization:
    """The continuous model whose ZOH image is a discrete realization.

    Attributes
    ----------
    A, B, C : ndarray
        Scaled state space in per-sample time t' = t * time_scale:
        dx/dt' = A x + B u, y = C x + D u.
    D : float
    time_scale : float
        [1/s], equal to the sample rate.
    poles, zeros : ndarray of complex
        [rad/s]
    dropped_zeros : ndarray of complex
        Zeros removed to reach the requested relative degree [rad/s].
    gain : float
        k of G(s) = k prod(s - z_i) / prod(s - p_i), s in rad/s.
    dc_gain : float
        G(0) = D - C A^-1 B [output/input].
    relative_degree : int
        Requested relative degree.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: float
    time_scale: float
    poles: np.ndarray
    zeros: np.ndarray
    dropped_zeros: np.ndarray
    gain: float
    dc_gain: float
    relative_degree: int

    def freqresp(self, f_hz) -> np.ndarray:
        """G(j 2 pi f) of the state space [output/input]."""
        s = 2j * np.pi * np.atleast_1d(np.asarray(f_hz, dtype=float)) / self.time_scale
        return _ss_response(self.A, self.B, self.C, self.D, s)

    def zpk_freqresp(self, f_hz) -> np.ndarray:
        """G(j 2 pi f) of the pole/zero/gain form (what the model file holds)."""
        s = 2j * np.pi * np.atleast_1d(np.asarray(f_hz, dtype=float)) / self.time_scale
        w0 = self.time_scale
        num = np.prod(s[:, None] - self.zeros[None, :] / w0, axis=1)
        den = np.prod(s[:, None] - self.poles[None, :] / w0, axis=1)
        return self.gain * w0 ** (self.zeros.size - self.poles.size) * num / den


# --------------------------------------------------------------------------- impulse responses


def impulse_from_frf(frf: FrequencyResponse) -> ImpulseResponse:
    """Impulse response by inverse FFT of a frequency response on the full DFT grid.

    The FRF must be given at every bin k fs / P, k = 0..P // 2 (what
    :func:`ffcore.frf.h1` and :func:`ffcore.frf.from_excitation` return for a
    full-band multisine or sweep). A missing DC bin (a multisine has no DC line)
    is extrapolated from the two lowest bins, Re H(0) = (4 Re H(df) - Re H(2 df)) / 3
    (Re H is even in f), which is exact to O(df^4) when df is far below the
    lowest pole. The result is the P-periodic impulse response: choose P long
    enough for h to decay (see ``tail_ratio``).

    Raises
    ------
    IdentificationError
        The grid is not a DFT grid (e.g. a stepped-sine FRF), or bins other
        than DC have no estimate; the message names the first missing frequencies.
    """
    f, H, fs = frf.f_hz, frf.response.copy(), frf.sample_rate_hz
    if f.size < 3:
        raise IdentificationError(f"the frequency response has {f.size} frequencies; an inverse FFT needs >= 3")
    P = int(round(fs / (f[1] - f[0]))) if f[1] > f[0] else 0
    if P < 4 or f.size != P // 2 + 1 or not np.allclose(f, np.arange(f.size) * fs / P, rtol=0, atol=1e-9 * fs):
        raise IdentificationError(
            f"the frequency response ({frf.method}, {f.size} frequencies from {float(f[0])!r} to {float(f[-1])!r} Hz) "
            "is not on the DFT grid k * fs / P, k = 0..P // 2 that an inverse FFT needs; stepped-sine "
            "responses cannot feed ERA directly: use a multisine or sweep over (0, fs / 2)")
    missing = np.flatnonzero(~np.isfinite(H[1:])) + 1
    if missing.size:
        shown = ", ".join(f"{f[i]:.6g}" for i in missing[:5])
        raise IdentificationError(
            f"the frequency response has no estimate at {missing.size} of {f.size - 1} bins above DC "
            f"(first: {shown} Hz): the input did not excite them. ERA by inverse FFT needs the full "
            f"band up to fs / 2 = {fs / 2:g} Hz: use multisine((0, fs / 2), ...)")
    extrapolated = not np.isfinite(H[0])
    if extrapolated:
        H[0] = (4.0 * H[1].real - H[2].real) / 3.0
    h = np.fft.irfft(H, n=P)
    return ImpulseResponse(markov=h, sample_rate_hz=float(fs), source="frf-ifft",
                           dc_extrapolated=bool(extrapolated), tail_ratio=_tail_ratio(h))


def impulse_from_records(u, y, sample_rate_hz: float, *, n_markov: int) -> ImpulseResponse:
    """The first `n_markov` Markov parameters from time-domain records by least squares.

    Solves the Wiener-Hopf normal equations R_uu h = r_uy (correlations by
    FFT, the Toeplitz system by Levinson recursion, ``scipy.linalg.solve_toeplitz``).
    Exact when the plant starts at rest, h has decayed within `n_markov`
    samples and the input is zero for the last `n_markov` samples (a pulse
    test, or any input followed by a ring-out); otherwise the record edges
    bias it slightly, which ``residual`` shows.

    Parameters
    ----------
    u, y : array_like, shape (N,)
        Input and output records, N >= 2 n_markov.
    sample_rate_hz : float
        [Hz]
    n_markov : int
        Markov parameters to estimate (>= 3).

    Raises
    ------
    IdentificationError
        Non-finite samples, too few samples, or an input without energy in
        part of the band (the normal equations are then singular).
    """
    fs = sample_rate(sample_rate_hz, IdentificationError)
    u, y = _records(u, y)
    n = integer_at_least("n_markov", n_markov, 3, IdentificationError)
    N = u.size
    if N < 2 * n:
        raise IdentificationError(f"the records have {N} samples; n_markov = {n} needs at least {2 * n}")
    nfft = sp_fft.next_fast_len(N + n)
    Uf = np.fft.rfft(u, nfft)
    r_uu = np.fft.irfft(np.abs(Uf) ** 2, nfft)[:n]
    r_uy = np.fft.irfft(np.fft.rfft(y, nfft) * Uf.conj(), nfft)[:n]
    # the eigenvalues of R_uu lie between the extremes of the input spectrum at resolution fs / n
    # (Blackman-Tukey estimate with a triangular lag window, which keeps it non-negative)
    rw = r_uu * (1.0 - np.arange(n) / n)
    spec = 2.0 * np.fft.rfft(rw, 2 * n).real - rw[0]
    f_spec = np.fft.rfftfreq(2 * n, 1.0 / fs)
    weak = spec < 1e-9 * np.max(spec)
    if r_uu[0] <= 0 or np.any(weak):
        fw = f_spec[weak] if np.any(weak) else f_spec
        raise IdentificationError(
            f"the input u has (almost) no energy near {fw[0]:.6g} Hz (and {max(0, fw.size - 1)} more of "
            f"{f_spec.size} frequencies): the Markov parameters cannot be estimated; excite the full band")
    try:
        h = sla.solve_toeplitz(r_uu, r_uy)
    except np.linalg.LinAlgError as exc:
        raise IdentificationError(f"the input's autocorrelation matrix is singular ({exc}); excite the full band") from None
    yhat = sig.fftconvolve(u, h)[:N]
    residual = float(np.linalg.norm(y - yhat) / max(np.linalg.norm(y), np.finfo(float).tiny))
    return ImpulseResponse(markov=h, sample_rate_hz=fs, source="records", dc_extrapolated=False,
                           tail_ratio=_tail_ratio(h), residual=residual)


# --------------------------------------------------------------------------- ERA


def hankel_svd(markov, *, rows: int, cols: int, sample_rate_hz: float, max_order: int | None = None,
               leading_only: bool = False) -> HankelSVD:
    """SVD of the rows x cols Hankel matrix H(0) of h[1..rows+cols-1].

    Parameters
    ----------
    markov : array_like, shape (M,)
        h[0..M-1], M >= rows + cols + 1 (H(1) reaches h[rows + cols]).
    rows, cols : int
        Hankel shape (>= 1 each).
    sample_rate_hz : float
        [Hz]
    max_order : int, optional
        Largest order to prepare for; default min(rows, cols, 100).
    leading_only : bool
        Compute only the `max_order` leading singular triplets (the bootstrap's
        replicates need no more): for a square H(0), which is symmetric, by ARPACK's
        Lanczos iteration (:func:`scipy.sparse.linalg.eigsh`, largest magnitude, to machine
        precision, a fixed start vector), about 15 times faster than the full SVD at
        400 x 400 and the same triplets to rounding (tests/test_era.py); a rectangular
        H(0), or a Lanczos run that does not converge, takes the full SVD.

    Raises
    ------
    IdentificationError
        Too few samples for the shape, or non-finite samples.
    """
    h = np.asarray(markov, dtype=float).ravel()
    for name, v in (("rows", rows), ("cols", cols)):
        integer_at_least(f"hankel {name}", v, 1, IdentificationError)
    bad = np.flatnonzero(~np.isfinite(h))
    if bad.size:
        raise IdentificationError(f"the impulse response has a non-finite sample {float(h[bad[0]])!r} at index {bad[0]}")
    need = rows + cols + 1
    if h.size < need:
        raise IdentificationError(
            f"a {rows} x {cols} Hankel matrix needs {need} impulse-response samples h[0..{need - 1}], "
            f"got {h.size}")
    kmax = min(rows, cols, 100) if max_order is None else min(int(max_order), rows, cols)
    H0 = sla.hankel(h[1:rows + 1], h[rows:rows + cols])
    H1 = sla.hankel(h[2:rows + 2], h[rows + 1:rows + cols + 1])
    leading = _leading_triplets(H0, kmax) if leading_only and rows == cols else None
    U, S, Vh = np.linalg.svd(H0, full_matrices=False) if leading is None else leading
    W = U[:, :kmax].T @ H1 @ Vh[:kmax].T
    return HankelSVD(singular_values=S, rows=int(rows), cols=int(cols), max_order=int(kmax),
                     u_first_row=U[0, :kmax].copy(), v_first_col=Vh[:kmax, 0].copy(), shifted=W,
                     feedthrough=float(h[0]), sample_rate_hz=float(sample_rate_hz))


def _leading_triplets(H: np.ndarray, k: int):
    """The k leading singular triplets (U, S, V^T) of the symmetric H from its k eigenpairs of largest
    magnitude: H = Q diag(lam) Q^T gives u_i = q_i, s_i = |lam_i|, v_i = sign(lam_i) q_i. None when
    ARPACK cannot (k too close to the size, or no convergence): the caller takes the full SVD."""
    n = H.shape[0]
    if not 0 < k < n - 1:
        return None
    try:
        lam, Q = eigsh(H, k=k, which="LM", v0=np.random.default_rng(0).standard_normal(n), tol=0.0)
    except (ArpackNoConvergence, ArpackError):
        return None
    order = np.argsort(-np.abs(lam), kind="stable")
    lam, Q = lam[order], Q[:, order]
    return Q, np.abs(lam), (Q * np.where(lam < 0.0, -1.0, 1.0)).T


def suggest_order(singular_values, *, max_order: int = 30) -> int:
    """The order r <= `max_order` with the largest ratio s[r-1] / s[r] of Hankel singular values.

    A heuristic, not a verdict: show the singular values to the user. For
    noise-free data of an order-n system the gap at n is near machine
    precision; with noise it is the step down to the noise floor.
    """
    s = np.asarray(singular_values, dtype=float)
    if s.size < 2:
        raise IdentificationError(f"need at least 2 singular values to choose an order, got {s.size}")
    kmax = min(int(max_order), s.size - 1)
    if kmax < 1:
        raise IdentificationError(f"max_order must be >= 1, got {max_order!r}")
    with np.errstate(divide="ignore", invalid="ignore"):
        gaps = s[:kmax] / s[1:kmax + 1]
    gaps = np.where(np.isfinite(gaps), gaps, np.inf)
    return int(np.argmax(gaps)) + 1


def realize(factors: HankelSVD, order: int) -> DiscreteRealization:
    """The balanced ERA realization of `order` from a Hankel factorization.

    Examples
    --------
    >>> import numpy as np
    >>> from ffcore import ContinuousModel, load_model, zoh
    >>> d = zoh(ContinuousModel.from_data(load_model()), 100e3)
    >>> r = realize(hankel_svd(d.markov(400), rows=60, cols=60, sample_rate_hz=100e3), 10)
    >>> bool(np.allclose(np.sort_complex(r.poles), np.sort_complex(d.poles), atol=1e-12))
    True
    """
    integer_at_least("order", order, 1, IdentificationError)
    if order > factors.max_order:
        raise IdentificationError(
            f"order {order} needs a Hankel matrix with at least {order} rows and columns (prepared for "
            f"order <= {factors.max_order}, Hankel {factors.rows} x {factors.cols})")
    s = factors.singular_values[:order]
    if s[-1] <= 0.0:
        raise IdentificationError(f"order {order} exceeds the rank of the Hankel matrix")
    r = np.sqrt(s)
    A = factors.shifted[:order, :order] / r[:, None] / r[None, :]
    B = r * factors.v_first_col[:order]
    C = factors.u_first_row[:order] * r
    return DiscreteRealization(A=A, B=B, C=C, D=factors.feedthrough, dt=1.0 / factors.sample_rate_hz)


def to_continuous(discrete: DiscreteRealization, *, relative_degree: int = 1) -> ContinuousRealization:
    """The continuous model whose ZOH discretization is `discrete` (inverse ZOH by matrix log).

    Parameters
    ----------
    discrete : DiscreteRealization
    relative_degree : int
        0 keeps D; r >= 1 sets D = 0 and keeps at most n - r zeros (the
        smallest; whole conjugate pairs are dropped). See the module docstring.

    Raises
    ------
    IdentificationError
        A discrete pole with |z| < :data:`DELAY_POLE_RADIUS` (a sample delay in
        the records: its continuous "equivalent" would be a pole beyond 2 pi fs
        that silently distorts the zeros), a pole on the negative real axis (no
        real matrix logarithm: a mode at the Nyquist frequency, usually noise),
        or a model whose DC gain cannot fix the gain (a zero at s = 0).
    """
    integer_at_least("relative_degree", relative_degree, 0, IdentificationError)
    n, dt = discrete.order, discrete.dt
    if relative_degree > n:
        raise IdentificationError(f"relative_degree {relative_degree} exceeds the order {n}")
    zd = np.linalg.eigvals(discrete.A)
    fast = zd[np.abs(zd) < DELAY_POLE_RADIUS]
    if fast.size:
        z0 = fast[np.argmin(np.abs(fast))]
        raise IdentificationError(
            f"discrete pole z = {z0.real:.3g}{z0.imag:+.3g}j is at the origin (|z| < {DELAY_POLE_RADIUS:.3g}): "
            "a pure delay of whole samples, or a mode faster than the sample rate, neither of which has a "
            "continuous ZOH equivalent; align the records (y[k] sampled at k dt, u[k] held over "
            "[k dt, (k + 1) dt)) and remove known delays before identifying, or choose a lower order")
    bad = zd[(np.abs(zd.imag) <= 1e-9 * np.maximum(1.0, np.abs(zd))) & (zd.real <= 0.0)]
    if bad.size:
        raise IdentificationError(
            f"discrete pole z = {bad[0].real:.6g} lies on the negative real axis: it has no continuous-time "
            "ZOH equivalent (a mode at the Nyquist frequency, usually fitted noise); choose a lower order")
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = discrete.A
    M[:n, n] = discrete.B
    M[n, n] = 1.0
    L = sla.logm(M)
    if np.iscomplexobj(L):
        if np.max(np.abs(L.imag)) > 1e-8 * max(1.0, np.max(np.abs(L.real))):
            raise IdentificationError("the matrix logarithm of the discrete model is not real; "
                                      "choose a lower order")
        L = L.real
    A, B, C = L[:n, :n], L[:n, n].copy(), discrete.C.copy()
    D = float(discrete.D) if relative_degree == 0 else 0.0
    w0 = 1.0 / dt
    poles = clean_conjugates(np.linalg.eigvals(A)) * w0
    zeros = transmission_zeros(A, B, C, D) * w0
    dropped = np.zeros(0, dtype=complex)
    keep = n - relative_degree
    if relative_degree >= 1 and zeros.size > keep:
        groups = sorted(_groups(zeros), key=lambda g: abs(g[0]))
        while sum(len(g) for g in groups) > keep:
            dropped = np.concatenate([dropped, groups.pop()])
        zeros = np.concatenate(groups) if groups else np.zeros(0, dtype=complex)
    try:
        dc = float(D - C @ np.linalg.solve(A, B))
    except np.linalg.LinAlgError:
        raise IdentificationError("the continuous model has a pole at s = 0; its DC gain is undefined") from None
    ratio = np.prod(-zeros / w0) / np.prod(-poles / w0)
    ratio = float(ratio.real) * w0 ** (zeros.size - poles.size)
    if ratio == 0.0 or not math.isfinite(ratio):
        raise IdentificationError("the identified model has a zero at s = 0: the gain cannot be fixed by the DC gain")
    return ContinuousRealization(A=A, B=B, C=C, D=D, time_scale=w0, poles=poles, zeros=zeros,
                                 dropped_zeros=dropped, gain=dc / ratio, dc_gain=dc,
                                 relative_degree=int(relative_degree))


# --------------------------------------------------------------------------- helpers


def _ss_response(A, B, C, D, x) -> np.ndarray:
    """C (x I - A)^-1 B + D through the eigendecomposition of A (diagonalizable A)."""
    lam, V = np.linalg.eig(A)
    residues = (C @ V) * np.linalg.solve(V, B)
    return (1.0 / (x[:, None] - lam[None, :])) @ residues + D

def _groups(z: np.ndarray) -> list[np.ndarray]:
    out, used = [], np.zeros(z.size, bool)
    for i, v in enumerate(z):
        if used[i]:
            continue
        used[i] = True
        if v.imag != 0.0:
            j = next((j for j in range(z.size) if not used[j] and z[j] == v.conjugate()), None)
            if j is not None:
                used[j] = True
                out.append(np.array([v, z[j]]))
                continue
        out.append(np.array([v]))
    return out

def upper_half(roots: np.ndarray) -> list[complex]:
    """One member (imag >= 0) of each pair and every real root, by frequency."""
    return sorted((complex(r) for r in roots if r.imag >= 0.0), key=abs)

def _tail_ratio(h: np.ndarray) -> float:
    peak = np.max(np.abs(h))
    tail = h[-max(1, h.size // 10):]
    return float(np.sqrt(np.mean(tail ** 2)) / peak) if peak > 0 else math.nan
