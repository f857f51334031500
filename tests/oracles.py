"""Independent computations the tests compare ffcore against (test oracles only, never ffcore's code paths).

* :func:`table_i_zoh` / :func:`table_i_dlsim`: the paper's stage from the Table I literals of conftest,
  realised by scipy (``zpk2ss`` in scaled time s' = s / 1e4, where the polynomial coefficients span
  2e5, not 1e48), discretized by ``scipy.signal.cont2discrete`` and simulated by ``dlsim``. Agrees
  with ffcore's SOS simulation to about 1e-15 m on the paper's move.
* :func:`settle_index`: the settling rule written out: the first sample after which
  |y - target| < epsilon for every later sample, counted from the command's first applied
  (non-zero) sample.
* :func:`dense_algorithm_1`: Algorithm 1 (du = -alpha G^T e, the correction held from `hold_from`) with
  the dense lifted matrix of the dlsim impulse response instead of ffcore's time-reversed SOS filter.
"""

from __future__ import annotations

import numpy as np
import scipy.signal as sig

from conftest import TABLE_I_DC, table_i_roots

__all__ = ["table_i_zoh", "table_i_dlsim", "table_i_lifted", "table_i_hinf_norm", "settle_index",
           "first_applied_index", "dense_algorithm_1", "OracleTrial"]

_W0 = 1e4   # time scale [rad/s]


def table_i_zoh(dt: float):
    """(Ad, Bd, Cd, Dd) of the ZOH of Table I at period `dt` [s], by scipy (scaled time, dt' = dt * 1e4)."""
    poles, zeros = table_i_roots()
    ps, zs = poles / _W0, zeros / _W0
    k = TABLE_I_DC / np.real(np.prod(-zs) / np.prod(-ps))
    A, B, C, D = sig.zpk2ss(zs, ps, k)
    Ad, Bd, Cd, Dd, _ = sig.cont2discrete((A, B, C, D), dt * _W0, method="zoh")
    return Ad, Bd, Cd, Dd


def table_i_dlsim(u, dt: float) -> np.ndarray:
    """Output of Table I's ZOH model for the command `u` (at rest before u[0]), by scipy's dlsim."""
    _, y, _ = sig.dlsim((*table_i_zoh(dt), dt), np.asarray(u, dtype=float))
    return y.ravel()


def table_i_lifted(n: int, dt: float) -> np.ndarray:
    """Dense lower-triangular Toeplitz matrix of the first `n` impulse-response samples (dlsim)."""
    impulse = np.zeros(n)
    impulse[0] = 1.0
    h = table_i_dlsim(impulse, dt)
    T = np.zeros((n, n))
    for k in range(n):
        T[k:, k] = h[: n - k]
    return T


def table_i_hinf_norm(dt: float, n_grid: int = 200_000) -> float:
    """max |G(e^jw)| of the ZOH model on a fine grid (C (zI - A)^-1 B + D by the eigenvectors of A)."""
    Ad, Bd, Cd, Dd = table_i_zoh(dt)
    lam, V = np.linalg.eig(Ad)
    cv, vb = Cd.ravel() @ V, np.linalg.solve(V, Bd.ravel())
    z = np.exp(1j * np.linspace(0.0, np.pi, n_grid))
    h = (cv * vb / (z[:, None] - lam[None, :])).sum(axis=1) + Dd.item()
    return float(np.max(np.abs(h)))


def first_applied_index(u) -> int:
    """The first sample of command `u` that is not zero (0 for an all-zero command)."""
    nz = np.flatnonzero(np.asarray(u, dtype=float) != 0.0)
    return int(nz[0]) if nz.size else 0


def settle_index(y, target: float, epsilon: float, *, start: int = 0) -> int | None:
    """Samples from `start` to the first sample after which |y - target| < epsilon holds to the end;
    None when the last sample is outside the band."""
    outside = np.flatnonzero(np.abs(np.asarray(y, dtype=float) - target) >= epsilon)
    if outside.size == 0:
        return 0
    if outside[-1] == len(y) - 1:
        return None
    return max(int(outside[-1]) + 1, start) - start


class OracleTrial:
    """One trial of :func:`dense_algorithm_1`: the command played, the output, y - y*."""

    def __init__(self, command, output, reference):
        self.command = command
        self.output = output
        self.error = output - reference
        self.max_abs_error_m = float(np.max(np.abs(self.error)))
        self.error_norm = float(np.linalg.norm(self.error))


def dense_algorithm_1(plant, T: np.ndarray, u0, reference, *, alpha: float, hold_from: int | None,
                      trials: int) -> list[OracleTrial]:
    """Trials 0..`trials` of eq. (8) with the dense lifted matrix `T`: u+ = u - alpha P P^T T^T (y - y*),
    P = [I, 1/sqrt(m)] the orthonormal hold map (the correction's samples from `hold_from` on replaced by
    their mean). `plant(u, trial)` plays one trial."""
    n = len(u0)
    P = np.eye(n) if hold_from is None else np.zeros((n, hold_from + 1))
    if hold_from is not None:
        P[:hold_from, :hold_from] = np.eye(hold_from)
        P[hold_from:, hold_from] = 1.0 / np.sqrt(n - hold_from)
    u = np.array(u0, dtype=float)
    out = []
    for j in range(trials + 1):
        rec = OracleTrial(u.copy(), np.asarray(plant(u, j), dtype=float), reference)
        out.append(rec)
        u = u - alpha * (P @ (P.T @ (T.T @ rec.error)))
    return out
