"""Settling time and tracking metrics, as the paper defines them.

Settling time T (the paper's problem statement): the first instant after which
|y(t) - y_d| < epsilon holds for every later sample of the horizon, counted
from the first sample of the command actually applied (:func:`first_applied`:
the first sample that is not numerically zero; before it the system is at
rest, so zero samples at the start of a command are not part of the move).
One rule for every design, the LP optimum, learning trials and co-simulation
(docs/design/settling.md). A record whose last sample is outside the band has
not settled: that is reported as ``settled=False`` with ``time_s=None``, never
as a large number.

The horizon has to be long enough for the lightly damped modes to decay (the
11.46 kHz mode of the paper's stage has a 4 ms envelope time constant):
:func:`required_tail_samples` gives the samples needed after the input comes
to rest, from the slowest pole of the chain, and :func:`settling` says when
the record is shorter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import SimulationError

__all__ = [
    "SettlingResult",
    "TrackingMetrics",
    "settling",
    "first_applied",
    "APPLIED_RTOL",
    "tracking",
    "peak_rates",
    "required_tail_samples",
]


#: a command sample counts as applied when |u_k| > APPLIED_RTOL max |u|
APPLIED_RTOL = 1e-15


def first_applied(u) -> int:
    """Index of the first sample of command `u` that is actually applied (not numerically zero).

    0 for an all-zero command (nothing is applied; the record starts at rest).

    Examples
    --------
    >>> import numpy as np
    >>> first_applied(np.array([0.0, 0.0, 1e-3, 2e-3])), first_applied(np.zeros(3))
    (2, 0)
    """
    u = np.asarray(u, dtype=float)
    scale = float(np.max(np.abs(u))) if u.size else 0.0
    nz = np.flatnonzero(np.abs(u) > APPLIED_RTOL * scale) if scale > 0 else np.empty(0, dtype=int)
    return int(nz[0]) if nz.size else 0


@dataclass(frozen=True)
class SettlingResult:
    """Settling of a record.

    Attributes
    ----------
    time_s : float or None
        Settling time [s] from the first applied sample (`start` of :func:`settling`);
        None when not settled.
    index : int or None
        First sample of the record from which the output stays in the band.
    settled : bool
    horizon_ok : bool
        False when the record is shorter than the decay of the slowest mode
        requires (the band could still be left after the record ends).
    final_error_m : float
        |y[-1] - target| [m].
    """

    time_s: float | None
    index: int | None
    settled: bool
    horizon_ok: bool
    final_error_m: float


@dataclass(frozen=True)
class TrackingMetrics:
    """Max and RMS of y - reference over a record [m]."""

    max_abs_error_m: float
    rms_error_m: float


def _check_finite(name: str, y: np.ndarray) -> None:
    if not np.all(np.isfinite(y)):
        k = int(np.flatnonzero(~np.isfinite(y))[0])
        raise SimulationError(f"{name} has a non-finite value {float(y[k])!r} at sample {k}")


def settling(y, target: float, epsilon: float, dt: float, *, start: int = 0, rest_index: int | None = None,
             slowest_pole_radius: float | None = None) -> SettlingResult:
    """Settling of `y` into |y - target| < epsilon.

    Parameters
    ----------
    y : array_like
        Output record, the system at rest before sample 0.
    target : float
        Desired final position y_d [m].
    epsilon : float
        Band half-width [m].
    dt : float
        Sample period [s].
    start : int
        Sample of the first applied command sample (:func:`first_applied` of the
        command played); the settling time is counted from it.
    rest_index : int, optional
        Sample from which the input is constant; with `slowest_pole_radius`
        it decides `horizon_ok`.
    slowest_pole_radius : float, optional
        Largest |pole| of everything between the constant input and y.

    Examples
    --------
    >>> import numpy as np
    >>> s = settling(np.array([0.0, 0.5, 0.99, 1.001, 0.9995, 1.0]), 1.0, 0.01, 1e-3)
    >>> s.index, s.time_s, s.settled
    (3, 0.003, True)
    >>> settling(np.array([0.0, 0.5, 0.99, 1.001, 0.9995, 1.0]), 1.0, 0.01, 1e-3, start=1).time_s
    0.002
    """
    y = np.asarray(y, dtype=float)
    _check_finite("output", y)
    if not epsilon > 0:
        raise SimulationError(f"epsilon must be positive, got {float(epsilon)!r}")
    if not 0 <= start < max(y.size, 1):
        raise SimulationError(f"start = {start!r} must be a sample of the record (0..{y.size - 1})")
    outside = np.flatnonzero(np.abs(y - target) >= epsilon)
    horizon_ok = True
    if rest_index is not None and slowest_pole_radius is not None:
        need = required_tail_samples(slowest_pole_radius, abs(target), epsilon)
        horizon_ok = y.size - rest_index >= need
    final = float(abs(y[-1] - target))
    if outside.size == 0:
        return SettlingResult(0.0, 0, True, horizon_ok, final)
    last = int(outside[-1])
    if last == y.size - 1:
        return SettlingResult(None, None, False, horizon_ok, final)
    index = max(last + 1, start)
    return SettlingResult((index - start) * dt, index, True, horizon_ok, final)


def required_tail_samples(pole_radius: float, amplitude: float, epsilon: float, *, margin: float = 100.0) -> int:
    """Samples for a mode of radius `pole_radius` to decay from `amplitude` to epsilon/margin.

    The worst case: a transient as large as the move itself in the slowest mode.
    """
    if pole_radius <= 0.0 or amplitude <= 0.0:
        return 1
    if pole_radius >= 1.0:
        raise SimulationError(f"pole radius {pole_radius!r} >= 1: the chain is not stable, nothing settles")
    ratio = max(amplitude * margin / epsilon, 1.0)
    return int(math.ceil(math.log(ratio) / -math.log(pole_radius)))


def tracking(y, reference) -> TrackingMetrics:
    """Max and RMS tracking error of `y` against `reference` (same grid).

    Examples
    --------
    >>> import numpy as np
    >>> round(tracking(np.array([0.0, 1.0, 2.0]), np.array([0.0, 1.1, 2.0])).max_abs_error_m, 12)
    0.1
    """
    y = np.asarray(y, dtype=float)
    r = np.asarray(reference, dtype=float)
    if y.shape != r.shape:
        raise SimulationError(f"output has shape {y.shape} but reference {r.shape}; expected equal shapes")
    _check_finite("output", y)
    e = y - r
    return TrackingMetrics(float(np.max(np.abs(e))), float(np.sqrt(np.mean(e * e))))


def peak_rates(y, dt: float) -> tuple[float, float]:
    """Peak |velocity| and |acceleration| of `y` by finite differences on the sample grid.

    Velocity (y[k+1] - y[k]) / dt, acceleration (y[k+1] - 2 y[k] + y[k-1]) / dt^2,
    the record preceded by rest.

    Examples
    --------
    >>> import numpy as np
    >>> v, a = peak_rates(np.array([0.0, 1e-6, 3e-6, 5e-6, 6e-6, 6e-6]), 1e-5)
    >>> round(v, 9), round(a, 6)
    (0.2, 10000.0)
    """
    y = np.concatenate([[0.0, 0.0], np.asarray(y, dtype=float)])
    v = np.diff(y) / dt
    a = np.diff(y, 2) / dt**2
    return float(np.max(np.abs(v))), float(np.max(np.abs(a)))
