"""ffc learn --method basis and lms: the learned filter file, its carry-over to another move, bad input.

Bad input exits with one line naming the value and what was expected, and leaves no file written.
"""

import json
import re
import subprocess
import sys

import numpy as np
import pytest

from ffc.cli import main


def run_ffc(*args):
    return subprocess.run([sys.executable, "-m", "ffc", *args], capture_output=True, text=True)


@pytest.fixture(scope="module")
def learned(tmp_path_factory):
    """ffc learn --method basis on the paper's 500 um move (default basis: derivatives), 2 trials: its folder."""
    out = tmp_path_factory.mktemp("basis") / "learned"
    assert main(["learn", "--method", "basis", "--iterations", "2", "--quiet", "--out", str(out)]) == 0
    return out


def test_learn_writes_the_filter_and_it_carries_over(learned, capsys):
    out = learned
    f = json.loads((out / "basis_filter.json").read_text())
    assert f["schema"] == "ffcore.basis-filter/1" and f["names"][:2] == ["position", "velocity"]
    assert f["learned_on"]["length_m"] == 500e-6 and f["learned_on"]["initial"] == "aci"
    rows = np.genfromtxt(out / "iterations.csv", delimiter=",", names=True)
    assert rows["max_abs_error_m"][-1] < 1e-6 < rows["max_abs_error_m"][0]
    capsys.readouterr()

    def first_trial(*extra):
        assert main(["learn", "--iterations", "0", "--length", "250e-6", *extra]) == 0
        line = next(x for x in capsys.readouterr().err.splitlines() if "best iteration 0" in x)
        m = re.search(r"max \|y - y\*\| ([0-9.]+) um, settle ([0-9.]+) ms", line)
        return float(m.group(1)), float(m.group(2))

    carried = first_trial("--method", "basis", "--filter", str(out / "basis_filter.json"))
    plain = first_trial()
    assert carried[0] < 0.5 * plain[0] and carried[1] < plain[1]     # the learned filter, no trial on 250 um


def test_the_learned_command_rests_and_settles_held_on(learned):
    """ffc learn --method basis: the command rests from the session's hold sample (u* given the model's final
    value, the functions of y* windowed to rest: ffcore.trial_update.held_command, ffcore.basis.rest_window),
    so every trial holds, and the settling time iterations.csv reports for the best trial (read on the record
    held on past the trial) is the one of a 30 ms record of that command held on the built-in stage, counted by
    the oracles' rule (tests/oracles.settle_index: in the band to the record's end). By the linear model
    (scipy dlsim of Table I, not ffcore's filters) the held command's final value is within 0.9 epsilon of the
    target (the hold rule's condition), where the design's own command held on ends 1.35 um off (the defect
    the base command's held tail removes)."""
    from oracles import first_applied_index, settle_index, table_i_dlsim

    from ffcore import ContinuousModel, load_model
    from ffcore.holds import rest_index
    from ffcore.plant import HARDWARE_LIKE, PhysicalPlant
    from ffcore.session import LearningSession, SessionConfig

    rows = np.genfromtxt(learned / "iterations.csv", delimiter=",", names=True)
    u = np.genfromtxt(learned / "command.csv", delimiter=",", names=True)["command_m"]
    s = LearningSession(SessionConfig(model=load_model(), update_law="basis"))
    assert u.size == s.samples and rest_index(u) <= s.hold_from < s.samples - 100
    assert np.all(rows["holds"] == 1)
    best = int(np.argmin(rows["error_norm_m"]))
    dt, target, eps = s.dt, 500e-6, 1e-6
    held = np.concatenate([u, np.full(round(30e-3 / dt) - u.size, u[-1])])
    y = PhysicalPlant(ContinuousModel.from_data(load_model()), HARDWARE_LIKE).simulate(held, dt, trial=best).position
    k = settle_index(y, target, eps, start=first_applied_index(u))
    assert k is not None and rows["settle_s"][best] == pytest.approx(k * dt, abs=1e-3 * dt)
    assert rows["settle_s"][best] < 0.9e-3                   # the paper's 0.86 ms, measured
    tail = np.full(round(50e-3 / dt), 1.0)
    assert abs(table_i_dlsim(np.concatenate([u, u[-1] * tail]), dt)[-1] - target) < 0.9 * eps
    design = s.design_command
    assert abs(table_i_dlsim(np.concatenate([design, design[-1] * tail]), dt)[-1] - target) > eps


def test_friction_x2_holds_by_the_record_the_stage_plays_on(tmp_path):
    """Friction doubled (coulomb_n 12 N, stribeck_n 4 N): theta's position and tap gains compensate the stage's
    static friction offset, which the model lacks, so the model's G(1) u_f is up to 1.2 um from the target
    (before, the hold rule judged that and trials read "does not hold" although the stage stays in the band).
    The built-in plant plays every command on until the model's tail has decayed: the verdict is the record's
    (docs/design/holds.md). Checked here independently: every learned trial holds (the plain feedforward of
    trial 0 does not settle), and the best one stays in the
    band over a 30 ms record of its command held on the same stage from the settling time iterations.csv
    reports, counted by the oracles' rule; and the
    model's final value of the last command (scipy dlsim of Table I) is off the target by more than the hold
    rule's margin, so the model alone would have refused it."""
    from oracles import first_applied_index, settle_index, table_i_dlsim

    from ffcore import ContinuousModel, load_model
    from ffcore.plant import HARDWARE_LIKE, PhysicalPlant

    out = tmp_path / "fx2"
    assert main(["learn", "--method", "basis", "--basis", "derivatives,command-fir", "--plant-param", "coulomb_n=12",
                 "--plant-param", "stribeck_n=4", "--iterations", "8", "--quiet", "--out", str(out)]) == 0
    rows = np.genfromtxt(out / "iterations.csv", delimiter=",", names=True)
    assert np.isnan(rows["settle_s"][0]) and np.all(rows["holds"][1:] == 1)   # trial 0: the plain feedforward
    u = np.genfromtxt(out / "command.csv", delimiter=",", names=True)["command_m"]
    dt, target, eps = 1e-5, 500e-6, 1e-6
    best = int(np.argmin(rows["error_norm_m"]))
    held = np.concatenate([u, np.full(round(30e-3 / dt) - u.size, u[-1])])
    stage = PhysicalPlant(ContinuousModel.from_data(load_model()),
                          HARDWARE_LIKE.with_values(coulomb_n=12.0, stribeck_n=4.0))
    y = stage.simulate(held, dt, trial=best).position
    k = settle_index(y, target, eps, start=first_applied_index(u))
    assert k is not None and rows["settle_s"][best] == pytest.approx(k * dt, abs=1e-3 * dt)
    model_final = table_i_dlsim(np.concatenate([u, np.full(round(50e-3 / dt), u[-1])]), dt)[-1]
    assert abs(model_final - target) > 0.9 * eps          # measured 1.0-1.2 um: the model's verdict was "no"


def test_a_filter_learned_on_three_lengths_carries_over_to_750_um(tmp_path, capsys):
    """--train-length: one campaign on 200, 500 and 800 um (2 rounds, derivatives + command taps); its filter's
    first trial on the unseen 750 um move settles by 1.05 x that move's model-based settling time and holds.
    The model-based time: y* = G u* of the 750 um design by scipy dlsim of Table I, counted by the oracles'
    rule (tests/oracles.py). The same basis learned on 500 um alone (2 trials) does not (measured: 5.3 ms)."""
    from oracles import first_applied_index, settle_index, table_i_dlsim

    from ffcore import load_model
    from ffcore.session import LearningSession, SessionConfig

    both = ["--method", "basis", "--basis", "derivatives,command-fir"]
    camp, single = tmp_path / "camp", tmp_path / "single"
    assert main(["learn", *both, "--train-length", "200e-6", "--train-length", "800e-6", "--iterations", "2",
                 "--quiet", "--out", str(camp)]) == 0
    assert main(["learn", *both, "--iterations", "2", "--quiet", "--out", str(single)]) == 0
    f = json.loads((camp / "basis_filter.json").read_text())
    assert f["learned_on"]["training_lengths_m"] == [500e-6, 200e-6, 800e-6]
    assert len(np.genfromtxt(camp / "iterations.csv", delimiter=",", names=True)) == 3   # the 500 um move's rounds
    design = LearningSession(SessionConfig(model=load_model(), length_m=750e-6)).design_command
    k = settle_index(table_i_dlsim(design, 1e-5), 750e-6, 1e-6, start=first_applied_index(design))
    target_s = 1.05 * k * 1e-5
    capsys.readouterr()

    def first_trial(folder):
        assert main(["learn", *both, "--iterations", "0", "--length", "750e-6", "--filter",
                     str(folder / "basis_filter.json")]) == 0
        line = next(x for x in capsys.readouterr().err.splitlines() if "best iteration 0" in x)
        m = re.search(r"settle ([0-9.]+) ms, (holds|does not hold)", line)
        return float(m.group(1)) * 1e-3, m.group(2)

    settle, holds = first_trial(camp)
    assert settle <= target_s + 1e-9 and holds == "holds", (settle, target_s)
    assert first_trial(single)[0] > target_s


def test_lms_plays_moves_and_writes_the_filter(tmp_path):
    out = tmp_path / "lms"
    assert main(["learn", "--method", "lms", "--iterations", "2", "--quiet", "--out", str(out)]) == 0
    rows = np.genfromtxt(out / "iterations.csv", delimiter=",", names=True)
    assert list(rows["iteration"]) == [0, 1, 2] and np.all(rows["alpha"] == 0.1)
    assert json.loads((out / "basis_filter.json").read_text())["learned_on"]["law"] == "lms (step 0.1)"


@pytest.mark.parametrize("args, message", [
    (["--method", "basis", "--basis", "derivatives,fir"],
     "the basis is rank-deficient on this trial's data: fir[+1] is redundant, its model response is within"),
    (["--method", "basis", "--basis", "derivatives,fir"], "a combination of position, velocity, acceleration"),
    (["--method", "basis", "--basis", "fir", "--taps", "5000"],
     "taps = 5000 is more than the 1083 samples of the trial; at most 1083"),
    (["--method", "lms", "--lms-step", "3"], "LMS step 3.0 is not below the stability bound 2 (mu < 2 / max_k"),
    (["--method", "basis", "--initial", "zero", "--basis", "command-fir"], "are zero (no model response"),
    (["--method", "basis", "--basis", "splines"], "expected comma-separated families of derivatives, fir"),
    (["--method", "basis", "--preview", "5"], "preview must be an integer in 0..2"),
    (["--basis", "fir"], "--basis belong to --method basis or lms, not gradient"),
    (["--method", "norm-optimal", "--weight", "0"], "--weight 0.0 must be positive for --method norm-optimal"),
    (["--train-length", "200e-6"], "--train-length belongs to --method basis, not gradient"),
    (["--method", "basis", "--train-length", "500e-6"], "must differ from each other and from the move itself"),
    (["--method", "basis", "--train-length", "200e-6", "--u-max", "1e-3"], "--train-length takes no drive limits"),
])
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, args, message):
    out = tmp_path / "out"
    try:
        status = main(["learn", "--iterations", "1", "--out", str(out), *args])
    except SystemExit as exc:          # refused by argparse, which prints its usage first
        status = exc.code
    err = capsys.readouterr().err
    assert status == 2, err
    assert message in err.strip().splitlines()[-1], err
    assert not out.exists() or not any(out.iterdir())     # no file (an empty folder at most)


def test_a_filter_of_another_basis_is_refused(tmp_path):
    from ffcore.basis import BasisSpec
    from ffcore.basis_ilc import BasisFilter

    spec = BasisSpec()
    path = BasisFilter(spec=spec, names=spec.names, theta=(0.0,) * len(spec.names), sample_rate_hz=100e3).save(
        tmp_path / "f.json")
    r = run_ffc("learn", "--method", "basis", "--basis", "derivatives,command-fir", "--iterations", "0",
                "--filter", str(path))       # the real process: exit status and one line
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "the filter's basis is derivatives with 3 taps" in r.stderr


def test_export_fmu_sets_the_basis_law_and_refuses_a_redundant_basis(tmp_path, capsys):
    from conftest import native_available

    if not native_available():
        pytest.skip("no C compiler to build the native controller")
    import zipfile

    fmu = tmp_path / "B.fmu"
    assert main(["export-fmu", "--controller", "--method", "basis", "--basis", "derivatives,command-fir",
                 "--estimator", "iv", "--quiet", "--out", str(fmu)]) == 0
    xml = zipfile.ZipFile(fmu).read("modelDescription.xml").decode()
    assert '<String start="derivatives,command-fir" />' in xml and '<String start="iv" />' in xml
    bad = tmp_path / "bad" / "B.fmu"
    assert main(["export-fmu", "--controller", "--method", "basis", "--basis", "derivatives,fir", "--out",
                 str(bad)]) == 2
    assert "fir[+1] is redundant" in capsys.readouterr().err and not bad.parent.exists()
    assert main(["export-fmu", "--controller", "--method", "basis", "--basis", "derivatives,modes", "--out",
                 str(bad)]) == 2
    err = capsys.readouterr().err
    assert "implements the basis families derivatives, fir and command-fir, not modes" in err
    assert len(err.strip().splitlines()) == 1 and not bad.parent.exists()


def test_the_modes_basis_learns_and_carries_over(tmp_path, capsys):
    """--basis derivatives,command-fir,modes (ffcore.basis "modes": u* through each of the model's pole pairs):
    the filter file records the model's pole pairs, and applied without trials to the unseen 250 um move it settles
    by 1.05 x that move's model-based settling time (its reference y* = G u* on the model, counted here by the
    oracles' rule), where the plain feedforward does not; a run whose basis lacks the modes refuses the filter."""
    from oracles import settle_index

    from ffcore import load_model
    from ffcore.session import LearningSession, SessionConfig

    out = tmp_path / "modes"
    both = ["--method", "basis", "--basis", "derivatives,command-fir,modes"]
    assert main(["learn", *both, "--iterations", "3", "--quiet", "--out", str(out)]) == 0
    f = json.loads((out / "basis_filter.json").read_text())
    freqs = sorted(m[0] for m in f["basis"]["modes"])
    assert len(freqs) == 5 and abs(freqs[2] - 6944) < 1 and "mode_6.94kHz_w" in f["names"]
    capsys.readouterr()
    s = LearningSession(SessionConfig(model=load_model(), length_m=250e-6, update_law="basis"))
    target_s = 1.05 * settle_index(s.reference, 250e-6, 1e-6) * s.dt

    def first_trial(*extra):
        assert main(["learn", "--iterations", "0", "--length", "250e-6", *extra]) == 0
        line = next(x for x in capsys.readouterr().err.splitlines() if "best iteration 0" in x)
        return float(re.search(r"settle ([0-9.]+) ms", line).group(1)) * 1e-3

    assert first_trial(*both, "--filter", str(out / "basis_filter.json")) <= target_s + 1e-9
    assert first_trial() > target_s
    assert main(["learn", "--method", "basis", "--basis", "derivatives,command-fir", "--iterations", "0", "--length",
                 "250e-6", "--filter", str(out / "basis_filter.json")]) == 2
    assert "the filter's basis is derivatives,command-fir,modes" in capsys.readouterr().err


def _played(folder, k, tmp_path):
    """Trial k of a campaign through the emulated drive (tests/drive_emulator.py) and ffc trial update."""
    import drive_emulator as emu

    record = tmp_path / f"{folder.name}_{k}.csv"
    emu.play_file(folder / f"command_{k:03d}.csv", record, emu.builtin_player(), emu.Drive(seed=3), trial=k)
    assert main(["trial", "update", str(folder), "--measured", str(record), "--position-column", "counts",
                 "--position-scale", str(emu.QUANTUM_M), "--quiet"]) == 0
    return np.genfromtxt(folder / "trials.csv", delimiter=",", names=True, ndmin=1)[k]


def test_trial_learns_with_the_basis_law_and_starts_from_a_filter(learned, tmp_path, capsys):
    """ffc trial init/update --method basis: the campaign's command is u* + Phi theta, theta in state.json; a
    filter learned on 500 um starts the 250 um campaign (its command_000 is the one ffc learn plays with the
    same filter, another code path), and its first record beats the plain feedforward's."""
    import drive_emulator as emu

    filt = learned / "basis_filter.json"
    theta = json.loads(filt.read_text())["theta"]
    carried, plain = tmp_path / "carried", tmp_path / "plain"
    assert main(["trial", "init", "--method", "basis", "--length", "250e-6", "--filter", str(filt),
                 "--out", str(carried)]) == 0
    assert main(["trial", "init", "--method", "basis", "--length", "250e-6", "--out", str(plain)]) == 0
    assert json.loads((carried / "state.json").read_text())["theta"] == pytest.approx(theta, rel=1e-15)
    assert json.loads((plain / "state.json").read_text())["theta"] == [0.0] * len(theta)
    learn_out = tmp_path / "learn250"
    assert main(["learn", "--method", "basis", "--length", "250e-6", "--iterations", "0", "--filter", str(filt),
                 "--quiet", "--out", str(learn_out)]) == 0
    np.testing.assert_allclose(emu.read_command(carried / "command_000.csv"),
                               emu.read_command(learn_out / "command.csv"), rtol=0, atol=1e-15)
    first_carried, first_plain = _played(carried, 0, tmp_path), _played(plain, 0, tmp_path)
    # through the drive (its delay, 50 kHz log, counts) the filter still settles the unseen move sooner, and it
    # holds (measured: 0.91 ms against 1.61 ms); its max error during the move is not smaller there (2.6 um
    # against 1.3 um: the drive is not the stage the filter was learned on)
    assert first_carried["holds"] == 1 and first_carried["settle_s"] < first_plain["settle_s"]
    # the plain campaign learns theta from its record: a new theta, its command u* + Phi theta (checked by the
    # state reader of the next update), and a smaller error on the next trial
    theta1 = json.loads((plain / "state.json").read_text())["theta"]
    assert np.all(np.isfinite(theta1)) and np.max(np.abs(theta1)) > 0
    second = _played(plain, 1, tmp_path)
    assert second["max_abs_error_m"] < first_plain["max_abs_error_m"] and second["settle_s"] < first_plain["settle_s"]
    capsys.readouterr()


@pytest.mark.parametrize("args, message", [
    (["--method", "basis", "--basis", "derivatives,fir"], "fir[+1] is redundant"),
    (["--method", "basis", "--basis", "fir", "--taps", "5000"], "taps = 5000 is more than the 1083 samples"),
    (["--filter", "x.json"], "--filter belong to --method basis or lms, not gradient"),
    (["--method", "basis", "--limits", "project", "--u-max", "1e-3"], "a projected command leaves the basis law's"),
])
def test_trial_init_refuses_bad_basis_input_and_writes_nothing(tmp_path, capsys, args, message):
    out = tmp_path / "run"
    assert main(["trial", "init", "--out", str(out), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert not out.exists()
