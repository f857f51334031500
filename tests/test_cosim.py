"""The co-simulation master (issue 4, parts 3-5)."""

import json
import re
import subprocess
import sys

import numpy as np
import pytest

from ffc.common import Spec
from ffc.cosim import CosimSetup, FMUError, inspect_fmu, run_trial, run_trials
from ffc.csvio import read_columns
from ffc.learning import run_learning
from ffcore import load_model
from ffcore.ilc import ILCOptions
from ffcore.plant import HARDWARE_LIKE, PhysicalPlant

from conftest import A_300G, VENDOR, native_available, tampered_fmu

C_COMPILER = pytest.mark.skipif(not native_available(), reason="no C compiler for the native FMUs and the C loop")


LOOPS = pytest.mark.parametrize("plant, controller, stepping", [
    ("StagePlant", "ILCController", "python"),
    pytest.param("StagePlantNative", "ILCControllerNative", "python", marks=C_COMPILER),
    pytest.param("StagePlantNative", "ILCControllerNative", "c", marks=C_COMPILER),   # the C stepping loop
])


@LOOPS
def test_cosim_trials_equal_the_in_process_iterations(fmu_dir, tmp_path, paper_model, plant, controller, stepping):
    """Issue 4 part 4: trial k of the FMUs == in-process ILC iteration k, k = 0..7, to 1e-9 m; the pythonfmu
    pair, the native pair through fmpy, and the native pair in the C loop.

    Both fix the final value by the model (the built-in plant's longer record would otherwise let the
    in-process run correct it from the record's steady end, which the 10 ms FMU trial cannot)."""
    setup = CosimSetup.load(fmu_dir / f"{plant}.fmu", fmu_dir / f"{controller}.fmu",
                            controller_params={"learning_state_file": str(tmp_path / "ls.json"),
                                               "final_value": "model"})
    trials = run_trials(setup, 8, progress=lambda _m: None, stepping=stepping)
    spec = Spec(500e-6, 1e-6, 2.0, A_300G, 100e3)
    ref = run_learning("x", spec, load_model(), PhysicalPlant(paper_model, HARDWARE_LIKE), profile_kind="trapezoid",
                       initial="aci", reference="model", options=ILCOptions(max_iterations=7), final_value="model",
                       progress=lambda _m: None)
    assert [t.trial for t in trials] == list(range(8))
    for k, rec in enumerate(trials):
        assert np.max(np.abs(rec.position - ref.result.iterations[k].output)) <= 1e-9
    assert trials[-1].settle_s <= 0.86e-3 + 1e-12 and trials[-1].max_abs_error_m < 1e-6


def test_vendor_servo_learns_to_settle(fmu_dir, tmp_path):
    """Issue 4 part 5: a servo not built from ffcore (tests/vendor), its own names and 20 kHz loop.

    Given its nominal linear model (no friction, no sampling delay), the controller learns a
    200 um move in 2 ms to settle within 1 um from trial 2 on (documented in the README)."""
    setup = CosimSetup.load(fmu_dir / "AcmeServo.fmu", fmu_dir / "ILCController.fmu",
                            plant_input="pos_ref", plant_output="pos_enc",
                            controller_params={"learning_state_file": str(tmp_path / "ls.json"),
                                               "model_file": str(VENDOR / "acme_servo_model.json"),
                                               "length_m": 200e-6, "a_max_m_s2": 200.0, "tail_s": 5e-3})
    trials = run_trials(setup, 4, progress=lambda _m: None)
    assert trials[0].settle_s is None or trials[0].settle_s > 3e-3   # the nominal inverse alone is not enough
    for rec in trials[2:]:
        assert rec.settle_s is not None and rec.settle_s < 2.0e-3
    rms = [t.rms_error_m for t in trials]
    assert all(b < a for a, b in zip(rms, rms[1:]))


def test_bad_vendor_fmus_are_refused_before_they_run(fmu_dir, tmp_path):
    plant = fmu_dir / "StagePlant.fmu"
    with pytest.raises(FMUError, match="has no variable 'pos_ref'"):
        inspect_fmu(plant, role="plant", inputs=["pos_ref"], outputs=["position_m"])
    with pytest.raises(FMUError, match="'position_m' must be a Real input; it is a Real output"):
        inspect_fmu(plant, role="plant", inputs=["position_m"], outputs=["position_m"])
    me = tampered_fmu(plant, tmp_path / "me.fmu",
                   replace=lambda x: re.sub(r"<CoSimulation[^>]*/>", '<ModelExchange modelIdentifier="StagePlant"/>', x))
    with pytest.raises(FMUError, match="does not support co-simulation"):
        inspect_fmu(me, role="plant")
    nobin = tampered_fmu(plant, tmp_path / "nobin.fmu", drop=["binaries/linux64"])
    with pytest.raises(FMUError, match="no binary for this platform: 'binaries/linux64/StagePlant.so'"):
        inspect_fmu(nobin, role="plant")
    slip = tampered_fmu(plant, tmp_path / "slip.fmu", add=[("../evil.txt", b"x")])
    with pytest.raises(FMUError, match=r"path '../evil.txt' outside the FMU's folder"):
        inspect_fmu(slip, role="plant")
    notzip = tmp_path / "not.fmu"
    notzip.write_text("hello")
    with pytest.raises(FMUError, match="not a zip archive"):
        inspect_fmu(notzip, role="plant")


def test_cli_cosim_writes_every_trial(fmu_dir, tmp_path):
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "ffc", "cosim", "--plant", str(fmu_dir / "StagePlant.fmu"),
                        "--controller", str(fmu_dir / "ILCController.fmu"), "--trials", "2", "--out", str(out),
                        "--quiet"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in out.glob("trial_*.csv")) == ["trial_000.csv", "trial_001.csv"]
    assert (out / "summary.csv").exists() and (out / "figures" / "convergence.png").exists()
    summary = np.loadtxt(out / "summary.csv", delimiter=",", skiprows=1)
    assert summary.shape == (2, 5) and summary[1, 0] == 1
    # continued into the same folder: learning goes on from trial 2, and the summary covers every trial there
    again = subprocess.run([sys.executable, "-m", "ffc", "cosim", "--plant", str(fmu_dir / "StagePlant.fmu"),
                            "--controller", str(fmu_dir / "ILCController.fmu"), "--trials", "1", "--out", str(out),
                            "--quiet"], capture_output=True, text=True)
    assert again.returncode == 0, again.stderr
    both = np.loadtxt(out / "summary.csv", delimiter=",", skiprows=1)
    assert both[:, 0].tolist() == [0.0, 1.0, 2.0]
    np.testing.assert_array_equal(both[:2], summary)   # trials 0 and 1 read back from their CSVs: same metrics
    assert sorted(p.name for p in out.glob("trial_*.csv")) == [f"trial_{k:03d}.csv" for k in range(3)]
    assert json.loads((out / "learning_state.json").read_text())["trial"] == 3
    for row in both:                                   # each row that of its trial file
        e = read_columns(out / f"trial_{int(row[0]):03d}.csv", ["tracking_error_m"])["tracking_error_m"]
        assert row[3] == np.max(np.abs(e)) and row[4] == pytest.approx(np.sqrt(np.mean(e**2)), rel=1e-12)
    assert both[2, 3] < both[0, 3]                     # learning went on from the first run's state
    bad = subprocess.run([sys.executable, "-m", "ffc", "cosim", "--plant", str(fmu_dir / "AcmeServo.fmu"),
                          "--controller", str(fmu_dir / "ILCController.fmu"), "--out", str(tmp_path / "b")],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "has no variable 'command_m'" in bad.stderr and "Traceback" not in bad.stderr
    assert not (tmp_path / "b").exists()   # a failed run leaves no empty output folder


def test_cli_cosim_hold_plays_the_final_command_and_checks_the_band(fmu_dir, tmp_path):
    """Issue 13 item 4: --hold T plays the final command T longer; the controller's error is not frozen."""
    out = tmp_path / "hold"
    r = subprocess.run([sys.executable, "-m", "ffc", "cosim", "--plant", str(fmu_dir / "StagePlant.fmu"),
                        "--controller", str(fmu_dir / "ILCController.fmu"), "--trials", "2", "--hold", "20e-3",
                        "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    rec = np.loadtxt(out / "trial_001.csv", delimiter=",", skiprows=1)
    n = rec.shape[0] - 2000                      # 20 ms at 100 kHz after the trial
    assert n == 1083                             # the default trial (tests/test_native_controller.py: N)
    u, y, e = rec[n:, 1], rec[n:, 2], rec[n:, 3]
    assert np.all(u == rec[n - 1, 1])            # the played command's final value, held
    assert np.max(np.abs(e - (y - y[-1] + e[-1]))) < 1e-15 and np.ptp(e) > 0   # y - y*_end, moving with y
    summary = np.loadtxt(out / "summary.csv", delimiter=",", skiprows=1)
    assert summary[1, 2] == 1 and np.max(np.abs(y - 500e-6)) < 1e-6   # holds: in the band throughout the hold
    assert "trial 1 (2/2)" in r.stderr and "holds" in r.stderr
    # the played command's peaks, as every command reports them (issue 13 item 3), about 545 um here
    peak = float(re.search(r"trial 1 max \|u\| +([\d.]+) um\n", r.stderr).group(1)) * 1e-6
    assert peak == pytest.approx(np.max(np.abs(rec[:n, 1])), rel=1e-3) and "trial 1 max slew" in r.stderr


@LOOPS
def test_recorded_tracking_error_is_y_minus_y_star_sample_by_sample(fmu_dir, tmp_path, d100, plant, controller,
                                                                    stepping):
    """e[k] = y[k] - y*[k] at every sample of every trial, y* = G u* computed here from trial 0's command (the
    design, u*) on the ZOH model. Reading the controller's error before its do_step records e[k - 1] instead
    (up to 1.25e-7 m off): this fails for that in the Python loop (ffc/cosim/master.py) and in the C one
    (ffc/native/c/cosim_loop.c)."""
    setup = CosimSetup.load(fmu_dir / f"{plant}.fmu", fmu_dir / f"{controller}.fmu",
                            controller_params={"learning_state_file": str(tmp_path / "ls.json")})
    trials = run_trials(setup, 2, progress=lambda _m: None, stepping=stepping)
    y_star = d100.simulate(trials[0].command)
    assert np.max(np.abs(trials[1].command - trials[0].command)) > 1e-9      # trial 1 plays the learned command
    for rec in trials:
        np.testing.assert_allclose(rec.tracking_error, rec.position - y_star, rtol=0, atol=1e-18)
        assert rec.max_abs_error_m == np.max(np.abs(rec.position - y_star))
        assert rec.rms_error_m == pytest.approx(np.sqrt(np.mean((rec.position - y_star) ** 2)), rel=1e-12)


@C_COMPILER
def test_run_lengths_and_refusals_of_the_closed_loop(fmu_dir, tmp_path, d100):
    """run_trials plays 1 trial when asked for 1 and refuses 0 or no learning-state file; a stop time shorter
    than the trial ends the record there (the trial incomplete: trial_samples counts what ran); hold_s plays
    ceil(hold_s / h) samples more with the metrics over the trial's own samples; a stop time with no step is
    refused naming it. The metrics are y - y* against y* = G u* of the played command (the ZOH model)."""
    plant, ctl = fmu_dir / "StagePlantNative.fmu", fmu_dir / "ILCControllerNative.fmu"

    def setup(name, **kw):
        return CosimSetup.load(plant, ctl, controller_params={"learning_state_file": str(tmp_path / name)}, **kw)

    one = run_trials(setup("a.json"), 1, progress=lambda _m: None)
    assert [r.trial for r in one] == [0] and one[0].trial_samples == one[0].time.size
    n = one[0].time.size
    with pytest.raises(FMUError, match=r"^trials must be at least 1, got 0$"):
        run_trials(setup("b.json"), 0)
    with pytest.raises(FMUError, match="^the controller needs a learning_state_file to carry learning from one "
                                       "trial to the next$"):
        run_trials(CosimSetup.load(plant, ctl), 1)
    short = run_trial(setup("c.json", stop=1e-3))
    assert short.time.size == 100 and short.trial_samples == 100
    np.testing.assert_array_equal(short.position, one[0].position[:100])
    held = run_trial(setup("d.json"), hold_s=1e-4 + 1e-12)
    assert held.time.size == n + 11 and held.trial_samples == n
    np.testing.assert_array_equal(held.position[:n], one[0].position)
    np.testing.assert_allclose(held.time, np.arange(n + 11) * 1e-5, rtol=0, atol=1e-18)
    e = one[0].position - d100.simulate(one[0].command)
    assert held.max_abs_error_m == np.max(np.abs(e)) and held.rms_error_m == pytest.approx(np.sqrt(np.mean(e**2)))
    assert held.target_m == 500e-6 and held.epsilon_m == 1e-6
    with pytest.raises(FMUError, match=r"^stop time 0\.0 s gives no step at the step size 1e-05 s$"):
        run_trial(setup("e.json", stop=0.0))
