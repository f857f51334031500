import numpy as np
import pytest

from ffcore import ContinuousModel, ModelError
from ffcore.model import transmission_zeros

from conftest import TABLE_I_DC, table_i_roots


def test_realisation_keeps_zeros_and_dc(paper_model):
    _, zeros = table_i_roots()
    m = paper_model
    z = transmission_zeros(m.A, m.B, m.C, m.D) * m.time_scale
    np.testing.assert_allclose(np.sort_complex(z), np.sort_complex(zeros), rtol=1e-9)
    assert m.dc_gain == pytest.approx(TABLE_I_DC, rel=1e-12)
    # well conditioned: the scaled state matrix has entries of order one
    assert np.max(np.abs(m.A)) < 10


def test_frequency_response_factor_form_matches_state_space(paper_model):
    m = paper_model
    poles, zeros = table_i_roots()
    f = np.array([0.0, 100.0, 2352.0, 6944.0, 11458.0, 20e3])
    s = 2j * np.pi * f
    # independent: products of factors, each scaled by 1e4 to avoid overflow
    k = m.gain
    direct = k * 1e4 ** (9 - 10) * np.prod((s[:, None] - zeros) / 1e4, axis=1) / np.prod((s[:, None] - poles) / 1e4, axis=1)
    np.testing.assert_allclose(m.freqresp(f), direct, rtol=1e-12)
    ss = [m.C @ np.linalg.solve(x * np.eye(m.order) - m.A, m.B) + m.D for x in s / m.time_scale]
    np.testing.assert_allclose(ss, direct, rtol=1e-9)


def test_unstable_model_rejected():
    with pytest.raises(ModelError, match="unstable"):
        ContinuousModel.from_zpk([-1.0, 2.0], [], 1.0)
    with pytest.raises(ModelError, match="proper"):
        ContinuousModel.from_zpk([-1.0], [1.0, 2.0], 1.0)


@pytest.mark.parametrize("poles, zeros", [
    ([-1319.5 + 1346.1j, -1319.5 - 1346.1j], []),                    # no zeros at all
    ([-100.0, -2000.0 + 5000j, -2000.0 - 5000j], [-300.0]),          # a pole pair without a zero
    ([-50.0, -70.0, -9000.0], [4000.0, -20.0]),                       # real poles and zeros only
])
def test_gain_and_response_of_other_models(poles, zeros):
    k = 7.3
    m = ContinuousModel.from_zpk(poles, zeros, k)
    f = np.array([0.0, 3.0, 200.0, 1500.0])
    s = 2j * np.pi * f
    direct = k * np.prod(s[:, None] - np.array(zeros, dtype=complex), axis=1) / np.prod(s[:, None] - np.array(poles), axis=1)
    ss = [m.C @ np.linalg.solve(x * np.eye(m.order) - m.A, m.B) + m.D for x in s / m.time_scale]
    np.testing.assert_allclose(ss, direct, rtol=1e-10)
    np.testing.assert_allclose(m.freqresp(f), direct, rtol=1e-12)


def test_realisation_gain_with_sections_without_zeros():
    # relative degree 2: one section has no zero (found through the Modelica exchange). Closed form:
    # G(s) = 3 (s - 5e4) / ((s + 100)(s^2 + 4000 s + 1.3e7)), G(0) = 3 * (-5e4) / (100 * 1.3e7)
    m = ContinuousModel.from_zpk([-100.0, -2000 + 3000j, -2000 - 3000j], [5e4], 3.0)
    ss_dc = float(-m.C @ np.linalg.solve(m.A, m.B) + m.D)
    assert ss_dc == pytest.approx(3 * -5e4 / (100 * 1.3e7), rel=1e-12)
    assert m.step([0.3])[0] == pytest.approx(ss_dc, rel=1e-9)  # settled: 30 time constants of the slow pole


def test_step_on_a_uniform_grid_equals_one_exponential_per_instant(paper_model):
    # oracle: the step's state exp(M t) e by scipy's expm at every instant, written here
    import scipy.linalg as sla

    m = paper_model
    n = m.order
    M = np.zeros((n + 1, n + 1))
    M[:n, :n], M[:n, n] = m.A, m.B
    t = np.arange(400) * 1e-5
    ref = np.array([m.C @ sla.expm(M * ti * m.time_scale)[:n, n] + m.D for ti in t])
    np.testing.assert_allclose(m.step(t), ref, rtol=0, atol=1e-13)
    np.testing.assert_allclose(m.step(t[::-7]), ref[::-7], rtol=0, atol=1e-13)   # not uniform ascending: per instant
