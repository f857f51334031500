"""A drive's record of a command, aligned to the command's grid.

A drive plays the command table at its own rate and logs its encoder at
another, from its own start time; the record reaches the controller delayed by
a few (possibly fractional) samples and offset by a constant (the encoder's
zero is not the command's). :func:`align` estimates the delay d and the
offset c against the model's prediction of the command,

    y_meas(t_j) = c + y_hat(t_j - d) + r_j,

with y_hat the model's exact continuous-time response to the zero-order-held
command (rest before its first sample, its last value held after it), and
resamples the record onto the command grid. Design note:
``docs/design/trial.md``.

**The estimator.** For a given d the best c is the mean residual, so the
cost J(d) = sum_j (r_j - mean r)^2 depends on d alone. J is evaluated on a
grid of d (a quarter command sample apart) over +-`max_delay_s`, its local
minima are the candidates, and the best one is refined by a bounded scalar
minimisation on the exact response. Then the offset is taken from the
samples at rest before the move, where the stage and the model both sit at
the start and no model mismatch enters (the profiled c would absorb the
stage's final-value error and hide it from the learning), and the delay is
refined again with that offset fixed. y_hat is evaluated exactly at any time
(modal coordinates, e^(lambda tau)), never interpolated, so the estimate
carries no interpolation bias; the measurement noise and a rounding
quantizer's error are zero mean and do not depend on the command, so they
add to J a term that does not depend on d (to first order) and leave the
minimiser where it is: least squares on d with c profiled out is unbiased to
first order, and a truncating quantizer's mean error goes into c alone.

**Ambiguity.** Another local minimum more than one command sample away
whose cost is within ``AMBIGUITY_SIGMAS^2`` residual variances of the best
cannot be told from it by the data (a periodic command, a record that hardly
moves): that is an error naming the candidates, not a guess.

**Resampling.** The record is not interpolated itself: the residual r
(small and smooth where the model is right) is interpolated linearly onto
the grid and added to the model's prediction there, so the resampled record
keeps the move's curvature that linear interpolation of a 50 kHz record
would cut (up to h^2 a / 8 = 0.15 um at 3000 m/s^2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
from scipy.optimize import minimize_scalar

from .errors import FFCoreError
from .lazy import signal as sig
from .model import ContinuousModel

__all__ = ["Record", "Alignment", "RecordError", "Prediction", "align", "MIN_MOVE_SAMPLES", "AMBIGUITY_SIGMAS",
           "DEFAULT_MAX_DELAY_S"]

#: a record needs at least this many samples during the move to resolve it
MIN_MOVE_SAMPLES = 16
#: another delay whose cost is within this many residual standard deviations (squared) of the best is ambiguous
AMBIGUITY_SIGMAS = 3.0
#: the delay searched by default: +-1 ms
DEFAULT_MAX_DELAY_S = 1e-3
#: the model's prediction counts as "at rest" below this fraction of the move
REST_FRACTION = 1e-4
#: samples at rest before the move needed to take the offset from them
MIN_REST_SAMPLES = 2


class RecordError(FFCoreError, ValueError):
    """A measured record cannot be aligned to its command (coverage, rate, scale, NaN, ambiguity)."""


@dataclass(frozen=True, eq=False)
class Record:
    """A drive's log: times on the drive's clock [s] and positions [m] (scale applied).

    Raises :class:`RecordError` for non-finite values (naming the row), times
    that do not increase, or fewer than 4 samples.
    """

    time_s: np.ndarray
    position_m: np.ndarray

    def __post_init__(self):
        t = np.asarray(self.time_s, dtype=float)
        y = np.asarray(self.position_m, dtype=float)
        for f, value in zip(fields(self), (t, y)):   # the columns as float arrays (the dataclass is frozen)
            object.__setattr__(self, f.name, value)
        if t.ndim != 1 or t.shape != y.shape or t.size < 4:
            raise RecordError(f"a record needs equal 1-D time and position columns of at least 4 samples, got "
                              f"shapes {t.shape} and {y.shape}")
        for name, v in (("time", t), ("position", y)):
            bad = np.flatnonzero(~np.isfinite(v))
            if bad.size:
                raise RecordError(f"the record's {name} is {float(v[bad[0]])!r} in row {bad[0]} (and {bad.size - 1} more "
                                  "rows): every row must be finite")
        back = np.flatnonzero(np.diff(t) <= 0)
        if back.size:
            raise RecordError(f"the record's time does not increase at row {back[0] + 1} ({float(t[back[0]])!r} s then "
                              f"{float(t[back[0] + 1])!r} s)")

    @property
    def rate_hz(self) -> float:
        """Median sample rate [Hz]."""
        return float(1.0 / np.median(np.diff(self.time_s)))


class Prediction:
    """The model's exact response to a zero-order-held command, at any time [s].

    Rest before 0; after the command's last sample its value is held.
    Modal coordinates: dz/dt = lambda z + b u, y = Re(c z) + D u.
    """

    def __init__(self, model: ContinuousModel, command, dt: float, *, until_s: float):
        u = np.asarray(command, dtype=float)
        n = max(u.size, int(math.ceil(until_s / dt)) + 2)
        self.u = np.concatenate([u, np.full(n - u.size, u[-1])])
        self.dt = float(dt)
        w0 = model.time_scale
        lam, V = np.linalg.eig(model.A)
        self.lam = lam * w0
        self.b = w0 * np.linalg.solve(V, model.B.astype(complex))
        self.c = model.C @ V
        self.d = float(model.D)
        a = np.exp(self.lam * dt)
        g = (a - 1.0) / self.lam * self.b
        # z[k] = state at k dt (before u[k] acts): z[k+1] = a z[k] + g u[k]
        self.z = np.stack([sig.lfilter([0.0, gi], [1.0, -ai], self.u.astype(complex)) for ai, gi in zip(a, g)],
                          axis=1)

    def __call__(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        k = np.clip(np.floor(t / self.dt).astype(int), 0, self.u.size - 1)
        tau = t - k * self.dt
        e = np.exp(np.outer(tau, self.lam))
        uk = self.u[k]
        y = ((e * self.z[k] + (e - 1.0) / self.lam * (self.b * uk[:, None])) @ self.c).real + self.d * uk
        return np.where(t < 0.0, 0.0, y)


@dataclass(frozen=True, eq=False)
class Alignment:
    """A record aligned to its command's grid.

    Attributes
    ----------
    delay_s : float
        The record lags the command by this much [s] (its time column minus the command's time).
    offset_m : float
        Constant offset removed [m].
    output : ndarray
        The record on the command grid, k = 0 .. (as far as the record reaches) [m], offset removed.
    residual_rms_m : float
        RMS of y_meas - c - y_hat(t - d) [m].
    rest_samples : int
        Record samples at rest before the move, the offset's estimate (0: the offset is
        the profiled one, over the whole record).
    candidates : tuple of (float, float)
        (delay [s], cost [m^2]) of every local minimum of the cost, best first.
    record_rate_hz : float
    """

    delay_s: float
    offset_m: float
    output: np.ndarray
    residual_rms_m: float
    candidates: tuple
    record_rate_hz: float
    rest_samples: int = 0


def _cost(pred: Prediction, record: Record, d: float) -> float:
    r = record.position_m - pred(record.time_s - d)
    return float(np.sum((r - r.mean()) ** 2))


def align(model: ContinuousModel, command, dt: float, record: Record, *, target: float, move_s: float,
          max_delay_s: float = DEFAULT_MAX_DELAY_S) -> Alignment:
    """Delay, offset and the resampled record of `record`, the drive's log of `command`.

    Parameters
    ----------
    model : ContinuousModel
        The model the command was designed with (its prediction is the reference of the fit).
    command : array_like
        The command played [m], sample k at k `dt`.
    dt : float
        Its sample period [s].
    record : Record
        The drive's log (scale applied).
    target : float
        The move's length [m] (the check that the record approaches it).
    move_s : float
        The move's duration [s] (the check that the record's rate resolves it).
    max_delay_s : float
        The delay is searched in +-`max_delay_s` [s].

    Raises
    ------
    RecordError
        A record too slow for the move, that never approaches the target (wrong
        scale or sign), that does not cover the command, or whose delay is
        ambiguous (the candidates named).
    """
    u = np.asarray(command, dtype=float)
    n = u.size
    t, y = record.time_s, record.position_m
    rate = record.rate_hz
    if move_s * rate < MIN_MOVE_SAMPLES:
        raise RecordError(f"the record's rate of {rate:.6g} Hz gives {move_s * rate:.3g} samples during the "
                          f"{move_s * 1e3:.4g} ms move; at least {MIN_MOVE_SAMPLES} are needed "
                          f"({MIN_MOVE_SAMPLES / move_s:.4g} Hz or faster)")
    if t[0] > max_delay_s:
        raise RecordError(f"the record starts at {t[0] * 1e3:.6g} ms on the drive's clock, after the command's first "
                          f"sample at 0 by more than any delay searched (+-{max_delay_s * 1e3:.4g} ms): it starts "
                          f"after the move has begun; it must cover the command from its first sample on")
    m = max(2, y.size // 20)
    excursion = float(np.median(y[-m:]) - np.median(y[:3]))
    ratio = excursion / target
    if not 0.5 < ratio < 2.0:
        way = "the other way" if ratio < 0 else ("hardly" if abs(ratio) <= 0.5 else "too far")
        raise RecordError(f"the measured position never approaches the target: it moves {way} "
                          f"({excursion * 1e6:.6g} um from its first to its last samples for a {target * 1e6:.6g} um "
                          f"move, {ratio:.3g} x): check the sign and the units of --position-scale")
    end = (n - 1) * dt
    if t[-1] - t[0] < end:
        raise RecordError(f"the record is too short: it spans {(t[-1] - t[0]) * 1e3:.6g} ms, the command "
                          f"{end * 1e3:.6g} ms (plus the delay); record the whole command")
    pred = Prediction(model, u, dt, until_s=t[-1] - t[0] + 2 * max_delay_s + end)
    # coarse search on a quarter-sample grid, then the best minimum refined on the exact response
    step = dt / 4
    grid = np.arange(-max_delay_s, max_delay_s + step / 2, step)
    J = np.array([_cost(pred, record, d) for d in grid])
    interior = np.flatnonzero((J[1:-1] <= J[:-2]) & (J[1:-1] <= J[2:])) + 1
    edges = [i for i in (0, grid.size - 1) if (i == 0 and J[0] < J[1]) or (i == grid.size - 1 and J[-1] < J[-2])]
    minima = sorted(set(interior.tolist()) | set(edges), key=lambda i: J[i])
    best = minima[0]
    if best in (0, grid.size - 1):
        raise RecordError(f"the delay estimate lies at the edge of the search (+-{max_delay_s * 1e3:.4g} ms): the "
                          f"record's time column does not start with the command (it runs from {t[0]:.6g} s to "
                          f"{t[-1]:.6g} s); give the command's start on the drive's clock or a larger --max-delay")
    res = minimize_scalar(lambda d: _cost(pred, record, d), bounds=(grid[best] - step, grid[best] + step),
                          method="bounded", options={"xatol": 1e-5 * dt})
    d = float(res.x)
    Jd = float(res.fun)
    var = Jd / max(y.size - 2, 1)
    rivals = [i for i in minima[1:] if abs(grid[i] - d) > dt and J[i] - Jd < AMBIGUITY_SIGMAS**2 * var]
    candidates = ((d, Jd),) + tuple((float(grid[i]), float(J[i])) for i in minima[1:6])
    if rivals:
        names = ", ".join(f"{grid[i] / dt:.2f} samples ({grid[i] * 1e6:.4g} us)" for i in rivals[:4])
        raise RecordError(f"the record's delay is ambiguous: {d / dt:.2f} samples ({d * 1e6:.4g} us) and {names} fit "
                          f"about as well (costs within {AMBIGUITY_SIGMAS:g} residual standard deviations); the "
                          "record does not determine its delay")
    # the offset from the samples at rest before the move (stage and model both at the start: no mismatch
    # there), then the delay again with it fixed; without such samples the profiled offset is kept
    moving = np.abs(pred(t - d)) > REST_FRACTION * abs(target)
    rest = np.flatnonzero(~moving[:int(np.argmax(moving))] if moving.any() else [])
    rest_samples = int(rest.size)
    if rest_samples >= MIN_REST_SAMPLES:
        c = float(np.mean(y[rest]))

        def fixed(dd):
            return float(np.sum((y - c - pred(t - dd)) ** 2))

        res = minimize_scalar(fixed, bounds=(d - 2 * step, d + 2 * step), method="bounded",
                              options={"xatol": 1e-5 * dt})
        d = float(res.x)
        r = y - c - pred(t - d)
    else:
        r = y - pred(t - d)
        c = float(np.mean(r))
        r -= c
    # the record on the command grid: the prediction there plus the interpolated residual
    first = t[0] - d
    if first > 0.5 / rate:
        raise RecordError(f"the record starts {first * 1e3:.6g} ms after the command's first sample (delay "
                          f"{d * 1e6:.4g} us included), after the move has begun: it must cover the command from "
                          f"its first sample on")
    last = t[-1] - d
    if last < end - 0.5 / rate:
        raise RecordError(f"the record is too short: it ends {last * 1e3:.6g} ms after the command's first sample "
                          f"(delay {d * 1e6:.4g} us included), before the command's last sample at {end * 1e3:.6g} ms")
    k = np.arange(int(math.floor(last / dt + 1e-9)) + 1)
    tk = k * dt
    out = pred(tk) + np.interp(tk + d, t, r)
    return Alignment(delay_s=d, offset_m=c, output=out, residual_rms_m=float(np.sqrt(np.mean(r * r))),
                     candidates=candidates, record_rate_hz=rate, rest_samples=rest_samples)
