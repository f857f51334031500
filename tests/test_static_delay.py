"""Models with no poles (a static gain) and a pure delay of whole samples (issue 12, item 5).

Every reference is a closed form: G(s) = K e^(-s T) sampled with a zero-order hold at
dt = T / m is K z^(-m) (y[k] = K u[k - m]); its exact inverse is u[k] = y_des[k + m] / K; its
adjoint is K e[k + m]; the safe ILC step 2 / (G(1)^2 + ||G||inf^2) is 1 / K^2. Delayed models
with poles are checked against scipy.signal.dlsim and the dense lifted matrix (conftest.lifted).
"""

import numpy as np
import pytest
import scipy.signal as sig

from ffcore import ContinuousModel, design, load_model, make_profile, zoh
from ffcore.errors import ModelError, ModelFileError
from ffcore.feedforward import evaluate
from ffcore.ilc import gradient_update, safe_step
from ffcore.modelfile import SCHEMA, parse_model
from ffcore.plant import PhysicalPlant
from ffcore.session import LearningSession, SessionConfig

from conftest import A_300G, lifted

DT = 1e-5
RNG = np.random.default_rng(12)


def static(K, m):
    return zoh(ContinuousModel.from_zpk([], [], K, delay_s=m * DT), 1 / DT)


def model_file(**fields):
    return {"schema": SCHEMA, "name": "x", "poles_rad_s": [], "zeros_rad_s": [], **fields}


@pytest.mark.parametrize("K, m", [(1.0, 0), (1.0, 1), (-0.5, 3)])
def test_static_gain_with_delay_is_k_z_to_the_minus_m(K, m):
    d = static(K, m)
    u = RNG.normal(size=50)
    expect = K * np.concatenate([np.zeros(m), u[: u.size - m]])
    assert d.order == m and d.delay == m and d.zeros.size == 0
    assert d.zeros.dtype == complex and d.poles.dtype == complex   # the documented types, empty or not
    np.testing.assert_array_equal(d.markov(m + 3), np.eye(m + 3)[m] * K)
    np.testing.assert_allclose(d.simulate(u), expect, rtol=0, atol=1e-15)
    np.testing.assert_allclose(d.simulate_ss(u), expect, rtol=0, atol=1e-15)
    f = np.array([0.0, 1e3, 2.5e4])
    np.testing.assert_allclose(d.freqresp(f), K * np.exp(-2j * np.pi * f * DT * m), atol=1e-12)
    assert d.dc_gain == pytest.approx(K, abs=1e-15)
    assert safe_step(d) == pytest.approx(1 / K**2, rel=1e-9)


def test_a_delay_shifts_the_paper_model_by_whole_samples(paper_model):
    m = 3
    delayed = ContinuousModel.from_zpk(paper_model.poles, paper_model.zeros, paper_model.gain, delay_s=m * DT)
    d0, dm = zoh(paper_model, 1 / DT), zoh(delayed, 1 / DT)
    u = RNG.normal(size=400)
    _, y0, _x = sig.dlsim((d0.Ad, d0.Bd[:, None], d0.Cd[None, :], [[d0.Dd]], DT), u)
    _, ym, _x = sig.dlsim((dm.Ad, dm.Bd[:, None], dm.Cd[None, :], [[dm.Dd]], DT), u)
    np.testing.assert_allclose(ym[m:, 0], y0[:-m, 0], rtol=0, atol=1e-12 * np.max(np.abs(y0)))
    assert np.all(ym[:m, 0] == 0.0)
    np.testing.assert_allclose(dm.simulate(u)[m:], d0.simulate(u)[:-m], rtol=0, atol=1e-12 * np.max(np.abs(y0)))
    assert dm.delay == d0.delay + m and np.allclose(np.sort_complex(dm.zeros), np.sort_complex(d0.zeros))
    f = np.array([100.0, 5e3])
    np.testing.assert_allclose(delayed.freqresp(f), paper_model.freqresp(f) * np.exp(-2j * np.pi * f * m * DT))
    t = np.array([0.5 * m * DT, m * DT + 2e-4])
    np.testing.assert_allclose(delayed.step(t), [0.0, paper_model.step(np.array([2e-4]))[0]], atol=1e-15)


@pytest.mark.parametrize("K, m", [(1.0, 0), (1.0, 1), (0.5, 3)])
def test_inverse_designs_of_a_static_gain(K, m):
    d = static(K, m)
    prof = make_profile("trapezoid", 500e-6, 2.0, A_300G)
    nc = design("noncausal", d, prof, epsilon=1e-6, horizon_s=2e-3, options={"pre": m})
    # exact inverse: u[k] = y_des[k + m] / K, its whole preview m samples early
    assert nc.info["full_preview_samples"] == m
    # on the command's own grid (k = i - preview): y_des[0] = 0 makes u[-m] = 0, which is not applied (the one
    # settling rule counts from the first applied sample), so the command starts one sample later
    assert nc.preview == m - 1
    k = np.arange(nc.command.size) - nc.preview
    inside = k + m < nc.reference.size
    np.testing.assert_allclose(nc.command[inside], nc.reference[(k + m)[inside]] / K, rtol=0, atol=1e-18)
    for method in ("noncausal", "zpetc", "aci"):
        opts = {"pre": m} if method == "noncausal" else None
        ff = design(method, d, prof, epsilon=1e-6, horizon_s=2e-3, options=opts)
        ev = evaluate(ff, d, epsilon=1e-6)
        # G F = 1 (aci: z^-m), on the command's grid k = i - preview: y[k] = y_des[k] (aci: y_des[k - m])
        j = np.arange(ev.output.size) - ff.preview - (m if method == "aci" else 0)
        ref = np.where(j < 0, 0.0, ff.reference[np.clip(j, 0, ff.reference.size - 1)])
        assert np.max(np.abs(ev.output - ref)) <= 1e-18, method


@pytest.mark.parametrize("K, m", [(2.0, 0), (1.0, 1), (0.5, 3)])
def test_gradient_update_is_the_lifted_adjoint(K, m):
    d = static(K, m)
    e = RNG.normal(size=64)
    du, alpha = gradient_update(d, e)
    np.testing.assert_allclose(du, -alpha * lifted(d, e.size).T @ e, rtol=0, atol=1e-14)
    # closed form of the adjoint: K e[k + m]
    np.testing.assert_allclose(du, -alpha * K * np.concatenate([e[m:], np.zeros(m)]), rtol=0, atol=1e-14)


def test_learning_on_a_delayed_unit_gain_converges_in_one_update():
    """alpha = 1 / K^2 removes the whole error where the command can still act (before the hold)."""
    data = parse_model(model_file(dc_gain=1.0, delay_s=DT))
    s = LearningSession(SessionConfig(model=data, initial="zero", reference="shifted"))
    e0 = s.dmodel.simulate(s.command) - s.reference
    s.finish_trial(s.dmodel.simulate(s.command))
    e1 = s.dmodel.simulate(s.command) - s.reference
    assert np.max(np.abs(e0)) == pytest.approx(500e-6)
    assert np.max(np.abs(e1[: s.hold_from])) <= 1e-18
    assert np.max(np.abs(e1)) < 1e-6  # within the 1 um band over the whole trial


def test_model_file_schema_for_static_gains_and_delays():
    d = parse_model(model_file(dc_gain=0.5, delay_s=3e-5))
    assert d.poles.size == 0 and d.gain == 0.5 and d.delay_s == 3e-5
    assert parse_model(d.to_json()).delay_s == 3e-5
    assert "delay_s" not in load_model().to_json()  # files without a delay are written as before
    with pytest.raises(ModelFileError, match=r"'delay_s' = -1e-05 must be >= 0"):
        parse_model(model_file(dc_gain=1.0, delay_s=-1e-5))
    with pytest.raises(ModelFileError, match="field 'delay_s' must be a number, got str"):
        parse_model(model_file(dc_gain=1.0, delay_s="1e-5"))
    with pytest.raises(ModelFileError, match="'gain_rad_s' = 0.0"):
        parse_model(model_file(gain_rad_s=0.0))


def test_what_cannot_take_a_delay_or_a_static_gain_says_so(paper_model):
    with pytest.raises(ModelError, match=r"delay_s = 1.5e-05 s is 1.5 samples at 100000 Hz"):
        zoh(ContinuousModel.from_zpk([], [], 1.0, delay_s=1.5e-5), 1 / DT)
    with pytest.raises(ModelError, match="the built-in physical plant needs a model with poles and no delay; "
                                         "model 'g' has a static gain"):
        PhysicalPlant(ContinuousModel.from_zpk([], [], 1.0, name="g"))
    delayed = ContinuousModel.from_zpk(paper_model.poles, paper_model.zeros, paper_model.gain, delay_s=DT, name="d")
    with pytest.raises(ModelError, match="has delay_s = 1e-05 s"):
        PhysicalPlant(delayed)
