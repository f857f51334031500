"""Excitation signals for frequency-response identification.

Three designs, each returned as an :class:`Excitation`: the input record
(time-major, one sample per row, in the plant's input unit) together with the
measurement windows (:class:`Segment`) that the estimators in
:mod:`ffcore.frf` average over, the excited frequencies, and the settling time
discarded before each measurement.

``multisine``
    A periodic sum of cosines on the DFT grid k fs / P with Schroeder phases
    (low crest factor). Preceded by settling periods; every later period is
    a measurement segment. Periodic steady state makes the DFT of a period
    exact (no leakage, no window), which is what the inverse FFT feeding ERA
    needs.
``swept_sine``
    A linear or logarithmic chirp over the band followed by a ring-out gap
    of ``settle_s`` (the input at rest), repeated. One sweep plus its gap is a
    segment: a complete transient, so its DFT ratio is again leakage free. The
    paper identified its stage from a sine sweep.
``stepped_sine``
    One sine per frequency, each snapped so that a measurement block holds a
    whole number of cycles in a whole number of samples (correlation over the
    block is then exact), a settling time before the blocks, and blocks
    averaged for an H1 estimate and a coherence per frequency.

Frequencies are in Hz, times in s, the amplitude in the plant's input unit
(m for the paper's stage: a position command).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from .lazy import signal as sig

from .checks import integer_at_least, sample_rate
from .errors import IdentificationError

__all__ = ["Excitation", "Segment", "multisine", "swept_sine", "stepped_sine", "schroeder_phases",
           "check_band", "EXCITATION_KINDS"]

EXCITATION_KINDS = ("multisine", "swept-sine", "stepped-sine")


@dataclass(frozen=True)
class Segment:
    """One measurement window of an excitation record.

    Attributes
    ----------
    start : int
        First sample of the window.
    length : int
        Samples in the window.
    frequency_hz : float
        The one excited frequency for a stepped-sine block [Hz]; NaN for a
        broadband window (multisine period, sweep plus ring-out).
    """

    start: int
    length: int
    frequency_hz: float = math.nan

    @property
    def stop(self) -> int:
        return self.start + self.length


@dataclass(frozen=True, eq=False)
class Excitation:
    """An input record and how to read the response to it.

    Attributes
    ----------
    kind : str
        One of :data:`EXCITATION_KINDS`.
    u : ndarray, shape (N,)
        Input samples [input unit], u[k] applied over [k dt, (k + 1) dt).
    sample_rate_hz : float
        [Hz]
    amplitude : float
        Multisine: peak |u|; sines and sweeps: the sine amplitude [input unit].
    band_hz : tuple of float
        (lowest, highest) excited frequency [Hz].
    frequencies_hz : ndarray
        Excited frequencies [Hz]: the multisine lines, the DFT bins of a sweep
        segment inside the band, or the (snapped) stepped-sine frequencies.
    segments : tuple of Segment
        Measurement windows, in time order.
    settle_s : float
        Settling time discarded before measuring [s]: the settling periods of a
        multisine, the ring-out gap of a sweep, the dwell before the blocks of
        each stepped sine.
    """

    kind: str
    u: np.ndarray
    sample_rate_hz: float
    amplitude: float
    band_hz: tuple[float, float]
    frequencies_hz: np.ndarray
    segments: tuple[Segment, ...]
    settle_s: float

    @property
    def dt(self) -> float:
        """Sample period [s]."""
        return 1.0 / self.sample_rate_hz

    @property
    def n_samples(self) -> int:
        return int(self.u.size)

    @property
    def duration_s(self) -> float:
        """Record length [s]."""
        return self.u.size / self.sample_rate_hz

    @property
    def time_s(self) -> np.ndarray:
        """Sample instants k dt [s]."""
        return np.arange(self.u.size) / self.sample_rate_hz


# --------------------------------------------------------------------------- designs


def multisine(band_hz, *, amplitude: float, sample_rate_hz: float, period_samples: int = 8192,
              n_periods: int = 16, settle_periods: int = 1, phases: str = "schroeder",
              seed: int | None = None) -> Excitation:
    """Periodic multisine on the DFT grid of one period.

    Parameters
    ----------
    band_hz : (float, float)
        Lowest and highest frequency to excite [Hz], 0 <= low < high <= fs / 2.
        Every grid line k fs / P inside the band (k >= 1) is a cosine of the
        same amplitude; (0, fs / 2) excites the full grid, as ERA from an inverse FFT
        needs (the DC bin is extrapolated there, see :func:`ffcore.era.impulse_from_frf`).
    amplitude : float
        Peak |u| [input unit].
    sample_rate_hz : float
        [Hz]
    period_samples : int
        P, samples per period. The frequency resolution is fs / P, and the
        impulse response obtained by inverse FFT is periodic in P: choose P
        so that it decays within one period (8192 at 100 kHz is 82 ms, about
        20 time constants of the paper's slowest mode).
    n_periods : int
        Measured periods (the averages of the H1 estimate).
    settle_periods : int
        Periods applied before measuring, so the transient from rest decays.
    phases : {"schroeder", "random"}
        Schroeder phases phi_i = -pi i (i - 1) / M (crest factor about 1.5 for a
        flat spectrum) or uniformly random phases from `seed`.
    seed : int, optional
        For ``phases="random"``.

    Returns
    -------
    Excitation
        ``segments`` are the measured periods.

    References
    ----------
    M. R. Schroeder, "Synthesis of low-peak-factor signals and binary sequences
    with low autocorrelation", IEEE Trans. Information Theory 16(1), 1970.

    Examples
    --------
    >>> exc = multisine((0.0, 50e3), amplitude=1e-6, sample_rate_hz=100e3, n_periods=4)
    >>> exc.u.size, exc.frequencies_hz.size
    (40960, 4096)
    """
    fs = _check_rate(sample_rate_hz)
    _check_amplitude(amplitude)
    P = _check_count("period_samples", period_samples, minimum=8)
    n_periods = _check_count("n_periods", n_periods, minimum=1)
    settle_periods = _check_count("settle_periods", settle_periods, minimum=0)
    lo, hi = check_band(band_hz, fs)
    df = fs / P
    k = np.arange(max(1, math.ceil(lo / df - 1e-9)), min(P // 2, math.floor(hi / df + 1e-9)) + 1)
    if k.size == 0:
        raise IdentificationError(
            f"band_hz = ({lo!r}, {hi!r}) contains no line of the grid k * {df!r} Hz "
            f"(sample_rate_hz / period_samples); widen the band or raise period_samples")
    if phases == "schroeder":
        phi = schroeder_phases(k.size)
    elif phases == "random":
        phi = np.random.default_rng(seed).uniform(-np.pi, np.pi, k.size)
    else:
        raise IdentificationError(f"phases must be 'schroeder' or 'random', got {phases!r}")
    X = np.zeros(P // 2 + 1, dtype=complex)
    X[k] = np.exp(1j * phi)
    if P % 2 == 0 and k[-1] == P // 2:
        X[P // 2] = 2.0  # the Nyquist line a (-1)^n is real: phase 0, and 2 for the same amplitude a
    period = np.fft.irfft(X, n=P)
    period *= amplitude / np.max(np.abs(period))
    u = np.tile(period, settle_periods + n_periods)
    segments = tuple(Segment(start=(settle_periods + i) * P, length=P) for i in range(n_periods))
    return Excitation(kind="multisine", u=u, sample_rate_hz=fs, amplitude=float(amplitude),
                      band_hz=(float(k[0] * df), float(k[-1] * df)), frequencies_hz=k * df,
                      segments=segments, settle_s=settle_periods * P / fs)


def swept_sine(band_hz, *, amplitude: float, sample_rate_hz: float, sweep_s: float, settle_s: float,
               n_sweeps: int = 1, method: str = "linear") -> Excitation:
    """Repeated sine sweeps, each followed by a ring-out gap with the input at rest.

    Parameters
    ----------
    band_hz : (float, float)
        Start and end frequency of the sweep [Hz], 0 <= low < high <= fs / 2
        (low > 0 for a logarithmic sweep).
    amplitude : float
        Sine amplitude [input unit].
    sample_rate_hz : float
        [Hz]
    sweep_s : float
        Duration of one sweep [s].
    settle_s : float
        Ring-out gap after each sweep [s]: long enough for the response to
        decay (about 5 to 10 time constants of the slowest mode), so that each
        sweep-plus-gap segment is a complete transient.
    n_sweeps : int
        Repetitions (the averages of the H1 estimate).
    method : {"linear", "logarithmic"}
        Instantaneous frequency linear or exponential in time.

    Returns
    -------
    Excitation
        One segment per sweep plus gap; ``frequencies_hz`` are the DFT bins of
        a segment that lie in the band.
    """
    fs = _check_rate(sample_rate_hz)
    _check_amplitude(amplitude)
    lo, hi = check_band(band_hz, fs)
    n_sweeps = _check_count("n_sweeps", n_sweeps, minimum=1)
    if method not in ("linear", "logarithmic"):
        raise IdentificationError(f"method must be 'linear' or 'logarithmic', got {method!r}")
    if method == "logarithmic" and lo <= 0.0:
        raise IdentificationError(f"a logarithmic sweep needs band_hz[0] > 0, got {lo!r}")
    n_sweep = _check_duration("sweep_s", sweep_s, fs, minimum_samples=8)
    n_gap = _check_duration("settle_s", settle_s, fs, minimum_samples=0)
    t = np.arange(n_sweep) / fs
    t1 = (n_sweep - 1) / fs
    one = amplitude * sig.chirp(t, f0=lo, t1=t1, f1=hi, method=method, phi=-90.0)  # a sine: starts at 0
    segment = np.concatenate([one, np.zeros(n_gap)])
    L = segment.size
    u = np.tile(segment, n_sweeps)
    bins = np.arange(L // 2 + 1) * fs / L
    freqs = bins[(bins >= lo) & (bins <= hi)]
    segments = tuple(Segment(start=i * L, length=L) for i in range(n_sweeps))
    return Excitation(kind="swept-sine", u=u, sample_rate_hz=fs, amplitude=float(amplitude),
                      band_hz=(lo, hi), frequencies_hz=freqs, segments=segments, settle_s=n_gap / fs)


def stepped_sine(frequencies_hz, *, amplitude: float, sample_rate_hz: float, settle_s: float,
                 n_blocks: int = 4, min_cycles: int = 10, min_block_s: float = 1e-3) -> Excitation:
    """One sine per frequency: settle, then measure over whole-cycle blocks.

    Each frequency f is snapped to f' = c fs / L, c cycles in L samples, with
    c = max(`min_cycles`, ceil(`min_block_s` f)) and L = round(c fs / f): the
    correlation of a block with exp(-j 2 pi f' t) is then exact (no leakage
    from the negative-frequency image). The settling dwell is rounded up to
    whole blocks, so every step starts and ends at a zero crossing.

    Parameters
    ----------
    frequencies_hz : array_like
        Requested frequencies [Hz], each 0 < f < fs / 2, e.g. ``np.geomspace``.
    amplitude : float
        Sine amplitude [input unit].
    sample_rate_hz : float
        [Hz]
    settle_s : float
        Dwell at each frequency before measuring [s]: the transient of the
        switch decays during it (5 to 10 time constants of the slowest mode).
    n_blocks : int
        Measurement blocks per frequency (the averages; >= 2 for a coherence
        that means anything).
    min_cycles : int
        Fewest cycles in a block.
    min_block_s : float
        Shortest block [s].

    Returns
    -------
    Excitation
        ``frequencies_hz`` are the snapped frequencies; ``segments`` holds the
        blocks, each with its frequency.
    """
    fs = _check_rate(sample_rate_hz)
    _check_amplitude(amplitude)
    f_req = np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
    if f_req.ndim != 1 or f_req.size == 0:
        raise IdentificationError(f"frequencies_hz must be a non-empty 1-D list, got shape {f_req.shape}")
    nyquist = fs / 2.0
    for i, f in enumerate(f_req.tolist()):
        if not math.isfinite(f) or f <= 0.0:
            raise IdentificationError(f"frequencies_hz[{i}] = {f!r} Hz; expected a finite frequency > 0")
        if f >= nyquist:
            raise IdentificationError(
                f"frequencies_hz[{i}] = {f!r} Hz is at or above the Nyquist frequency {nyquist!r} Hz "
                f"of sample_rate_hz = {fs!r}")
    n_blocks = _check_count("n_blocks", n_blocks, minimum=1)
    min_cycles = _check_count("min_cycles", min_cycles, minimum=1)
    n_settle = _check_duration("settle_s", settle_s, fs, minimum_samples=0)
    if not (math.isfinite(min_block_s) and min_block_s >= 0):
        raise IdentificationError(f"min_block_s must be a finite number >= 0, got {min_block_s!r}")
    pieces, segments, snapped = [], [], []
    start = 0
    for f in f_req:
        c = max(min_cycles, math.ceil(min_block_s * f))
        L = max(3, round(c * fs / f))
        while 2 * c >= L:  # keep the snapped frequency below Nyquist
            L += 1
        fp = c * fs / L
        m = math.ceil(n_settle / L)
        n = (m + n_blocks) * L
        pieces.append(amplitude * np.sin(2.0 * np.pi * fp * np.arange(n) / fs))
        segments.extend(Segment(start=start + (m + b) * L, length=L, frequency_hz=fp) for b in range(n_blocks))
        snapped.append(fp)
        start += n
    freqs = np.array(snapped)
    return Excitation(kind="stepped-sine", u=np.concatenate(pieces), sample_rate_hz=fs,
                      amplitude=float(amplitude), band_hz=(float(freqs.min()), float(freqs.max())),
                      frequencies_hz=freqs, segments=tuple(segments), settle_s=n_settle / fs)


def schroeder_phases(n_lines: int) -> np.ndarray:
    """Schroeder's phases phi_i = -pi i (i - 1) / M, i = 1..M, for M equal lines [rad]."""
    i = np.arange(1, n_lines + 1)
    return -np.pi * i * (i - 1) / n_lines


# --------------------------------------------------------------------------- checks


def check_band(band_hz, sample_rate_hz: float) -> tuple[float, float]:
    """Validate a frequency band (low, high) [Hz] against the Nyquist frequency.

    Raises
    ------
    IdentificationError
        Not two finite numbers with 0 <= low < high <= sample_rate_hz / 2; the
        message names the offending edge and the Nyquist frequency.
    """
    try:
        lo, hi = (float(v) for v in band_hz)
    except (TypeError, ValueError):
        raise IdentificationError(f"band_hz must be two numbers (low, high) in Hz, got {band_hz!r}") from None
    nyquist = sample_rate_hz / 2.0
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise IdentificationError(f"band_hz = ({lo!r}, {hi!r}) must be finite")
    if lo < 0.0 or hi <= lo:
        raise IdentificationError(f"band_hz = ({lo!r}, {hi!r}); expected 0 <= low < high")
    if hi > nyquist * (1.0 + 1e-12):
        raise IdentificationError(
            f"band_hz upper edge {hi!r} Hz is above the Nyquist frequency {nyquist!r} Hz "
            f"of sample_rate_hz = {sample_rate_hz!r}; lower the band or raise the sample rate")
    return lo, min(hi, nyquist)


def _check_rate(sample_rate_hz) -> float:
    return sample_rate(sample_rate_hz, IdentificationError)


def _check_amplitude(amplitude) -> None:
    if not (isinstance(amplitude, (int, float)) and math.isfinite(amplitude) and amplitude > 0.0):
        raise IdentificationError(f"amplitude must be a positive finite number, got {amplitude!r}")


def _check_count(name: str, value, *, minimum: int) -> int:
    return integer_at_least(name, value, minimum, IdentificationError)


def _check_duration(name: str, value, fs: float, *, minimum_samples: int) -> int:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
        raise IdentificationError(f"{name} must be a finite duration >= 0 s, got {value!r}")
    n = int(round(value * fs))
    if n < minimum_samples:
        raise IdentificationError(
            f"{name} = {value!r} s is {n} samples at {fs!r} Hz; at least {minimum_samples} are needed")
    return n
