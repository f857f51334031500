"""Drive limits: peaks, the refusal, and the projection against an independent QP solve."""

import numpy as np
import pytest
from scipy.optimize import minimize

from ffcore.limits import DriveLimits, LimitError, command_peaks, enforce, move_warning, project, violation


def _oracle(u, dt, lim, fixed_from=None, fixed_value=None):
    """The projection by SLSQP on the explicit constraint rows (dense, small N): an independent solve."""
    n = u.size
    f = n if fixed_from is None else fixed_from

    def full(x):
        return np.concatenate([x, np.full(n - f, fixed_value)]) if f < n else x

    def rows(x):
        v = np.concatenate([[0.0, 0.0], full(x)])
        out = []
        if lim.u_max_m:
            out += [lim.u_max_m - np.abs(v[2:])]
        if lim.du_max_m_s:
            out += [lim.du_max_m_s * dt - np.abs(np.diff(v)[1:])]
        if lim.d2u_max_m_s2:
            out += [lim.d2u_max_m_s2 * dt**2 - np.abs(np.diff(v, 2))]
        return np.concatenate(out)

    # |r| <= h as the two smooth rows h - r >= 0 and h + r >= 0
    def smooth(x):
        v = np.concatenate([[0.0, 0.0], full(x)])
        out = []
        for bound, r in ((lim.u_max_m, v[2:]), (lim.du_max_m_s and lim.du_max_m_s * dt, np.diff(v)[1:]),
                         (lim.d2u_max_m_s2 and lim.d2u_max_m_s2 * dt**2, np.diff(v, 2))):
            if bound:
                out += [bound - r, bound + r]
        return np.concatenate(out)

    s = 1.0 / np.max(np.abs(u))
    res = minimize(lambda x: 0.5 * np.sum((x - u[:f] * s) ** 2), u[:f] * s, jac=lambda x: x - u[:f] * s,
                   constraints=[{"type": "ineq", "fun": lambda x: smooth(x / s) * s}], method="SLSQP",
                   options={"ftol": 1e-14, "maxiter": 500})
    assert res.success, res.message
    assert np.all(rows(res.x / s) > -1e-12)
    return full(res.x / s)


@pytest.mark.parametrize("lim", [DriveLimits(u_max_m=0.8), DriveLimits(du_max_m_s=3e4),
                                 DriveLimits(d2u_max_m_s2=2e9), DriveLimits(u_max_m=0.9, du_max_m_s=5e4, d2u_max_m_s2=3e9)])
def test_projection_equals_an_independent_qp_solve(lim):
    rng = np.random.default_rng(3)
    dt = 1e-5
    u = np.cumsum(rng.normal(0, 0.3, 40))
    u /= np.max(np.abs(u))
    v = project(u, dt, lim)
    ref = _oracle(u, dt, lim)
    assert violation(v, dt, lim) is None
    assert np.max(np.abs(v - ref)) < 1e-6
    # the projection is the nearest point: no worse than the oracle's
    assert np.linalg.norm(v - u) <= np.linalg.norm(ref - u) * (1 + 1e-7)


def test_projection_with_a_held_tail_against_the_oracle():
    dt = 1e-5
    rng = np.random.default_rng(5)
    u = np.concatenate([np.linspace(0, 1, 25) + rng.normal(0, 0.05, 25), np.full(15, 1.0)])
    lim = DriveLimits(du_max_m_s=6e3, d2u_max_m_s2=1e9)
    v = project(u, dt, lim, fixed_from=30, fixed_value=1.0)
    assert np.all(v[30:] == 1.0)
    assert np.max(np.abs(v - _oracle(u, dt, lim, fixed_from=30, fixed_value=1.0))) < 1e-6


def test_projection_is_non_expansive():
    """||P a - P b|| <= ||a - b||: why projected learning stays convergent (docs/design/limits.md)."""
    rng = np.random.default_rng(7)
    lim = DriveLimits(u_max_m=0.5, du_max_m_s=2e4, d2u_max_m_s2=1e9)
    for _ in range(5):
        a, b = rng.normal(0, 0.5, 60), rng.normal(0, 0.5, 60)
        pa, pb = project(a, 1e-5, lim), project(b, 1e-5, lim)
        assert np.linalg.norm(pa - pb) <= np.linalg.norm(a - b) * (1 + 1e-8)
        assert np.max(np.abs(project(pa, 1e-5, lim) - pa)) < 1e-6 * np.max(np.abs(pa))   # idempotent (IPM accuracy)


def test_peaks_are_finite_differences_from_rest():
    u = np.array([1e-6, 3e-6, 2e-6])
    p = command_peaks(u, 1e-5)
    # by hand: slews 1e-6, 2e-6, -1e-6 per 1e-5 s; accelerations 1e-6, 1e-6, -3e-6 per 1e-10 s^2
    assert p.max_abs_m == 3e-6 and p.at_abs == 1
    assert p.max_slew_m_s == pytest.approx(0.2) and p.at_slew == 1
    assert p.max_accel_m_s2 == pytest.approx(3e4) and p.at_accel == 2


def test_refuse_names_sample_value_and_limit():
    with pytest.raises(LimitError, match=r"sample 1: slew = 0\.2 m/s exceeds du_max_m_s = 0\.1 m/s"):
        enforce([1e-6, 3e-6, 2e-6], 1e-5, DriveLimits(du_max_m_s=0.1), what="the aci design")


def test_project_warns_how_far_it_moved():
    e = enforce([0.0, 4e-6, 0.0], 1e-5, DriveLimits(u_max_m=1e-6, mode="project"))
    assert e.projected and e.moved_m == pytest.approx(3e-6)
    assert "projected onto the drive's limits" in e.warning and "3 um" in e.warning


def test_infeasible_limits_are_an_error():
    # a final value of 1 mm held from sample 3 cannot be reached from rest at 1 m/s (1e-5 m per sample)
    with pytest.raises(LimitError, match="too tight for this move"):
        project(np.ones(10) * 1e-3, 1e-5, DriveLimits(du_max_m_s=1.0), fixed_from=3, fixed_value=1e-3)


def test_bad_limits_are_refused():
    with pytest.raises(LimitError, match="u_max_m = -1"):
        DriveLimits(u_max_m=-1.0)
    with pytest.raises(LimitError, match="'clip' is unknown"):
        DriveLimits(mode="clip")


def test_move_warning_above_twice_the_move():
    assert move_warning(command_peaks([0.0, 6.64e-3, -5.39e-3, 2e-4], 1e-5), 200e-6).startswith(
        "the command peaks at |u| = 6640 um at sample 1, 33.2 x the 200 um move")
    assert move_warning(command_peaks([0.0, 3.9e-4, 2e-4], 1e-5), 200e-6) == ""
