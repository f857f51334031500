"""Minimum-settling-time LP (ffcore.optimal) on tiny problems, each against an independent oracle.

Fast enough for mutation testing (benchmarks/mutation.py runs this file for every mutant of
ffcore/optimal.py): 2nd- and 4th-order models, a double and a single integrator, at 10 kHz with
horizons of tens of samples; a whole search takes about 0.1 s.

Oracles, none of them ffcore's code:

* :func:`dense_lp`: the settling LP written again as a dense lifted-matrix LP: the impulse response of
  scipy's own realization (``zpk2ss`` + ``cont2discrete``, simulated by ``dlsim``) in a lower-triangular
  Toeplitz matrix, the state at the horizon by powers of Ad, the rate limits as inequality rows, solved by
  ``scipy.optimize.linprog``. Brute force over K gives the smallest feasible K; the certificate's meaning
  (no command settles at K - 1) is this LP infeasible at K - 1 with the limits relaxed.
* closed forms: a pure integrator under |u| <= U reaches D in ceil((D - eps) / U) samples; the ZOH double
  integrator under |a| <= A goes rest to rest over D in the smallest n with A dt^2 floor(n^2 / 4) >= D
  (bang-bang: A for the first half, -A for the second); the continuous braking estimate of the band.
* the settling rule and the rate bounds written out sample by sample (tests/oracles.py's
  :func:`settle_index`, numpy differences).

The one set of ffcore's own numbers pinned here is the search's cost, its LP counts: regression values
(tests/regression_values.py::LP_SEARCH_COUNTS), since a guess ignored or a seed gone wrong changes no answer.
No result is cached across tests: mutmut runs for a mutant only the tests that called the mutated function.
"""

import dataclasses
import functools
import math
import time

import numpy as np
import pytest
import scipy.signal as sig
from scipy.optimize import linprog

import ffcore.optimal as opt
from ffcore import ContinuousModel, DesignError, FFCoreError, zoh
from ffcore.discretize import DiscreteModel
from ffcore.optimal import OptimalSolverError, double_integrator, minimum_settling

from conftest import lifted_from_impulse
from oracles import first_applied_index, settle_index, total_variation
from regression_values import LP_SEARCH_COUNTS

FS = 10e3
DT = 1.0 / FS
L, EPS, V, A = 1e-3, 2e-5, 0.8, 1000.0   # 1 mm in about 2 ms: 20 samples of kinematics, a 20 um band
MARGIN = opt.DEFAULT_MARGIN


def pair(w, zeta):
    """Continuous pole pair [rad/s] of natural frequency w and damping zeta."""
    return [w * (-zeta + 1j * math.sqrt(1 - zeta * zeta)), w * (-zeta - 1j * math.sqrt(1 - zeta * zeta))]


#: name -> (poles, zeros, gain) of G(s) [rad/s]; every model has DC gain 1 except "lead" (0.25, D = 0.5)
MODELS = {
    "second": (pair(2 * math.pi * 400, 0.5), [], (2 * math.pi * 400) ** 2),
    "nmp4": (pair(3000, 0.3) + pair(6000, 0.5), [8000.0], -3000.0 ** 2 * 6000.0 ** 2 / 8000.0),
    "lead": ([-6000.0], [-3000.0], 0.5),                                            # biproper: Dd = 0.5
    "creep": (pair(6000, 0.5) + [-900.0], [-1000.0], 36e6 * 900.0 / 1000.0),      # a slow pole-zero pair
    "creep_fast": (pair(6000, 0.5) + [-1500.0], [-2000.0], 36e6 * 1500.0 / 2000.0),
    "creep_slow": (pair(6000, 0.5) + [-400.0], [-500.0], 36e6 * 400.0 / 500.0),
}


def model(name):
    p, z, k = MODELS[name]
    return zoh(ContinuousModel.from_zpk(p, z, k), FS)


def free(name):
    """minimum_settling of MODELS[name] (or "di": the double integrator) on the default spec. Not cached across
    tests: mutmut runs for a mutant only the tests that called the mutated function in its stats run, and a
    test reading another test's cached result would not be among them."""
    m = double_integrator(FS) if name == "di" else model(name)
    return minimum_settling(m, L, epsilon=EPS, v_max=V, a_max=A)


def realization(name):
    """(Ad, Bd, Cd, Dd) of the ZOH of MODELS[name] by scipy alone (zpk2ss in time scaled by 1e3, where the
    polynomial coefficients stay within 1e3 of each other; the same discrete map)."""
    p, z, k = MODELS[name]
    w0 = 1e3
    Ac, Bc, Cc, Dc = sig.zpk2ss(np.asarray(z, complex) / w0, np.asarray(p, complex) / w0,
                                k * w0 ** (len(z) - len(p)))
    Ad, Bd, Cd, Dd, _ = sig.cont2discrete((Ac, Bc, Cc, Dc), DT * w0, method="zoh")
    return Ad, Bd.ravel(), Cd.ravel(), float(np.asarray(Dd).item())


def di_realization(dt=DT):
    """ZOH of y'' = a with the input u = a dt^2 [m], by scipy's cont2discrete."""
    Ad, Bd, Cd, Dd, _ = sig.cont2discrete((np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0 / dt ** 2]]),
                                           np.array([[1.0, 0.0]]), np.array([[0.0]])), dt, method="zoh")
    return Ad, Bd.ravel(), Cd.ravel(), 0.0


def integrator(dt=DT):
    """y_{k+1} = y_k + u_k (a single pole at 1), written as a DiscreteModel (ContinuousModel needs stable poles)."""
    return DiscreteModel(dt=dt, Ad=np.array([[1.0]]), Bd=np.array([1.0]), Cd=np.array([1.0]), Dd=0.0,
                         poles=np.array([1.0], dtype=complex), zeros=np.zeros(0, dtype=complex), gain=1.0,
                         continuous=None)


def simulate(real, u):
    Ad, Bd, Cd, Dd = real
    _, y, _ = sig.dlsim((Ad, Bd[:, None], Cd[None, :], np.array([[Dd]]), 1.0), np.asarray(u, float))
    return y.ravel()


def spec(length=L, eps=EPS, v=V, a=A, u=None, du=None, d2u=None, dt=DT):
    """The limits in the LP's units: epsilon and samples (independent of ffcore.optimal's Spec)."""
    return dict(target=length / eps, w=v * dt / eps, s=a * dt * dt / eps,
                u=np.inf if u is None else u / eps, du=np.inf if du is None else du * dt / eps,
                d2u=np.inf if d2u is None else d2u * dt * dt / eps)


@functools.lru_cache(maxsize=None)
def lifted(name, N, terminal):
    """(H, E): outputs y_0..y_{M-1} = H u of the commands u_0..u_{M-1} (M = N + 1 with the terminal condition,
    u_N held) from the dlsim impulse response of `name`'s realization, and E u = (Ad - I) x_N + Bd u_N (None
    without the terminal condition). `name` None: kinematics alone, H = I (the output is the variable)."""
    M = N + 1 if terminal else N
    if name is None:
        return np.eye(M), None
    real = di_realization() if name == "di" else realization(name)
    impulse = np.zeros(M)
    impulse[0] = 1.0
    H = lifted_from_impulse(simulate(real, impulse))
    if not terminal:
        return H, None
    Ad, Bd = real[0], real[1]
    P = np.column_stack([np.linalg.matrix_power(Ad, N - 1 - j) @ Bd for j in range(N)])   # x_N
    return H, np.hstack([(Ad - np.eye(Bd.size)) @ P, Bd[:, None]])


def dense_lp(name, N, K, sp, *, factor, terminal=True, min_band=False):
    """The settling LP, dense (test oracle). Variables u_0..u_{M-1}, M = N + 1 with the terminal condition
    ((Ad - I) x_N + Bd u_N = 0, u_N held after, the output's last second difference -w_N), else M = N.
    Band |y_k - target| <= 1 for K <= k < M (scaled by `factor` like every limit), or with `min_band` the
    smallest band b (the last variable)."""
    H, E = lifted(name, N, terminal)
    M = H.shape[0]
    D1 = np.eye(M) - np.eye(M, k=-1)          # first differences from rest
    W, S = D1 @ H, D1 @ D1 @ H
    U1, U2 = D1, D1 @ D1
    if terminal:                               # the step into the held value
        S = np.vstack([S, -W[-1:]])
        U2 = np.vstack([U2, -U1[-1:]])
    rows, rhs = [], []
    for Mx, b in ((W, sp["w"]), (S, sp["s"])) + (() if name is None else
                                                 ((np.eye(M), sp["u"]), (U1, sp["du"]), (U2, sp["d2u"]))):
        if np.isfinite(b):
            rows += [Mx, -Mx]
            rhs += [np.full(len(Mx), b * factor)] * 2
    band = H[K:]
    one = np.ones((len(band), 1)) * (-1.0 if min_band else 0.0)
    A_ub = np.vstack([np.hstack([np.vstack(rows), np.zeros((sum(map(len, rows)), 1))]),
                      np.hstack([band, one]), np.hstack([-band, one])])
    width = 0.0 if min_band else factor
    b_ub = np.concatenate(rhs + [np.full(len(band), sp["target"] + width), np.full(len(band), -sp["target"] + width)])
    A_eq = None if E is None else np.hstack([E, np.zeros((E.shape[0], 1))])
    b_eq = None if E is None else np.zeros(E.shape[0])
    c = np.zeros(M + 1)
    c[-1] = 1.0 if min_band else 0.0
    bounds = [(None, None)] * M + [(0.0, None) if min_band else (0.0, 0.0)]
    for method in ("highs-ipm", "highs-ds"):
        res = linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq, bounds=bounds, method=method)
        if res.status in (0, 2):
            return res
    raise AssertionError(f"oracle LP without verdict: {res.message}")


def feasible(name, N, K, sp, *, relaxed, terminal=True):
    return dense_lp(name, N, K, sp, factor=1 + MARGIN if relaxed else 1 - MARGIN, terminal=terminal).status == 0


def brute_force_k(name, N, sp):
    """Smallest K with the (tightened) terminal LP feasible, trying every K = 0..N; and every verdict."""
    verdicts = [feasible(name, N, K, sp, relaxed=False) for K in range(N + 1)]
    return (verdicts.index(True) if True in verdicts else None), verdicts


def kinematic_k(N, sp):
    """Smallest K for the output alone (no model, no terminal condition, relaxed limits) on N samples."""
    for K in range(N + 1):
        if feasible(None, N, K, sp, relaxed=True, terminal=False):
            return K
    return None


def trapezoid_time(length, v, a):
    """Rest-to-rest time under v and a [s]: a triangle when v is not reached."""
    return 2 * math.sqrt(length / a) if length * a <= v * v else length / v + v / a


def check(r, m, real, sp, *, length=L, eps=EPS, v=V, a=A, limits=None):
    """Everything the result claims, against the oracles. `limits`: (u_max, du_max, d2u_max) [SI] or None."""
    dt = m.dt
    K, N, n1 = r.settle_index, r.horizon_samples, r.active_samples
    assert r.feasible and r.dt == dt and r.horizon_s == N * dt
    assert r.settle_s == K * dt and r.infeasible_below_s == (K - 1) * dt
    # the optimum over the full horizon: the terminal LP feasible at K (tightened), infeasible at K - 1 (relaxed)
    assert feasible(real, N, K, sp, relaxed=False)
    assert not feasible(real, N, K - 1, sp, relaxed=True)
    # the certificate's meaning: its own LP infeasible at K - 1; the band that LP needs, by the dense LP
    c = r.certificate
    assert (c.settle_index, c.infeasible, c.status, c.kinematic, c.relaxed_by) == (K - 1, True, 2, False, MARGIN)
    assert c.horizon_samples == (N if c.terminal else n1)
    assert r.certified_any_input == (not c.terminal)
    assert not feasible(real, c.horizon_samples, K - 1, sp, relaxed=True, terminal=c.terminal)
    # the strongest certificate there is: without the terminal condition (any command of any length) whenever
    # that LP is infeasible at K - 1 on the search horizon, else with it on N
    assert c.terminal == feasible(real, n1, K - 1, sp, relaxed=True, terminal=False)
    need = dense_lp(real, c.horizon_samples, K - 1, sp, factor=1 + MARGIN, terminal=c.terminal, min_band=True)
    assert need.status == 0 and r.min_epsilon_below_m == pytest.approx(need.fun * eps, rel=1e-5)
    assert r.min_epsilon_below_m > eps * (1 + MARGIN)
    # the command: held from n1 on, 5 ms of it after the horizon; its output by dlsim settles exactly at K
    u = r.command
    assert u.size == N + math.ceil(5e-3 / dt) and np.all(u[n1:] == u[n1]) and u[n1] == r.terminal_command_m
    y = simulate(di_realization() if real == "di" else realization(real), u)
    np.testing.assert_allclose(r.output, y, rtol=0, atol=1e-9 * abs(length))
    assert settle_index(y, length, eps, start=first_applied_index(u)) == K
    assert first_applied_index(u) == 0
    # the bounds, sample by sample from rest
    dy = np.diff(np.concatenate([[0.0], y]))
    d2y = np.diff(np.concatenate([[0.0, 0.0], y]), 2)
    assert np.all(np.abs(dy) <= v * dt * (1 + 1e-9)) and np.all(np.abs(d2y) <= a * dt * dt * (1 + 1e-9))
    assert r.peak_velocity_m_s == pytest.approx(np.max(np.abs(dy)) / dt, rel=1e-12)
    assert r.peak_accel_m_s2 == pytest.approx(np.max(np.abs(d2y)) / dt ** 2, rel=1e-12)
    assert r.max_abs_command_m == np.max(np.abs(u))
    if limits is not None:
        u_max, du_max, d2u_max = limits
        du = np.diff(np.concatenate([[0.0], u]))
        d2u = np.diff(np.concatenate([[0.0, 0.0], u]), 2)
        assert np.max(np.abs(u)) <= u_max * (1 + 1e-9)
        assert np.max(np.abs(du)) <= du_max * dt * (1 + 1e-9)
        assert np.max(np.abs(d2u)) <= d2u_max * dt * dt * (1 + 1e-9)
    # the kinematic bound: the output alone cannot settle earlier, on any horizon from N_k on
    k_kin = r.kinematic_lower_index
    for n in {min(N, k_kin + 3), min(N, k_kin + 12)}:
        assert feasible(None, n, k_kin, sp, relaxed=True, terminal=False)
        assert not feasible(None, n, k_kin - 1, sp, relaxed=True, terminal=False)
    assert k_kin <= K
    assert n1 in (N, min(N, k_kin + math.ceil(1e-3 / dt)))
    # the message names K, the certificate's scope and the band K - 1 would need
    assert f"settles at sample {K} ({K * dt * 1e3:.6g} ms); sample {K - 1} is infeasible" in r.message
    assert f"it would need epsilon >= {r.min_epsilon_below_m * 1e6:.6g} um" in r.message
    assert ("for any command of any length" in r.message) == (not c.terminal)
    assert (f"within the horizon of {N * dt * 1e3:.6g} ms with the state at rest" in r.message) == c.terminal
    assert "HiGHS 'The problem is infeasible'" in r.message
    assert r.n_lp_solves > 0 and r.solve_time_s > 0


# --------------------------------------------------------------------------- brute force over K


@pytest.mark.parametrize("name", ["second", "nmp4", "lead"])
def test_the_optimum_is_the_brute_force_smallest_k(name):
    m, real, sp = model(name), name, spec()
    lines = []
    t0 = time.perf_counter()
    r = minimum_settling(m, L, epsilon=EPS, v_max=V, a_max=A, progress=lines.append)
    assert 0 < r.solve_time_s <= time.perf_counter() - t0
    N = r.horizon_samples
    assert N == math.ceil((trapezoid_time(L, V, A) + 2e-3) / DT - 1e-9) == 41   # kinematic time + 2 ms
    K, verdicts = brute_force_k(real, N, sp)
    assert r.settle_index == K and verdicts == [k >= K for k in range(N + 1)]   # monotone in K
    check(r, m, real, sp)
    assert not r.certificate.terminal and r.active_samples == r.kinematic_lower_index + 10 == 27
    assert len(lines) == r.n_lp_solves and all(s.startswith(f"LP {i + 1}: ") for i, s in enumerate(lines))
    assert r.n_lp_solves == LP_SEARCH_COUNTS.value[name]   # the search's cost: a regression value


def test_the_non_minimum_phase_zero_costs_samples_a_minimum_phase_model_does_not():
    # the dense oracle's minimum for the models (brute force) against the double integrator's kinematics:
    # the minimum-phase second-order model meets the double integrator, the zero at +8000 rad/s costs samples
    sp = spec()
    r = {name: free(name).settle_index for name in ("second", "nmp4", "di")}
    for name, K in r.items():   # each the dense oracle's minimum on the 41-sample default horizon
        assert feasible(name, 41, K, sp, relaxed=False) and not feasible(name, 41, K - 1, sp, relaxed=True)
    assert r["second"] == r["di"] < r["nmp4"]


def test_the_double_integrator_against_the_dense_lp():
    m, real, sp = double_integrator(FS), "di", spec()
    r = free("di")
    assert r.n_lp_solves == LP_SEARCH_COUNTS.value["di"]
    assert r.settle_index == brute_force_k(real, r.horizon_samples, sp)[0]
    check(r, m, real, sp)
    np.testing.assert_allclose(m.simulate_ss(r.command), r.output, rtol=0, atol=1e-15)


def test_a_terminal_certificate_when_the_slow_mode_binds():
    # the pole-zero pair at -900/-1000 rad/s creeps for milliseconds: no command holds the band and brings the
    # state to rest within the short search horizon; K - 1 is feasible without the terminal condition and
    # infeasible with it on N (both by the dense oracle)
    m, real, sp = model("creep"), "creep", spec()
    r = free("creep")
    assert r.n_lp_solves == LP_SEARCH_COUNTS.value["creep"]
    check(r, m, real, sp)
    N, K = r.horizon_samples, r.settle_index
    assert r.certificate.terminal and not r.certified_any_input and r.active_samples == N == 41
    assert feasible(real, N, K - 1, sp, relaxed=False, terminal=False)
    assert not feasible(real, 27, 27, sp, relaxed=True)   # the short horizon (k_kin + 1 ms) holds no answer


def test_the_short_horizons_answer_is_rechecked_on_the_full_one():
    # -1500/-2000 rad/s: on the short horizon (27 samples) nothing settles before K + 2 of the full horizon's
    # optimum K (41 samples; dense oracle, monotone in K): the search goes on to the full horizon
    m, real, sp = model("creep_fast"), "creep_fast", spec()
    r = free("creep_fast")
    assert r.n_lp_solves == LP_SEARCH_COUNTS.value["creep_fast"]
    K = r.settle_index
    assert not feasible(real, 27, K + 1, sp, relaxed=True) and r.active_samples == 41
    check(r, m, real, sp)
    assert not r.certificate.terminal and r.certificate.horizon_samples == 41


def test_a_terminal_certificate_on_a_given_short_horizon():
    m, real, sp = model("creep_fast"), "creep_fast", spec()
    r = minimum_settling(m, L, epsilon=EPS, v_max=V, a_max=A, horizon_s=2.8e-3)
    assert r.horizon_samples == 28
    check(r, m, real, sp)
    assert r.certificate.terminal and r.settle_index == brute_force_k(real, 28, sp)[0]


def test_the_second_default_horizon_when_the_first_holds_nothing():
    # the -400/-500 rad/s creep cannot be at rest 2 ms after the kinematics: the second default tail (10 ms)
    m, real, sp = model("creep_slow"), "creep_slow", spec()
    assert not feasible(real, 41, 41, sp, relaxed=True)   # not even K = N: nothing on the first horizon
    r = minimum_settling(m, L, epsilon=EPS, v_max=V, a_max=A)
    assert r.horizon_samples == math.ceil((trapezoid_time(L, V, A) + 10e-3) / DT - 1e-9) == 121
    assert r.n_lp_solves == LP_SEARCH_COUNTS.value["creep_slow"]
    check(r, m, real, sp)


# --------------------------------------------------------------------------- closed forms


def test_integrator_under_a_command_bound_reaches_in_the_bang_bang_time():
    # y_{k+1} = y_k + u_k, |u| <= U: y_K = sum of K samples <= K U, so K = ceil((D - eps) / U), reached by
    # holding U; the rate limits are loose (|dy| = |u| <= U < v dt, |d2y| <= U < a dt^2)
    U, D, eps = 1e-5, 15.5e-5, 1e-8
    m = integrator()
    r = minimum_settling(m, D, epsilon=eps, v_max=1.5 * U / DT, a_max=1.5 * U / DT ** 2, u_max=U)
    assert r.settle_index == math.ceil((D - eps) / U) == 16
    assert r.feasible and r.certificate.infeasible and not r.certificate.terminal
    y = np.cumsum(np.concatenate([[0.0], r.command]))[:-1]     # y_k = sum_{j<k} u_j
    np.testing.assert_allclose(r.output, y, rtol=0, atol=1e-15)
    assert settle_index(y, D, eps) == 16 and np.max(np.abs(r.command)) <= U * (1 + 1e-9)
    assert r.terminal_command_m == pytest.approx(0.0, abs=1e-12)   # an integrator holds still only at u = 0


def test_double_integrator_under_an_acceleration_bound_is_bang_bang():
    # ZOH double integrator, |a| <= A_u (u = a dt^2 <= U): rest to rest in n samples, position
    # sum_k u_k (n - k - 1/2) = -sum_k k u_k (sum_k u_k = 0) is at most U floor(n^2 / 4) (u = +U for the first
    # half, -U for the second); D = 105 U needs n = 21 (floor(441 / 4) = 110; 20 gives 100). In a band of
    # 1e-3 U the output is nearly still from K on, so the state is nearly at rest there (a velocity hidden
    # between the samples, the zero at z = -1, must stay of the band's order to die out by N): K = n.
    U = 1e-5
    D, eps = 105 * U, 1e-8
    n = next(n for n in range(1, 100) if U * (n * n // 4) >= D - eps)
    assert n == 21
    m = double_integrator(FS)
    r = minimum_settling(m, D, epsilon=eps, v_max=20 * U / DT, a_max=1.5 * U / DT ** 2, u_max=U)
    assert r.settle_index == n and r.certificate.infeasible
    assert np.max(np.abs(r.command)) <= U * (1 + 1e-9)
    y = simulate(di_realization(), r.command)
    np.testing.assert_allclose(r.output, y, rtol=0, atol=1e-9 * D)
    assert settle_index(y, D, eps) == n


def test_the_braking_estimate_is_the_continuous_band_time():
    # reach D - eps at the speed that stops within 2 eps, at a: v_e^2 / (2 a) = 2 eps,
    # v_p^2 / (2 a) + (v_p^2 - v_e^2) / (2 a) = D - eps, T = (2 v_p - v_e) / a (v not reached); in samples
    s = opt.Spec(target=L / EPS, w=1e9, s=A * DT * DT / EPS, u=math.inf, du=math.inf)
    ve = math.sqrt(4.0 * A * EPS)
    vp = math.sqrt(A * (L - EPS) + ve * ve / 2.0)
    assert opt._braking_estimate(s) == pytest.approx((2 * vp - ve) / A / DT, rel=1e-12)   # in samples: no cruise
    # with v binding: accelerate to v, cruise, brake to v_e: ramps v / a + (v - v_e) / a, cruise the rest at v
    s = opt.Spec(target=L / EPS, w=V * DT / EPS, s=A * DT * DT / EPS, u=math.inf, du=math.inf)
    cruise = (L - EPS - V * V / (2 * A) - (V * V - ve * ve) / (2 * A)) / V
    assert opt._braking_estimate(s) == pytest.approx((V / A + (V - ve) / A + cruise) / DT, rel=1e-12)
    for target in (1.0, 0.5, -1.0):        # the target within the band's near edge: nothing to cover
        assert opt._braking_estimate(opt.Spec(target=target, w=1.0, s=1.0, u=math.inf, du=math.inf)) == 0.0


def test_the_kinematic_bound_on_the_velocity_limit_exactly():
    # a_max so large that the output's speed can jump (and stop) within a sample: the output alone, from rest
    # (y_-1 = 0), is first in the band at K when (K + 1) v dt >= L - eps. L = eps + 12 v dt puts that exactly on
    # the boundary: K_kin = 11, which the bound's LP (limits relaxed by the margin) accepts and the tightened
    # LP would not (it gives 12). The model's optimum lies on a boundary too (the dense oracle: K = 13 feasible
    # tightened, 12 feasible only relaxed), and the result says so
    length, a = 0.98e-3, 1e9
    assert (length - EPS) / (V * DT) == pytest.approx(12.0, rel=1e-12)
    sp = spec(length=length, a=a)
    r = minimum_settling(model("second"), length, epsilon=EPS, v_max=V, a_max=a)
    N = r.horizon_samples
    assert r.kinematic_lower_index == 11 == kinematic_k(N, sp)
    assert not feasible(None, N, 11, sp, relaxed=False, terminal=False)
    assert r.settle_index == 13 and feasible("second", N, 13, sp, relaxed=False)
    assert feasible("second", N, 12, sp, relaxed=True) and not feasible("second", N, 12, sp, relaxed=False)
    assert not r.certificate.infeasible and "the optimum lies within the margin of the boundary" in r.message


# --------------------------------------------------------------------------- command limits


def test_command_limits_bind_and_hold_sample_by_sample():
    # the NMP model's free optimum uses large, fast commands; a cap on |u|, du/dt and d2u/dt^2 below them
    # costs samples: the brute-force dense LP with the same rows agrees on K, and each bound holds
    m, real = model("nmp4"), "nmp4"
    u = free("nmp4").command
    limits = (1.3e-3, 0.8 * np.max(np.abs(np.diff(u))) / DT, 0.8 * np.max(np.abs(np.diff(u, 2))) / DT ** 2)
    sp = spec(u=limits[0], du=limits[1], d2u=limits[2])
    lines = []
    r = minimum_settling(m, L, epsilon=EPS, v_max=V, a_max=A, u_max=limits[0], du_max=limits[1], d2u_max=limits[2],
                         progress=lines.append)
    assert r.settle_index > free("nmp4").settle_index
    check(r, m, real, sp, limits=limits)   # the dense LP with the same rows: feasible at K, not at K - 1
    assert any("limits tightened by 1e-06" in s for s in lines) and any("relaxed by 1e-06" in s for s in lines)


def test_a_single_command_limit_binds_alone():
    # a rate or an acceleration limit on the command alone (the closed forms below bind |u| alone)
    m, real = model("nmp4"), "nmp4"
    for kw, sp in (({"du_max": 0.6}, spec(du=0.6)), ({"d2u_max": 5e3}, spec(d2u=5e3))):
        r = minimum_settling(m, L, epsilon=EPS, v_max=V, a_max=A, horizon_s=4e-3, **kw)
        assert r.settle_index > 21, kw   # the free optimum: 21 samples
        check(r, m, real, sp, limits=(np.inf, kw.get("du_max", np.inf), kw.get("d2u_max", np.inf)))


# --------------------------------------------------------------------------- symmetry, guesses, trivial moves


def test_a_negative_move_mirrors_the_command():
    m = model("nmp4")
    r = free("nmp4")
    b = minimum_settling(m, -L, epsilon=EPS, v_max=V, a_max=A)
    assert (b.settle_index, b.horizon_samples, b.active_samples) == (r.settle_index, r.horizon_samples,
                                                                     r.active_samples)
    np.testing.assert_allclose(b.command, -r.command, rtol=0, atol=1e-9 * np.max(np.abs(r.command)))
    check(b, m, "nmp4", spec(length=-L), length=-L)


@pytest.mark.parametrize("guess", [0.0, 2.1e-3, 1.0])
def test_a_guess_changes_nothing_but_the_lp_count(guess):
    # below the kinematic bound, at the optimum (21 samples: the brute force above), above it, beyond the horizon
    base = free("nmp4")
    r = minimum_settling(model("nmp4"), L, epsilon=EPS, v_max=V, a_max=A, guess_s=guess)
    assert r.settle_index == base.settle_index == 21
    assert (r.active_samples, r.kinematic_lower_index, r.min_epsilon_below_m, r.certificate) == \
        (base.active_samples, base.kinematic_lower_index, base.min_epsilon_below_m, base.certificate)
    np.testing.assert_array_equal(r.command, base.command)


@pytest.mark.parametrize("guess", [3.5e-3])
def test_a_guess_on_the_full_horizon_search_changes_nothing(guess):
    base = free("creep")
    r = minimum_settling(model("creep"), L, epsilon=EPS, v_max=V, a_max=A, guess_s=guess)
    assert (r.settle_index, r.active_samples, r.certificate) == (base.settle_index, base.active_samples,
                                                                 base.certificate)
    np.testing.assert_array_equal(r.command, base.command)


@pytest.mark.parametrize("length", [EPS / 2, -0.99 * EPS])
def test_a_target_within_the_band_settles_at_zero(length):
    # |y_d| < epsilon: the output at rest is already in the band; no sample before K = 0 to certify
    r = minimum_settling(model("second"), length, epsilon=EPS, v_max=1e-3 * V, a_max=1e-3 * A)
    assert r.feasible and r.settle_index == 0 and r.settle_s == 0.0
    assert r.certificate is None and r.infeasible_below_s is None and r.min_epsilon_below_m is None
    assert not r.certified_any_input
    assert r.message == "settles at sample 0 (0 ms): the target is within the band of the start"
    assert np.all(np.abs(r.output - length) < EPS) and np.all(np.abs(r.command) < EPS)
    assert r.kinematic_lower_index == 0 and r.active_samples == 10   # the search horizon: K_kin + 1 ms


def test_a_move_settling_at_sample_one():
    # 1.1 epsilon at 80 m/s^2 (0.04 epsilon per sample^2): y_0 <= 0.04 and y_1 <= 0.12 epsilon by the
    # acceleration limit alone, and y >= 0.1 epsilon is the band, so only a model with feedthrough (the lead:
    # y_0 = 0.5 u_0) can settle at K = 1 (a strictly proper one, y_0 = 0, at K = 2); the dense oracle agrees
    sp = spec(length=1.1 * EPS, a=80.0)
    for name, K in (("lead", 1), ("second", 2)):
        m = model(name)
        r = minimum_settling(m, 1.1 * EPS, epsilon=EPS, v_max=V, a_max=80.0)
        assert r.settle_index == K and r.infeasible_below_s == (K - 1) * DT
        check(r, m, name, sp, length=1.1 * EPS, a=80.0)


# --------------------------------------------------------------------------- infeasible requests


@pytest.mark.parametrize("n", [12, 18])
def test_a_horizon_too_short_for_the_kinematics(n):
    # 1 mm at 0.8 m/s and 1000 m/s^2 from rest to rest takes 20.5 samples in continuous time: the output alone,
    # held from N on (the kinematic LP with the terminal condition, dense), cannot settle by N = 12 or 18
    m = model("second")
    t0 = time.perf_counter()
    r = minimum_settling(m, L, epsilon=EPS, v_max=V, a_max=A, horizon_s=n * DT)
    assert 0 < r.solve_time_s <= time.perf_counter() - t0
    assert not feasible(None, n, n, spec(), relaxed=True)
    assert r.feasible is False and r.horizon_samples == n and r.horizon_s == n * DT and r.dt == DT
    assert r.certificate.infeasible and r.certificate.kinematic and r.certificate.settle_index == n
    assert r.certificate.relaxed_by == MARGIN and r.certificate.status == 2
    assert r.certificate.horizon_samples == n and r.certificate.terminal
    assert r.kinematic_lower_index is None and r.infeasible_below_s == n * DT
    assert r.message == (f"infeasible within the horizon of {n / 10:g} ms ({n} samples): the output cannot cover 50 "
                         "epsilon under the velocity and acceleration limits (kinematics alone); a longer horizon_s "
                         "or looser limits are needed")
    assert (r.settle_s, r.settle_index, r.command, r.output, r.active_samples, r.min_epsilon_below_m,
            r.peak_velocity_m_s, r.peak_accel_m_s2, r.max_abs_command_m, r.terminal_command_m) == (None,) * 10
    assert r.n_lp_solves == 1 and r.solve_time_s > 0 and not r.certified_any_input


def test_a_horizon_the_kinematics_fit_but_the_state_cannot_rest_in():
    # the creeping mode (-900/-1000 rad/s) is not at rest 22 samples in: the model's LP is infeasible at K = N
    # (dense oracle) although the output alone could settle (kinematic LP with the terminal condition, dense)
    m, real, sp = model("creep"), "creep", spec()
    assert feasible(None, 22, 22, sp, relaxed=True)
    assert not feasible(real, 22, 22, sp, relaxed=True)
    r = minimum_settling(m, L, epsilon=EPS, v_max=V, a_max=A, horizon_s=22 * DT)
    assert r.feasible is False and r.horizon_samples == 22 and r.kinematic_lower_index == kinematic_k(22, sp)
    assert r.dt == DT and r.horizon_s == 22 * DT and r.active_samples is None and r.n_lp_solves > 1
    assert r.certificate.infeasible and r.certificate.terminal and r.certificate.settle_index == 22
    assert r.certificate.horizon_samples == 22 and r.certificate.relaxed_by == MARGIN and not r.certificate.kinematic
    assert r.message == ("infeasible within the horizon of 2.2 ms (22 samples): no command brings the output into "
                         "the band and the state to rest under the velocity and acceleration limits; a longer "
                         "horizon_s or looser limits may help")
    assert not r.certified_any_input and r.infeasible_below_s == 22 * DT and r.command is None
    r = minimum_settling(m, L, epsilon=EPS, v_max=V, a_max=A, horizon_s=2 * DT)
    assert not r.feasible and r.horizon_samples == 2   # 2 samples: the shortest horizon accepted


def test_an_unreachable_command_bound_tries_both_default_horizons():
    # |u| <= 0.9 mm cannot hold 1 mm at DC gain 1 (the dense oracle agrees on the longer horizon)
    m, real = model("second"), "second"
    r = minimum_settling(m, L, epsilon=EPS, v_max=V, a_max=A, u_max=0.9e-3)
    assert not r.feasible and r.horizon_samples == 121 and r.infeasible_below_s == 121 * DT
    assert not feasible(real, 121, 121, spec(u=0.9e-3), relaxed=True)
    assert "the velocity and acceleration limits and the command limits;" in r.message
    assert "(12.1 ms (121 samples)" not in r.message and "12.1 ms (121 samples)" in r.message
    assert r.kinematic_lower_index == kinematic_k(r.kinematic_lower_index + 12, spec())


def test_a_request_on_the_boundary_is_said_to_be():
    # a command bound exactly at the held value the target needs (1 mm at DC gain 1): tightened by the margin
    # it is infeasible, relaxed it is feasible
    m = model("second")
    for kw in ({"u_max": 0.9 * L}, {"du_max": 1e-6}, {"d2u_max": 1e-3}):
        r = minimum_settling(m, L, epsilon=EPS, v_max=V, a_max=A, horizon_s=4e-3, **kw)
        assert not r.feasible and "command limits" in r.message
    # |u| <= L - eps holds the output at the band's edge at best (DC gain 1): tightened by the margin nothing
    # settles, relaxed by it the held command reaches the band
    r = minimum_settling(m, L, epsilon=EPS, v_max=V, a_max=A, horizon_s=4e-3, u_max=L - EPS)
    assert not r.feasible and not r.certificate.infeasible and r.certificate.settle_index == 40
    assert r.message.endswith("limits and the command limits (with the limits relaxed by the margin it is feasible: "
                              "the request is on the boundary); a longer horizon_s or looser limits may help")
    r = minimum_settling(m, L, epsilon=EPS, v_max=V, a_max=A, horizon_s=4e-3, u_max=(L - EPS) * (1 - 1e-5))
    assert not r.feasible and r.certificate.infeasible and "boundary" not in r.message


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize("kwargs, match", [
    ({"epsilon": 0.0}, "epsilon must be a positive finite number, got 0.0"),
    ({"epsilon": True}, "epsilon must be a positive finite number, got True"),
    ({"v_max": float("nan")}, "v_max must be a positive finite number, got nan"),
    ({"a_max": -1.0}, "a_max must be a positive finite number, got -1.0"),
    ({"a_max": float("inf")}, "a_max must be a positive finite number, got inf"),
    ({"time_limit_s": 0}, "time_limit_s must be a positive finite number, got 0"),
    ({"u_max": 0.0}, "u_max must be a positive finite number, got 0.0"),
    ({"du_max": -2.0}, "du_max must be a positive finite number, got -2.0"),
    ({"d2u_max": "1"}, "d2u_max must be a positive finite number, got '1'"),
    ({"horizon_s": 0.0}, "horizon_s must be a positive finite number, got 0.0"),
    ({"horizon_s": DT * (1 + 1e-10)}, f"horizon_s = {DT * (1 + 1e-10)!r} s is shorter than 2 samples of 0.0001 s; "
                                      r"expected at least 2 \* dt"),
    ({"margin": 0.0}, "margin must be a number in \\(0, 0.01\\), got 0.0"),
    ({"margin": 0.01}, "margin must be a number in \\(0, 0.01\\), got 0.01"),
    ({"margin": float("nan")}, "margin must be a number in \\(0, 0.01\\), got nan"),
    ({"margin": np.float64(-1e-3)}, "margin must be a number in"),
])
def test_bad_arguments_raise_design_error(kwargs, match):
    args = {"epsilon": EPS, "v_max": V, "a_max": A, **kwargs}
    with pytest.raises(DesignError, match=f"^{match}") as info:
        minimum_settling(model("second"), L, **args)
    assert isinstance(info.value, ValueError) and isinstance(info.value, FFCoreError)


@pytest.mark.parametrize("length", [0.0, float("inf"), float("nan"), None, True])
def test_a_bad_length_is_refused(length):
    with pytest.raises(DesignError, match=f"^length_m must be a finite non-zero number \\[m\\], got {length!r}$"):
        minimum_settling(model("second"), length, epsilon=EPS, v_max=V, a_max=A)


def test_good_arguments_of_every_accepted_type_pass():
    # integers and numpy scalars are numbers; a margin just below 0.01 and a small one are accepted
    m = model("second")
    ref = minimum_settling(m, L, epsilon=EPS, v_max=V, a_max=A, horizon_s=2.6e-3)
    for kw in ({"v_max": np.float64(V), "a_max": 1000, "time_limit_s": 5, "margin": 1e-7},
               {"u_max": np.int64(1), "horizon_s": np.float64(2.6e-3), "length_m": np.float64(L), "margin": 0.0099}):
        r = minimum_settling(m, **{"length_m": L, "epsilon": EPS, "v_max": V, "a_max": A, "horizon_s": 2.6e-3, **kw})
        assert r.feasible and r.settle_index == ref.settle_index == 18, kw
        assert r.certificate.relaxed_by == kw["margin"]


def test_the_horizon_limit_is_checked_before_any_lp(monkeypatch):
    # MAX_HORIZON_SAMPLES itself is accepted (the search is not run here), one sample more is refused
    seen = []

    def search(plant, N, solver, dt, guess=None):
        seen.append(N)
        return opt._Found(False, N, None, None, None, None, "stopped by the test")

    monkeypatch.setattr(opt, "_search", search)
    r = minimum_settling(model("second"), L, epsilon=EPS, v_max=V, a_max=A, horizon_s=opt.MAX_HORIZON_SAMPLES * DT)
    assert seen == [opt.MAX_HORIZON_SAMPLES] and r.message == "stopped by the test" and not r.feasible
    with pytest.raises(DesignError, match=r"^the horizon of 50001 samples \(5\.0001 s at 10000 Hz\) is beyond the "
                                          r"50000 samples one LP search can take here; expected a move whose "
                                          r"kinematic time \(v_max = 0\.8 m/s, a_max = 1000\.0 m/s\^2\)"):
        minimum_settling(model("second"), L, epsilon=EPS, v_max=V, a_max=A,
                         horizon_s=(opt.MAX_HORIZON_SAMPLES + 1) * DT)
    seen.clear()
    minimum_settling(model("second"), L, epsilon=EPS, v_max=V, a_max=A)
    assert seen == [41, 121]   # the default horizons: kinematic time + 2 ms, + 10 ms
    seen.clear()
    minimum_settling(model("second"), L, epsilon=EPS, v_max=1.0, a_max=A)   # exactly 2 ms of kinematics
    assert seen == [40, 120]
    seen.clear()
    minimum_settling(model("second"), L, epsilon=EPS, v_max=V, a_max=A, horizon_s=12 * DT)
    assert seen == [12]
    # a default horizon beyond the limit is refused too (at 100 Hz 1 mm at 0.8 m/s has 10 ms tails of 1 sample...)
    with pytest.raises(DesignError, match="beyond the 50000 samples"):
        minimum_settling(model("second"), L, epsilon=EPS, v_max=2e-4, a_max=A)


def test_bad_models_are_refused():
    with pytest.raises(DesignError, match="^model must be a DiscreteModel, got ContinuousModel$"):
        minimum_settling(ContinuousModel.from_zpk([-1.0], [], 1.0), L, epsilon=EPS, v_max=V, a_max=A)
    m = model("second")
    bad = DiscreteModel(dt=DT, Ad=m.Ad, Bd=m.Bd[:1], Cd=m.Cd, Dd=0.0, poles=m.poles, zeros=m.zeros, gain=m.gain,
                        continuous=None)
    with pytest.raises(DesignError, match=r"^model state space has shapes Ad \(2, 2\), Bd \(1,\), Cd \(2,\); "
                                          r"expected \(2, 2\), \(2,\), \(2,\)$"):
        minimum_settling(bad, L, epsilon=EPS, v_max=V, a_max=A)
    for field, value in (("Ad", m.Ad[:1]), ("Cd", m.Cd[:1])):
        parts = {"Ad": m.Ad, "Bd": m.Bd, "Cd": m.Cd, field: value}
        with pytest.raises(DesignError, match="^model state space has shapes"):
            minimum_settling(DiscreteModel(dt=DT, Dd=0.0, poles=m.poles, zeros=m.zeros, gain=m.gain, continuous=None,
                                           **parts), L, epsilon=EPS, v_max=V, a_max=A)
    unstable = DiscreteModel(dt=DT, Ad=np.array([[1.01]]), Bd=np.array([1.0]), Cd=np.array([1.0]), Dd=0.0,
                             poles=np.array([1.01 + 0j]), zeros=np.zeros(0, complex), gain=1.0, continuous=None)
    with pytest.raises(DesignError, match=r"^model has a pole of modulus 1\.01 > 1: an unstable model has no "
                                          r"equilibrium to settle at$"):
        minimum_settling(unstable, L, epsilon=EPS, v_max=V, a_max=A)
    # a pole within 1e-12 of the unit circle (its edge included) is the integrator's, accepted
    for pole in (1.0 + 5e-13, 1.0 + 1e-12):
        edge = DiscreteModel(dt=DT, Ad=np.array([[1.0]]), Bd=np.array([1.0]), Cd=np.array([1.0]), Dd=0.0,
                             poles=np.array([pole + 0j]), zeros=np.zeros(0, complex), gain=1.0, continuous=None)
        assert minimum_settling(edge, 15.5e-5, epsilon=1e-8, v_max=0.15, a_max=1.5e3, u_max=1e-5).settle_index == 16


@pytest.mark.parametrize("rate", [0.0, -1.0, float("inf"), float("nan"), "1e4", True])
def test_double_integrator_refuses_a_bad_rate(rate):
    with pytest.raises(DesignError, match=f"^sample_rate_hz must be a positive finite number \\[Hz\\], got "
                                          f"{rate!r}$".replace("(", "\\(")):
        double_integrator(rate)


def test_double_integrator_is_the_zoh_of_y_dd_equals_a():
    # scipy's ZOH of y'' = a with u = a dt^2: the same input-output map (its own state coordinates differ)
    m = double_integrator(FS)
    u = np.sin(np.arange(30) * 0.7)
    np.testing.assert_allclose(m.simulate_ss(u), simulate(di_realization(), u), rtol=0, atol=1e-12)
    assert m.dt == DT and m.order == 2 and m.Dd == 0.0 and m.gain == 0.5 and m.continuous is None
    np.testing.assert_array_equal(m.poles, [1.0, 1.0])
    np.testing.assert_array_equal(m.zeros, [-1.0])
    assert m.poles.dtype == complex and m.zeros.dtype == complex   # DiscreteModel: roots are complex arrays
    # G_d(z) = (z + 1) / (2 (z - 1)^2) at z = 2: 3 / 2
    z = 2.0
    assert m.Cd @ np.linalg.solve(z * np.eye(2) - m.Ad, m.Bd) == pytest.approx(1.5, rel=1e-15)
    assert double_integrator(20e3).dt == 1 / 20e3 and double_integrator(5000).dt == 2e-4
    assert double_integrator(0.5).dt == 2.0 and double_integrator(np.float64(1.0)).dt == 1.0   # any positive rate


# --------------------------------------------------------------------------- the verification's guards


def test_a_command_that_does_not_settle_at_k_on_simulation_is_an_error(monkeypatch):
    real = opt._simulate
    monkeypatch.setattr(opt, "_simulate", lambda m, u: np.concatenate([[0.0], real(m, u)[:-1]]))  # one sample late
    with pytest.raises(OptimalSolverError, match="^the LP's command settles at sample 19 .* expected the LP's K = 18"):
        minimum_settling(model("second"), L, epsilon=EPS, v_max=V, a_max=A)


def test_a_command_breaking_a_rate_limit_on_simulation_is_an_error(monkeypatch):
    for scale_v, scale_a in ((1.0 + 1e-6, 1.0), (1.0, 1.0 + 1e-6)):
        real_rates = opt.peak_rates
        monkeypatch.setattr(opt, "peak_rates", lambda y, dt, f=real_rates, sv=scale_v, sa=scale_a:
                            (V * sv, A * sa) if f(y, dt) else None)
        with pytest.raises(OptimalSolverError, match="^the LP's command gives peak"):
            minimum_settling(model("second"), L, epsilon=EPS, v_max=V, a_max=A)
        monkeypatch.undo()
    monkeypatch.setattr(opt, "peak_rates", lambda y, dt: (V, A))    # exactly at the limits: accepted
    assert minimum_settling(model("second"), L, epsilon=EPS, v_max=V, a_max=A).feasible


def test_contradictory_verdicts_are_an_error(monkeypatch):
    # HiGHS's infeasible verdict on K - 1 is checked by the band K - 1 needs: a band within epsilon (1 + margin)
    # would contradict it
    for band in (1.0 + MARGIN, 0.5):
        monkeypatch.setattr(opt.Solver, "min_band", lambda self, lp, K, b=band: b)
        with pytest.raises(OptimalSolverError, match="^HiGHS reports K - 1 = 17 infeasible but finds it feasible"):
            minimum_settling(model("second"), L, epsilon=EPS, v_max=V, a_max=A)
    monkeypatch.setattr(opt.Solver, "min_band", lambda self, lp, K: 1.0 + 1.01 * MARGIN)
    r = minimum_settling(model("second"), L, epsilon=EPS, v_max=V, a_max=A)   # min_band patched: not cached
    assert r.min_epsilon_below_m == EPS * (1.0 + 1.01 * MARGIN)


def test_the_returned_command_has_the_least_total_variation():
    # among the commands that settle at K on the search horizon (state at rest at its end, limits tightened),
    # the one returned minimises sum_k |u_k - u_{k-1}| from rest: the dense LP with t_k >= |u_k - u_{k-1}|
    for name, kw in (("nmp4", {}), ("creep", {"d2u_max": 2e3})):
        r = minimum_settling(model(name), L, epsilon=EPS, v_max=V, a_max=A, **kw) if kw else free(name)
        n1, K = r.active_samples, r.settle_index
        sp = spec(d2u=kw.get("d2u_max"))
        H, E = lifted(name, n1, True)
        M = n1 + 1
        D1 = np.eye(M) - np.eye(M, k=-1)
        W, S = D1 @ H, np.vstack([D1 @ D1 @ H, -(D1 @ H)[-1:]])
        rows = [W, -W, S, -S, H[K:], -H[K:]]
        f = 1 - MARGIN
        rhs = [np.full(M, sp["w"] * f)] * 2 + [np.full(M + 1, sp["s"] * f)] * 2 + \
            [np.full(M - K, sp["target"] + f), np.full(M - K, -sp["target"] + f)]
        if "d2u_max" in kw:
            U2 = np.vstack([D1 @ D1, -D1[-1:]])
            rows += [U2, -U2]
            rhs += [np.full(M + 1, sp["d2u"] * f)] * 2
        A_ub = np.vstack([np.hstack([np.vstack(rows), np.zeros((sum(map(len, rows)), M))]),
                          np.hstack([D1, -np.eye(M)]), np.hstack([-D1, -np.eye(M)])])
        b_ub = np.concatenate(rhs + [np.zeros(2 * M)])
        res = linprog(np.r_[np.zeros(M), np.ones(M)], A_ub=A_ub, b_ub=b_ub, A_eq=np.hstack([E, np.zeros((E.shape[0], M))]),
                      b_eq=np.zeros(E.shape[0]), bounds=[(None, None)] * (2 * M), method="highs-ipm")
        assert res.status == 0
        tv = total_variation(r.command) / EPS
        assert tv == pytest.approx(res.fun, rel=1e-6), name


@pytest.mark.parametrize("name", ["nmp4", "creep"])   # a search-horizon certificate and a terminal one
def test_without_polish_a_feasible_point_with_the_same_verdicts(name):
    # polish=False returns the search LP's own feasible point at K: the same K, certificate, horizons and LP
    # count (the dense oracle's verdicts through check()), a command of its own that settles at K by dlsim,
    # whose total variation is never below the polished one's
    m, sp = model(name), spec()
    polished = free(name)
    r = minimum_settling(m, L, epsilon=EPS, v_max=V, a_max=A, polish=False)
    check(r, m, name, sp)
    assert (r.settle_index, r.horizon_samples, r.active_samples, r.n_lp_solves, r.certificate) == \
        (polished.settle_index, polished.horizon_samples, polished.active_samples, polished.n_lp_solves,
         polished.certificate)
    assert not np.array_equal(r.command, polished.command)
    assert total_variation(polished.command) <= total_variation(r.command) * (1 + 1e-9)


def test_the_search_alone_verifies_to_minimum_settling():
    # search_settling is minimum_settling without the simulation: its result() is the same result, and an
    # infeasible search (a horizon the kinematics do not fit) has no command and the same message
    m = model("second")
    s = opt.search_settling(m, L, epsilon=EPS, v_max=V, a_max=A)
    r = free("second")
    assert s.feasible and s.n_lp_solves == r.n_lp_solves and s.certificate == r.certificate
    assert s.lp_command.size == r.active_samples + 1 and 0 < s.search_time_s
    v = s.result()
    assert (v.settle_index, v.message, v.min_epsilon_below_m) == (r.settle_index, r.message, r.min_epsilon_below_m)
    np.testing.assert_array_equal(v.command, r.command)
    np.testing.assert_allclose(v.output, simulate(realization("second"), v.command), rtol=0, atol=1e-9 * L)
    short = opt.search_settling(m, L, epsilon=EPS, v_max=V, a_max=A, horizon_s=12 * DT)
    assert not short.feasible and short.lp_command is None
    direct = minimum_settling(m, L, epsilon=EPS, v_max=V, a_max=A, horizon_s=12 * DT)
    assert short.result().message == direct.message
    assert short.certificate is not None and short.certificate == direct.certificate   # the verdict on K = N


def test_command_limits_on_the_full_horizon_search():
    # the creeping model's answer comes from the full horizon (41 samples): the limits hold there too
    m = model("creep")
    for kw, sp in (({"d2u_max": 2e3}, spec(d2u=2e3)), ({"du_max": 0.6}, spec(du=0.6))):
        r = minimum_settling(m, L, epsilon=EPS, v_max=V, a_max=A, **kw)
        assert r.settle_index > 29 and r.active_samples == 41, kw   # the free optimum: 29 samples
        check(r, m, "creep", sp, limits=(np.inf, kw.get("du_max", np.inf), kw.get("d2u_max", np.inf)))


def test_an_exact_guess_saves_lps():
    # the documented point of guess_s: the same answer from fewer LPs when the guess is the optimum
    m = model("second")
    r = free("second")
    g = minimum_settling(m, L, epsilon=EPS, v_max=V, a_max=A, guess_s=r.settle_s)
    assert g.settle_index == r.settle_index == 18 and g.n_lp_solves < r.n_lp_solves
    np.testing.assert_array_equal(g.command, r.command)


def test_the_time_limit_is_highs_limit_per_lp(monkeypatch):
    import ffcore._settling_lp as slp

    limits = []
    real = slp.linprog

    def spy(*args, **kwargs):
        limits.append(kwargs["options"]["time_limit"])
        return real(*args, **kwargs)

    monkeypatch.setattr(slp, "linprog", spy)
    r = minimum_settling(model("second"), L, epsilon=EPS, v_max=V, a_max=A, time_limit_s=7)
    assert limits and set(limits) == {7.0} and len(limits) == r.n_lp_solves


def test_a_move_too_short_for_the_sample_rate_is_refused():
    # 1 mm at 8163 m/s^2: a 0.7 ms triangle, 7 samples at 10 kHz (ffcore.spec.MIN_MOVE_SAMPLES = 10)
    from ffcore.errors import ProfileError

    assert 6.9e-4 < trapezoid_time(L, 10.0, 8163.0) < 7.1e-4
    with pytest.raises(ProfileError, match="sample rate 10000 Hz puts 7 samples on the 0.7 ms move"):
        minimum_settling(model("second"), L, epsilon=EPS, v_max=10.0, a_max=8163.0)


def test_an_optimum_within_the_margin_of_the_boundary_is_said_to_be(monkeypatch):
    # when the certificate's LP at K - 1 is feasible with the limits relaxed by the margin (HiGHS could not
    # separate K - 1 from K), the result says so instead of claiming K - 1 infeasible
    real = opt._certify

    def feasible_certificate(*args):
        c = real(*args)
        return dataclasses.replace(c, infeasible=False, status=0)

    monkeypatch.setattr(opt, "_certify", feasible_certificate)
    r = minimum_settling(model("creep"), L, epsilon=EPS, v_max=V, a_max=A)   # certified in _finish
    assert r.feasible and r.settle_index == 29 and r.min_epsilon_below_m is None
    assert r.message == ("settles at sample 29 (2.9 ms), but with the limits relaxed by 1e-06 sample 28 is "
                         "feasible: the optimum lies within the margin of the boundary")
    assert not r.certified_any_input and r.infeasible_below_s == 28 * DT


@pytest.mark.parametrize("lo, hi, seed, threshold, hi_feasible, asked", [
    # worked by hand from the rule in _first_feasible's docstring: gallop from the seed (default lo + 1, clipped to
    # (lo, hi]) downwards when it is feasible, upwards otherwise, in steps of 1, 2, 4, ...; then bisect
    (-1, 40, 14, 10, False, [14, 13, 11, 7, 9, 10]),
    (-1, 40, 20, 30, False, [20, 21, 23, 27, 35, 31, 29, 30]),
    (-1, 40, None, 5, False, [0, 1, 3, 7, 5, 4]),
    (-1, 40, 10, 10, False, [10, 9]),                  # an exact seed: itself and the sample below
    (-1, 8, 50, 6, True, [7, 5, 6]),                   # clipped to hi, which is known feasible: never asked
    (-1, 40, -7, 0, False, [0]),                       # clipped to lo + 1, feasible there: the answer at once
    (3, 40, None, 50, False, [4, 5, 7, 11, 19, 35, 40]),   # never feasible: None after hi
])
def test_the_galloping_sequence(lo, hi, seed, threshold, hi_feasible, asked):
    got = []
    answer = opt._first_feasible(lambda K: got.append(K) or K >= threshold, lo, hi, seed, hi_feasible=hi_feasible)
    assert got == asked
    assert answer == (threshold if threshold <= hi else None)


@pytest.mark.parametrize("lo, hi", [(5, 5), (5, 4), (-1, -1)])
def test_an_empty_range_has_no_feasible_k_and_asks_nothing(lo, hi):
    got = []
    assert opt._first_feasible(lambda K: got.append(K) or True, lo, hi, None, hi_feasible=True) is None
    assert got == []


def test_the_searchs_lp_counts_are_the_regression_values():
    # the search's cost (regression values: tests/regression_values.py), the answers being checked above
    found = {}
    for case in LP_SEARCH_COUNTS.value:
        name, *option = case.split()
        if not option:
            continue   # the free searches: checked where they are computed (the brute force and creep tests)
        kw = {k: float(v) for k, v in (o.split("=") for o in option)}
        r = free(name) if not kw else minimum_settling(model(name), **{"length_m": L, "epsilon": EPS, "v_max": V,
                                                                       "a_max": A, **kw})
        found[case] = r.n_lp_solves
    assert found == {case: n for case, n in LP_SEARCH_COUNTS.value.items() if " " in case}


def test_without_polish_an_lp_infeasible_when_solved_again_is_an_error(monkeypatch):
    # polish=False solves the search's LP at the optimal K again for its point (creep's optimum comes from the
    # full-horizon search, whose verdicts keep no point): HiGHS finding it infeasible then is refused, named
    real = opt.Solver.solve

    def solve(self, lp, K, *, relaxed, kinematic=False, objective=False):
        cert, x = real(self, lp, K, relaxed=relaxed, kinematic=kinematic, objective=objective)
        if (lp.N, lp.n, lp.terminal, lp.na, int(K), relaxed) in self.seen:   # the search has its verdict already
            return dataclasses.replace(cert, infeasible=True, status=2, message="The problem is infeasible (test)"), None
        return cert, x

    monkeypatch.setattr(opt.Solver, "solve", solve)
    with pytest.raises(OptimalSolverError, match=r"^the LP at K = 29 was feasible in the search but HiGHS finds it "
                                                 r"infeasible when solved again: The problem is infeasible \(test\)$"):
        minimum_settling(model("creep"), L, epsilon=EPS, v_max=V, a_max=A, polish=False)


def test_an_lp_infeasible_with_the_objective_after_the_search_is_an_error(monkeypatch):
    # the total-variation LP at the optimal K is the search's feasible LP with an objective: HiGHS finding it
    # infeasible contradicts the search, and the result is refused with both verdicts named
    real = opt.Solver.solve

    def solve(self, lp, K, *, relaxed, kinematic=False, objective=False):
        cert, x = real(self, lp, K, relaxed=relaxed, kinematic=kinematic, objective=objective)
        if objective:
            return dataclasses.replace(cert, infeasible=True, status=2, message="The problem is infeasible (test)"), None
        return cert, x

    monkeypatch.setattr(opt.Solver, "solve", solve)
    with pytest.raises(OptimalSolverError, match=r"^the LP at K = 29 was feasible in the search but HiGHS finds it "
                                                 r"infeasible with the total-variation objective: The problem is "
                                                 r"infeasible \(test\)$"):
        minimum_settling(model("creep"), L, epsilon=EPS, v_max=V, a_max=A)
