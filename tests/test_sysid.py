"""Identification of the paper's stage from simulated experiments (ffcore.sysid).

The 'plant' is the in-process ZOH model of Table I at 100 kHz; the reference
numbers are Table I itself (conftest literals), never the identified model.
Noise: 40 dB SNR on the output, SNR = 20 log10(rms(y) / sigma), seeded.
"""

import numpy as np
import pytest

from ffcore import ContinuousModel, load_model, save_model, zoh
from ffcore.errors import IdentificationError
from ffcore.excitation import multisine, stepped_sine, swept_sine
from ffcore.frf import from_excitation
from ffcore.sysid import identify

from conftest import TABLE_I_DC, assert_poles_match_table_i, match_roots, table_i_roots

FS = 100e3
BAND = (100.0, 15e3)


def _table_i_response(f_hz):
    """G(j 2 pi f) of Table I by factors in units of 1e4 rad/s (independent of ffcore)."""
    poles, zeros = table_i_roots()
    ps, zs = poles / 1e4, zeros / 1e4
    k = TABLE_I_DC / np.real(np.prod(-zs) / np.prod(-ps))
    s = 2j * np.pi * np.asarray(f_hz)[:, None] / 1e4
    return k * np.prod(s - zs, axis=1) / np.prod(s - ps, axis=1)  # G(0) = k prod(-zs) / prod(-ps)


def _noisy(y, snr_db, seed):
    sigma = np.sqrt(np.mean(y ** 2)) / 10 ** (snr_db / 20)  # SNR = 20 log10(rms(y) / sigma)
    return y + np.random.default_rng(seed).normal(0.0, sigma, y.size)


@pytest.fixture(scope="module")
def clean(d100):
    exc = multisine((0.0, FS / 2), amplitude=1e-6, sample_rate_hz=FS, period_samples=8192, n_periods=2)
    frf = from_excitation(exc, d100.simulate(exc.u))
    return frf, identify(frf, order=10, n_bootstrap=4)


@pytest.fixture(scope="module")
def noisy(d100):
    exc = multisine((0.0, FS / 2), amplitude=1e-6, sample_rate_hz=FS, period_samples=8192, n_periods=64)
    frf = from_excitation(exc, _noisy(d100.simulate(exc.u), 40.0, seed=2004))
    return frf, identify(frf, order=10, n_bootstrap=20, seed=1)


def test_noise_free_recovers_table_i(clean):
    _, res = clean
    m = res.model
    poles, zeros = table_i_roots()
    assert res.suggested_order == 10 and m.poles.size == 10 and m.zeros.size == 9
    assert_poles_match_table_i(m, 1e-6)  # the brief asks 1 %; exact data gives far better
    for ref, got in match_roots(m.zeros, zeros):
        assert abs(abs(got) - abs(ref)) / abs(ref) < 1e-6, (ref, got)
        assert np.sign(got.real) == np.sign(ref.real)
    assert sum(z.real > 0 for z in m.zeros) == 7
    assert m.dc_gain == pytest.approx(TABLE_I_DC, rel=1e-6)
    assert m.gain == pytest.approx(-458.59, abs=0.01)  # docs/design/model.md
    assert all(c.confident for c in res.zero_confidence) and len(res.zero_confidence) == 5
    # the singular values drop by ~8 decades after the 10th
    s = res.singular_values
    assert s[10] / s[9] < 1e-6


def test_noise_free_frequency_response_within_1pct_2deg(clean):
    _, res = clean
    f = np.linspace(*BAND, 3000)
    got = ContinuousModel.from_data(res.model).freqresp(f)
    ref = _table_i_response(f)
    assert np.max(np.abs(np.abs(got) / np.abs(ref) - 1.0)) < 0.01
    assert np.max(np.abs(np.angle(got / ref, deg=True))) < 2.0


def test_model_file_round_trip_feeds_the_rest(clean, tmp_path):
    _, res = clean
    path = save_model(res.model, tmp_path / "identified.json")
    back = load_model(path)
    np.testing.assert_allclose(np.sort_complex(back.poles), np.sort_complex(res.model.poles))
    info = back.identification
    for key in ("method", "order", "sample_rate_hz", "hankel_singular_values", "band_hz", "zero_confidence",
                "relative_degree", "hankel_rows", "fit_error_max"):
        assert key in info
    assert info["order"] == 10 and info["sample_rate_hz"] == FS and len(info["zero_confidence"]) == 5
    # what ffc design / learn and the controller FMU do with a model file
    d = zoh(ContinuousModel.from_data(back), FS)
    assert d.zeros.size == 9 and d.unstable_zeros().size == 7
    assert "ERA order 10" in res.summary()


def test_40db_noise_frequency_response_within_5pct_where_coherent(noisy):
    frf, res = noisy
    trusted = frf.trusted(0.9, BAND)
    f = frf.f_hz[trusted]
    assert trusted.sum() > 0.8 * np.sum((frf.f_hz >= BAND[0]) & (frf.f_hz <= BAND[1]))
    got = ContinuousModel.from_data(res.model).freqresp(f)
    ref = _table_i_response(f)
    assert np.max(np.abs(got - ref) / np.abs(ref)) < 0.05
    assert_poles_match_table_i(res.model, 0.01)
    assert res.suggested_order == 10
    assert res.model.dc_gain == pytest.approx(TABLE_I_DC, rel=1e-3)


def test_40db_noise_zero_confidence_is_honest(noisy):
    _, res = noisy
    _, zeros = table_i_roots()
    assert res.n_bootstrap == 20
    conf = res.zero_confidence
    assert len(conf) == 5 and all(c.confident for c in conf)
    for c in conf:
        ref = zeros[np.argmin(np.abs(zeros - c.zero))]
        assert abs(c.zero - ref) / abs(ref) < 0.01  # within 1 % of Table I
        assert np.sign(c.zero.real) == np.sign(ref.real) and c.same_side_fraction == 1.0
        # the reported spread is the right size: the error is a few sigma at most
        assert abs(c.zero - ref) < 5 * np.hypot(c.std_real_rad_s, c.std_imag_rad_s), c


def test_oversized_order_flags_spurious_zeros(noisy):
    frf, _ = noisy
    res = identify(frf, order=12, n_bootstrap=10)
    _, zeros = table_i_roots()
    spurious = [c for c in res.zero_confidence if np.min(np.abs(zeros - c.zero)) > 0.01 * abs(c.zero)]
    assert spurious and not any(c.confident for c in spurious)
    assert sum(c.confident for c in res.zero_confidence) == 5


def test_swept_sine_route(d100):
    # the paper's route: a sine sweep, its frequency response, inverse FFT, ERA
    exc = swept_sine((0.0, FS / 2), amplitude=1e-6, sample_rate_hz=FS, sweep_s=0.04, settle_s=0.04, n_sweeps=2)
    res = identify(from_excitation(exc, d100.simulate(exc.u)), order=10, n_bootstrap=0)
    assert_poles_match_table_i(res.model, 1e-4)
    assert res.model.zeros.size == 9 and res.model.dc_gain == pytest.approx(TABLE_I_DC, rel=1e-5)


def test_relative_degree_two_drops_the_largest_zero(clean):
    frf, _ = clean
    res = identify(frf, order=10, relative_degree=2, n_bootstrap=0)
    assert res.model.zeros.size == 8
    np.testing.assert_allclose(res.continuous.dropped_zeros, [9.0389e4], rtol=1e-4)  # Table I's real zero
    assert res.model.dc_gain == pytest.approx(TABLE_I_DC, rel=1e-6)




def test_band_limited_or_stepped_frf_cannot_feed_the_inverse_fft(d100):
    exc = multisine((100.0, 15e3), amplitude=1e-6, sample_rate_hz=FS, period_samples=8192, n_periods=2)
    with pytest.raises(IdentificationError, match=r"no estimate at \d+ of 4096 bins above DC \(first: 12.207"):
        identify(from_excitation(exc, d100.simulate(exc.u)))
    st = stepped_sine([1e3, 2e3, 3e3], amplitude=1e-6, sample_rate_hz=FS, settle_s=0.01)
    with pytest.raises(IdentificationError, match="not on the DFT grid"):
        identify(from_excitation(st, d100.simulate(st.u)))


def test_band_above_nyquist_in_the_fit_report(clean):
    frf, _ = clean
    with pytest.raises(IdentificationError, match="upper edge 60000.0 Hz is above the Nyquist frequency 50000.0 Hz"):
        identify(frf, order=10, band_hz=(0.0, 60e3), n_bootstrap=0)


def test_a_delayed_record_is_refused_with_the_reason(d100):
    # one extra sample of delay (records misaligned by one step): ERA needs an 11th pole at z = 0,
    # whose log would be a fake 390 kHz pole that moves the continuous zeros; refuse it
    exc = multisine((0.0, FS / 2), amplitude=1e-6, sample_rate_hz=FS, period_samples=8192, n_periods=2)
    y = np.concatenate([[0.0], d100.simulate(exc.u)[:-1]])
    frf = from_excitation(exc, y)
    with pytest.raises(IdentificationError, match=r"at the origin \(\|z\| < 0.00187\): a pure delay"):
        identify(frf, n_bootstrap=0)  # the suggested order is 11
    # forcing order 10 gives a model, but its fit to the FRF says it is wrong
    assert identify(frf, order=10, n_bootstrap=0).fit_error > 1.0


def test_automatic_order_passes_over_a_fractional_delay(paper_model):
    # the built-in stage's 2 us input delay (0.2 sample) is one more Hankel singular value, realized as a
    # discrete pole at the origin: the largest gap is at 11, which has no continuous model. The automatic
    # order then takes the next gap whose model fits the measurement (10) instead of failing after the
    # whole sweep. Reference: Table I's poles (the plant's): the order-10 model absorbs the delay's phase
    # into the well-damped pairs (within 2 %), the lightly damped modes stay within 0.1 %.
    from ffcore.plant import LINEAR, PhysicalPlant

    exc = multisine((0.0, FS / 2), amplitude=1e-6, sample_rate_hz=FS, period_samples=8192, n_periods=2)
    y = PhysicalPlant(paper_model, LINEAR.with_values(input_delay_s=2e-6)).simulate(exc.u, 1 / FS).position
    res = identify(from_excitation(exc, y), n_bootstrap=0, band_hz=BAND)
    assert res.suggested_order == 11 and res.order == 10
    assert "order 11 has no usable model (discrete pole z" in res.order_note and "is at the origin" in res.order_note
    poles, _ = table_i_roots()
    for ref, got in match_roots(res.model.poles, poles):
        zeta = -ref.real / abs(ref)
        assert abs(abs(got) - abs(ref)) / abs(ref) < (1e-3 if zeta < 0.05 else 2e-2), (ref, got)
    assert res.fit_error_rms < 0.1 and "automatic order is 10" in res.summary()
