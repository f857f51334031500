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
@pytest.mark.parametrize("length_m, epsilon, n", [(500e-6, 1e-6, 300), (500e-6, 1e-8, 300), (500e-6, 1e-8, 600),
                                                (2e-3, 1e-6, 300)])
def test_best_truncation_is_the_exhaustive_minimum(d100, length_m, epsilon, n):
    """Oracle: every pre-actuation length P from 0 up to the smallest total found (a longer P cannot do better: the
    settling time counted from -P is at least P, the output being at rest outside the band before sample 0), each
    truncated command played on Table I through the dense lifted matrix of scipy's dlsim impulse response and
    counted by the rule of tests/oracles.py. best_truncation returns the smallest P that reaches the minimum. The
    cases: the paper's spec (P = 3); a 10 nm band, with the 3 ms and a 6 ms record (there three lengths, 283, 291
    and 298, tie at the minimum far out, where a coarse-to-fine scan of P found 40, two samples worse); a 2 mm move,
    where no pre-actuation at all (P = 0) is best."""
    from ffcore.inverse import best_truncation
    from oracles import table_i_lifted

    yd = make_profile("trapezoid", length_m, 2.0, A_300G).sample(d100.dt, n).position
    out = noncausal_filter(d100).apply(yd)
    T = None

    def total(P):
        u = out.output[out.start - P:]
        k = settle_index(T[:u.size, :u.size] @ u, length_m, epsilon, start=first_applied_index(u))
        return np.inf if k is None else k

    best = best_truncation(out.output, out.start, d100, length_m, epsilon)
    assert 0 <= best < 400
    T = table_i_lifted(n + 400, d100.dt)
    totals = []
    while not totals or len(totals) <= min(totals):
        totals.append(total(len(totals)))
    assert np.isfinite(min(totals)) and best == int(np.argmin(totals)), (best, totals[best], min(totals))


def test_best_truncation_beyond_the_exact_scan_is_searched_coarse_to_fine(d100, monkeypatch):
    """A pre-actuation longer than EXACT_SCAN_SAMPLES (slow moves: tens of thousands of samples, where trying every
    P is minutes) has the P beyond it searched coarse-to-fine. Oracle: the exhaustive scan of the test above (the
    dense lifted Table I by dlsim). With the exact scan cut to 2 samples, the paper's spec (P = 3, of a full
    pre-actuation of 44,055 samples) is still found exactly, by the coarse-to-fine part."""
    import ffcore.inverse as inv
    from oracles import table_i_lifted

    monkeypatch.setattr(inv, "EXACT_SCAN_SAMPLES", 2)
    T = table_i_lifted(700, d100.dt)
    yd = make_profile("trapezoid", 500e-6, 2.0, A_300G).sample(d100.dt, 300).position
    out = noncausal_filter(d100).apply(yd)

    def total(P):
        u = out.output[out.start - P:]
        k = settle_index(T[:u.size, :u.size] @ u, 500e-6, 1e-6, start=first_applied_index(u))
        return np.inf if k is None else k

    assert out.start > 2 and total(3) < 100        # so no P >= 100 can do better (the test above)
    assert inv.best_truncation(out.output, out.start, d100, 500e-6, 1e-6) == 3 == min(range(100), key=total)


def test_inverse_group_delay_is_the_first_moment_of_the_impulse_response(d100, biproper):
    """Oracle: the low-frequency group delay of G F (ACI) is sum k h[k] / sum h[k] of its impulse response, played
    through the two filters by sosfilt (apply on a unit impulse, long enough for h to decay below 1e-25); 6.83
    samples for Table I at 100 kHz. The biproper model at 1 MHz delays by 400.9 samples: a phase difference at 1e-4
    of the sample rate (what inverse_group_delay once computed) is 0.5 % off there."""
    from ffcore.inverse import inverse_group_delay

    for model, n in ((d100, 100_000), (zoh(biproper, 1e6), 30_000)):
        GF = model.as_filter().then(aci_filter(model))
        x = np.zeros(n)
        x[0] = 1.0
        h = GF.apply(x, pre=0, tail="zero").output
        assert np.max(np.abs(h[-100:])) < 1e-25 * np.max(np.abs(h))
        k = np.arange(h.size)
        moment = float(np.sum(k * h) / np.sum(h))
        assert inverse_group_delay(model) == pytest.approx(moment, rel=1e-9)
    assert 6.8 < inverse_group_delay(d100) < 6.9 and 400 < moment < 402
    with pytest.raises(ValueError, match="radius = 0.9995 counts 2 zeros inside the unit circle"):
        inverse_group_delay(d100, radius=0.9995)      # passed on to the ACI, which refuses it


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
    """Table I's ZOH has a zero pair at |z| = 0.9997 (Table I's 11.4 kHz antiresonance, -0.0032 +- 7.1750j 1e4
    rad/s): radius 0.9995 counts it as unstable; mapped to 1/z it would be an unstable pole. The message names the radius, the zeros and the way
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


def test_split_zeros_by_default_at_the_unit_circle(d100):
    from ffcore.inverse import split_zeros

    zs, zu = split_zeros(d100)
    np.testing.assert_array_equal(zs, d100.zeros[np.abs(d100.zeros) < 1.0])
    np.testing.assert_array_equal(zu, d100.zeros[np.abs(d100.zeros) >= 1.0])
    assert zu.size == 7


def _allpass_closed_form(zu, delay, f, dt):
    """z^-delay prod (1 - z_u z^-1) / (1 - z^-1 / z_u), normalised to 1 at z = 1: eq. (5)'s G F, from the roots."""
    zinv = np.exp(-2j * np.pi * f * dt)[:, None]
    h = zinv[:, 0] ** delay * np.prod((1 - zu * zinv) / (1 - zinv / zu), axis=1)
    return h / np.real(np.prod((1 - zu) / (1 - 1 / zu)))


def test_aci_is_the_all_pass_of_eq_5_with_and_without_the_literal_delay(d100):
    """Closed form from the model's unstable zeros: G F = z^-d A(z) by default, z^-(d + n_u) A(z) with
    literal_delay (eq. (5) as printed: 1/N_u(z) carries n_u samples of delay), A the unity-DC all-pass."""
    zu = d100.unstable_zeros()
    f = np.linspace(0.0, 49e3, 500)
    G = d100.freqresp(f)
    for literal, delay in ((False, d100.delay), (True, d100.delay + zu.size)):
        F = aci_filter(d100, literal_delay=literal)
        assert F.is_causal and F.shift == delay - d100.delay
        np.testing.assert_allclose(G * F.freqresp(f, d100.dt), _allpass_closed_form(zu, delay, f, d100.dt),
                                   rtol=1e-7, atol=1e-9)


def test_zpetc_with_a_smaller_radius_keeps_the_antiresonance(d100):
    """radius 0.9995 counts the 11.4 kHz zero pair (|z| = 0.9997; Table I's -0.0032 +- 7.1750j, 1e4 rad/s) as
    unstable: ZPETC then leaves it in G F instead
    of inverting it. Closed form of eq. (4) from the model's zeros: G F = N_u(z^-1) N_u(z) / N_u(1)^2 with N_u the
    zeros at or beyond the radius; with the pair in N_u, G F has a notch (|G F| < 1e-3) at the pair's frequency."""
    f = np.linspace(0.0, 49e3, 4001)
    w = 2 * np.pi * f * d100.dt
    G = d100.freqresp(f)
    for radius in (1.0, 0.9995):
        zu = d100.zeros[np.abs(d100.zeros) >= radius]
        closed = np.prod((1 - zu * np.exp(-1j * w)[:, None]) * (1 - zu * np.exp(1j * w)[:, None]), axis=1)
        closed = closed / np.real(np.prod(1 - zu)) ** 2
        np.testing.assert_allclose(G * zpetc_filter(d100, radius=radius).freqresp(f, d100.dt), closed,
                                   rtol=1e-6, atol=1e-9 * np.max(np.abs(closed)))
    pair = d100.zeros[(np.abs(d100.zeros) > 0.9995) & (np.abs(d100.zeros) < 1.0)]
    f_pair = abs(np.angle(pair[0])) / (2 * np.pi * d100.dt)
    gf = G * zpetc_filter(d100, radius=0.9995).freqresp(f, d100.dt)
    assert f_pair == pytest.approx(7.1750e4 / (2 * np.pi), rel=1e-3)
    assert np.min(np.abs(gf[np.abs(f - f_pair) < 50])) < 1e-3


def test_zpetc_and_noncausal_of_a_minimum_phase_model_are_its_exact_inverse():
    """G(s) = 3 (s + 40000/3) / ((s + 3000)^2 + 4000^2) at 50 kHz: one zero, at 0.765 (inside), no unstable one.
    Both designs are then G^-1 with the one-sample advance: G F = 1 at every frequency (closed form); N_u(1) is
    the empty product 1, no error."""
    from ffcore import ContinuousModel

    d = zoh(ContinuousModel.from_zpk([complex(-3000, 4000), complex(-3000, -4000)], [-40000.0 / 3.0], 3.0), 50e3)
    assert d.unstable_zeros().size == 0 and d.delay == 1
    f = np.linspace(0.0, 24e3, 300)
    for build in (zpetc_filter, noncausal_filter):
        F = build(d)
        assert F.shift == -1 and F.preview() == 1
        np.testing.assert_allclose(d.freqresp(f) * F.freqresp(f, d.dt), 1.0, rtol=1e-10)


def test_zpetc_refuses_an_unstable_zero_at_one_by_name(biproper):
    """ZPETC divides by N_u(1)^2: a zero at exactly z = 1 (a plant that differentiates) has no ZPETC."""
    import dataclasses

    d = zoh(biproper, 50e3)
    at_one = dataclasses.replace(d, zeros=np.array([1.0, d.zeros[np.abs(d.zeros) < 1][0]]))
    with pytest.raises(ValueError) as exc:
        zpetc_filter(at_one)
    assert str(exc.value) == "an unstable zero lies at z = 1: ZPETC's gain N_u(1) is zero"


def test_best_truncation_keeps_a_needed_advance_and_the_full_preview_when_nothing_settles(d100):
    """A minimum-phase model (G(s) = 3 (s + 40000/3) / ((s + 3000)^2 + 4000^2), 50 kHz) tracking a unit step at
    sample 0: its exact inverse starts one sample early (the relative degree), and only then is y = 1 from sample 0
    on (total 1, the least possible: y(-1) = 0 is outside the band); dropping that sample leaves y(1) = 1 - g2 u(-1)
    outside. Oracle: both commands played by scipy's dlsim of the ZOH of the tf (cont2discrete). A band no record
    holds (1e-20 m) gives the full pre-actuation back."""
    import scipy.signal as sig
    from ffcore import ContinuousModel
    from ffcore.inverse import best_truncation

    d = zoh(ContinuousModel.from_zpk([complex(-3000, 4000), complex(-3000, -4000)], [-40000.0 / 3.0], 3.0), 50e3)
    out = noncausal_filter(d).apply(np.ones(600))
    assert out.start == 1
    numd, dend, _ = sig.cont2discrete((3.0 * np.array([1.0, 40000.0 / 3.0]), [1.0, 6000.0, 25e6]), d.dt)
    totals = []
    for P in (0, 1):
        u = out.output[out.start - P:]
        _, y = sig.dlsim((np.trim_zeros(numd.ravel(), "f"), dend, d.dt), u)
        totals.append(settle_index(y.ravel(), 1.0, 1e-6, start=first_applied_index(u)))
    assert totals[1] == 1 and first_applied_index(out.output) == 0 and totals[0] > totals[1]
    assert best_truncation(out.output, out.start, d, 1.0, 1e-6) == 1
    yd = make_profile("trapezoid", 500e-6, 2.0, A_300G).sample(d100.dt, 300).position
    full = noncausal_filter(d100).apply(yd)
    assert best_truncation(full.output, full.start, d100, 500e-6, 1e-20) == full.start


@pytest.mark.parametrize("build, part", [(noncausal_filter, "anti_poles"), (aci_filter, "poles")])
def test_a_zero_on_the_unit_circle_is_refused_as_an_unstable_pole_not_a_radius(biproper, build, part):
    """A zero at z = -1 exactly (on the circle, so unstable at radius 1) becomes the pole 1/z = -1 of the inverse:
    refused as an unstable pole; the radius message is for zeros inside the circle only."""
    import dataclasses

    d = zoh(biproper, 50e3)
    on_circle = dataclasses.replace(d, zeros=np.array([-1.0, d.zeros[np.abs(d.zeros) < 1][0]]))
    with pytest.raises(ValueError) as exc:
        build(on_circle)
    assert str(exc.value) == f"{part}: |(-1-0j)| >= 1 would make the filter unstable"
