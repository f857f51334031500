"""Discrete LTI filters as SOS cascades: causal, anticausal and pure shifts.

A :class:`DigitalFilter` is

    H(z) = gain * z^(-shift) * prod(1 - z_i z^-1) / prod(1 - p_i z^-1)
                             * prod(1 - c_i z)    / prod(1 - a_i z)

The first ratio is applied forward in time (``scipy.signal.sosfilt``), the
second backward in time (time reversal of the same routine), so poles outside
the unit circle are realised as stable anticausal filters. Every application
is O(N). Nothing here expands a polynomial of more than second order.

Signal convention: an input record x[0..N-1] is zero before sample 0 and, by
default, held at x[N-1] after the record (a move ends at rest). An output may
start before sample 0 (pre-actuation by advances and anticausal parts); see
:class:`FilterOutput`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from .lazy import signal as sig

from .errors import DesignError

__all__ = ["DigitalFilter", "FilterOutput", "ANTICAUSAL_TOL"]

#: relative size below which an anticausal impulse response is treated as ended
ANTICAUSAL_TOL = 1e-12

_EMPTY = np.zeros((0, 6))


@dataclass(frozen=True)
class FilterOutput:
    """Result of applying a filter.

    Attributes
    ----------
    output : ndarray
        Samples on the grid k = -start .. N-1 (output[start] is sample 0).
    start : int
        Number of samples before sample 0 (pre-actuation length).
    """

    output: np.ndarray
    start: int


@dataclass(frozen=True, eq=False)
class DigitalFilter:
    """A cascade of causal SOS, anticausal SOS, a gain and an integer shift.

    Attributes
    ----------
    sos : ndarray (n, 6)
        Causal sections in z^-1 (scipy layout ``b0 b1 b2 a0 a1 a2``).
    gain : float
    shift : int
        Delay in samples (negative: advance).
    anti_sos : ndarray (m, 6)
        Anticausal sections, the same layout read as polynomials in z.
    """

    sos: np.ndarray
    gain: float = 1.0
    shift: int = 0
    anti_sos: np.ndarray = field(default_factory=lambda: _EMPTY.copy())

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_factors(cls, *, zeros=(), poles=(), anti_zeros=(), anti_poles=(),
                     gain: float = 1.0, shift: int = 0) -> "DigitalFilter":
        """Build from the factor form in the module docstring.

        Roots must be closed under conjugation. Causal poles must lie inside the
        unit circle and anticausal poles `anti_poles` (a_i) inside it too (the
        anticausal pole of (1 - a z)^-1 sits at z = 1/a, outside).
        """
        zeros, poles = np.asarray(zeros, complex), np.asarray(poles, complex)
        anti_zeros, anti_poles = np.asarray(anti_zeros, complex), np.asarray(anti_poles, complex)
        for name, p in (("poles", poles), ("anti_poles", anti_poles)):
            if p.size and np.max(np.abs(p)) >= 1.0:
                raise DesignError(f"{name}: |{p[np.argmax(np.abs(p))]}| >= 1 would make the filter unstable")
        return cls(sos=_sections(zeros, poles), gain=float(gain), shift=int(shift),
                   anti_sos=_sections(anti_zeros, anti_poles))

    @classmethod
    def from_zpk(cls, zeros, poles, gain: float, *, shift: int = 0) -> "DigitalFilter":
        """H(z) = gain * prod(z - z_i) / prod(z - p_i) * z^(-shift), a causal-pole filter.

        Examples
        --------
        >>> import numpy as np
        >>> f = DigitalFilter.from_zpk([], [0.5], 0.5)        # 0.5 / (z - 0.5): one sample of delay
        >>> f.apply_causal(np.ones(4)).tolist()
        [0.0, 0.5, 0.75, 0.875]
        """
        zeros, poles = np.asarray(zeros, complex), np.asarray(poles, complex)
        return cls.from_factors(zeros=zeros, poles=poles, gain=gain,
                                shift=shift + poles.size - zeros.size)

    def then(self, other: "DigitalFilter") -> "DigitalFilter":
        """Series connection self followed by other (LTI: the order does not matter)."""
        return DigitalFilter(sos=np.vstack([self.sos, other.sos]), gain=self.gain * other.gain,
                             shift=self.shift + other.shift,
                             anti_sos=np.vstack([self.anti_sos, other.anti_sos]))

    def scaled(self, factor: float) -> "DigitalFilter":
        return DigitalFilter(sos=self.sos, gain=self.gain * factor, shift=self.shift, anti_sos=self.anti_sos)

    def shifted(self, samples: int) -> "DigitalFilter":
        """The same filter with `samples` more delay (negative: more advance)."""
        return DigitalFilter(sos=self.sos, gain=self.gain, shift=self.shift + int(samples),
                             anti_sos=self.anti_sos)

    # ------------------------------------------------------------------ properties
    @property
    def is_causal(self) -> bool:
        return self.anti_sos.shape[0] == 0 and self.shift >= 0

    @property
    def pole_radius(self) -> float:
        """Largest |pole| of the causal part (1 = marginal); 0 for an FIR."""
        return _max_pole_radius(self.sos)

    def anticausal_length(self, tol: float = ANTICAUSAL_TOL) -> int:
        """Samples before which the anticausal impulse response is below `tol` (relative).

        The slowest anticausal pole's r^k falls below `tol` after ceil(log tol / log r) samples; the
        sections' numerators reach up to z^2 each, 2 samples per section more. Without anticausal poles
        (an anticausal FIR) that span alone.
        """
        r = _max_pole_radius(self.anti_sos)
        if r == 0.0:
            return 2 * self.anti_sos.shape[0]
        return int(math.ceil(math.log(tol) / math.log(r))) + 2 * self.anti_sos.shape[0]

    def preview(self, tol: float = ANTICAUSAL_TOL) -> int:
        """Samples of pre-actuation this filter produces before its input starts."""
        advance = max(0, -self.shift)
        if self.anti_sos.shape[0] == 0:
            return advance
        return advance + self.anticausal_length(tol)

    def freqresp(self, f_hz, dt: float) -> np.ndarray:
        """H(exp(j 2 pi f dt)) at `f_hz` [Hz] for sample period `dt` [s]."""
        w = 2 * np.pi * np.atleast_1d(np.asarray(f_hz, dtype=float)) * dt
        zinv = np.exp(-1j * w)
        h = self.gain * zinv ** self.shift
        for b0, b1, b2, a0, a1, a2 in self.sos:
            h = h * (b0 + b1 * zinv + b2 * zinv**2) / (a0 + a1 * zinv + a2 * zinv**2)
        z = 1.0 / zinv
        for b0, b1, b2, a0, a1, a2 in self.anti_sos:
            h = h * (b0 + b1 * z + b2 * z**2) / (a0 + a1 * z + a2 * z**2)
        return h

    def dc_gain(self) -> float:
        return float(self.freqresp(np.array([0.0]), 1.0)[0].real)

    # ------------------------------------------------------------------ application
    def apply(self, x, *, pre: int | None = None, tail: str = "hold") -> FilterOutput:
        """Filter the record `x` (O(N)).

        Parameters
        ----------
        x : array_like, shape (N,)
            Input, zero before sample 0.
        pre : int, optional
            Output samples to return before sample 0; default :meth:`preview`.
            A shorter value truncates the pre-actuation.
        tail : {"hold", "zero"}
            Input after the record: held at x[N-1] (a move at rest) or zero
            (used by adjoints).

        Returns
        -------
        FilterOutput
        """
        x = np.asarray(x, dtype=float)
        if x.ndim != 1 or x.size == 0:
            raise DesignError(f"x must be a non-empty 1-D array, got shape {x.shape}")
        if tail not in ("hold", "zero"):
            raise DesignError(f"tail must be 'hold' or 'zero', got {tail!r}")
        pre = self.preview() if pre is None else int(pre)
        if pre < 0:
            raise DesignError(f"pre must be >= 0, got {pre}")
        advance = max(0, -self.shift)
        end_value = x[-1] if tail == "hold" else 0.0
        v = np.concatenate([np.zeros(pre), x, np.full(advance, end_value)])
        if self.anti_sos.shape[0]:
            zi = sig.sosfilt_zi(self.anti_sos) * end_value
            v = sig.sosfilt(self.anti_sos, v[::-1], zi=zi)[0][::-1]
        if self.sos.shape[0]:
            v = sig.sosfilt(self.sos, v)
        v = self.gain * v
        n_out = pre + x.size
        if self.shift >= 0:
            out = np.concatenate([np.zeros(self.shift), v])[:n_out]
        else:
            out = v[advance:advance + n_out]
        return FilterOutput(output=out, start=pre)

    def apply_causal(self, x) -> np.ndarray:
        """Apply a causal filter on the record grid (no pre-actuation possible)."""
        if not self.is_causal:
            raise DesignError("apply_causal needs a causal filter (no advance, no anticausal part)")
        return self.apply(x, pre=0).output

    def adjoint(self, e) -> np.ndarray:
        """Apply the adjoint H* on the finite record: time-reversed filtering, O(N).

        For a causal H this is the transpose of the lifted lower-triangular
        Toeplitz matrix of H on the record.
        """
        e = np.asarray(e, dtype=float)
        return self.apply_causal(e[::-1])[::-1]


def _sections(zeros: np.ndarray, poles: np.ndarray) -> np.ndarray:
    """SOS for prod(1 - z_i w) / prod(1 - p_i w), w the filter's variable."""
    if zeros.size == 0 and poles.size == 0:
        return _EMPTY.copy()
    n = max(zeros.size, poles.size)
    z = np.concatenate([zeros, np.zeros(n - zeros.size)])
    p = np.concatenate([poles, np.zeros(n - poles.size)])
    # zpk2sos writes k prod(1 - z w)/prod(1 - p w) once roots are padded with zeros
    # at the origin to equal counts, which is exactly the factor form wanted here.
    return sig.zpk2sos(z, p, 1.0, pairing="nearest")


def _max_pole_radius(sos: np.ndarray) -> float:
    r = 0.0
    for row in sos:
        roots = np.roots(row[3:]) if np.any(row[4:]) else np.array([])
        if roots.size:
            r = max(r, float(np.max(np.abs(roots))))
    return r
