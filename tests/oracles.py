"""Independent computations the tests compare ffcore against (test oracles only, never ffcore's code paths).

* :func:`table_i_zoh` / :func:`table_i_dlsim`: the paper's stage from the Table I literals of conftest,
  realised by scipy (``zpk2ss`` in scaled time s' = s / 1e4, where the polynomial coefficients span
  2e5, not 1e48), discretized by ``scipy.signal.cont2discrete`` and simulated by ``dlsim``. Agrees
  with ffcore's SOS simulation to about 1e-15 m on the paper's move.
* :func:`settle_index`: the settling rule written out: the first sample after which
  |y - target| < epsilon for every later sample, counted from the command's first applied
  (non-zero) sample.
* :data:`LOUD_MODEL`, :func:`loud_step`, :func:`loud_dlsim`: a stage whose output leaves the float range while
  its state does not (gain 1e20 on two poles): the unit-step response in closed form, and the response to
  any command by scipy's dlsim of a realisation written out here (companion form, coefficients up to 4e8).
* :func:`dense_algorithm_1`: Algorithm 1 (du = -alpha G^T e, the correction held from `hold_from`) with
  the dense lifted matrix of the dlsim impulse response instead of ffcore's time-reversed SOS filter.
"""

from __future__ import annotations

import numpy as np
import scipy.signal as sig
from scipy.integrate import solve_ivp

from conftest import TABLE_I_DC, table_i_roots

__all__ = ["table_i_zoh", "table_i_dlsim", "table_i_lifted", "table_i_hinf_norm", "first_applied_index", "settle_index",
           "total_variation",
           "hold_map", "dense_algorithm_1", "dense_norm_optimal", "OracleTrial", "stage_ivp",
           "stage_linear_part", "stage_friction_force", "LOUD_POLES", "LOUD_GAIN", "LOUD_MODEL", "loud_step",
           "loud_dlsim"]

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
    """The first sample of command `u` that is applied: |u_k| > 1e-15 max|u| (0 for an all-zero command)."""
    u = np.abs(np.asarray(u, dtype=float))
    nz = np.flatnonzero(u > 1e-15 * u.max()) if u.size and u.max() > 0 else []
    return int(nz[0]) if len(nz) else 0


def total_variation(u) -> float:
    """sum |u_k - u_{k-1}| from rest (u_{-1} = 0): the settling LP's polish objective, on the command itself."""
    return float(np.sum(np.abs(np.diff(np.concatenate([[0.0], np.asarray(u, dtype=float)])))))


def settle_index(y, target: float, epsilon: float, *, start: int = 0) -> int | None:
    """Samples from `start` (the command's first applied sample: :func:`first_applied_index`) to the first sample
    after which |y - target| < epsilon holds to the end of the record `y` (at rest before sample 0); None when
    the last sample is outside the band."""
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


def hold_map(n: int, hold_from: int | None) -> np.ndarray:
    """P = [I, 1/sqrt(m)]: orthonormal columns; a correction P v is held constant from `hold_from` on."""
    if hold_from is None:
        return np.eye(n)
    P = np.zeros((n, hold_from + 1))
    P[:hold_from, :hold_from] = np.eye(hold_from)
    P[hold_from:, hold_from] = 1.0 / np.sqrt(n - hold_from)
    return P


def dense_algorithm_1(plant, T: np.ndarray, u0, reference, *, alpha: float, hold_from: int | None,
                      trials: int) -> list[OracleTrial]:
    """Trials 0..`trials` of eq. (8) with the dense lifted matrix `T`: u+ = u - alpha P P^T T^T (y - y*),
    P the hold map (the correction's samples from `hold_from` on replaced by their mean).
    `plant(u, trial)` plays one trial."""
    P = hold_map(len(u0), hold_from)
    u = np.array(u0, dtype=float)
    out = []
    for j in range(trials + 1):
        rec = OracleTrial(u.copy(), np.asarray(plant(u, j), dtype=float), reference)
        out.append(rec)
        u = u - alpha * (P @ (P.T @ (T.T @ rec.error)))
    return out


def dense_norm_optimal(plant, T: np.ndarray, u0, reference, *, weight: float, hold_from: int | None,
                       trials: int) -> list[OracleTrial]:
    """Trials 0..`trials` of norm-optimal ILC by a dense solve: u+ = u + P v,
    v = argmin ||e + T P v||^2 + w ||v||^2 = -(P^T T^T T P + w I)^-1 P^T T^T e."""
    P = hold_map(len(u0), hold_from)
    A = T @ P
    M = A.T @ A + weight * np.eye(P.shape[1])
    u = np.array(u0, dtype=float)
    out = []
    for j in range(trials + 1):
        rec = OracleTrial(u.copy(), np.asarray(plant(u, j), dtype=float), reference)
        out.append(rec)
        u = u + P @ np.linalg.solve(M, -(A.T @ rec.error))
    return out


# ---------------------------------------------------------------------------------------------- the stage
def stage_friction_force(v, p) -> float:
    """The friction law of docs/design/plant.md written out: (F_c + F_s exp(-(v/v_s)^2)) tanh(v/v_c) + b v [N]."""
    return ((p["coulomb_n"] + p["stribeck_n"] * np.exp(-(v / p["stribeck_velocity_m_s"]) ** 2))
            * np.tanh(v / p["stick_velocity_m_s"]) + p["viscous_n_s_m"] * v)


def stage_linear_part(p) -> tuple:
    """Table I with the plant's mismatch, realised by scipy in scaled time s' = s / 1e4: (A, B, C, D).

    The pole pair nearest 6.944 kHz moved to wn (1 + mode_frequency_shift) with its damping ratio times
    mode_damping_scale; the gain fixed so that G(0) = 0.9665 (1 + dc_gain_error)."""
    poles, zeros = table_i_roots()
    upper = np.flatnonzero(poles.imag > 0)
    i = upper[np.argmin(np.abs(np.abs(poles[upper]) / (2 * np.pi) - 6944.0))]
    wn = abs(poles[i]) * (1 + p["mode_frequency_shift"])
    zeta = -poles[i].real / abs(poles[i]) * p["mode_damping_scale"]
    new = complex(-zeta * wn, wn * np.sqrt(1 - zeta**2))
    j = int(np.flatnonzero(np.isclose(poles, np.conj(poles[i])))[0])
    poles = poles.copy()
    poles[i], poles[j] = new, np.conj(new)
    ps, zs = poles / _W0, zeros / _W0
    k = TABLE_I_DC * (1 + p["dc_gain_error"]) / np.real(np.prod(-zs) / np.prod(-ps))
    return sig.zpk2ss(zs, ps, k)


def stage_ivp(u, dt: float, p, *, rtol: float = 1e-12) -> tuple[np.ndarray, np.ndarray]:
    """Position and velocity at t_k = k dt of the built-in stage for the command `u` held over each period,
    by scipy's solve_ivp (DOP853), not by ffcore's plant. `p` maps the PlantParams names to values.

        y = G_p u(t - input_delay_s) + x_f,   m x_f'' + c x_f' + k x_f = -F(v),   v = y'

    with the friction force held over sub-steps t in [j h, (j + 1) h), h = substep_s, evaluated at t = j h
    from the velocity with the input in force just after it (the stage's documented discretisation of the
    force; everything else is integrated as the ODE it is). Between consecutive breakpoints (the sub-step
    grid and the delayed input's switching times) the right-hand side is smooth, and each piece is one
    solve_ivp call."""
    A, B, C, D = stage_linear_part(p)
    A, B, C = A * _W0, B.ravel() * _W0, C.ravel()          # time in seconds
    D = float(np.asarray(D).ravel()[0])
    wn = 2 * np.pi * p["servo_bandwidth_hz"]
    mass = p["servo_stiffness_n_m"] / wn**2
    damp = 2 * p["servo_damping"] * wn
    n_lin, h, tau = A.shape[0], p["substep_s"], p["input_delay_s"]
    u = np.asarray(u, dtype=float)
    t_end = u.size * dt
    switches = np.arange(u.size) * dt + tau                      # u[k] is in force from k dt + tau
    grid = np.arange(0.0, t_end + h / 2, h)
    samples = np.arange(u.size) * dt
    points = np.unique(np.round(np.concatenate([grid, switches[switches < t_end], samples, [t_end]]) / 1e-15)
                       ) * 1e-15
    friction = any(p[g] > 0 for g in ("coulomb_n", "stribeck_n", "viscous_n_s_m"))

    def u_at(t):       # the delayed command in force at t (just after t)
        k = int(np.searchsorted(switches, t + 1e-15, side="right")) - 1
        return 0.0 if k < 0 else u[k]

    x = np.zeros(n_lin + 2)
    force = 0.0
    y, v = np.empty(u.size), np.empty(u.size)
    next_grid = 0
    for a, b in zip(points[:-1], points[1:]):
        un = u_at(a)
        lin_rate = C @ (A @ x[:n_lin] + B * un)
        if next_grid < grid.size and abs(a - grid[next_grid]) < 1e-15:
            if friction:
                force = stage_friction_force(lin_rate + x[n_lin + 1], p)
            next_grid += 1
        k = int(round(a / dt))
        if abs(a - k * dt) < 1e-15 and k < u.size:     # the sample: before u[k] acts
            before = u_at(a - 1e-15)
            y[k] = C @ x[:n_lin] + D * before + x[n_lin]
            v[k] = C @ (A @ x[:n_lin] + B * before) + x[n_lin + 1]

        def rhs(_t, s, un=un, force=force):
            ds = np.empty_like(s)
            ds[:n_lin] = A @ s[:n_lin] + B * un
            ds[n_lin] = s[n_lin + 1]
            ds[n_lin + 1] = -damp * s[n_lin + 1] - wn**2 * s[n_lin] - force / mass
            return ds

        sol = solve_ivp(rhs, (a, b), x, method="DOP853", rtol=rtol, atol=1e-14 * max(np.max(np.abs(u)), 1e-300))
        x = sol.y[:, -1]
    return y, v


# ---------------------------------------------------------------------------------------------- a loud stage
#: k / ((s + a)^2 + w^2) with a = 3000, w = 20000 [rad/s] and k = 1e20 [1/s^2]: DC gain k / (a^2 + w^2) = 2.4e11
LOUD_POLES = (complex(-3000.0, 20000.0), complex(-3000.0, -20000.0))
LOUD_GAIN = 1e20
#: the same as an ffcore model file
LOUD_MODEL = {"schema": "ffcore.model/1", "name": "loud-stage", "zeros_rad_s": [],
              "poles_rad_s": [{"re": p.real, "im": p.imag} for p in LOUD_POLES],
              "dc_gain": LOUD_GAIN / abs(LOUD_POLES[0]) ** 2}


def loud_step(t) -> np.ndarray:
    """Unit-step response of the loud stage at times `t` [s], in closed form:
    k / (a^2 + w^2) (1 - exp(-a t) (cos w t + a / w sin w t))."""
    a, w = -LOUD_POLES[0].real, LOUD_POLES[0].imag
    t = np.asarray(t, dtype=float)
    return LOUD_GAIN / (a * a + w * w) * (1 - np.exp(-a * t) * (np.cos(w * t) + a / w * np.sin(w * t)))


def loud_dlsim(u, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(position, velocity) at t_k = k dt of the loud stage for the command `u` held over each period (at rest
    before u[0]), by scipy's dlsim of the ZOH of x' = A x + B u, y = C x in companion form; the velocity is
    C x' = C A x (C B = 0: two poles, no zero)."""
    a, w = -LOUD_POLES[0].real, LOUD_POLES[0].imag
    A = np.array([[0.0, 1.0], [-(a * a + w * w), -2 * a]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[LOUD_GAIN, 0.0]])
    Cv = np.vstack([C, C @ A])
    Ad, Bd, Cd, Dd, _ = sig.cont2discrete((A, B, Cv, np.zeros((2, 1))), dt, method="zoh")
    _, y, _ = sig.dlsim((Ad, Bd, Cd, Dd, dt), np.asarray(u, dtype=float))
    return y[:, 0], y[:, 1]
