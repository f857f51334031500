"""The master with an FMI 3.0 co-simulation plant: the Kestrel test servo (tests/vendor/fmi3_servo).

The servo is C written for these tests (not generated from ffcore), built here with the C
compiler. Reference numbers come from the closed-form step response of the second-order loop
(wn, zeta; e.g. Ogata, Modern Control Engineering, eq. 5-10) sampled the way the drive samples,
never from the FMU itself.
"""

import math
import re
import shutil
import subprocess
import sys
import zipfile

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

from ffc.cosim import CosimSetup, FMUError, Slave, drive, inspect_fmu, run_trials
from ffcore import load_model

from conftest import KESTREL_MOVE, native_available
from vendor.fmi3_servo.build import MODEL_FILE, build_fmi3_servo, compile_servo, instantiation_token

pytestmark = pytest.mark.skipif(not native_available(), reason="no C compiler ($CC, cc, gcc) to build the FMI 3.0 test servo")

T_LOOP = 1 / 25e3           # the drive's loop period (loop_rate_hz default) [s]
WN = 2 * math.pi * 400.0    # wn_hz default [rad/s]
ZETA = 0.8


@pytest.fixture(scope="module")
def kestrel(fmi3_servo_fmu):
    return fmi3_servo_fmu


def step_response(t, amplitude):
    """Closed-form unit-step response of wn^2 / (s^2 + 2 zeta wn s + wn^2), 0 < zeta < 1."""
    wd = WN * math.sqrt(1 - ZETA**2)
    return amplitude * (1 - np.exp(-ZETA * WN * t) * (np.cos(wd * t) + ZETA / math.sqrt(1 - ZETA**2) * np.sin(wd * t)))


def latest_tick(t):
    """Time of the drive's latest tick at or before t (its outputs change only at ticks)."""
    return np.floor(t / T_LOOP + 1e-6) * T_LOOP


def _tampered(src, dst, *, drop=()):
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            if not any(item.filename.startswith(d) for d in drop):
                zout.writestr(item, zin.read(item.filename))
    return dst


# ---------------------------------------------------------------------- (1) the FMU itself
def test_fmu_validates_and_builds_reproducibly(kestrel, tmp_path):
    assert validate_fmu(str(kestrel)) == []
    md = read_model_description(str(kestrel), validate=True)      # FMI 3.0 XSD
    assert md.fmiVersion == "3.0" and md.coSimulation.modelIdentifier == "KestrelServo"
    assert re.fullmatch(r"\{[0-9a-f]{8}-([0-9a-f]{4}-){3}[0-9a-f]{12}\}", md.guid) and md.guid == instantiation_token()
    with zipfile.ZipFile(kestrel) as zf:
        assert sorted(zf.namelist()) == ["binaries/x86_64-linux/KestrelServo.so", "modelDescription.xml",
                                         "sources/buildDescription.xml", "sources/fmi3FunctionTypes.h",
                                         "sources/fmi3Functions.h", "sources/fmi3PlatformTypes.h", "sources/servo.c",
                                         "sources/servo_token.h"]
    assert build_fmi3_servo(tmp_path).read_bytes() == kestrel.read_bytes()   # same sources, same bytes


def test_binary_exports_exactly_what_fmpy_binds(kestrel, tmp_path):
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("nm (binutils) not available")
    extract(str(kestrel), str(tmp_path))
    so = tmp_path / "binaries" / "x86_64-linux" / "KestrelServo.so"
    out = subprocess.run([nm, "-D", "--defined-only", str(so)], capture_output=True, text=True, check=True).stdout
    exported = {line.split()[-1] for line in out.splitlines() if line.split()[1:2] == ["T"]}
    bound = {name for name in dir(FMU3Slave) if name.startswith("fmi3")}
    assert len(bound) > 70 and exported == bound


def test_no_global_mutable_state(tmp_path):
    objdump = shutil.which("objdump")
    if objdump is None:
        pytest.skip("objdump (binutils) not available")
    obj = compile_servo(tmp_path / "servo.o", extra_flags=("-c",))
    headers = subprocess.run([objdump, "-h", str(obj)], capture_output=True, text=True, check=True).stdout
    writable = {}
    for line in headers.splitlines():
        f = line.split()
        if len(f) >= 3 and f[0].isdigit():
            name, size = f[1], int(f[2], 16)
            if (name in (".data", ".bss") or name.startswith((".data.", ".bss."))) and not name.startswith(".data.rel.ro"):
                writable[name] = size
    assert writable and all(size == 0 for size in writable.values()), writable
    symbols = subprocess.run([objdump, "-t", str(obj)], capture_output=True, text=True, check=True).stdout
    assert "*COM*" not in symbols


# ---------------------------------------------------------------------- (2) inspect_fmu
def test_inspect_fmu_accepts_it_and_refuses_it_without_binary(kestrel, tmp_path):
    info = inspect_fmu(kestrel, role="plant", inputs=["setpoint"], outputs=["encoder"],
                       parameters=["wn_hz", "zeta", "loop_rate_hz", "encoder_nm"])
    assert info.fmi3 and info.variable("encoder_nm").type == "Int32"
    with pytest.raises(FMUError, match="'encoder' must be a Real input; it is a Float64 output"):
        inspect_fmu(kestrel, role="plant", inputs=["encoder"], outputs=["encoder"])
    with pytest.raises(FMUError, match="'velocity' cannot be set: its causality is output"):
        inspect_fmu(kestrel, role="plant", parameters=["velocity"])
    nobin = _tampered(kestrel, tmp_path / "nobin.fmu", drop=["binaries/"])
    with pytest.raises(FMUError, match=r"no binary for this platform: 'binaries/x86_64-linux/KestrelServo.so' "
                                       r"is missing \(it has: none\)"):
        inspect_fmu(nobin, role="plant", inputs=["setpoint"], outputs=["encoder"])


# ---------------------------------------------------------------------- (3) drive: step response
@pytest.mark.parametrize("stepping", ["c", "python"])
@pytest.mark.parametrize("h", [T_LOOP, T_LOOP / 4, 15e-6], ids=["loop-period", "quarter-period", "15us"])
def test_step_response_is_the_sampled_closed_form(kestrel, h, stepping):
    """Without friction and quantisation the drive is the exact second-order loop, sampled at its ticks, through
    the C loop and through fmpy's Python calls alike (the servo checks every communication point it is given).

    The master's step need not divide the loop period: with 15 us steps ticks fall inside steps."""
    info = inspect_fmu(kestrel, role="plant", inputs=["setpoint"], outputs=["encoder"])
    n = int(round(8e-3 / h))
    y = drive(info, np.full(n, 100e-6), h, plant_input="setpoint", plant_output="encoder",
              plant_params={"friction_m_s2": 0.0, "encoder_nm": 0}, stepping=stepping)
    t = np.arange(n) * h
    assert np.max(np.abs(y - step_response(latest_tick(t), 100e-6))) < 1e-15


def test_default_servo_friction_and_encoder_stay_within_their_bounds(kestrel):
    """Default parameters: 10 m/s2 friction, 1 nm encoder. |friction| <= a_f at every tick, so the
    position differs from the frictionless loop by at most a_f * ||h||_1 (h the loop's impulse response
    from acceleration to position), plus half an encoder count; at rest the friction is zero."""
    info = inspect_fmu(kestrel, role="plant", inputs=["setpoint"], outputs=["encoder"])
    n = int(round(20e-3 / T_LOOP))
    y = drive(info, np.full(n, 100e-6), T_LOOP, plant_input="setpoint", plant_output="encoder")
    ref = step_response(np.arange(n) * T_LOOP, 100e-6)
    tau = np.linspace(0, 20e-3, 400_001)
    wd = WN * math.sqrt(1 - ZETA**2)
    h1 = np.trapezoid(np.abs(np.exp(-ZETA * WN * tau) * np.sin(wd * tau) / wd), tau)
    dev = np.max(np.abs(y - ref))
    assert 0.5e-6 < dev <= 10.0 * h1 + 0.5e-9                    # the friction is felt, and bounded
    counts = y / 1e-9
    assert np.max(np.abs(counts - np.round(counts))) < 1e-6      # whole encoder counts
    assert abs(y[-1] - 100e-6) <= 1e-9


def test_declared_start_values_are_the_binarys_defaults(kestrel):
    info = inspect_fmu(kestrel, role="plant")
    with Slave(info, "plant") as fmu:
        for name in ("wn_hz", "zeta", "loop_rate_hz", "friction_m_s2", "friction_v_m_s", "encoder_nm", "travel_limit_m"):
            assert fmu.get(name) == float(info.variable(name).start), name
        assert fmu.get("encoder") == 0.0 and fmu.get("velocity") == 0.0


def test_fmi3_calls_directly_through_fmpy(kestrel, tmp_path):
    """Event mode (no events), the state machine, and what the drive refuses, each with its log line."""
    md = read_model_description(str(kestrel))
    extract(str(kestrel), str(tmp_path))
    log = []
    vr = {v.name: v.valueReference for v in md.modelVariables}

    def new(name):
        fmu = FMU3Slave(guid=md.guid, unzipDirectory=str(tmp_path), modelIdentifier="KestrelServo", instanceName=name)
        return fmu

    fmu = new("a")
    assert fmu.getVersion() == "3.0"
    fmu.instantiate(loggingOn=True, eventModeUsed=True, logMessage=lambda env, st, cat, msg: log.append((st, msg.decode())))
    try:
        fmu.enterInitializationMode(startTime=0.0, stopTime=4 * T_LOOP)
        fmu.setFloat64([vr["setpoint"]], [1e-6])
        fmu.exitInitializationMode()
        with pytest.raises(FMICallException):               # Event Mode: no doStep
            fmu.doStep(0.0, T_LOOP)
        assert log[-1] == (3, "fmi3DoStep: not allowed in Event Mode")
        fmu.reset()
        fmu.enterInitializationMode(startTime=0.0, stopTime=4 * T_LOOP)
        fmu.setFloat64([vr["friction_m_s2"]], [0.0])
        fmu.setInt32([vr["encoder_nm"]], [0])
        fmu.exitInitializationMode()
        fmu.updateDiscreteStates()
        fmu.enterStepMode()
        fmu.setFloat64([vr["setpoint"]], [1e-6])
        for k in range(4):
            assert fmu.doStep(k * T_LOOP, T_LOOP) == (False, False, False, (k + 1) * T_LOOP)
        assert fmu.getFloat64([vr["time"]]) == [4 * T_LOOP]
        assert fmu.getFloat64([vr["encoder"]])[0] == pytest.approx(float(step_response(4 * T_LOOP, 1e-6)), abs=1e-20)
        with pytest.raises(FMICallException):
            fmu.doStep(4 * T_LOOP, T_LOOP)
        assert "goes past the stopTime" in log[-1][1]
        with pytest.raises(FMICallException):
            fmu.getFMUState()
        assert log[-1] == (3, "fmi3GetFMUState: not supported by this FMU (co-simulation of scalar Float64/Int32 "
                              "variables only)")
    finally:
        fmu.freeInstance()

    fmu = new("b")
    fmu.instantiate(loggingOn=True, logMessage=lambda env, st, cat, msg: log.append((st, msg.decode())))
    try:
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()                         # no event mode: straight to Step Mode
        fmu.doStep(0.0, T_LOOP)
        with pytest.raises(FMICallException):                # a gap between communication points
            fmu.doStep(3 * T_LOOP, T_LOOP)
        assert "does not continue from the FMU's time" in log[-1][1]
        with pytest.raises(FMICallException):                # after fmi3Error: only Get, Reset, FreeInstance
            fmu.terminate()
        assert log[-1][1].startswith("fmi3Terminate: not allowed in the error state")
        fmu.reset()
        with pytest.raises(FMICallException):
            fmu.setFloat64([vr["encoder"]], [0.0])
        assert log[-1] == (3, "fmi3SetFloat64: value reference 2 is an output and cannot be set")
    finally:
        fmu.freeInstance()

    bad = FMU3Slave(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=str(tmp_path),
                    modelIdentifier="KestrelServo", instanceName="c")
    with pytest.raises(Exception, match="Failed to instantiate"):
        bad.instantiate(loggingOn=True, logMessage=lambda env, st, cat, msg: log.append((st, msg.decode())))
    assert "instantiationToken {00000000-0000-0000-0000-000000000000} does not match" in log[-1][1]
    bad.freeLibrary()


# ---------------------------------------------------------------------- (4) learning through the master
def test_servo_learns_to_settle_through_the_master(fmu_dir, kestrel, tmp_path):
    """The ILC controller FMU (FMI 2.0) against the FMI 3.0 drive, at the controller's 100 kHz:
    4 master steps per drive tick. The nominal model (model.json) has no friction, so trial 0
    creeps in late (about 2.9 ms); from trial 2 on the move settles within 1 um before 2.0 ms.
    (The encoder's 25 kHz staircase keeps |y - y*| a few um while moving: the 100 kHz reference
    cannot be followed between ticks, and learning does not try to.)"""
    setup = CosimSetup.load(kestrel, fmu_dir / "ILCController.fmu", plant_input="setpoint", plant_output="encoder",
                            controller_params={"learning_state_file": str(tmp_path / "ls.json"),
                                               "model_file": str(MODEL_FILE), **KESTREL_MOVE})
    trials = run_trials(setup, 4, progress=lambda _m: None)
    assert trials[0].settle_s is None or trials[0].settle_s > 2.5e-3
    for rec in trials[2:]:
        assert rec.settle_s is not None and rec.settle_s < 2.0e-3
        assert abs(rec.position[-1] - KESTREL_MOVE["length_m"]) < 1e-6
    rms = [t.rms_error_m for t in trials]
    assert all(b < a for a, b in zip(rms, rms[1:]))


def test_servo_learns_the_friction_at_its_loop_rate(fmu_dir, kestrel, tmp_path):
    """Stepped at the drive's own 40 us period the nominal model is exact but for the friction:
    trial 0 misses by more than 1 um; from trial 1 on the whole trajectory tracks within 1 um."""
    setup = CosimSetup.load(kestrel, fmu_dir / "ILCController.fmu", plant_input="setpoint", plant_output="encoder",
                            controller_params={"learning_state_file": str(tmp_path / "ls.json"),
                                               "model_file": str(MODEL_FILE), **KESTREL_MOVE}, step=T_LOOP)
    trials = run_trials(setup, 3, progress=lambda _m: None)
    assert trials[0].max_abs_error_m > 1e-6 and trials[0].settle_s > 2.5e-3
    for rec in trials[1:]:
        assert rec.max_abs_error_m < 1e-6 and rec.settle_s < 2.0e-3
    assert trials[2].max_abs_error_m < trials[1].max_abs_error_m


def test_model_file_is_the_servos_nominal_loop():
    m = load_model(MODEL_FILE)
    assert m.zeros.size == 0 and m.dc_gain == 1.0
    expected = -ZETA * WN + 1j * WN * math.sqrt(1 - ZETA**2)
    assert np.allclose(sorted(m.poles, key=lambda p: p.imag), [expected.conjugate(), expected], rtol=1e-12)


# ---------------------------------------------------------------------- (5) the CLI
def test_cli_cosim_with_the_fmi3_plant(fmu_dir, kestrel, tmp_path):
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "ffc", "cosim", "--plant", str(kestrel),
                        "--controller", str(fmu_dir / "ILCController.fmu"),
                        "--plant-input", "setpoint", "--plant-output", "encoder", "--plant-param", "encoder_nm=10",
                        "--controller-param", f"model_file={MODEL_FILE}",
                        *[f"--controller-param={k}={v}" for k, v in KESTREL_MOVE.items()],
                        "--trials", "2", "--out", str(out), "--quiet"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in out.glob("trial_*.csv")) == ["trial_000.csv", "trial_001.csv"]
    assert (out / "summary.csv").exists() and (out / "figures" / "convergence.png").exists()
    assert (out / "learning_state.json").exists()
    trial = np.loadtxt(out / "trial_001.csv", delimiter=",", skiprows=1)
    counts = trial[:, 2] / 10e-9                                 # position_m in whole 10 nm counts
    assert np.max(np.abs(counts - np.round(counts))) < 1e-6
    assert abs(trial[-1, 2] - KESTREL_MOVE["length_m"]) < 1e-6


# ---------------------------------------------------------------------- (6) refusals through the master
def test_bad_parameter_is_refused_at_exit_initialization_with_the_reason(kestrel):
    info = inspect_fmu(kestrel, role="plant", inputs=["setpoint"], outputs=["encoder"])
    with pytest.raises(FMUError, match=r"fmi3ExitInitializationMode failed .*the FMU logged: fmi3ExitInitializationMode: "
                                       r"wn_hz = 5000 Hz is above loop_rate_hz / 10 = 2500 Hz"):
        drive(info, np.zeros(4), T_LOOP, plant_input="setpoint", plant_output="encoder", plant_params={"wn_hz": 5000})
    with pytest.raises(FMUError) as exc:                        # every problem at once
        drive(info, np.zeros(4), T_LOOP, plant_input="setpoint", plant_output="encoder",
              plant_params={"zeta": 0, "encoder_nm": -1})
    assert "zeta = 0 must be in (0, 10]" in str(exc.value) and "encoder_nm = -1 nm must be in" in str(exc.value)


def test_a_refused_call_is_reported_not_masked_by_terminate(kestrel):
    """Master fix: after fmi3Error the master frees the instance without fmi3Terminate (FMI 3.0, 2.2.3:
    "Otherwise fmi3FreeInstance or fmi3Reset must be called"); this drive refuses Terminate then, and the
    refusal used to replace the real error with 'fmi3Terminate failed'."""
    info = inspect_fmu(kestrel, role="plant", inputs=["setpoint"], outputs=["encoder"])
    u = np.zeros(8)
    u[3] = np.nan
    with pytest.raises(FMUError, match=r"setReal failed .*the FMU logged: fmi3SetFloat64: setpoint = nan m is not a "
                                       r"finite position"):
        drive(info, u, T_LOOP, plant_input="setpoint", plant_output="encoder")
