"""Adaptation within a move (ffcore.lms): the step bound, the proof's claims on the model, the friction stage.

Reference numbers: the bound from the dense lifted matrix (tests/conftest.lifted, another realisation
of G than the code's second-order sections), the closed-form coefficient of an exactly representable
correction (0.25 on u*[k] for u0 = 0.8 u*), and the proof's statements in docs/design/lms.md checked
sample by sample (the distance to that coefficient never grows).
"""

import numpy as np
import pytest

from conftest import lifted
from ffcore import ContinuousModel, LearningError, load_model
from ffcore.basis import BasisSpec
from ffcore.lms import STEP_BOUND, adapt, averaged_condition, lms_bound
from ffcore.metrics import first_applied, settling
from ffcore.plant import HARDWARE_LIKE, LINEAR, PhysicalPlant
from ffcore.session import LearningSession, SessionConfig


@pytest.fixture(scope="module")
def session():
    return LearningSession(SessionConfig(model=load_model()))


def test_bound_equals_the_dense_computation(session):
    s = session
    b = BasisSpec(families=("derivatives", "command-fir")).build(s.reference, s.dt, command=s.initial_command)
    Z = lifted(s.dmodel, s.samples) @ b.matrix
    Z /= np.linalg.norm(Z, axis=0)
    z2 = np.sum(Z * Z, axis=1)
    bound = lms_bound(b, s.dmodel)
    assert bound.zeta2 == pytest.approx(z2.max(), rel=1e-7) and bound.peak_sample == int(np.argmax(z2))
    assert bound.mu_max == pytest.approx(2 / z2.max(), rel=1e-7)
    assert bound.check(1.5) == 1.5
    with pytest.raises(LearningError, match=r"LMS step 2.5 is not below the stability bound 2 \(mu < 2 / max_k"):
        bound.check(2.5)
    with pytest.raises(LearningError, match="not below the stability bound 2"):
        bound.check(STEP_BOUND)
    with pytest.raises(LearningError, match="positive finite"):
        bound.check(0.0)


@pytest.mark.parametrize("step", [0.5, 1.9])
def test_on_the_model_the_distance_to_an_exact_correction_never_grows(session, step):
    """Plant = the model (LINEAR), u0 = 0.8 u*, y* = G u*: w = 0.25 on u*[k] makes the error zero, so the
    proof's Lyapunov function ||w_k - w||^2 is non-increasing at every sample for any step below 2, and the
    error falls (to rounding, at the larger step)."""
    s = session
    plant = PhysicalPlant(ContinuousModel.from_data(load_model()), LINEAR)
    u0 = 0.8 * s.initial_command
    b = BasisSpec(families=("command-fir",), taps=1).build(s.reference, s.dt, command=u0)
    out = adapt(plant, s.dmodel, b, initial_command=u0, reference=s.reference, target=500e-6, epsilon=1e-6,
                moves=3, step=step, record=True)
    scale = np.linalg.norm(s.dmodel.simulate(u0))       # the code's unit scaling of the function
    first = abs(out.moves[0].theta_start[0] - 0.25) * scale
    for m in out.moves:
        dist = np.abs(m.theta_trace[:, 0] - 0.25) * scale
        start = abs(m.theta_start[0] - 0.25) * scale
        steps = np.diff(np.r_[start, dist])
        assert np.all(steps <= 1e-12 * first), np.max(steps)      # rounding once it has converged
    errors = [m.max_abs_error_m for m in out.moves]
    assert errors[1] < 0.5 * errors[0] and errors[-1] < 0.1 * errors[0]
    assert out.theta[0] == pytest.approx(0.25, rel=1e-3)


def test_converges_on_the_friction_stage(session):
    """The built-in stage (friction, mismatch, delay): moves played one after the other, no batch update. The
    plain feedforward's error is about 3 um with settling at 1.69 ms; with the coefficients adapting, the first
    move already settles at the model's time, the error falls (every two moves: within a move the adaptation
    can overshoot by nanometres, the second move leaves the band by 9 nm), and the last moves settle at the
    model's time again. The model's time: G u* on the ZOH model under the one settling rule."""
    s = session
    plant = PhysicalPlant(ContinuousModel.from_data(load_model()), HARDWARE_LIKE)
    plain = plant.simulate(s.initial_command, s.dt).position
    plain_error = np.max(np.abs(plain - s.reference))
    b = BasisSpec(families=("derivatives",)).build(s.reference, s.dt)
    out = adapt(plant, s.dmodel, b, initial_command=s.initial_command, reference=s.reference, target=500e-6,
                epsilon=1e-6, moves=6, step=0.1)
    errors = [m.max_abs_error_m for m in out.moves]
    assert plain_error > 3e-6
    assert errors[-1] < 1e-6 and errors[-1] < 0.25 * plain_error
    assert all(b < a for a, b in zip(errors[1:], errors[3:]))
    model_settle = settling(s.dmodel.simulate(s.initial_command), 500e-6, 1e-6, s.dt,
                            start=first_applied(s.initial_command)).time_s
    assert 0.8e-3 < model_settle < 0.9e-3
    for m in (out.moves[0], *out.moves[-3:]):
        assert m.settle_s is not None and m.settle_s <= 1.05 * model_settle, (m.move, m.settle_s)
    # the averaged condition the proof does not cover, measured on this stage: Z^T X has eigenvalues in the
    # right half plane (X from the plain feedforward's record)
    G = s.dmodel.as_filter()
    Z = b.filtered(G)
    ev = averaged_condition(Z, b.measured_response(plain, G, Z))
    assert np.all(ev.real > 0), ev


def test_refuses_a_model_with_a_direct_feedthrough(session):
    s = session
    b = BasisSpec(families=("derivatives",)).build(s.reference, s.dt)
    g = s.dmodel.as_filter().shifted(-s.dmodel.as_filter().shift)     # the model one sample earlier

    class Feedthrough:        # the model interface adapt() uses
        dt = s.dt

        def as_filter(self):
            return g

    static = Feedthrough()
    with pytest.raises(LearningError, match="direct feedthrough"):
        adapt(PhysicalPlant(ContinuousModel.from_data(load_model()), LINEAR), static, b,
              initial_command=s.initial_command, reference=s.reference, target=500e-6, epsilon=1e-6, moves=1)


def test_on_the_held_base_the_command_rests_from_the_hold_and_holds(session):
    """hold_from: on the basis law's held base (the model's final value from the hold, the functions windowed to
    rest) the coefficients freeze from the hold sample on (the theta trace is constant there) and every move's
    command is constant from it, so the command played on after the trial keeps the trial's settling time on the
    built-in stage (counted on the held-on record by the oracles' rule); the design's command with the unwindowed
    functions (no hold_from) still moves at the trial's last sample. A hold sample outside the trial is refused."""
    from oracles import settle_index

    from ffcore.trial_update import extended

    s = session
    plant = PhysicalPlant(ContinuousModel.from_data(load_model()), HARDWARE_LIKE)
    spec = BasisSpec(families=("derivatives",))
    b = spec.build(s.reference, s.dt, window=s.basis_window)
    out = adapt(plant, s.dmodel, b, initial_command=s.basis_base, reference=s.reference, target=500e-6,
                epsilon=1e-6, moves=3, step=0.1, hold_from=s.hold_from, record=True)
    for m in out.moves:
        np.testing.assert_array_equal(m.theta_trace[s.hold_from:], np.broadcast_to(m.theta_end, m.theta_trace[
            s.hold_from:].shape))
        assert np.all(m.command[s.hold_from:] == m.command[-1])
        held = plant.simulate(extended(s.dmodel, m.command, 1e-6), s.dt, trial=m.move).position
        k = settle_index(held, 500e-6, 1e-6)
        assert m.settle_s is not None and k is not None and k * s.dt == pytest.approx(m.settle_s, abs=1e-3 * s.dt)
    free = adapt(plant, s.dmodel, spec.build(s.reference, s.dt), initial_command=s.initial_command,
                 reference=s.reference, target=500e-6, epsilon=1e-6, moves=2, step=0.1)
    assert abs(free.moves[-1].command[-1] - free.moves[-1].command[-2]) > 1e-9
    with pytest.raises(LearningError, match="hold_from must be a sample in 0.."):
        adapt(plant, s.dmodel, b, initial_command=s.basis_base, reference=s.reference, target=500e-6, epsilon=1e-6,
              moves=1, hold_from=s.samples + 1)
