import numpy as np
import pytest

from conftest import TABLE_I_DC, table_i_roots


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
