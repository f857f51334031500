"""Learning on a real stage (issue 13): ffc trial against the drive emulator, the alignment, every bad input.

The drive emulator (tests/drive_emulator.py) plays each command table on the built-in stage as a drive would
and logs it at 50 kHz against the 100 kHz command, 3.7 command samples late, with 10 nm counts, seeded noise and
an offset. Its settings are the reference numbers of the alignment tests.
"""

import hashlib
import json
import re
import shutil

import numpy as np
import pytest
import scipy.signal as sig

import drive_emulator as emu
from ffc import trial as trialdir
from ffc.cli import main
from ffcore import ContinuousModel, load_model
from ffcore.alignment import Prediction, Record, RecordError, align
from ffcore.plant import HARDWARE_LIKE, LINEAR, PhysicalPlant
from ffcore.session import LearningSession, SessionConfig

SCALE = ["--position-column", "counts", "--position-scale", str(emu.QUANTUM_M)]


def snapshot(folder):
    """Every file of the folder and its content hash (the state folder unchanged means this is equal)."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def paper_session():
    return LearningSession(SessionConfig(model=load_model()))


@pytest.fixture(scope="module")
def campaign0(tmp_path_factory):
    """A fresh campaign on the paper's move and the emulated drive's record of command_000 (HARDWARE_LIKE)."""
    folder = tmp_path_factory.mktemp("campaign") / "run"
    assert main(["trial", "init", "--out", str(folder)]) == 0
    record = folder.parent / "record_000.csv"
    emu.play_file(folder / "command_000.csv", record, emu.builtin_player(), emu.Drive(seed=1))
    return folder, record


def fresh(campaign0, tmp_path):
    folder, record = campaign0
    dst = tmp_path / "run"
    shutil.copytree(folder, dst)
    return dst, record


# ---------------------------------------------------------------------------------------------- alignment
def test_alignment_recovers_the_drive_delay_and_offset(paper_session):
    """On the linear stage (no mismatch) the estimates are the emulator's settings: 3.7 samples, 123.456 um."""
    s = paper_session
    t, counts = emu.Drive(seed=2).record(s.command, emu.builtin_player(LINEAR))
    al = align(s.dmodel.continuous, s.command, s.dt, Record(t, counts * emu.QUANTUM_M), target=500e-6,
               move_s=s.profile.duration_s)
    assert al.delay_s / s.dt == pytest.approx(emu.DELAY_SAMPLES, abs=0.02)
    assert al.offset_m == pytest.approx(emu.OFFSET_M, abs=5e-9)        # noise 3 nm, 10 nm counts, 14 rest samples
    # resampled onto the 100 kHz grid (every other sample interpolated): against the stage's true output
    truth = PhysicalPlant(ContinuousModel.from_data(load_model()), LINEAR).simulate(
        np.concatenate([s.command, np.full(al.output.size - s.samples, s.command[-1])]), s.dt).true_position
    assert np.max(np.abs(al.output - truth)) < 25e-9


def test_alignment_is_unbiased_under_noise_and_quantization(paper_session):
    """Mean delay error over 12 noise draws is within 3 standard errors of zero (a biased estimator would not be)."""
    s = paper_session
    play = emu.builtin_player(LINEAR)
    errs = []
    for seed in range(12):
        drive = emu.Drive(seed=seed, noise_std_m=20e-9, delay_samples=2.35)
        t, counts = drive.record(s.command, play)
        al = align(s.dmodel.continuous, s.command, s.dt, Record(t, counts * emu.QUANTUM_M), target=500e-6,
                   move_s=s.profile.duration_s, max_delay_s=0.2e-3)
        errs.append(al.delay_s / s.dt - 2.35)
    errs = np.array(errs)
    assert abs(errs.mean()) < 3 * errs.std(ddof=1) / np.sqrt(errs.size) + 1e-4
    assert np.max(np.abs(errs)) < 0.05


def test_an_ambiguous_delay_names_the_candidates():
    """A command that repeats every 8 samples and hardly moves: shifts by 8 samples fit as well."""
    model = ContinuousModel.from_data(load_model())
    dt = 1e-5
    k = np.arange(1200)
    u = 2e-6 * np.minimum(k / 1000, 1.0) + 1e-6 * np.where((k // 4) % 2 == 0, 1.0, -1.0) * (k < 1000)
    pred = Prediction(model, u, dt, until_s=0.02)
    t = np.arange(-20, 1300) * dt
    rng = np.random.default_rng(0)
    y = pred(t - 3.3 * dt) + rng.normal(0, 300e-9, t.size)   # noise hides the slow ramp's shift, not the dither
    with pytest.raises(RecordError, match=r"delay is ambiguous: .* samples .* and .*samples"):
        align(model, u, dt, Record(t, y), target=2e-6, move_s=2e-4)


# ---------------------------------------------------------------------------------------------- the campaign
def test_paper_move_settles_within_five_trials_and_holds_for_50_ms(tmp_path, capsys):
    """Issue 13 item 5: the paper's move on the built-in stage through the emulated drive."""
    folder = tmp_path / "run"
    assert main(["trial", "init", "--out", str(folder)]) == 0
    play = emu.builtin_player()
    for k in range(5):
        record = tmp_path / f"rec_{k}.csv"
        emu.play_file(folder / f"command_{k:03d}.csv", record, play, emu.Drive(seed=7), trial=k)
        assert main(["trial", "update", str(folder), "--measured", str(record), *SCALE, "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "delay" in out and "holds yes" in out
    rows = np.genfromtxt(folder / "trials.csv", delimiter=",", names=True)
    assert list(rows.dtype.names) == list(trialdir.TRIALS_COLUMNS)
    good = [r for r in rows if np.isfinite(r["settle_s"]) and r["holds"] == 1 and r["max_abs_error_m"] < 1e-6]
    assert good and good[0]["trial"] <= 4
    # the drive's delay: 3.7 samples plus the stage's own 2 us input delay, biased a little by its friction
    assert np.all(np.abs(rows["delay_s"] - (emu.DELAY_SAMPLES * 1e-5 + HARDWARE_LIKE.input_delay_s)) < 0.2e-5)
    # the learned command held 50 ms after the trial: in the band from the settling instant on (true position)
    u = emu.read_command(folder / "command_005.csv")
    hold = int(50e-3 / 1e-5)
    y = PhysicalPlant(ContinuousModel.from_data(load_model()), HARDWARE_LIKE).simulate(
        np.concatenate([u, np.full(hold, u[-1])]), 1e-5).true_position
    settle = int(round(good[-1]["settle_s"] / 1e-5))
    assert np.max(np.abs(y[settle:] - 500e-6)) < 1e-6
    assert (folder / "figures" / "trial_004_error.png").stat().st_size > 10_000
    state = json.loads((folder / "state.json").read_text())
    assert state["schema"] == "ffcore.learning/1" and state["trial"] == 5


def test_state_json_is_what_the_controller_fmu_reads(campaign0):
    """The trial folder's state opens as the controller FMU's learning-state file (same fingerprint)."""
    folder, _ = campaign0
    s = LearningSession.open(SessionConfig(model=load_model()), folder / "state.json")
    assert s.trial == 0 and np.array_equal(s.command, emu.read_command(folder / "command_000.csv"))


def test_a_crash_between_two_writes_leaves_a_consistent_folder(campaign0, tmp_path, monkeypatch):
    folder, record = fresh(campaign0, tmp_path)
    before = snapshot(folder)
    # a crash before the commit (while the figures are drawn): the campaign is where it was
    camp = trialdir.open_campaign(folder)

    def boom(*_a):
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        trialdir.update_campaign(camp, record, position_column="counts", scale=emu.QUANTUM_M, figures=boom)
    after = snapshot(folder)
    assert after["state.json"] == before["state.json"] and after["command_000.csv"] == before["command_000.csv"]
    assert "command_001.csv" not in after
    # a crash after the commit, before command_001.csv: the next command finds it missing and writes it
    real = trialdir.write_columns

    def dies_on_the_command(path, *a, **kw):
        if str(path).endswith("command_001.csv"):
            raise OSError("power cut")
        return real(path, *a, **kw)

    monkeypatch.setattr(trialdir, "write_columns", dies_on_the_command)
    with pytest.raises(OSError, match="power cut"):
        trialdir.update_campaign(trialdir.open_campaign(folder), record, position_column="counts",
                                 scale=emu.QUANTUM_M)
    monkeypatch.setattr(trialdir, "write_columns", real)
    assert json.loads((folder / "state.json").read_text())["trial"] == 1
    assert not (folder / "command_001.csv").exists()
    camp = trialdir.open_campaign(folder)        # repairs: command_001.csv and trials.csv from the state
    assert np.array_equal(emu.read_command(folder / "command_001.csv"), camp.session.command)
    assert len(np.atleast_1d(np.genfromtxt(folder / "trials.csv", delimiter=",", names=True))) == 1


def test_an_edited_command_file_is_refused(campaign0, tmp_path):
    folder, _ = fresh(campaign0, tmp_path)
    text = (folder / "command_000.csv").read_text().splitlines()
    text[5] = text[5].split(",")[0] + ",1e-3"
    (folder / "command_000.csv").write_text("\n".join(text) + "\n")
    with pytest.raises(trialdir.TrialFolderError, match="differs from the command of trial 0"):
        trialdir.open_campaign(folder)


def test_a_diverging_trial_keeps_the_best_command(tmp_path, capsys):
    """A step far beyond the safe one (alpha = 4): the error grows; the next command is the best one again."""
    folder = tmp_path / "run"
    assert main(["trial", "init", "--out", str(folder), "--alpha", "4"]) == 0
    play = emu.builtin_player(LINEAR)
    codes = []
    for k in range(4):
        record = tmp_path / f"rec_{k}.csv"
        emu.play_file(folder / f"command_{k:03d}.csv", record, play, emu.Drive(seed=3), trial=k)
        codes.append(main(["trial", "update", str(folder), "--measured", str(record), *SCALE, "--quiet"]))
        if codes[-1] == 1:
            break
    assert codes[-1] == 1
    err = capsys.readouterr().err
    assert "diverges" in err and "the best so far" in err
    state = json.loads((folder / "state.json").read_text())
    best = state["best_trial"]
    nxt = emu.read_command(folder / f"command_{state['trial']:03d}.csv")
    assert np.array_equal(nxt, emu.read_command(folder / f"command_{best:03d}.csv"))


# ---------------------------------------------------------------------------------------------- bad input
def _rewrite(record, dst, fn):
    data = np.loadtxt(record, delimiter=",", skiprows=1)
    data = fn(data)
    with open(dst, "w") as fh:
        fh.write("time_s,counts\n")
        for row in data:
            fh.write(",".join(repr(float(v)) for v in row) + "\n")
    return dst


@pytest.mark.parametrize("name, change, extra, message", [
    ("short", lambda d: d[d[:, 0] < 5e-3], [], "the record is too short"),
    ("late", lambda d: d[d[:, 0] > 1e-3], [], "after the move has begun"),
    ("slow", lambda d: d[::10], [], "needed \\(3\\.2e\\+04 Hz or faster\\)|at least 16 are needed"),
    ("nan", lambda d: np.where(np.arange(d.shape[0])[:, None] == 300, np.nan, d), [], "is nan in row 300"),
    ("header", lambda d: d[:0], [], "has a header \\(time_s, counts\\) but no data rows"),
    ("repeat", lambda d: np.insert(d, 5, d[4], axis=0), [], "time does not increase at row 5 \\(-0\\.00012"),
    ("scale", lambda d: d, ["--position-scale", "1e-9"], "never approaches the target: it moves hardly"),
    ("sign", lambda d: d, ["--position-scale=-1e-8"], "never approaches the target: it moves the other way"),
    ("spec", lambda d: d, ["--length", "400e-6"], "another spec or model: length_m is 0.0005 there"),
    ("model", lambda d: d, ["--model", "tests/vendor/acme_servo_model.json"], "another spec or model: model is"),
])
def test_bad_records_are_refused_and_the_folder_is_unchanged(campaign0, tmp_path, capsys, name, change, extra,
                                                             message):
    folder, record = fresh(campaign0, tmp_path)
    before = snapshot(folder)
    bad = _rewrite(record, tmp_path / f"{name}.csv", change)
    args = ["trial", "update", str(folder), "--measured", str(bad), "--position-column", "counts",
            "--position-scale", "1e-8", *extra]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "error:" in err and re.search(message, err), err
    assert snapshot(folder) == before


def test_the_same_record_twice_is_refused(campaign0, tmp_path, capsys):
    folder, record = fresh(campaign0, tmp_path)
    assert main(["trial", "update", str(folder), "--measured", str(record), *SCALE, "--quiet"]) == 0
    before = snapshot(folder)
    assert main(["trial", "update", str(folder), "--measured", str(record), *SCALE, "--quiet"]) == 2
    assert "already used for trial 0" in capsys.readouterr().err and snapshot(folder) == before


def test_a_record_too_short_for_the_tail_is_not_held_and_names_the_tail_it_needs(campaign0, paper_session, tmp_path,
                                                                                  capsys):
    """Issue 13 item 4: the drive stops logging 0.3 ms after the table; the aci command rings to its end, so the
    model's tail after the command rests (1.2 ms: docs/design/holds.md) is not in the record."""
    folder, _ = fresh(campaign0, tmp_path)
    record = emu.play_file(folder / "command_000.csv", tmp_path / "short.csv", emu.builtin_player(),
                           emu.Drive(seed=1, hold_s=0.3e-3))
    assert main(["trial", "update", str(folder), "--measured", str(record), *SCALE, "--quiet"]) == 0
    err = capsys.readouterr().err
    m = re.search(r"it needs a tail of ([\d.]+) ms after the command rests, it has ([\d.]+) ms", err)
    need, have = float(m.group(1)) * 1e-3, float(m.group(2)) * 1e-3
    # the model's own free response (scipy.signal.dlsim, the command held on) leaves eps/10 of its final value
    # for the last time no later than the needed tail says (that tail is an upper bound on it)
    d = paper_session.dmodel
    u = emu.read_command(folder / "command_000.csv")
    rest = int(np.flatnonzero(np.diff(u))[-1]) + 1
    _, y, _ = sig.dlsim((d.Ad, d.Bd[:, None], d.Cd[None, :], np.array([[d.Dd]]), d.dt),
                        np.concatenate([u, np.full(5000, u[-1])]))
    out = np.flatnonzero(np.abs(y[rest:, 0] - d.dc_gain * u[-1]) > 0.1e-6)
    assert have < need and (out[-1] + 1) * d.dt <= need + d.dt < 30e-3
    rows = np.atleast_1d(np.genfromtxt(folder / "trials.csv", delimiter=",", names=True))
    assert rows["holds"][0] == 0


def test_init_refuses_a_folder_of_another_campaign(campaign0, tmp_path, capsys):
    folder, _ = fresh(campaign0, tmp_path)
    before = snapshot(folder)
    assert main(["trial", "init", "--out", str(folder), "--epsilon", "2e-6"]) == 2
    assert "another spec or model (epsilon_m is 1e-06 there but 2e-06 here)" in capsys.readouterr().err
    assert main(["trial", "init", "--out", str(folder)]) == 2
    assert "already holds this campaign" in capsys.readouterr().err
    assert snapshot(folder) == before


def test_update_of_a_folder_that_is_not_a_campaign(tmp_path, capsys):
    assert main(["trial", "update", str(tmp_path), "--measured", str(tmp_path / "x.csv")]) == 2
    assert "is not a trial folder (no state.json)" in capsys.readouterr().err
