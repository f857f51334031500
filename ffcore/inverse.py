"""Inverse-dynamics feedforward filters for a non-minimum-phase discrete model.

Write the ZOH model as (Section II-B, eq. (2))

    G_d = K z^-d N_s(z^-1) N_u(z^-1) / D(z^-1),

N_s the factors of the zeros inside the unit circle, N_u those on or outside
it, d the relative degree. Three of the paper's four designs follow from this
split (the fourth, model matching, is :mod:`ffcore.hinf`):

``noncausal``  stable inversion: F = G_d^-1 with the unstable zeros realised
               as an anticausal filter (backward in time); pre-actuation.
``zpetc``      eq. (3): G_d F = N_u(z^-1) N_u(z) / N_u(1)^2, zero phase,
               non-unity gain, an FIR preview of d + n_u samples.
``aci``        eq. (5): G_d F = z^-1 prod (z^-1 - a_i)/(1 - a_i z^-1), a_i = 1/z_u,i:
               unity gain, phase lag, causal.

All filters are :class:`~ffcore.filters.DigitalFilter` cascades (O(N)).
"""

from __future__ import annotations

import math

import numpy as np

from .discretize import DiscreteModel
from .errors import DesignError
from .filters import DigitalFilter
from .metrics import first_applied, settling

__all__ = ["noncausal_filter", "zpetc_filter", "aci_filter", "split_zeros", "inverse_group_delay", "best_truncation"]

#: Pre-actuation lengths [samples] best_truncation tries one by one (beyond: a coarse-to-fine scan).
EXACT_SCAN_SAMPLES = 2000


def split_zeros(model: DiscreteModel, radius: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(stable, unstable) zeros of `model`, split at |z| = `radius`."""
    if not (0 < radius <= 1.0 + 1e-12):
        raise DesignError(f"radius must be in (0, 1], got {radius!r}")
    return model.stable_zeros(radius), model.unstable_zeros(radius)


def _refuse_inner_zeros(zu: np.ndarray, radius: float, design: str) -> None:
    """The non-causal inverse and the ACI map each "unstable" zero z_u to 1/z_u: a zero counted as unstable
    only because it lies beyond `radius` < 1, inside the unit circle, would become an unstable pole."""
    inner = zu[np.abs(zu) < 1.0]
    if inner.size:
        mags = ", ".join(f"{m:.6g}" for m in sorted({round(float(abs(z)), 12) for z in inner}))
        raise DesignError(f"radius = {radius!r} counts {inner.size} zeros inside the unit circle (|z| = {mags}) as "
                          f"unstable; the {design} maps each to 1/z, outside the circle, which would make it "
                          f"unstable: give a radius above {max(abs(inner)):.6g} (at most 1), or use zpetc")


def noncausal_filter(model: DiscreteModel, *, radius: float = 1.0) -> DigitalFilter:
    """Exact stable inverse G_d^-1, noncausal.

    1 / (1 - z_u z^-1) = -a z / (1 - a z) with a = 1/z_u: the unstable zeros
    become anticausal poles at 1/a (applied backward in time), and each brings
    one sample of advance; the relative degree brings d more.
    """
    zs, zu = split_zeros(model, radius)
    _refuse_inner_zeros(zu, radius, "non-causal inverse")
    a = 1.0 / zu
    gain = float(np.real(np.prod(-a))) / model.gain
    return DigitalFilter.from_factors(zeros=model.poles, poles=zs, anti_poles=a, gain=gain,
                                      shift=-(model.delay + zu.size))


def zpetc_filter(model: DiscreteModel, *, radius: float = 1.0) -> DigitalFilter:
    """Zero phase error tracking controller, eq. (3) (Tomizuka 1987).

    F = z^d D(z^-1) / (K N_s(z^-1)) * N_u(z) / N_u(1)^2, so that
    G_d F = N_u(z^-1) N_u(z) / N_u(1)^2 (eq. (4)): zero phase, DC gain 1.
    """
    zs, zu = split_zeros(model, radius)
    nu1 = float(np.real(np.prod(1.0 - zu)))
    if nu1 == 0.0:
        raise DesignError("an unstable zero lies at z = 1: ZPETC's gain N_u(1) is zero")
    return DigitalFilter.from_factors(zeros=model.poles, poles=zs, anti_zeros=zu,
                                      gain=1.0 / (model.gain * nu1**2), shift=-model.delay)


def aci_filter(model: DiscreteModel, *, radius: float = 1.0, literal_delay: bool = False) -> DigitalFilter:
    """Approximate causal inverse, eq. (5): unity gain, phase lag.

    F = D(z^-1) / (N_s(z^-1) N_u(z)). Written as printed, 1/N_u(z) carries a
    delay of n_u samples that is not needed for causality; by default it is
    removed (G_d F = z^-d times an all-pass). ``literal_delay=True`` keeps it
    (G_d F = z^-(d + n_u) times the all-pass).
    The gain is fixed so that G_d F(1) = 1.

    Examples
    --------
    >>> from ffcore import ContinuousModel, load_model, zoh
    >>> d = zoh(ContinuousModel.from_data(load_model()), 100e3)
    >>> round(d.as_filter().then(aci_filter(d)).dc_gain(), 12)   # unity gain
    1.0
    """
    zs, zu = split_zeros(model, radius)
    _refuse_inner_zeros(zu, radius, "approximate causal inverse")
    mirrored = 1.0 / zu
    gain = 1.0 / (model.gain * float(np.real(np.prod(-zu))))
    shift = zu.size if literal_delay else 0
    return DigitalFilter.from_factors(zeros=model.poles, poles=np.concatenate([zs, mirrored]),
                                      gain=gain, shift=shift)


def inverse_group_delay(model: DiscreteModel, *, radius: float = 1.0) -> float:
    """Low-frequency group delay of G_d F for the approximate causal inverse [samples].

    G_d F = z^-d times an all-pass of the unstable zeros: every causal
    unity-gain inverse delays the output by at least this much at low
    frequency (68 us, 6.8 samples, for the paper's model at 100 kHz). It is
    the natural shift of y_des for a learning reference.

    Exact: the all-pass factor (1 - z_u z^-1) / (1 - a z^-1), a = 1/z_u, has the
    phase slope Re((1 + a) / (1 - a)) samples at w = 0, so the delay is
    d + sum Re((1 + a_i) / (1 - a_i)). (A phase difference at a fixed fraction
    of the sample rate is off by O(f^2): 0.5 % for a 400-sample delay.)

    Examples
    --------
    >>> from ffcore import ContinuousModel, load_model, zoh
    >>> round(inverse_group_delay(zoh(ContinuousModel.from_data(load_model()), 100e3)), 2)   # [samples]
    6.83
    """
    aci_filter(model, radius=radius)            # refuses what the ACI refuses (a radius, a zero on the circle)
    a = 1.0 / split_zeros(model, radius)[1]
    return float(model.delay + np.sum(np.real((1.0 + a) / (1.0 - a))))


def best_truncation(u_full: np.ndarray, full_pre: int, model: DiscreteModel, target: float, epsilon: float) -> int:
    """Pre-actuation length P that minimises the settling time counted from -P (the smallest such P).

    Truncating the exact inverse's pre-actuation at -P leaves an error that shrinks with P, while the settling
    time counted from the first applied sample grows by P; the total is not unimodal in P (tight bands have
    several local minima). Every P from 0 up is tried until P reaches the best total found: counted from -P,
    the output cannot settle before sample 0 (the reference is at rest outside the band there), so a total is
    at least P and no longer truncation can do better. The full pre-actuation (exact tracking) is tried first;
    its total bounds the scan. When even it does not settle within the record, that is `full_pre`.

    Each try is one pass of the model over the record, so the exact scan is O(P N). It covers P below
    :data:`EXACT_SCAN_SAMPLES` (every tight band and short move tested); a longer pre-actuation (slow moves,
    whose totals are tens of thousands of samples) has the P beyond that searched by a coarse logarithmic scan
    and nested linear scans, which may miss a local minimum there: O(N log P) instead of O(P N) (a 0.5 s move
    at 100 kHz: seconds instead of minutes).
    """
    G = model.as_filter()

    def total(P: int) -> float:
        u = u_full[full_pre - P:]
        s = settling(G.apply(u, pre=0).output, target, epsilon, model.dt, start=first_applied(u))
        return math.inf if s.index is None else float(s.index)

    best_P, best_v = full_pre, total(full_pre)
    if not math.isfinite(best_v):
        return full_pre
    P = 0
    while P < min(full_pre, EXACT_SCAN_SAMPLES) and P < best_v:
        v = total(P)
        if v < best_v or (v == best_v and P < best_P):
            best_P, best_v = P, v
        P += 1
    hi = int(min(full_pre, math.ceil(best_v)))      # no P at or beyond the best total can do better
    if P >= hi:
        return best_P
    lo = P
    grid = np.unique(np.round(np.geomspace(lo, hi, 48)).astype(int))
    values = [total(int(q)) for q in grid]
    i = int(np.argmin(values))
    if values[i] < best_v:
        best_P, best_v = int(grid[i]), values[i]
    a, b = int(grid[max(i - 1, 0)]), int(grid[min(i + 1, grid.size - 1)])
    while b - a > 2:
        cand = np.unique(np.linspace(a, b, 25).round().astype(int))
        vals = [total(int(q)) for q in cand]
        j = int(np.argmin(vals))
        if vals[j] < best_v or (vals[j] == best_v and int(cand[j]) < best_P):
            best_P, best_v = int(cand[j]), vals[j]
        a, b = int(cand[max(j - 1, 0)]), int(cand[min(j + 1, cand.size - 1)])
    return best_P
