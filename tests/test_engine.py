"""The plant engine: the compiled C against its pure-Python twin, and how it is built and loaded.

The reference for every record is ffcore.engine.oracle, an independent
transcription of plant_engine.c in Python; the two must give the same doubles
(not merely close ones) on the paper's stage, on seeded random parameters and
models, for any split of time and across snapshots. The transitions both use are
checked against scipy (expm of the augmented friction matrix, numpy's exp of the
modal poles), a different method.
"""

import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla

from ffcore import ContinuousModel, design, make_profile
from ffcore.ccompiler import find_c_compiler
from ffcore.engine.build import build_library, library_path
from ffcore.engine.cgen import engine_sources
from ffcore.engine.common import TICKS
from ffcore.errors import CompilerError, FFCoreError, SimulationError
from ffcore.plant import HARDWARE_LIKE, LINEAR, PhysicalPlant

from conftest import A_300G
from oracles import LOUD_GAIN, LOUD_POLES, loud_dlsim, loud_step

ROOT = Path(__file__).resolve().parent.parent

try:
    find_c_compiler()
    HAVE_CC = True
except CompilerError:
    HAVE_CC = False
needs_cc = pytest.mark.skipif(not HAVE_CC, reason="needs a C compiler for the compiled engine")

SMALL = ContinuousModel.from_zpk([complex(-3000, 20000), complex(-3000, -20000), -15000.0], [40000.0], 1.0)


@pytest.fixture(scope="module")
def aci_command(d100):
    p = make_profile("trapezoid", 500e-6, 2.0, A_300G)
    return design("aci", d100, p, epsilon=1e-6, horizon_s=10e-3).command


def both(model, params, u, dt, trial=0):
    rec = {e: PhysicalPlant(model, params, engine=e).simulate(u, dt, trial=trial) for e in ("c", "python")}
    return rec["c"], rec["python"]


def assert_same_record(a, b):
    for name in ("position", "true_position", "velocity"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def random_params(rng):
    """Anything PlantParams accepts, with the sub-step shortened where the friction slope needs it."""
    p = LINEAR.with_values(
        coulomb_n=float(rng.uniform(0, 12) * (rng.random() < 0.8)),
        stribeck_n=float(rng.uniform(0, 4) * (rng.random() < 0.6)),
        stribeck_velocity_m_s=float(10 ** rng.uniform(-4, -2)),
        viscous_n_s_m=float(rng.uniform(0, 300) * (rng.random() < 0.5)),
        stick_velocity_m_s=float(10 ** rng.uniform(-4.5, -3)),
        servo_stiffness_n_m=float(10 ** rng.uniform(5.5, 7)),
        servo_bandwidth_hz=float(rng.uniform(100, 800)),
        servo_damping=float(rng.uniform(0.2, 1.5)),
        mode_frequency_shift=float(rng.uniform(-0.05, 0.05)),
        mode_damping_scale=float(rng.uniform(0.5, 3)),
        dc_gain_error=float(rng.uniform(-0.01, 0.01)),
        input_delay_s=float(rng.uniform(0, 3e-5) * (rng.random() < 0.7)),
        quantization_m=float(10 ** rng.uniform(-9, -7) * (rng.random() < 0.4)),
        noise_std_m=float(10 ** rng.uniform(-9, -7) * (rng.random() < 0.4)),
        noise_seed=int(rng.integers(0, 2**31)),
        substep_s=float(rng.choice([1.25e-6, rng.uniform(3e-7, 2e-6)])))
    mass = p.servo_stiffness_n_m / (2 * np.pi * p.servo_bandwidth_hz) ** 2
    slope = (p.coulomb_n + p.stribeck_n) / p.stick_velocity_m_s + p.viscous_n_s_m
    return p.with_values(substep_s=min(p.substep_s, 0.9 * mass / slope)) if slope > 0 else p


# --------------------------------------------------------------------------- the same doubles
@needs_cc
@pytest.mark.parametrize("params", [
    HARDWARE_LIKE, LINEAR, HARDWARE_LIKE.with_values(noise_std_m=2e-8, noise_seed=5, quantization_m=5e-9),
    HARDWARE_LIKE.with_values(input_delay_s=1e-5, viscous_n_s_m=50.0), HARDWARE_LIKE.with_values(input_delay_s=0.0),
], ids=["hardware-like", "linear", "noise-quantization", "one-sample-delay", "no-delay"])
def test_compiled_equals_pure_python_on_the_paper_stage(paper_model, d100, aci_command, params):
    c, py = both(paper_model, params, aci_command, d100.dt, trial=3)
    assert_same_record(c, py)
    assert np.ptp(c.position) > 400e-6  # the stage moves


@needs_cc
def test_compiled_equals_pure_python_on_random_parameters_and_models(paper_model):
    rng = np.random.default_rng(20260417)
    for case in range(10):
        params = random_params(rng)
        model = SMALL if case % 3 == 2 else paper_model
        if model is SMALL:
            params = params.with_values(mode_frequency_shift=0.0, mode_damping_scale=1.0)
        dt = float(rng.choice([1e-5, 5e-6, 2e-5, 7.3e-6]))
        n = 120
        u = np.cumsum(rng.normal(0, 2e-6, n)) + np.where(np.arange(n) > 10, 1e-4, 0.0)
        c, py = both(model, params, u, dt, trial=int(rng.integers(0, 5)))
        assert_same_record(c, py)


@needs_cc
@pytest.mark.parametrize("params", [HARDWARE_LIKE, LINEAR], ids=["friction", "linear"])
def test_any_split_of_time_gives_the_same_doubles_on_both(paper_model, d100, aci_command, params):
    """Random cuts inside every sample: both backends agree exactly, and with the unsplit record to rounding
    (without friction too: each cut is a step duration of its own, hundreds of them in the step cache)."""
    u = aci_command[:250]
    out = {}
    for engine in ("c", "python"):
        pl = PhysicalPlant(paper_model, params, engine=engine)
        st, y, rng = pl.start(), [], np.random.default_rng(3)
        for uk in u:
            y.append(st.position)
            cuts = np.sort(rng.uniform(0, d100.dt, 3))
            for a, b in zip(np.r_[0.0, cuts], np.r_[cuts, d100.dt]):
                if b - a > 1e-12:
                    st.advance(float(uk), float(b - a))
        out[engine] = np.array(y)
    np.testing.assert_array_equal(out["c"], out["python"])
    whole = PhysicalPlant(paper_model, params, engine="python").simulate(u, d100.dt).true_position
    assert np.max(np.abs(out["c"] - whole)) < 1e-13  # other steps, other roundings (measured 6e-15 m)


@needs_cc
def test_step_by_step_equals_the_whole_record(paper_model, d100, aci_command):
    u = aci_command[:200]
    for engine in ("c", "python"):
        pl = PhysicalPlant(paper_model, HARDWARE_LIKE, engine=engine)
        st, y, v = pl.start(), [], []
        for uk in u:
            y.append(st.position)
            v.append(st.velocity)
            st.advance(float(uk), d100.dt)
        rec = pl.simulate(u, d100.dt)
        np.testing.assert_array_equal(y, rec.true_position)
        np.testing.assert_array_equal(v, rec.velocity)
        assert st.t == pytest.approx(u.size * d100.dt, rel=1e-15)


@needs_cc
@pytest.mark.parametrize("first, second", [("c", "python"), ("python", "c"), ("c", "c")])
def test_snapshots_are_plain_data_and_restore_across_backends(paper_model, d100, aci_command, first, second):
    params = HARDWARE_LIKE.with_values(input_delay_s=2.5e-5)  # several commands waiting in the delay queue
    a = PhysicalPlant(paper_model, params, engine=first).start()
    for uk in aci_command[:60]:
        a.advance(float(uk), d100.dt)
    snap = a.snapshot()
    assert len(snap["pending"]) >= 2
    text = json.dumps(snap)  # plain data
    b = PhysicalPlant(paper_model, params, engine=second).start()
    b.restore(json.loads(text))
    assert b.snapshot() == snap
    ya, yb = [], []
    for uk in aci_command[60:150]:
        a.advance(float(uk), d100.dt)
        b.advance(float(uk), d100.dt)
        ya.append((a.position, a.velocity))
        yb.append((b.position, b.velocity))
    assert ya == yb


def assert_friction_transition_is_scipys(om, tau, phi, gam):
    """phi, gam of the friction path over tau against scipy's expm of the augmented matrix [[af, bf], 0] tau."""
    M = np.zeros((3, 3))
    M[:2, :2] = np.array(om.af) * tau
    M[:2, 2] = np.array(om.bf) * tau
    E = sla.expm(M)
    np.testing.assert_allclose(phi, E[:2, :2].ravel(), rtol=1e-13, atol=1e-16)
    np.testing.assert_allclose(gam, E[:2, 2], rtol=1e-12, atol=0)


def test_transitions_match_scipy(paper_model):
    """The engine's exact steps (Taylor expm, exp(lam tau)) against scipy's expm and numpy's exp."""
    pl = PhysicalPlant(paper_model, HARDWARE_LIKE, engine="python")
    om = pl._oracle
    for ticks in (1, 12345, TICKS // 5, TICKS, 8 * TICKS, 100 * TICKS):
        tau = ticks * om.quantum
        e_re, e_im, g_re, g_im, phi, gam = om.step(ticks)
        lam, b = pl._lam, pl._b
        np.testing.assert_allclose(np.array(e_re) + 1j * np.array(e_im), np.exp(lam * tau), rtol=1e-14, atol=0)
        g_ref = (np.exp(lam * tau) - 1) / lam * b
        np.testing.assert_allclose(np.array(g_re) + 1j * np.array(g_im), g_ref, rtol=1e-12,
                                   atol=1e-16 * np.abs(b).max() * tau)
        assert_friction_transition_is_scipys(om, tau, phi, gam)


# --------------------------------------------------------------------------- bad input
@needs_cc
def test_non_finite_state_is_the_same_error_from_both():
    loud = ContinuousModel.from_zpk([complex(-3000, 20000), complex(-3000, -20000)], [], 1e20)
    u = np.r_[np.zeros(5), np.full(3, 1e300)]
    messages = []
    for engine in ("c", "python"):
        pl = PhysicalPlant(loud, LINEAR.with_values(coulomb_n=1.0), engine=engine)
        with pytest.raises(SimulationError, match=r"non-finite at t = 6\.0+\de-05 s") as exc:
            pl.simulate(u, 1e-5)
        messages.append(str(exc.value))
        st = pl.start()
        with pytest.raises(SimulationError, match="non-finite at t = 3"):
            for k in range(5):
                st.advance(1e300 if k > 1 else 0.0, 1e-5)
    assert messages[0] == messages[1]


@needs_cc
def test_a_non_finite_output_from_a_finite_state_is_an_error_from_both():
    # gain 1e20 times a 1e300 m command: the state stays finite (it is the command's integral, about 1e300), but
    # the position C x is past the float range (1.8e308) from the first sample u[0] acts on, t_1 = 1e-5 s;
    # the first sample (t = 0, before any command) is 0
    loud = ContinuousModel.from_zpk([complex(-3000, 20000), complex(-3000, -20000)], [], 1e20)
    messages = []
    for engine in ("c", "python"):
        pl = PhysicalPlant(loud, LINEAR, engine=engine)
        with pytest.raises(SimulationError, match=r"output became non-finite .* at t = 1e-05 s \(sample 1\)"
                                                   r".* up to 1e\+300 m") as exc:
            pl.simulate(np.full(50, 1e300), 1e-5)
        messages.append(str(exc.value))
        # a command 1e100 times smaller: finite everywhere, no error
        assert np.isfinite(pl.simulate(np.full(50, 1e200), 1e-5).position).all()
    assert messages[0] == messages[1]


def loud_premises(pl, u_big, u_fine, dt, n):
    """Why the loud stage (tests/oracles.py) is the case wanted: under a held command `u_big` its true output at
    t_1 = dt is not a double (the closed-form step response times u_big is past 1.8e308, so C x rounds to inf
    or nan whatever the summation order), while every modal coordinate stays finite for all time
    (|z_i(t)| <= |b_i| u / |Re lam_i|: exp(lam t) decays); under a held `u_fine` the outputs, u_fine times the
    unit-step response (dlsim), stay far inside the range over n samples."""
    mf = pl.modal_form
    assert loud_step(dt) > sys.float_info.max / u_big
    assert np.max(np.abs(mf.b) * u_big / np.abs(mf.lam.real)) < sys.float_info.max / 10
    y1, v1 = loud_dlsim(np.full(n, 1.0), dt)
    assert u_fine * max(np.abs(y1).max(), np.abs(v1).max()) < sys.float_info.max / 1e6


@needs_cc
def test_a_non_finite_output_from_a_finite_state_is_an_error_from_advance_on_both():
    """PlantState.advance (what an FMI master drives) refuses a finite state's non-finite output as simulate
    does, with the time, the command and the values, the same words from both engines; the state it stepped
    into is finite. A command 1e100 times smaller steps on, its outputs those of scipy's dlsim (tests/oracles.py)."""
    loud = ContinuousModel.from_zpk(list(LOUD_POLES), [], LOUD_GAIN)
    dt, n = 1e-5, 60
    messages = []
    for engine in ("c", "python"):
        pl = PhysicalPlant(loud, LINEAR, engine=engine)
        loud_premises(pl, 1e300, 1e200, dt, n)
        st = pl.start()
        with pytest.raises(SimulationError) as exc:
            st.advance(1e300, dt)
        messages.append(str(exc.value))
        assert re.fullmatch(r"the plant's output became non-finite \(position (nan|-?inf), velocity (nan|-?inf)\) "
                            r"at t = 1e-05 s while its state stayed finite: the command 1e\+300 m is beyond what "
                            r"this model's output can represent", messages[-1]), messages[-1]
        snap = st.snapshot()
        assert np.isfinite(snap["z_re"] + snap["z_im"] + snap["xf"]).all()
        st = pl.start()
        y, v = np.empty(n), np.empty(n)
        for k in range(n):
            y[k], v[k] = st.outputs()
            st.advance(1e200, dt)
        y_ref, v_ref = loud_dlsim(np.full(n, 1e200), dt)
        np.testing.assert_allclose(y, y_ref, rtol=0, atol=1e-9 * np.abs(y_ref).max())
        np.testing.assert_allclose(v, v_ref, rtol=0, atol=1e-9 * np.abs(v_ref).max())
    assert messages[0] == messages[1]


@pytest.mark.parametrize("engine", ["c", "python"])
def test_outputs_read_right_after_a_restore_are_the_restored_states(paper_model, aci_command, engine):
    """Both backends keep the outputs of their last step (plant_step computes them): a restore or a refused
    step must not leave the old ones. Reference: the same plant stepped to the snapshot's time without the detour."""
    if engine == "c" and not HAVE_CC:
        pytest.skip("needs a C compiler")
    pl = PhysicalPlant(paper_model, HARDWARE_LIKE, engine=engine)
    a, b = pl.start(), pl.start()
    for uk in aci_command[:30]:
        a.advance(float(uk), 1e-5)
        b.advance(float(uk), 1e-5)
    snap, expected = a.snapshot(), a.outputs()
    for uk in aci_command[30:40]:
        b.advance(float(uk), 1e-5)
    assert b.outputs() != expected
    b.restore(snap)
    assert b.outputs() == expected and (b.position, b.velocity) == expected
    with pytest.raises(SimulationError, match="shorter than the plant's time quantum"):
        b.advance(1.0, 1e-18)
    assert b.outputs() == expected
    b.restore(pl.start().snapshot())
    assert b.outputs() == (0.0, 0.0)


@needs_cc
@pytest.mark.parametrize("params", [HARDWARE_LIKE, LINEAR], ids=["friction", "linear"])
@pytest.mark.parametrize("part", ["z_re", "z_im", "xf"])
def test_a_non_finite_mode_is_the_same_error_from_both(paper_model, params, part):
    """A mode or the friction stage's position made NaN (through restore): without friction the friction stage
    keeps what it holds (no step mixes its position into its velocity), so each part must be checked itself;
    the next step reports it on both engines."""
    for engine in ("c", "python"):
        st = PhysicalPlant(paper_model, params, engine=engine).start()
        snap = st.snapshot()
        st.restore({**snap, part: [float("nan")] + snap[part][1:]})
        with pytest.raises(SimulationError, match=r"non-finite at t = 1e-05 s"):
            st.advance(0.0, 1e-5)


@pytest.mark.parametrize("engine", ["c", "python"])
def test_steps_past_the_clock_range_are_refused(paper_model, engine):
    if engine == "c" and not HAVE_CC:
        pytest.skip("needs a C compiler")
    st = PhysicalPlant(paper_model, HARDWARE_LIKE, engine=engine).start()
    with pytest.raises(SimulationError, match=r"past its range of 5368\.7\d* s .* at t = 0\.0 s"):
        st.advance(0.0, 1e4)
    st.advance(1e-6, 1e-5)  # the refused step changed nothing
    assert st.t == pytest.approx(1e-5, rel=1e-15)
    with pytest.raises(SimulationError, match="shorter than the plant's time quantum"):
        st.advance(0.0, 1e-16)


def test_unknown_engine_is_refused(paper_model):
    with pytest.raises(ValueError, match="engine 'fortran' is unknown"):
        PhysicalPlant(paper_model, LINEAR, engine="fortran")


# --------------------------------------------------------------------------- building and loading
def _fake_compiler(folder: Path, body: str) -> str:
    script = folder / "fake-cc"
    script.write_text("#!/bin/sh\n" + body)
    script.chmod(0o755)
    return str(script)


def test_a_failed_compile_names_the_first_error_and_leaves_nothing(tmp_path, monkeypatch):
    # the fake compiler writes half a library where -o points, then fails like gcc
    cc = _fake_compiler(tmp_path, 'while [ "$1" != "-o" ]; do shift; done; echo half > "$2"\n'
                                  'echo "plant_engine.c: In function f:" >&2\n'
                                  'echo "plant_engine.c:10:5: error: boom undeclared" >&2\n'
                                  'echo "plant_engine.c:11:5: error: second" >&2\nexit 1\n')
    monkeypatch.setenv("CC", cc)
    cache = tmp_path / "cache"
    with pytest.raises(CompilerError, match=r"failed \(exit status 1\): plant_engine\.c:10:5: error: boom undeclared"):
        build_library(folder=cache)
    assert list(cache.iterdir()) == []


def test_the_cache_key_follows_sources_and_compiler(tmp_path):
    sources = engine_sources()
    a = library_path(["/usr/bin/cc"], sources, tmp_path)
    changed = dict(sources, **{"plant_physics.h": sources["plant_physics.h"] + "\n"})
    assert library_path(["/usr/bin/cc"], changed, tmp_path) != a
    assert library_path(["/usr/bin/cc", "-m64"], sources, tmp_path) != a
    assert library_path(["/usr/bin/cc"], dict(sources), tmp_path) == a


@needs_cc
def test_two_processes_compiling_at_once_leave_one_complete_library(tmp_path):
    code = "from ffcore.engine.build import build_library; print(build_library())"
    env = {"FFCORE_CACHE_DIR": str(tmp_path)}
    procs = [subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True, cwd=ROOT, env={**os.environ, **env}) for _ in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    paths = {o[0].strip() for o in outs}
    assert len(paths) == 1 and [p.name for p in tmp_path.iterdir()] == [Path(paths.pop()).name]


@pytest.fixture
def fresh_loader(monkeypatch, tmp_path):
    """The engine loader as in a new process, on a machine without a C compiler; restored afterwards."""
    from ffcore.engine import build

    saved, warned = dict(build._loaded), build._warned
    build._reset_for_tests()
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.setenv("CC", "")
    monkeypatch.setenv("FFCORE_CACHE_DIR", str(tmp_path / "cache"))
    yield build
    build._loaded.clear()
    build._loaded.update(saved)
    build._warned = warned


def test_without_a_compiler_the_plant_warns_once_and_runs_in_python(fresh_loader, paper_model, monkeypatch, recwarn):
    from ffcore.errors import EngineWarning

    monkeypatch.setenv("FFCORE_ENGINE", "auto")
    engines = [PhysicalPlant(paper_model, LINEAR).engine for _ in range(3)]
    warned = [w for w in recwarn if issubclass(w.category, EngineWarning)]
    assert engines == ["python"] * 3 and len(warned) == 1
    message = str(warned[0].message)
    assert "no C compiler found" in message and "apt-get install gcc" in message and "FFCORE_ENGINE=python" in message
    # forced: a clear error instead
    monkeypatch.setenv("FFCORE_ENGINE", "c")
    with pytest.raises(CompilerError, match="FFCORE_ENGINE=c: no C compiler found"):
        PhysicalPlant(paper_model, LINEAR)
    with pytest.raises(CompilerError, match="no C compiler found"):
        PhysicalPlant(paper_model, LINEAR, engine="c")
    # FFCORE_ENGINE=python: no compiler looked for, no warning; an unknown value is named
    monkeypatch.setenv("FFCORE_ENGINE", "python")
    assert PhysicalPlant(paper_model, LINEAR).engine == "python"
    monkeypatch.setenv("FFCORE_ENGINE", "rust")
    with pytest.raises(CompilerError, match="FFCORE_ENGINE='rust' is unknown; expected auto, c or python"):
        PhysicalPlant(paper_model, LINEAR)
    assert not (fresh_loader.cache_dir()).exists()  # nothing written


def test_compiler_error_is_an_ffcore_error():
    assert issubclass(CompilerError, FFCoreError) and issubclass(CompilerError, RuntimeError)


@needs_cc
def test_a_biproper_model_keeps_its_feedthrough_in_both_engines(biproper):
    """The paper's stage has D = 0: only a biproper model (conftest: D = 3, DC gain -8) tells an engine that
    drops or flips the feedthrough from one that keeps it. Oracle: scipy's ZOH of the same G(s) and its dlsim
    (conftest.biproper_dlsim), the linear plant at rest before the first sample. The plant measures at t_k
    before u[k] acts (PhysicalPlant.simulate), so its feedthrough carries u[k-1]: dlsim's y_k - D (u_k - u_k-1)."""
    from conftest import BIPROPER_K, biproper_dlsim

    dt = 1e-5
    u = np.concatenate([np.zeros(5), np.full(40, 1e-6), np.linspace(1e-6, -2e-6, 30)])
    y, _ = biproper_dlsim(u, dt)
    expected = y - BIPROPER_K * np.diff(u, prepend=0.0)
    assert abs(expected[6] - 3e-6) < 1e-6          # the step shows one sample on, at once: the feedthrough
    c, py = both(biproper, LINEAR, u, dt)
    assert_same_record(c, py)
    np.testing.assert_allclose(c.position, expected, rtol=0, atol=1e-12 * np.max(np.abs(expected)))


# --------------------------------------------------------------------------- survivors of the mutation run (docs/mutation.md)
def test_re_dot_is_the_real_part_of_the_complex_dot():
    """Oracle: numpy's complex dot product; the empty sum is 0."""
    from ffcore.engine.oracle import re_dot

    rng = np.random.default_rng(11)
    x, y = rng.normal(size=7) + 1j * rng.normal(size=7), rng.normal(size=7) + 1j * rng.normal(size=7)
    assert re_dot(x.real, x.imag, y.real, y.imag) == pytest.approx(float(np.dot(x, y).real), rel=1e-15, abs=1e-15)
    assert re_dot([], [], [], []) == 0.0


def test_a_real_pole_is_stepped_without_warnings_and_as_scipy_does():
    """A real pole has lam_im = 0, where Smith's division's unused branch divides by zero: silently. Oracle:
    scipy's ZOH (cont2discrete) of SMALL's transfer function (order 3) and its dlsim; the plant measures at
    t_k before u[k] acts, which is dlsim's y_k of a strictly proper model."""
    import warnings

    import scipy.signal as sig

    dt = 1e-5
    u = np.r_[np.zeros(3), np.full(60, 1e-6), np.zeros(20)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        y = PhysicalPlant(SMALL, LINEAR, engine="python").simulate(u, dt).position
    # in time scaled by 1e4 (s' = s / 1e4: coefficients of order 1), gain k (1e4)^(zeros - poles); the ZOH of
    # its controllable canonical state space (the transfer function's own ZOH loses digits to cancellation)
    num = 1e-8 * np.poly([4.0])
    den = np.real(np.poly([complex(-0.3, 2.0), complex(-0.3, -2.0), -1.5]))
    discrete = sig.cont2discrete(sig.tf2ss(num, den), dt * 1e4, method="zoh")
    _, ref, _ = sig.dlsim(discrete, u)
    np.testing.assert_allclose(y, ref.ravel(), rtol=0, atol=1e-12 * np.max(np.abs(ref)))  # measured 1.6e-15


AT_REST = {"n": 0, "j": 0, "xf": [0.0, 0.0], "u_now": 0.0, "pending": [], "force": 0.0, "last_u": None,
           "update_due": True}


@needs_cc
@pytest.mark.parametrize("params", [HARDWARE_LIKE, LINEAR], ids=["friction", "linear"])
def test_snapshots_at_rest_and_off_the_grid_are_the_same_data_from_both(paper_model, params):
    """At rest (the documented start: t = 0, every state zero, no command yet, the first force still to be
    decided) and after a step that ends inside a friction sub-step: both engines give the same plain data, of
    the same types; a snapshot at rest restores into either engine and runs on as a fresh state does."""
    snaps = {}
    for engine in ("c", "python"):
        st = PhysicalPlant(paper_model, params, engine=engine).start()
        at_rest = st.snapshot()
        assert at_rest == {**AT_REST, "z_re": [0.0] * 10, "z_im": [0.0] * 10}
        assert at_rest["last_u"] is None and at_rest["update_due"] is True
        st.advance(1e-6, 0.3 * params.substep_s)       # ends inside the first sub-step
        st.advance(2e-6, 4.1 * params.substep_s)
        snaps[engine] = st.snapshot()
        assert type(snaps[engine]["update_due"]) is bool and type(snaps[engine]["force"]) is float
    assert snaps["c"] == snaps["python"]
    assert snaps["c"]["update_due"] is False or not PhysicalPlant(paper_model, params, engine="python").has_friction
    for first, second in (("c", "python"), ("python", "c"), ("python", "python")):
        fresh = PhysicalPlant(paper_model, params, engine=first).start()
        again = PhysicalPlant(paper_model, params, engine=second).start()
        again.advance(5e-6, 1e-5)
        again.restore(fresh.snapshot())
        for k in range(6):
            fresh.advance(1e-6 * k, 1e-5)
            again.advance(1e-6 * k, 1e-5)
            assert (again.position, again.velocity) == (fresh.position, fresh.velocity)


@pytest.mark.parametrize("engine", ["c", "python"])
def test_a_snapshot_with_another_number_of_modes_is_refused(paper_model, engine):
    if engine == "c" and not HAVE_CC:
        pytest.skip("needs a C compiler")
    st = PhysicalPlant(paper_model, HARDWARE_LIKE, engine=engine).start()
    snap = st.snapshot()
    for name in ("z_re", "z_im"):
        with pytest.raises(ValueError, match=r"size 9 into shape \(10,\)"):
            st.restore({**snap, name: snap[name][:9]})


@needs_cc
@pytest.mark.parametrize("params", [HARDWARE_LIKE, LINEAR], ids=["friction", "linear"])
def test_a_delay_of_one_quantum_is_queued_as_any_other(paper_model, d100, aci_command, params):
    """input_delay_s of one quantum (substep_s / 2^30): the command waits in the queue for that quantum, on
    both engines (the same doubles); without friction the record is the undelayed one to rounding (1.2e-15 s
    of delay; with friction the force decided at t = 0 sees the command not yet in force)."""
    delayed = params.with_values(input_delay_s=params.substep_s / TICKS)
    for engine in ("c", "python"):
        st = PhysicalPlant(paper_model, delayed, engine=engine).start()
        st.advance(1e-6, params.substep_s / TICKS)     # one quantum: the command is due at its end
        assert st.snapshot()["pending"] == [[1, 1e-6]] and st.snapshot()["u_now"] == 0.0
        st.advance(1e-6, 1e-5)
        assert st.snapshot()["pending"] == [] and st.snapshot()["u_now"] == 1e-6
    u = aci_command[:150]
    c, py = both(paper_model, delayed, u, d100.dt)
    assert_same_record(c, py)
    if params is LINEAR:
        ref = PhysicalPlant(paper_model, params, engine="python").simulate(u, d100.dt)
        np.testing.assert_allclose(py.true_position, ref.true_position, rtol=0, atol=1e-12)


@needs_cc
def test_the_friction_transition_at_expm3s_scaling_boundary(paper_model, d100, aci_command):
    """A servo bandwidth that makes the sub-step's friction matrix [[0, tau, 0], [-wn^2 tau, ...], 0] of 1-norm
    exactly 4 = 0.5 * 2^3 (wn^2 tau dominates): the scaling stops at 0.5 exactly (3 squarings; one more rounds
    every entry differently). Both engines give the same doubles there, and the transition is scipy's expm."""
    tau = HARDWARE_LIKE.substep_s
    params = HARDWARE_LIKE.with_values(servo_bandwidth_hz=math.sqrt(4.0 / tau) / (2 * math.pi))
    wn = 2 * math.pi * params.servo_bandwidth_hz
    assert abs(-(wn * wn) * tau) == 4.0                 # the engines' own products (plant_model_init)
    c, py = both(paper_model, params, aci_command[:120], d100.dt)
    assert_same_record(c, py)
    om = PhysicalPlant(paper_model, params, engine="python")._oracle
    _, _, _, _, phi, gam = om.step(TICKS)
    assert_friction_transition_is_scipys(om, tau, phi, gam)


def _many_modes(pairs: int, real: bool):
    """`pairs` lightly to well damped pole pairs from 2e3 to 8e4 rad/s (and a real pole), 4 zeros, DC gain 1:
    more modes than one of the C engine's chunks of 16 (plant_engine.c: PLANT_CHUNK), so that its sums and steps
    run over several chunks: 37 modes end on a short chunk, 32 on two whole ones."""
    wn = np.geomspace(2e3, 8e4, pairs)
    zeta = np.linspace(0.02, 0.5, pairs)
    poles = -zeta * wn + 1j * wn * np.sqrt(1 - zeta**2)
    poles = np.r_[poles, poles.conj(), [-5e3] if real else []]
    zeros = np.array([-3e4, -6e4, complex(-2e4, 5e4), complex(-2e4, -5e4)])
    k = np.real(np.prod(-poles) / np.prod(-zeros))
    return ContinuousModel.from_zpk(poles, zeros, k, name=f"{poles.size} modes")


@needs_cc
@pytest.mark.parametrize("params", [HARDWARE_LIKE, LINEAR], ids=["friction", "linear"])
@pytest.mark.parametrize("pairs, real", [(18, True), (16, False)], ids=["37", "32"])
def test_more_modes_than_a_chunk_give_the_same_doubles_on_both(params, pairs, real):
    model = _many_modes(pairs, real)
    u = np.r_[np.zeros(3), np.linspace(0, 2e-4, 20), np.full(10, 2e-4)]
    c, py = both(model, params.with_values(mode_frequency_shift=0.0, mode_damping_scale=1.0), u, 1e-5)
    assert_same_record(c, py)
    assert model.dc_gain == pytest.approx(1.0, rel=1e-9)     # k = prod(-p) / prod(-z)
    assert np.count_nonzero(c.true_position) > 20          # the modes moved (relative degree >= 28: slowly)


# --------------------------------------------------------------------------- the engine's memory (a C host)
HOSTS = ROOT / "tests" / "native_hosts"


def _build_engine_alloc(folder: Path, flags: tuple[str, ...]):
    """tests/native_hosts/engine_alloc.c compiled with the engine's sources (the package's, as the library's)."""
    for name, text in engine_sources().items():
        (folder / name).write_text(text)
    exe = folder / "engine_alloc"
    subprocess.run([*find_c_compiler(), "-std=c99", *flags, "-ffp-contract=off", "-Wall", "-Wextra", "-I", str(folder),
                    "-o", str(exe), str(HOSTS / "engine_alloc.c"), str(folder / "plant_engine.c"), "-lm"],
                   check=True, capture_output=True, text=True)

    def run(fail_at: int) -> dict:
        r = subprocess.run([str(exe), str(fail_at)], capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr[-3000:]
        words = r.stdout.split()
        return {k: float(v) if k.endswith("position") else int(v) for k, v in zip(words[0::2], words[1::2])}
    return run


@pytest.fixture(scope="module")
def engine_alloc(tmp_path_factory):
    if not HAVE_CC:
        pytest.skip("needs a C compiler")
    return _build_engine_alloc(tmp_path_factory.mktemp("engine_alloc"), ("-O2",))


def _alloc_scenario_oracle() -> float:
    """engine_alloc.c's run on the Python twin (the same modal data, parameters and commands)."""
    from ffcore.engine.oracle import OracleModel

    params = LINEAR.with_values(coulomb_n=1.0, stribeck_n=0.5, stribeck_velocity_m_s=2e-3, input_delay_s=2.5e-5)
    m = OracleModel([complex(-1000, 5000), complex(-1000, -5000)], [complex(0.5, -0.1), complex(0.5, 0.1)],
                    [complex(2000, 300), complex(2000, -300)], 0.0, params)
    st, d = m.new_state(), round(1e-6 / m.quantum)
    for k in range(30):
        st.advance(1e-6 * (k + 1), d)
    for k in range(40):
        st.advance(-2e-6 * k, d)
    return st.position()


def test_the_engine_allocates_through_the_callers_allocator_and_releases_everything(engine_alloc):
    """Oracle: a counting allocator in the C host (every block allocated through it is released once, and only
    those), the heap versions' run with the default allocator and the Python twin for the position."""
    r = engine_alloc(0)
    assert r["allocations"] >= 8            # model, 3 states, cache, the delay queue grown twice (8 -> 16 -> 32)
    assert (r["releases"], r["outstanding"], r["foreign"], r["memory"], r["other"]) == (r["allocations"], 0, 0, 0, 0)
    assert r["same"] == 1                   # the copied and the set state step as the original
    assert r["run_same"] == 1               # plant_run's record is the stepped one
    assert r["position"] == r["heap_position"] == _alloc_scenario_oracle() != 0.0


def test_a_failed_allocation_is_reported_and_leaks_nothing(engine_alloc):
    """Each allocation in turn fails: the call that made it returns PLANT_MEMORY, and every block allocated is
    still released once when the host releases what it initialised."""
    total = engine_alloc(0)["allocations"]
    for k in range(1, total + 1):
        r = engine_alloc(k)
        assert r["memory"] >= 1 and r["other"] == 0, (k, r)
        assert (r["outstanding"], r["foreign"]) == (0, 0), (k, r)
        assert r["releases"] == r["allocations"] - 1, (k, r)


@pytest.mark.parametrize("engine", ["c", "python"])
@pytest.mark.parametrize("params", [LINEAR, HARDWARE_LIKE], ids=["no-delay", "delay"])
def test_the_clock_range_ends_exactly_at_2_to_the_62_quanta(paper_model, engine, params):
    """A step may end exactly at MAX_QUANTA = 2^62 quanta (plant_engine.h), and with an input delay its command
    must arrive by then too: the last quantum is taken, one more is refused (the state restored near the end)."""
    from ffcore.engine.common import MAX_QUANTA

    if engine == "c" and not HAVE_CC:
        pytest.skip("needs a C compiler")
    pl = PhysicalPlant(paper_model, params, engine=engine)
    delay = pl._oracle.delay_ticks
    d = pl._quanta(1e-7)
    assert 0 < d < delay or delay == 0
    last = MAX_QUANTA - max(d, delay)                   # the latest clock from which a step of d is taken
    st = pl.start()
    snap = st.snapshot()
    for n, ok in ((last, True), (last + 1, False)):
        st.restore({**snap, "n": n, "j": n // TICKS})
        if ok:
            st.advance(1e-6, 1e-7)
            assert st.snapshot()["n"] == n + d
        else:
            with pytest.raises(SimulationError, match="past its range"):
                st.advance(1e-6, 1e-7)
            assert st.snapshot()["n"] == n                # the refused step changed nothing


@needs_cc
def test_the_engine_runs_clean_under_the_address_and_undefined_behaviour_sanitizers(tmp_path, engine_alloc):
    """The memory host's runs (every allocation failing in turn too) built with -fsanitize=address,undefined
    (gcc's and clang's AddressSanitizer, LeakSanitizer and UBSan): no access outside a block, no leak (the heap
    versions' plant_*_free too), no undefined arithmetic; and the same numbers as the plain build."""
    run = _build_engine_alloc(tmp_path, ("-O1", "-g", "-fsanitize=address,undefined", "-fno-sanitize-recover=all",
                                         "-fno-omit-frame-pointer"))
    total = engine_alloc(0)["allocations"]
    for k in range(total + 1):
        assert run(k) == engine_alloc(k), k


@needs_cc
def test_a_full_step_cache_gives_the_same_doubles_on_both(paper_model):
    """The C engine caches 32 step durations (PLANT_CACHE_SLOTS) and computes any other into a scratch block:
    40 distinct short steps first fill it, then whole sub-steps and the pieces a delayed command cuts come from
    the scratch block in one call (a delay of 3.4 sub-steps: whole sub-steps come before the cut). The Python
    twin (a dict of 4096) gives the same doubles."""
    out = {}
    for engine in ("c", "python"):
        pl = PhysicalPlant(paper_model, HARDWARE_LIKE.with_values(input_delay_s=4.3e-6), engine=engine)
        st, y = pl.start(), []
        for k in range(1, 41):
            st.advance(0.0, k * pl._quantum)
        for k in range(30):
            st.advance(1e-6 * (k % 4), 1e-5)
            y.append((st.position, st.velocity))
        out[engine] = y
    assert out["c"] == out["python"]


@needs_cc
@pytest.mark.parametrize("params", [HARDWARE_LIKE, LINEAR], ids=["friction", "linear"])
def test_twenty_step_durations_in_turn_give_the_same_doubles_on_both(paper_model, params):
    """20 durations taken in turn, four times: each one's transition is computed once into its cache slot and
    read back three times, beside 19 others (the C engine's slots are contiguous blocks)."""
    out = {}
    for engine in ("c", "python"):
        st = PhysicalPlant(paper_model, params, engine=engine).start()
        y = []
        for k in range(80):
            st.advance(1e-6 * (k % 3), 1e-6 * (k % 20 + 1) / 7)
            y.append((st.position, st.velocity))
        out[engine] = y
    assert out["c"] == out["python"]


@needs_cc
@pytest.mark.parametrize("params", [HARDWARE_LIKE, HARDWARE_LIKE.with_values(viscous_n_s_m=120.0, substep_s=1e-6)],
                         ids=["hardware-like", "viscous"])
def test_the_courant_number_is_the_closed_form_on_both(paper_model, params):
    """substep_s * slope / mass with the law's largest slope (F_c + F_s) / v_c + b (docs/plant.md) and the servo's
    mass k / (2 pi f)^2: what the native FMU refuses above 1 (plant_courant)."""
    p = params
    slope = (p.coulomb_n + p.stribeck_n) / p.stick_velocity_m_s + p.viscous_n_s_m
    mass = p.servo_stiffness_n_m / (2 * math.pi * p.servo_bandwidth_hz) ** 2
    pl = PhysicalPlant(paper_model, params, engine="c")
    assert pl._engine.courant == pl._oracle.courant == pytest.approx(slope * p.substep_s / mass, rel=1e-14)
