import math

import numpy as np
import pytest

from ffcore import ProfileError, custom_profile, make_profile

from conftest import A_300G

L = 500e-6


@pytest.mark.parametrize("a, expected", [(A_300G, 2 * math.sqrt(L / A_300G)), (3430.0, 2 * math.sqrt(L / 3430.0))])
def test_trapezoid_is_triangle(a, expected):
    p = make_profile("trapezoid", L, 2.0, a)
    assert p.duration_s == pytest.approx(expected, rel=1e-12)
    assert p.peak_velocity == pytest.approx(math.sqrt(L * a), rel=1e-12) and p.peak_velocity < 2.0


def test_paper_numbers():
    # issue 2: 0.8245 ms at 300 g, 0.7636 ms at 3430 m/s^2; issue 3: half-sine 1.033 / 0.957 ms
    assert round(make_profile("trapezoid", L, 2.0, A_300G).duration_s * 1e3, 4) == 0.8245
    assert round(make_profile("trapezoid", L, 2.0, 3430.0).duration_s * 1e3, 4) == 0.7636
    assert round(make_profile("halfsine", L, 2.0, A_300G).duration_s * 1e3, 3) == 1.033
    assert round(make_profile("halfsine", L, 2.0, 3430.0).duration_s * 1e3, 3) == 0.957


def test_trapezoid_with_cruise():
    # long move: a_max phase to v_max, cruise, brake: T = L/v + v/a
    p = make_profile("trapezoid", 0.05, 2.0, A_300G)
    assert p.duration_s == pytest.approx(0.05 / 2.0 + 2.0 / A_300G, rel=1e-12)
    _, v, a = p.evaluate(np.linspace(0, p.duration_s, 10001))
    assert np.max(np.abs(v)) == pytest.approx(2.0, rel=1e-9)


def test_halfsine_closed_form():
    p = make_profile("halfsine", L, 2.0, A_300G)
    Ta = math.sqrt(math.pi * L / (2 * A_300G))
    t = np.array([Ta / 2, Ta])
    x, v, a = p.evaluate(t)
    assert a[0] == pytest.approx(A_300G)
    assert x[1] == pytest.approx(A_300G * Ta**2 / math.pi, rel=1e-12)   # half the move at mid-time
    assert v[1] == pytest.approx(2 * A_300G * Ta / math.pi, rel=1e-12)


@pytest.mark.parametrize("kind", ["trapezoid", "halfsine", "scurve"])
@pytest.mark.parametrize("length", [L, -L, 0.02])
def test_sampled_profiles_respect_limits_and_integrate(kind, length):
    p = make_profile(kind, length, 2.0, A_300G, j_max=5e7)
    dt = 1e-6
    s = p.sample(dt, hold_s=1e-4)
    assert s.position[0] == 0.0 and s.position[-1] == length
    v_fd = np.diff(s.position) / dt
    a_fd = np.diff(s.position, 2) / dt**2
    assert np.max(np.abs(v_fd)) <= 2.0 * (1 + 1e-9)
    assert np.max(np.abs(a_fd)) <= A_300G * (1 + 1e-6)
    assert np.max(np.abs(s.velocity)) <= 2.0 * (1 + 1e-12)
    # position is the integral of velocity (trapezoidal rule, O(dt^2))
    integ = np.concatenate([[0], np.cumsum((s.velocity[1:] + s.velocity[:-1]) / 2) * dt])
    assert np.max(np.abs(integ - s.position)) < 1e-9 * max(1.0, abs(length) / L)


def test_scurve_jerk_limit():
    j = 5e7
    p = make_profile("scurve", L, 2.0, A_300G, j_max=j)
    t = np.linspace(0, p.duration_s, 20001)
    _, _, a = p.evaluate(t)
    jerk = np.diff(a) / np.diff(t)
    assert np.max(np.abs(jerk)) <= j * (1 + 1e-9)
    assert p.duration_s > make_profile("trapezoid", L, 2.0, A_300G).duration_s


def test_stretched_duration():
    for kind in ("trapezoid", "halfsine", "scurve"):
        p = make_profile(kind, L, 2.0, A_300G, j_max=5e7, duration_s=1.5e-3)
        assert p.duration_s == pytest.approx(1.5e-3, rel=1e-9)
        x, _, _ = p.evaluate([1.5e-3])
        assert x[0] == pytest.approx(L)


def test_limits_that_cannot_be_met():
    with pytest.raises(ProfileError, match="cannot be met"):
        make_profile("trapezoid", L, 2.0, A_300G, duration_s=0.5e-3)
    with pytest.raises(ProfileError, match="a_max must be a positive"):
        make_profile("trapezoid", L, 2.0, -1.0)
    with pytest.raises(ProfileError, match="length_m"):
        make_profile("trapezoid", 0.0, 2.0, A_300G)
    with pytest.raises(ProfileError, match="j_max"):
        make_profile("scurve", L, 2.0, A_300G)
    with pytest.raises(ProfileError, match="unknown"):
        make_profile("sine", L, 2.0, A_300G)
    with pytest.raises(ProfileError, match="shorter than the profile"):
        make_profile("trapezoid", L, 2.0, A_300G).sample(1e-5, 10)


def test_custom_profile_checks_its_limits():
    p = make_profile("halfsine", L, 2.0, A_300G)
    x = p.sample(1e-5, hold_s=1e-4).position
    c = custom_profile(x, 1e-5, 2.0, A_300G * 1.01)
    assert c.length_m == L
    with pytest.raises(ProfileError, match=r"violates its acceleration limit"):
        custom_profile(x, 1e-5, 2.0, 0.5 * A_300G)
    bad = x.copy(); bad[40] = np.nan
    with pytest.raises(ProfileError, match="non-finite"):
        custom_profile(bad, 1e-5, 2.0, A_300G)
