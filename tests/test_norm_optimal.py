"""The exact norm-optimal update (ffcore.norm_optimal) against a dense lifted-matrix solve written here.

The oracle builds G's N x N lower-triangular Toeplitz matrix from the model's impulse response computed
by scipy's dlsim on the model's own state space (not ffcore's modal realisation, not its markov()), the
hold map P from its definition (identity before k; the tail one column of 1/sqrt(N - k), or none), and
solves the normal equations (P^T G^T G P + w I) v = -P^T G^T e with numpy. That impulse response is tied
to independent ZOHs here too: the delayed model's is the paper model's shifted by the delay, and the
biproper one's is scipy's cont2discrete of the expanded tf (conftest.biproper_dlsim).
"""

import numpy as np
import pytest
import scipy.signal as sig

from ffcore import ContinuousModel, LearningError, zoh
from ffcore.discretize import DiscreteModel
from ffcore.ilc_methods import norm_optimal_update
from ffcore.norm_optimal import _riccati, lq_realisation, norm_optimal_gains

from conftest import BIPROPER_POLES, BIPROPER_ZEROS, BIPROPER_K, biproper_dlsim, lifted_from_impulse

N = 300
HOLD = 220
DELAY = 3          # samples of input delay of the delayed case
RATES = {"paper": 100e3, "biproper": 50e3, "delayed": 100e3}


def _impulse(g: DiscreteModel, n: int) -> np.ndarray:
    """h[0..n-1] by scipy.signal.dlsim on (Ad, Bd, Cd, Dd)."""
    return _dlsim_impulse(g.Ad, g.Bd, g.Cd, g.Dd, g.dt, n)


def _dlsim_impulse(A, B, C, D, dt, n):
    u = np.zeros(n)
    u[0] = 1.0
    _, y, _ = sig.dlsim((A, B[:, None], C[None, :], np.array([[D]]), dt), u)
    return y.ravel()


@pytest.fixture(scope="module")
def models(paper_model):
    biproper = ContinuousModel.from_zpk(BIPROPER_POLES, BIPROPER_ZEROS, BIPROPER_K, name="biproper")
    delayed = ContinuousModel.from_zpk(paper_model.poles, paper_model.zeros, paper_model.gain,
                                       delay_s=DELAY / RATES["delayed"], name="delayed")
    return {"paper": zoh(paper_model, RATES["paper"]), "biproper": zoh(biproper, RATES["biproper"]),
            "delayed": zoh(delayed, RATES["delayed"])}


def _hold_matrix(n: int, k: int | None, tail: str, tail_scale: float | None = None) -> np.ndarray:
    """P from its definition; `tail_scale` replaces the held column's 1/sqrt(n - k) (the wrong-weight check)."""
    if k is None:
        return np.eye(n)
    cols = np.eye(n)[:, :k]
    if tail == "fixed":
        return cols
    c = np.zeros(n)
    c[k:] = 1.0 / np.sqrt(n - k) if tail_scale is None else tail_scale
    return np.column_stack([cols, c])


def _dense_du(T: np.ndarray, e: np.ndarray, w: float, P: np.ndarray) -> np.ndarray:
    A = T @ P
    v = np.linalg.solve(A.T @ A + w * np.eye(P.shape[1]), -A.T @ e)
    return P @ v


def test_the_oracles_impulse_responses_are_the_models(models):
    h, hd, hb = (_impulse(models[c], 200) for c in ("paper", "delayed", "biproper"))
    np.testing.assert_allclose(hd, np.r_[np.zeros(DELAY), h[:-DELAY]], rtol=0, atol=1e-14 * np.max(np.abs(h)))
    u = np.zeros(200)
    u[0] = 1.0
    ref = biproper_dlsim(u, models["biproper"].dt)[0]
    np.testing.assert_allclose(hb, ref, rtol=0, atol=1e-12 * np.max(np.abs(ref)))


@pytest.mark.parametrize("case", ["paper", "biproper", "delayed"])
@pytest.mark.parametrize("tail", ["none", "held", "fixed"])
def test_riccati_update_is_the_dense_least_squares_solve(models, case, tail):
    g = models[case]
    assert (g.Dd != 0.0) == (case == "biproper") and (g.order == 10 + DELAY) == (case == "delayed")
    T = lifted_from_impulse(_impulse(g, N))
    e = np.random.default_rng(11).standard_normal(N) * 1e-6
    k = None if tail == "none" else HOLD
    w = 0.01
    ref = _dense_du(T, e, w, _hold_matrix(N, k, tail))
    s = norm_optimal_update(g, e, weight=w, hold_from=k, fixed_tail=tail == "fixed")
    assert np.max(np.abs(s.du - ref)) <= 1e-12 * np.max(np.abs(ref))
    assert s.iterations == 1 and s.relative_residual < 1e-12
    assert s.predicted_error_norm == pytest.approx(np.linalg.norm(e + T @ s.du), rel=1e-12)
    if tail == "held":
        assert np.all(s.du[HOLD:] == s.du[HOLD])
    if tail == "fixed":
        assert np.all(s.du[HOLD:] == 0.0)


def test_the_held_tail_costs_w_per_held_sample(models):
    """The tail's coordinate is one value c for N - k samples: its cost is w (N - k) c^2 (||P v|| = ||v||).
    Costing it w c^2 once (P's tail column of ones) gives another du, far outside the tolerance above."""
    g = models["paper"]
    T = lifted_from_impulse(_impulse(g, N))
    e = np.random.default_rng(12).standard_normal(N) * 1e-6
    w = 0.01
    right = _dense_du(T, e, w, _hold_matrix(N, HOLD, "held"))
    wrong = _dense_du(T, e, w, _hold_matrix(N, HOLD, "held", tail_scale=1.0))
    du = norm_optimal_gains(g, w, N, HOLD, tail="held").solve(e)
    scale = np.max(np.abs(right))
    assert np.max(np.abs(right - wrong)) > 1e-3 * scale
    assert np.max(np.abs(du - right)) <= 1e-12 * scale


def test_realisation_is_sparse_modal_and_the_models_impulse_response(models):
    for case, g in models.items():
        q = lq_realisation(g)
        h = _impulse(g, 200)
        assert q.modal and q.D == g.Dd
        np.testing.assert_allclose(_dlsim_impulse(q.A, q.B, q.C, q.D, g.dt, 200), h, rtol=0,
                                   atol=1e-13 * np.max(np.abs(h)))
        # 2x2 blocks per pole pair (tridiagonal), the delay's register and its coupling column apart
        diag, upper, lower, (rows, cols, values) = q.bands()
        rebuilt = np.diag(diag) + np.diag(upper, 1) + np.diag(lower, -1)
        rebuilt[rows, cols] = values
        np.testing.assert_array_equal(rebuilt, q.A)
        m = DELAY if case == "delayed" else 0
        r = q.states - m
        assert np.count_nonzero(q.A[:r, :r]) <= 2 * r and rows.size <= (r + m - 1 if m else 0), case
        assert lq_realisation(g) is q


@pytest.mark.parametrize("tail", ["none", "held", "fixed"])
def test_riccati_solutions_stay_symmetric_and_positive_semidefinite(models, tail):
    worst = []

    def check(t, P):
        assert np.array_equal(P, P.T), t
        lam = np.linalg.eigvalsh(P)
        worst.append(lam[0] / max(lam[-1], 1e-300))

    q = lq_realisation(models["paper"])
    _riccati(q, 0.01, N, N if tail == "none" else HOLD, tail, on_step=check)
    assert len(worst) == N and min(worst) > -1e-13


def test_gains_are_cached_per_model_weight_length_and_hold(models):
    g = models["paper"]
    a = norm_optimal_gains(g, 0.02, N, HOLD)
    assert norm_optimal_gains(g, 0.02, N, HOLD) is a
    assert norm_optimal_gains(g, 0.02, N, HOLD, tail="fixed") is not a
    assert norm_optimal_gains(g, 0.03, N, HOLD) is not a
    assert norm_optimal_gains(g, 0.02, N, None).tail == "none" == norm_optimal_gains(g, 0.02, N, N + 5).tail


def test_edge_holds_and_zero_error(models):
    g = models["biproper"]
    e = np.random.default_rng(4).standard_normal(40)
    assert np.ptp(norm_optimal_gains(g, 0.1, 40, 0, tail="held").solve(e)) == 0.0
    assert not np.any(norm_optimal_gains(g, 0.1, 40, 0, tail="fixed").solve(e))
    s = norm_optimal_update(g, np.zeros(40), weight=0.1)
    assert (s.iterations, s.relative_residual) == (0, 0.0) and not np.any(s.du)


def test_refusals(models):
    g = models["paper"]
    with pytest.raises(LearningError, match="weight must be a positive finite number, got 0.0"):
        norm_optimal_gains(g, 0.0, N)
    with pytest.raises(LearningError, match="tail 'loose' is unknown"):
        norm_optimal_gains(g, 0.1, N, 10, tail="loose")
    with pytest.raises(LearningError, match=r"tracking error has shape \(3,\); these gains are for 300 samples"):
        norm_optimal_gains(g, 0.1, N).solve(np.zeros(3))
    # a model whose Riccati solution overflows is refused by the R >= w guard, naming the sample
    huge = DiscreteModel(dt=1e-5, Ad=np.array([[0.5]]), Bd=np.array([1e200]), Cd=np.array([1e200]), Dd=0.0,
                         poles=np.array([0.5 + 0j]), zeros=np.zeros(0, complex), gain=1.0)
    with pytest.raises(LearningError, match=r"lost definiteness at sample \d+: R = inf"):
        norm_optimal_gains(huge, 0.1, 20)


@pytest.mark.parametrize("tail", ["none", "held", "fixed"])
def test_hold_map_is_the_definition_used_here(tail):
    from ffcore.ilc_methods import HoldMap

    k = None if tail == "none" else HOLD
    P = HoldMap(N, k, fixed=tail == "fixed")
    np.testing.assert_array_equal(np.column_stack([P.expand(c) for c in np.eye(P.size)]), _hold_matrix(N, k, tail))
