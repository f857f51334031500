"""Conformance of every FMU build_fmus.py produces (issue 4, part 6)."""

import json
import subprocess
import sys
import zipfile

import numpy as np
import pytest
from fmpy import read_csv, read_model_description
from fmpy.validation import validate_fmu

from ffc.cosim import FMUError, Slave, inspect_fmu
from ffc.fmus import FMU_SOURCES, build_fmu

from conftest import native_available
from oracles import stage_ivp

SHIPPED = [s.name for s in FMU_SOURCES] + [
    pytest.param("StagePlantNative", marks=pytest.mark.skipif(not native_available(), reason="no C compiler"))]


@pytest.mark.parametrize("name", SHIPPED)
def test_fmpy_validate_and_xsd(fmu_dir, name):
    path = fmu_dir / f"{name}.fmu"
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path), validate=True)  # FMI 2.0 XSD
    assert md.coSimulation is not None and md.fmiVersion == "2.0"


@pytest.mark.parametrize("name", SHIPPED)
def test_every_variable_has_a_description_with_its_unit_and_outputs_are_exact(fmu_dir, name):
    md = read_model_description(str(fmu_dir / f"{name}.fmu"))
    for v in md.modelVariables:
        assert v.description and v.description.rstrip().endswith("]") or v.type == "String", v.name
        if v.causality == "output":
            assert v.initial == "exact", v.name
            if v.type == "Integer":
                assert v.variability == "discrete"


@pytest.mark.parametrize("name", SHIPPED)
def test_fresh_process_simulation_matches_the_reference(fmu_dir, name):
    """simulate_fmu in a new interpreter against <Model>_in.csv / _ref.csv / _ref.opt, which then exits
    normally (interpreter teardown included: docs/design/c_hosts.md on the abort it no longer shows)."""
    code = f"""
import numpy as np
from fmpy import simulate_fmu, read_csv
d = {str(fmu_dir)!r}
opt = dict(l.split(',') for l in open(d + '/{name}_ref.opt').read().splitlines())
ref = read_csv(d + '/{name}_ref.csv')
res = simulate_fmu(d + '/{name}.fmu', input=read_csv(d + '/{name}_in.csv'), start_time=float(opt['StartTime']),
                   stop_time=float(opt['StopTime']), step_size=float(opt['StepSize']),
                   output_interval=float(opt['StepSize']), output=list(ref.dtype.names[1:]))
worst = 0.0
for n in ref.dtype.names[1:]:
    scale = max(np.max(np.abs(ref[n])), 1e-300)
    worst = max(worst, float(np.max(np.abs(res[n][:len(ref)] - ref[n]))) / scale)
print(len(res), len(ref), worst, float(opt['RelTol']), flush=True)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    n_res, n_ref, worst, rtol = out.stdout.split()
    assert int(n_res) >= int(n_ref)
    assert float(worst) <= float(rtol)


def test_model_description_is_reproducible_and_module_names_are_unique(fmu_dir, tmp_path):
    rebuilt = [build_fmu(spec, tmp_path) for spec in FMU_SOURCES]
    if native_available():
        from ffc.native import build_native_plant

        rebuilt.append(build_native_plant(tmp_path))
    for again in rebuilt:
        with zipfile.ZipFile(fmu_dir / again.name) as a, zipfile.ZipFile(again) as b:
            assert a.read("modelDescription.xml") == b.read("modelDescription.xml")
    modules = set()
    for spec in FMU_SOURCES:
        with zipfile.ZipFile(fmu_dir / f"{spec.name}.fmu") as z:
            modules.add(z.read("resources/slavemodule.txt").decode().strip())
    assert len(modules) == len(FMU_SOURCES)


def _plant(fmu_dir, **params):
    return Slave(inspect_fmu(fmu_dir / "StagePlant.fmu", role="plant", inputs=["command_m"], outputs=["position_m"]),
                 "plant", start_values=params)


def _run(slave, u, h=1e-5):
    vr_u, vr_y = slave.vr("command_m"), slave.vr("position_m")
    y = []
    for k, uk in enumerate(u):
        y.append(slave.get_real([vr_y])[0])
        slave.set_real([vr_u], [uk])
        slave.do_step(k * h, h)
    return np.array(y)


U = np.concatenate([np.linspace(0, 100e-6, 60), np.full(140, 100e-6)])


def test_several_instances_do_not_interfere(fmu_dir):
    with _plant(fmu_dir) as a:
        ya = _run(a, U)
    with _plant(fmu_dir, coulomb_n=0.0, stribeck_n=0.0) as b:
        yb = _run(b, U)
    assert np.max(np.abs(ya - yb)) > 1e-8  # the two configurations really differ
    with _plant(fmu_dir) as a, _plant(fmu_dir, coulomb_n=0.0, stribeck_n=0.0) as b:
        va, vb = a.vr("command_m"), b.vr("command_m")
        ra, rb = a.vr("position_m"), b.vr("position_m")
        ia, ib = [], []
        for k, uk in enumerate(U):  # interleaved, one step each
            ia.append(a.get_real([ra])[0]); ib.append(b.get_real([rb])[0])
            a.set_real([va], [uk]); b.set_real([vb], [uk])
            a.do_step(k * 1e-5, 1e-5); b.do_step(k * 1e-5, 1e-5)
    assert np.array_equal(ia, ya) and np.array_equal(ib, yb)


def test_instantiate_terminate_free_cycles(fmu_dir):
    first = None
    for _ in range(8):
        with _plant(fmu_dir) as p:
            y = _run(p, U[:40])
        first = y if first is None else first
        assert np.array_equal(y, first)


def test_exact_for_any_communication_step(fmu_dir):
    with _plant(fmu_dir) as p:
        y10 = _run(p, U)
    with _plant(fmu_dir) as p:  # four steps of 2.5 us per command sample
        vr_u, vr_y = p.vr("command_m"), p.vr("position_m")
        y = []
        for k, uk in enumerate(U):
            y.append(p.get_real([vr_y])[0])
            p.set_real([vr_u], [uk])
            for j in range(4):
                p.do_step(k * 1e-5 + j * 2.5e-6, 2.5e-6)
    np.testing.assert_allclose(y, y10, atol=1e-12)


def test_get_and_set_fmu_state_restore_everything(fmu_dir):
    with _plant(fmu_dir) as p:
        _run(p, U[:50])
        state = p.fmu.getFMUstate()
        vr_u, vr_y = p.vr("command_m"), p.vr("position_m")

        def cont():
            out = []
            for k, uk in enumerate(U[50:120]):
                p.set_real([vr_u], [uk]); p.do_step((50 + k) * 1e-5, 1e-5); out.append(p.get_real([vr_y])[0])
            return out

        a = cont()
        p.fmu.setFMUstate(state)
        b = cont()
        p.fmu.freeFMUstate(state)
    assert a == b


@pytest.mark.parametrize("fmu, params, reason", [
    ("StagePlant", {"coulomb_n": -1.0}, "coulomb_n = -1.0 is invalid"),
    ("StagePlant", {"substep_s": 1e-3}, "substep_s"),
    ("ILCController", {"design": "magic"}, "initial design 'magic' is unknown"),
    ("ILCController", {"sample_period_s": -1.0}, "sample_period_s"),
    pytest.param("StagePlantNative", {"coulomb_n": -1.0}, "coulomb_n",
                 marks=pytest.mark.skipif(not native_available(), reason="no C compiler")),
])
def test_bad_parameters_are_refused_at_initialization(fmu_dir, fmu, params, reason):
    info = inspect_fmu(fmu_dir / f"{fmu}.fmu", role="plant")
    s = Slave(info, "x", start_values=params)
    with pytest.raises(FMUError) as exc:
        s.__enter__()
    msg = str(exc.value)
    assert "ExitInitializationMode failed" in msg and reason in msg
    assert "Traceback" not in msg
    # the reason was logged with fmi2Error (pythonfmu then ends the call with fmi2Fatal; the native
    # FMU returns fmi2Error itself)
    assert any(status == 3 and reason in text for status, _c, text in s.messages)
    if fmu == "StagePlantNative":
        assert "status 3 (error)" in msg


def test_controller_learning_state_file(fmu_dir, tmp_path):
    from ffc.cosim import CosimSetup, run_trial

    state = tmp_path / "ls.json"
    setup = CosimSetup.load(fmu_dir / "StagePlant.fmu", fmu_dir / "ILCController.fmu",
                            controller_params={"learning_state_file": str(state)})
    r0 = run_trial(setup)
    saved = json.loads(state.read_text())
    assert saved["schema"] == "ffcore.learning/1" and saved["trial"] == 1 and len(saved["history"]) == 1
    assert run_trial(setup).trial == 1
    # corrupt -> clear error at initialization
    state.write_text("{ not json")
    with pytest.raises(FMUError, match="is corrupt"):
        run_trial(setup)
    # another profile -> refused, naming what differs
    state.unlink()
    run_trial(setup)
    other = CosimSetup.load(fmu_dir / "StagePlant.fmu", fmu_dir / "ILCController.fmu",
                            controller_params={"learning_state_file": str(state), "length_m": 300e-6})
    with pytest.raises(FMUError, match="belongs to another session: length_m"):
        run_trial(other)
    assert r0.trial == 0


def test_measurement_noise_and_quantization_equal_the_in_process_plant(fmu_dir, paper_model):
    from ffcore.plant import HARDWARE_LIKE, PhysicalPlant

    params = {"noise_std_m": 2e-8, "noise_seed": 11, "quantization_m": 5e-9, "trial": 3}
    with _plant(fmu_dir, **params) as p:
        y_fmu = _run(p, U)
    plant = PhysicalPlant(paper_model, HARDWARE_LIKE.with_values(noise_std_m=2e-8, noise_seed=11, quantization_m=5e-9))
    np.testing.assert_array_equal(y_fmu, plant.simulate(U, 1e-5, trial=3).position)


PLANT_REFERENCES = ["StagePlant", pytest.param("StagePlantNative", marks=pytest.mark.skipif(
    not native_available(), reason="no C compiler"))]


@pytest.mark.parametrize("name", PLANT_REFERENCES)
def test_plant_reference_csv_is_the_stage_by_an_independent_integration(fmu_dir, name):
    """<Model>_ref.csv (what the fresh-process check above and fmusim compare the FMU with) is written by
    ffcore's plant. Here it is held against scipy's solve_ivp of the stage's equations (tests/oracles.py:
    Table I realised by scipy in scaled time, the mismatch, the input delay, the friction path with the
    force held on the sub-step grid), with the parameters the FMU declares as start values.

    Tolerances: 1e-12 m on the position (2e-9 of the move) and 1e-9 m/s on the velocity (5e-10 of its
    2 m/s peak). Measured: 5.5e-16 m and 1.9e-12 m/s, the same at rtol 1e-9, 1e-11 and 1e-13, so the
    integration error is not what is left; what is left is the rounding of the two realisations of G_p
    (scipy's polynomial one in scaled time, coefficients spanning 2e5, against ffcore's complex modal
    one). The held force stays stable under the sub-step condition (substep * slope / mass <= 1), so it
    damps rather than grows a difference. A friction law with the wrong sign, strength or sub-step moves
    the position by micrometres (the stage stops 3.4 um short of a 100 um step: ffcore.plant's doctest)."""
    md = read_model_description(str(fmu_dir / f"{name}.fmu"))
    start = {v.name: float(v.start) for v in md.modelVariables
             if v.causality == "parameter" and v.start is not None and v.type in ("Real", "Float64", "Integer")}
    params = {n: start[n] for n in ("coulomb_n", "stribeck_n", "stribeck_velocity_m_s", "viscous_n_s_m",
                                    "stick_velocity_m_s", "servo_stiffness_n_m", "servo_bandwidth_hz",
                                    "servo_damping", "mode_frequency_shift", "mode_damping_scale", "dc_gain_error",
                                    "input_delay_s", "substep_s") if n in start}
    assert params["coulomb_n"] > 0 and params["stribeck_n"] > 0 and params["input_delay_s"] > 0   # friction on
    for n in ("noise_std_m", "quantization_m"):
        assert start.get(n, 0.0) == 0.0
    inp, ref = read_csv(str(fmu_dir / f"{name}_in.csv")), read_csv(str(fmu_dir / f"{name}_ref.csv"))
    dt = float(np.diff(inp["time"][:2])[0])
    y, v = stage_ivp(inp["command_m"], dt, params)
    np.testing.assert_allclose(ref["position_m"], y, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ref["velocity_m_s"], v, rtol=0, atol=1e-9)


def test_linear_switch_is_the_identified_model_itself(fmu_dir, paper_model):
    # linear=true: friction, mismatch and delay off whatever their parameters say; the measurement kept.
    # Reference: the in-process plant with LINEAR (ffc learn --linear) and the same measurement.
    from ffcore.plant import LINEAR, PhysicalPlant

    with _plant(fmu_dir, linear=True, coulomb_n=9.0, input_delay_s=5e-6, noise_std_m=1e-8, noise_seed=4) as p:
        y_fmu = _run(p, U)
    plant = PhysicalPlant(paper_model, LINEAR.with_values(noise_std_m=1e-8, noise_seed=4))
    np.testing.assert_array_equal(y_fmu, plant.simulate(U, 1e-5).position)
    with _plant(fmu_dir, linear=False) as p:   # the default: the hardware-like stage
        assert np.max(np.abs(_run(p, U) - PhysicalPlant(paper_model, LINEAR).simulate(U, 1e-5).position)) > 1e-8


def test_a_non_finite_output_is_refused_and_no_step_follows(fmu_dir, loud_model_file):
    """The loud stage (tests/oracles.py; test_engine.loud_premises says why a 1e300 m command makes its output,
    not its state, leave the float range): doStep logs PlantState.advance's SimulationError with fmi2Error
    and fails (pythonfmu's status for a False do_step is fmi2Discard); the outputs keep their last finite
    values and every later doStep is refused until a state saved before the failure is restored. A 1e200 m
    command steps on, the positions those of scipy's dlsim."""
    from ffcore import ContinuousModel, load_model
    from ffcore.errors import SimulationError
    from ffcore.plant import LINEAR, PhysicalPlant
    from oracles import loud_dlsim

    st = PhysicalPlant(ContinuousModel.from_data(load_model(loud_model_file)), LINEAR).start()
    with pytest.raises(SimulationError) as exc:
        st.advance(1e300, 1e-5)
    expected = f"StagePlant at t = 0.0 s: {exc.value}"   # the FMU's words: the in-process plant's
    with _plant(fmu_dir, model_file=str(loud_model_file), linear=True) as p:
        vr_u, vr_y = p.vr("command_m"), p.vr("position_m")
        saved = p.fmu.getFMUstate()
        p.set_real([vr_u], [1e300])
        with pytest.raises(FMUError, match=r"fmi2DoStep\(t=0\.0, h=1e-05\) failed \(.*status 2 \(discard\)") as fail:
            p.do_step(0.0, 1e-5)
        assert str(fail.value).endswith("the FMU logged: " + expected)
        assert (3, "logStatusError", expected) in p.messages
        assert p.get_real([vr_y]) == [0.0]
        p.set_real([vr_u], [0.0])
        with pytest.raises(FMUError, match=r"refused, an earlier step failed \(at t = 0\.0 s\); restore a state"):
            p.do_step(1e-5, 1e-5)
        p.fmu.setFMUstate(saved)
        p.fmu.freeFMUstate(saved)
        y = _run(p, np.full(40, 1e200))
    y_ref, _ = loud_dlsim(np.full(40, 1e200), 1e-5)
    np.testing.assert_allclose(y, y_ref, rtol=0, atol=1e-9 * np.abs(y_ref).max())


def test_one_variable_get_and_set_real_equal_pythonfmus_own(monkeypatch):
    """DeterministicSlave's table path for one Real variable (the master's call every sample) reads and
    writes what pythonfmu's Fmi2Slave.get_real/set_real do; several variables, other types and unknown
    references take pythonfmu's path with its errors."""
    from pathlib import Path

    from pythonfmu import Fmi2Slave

    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parent.parent / "ffc" / "fmu_src"))
    from ffcore_stage_plant import StagePlant

    s = StagePlant(instance_name="t", resources=".")
    reals = [vr for vr, v in s.vars.items() if type(v).__name__ == "Real"]
    others = [vr for vr, v in s.vars.items() if type(v).__name__ != "Real"]
    assert len(reals) > 10 and others
    assert set(s._real_get) == set(reals)  # every Real variable takes the table path
    for i, vr in enumerate(reals):  # distinct values, so a wrong table entry shows
        setattr(s, s.vars[vr].name, 1.0 + i / 7.0)
    for vr in reals:
        assert s.get_real([vr]) == Fmi2Slave.get_real(s, [vr]) == [getattr(s, s.vars[vr].name)]
    assert s.get_real(reals[:3]) == Fmi2Slave.get_real(s, reals[:3])
    for i, vr in enumerate(reals):
        s.set_real([vr], [-2.0 - i])
        assert getattr(s, s.vars[vr].name) == -2.0 - i
        Fmi2Slave.set_real(s, [vr], [-3.0 - i])
        assert s.get_real([vr]) == [-3.0 - i]
    s.set_real(reals[:2], [5.0, 6.0])
    assert s.get_real(reals[:2]) == [5.0, 6.0]
    for call in (lambda: s.get_real([others[0]]), lambda: s.set_real([others[0]], [1.0])):
        with pytest.raises(TypeError, match=f"valueReference={others[0]} is not of type Real"):
            call()
    with pytest.raises(KeyError):
        s.get_real([10_000])
