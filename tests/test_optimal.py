"""Minimum-settling-time LP (ffcore.optimal).

References: the paper's 0.86 ms for the approximate causal inverse (Section
II-C) and the design notes' kinematic bounds (docs/design/model.md: 0.8245 ms for
the triangle that stops at 500 um at 300 g, about 0.79 ms with the band),
recomputed below in closed form; the LP's formulation is checked against an
independent dense Markov-parameter LP (the lifted matrix, a test oracle only).
"""

import math
import subprocess
import sys

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.optimize import linprog

from ffcore import (ContinuousModel, DesignError, FFCoreError, design, evaluate, make_profile, peak_rates,
                    settling, zoh)
from ffcore.optimal import OptimalResult, double_integrator, minimum_settling

from conftest import A_300G
from oracles import first_applied_index, settle_index, table_i_dlsim, total_variation
from regression_values import LP_OPTIMUM_SETTLE_S

L, EPS, V = 500e-6, 1e-6, 2.0


def triangle_time(length, a):
    """Rest-to-rest bang-bang time 2 sqrt(L / a) (v_max not reached)."""
    return 2.0 * math.sqrt(length / a)


def band_time(length, eps, a):
    """Continuous kinematic bound with band use: reach L - eps at speed v_e and brake within 2 eps.

    v_e^2 / (2 a) = 2 eps; v_p^2 / (2 a) + (v_p^2 - v_e^2) / (2 a) = L - eps; T = (2 v_p - v_e) / a.
    """
    ve = math.sqrt(2.0 * a * 2.0 * eps)
    vp = math.sqrt(a * (length - eps) + ve * ve / 2.0)
    return (2.0 * vp - ve) / a


@pytest.fixture(scope="module")
def opt100(d100):
    return minimum_settling(d100, L, epsilon=EPS, v_max=V, a_max=A_300G)


@pytest.fixture(scope="module")
def short100(d100):
    """The same on a 1 ms horizon (100 samples): small enough for the dense oracle."""
    return minimum_settling(d100, L, epsilon=EPS, v_max=V, a_max=A_300G, horizon_s=1e-3)


def test_closed_form_references_match_the_design_notes():
    assert triangle_time(L, A_300G) == pytest.approx(0.8245e-3, abs=5e-8)
    assert band_time(L, EPS, A_300G) == pytest.approx(0.79e-3, abs=3e-6)


def test_paper_model_optimum_is_at_or_below_the_aci(opt100, d100):
    p = make_profile("trapezoid", L, V, A_300G)
    aci = evaluate(design("aci", d100, p, epsilon=EPS), d100, epsilon=EPS)
    assert isinstance(opt100, OptimalResult) and opt100.feasible
    assert opt100.settle_s <= aci.settling.time_s
    assert opt100.settle_s <= 0.86e-3 + 1e-12  # the paper's ACI figure
    assert opt100.settle_s == pytest.approx(opt100.settle_index * d100.dt)
    # no command beats the kinematics of the output itself
    assert opt100.settle_s >= band_time(L, EPS, A_300G) - d100.dt


def test_one_sample_earlier_is_certified_infeasible(opt100, d100):
    c = opt100.certificate
    assert c.infeasible and c.status == 2 and "infeasible" in c.message.lower()
    assert "time limit" not in c.message.lower()
    assert c.settle_index == opt100.settle_index - 1 and c.relaxed_by > 0
    assert opt100.infeasible_below_s == pytest.approx(opt100.settle_s - d100.dt)
    # independent check of the verdict: the band K - 1 would need is wider than epsilon
    assert opt100.min_epsilon_below_m > EPS * (1 + c.relaxed_by)
    assert opt100.certified_any_input  # the paper's model: no command of any length settles earlier


def test_command_settles_exactly_at_k_within_the_limits(opt100, d100):
    u = opt100.command
    y = d100.simulate(u)
    st = settling(y, L, EPS, d100.dt)
    assert st.settled and st.index == opt100.settle_index
    # the one settling rule: the LP's first sample is applied (non-zero), so K counts from sample 0
    assert abs(u[0]) > 1e-9 * np.max(np.abs(u))
    v, a = peak_rates(y, d100.dt)
    assert v <= V * (1 + 1e-9) and a <= A_300G * (1 + 1e-9)
    assert (v, a) == pytest.approx((opt100.peak_velocity_m_s, opt100.peak_accel_m_s2))
    np.testing.assert_allclose(d100.simulate_ss(u), y, rtol=0, atol=1e-12)  # independent of the SOS path
    # to the sample on scipy's own ZOH of Table I (tests/oracles.py): the band entered at K and kept to the end
    assert settle_index(table_i_dlsim(u, d100.dt), L, EPS, start=first_applied_index(u)) == opt100.settle_index
    assert np.all(u[opt100.active_samples:] == opt100.terminal_command_m)  # held after the horizon
    assert opt100.max_abs_command_m == pytest.approx(np.max(np.abs(u)))
    assert opt100.n_lp_solves > 0 and opt100.solve_time_s > 0


def test_negative_move_mirrors(d100, short100):
    r = minimum_settling(d100, -L, epsilon=EPS, v_max=V, a_max=A_300G, horizon_s=1e-3)
    assert r.settle_index == short100.settle_index
    assert settling(d100.simulate(r.command), -L, EPS, d100.dt).index == r.settle_index


# --------------------------------------------------------------------------- dense oracle


def dense_lp(model, N, K, factor, *, eps=EPS, length=L, v=V, a=A_300G):
    """The same problem with the lifted Markov matrix: y = H u, inequality rows. Test oracle only."""
    n, dt = model.order, model.dt
    h = model.markov(N)
    H = sla.toeplitz(h, np.zeros(N))                     # y_k = sum_j h[k - j] u_j, k < N
    P = np.column_stack([np.linalg.matrix_power(model.Ad, N - 1 - j) @ model.Bd for j in range(N)])  # x_N
    Z = np.zeros((N + 1, N + 1))                         # variables u_0..u_{N-1}, u_N (held)
    Z[:N, :N] = H
    Z[N, :N] = model.Cd @ P
    Z[N, N] = model.Dd                                   # y_N = Cd x_N + Dd u_N, held for ever
    E = np.hstack([(model.Ad - np.eye(n)) @ P, model.Bd[:, None]])  # (Ad - I) x_N + Bd u_N = 0
    D1 = np.eye(N + 1) - np.eye(N + 1, k=-1)             # y_k - y_{k-1}, y_{-1} = 0
    W = D1 @ Z                                           # first differences, k = 0..N
    S = np.vstack([D1 @ W, -W[-1:]])                     # second, k = 0..N+1 (y held after N)
    band = Z[K:]
    A_ub = np.vstack([W, -W, S, -S, band, -band])
    tgt = length / eps
    b_ub = np.concatenate([np.full(2 * (N + 1), v * dt / eps * factor),
                           np.full(2 * (N + 2), a * dt * dt / eps * factor),
                           np.full(N + 1 - K, tgt + factor), np.full(N + 1 - K, -tgt + factor)])
    res = linprog(np.zeros(N + 1), A_ub=A_ub, b_ub=b_ub, A_eq=E, b_eq=np.zeros(n), bounds=(None, None),
                  method="highs-ipm")
    assert res.status in (0, 2), res.message
    return res.status == 0, Z


def test_sparse_formulation_agrees_with_dense_markov_oracle(d100, short100):
    N, r = 100, short100
    K = round(LP_OPTIMUM_SETTLE_S.value / d100.dt)      # the regression value (84 samples), held here
    assert r.horizon_samples == N and r.active_samples == N
    ok, Z = dense_lp(d100, N, K, 1 - 1e-6)
    assert ok
    assert not dense_lp(d100, N, K - 1, 1 + 1e-6)[0]
    assert r.settle_index == K
    # the sparse LP's command, pushed through the lifted matrix, is the simulated output
    z = np.concatenate([r.command[:N], [r.terminal_command_m]])
    np.testing.assert_allclose(Z @ z, r.output[:N + 1], rtol=0, atol=1e-12)


# --------------------------------------------------------------------------- kinematic bounds


def test_the_log_says_which_lp_each_verdict_is(d100):
    # issue 16: "K = 78 ... feasible" then "K = 78 ... infeasible" with no word of why: the kinematic LP
    # (no model) and the model's LP are named, and whether the limits were relaxed or tightened
    lines = []
    minimum_settling(d100, 100e-6, epsilon=EPS, v_max=V, a_max=A_300G, progress=lines.append)
    kin = [s for s in lines if "output kinematics alone" in s]
    model = [s for s in lines if "model, state at rest at the horizon's end" in s]
    assert kin and model and all("limits relaxed by" in s for s in kin)
    assert any("limits tightened by" in s for s in model)


def test_double_integrator_gives_the_band_bound():
    di = double_integrator(100e3)
    r = minimum_settling(di, L, epsilon=EPS, v_max=V, a_max=A_300G)
    assert r.feasible and r.certificate.infeasible
    assert abs(r.settle_s - band_time(L, EPS, A_300G)) <= 1.5 * di.dt  # about 0.79 ms
    assert r.settle_s < triangle_time(L, A_300G)  # below the exact-stop 0.8245 ms
    y = di.simulate_ss(r.command)
    assert settling(y, L, EPS, di.dt).index == r.settle_index
    v, a = peak_rates(y, di.dt)
    assert a <= A_300G * (1 + 1e-9) and v <= V * (1 + 1e-9)


def test_exact_stop_double_integrator_near_the_triangle():
    # a band of 1 nm: close to stopping exactly; the finite-difference limits are weaker
    # than the continuous ones, so the sampled optimum may be up to a few samples shorter
    di = double_integrator(100e3)
    r = minimum_settling(di, L, epsilon=1e-9, v_max=V, a_max=A_300G)
    t = triangle_time(L, A_300G)
    assert t - 3 * di.dt <= r.settle_s <= t + di.dt


def test_non_minimum_phase_zeros_cost_time(opt100):
    di = minimum_settling(double_integrator(100e3), L, epsilon=EPS, v_max=V, a_max=A_300G)
    assert opt100.settle_index > di.settle_index
    # a minimum-phase lag (strictly proper like the stage, one real pole) meets the kinematic bound
    lag = zoh(ContinuousModel.from_zpk([-2e4], [], 2e4), 100e3)
    r = minimum_settling(lag, L, epsilon=EPS, v_max=V, a_max=A_300G, horizon_s=1e-3)
    assert r.settle_index == di.settle_index


# --------------------------------------------------------------------------- horizon and infeasible requests


def test_horizon_effect_is_monotone(d100, short100, opt100):
    ks = []
    for h in (0.88e-3, 0.92e-3):
        r = minimum_settling(d100, L, epsilon=EPS, v_max=V, a_max=A_300G, horizon_s=h)
        assert r.feasible
        ks.append(r.settle_index)
    ks += [short100.settle_index, opt100.settle_index]  # 1 ms; default: kinematic time + 2 ms
    assert ks == sorted(ks, reverse=True)
    assert ks[-2] == ks[-1]  # 1 ms is already long enough


@pytest.mark.parametrize("kwargs", [
    {"horizon_s": 0.5e-3},                    # shorter than the kinematics
    {"horizon_s": 0.85e-3},                   # kinematics fit, the state cannot come to rest
    {"horizon_s": 5e-3, "a_max": 1.0},        # tiny acceleration
])
def test_impossible_request_is_a_clear_result(d100, kwargs):
    args = {"epsilon": EPS, "v_max": V, "a_max": A_300G, **kwargs}
    r = minimum_settling(d100, L, **args)
    assert not r.feasible
    assert "infeasible within the horizon" in r.message
    assert r.horizon_s == pytest.approx(kwargs["horizon_s"], abs=d100.dt)
    assert r.settle_s is None and r.command is None
    assert r.certificate.infeasible


def test_unreachable_command_bound_reports_the_largest_horizon(d100):
    # |u| <= 400 um cannot hold 500 um at DC gain 0.9665, whatever the horizon
    r = minimum_settling(d100, L, epsilon=EPS, v_max=V, a_max=A_300G, u_max=400e-6)
    assert not r.feasible and "infeasible within the horizon" in r.message and "command limits" in r.message
    assert r.horizon_s > 10e-3  # kinematic time + 10 ms: the second default horizon


def test_command_bound_is_respected(d100, opt100):
    cap = 0.99 * opt100.max_abs_command_m
    r = minimum_settling(d100, L, epsilon=EPS, v_max=V, a_max=A_300G, u_max=cap, horizon_s=1e-3)
    assert r.feasible and r.max_abs_command_m <= cap * (1 + 1e-9)
    assert r.settle_index >= opt100.settle_index


@pytest.mark.parametrize("kwargs, word", [
    ({"epsilon": 0.0}, "epsilon"), ({"a_max": -1.0}, "a_max"), ({"v_max": float("nan")}, "v_max"),
    ({"horizon_s": 1e-6}, "horizon_s"), ({"margin": 0.5}, "margin"), ({"u_max": 0.0}, "u_max"),
    ({"horizon_s": 10.0}, "50000 samples"),   # 1e6 samples at 100 kHz: refused, not tried
])
def test_bad_arguments_raise_design_error(d100, kwargs, word):
    args = {"epsilon": EPS, "v_max": V, "a_max": A_300G, **kwargs}
    with pytest.raises(DesignError, match=word) as info:
        minimum_settling(d100, L, **args)
    assert isinstance(info.value, ValueError) and isinstance(info.value, FFCoreError)


def test_optimal_module_is_pure():
    code = ("import sys, ffcore.optimal; "
            "print(sorted(m for m in ('fmpy', 'pythonfmu', 'matplotlib') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


@pytest.mark.parametrize("guess_s", [0.84e-3, 0.80e-3, 0.95e-3])   # right, too early, too late
def test_a_guess_changes_nothing_but_the_lp_count(short100, d100, guess_s):
    r = minimum_settling(d100, L, epsilon=EPS, v_max=V, a_max=A_300G, horizon_s=1e-3, guess_s=guess_s)
    assert (r.settle_index, r.infeasible_below_s) == (short100.settle_index, short100.infeasible_below_s)
    np.testing.assert_array_equal(r.command, short100.command)
    if guess_s == 0.84e-3:
        assert r.n_lp_solves < short100.n_lp_solves


@pytest.mark.parametrize("horizon_s", [None, 1e-3])   # the default search (the proposal's LP) and a short horizon
def test_without_polish_the_same_optimum_from_a_feasible_point(opt100, short100, d100, horizon_s):
    polished = opt100 if horizon_s is None else short100
    r = minimum_settling(d100, L, epsilon=EPS, v_max=V, a_max=A_300G, horizon_s=horizon_s, polish=False)
    assert (r.settle_index, r.infeasible_below_s, r.horizon_samples, r.active_samples) == \
        (polished.settle_index, polished.infeasible_below_s, polished.horizon_samples, polished.active_samples)
    assert r.certificate == polished.certificate and r.min_epsilon_below_m == polished.min_epsilon_below_m
    assert r.n_lp_solves == polished.n_lp_solves
    # a command of its own, settling at K on scipy's ZOH of Table I (tests/oracles.py) within the limits
    u = r.command
    assert not np.array_equal(u, polished.command)
    assert settle_index(table_i_dlsim(u, d100.dt), L, EPS, start=first_applied_index(u)) == r.settle_index
    v, a = peak_rates(d100.simulate(u), d100.dt)
    assert v <= V * (1 + 1e-9) and a <= A_300G * (1 + 1e-9)
    # the polish minimises total variation over the same feasible set: never more than the feasible point's
    assert total_variation(polished.command) <= total_variation(u) * (1 + 1e-9)


def test_the_search_alone_imports_no_scipy_signal_and_its_result_is_minimum_settling(opt100):
    """search_settling's promise (ffc reproduce runs it in a worker forked before scipy.signal is imported, and
    verifies the command in the process that has it): in a fresh process the LPs leave scipy.signal and
    matplotlib unimported, and the search, carried here by pickle, verifies to minimum_settling's result."""
    import base64
    import pickle

    code = ("import base64, pickle, sys\n"
            "from ffcore import ContinuousModel, load_model, zoh\n"
            "from ffcore.optimal import search_settling\n"
            "g = zoh(ContinuousModel.from_data(load_model()), 100e3)\n"
            f"s = search_settling(g, {L!r}, epsilon={EPS!r}, v_max={V!r}, a_max={A_300G!r})\n"
            "print(sorted(m for m in ('scipy.signal', 'matplotlib') if m in sys.modules))\n"
            "print(base64.b64encode(pickle.dumps(s)).decode())\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out[0] == "[]"
    search = pickle.loads(base64.b64decode(out[1]))
    assert search.feasible and search.n_lp_solves == opt100.n_lp_solves
    r = search.result()
    assert (r.settle_index, r.certificate, r.min_epsilon_below_m, r.message, r.kinematic_lower_index) == \
        (opt100.settle_index, opt100.certificate, opt100.min_epsilon_below_m, opt100.message,
         opt100.kinematic_lower_index)
    np.testing.assert_array_equal(r.command, opt100.command)
    np.testing.assert_array_equal(r.output, opt100.output)
    assert (r.peak_velocity_m_s, r.peak_accel_m_s2, r.terminal_command_m) == \
        (opt100.peak_velocity_m_s, opt100.peak_accel_m_s2, opt100.terminal_command_m)
    assert r.solve_time_s >= search.search_time_s > 0


def test_a_move_far_too_slow_for_the_rate_is_refused(d100):
    # 250 s of kinematics at 100 kHz: 2.5e7 samples on the move (ffcore.spec.MAX_MOVE_SAMPLES)
    from ffcore.errors import ProfileError

    with pytest.raises(ProfileError, match="samples on the"):
        minimum_settling(d100, L, epsilon=EPS, v_max=1e-9, a_max=A_300G)


@pytest.mark.parametrize("hi_feasible", [False, True])
def test_the_galloping_search_finds_the_threshold_from_any_seed(hi_feasible):
    # every search of the module (kinematic bound, proposal, search LPs) is this helper on a monotone
    # predicate; brute force over thresholds and seeds: the answer never depends on the seed, no K is
    # asked twice or outside (lo, hi], and a known-feasible hi is never asked
    from ffcore.optimal import _first_feasible

    lo, hi = -1, 40
    for threshold in range(lo + 1, hi + 3):
        if hi_feasible and threshold > hi:
            continue
        for seed in (None, *range(lo - 2, hi + 3)):
            asked = []

            def feasible(K, threshold=threshold, asked=asked):
                asked.append(K)
                return K >= threshold

            got = _first_feasible(feasible, lo, hi, seed, hi_feasible=hi_feasible)
            assert got == (threshold if threshold <= hi else None), (threshold, seed)
            assert len(asked) == len(set(asked)) and all(lo < K <= hi for K in asked)
            assert not (hi_feasible and hi in asked)
            assert len(asked) <= 2 * (hi - lo).bit_length() + 1
