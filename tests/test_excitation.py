import math

import numpy as np
import pytest

from ffcore.errors import FFCoreError, IdentificationError
from ffcore.excitation import multisine, schroeder_phases, stepped_sine, swept_sine

FS = 100e3


def test_multisine_lines_are_flat_and_on_the_grid():
    exc = multisine((0.0, FS / 2), amplitude=2e-6, sample_rate_hz=FS, period_samples=1024,
                    n_periods=3, settle_periods=1)
    P = 1024
    assert exc.u.size == 4 * P and len(exc.segments) == 3
    assert [s.start for s in exc.segments] == [P, 2 * P, 3 * P]
    assert exc.settle_s == pytest.approx(P / FS)
    np.testing.assert_array_equal(exc.u[:P], exc.u[P:2 * P])  # periodic
    X = np.abs(np.fft.rfft(exc.u[P:2 * P]))
    lines = X[1:]  # every bin from fs/P up to Nyquist (inclusive) is a line
    assert np.ptp(lines[:-1]) / np.mean(lines[:-1]) < 1e-9
    # the Nyquist line is real: its DFT coefficient is P*a where the others are P*a/2
    assert lines[-1] == pytest.approx(2 * np.mean(lines[:-1]), rel=1e-9)
    assert X[0] < 1e-12 * X[1]
    assert np.max(np.abs(exc.u)) == pytest.approx(2e-6, rel=1e-12)
    np.testing.assert_allclose(exc.frequencies_hz, np.arange(1, P // 2 + 1) * FS / P)


def test_multisine_schroeder_crest_factor():
    # Schroeder (1970): his phases give a peak factor about 1.5 to 1.7 for a flat
    # spectrum, against sqrt(2 M) in the worst case (all phases equal)
    exc = multisine((0.0, FS / 2), amplitude=1.0, sample_rate_hz=FS, period_samples=8192, n_periods=1,
                    settle_periods=0)
    crest = np.max(np.abs(exc.u)) / np.sqrt(np.mean(exc.u ** 2))
    assert crest < 1.7
    rand = multisine((0.0, FS / 2), amplitude=1.0, sample_rate_hz=FS, period_samples=8192, n_periods=1,
                     settle_periods=0, phases="random", seed=1)
    assert crest < np.max(np.abs(rand.u)) / np.sqrt(np.mean(rand.u ** 2))
    np.testing.assert_allclose(schroeder_phases(3), [0.0, -2 * np.pi / 3, -2 * np.pi])


def test_multisine_band_limited():
    exc = multisine((1e3, 5e3), amplitude=1.0, sample_rate_hz=FS, period_samples=1000, n_periods=1,
                    settle_periods=0)
    X = np.abs(np.fft.rfft(exc.u))
    f = np.fft.rfftfreq(1000, 1 / FS)
    inside = (f >= 1e3) & (f <= 5e3)
    assert np.all(X[inside] > 1e-3 * X.max())
    assert np.all(X[~inside] < 1e-12 * X.max())
    assert exc.band_hz == (1e3, 5e3)


def test_swept_sine_segments_and_energy():
    exc = swept_sine((500.0, 20e3), amplitude=1e-6, sample_rate_hz=FS, sweep_s=0.05, settle_s=0.02,
                     n_sweeps=2, method="logarithmic")
    L = 5000 + 2000
    assert exc.u.size == 2 * L and [s.start for s in exc.segments] == [0, L]
    assert abs(exc.u[0]) < 1e-15  # starts at rest (a sine)
    assert np.all(exc.u[5000:L] == 0.0)  # the ring-out gap
    assert np.max(np.abs(exc.u)) == pytest.approx(1e-6, rel=1e-3)
    X = np.abs(np.fft.rfft(exc.u[:L])) ** 2
    f = np.fft.rfftfreq(L, 1 / FS)
    inside = (f >= 400) & (f <= 21e3)
    assert X[inside].sum() / X.sum() > 0.99
    assert np.all((exc.frequencies_hz >= 500) & (exc.frequencies_hz <= 20e3))


def test_stepped_sine_blocks_hold_whole_cycles():
    req = np.array([123.4, 1000.0, 7000.0, 11458.0, 45e3])
    exc = stepped_sine(req, amplitude=3e-6, sample_rate_hz=FS, settle_s=0.005, n_blocks=3)
    f = exc.frequencies_hz
    assert f.size == 5 and len(exc.segments) == 15
    for fr, fp in zip(req, f):
        assert abs(fp - fr) / fr < 0.01
    for s in exc.segments:
        n = np.arange(s.start, s.stop)
        # whole cycles in whole samples: exp(-j w n) sums to zero over the block, so correlation is exact
        assert abs(np.sum(np.exp(2j * np.pi * s.frequency_hz * n / FS))) < 1e-8 * s.length
        cycles = s.frequency_hz * s.length / FS
        assert abs(cycles - round(cycles)) < 1e-9 and s.length * s.frequency_hz / FS >= 10
    # each step (starting where the previous one's last block ended) dwells settle_s before its blocks
    step_start, first_block = 0, {}
    for prev, s in zip([None] + list(exc.segments[:-1]), exc.segments):
        if prev is None or prev.frequency_hz != s.frequency_hz:
            step_start = 0 if prev is None else prev.stop
            first_block[s.frequency_hz] = s.start - step_start
    assert min(first_block.values()) >= 0.005 * FS
    assert exc.segments[-1].stop == exc.u.size
    # amplitude and a zero crossing at every step boundary
    assert np.max(np.abs(exc.u)) == pytest.approx(3e-6, rel=1e-3)
    assert exc.u[0] == 0.0


@pytest.mark.parametrize("call", [
    lambda: multisine((0.0, 60e3), amplitude=1.0, sample_rate_hz=FS),
    lambda: swept_sine((10.0, 50001.0), amplitude=1.0, sample_rate_hz=FS, sweep_s=0.1, settle_s=0.0),
])
def test_band_above_nyquist_names_the_value(call):
    with pytest.raises(IdentificationError, match=r"upper edge (60000.0|50001.0) Hz is above the Nyquist frequency 50000.0 Hz"):
        call()


def test_stepped_frequency_above_nyquist_names_index_and_value():
    with pytest.raises(IdentificationError, match=r"frequencies_hz\[1\] = 50000.0 Hz is at or above the Nyquist"):
        stepped_sine([1e3, 50e3], amplitude=1.0, sample_rate_hz=FS, settle_s=0.01)


def test_other_bad_arguments():
    with pytest.raises(IdentificationError, match="contains no line"):
        multisine((1.0, 5.0), amplitude=1.0, sample_rate_hz=FS, period_samples=1024)
    with pytest.raises(IdentificationError, match="amplitude must be a positive"):
        multisine((0.0, 1e3), amplitude=math.nan, sample_rate_hz=FS)
    with pytest.raises(IdentificationError, match="logarithmic sweep needs"):
        swept_sine((0.0, 1e3), amplitude=1.0, sample_rate_hz=FS, sweep_s=0.1, settle_s=0.0, method="logarithmic")
    with pytest.raises(IdentificationError, match="phases must be"):
        multisine((0.0, 1e3), amplitude=1.0, sample_rate_hz=FS, phases="zero")
    with pytest.raises(IdentificationError, match="expected 0 <= low < high"):
        multisine((2e3, 1e3), amplitude=1.0, sample_rate_hz=FS)
    # one root, and the builtin: callers may catch either
    with pytest.raises(ValueError):
        stepped_sine([-1.0], amplitude=1.0, sample_rate_hz=FS, settle_s=0.0)
    assert issubclass(IdentificationError, FFCoreError)
