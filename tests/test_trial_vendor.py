"""Issue 13 on a vendor servo: the two-mass servo with its own PID (tests/vendor/twomass_servo_slave.py).

Its integrator leaves a slow closed-loop pole just below the integrator's zero (a dipole, 28 Hz against 30 Hz);
identified with `ffc identify` the model has it too. Reproduced: learning that moves the command's final value
to flatten a 10 ms window reports a settled move that leaves the band after the trial. Fixed: a trial long
enough for the model's tail, the final value fixed where the record's steady end says, and the drive's limits
on the command (the plain inverse of the identified model asks for 1.7 mm spikes in a 200 um move).
"""

import numpy as np
import pytest

import drive_emulator as emu
from ffc.cli import main
from ffc.commands.cosim import hold_judge
from ffc.cosim import CosimSetup, drive, inspect_fmu, run_trials
from ffcore.metrics import settling

MOVE = ["--length", "200e-6", "--a-max", "200"]
LIMITS = {"u_max_m": 300e-6, "du_max_m_s": 0.5, "d2u_max_m_s2": 2000.0}


@pytest.fixture(scope="module")
def kestrel_model(fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("kestrel") / "kestrel.json"
    assert main(["identify", str(fmu_dir / "KestrelTwoMass.fmu"), "--input", "pos_ref", "--output", "pos_enc",
                 "--sample-rate", "20e3", "--period-samples", "4096", "--periods", "4", "--relative-degree", "2",
                 "--band", "0:3000", "--amplitude", "200e-6", "--bootstrap", "0", "--out", str(out), "--quiet"]) == 0
    return out


def test_identified_model_has_the_slow_dipole(kestrel_model):
    from ffcore import ContinuousModel, load_model

    m = ContinuousModel.from_data(load_model(kestrel_model))
    real_poles = np.sort(np.abs(m.poles[np.abs(m.poles.imag) < 1e-9])) / (2 * np.pi)
    real_zeros = np.sort(np.abs(m.zeros[np.abs(m.zeros.imag) < 1e-9])) / (2 * np.pi)
    # the servo's: a closed-loop pole at 28.2 Hz below its integrator's zero at 30 Hz (closed form of the loop)
    assert 24 < real_poles[0] < 31 and 26 < real_zeros[0] < 32 and real_poles[0] < real_zeros[0]


def test_settled_in_the_window_but_not_after_it(fmu_dir, kestrel_model, tmp_path):
    """The issue's symptom: the final value learned freely flattens the 10 ms window; the held stage leaves the band."""
    cparams = {"learning_state_file": str(tmp_path / "ls.json"), "model_file": str(kestrel_model),
               "length_m": 200e-6, "a_max_m_s2": 200.0, "final_value": "free", "limits": "project", **LIMITS}
    setup = CosimSetup.load(fmu_dir / "KestrelTwoMass.fmu", fmu_dir / "ILCController.fmu", plant_input="pos_ref",
                            plant_output="pos_enc", controller_params=cparams)
    recs = run_trials(setup, 4, progress=lambda _m: None, hold_s=50e-3, judge=hold_judge(setup, cparams))
    last = recs[-1]
    n = last.trial_samples
    window = settling(last.position[:n], 200e-6, 1e-6, 1e-5)
    assert window.settled                                          # what a 10 ms record says
    assert np.max(np.abs(last.position[n:] - 200e-6)) > 1e-6       # held on, the stage leaves the band
    assert last.holds is False


def test_trial_with_a_long_enough_record_holds(fmu_dir, kestrel_model, tmp_path):
    """The fix, through the emulated drive: settled within epsilon, holding for 50 ms after."""
    folder = tmp_path / "run"
    args = ["trial", "init", "--model", str(kestrel_model), *MOVE, "--tail", "25e-3", "--limits", "project",
            "--u-max", "300e-6", "--du-max", "0.5", "--d2u-max", "2000", "--out", str(folder)]
    assert main(args) == 0
    play = emu.fmu_player(fmu_dir / "KestrelTwoMass.fmu", plant_input="pos_ref", plant_output="pos_enc")
    for k in range(5):
        record = tmp_path / f"rec_{k}.csv"
        emu.play_file(folder / f"command_{k:03d}.csv", record, play, emu.Drive(seed=11, hold_s=10e-3), trial=k)
        assert main(["trial", "update", str(folder), "--measured", str(record), "--position-column", "counts",
                     "--position-scale", "1e-8", "--quiet"]) == 0
    rows = np.genfromtxt(folder / "trials.csv", delimiter=",", names=True)
    assert rows["holds"][-1] == 1 and rows["max_abs_error_m"][-1] < 1e-6
    assert rows["max_abs_error_m"][-1] < rows["max_abs_error_m"][0] / 4
    # the next command, played 50 ms beyond its trial on the servo: in the band from its settling instant on
    u = emu.read_command(folder / "command_005.csv")
    info = inspect_fmu(fmu_dir / "KestrelTwoMass.fmu", role="plant", inputs=["pos_ref"], outputs=["load_pos"])
    y = drive(info, np.concatenate([u, np.full(5000, u[-1])]), 1e-5, plant_input="pos_ref", plant_output="load_pos")
    st = settling(y, 200e-6, 1e-6, 1e-5)
    assert st.settled and st.time_s < 20e-3
