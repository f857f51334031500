"""Basis functions of the corrective filter (ffcore.basis), against closed forms.

Reference numbers: the central-difference stencils applied to polynomials (exact values written out:
the stencils' truncation terms vanish or are known in closed form), the step response of a
first-order low-pass, 1 - a^(k+1), and the commutation of LTI systems checked by simulating the
plant on each function (the plant's own response, the quantity the data-driven column estimates).
"""

import numpy as np
import pytest

from ffcore import ContinuousModel, load_model
from ffcore.basis import BasisError, BasisSpec, central_differences, mode_names, mode_responses, model_modes, shifted
from ffcore.basis_ilc import BasisSolver
from ffcore.plant import LINEAR, PhysicalPlant
from ffcore.session import LearningSession, SessionConfig
from ffcore.spec import COULOMB_TIME_CONSTANTS_S

DT = 1e-5


def test_stencils_are_exact_on_polynomials():
    """On y = t^4 the 5-point stencils give y'' + h^2 y''''/12 (= 12 t^2 + 2 h^2), y''' exactly (24 t: the
    jerk stencil's error term is h^2 y^(5) / 4 = 0) and y'''' exactly (24); the velocity stencil gives
    y' + h^2 y''' / 6 = 4 t^3 + 4 h^2 t."""
    h = 1e-2
    t = 1.0 + np.arange(101) * h
    d = central_differences(t**4, h)
    inner = slice(2, -2)             # away from the ends, where the record is held
    tt = t[inner]
    np.testing.assert_allclose(d["velocity"][inner], 4 * tt**3 + 4 * h**2 * tt, rtol=1e-12)
    np.testing.assert_allclose(d["acceleration"][inner], 12 * tt**2 + 2 * h**2, rtol=1e-10)
    np.testing.assert_allclose(d["jerk"][inner], 24 * tt, rtol=1e-8)
    np.testing.assert_allclose(d["snap"][inner], 24.0, rtol=1e-5)


def test_functions_names_and_order():
    r = np.r_[np.zeros(10), np.linspace(0, 1e-6, 30), np.full(20, 1e-6)]
    u = 2 * r
    b = BasisSpec(families=("command-fir", "derivatives", "fir"), taps=3, preview=2).build(r, DT, command=u)
    taus = [f"coulomb_{t * 1e3:g}ms" for t in COULOMB_TIME_CONSTANTS_S]
    assert b.names == ("position", "velocity", "acceleration", "jerk", "snap", "coulomb", *taus,
                       "fir[+2]", "fir[+1]", "fir[+0]", "command-fir[+2]", "command-fir[+1]", "command-fir[+0]")
    assert list(b.penalised) == [False] * 10 + [True] * 6
    np.testing.assert_array_equal(b.column("fir[+2]"), np.r_[r[2:], r[-1], r[-1]])     # the record held at its end
    np.testing.assert_array_equal(b.column("command-fir[+0]"), u)
    np.testing.assert_array_equal(b.column("position"), r)
    assert b.kinds.count("nonlinear") == 1 + len(taus)


def test_coulomb_terms_are_the_sign_and_its_low_passes():
    """A ramp at v from sample 1 on: the central velocity is 0, v/2, then v, so the sign is
    tanh(v/2 / band) at sample 1 and tanh(v / band) after; the unit-DC first-order low-pass of that input is
    x_inf (1 - a^k) + (x_1 - x_inf)(1 - a) a^(k-1) for k >= 1 (a step from k = 1 plus an impulse at k = 1),
    a = exp(-dt / tau)."""
    v, band = 0.5, 1e-3                               # m/s
    n = 400
    r = np.r_[0.0, v * DT * np.arange(n)]             # r[0] = r[1] = 0, then moving
    b = BasisSpec(families=("derivatives",), coulomb_band_m_s=band).build(r, DT)
    sign = b.column("coulomb")
    x1, xinf = np.tanh(v / 2 / band), np.tanh(v / band)
    assert sign[0] == 0.0 and sign[1] == pytest.approx(x1, rel=1e-12)
    np.testing.assert_allclose(sign[2:-1], xinf, rtol=1e-12)
    k = np.arange(1, 300)
    for tau in COULOMB_TIME_CONSTANTS_S:
        a = np.exp(-DT / tau)
        expected = xinf * (1 - a**k) + (x1 - xinf) * (1 - a) * a ** (k - 1)
        np.testing.assert_allclose(b.column(f"coulomb_{tau * 1e3:g}ms")[k], expected, rtol=1e-10)


def test_bad_specifications_and_records_are_refused():
    with pytest.raises(BasisError, match="'splines' is unknown"):
        BasisSpec(families=("splines",))
    with pytest.raises(BasisError, match="twice"):
        BasisSpec(families=("fir", "fir"))
    with pytest.raises(BasisError, match="preview must be an integer in 0..2"):
        BasisSpec(families=("fir",), taps=3, preview=3)
    with pytest.raises(BasisError, match="taps must be an integer >= 1"):
        BasisSpec(families=("fir",), taps=0)
    r = np.linspace(0, 1e-6, 20)
    with pytest.raises(BasisError, match="taps = 30 is more than the 20 samples of the trial; at most 20"):
        BasisSpec(families=("fir",), taps=30).build(r, DT)
    with pytest.raises(BasisError, match="needs the feedforward command"):
        BasisSpec(families=("command-fir",)).build(r, DT)
    with pytest.raises(BasisError, match="non-finite value nan at sample 3"):
        BasisSpec().build(np.r_[r[:3], np.nan, r[4:]], DT)


def test_the_data_driven_columns_are_the_plants_response_by_commutation(paper_model):
    """For y = G_p u* (a linear stage with a DC-gain error, a moved mode and a delay) and y* = G u*, the
    measured column G phi(y) of each LTI function equals G_p phi(y*), computed here by simulating the
    stage on phi(y*) itself: linear systems commute. Only the last samples differ, where the stencils meet
    the record's end (held there; y* still rings by a few 1e-12 m). The Coulomb terms keep the model's column.

    Commutation needs the records at rest as far before their first sample as the stencils reach (2
    samples): the session's command starts at its first applied sample (the one settling rule), where
    y*[1] = CB u*[0] is not zero, so the jerk stencil at k = -1 would see it; the command is padded here
    with the two zero samples that make both sides start from rest (unpadded the jerk column is 7e-3 off)."""
    s = LearningSession(SessionConfig(model=load_model()))
    stage = PhysicalPlant(ContinuousModel.from_data(load_model()),
                          LINEAR.with_values(dc_gain_error=0.02, mode_frequency_shift=0.03, input_delay_s=3e-6))
    u = np.concatenate([np.zeros(2), s.initial_command])
    y_star = s.dmodel.simulate(u)
    b = BasisSpec(families=("derivatives", "command-fir")).build(y_star, s.dt, command=u)
    G = s.dmodel.as_filter()
    Z = b.filtered(G)
    y = stage.simulate(u, s.dt).position
    X = b.measured_response(y, G, Z)
    for i, (name, kind) in enumerate(zip(b.names, b.kinds)):
        if kind == "nonlinear":
            np.testing.assert_array_equal(X[:, i], Z[:, i])
            continue
        truth = stage.simulate(b.matrix[:, i], s.dt).position     # G_p phi_i(y*), or G_p phi_i(u*)
        inner = slice(0, -3)                                      # the stencils reach 2 samples ahead
        gap = np.linalg.norm(X[inner, i] - truth[inner]) / np.linalg.norm(truth)
        assert gap < 1e-9, (name, gap)                            # measured: 1e-14 .. 6e-11
        # and the model's column is not the stage's: the data carry what the model misses
        assert np.linalg.norm(Z[:, i] - truth) / np.linalg.norm(truth) > 100 * max(gap, 1e-9), name


def test_shifted_holds_the_record_at_its_ends():
    x = np.arange(5.0)
    np.testing.assert_array_equal(shifted(x, 2), [2, 3, 4, 4, 4])
    np.testing.assert_array_equal(shifted(x, -1), [0, 0, 1, 2, 3])


def test_mode_functions_are_the_pole_pairs_filters_by_zero_order_hold():
    """(w^2 / D) u and (2 w s / D) u, D = s^2 + 2 zeta w s + w^2, against scipy.signal.lsim of the continuous
    transfer functions with the input held over each sample (interp=False: the zero-order hold, exact)."""
    from scipy.signal import lsim
    rng = np.random.default_rng(3)
    u = np.repeat(rng.standard_normal(40), 5)
    f, z = 6943.6, 0.0182
    w = 2 * np.pi * f
    t = DT * np.arange(u.size)
    got = mode_responses(u, DT, f, z)
    for num, col in (([w * w], got[0]), ([2 * w, 0.0], got[1])):
        _, want, _ = lsim((num, [1.0, 2 * z * w, w * w]), u, t, interp=False)
        np.testing.assert_allclose(col, want, rtol=0, atol=1e-10 * np.max(np.abs(want)))


def test_mode_functions_express_a_shifted_mode_to_first_order(paper_model):
    """A linear stage whose 6.9 kHz pole pair has w' = w (1 + r) (its damping ratio kept, the gain set so that the
    DC gain is the model's: ffcore.plant) is G_p = G D / (D + dD) (1 + d), dD = d w^2 + 2 zeta w r s, d = (1 + r)^2 - 1.
    The command with G_p u = G u* is (1 + dD / D) / (1 + d) u* = (u* + d (w^2 / D) u* + zeta r (2 w s / D) u*) / (1 + d)
    (closed form). One least-squares step through the model on u* and that pair's two functions finds the
    coefficients of u* and (w^2 / D) u*, -d / (1 + d) and d / (1 + d), to within 6 % at r = 0.3 % (measured 4 %:
    the functions are ZOH discretisations of continuous filters, whose product with the discrete model is not
    the discrete product, a phase of order w dt / 2 at 6.9 kHz; the same makes the (2 w s / D) coefficient
    not comparable to zeta r), and the corrected command leaves a residual of second order in r (measured: 1.5 %
    of the uncorrected error at r = 0.3 %, 4.7 % at 1 %), where the taps on u* alone leave most of it."""
    data = load_model()
    s = LearningSession(SessionConfig(model=data))
    u = s.initial_command
    y_star = s.dmodel.simulate(u)
    pair = min(model_modes(data.poles), key=lambda m: abs(m[0] - 6944.0))
    wname, _ = mode_names(pair[0])
    ratios = {}
    for r in (0.003, 0.01):
        stage = PhysicalPlant(paper_model, LINEAR.with_values(mode_frequency_shift=r))
        e = stage.simulate(u, s.dt).position - y_star
        d = (1 + r) ** 2 - 1
        for fams, modes in ((("command-fir", "modes"), (pair,)), (("command-fir",), ())):
            b = BasisSpec(families=fams, taps=1 if modes else 3, preview=0 if modes else 1,
                          modes=modes).build(y_star, s.dt, command=u)
            theta = BasisSolver(s.dmodel, b, weight=0.0).step(e)
            y = stage.simulate(u + b.correction(theta), s.dt).position
            ratios[r, bool(modes)] = np.max(np.abs(y - y_star)) / np.max(np.abs(e))
            if modes and r == 0.003:
                got = dict(zip(b.names, theta))
                assert got["command-fir[+0]"] == pytest.approx(-d / (1 + d), rel=0.06)
                assert got[wname] == pytest.approx(d / (1 + d), rel=0.06)
    assert ratios[0.003, True] < 0.03 and ratios[0.01, True] < 0.1
    assert ratios[0.01, True] / ratios[0.003, True] > 2.0        # second order: the residual falls with r
    assert ratios[0.003, False] > 0.3 and ratios[0.01, False] > 0.3


def test_modes_need_the_model_and_a_command():
    r = np.r_[np.zeros(10), np.linspace(0, 1e-6, 30), np.full(20, 1e-6)]
    with pytest.raises(BasisError, match="pole pairs"):
        BasisSpec(families=("modes",)).build(r, DT, command=r)
    spec = BasisSpec(families=("modes",)).for_model([-1e3 + 3e4j, -1e3 - 3e4j, -50.0])
    assert spec.names == ("mode_4.78kHz_w", "mode_4.78kHz_z")
    with pytest.raises(BasisError, match="needs the feedforward command"):
        spec.build(r, DT)
    with pytest.raises(BasisError, match="no 'modes' family"):
        BasisSpec(families=("derivatives",), modes=((1e3, 0.1),))
    with pytest.raises(BasisError, match="damping ratios in"):
        BasisSpec(families=("modes",), modes=((1e3, 1.5),))
    assert BasisSpec.from_json(spec.to_json()) == spec
