"""Frequency-response estimation from input/output records: H1 and coherence.

For K segments with windowed DFTs U_i(f), Y_i(f) the H1 estimate and the
(magnitude-squared) coherence are

    H1(f)      = sum_i Y_i conj(U_i) / sum_i |U_i|^2
    gamma^2(f) = |sum_i Y_i conj(U_i)|^2 / (sum_i |U_i|^2 sum_i |Y_i|^2)

(Bendat and Piersol, *Random Data*, 4th ed., eqs. 9.5 and 9.73). H1 is
unbiased for noise on the output; gamma^2 says how much of the output
power the input explains, i.e. where the estimate can be trusted. For
gamma^2 < 1 the random error of |H1| has the standard deviation

    sigma(|H1|) / |H1| = sqrt((1 - gamma^2) / (2 K gamma^2))      (B&P eq. 9.90)

which :meth:`FrequencyResponse.std` returns. A coherence from K = 1 segment
is identically 1 and says nothing: average.

Three ways in:

* :func:`h1` -- Welch segments with a window (Hann by default), for arbitrary
  records (random input, a measured command). Implemented explicitly rather
  than through ``scipy.signal.csd``: the per-segment spectra are kept for the
  bootstrap in :mod:`ffcore.era`, and no detrending is applied (``csd``
  removes each segment's mean by default, which would discard the DC response).
  The tests check it against ``scipy.signal.csd``/``welch``/``coherence``.
* :func:`from_excitation` -- reads a response to an :class:`~ffcore.excitation.Excitation`
  with its own windows: multisine periods and sweep segments by a plain DFT
  (rectangular window: exact in periodic steady state), stepped sines by
  correlation at the excitation frequency over whole-cycle blocks after the
  settling dwell.
* :func:`stepped_sine_response` -- the correlation estimator alone.

Both records are time-major 1-D arrays of equal length; non-finite samples
raise :class:`~ffcore.errors.IdentificationError` naming the first one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from .lazy import signal as sig

from .checks import integer_at_least, sample_rate
from .errors import IdentificationError
from .excitation import Excitation, Segment, check_band

__all__ = ["FrequencyResponse", "h1", "from_excitation", "stepped_sine_response", "EXCITED_RTOL"]

#: bins whose input power is below this fraction of the largest are "not excited" (NaN)
EXCITED_RTOL = 1e-10


@dataclass(frozen=True, eq=False)
class FrequencyResponse:
    """An averaged frequency-response estimate.

    Attributes
    ----------
    f_hz : ndarray, shape (F,)
        Frequencies [Hz]: a uniform DFT grid (``h1``, multisine, sweep) or the
        stepped-sine frequencies.
    response : ndarray of complex, shape (F,)
        H1 estimate [output unit / input unit]; NaN where the input has no energy.
    coherence : ndarray, shape (F,)
        gamma^2 in [0, 1]; NaN where the input has no energy.
    sample_rate_hz : float
        [Hz]
    method : str
        ``"h1-welch"``, ``"h1-periodic"`` (multisine, sweep) or ``"stepped-sine"``.
    window : str
        Window applied to each segment (``"boxcar"`` for exact periodic segments).
    input_spectra, output_spectra : ndarray of complex, shape (K, F)
        Windowed DFTs (or correlations) of every segment, kept for resampling.
    """

    f_hz: np.ndarray
    response: np.ndarray
    coherence: np.ndarray
    sample_rate_hz: float
    method: str
    window: str
    input_spectra: np.ndarray
    output_spectra: np.ndarray

    @property
    def n_averages(self) -> int:
        """K, the number of segments averaged."""
        return int(self.input_spectra.shape[0])

    @property
    def excited(self) -> np.ndarray:
        """Boolean mask of frequencies where the input has energy."""
        return np.isfinite(self.response)

    @property
    def magnitude(self) -> np.ndarray:
        return np.abs(self.response)

    @property
    def phase_deg(self) -> np.ndarray:
        """Unwrapped phase [deg] (NaN bins left out of the unwrapping)."""
        out = np.full(self.response.size, np.nan)
        ok = self.excited
        out[ok] = np.degrees(np.unwrap(np.angle(self.response[ok])))
        return out

    def std(self) -> np.ndarray:
        """Standard deviation of |H1| from the coherence (B&P eq. 9.90) [output/input]."""
        g = self.coherence
        with np.errstate(divide="ignore", invalid="ignore"):
            rel = np.sqrt((1.0 - g) / (2.0 * self.n_averages * g))
        return np.abs(self.response) * rel

    def trusted(self, min_coherence: float = 0.9, band_hz=None) -> np.ndarray:
        """Mask of frequencies with coherence >= `min_coherence` (inside `band_hz` if given)."""
        if not (0.0 <= min_coherence <= 1.0):
            raise IdentificationError(f"min_coherence must be in [0, 1], got {min_coherence!r}")
        mask = np.zeros(self.f_hz.size, dtype=bool)
        ok = self.excited
        mask[ok] = self.coherence[ok] >= min_coherence
        if band_hz is not None:
            lo, hi = check_band(band_hz, self.sample_rate_hz)
            mask &= (self.f_hz >= lo) & (self.f_hz <= hi)
        return mask

    def resampled(self, rng: np.random.Generator) -> "FrequencyResponse":
        """A bootstrap replicate: the K segments drawn with replacement, re-averaged.

        Overlapping Welch segments are not independent; the spread is then an
        underestimate (non-overlapping periods, sweeps and blocks are fine).
        """
        idx = rng.integers(0, self.n_averages, self.n_averages)
        return _from_spectra(self.f_hz, self.input_spectra[idx], self.output_spectra[idx],
                             self.sample_rate_hz, self.method, self.window)


# --------------------------------------------------------------------------- estimators


def h1(u, y, sample_rate_hz: float, *, nperseg: int, noverlap: int | None = None,
       window: str = "hann", skip: int = 0) -> FrequencyResponse:
    """Welch-averaged H1 estimate and coherence of y against u.

    Parameters
    ----------
    u, y : array_like, shape (N,)
        Input [input unit] and output [output unit] records, same length.
    sample_rate_hz : float
        [Hz]
    nperseg : int
        Samples per segment; the resolution is fs / nperseg.
    noverlap : int, optional
        Overlap of consecutive segments; default nperseg // 2 for a tapered
        window, 0 for ``"boxcar"``.
    window : str
        A ``scipy.signal.get_window`` name. Use ``"boxcar"`` with `nperseg`
        equal to the period for a periodic input in steady state (exact).
    skip : int
        Samples dropped at the start (settling) before the first segment.

    Returns
    -------
    FrequencyResponse
        On the grid k fs / nperseg, k = 0..nperseg // 2.

    Examples
    --------
    >>> import numpy as np
    >>> from ffcore import ContinuousModel, load_model, zoh
    >>> d = zoh(ContinuousModel.from_data(load_model()), 100e3)
    >>> u = np.random.default_rng(0).standard_normal(8 * 8192)
    >>> frf = h1(u, d.simulate(u), 100e3, nperseg=8192)
    >>> k = int(np.argmin(np.abs(frf.f_hz - 1000.0)))
    >>> frf.n_averages, bool(abs(frf.response[k] / d.freqresp(frf.f_hz[k:k + 1])[0] - 1) < 1e-2)
    (15, True)
    """
    fs = _rate(sample_rate_hz)
    u, y = _records(u, y)
    nperseg = _positive_int("nperseg", nperseg, minimum=2)
    skip = _positive_int("skip", skip, minimum=0)
    if noverlap is None:
        noverlap = 0 if window == "boxcar" else nperseg // 2
    noverlap = _positive_int("noverlap", noverlap, minimum=0)
    if noverlap >= nperseg:
        raise IdentificationError(f"noverlap = {noverlap} must be smaller than nperseg = {nperseg}")
    available = u.size - skip
    if available < nperseg:
        raise IdentificationError(
            f"the records have {u.size} samples; after skip = {skip} that is fewer than "
            f"nperseg = {nperseg}")
    try:
        w = sig.get_window(window, nperseg)
    except ValueError as exc:
        raise IdentificationError(f"window {window!r} is not a scipy.signal window: {exc}") from None
    step = nperseg - noverlap
    starts = skip + step * np.arange((available - nperseg) // step + 1)
    idx = starts[:, None] + np.arange(nperseg)[None, :]
    U = np.fft.rfft(u[idx] * w, axis=1)
    Y = np.fft.rfft(y[idx] * w, axis=1)
    f = np.fft.rfftfreq(nperseg, 1.0 / fs)
    method = "h1-periodic" if window == "boxcar" and noverlap == 0 else "h1-welch"
    return _from_spectra(f, U, Y, fs, method, window)


def from_excitation(excitation: Excitation, y, *, u=None) -> FrequencyResponse:
    """Estimate the frequency response from the response `y` to `excitation`.

    Parameters
    ----------
    excitation : Excitation
        The design that produced the input (its segments say where to measure).
    y : array_like, shape (N,)
        Measured output, sample k taken at k dt [output unit].
    u : array_like, shape (N,), optional
        Measured input; default ``excitation.u`` (the command as designed).

    Returns
    -------
    FrequencyResponse
        Multisine and sweep: the full DFT grid of one segment, rectangular
        window, NaN at unexcited bins. Stepped sine: one value per frequency.
    """
    u = excitation.u if u is None else u
    u, y = _records(u, y)
    if u.size < excitation.n_samples:
        raise IdentificationError(
            f"the records have {u.size} samples; the {excitation.kind} excitation needs {excitation.n_samples}")
    if excitation.kind == "stepped-sine":
        return stepped_sine_response(u, y, excitation.sample_rate_hz, excitation.segments)
    lengths = {s.length for s in excitation.segments}
    if len(lengths) != 1:
        raise IdentificationError(f"broadband segments must have one length, got {sorted(lengths)}")
    L = lengths.pop()
    idx = np.array([s.start for s in excitation.segments])[:, None] + np.arange(L)[None, :]
    U = np.fft.rfft(u[idx], axis=1)
    Y = np.fft.rfft(y[idx], axis=1)
    f = np.fft.rfftfreq(L, 1.0 / excitation.sample_rate_hz)
    return _from_spectra(f, U, Y, excitation.sample_rate_hz, "h1-periodic", "boxcar")


def stepped_sine_response(u, y, sample_rate_hz: float, segments) -> FrequencyResponse:
    """H1 and coherence at each stepped-sine frequency, by correlation over blocks.

    Each block b of frequency f gives U_b = (2 / L) sum_n u[n] exp(-j 2 pi f n / fs)
    and likewise Y_b (n over the block, absolute sample index); blocks of one
    frequency are then averaged as in H1. With whole cycles per block the
    correlation is exact for a sine in steady state; a transient that has not
    decayed shows up as block-to-block variation and lowers the coherence.

    Parameters
    ----------
    u, y : array_like, shape (N,)
        Input and output records.
    sample_rate_hz : float
        [Hz]
    segments : sequence of Segment
        Blocks with their ``frequency_hz``; every frequency needs the same
        number of blocks.

    Returns
    -------
    FrequencyResponse
        ``method="stepped-sine"``, frequencies in order of first appearance.
    """
    fs = _rate(sample_rate_hz)
    u, y = _records(u, y)
    groups: dict[float, list[Segment]] = {}
    for s in segments:
        if not (math.isfinite(s.frequency_hz) and 0.0 < s.frequency_hz < fs / 2):
            raise IdentificationError(f"segment at sample {s.start} has frequency {s.frequency_hz!r} Hz; "
                                      f"expected 0 < f < {fs / 2!r}")
        if s.start < 0 or s.stop > u.size:
            raise IdentificationError(f"segment [{s.start}, {s.stop}) lies outside the {u.size}-sample records")
        groups.setdefault(s.frequency_hz, []).append(s)
    if not groups:
        raise IdentificationError("segments: no stepped-sine blocks given")
    counts = {len(g) for g in groups.values()}
    if len(counts) != 1:
        raise IdentificationError(f"every frequency needs the same number of blocks, got {sorted(counts)}")
    K = counts.pop()
    f = np.array(list(groups))
    U = np.empty((K, f.size), dtype=complex)
    Y = np.empty((K, f.size), dtype=complex)
    for j, (fj, blocks) in enumerate(groups.items()):
        for b, s in enumerate(blocks):
            n = np.arange(s.start, s.stop)
            e = np.exp(-2j * np.pi * fj * n / fs) * (2.0 / s.length)
            U[b, j] = u[s.start:s.stop] @ e
            Y[b, j] = y[s.start:s.stop] @ e
    return _from_spectra(f, U, Y, fs, "stepped-sine", "boxcar")


# --------------------------------------------------------------------------- helpers


def _from_spectra(f, U, Y, fs, method, window) -> FrequencyResponse:
    Suy = np.sum(Y * U.conj(), axis=0)
    Suu = np.sum(np.abs(U) ** 2, axis=0)
    Syy = np.sum(np.abs(Y) ** 2, axis=0)
    excited = Suu > EXCITED_RTOL * np.max(Suu) if Suu.size and np.max(Suu) > 0 else np.zeros(Suu.size, bool)
    H = np.full(f.size, np.nan + 0j)
    coh = np.full(f.size, np.nan)
    H[excited] = Suy[excited] / Suu[excited]
    with np.errstate(divide="ignore", invalid="ignore"):
        g = np.abs(Suy[excited]) ** 2 / (Suu[excited] * Syy[excited])
    coh[excited] = np.where(Syy[excited] > 0, np.minimum(g, 1.0), 0.0)
    return FrequencyResponse(f_hz=np.asarray(f, dtype=float), response=H, coherence=coh,
                             sample_rate_hz=float(fs), method=method, window=window,
                             input_spectra=U, output_spectra=Y)


def _records(u, y) -> tuple[np.ndarray, np.ndarray]:
    out = []
    for name, x in (("u", u), ("y", y)):
        a = np.asarray(x, dtype=float)
        if a.ndim == 2 and a.shape[1] == 1:
            a = a[:, 0]
        if a.ndim != 1 or a.size == 0:
            raise IdentificationError(f"{name} must be a non-empty 1-D record (one sample per row), "
                                      f"got shape {np.shape(x)}")
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            raise IdentificationError(f"{name} has a non-finite sample {float(a[bad[0]])!r} at index {bad[0]} "
                                      f"({bad.size} of {a.size} samples are not finite)")
        out.append(a)
    if out[0].size != out[1].size:
        raise IdentificationError(f"u and y must have the same length, got {out[0].size} and {out[1].size}")
    return out[0], out[1]


def _rate(sample_rate_hz) -> float:
    return sample_rate(sample_rate_hz, IdentificationError)


def _positive_int(name: str, value, *, minimum: int) -> int:
    return integer_at_least(name, value, minimum, IdentificationError)
