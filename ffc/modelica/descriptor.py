"""A linear DAE of any index (a descriptor system) reduced to the state space of its input-output map.

Models written with physical components have more "states" than dynamics: in
``Modelica.Mechanics.Translational`` a spring's elongation ``s_rel`` is
differentiated (``v_rel = der(s_rel)``) although it is fixed by the two
masses' positions, so the equations are a higher-index DAE. Modelica tools
reduce the index symbolically (Pantelides, dummy derivatives). For a linear
model the exact reduction is a matrix computation on the pencil of

    E z' = A z + B u,   y = C z + D u

(z every unknown of the model): the finite generalized eigenvalues of
(A, E) are the poles, the infinite ones are the algebraic part.
:func:`descriptor_to_state_space` separates them with an ordered QZ
decomposition (finite eigenvalues first; :func:`scipy.linalg.ordqz`),
decouples the two blocks with a generalized Sylvester equation, and returns
the finite part as (A, B, C, D) [Kailath, Linear Systems, 1980, section 5.4;
Dai, Singular Control Systems, 1989, chapter 1]. The infinite part gives the
feedthrough D; if it would give terms in s (the output depends on
derivatives of the input), the model is not proper and is refused.

Before the decomposition, rows and columns are equilibrated by powers of two
and time is scaled, so that the finite eigenvalues are of order one and the
infinite ones (beta = 0 in exact arithmetic, of order machine epsilon here)
are told apart by a wide margin.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

__all__ = ["descriptor_to_state_space", "descriptor_zeros", "FINITE_TOL"]

#: |beta| / |alpha| below this is an infinite eigenvalue (after equilibration and time scaling)
FINITE_TOL = 1e-9


def _pow2(x: np.ndarray) -> np.ndarray:
    return 2.0 ** -np.round(np.log2(np.maximum(x, 1e-300)))


def descriptor_to_state_space(E, A, B, C, D=0.0):
    """State space (A, B, C, D) [time in seconds] of the input-output map of E z' = A z + B u, y = C z + D u.

    Parameters
    ----------
    E, A : ndarray, shape (n, n)
        The pencil (E singular for a DAE).
    B : ndarray, shape (n,)
    C : ndarray, shape (n,)
    D : float

    Returns
    -------
    A1, B1, C1, D1 : ndarray
        Shapes (m, m), (m, 1), (1, m), (1, 1), m the number of finite
        eigenvalues (the dynamic order).

    Raises
    ------
    ValueError
        The pencil is singular (the equations do not determine the
        unknowns), or the output depends on derivatives of the input.
    """
    E = np.asarray(E, dtype=float)
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float).reshape(-1)
    C = np.asarray(C, dtype=float).reshape(-1)
    n = A.shape[0]
    # equilibrate: rows, then columns, of [E A] by powers of two
    r = _pow2(np.max(np.abs(np.hstack([E, A])), axis=1))
    E, A, B = E * r[:, None], A * r[:, None], B * r
    c = _pow2(np.max(np.abs(np.vstack([E, A])), axis=0))
    E, A, C = E * c[None, :], A * c[None, :], C * c      # z = diag(c) w
    # regular? det(s E - A) must not vanish identically
    s0 = np.array([0.37 + 0.91j, -1.3 + 0.2j]) * max(1.0, np.max(np.abs(A)) / max(np.max(np.abs(E)), 1e-300))
    if all(np.linalg.cond(s * E - A) > 1e13 for s in s0):
        raise ValueError("the equations do not determine the unknowns (the pencil s E - A is singular)")
    alpha, beta = sla.eigvals(A, E, homogeneous_eigvals=True)
    finite = np.abs(beta) > FINITE_TOL * np.abs(alpha)
    lam = np.abs(alpha[finite] / beta[finite])
    lam = lam[lam > 1e-8 * np.max(lam, initial=0.0)]   # leave out the poles at s = 0
    w0 = float(2.0 ** np.round(np.log2(np.exp(np.mean(np.log(lam)))))) if lam.size else 1.0
    Es = E * w0                                            # E z' = A z  ->  E w0 z'' = A z with t' = w0 t
    AA, BB, al, be, Q, Z = sla.ordqz(A, Es, sort=lambda a, b: np.abs(b) > FINITE_TOL * np.abs(a), output="real")
    m = int(np.sum(np.abs(be) > FINITE_TOL * np.abs(al)))
    if m == 0:
        raise ValueError("the model has no dynamics (every eigenvalue of the pencil is infinite)")
    Bt, Ct = Q.T @ B, C @ Z
    A11, A12, A22 = AA[:m, :m], AA[:m, m:], AA[m:, m:]
    E11, E12, E22 = BB[:m, :m], BB[:m, m:], BB[m:, m:]
    k = n - m
    if k:
        # decouple: find R, L with E11 R + L E22 = -E12 and A11 R + L A22 = -A12
        Im, Ik = np.eye(m), np.eye(k)
        M = np.block([[np.kron(Ik, E11), np.kron(E22.T, Im)], [np.kron(Ik, A11), np.kron(A22.T, Im)]])
        rhs = -np.concatenate([E12.reshape(-1, order="F"), A12.reshape(-1, order="F")])
        sol = np.linalg.solve(M, rhs)
        R = sol[: m * k].reshape((m, k), order="F")
        L = sol[m * k:].reshape((m, k), order="F")
        B1 = Bt[:m] + L @ Bt[m:]
        C2 = Ct[:m] @ R + Ct[m:]
        # infinite part: (s E22 - A22)^{-1} = -sum_j (s N)^j A22^{-1}, N = A22^{-1} E22 nilpotent
        A22i_B2 = np.linalg.solve(A22, Bt[m:])
        D1 = float(D - C2 @ A22i_B2)
        # improper terms C2 N^j A22^{-1} B2 s^j (j >= 1) must vanish: compared with |G| at s' = 1j (scaled time)
        N = np.linalg.solve(A22, E22)
        g = abs(D1) + abs(Ct[:m] @ np.linalg.solve(1j * E11 - A11, B1))
        term = A22i_B2
        for _ in range(k):
            term = N @ term
            if abs(C2 @ term) > 1e-8 * g:
                raise ValueError("the output depends on derivatives of the input (the model is not proper)")
    else:
        B1, D1 = Bt, float(D)
    # finite part in scaled time: E11 w' = A11 w + B1 u (t' = w0 t)  ->  seconds
    A1 = np.linalg.solve(E11, A11) * w0
    B1 = np.linalg.solve(E11, B1).reshape(-1, 1) * w0
    C1 = Ct[:m].reshape(1, -1)
    return A1, B1, C1, np.array([[D1]])


def descriptor_zeros(E, A, B, C, D=0.0) -> np.ndarray:
    """Finite transmission zeros [rad/s] of E z' = A z + B u, y = C z + D u.

    The finite generalized eigenvalues of the Rosenbrock pencil
    ([[A, B], [C, D]], [[E, 0], [0, 0]]), equilibrated and time-scaled as in
    :func:`descriptor_to_state_space`. Computed on the descriptor form, where
    a zero at infinity is structural (its beta is zero to rounding of the
    model's own coefficients), rather than from the reduced state space,
    whose first Markov parameters come out as rounding noise instead of zero
    and would give spurious zeros near 1e8 rad/s.
    """
    E = np.asarray(E, dtype=float)
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    P = np.zeros((n + 1, n + 1))
    P[:n, :n], P[:n, n], P[n, :n], P[n, n] = A, np.ravel(B), np.ravel(C), float(D)
    Q = np.zeros_like(P)
    Q[:n, :n] = E
    r = _pow2(np.max(np.abs(np.hstack([Q, P])), axis=1))
    P, Q = P * r[:, None], Q * r[:, None]
    c = _pow2(np.max(np.abs(np.vstack([Q, P])), axis=0))
    P, Q = P * c[None, :], Q * c[None, :]
    alpha, beta = sla.eigvals(A * 1.0, E * 1.0, homogeneous_eigvals=True)   # poles: the time scale
    finite = np.abs(beta) > FINITE_TOL * np.abs(alpha)
    lam = np.abs(alpha[finite] / beta[finite])
    lam = lam[lam > 1e-8 * np.max(lam, initial=0.0)]
    w0 = float(2.0 ** np.round(np.log2(np.exp(np.mean(np.log(lam)))))) if lam.size else 1.0
    alpha, beta = sla.eigvals(P, Q * w0, homogeneous_eigvals=True)
    finite = np.abs(beta) > FINITE_TOL * np.abs(alpha)
    return alpha[finite] / beta[finite] * w0
