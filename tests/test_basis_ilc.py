"""The basis law (ffcore.basis_ilc): against dense algebra, under measurement noise, in the session.

Reference numbers: dense least-squares and instrumental-variable solves with the lifted
lower-triangular Toeplitz matrix of the model's Markov parameters (tests/conftest.lifted: another
realisation of G than the solver's second-order sections), a closed-form one-trial answer on the
exact model, and, for the noise test, the plain least-squares estimate on the measured regressor
computed here with numpy's lstsq (the biased estimator instrumental variables replace).
"""

import json

import numpy as np
import pytest

from conftest import lifted
from ffc.reproduce import carry_over
from ffc.reproduce.report import carry_over_lines
from ffcore import ContinuousModel, LearningError, load_model
from ffcore.basis import BasisError, BasisSpec
from ffcore.basis_ilc import BasisFilter, BasisSolver, learn_basis
from ffcore.ilc import ILCOptions
from ffcore.plant import HARDWARE_LIKE, LINEAR, PhysicalPlant
from ffcore.session import LearningSession, LearningStateError, SessionConfig
from ffcore.spec import Spec

DERIV = BasisSpec(families=("derivatives",))
BOTH = BasisSpec(families=("derivatives", "command-fir"))
MISMATCH = LINEAR.with_values(dc_gain_error=0.02, mode_frequency_shift=0.03, input_delay_s=3e-6)


@pytest.fixture(scope="module")
def session():
    return LearningSession(SessionConfig(model=load_model()))


@pytest.fixture(scope="module")
def dense(session):
    return lifted(session.dmodel, session.samples)


@pytest.fixture(scope="module")
def stage():
    return PhysicalPlant(ContinuousModel.from_data(load_model()), MISMATCH)


def _trial(stage, s, **noise):
    plant = stage if not noise else PhysicalPlant(stage.model, stage.params.with_values(**noise))
    y = plant.simulate(s.initial_command, s.dt).position
    return y, y - s.reference


@pytest.mark.parametrize("weight", [0.0, 1e-3])
def test_least_squares_step_equals_the_dense_solve(session, dense, stage, weight):
    """dtheta = argmin ||e + Z d||^2 + w sum_F (s_i d_i)^2, Z = G Phi from the lifted matrix."""
    s = session
    b = BOTH.build(s.reference, s.dt, command=s.initial_command)
    _, e = _trial(stage, s)
    got = BasisSolver(s.dmodel, b, weight=weight, estimator="ls").step(e)
    Z = dense @ b.matrix
    scale = np.linalg.norm(Z, axis=0)
    ridge = np.sqrt(weight) * np.diag(b.penalised * scale)[b.penalised]      # one row per FIR function
    A = np.vstack([Z, ridge]) / scale                 # columns of unit model response: the units span 1e19
    want = np.linalg.lstsq(A, np.r_[-e, np.zeros(ridge.shape[0])], rcond=None)[0] / scale   # SVD, not QR
    np.testing.assert_allclose(got, want, rtol=1e-7)
    # the gradient it descends is Algorithm 1's G* e projected on the basis
    np.testing.assert_allclose(Z.T @ (e + Z @ want) + weight * b.penalised * scale**2 * want, 0,
                               atol=1e-9 * np.max(np.abs(Z.T @ e)))


@pytest.mark.parametrize("windowed", [False, True])
def test_instrumental_variable_step_equals_the_dense_solve(session, dense, stage, windowed):
    """With the rest window, the functions of the measured output are windowed alike (rest value y's end)."""
    s = session
    w = LearningSession(SessionConfig(model=load_model(), update_law="basis")).basis_window if windowed else None
    b = BOTH.build(s.reference, s.dt, command=s.initial_command, window=w)
    y, e = _trial(stage, s)
    got = BasisSolver(s.dmodel, b, weight=0.0, estimator="iv").step(e, output=y)
    Z = dense @ b.matrix
    Phi_y = BOTH.build(y, s.dt, command=y, window=w).matrix           # the functions of the measured output
    kinds = np.array(b.kinds)
    X = dense @ Phi_y                                         # G phi(y) for functions of y*
    X[:, kinds != "reference"] = Z[:, kinds != "reference"]   # the model's columns: Coulomb terms, taps on u*
    want = np.linalg.solve(Z.T @ X, -Z.T @ e)                # the normal form: a few digits lost to conditioning
    np.testing.assert_allclose(got, want, rtol=1e-4)


def test_instrumental_variables_are_unbiased_where_plain_least_squares_on_the_data_is_not(session, stage):
    """40 seeded trials with 50 nm measurement noise on a linear mismatched stage; one update from theta = 0.

    The estimate the noise-free trial gives is the truth. The plain least-squares estimate on the measured
    regressor X (what a data-driven tuning without instruments computes) is pulled off by the noise in X:
    the mean over seeds is many standard errors from its noise-free value (measured: up to ~130). The
    instrumental-variable estimate (instruments Z, the model's noise-free regressor) and the least squares
    through the model (regressor Z) stay within a few standard errors (measured: <= 2)."""
    s = session
    b = DERIV.build(s.reference, s.dt)
    iv = BasisSolver(s.dmodel, b, weight=0.0, estimator="iv")
    ls = BasisSolver(s.dmodel, b, weight=0.0, estimator="ls")
    y0, e0 = _trial(stage, s)
    truth = {"iv": iv.step(e0, output=y0), "ls": ls.step(e0),
             "plain": np.linalg.lstsq(b.measured_response(y0, iv.G, iv.Z), -e0, rcond=None)[0]}
    runs = {k: [] for k in truth}
    for seed in range(40):
        y, e = _trial(stage, s, noise_std_m=5e-8, noise_seed=seed)
        runs["iv"].append(iv.step(e, output=y))
        runs["ls"].append(ls.step(e))
        runs["plain"].append(np.linalg.lstsq(b.measured_response(y, iv.G, iv.Z), -e, rcond=None)[0])
    z = {}
    for k, values in runs.items():
        a = np.array(values)
        z[k] = (a.mean(axis=0) - truth[k]) / (a.std(axis=0, ddof=1) / np.sqrt(len(a)))
    assert np.max(np.abs(z["iv"])) < 4, z["iv"]
    assert np.max(np.abs(z["ls"])) < 4, z["ls"]
    assert np.max(np.abs(z["plain"])) > 20, z["plain"]


def test_one_trial_reaches_the_exact_correction_on_the_model(session):
    """Plant = the model, u0 = 0.8 u*, y* = G u*: the correction 0.25 u0 is the tap command-fir[+0] = 0.25
    (closed form), found in one trial; the error then vanishes to rounding."""
    s = session
    u0 = 0.8 * s.initial_command
    res, upd = learn_basis(lambda u, k: s.dmodel.simulate(u), s.dmodel, u0, s.reference, target=500e-6,
                           epsilon=1e-6, spec=BasisSpec(families=("command-fir",), taps=1),
                           options=ILCOptions(max_iterations=1))
    assert upd.theta[0] == pytest.approx(0.25, rel=1e-9)
    assert res.iterations[1].max_abs_error_m < 1e-9 * res.iterations[0].max_abs_error_m


def test_a_redundant_basis_is_refused_naming_the_functions(session):
    s = session
    b = BasisSpec(families=("derivatives", "fir")).build(s.reference, s.dt)
    with pytest.raises(BasisError) as err:
        BasisSolver(s.dmodel, b, weight=0.0)
    msg = str(err.value)
    assert "rank-deficient on this trial's data: fir[+1] is redundant" in msg
    assert "combination of position, velocity, acceleration" in msg and "fir[+0], fir[-1]" in msg
    BasisSolver(s.dmodel, b, weight=1e-3)          # a weight on the taps makes the same basis well posed
    zero = SessionConfig(model=load_model(), initial="zero", reference="shifted", update_law="basis",
                         basis="command-fir")
    with pytest.raises(LearningError, match=r"command-fir\[\+1\], command-fir\[\+0\], command-fir\[-1\] are zero"):
        LearningSession(zero)
    with pytest.raises(LearningError, match="taps = 2000 is more than the 1083 samples"):
        LearningSession(SessionConfig(model=load_model(), update_law="basis", basis="fir", basis_taps=2000))


def test_session_state_carries_theta_and_refuses_a_file_that_does_not_match(tmp_path):
    config = SessionConfig(model=load_model(), update_law="basis", basis="derivatives,command-fir")
    plant = PhysicalPlant(ContinuousModel.from_data(load_model()), HARDWARE_LIKE)
    path = tmp_path / "ls.json"
    for _ in range(3):
        s = LearningSession.open(config, path)
        s.finish_trial(plant.simulate(s.command, s.dt).position)
        s.save(path)
    raw = json.loads(path.read_text())
    back = LearningSession.open(config, path)
    assert raw["trial"] == 3 and back.theta.tolist() == raw["theta"]
    np.testing.assert_array_equal(back.command, s.command)
    np.testing.assert_allclose(back.command, back.initial_command + back.basis_law.basis.matrix @ back.theta,
                               rtol=0, atol=1e-18)
    bad = dict(raw, theta=[t * 1.01 for t in raw["theta"]])
    path.write_text(json.dumps(bad))
    with pytest.raises(LearningStateError, match=r"does not fit this basis law: its command is .* m from u\* \+ Phi theta.*start a new campaign"):
        LearningSession.open(config, path)
    path.write_text(json.dumps({k: v for k, v in raw.items() if k != "theta"}))
    with pytest.raises(LearningStateError, match="has no 'theta'"):
        LearningSession.open(config, path)
    other = SessionConfig(model=load_model(), update_law="basis", basis="derivatives")
    path.write_text(json.dumps(raw))
    with pytest.raises(LearningStateError, match="basis is 'derivatives,command-fir' there"):
        LearningSession.open(other, path)


@pytest.mark.parametrize("final_value", ["model", "record"])
def test_the_update_pipeline_keeps_the_basis_command_whole(dense, stage, final_value):
    """Through CommandUpdate (ffcore.trial_update) the basis law's next command is u* + Phi theta exactly, theta
    the dense least-squares solve on the record (the final value does not move its tail); a command beyond the
    drive's limits is refused and leaves theta as it was; projecting onto them is refused at configuration."""
    from ffcore.limits import LimitError, command_peaks

    config = SessionConfig(model=load_model(), update_law="basis", basis="derivatives", final_value=final_value)
    s = LearningSession(config)
    y = stage.simulate(np.concatenate([s.command, np.full(300, s.command[-1])]), s.dt).position   # held on
    b = DERIV.build(s.reference, s.dt, command=s.initial_command, window=s.basis_window)   # the session's basis
    Z = dense @ b.matrix
    scale = np.linalg.norm(Z, axis=0)
    want = np.linalg.lstsq(Z / scale, -(y[:s.samples] - s.reference), rcond=None)[0] / scale   # SVD, not QR
    s.finish_trial(y)
    np.testing.assert_allclose(s.theta, want, rtol=1e-7)
    np.testing.assert_array_equal(s.command, s.initial_command + b.correction(s.theta))
    assert s.last_update.final_source == "basis"
    # a limit between the design's peak and the update's refuses the update, not the design
    p0, p1 = command_peaks(s.initial_command, s.dt), command_peaks(s.command, s.dt)
    name, field = next((n, f) for n, f in (("u_max_m", "max_abs_m"), ("du_max_m_s", "max_slew_m_s"),
                                           ("d2u_max_m_s2", "max_accel_m_s2")) if getattr(p1, f) > getattr(p0, f))
    tight = SessionConfig(model=load_model(), update_law="basis", basis="derivatives",
                          **{name: 0.5 * (getattr(p0, field) + getattr(p1, field))})
    t = LearningSession(tight)
    with pytest.raises(LimitError, match="beyond the drive's limits"):
        t.finish_trial(y)
    assert not np.any(t.theta) and len(t.basis_law.history) == 1      # the refused update left theta at 0
    with pytest.raises(LearningError, match="a projected command leaves the basis law's u\\* \\+ Phi theta"):
        LearningSession(SessionConfig(model=load_model(), update_law="basis", u_max_m=1e-3, limits="project"))


def test_filter_file_round_trip_and_checks(tmp_path, session):
    f = BasisFilter(spec=DERIV, names=DERIV.names, theta=tuple(range(len(DERIV.names))), sample_rate_hz=100e3,
                    learned_on={"initial": "aci", "reference": "model"})
    f.save(tmp_path / "f.json")
    g = BasisFilter.load(tmp_path / "f.json")
    assert g == f
    with pytest.raises(BasisError, match="learned at 100000 Hz; this trial runs at 200000 Hz"):
        g.correction(session.reference, 5e-6)
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(BasisError, match="cannot be read"):
        BasisFilter.load(tmp_path / "bad.json")


def test_carry_over_on_short_moves(paper_model):
    """A 200 um move learned, a 100 um move and a 200 um half-sine applied without trials: the learned
    filter's first trials settle faster than the plain feedforward's, and every row's target flag is what
    the definition says (settled by 1.05 x the model-based settling time)."""
    spec = Spec(length_m=200e-6)
    res = carry_over.run(spec, load_model(), paper_model, HARDWARE_LIKE, progress=lambda _m: None,
                         plants={"default": HARDWARE_LIKE}, moves=((100e-6, "trapezoid"), (200e-6, "halfsine")))
    rows = {(r.length_m, r.profile, r.method): r for r in res.moves}
    for (L, prof, m), r in rows.items():
        assert r.target_met == (r.settle_s is not None and r.settle_s <= 1.05 * r.model_settle_s + 1e-8)
        assert (r.why == "") == r.target_met
    for L, prof in ((100e-6, "trapezoid"), (200e-6, "halfsine")):
        plain = rows[(L, prof, carry_over.PLAIN)]
        for name in carry_over.BASES:
            mine = rows[(L, prof, name)]
            assert mine.settle_s is not None and (plain.settle_s is None or mine.settle_s < plain.settle_s)
            assert mine.max_error_after_m < plain.max_error_after_m
    learnt = {r.method: r for r in res.learning}
    assert set(learnt) == {*carry_over.BASES, *carry_over.ILC_LAWS}
    text = "\n".join(carry_over_lines(res.to_json()))
    assert "### Stage: default" in text and "| 100 um trapezoid |" in text


def _campaign(plant, s, basis, step, trials=8):
    """Error norms [m] of `trials` updates from theta = 0 on the session's base command (its first trial too)."""
    th, norms = np.zeros(basis.size), []
    for k in range(trials + 1):
        y = plant.simulate(s.initial_command + basis.matrix @ th, s.dt, trial=k).position
        norms.append(float(np.linalg.norm(y - s.reference)))
        th = th + step(y - s.reference, y)
    return np.array(norms)


@pytest.mark.parametrize("stage_name", ["friction x2", "1-sample delay"])
def test_instrumental_variables_with_command_taps_fall_like_least_squares(stage_name, paper_model):
    """IV with derivatives + command taps on the friction x2 and the one-sample-delay stages, 8 trials: the
    error norm never grows by more than 5 % from a trial to the next and ends within 10 % of least squares'.
    The reference: the same campaign with the data's columns for the taps too (phi(y), the IV regressor before
    the taps took the model's columns), solved here by numpy (Z^T X d = -Z^T e, Z = G Phi by ffcore's
    filter, the data's X by the commutation of test_basis.py): it grows by more than 1.5x at some trial on both
    stages (measured, 1083-sample trial: friction x2 1.98 -> 4.10 um at trial 7; the delay stage 71 um -> 1.3e5
    um). With the model's columns (measured): friction x2 62.3 -> 3.38 um, at most +1.1 % once; the delay stage
    71.4 -> 3.12 um, at most +2.7 % once; least squares 3.36 and 3.37 um."""
    from ffc.reproduce.learning_comparison import mismatched_plants

    s = LearningSession(SessionConfig(model=load_model(), update_law="basis", basis="derivatives,command-fir"))
    plant = PhysicalPlant(paper_model, mismatched_plants(HARDWARE_LIKE, dt=s.dt)[stage_name])
    b = s.basis_law.basis
    iv = BasisSolver(s.dmodel, b, weight=0.0, estimator="iv")
    ls = BasisSolver(s.dmodel, b, weight=0.0, estimator="ls")
    got = _campaign(plant, s, b, lambda e, y: iv.step(e, output=y))
    want = _campaign(plant, s, b, lambda e, y: ls.step(e))
    assert np.all(got[1:] <= 1.05 * got[:-1]), got
    assert got[-1] <= 1.1 * want[-1] and got[-1] < 0.1 * got[0], (got, want)
    Z = iv.Z

    def data_jacobian(e, y):
        X = b.measured_response(y, iv.G, Z)            # phi(y) for the taps on u*: the plant's data
        return np.linalg.solve(Z.T @ X, -Z.T @ e)

    old = _campaign(plant, s, b, data_jacobian)
    assert np.max(old[1:] / old[:-1]) > 1.5, old


def test_a_campaign_on_two_moves_steps_by_the_stacked_dense_solve(paper_model):
    """ffcore.basis_campaign on the 500 um and 200 um trapezoids (the basis law's held bases and windows) on the
    linear mismatched stage: round 1's theta is argmin ||[e_500; e_200] + [T_500 Phi_500; T_200 Phi_200] theta||
    with each T the lifted lower-triangular matrix of the model's Markov parameters (conftest.lifted, not the
    solver's sections), solved by numpy's SVD least squares; with one move it is the basis law's own step."""
    from ffcore.basis_campaign import TrainingMove, campaign_solver, learn_on_moves

    plant = PhysicalPlant(paper_model, MISMATCH)
    sessions = [LearningSession(SessionConfig(model=load_model(), update_law="basis", length_m=L))
                for L in (500e-6, 200e-6)]
    moves = [TrainingMove(label=f"{s.config.length_m:g}", command=s.basis_base, reference=s.reference,
                          target_m=s.config.length_m, window=s.basis_window) for s in sessions]
    out = learn_on_moves(lambda u, k, i: plant.simulate(u, 1e-5, trial=k).position, sessions[0].dmodel, moves,
                         epsilon=1e-6, spec=DERIV, rounds=1)
    assert [len(r) for r in out.rounds] == [2, 2] and not np.any(out.thetas[0])
    Z, e = [], []
    for s in sessions:
        b = DERIV.build(s.reference, s.dt, command=s.basis_base, window=s.basis_window)
        Z.append(lifted(s.dmodel, s.samples) @ b.matrix)
        e.append(plant.simulate(s.basis_base, s.dt).position - s.reference)
    Z = np.vstack(Z)
    scale = np.linalg.norm(Z, axis=0)
    want = np.linalg.lstsq(Z / scale, -np.concatenate(e), rcond=None)[0] / scale
    np.testing.assert_allclose(out.thetas[1], want, rtol=1e-7)
    one = learn_on_moves(lambda u, k, i: plant.simulate(u, 1e-5, trial=k).position, sessions[0].dmodel, moves[:1],
                         epsilon=1e-6, spec=DERIV, rounds=1)
    s = sessions[0]
    solo = BasisSolver(s.dmodel, DERIV.build(s.reference, s.dt, command=s.basis_base, window=s.basis_window),
                       weight=0.0).step(e[0])
    np.testing.assert_allclose(one.thetas[1], solo, rtol=1e-12)
    with pytest.raises(LearningError, match="at least one training move"):
        learn_on_moves(lambda u, k, i: u, s.dmodel, [], epsilon=1e-6, rounds=1)
    # the least squares prepared once (ffc reproduce plays a campaign on several stages): the same campaign,
    # refused for other moves
    prepared = campaign_solver(sessions[0].dmodel, moves, spec=DERIV)
    again = learn_on_moves(lambda u, k, i: plant.simulate(u, 1e-5, trial=k).position, sessions[0].dmodel, moves,
                           epsilon=1e-6, spec=DERIV, rounds=1, solver=prepared)
    for a, b in zip(again.thetas, out.thetas):
        np.testing.assert_array_equal(a, b)
    assert again.rounds == out.rounds
    with pytest.raises(LearningError, match="prepared for 2 moves"):
        learn_on_moves(lambda u, k, i: u, s.dmodel, moves[:1], epsilon=1e-6, rounds=1, solver=prepared)


def test_the_held_base_command_is_the_dense_least_squares_change(session, dense):
    """ffcore.trial_update.held_command on the paper's move: the tail from the hold is target / G(1) exactly, and
    the change before it is the dense solution of min ||T (d0 + P v)||^2 + w ||v||^2 (T the lifted model matrix,
    conftest.lifted; P the samples before the hold; d0 the tail change rescaling the move), by numpy's normal
    equations: the model's output of the two changes agree to 1e-3 of the naive tail change's (0.98 um), and
    what is left on the model's output is below 0.05 um (measured: 0.027 um)."""
    from ffcore.spec import HELD_COMMAND_WEIGHT
    from ffcore.trial_update import held_command, tail_change

    s, T = session, dense
    k, u, ref = s.hold_from, s.design_command, s.reference
    c = 500e-6 / s.dmodel.dc_gain
    got = held_command(s.dmodel, u, ref, hold_from=k, target=500e-6)
    assert np.all(got.command[k:] == c) and got.final_value_m == c
    d0 = tail_change(u, ref / ref[-1], k, c)
    A = T[:, :k]
    v = np.linalg.solve(A.T @ A + HELD_COMMAND_WEIGHT * np.eye(k), -A.T @ (T @ d0))
    want = T @ (d0 + np.r_[v, np.zeros(u.size - k)])
    naive = np.max(np.abs(T @ d0))
    assert naive > 0.9e-6                                                    # why the samples before move
    assert np.max(np.abs(T @ (got.command - u) - want)) < 1e-3 * naive
    assert got.output_change_m < 0.05e-6 and abs(got.output_change_m - np.max(np.abs(want))) < 1e-3 * naive
