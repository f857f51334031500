import numpy as np
import pytest

from ffcore import DigitalFilter, zoh
from ffcore.inverse import noncausal_filter, zpetc_filter

from conftest import biproper_dlsim, lifted, lifted_from_impulse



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


# ------------------------------------------------------------------ a biproper model (D != 0)
def test_filter_of_a_biproper_model_against_scipy(biproper):
    """h[0] = D = 3 is where a filter that drops the feedthrough, or shifts by the relative degree
    wrongly, differs. Oracle: scipy's ZOH of the expanded tf (cont2discrete), its dlsim impulse response
    as the dense lifted matrix, and the tf evaluated on the unit circle."""
    d = zoh(biproper, 50e3)
    G = d.as_filter()
    assert G.shift == 0 and G.is_causal and G.anti_sos.shape[0] == 0
    n = 250
    impulse = np.zeros(n)
    impulse[0] = 1.0
    h, (numd, dend) = biproper_dlsim(impulse, d.dt)
    assert h[0] == pytest.approx(3.0, rel=1e-12)
    T = lifted_from_impulse(h)
    x = np.random.default_rng(3).standard_normal(n)
    np.testing.assert_allclose(G.apply_causal(x), T @ x, rtol=0, atol=1e-12 * np.max(np.abs(T @ x)))
    np.testing.assert_allclose(G.adjoint(x), T.T @ x, rtol=0, atol=1e-12 * np.max(np.abs(T.T @ x)))
    f = np.array([0.0, 100.0, 5e3, 20e3])
    zz = np.exp(2j * np.pi * f * d.dt)
    np.testing.assert_allclose(G.freqresp(f, d.dt), np.polyval(numd, zz) / np.polyval(dend, zz), rtol=1e-10)
    assert G.dc_gain() == pytest.approx(-8.0, rel=1e-12)
    # from_zpk of as many zeros as poles is a filter without delay; one zero more is refused by no one but
    # is a one-sample advance
    assert DigitalFilter.from_zpk([0.5, 0.2], [0.1, 0.3], 2.0).shift == 0
    assert DigitalFilter.from_zpk([0.5, 0.2], [0.1], 2.0).shift == -1


# ------------------------------------------------------------------ survivors of the mutation run (docs/mutation.md)
MIXED = dict(zeros=[0.3, -0.8], poles=[0.6 * np.exp(0.7j), 0.6 * np.exp(-0.7j)], anti_zeros=[0.2],
             anti_poles=[0.5 * np.exp(1.1j), 0.5 * np.exp(-1.1j)], gain=0.7, shift=-2)


def _mixed_filter():
    """Causal and anticausal sections (a complex pair in each), a gain and an advance: every part of freqresp."""
    return DigitalFilter.from_factors(**MIXED)


def _factor_form(f, dt, *, zeros=(), poles=(), anti_zeros=(), anti_poles=(), gain=1.0, shift=0):
    """Closed form of the module docstring's H(z), root by root on z = exp(j 2 pi f dt) (no sections)."""
    zinv = np.exp(-2j * np.pi * np.asarray(f, dtype=float) * dt)[:, None]
    roots = [np.asarray(r, dtype=complex)[None, :] for r in (zeros, poles, anti_zeros, anti_poles)]
    return (gain * zinv[:, 0] ** shift * np.prod(1 - roots[0] * zinv, axis=1) / np.prod(1 - roots[1] * zinv, axis=1)
            * np.prod(1 - roots[2] / zinv, axis=1) / np.prod(1 - roots[3] / zinv, axis=1))


def test_frequency_response_is_the_dtft_of_the_impulse_response():
    """Oracle: the filter's own impulse response (apply to a unit impulse, whole preview, zero tail) summed as a
    DTFT, sum_k h[k] exp(-j w k) over k = -start.. (both parts decay below 1e-30 within the record); the DC
    gain is the sum of h. Independent of freqresp's polynomial evaluation."""
    F = _mixed_filter()
    n = 400
    x = np.zeros(n)
    x[0] = 1.0
    out = F.apply(x, pre=F.preview(1e-30), tail="zero")
    k = np.arange(out.output.size) - out.start
    f = np.array([0.0, 0.013, 0.11, 0.25, 0.41, 0.5])          # [Hz] with dt = 1 s: up to Nyquist
    dtft = np.exp(-2j * np.pi * np.outer(f, k)) @ out.output
    np.testing.assert_allclose(F.freqresp(f, 1.0), dtft, rtol=1e-12, atol=1e-14)
    assert F.dc_gain() == pytest.approx(out.output.sum(), rel=1e-12)
    np.testing.assert_allclose(F.freqresp(f / 1e-5, 1e-5), dtft, rtol=1e-12, atol=1e-14)   # f dt is what counts


def test_a_pole_on_the_unit_circle_is_refused_and_named():
    for kw, name in (({"poles": [1.0]}, "poles"), ({"anti_poles": [0.5, -1.0]}, "anti_poles")):
        with pytest.raises(ValueError, match=rf"^{name}: \|\(-?1\+?-?0j\)\| >= 1 would make the filter unstable$"):
            DigitalFilter.from_factors(**kw)
    DigitalFilter.from_factors(poles=[1.0 - 1e-12])             # just inside: accepted


@pytest.mark.parametrize("x, kw, message", [
    (np.ones((3, 2)), {}, "x must be a non-empty 1-D array, got shape (3, 2)"),
    (np.ones(0), {}, "x must be a non-empty 1-D array, got shape (0,)"),
    (np.ones(4), {"tail": "wrap"}, "tail must be 'hold' or 'zero', got 'wrap'"),
    (np.ones(4), {"pre": -1}, "pre must be >= 0, got -1"),
])
def test_apply_refuses_bad_input_by_name(x, kw, message):
    with pytest.raises(ValueError) as exc:
        DigitalFilter.from_factors(poles=[0.5]).apply(x, **kw)
    assert str(exc.value) == message


def test_apply_to_one_sample_and_to_integers():
    F = DigitalFilter.from_zpk([], [0.5], 0.5)                   # 0.5 / (z - 0.5)
    np.testing.assert_array_equal(F.apply(np.array([2.0])).output, [0.0])
    np.testing.assert_array_equal(F.apply([1, 1, 1, 1]).output, [0.0, 0.5, 0.75, 0.875])   # ints read as floats
    np.testing.assert_array_equal(F.adjoint([1, 0, 0, 0]), F.adjoint(np.array([1.0, 0, 0, 0])))


def test_scaled_and_shifted_keep_every_part():
    """Oracle: the factor form evaluated root by root (_factor_form). scaled multiplies the gain only, shifted adds
    delay only; the sections, the other part and the advance are kept."""
    F = _mixed_filter()
    f = np.array([0.0, 0.05, 0.17, 0.33, 0.5])               # [Hz] with dt = 1 s
    np.testing.assert_allclose(F.freqresp(f, 1.0), _factor_form(f, 1.0, **MIXED), rtol=1e-12)
    np.testing.assert_allclose(F.scaled(-2.5).freqresp(f, 1.0), _factor_form(f, 1.0, **{**MIXED, "gain": -1.75}),
                               rtol=1e-12)
    for samples in (5, -3):
        G = F.shifted(samples)
        assert G.shift == -2 + samples and G.gain == 0.7
        np.testing.assert_allclose(G.freqresp(f, 1.0), _factor_form(f, 1.0, **{**MIXED, "shift": -2 + samples}),
                                   rtol=1e-12)
    assert F.shifted(-3).preview() == F.preview() + 3 and F.shifted(2).preview() == F.preview() - 2
    assert F.scaled(2.0).preview() == F.preview()


def test_zero_tail_ends_the_input_with_the_record():
    """tail="zero": nothing after the record, so the anticausal part sees no held end value. Oracle: the impulse
    response of 1/(1 - 0.5 z), h[-k] = 0.5^k (closed form), summed over the record padded with zeros, or with its
    last value for tail="hold"; an advance of 3 samples reads zeros past the end."""
    F = DigitalFilter.from_factors(anti_poles=[0.5])
    x = np.array([0.0, 1.0, 2.0, 2.0, 3.0])
    for tail, after in (("zero", 0.0), ("hold", 3.0)):
        padded = np.concatenate([x, np.full(80, after)])
        expected = [np.dot(0.5 ** np.arange(padded.size - n), padded[n:]) for n in range(x.size)]
        np.testing.assert_allclose(F.apply(x, pre=0, tail=tail).output, expected, rtol=1e-14)
    np.testing.assert_array_equal(DigitalFilter.from_factors(shift=-3).apply(x, tail="zero").output,
                                  [0, 1, 2, 2, 3, 0, 0, 0])


def test_apply_causal_refuses_a_noncausal_filter_by_name():
    for F in (DigitalFilter.from_factors(shift=-1), DigitalFilter.from_factors(anti_poles=[0.5])):
        with pytest.raises(ValueError) as exc:
            F.apply_causal(np.ones(3))
        assert str(exc.value) == "apply_causal needs a causal filter (no advance, no anticausal part)"


def test_preview_is_the_slowest_decay_plus_the_sections_span(d100):
    """anticausal_length (its docstring): ceil(log tol / log r) samples for the slowest anticausal pole's r^k to fall
    below tol, plus 2 samples per anticausal section (each numerator reaches z^2); preview adds the advance.
    Closed forms: one pole at 0.5 (0.5^40 < 1e-12 <= 0.5^39); ZPETC of Table I, whose anticausal part is the FIR
    N_u(z) of the n_u = 7 unstable zeros: its response starts exactly d + n_u = 8 samples early (everything before
    is exactly zero), in 4 sections (one padding sample); the non-causal inverse, whose slowest anticausal pole is
    1 / min |z_u| (the model's zeros), and whose response beyond the preview is below tol."""
    single = DigitalFilter.from_factors(anti_poles=[0.5])
    assert single.preview() == 40 + 2 and single.preview(1e-6) == 20 + 2      # 0.5^20 < 1e-6 <= 0.5^19
    zu = d100.unstable_zeros()
    n_u, d = zu.size, d100.delay
    assert n_u == 7 and d == 1
    x = np.zeros(50)
    x[0] = 1.0
    zp = zpetc_filter(d100)
    out = zp.apply(x, tail="zero")
    assert out.start == d + n_u + 1 == zp.preview()
    assert np.all(out.output[:out.start - (d + n_u)] == 0.0) and out.output[out.start - (d + n_u)] != 0.0
    nc = noncausal_filter(d100)
    r = 1.0 / np.min(np.abs(zu))
    decay = int(np.ceil(np.log(1e-12) / np.log(r)))
    assert nc.preview() == d + n_u + decay + 2 * 4
    anti = DigitalFilter(sos=np.zeros((0, 6)), anti_sos=nc.anti_sos)
    h = np.abs(anti.apply(x, pre=anti.preview() + 2000, tail="zero").output)
    assert np.max(h[:2000]) < 1e-12 * np.max(h)
