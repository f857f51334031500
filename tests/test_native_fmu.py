"""The native (C) plant FMU: against ffcore.plant, through fmpy, and in a C host with no Python.

Reference numbers come from ffcore.plant.PhysicalPlant, whose pure-Python engine
(ffcore.engine.oracle) is an independent transcription of the C the FMU compiles,
so the two agree to the last bit; for the noise, from the Python transcription of
the documented generator (ffc.native.noise); for the linear FMU, also from the
ZOH model (ffcore.discretize, another method).
The FMU is built once per session in a temporary folder.
"""

import ctypes
import json
import shutil
import subprocess
import zipfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")

from fmpy import extract, read_model_description, simulate_fmu  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import (  # noqa: E402
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Error,
)
from fmpy.model_description import read_build_description  # noqa: E402
from fmpy.util import read_csv  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

from ffc.cli import main  # noqa: E402
from ffc.native import build_native_plant, find_c_compiler  # noqa: E402
from ffc.native.codegen import C_SOURCES  # noqa: E402
from ffc.native.fmi_headers import fmi2_cosimulation_functions, header_dir  # noqa: E402
from ffc.native.noise import native_measure  # noqa: E402
from ffcore import ContinuousModel, design, load_model, make_profile  # noqa: E402
from ffcore.modelfile import default_model_path  # noqa: E402
from ffcore.plant import HARDWARE_LIKE, LINEAR, PhysicalPlant, PlantParams  # noqa: E402
from ffcore.spec import PLANT_LINEAR_SWITCH  # noqa: E402

from conftest import A_300G, native_available, shared_tool  # noqa: E402
from oracles import loud_dlsim  # noqa: E402
from ffc.cosim import CosimSetup, inspect_fmu, run_trials  # noqa: E402
from ffc.cosim import drive as ffc_drive  # noqa: E402

HEADER_DIR = header_dir()  # the official FMI headers (fmpy/c-code)
DT = 1e-5
TOL_M = 1e-9  # the bound, where the two are not the same computation (the ZOH model, noise draws)

pytestmark = pytest.mark.skipif(not native_available(), reason="no C compiler ($CC, cc, gcc) to build the native FMU")


# --------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="session")
def native_fmu(tmp_path_factory):
    return build_native_plant(tmp_path_factory.mktemp("native"))


@pytest.fixture(scope="session")
def native(native_fmu, tmp_path_factory):
    """(extracted folder, model description, {name: value reference})."""
    md = read_model_description(str(native_fmu))
    folder = extract(str(native_fmu), str(tmp_path_factory.mktemp("native_x")))
    return folder, md, {v.name: v.valueReference for v in md.modelVariables}


@pytest.fixture(scope="session")
def linear_fmu(tmp_path_factory):
    """Built through the CLI: ffc export-fmu MODEL.json --linear."""
    out = tmp_path_factory.mktemp("native_linear") / "Linear.fmu"
    assert main(["export-fmu", str(default_model_path()), "--out", str(out), "--linear", "--quiet"]) == 0
    return out


@pytest.fixture(scope="module")
def aci_command(d100):
    p = make_profile("trapezoid", 500e-6, 2.0, A_300G)
    return design("aci", d100, p, epsilon=1e-6, horizon_s=10e-3).command[:400]


class LogCapture:
    """fmi2CallbackFunctions whose logger records (status, category, message)."""

    def __init__(self):
        self.messages = []

        def logger(env, instance, status, category, message):
            self.messages.append((status, category.decode(), message.decode()))

        libc = ctypes.CDLL(None)
        libc.calloc.restype, libc.calloc.argtypes = ctypes.c_void_p, [ctypes.c_size_t, ctypes.c_size_t]
        libc.free.argtypes = [ctypes.c_void_p]
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(libc.calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(libc.free)

    def text(self):
        return "\n".join(m for _, _, m in self.messages)


@contextmanager
def plant_fmu(native, *, name="plant", reals=None, integers=None, callbacks=None, initialize=True):
    """An instantiated (and by default initialized) FMU2Slave; terminated and freed in finally."""
    folder, md, vr = native
    s = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName=name)
    s.instantiate(callbacks=callbacks)
    initialized = False
    try:
        if initialize:
            s.setupExperiment(startTime=0.0)
            for k, value in (reals or {}).items():
                s.setReal([vr[k]], [value])
            for k, value in (integers or {}).items():
                s.setInteger([vr[k]], [value])
            s.enterInitializationMode()
            s.exitInitializationMode()
            initialized = True
        yield s
    finally:
        try:
            if initialized:
                s.terminate()
        finally:
            s.freeInstance()


def run(s, vr, u, *, splits=None, t0=0.0):
    """Outputs at t_k (before u[k] acts), stepping with dt or with the given random sub-steps."""
    y, v = np.empty(u.size), np.empty(u.size)
    t = t0
    rng = np.random.default_rng(splits) if splits is not None else None
    for k, uk in enumerate(u):
        y[k], v[k] = s.getReal([vr["position_m"], vr["velocity_m_s"]])
        s.setReal([vr["command_m"]], [float(uk)])
        if rng is None:
            s.doStep(t, DT)
            t += DT
        else:
            cuts = np.sort(rng.uniform(0, DT, 2))
            for a, b in zip(np.r_[0.0, cuts], np.r_[cuts, DT]):
                if b - a > 1e-12:
                    s.doStep(t, b - a)
                    t += b - a
    return y, v


# --------------------------------------------------------------------------- agreement with ffcore
def test_friction_matches_ffcore(native, paper_model, aci_command):
    ref = PhysicalPlant(paper_model, HARDWARE_LIKE).simulate(aci_command, DT)
    with plant_fmu(native) as s:
        y, v = run(s, native[2], aci_command)
    np.testing.assert_array_equal(y, ref.position)  # one engine: the same doubles
    np.testing.assert_array_equal(v, ref.velocity)
    assert np.ptp(ref.position - PhysicalPlant(paper_model, LINEAR).simulate(aci_command, DT).position) > 1e-7  # friction acts


def test_linear_part_matches_ffcore_with_friction_off(native, paper_model, aci_command):
    off = {"coulomb_n": 0.0, "stribeck_n": 0.0, "input_delay_s": 0.0}
    ref = PhysicalPlant(paper_model, HARDWARE_LIKE.with_values(**off)).simulate(aci_command, DT)
    with plant_fmu(native, reals=off) as s:
        y, _ = run(s, native[2], aci_command)
    np.testing.assert_array_equal(y, ref.position)


def test_linear_fmu_is_the_model(linear_fmu, tmp_path, d100, paper_model, aci_command):
    md = read_model_description(str(linear_fmu))
    nat = (extract(str(linear_fmu), str(tmp_path / "x")), md, {v.name: v.valueReference for v in md.modelVariables})
    with plant_fmu(nat) as s:
        y, _ = run(s, nat[2], aci_command)
    np.testing.assert_array_equal(y, PhysicalPlant(paper_model, LINEAR, engine="python").simulate(aci_command, DT).position)
    assert np.max(np.abs(y - d100.simulate(aci_command))) < TOL_M  # the ZOH model itself
    start = {v.name: v.start for v in md.modelVariables if v.causality == "parameter"}
    assert float(start["coulomb_n"]) == 0.0 and float(start["mode_frequency_shift"]) == 0.0


def test_any_model_file_through_the_cli(tmp_path, aci_command):
    """Another model (3 poles, one real; a zero): ffc export-fmu with friction set on the command line."""
    model = {"schema": "ffcore.model/1", "name": "small-stage", "poles_rad_s": [{"re": -3000.0, "im": 20000.0},
             {"re": -3000.0, "im": -20000.0}, -15000.0], "zeros_rad_s": [40000.0], "dc_gain": 1.0}
    (tmp_path / "small.json").write_text(json.dumps(model))
    out = tmp_path / "Small.fmu"
    assert main(["export-fmu", str(tmp_path / "small.json"), "--out", str(out), "--linear", "--name", "SmallStage",
                 "--plant-param", "coulomb_n=4", "--plant-param", "input_delay_s=3e-6", "--quiet"]) == 0
    md = read_model_description(str(out))
    assert md.coSimulation.modelIdentifier == "SmallStage" and validate_fmu(str(out)) == []
    nat = (extract(str(out), str(tmp_path / "x")), md, {v.name: v.valueReference for v in md.modelVariables})
    params = LINEAR.with_values(coulomb_n=4.0, input_delay_s=3e-6)
    ref = PhysicalPlant(ContinuousModel.from_data(load_model(tmp_path / "small.json")), params)
    with plant_fmu(nat) as s:
        y, _ = run(s, nat[2], aci_command[:200])
    np.testing.assert_array_equal(y, ref.simulate(aci_command[:200], DT).position)
    assert (tmp_path / "Small_ref.csv").exists()


def test_irregular_steps_give_the_same_result(native, paper_model, aci_command):
    plant = PhysicalPlant(paper_model, HARDWARE_LIKE, engine="python")
    ref = plant.simulate(aci_command[:200], DT).position
    with plant_fmu(native) as s:
        y, _ = run(s, native[2], aci_command[:200], splits=3)
    assert np.max(np.abs(y - ref)) < 1e-13  # other steps, other roundings (measured 6e-15 m)
    # the same steps in ffcore's pure-Python engine: the same doubles
    st, same = plant.start(), []
    rng = np.random.default_rng(3)
    for uk in aci_command[:200]:
        same.append(st.position)
        cuts = np.sort(rng.uniform(0, DT, 2))
        for a, b in zip(np.r_[0.0, cuts], np.r_[cuts, DT]):
            if b - a > 1e-12:
                st.advance(float(uk), b - a)
    np.testing.assert_array_equal(y, same)


def test_noise_and_quantization(native, paper_model, aci_command):
    p = HARDWARE_LIKE.with_values(noise_std_m=2e-8, noise_seed=7, quantization_m=5e-9)
    rec = PhysicalPlant(paper_model, p).simulate(aci_command[:150], DT, trial=3)
    with plant_fmu(native, reals={"noise_std_m": 2e-8, "quantization_m": 5e-9},
                   integers={"noise_seed": 7, "trial": 3}) as s:
        y, _ = run(s, native[2], aci_command[:150])
    expected = native_measure(rec.true_position, noise_std_m=2e-8, quantization_m=5e-9, noise_seed=7, trial=3)
    np.testing.assert_allclose(y, expected, rtol=0, atol=1e-15)
    assert np.allclose(y / 5e-9, np.round(y / 5e-9))
    assert 1.2e-8 < np.std(y - rec.true_position) < 3e-8
    # quantization alone is ffcore's own measure
    q = HARDWARE_LIKE.with_values(quantization_m=1e-8)
    with plant_fmu(native, reals={"quantization_m": 1e-8}) as s:
        yq, _ = run(s, native[2], aci_command[:150])
    np.testing.assert_array_equal(yq, PhysicalPlant(paper_model, q).simulate(aci_command[:150], DT).position)


# --------------------------------------------------------------------------- FMI behaviour
def test_fmpy_validate_finds_no_problems(native_fmu):
    assert validate_fmu(str(native_fmu)) == []
    (config,) = read_build_description(str(native_fmu))
    assert config.modelIdentifier == "StagePlantNative"
    assert config.sourceFileSets[0].sourceFiles == list(C_SOURCES)


def test_simulate_fmu_reproduces_the_reference_csv(native_fmu):
    stem = str(native_fmu)[:-4]
    opts = dict(line.split(",") for line in Path(stem + "_ref.opt").read_text().splitlines())
    ref = read_csv(stem + "_ref.csv")
    r = simulate_fmu(str(native_fmu), input=read_csv(stem + "_in.csv"), output_interval=float(opts["StepSize"]),
                     stop_time=float(opts["StopTime"]))
    assert r.size == ref.size
    np.testing.assert_array_equal(r["time"], ref["time"])
    np.testing.assert_array_equal(r["position_m"], ref["position_m"])
    assert np.max(np.abs(ref["position_m"])) > 400e-6  # the run moves


def test_model_description_keeps_the_contract(native):
    _, md, _ = native
    assert md.modelName == md.coSimulation.modelIdentifier == "StagePlantNative"
    by = {v.name: v for v in md.modelVariables}
    assert set(by) == {"command_m", "position_m", "velocity_m_s", "trial", *PlantParams.names()}
    cmd, pos, vel = by["command_m"], by["position_m"], by["velocity_m_s"]
    assert (cmd.causality, cmd.variability, cmd.unit, cmd.description) == ("input", "continuous", "m",
                                                                            "Position command [m]")
    assert (pos.causality, pos.initial, pos.unit, pos.description) == ("output", "exact", "m",
                                                                       "Measured stage position [m]")
    assert (vel.unit, vel.description) == ("m/s", "Stage velocity [m/s]")
    for name in PlantParams.names():
        v = by[name]
        assert (v.causality, v.variability, v.initial) == ("parameter", "fixed", "exact")
        assert v.type == ("Integer" if name == "noise_seed" else "Real")
        assert float(v.start) == getattr(HARDWARE_LIKE, name), name
    assert by["coulomb_n"].unit == "N" and by["viscous_n_s_m"].unit == "N.s/m" and by["servo_bandwidth_hz"].unit == "Hz"
    assert by["trial"].type == "Integer" and int(by["trial"].start) == 0


def test_get_set_and_serialized_state_reproduce_the_future(native, aci_command):
    vr = native[2]
    with plant_fmu(native) as s:
        run(s, vr, aci_command[:50])
        state = s.getFMUstate()
        blob = s.serializeFMUstate(state)
        a, _ = run(s, vr, aci_command[50:120], t0=50 * DT)
        s.setFMUstate(state)
        b, _ = run(s, vr, aci_command[50:120], t0=50 * DT)
        s.freeFMUstate(state)
        restored = s.deSerializeFMUstate(blob)
        s.setFMUstate(restored)
        c, _ = run(s, vr, aci_command[50:120], t0=50 * DT)
        s.freeFMUstate(restored)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)


def test_two_instances_are_independent(native, paper_model, aci_command):
    vr = native[2]
    u = aci_command[:150]
    ref_a = PhysicalPlant(paper_model, HARDWARE_LIKE).simulate(u, DT).position
    ref_b = PhysicalPlant(paper_model, HARDWARE_LIKE.with_values(coulomb_n=0.0, stribeck_n=0.0)).simulate(-u, DT).position
    with plant_fmu(native, name="a") as a, plant_fmu(native, name="b", reals={"coulomb_n": 0.0, "stribeck_n": 0.0}) as b:
        ya, yb = np.empty(u.size), np.empty(u.size)
        for k, uk in enumerate(u):  # interleaved
            ya[k] = a.getReal([vr["position_m"]])[0]
            yb[k] = b.getReal([vr["position_m"]])[0]
            a.setReal([vr["command_m"]], [float(uk)])
            b.setReal([vr["command_m"]], [-float(uk)])
            a.doStep(k * DT, DT)
            b.doStep(k * DT, DT)
    np.testing.assert_array_equal(ya, ref_a)
    np.testing.assert_array_equal(yb, ref_b)


def test_reset_starts_over_with_the_start_values(native, aci_command):
    vr = native[2]
    with plant_fmu(native, reals={"coulomb_n": 1.0}) as s:
        first, _ = run(s, vr, aci_command[:80])
        s.reset()
        assert s.getReal([vr["coulomb_n"]]) == [6.0] and s.getReal([vr["command_m"]]) == [0.0]
        s.setupExperiment(startTime=0.0)
        s.setReal([vr["coulomb_n"]], [1.0])
        s.enterInitializationMode()
        s.exitInitializationMode()
        again, _ = run(s, vr, aci_command[:80])
    np.testing.assert_array_equal(first, again)


@pytest.mark.parametrize("reals, integers, expected", [
    ({"coulomb_n": -1.0}, {}, "plant parameter coulomb_n = -1 is invalid; expected a finite number >= 0"),
    ({"substep_s": 0.0}, {}, "substep_s = 0 is invalid"),
    ({}, {"noise_seed": -3}, "noise_seed = -3 is invalid; expected an integer >= 0"),
    ({"substep_s": 1e-4}, {}, "substep_s = 0.0001 s is too long for the friction slope"),
    ({"mode_frequency_shift": 0.03}, {}, "--plant-param mode_frequency_shift=0.03"),
])
def test_bad_parameter_is_refused_at_initialization(native, reals, integers, expected):
    log = LogCapture()
    folder, md, vr = native
    with plant_fmu(native, callbacks=log.callbacks, initialize=False) as s:
        s.setupExperiment(startTime=0.0)
        for k, value in reals.items():
            s.setReal([vr[k]], [value])
        for k, value in integers.items():
            s.setInteger([vr[k]], [value])
        s.enterInitializationMode()
        with pytest.raises(FMICallException) as err:
            s.exitInitializationMode()
        assert err.value.status == 3  # fmi2Error
        assert expected in log.text()
        assert all(status == 3 and cat == "logStatusError" for status, cat, _ in log.messages)
        with pytest.raises(FMICallException):  # the error state refuses stepping
            s.doStep(0.0, DT)


def test_misuse_is_refused_with_a_reason(native):
    log = LogCapture()
    vr = native[2]
    with plant_fmu(native, callbacks=log.callbacks) as s:
        for call, expected in [
            (lambda: s.setReal([vr["position_m"]], [1.0]), "position_m is an output"),
            (lambda: s.setReal([vr["coulomb_n"]], [1.0]), "coulomb_n is a fixed parameter"),
            (lambda: s.setReal([vr["command_m"]], [float("nan")]), "command_m = nan is not finite"),
            (lambda: s.getReal([999]), "no Real variable has value reference 999"),
            (lambda: s.doStep(5e-5, DT), "currentCommunicationPoint = 5e-05 s, but this instance is at t = 0 s"),
            (lambda: s.doStep(0.0, -DT), "communicationStepSize = -1e-05 s; expected a positive"),
            (lambda: s.doStep(0.0, 5e-16), "communicationStepSize = 5e-16 s is shorter than the plant's time quantum"),
            (lambda: s.doStep(0.0, 1e9), "the step would take the plant's clock past its range"),
            (lambda: s.setupExperiment(startTime=0.0), "fmi2SetupExperiment is not allowed in step mode"),
        ]:
            with pytest.raises(FMICallException):
                call()
            assert expected in log.messages[-1][2]
        s.doStep(0.0, DT)  # nothing was changed by the refused calls


# --------------------------------------------------------------------------- an output past the float range
def _loud_error(loud_model_file) -> str:
    """What PlantState.advance says of the loud stage (tests/oracles.py) under a 1e300 m command from rest: the
    words the FMU must log. test_engine.loud_premises says why its output, not its state, leaves the range."""
    from ffcore.errors import SimulationError

    st = PhysicalPlant(ContinuousModel.from_data(load_model(loud_model_file)), LINEAR).start()
    with pytest.raises(SimulationError) as exc:
        st.advance(1e300, DT)
    return str(exc.value)


def test_a_non_finite_output_is_fmi2error_and_the_error_state(loud_native_fmu, loud_model_file, tmp_path):
    """fmi2DoStep refuses an output past the float range from a finite state with fmi2Error, logs the
    in-process plant's words after its own "fmi2DoStep at t = ... s: ", and stays in the error state (FMI 2.0,
    2.1.3): the next doStep is refused, fmi2Reset starts over. A 1e200 m command steps on: positions and
    velocities those of scipy's dlsim."""
    md = read_model_description(str(loud_native_fmu))
    nat = (extract(str(loud_native_fmu), str(tmp_path / "x")), md, {v.name: v.valueReference for v in md.modelVariables})
    vr = nat[2]
    log = LogCapture()
    with plant_fmu(nat, callbacks=log.callbacks) as s:
        s.setReal([vr["command_m"]], [1e300])
        with pytest.raises(FMICallException) as exc:
            s.doStep(0.0, DT)
        assert exc.value.status == fmi2Error
        assert log.messages[-1] == (fmi2Error, "logStatusError", "fmi2DoStep at t = 0 s: " + _loud_error(loud_model_file))
        with pytest.raises(FMICallException):
            s.doStep(DT, DT)
        assert "fmi2DoStep is not allowed in the error state" in log.messages[-1][2]
        s.reset()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        y, v = run(s, vr, np.full(60, 1e200))
    y_ref, v_ref = loud_dlsim(np.full(60, 1e200), DT)
    np.testing.assert_allclose(y, y_ref, rtol=0, atol=1e-9 * np.abs(y_ref).max())
    np.testing.assert_allclose(v, v_ref, rtol=0, atol=1e-9 * np.abs(v_ref).max())


def test_fmusim_stops_at_a_non_finite_output_with_the_reason(loud_native_fmu, loud_model_file, tmp_path):
    """The Reference FMUs' fmusim (../shared/tools): the 1e300 m command ends the run with fmi2Error (exit
    status 3, the FMU's line as its [Error]) after the first row; the 1e200 m one runs clean, its CSV that of
    scipy's dlsim."""
    from ffc import hosts

    shared_tool("fmusim")
    n = 20
    for command in ("1e300", "1e200"):
        (tmp_path / f"in{command}.csv").write_text("time,command_m\n" + "".join(f"{k * DT!r},{command}\n"
                                                                                for k in range(n + 1)))
    bad = hosts.run_fmusim(loud_native_fmu, stop=n * DT, step=DT, output=tmp_path / "bad.csv",
                           input_csv=tmp_path / "in1e300.csv")
    assert bad.returncode == 3 and bad.errors == ["[Error] fmi2DoStep at t = 0 s: " + _loud_error(loud_model_file)], \
        bad.describe()
    assert read_csv(str(tmp_path / "bad.csv"))["time"].tolist() == [0.0]
    good = hosts.run_fmusim(loud_native_fmu, stop=n * DT, step=DT, output=tmp_path / "good.csv",
                            input_csv=tmp_path / "in1e200.csv")
    assert good.clean, good.describe()
    out = read_csv(str(tmp_path / "good.csv"))
    y_ref, v_ref = loud_dlsim(np.full(n + 1, 1e200), DT)
    np.testing.assert_allclose(out["position_m"], y_ref, rtol=0, atol=1e-9 * np.abs(y_ref).max())
    np.testing.assert_allclose(out["velocity_m_s"], v_ref, rtol=0, atol=1e-9 * np.abs(v_ref).max())


# --------------------------------------------------------------------------- no Python in the host
HOST_C = r"""
/* A minimal FMI 2.0 co-simulation host: dlopen + dlsym + the official FMI 2.0 types header, no Python. */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2FunctionTypes.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    va_list ap;
    (void)env;
    fprintf(stderr, "[%s %d %s] ", name, (int)status, category);
    va_start(ap, message);
    vfprintf(stderr, message, ap);
    va_end(ap);
    fputc('\n', stderr);
}

#define LOAD(T, f) T *f = (T *)dlsym(lib, #f); if (!f) { fprintf(stderr, "missing %s\n", #f); return 2; }
#define OK(call) if ((call) != fmi2OK) { fprintf(stderr, "failed: %s\n", #call); return 3; }

int main(int argc, char **argv)
{
    /* host LIB GUID IN.csv OUT.csv DT VR_COMMAND VR_POSITION VR_VELOCITY */
    void *lib;
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c;
    fmi2ValueReference vr_u, vr_out[2];
    double dt, t, u, y[2];
    char line[256];
    long k = 0;
    FILE *in, *out, *maps;
    int python = 0;
    if (argc != 9) { fprintf(stderr, "usage\n"); return 1; }
    dt = atof(argv[5]);
    vr_u = (fmi2ValueReference)atoi(argv[6]);
    vr_out[0] = (fmi2ValueReference)atoi(argv[7]);
    vr_out[1] = (fmi2ValueReference)atoi(argv[8]);
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 2; }
    {
        LOAD(fmi2InstantiateTYPE, fmi2Instantiate)
        LOAD(fmi2SetupExperimentTYPE, fmi2SetupExperiment)
        LOAD(fmi2EnterInitializationModeTYPE, fmi2EnterInitializationMode)
        LOAD(fmi2ExitInitializationModeTYPE, fmi2ExitInitializationMode)
        LOAD(fmi2GetRealTYPE, fmi2GetReal)
        LOAD(fmi2SetRealTYPE, fmi2SetReal)
        LOAD(fmi2DoStepTYPE, fmi2DoStep)
        LOAD(fmi2TerminateTYPE, fmi2Terminate)
        LOAD(fmi2FreeInstanceTYPE, fmi2FreeInstance)
        LOAD(fmi2GetVersionTYPE, fmi2GetVersion)
        if (strcmp(fmi2GetVersion(), "2.0") != 0) return 4;
        c = fmi2Instantiate("host", fmi2CoSimulation, argv[2], "file:///nowhere", &cb, fmi2False, fmi2False);
        if (!c) { fprintf(stderr, "instantiate failed\n"); return 3; }
        OK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0))
        OK(fmi2EnterInitializationMode(c))
        OK(fmi2ExitInitializationMode(c))
        in = fopen(argv[3], "r");
        out = fopen(argv[4], "w");
        if (!in || !out || !fgets(line, sizeof line, in)) return 5;
        fprintf(out, "time,position_m,velocity_m_s\n");
        while (fgets(line, sizeof line, in)) {
            if (sscanf(line, "%lf,%lf", &t, &u) != 2) return 6;
            OK(fmi2GetReal(c, vr_out, 2, y))
            fprintf(out, "%.17g,%.17g,%.17g\n", k * dt, y[0], y[1]);
            OK(fmi2SetReal(c, &vr_u, 1, &u))
            OK(fmi2DoStep(c, k * dt, dt, fmi2True))
            k++;
        }
        fclose(in);
        fclose(out);
        OK(fmi2Terminate(c))
        fmi2FreeInstance(c);
    }
    maps = fopen("/proc/self/maps", "r");
    while (maps && fgets(line, sizeof line, maps)) {
        if (strstr(line, "python")) python = 1;
    }
    if (maps) fclose(maps);
    printf("steps %ld python-in-process %s\n", k, python ? "yes" : "no");
    dlclose(lib);
    return 0;
}
"""


@pytest.fixture(scope="session")
def c_host(tmp_path_factory):
    folder = tmp_path_factory.mktemp("host")
    (folder / "host.c").write_text(HOST_C)
    cc = find_c_compiler()
    subprocess.run([*cc, "-std=c99", "-Wall", "-Wextra", "-Werror", "-I", str(HEADER_DIR), "-o", "host", "host.c",
                    "-ldl"], cwd=folder, check=True, capture_output=True, text=True)
    return folder / "host"


def run_host(host, library, native_fmu, md, vr, out):
    stem = str(native_fmu)[:-4]
    r = subprocess.run([str(host), str(library), md.guid, stem + "_in.csv", str(out), repr(DT),
                        str(vr["command_m"]), str(vr["position_m"]), str(vr["velocity_m_s"])],
                       capture_output=True, text=True, timeout=60, env={"PATH": "/usr/bin:/bin"})
    assert r.returncode == 0, r.stderr
    return r.stdout


def test_c_host_without_python_reproduces_the_reference(c_host, native_fmu, native, tmp_path):
    folder, md, vr = native
    library = Path(folder) / "binaries" / "linux64" / "StagePlantNative.so"
    stdout = run_host(c_host, library, native_fmu, md, vr, tmp_path / "out.csv")
    assert "python-in-process no" in stdout
    ldd = subprocess.run(["ldd", str(c_host)], capture_output=True, text=True).stdout
    assert "python" not in ldd
    got, ref = read_csv(str(tmp_path / "out.csv")), read_csv(str(native_fmu)[:-4] + "_ref.csv")
    assert got.size == ref.size
    np.testing.assert_array_equal(got["position_m"], ref["position_m"])
    np.testing.assert_array_equal(got["velocity_m_s"], ref["velocity_m_s"])


def test_sources_alone_compile_to_the_same_plant(c_host, native_fmu, native, tmp_path):
    """A user elsewhere: unzip sources/, compile what buildDescription.xml lists, run."""
    folder, md, vr = native
    with zipfile.ZipFile(native_fmu) as zf:
        for name in zf.namelist():
            if name.startswith("sources/"):
                zf.extract(name, tmp_path)
    (config,) = read_build_description(str(native_fmu))
    src = tmp_path / "sources"
    r = subprocess.run([*find_c_compiler(), "-shared", "-fPIC", "-O2", "-std=c99", "-ffp-contract=off", "-Wall", "-Wextra",
                        "-pedantic", "-o", "mine.so", *config.sourceFileSets[0].sourceFiles, "-lm"],
                       cwd=src, capture_output=True, text=True)
    assert r.returncode == 0 and r.stderr == "", r.stderr  # no warnings either
    run_host(c_host, src / "mine.so", native_fmu, md, vr, tmp_path / "out.csv")
    ref = read_csv(str(native_fmu)[:-4] + "_ref.csv")
    np.testing.assert_array_equal(read_csv(str(tmp_path / "out.csv"))["position_m"], ref["position_m"])


@pytest.mark.skipif(shutil.which("nm") is None, reason="needs nm")
def test_binary_exports_exactly_the_fmi2_functions(native):
    folder = native[0]
    nm = subprocess.run(["nm", "-D", "--defined-only", str(Path(folder) / "binaries/linux64/StagePlantNative.so")],
                        capture_output=True, text=True, check=True).stdout
    names = {line.split()[-1] for line in nm.splitlines() if line.split()[-2] in "TtDdBbRr"}
    declared = fmi2_cosimulation_functions()
    assert len(declared) == 34  # every FMI 2.0 common and co-simulation function (FMI 2.0, sections 2.1 and 4.2)
    assert names == declared


# --------------------------------------------------------------------------- against the pythonfmu plant
def _drive(path, u, params):
    info = inspect_fmu(path, role="plant", inputs=["command_m"], outputs=["position_m"])
    return ffc_drive(info, u, DT, plant_input="command_m", plant_output="position_m", plant_params=params)


@pytest.mark.parametrize("params", [{}, {"coulomb_n": 0.0, "stribeck_n": 0.0}], ids=["friction", "no-friction"])
def test_native_matches_the_pythonfmu_plant_fmu(native_fmu, fmu_dir, aci_command, params):
    y_native = _drive(native_fmu, aci_command, params)
    y_python = _drive(fmu_dir / "StagePlant.fmu", aci_command, params)
    np.testing.assert_array_equal(y_native, y_python)  # the same engine behind both


def test_variables_match_the_pythonfmu_plant_fmu(native_fmu, fmu_dir):
    """Names, causality, variability, units and descriptions: one contract for both plant FMUs.

    Except the pythonfmu plant's run-time switch ``linear`` (the identified model itself): the native plant
    bakes its linear part (with its mismatch) when it is generated, so its linear stage is generated as
    such (``ffc export-fmu M.json --linear``) rather than switched at run time."""
    def table(path):
        md = read_model_description(str(path))
        units = {v.name: v.unit for v in md.modelVariables}
        return {v.name: (v.type, v.causality, v.variability, units[v.name] if v.type == "Real" else None, v.description)
                for v in md.modelVariables if v.name != "model_file"}
    python = table(fmu_dir / "StagePlant.fmu")
    assert python.pop(PLANT_LINEAR_SWITCH)[:2] == ("Boolean", "parameter")
    assert table(native_fmu) == python


def test_controller_learns_on_the_native_plant_through_cosim(native_fmu, fmu_dir, tmp_path):
    def learn(plant, folder):
        setup = CosimSetup.load(plant, fmu_dir / "ILCController.fmu",
                                controller_params={"learning_state_file": str(folder / "ls.json")})
        return run_trials(setup, 4, progress=lambda _m: None)
    (tmp_path / "n").mkdir()
    (tmp_path / "p").mkdir()
    native_trials = learn(native_fmu, tmp_path / "n")
    python_trials = learn(fmu_dir / "StagePlant.fmu", tmp_path / "p")
    for a, b in zip(native_trials, python_trials):
        assert a.trial == b.trial
        assert np.max(np.abs(a.position - b.position)) <= TOL_M
        assert abs(a.max_abs_error_m - b.max_abs_error_m) <= TOL_M
    assert native_trials[-1].settle_s <= 0.86e-3 + 1e-12
