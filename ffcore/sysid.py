"""System identification workflow: FRF -> ERA -> stable continuous model file, with zero confidence.

This is what ``ffc identify`` calls after running an excitation from
:mod:`ffcore.excitation` on the plant and estimating the response with
:mod:`ffcore.frf`::

    exc = multisine((0.0, fs / 2), amplitude=a, sample_rate_hz=fs, n_periods=64)
    y = <run exc.u on the plant; y[k] sampled at k / fs, u[k] held over [k, k + 1) / fs>
    result = identify(from_excitation(exc, y), order=10)
    print(result.summary())                 # Hankel singular values, poles, zeros and how sure
    save_model(result.model, "identified.json")

The algorithm (ERA, inverse ZOH by matrix logarithm, transmission zeros) is
in :mod:`ffcore.era`; this module chooses the order, checks stability,
reports the fit, measures how sure each zero is and assembles the
``ffcore.model/1`` data.

How sure the zeros are. Poles come out of ERA robustly; zeros (which every
inverse filter depends on) move with noise and spurious ones appear. For
each identified zero :class:`ZeroConfidence` reports the bootstrap spread
over the FRF's averaged segments (segments drawn with replacement, the
identification repeated), the fraction of replicates in which the zero
stays in its half plane (what an inverse needs), and how far it moves when
the order is raised by 2 and 4 (spurious zeros of an over-sized model move
by orders of magnitude more than real ones).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .checks import integer_at_least
from .era import (
    ContinuousRealization,
    DiscreteRealization,
    ImpulseResponse,
    hankel_svd,
    impulse_from_frf,
    realize,
    suggest_order,
    to_continuous,
    upper_half,
)
from .errors import IdentificationError
from .excitation import check_band
from .frf import FrequencyResponse
from .modelfile import SCHEMA, ModelData, parse_model
from .spec import HANKEL_SIZE

__all__ = [
    "ZeroConfidence", "IdentificationResult", "identify", "identify_impulse",
    "DEFAULT_HANKEL_SIZE", "ZERO_GATE_RTOL", "ZERO_SPREAD_RTOL", "ORDER_STEPS", "AUTO_ORDER_MAX_RMS",
]

#: default rows (and columns) of the Hankel matrix, capped by the data length
DEFAULT_HANKEL_SIZE = HANKEL_SIZE
#: a replicate's zero matches a nominal zero when closer than this fraction of |z|
ZERO_GATE_RTOL = 0.1
#: a zero is "confident" when its spread is below this fraction of |z| (and see ZeroConfidence)
ZERO_SPREAD_RTOL = 0.01
#: extra orders realized to see how the zeros move when the model is over-sized
ORDER_STEPS = (2, 4)
#: an automatic order other than the largest gap's must fit the measured FRF to this RMS (relative, trusted bins)
AUTO_ORDER_MAX_RMS = 0.1


# --------------------------------------------------------------------------- results


@dataclass(frozen=True)
class ZeroConfidence:
    """How sure one identified zero (or conjugate pair, listed once) is.

    Attributes
    ----------
    zero : complex
        Identified zero [rad/s] (the member with imag >= 0).
    frequency_hz : float
        |z| / 2 pi [Hz].
    damping : float
        -Re(z) / |z| (negative: right half plane).
    std_real_rad_s, std_imag_rad_s : float
        Bootstrap standard deviation of the matched replicate zeros [rad/s];
        NaN without averages to resample.
    match_fraction : float
        Replicates with a zero within :data:`ZERO_GATE_RTOL` |z| (NaN without bootstrap).
    same_side_fraction : float
        Matched replicates whose zero lies in the same half plane (NaN without bootstrap).
    order_shift_rad_s : float
        Largest distance to the nearest zero when the order is raised by
        :data:`ORDER_STEPS` (NaN when none of those orders could be converted).
    confident : bool
        match_fraction >= 0.9, same_side_fraction >= 0.95 and both spreads
        (bootstrap radius, order shift) below :data:`ZERO_SPREAD_RTOL` |z|,
        each where available; False when neither is available.
    """

    zero: complex
    frequency_hz: float
    damping: float
    std_real_rad_s: float
    std_imag_rad_s: float
    match_fraction: float
    same_side_fraction: float
    order_shift_rad_s: float
    confident: bool

    def to_json(self) -> dict:
        return {k: _json_number(v) for k, v in (
            ("re", self.zero.real), ("im", self.zero.imag), ("frequency_hz", self.frequency_hz),
            ("damping", self.damping), ("std_real_rad_s", self.std_real_rad_s),
            ("std_imag_rad_s", self.std_imag_rad_s), ("match_fraction", self.match_fraction),
            ("same_side_fraction", self.same_side_fraction),
            ("order_shift_rad_s", self.order_shift_rad_s))} | {"confident": bool(self.confident)}


@dataclass(frozen=True, eq=False)
class IdentificationResult:
    """Everything ERA found, and the model file to write.

    Attributes
    ----------
    model : ModelData
        Validated ``ffcore.model/1`` data; write it with
        :func:`ffcore.modelfile.save_model`. Its ``identification`` dict records
        method, order, sample rate, Hankel shape and singular values, band,
        fit errors and the zero confidence.
    order, suggested_order : int
        Order used, and the order :func:`suggest_order` proposes (the largest gap).
    order_note : str
        Why the automatic order differs from `suggested_order` ("" when it does not, or when
        the order was given).
    singular_values : ndarray
        Hankel singular values (all), for the user to judge the order.
    hankel_shape : (int, int)
    impulse : ImpulseResponse
    discrete : DiscreteRealization
    continuous : ContinuousRealization
    zero_confidence : tuple of ZeroConfidence
        One per real zero or conjugate pair, by frequency.
    fit_error : float
        max |G_d,model - H1| / |H1| over the trusted frequencies (coherence
        >= min_coherence, in the band); NaN without an FRF.
    fit_error_rms : float
        RMS of the same relative error.
    markov_fit : float
        ||h - h_model|| / ||h|| over the samples the Hankel matrix used.
    n_bootstrap : int
        Replicates that produced a model.
    bootstrap_failures : int
        Replicates whose realization had no stable continuous equivalent.
    """

    model: ModelData
    order: int
    suggested_order: int
    singular_values: np.ndarray
    hankel_shape: tuple[int, int]
    impulse: ImpulseResponse
    discrete: DiscreteRealization
    continuous: ContinuousRealization
    zero_confidence: tuple[ZeroConfidence, ...]
    fit_error: float
    fit_error_rms: float
    markov_fit: float
    n_bootstrap: int
    bootstrap_failures: int
    order_note: str = ""

    def summary(self) -> str:
        """Plain-text report: singular values, poles, zeros with their confidence."""
        s = self.singular_values
        n_show = min(s.size, max(2 * self.order, self.suggested_order + 6))
        lines = [
            f"ERA order {self.order} (largest singular-value gap suggests {self.suggested_order}"
            f"{'; ' + self.order_note if self.order_note else ''}), "
            f"Hankel {self.hankel_shape[0]} x {self.hankel_shape[1]}, fs = {self.impulse.sample_rate_hz:g} Hz",
            "Hankel singular values / first: " + " ".join(f"{v / s[0]:.3g}" for v in s[:n_show]),
            f"DC gain {self.model.dc_gain:.6g}, gain k = {self.model.gain:.6g} (s in rad/s); "
            + (f"fit to FRF (trusted bins): max {100 * self.fit_error:.2f} %, rms {100 * self.fit_error_rms:.2f} %"
               if math.isfinite(self.fit_error) else "no FRF to compare with")
            + f"; Markov fit {self.markov_fit:.3g}",
            "poles: f_n [Hz]   zeta [%]",
        ]
        for p in upper_half(self.continuous.poles):
            lines.append(f"  {abs(p) / (2 * np.pi):10.1f}  {-100 * p.real / abs(p):8.3f}")
        lines.append("zeros: f_n [Hz]   zeta [%]   std(re, im) [rad/s]   same side   order shift [rad/s]   confident")
        for c in self.zero_confidence:
            lines.append(f"  {c.frequency_hz:10.1f}  {100 * c.damping:8.3f}   ({c.std_real_rad_s:.3g}, "
                         f"{c.std_imag_rad_s:.3g})   {c.same_side_fraction:.2f}   {c.order_shift_rad_s:.3g}   "
                         f"{'yes' if c.confident else 'NO'}")
        return "\n".join(lines)


# --------------------------------------------------------------------------- identification


def identify(frf: FrequencyResponse, *, order: int | None = None, max_order: int = 30,
             relative_degree: int = 1, hankel_rows: int | None = None, hankel_cols: int | None = None,
             min_coherence: float = 0.9, band_hz=None, n_bootstrap: int = 20, seed: int = 0,
             name: str = "identified-stage") -> IdentificationResult:
    """ERA from a measured frequency response, the paper's route, with zero confidence.

    Parameters
    ----------
    frf : FrequencyResponse
        On the full DFT grid up to fs / 2 (see :func:`impulse_from_frf`),
        e.g. ``from_excitation(multisine((0, fs / 2), ...), y)``.
    order : int, optional
        Model order; default :func:`suggest_order` (the paper's stage: 10).
    max_order : int
        Largest order the suggestion considers.
    relative_degree : int
        Poles minus zeros of the continuous model (the paper: 1, i.e. 9 zeros).
    hankel_rows, hankel_cols : int, optional
        Hankel shape; default min(:data:`DEFAULT_HANKEL_SIZE`, (P - 1) // 2)
        each. Larger averages more noise at O(rows cols min(rows, cols)) cost
        (docs/benchmarks.md, section sysid).
    min_coherence : float
        Frequencies with coherence below this are left out of the fit report.
    band_hz : (float, float), optional
        Band for the fit report; default all excited frequencies.
    n_bootstrap : int
        Bootstrap replicates over the FRF's segments for the zero confidence
        (0 to skip; needs at least 2 averages).
    seed : int
        Seed of the bootstrap.
    name : str
        Name written into the model file.

    Returns
    -------
    IdentificationResult

    Raises
    ------
    IdentificationError
        Missing bins (band not full), too few samples for the order, or an
        identified pole outside the open left half plane (the message names it).
    """
    impulse = impulse_from_frf(frf)
    return _identify(impulse, frf, order=order, max_order=max_order, relative_degree=relative_degree,
                     hankel_rows=hankel_rows, hankel_cols=hankel_cols, min_coherence=min_coherence,
                     band_hz=band_hz, n_bootstrap=n_bootstrap, seed=seed, name=name)


def identify_impulse(impulse: ImpulseResponse, *, order: int | None = None, max_order: int = 30,
                     relative_degree: int = 1, hankel_rows: int | None = None,
                     hankel_cols: int | None = None, name: str = "identified-stage") -> IdentificationResult:
    """ERA from an impulse response (time-domain data, e.g. :func:`impulse_from_records`).

    Same as :func:`identify` without an FRF: no bootstrap (the zero confidence
    rests on the order shift alone) and no FRF fit (``fit_error`` is NaN).

    Examples
    --------
    >>> from ffcore import ContinuousModel, load_model, zoh
    >>> from ffcore.era import ImpulseResponse
    >>> d = zoh(ContinuousModel.from_data(load_model()), 100e3)
    >>> r = identify_impulse(ImpulseResponse(d.markov(2000), 100e3, "model", False, 0.0), order=10)
    >>> r.order, r.suggested_order, round(r.model.dc_gain, 6)
    (10, 10, 0.9665)
    """
    return _identify(impulse, None, order=order, max_order=max_order, relative_degree=relative_degree,
                     hankel_rows=hankel_rows, hankel_cols=hankel_cols, min_coherence=0.9,
                     band_hz=None, n_bootstrap=0, seed=0, name=name)


def _identify(impulse, frf, *, order, max_order, relative_degree, hankel_rows, hankel_cols,
              min_coherence, band_hz, n_bootstrap, seed, name) -> IdentificationResult:
    h, fs = impulse.markov, impulse.sample_rate_hz
    M = h.size
    rows = min(DEFAULT_HANKEL_SIZE, (M - 1) // 2) if hankel_rows is None else hankel_rows
    cols = min(DEFAULT_HANKEL_SIZE, (M - 1) // 2) if hankel_cols is None else hankel_cols
    if order is not None:
        integer_at_least("order", order, 1, IdentificationError)
        if M < 2 * order + 1 or min(rows, cols) < order:
            raise IdentificationError(
                f"order {order} needs a Hankel matrix with at least {order} rows and columns, i.e. at least "
                f"{2 * order + 1} impulse-response samples; got {M} samples and a {rows} x {cols} Hankel matrix")
    integer_at_least("n_bootstrap", n_bootstrap, 0, IdentificationError)
    need_order = max(max_order, (order or 0)) + max(ORDER_STEPS)
    factors = hankel_svd(h, rows=rows, cols=cols, sample_rate_hz=fs, max_order=need_order)
    kmax = min(max_order, factors.max_order)
    suggested = suggest_order(factors.singular_values, max_order=kmax)
    note = ""
    if order is None:
        def fit_rms(discrete, continuous):
            return _frf_fit(discrete, continuous, frf, min_coherence, band_hz)[1] if frf is not None else math.nan

        order, discrete, continuous, note = _automatic_order(factors, kmax, relative_degree, fit_rms)
    else:
        order = int(order)
        discrete = realize(factors, order)
        continuous = _usable(discrete, order, relative_degree)

    # how the zeros move: over-sized orders from the same factorization, then the bootstrap
    shifted_zeros, orders_checked = [], []
    for step in ORDER_STEPS:
        k = order + step
        if k <= factors.max_order:
            try:
                shifted_zeros.append(to_continuous(realize(factors, k), relative_degree=relative_degree).zeros)
                orders_checked.append(k)
            except IdentificationError:
                pass
    replicates, failures = [], 0
    if frf is not None and n_bootstrap > 0 and frf.n_averages >= 2:
        rng = np.random.default_rng(seed)
        for _ in range(n_bootstrap):
            try:
                rep = hankel_svd(impulse_from_frf(frf.resampled(rng)).markov, rows=rows, cols=cols,
                                 sample_rate_hz=fs, max_order=order, leading_only=True)
                replicates.append(to_continuous(realize(rep, order), relative_degree=relative_degree).zeros)
            except IdentificationError:
                failures += 1
    confidence = tuple(_zero_confidence(z, replicates, shifted_zeros) for z in upper_half(continuous.zeros))

    # how well the model reproduces the data
    n_used = rows + cols + 1
    h_model = discrete.markov(n_used)
    h_model[0] = continuous.D  # the model's feedthrough (0 for relative degree >= 1), not the data's h[0]
    markov_fit = float(np.linalg.norm(h[:n_used] - h_model) / max(np.linalg.norm(h[:n_used]), np.finfo(float).tiny))
    fit_max = fit_rms = math.nan
    trusted_fraction = math.nan
    band = None
    if frf is not None:
        mask = frf.trusted(min_coherence, band_hz)
        ok = frf.excited
        band = (float(frf.f_hz[ok].min()), float(frf.f_hz[ok].max())) if band_hz is None else check_band(band_hz, fs)
        trusted_fraction = float(mask.sum() / max(1, ok.sum()))
        fit_max, fit_rms = _frf_fit(discrete, continuous, frf, min_coherence, band_hz)

    record = {
        "method": "era",
        "impulse_response": ("inverse FFT of the H1 frequency response" if impulse.source == "frf-ifft"
                             else "least squares on time-domain records"),
        "frf_method": frf.method if frf is not None else None,
        "n_averages": frf.n_averages if frf is not None else None,
        "sample_rate_hz": fs,
        "order": order,
        "suggested_order": suggested,
        "relative_degree": int(relative_degree),
        "hankel_rows": int(rows),
        "hankel_cols": int(cols),
        "hankel_singular_values": [float(v) for v in factors.singular_values[:max(2 * order, need_order)]],
        "band_hz": list(band) if band is not None else None,
        "min_coherence": float(min_coherence) if frf is not None else None,
        "trusted_fraction": _json_number(trusted_fraction),
        "fit_error_max": _json_number(fit_max),
        "fit_error_rms": _json_number(fit_rms),
        "markov_fit": _json_number(markov_fit),
        "dc_extrapolated": bool(impulse.dc_extrapolated),
        "impulse_tail_ratio": _json_number(impulse.tail_ratio),
        "zpk_vs_state_space_dc": _json_number(_zpk_consistency(continuous)),
        "dropped_zeros_rad_s": [_encode(z) for z in continuous.dropped_zeros],
        "orders_checked": orders_checked,
        "bootstrap": {"replicates": len(replicates), "failed": failures, "seed": int(seed)},
        "zero_confidence": [c.to_json() for c in confidence],
    }
    raw = {
        "schema": SCHEMA, "name": name,
        "description": f"Identified by ERA (order {order}, {continuous.zeros.size} zeros) at {fs:g} Hz.",
        "poles_rad_s": [_encode(p) for p in continuous.poles],
        "zeros_rad_s": [_encode(z) for z in continuous.zeros],
        "dc_gain": continuous.dc_gain, "gain_rad_s": continuous.gain,
        "identification": record,
    }
    model = parse_model(raw)
    return IdentificationResult(
        model=model, order=order, suggested_order=suggested, singular_values=factors.singular_values,
        hankel_shape=(int(rows), int(cols)), impulse=impulse, discrete=discrete, continuous=continuous,
        zero_confidence=confidence, fit_error=fit_max, fit_error_rms=fit_rms, markov_fit=markov_fit,
        n_bootstrap=len(replicates), bootstrap_failures=failures, order_note=note)


def _usable(discrete: DiscreteRealization, order: int, relative_degree: int) -> ContinuousRealization:
    """The continuous equivalent of an order-`order` realization, stable, or IdentificationError saying why not."""
    continuous = to_continuous(discrete, relative_degree=relative_degree)
    unstable = continuous.poles[continuous.poles.real >= 0.0]
    if unstable.size:
        p = unstable[0]
        raise IdentificationError(
            f"the order-{order} model has a pole {p.real:.6g}{p.imag:+.6g}j rad/s "
            f"({abs(p) / (2 * np.pi):.6g} Hz) not in the open left half plane; the model file needs a "
            "stable model: choose another order (see the Hankel singular values) or average more")
    return continuous


def _frf_fit(discrete, continuous, frf, min_coherence: float, band_hz) -> tuple[float, float]:
    """max and RMS of |G_d - H1| / |H1| over the trusted bins (NaN, NaN when there are none)."""
    mask = frf.trusted(min_coherence, band_hz)
    if not mask.any():
        return math.nan, math.nan
    model_d = DiscreteRealization(A=discrete.A, B=discrete.B, C=discrete.C, D=continuous.D, dt=discrete.dt)
    err = np.abs(model_d.freqresp(frf.f_hz[mask]) - frf.response[mask]) / np.abs(frf.response[mask])
    return float(np.max(err)), float(np.sqrt(np.mean(err ** 2)))


def _automatic_order(factors, kmax: int, relative_degree: int, fit_rms):
    """The order with the largest singular-value gap whose model is usable.

    Orders are tried by decreasing gap s[r-1] / s[r]. Usable: stable, with a continuous ZOH
    equivalent, and -- for any order but the largest gap's -- fitting the measured frequency response
    to :data:`AUTO_ORDER_MAX_RMS` (``fit_rms(discrete, continuous)``; NaN, no FRF to judge by: not
    usable). The largest gap can belong to an order without a continuous model: a fractional input
    delay (the built-in stage's 2 us at 100 kHz) shows up as one more Hankel singular value, realized
    as a discrete pole at the origin, and the next gap down then gives the model. A whole sample of
    delay (misaligned records) is refused: no lower order fits the data. Returns (order, discrete,
    continuous, note); raises IdentificationError naming the first refusal and an order to try.
    """
    s = factors.singular_values
    with np.errstate(divide="ignore", invalid="ignore"):
        gaps = s[:kmax] / s[1:kmax + 1]
    gaps = np.where(np.isfinite(gaps), gaps, np.inf)
    ranked = [int(r) + 1 for r in np.argsort(-gaps, kind="stable") if int(r) + 1 >= relative_degree]
    refused = []
    for r in ranked:
        try:
            discrete = realize(factors, r)
            continuous = _usable(discrete, r, relative_degree)
        except IdentificationError as err:
            refused.append((r, str(err)))
            continue
        if refused:
            rms = fit_rms(discrete, continuous)
            if not rms <= AUTO_ORDER_MAX_RMS:
                break  # the largest usable gap does not fit the data: the order is the user's choice
        note = ""
        if refused:
            first, why = refused[0]
            note = (f"order {first} has no usable model ({why.split(':')[0].split(';')[0]}): the automatic "
                    f"order is {r}, the largest gap ({gaps[r - 1]:.3g}) with a usable model")
        return r, discrete, continuous, note
    first, why = refused[0]
    fallback = "" if len(refused) == len(ranked) else (
        f"; order {r}, the largest gap with a model, fits the measured response to "
        f"{100 * fit_rms(discrete, continuous):.3g} % RMS only (more than {100 * AUTO_ORDER_MAX_RMS:g} %)")
    raise IdentificationError(
        f"the automatic order found no usable model: order {first} (the largest Hankel singular-value gap): "
        f"{why}{fallback}; pass --order N, e.g. --order {max(first - 1, 1)} (Hankel singular "
        f"values / first: {' '.join(f'{v / s[0]:.3g}' for v in s[:min(s.size, first + 4)])})")


# --------------------------------------------------------------------------- helpers


def _zero_confidence(z0: complex, replicates, shifted) -> ZeroConfidence:
    scale = abs(z0)
    std_re = std_im = match = side = math.nan
    radius = math.nan
    if replicates:
        near = []
        for zs in replicates:
            if zs.size:
                zb = zs[np.argmin(np.abs(zs - z0))]
                if abs(zb - z0) <= ZERO_GATE_RTOL * scale:
                    near.append(complex(zb.real, abs(zb.imag)) if z0.imag > 0 else zb)
        match = len(near) / len(replicates)
        if near:
            near = np.array(near)
            std_re, std_im = float(np.std(near.real)), float(np.std(near.imag))
            radius = math.hypot(std_re, std_im)
            side = float(np.mean(np.sign(near.real) == np.sign(z0.real)))
    shift = math.nan
    if shifted:
        shift = max(float(np.min(np.abs(zs - z0))) if zs.size else math.inf for zs in shifted)
    evidence = [v for v in (radius, shift) if math.isfinite(v)] if (replicates or shifted) else []
    confident = bool(evidence) and all(v <= ZERO_SPREAD_RTOL * scale for v in evidence)
    if replicates:
        confident = confident and match >= 0.9 and (math.isfinite(side) and side >= 0.95)
    damping = -z0.real / scale if scale > 0 else math.nan
    return ZeroConfidence(zero=complex(z0), frequency_hz=scale / (2 * np.pi), damping=float(damping),
                          std_real_rad_s=std_re, std_imag_rad_s=std_im, match_fraction=match,
                          same_side_fraction=side, order_shift_rad_s=shift, confident=confident)

def _zpk_consistency(c: ContinuousRealization) -> float:
    """|G_zpk - G_ss| / |G_ss| at a few frequencies below the sample rate (a self-check)."""
    f = np.array([0.0, 0.01, 0.05, 0.1]) * c.time_scale
    g_ss, g_zpk = c.freqresp(f), c.zpk_freqresp(f)
    return float(np.max(np.abs(g_zpk - g_ss) / np.abs(g_ss)))

def _encode(v: complex):
    v = complex(v)
    return float(v.real) if v.imag == 0.0 else {"re": float(v.real), "im": float(v.imag)}

def _json_number(v):
    v = float(v)
    return v if math.isfinite(v) else None
