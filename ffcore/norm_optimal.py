"""Norm-optimal ILC solved exactly: a finite-horizon LQ problem, one Riccati recursion, two passes per update.

The update ``du = argmin ||e + G du||^2 + w ||du||^2`` (du held or fixed
from sample k, :class:`ffcore.ilc_methods.HoldMap`) is a time-varying LQ
problem on a state-space realisation of G (x[0] = 0, the record at rest)::

    x[t+1] = A x[t] + B du[t],   y[t] = C x[t] + D du[t],
    J = sum_t (e[t] + y[t])^2 + w du[t]^2,         t = 0 .. N-1.

With the value function V_t(x) = x^T P_t x + 2 s_t^T x + const, one step back
from P_{t+1}, s_{t+1} gives (R_t is a scalar, R_t >= w > 0)::

    R_t = w + D^2 + B^T P_{t+1} B
    K_t = (B^T P_{t+1} A + D C) / R_t
    P_t = (A - B K_t)^T P_{t+1} (A - B K_t) + (C - D K_t)^T (C - D K_t) + w K_t^T K_t
    beta_t = B^T s_{t+1} + D e[t]
    s_t = A^T s_{t+1} + C^T e[t] - K_t^T beta_t
    du[t] = -K_t x[t] - beta_t / R_t

P_t and K_t depend on (G, w, N, k, tail) only: :func:`norm_optimal_gains`
computes them once (cached); each update is then one backward pass for s
and beta (driven by e) and one forward pass for x and du.

The tail from k:

``"fixed"``
    du = 0 from k: no input there, P_t = A^T P_{t+1} A + C^T C, s_t = A^T s_{t+1} + C^T e[t].
``"held"``
    du[t] = c for every t >= k: c is an extra state (c[t+1] = c[t]) with the
    stage cost w c^2 (so w (N - k) c^2 in all: ||P v|| = ||v|| with the
    orthonormal hold map), chosen at t = k. For t > k there is no input and
    the augmented state (x, c) has A_a = [[A, B], [0, 1]], C_a = [C, D]; at
    t = k the step is the one above with A_k = [A; 0], B_k = [B; 1] on the
    augmented P_{k+1}, s_{k+1}. The augmented costate's last entry s_c
    accumulates beta over the tail and enters beta_k.
``"none"``
    k = N.

Numerics. The realisation is the model's discrete state space (balanced,
time-scaled coordinates of :mod:`ffcore.model`, the input delay a shift
register) turned into real modal form: 2x2 blocks [[a, b], [-b, a]] for
each complex pole pair, so A x and A^T s cost O(n), and no polynomial is
formed. P_t is updated in Joseph form, a sum of positive semi-definite terms
(no subtraction that could lose definiteness), and symmetrised at every
step; R_t >= w is checked (a violation raises :class:`LearningError`).

Cost: the gains take O(N n^3) once and N (n + 1) doubles; an update is
O(N n) (about 10 n flops per sample in the two passes).
"""

from __future__ import annotations

import math
import threading
import weakref
from collections import OrderedDict
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .discretize import DiscreteModel, delay_samples
from .errors import LearningError

__all__ = ["TAIL_MODES", "LQRealisation", "NormOptimalGains", "lq_realisation", "norm_optimal_gains",
           "MODAL_COND_MAX"]

#: how the correction's tail from the hold index is treated
TAIL_MODES = ("none", "held", "fixed")

#: the modal transform is used when its eigenvector matrix's condition number is below this (a defective
#: or nearly defective A, a double integrator's Jordan block for one, keeps the model's own coordinates)
MODAL_COND_MAX = 1e6

#: gain sets kept per model (each N (n + 1) doubles)
_CACHE_PER_MODEL = 4


@dataclass(frozen=True, eq=False)
class LQRealisation:
    """G as x[t+1] = A x[t] + B u[t], y[t] = C x[t] + D u[t] with A sparse.

    Attributes
    ----------
    A : ndarray (n, n)
        Real modal blocks (2x2 per complex pole pair, 1x1 per real pole),
        then the input delay's shift register and its coupling column.
    B, C : ndarray (n,)
    D : float
    modal : bool
        A is in modal form (False: the model's own coordinates, dense).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: float
    modal: bool

    @property
    def states(self) -> int:
        return self.B.size

    def bands(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """A as the C controller stores it: (diagonal, upper, lower, (rows, columns, values) of the rest).

        The modal blocks are tridiagonal (A[i, i], A[i, i+1], A[i+1, i]); the rest
        (the delay's register and coupling column; all of a dense A) are row-major nonzeros.
        """
        A = self.A
        n = A.shape[0]
        rest = A.copy()
        i = np.arange(n)
        rest[i, i] = 0.0
        rest[i[:-1], i[:-1] + 1] = 0.0
        rest[i[:-1] + 1, i[:-1]] = 0.0
        r, c = np.nonzero(rest)
        return np.diag(A).copy(), np.diag(A, 1).copy(), np.diag(A, -1).copy(), (r, c, A[r, c])


def _modal_block(Ar: np.ndarray):
    """(T, blocks) with T^-1 Ar T block diagonal, or None where the eigenvectors are ill-conditioned."""
    lam, V = np.linalg.eig(Ar)
    cols, block = [], np.zeros_like(Ar)
    i, used = 0, np.zeros(lam.size, dtype=bool)
    for j in range(lam.size):
        if used[j]:
            continue
        used[j] = True
        if lam[j].imag == 0.0 or abs(lam[j].imag) <= 1e-14 * abs(lam[j]):
            v = V[:, j].real
            cols.append(v / np.linalg.norm(v))
            block[i, i] = lam[j].real
            i += 1
            continue
        # its conjugate partner: the unused eigenvalue nearest conj(lam)
        rest = np.flatnonzero(~used)
        partner = rest[np.argmin(np.abs(lam[rest] - np.conj(lam[j])))]
        used[partner] = True
        lj, vj = (lam[j], V[:, j]) if lam[j].imag > 0 else (lam[partner], V[:, partner])
        scale = np.linalg.norm(vj)
        cols += [vj.real / scale, vj.imag / scale]
        a, b = lj.real, lj.imag
        block[i:i + 2, i:i + 2] = [[a, b], [-b, a]]
        i += 2
    T = np.column_stack(cols) if cols else np.zeros((0, 0))
    if T.size and np.linalg.cond(T) > MODAL_COND_MAX:
        return None
    return T, block


_realisations: "weakref.WeakKeyDictionary[DiscreteModel, LQRealisation]" = weakref.WeakKeyDictionary()
_gains: "weakref.WeakKeyDictionary[DiscreteModel, OrderedDict]" = weakref.WeakKeyDictionary()
_lock = threading.Lock()


def lq_realisation(model: DiscreteModel) -> LQRealisation:
    """The sparse realisation of `model` the Riccati recursion works on (built once per model).

    The rational part's states go to real modal form (eigenvectors of unit
    norm, each block's pair [Re v, Im v]); the input delay's shift register
    (:func:`ffcore.discretize.zoh`) is kept as it is. A is written exactly in
    its structure (the blocks from the eigenvalues, zeros where the structure
    has them); B and C are transformed.
    """
    with _lock:
        hit = _realisations.get(model)
    if hit is not None:
        return hit
    Ad, Bd, Cd = np.asarray(model.Ad, float), np.asarray(model.Bd, float), np.asarray(model.Cd, float)
    n = Ad.shape[0]
    m = delay_samples(model.continuous.delay_s, model.dt) if model.continuous is not None else 0
    r = n - m
    found = _modal_block(Ad[:r, :r]) if r else (np.zeros((0, 0)), np.zeros((0, 0)))
    if found is None:
        real = LQRealisation(Ad.copy(), Bd.copy(), Cd.copy(), float(model.Dd), modal=False)
    else:
        T, block = found
        A = np.zeros((n, n))
        A[:r, :r] = block
        A[:r, r:] = np.linalg.solve(T, Ad[:r, r:]) if r and m else 0.0
        A[r:, r:] = Ad[r:, r:]
        B = np.concatenate([np.linalg.solve(T, Bd[:r]) if r else np.zeros(0), Bd[r:]])
        C = np.concatenate([Cd[:r] @ T if r else np.zeros(0), Cd[r:]])
        real = LQRealisation(A, B, C, float(model.Dd), modal=True)
    with _lock:
        _realisations[model] = real
    return real


class _Segment:
    """The passes of one stretch of time with its gains, in blocks of L samples (vectorised across blocks).

    Each pass is a linear recursion with time-varying gains; over a block it is
    an affine map of the block's boundary state plus the block's response from
    a zero boundary. The responses of all blocks are computed together (L
    steps on arrays of all blocks), the boundary states block by block (N / L
    steps of an n x n product), then the boundary's effect is added to every
    block at once. With L about sqrt(N) an update costs O(N n) flops in
    O(sqrt(N)) numpy calls; the boundary maps (Phi: n x n, Theta: L x n per
    block) cost 2 N n + 2 (N / L) n^2 doubles, computed once.

    Backward:  beta_t = B^T s_{t+1} + d_t,  s_t = A^T s_{t+1} + C^T e_t - K_t^T beta_t
    Forward:   u_t = -K_t x_t - r_t beta_t,  x_{t+1} = A x_t + B u_t          (x = 0 at the start)

    The segment is padded at its start to whole blocks with K = 0, r = 0 and
    zero inputs, which changes neither pass; the state at the segment's true
    start is taken where the first block's padding begins.
    """

    def __init__(self, q: LQRealisation, K: np.ndarray, rinv: np.ndarray, *, forward: bool):
        self.q, self.length = q, rinv.size
        n = q.states
        L = max(8, int(math.ceil(math.sqrt(max(self.length, 1)))))
        nb = -(-self.length // L) if self.length else 0
        self.L, self.nb, self.pad = L, nb, nb * L - self.length
        self.K = np.concatenate([np.zeros((self.pad, n)), K]).reshape(nb, L, n)
        self.r = np.concatenate([np.zeros(self.pad), rinv]).reshape(nb, L)
        A, B = q.A, q.B
        # backward boundary maps: s_start = Phi s_end, beta = Theta s_end (from the block's end state)
        S = np.broadcast_to(np.eye(n), (nb, n, n)).copy()
        self.theta_b = np.empty((nb, L, n))
        for j in range(L - 1, -1, -1):
            row = np.einsum("i,bij->bj", B, S)
            self.theta_b[:, j] = row
            S = np.einsum("ki,bkj->bij", A, S) - self.K[:, j, :, None] * row[:, None, :]
            if j == self.pad and nb:
                self.phi_first = S[0].copy()      # the first block without its padding
        self.phi_b = S
        if forward:
            X = np.broadcast_to(np.eye(n), (nb, n, n)).copy()
            self.theta_f = np.empty((nb, L, n))
            for j in range(L):
                row = -np.einsum("bi,bij->bj", self.K[:, j], X)
                self.theta_f[:, j] = row
                X = np.einsum("ik,bkj->bij", A, X) + B[None, :, None] * row[:, None, :]
            self.phi_f = X

    def _blocks(self, x: np.ndarray) -> np.ndarray:
        return np.concatenate([np.zeros(self.pad), x]).reshape(self.nb, self.L)

    def backward(self, e: np.ndarray, d: np.ndarray, s_end: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(s at the segment's start, beta on the segment) from s after its end."""
        if self.length == 0:
            return s_end, np.zeros(0)
        A, B, C = self.q.A, self.q.B, self.q.C
        E, Dv = self._blocks(e), self._blocks(d)
        S = np.zeros((self.nb, self.q.states))
        beta = np.empty((self.nb, self.L))
        for j in range(self.L - 1, -1, -1):           # every block from a zero end state
            b = S @ B + Dv[:, j]
            beta[:, j] = b
            S = S @ A + E[:, j, None] * C - b[:, None] * self.K[:, j]
            if j == self.pad:
                first = S[0].copy()
        ends = np.empty((self.nb, self.q.states))
        s = s_end
        for i in range(self.nb - 1, -1, -1):          # the true end states, block by block
            ends[i] = s
            s = (self.phi_b[i] @ s + S[i]) if i else (self.phi_first @ s + first)
        beta += np.einsum("blj,bj->bl", self.theta_b, ends)
        return s, beta.ravel()[self.pad:]

    def forward(self, beta: np.ndarray) -> np.ndarray:
        """u on the segment from beta (x = 0 at its start)."""
        if self.length == 0:
            return np.zeros(0)
        A, B = self.q.A, self.q.B
        Bt = self._blocks(beta) * self.r
        X = np.zeros((self.nb, self.q.states))
        u = np.empty((self.nb, self.L))
        for j in range(self.L):                       # every block from a zero start state
            uj = -np.einsum("bi,bi->b", self.K[:, j], X) - Bt[:, j]
            u[:, j] = uj
            X = X @ A.T + uj[:, None] * B
        starts = np.empty((self.nb, self.q.states))
        x = np.zeros(self.q.states)
        for i in range(self.nb):
            starts[i] = x
            x = self.phi_f[i] @ x + X[i]
        u += np.einsum("blj,bj->bl", self.theta_f, starts)
        return u.ravel()[self.pad:]


@dataclass(frozen=True, eq=False)
class NormOptimalGains:
    """The Riccati recursion's gains for one (model, w, N, k, tail), and the passes that use them.

    Attributes
    ----------
    realisation : LQRealisation
    weight : float
        w.
    samples : int
        N.
    hold_from : int
        k (N when the tail is ``"none"``).
    tail : str
        One of :data:`TAIL_MODES`.
    K : ndarray (steps, n)
        K_t for the samples with an input (t < k, and t = k when held).
    r_inverse : ndarray (steps,)
        1 / R_t.
    """

    realisation: LQRealisation
    weight: float
    samples: int
    hold_from: int
    tail: str
    K: np.ndarray
    r_inverse: np.ndarray

    @property
    def steps(self) -> int:
        """Samples with an input of their own (k + 1 held, k fixed, N without a hold)."""
        return self.r_inverse.size

    @cached_property
    def _head(self) -> _Segment:
        return _Segment(self.realisation, self.K, self.r_inverse, forward=True)

    @cached_property
    def _tail(self) -> _Segment:
        m = self.samples - self.steps
        return _Segment(self.realisation, np.zeros((m, self.realisation.states)), np.zeros(m), forward=False)

    def solve(self, error) -> np.ndarray:
        """du for the trial error `error` [m]: the backward (costate) and forward passes, O(N n)."""
        e = np.asarray(error, dtype=float)
        if e.shape != (self.samples,):
            raise LearningError(f"tracking error has shape {e.shape}; these gains are for {self.samples} samples")
        q, k, steps = self.realisation, self.hold_from, self.steps
        d = q.D * e
        s, beta_tail = self._tail.backward(e[steps:], d[steps:], np.zeros(q.states))
        if self.tail == "held":                       # c's costate: beta summed over the tail enters beta_k
            d = d.copy()
            d[k] += float(np.sum(beta_tail))
        _, beta = self._head.backward(e[:steps], d[:steps], s)
        du = np.zeros(self.samples)
        du[:steps] = self._head.forward(beta)
        if self.tail == "held":
            du[k + 1:] = du[k]
        return du


def _riccati(q: LQRealisation, w: float, N: int, k: int, tail: str, on_step=None):
    """K_t, 1/R_t by the backward recursion of the module docstring; on_step(t, P_t) sees every P."""
    n, A, B, C, D = q.states, q.A, q.B, q.C, q.D
    steps = k + 1 if tail == "held" else k
    K = np.zeros((steps, n))
    rinv = np.zeros(steps)
    if tail == "held":                        # the augmented tail (x, c), no input
        Aa = np.zeros((n + 1, n + 1))
        Aa[:n, :n], Aa[:n, n], Aa[n, n] = A, B, 1.0
        Ca = np.append(C, D)
        Wc = np.zeros((n + 1, n + 1))
        Wc[n, n] = w
        P = np.zeros((n + 1, n + 1))
        for t in range(N - 1, k, -1):
            P = Aa.T @ P @ Aa + np.outer(Ca, Ca) + Wc
            P = 0.5 * (P + P.T)
            if on_step is not None:
                on_step(t, P)
    else:
        P = np.zeros((n, n))
        for t in range(N - 1, steps - 1, -1):     # the fixed tail: no input
            P = A.T @ P @ A + np.outer(C, C)
            P = 0.5 * (P + P.T)
            if on_step is not None:
                on_step(t, P)
    for t in range(steps - 1, -1, -1):
        if P.shape[0] == n + 1:                   # t = k of a held tail: A_k = [A; 0], B_k = [B; 1]
            Ah = np.vstack([A, np.zeros((1, n))])
            Bh = np.append(B, 1.0)
        else:
            Ah, Bh = A, B
        PB = P @ Bh
        R = w + D * D + float(Bh @ PB)
        if not (R >= w and math.isfinite(R)):
            raise LearningError(f"the Riccati recursion lost definiteness at sample {t}: R = {R!r}, expected "
                                f">= w = {w!r}")
        Kt = (PB @ Ah + D * C) / R
        Acl = Ah - np.outer(Bh, Kt)
        Ccl = C - D * Kt
        P = Acl.T @ P @ Acl + np.outer(Ccl, Ccl) + w * np.outer(Kt, Kt)
        P = 0.5 * (P + P.T)
        K[t], rinv[t] = Kt, 1.0 / R
        if on_step is not None:
            on_step(t, P)
    return K, rinv


def norm_optimal_gains(model: DiscreteModel, weight: float, samples: int, hold_from: int | None = None, *,
                       tail: str = "held") -> NormOptimalGains:
    """The gains of the exact norm-optimal update, computed once per (model, w, N, k, tail) and cached.

    Parameters
    ----------
    model : DiscreteModel
    weight : float
        w > 0.
    samples : int
        N.
    hold_from : int or None
        k; None or k >= N: no hold (the tail mode is then ``"none"``).
    tail : {"held", "fixed"}
        What happens from k on (ignored without a hold).
    """
    if not (weight > 0 and math.isfinite(weight)):
        raise LearningError(f"weight must be a positive finite number, got {weight!r}")
    if tail not in TAIL_MODES[1:]:
        raise LearningError(f"tail {tail!r} is unknown; expected one of {TAIL_MODES[1:]}")
    N = int(samples)
    if hold_from is None or hold_from >= N:
        k, tail = N, "none"
    else:
        k = int(hold_from)
        if k < 0:
            raise LearningError(f"hold_from must be >= 0, got {hold_from!r}")
    key = (float(weight), N, k, tail)
    with _lock:
        per_model = _gains.setdefault(model, OrderedDict())
        hit = per_model.get(key)
        if hit is not None:
            per_model.move_to_end(key)
            return hit
    q = lq_realisation(model)
    with np.errstate(over="ignore", invalid="ignore"):     # an overflow is refused by the R >= w guard
        K, rinv = _riccati(q, float(weight), N, k, tail)
    gains = NormOptimalGains(q, float(weight), N, k, tail, K, rinv)
    with _lock:
        per_model[key] = gains
        while len(per_model) > _CACHE_PER_MODEL:
            per_model.popitem(last=False)
    return gains
