import numpy as np
import pytest
import scipy.signal as sig

from ffcore.errors import IdentificationError
from ffcore.excitation import multisine, stepped_sine, swept_sine
from ffcore.frf import from_excitation, h1

FS = 100e3


def _noise(y, snr_db, seed):
    """Output noise at `snr_db`: 20 log10(rms(y) / sigma)."""
    sigma = np.sqrt(np.mean(y ** 2)) / 10 ** (snr_db / 20)
    return y + np.random.default_rng(seed).normal(0.0, sigma, y.size)


def test_h1_matches_scipy_welch(d100):
    # independent oracle: scipy's csd / welch / coherence (no detrending, same window)
    rng = np.random.default_rng(3)
    u = rng.standard_normal(40000)
    y = _noise(d100.simulate(u), 30.0, 4)
    est = h1(u, y, FS, nperseg=2048)
    _, Puy = sig.csd(u, y, fs=FS, nperseg=2048, detrend=False)
    _, Puu = sig.welch(u, fs=FS, nperseg=2048, detrend=False)
    _, coh = sig.coherence(u, y, fs=FS, nperseg=2048, detrend=False)
    np.testing.assert_allclose(est.response, Puy / Puu, rtol=1e-9)
    np.testing.assert_allclose(est.coherence, coh, rtol=1e-9, atol=1e-12)
    assert est.method == "h1-welch" and est.n_averages == 2 * 40000 // 2048 - 1


def test_multisine_frf_is_exact_without_noise(d100):
    # two settling periods of 41 ms: the transient from rest decays by exp(-0.082 s * 254 /s) ~ 1e-9
    exc = multisine((0.0, FS / 2), amplitude=1e-6, sample_rate_hz=FS, period_samples=4096, n_periods=2,
                    settle_periods=2)
    frf = from_excitation(exc, d100.simulate(exc.u))
    truth = d100.freqresp(frf.f_hz)  # the sampled plant's own response G_d(exp(j w dt))
    assert np.isnan(frf.response[0])  # no DC line: no estimate
    np.testing.assert_allclose(frf.response[1:], truth[1:], rtol=1e-8)
    np.testing.assert_allclose(frf.coherence[1:], 1.0, atol=1e-9)
    # h1 with a rectangular window over the periods after the settling one is the same estimator
    same = h1(exc.u, d100.simulate(exc.u), FS, nperseg=4096, window="boxcar", skip=2 * 4096)
    np.testing.assert_allclose(same.response[1:], frf.response[1:], rtol=1e-12)


def test_swept_sine_frf_without_noise(d100):
    exc = swept_sine((0.0, FS / 2), amplitude=1e-6, sample_rate_hz=FS, sweep_s=0.04, settle_s=0.04, n_sweeps=2)
    frf = from_excitation(exc, d100.simulate(exc.u))
    truth = d100.freqresp(frf.f_hz)
    # the first sweep starts from rest, its tail beyond the gap decays by exp(-0.04 s * 254 /s)
    err = np.abs(frf.response[1:] - truth[1:]) / np.abs(truth[1:])
    assert np.max(err) < 1e-4


def test_stepped_sine_by_correlation(d100):
    exc = stepped_sine(np.geomspace(100.0, 20e3, 12), amplitude=1e-6, sample_rate_hz=FS, settle_s=0.04)
    frf = from_excitation(exc, d100.simulate(exc.u))
    np.testing.assert_allclose(frf.f_hz, exc.frequencies_hz)
    truth = d100.freqresp(frf.f_hz)
    assert np.max(np.abs(frf.response - truth) / np.abs(truth)) < 1e-3
    assert np.min(frf.coherence) > 0.999
    # without settling the switching transient stays in the blocks: the coherence says so
    rushed = stepped_sine(np.geomspace(100.0, 20e3, 12), amplitude=1e-6, sample_rate_hz=FS, settle_s=0.0)
    bad = from_excitation(rushed, d100.simulate(rushed.u))
    assert np.min(bad.coherence) < np.min(frf.coherence)


def test_coherence_marks_where_40db_noise_spoils_the_estimate(d100):
    exc = multisine((0.0, FS / 2), amplitude=1e-6, sample_rate_hz=FS, period_samples=8192, n_periods=16)
    frf = from_excitation(exc, _noise(d100.simulate(exc.u), 40.0, 7))
    f = frf.f_hz
    g = frf.coherence
    near = lambda f0: np.argmin(np.abs(f - f0))  # noqa: E731
    # the output is large near the 2.64 kHz mode and vanishes at the lightly damped
    # zeros near 6.708 and 11.419 kHz (Table I): coherence follows
    assert g[near(2640.0)] > 0.999
    assert g[near(6708.0)] < 0.5 and g[near(11419.0)] < 0.5
    # where it is trusted, the error is what Bendat & Piersol's sigma predicts
    trusted = frf.trusted(0.9, (100.0, 15e3))
    assert 0.8 < trusted.sum() / np.sum((f >= 100) & (f <= 15e3)) < 1.0
    err = np.abs(frf.response - d100.freqresp(f))
    z = err[trusted] / frf.std()[trusted]
    assert np.mean(z < 3.0) > 0.97
    # a bootstrap replicate keeps the grid and the number of averages
    rep = frf.resampled(np.random.default_rng(0))
    assert rep.f_hz.size == f.size and rep.n_averages == 16


def test_non_finite_sample_is_named():
    u = np.ones(5000)
    y = np.ones(5000)
    y[123] = np.nan
    with pytest.raises(IdentificationError, match=r"y has a non-finite sample nan at index 123 \(1 of 5000"):
        h1(u, y, FS, nperseg=256)
    exc = multisine((0.0, FS / 2), amplitude=1.0, sample_rate_hz=FS, period_samples=256, n_periods=2)
    bad = exc.u.copy()
    bad[7] = np.inf
    with pytest.raises(IdentificationError, match="u has a non-finite sample inf at index 7"):
        from_excitation(exc, exc.u, u=bad)


def test_bad_record_shapes():
    with pytest.raises(IdentificationError, match="same length, got 100 and 99"):
        h1(np.ones(100), np.ones(99), FS, nperseg=16)
    with pytest.raises(IdentificationError, match="fewer than nperseg = 256"):
        h1(np.ones(100), np.ones(100), FS, nperseg=256)
    with pytest.raises(IdentificationError, match="1-D record"):
        h1(np.ones((100, 2)), np.ones((100, 2)), FS, nperseg=16)
    exc = multisine((0.0, FS / 2), amplitude=1.0, sample_rate_hz=FS, period_samples=256, n_periods=2)
    with pytest.raises(IdentificationError, match="needs 768"):
        from_excitation(exc, np.zeros(500), u=np.zeros(500))
