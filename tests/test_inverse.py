import numpy as np
import pytest

from ffcore import design, evaluate, make_profile, zoh
from ffcore.hinf import model_matching
from ffcore.inverse import aci_filter, noncausal_filter, zpetc_filter

from conftest import A_300G, biproper_dlsim, table_i_roots
from oracles import first_applied_index, settle_index, table_i_dlsim

F_GRID = np.linspace(0.0, 49e3, 2000)


def test_aci_is_unity_gain_allpass(d100):
    GF = d100.as_filter().then(aci_filter(d100))
    h = GF.freqresp(F_GRID, d100.dt)
    np.testing.assert_allclose(np.abs(h), 1.0, atol=1e-9)
    assert GF.dc_gain() == pytest.approx(1.0, abs=1e-12)
    assert aci_filter(d100).is_causal


def test_zpetc_is_zero_phase(d100):
    GF = d100.as_filter().then(zpetc_filter(d100))
    h = GF.freqresp(F_GRID, d100.dt)
    assert np.max(np.abs(h.imag)) < 1e-6 * np.max(np.abs(h.real))
    assert GF.dc_gain() == pytest.approx(1.0, abs=1e-12)


def test_noncausal_inverse_is_exact_with_full_preview(d100):
    p = make_profile("trapezoid", 500e-6, 2.0, A_300G)
    yd = p.sample(d100.dt, 3000).position
    F = noncausal_filter(d100)
    out = F.apply(yd)
    y = d100.simulate(out.output)
    np.testing.assert_allclose(y[out.start:], yd, atol=1e-14)
    assert np.max(np.abs(y[: out.start])) < 1e-14


def test_model_matching_respects_its_bound(d100):
    mm = model_matching(d100)
    # (G F - W)(z_i) = -W(z_i): no stable F beats max |W(z_i)|. For the continuous
    # W of eq. (7) at the Table I zeros it is |W(z)| at the 5.06 kHz pair: 0.401
    # (an earlier note rounded it to "about 0.43") ...
    _, zeros = table_i_roots()
    wc = 2 * np.pi * 7000
    continuous_bound = np.max(np.abs((wc / (zeros[zeros.real > 0] + wc)) ** 4))
    assert continuous_bound == pytest.approx(0.401, abs=0.001)
    # ... and for the discrete problem (W_d at the discrete unstable zeros) close to it
    assert mm.bound == pytest.approx(continuous_bound, rel=0.1)
    assert mm.gamma_opt >= mm.bound * (1 - 1e-3)
    assert mm.gamma == pytest.approx(1.1 * mm.gamma_opt, rel=1e-6)
    assert d100.as_filter().then(mm.filter).dc_gain() == pytest.approx(1.0, abs=1e-9)
    assert mm.filter.pole_radius < 1.0
    assert abs(mm.dc_before_correction) < 0.9  # the plain optimum is far from unity DC gain


def test_paper_settling_times(d100):
    """Every design's settling time to the sample, both bounds: counted from its first applied sample, the sample
    after the last one outside the band of scipy's dlsim of its command on Table I (tests/oracles.py, the counting
    rule written out there). The ACI's is the paper's 0.86 ms (Section II-C); none settles before the output's
    band entry at 300 g (0.79 ms, closed form: test_optimal.py)."""
    p = make_profile("trapezoid", 500e-6, 2.0, A_300G)
    ev = evaluate(design("aci", d100, p, epsilon=1e-6), d100, epsilon=1e-6)
    assert ev.settling.settled and ev.settling.time_s == pytest.approx(0.86e-3, abs=0.5 * d100.dt)
    for method in ("aci", "noncausal", "zpetc", "hinf"):
        ff = design(method, d100, p, epsilon=1e-6)
        ev = evaluate(ff, d100, epsilon=1e-6)
        k = settle_index(table_i_dlsim(ff.command, d100.dt), 500e-6, 1e-6, start=first_applied_index(ff.command))
        assert k is not None and ev.settling.settled and ev.settling.index == k, method
        assert ev.settling.time_s == pytest.approx(k * d100.dt, abs=1e-15)
        assert ev.settling.final_error_m < 1e-9 and ev.settling.time_s >= 0.79e-3


def test_every_inverse_on_a_biproper_model(biproper):
    """D = 3, one unstable zero (conftest): G(z) from scipy's ZOH of the expanded tf, independent of ffcore.
    ACI: |G F| = 1 and G F(1) = 1; ZPETC: G F real (zero phase), G F(1) = 1; non-causal: G F y_d = y_d exactly
    (dlsim of the command from rest before its first sample)."""
    d = zoh(biproper, 50e3)
    f = np.linspace(0.0, 24e3, 400)
    zz = np.exp(2j * np.pi * f * d.dt)
    _, (numd, dend) = biproper_dlsim(np.zeros(1), d.dt)
    Gw = np.polyval(numd, zz) / np.polyval(dend, zz)
    aci = aci_filter(d)
    assert aci.is_causal
    np.testing.assert_allclose(np.abs(Gw * aci.freqresp(f, d.dt)), 1.0, atol=1e-10)
    zp = Gw * zpetc_filter(d).freqresp(f, d.dt)
    assert np.max(np.abs(zp.imag)) < 1e-9 * np.max(np.abs(zp.real)) and zp[0].real == pytest.approx(1.0, abs=1e-12)
    yd = 1.0 - np.cos(np.linspace(0.0, np.pi, 120))
    yd = np.concatenate([yd, np.full(80, yd[-1])])
    out = noncausal_filter(d).apply(yd)
    y, _ = biproper_dlsim(out.output, d.dt)
    np.testing.assert_allclose(y[out.start:], yd, rtol=0, atol=1e-11)
    assert np.max(np.abs(y[: out.start])) < 1e-11


def test_every_design_counts_from_its_first_applied_sample(d100):
    # one settling rule (docs/design/settling.md): a command starts with its first non-zero sample, and the
    # settling time is counted from it. Independent check: y_des(0) = 0 and a causal F without feedthrough
    # of it gives F y_des = 0 at k = 0, so that sample is dropped (preview -1) -- the settling time then
    # equals the index of band entry minus the applied start, recomputed here on the model's output.
    from ffcore import designs

    p = make_profile("trapezoid", 500e-6, 2.0, A_300G)
    for method in designs.names():
        ff = design(method, d100, p, epsilon=1e-6)
        assert ff.command[0] != 0.0, method
        y = d100.simulate(ff.command)
        outside = np.flatnonzero(np.abs(y - 500e-6) >= 1e-6)
        ev = evaluate(ff, d100, epsilon=1e-6)
        assert ev.settling.time_s == pytest.approx((outside[-1] + 1) * d100.dt, abs=1e-15), method
        if method in ("aci", "hinf"):
            full = ff.filter.apply(ff.reference, pre=0).output
            assert full[0] == 0.0 and ff.preview == -1, method
            np.testing.assert_array_equal(ff.command, full[1:])


# ------------------------------------------------------------------ survivors of the mutation run (docs/mutation.md)
@pytest.mark.parametrize("epsilon", [1e-6, 1e-8])
def test_best_truncation_is_the_exhaustive_minimum(d100, epsilon):
    """Oracle: every pre-actuation length P from 0 up to the best total found (a longer P cannot do better: the
    settling time counted from -P is at least P), each truncated command played on Table I by scipy's dlsim and
    counted by the rule of tests/oracles.py. best_truncation's choice reaches that minimum."""
    from ffcore.inverse import best_truncation

    yd = make_profile("trapezoid", 500e-6, 2.0, A_300G).sample(d100.dt, 300).position
    out = noncausal_filter(d100).apply(yd)

    def total(P):
        u = out.output[out.start - P:]
        k = settle_index(table_i_dlsim(u, d100.dt), 500e-6, epsilon, start=first_applied_index(u))
        return np.inf if k is None else k

    best = best_truncation(out.output, out.start, d100, 500e-6, epsilon)
    bound = total(best)
    assert np.isfinite(bound) and 0 <= best <= out.start
    exhaustive = min(total(P) for P in range(0, int(bound) + 1))
    assert bound == exhaustive, (best, bound, exhaustive)


def test_inverse_group_delay_is_the_first_moment_of_the_impulse_response(d100):
    """Oracle: the low-frequency group delay of G F (ACI) is sum k h[k] / sum h[k] of its impulse response, played
    through the two filters by sosfilt (apply on a unit impulse); 6.83 samples for Table I at 100 kHz."""
    from ffcore.inverse import inverse_group_delay

    GF = d100.as_filter().then(aci_filter(d100))
    x = np.zeros(20000)
    x[0] = 1.0
    h = GF.apply(x, pre=0, tail="zero").output
    k = np.arange(h.size)
    moment = float(np.sum(k * h) / np.sum(h))
    # inverse_group_delay differences the phase at 1e-4 of the sample rate: an O(f^2) error, 3.6e-5 measured
    assert inverse_group_delay(d100) == pytest.approx(moment, rel=1e-4)
    assert 6.8 < moment < 6.9


@pytest.mark.parametrize("radius, ok", [(0.0, False), (-0.5, False), (1.0 + 1e-9, False), (2.0, False), (1e-9, True),
                                        (1.0, True), (1.0 + 5e-13, True)])
def test_split_zeros_radius_must_be_in_0_1(d100, radius, ok):
    from ffcore.inverse import split_zeros

    if ok:
        zs, zu = split_zeros(d100, radius)
        assert zs.size + zu.size == d100.zeros.size
        assert np.all(np.abs(zs) < radius) and np.all(np.abs(zu) >= radius - 1e-12)
    else:
        with pytest.raises(ValueError) as exc:
            split_zeros(d100, radius)
        assert str(exc.value) == f"radius must be in (0, 1], got {radius!r}"


@pytest.mark.parametrize("build, name", [(noncausal_filter, "non-causal inverse"), (aci_filter, "approximate causal inverse")])
def test_a_radius_that_makes_inner_zeros_unstable_is_refused_by_name(d100, build, name):
    """Table I's ZOH has a zero pair at |z| = 0.9997 (the 8.3 kHz antiresonance): radius 0.9995 counts it as
    unstable; mapped to 1/z it would be an unstable pole. The message names the radius, the zeros and the way
    out; ZPETC takes them (its anticausal part is N_u(z) itself)."""
    inner = np.abs(d100.zeros)[np.abs(d100.zeros) < 1.0]
    assert inner.size == 2 and np.all(inner > 0.9995)
    with pytest.raises(ValueError) as exc:
        build(d100, radius=0.9995)
    assert str(exc.value) == (f"radius = 0.9995 counts 2 zeros inside the unit circle (|z| = {inner[0]:.6g}) as "
                              f"unstable; the {name} maps each to 1/z, outside the circle, which would make it "
                              f"unstable: give a radius above {inner.max():.6g} (at most 1), or use zpetc")
    build(d100, radius=0.9999)                     # above the pair: the same split as radius 1
    GF = d100.as_filter().then(zpetc_filter(d100, radius=0.9995))
    h = GF.freqresp(F_GRID, d100.dt)
    assert np.max(np.abs(h.imag)) < 1e-9 * np.max(np.abs(h.real))    # still zero phase
