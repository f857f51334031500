import numpy as np
import pytest

from ffcore import DigitalFilter

from conftest import lifted



def test_causal_matches_convolution_and_adjoint_is_transpose(d100):
    G = d100.as_filter()
    n = 300
    T = lifted(d100, n)
    rng = np.random.default_rng(1)
    x = rng.standard_normal(n)
    np.testing.assert_allclose(G.apply_causal(x), T @ x, atol=1e-13)
    np.testing.assert_allclose(G.adjoint(x), T.T @ x, atol=1e-13)


def test_anticausal_part_is_time_reversed_stable_filter():
    # H(z) = 1 / (1 - 0.5 z): h[-k] = 0.5^k for k >= 0 (anticausal, stable)
    F = DigitalFilter.from_factors(anti_poles=[0.5])
    x = np.zeros(40); x[20] = 1.0
    out = F.apply(x, pre=0, tail="zero").output
    expected = np.zeros(40); expected[:21] = 0.5 ** np.arange(20, -1, -1)
    np.testing.assert_allclose(out, expected, atol=1e-15)


def test_hold_tail_is_exact_for_constant_end():
    # y = H x with x a unit step; the anticausal part sees a constant beyond the record
    F = DigitalFilter.from_factors(anti_poles=[0.9], gain=0.1)  # DC gain 1
    x = np.ones(200)
    out = F.apply(x, pre=0).output
    np.testing.assert_allclose(out, 1.0, atol=1e-12)


def test_shift_and_preview():
    F = DigitalFilter.from_factors(shift=-3)
    x = np.arange(1.0, 6.0)
    r = F.apply(x)
    assert r.start == 3
    np.testing.assert_array_equal(r.output, [1, 2, 3, 4, 5, 5, 5, 5])
    D = DigitalFilter.from_factors(shift=2)
    np.testing.assert_array_equal(D.apply(x).output, [0, 0, 1, 2, 3])


def test_frequency_response_of_cascade(d100):
    G = d100.as_filter()
    f = np.array([10.0, 1e3, 7e3, 30e3])
    np.testing.assert_allclose(G.freqresp(f, d100.dt), d100.freqresp(f), rtol=1e-10)


def test_unstable_poles_refused():
    with pytest.raises(ValueError, match="unstable"):
        DigitalFilter.from_factors(poles=[1.2])
