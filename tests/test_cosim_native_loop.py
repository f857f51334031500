"""The master's C stepping loop (ffc/cosim/native_loop.py): the same trials as the Python loop, bit for bit.

The reference is the master's own Python loop (``stepping="python"``), which makes the same FMI calls
through fmpy; the two must give identical records, learning-state files and errors.
"""

import json
import re
from pathlib import Path

import numpy as np
import pytest
from conftest import native_available

pytestmark = pytest.mark.skipif(not native_available(), reason="no C compiler for the native FMUs and the C loop")

from ffc.cosim import CosimSetup, FMUError, run_trial, run_trials  # noqa: E402


def _records(setup, trials, stepping):
    return run_trials(setup, trials, progress=lambda _m: None, stepping=stepping)


def _same(a, b):
    for x, y in zip(a, b, strict=True):
        assert x.trial == y.trial
        for name in ("time", "command", "position", "tracking_error"):
            np.testing.assert_array_equal(getattr(x, name), getattr(y, name))
        assert (x.settle_s, x.max_abs_error_m, x.rms_error_m) == (y.settle_s, y.max_abs_error_m, y.rms_error_m)


@pytest.mark.parametrize("controller", ["ILCControllerNative.fmu", "ILCControllerNative_fmi3.fmu"])
def test_c_loop_gives_the_python_loops_trials(fmu_dir, tmp_path, controller):
    out = {}
    for stepping in ("python", "c"):
        state = tmp_path / f"{stepping}.json"
        setup = CosimSetup.load(fmu_dir / "StagePlantNative.fmu", fmu_dir / controller,
                                controller_params={"learning_state_file": str(state), "update_law": "norm-optimal"})
        out[stepping] = (_records(setup, 3, stepping), state.read_bytes())
    _same(out["python"][0], out["c"][0])
    assert out["python"][1] == out["c"][1]
    assert json.loads(out["c"][1])["trial"] == 3


def test_c_loop_with_an_fmi3_plant_and_an_fmi2_controller(fmi3_servo_fmu, kestrel_controller_fmu, tmp_path):
    """The Kestrel servo (FMI 3.0, tests/vendor/fmi3_servo) against the native FMI 2.0 controller generated for
    its model."""
    runs = {}
    for stepping in ("python", "c"):
        setup = CosimSetup.load(fmi3_servo_fmu, kestrel_controller_fmu, plant_input="setpoint", plant_output="encoder",
                                controller_params={"learning_state_file": str(tmp_path / f"{stepping}.json")})
        runs[stepping] = _records(setup, 2, stepping)
    _same(runs["python"], runs["c"])
    assert runs["c"][1].max_abs_error_m < runs["c"][0].max_abs_error_m


def test_pythonfmu_fmus_take_the_python_loop(fmu_dir, tmp_path):
    setup = CosimSetup.load(fmu_dir / "StagePlantNative.fmu", fmu_dir / "ILCController.fmu",
                            controller_params={"learning_state_file": str(tmp_path / "ls.json")})
    with pytest.raises(FMUError, match="the C stepping loop cannot run these FMUs: one of them is a pythonfmu FMU"):
        run_trial(setup, stepping="c")
    assert run_trial(setup).trial == 0          # auto: the Python loop
    with pytest.raises(FMUError, match="stepping = 'fast'; expected one of"):
        run_trial(setup, stepping="fast")


def test_a_failing_step_reports_the_same_error_in_both_loops(fmu_dir, tmp_path):
    """The plant's first fmi2DoStep fails (a learning-state file whose command, 1e308 m, overflows the plant's
    state): the same FMUError either way."""
    state = tmp_path / "ls.json"
    plant, ctl = fmu_dir / "StagePlantNative.fmu", fmu_dir / "ILCControllerNative.fmu"
    run_trial(CosimSetup.load(plant, ctl, controller_params={"learning_state_file": str(state)}))
    saved = json.loads(state.read_text())
    saved["command_m"] = [1e308] * len(saved["command_m"])
    state.write_text(json.dumps(saved))
    messages = {}
    for stepping in ("python", "c"):
        with pytest.raises(FMUError) as exc:
            run_trial(CosimSetup.load(plant, ctl, controller_params={"learning_state_file": str(state)}),
                      stepping=stepping)
        messages[stepping] = str(exc.value)
    assert messages["python"] == messages["c"]
    assert "plant FMU 'StagePlantNative.fmu': fmi2DoStep(t=0.0, h=1e-05) failed" in messages["c"]
    assert "the plant state became non-finite" in messages["c"]


def test_a_plant_output_past_the_float_range_ends_the_trial_with_the_plants_reason(fmu_dir, loud_native_fmu,
                                                                                  loud_model_file, tmp_path, capsys):
    """A learning-state file whose command (1e300 m) drives the loud stage (tests/oracles.py: its output, not its
    state, leaves the float range) from the first step: the plant's first fmi2DoStep fails (the native FMU with
    fmi2Error, the pythonfmu StagePlant with fmi2Discard) and the master ends the trial with one FMUError naming
    the plant, the call and the plant's own reason, the same from both loops; ffc cosim exits 2 with that line
    and writes nothing, the learning state untouched."""
    from ffc.cli import main

    state = tmp_path / "ls.json"
    ctl = fmu_dir / "ILCControllerNative.fmu"
    run_trial(CosimSetup.load(fmu_dir / "StagePlantNative.fmu", ctl, controller_params={"learning_state_file": str(state)}))
    saved = json.loads(state.read_text())
    saved["command_m"] = [1e300] * len(saved["command_m"])
    state.write_text(json.dumps(saved))
    before = state.read_bytes()
    reason = ("the plant's output became non-finite (position nan, velocity inf) at t = 1e-05 s while its state "
              "stayed finite: the command 1e+300 m is beyond what this model's output can represent")
    cparams = {"learning_state_file": str(state)}
    messages = {}
    for stepping in ("python", "c"):
        with pytest.raises(FMUError) as exc:
            run_trial(CosimSetup.load(loud_native_fmu, ctl, controller_params=cparams), stepping=stepping)
        messages[stepping] = str(exc.value)
    assert messages["python"] == messages["c"] == (
        "plant FMU 'LoudStage.fmu': fmi2DoStep(t=0.0, h=1e-05) failed (fmi2DoStep failed with status 3 (error).); "
        "the FMU logged: fmi2DoStep at t = 0 s: " + reason)
    with pytest.raises(FMUError) as exc:
        run_trial(CosimSetup.load(fmu_dir / "StagePlant.fmu", ctl, controller_params=cparams,
                                  plant_params={"model_file": str(loud_model_file), "linear": True}))
    assert str(exc.value) == ("plant FMU 'StagePlant.fmu': fmi2DoStep(t=0.0, h=1e-05) failed (fmi2DoStep failed with "
                              "status 2 (discard).); the FMU logged: StagePlant at t = 0.0 s: " + reason)
    capsys.readouterr()
    out = tmp_path / "cosim"
    assert main(["cosim", "--plant", str(loud_native_fmu), "--controller", str(ctl), "--controller-param",
                 f"learning_state_file={state}", "--trials", "2", "--out", str(out), "--quiet"]) == 2
    assert capsys.readouterr().err == f"ffc cosim: error: {messages['c']}\n"
    assert not out.exists() and state.read_bytes() == before


def test_a_state_file_that_cannot_be_written_is_the_same_error_in_both_loops(fmu_dir, tmp_path):
    """The controller's learning-state file cannot be written: its writer thread fails after the trial's last
    step, and fmi2Terminate (which waits for it) fails, the same FMUError either way."""
    if not Path("/proc/self").is_dir():
        pytest.skip("needs /proc to make the write fail")
    messages = {}
    for stepping in ("python", "c"):
        setup = CosimSetup.load(fmu_dir / "StagePlantNative.fmu", fmu_dir / "ILCControllerNative.fmu",
                                controller_params={"learning_state_file": "/proc/self/ffc-ls.json"})
        with pytest.raises(FMUError) as exc:
            run_trial(setup, stepping=stepping)
        messages[stepping] = re.sub(r"json\.[0-9a-f-]+\.tmp", "json.X.tmp", str(exc.value))  # the temporary file's name
    assert messages["python"] == messages["c"]
    assert "controller FMU 'ILCControllerNative.fmu': fmi2Terminate failed" in messages["c"]
    assert "trial 0 could not be completed: learning-state file '/proc/self/ffc-ls.json'" in messages["c"]
