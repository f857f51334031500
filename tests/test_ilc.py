import numpy as np
import pytest

from ffcore import LearningError, design, make_profile
from ffcore.ilc import ILCOptions, gradient_update, learn, safe_step

from conftest import A_300G, lifted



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
