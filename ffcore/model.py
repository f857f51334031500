"""Continuous-time stage model built from poles, zeros and gain.

The paper's model (Table I) has poles up to 7.2e4 rad/s: expanded into
polynomial coefficients in rad/s its denominator spans about 1e48, and
``tf``/``np.roots`` then return wrong zeros. This module never forms those
polynomials. It scales time (s' = s / w0, w0 a power of ten near the poles'
geometric mean) and realises the model as a cascade of first- and second-order
sections, each built from one pole pair and at most one zero pair, then
diagonally balanced. Frequency responses are products of factors.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from .errors import ModelError
from .modelfile import ModelData

__all__ = ["ContinuousModel", "transmission_zeros", "pair_roots", "clean_conjugates"]


@dataclass(frozen=True, eq=False)
class ContinuousModel:
    """Stable SISO continuous model G(s) = k prod(s - z_i) / prod(s - p_i) e^(-s T).

    With no poles (and so no zeros) it is a static gain k; T (``delay_s``) is a pure delay.

    Attributes
    ----------
    poles, zeros : ndarray of complex
        [rad/s].
    gain : float
        k, with s in rad/s.
    time_scale : float
        w0 [rad/s]; the state space below is in scaled time t' = w0 t.
    A, B, C, D : ndarray
        Balanced scaled realisation of the rational part: dx/dt' = A x + B u, y = C x + D u
        (no states for a static gain).
    name : str
    delay_s : float
        T [s]: the output is the rational part's output delayed by T.
    """

    poles: np.ndarray
    zeros: np.ndarray
    gain: float
    time_scale: float
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: float
    name: str = ""
    delay_s: float = 0.0

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_data(cls, data: ModelData) -> "ContinuousModel":
        """Build from a validated model file.

        Examples
        --------
        >>> from ffcore import load_model
        >>> m = ContinuousModel.from_data(load_model())                 # the paper's stage
        >>> m.order, m.relative_degree, round(m.dc_gain, 4), m.unstable_zeros().size
        (10, 1, 0.9665, 7)
        """
        return cls.from_zpk(data.poles, data.zeros, data.gain, name=data.name, delay_s=data.delay_s)

    @classmethod
    def from_zpk(cls, poles, zeros, gain: float, *, name: str = "", delay_s: float = 0.0) -> "ContinuousModel":
        """Build from poles and zeros [rad/s], the gain k (s in rad/s) and a pure delay [s].

        No poles and no zeros: the static gain k (times the delay).

        Raises
        ------
        ModelError
            A pole is not in the open left half plane, the model is improper,
            the delay is negative, or a value is not finite.
        """
        poles = np.asarray(poles, dtype=complex).ravel()
        zeros = np.asarray(zeros, dtype=complex).ravel()
        if not (np.isfinite(delay_s) and delay_s >= 0):
            raise ModelError(f"delay_s = {delay_s!r} must be a finite number >= 0 [s]")
        if zeros.size > poles.size:
            raise ModelError(f"zeros: {zeros.size} zeros for {poles.size} poles; the model must be proper")
        if not (np.all(np.isfinite(poles)) and np.all(np.isfinite(zeros)) and np.isfinite(gain)):
            raise ModelError("poles, zeros and gain must all be finite")
        bad = poles[poles.real >= 0]
        if bad.size:
            raise ModelError(f"pole {complex(bad[0])!r} rad/s is not in the open left half plane: the model is unstable")
        if gain == 0:
            raise ModelError("gain = 0: a zero gain gives no model")
        if poles.size == 0:
            return cls(poles=poles, zeros=zeros, gain=float(gain), time_scale=1.0, A=np.zeros((0, 0)),
                       B=np.zeros(0), C=np.zeros(0), D=float(gain), name=name, delay_s=float(delay_s))
        w0 = 10.0 ** np.round(np.log10(np.exp(np.mean(np.log(np.abs(poles))))))
        k_scaled = float(gain) * w0 ** (zeros.size - poles.size)
        A, B, C, D = _cascade_ss(poles / w0, zeros / w0, k_scaled)
        return cls(poles=poles, zeros=zeros, gain=float(gain), time_scale=float(w0),
                   A=A, B=B, C=C, D=D, name=name, delay_s=float(delay_s))

    # ------------------------------------------------------------------ properties
    @property
    def order(self) -> int:
        return self.poles.size

    @property
    def relative_degree(self) -> int:
        return self.poles.size - self.zeros.size

    @property
    def dc_gain(self) -> float:
        """G(0) [output/input]."""
        return float(self.freqresp(np.array([0.0]))[0].real)

    def require_rational(self, what: str) -> None:
        """Raise ModelError unless the model has poles and no delay (what `what` needs)."""
        if self.order == 0 or self.delay_s:
            kind = "a static gain" if self.order == 0 else f"delay_s = {self.delay_s!r} s"
            raise ModelError(f"{what} needs a model with poles and no delay; model {self.name!r} has {kind}")

    def unstable_zeros(self) -> np.ndarray:
        """Zeros in the closed right half plane [rad/s]."""
        return self.zeros[self.zeros.real >= 0]

    # ------------------------------------------------------------------ responses
    def freqresp(self, f_hz) -> np.ndarray:
        """Complex frequency response G(j 2 pi f) at frequencies `f_hz` [Hz]."""
        s = 2j * np.pi * np.atleast_1d(np.asarray(f_hz, dtype=float)) / self.time_scale
        zs, ps = self.zeros / self.time_scale, self.poles / self.time_scale
        k = self.gain * self.time_scale ** (self.zeros.size - self.poles.size)
        num = np.prod(s[:, None] - zs[None, :], axis=1) if zs.size else np.ones_like(s)
        return k * num / np.prod(s[:, None] - ps[None, :], axis=1) * np.exp(-s * self.time_scale * self.delay_s)

    def step(self, t_s, amplitude: float = 1.0) -> np.ndarray:
        """Exact step response y(t) for t >= 0 [s]; 0 before the delay.

        The state of the step, exp(M t) e (M the system augmented with the constant input), by
        one matrix exponential per instant -- or, on a uniform grid, by one for the first instant
        and one for the spacing, applied instant after instant (same values to round-off).
        """
        t = np.atleast_1d(np.asarray(t_s, dtype=float)) - self.delay_s
        n = self.order
        M = np.zeros((n + 1, n + 1))
        M[:n, :n] = self.A
        M[:n, n] = self.B
        out = np.zeros(t.size)
        on = np.flatnonzero(t >= 0)
        if on.size == 0:
            return out
        ts = t[on] * self.time_scale
        steps = np.diff(ts)
        if on.size > 2 and np.all(np.abs(steps - steps[0]) <= 1e-9 * abs(steps[0])) and steps[0] > 0:
            z = sla.expm(M * ts[0])[:, n]
            E = sla.expm(M * steps[0])
            states = np.empty((on.size, n + 1))
            for i in range(on.size):
                states[i] = z
                z = E @ z
            out[on] = states[:, :n] @ self.C + self.D
        else:
            for i, ti in zip(on, ts):
                out[i] = self.C @ sla.expm(M * ti)[:n, n] + self.D
        return amplitude * out


def pair_roots(roots: np.ndarray) -> list[np.ndarray]:
    """Group roots into conjugate pairs and single real roots (pairs first, by frequency)."""
    roots = np.asarray(roots, dtype=complex)
    tol = 1e-9
    upper = sorted([r for r in roots if r.imag > tol * max(1.0, abs(r))], key=abs)
    real = sorted([r.real for r in roots if abs(r.imag) <= tol * max(1.0, abs(r))], key=abs)
    groups = [np.array([r, r.conjugate()]) for r in upper]
    n_lower = sum(1 for r in roots if r.imag < -tol * max(1.0, abs(r)))
    if n_lower != len(upper):
        raise ModelError(f"roots are not closed under conjugation: {roots!r}")
    i = 0
    while i + 1 < len(real):
        groups.append(np.array([real[i], real[i + 1]], dtype=complex))
        i += 2
    if i < len(real):
        groups.append(np.array([real[i]], dtype=complex))
    return groups


def _cascade_ss(poles: np.ndarray, zeros: np.ndarray, k: float):
    """Balanced real state space of k prod(s - z)/prod(s - p), built section by section."""
    pgroups = pair_roots(poles)
    zgroups = pair_roots(zeros) if zeros.size else []
    # assign each zero group to the pole group nearest in frequency that can take it
    capacity = [len(g) for g in pgroups]
    assigned: list[list[complex]] = [[] for _ in pgroups]
    for zg in sorted(zgroups, key=lambda g: -len(g)):
        order = np.argsort([abs(abs(pg[0]) - abs(zg[0])) for pg in pgroups])
        for j in order:
            if capacity[j] - len(assigned[j]) >= len(zg):
                assigned[j].extend(zg)
                break
        else:  # split a pair across two sections (only when no section has room)
            for z in zg:
                j = next(j for j in order if capacity[j] - len(assigned[j]) >= 1)
                assigned[j].append(z)
    blocks = []
    for pg, zg in zip(pgroups, assigned):
        den = np.real(np.poly(pg))
        num = np.real(np.poly(np.array(zg, dtype=complex))) if zg else np.array([1.0])
        num = num * (den[-1] / num[-1]) if abs(num[-1]) > 1e-12 else num
        blocks.append(_section_ss(num, den))
    # overall gain: the cascade of unit-DC sections times the leftover constant
    A, B, C, D = blocks[0]
    for Ai, Bi, Ci, Di in blocks[1:]:
        A, B, C, D = _series(A, B, C, D, Ai, Bi, Ci, Di)
    sect_gain = _cascade_gain(pgroups, assigned)
    C = C * (k / sect_gain)
    D = D * (k / sect_gain)
    return _balance(A, B, C, D)


def _section_ss(num: np.ndarray, den: np.ndarray):
    """Controllable canonical form of num/den (deg den in 1..2, deg num <= deg den)."""
    n = den.size - 1
    num = np.concatenate([np.zeros(den.size - num.size), num]) / den[0]
    den = den / den[0]
    d = num[0]
    r = num[1:] - d * den[1:]
    A = np.zeros((n, n))
    A[0, :] = -den[1:]
    if n > 1:
        A[1:, :-1] = np.eye(n - 1)
    B = np.zeros(n)
    B[0] = 1.0
    return A, B, r.copy(), float(d)


def _series(A1, B1, C1, D1, A2, B2, C2, D2):
    """u -> (A1,B1,C1,D1) -> (A2,B2,C2,D2) -> y."""
    n1, n2 = A1.shape[0], A2.shape[0]
    A = np.zeros((n1 + n2, n1 + n2))
    A[:n1, :n1] = A1
    A[n1:, :n1] = np.outer(B2, C1)
    A[n1:, n1:] = A2
    B = np.concatenate([B1, B2 * D1])
    C = np.concatenate([D2 * C1, C2])
    return A, B, C, D1 * D2


def _cascade_gain(pgroups, assigned) -> float:
    """Product of the factors den(0)/num(0) by which the sections were normalised to unit DC gain."""
    g = 1.0
    for pg, zg in zip(pgroups, assigned):
        den = np.real(np.poly(pg))
        num = np.real(np.poly(np.array(zg, dtype=complex))) if zg else np.array([1.0])
        if abs(num[-1]) > 1e-12:
            g *= den[-1] / num[-1]
    return g


def _balance(A, B, C, D):
    _, (scale, _perm) = sla.matrix_balance(A, permute=False, separate=True)
    Ab = A * (1.0 / scale)[:, None] * scale[None, :]
    return Ab, B / scale, C * scale, float(D)


def transmission_zeros(A, B, C, D) -> np.ndarray:
    """Finite transmission zeros of a SISO state space.

    The generalized eigenvalues of the Rosenbrock pencil
    ([[A, B], [C, D]], [[I, 0], [0, 0]]); infinite eigenvalues are dropped.
    """
    A = np.atleast_2d(A)
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = A
    M[:n, n] = np.ravel(B)
    M[n, :n] = np.ravel(C)
    M[n, n] = float(D)
    N = np.zeros_like(M)
    N[:n, :n] = np.eye(n)
    alpha, beta = sla.eig(M, N, right=False, homogeneous_eigvals=True)
    scale = max(1.0, np.max(np.abs(A)))
    finite = np.abs(beta) > 1e-9 * np.abs(alpha) / scale
    z = alpha[finite] / beta[finite]
    z = z[np.abs(z) < 1e8 * scale]
    return clean_conjugates(z)


def clean_conjugates(z: np.ndarray) -> np.ndarray:
    """Snap numerically real values to the real axis and make pairs exact conjugates."""
    out = []
    used = np.zeros(z.size, dtype=bool)
    for i, v in enumerate(z):
        if used[i]:
            continue
        used[i] = True
        if abs(v.imag) <= 1e-10 * max(1.0, abs(v)):
            out.append(complex(v.real, 0.0))
            continue
        cand = [j for j in range(z.size) if not used[j]]
        j = min(cand, key=lambda j: abs(z[j] - v.conjugate())) if cand else None
        if j is None:
            out.append(complex(v.real, 0.0))
            continue
        used[j] = True
        m = 0.5 * (v + z[j].conjugate())
        up = complex(m.real, abs(m.imag))
        out.extend([up, up.conjugate()])
    return np.array(out, dtype=complex)
