"""Point-to-point motion profiles under velocity, acceleration and jerk limits.

Three time-optimal rest-to-rest profiles, each evaluated exactly (closed form,
piecewise polynomial or sinusoid) and sampled at the controller rate:

``trapezoid``
    Bang-bang acceleration (trapezoidal velocity); a triangle when v_max is not
    reached. Duration 2 sqrt(L / a) for the triangle: 0.8245 ms for 500 um at
    300 g (2942 m/s^2), 0.7636 ms at 3430 m/s^2.
``halfsine``
    Half-sine acceleration pulses a(t) = a_max sin(pi t / T_a), the paper's
    smoother profile (Section III). Without cruise, L = 2 a T_a^2 / pi:
    1.033 ms for 500 um at 300 g.
``scurve``
    Jerk-limited seven-segment profile (piecewise-constant jerk).

A fourth kind, ``custom``, wraps a user's sampled position record and checks
it against its limits by finite differences.

Every profile can be stretched to a longer `duration_s` (lower cruise
velocity); asking for a duration shorter than the limits allow raises
:class:`~ffcore.errors.ProfileError`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from .errors import ProfileError
from .spec import MAX_MOVE_SAMPLES, MIN_MOVE_SAMPLES, PROFILE_KINDS
from .units import STANDARD_GRAVITY

__all__ = ["Profile", "SampledProfile", "make_profile", "custom_profile", "check_sampling", "PROFILE_KINDS",
           "STANDARD_GRAVITY"]



@dataclass(frozen=True)
class SampledProfile:
    """A profile sampled at t_k = k dt, k = 0..N-1 (held at the end value after the move).

    Attributes
    ----------
    dt : float
        [s]
    position, velocity, acceleration : ndarray
        [m], [m/s], [m/s^2]
    """

    dt: float
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray

    @property
    def time(self) -> np.ndarray:
        return np.arange(self.position.size) * self.dt


@dataclass(frozen=True)
class Profile:
    """A rest-to-rest move of `length_m` under limits.

    Attributes
    ----------
    kind : str
    length_m : float
        Signed move length [m].
    v_max, a_max : float
        Limits [m/s], [m/s^2].
    j_max : float or None
        Jerk limit [m/s^3] (``scurve`` only).
    duration_s : float
        Time from start to rest at the target [s].
    peak_velocity, peak_acceleration : float
        Magnitudes reached [m/s], [m/s^2].
    """

    kind: str
    length_m: float
    v_max: float
    a_max: float
    j_max: float | None
    duration_s: float
    peak_velocity: float
    peak_acceleration: float
    _segments: tuple = ()
    _samples: tuple | None = None  # (dt, position) for custom profiles

    # ------------------------------------------------------------------ evaluation
    def evaluate(self, t_s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Exact position, velocity and acceleration at times `t_s` [s] (t < 0: at rest)."""
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        sign = math.copysign(1.0, self.length_m)
        if self.kind == "custom":
            dt, pos = self._samples
            p = np.interp(t, np.arange(len(pos)) * dt, pos, left=0.0, right=pos[-1])
            v = np.gradient(p, t) if t.size > 1 else np.zeros_like(t)
            a = np.gradient(v, t) if t.size > 1 else np.zeros_like(t)
            return p, v, a
        if self.kind == "halfsine":
            p, v, a = _halfsine_eval(t, *self._segments)
        else:
            p, v, a = _piecewise_eval(t, self._segments)
        p[t >= self.duration_s] = abs(self.length_m)  # at rest exactly on the target
        return sign * p, sign * v, sign * a

    def sample(self, dt: float, n_samples: int | None = None, *, hold_s: float = 0.0) -> SampledProfile:
        """Sample at t_k = k dt for k < n_samples (default: the move plus `hold_s`)."""
        if not (np.isfinite(dt) and dt > 0):
            raise ProfileError(f"dt must be a positive finite number, got {dt!r}")
        n_move = int(math.ceil(self.duration_s / dt - 1e-9)) + 1
        if n_samples is None:
            n_samples = n_move + int(math.ceil(hold_s / dt))
        if n_samples < n_move:
            raise ProfileError(
                f"horizon of {n_samples} samples ({n_samples * dt * 1e3:.4g} ms) is shorter than the "
                f"profile ({self.duration_s * 1e3:.4g} ms, {n_move} samples)"
            )
        p, v, a = self.evaluate(np.arange(n_samples) * dt)
        return SampledProfile(dt=dt, position=p, velocity=v, acceleration=a)

    def samples_to_rest(self, dt: float) -> int:
        """Index of the first sample at or after the end of the move."""
        return int(math.ceil(self.duration_s / dt - 1e-9))


def check_sampling(duration_s: float, sample_rate_hz: float) -> None:
    """Refuse a sample rate implausible for a move of `duration_s` [s]: fewer than
    :data:`~ffcore.spec.MIN_MOVE_SAMPLES` or more than :data:`~ffcore.spec.MAX_MOVE_SAMPLES` samples on it.

    Raises
    ------
    ProfileError
        Naming the rate, the samples it gives and the rates that would do.
    """
    if not (isinstance(sample_rate_hz, (int, float)) and math.isfinite(sample_rate_hz) and sample_rate_hz > 0):
        raise ProfileError(f"sample rate {sample_rate_hz!r} Hz must be a positive finite number")
    n = duration_s * sample_rate_hz
    if not MIN_MOVE_SAMPLES <= n <= MAX_MOVE_SAMPLES:
        raise ProfileError(
            f"sample rate {sample_rate_hz:g} Hz puts {n:.3g} samples on the {duration_s * 1e3:.4g} ms move; expected "
            f"at least {MIN_MOVE_SAMPLES} (a sample rate >= {MIN_MOVE_SAMPLES / duration_s:.5g} Hz) and at most "
            f"{MAX_MOVE_SAMPLES}")


def make_profile(kind: str, length_m: float, v_max: float, a_max: float, *,
                 j_max: float | None = None, duration_s: float | None = None) -> Profile:
    """Time-optimal (or stretched to `duration_s`) profile of the given kind.

    Parameters
    ----------
    kind : {"trapezoid", "halfsine", "scurve"}
    length_m : float
        Move length [m], non-zero; negative moves backwards.
    v_max, a_max : float
        Velocity [m/s] and acceleration [m/s^2] limits, positive.
    j_max : float, optional
        Jerk limit [m/s^3], required for ``scurve``.
    duration_s : float, optional
        Requested duration [s], at least the time-optimal one.

    Raises
    ------
    ProfileError
        Unknown kind, non-positive or non-finite limits, zero length, or a
        duration the limits cannot meet.

    Examples
    --------
    >>> from ffcore.spec import A_MAX_M_S2, LENGTH_M, V_MAX_M_S     # the paper's 500 um, 2 m/s, 300 g
    >>> round(make_profile("trapezoid", LENGTH_M, V_MAX_M_S, A_MAX_M_S2).duration_s * 1e3, 4)   # [ms]
    0.8245
    >>> round(make_profile("halfsine", LENGTH_M, V_MAX_M_S, A_MAX_M_S2).duration_s * 1e3, 3)
    1.033
    """
    if kind not in PROFILE_KINDS[:3]:
        raise ProfileError(f"profile kind {kind!r} is unknown; expected one of {PROFILE_KINDS[:3]}")
    _positive("v_max", v_max)
    _positive("a_max", a_max)
    if not (isinstance(length_m, (int, float)) and math.isfinite(length_m) and length_m != 0.0):
        raise ProfileError(f"length_m must be a finite non-zero number [m], got {length_m!r}")
    if kind == "scurve":
        if j_max is None:
            raise ProfileError("j_max [m/s^3] is required for the 'scurve' profile")
        _positive("j_max", j_max)
    L = abs(float(length_m))
    build = {"trapezoid": _trapezoid, "halfsine": _halfsine, "scurve": _scurve}[kind]
    prof = build(L, v_max, a_max, j_max, v_max)
    if duration_s is not None:
        _positive("duration_s", duration_s)
        if duration_s < prof.duration_s * (1 - 1e-12):
            raise ProfileError(
                f"duration_s = {duration_s * 1e3:.6g} ms cannot be met: a {kind} of "
                f"{L * 1e6:.6g} um under v_max = {v_max} m/s, a_max = {a_max} m/s^2 needs at least "
                f"{prof.duration_s * 1e3:.6g} ms"
            )
        if duration_s > prof.duration_s * (1 + 1e-12):
            vp = brentq(lambda v: build(L, v_max, a_max, j_max, v).duration_s - duration_s,
                        1e-12 * prof.peak_velocity, prof.peak_velocity * (1 + 1e-12), xtol=1e-15, rtol=1e-14)
            prof = build(L, v_max, a_max, j_max, vp)
    return Profile(kind=kind, length_m=float(length_m), v_max=float(v_max), a_max=float(a_max),
                   j_max=None if j_max is None else float(j_max), duration_s=prof.duration_s,
                   peak_velocity=prof.peak_velocity, peak_acceleration=prof.peak_acceleration,
                   _segments=prof._segments)


def custom_profile(position_m, dt: float, v_max: float, a_max: float, *, rtol: float = 1e-9) -> Profile:
    """Wrap a sampled rest-to-rest position record, checking it against its limits.

    The finite-difference velocity (x[k+1] - x[k]) / dt and acceleration
    (x[k+1] - 2 x[k] + x[k-1]) / dt^2 must stay within v_max and a_max; the
    record must start at 0 and end at rest (its last three samples equal).
    """
    x = np.asarray(position_m, dtype=float)
    _positive("v_max", v_max)
    _positive("a_max", a_max)
    _positive("dt", dt)
    if x.ndim != 1 or x.size < 3:
        raise ProfileError(f"position record must be 1-D with at least 3 samples, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        k = int(np.flatnonzero(~np.isfinite(x))[0])
        raise ProfileError(f"position record has a non-finite value {float(x[k])!r} at sample {k}")
    if x[0] != 0.0:
        raise ProfileError(f"position record must start at rest at 0 m, got {float(x[0])!r} at sample 0")
    if not (x[-1] == x[-2] == x[-3]) or x[-1] == 0.0:
        raise ProfileError("position record must end at rest away from 0 (last three samples equal and non-zero)")
    xe = np.concatenate([[0.0, 0.0], x])
    v = np.diff(xe) / dt
    a = np.diff(xe, 2) / dt**2
    for name, val, lim in (("velocity", v, v_max), ("acceleration", a, a_max)):
        k = int(np.argmax(np.abs(val)))
        if abs(val[k]) > lim * (1 + rtol):
            raise ProfileError(
                f"position record violates its {name} limit: |{val[k]:.6g}| > {lim:.6g} at sample {k - 1}"
            )
    moving = np.flatnonzero(np.abs(np.diff(x)) > 0)
    duration = (moving[-1] + 1) * dt if moving.size else 0.0
    return Profile(kind="custom", length_m=float(x[-1]), v_max=float(v_max), a_max=float(a_max), j_max=None,
                   duration_s=float(duration), peak_velocity=float(np.max(np.abs(v))),
                   peak_acceleration=float(np.max(np.abs(a))), _samples=(float(dt), x.copy()))


# --------------------------------------------------------------------------- builders


@dataclass(frozen=True)
class _Built:
    duration_s: float
    peak_velocity: float
    peak_acceleration: float
    _segments: tuple


def _positive(name: str, value) -> None:
    if not (isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value) and value > 0):
        raise ProfileError(f"{name} must be a positive finite number, got {value!r}")


def _trapezoid(L, v_max, a_max, j_max, v_cap) -> _Built:
    """Bang-bang acceleration with cruise velocity at most v_cap."""
    A = a_max
    V = min(v_cap, math.sqrt(L * A))  # triangle when v_cap is not reached
    Ta = V / A
    Tc = L / V - Ta
    Tc = max(Tc, 0.0)
    segs = _integrate([(Ta, A, 0.0), (Tc, 0.0, 0.0), (Ta, -A, 0.0)])
    return _Built(2 * Ta + Tc, V, A, segs)


def _halfsine(L, v_max, a_max, j_max, v_cap) -> _Built:
    A = a_max
    Ta = math.sqrt(math.pi * L / (2 * A))  # no cruise: L = 2 A Ta^2 / pi
    V = 2 * A * Ta / math.pi
    if V > v_cap:
        V = v_cap
        Ta = math.pi * V / (2 * A)
    Tc = max(L / V - Ta, 0.0)
    return _Built(2 * Ta + Tc, V, A, (A, Ta, Tc, L))


def _scurve(L, v_max, a_max, j_max, v_cap) -> _Built:
    J, A = j_max, a_max

    def accel_phase(V):
        if V * J >= A * A:
            Tj = A / J
            return Tj, V / A + Tj, A
        Tj = math.sqrt(V / J)
        return Tj, 2 * Tj, J * Tj

    V = v_cap
    Tj, Ta, Ap = accel_phase(V)
    if V * Ta > L:  # cruise velocity not reached
        Vp = (A / 2) * (-A / J + math.sqrt((A / J) ** 2 + 4 * L / A))
        if Vp * J < A * A:
            Vp = (L * math.sqrt(J) / 2) ** (2.0 / 3.0)
        V = Vp
        Tj, Ta, Ap = accel_phase(V)
    Tc = max(L / V - Ta, 0.0)
    Tm = Ta - 2 * Tj
    j = Ap / Tj
    segs = _integrate([(Tj, 0.0, j), (Tm, Ap, 0.0), (Tj, Ap, -j), (Tc, 0.0, 0.0),
                       (Tj, 0.0, -j), (Tm, -Ap, 0.0), (Tj, -Ap, j)])
    return _Built(2 * Ta + Tc, V, Ap, segs)


def _integrate(pieces) -> tuple:
    """Segments (t0, t1, p0, v0, a0, j) from (duration, start acceleration, jerk)."""
    t = p = v = 0.0
    segs = []
    for T, a0, j in pieces:
        if T <= 0:
            continue
        segs.append((t, t + T, p, v, a0, j))
        p = p + v * T + a0 * T**2 / 2 + j * T**3 / 6
        v = v + a0 * T + j * T**2 / 2
        t += T
    return tuple(segs)


def _piecewise_eval(t: np.ndarray, segs: tuple):
    p = np.zeros_like(t)
    v = np.zeros_like(t)
    a = np.zeros_like(t)
    for t0, t1, p0, v0, a0, j in segs:
        m = (t >= t0) & (t < t1)
        tau = t[m] - t0
        p[m] = p0 + v0 * tau + a0 * tau**2 / 2 + j * tau**3 / 6
        v[m] = v0 + a0 * tau + j * tau**2 / 2
        a[m] = a0 + j * tau
    return p, v, a


def _halfsine_eval(t: np.ndarray, A, Ta, Tc, L):
    V = 2 * A * Ta / math.pi
    p = np.zeros_like(t)
    v = np.zeros_like(t)
    a = np.zeros_like(t)
    w = math.pi / Ta
    m = (t >= 0) & (t < Ta)
    tau = t[m]
    a[m] = A * np.sin(w * tau)
    v[m] = (A / w) * (1 - np.cos(w * tau))
    p[m] = (A / w) * (tau - np.sin(w * tau) / w)
    x1 = A * Ta**2 / math.pi
    m = (t >= Ta) & (t < Ta + Tc)
    p[m] = x1 + V * (t[m] - Ta)
    v[m] = V
    t2 = Ta + Tc
    x2 = x1 + V * Tc
    m = (t >= t2) & (t < t2 + Ta)
    tau = t[m] - t2
    a[m] = -A * np.sin(w * tau)
    v[m] = V - (A / w) * (1 - np.cos(w * tau))
    p[m] = x2 + V * tau - (A / w) * (tau - np.sin(w * tau) / w)
    p[t >= t2 + Ta] = L
    return p, v, a
