import numpy as np
import pytest

from ffcore import ContinuousModel, ModelError, SimulationError, design, make_profile
from ffcore.metrics import settling
from ffcore.plant import HARDWARE_LIKE, LINEAR, PhysicalPlant

from conftest import A_300G


@pytest.fixture(scope="module")
def aci_command(d100):
    p = make_profile("trapezoid", 500e-6, 2.0, A_300G)
    return design("aci", d100, p, epsilon=1e-6, horizon_s=10e-3).command


def test_linear_plant_is_the_model(paper_model, d100, aci_command):
    r = PhysicalPlant(paper_model, LINEAR).simulate(aci_command, d100.dt)
    np.testing.assert_allclose(r.position, d100.simulate(aci_command), atol=1e-15)


def test_exact_for_any_step_split(paper_model, d100, aci_command):
    """The same input signal gives the same output whatever the caller's steps (friction on)."""
    pl = PhysicalPlant(paper_model, HARDWARE_LIKE)
    ref = pl.simulate(aci_command[:300], d100.dt).true_position
    st = pl.start()
    out = []
    rng = np.random.default_rng(3)
    for uk in aci_command[:300]:
        out.append(st.position)
        cuts = np.sort(rng.uniform(0, d100.dt, 2))
        for a, b in zip(np.r_[0.0, cuts], np.r_[cuts, d100.dt]):
            if b - a > 1e-12:
                st.advance(uk, b - a)
    np.testing.assert_allclose(out, ref, atol=1e-12)


def test_snapshot_restore_reproduces_the_future(paper_model, d100, aci_command):
    pl = PhysicalPlant(paper_model, HARDWARE_LIKE)
    st = pl.start()
    for uk in aci_command[:50]:
        st.advance(uk, d100.dt)
    snap = st.snapshot()
    a = []
    for uk in aci_command[50:120]:
        st.advance(uk, d100.dt); a.append(st.position)
    st2 = pl.start()
    st2.restore(snap)
    b = []
    for uk in aci_command[50:120]:
        st2.advance(uk, d100.dt); b.append(st2.position)
    assert a == b


def test_hardware_like_lags_near_the_end_and_does_not_settle_early(paper_model, d100, aci_command):
    # issue 3: with the defaults the inverse's command lags near the end of the move (Fig. 11)
    # and does not settle within 1 um before 1.2 ms, while the model settles at 0.86 ms
    model_y = d100.simulate(aci_command)
    plant_y = PhysicalPlant(paper_model, HARDWARE_LIKE).simulate(aci_command, d100.dt).position
    s = settling(plant_y, 500e-6, 1e-6, d100.dt)
    assert s.time_s is None or s.time_s > 1.2e-3
    assert settling(model_y, 500e-6, 1e-6, d100.dt).time_s <= 0.88e-3
    near_end = slice(80, 100)  # 0.80-1.00 ms, around 490-500 um
    assert np.mean(plant_y[near_end] - model_y[near_end]) < -0.5e-6


def test_friction_lag_scales_with_coulomb_over_stiffness(paper_model):
    """A slow constant-velocity move lags by about F_c / k (the servo's static stiffness)."""
    dt = 1e-5
    u = np.minimum(np.arange(4000) * dt * 0.05, 1e-3)  # 50 mm/s ramp to 1 mm
    for fc in (2.0, 8.0):
        pl = PhysicalPlant(paper_model, LINEAR.with_values(coulomb_n=fc, servo_stiffness_n_m=2e6))
        lin = PhysicalPlant(paper_model, LINEAR).simulate(u, dt).position
        y = pl.simulate(u, dt).position
        lag = np.mean((lin - y)[1000:1900])
        assert lag == pytest.approx(fc / 2e6, rel=0.05)


def test_measurement_noise_and_quantization_are_deterministic(paper_model, d100, aci_command):
    p = LINEAR.with_values(noise_std_m=1e-8, noise_seed=7, quantization_m=1e-8)
    pl = PhysicalPlant(paper_model, p)
    a = pl.simulate(aci_command, d100.dt, trial=1).position
    b = pl.simulate(aci_command, d100.dt, trial=1).position
    c = pl.simulate(aci_command, d100.dt, trial=2).position
    np.testing.assert_array_equal(a, b)
    assert np.any(a != c)
    assert np.allclose(a / 1e-8, np.round(a / 1e-8))


@pytest.mark.parametrize("name, value", [("coulomb_n", -1.0), ("servo_stiffness_n_m", 0.0),
                                         ("input_delay_s", float("nan")), ("mode_damping_scale", -2.0)])
def test_bad_parameters_are_named(name, value):
    with pytest.raises(ModelError, match=f"{name} = {value!r}"):
        LINEAR.with_values(**{name: value})


def test_unknown_parameter_lists_valid_names():
    with pytest.raises(ModelError, match="valid names: .*coulomb_n"):
        LINEAR.with_values(colomb_n=1.0)


def test_substep_too_long_for_friction_is_refused(paper_model):
    with pytest.raises(ModelError, match="substep_s"):
        PhysicalPlant(paper_model, HARDWARE_LIKE.with_values(substep_s=1e-4))


def test_nan_command_is_refused(paper_model):
    with pytest.raises(SimulationError, match="non-finite value nan at sample 2"):
        PhysicalPlant(paper_model, LINEAR).simulate(np.array([0.0, 1.0, np.nan]), 1e-5)


def test_mode_mismatch_on_a_model_without_a_pole_pair_is_refused():
    real_only = ContinuousModel.from_zpk([-1000.0, -5000.0], [], 5e6)
    with pytest.raises(ModelError, match="has none; set them to 0 and 1"):
        PhysicalPlant(real_only, HARDWARE_LIKE)
    PhysicalPlant(real_only, LINEAR.with_values(coulomb_n=1.0))  # friction alone is fine
