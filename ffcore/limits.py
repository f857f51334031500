"""What a drive can play: limits on the command, their check, and the projection onto them.

A drive accepts a position command table only within its limits: the largest
|u| (``u_max_m`` [m]), the slew |u_k - u_{k-1}| / dt (``du_max_m_s`` [m/s])
and the acceleration |u_k - 2 u_{k-1} + u_{k-2}| / dt^2 (``d2u_max_m_s2``
[m/s^2]), the command preceded by rest (u_{-1} = u_{-2} = 0), the same
finite differences :func:`ffcore.metrics.peak_rates` takes of the output and
the LP of :mod:`ffcore.optimal` constrains.

Every design and every learning update goes through :func:`enforce`:

* ``mode="refuse"``: a command beyond a limit is an error naming the sample,
  the value and the limit (:class:`LimitError`);
* ``mode="project"``: the command is replaced by the nearest command within
  the limits (Euclidean projection onto the closed convex set C they define,
  optionally with samples held fixed), and the result says how far it moved.

**The projection** min ||v - u||^2 over C is a convex quadratic program with
the box, slew and acceleration rows |M v| <= h (M = [I; D1; D2], banded). It
is solved by Mehrotra's primal-dual interior-point method (Nocedal and
Wright, "Numerical Optimization", 2nd ed., Sec. 16.6): 20-40 Newton steps,
each one banded Cholesky solve of I + M^T W M (bandwidth 2), so O(N) per step
and nothing N x N is formed; the held samples are eliminated. Dykstra's
alternating projections (closed-form projections onto the box and onto slabs
of non-overlapping windows) converge to the same point but take tens of
thousands of sweeps when many acceleration rows are active (measured: not
converged after 20000 sweeps on the paper's aci command at 6000 m/s^2).
Why a projected learning update stays convergent: ``docs/design/limits.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import FFCoreError
from .spec import LIMIT_MODES, LIMITS, MOVE_WARNING_FACTOR

__all__ = ["DriveLimits", "CommandPeaks", "LimitError", "Enforced", "command_peaks", "violation", "project",
           "enforce", "move_warning", "NO_LIMITS"]


class LimitError(FFCoreError, ValueError):
    """A command is beyond the drive's limits (``refuse``), or no command within them exists."""


@dataclass(frozen=True)
class DriveLimits:
    """The drive's limits on the command, SI units; None: no limit.

    Attributes
    ----------
    u_max_m : float or None
        Largest |u| [m].
    du_max_m_s : float or None
        Largest slew |u_k - u_{k-1}| / dt [m/s].
    d2u_max_m_s2 : float or None
        Largest acceleration |u_k - 2 u_{k-1} + u_{k-2}| / dt^2 [m/s^2].
    mode : {"refuse", "project"}
        What :func:`enforce` does with a command beyond them.

    Examples
    --------
    >>> DriveLimits(u_max_m=1e-3).active
    True
    >>> DriveLimits(du_max_m_s=0.0)
    Traceback (most recent call last):
    ...
    ffcore.limits.LimitError: du_max_m_s = 0.0 must be a positive finite number [m/s] or None (no limit)
    """

    u_max_m: float | None = None
    du_max_m_s: float | None = None
    d2u_max_m_s2: float | None = None
    mode: str = "refuse"

    def __post_init__(self):
        for q in LIMITS:
            v = getattr(self, q.name)
            if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)
                                  or v <= 0):
                raise LimitError(f"{q.name} = {v!r} must be a positive finite number [{q.unit.replace('s2', 's^2')}]"
                                 " or None (no limit)")
        if self.mode not in LIMIT_MODES:
            raise LimitError(f"limits mode {self.mode!r} is unknown; expected one of {LIMIT_MODES}")

    @property
    def active(self) -> bool:
        """True when any limit is set."""
        return any(getattr(self, q.name) is not None for q in LIMITS)

    def to_json(self) -> dict:
        """``{u_max_m, du_max_m_s, d2u_max_m_s2, mode}`` (None for a limit not set)."""
        return {**{q.name: getattr(self, q.name) for q in LIMITS}, "mode": self.mode}

    @classmethod
    def from_fmu(cls, u_max: float, du_max: float, d2u_max: float, mode: str) -> "DriveLimits":
        """From FMU parameters, where 0 means no limit."""
        return cls(float(u_max) or None, float(du_max) or None, float(d2u_max) or None, str(mode))


#: no limit at all
NO_LIMITS = DriveLimits()


@dataclass(frozen=True)
class CommandPeaks:
    """Peak |u| [m], slew [m/s] and acceleration [m/s^2] of a command (from rest), and where."""

    max_abs_m: float
    max_slew_m_s: float
    max_accel_m_s2: float
    at_abs: int
    at_slew: int
    at_accel: int

    def to_json(self) -> dict:
        return {"max_abs_command_m": self.max_abs_m, "max_command_slew_m_s": self.max_slew_m_s,
                "max_command_accel_m_s2": self.max_accel_m_s2}


def _diffs(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First and second differences of u preceded by rest (same length as u)."""
    p = np.concatenate([[0.0, 0.0], u])
    return np.diff(p)[1:], np.diff(p, 2)


def command_peaks(u, dt: float) -> CommandPeaks:
    """Peak |u|, slew and acceleration of `u` [m] on the grid `dt` [s], from rest.

    >>> p = command_peaks([0.0, 1e-6, 3e-6, 3e-6], 1e-5)
    >>> round(p.max_slew_m_s, 6), round(p.max_accel_m_s2, 3), p.at_accel
    (0.2, 20000.0, 3)
    """
    u = _check_command(u)
    if not (dt > 0 and math.isfinite(dt)):
        raise LimitError(f"dt must be a positive finite number [s], got {dt!r}")
    d1, d2 = _diffs(u)
    i, j, k = int(np.argmax(np.abs(u))), int(np.argmax(np.abs(d1))), int(np.argmax(np.abs(d2)))
    return CommandPeaks(float(abs(u[i])), float(abs(d1[j]) / dt), float(abs(d2[k]) / dt**2), i, j, k)


def _check_command(u) -> np.ndarray:
    u = np.asarray(u, dtype=float)
    if u.ndim != 1 or u.size == 0:
        raise LimitError(f"a command must be a non-empty 1-D record, got shape {u.shape}")
    if not np.all(np.isfinite(u)):
        k = int(np.flatnonzero(~np.isfinite(u))[0])
        raise LimitError(f"the command has a non-finite value {float(u[k])!r} at sample {k}")
    return u


def _bounds(limits: DriveLimits, dt: float) -> tuple[float, float, float]:
    """The limits per sample: |u| <= U, |D1 u| <= S, |D2 u| <= A (inf: none)."""
    inf = math.inf
    return (inf if limits.u_max_m is None else limits.u_max_m,
            inf if limits.du_max_m_s is None else limits.du_max_m_s * dt,
            inf if limits.d2u_max_m_s2 is None else limits.d2u_max_m_s2 * dt * dt)


def violation(u, dt: float, limits: DriveLimits, *, rtol: float = 1e-9) -> str | None:
    """None when `u` is within `limits` (to `rtol` of each limit), else what is violated first, by how much.

    >>> violation([0.0, 2e-3], 1e-5, DriveLimits(u_max_m=1e-3))
    'sample 1: |u| = 0.002 m exceeds u_max_m = 0.001 m'
    """
    u = _check_command(u)
    U, S, A = _bounds(limits, dt)
    d1, d2 = _diffs(u)
    found = []
    for values, bound, scale, name, what, unit in ((np.abs(u), U, 1.0, "u_max_m", "|u|", "m"),
                                                   (np.abs(d1), S, dt, "du_max_m_s", "slew", "m/s"),
                                                   (np.abs(d2), A, dt * dt, "d2u_max_m_s2", "acceleration", "m/s^2")):
        if math.isfinite(bound):
            bad = np.flatnonzero(values > bound * (1 + rtol))
            if bad.size:
                k = int(bad[0])
                found.append((k, f"sample {k}: {what} = {values[k] / scale:.6g} {unit} exceeds {name} = "
                                 f"{bound / scale:.6g} {unit}"))
    return min(found)[1] if found else None


def project(u, dt: float, limits: DriveLimits, *, fixed_from: int | None = None, fixed_value: float | None = None,
            tol: float = 1e-11, max_iterations: int = 200) -> np.ndarray:
    """The Euclidean projection of `u` onto the commands within `limits`, the tail held fixed.

    Parameters
    ----------
    u : array_like
        The command [m], preceded by rest.
    dt : float
        Its sample period [s].
    limits : DriveLimits
    fixed_from, fixed_value : int and float, optional
        Samples k >= `fixed_from` are held at `fixed_value` [m] (the final value
        the command must keep; see :mod:`ffcore.holds`).
    tol : float
        Residuals and complementarity of the interior-point iteration at which it
        stops (in units of the command's scale and of each limit).
    max_iterations : int

    Returns
    -------
    ndarray
        argmin ||v - u||_2 over the closed convex set C of commands within the
        limits (and the fixed tail).

    Raises
    ------
    LimitError
        No command satisfies the limits and the fixed tail (the iteration does
        not reach a point of C), naming the constraint left violated.

    Examples
    --------
    >>> v = project([0.0, 0.0, 4.0, 0.0], 1.0, DriveLimits(du_max_m_s=1.0))
    >>> np.round(v, 6).tolist()
    [0.0, 1.0, 2.0, 1.0]
    """
    u = _check_command(u)
    n = u.size
    f = n if fixed_from is None or fixed_from >= n else int(fixed_from)
    if f < n and (fixed_value is None or not math.isfinite(fixed_value)):
        raise LimitError(f"fixed_value must be a finite number [m] with fixed_from, got {fixed_value!r}")
    if f < 0:
        raise LimitError(f"fixed_from = {fixed_from!r} must be >= 0")
    c = 0.0 if f == n else float(fixed_value)
    M, b, h = _rows(n, f, c, *_bounds(limits, dt))
    out = np.full(n, c)
    if M is None:
        out[:f] = u[:f]
        return out
    empty = np.diff(M.indptr) == 0
    if np.any(np.abs(b[empty]) > h[empty] * (1 + 1e-9)) or f == 0:
        v = out.copy()
        v[:f] = u[:f]
        why = violation(v, dt, limits)
        if why is not None:
            raise LimitError(f"the held final value {c:.6g} m (samples {f} on) cannot be reached within the limits "
                             f"{_text(limits)}: {why}")
        return v
    scale = max(float(np.max(np.abs(u))), abs(c), 1e-300)
    x = _ipm(M, b / scale, h / scale, u[:f] / scale, tol, max_iterations)
    out[:f] = x * scale
    why = violation(out, dt, limits)
    if why is not None:
        held = f", with samples from {f} held at {c:.6g} m" if f < n else ""
        raise LimitError(f"no command within the limits {_text(limits)}{held} exists, or none was found in "
                         f"{max_iterations} interior-point iterations ({why}): the limits are too tight for this move")
    return out


def _rows(n: int, f: int, c: float, U: float, S: float, A: float):
    """Constraint rows on the free samples 0..f-1: |M x + b| <= h (samples >= f held at c, before 0 at rest)."""
    import scipy.sparse as sp

    blocks, bounds = [], []
    if math.isfinite(U):
        blocks.append(sp.eye_array(n, format="csr"))
        bounds.append(np.full(n, U))
    if math.isfinite(S):
        blocks.append(sp.eye_array(n, format="csr") - sp.eye_array(n, k=-1, format="csr"))
        bounds.append(np.full(n, S))
    if math.isfinite(A):
        blocks.append(sp.diags_array([np.ones(n), -2.0 * np.ones(n - 1), np.ones(n - 2)], offsets=[0, -1, -2],
                                     shape=(n, n), format="csr"))
        bounds.append(np.full(n, A))
    if not blocks:
        return None, None, None
    full = sp.vstack(blocks, format="csc")
    h = np.concatenate(bounds)
    b = full[:, f:] @ np.full(n - f, c) if f < n else np.zeros(full.shape[0])
    M = full[:, :f].tocsr()
    return M, np.asarray(b, dtype=float), h


def _ipm(M, b: np.ndarray, h: np.ndarray, q: np.ndarray, tol: float, max_iterations: int) -> np.ndarray:
    """min 1/2 ||x - q||^2 s.t. -h <= M x + b <= h: Mehrotra's primal-dual interior-point method.

    Rows are scaled to |row| <= 1; the Newton matrix I + M^T W M is banded
    (M has bandwidth 2), so every step is one banded Cholesky solve, O(N).
    Accurate to about 1e-7 of the command's scale (the central path's last
    steps; 0.05 nm on a 500 um move).
    """
    import scipy.sparse as sp

    keep = np.diff(M.indptr) > 0
    M, b, h = M[keep], b[keep], h[keep]
    Ms = sp.diags_array(1.0 / h) @ M
    bs = b / h
    G = sp.vstack([Ms, -Ms], format="csr")
    hh = np.concatenate([1.0 - bs, 1.0 + bs])
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        return _mehrotra(G, hh, q, tol, max_iterations)


def _mehrotra(G, hh: np.ndarray, q: np.ndarray, tol: float, max_iterations: int) -> np.ndarray:
    import scipy.linalg as sla
    import scipy.sparse as sp

    GT = G.T.tocsr()
    nf = q.size
    x = q.copy()
    s = np.maximum(hh - G @ x, 1.0)
    z = np.ones(hh.size)
    band = 2
    for _ in range(max_iterations):
        rd = x - q + GT @ z
        rp = G @ x + s - hh
        mu = float(s @ z) / s.size
        if max(float(np.max(np.abs(rd))), float(np.max(np.abs(rp)))) <= tol and mu <= tol * 1e-3:
            break
        w = z / s
        H = (sp.eye_array(nf) + GT @ sp.diags_array(w) @ G).todia()
        ab = np.zeros((band + 1, nf))
        for off, diag in zip(H.offsets, H.data):
            if 0 <= off <= band:
                ab[band - off, off:] = diag[off:]
        try:
            chol = sla.cholesky_banded(ab, lower=False, check_finite=False)
        except np.linalg.LinAlgError:  # W so large that rounding ends positive definiteness: as accurate as it gets
            break

        def newton(rc):
            dx = sla.cho_solve_banded((chol, False), -rd - GT @ ((rc + z * rp) / s), check_finite=False)
            dz = (rc + z * rp) / s + w * (G @ dx)
            ds = -rp - G @ dx
            return dx, ds, dz

        dx, ds, dz = newton(-s * z)
        a_aff = min(_step(s, ds), _step(z, dz))
        mu_aff = float((s + a_aff * ds) @ (z + a_aff * dz)) / s.size
        sigma = (mu_aff / mu) ** 3 if mu > 0 else 0.0
        dx, ds, dz = newton(-s * z + sigma * mu - ds * dz)
        a = min(1.0, 0.99 * min(_step(s, ds), _step(z, dz)))
        xn, sn, zn = x + a * dx, s + a * ds, z + a * dz
        if not (np.all(np.isfinite(xn)) and np.all(np.isfinite(zn)) and np.all(sn > 0) and np.all(zn > 0)):
            break  # diverging: the constraints admit no point (the caller reports the violation left)
        x, s, z = xn, sn, zn
    return x


def _step(v: np.ndarray, dv: np.ndarray) -> float:
    """Largest step in (0, 1/0.99] keeping v + a dv >= 0."""
    neg = dv < 0
    if not np.any(neg):
        return 1.0 / 0.99
    return float(min(1.0 / 0.99, np.min(v[neg] / -dv[neg])))


def _text(limits: DriveLimits) -> str:
    parts = [f"{q.name} = {getattr(limits, q.name):g}" for q in LIMITS if getattr(limits, q.name) is not None]
    return "(" + ", ".join(parts) + ")" if parts else "(none)"


@dataclass(frozen=True)
class Enforced:
    """A command after :func:`enforce`.

    Attributes
    ----------
    command : ndarray
        Within the limits [m].
    projected : bool
        True when the projection changed it.
    moved_m : float
        max |projected - original| [m] (0 when not projected).
    peaks : CommandPeaks
        Of the command returned.
    warning : str
        What the projection did ("" when nothing).
    """

    command: np.ndarray
    projected: bool
    moved_m: float
    peaks: CommandPeaks
    warning: str = ""


def enforce(u, dt: float, limits: DriveLimits, *, what: str = "the command", fixed_from: int | None = None,
            fixed_value: float | None = None) -> Enforced:
    """`u` checked against `limits`: refused (:class:`LimitError`) or projected onto them, by ``limits.mode``.

    `what` names the command in messages ("the aci design", "the trial 3 update").
    `fixed_from`, `fixed_value`: samples the projection keeps (see :func:`project`).
    """
    u = _check_command(u)
    bad = violation(u, dt, limits) if limits.active else None
    if bad is None:
        return Enforced(u, False, 0.0, command_peaks(u, dt))
    if limits.mode == "refuse":
        raise LimitError(f"{what} is beyond the drive's limits: {bad} (--limits project projects it onto them)")
    v = project(u, dt, limits, fixed_from=fixed_from, fixed_value=fixed_value)
    moved = float(np.max(np.abs(v - u)))
    return Enforced(v, True, moved, command_peaks(v, dt),
                    f"{what} was projected onto the drive's limits {_text(limits)} ({bad} before; "
                    f"moved by at most {moved * 1e6:.4g} um)")


def move_warning(peaks: CommandPeaks, length_m: float, *, what: str = "the command") -> str:
    """A warning when peak |u| exceeds :data:`~ffcore.spec.MOVE_WARNING_FACTOR` times the move, else ""."""
    if peaks.max_abs_m > MOVE_WARNING_FACTOR * abs(length_m):
        return (f"{what} peaks at |u| = {peaks.max_abs_m * 1e6:.4g} um at sample {peaks.at_abs}, "
                f"{peaks.max_abs_m / abs(length_m):.3g} x the {abs(length_m) * 1e6:.4g} um move: a drive may not "
                f"play it (set --u-max, --du-max, --d2u-max and --limits)")
    return ""
