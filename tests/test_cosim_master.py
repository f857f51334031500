"""The master's open-loop drive(): Ctrl-C lands between FMI calls, never inside a Python FMU."""

import json
import os
import re
import signal
import threading

import numpy as np
import pytest
from conftest import native_available

from ffc.cosim import FMUError, drive, inspect_fmu


@pytest.mark.parametrize("stepping", ["python", "c"])
def test_ctrl_c_is_deferred_to_a_step_boundary(fmu_dir, stepping):
    """Without the deferral a SIGINT inside the slave's do_step became fmi2Fatal (an FMUError) and a crash at exit.

    The signal is sent from a timer started at the first chunk (the loop runs by then, whatever the
    start-up costs): it arrives at a random point of the loop, inside the FMU's Python or between calls."""
    if stepping == "c" and not native_available():
        pytest.skip("no C compiler for the C drive loop")
    info = inspect_fmu(fmu_dir / "StagePlant.fmu", role="plant", inputs=["command_m"], outputs=["position_m"])
    seen = []
    before = signal.getsignal(signal.SIGINT)   # Python's default, or SIG_IGN under a runner that ignores Ctrl-C
    u = np.full(2_000_000, 1e-6)
    timer = threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGINT))

    def on_chunk(k, y):
        if not seen:
            timer.start()
        seen.append((k, y.copy()))

    try:
        with pytest.raises(KeyboardInterrupt, match="interrupted at sample") as stop:
            drive(info, u, 1e-5, plant_input="command_m", plant_output="position_m", chunk=1000,
                  on_chunk=on_chunk, plant_params={"coulomb_n": 0.0, "stribeck_n": 0.0}, stepping=stepping)
    except FMUError as exc:  # pragma: no cover - the bug this guards against
        pytest.fail(f"the interrupt reached the FMU: {exc}")
    finally:
        timer.cancel()
    k_last, y_last = seen[-1]  # the interrupt's own call: every sample recorded so far
    assert 1000 < k_last < u.size and y_last.size == k_last and np.all(np.isfinite(y_last))
    assert str(stop.value) == f"interrupted at sample {k_last} of {u.size} (t = {k_last * 1e-5!r} s)"
    assert signal.getsignal(signal.SIGINT) is before  # the handler is restored
    y = drive(info, u[:100], 1e-5, plant_input="command_m", plant_output="position_m")  # the FMU runs again
    assert np.all(np.isfinite(y))


def test_chunk_must_be_positive(fmu_dir):
    info = inspect_fmu(fmu_dir / "StagePlant.fmu", role="plant", inputs=["command_m"], outputs=["position_m"])
    with pytest.raises(FMUError, match="chunk must be a positive number of samples, got 0"):
        drive(info, np.zeros(10), 1e-5, plant_input="command_m", plant_output="position_m", chunk=0)


def _kestrel(fmu):
    return inspect_fmu(fmu, role="plant", inputs=["setpoint"], outputs=["encoder"])


@pytest.mark.parametrize("stepping", ["python", "c"])
def test_drive_hands_each_chunk_and_its_progress_to_the_caller(fmi3_servo_fmu, stepping):
    """on_chunk(k, y[:k]) and a progress line after every `chunk` samples, in both loops: the record so far is
    the returned record's first k samples (what a long experiment saves to disk as it goes)."""
    seen, said = [], []
    u = np.full(2500, 100e-6)
    y = drive(_kestrel(fmi3_servo_fmu), u, 1e-5, plant_input="setpoint", plant_output="encoder", chunk=1000,
              on_chunk=lambda k, yk: seen.append((k, yk.copy())), progress=said.append, stepping=stepping)
    assert [k for k, _ in seen] == [1000, 2000]
    for k, yk in seen:
        np.testing.assert_array_equal(yk, y[:k])
    assert said == ["1000/2500 samples (40 %)", "2000/2500 samples (80 %)"]
    ks = []
    drive(_kestrel(fmi3_servo_fmu), u[:3], 1e-5, plant_input="setpoint", plant_output="encoder", chunk=1,
          on_chunk=lambda k, _y: ks.append(k), stepping=stepping)
    assert ks == [1, 2, 3]  # the smallest chunk: every sample


@pytest.mark.parametrize("stepping", ["python", "c"])
def test_ctrl_c_without_on_chunk_stops_at_the_next_sample(fmi3_servo_fmu, stepping):
    """Ctrl-C (here sent while the progress line of sample 1000 is printed) ends the drive before sample 1000's
    command is set, with no on_chunk to hand the record to: the message names the sample and its time k h."""
    def progress(_line):
        os.kill(os.getpid(), signal.SIGINT)

    with pytest.raises(KeyboardInterrupt) as stop:
        drive(_kestrel(fmi3_servo_fmu), np.full(2500, 100e-6), 1e-5, plant_input="setpoint", plant_output="encoder",
              chunk=1000, progress=progress, stepping=stepping)
    assert str(stop.value) == f"interrupted at sample 1000 of 2500 (t = {1000 * 1e-5!r} s)"


@pytest.mark.parametrize("stepping", ["python", "c"])
def test_a_diverging_plant_is_named_with_the_sample_it_diverged_at(fmi3_servo_fmu, stepping):
    """A setpoint of 1e308 m overflows the servo's loop to inf at its first tick after t = 0 (1e-4 s: the
    output is the response to the setpoint held over the step before): both loops stop there and say so."""
    with pytest.raises(FMUError) as exc:
        drive(_kestrel(fmi3_servo_fmu), np.full(50, 1e308), 1e-4, plant_input="setpoint", plant_output="encoder",
              stepping=stepping)
    assert str(exc.value) == ("plant FMU 'KestrelServo.fmu': output 'encoder' is inf at t = 0.0001 s "
                              "(the plant diverged under the experiment)")


@pytest.mark.parametrize("step", [0.0, -1e-5, float("nan"), float("inf")])
def test_drive_refuses_a_step_that_is_not_a_positive_time(fmu_dir, step):
    info = inspect_fmu(fmu_dir / "StagePlant.fmu", role="plant", inputs=["command_m"], outputs=["position_m"])
    with pytest.raises(FMUError, match=re.escape(f"step must be a positive number of seconds, got {step!r}")):
        drive(info, np.zeros(10), step, plant_input="command_m", plant_output="position_m")


@pytest.mark.parametrize("chunk", [True, 2.5, -3])
def test_drive_refuses_a_chunk_that_is_not_a_whole_number_of_samples(fmu_dir, chunk):
    info = inspect_fmu(fmu_dir / "StagePlant.fmu", role="plant", inputs=["command_m"], outputs=["position_m"])
    with pytest.raises(FMUError, match=re.escape(f"chunk must be a positive number of samples, got {chunk!r}")):
        drive(info, np.zeros(10), 1e-5, plant_input="command_m", plant_output="position_m", chunk=chunk)
    with pytest.raises(FMUError, match=re.escape("stepping = 'fast'; expected one of ('auto', 'c', 'python')")):
        drive(info, np.zeros(10), 1e-5, plant_input="command_m", plant_output="position_m", stepping="fast")


def test_a_float32_command_drives_as_its_float64_values(fmi3_servo_fmu):
    """A command read from a float32 file is the same experiment as its exact float64 values, in the C loop too
    (it takes only float64 records)."""
    u32 = np.linspace(0.0, 200e-6, 400, dtype=np.float32)
    kw = dict(plant_input="setpoint", plant_output="encoder", stepping="c")
    np.testing.assert_array_equal(drive(_kestrel(fmi3_servo_fmu), u32, 1e-5, **kw),
                                  drive(_kestrel(fmi3_servo_fmu), u32.astype(np.float64), 1e-5, **kw))


def test_ctrl_c_while_a_finished_trial_is_saved_stops_after_it_is_saved(fmu_dir, tmp_path):
    """SIGINT that lands between two trials (here: while on_trial saves trial 0) is held until on_trial
    returns, then ends the run: the saved trial and the learning state agree, trial 1 never starts."""
    from ffc.cosim import CosimSetup, run_trials

    state = tmp_path / "ls.json"
    setup = CosimSetup.load(fmu_dir / "StagePlant.fmu", fmu_dir / "ILCController.fmu",
                            controller_params={"learning_state_file": str(state)})
    saved = []
    before = signal.getsignal(signal.SIGINT)

    def save(rec):
        os.kill(os.getpid(), signal.SIGINT)     # Ctrl-C arrives while the trial is being saved
        (tmp_path / f"trial_{rec.trial}.npy").write_bytes(rec.position.tobytes())
        saved.append(rec.trial)

    with pytest.raises(KeyboardInterrupt, match="interrupted after trial 0"):
        run_trials(setup, 3, progress=lambda _m: None, on_trial=save)
    assert saved == [0] and (tmp_path / "trial_0.npy").stat().st_size > 0
    assert json.loads(state.read_text())["trial"] == 1
    assert signal.getsignal(signal.SIGINT) is before
