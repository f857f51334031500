import numpy as np
import pytest
import scipy.signal as sig

from ffcore import zoh

from conftest import BIPROPER_DC, BIPROPER_K, TABLE_I_DC, biproper_dlsim, biproper_tf, table_i_roots


def _continuous_step(t):
    """Independent oracle: partial fractions of Table I, y(t) = G(0) + sum r_i / p_i e^(p_i t)."""
    poles, zeros = table_i_roots()
    ps, zs = poles / 1e4, zeros / 1e4
    k = TABLE_I_DC / np.real(np.prod(-zs) / np.prod(-ps))  # scaled gain (s' = s / 1e4)
    y = np.full(t.size, TABLE_I_DC, dtype=complex)
    for i, p in enumerate(ps):
        r = k * np.prod(p - zs) / np.prod(p - np.delete(ps, i))
        y += r / p * np.exp(p * t * 1e4)
    return y.real


@pytest.mark.parametrize("fixture", ["d100", "d200"])
def test_zeros_count_and_split(fixture, request):
    d = request.getfixturevalue(fixture)
    assert d.zeros.size == 9
    assert d.unstable_zeros().size == 7
    assert d.stable_zeros().size == 2
    assert d.delay == 1


@pytest.mark.parametrize("fixture", ["d100", "d200"])
def test_step_matches_continuous(fixture, request):
    d = request.getfixturevalue(fixture)
    n = int(20e-3 / d.dt)
    t = np.arange(n) * d.dt
    yc = _continuous_step(t)
    ys = d.simulate(np.ones(n))
    assert np.max(np.abs(ys - yc)) / np.max(np.abs(yc)) < 1e-9


@pytest.mark.parametrize("fixture", ["d100", "d200"])
def test_dc_gain_and_gain_consistency(fixture, request):
    d = request.getfixturevalue(fixture)
    assert d.dc_gain == pytest.approx(TABLE_I_DC, rel=1e-12)
    assert d.freqresp([0.0])[0].real == pytest.approx(TABLE_I_DC, rel=1e-9)
    # the gain fixed from DC equals the first Markov parameter C B (relative degree 1)
    assert d.gain == pytest.approx(d.Cd @ d.Bd, rel=1e-9)


def test_sos_simulation_matches_state_space(d100):
    rng = np.random.default_rng(0)
    u = rng.standard_normal(2000)
    np.testing.assert_allclose(d100.simulate(u), d100.simulate_ss(u), atol=1e-12 * np.max(np.abs(d100.simulate_ss(u))))


def test_poles_map_exactly(d100, paper_model):
    np.testing.assert_allclose(np.sort_complex(d100.poles), np.sort_complex(np.exp(paper_model.poles * d100.dt)))
    assert np.allclose(np.sort(np.abs(np.linalg.eigvals(d100.Ad))), np.sort(np.abs(d100.poles)))


# ------------------------------------------------------------------ a biproper model (D != 0)
BIPROPER_RATE = 50e3


def test_zoh_of_a_biproper_model_keeps_its_feedthrough(biproper):
    """The paper's model has D = 0; here D = 3 (conftest): the DC gain is the closed form -8 (-11 without D),
    h[0] = D, and every output sample equals scipy's own ZOH (cont2discrete + dlsim) of the expanded tf."""
    d = zoh(biproper, BIPROPER_RATE)
    assert d.delay == 0 and d.zeros.size == 2 and d.unstable_zeros().size == 1
    assert d.dc_gain == pytest.approx(BIPROPER_DC, rel=1e-12)
    assert d.freqresp([0.0])[0].real == pytest.approx(BIPROPER_DC, rel=1e-12)
    assert d.Dd == pytest.approx(BIPROPER_K, rel=1e-14) and d.markov(3)[0] == pytest.approx(BIPROPER_K, rel=1e-14)
    u = np.random.default_rng(7).standard_normal(400)
    ref, (numd, dend) = biproper_dlsim(u, d.dt)
    scale = np.max(np.abs(ref))
    np.testing.assert_allclose(d.simulate(u), ref, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(d.simulate_ss(u), ref, rtol=0, atol=1e-12 * scale)
    # the discrete zeros and the frequency response are those of scipy's discrete tf
    np.testing.assert_allclose(np.sort_complex(d.zeros), np.sort_complex(np.roots(numd)), rtol=1e-10)
    f = np.array([0.0, 300.0, 2e3, 12e3, 24e3])
    zz = np.exp(2j * np.pi * f * d.dt)
    np.testing.assert_allclose(d.freqresp(f), np.polyval(numd, zz) / np.polyval(dend, zz), rtol=1e-10)
    # a unit step: the continuous step response at the samples (ZOH is exact for a step), s(0+) = D
    t = np.arange(200) * d.dt
    _, s_c = sig.step((*biproper_tf(),), T=t)
    assert s_c[0] == pytest.approx(BIPROPER_K, rel=1e-12)
    np.testing.assert_allclose(d.simulate(np.ones(200)), s_c, rtol=0, atol=1e-9 * BIPROPER_K)


def test_peak_gain_against_scipy(d100):
    """hinf_norm against independent peaks: Table I's by tests/oracles.py (scipy's ZOH, a 2e6-point grid), and a
    0.05 %-damped mode at 11.4567 kHz (peak about 1000, half-power width 11 Hz: the 2.5 Hz grid alone misses
    it by percent, the grid refined at the poles' frequencies finds it) by scipy's ZOH of the tf in kHz, freqz
    on a fine grid and a bounded scalar search around its best point."""
    from scipy.optimize import minimize_scalar

    from ffcore import ContinuousModel
    from oracles import table_i_hinf_norm

    assert d100.hinf_norm() == pytest.approx(table_i_hinf_norm(d100.dt, 2_000_000), rel=1e-7)
    zeta, f0 = 5e-4, 11456.7
    wn = 2 * np.pi * f0
    pole = -zeta * wn + 1j * wn * np.sqrt(1 - zeta**2)
    d = zoh(ContinuousModel.from_zpk([pole, np.conj(pole)], [], wn**2), 100e3)
    s = 1e-3                                     # the tf in krad/s: coefficients of order 1e3, not 1e9
    numd, dend, _ = sig.cont2discrete(([(wn * s) ** 2], [1, 2 * zeta * wn * s, (wn * s) ** 2]), d.dt / s, "zoh")

    def gain(f):
        return np.abs(sig.freqz(numd.ravel(), dend, worN=np.atleast_1d(f), fs=1 / d.dt)[1])

    grid = np.linspace(f0 - 200, f0 + 200, 40_001)
    best = grid[np.argmax(gain(grid))]
    peak = -minimize_scalar(lambda f: -gain(f)[0], bounds=(best - 0.01, best + 0.01), method="bounded",
                            options={"xatol": 1e-7}).fun
    assert 900 < peak < 1100
    assert d.hinf_norm() == pytest.approx(peak, rel=1e-6)
    assert np.max(np.abs(d.freqresp(np.linspace(0.0, 0.5 / d.dt, 20000)))) < peak * 0.99   # the grid alone


def test_state_space_recursion_from_an_initial_state(d100):
    """simulate_ss from x0: scipy's dlsim of the same (Ad, Bd, Cd, Dd) from the same state (its own recursion)."""
    rng = np.random.default_rng(7)
    u, x0 = rng.standard_normal(300) * 1e-6, rng.standard_normal(d100.order) * 1e-6
    _, y, _ = sig.dlsim((d100.Ad, d100.Bd.reshape(-1, 1), d100.Cd.reshape(1, -1), np.array([[d100.Dd]]), d100.dt), u,
                        x0=x0)
    got = d100.simulate_ss(u, x0)
    np.testing.assert_allclose(got, y.ravel(), rtol=0, atol=1e-12 * np.max(np.abs(y)))
    assert np.max(np.abs(got - d100.simulate_ss(u))) > 1e-3 * np.max(np.abs(y))     # x0 is not ignored


@pytest.mark.parametrize("rate", [0.0, -1e5, float("nan"), float("inf"), "fast", True])
def test_zoh_refuses_a_bad_sample_rate_naming_it(paper_model, rate):
    from ffcore import ModelError

    with pytest.raises(ModelError, match=r"sample_rate_hz must be a positive finite number, got "):
        zoh(paper_model, rate)


def test_zoh_refuses_a_zero_at_the_origin_naming_it():
    # G(s) = 1e3 s / ((s + 1000)(s + 2000)): the ZOH of a zero at s = 0 has DC gain 0, a zero at z = 1 (scipy's
    # cont2discrete of the same transfer function: its numerator vanishes at z = 1), so no gain can match it
    from ffcore import ContinuousModel, ModelError

    c = ContinuousModel.from_zpk([-1000.0, -2000.0], [0.0], 1e3)
    num, den, _ = sig.cont2discrete(([1e3, 0.0], np.polymul([1, 1000.0], [1, 2000.0])), 1e-4, method="zoh")
    assert abs(np.polyval(np.ravel(num), 1.0)) < 1e-12 * np.max(np.abs(num)) and abs(np.polyval(den, 1.0)) > 0.01
    with pytest.raises(ModelError, match=r"^the discrete model has a zero at z = 1; its gain cannot be fixed by "
                                         r"the DC gain$"):
        zoh(c, 1e4)


def test_zoh_keeps_the_continuous_model_it_came_from(paper_model):
    # DiscreteModel.continuous: what norm-optimal learning reads the input delay from, and alignment the poles
    d = zoh(paper_model, 100e3)
    assert d.continuous is paper_model
