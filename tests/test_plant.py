import re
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


#: every bounded parameter at its bound (refused where the bound is strict) and just past it
STRICT = {"stribeck_velocity_m_s": 0.0, "stick_velocity_m_s": 0.0, "servo_stiffness_n_m": 0.0,
          "servo_bandwidth_hz": 0.0, "servo_damping": 0.0, "mode_frequency_shift": -1.0, "mode_damping_scale": 0.0,
          "dc_gain_error": -1.0, "substep_s": 0.0}


@pytest.mark.parametrize("name", sorted(STRICT))
def test_every_strict_bound_refuses_the_bound_itself_and_names_it(name):
    bound = STRICT[name]
    expected = "> 0" if bound == 0.0 else "> -1"
    for value in (bound, bound - 0.5):
        with pytest.raises(ModelError, match=re.escape(f"plant parameter {name} = {value!r} is invalid; expected a "
                                                       f"finite number {expected}")):
            LINEAR.with_values(**{name: value})


@pytest.mark.parametrize("name, value", [("servo_stiffness_n_m", 0.5), ("servo_bandwidth_hz", 0.5),
                                         ("mode_frequency_shift", -0.5), ("dc_gain_error", -0.5)])
def test_values_inside_the_bounds_are_taken(name, value):
    assert getattr(LINEAR.with_values(**{name: value}), name) == value


@pytest.mark.parametrize("value", [float("inf"), True, "1.0", None])
def test_a_parameter_must_be_a_finite_number(value):
    """A string (as from a hand-edited JSON file) or None is named as the other bad values are, not a TypeError."""
    with pytest.raises(ModelError, match=re.escape(f"plant parameter coulomb_n = {value!r} is invalid")):
        LINEAR.with_values(coulomb_n=value)


@pytest.mark.parametrize("seed", [-1, True, 1.5])
def test_noise_seed_must_be_a_whole_number_at_least_zero(seed):
    with pytest.raises(ModelError, match=re.escape(f"plant parameter noise_seed = {seed!r} is invalid; expected an "
                                                   "integer >= 0")):
        LINEAR.with_values(noise_seed=seed)


def test_measure_is_the_documented_noise_stream_then_the_quantizer(paper_model):
    """The encoder reading written out from the docstrings: y + default_rng([noise_seed, trial]).normal(0, std),
    rounded to whole quanta; the caller's array is left alone, a scalar is read as one sample."""
    std, q, seed = 3e-9, 1e-8, 11
    pl = PhysicalPlant(paper_model, LINEAR.with_values(noise_std_m=std, quantization_m=q, noise_seed=seed))
    y = np.linspace(0.0, 5e-7, 40)
    before = y.copy()
    for trial in (0, 3):
        noisy = y + np.random.default_rng([seed, trial]).normal(0.0, std, y.size)
        np.testing.assert_array_equal(pl.measure(y, trial), q * np.round(noisy / q))
    np.testing.assert_array_equal(y, before)
    own = np.random.default_rng(5)
    np.testing.assert_array_equal(pl.measure(y, rng=np.random.default_rng(5)),
                                  q * np.round((y + own.normal(0.0, std, y.size)) / q))
    np.testing.assert_array_equal(pl.noise_generator().normal(size=3), np.random.default_rng([seed, 0]).normal(size=3))
    u = np.full(30, 1e-6)
    np.testing.assert_array_equal(pl.simulate(u, 1e-5).position, pl.simulate(u, 1e-5, trial=0).position)  # default
    rec = pl.simulate(u, 1e-5, trial=3)           # simulate reads its true positions the same way
    np.testing.assert_array_equal(rec.position, q * np.round((rec.true_position + np.random.default_rng(
        [seed, 3]).normal(0.0, std, u.size)) / q))
    np.testing.assert_array_equal(pl.measure(y.astype(np.float32), 0), pl.measure(y.astype(np.float32).astype(float), 0))
    assert pl.measure(2.5e-8 + 1e-12, 0).shape == (1,)
    exact = PhysicalPlant(paper_model, LINEAR)                   # no noise, no quantizer: the true position
    np.testing.assert_array_equal(exact.measure(y), y)
    assert exact.measure(y) is not y
    coarse = PhysicalPlant(paper_model, LINEAR.with_values(quantization_m=2.0, noise_std_m=1.5, noise_seed=seed))
    ref = 2.0 * np.round((y + np.random.default_rng([seed, 0]).normal(0.0, 1.5, y.size)) / 2.0)
    np.testing.assert_array_equal(coarse.measure(y), ref)         # quanta and noise above 1 m are still applied


def test_simulate_takes_any_real_command_and_short_records(paper_model):
    """A float32 command is its float64 values; one sample gives a one-sample record (the output at t = 0, before
    the command acts: rest), none an empty one; a 2-D command is refused naming its shape."""
    pl = PhysicalPlant(paper_model, LINEAR)
    u32 = np.linspace(0.0, 1e-4, 50, dtype=np.float32)
    a, b = pl.simulate(u32, 1e-5), pl.simulate(u32.astype(np.float64), 1e-5)
    np.testing.assert_array_equal(a.position, b.position)
    one = pl.simulate(np.array([1e-4]), 1e-5)
    assert [getattr(one, f).tolist() for f in ("position", "true_position", "velocity")] == [[0.0]] * 3
    none = pl.simulate(np.array([]), 1e-5)
    assert [getattr(none, f).shape for f in ("position", "true_position", "velocity")] == [(0,)] * 3
    with pytest.raises(SimulationError, match=re.escape("command must be 1-D, got shape (2, 3)")):
        pl.simulate(np.zeros((2, 3)), 1e-5)


def test_a_record_longer_than_the_clock_is_refused_before_it_runs(paper_model):
    """Two samples of 3000 s pass the clock's range (5368.7 s) together, not alone: refused at t = 0, before the
    first sample is simulated."""
    with pytest.raises(SimulationError, match=r"past its range of 5368\.7\d* s .* at t = 0\.0 s"):
        PhysicalPlant(paper_model, LINEAR).simulate(np.zeros(2), 3000.0)


@pytest.mark.parametrize("dt", [-1e-5, 0.0, float("inf")])
def test_simulate_refuses_a_sample_period_that_is_not_a_positive_time(paper_model, dt):
    with pytest.raises(SimulationError, match=re.escape(f"duration must be a positive finite number [s], got {dt!r}")):
        PhysicalPlant(paper_model, LINEAR).simulate(np.zeros(3), dt)


def test_one_quantum_is_the_shortest_step(paper_model):
    """The clock's quantum is substep_s / 2^30 (the range message says so): one of them is a step, less is not."""
    q = LINEAR.substep_s / 2**30
    st = PhysicalPlant(paper_model, LINEAR).start()
    st.advance(0.0, q)
    assert st.t == q
    with pytest.raises(SimulationError, match="shorter than the plant's time quantum"):
        st.advance(0.0, 0.4 * q)


def _pair_near(model, f_hz):
    p = model.poles[model.poles.imag > 0]
    k = int(np.argmin(np.abs(np.abs(p) / (2 * np.pi) - f_hz)))
    return abs(p[k]) / (2 * np.pi), -p[k].real / abs(p[k]), np.delete(p, k)


@pytest.mark.parametrize("shift, scale, mode_hz", [(0.05, 1.0, 6944.0), (0.0, 3.0, 6944.0), (-0.1, 0.5, 11458.0)])
def test_the_mismatched_mode_moves_as_its_parameters_say(paper_model, shift, scale, mode_hz):
    """The plant's mode nearest mode_hz has Table I's natural frequency times (1 + shift) and its damping ratio
    times scale; every other pole stays, and the DC gain is the model's times (1 + dc_gain_error)."""
    pl = PhysicalPlant(paper_model, LINEAR.with_values(mode_frequency_shift=shift, mode_damping_scale=scale,
                                                       dc_gain_error=0.02), mode_hz=mode_hz)
    f0, z0, rest0 = _pair_near(paper_model, mode_hz)
    assert f0 == pytest.approx(mode_hz, rel=2e-4)                  # Table I: 6.944 kHz / 1.82 %, 11.458 kHz / 0.35 %
    f1, z1, rest1 = _pair_near(pl.mismatched, f0 * (1 + shift))
    assert f1 == pytest.approx(f0 * (1 + shift), rel=1e-12) and z1 == pytest.approx(z0 * scale, rel=1e-12)
    np.testing.assert_allclose(np.sort_complex(rest1), np.sort_complex(rest0), rtol=1e-14)
    assert pl.mismatched.dc_gain == pytest.approx(paper_model.dc_gain * 1.02, rel=1e-12)


def test_a_damping_scale_that_overdamps_the_mode_is_refused(paper_model):
    with pytest.raises(ModelError, match=re.escape("mode_damping_scale = 60.0 makes the mode's damping ratio 1.09 >= 1; "
                                                   "expected an underdamped mode")):
        PhysicalPlant(paper_model, LINEAR.with_values(mode_damping_scale=60.0))


def test_the_friction_sub_step_bound_is_courant_one(paper_model):
    """substep_s * slope / mass <= 1 is taken, above 1 refused: the bound sits between 0.9 and 1.5 of it (the
    courant number is proportional to substep_s; read once from the refusal of a sub-step far too long)."""
    with pytest.raises(ModelError) as exc:
        PhysicalPlant(paper_model, HARDWARE_LIKE.with_values(substep_s=1e-4))
    courant = float(re.search(r"here ([0-9.e+-]+)\)", str(exc.value)).group(1)) / 1e-4   # per second of substep
    PhysicalPlant(paper_model, HARDWARE_LIKE.with_values(substep_s=0.9 / courant))
    with pytest.raises(ModelError, match="needs substep_s \\* slope / mass <= 1"):
        PhysicalPlant(paper_model, HARDWARE_LIKE.with_values(substep_s=1.5 / courant))


def test_identified_model_keeps_the_measurement_and_parameters_round_trip_through_json():
    p = HARDWARE_LIKE.with_values(noise_std_m=2e-9, quantization_m=5e-9, noise_seed=4)
    lin = p.identified_model()
    assert (lin.noise_std_m, lin.quantization_m, lin.noise_seed) == (2e-9, 5e-9, 4)
    assert lin.coulomb_n == lin.stribeck_n == lin.viscous_n_s_m == lin.input_delay_s == 0.0
    assert type(p)(**p.to_json()) == p


def test_plant_state_refuses_bad_steps_naming_the_value(paper_model):
    st = PhysicalPlant(paper_model, LINEAR).start()
    for duration in (-1e-5, 0.0, float("inf")):
        with pytest.raises(SimulationError, match=re.escape(f"duration must be a positive finite number [s], got "
                                                            f"{duration!r}")):
            st.advance(0.0, duration)
    st.advance(0.0, 1e-5)
    with pytest.raises(SimulationError, match=re.escape("command must be finite, got nan")):
        st.advance(float("nan"), 1e-5)     # the same duration as the step before (its quanta kept)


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
