"""Update laws beside Algorithm 1 (ffcore.ilc_methods) and learning toward the LP optimum (ffc.reproduce.learning_comparison)."""

import re

import numpy as np
import pytest

from ffc.reproduce import learning_comparison as lc
from ffc.reproduce import report
from ffc.cli import main
from ffc.common import Spec
from ffc.learning import first_within, run_learning, session_config
from ffcore import LearningError, design, load_model, make_profile
from ffcore.ilc import ILCOptions
from ffcore.ilc_methods import (
    LAWS,
    HoldMap,
    LearningLaw,
    ZeroPhaseLowpass,
    gauss_newton_update,
    learn_with,
)
from ffcore.plant import HARDWARE_LIKE, PhysicalPlant
from ffcore.session import LearningSession

from conftest import A_300G, TABLE_I_DC, lifted
from oracles import (dense_algorithm_1, first_applied_index, settle_index, table_i_dlsim, table_i_hinf_norm,
                     table_i_lifted)
from regression_values import (ALGORITHM_1_HALFSINE_TRIALS_TO_1UM, ALGORITHM_1_HALFSINE_TRIALS_TO_1UM_FIXED,
                               LP_OPTIMUM_SETTLE_S)

SPEC = Spec(500e-6, 1e-6, 2.0, A_300G, 100e3)



def _hold_matrix(n, k):
    P = HoldMap(n, k)
    return np.column_stack([P.expand(c) for c in np.eye(P.size)])


@pytest.fixture(scope="module")
def aci_case(d100):
    """A 3 ms ACI move on the exact model: command, y* = G u*, hold 1 ms before the end."""
    ff = design("aci", d100, make_profile("trapezoid", 500e-6, 2.0, A_300G), epsilon=1e-6, horizon_s=3e-3)
    ref = d100.simulate(ff.command)
    return ff.command, ref, ref.size - 100


@pytest.fixture(scope="module")
def scenario(lp_scenario):
    return lp_scenario


@pytest.fixture(scope="module")
def stage(paper_model):
    return PhysicalPlant(paper_model, HARDWARE_LIKE)


def test_gauss_newton_improves_on_the_model_as_it_iterates(d100):
    e = np.r_[np.zeros(30), np.full(170, 1e-6)]
    norms = [gauss_newton_update(d100, e, iterations=k).predicted_error_norm for k in (1, 3, 10, 30)]
    assert all(b < a for a, b in zip(norms, norms[1:])) and norms[0] < np.linalg.norm(e)


@pytest.mark.parametrize("hold", [None, 150])
def test_gauss_newton_iterates_are_the_krylov_least_squares_iterates(d100, hold):
    # Truncated CGLS (and LSQR, the same algorithm) after k steps from 0 minimises ||e + G P v|| over the
    # Krylov space K_k(A^T A, A^T b), A = G P, b = -e: computed here densely from an orthonormal basis
    n = 200
    A = lifted(d100, n) @ _hold_matrix(n, hold)
    e = np.random.default_rng(2).standard_normal(n) * 1e-6
    b = -e
    basis = [A.T @ b]
    for k in range(1, 6):
        Q, _ = np.linalg.qr(np.column_stack(basis))
        c, *_ = np.linalg.lstsq(A @ Q, b, rcond=None)
        v = Q @ c
        s = gauss_newton_update(d100, e, iterations=k, hold_from=hold)
        assert s.iterations == k
        np.testing.assert_allclose(s.du, _hold_matrix(n, hold) @ v, rtol=0, atol=1e-9 * np.max(np.abs(v)))
        basis.append(A.T @ (A @ basis[-1]))


def test_zero_phase_lowpass_keeps_rest_and_hold():
    q = ZeroPhaseLowpass(4000.0, 1e-5)
    np.testing.assert_allclose(q.gain([0.0, 4000.0]), [1.0, 0.5], rtol=1e-9)
    x = np.r_[np.zeros(200), np.ones(400)]
    y = q(x)
    # nothing leaks in from before the record (rest) or after it (held): a held end stays exactly
    assert abs(y[-1] - 1.0) < 1e-12 and np.max(np.abs(y[:20])) < 1e-9
    # zero phase: a symmetric pulse stays centred
    p = np.zeros(301)
    p[150] = 1.0
    yp = q(p)
    np.testing.assert_allclose(yp[140:150], yp[151:161][::-1], atol=1e-12)


@pytest.mark.parametrize("method", [m for m in LAWS if m != "basis"])   # the basis law: tests/test_basis_ilc.py
def test_every_law_converges_monotonically_on_the_exact_model(d100, aci_case, method):
    u, ref, hold = aci_case
    res = learn_with(lambda c, k: d100.simulate(c), d100, 0.8 * u, ref, target=500e-6, epsilon=1e-6,
                     law=LearningLaw(method=method, weight=0.02), options=ILCOptions(max_iterations=6, hold_from=hold))
    norms = [it.error_norm for it in res.iterations]
    assert all(b < a for a, b in zip(norms, norms[1:])), norms
    assert norms[-1] < 0.01 * norms[0]
    held = res.final.command[hold:] - 0.8 * u[hold:]
    assert np.ptp(held) < 1e-15          # the correction is held constant from hold_from


def test_q_filter_keeps_norm_optimal_from_diverging_under_a_5_sample_delay(d100, aci_case):
    """A 50 us delay the model does not know turns the phase past 60 deg from 3.3 kHz on: with w = 0.001
    norm-optimal ILC grows without bound there; Q (4 kHz) stops learning there and stays bounded."""
    u, ref, hold = aci_case
    n = ref.size

    def delayed(c, k):
        return d100.simulate(np.r_[np.zeros(5), c][:n])

    norms = {}
    for q in (None, 4000.0):
        res = learn_with(delayed, d100, u, ref, target=500e-6, epsilon=1e-6,
                         law=LearningLaw(method="norm-optimal", weight=0.001, q_cutoff_hz=q),
                         options=ILCOptions(max_iterations=14, hold_from=hold, patience=100))
        norms[q] = np.array([it.error_norm for it in res.iterations])
    plain, filtered = norms[None], norms[4000.0]
    assert plain[-1] > 10 * plain.min() and plain[-1] > plain[0]       # diverges
    assert filtered[-1] < 1.05 * filtered.min() and filtered[-1] < 0.15 * filtered[0]   # bounded, converged
    assert np.all(np.abs(np.diff(filtered[-4:])) < 0.02 * filtered[-1])


def test_the_divergence_guard_applies_to_every_law(d100, aci_case):
    u, ref, hold = aci_case
    res = learn_with(lambda c, k: -d100.simulate(c), d100, u, ref, target=500e-6, epsilon=1e-6,
                     law=LearningLaw(method="norm-optimal"), options=ILCOptions(max_iterations=20, hold_from=hold))
    assert "diverging" in res.stopped and res.best == 0 and len(res.iterations) < 21


def test_bad_laws_are_named():
    with pytest.raises(LearningError, match="'newton' is unknown"):
        LearningLaw(method="newton")
    with pytest.raises(LearningError, match="weight must be a positive"):
        LearningLaw(weight=0.0)
    with pytest.raises(LearningError, match="q_cutoff_hz"):
        LearningLaw(q_cutoff_hz=-1.0)
    with pytest.raises(LearningError, match="between 0 and Nyquist"):
        ZeroPhaseLowpass(60e3, 1e-5)


# ----------------------------------------------------------------- learning toward the LP optimum


def test_reference_lp_settles_within_the_allowance(scenario, d100):
    # T* is a regression value (tests/regression_values.py), held against a dense lifted-matrix LP in
    # test_optimal.py; the reference LP (band 0.5 um) is checked here on scipy's own ZOH simulation
    assert scenario.optimal_settle_s == pytest.approx(LP_OPTIMUM_SETTLE_S.value, abs=1e-12)
    y = table_i_dlsim(scenario.command, d100.dt)
    np.testing.assert_allclose(scenario.reference, y, rtol=0, atol=1e-13)          # y* = G u_LP
    k = settle_index(y, SPEC.length_m, SPEC.epsilon_m, start=first_applied_index(scenario.command))
    assert k is not None and k * d100.dt == pytest.approx(scenario.reference_settle_s, abs=1e-12)
    assert scenario.reference_settle_s <= scenario.target_settle_s + 1e-12
    assert scenario.target_settle_s == pytest.approx(scenario.optimal_settle_s + 10e-6, abs=1e-12)
    assert settle_index(y, SPEC.length_m, SPEC.epsilon_m * lc.REFERENCE_FRACTION) is not None
    assert scenario.hold_from is not None and scenario.reference.size > scenario.hold_from


def test_part3_norm_optimal_reaches_the_optimum_on_the_stage(scenario, d100, stage):
    law = lc.COMPARED["norm-optimal, w = 0.01"]
    res = lc.run_law(scenario, SPEC, d100, stage, law, start="LP command", trials=2)
    its = res.iterations
    assert its[0].settle_s is None or its[0].settle_s > 1.2e-3       # the LP command alone falls short on the stage
    k = lc.row_of(res, scenario, SPEC, start="LP command", method="no", plant="default").trials_to_target
    assert k is not None and k <= 2
    for it in its[k:]:
        assert it.max_abs_error_m < 1e-6 and it.settle_s <= scenario.optimal_settle_s + 10e-6 + 1e-12


def test_faster_than_algorithm_1_and_the_papers_7_from_zero_input(scenario, d100, stage):
    rows = {}
    for name in ("gradient (Algorithm 1)", "norm-optimal, w = 0.01"):
        res = lc.run_law(scenario, SPEC, d100, stage, lc.COMPARED[name], start="zero input", trials=6)
        rows[name] = lc.row_of(res, scenario, SPEC, start="zero input", method=name, plant="default")
    alg1 = rows["gradient (Algorithm 1)"].trials_to_1um
    fast = rows["norm-optimal, w = 0.01"].trials_to_1um
    assert fast is not None and fast < 7 and (alg1 is None or fast < alg1)
    assert rows["norm-optimal, w = 0.01"].monotonic_move and rows["gradient (Algorithm 1)"].monotonic_move
    # the report's table renders from results.json rows
    js = [r.to_json() for r in rows.values()]
    text = "\n".join(report.comparison_lines(js, {**lc.Comparison(scenario, [], {}).setup_json(), "trials": {"zero input": 6}}))
    assert "| norm-optimal, w = 0.01 | default | " + str(fast) + " |" in text


def test_papers_halfsine_from_zero_in_fewer_trials_with_norm_optimal(paper_model, stage):
    """The paper's Fig. 14 run (zero input, half-sine, y* = shifted y_des): about 7 iterations there.

    Oracle for Algorithm 1's trials (the paper's update, the final value free: ``final_value="free"``):
    eq. (8) with the dense lifted matrix of scipy's dlsim (tests/oracles.py) on the same stage and the
    session's grid, reference and hold; its step 2 / (G(1)^2 + ||G||^2) from Table I's DC gain and a
    fine-grid peak gain. The counts are regression values: 6 free, 4 with the default final value fixed
    where the target is reached (ffcore.trial_update, docs/design/holds.md)."""
    k, runs = {}, {}
    for name, law, fv in (("gradient", None, "free"), ("fixed", None, "record"),
                          ("norm-optimal", LearningLaw(method="norm-optimal", weight=0.01), "record")):
        runs[name] = run_learning(name, SPEC, load_model(), stage, profile_kind="halfsine", initial="zero",
                                  reference="shifted", options=ILCOptions(max_iterations=6), law=law,
                                  final_value=fv, progress=lambda _m: None)
        k[name] = first_within(runs[name], 1e-6)
    s = LearningSession(session_config(SPEC, load_model(), profile_kind="halfsine", initial="zero",
                                       reference="shifted"))
    dt = s.dt
    alpha = 2.0 / (TABLE_I_DC**2 + table_i_hinf_norm(dt) ** 2)
    assert s.alpha == pytest.approx(alpha, rel=1e-6)            # the grids differ; the step is the same
    oracle = dense_algorithm_1(lambda u, j: stage.simulate(u, dt, trial=j).position, table_i_lifted(s.samples, dt),
                               s.initial_command, s.reference, alpha=s.alpha, hold_from=s.hold_from, trials=6)
    its = runs["gradient"].result.iterations
    assert len(its) == len(oracle) == 7
    for it, o in zip(its, oracle):
        np.testing.assert_allclose(it.output, o.output, rtol=0, atol=1e-13)
        assert it.max_abs_error_m == pytest.approx(o.max_abs_error_m, rel=1e-9, abs=1e-15)
        ks = settle_index(o.output, SPEC.length_m, SPEC.epsilon_m, start=first_applied_index(o.command))
        assert it.settle_s == (None if ks is None else pytest.approx(ks * dt, abs=1e-12))
    k_oracle = next(o_k for o_k, o in enumerate(oracle)
                    if o.max_abs_error_m < SPEC.epsilon_m and settle_index(o.output, SPEC.length_m, SPEC.epsilon_m)
                    is not None)
    assert k["gradient"] == k_oracle == ALGORITHM_1_HALFSINE_TRIALS_TO_1UM.value <= 7    # the paper: about 7
    assert k["fixed"] == ALGORITHM_1_HALFSINE_TRIALS_TO_1UM_FIXED.value < k["gradient"]
    assert k["norm-optimal"] is not None and k["norm-optimal"] <= 3


def test_ffc_learn_method_option(capsys):
    assert main(["learn", "--method", "norm-optimal", "--weight", "0.02", "--q-filter", "8000", "--iterations", "2",
                 "--initial", "zero", "--profile", "halfsine"]) == 0
    assert "trial 2" in capsys.readouterr().err


# ----------------------------------------------------------------- the laws against independent oracles
# Oracles: Table I's lifted matrix by scipy's dlsim (tests/oracles.py) in dense least-squares solves, the
# closed-form gain of a digital Butterworth low-pass (bilinear transform), and scipy's sosfiltfilt on the
# documented extension with a pad ten times longer than the filter's.
DT = 1e-5


def _krylov_cgls(A, b, k):
    """The k-th CGLS iterate from 0: argmin ||A x - b|| over K_k(A^T A, A^T b), by a dense orthonormal basis."""
    basis = [A.T @ b]
    for _ in range(1, k):
        basis.append(A.T @ (A @ basis[-1]))
    Q, _ = np.linalg.qr(np.column_stack(basis))
    c, *_ = np.linalg.lstsq(A @ Q, b, rcond=None)
    return Q @ c


@pytest.mark.parametrize("hold", [None, 120])
def test_cg_across_trials_is_cgls_on_the_exact_model(d100, hold):
    """On the exact linear model, conjugate gradients across trials (PR+, exact step) is CGLS: trial k's
    correction u_k - u_0 is the k-th Krylov least-squares iterate (dense, Table I by dlsim)."""
    from oracles import table_i_lifted

    n = 160
    T = table_i_lifted(n, DT)
    ref = T @ np.r_[np.zeros(10), np.full(n - 10, 1e-6)]
    u0 = np.zeros(n)
    res = learn_with(lambda c, k: d100.simulate(c), d100, u0, ref, target=ref[-1], epsilon=1e-6,
                     law=LearningLaw(method="cg"), options=ILCOptions(max_iterations=4, hold_from=hold, patience=10))
    P = _hold_matrix(n, hold)
    A = T @ P
    e0 = res.iterations[0].output - ref
    for k, it in enumerate(res.iterations[1:], start=1):
        x = P @ _krylov_cgls(A, -e0, k)
        np.testing.assert_allclose(it.command - u0, x, rtol=0, atol=1e-6 * np.max(np.abs(x)))


@pytest.mark.parametrize("mismatch", ["gain", "delay"])
def test_cg_across_trials_restarts_when_its_direction_does_not_descend(d100, mismatch):
    """PR+ with the documented restart (d = -g when d . g >= 0), written out densely (Table I by dlsim) on plants
    the model does not match: three times its gain (the oracle restarts: the restart rule is checked) and a
    2-sample delay (no restart, and g_k is not orthogonal to g_k-1 there: the beta formula is checked)."""
    from oracles import table_i_lifted

    n = 120
    T = table_i_lifted(n, DT)
    ref = T @ np.r_[np.zeros(10), np.full(n - 10, 1e-6)]

    def plant(c, k):
        return 3.0 * d100.simulate(c) if mismatch == "gain" else d100.simulate(np.r_[np.zeros(2), c[:-2]])

    res = learn_with(plant, d100, np.zeros(n), ref, target=ref[-1], epsilon=1e-6, law=LearningLaw(method="cg"),
                     options=ILCOptions(max_iterations=5, patience=100, growth_tolerance=1e9))
    u, g_prev, d_prev, restarts = np.zeros(n), None, None, 0
    for k, it in enumerate(res.iterations):
        np.testing.assert_allclose(it.command, u, rtol=0, atol=1e-6 * max(np.max(np.abs(u)), 1e-12))
        e = plant(u, k) - ref
        g = T.T @ e
        d = -g
        if g_prev is not None:
            beta = max(0.0, float(g @ (g - g_prev)) / float(g_prev @ g_prev))
            d = -g + beta * d_prev
            if float(d @ g) >= 0.0:
                d, restarts = -g, restarts + 1
        g_prev, d_prev = g, d
        Td = T @ d
        u = u + (-float(e @ Td) / float(Td @ Td)) * d
    assert (restarts >= 1) == (mismatch == "gain")


def test_cg_and_gauss_newton_take_no_step_on_a_zero_error(d100):
    """A zero error (or one G^T cannot see: only the first sample, which a strictly proper model's input cannot
    reach) gives du = 0 and the documented zero-work result."""
    from ffcore.ilc_methods import make_update

    du, step = make_update(d100, LearningLaw(method="cg"), samples=30)(np.zeros(30))
    assert step == 0.0 and du.shape == (30,) and not np.any(du)
    e = np.r_[1e-6, np.zeros(29)]
    s = gauss_newton_update(d100, e)
    assert (s.iterations, s.relative_residual, s.predicted_error_norm) == (0, 0.0, 1e-6)
    assert s.du.shape == (30,) and not np.any(s.du)


def test_gauss_newton_solves_to_its_tolerance(d100):
    """Run long enough, the solve reaches the least-squares solution: an inconsistent e (dense min-norm
    lstsq of Table I's lifted matrix) and a consistent one e = G x (the predicted error then vanishes); the
    default truncation is 10 steps; fixed_tail keeps du = 0 from hold_from on."""
    from oracles import table_i_lifted

    n = 40
    T = table_i_lifted(n, DT)
    rng = np.random.default_rng(3)
    e = rng.standard_normal(n) * 1e-6
    v, *_ = np.linalg.lstsq(T, -e, rcond=1e-12)
    s = gauss_newton_update(d100, e, iterations=2000, rtol=1e-12)
    np.testing.assert_allclose(s.du, v, rtol=0, atol=1e-7 * np.max(np.abs(v)))
    s = gauss_newton_update(d100, e, iterations=5)          # the normal equations' residual, truncated
    r = T.T @ (e + T @ s.du)
    assert s.relative_residual == pytest.approx(np.linalg.norm(r) / np.linalg.norm(T.T @ e), rel=1e-6)
    consistent = T @ (rng.standard_normal(n) * 1e-6)
    s = gauss_newton_update(d100, consistent, iterations=2000, rtol=1e-12)
    assert s.predicted_error_norm < 1e-8 * np.linalg.norm(consistent)
    assert gauss_newton_update(d100, e).iterations == 10
    fixed = gauss_newton_update(d100, e, iterations=5, hold_from=25, fixed_tail=True)
    assert not np.any(fixed.du[25:])
    A = T[:, :25]
    np.testing.assert_allclose(fixed.du[:25], _krylov_cgls(A, -e, 5), rtol=0,
                               atol=1e-8 * np.max(np.abs(fixed.du)))
    with pytest.raises(LearningError, match=r"^iterations must be an integer >= 1, got 0$"):
        gauss_newton_update(d100, e, iterations=0)


def test_zero_phase_lowpass_against_its_closed_form_and_scipy(d100):
    """|Q(f)| = |B(f)|^2 = 1 / (1 + (tan(pi f dt) / tan(pi fc dt))^(2 N)) (bilinear Butterworth), N = 2 by default;
    Q x = scipy's sosfiltfilt on x preceded by zeros and followed by its last value for a pad 10 times longer
    (nothing then reaches the record from the pad's ends); the cutoff must be in (0, Nyquist)."""
    fc, f = 4000.0, np.array([1000.0, 8000.0, 20000.0])
    closed = lambda order: 1 / (1 + (np.tan(np.pi * f * DT) / np.tan(np.pi * fc * DT)) ** (2 * order))  # noqa: E731
    np.testing.assert_allclose(ZeroPhaseLowpass(fc, DT).gain(f), closed(2), rtol=1e-9)
    np.testing.assert_allclose(ZeroPhaseLowpass(fc, DT, order=4).gain(f), closed(4), rtol=1e-9)
    import scipy.signal as sig

    for order in (1, 2, 5):
        q = ZeroPhaseLowpass(fc, DT, order)
        x = np.r_[np.zeros(20), np.linspace(0.0, 1e-6, 150), 1e-6 + 1e-7 * np.sin(np.arange(30.0))]
        pad = 10 * q.pad
        ext = np.r_[np.zeros(pad), x, np.full(pad, x[-1])]
        want = sig.sosfiltfilt(sig.butter(order, fc, fs=1 / DT, output="sos"), ext, padtype=None)[pad:pad + x.size]
        np.testing.assert_allclose(q(x), want, rtol=0, atol=1e-13 * 1e-6)
    ZeroPhaseLowpass(0.5, DT)
    for bad in (0.0, 0.5 / DT, 50e3, -1.0):
        with pytest.raises(LearningError, match=re.escape(f"q_cutoff_hz = {bad!r} Hz must be between 0 and Nyquist "
                                                          "(50000 Hz)")):
            ZeroPhaseLowpass(bad, DT)


@pytest.mark.parametrize("kw, message", [
    (dict(method="basis", weight=-1.0), "weight must be a finite number >= 0, got -1.0"),
    (dict(method="basis", weight=float("inf")), "weight must be a finite number >= 0, got inf"),
    (dict(weight=float("inf")), "weight must be a positive finite number, got inf"),
    (dict(estimator="ml"), "estimator 'ml' is unknown; expected one of ('ls', 'iv')"),
    (dict(basis="fir"), "basis must be a BasisSpec, got 'fir'"),
    (dict(method="gradient", alpha=0.0), "alpha must be a positive finite number, got 0.0"),
    (dict(method="gradient", alpha=float("inf")), "alpha must be a positive finite number, got inf"),
    (dict(inner_tol=0.0), "inner_tol must be in (0, 1), got 0.0"),
    (dict(inner_tol=1.0), "inner_tol must be in (0, 1), got 1.0"),
    (dict(inner_iterations=0), "inner_iterations must be None or an integer >= 1, got 0"),
    (dict(inner_iterations=2.5), "inner_iterations must be None or an integer >= 1, got 2.5"),
    (dict(q_cutoff_hz=0.0), "q_cutoff_hz must be None or a positive finite number [Hz], got 0.0"),
    (dict(q_cutoff_hz=float("inf")), "q_cutoff_hz must be None or a positive finite number [Hz], got inf"),
    (dict(q_order=0), "q_order must be an integer in 1..8, got 0"),
    (dict(q_order=9), "q_order must be an integer in 1..8, got 9"),
    (dict(q_order=2.0), "q_order must be an integer in 1..8, got 2.0"),
])
def test_every_law_option_is_checked_at_its_bound(kw, message):
    with pytest.raises(LearningError, match=f"^{re.escape(message)}$"):
        LearningLaw(**kw)


def test_the_basis_law_takes_a_zero_weight_and_learn_with_reports_progress(d100, aci_case):
    assert LearningLaw(method="basis", weight=0.0).weight == 0.0
    edge = LearningLaw(inner_iterations=1, q_cutoff_hz=0.5, q_order=1)          # the smallest valid values
    assert (edge.inner_iterations, edge.q_cutoff_hz, edge.q_order) == (1, 0.5, 1) and LearningLaw(q_order=8).q_order == 8
    u, ref, hold = aci_case
    seen = []
    res = learn_with(lambda c, k: d100.simulate(c), d100, u, ref, target=500e-6, epsilon=1e-6,
                     law=LearningLaw(method="basis"), options=ILCOptions(max_iterations=1), progress=seen.append)
    assert [it.iteration for it in seen] == [0, 1] and seen == res.iterations


def test_norm_optimal_update_refuses_a_bad_weight_and_holds_its_tail_by_default(d100):
    from ffcore.ilc_methods import norm_optimal_update

    e = np.r_[np.zeros(10), np.full(50, 1e-6)]
    for bad in (0.0, -0.1, float("inf"), float("nan")):
        message = f"^{re.escape(f'weight must be a positive finite number, got {bad!r}')}$"
        with pytest.raises(LearningError, match=message):
            norm_optimal_update(d100, e, weight=bad)
        with pytest.raises(LearningError, match=message):                  # also with nothing to solve
            norm_optimal_update(d100, np.r_[1e-6, np.zeros(29)], weight=bad)
    held = norm_optimal_update(d100, e, weight=0.02, hold_from=40).du
    assert np.ptp(held[40:]) == 0.0 and held[-1] != 0.0          # held (learned), not fixed at zero
    s = norm_optimal_update(d100, np.r_[1e-6, np.zeros(29)], weight=0.02)   # G^T e = 0: nothing to solve
    assert (s.iterations, s.relative_residual, s.predicted_error_norm) == (0, 0.0, 1e-6)
    assert s.du.shape == (30,) and not np.any(s.du)


def _dense_hold(n, k, fixed):
    """P of a hold from k: [I_k, 1/sqrt(n - k) 1] (tests/oracles.py), or [I_k; 0] when the tail is fixed."""
    from oracles import hold_map

    if k is None or k >= n:
        return np.eye(n)
    return np.eye(n)[:, :k] if fixed else hold_map(n, k)


@pytest.mark.parametrize("k, fixed", [(None, False), (30, False), (30, True), (49, False), (50, True), (50, False),
                                      (80, False)])
def test_hold_map_restricts_and_expands_as_its_dense_matrix(k, fixed):
    P = HoldMap(50, k, fixed=fixed)
    D = _dense_hold(50, k, fixed)
    x = np.random.default_rng(8).standard_normal(50)
    assert P.size == D.shape[1] and P.fixed == (fixed and k is not None and k < 50)
    np.testing.assert_allclose(P.restrict(x), D.T @ x, rtol=0, atol=1e-15)
    np.testing.assert_allclose(P.expand(D.T @ x), D @ (D.T @ x), rtol=0, atol=1e-15)
    np.testing.assert_allclose(P.project(x), D @ (D.T @ x), rtol=0, atol=1e-15)


@pytest.mark.parametrize("method, fixed", [("gradient", False), ("gradient", True), ("norm-optimal", True),
                                           ("gauss-newton", True)])
def test_make_update_is_each_laws_dense_step(d100, method, fixed):
    """make_update's correction for one error against the dense lifted solve (Table I by dlsim): the gradient
    -alpha P P^T T^T e (alpha the law's, or 2 / (G(1)^2 + ||G||^2)), norm-optimal's regularised least squares
    and Gauss-Newton's Krylov iterate (inner_iterations), with the tail held or fixed at zero."""
    from ffcore.ilc_methods import make_update
    from oracles import table_i_hinf_norm, table_i_lifted

    n, k = 80, 60
    T = table_i_lifted(n, DT)
    P = _dense_hold(n, k, fixed)
    e = np.random.default_rng(9).standard_normal(n) * 1e-6
    if method == "gradient":
        for alpha, want_alpha in ((0.3, 0.3), (None, 2.0 / (TABLE_I_DC**2 + table_i_hinf_norm(DT) ** 2))):
            du, step = make_update(d100, LearningLaw(method=method, alpha=alpha), samples=n, hold_from=k,
                                   fixed_tail=fixed)(e)
            assert step == pytest.approx(want_alpha, rel=1e-6)
            want = -want_alpha * (P @ (P.T @ (T.T @ e)))
            np.testing.assert_allclose(du, want, rtol=0, atol=1e-6 * np.max(np.abs(want)))
        return
    if method == "norm-optimal":
        A = T @ P
        want = P @ np.linalg.solve(A.T @ A + 0.05 * np.eye(P.shape[1]), -(A.T @ e))
        law = LearningLaw(method=method, weight=0.05)
    else:
        want = P @ _krylov_cgls(T @ P, -e, 4)
        law = LearningLaw(method=method, inner_iterations=4, inner_tol=1e-12)
    du, step = make_update(d100, law, samples=n, hold_from=k, fixed_tail=fixed)(e)
    assert step == 1.0
    np.testing.assert_allclose(du, want, rtol=0, atol=1e-6 * np.max(np.abs(want)))
    if fixed:
        assert not np.any(du[k:])


def test_the_q_filter_keeps_the_filtered_learned_correction(d100):
    """With a Q-filter the learned correction follows Delta+ = P P^T Q (Delta + du) and the law returns
    Delta+ - Delta: written out with the dense gradient step and scipy's sosfiltfilt on the documented extension
    (a pad ten times longer)."""
    import scipy.signal as sig

    from ffcore.ilc_methods import make_update
    from oracles import table_i_lifted

    n, k, fc = 90, 70, 6000.0
    T = table_i_lifted(n, DT)
    P = _dense_hold(n, k, False)
    update = make_update(d100, LearningLaw(method="gradient", alpha=0.5, q_cutoff_hz=fc, q_order=3), samples=n,
                         hold_from=k)
    sos = sig.butter(3, fc, fs=1 / DT, output="sos")
    pad = 10 * ZeroPhaseLowpass(fc, DT, 3).pad

    def q(x):
        ext = np.r_[np.zeros(pad), x, np.full(pad, x[-1])]
        return sig.sosfiltfilt(sos, ext, padtype=None)[pad:pad + n]

    learned = np.zeros(n)
    rng = np.random.default_rng(10)
    for _ in range(3):
        e = rng.standard_normal(n) * 1e-6
        du, step = update(e)
        new = P @ (P.T @ q(learned - 0.5 * (P @ (P.T @ (T.T @ e)))))
        np.testing.assert_allclose(du, new - learned, rtol=0, atol=1e-6 * np.max(np.abs(new - learned)))
        assert step == 0.5
        learned = new


def test_make_update_refuses_what_the_basis_law_cannot_do(d100, aci_case):
    from ffcore.ilc_methods import make_update

    u, ref, _hold = aci_case
    law = LearningLaw(method="basis")
    with pytest.raises(LearningError, match=r"^the basis law needs the run's reference y\* and command u\*$"):
        make_update(d100, law, samples=u.size, reference=ref)
    with pytest.raises(LearningError, match=r"^the basis law needs the run's reference y\* and command u\*$"):
        make_update(d100, law, samples=u.size, command=u)
    with pytest.raises(LearningError, match=r"^the basis law's command is u\* \+ Phi theta: its tail cannot be fixed "
                                            r"apart from theta \(final_value free\)$"):
        make_update(d100, law, samples=u.size, reference=ref, command=u, hold_from=10, fixed_tail=True)
    with pytest.raises(LearningError, match=f"^reference has {u.size} samples; expected {u.size + 1}$"):
        make_update(d100, law, samples=u.size + 1, reference=ref, command=u)
    with pytest.raises(LearningError, match=r"^the basis law takes no Q-filter \(its correction is a filter of y\* "
                                            r"already\)$"):
        make_update(d100, LearningLaw(method="basis", q_cutoff_hz=4000.0), samples=u.size, reference=ref, command=u)


@pytest.mark.parametrize("bad, message", [
    (np.zeros((2, 3)), "tracking error must be a 1-D record of at least 2 samples, got shape (2, 3)"),
    (np.zeros(1), "tracking error must be a 1-D record of at least 2 samples, got shape (1,)"),
    (np.r_[0.0, 0.0, 0.0, np.nan, np.inf], "tracking error has a non-finite value nan at sample 3"),
    (np.r_[0.0, -np.inf, np.nan], "tracking error has a non-finite value -inf at sample 1"),
])
def test_the_laws_refuse_a_bad_error_record_naming_it(d100, bad, message):
    from ffcore.ilc_methods import norm_optimal_update

    for solve in (lambda e: norm_optimal_update(d100, e, weight=0.1), lambda e: gauss_newton_update(d100, e)):
        with pytest.raises(LearningError, match=f"^{re.escape(message)}$"):
            solve(bad)
    s = norm_optimal_update(d100, np.array([0.0, 1e-6]), weight=0.1)          # 2 samples: the shortest record
    assert s.du.shape == (2,)


@pytest.mark.parametrize("hold, fixed", [(None, False), (40, False), (40, True)])
def test_the_normal_equations_residual_of_the_exact_solve_is_small(d100, hold, fixed):
    """norm_optimal_update's relative_residual, computed apart from its solve, is that of the dense normal
    equations (Table I by dlsim) at its solution: about 1e-13 (the exact solve), far below what any other du
    leaves."""
    from ffcore.ilc_methods import norm_optimal_update
    from oracles import table_i_lifted

    n, w = 60, 0.02
    T = table_i_lifted(n, DT)
    P = _dense_hold(n, hold, fixed)
    e = np.r_[np.zeros(10), np.full(n - 10, 1e-6)]
    s = norm_optimal_update(d100, e, weight=w, hold_from=hold, fixed_tail=fixed)
    assert s.relative_residual < 1e-9 and s.iterations == 1              # one backward and one forward pass
    off = s.du * 1.001
    r = P.T @ (T.T @ (e + T @ off)) + w * (P.T @ off)
    assert np.linalg.norm(r) / np.linalg.norm(P.T @ (T.T @ e)) > 1e-5       # the check can tell a wrong du
    assert s.predicted_error_norm == pytest.approx(np.linalg.norm(e + T @ s.du), rel=1e-6)


def test_make_update_hands_the_basis_law_its_start_and_window(d100, aci_case):
    """The basis law from make_update is BasisUpdate with the law's basis, weight and estimator and the given
    theta and rest window (each tested against its own oracles in tests/test_basis_ilc.py): the same first
    correction as one built directly, and a different one without the window."""
    from ffcore.basis import rest_window
    from ffcore.basis_ilc import BasisUpdate
    from ffcore.ilc_methods import make_update

    from ffcore.basis import BasisSpec

    u, ref, hold = aci_case
    law = LearningLaw(method="basis", weight=0.1, estimator="iv", basis=BasisSpec(families=("derivatives",
                                                                                           "command-fir")))
    window = rest_window(u.size, rest=hold - 50, hold=hold)
    direct = BasisUpdate(d100, law.basis, reference=ref, command=u, weight=0.1, estimator="iv", window=window)
    theta = np.linspace(-1.0, 1.0, direct.basis.size) * 1e-3
    direct = BasisUpdate(d100, law.basis, reference=ref, command=u, weight=0.1, estimator="iv", theta=theta,
                         window=window)
    upd = make_update(d100, law, samples=u.size, reference=ref, command=u, theta=theta, basis_window=window)
    np.testing.assert_array_equal(upd.theta, theta)
    e = d100.simulate(0.9 * u) - ref
    du, du_direct = upd(e)[0], direct(e)[0]
    np.testing.assert_allclose(du, du_direct, rtol=0, atol=1e-12 * np.max(np.abs(du_direct)))
    plain = make_update(d100, law, samples=u.size, reference=ref, command=u, theta=theta)(e)[0]
    assert np.max(np.abs(plain - du)) > 1e-6 * np.max(np.abs(du))
    ls = make_update(d100, LearningLaw(method="basis", weight=0.1, basis=law.basis), samples=u.size, reference=ref,
                     command=u, theta=theta, basis_window=window)(e)[0]
    assert np.max(np.abs(ls - du)) > 1e-6 * np.max(np.abs(du))          # the estimator matters here


def test_make_update_hands_gauss_newton_its_truncation_and_tolerance(d100):
    """The law's inner_iterations (default 10) and inner_tol reach gauss_newton_update (whose iterates are the
    dense Krylov ones: test_gauss_newton_iterates_are_the_krylov_least_squares_iterates)."""
    from ffcore.ilc_methods import make_update

    e = np.random.default_rng(11).standard_normal(80) * 1e-6
    default = make_update(d100, LearningLaw(method="gauss-newton"), samples=80)(e)[0]
    np.testing.assert_array_equal(default, gauss_newton_update(d100, e, iterations=10).du)
    assert np.max(np.abs(default - gauss_newton_update(d100, e, iterations=11).du)) > 0
    loose = make_update(d100, LearningLaw(method="gauss-newton", inner_iterations=500, inner_tol=0.5), samples=80)(e)[0]
    s = gauss_newton_update(d100, e, iterations=500, rtol=0.5)
    np.testing.assert_array_equal(loose, s.du)
    assert s.iterations < 500 and np.max(np.abs(loose - gauss_newton_update(d100, e, iterations=500).du)) > 0
