"""Zero-order-hold discretization and the discrete model.

The ZOH step is taken on the balanced, time-scaled state space of
:class:`~ffcore.model.ContinuousModel` with one matrix exponential of the
augmented matrix ``[[A, B], [0, 0]] * w0 * dt``. Discrete zeros are the
transmission zeros of the result (generalized eigenvalues of its Rosenbrock
pencil), never roots of an expanded polynomial. Filtering uses second-order
sections plus an explicit integer delay for the relative degree, so it is O(N)
and well conditioned.

A static gain (no poles) has no states; a pure delay of ``m`` whole samples
(``delay_s = m dt``) becomes ``m`` poles at z = 0 and a shift register in
front of the rational part's states, so every filter, inverse and learning
update downstream sees an ordinary discrete model.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.linalg as sla

from .checks import sample_rate
from .errors import ModelError
from .filters import DigitalFilter
from .model import ContinuousModel, transmission_zeros
from .spec import SAMPLE_RATE_HZ as DEFAULT_SAMPLE_RATE_HZ

__all__ = ["DiscreteModel", "zoh", "delay_samples", "DEFAULT_SAMPLE_RATE_HZ"]


@dataclass(frozen=True, eq=False)
class DiscreteModel:
    """SISO discrete model G_d(z) = K prod(z - z_i) / prod(z - p_i).

    Attributes
    ----------
    dt : float
        Sample period [s].
    Ad, Bd, Cd, Dd : ndarray
        Discrete state space (state in the continuous model's balanced coordinates).
    poles, zeros : ndarray of complex
        In the z plane.
    gain : float
        K, fixed so that G_d(1) equals the state space's DC gain.
    continuous : ContinuousModel or None
        The model this was discretized from.
    """

    dt: float
    Ad: np.ndarray
    Bd: np.ndarray
    Cd: np.ndarray
    Dd: float
    poles: np.ndarray
    zeros: np.ndarray
    gain: float
    continuous: ContinuousModel | None = None

    @property
    def sample_rate_hz(self) -> float:
        return 1.0 / self.dt

    @property
    def order(self) -> int:
        return self.poles.size

    @property
    def delay(self) -> int:
        """Relative degree in samples (pure delay of G_d)."""
        return self.poles.size - self.zeros.size

    @property
    def dc_gain(self) -> float:
        """G_d(1) from the state space."""
        return _dc(self.Ad, self.Bd, self.Cd, self.Dd)

    def stable_zeros(self, radius: float = 1.0) -> np.ndarray:
        """Zeros strictly inside the circle of `radius` (default: the unit circle)."""
        return self.zeros[np.abs(self.zeros) < radius]

    def unstable_zeros(self, radius: float = 1.0) -> np.ndarray:
        """Zeros on or outside the circle of `radius`: not invertible causally."""
        return self.zeros[np.abs(self.zeros) >= radius]

    def freqresp(self, f_hz) -> np.ndarray:
        """G_d(exp(j 2 pi f dt)) at `f_hz` [Hz], evaluated factor by factor."""
        z = np.exp(2j * np.pi * np.atleast_1d(np.asarray(f_hz, dtype=float)) * self.dt)
        num = np.prod(z[:, None] - self.zeros[None, :], axis=1) if self.zeros.size else np.ones_like(z)
        return self.gain * num / np.prod(z[:, None] - self.poles[None, :], axis=1)

    @cached_property
    def filter(self) -> DigitalFilter:
        """The model as a causal SOS filter with its delay (built once)."""
        return DigitalFilter.from_zpk(self.zeros, self.poles, self.gain)

    def as_filter(self) -> DigitalFilter:
        """The model as a causal SOS filter with its delay (for O(N) simulation)."""
        return self.filter

    def simulate(self, u: np.ndarray) -> np.ndarray:
        """Output for input `u` (system at rest before sample 0), O(N) via SOS."""
        return self.as_filter().apply(u).output

    def simulate_ss(self, u: np.ndarray, x0: np.ndarray | None = None) -> np.ndarray:
        """Output by the state-space recursion (reference implementation, O(N n^2))."""
        u = np.asarray(u, dtype=float)
        x = np.zeros(self.order) if x0 is None else np.array(x0, dtype=float)
        y = np.empty(u.size)
        for k, uk in enumerate(u):
            y[k] = self.Cd @ x + self.Dd * uk
            x = self.Ad @ x + self.Bd * uk
        return y

    def markov(self, n: int) -> np.ndarray:
        """First `n` impulse-response samples h[0..n-1] (h[0] = D)."""
        h = np.empty(n)
        h[0] = self.Dd
        v = self.Bd.copy()
        for k in range(1, n):
            h[k] = self.Cd @ v
            v = self.Ad @ v
        return h

    def hinf_norm(self, n_grid: int = 20000) -> float:
        """Peak gain max_w |G_d(e^jw)| on a dense grid refined near the poles.

        Computed once per grid size (the model does not change): every learning run's step size
        (:func:`ffcore.ilc.safe_step`) asks for it, 70 times in ``ffc reproduce``.
        """
        norms = self.__dict__.setdefault("_hinf_norms", {})   # frozen: the cache lives beside the fields
        if n_grid not in norms:
            f = np.linspace(0.0, 0.5 / self.dt, n_grid)
            pf = np.abs(np.angle(self.poles)) / (2 * np.pi * self.dt)
            f = np.unique(np.concatenate([f, pf]))
            norms[n_grid] = float(np.max(np.abs(self.freqresp(f))))
        return norms[n_grid]


def zoh(model: ContinuousModel, sample_rate_hz: float = DEFAULT_SAMPLE_RATE_HZ) -> DiscreteModel:
    """Zero-order-hold discretization of `model` at `sample_rate_hz`.

    Parameters
    ----------
    model : ContinuousModel
    sample_rate_hz : float
        Sample rate [Hz], e.g. 100e3 (the default) or 200e3 (the paper's DAQ).

    Returns
    -------
    DiscreteModel
        With poles exp(p dt), transmission zeros and the gain matching the DC gain.

    Examples
    --------
    >>> from ffcore import ContinuousModel, load_model
    >>> d = zoh(ContinuousModel.from_data(load_model()), 100e3)     # Table I at 100 kHz
    >>> d.zeros.size, d.unstable_zeros().size, round(d.dc_gain, 4), d.delay
    (9, 7, 0.9665, 1)
    """
    sample_rate(sample_rate_hz, ModelError)
    dt = 1.0 / float(sample_rate_hz)
    m = delay_samples(model.delay_s, dt)
    h = model.time_scale * dt
    n = model.order
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = model.A * h
    M[:n, n] = model.B * h
    E = sla.expm(M)
    Ad, Bd = E[:n, :n], E[:n, n].copy()
    Cd, Dd = model.C.copy(), float(model.D)
    zeros = transmission_zeros(Ad, Bd, Cd, Dd) if n else np.zeros(0, dtype=complex)
    if m:
        Ad, Bd, Cd, Dd = _delayed(Ad, Bd, Cd, Dd, m)
    poles = np.concatenate([np.exp(model.poles * dt), np.zeros(m, dtype=complex)])
    dc = _dc(Ad, Bd, Cd, Dd)
    ratio = np.prod(1.0 - zeros) / np.prod(1.0 - poles)
    if abs(ratio) == 0.0:
        raise ModelError("the discrete model has a zero at z = 1; its gain cannot be fixed by the DC gain")
    gain = float((dc / ratio).real)
    return DiscreteModel(dt=dt, Ad=Ad, Bd=Bd, Cd=Cd, Dd=Dd, poles=poles, zeros=zeros,
                         gain=gain, continuous=model)


def delay_samples(delay_s: float, dt: float) -> int:
    """`delay_s` as a whole number of samples of `dt`.

    Raises
    ------
    ModelError
        The delay is not a whole number of samples (to 1e-6 of a sample).
    """
    m = delay_s / dt
    if abs(m - round(m)) > 1e-6:
        raise ModelError(f"delay_s = {delay_s!r} s is {m:.6g} samples at {1 / dt:g} Hz; the zero-order hold "
                         "needs a whole number of samples")
    return int(round(m))


def _delayed(Ad, Bd, Cd, Dd, m: int):
    """The state space of z^-m G: a shift register of m input samples in front of G's states."""
    n = Ad.shape[0]
    A = np.zeros((n + m, n + m))
    A[:n, :n] = Ad
    A[:n, n + m - 1] = Bd          # G's input is the oldest register entry, u[k - m]
    A[n + 1:, n:n + m - 1] = np.eye(m - 1)
    B = np.zeros(n + m)
    B[n] = 1.0
    C = np.concatenate([Cd, np.zeros(m)])
    C[n + m - 1] += Dd
    return A, B, C, 0.0


def _dc(Ad, Bd, Cd, Dd) -> float:
    n = Ad.shape[0]
    return float(Cd @ np.linalg.solve(np.eye(n) - Ad, Bd) + Dd) if n else float(Dd)
