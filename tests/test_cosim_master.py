"""The master's open-loop drive(): Ctrl-C lands between FMI calls, never inside a Python FMU."""

import json
import os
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
    u = np.full(2_000_000, 1e-6)
    timer = threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGINT))

    def on_chunk(k, y):
        if not seen:
            timer.start()
        seen.append((k, y.copy()))

    try:
        with pytest.raises(KeyboardInterrupt, match="interrupted at sample"):
            drive(info, u, 1e-5, plant_input="command_m", plant_output="position_m", chunk=1000,
                  on_chunk=on_chunk, plant_params={"coulomb_n": 0.0, "stribeck_n": 0.0}, stepping=stepping)
    except FMUError as exc:  # pragma: no cover - the bug this guards against
        pytest.fail(f"the interrupt reached the FMU: {exc}")
    finally:
        timer.cancel()
    k_last, y_last = seen[-1]  # the interrupt's own call: every sample recorded so far
    assert 1000 < k_last < u.size and y_last.size == k_last and np.all(np.isfinite(y_last))
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # the handler is restored
    y = drive(info, u[:100], 1e-5, plant_input="command_m", plant_output="position_m")  # the FMU runs again
    assert np.all(np.isfinite(y))


def test_chunk_must_be_positive(fmu_dir):
    info = inspect_fmu(fmu_dir / "StagePlant.fmu", role="plant", inputs=["command_m"], outputs=["position_m"])
    with pytest.raises(FMUError, match="chunk must be a positive number of samples, got 0"):
        drive(info, np.zeros(10), 1e-5, plant_input="command_m", plant_output="position_m", chunk=0)


def test_ctrl_c_while_a_finished_trial_is_saved_stops_after_it_is_saved(fmu_dir, tmp_path):
    """SIGINT that lands between two trials (here: while on_trial saves trial 0) is held until on_trial
    returns, then ends the run: the saved trial and the learning state agree, trial 1 never starts."""
    from ffc.cosim import CosimSetup, run_trials

    state = tmp_path / "ls.json"
    setup = CosimSetup.load(fmu_dir / "StagePlant.fmu", fmu_dir / "ILCController.fmu",
                            controller_params={"learning_state_file": str(state)})
    saved = []

    def save(rec):
        os.kill(os.getpid(), signal.SIGINT)     # Ctrl-C arrives while the trial is being saved
        (tmp_path / f"trial_{rec.trial}.npy").write_bytes(rec.position.tobytes())
        saved.append(rec.trial)

    with pytest.raises(KeyboardInterrupt, match="interrupted after trial 0"):
        run_trials(setup, 3, progress=lambda _m: None, on_trial=save)
    assert saved == [0] and (tmp_path / "trial_0.npy").stat().st_size > 0
    assert json.loads(state.read_text())["trial"] == 1
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
