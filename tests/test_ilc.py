import re
import warnings

import numpy as np
import pytest

from ffcore import LearningError, design, make_profile
from ffcore.ilc import ILCOptions, gradient_update, learn, safe_step

from conftest import A_300G, TABLE_I_DC, lifted



def test_adjoint_is_the_transpose_of_the_lifted_matrix(d100):
    n = 200
    T = lifted(d100, n)
    e = np.random.default_rng(0).standard_normal(n)
    du, _ = gradient_update(d100, e, alpha=1.0)
    np.testing.assert_allclose(-du, T.T @ e, atol=1e-10 * np.max(np.abs(T.T @ e)))


def test_safe_step_is_inside_the_monotone_range(d100):
    n = 400
    smax = np.linalg.norm(lifted(d100, n), 2)
    assert smax <= d100.hinf_norm() * (1 + 1e-6)
    assert 0 < safe_step(d100) < 2 / d100.hinf_norm() ** 2


@pytest.mark.parametrize("fraction", [0.1, 0.5, 1.0, 1.5, 1.95])
def test_monotone_on_the_exact_model_for_every_safe_alpha(d100, fraction):
    alpha = fraction / d100.hinf_norm() ** 2
    p = make_profile("trapezoid", 500e-6, 2.0, A_300G)
    ff = design("aci", d100, p, epsilon=1e-6, horizon_s=3e-3)
    ref = d100.simulate(ff.command)
    # start from a poor command: the inverse's command scaled and truncated
    u0 = 0.8 * ff.command
    res = learn(lambda u, k: d100.simulate(u), d100, u0, ref, target=500e-6, epsilon=1e-6,
                options=ILCOptions(alpha=alpha, max_iterations=12))
    norms = [it.error_norm for it in res.iterations]
    assert all(b < a for a, b in zip(norms, norms[1:]))


def test_divergence_guard_keeps_the_best(d100):
    p = make_profile("trapezoid", 500e-6, 2.0, A_300G)
    ff = design("aci", d100, p, epsilon=1e-6, horizon_s=2e-3)
    ref = d100.simulate(ff.command)
    # a plant with the opposite sign: the model's gradient pushes it away
    res = learn(lambda u, k: -d100.simulate(u), d100, ff.command, ref, target=500e-6, epsilon=1e-6,
                options=ILCOptions(max_iterations=20))
    assert "diverging" in res.stopped and res.best == 0
    assert len(res.iterations) < 21


def test_plant_failure_ends_the_run_and_keeps_the_history(d100):
    def plant(u, k):
        if k == 2:
            return np.full(u.shape, np.nan)
        return d100.simulate(u)

    p = make_profile("trapezoid", 500e-6, 2.0, A_300G)
    ff = design("aci", d100, p, epsilon=1e-6, horizon_s=2e-3)
    res = learn(plant, d100, 0.9 * ff.command, d100.simulate(ff.command), target=500e-6, epsilon=1e-6,
                options=ILCOptions(max_iterations=5))
    assert len(res.iterations) == 2 and "trial 2 failed" in res.stopped and "non-finite" in res.stopped


@pytest.mark.parametrize("error", [RuntimeError("the drive tripped"), ZeroDivisionError("float division by zero"),
                                   OSError(5, "Input/output error")])
def test_a_plant_exception_of_any_type_ends_the_run_with_its_reason_and_the_history(d100, error):
    """A vendor's plant may raise anything: the run stops with the exception's type and text, trials 0..2 kept."""
    def plant(u, k):
        if k == 3:
            raise error
        return d100.simulate(u)

    ff = design("aci", d100, make_profile("trapezoid", 500e-6, 2.0, A_300G), epsilon=1e-6, horizon_s=2e-3)
    ref = d100.simulate(ff.command)
    res = learn(plant, d100, 0.9 * ff.command, ref, target=500e-6, epsilon=1e-6, options=ILCOptions(max_iterations=5))
    assert [it.iteration for it in res.iterations] == [0, 1, 2]
    assert res.stopped.startswith(f"trial 3 failed: {type(error).__name__}: {error}")
    assert res.best == 2                                  # Algorithm 1 on the exact model: every trial better
    np.testing.assert_array_equal(res.iterations[0].command, 0.9 * ff.command)
    with pytest.raises(LearningError, match="the initial trial failed: trial 0 failed: RuntimeError: down"):
        learn(lambda u, k: (_ for _ in ()).throw(RuntimeError("down")), d100, ff.command, ref, target=500e-6,
              epsilon=1e-6)


def test_ctrl_c_in_the_plant_is_not_swallowed(d100):
    def plant(u, k):
        if k == 1:
            raise KeyboardInterrupt
        return d100.simulate(u)

    ff = design("aci", d100, make_profile("trapezoid", 500e-6, 2.0, A_300G), epsilon=1e-6, horizon_s=2e-3)
    with pytest.raises(KeyboardInterrupt):
        learn(plant, d100, ff.command, d100.simulate(ff.command), target=500e-6, epsilon=1e-6)


def test_bad_options_are_named():
    with pytest.raises(LearningError, match="alpha must be a positive"):
        ILCOptions(alpha=-1.0)
    with pytest.raises(LearningError, match="max_iterations"):
        ILCOptions(max_iterations=-2)


def test_line_search_is_exact_on_the_model(d100):
    e = np.random.default_rng(2).standard_normal(300) * 1e-6
    du, alpha = gradient_update(d100, e, line_search=True)
    G = d100.as_filter()
    f = lambda a: np.linalg.norm(e + a / alpha * G.apply_causal(du))  # noqa: E731
    assert f(alpha) <= min(f(0.9 * alpha), f(1.1 * alpha))


# --------------------------------------------------------------- learn() against independent oracles
# The oracles: the dense lifted Algorithm 1 of tests/oracles.py (Table I's impulse response by scipy's dlsim),
# the step 2 / (G(1)^2 + ||G||_inf^2) from Table I's DC gain and a fine-grid peak gain, and scripted plants
# whose error sequence is set by the test, so the stopping rules' outcome follows from the documented rule.
DT = 1e-5


@pytest.fixture(scope="module")
def move(d100):
    """A 3 ms ACI move on the exact model, its command scaled by 0.8 (a poor start), y* = G u*."""
    ff = design("aci", d100, make_profile("trapezoid", 500e-6, 2.0, A_300G), epsilon=1e-6, horizon_s=3e-3)
    return 0.8 * ff.command, d100.simulate(ff.command)


def _oracle_step():
    from oracles import table_i_hinf_norm

    return 2.0 / (TABLE_I_DC**2 + table_i_hinf_norm(DT) ** 2)


@pytest.mark.parametrize("alpha, hold", [(0.5, None), (1.2, 250), (None, None), (None, 250)])
def test_learn_is_the_dense_lifted_algorithm_1(d100, move, alpha, hold):
    """Every trial's command, output and update of learn() against eq. (8) with the dense lifted matrix of
    Table I (dlsim), for a given alpha and the default one (2 / (G(1)^2 + ||G||^2) from Table I), held or not."""
    from oracles import dense_algorithm_1, table_i_lifted

    u0, ref = move
    T = table_i_lifted(u0.size, DT)
    res = learn(lambda u, k: d100.simulate(u), d100, u0, ref, target=500e-6, epsilon=1e-6,
                options=ILCOptions(alpha=alpha, max_iterations=3, hold_from=hold))
    a = _oracle_step() if alpha is None else alpha
    oracle = dense_algorithm_1(lambda u, k: d100.simulate(u), T, u0, ref, alpha=a, hold_from=hold, trials=3)
    assert [it.iteration for it in res.iterations] == [0, 1, 2, 3]
    assert res.iterations[0].update_norm == 0.0 and res.iterations[0].alpha == 0.0
    for k, (it, o) in enumerate(zip(res.iterations, oracle)):
        np.testing.assert_allclose(it.command, o.command, rtol=0, atol=1e-6 * np.max(np.abs(o.command)))
        assert it.error_norm == pytest.approx(o.error_norm, rel=1e-5)
        if k:
            assert it.alpha == pytest.approx(a, rel=1e-6)
            assert it.update_norm == pytest.approx(np.max(np.abs(o.command - oracle[k - 1].command)), rel=1e-5)
    np.testing.assert_array_equal(res.reference, ref)
    if hold is not None:
        assert np.ptp(res.final.command[hold:] - u0[hold:]) < 1e-15


def test_learn_with_line_search_takes_the_exact_minimiser_each_trial(d100, move):
    """line_search: alpha_k = e^T T g / ||T g||^2 with g = T^T e (the dense lifted matrix, dlsim), whatever
    options.alpha says."""
    from oracles import table_i_lifted

    u0, ref = move
    T = table_i_lifted(u0.size, DT)
    res = learn(lambda u, k: d100.simulate(u), d100, u0, ref, target=500e-6, epsilon=1e-6,
                options=ILCOptions(alpha=5.0, line_search=True, max_iterations=2))
    for prev, it in zip(res.iterations, res.iterations[1:]):
        e = prev.output - ref
        g = T.T @ e
        a = float(e @ (T @ g)) / float((T @ g) @ (T @ g))
        assert it.alpha == pytest.approx(a, rel=1e-6)
        np.testing.assert_allclose(it.command, prev.command - a * g, rtol=0, atol=1e-6 * np.max(np.abs(it.command)))


def test_gradient_update_step_defaults_and_refusals(d100):
    """The default step is Table I's 2 / (G(1)^2 + ||G||^2); the line search of a zero error takes no step; a
    step that is not a positive finite number, or a non-finite error, is refused naming the value (and the
    sample)."""
    from oracles import table_i_lifted

    e = np.random.default_rng(5).standard_normal(200) * 1e-6
    du, a = gradient_update(d100, e)
    assert a == pytest.approx(_oracle_step(), rel=1e-6)
    np.testing.assert_allclose(du, -a * (table_i_lifted(200, DT).T @ e), rtol=0, atol=1e-9 * np.max(np.abs(du)))
    du0, a0 = gradient_update(d100, np.zeros(50), line_search=True)
    assert a0 == 0.0 and not np.any(du0)
    for bad in (0.0, -1.0, float("inf"), float("nan")):
        with pytest.raises(LearningError, match=re.escape(f"alpha must be a positive finite number, got {bad!r}")):
            gradient_update(d100, e, bad)
    x = np.zeros(20)
    x[7], x[9] = np.nan, np.inf
    with pytest.raises(LearningError, match=re.escape("tracking error has a non-finite value nan at sample 7")):
        gradient_update(d100, x)
    x[7] = -np.inf
    with pytest.raises(LearningError, match=re.escape("tracking error has a non-finite value -inf at sample 7")):
        gradient_update(d100, x)


def test_a_hold_at_or_past_the_record_end_is_no_hold(d100):
    """hold_from >= the record's length changes nothing (and averages no empty tail: no RuntimeWarning)."""
    e = np.random.default_rng(6).standard_normal(60) * 1e-6
    plain, _ = gradient_update(d100, e, 1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for k in (60, 61):
            np.testing.assert_array_equal(gradient_update(d100, e, 1.0, hold_from=k)[0], plain)


def _scripted(reference, errors):
    """A plant that ignores the command and returns y = y* + errors[k] on trial k."""
    return lambda u, k: reference + errors[k]


@pytest.mark.parametrize("scales, patience, records, best", [
    ([1.0, 1.1, 1.2, 1.3, 1.4], 2, 3, 0),          # grows from trial 1: stops at the 2nd growth
    ([1.0, 1.1, 1.2, 1.3, 1.4], 3, 4, 0),
    ([1.0, 1.1, 1.2, 1.3, 1.4], 1, 2, 0),
    ([1.0, 0.5, 0.6, 0.7, 0.8], 2, 4, 1),          # improves once, then grows twice
    ([1.0, 1.04, 1.04, 1.04, 1.04], 2, 5, 0),      # within the 5 % growth tolerance: never diverging
    ([1.0, 1.0, 1.0, 1.0, 1.0], 2, 5, 0),          # equal errors: the first stays the best
])
def test_the_divergence_guard_follows_its_rule(d100, scales, patience, records, best):
    """The documented rule on a scripted error sequence: the 2-norm grows beyond growth_tolerance (5 %) of the
    best for `patience` trials in a row, with the max error not falling, stops the run and keeps the best."""
    ref = np.linspace(0.0, 1e-3, 40)
    shape = np.sin(np.arange(40.0)) * 1e-6
    res = learn(_scripted(ref, [s * shape for s in scales]), d100, np.zeros(40), ref, target=1e-3,
                epsilon=1e-6, options=ILCOptions(alpha=1.0, max_iterations=4, patience=patience),
                update=lambda e: (np.zeros_like(e), 1.0))
    assert len(res.iterations) == records and res.best == best
    if records < len(scales):
        assert res.stopped.startswith(f"diverging: the error grew for {patience} trials in a row")
        assert res.stopped.endswith(f"; kept the best iterate ({best})")
    else:
        assert res.stopped == "reached max_iterations = 4"


def test_a_growing_norm_with_a_steady_max_error_counts_as_growth(d100):
    """The max error not falling (equal) while the 2-norm grows is growth; a falling max error is not."""
    ref = np.zeros(40)
    growing = [np.r_[np.full(m, 1e-6), np.zeros(40 - m)] for m in (10, 12, 14, 16)]   # max 1 um throughout
    res = learn(_scripted(ref, growing), d100, np.zeros(40), ref, target=0.0, epsilon=1e-6,
                options=ILCOptions(alpha=1.0, max_iterations=3), update=lambda e: (np.zeros_like(e), 1.0))
    assert len(res.iterations) == 3 and "diverging" in res.stopped
    falling = [g * (1 - 0.01 * k) for k, g in enumerate(growing)]                         # max falls by 1 %
    res = learn(_scripted(ref, falling), d100, np.zeros(40), ref, target=0.0, epsilon=1e-6,
                options=ILCOptions(alpha=1.0, max_iterations=3), update=lambda e: (np.zeros_like(e), 1.0))
    assert len(res.iterations) == 4 and res.stopped == "reached max_iterations = 3"


def test_tol_error_stops_at_the_first_trial_strictly_below_it(d100):
    ref = np.zeros(16)
    unit = np.r_[1.0, np.zeros(15)] * 2.0**-20                       # max |e| exactly 2^-20 m
    errors = [8 * unit, 2 * unit, unit, 0.5 * unit]
    res = learn(_scripted(ref, errors), d100, np.zeros(16), ref, target=0.0, epsilon=1e-6,
                options=ILCOptions(alpha=1.0, max_iterations=3, tol_error=2.0**-20),
                update=lambda e: (np.full_like(e, 1e-9), 1.0))
    assert len(res.iterations) == 4 and res.stopped == f"max |y - y*| = {2.0**-21:.3g} m below tol_error"
    res = learn(_scripted(ref, errors), d100, np.zeros(16), ref, target=0.0, epsilon=1e-6,
                options=ILCOptions(alpha=1.0, max_iterations=3, tol_error=3 * 2.0**-20),
                update=lambda e: (np.full_like(e, 1e-9), 1.0))
    assert len(res.iterations) == 2 and "below tol_error" in res.stopped


def test_tol_update_stops_before_a_correction_strictly_below_it(d100):
    """The run stops when max |du| < tol_update, before playing that correction; equal is not below."""
    ref = np.zeros(16)
    errors = [np.full(16, 1e-6)] * 5
    steps = iter([2.0**-20, 2.0**-21, 2.0**-22, 2.0**-23])
    res = learn(_scripted(ref, errors), d100, np.zeros(16), ref, target=0.0, epsilon=1e-6,
                options=ILCOptions(alpha=1.0, max_iterations=4, tol_update=2.0**-22),
                update=lambda e: (np.full_like(e, next(steps)), 1.0))
    assert len(res.iterations) == 4                     # 2^-22 (equal) is played, 2^-23 (below) is not
    assert res.stopped == f"max |du| = {2.0**-23:.3g} m below tol_update"
    assert [it.update_norm for it in res.iterations] == [0.0, 2.0**-20, 2.0**-21, 2.0**-22]
    assert [it.alpha for it in res.iterations] == [0.0, 1.0, 1.0, 1.0]


def test_settling_is_counted_from_the_first_applied_command_sample(d100):
    """settle_s from the command's first non-zero sample (tests/oracles.py's counting rule on the record)."""
    from oracles import first_applied_index, settle_index

    ff = design("aci", d100, make_profile("trapezoid", 500e-6, 2.0, A_300G), epsilon=1e-6, horizon_s=3e-3)
    u0 = np.r_[np.zeros(40), ff.command[:-40]]
    res = learn(lambda u, k: d100.simulate(u), d100, u0, d100.simulate(u0), target=500e-6, epsilon=1e-6,
                options=ILCOptions(max_iterations=0))
    y = res.iterations[0].output
    assert first_applied_index(u0) >= 40
    assert res.iterations[0].settle_s == pytest.approx(settle_index(y, 500e-6, 1e-6, start=first_applied_index(u0))
                                                       * DT, abs=1e-12)


def test_learn_records_float64_whatever_it_is_given(d100):
    """An integer command and reference and a float32 plant record: every record float64, the same numbers."""
    ref = [0] * 8
    res = learn(lambda u, k: np.asarray(u, dtype=np.float32) * 0 + np.float32(1e-6), d100, [0] * 8, ref,
                target=0.0, epsilon=1e-6, options=ILCOptions(alpha=1.0, max_iterations=1),
                update=lambda e: (-np.asarray(e), 1.0))
    for it in res.iterations:
        assert it.command.dtype == np.float64 and it.output.dtype == np.float64
    assert res.reference.dtype == np.float64
    np.testing.assert_array_equal(res.iterations[1].command, -np.float32(1e-6).astype(float) * np.ones(8))


def test_bad_records_and_laws_are_refused_naming_them(d100):
    m = d100
    with pytest.raises(LearningError, match=re.escape("command has shape (10,) and reference (11,); expected "
                                                      "equal 1-D shapes")):
        learn(lambda u, k: u, m, np.zeros(10), np.zeros(11), target=0.0, epsilon=1e-6)
    with pytest.raises(LearningError, match=re.escape("command has shape (2, 5) and reference (2, 5)")):
        learn(lambda u, k: u, m, np.zeros((2, 5)), np.zeros((2, 5)), target=0.0, epsilon=1e-6)
    with pytest.raises(LearningError, match="^the initial command has non-finite values$"):
        learn(lambda u, k: u, m, np.r_[np.zeros(9), np.nan], np.zeros(10), target=0.0, epsilon=1e-6)
    res = learn(lambda u, k: u if k == 0 else u[1:], m, np.zeros(10), np.ones(10), target=0.0, epsilon=1e-6,
                options=ILCOptions(alpha=1.0), update=lambda e: (np.full(10, 1e-7), 1.0))
    assert res.stopped == "trial 1 failed: plant returned shape (9,); expected (10,); kept the best iterate (0)"
    for bad in (np.zeros(9), np.r_[np.zeros(9), np.inf]):
        with pytest.raises(LearningError, match=re.escape(f"the update law returned shape {bad.shape} or non-finite "
                                                          "values; expected (10,) finite values")):
            learn(lambda u, k: u, m, np.zeros(10), np.ones(10), target=0.0, epsilon=1e-6,
                  update=lambda e, bad=bad: (bad, 1.0))


@pytest.mark.parametrize("name, value, message", [
    ("alpha", 0.0, "alpha must be a positive finite number, got 0.0"),
    ("alpha", float("inf"), "alpha must be a positive finite number, got inf"),
    ("max_iterations", 1.0, "max_iterations must be an integer >= 0, got 1.0"),
    ("tol_error", float("inf"), "tol_error must be a finite number >= 0, got inf"),
    ("tol_update", -1e-9, "tol_update must be a finite number >= 0, got -1e-09"),
    ("growth_tolerance", float("nan"), "growth_tolerance must be a finite number >= 0, got nan"),
    ("patience", 0, "patience must be an integer >= 1, got 0"),
    ("patience", 1.5, "patience must be an integer >= 1, got 1.5"),
    ("hold_from", 0, "hold_from must be None or an integer >= 1, got 0"),
    ("hold_from", 2.5, "hold_from must be None or an integer >= 1, got 2.5"),
])
def test_every_option_is_checked_at_its_bound(name, value, message):
    with pytest.raises(LearningError, match=f"^{re.escape(message)}$"):
        ILCOptions(**{name: value})


def test_the_smallest_valid_options_are_taken():
    o = ILCOptions(alpha=1e-300, max_iterations=0, tol_error=0.0, patience=1, hold_from=1)
    assert (o.max_iterations, o.patience, o.hold_from) == (0, 1, 1)

