"""What one co-simulation run records and reports (ffc/cosim/master.py): the record's metrics, its length,
the progress lines, the judge, Ctrl-C before the first step, a plant that diverges in the closed loop, the
FMUs refused at load, and which stepping loop runs.

The oracles: closed forms written here (hand-made records, whole-sample lengths), the ZOH model of the
Kestrel servo's second-order loop (tests/vendor/fmi3_servo: wn = 2 pi 400 rad/s, zeta = 0.8, 25 kHz ticks)
simulated with scipy.signal.dlsim, y* = G u* on the paper's ZOH model for the error, the settling band
scanned by brute force over the record, and the FMUs' own documented behaviour.
"""

import json
import math
import os
import re
import signal
import time

import numpy as np
import pytest
from scipy import signal as sps

from ffc.cosim import CosimSetup, FMUError, TrialRecord, deferred_interrupt, drive, inspect_fmu, run_trial, run_trials
from ffc.cosim import master
from ffc.cosim import native_loop as nl

from conftest import native_available, tampered_fmu

pytestmark = pytest.mark.skipif(not native_available(), reason="no C compiler for the native FMUs and the C loop")

H = 1e-5                     # the controllers' sample period [s]
T_TICK = 1 / 25e3            # the Kestrel servo's loop period [s]
WN, ZETA = 2 * math.pi * 400.0, 0.8
BOTH = pytest.mark.parametrize("stepping", ["python", "c"])


def _native(fmu_dir, tmp_path, name="ls.json", **kw):
    return CosimSetup.load(fmu_dir / "StagePlantNative.fmu", fmu_dir / "ILCControllerNative.fmu",
                           controller_params={"learning_state_file": str(tmp_path / name)}, **kw)


def _kestrel(servo, controller, state, **kw):
    return CosimSetup.load(servo, controller, plant_input="setpoint", plant_output="encoder",
                           controller_params={"learning_state_file": str(state)}, **kw)


def _settle_brute_force(y, u, target, eps, h):
    """Settling time by scanning the record: one past the last sample outside the band, counted from the first
    sample of the command that is not zero; None when the last sample is outside."""
    outside = np.flatnonzero(np.abs(np.asarray(y) - target) >= eps)
    index = 0 if outside.size == 0 else int(outside[-1]) + 1
    if index >= len(y):
        return None
    return (index - int(np.flatnonzero(np.asarray(u) != 0)[0])) * h


# ---------------------------------------------------------------------- TrialRecord.from_signals, by hand
def test_a_record_settles_from_its_first_applied_sample_at_the_clocks_spacing():
    """A hand-made record: the command starts at sample 3, the output leaves the 0.01 band last at sample 4, so
    it settles from sample 5: (5 - 3) h. The clock starts at 2.5 s (a record need not start at 0): the sample
    period is its spacing. Without trial_samples the metrics cover every sample; loop_seconds is kept."""
    h = 1e-3
    t = 2.5 + h * np.arange(8)
    u = [0.0, 0.0, 0.0, 0.4, 1.0, 1.0, 1.0, 1.0]
    y = [0.0, 0.0, 0.0, 0.0, 0.95, 1.0005, 0.9995, 1.0]
    e = [0.0, -0.1, 0.2, -0.3, 0.05, 0.0005, -0.0005, 0.0]
    rec = TrialRecord.from_signals(4, t, u, y, e, target_m=1.0, epsilon_m=0.01, loop_seconds=0.25)
    assert rec.settle_s == pytest.approx(2 * h, rel=1e-12) and _settle_brute_force(y, u, 1.0, 0.01, h) == pytest.approx(rec.settle_s)
    assert rec.max_abs_error_m == 0.3 and rec.trial_samples == 0
    assert rec.rms_error_m == pytest.approx(math.sqrt(sum(x * x for x in e) / 8), rel=1e-15)
    assert rec.loop_seconds == 0.25 and rec.trial == 4 and (rec.target_m, rec.epsilon_m) == (1.0, 0.01)
    part = TrialRecord.from_signals(4, t, u, y, e, target_m=1.0, epsilon_m=0.01, trial_samples=3)
    assert part.max_abs_error_m == 0.2 and part.rms_error_m == pytest.approx(math.sqrt(0.05 / 3), rel=1e-15)


def test_two_and_one_sample_records():
    """Two samples, in the band from the second: settled one sample period after the command's first sample.
    One sample at rest outside the band: not settled (and no spacing to read)."""
    two = TrialRecord.from_signals(0, [0.0, 2e-5], [1.0, 1.0], [0.0, 1.0], [0.0, 0.0], target_m=1.0, epsilon_m=0.1)
    assert two.settle_s == pytest.approx(2e-5, rel=1e-12)
    one = TrialRecord.from_signals(0, [0.0], [1.0], [0.0], [-1.0], target_m=1.0, epsilon_m=0.1)
    assert one.settle_s is None and one.max_abs_error_m == 1.0 and one.rms_error_m == 1.0


# ---------------------------------------------------------------------- the run's length, its clock, its warning
def test_a_stop_of_one_step_and_a_whole_sample_hold(fmu_dir, tmp_path, d100):
    """A stop time of one controller step runs one sample (the plant at rest: not settled), and says the trial is
    incomplete; a hold of exactly 10 steps plays 10 samples more (ceil(10 h / h) = 10, no rounding up by one);
    loop_seconds is the stepping loop's wall time, inside the wall time of the whole call measured here."""
    said = []
    one = run_trial(_native(fmu_dir, tmp_path, "a.json", stop=H), progress=said.append)
    assert one.time.size == 1 and one.trial_samples == 1 and one.settle_s is None
    assert one.position[0] == 0.0 and one.max_abs_error_m == abs(one.tracking_error[0])
    n_trial = int(inspect_fmu(fmu_dir / "ILCControllerNative.fmu", role="controller").variable("trial_samples").start)
    assert said == [f"trial 0: stopped after 1 of {n_trial} samples: the trial is incomplete"]
    said.clear()
    t0 = time.perf_counter()
    held = run_trial(_native(fmu_dir, tmp_path, "b.json"), hold_s=10 * H, progress=said.append)
    wall = time.perf_counter() - t0
    assert held.time.size == n_trial + 10 and held.trial_samples == n_trial and said == []
    assert 0.0 < held.loop_seconds < wall
    e = held.position[:n_trial] - d100.simulate(held.command[:n_trial])
    assert held.max_abs_error_m == np.max(np.abs(e))


# ---------------------------------------------------------------------- run_trials: judge, hold, progress
def test_run_trials_judges_each_trial_and_says_so(fmu_dir, tmp_path, d100):
    """run_trials hands every record to the judge and keeps its verdict and note; hold_s reaches every trial; each
    progress line gives the trial, its place in the run, max and RMS of y - y* in um (y* = G u* of trial 0's
    command on the ZOH model), the settling time in ms (brute force over the record) and the verdict; a stop time
    that cuts the trial short is said (0.5 ms: 50 samples of the 100 kHz trial)."""
    said = []
    verdicts = {0: (False, "judged trial 0", True), 1: (True, "judged trial 1", False)}
    try:
        recs = run_trials(_native(fmu_dir, tmp_path), 2, progress=said.append, hold_s=10 * H, stepping="c",
                          judge=lambda rec: verdicts[rec.trial])
    except KeyboardInterrupt as exc:   # no Ctrl-C was sent: the run must end on its own
        pytest.fail(f"run_trials raised {exc!r} without a Ctrl-C")
    assert [(r.holds, r.hold_note, r.hold_too_short) for r in recs] == [verdicts[0], verdicts[1]]
    y_star = d100.simulate(recs[0].command)
    assert len(said) == 2
    for i, (rec, line) in enumerate(zip(recs, said)):
        n = rec.trial_samples
        assert rec.time.size == n + 10
        e = rec.position[:n] - y_star[:n]
        settle = _settle_brute_force(rec.position, rec.command, 500e-6, 1e-6, H)
        verdict = ", holds" if verdicts[i][0] else f", does not hold: {verdicts[i][1]}"
        assert line == (f"trial {i} ({i + 1}/2): max |y - y*| {np.max(np.abs(e)) * 1e6:.3f} um, "
                        f"rms {np.sqrt(np.mean(e * e)) * 1e6:.3f} um, settle {settle * 1e3:.3f} ms{verdict}")
    said.clear()
    plain = run_trials(_native(fmu_dir, tmp_path, "plain.json"), 1, progress=said.append, stepping="c")
    settle = _settle_brute_force(plain[0].position, plain[0].command, 500e-6, 1e-6, H)
    assert plain[0].holds is None and said[0].endswith(f", settle {settle * 1e3:.3f} ms")   # not judged: no verdict
    said.clear()
    short = run_trials(_native(fmu_dir, tmp_path, "short.json", stop=0.5e-3), 1, progress=said.append,
                       judge=lambda rec: (False, "too short", True))
    assert short[0].settle_s is None and short[0].time.size == 50
    assert said[0] == f"trial 0: stopped after 50 of {recs[0].trial_samples} samples: the trial is incomplete"
    assert said[-1].endswith(", settle not settled")          # not settled: nothing to hold, no verdict


def test_a_trial_millimetres_off_prints_its_errors_in_um_to_the_last_digit(fmu_dir, fmi3_servo_fmu, tmp_path, d100):
    """A 5 mm move for the paper's stage played on the Kestrel servo slowed to a 10 Hz loop (it hardly moves): y - y*
    (y* = G u* on the paper's ZOH model) is millimetres, printed in um with 3 decimals, as computed here."""
    setup = CosimSetup.load(fmi3_servo_fmu, fmu_dir / "ILCController.fmu", plant_input="setpoint",
                            plant_output="encoder", plant_params={"wn_hz": 10.0},
                            controller_params={"learning_state_file": str(tmp_path / "ls.json"), "length_m": 5e-3})
    said = []
    rec = run_trials(setup, 1, progress=said.append)[0]
    e = rec.position - d100.simulate(rec.command)
    assert np.max(np.abs(e)) > 2e-3
    assert said == [f"trial 0 (1/1): max |y - y*| {np.max(np.abs(e)) * 1e6:.3f} um, "
                    f"rms {np.sqrt(np.mean(e * e)) * 1e6:.3f} um, settle not settled"]


def test_ctrl_c_after_the_first_of_two_trials_ends_the_run_there(fmu_dir, tmp_path):
    """SIGINT while on_trial saves trial 0 of 2: the run stops after it (trial 1 never starts), as it does with 3."""
    saved = []

    def save(rec):
        os.kill(os.getpid(), signal.SIGINT)
        saved.append(rec.trial)

    with pytest.raises(KeyboardInterrupt, match="^interrupted after trial 0$"):
        run_trials(_native(fmu_dir, tmp_path), 2, progress=lambda _m: None, on_trial=save, stepping="c")
    assert saved == [0] and json.loads((tmp_path / "ls.json").read_text())["trial"] == 1


@BOTH
def test_ctrl_c_before_the_first_step_names_sample_0_and_keeps_the_learning_state(fmu_dir, tmp_path, stepping):
    """A Ctrl-C that arrives before the loop starts (while the FMUs are set up) stops the trial at its sample 0
    of n; the controller's learning state does not advance (the next run is trial 0 again)."""
    n = int(inspect_fmu(fmu_dir / "ILCControllerNative.fmu", role="controller").variable("trial_samples").start)
    with pytest.raises(KeyboardInterrupt) as stop:
        with deferred_interrupt():
            os.kill(os.getpid(), signal.SIGINT)
            run_trial(_native(fmu_dir, tmp_path), stepping=stepping)
    assert str(stop.value) == f"trial 0 interrupted at sample 0 of {n}"
    assert run_trial(_native(fmu_dir, tmp_path), stepping=stepping).trial == 0


def test_too_short_is_the_hold_checks_verdict_not_its_wording(fmu_dir, d100):
    """ffc cosim warns that a settled trial's record is too short to tell whether it holds from the judge's
    structured verdict (HoldCheck.long_enough, no explicit hold), not from words in its note. The records: a
    500 um / G(1) step on the paper's ZOH model (a closed form of the settling rule's input: the output is
    exactly G u), 3 ms after the step (settled at 1.78 ms, but the slowest modes need 3.67 ms to decay below
    0.1 um) and 5 ms (long enough: it holds). Then the same short verdict with its note reworded, and a record
    that does not hold for another reason whose note happens to say "need": the warning follows the verdict."""
    from dataclasses import replace

    from ffc.commands.cosim import hold_judge, too_short_warnings

    setup = CosimSetup.load(fmu_dir / "StagePlantNative.fmu", fmu_dir / "ILCControllerNative.fmu")
    judge = hold_judge(setup, {})
    verdicts = {}
    for n in (300, 500):
        u = np.r_[0.0, np.full(n, 500e-6 / d100.dc_gain)]
        y = d100.simulate(u)
        rec = TrialRecord.from_signals(0, np.arange(u.size) * H, u, y, np.zeros(u.size), target_m=500e-6,
                                       epsilon_m=1e-6)
        assert rec.settle_s == pytest.approx(1.78e-3)
        holds, note, too_short = judge(rec)
        verdicts[n] = replace(rec, holds=holds, hold_note=note, hold_too_short=too_short)
    short, long = verdicts[300], verdicts[500]
    assert (short.holds, short.hold_too_short) == (False, True) and (long.holds, long.hold_too_short) == (True, False)
    assert too_short_warnings([short]) == [f"trial 0: the record is too short to tell whether the move holds: "
                                           f"{short.hold_note}"] and too_short_warnings([long]) == []
    reworded = replace(short, hold_note="the record ends 3 ms after the command rests; the model's slowest modes "
                                        "take 3.67 ms to decay below 0.1 um")
    assert too_short_warnings([reworded]) == [f"trial 0: the record is too short to tell whether the move holds: "
                                              f"{reworded.hold_note}"]
    other = replace(long, holds=False, hold_note="the output left the band during the hold check: a longer hold "
                                                 "would be needed to see it settle", hold_too_short=False)
    assert too_short_warnings([other]) == []


# ---------------------------------------------------------------------- the closed loop with the Kestrel servo
@BOTH
def test_a_plant_diverging_in_the_closed_loop_is_named_with_its_time(fmi3_servo_fmu, kestrel_controller_fmu,
                                                                   tmp_path, stepping):
    """A learning state whose command is 1e308 m: the servo's loop overflows to inf at its first tick after t = 0
    (1 / 25 kHz = 4e-5 s; before it the output is the rest position), and both loops stop there and say so."""
    state = tmp_path / "ls.json"
    run_trial(_kestrel(fmi3_servo_fmu, kestrel_controller_fmu, state))
    saved = json.loads(state.read_text())
    saved["command_m"] = [1e308] * len(saved["command_m"])
    state.write_text(json.dumps(saved))
    with pytest.raises(FMUError) as exc:
        run_trial(_kestrel(fmi3_servo_fmu, kestrel_controller_fmu, state), stepping=stepping)
    assert str(exc.value) == f"plant FMU 'KestrelServo.fmu': output 'encoder' is inf at t = {4 * H!r} s"


def _kestrel_loop(command):
    """The servo's exact loop (friction and encoder off), sampled at the controller's steps: dlsim of the
    ZOH-discretized wn^2 / (s^2 + 2 zeta wn s + wn^2) at its 25 kHz ticks, the setpoint latched at each tick (every
    4th step), the output held between ticks."""
    a = np.array([[0.0, 1.0], [-WN**2, -2 * ZETA * WN]])
    sys_d = sps.cont2discrete((a, np.array([[0.0], [WN**2]]), np.array([[1.0, 0.0]]), np.zeros((1, 1))), T_TICK)
    _, y_ticks, _ = sps.dlsim(sys_d, command[::4])
    return np.repeat(y_ticks[:, 0], 4)[:command.size]


def test_plant_parameters_reach_the_plant(fmu_dir, fmi3_servo_fmu, kestrel_controller_fmu, tmp_path):
    """With friction and the encoder off (plant parameters given to CosimSetup.load) the servo is its exact loop
    (:func:`_kestrel_loop`); with its defaults the friction and the encoder are felt."""
    setup = _kestrel(fmi3_servo_fmu, kestrel_controller_fmu, tmp_path / "k.json",
                     plant_params={"friction_m_s2": 0.0, "encoder_nm": 0})
    rec = run_trial(setup)
    assert np.max(np.abs(rec.position - _kestrel_loop(rec.command))) < 1e-15
    default = run_trial(_kestrel(fmi3_servo_fmu, kestrel_controller_fmu, tmp_path / "d.json"))
    assert np.max(np.abs(default.position - rec.position)) > 1e-7


# ---------------------------------------------------------------------- an FMI 3.0 plant asking to terminate
LINEAR = {"friction_m_s2": 0.0, "encoder_nm": 0}


@BOTH
def test_a_plant_asking_to_terminate_ends_the_drive_at_that_step(fmi3_servo_fmu, stepping):
    """A 100 um step against a 50 um travel limit: the servo asks to terminate at the end of the step that takes
    it past the limit; its position there is the closed-form step response of its loop (Ogata eq. 5-10)."""
    info = inspect_fmu(fmi3_servo_fmu, role="plant", inputs=["setpoint"], outputs=["encoder"])
    t = np.arange(400) * T_TICK
    wd = WN * math.sqrt(1 - ZETA**2)
    y = 100e-6 * (1 - np.exp(-ZETA * WN * t) * (np.cos(wd * t) + ZETA / math.sqrt(1 - ZETA**2) * np.sin(wd * t)))
    k = int(np.flatnonzero(y > 50e-6)[0])                  # the first sample past the limit: step k - 1 ended there
    with pytest.raises(FMUError) as exc:
        drive(info, np.full(400, 100e-6), T_TICK, plant_input="setpoint", plant_output="encoder", stepping=stepping,
              plant_params={**LINEAR, "travel_limit_m": 50e-6})
    assert str(exc.value) == (f"plant FMU 'KestrelServo.fmu': fmi3DoStep(t={(k - 1) * T_TICK!r}) asked to terminate "
                              "the simulation")


@BOTH
def test_a_plant_asking_to_terminate_ends_the_trial_naming_the_plant(fmi3_servo_fmu, kestrel_controller_fmu,
                                                                     tmp_path, stepping):
    """The 200 um move against a 100 um travel limit: the trial ends at the end of the step where the loop's exact
    response (:func:`_kestrel_loop` of the controller's first command) passes 100 um, and names the plant."""
    free = run_trial(_kestrel(fmi3_servo_fmu, kestrel_controller_fmu, tmp_path / "free.json", plant_params=LINEAR))
    k = int(np.flatnonzero(np.abs(_kestrel_loop(free.command)) > 100e-6)[0])
    with pytest.raises(FMUError) as exc:
        run_trial(_kestrel(fmi3_servo_fmu, kestrel_controller_fmu, tmp_path / "ls.json",
                           plant_params={**LINEAR, "travel_limit_m": 100e-6}), stepping=stepping)
    assert str(exc.value) == (f"plant FMU 'KestrelServo.fmu': fmi3DoStep(t={(k - 1) * H!r}) asked to terminate the "
                              "simulation")


# ---------------------------------------------------------------------- refused at load, before anything runs
def test_wrong_variables_are_refused_at_load(fmu_dir, tmp_path):
    """CosimSetup.load checks every variable the run will use, with its causality, before any instance exists."""
    plant, ctl = fmu_dir / "StagePlantNative.fmu", fmu_dir / "ILCControllerNative.fmu"
    for kw, message in [({"plant_input": "position_m"}, "'position_m' must be a Real input; it is a Real output"),
                        ({"plant_output": "command_m"}, "'command_m' must be a Real output; it is a Real input"),
                        ({"plant_params": {"position_m": 0.0}}, "'position_m' cannot be set: its causality is output"),
                        ({"controller_params": {"trial": 3}}, "'trial' cannot be set: its causality is output")]:
        with pytest.raises(FMUError, match=re.escape(message)):
            CosimSetup.load(plant, ctl, **kw)
    for name in ("position_m", "command_m", "tracking_error_m", "trial", "trial_samples"):
        bad = tampered_fmu(ctl, tmp_path / f"no-{name}.fmu",
                           replace=lambda x, name=name: x.replace(f'name="{name}"', f'name="{name}_renamed"'))
        with pytest.raises(FMUError, match=re.escape(f"has no variable {name!r}")):
            CosimSetup.load(plant, bad)


@pytest.mark.parametrize("start", ["-1e-05", "0.0"])
def test_a_controller_declaring_a_sample_period_that_is_not_a_time_is_refused(fmu_dir, tmp_path, start):
    """A vendor controller whose declared sample_period_s is not a positive time (its binary runs at its own
    period, and says nothing): the master reads the declared value for the record's clock, and refuses it."""
    ctl = tampered_fmu(fmu_dir / "ILCControllerNative.fmu", tmp_path / "c.fmu",
                       replace=lambda x: x.replace('<Real start="1e-05" unit="s" min="1e-05" max="1e-05" />',
                                                   f'<Real start="{start}" unit="s" />'))
    setup = CosimSetup.load(fmu_dir / "StagePlantNative.fmu", ctl,
                            controller_params={"learning_state_file": str(tmp_path / "ls.json")})
    with pytest.raises(FMUError, match=re.escape(f"controller FMU 'c.fmu': sample_period_s = {float(start)!r} must "
                                                 "be a positive number of seconds")):
        run_trial(setup)


# ---------------------------------------------------------------------- which loop steps
def test_python_stepping_never_enters_the_c_loops(fmu_dir, fmi3_servo_fmu, tmp_path, monkeypatch):
    """stepping="python" is the reference the C loops are compared with (tests/test_cosim_native_loop.py): it
    must make its FMI calls from Python, through run_trials too; "auto" takes the C loop for native FMUs."""
    calls = []
    real_native, real_drive = master.native_loop, master.drive_loop
    monkeypatch.setattr(master, "native_loop", lambda *a: calls.append("native_loop") or real_native(*a))
    monkeypatch.setattr(master, "drive_loop", lambda *a: calls.append("drive_loop") or real_drive(*a))
    run_trials(_native(fmu_dir, tmp_path, "p.json"), 1, progress=lambda _m: None, stepping="python")
    servo = inspect_fmu(fmi3_servo_fmu, role="plant", inputs=["setpoint"], outputs=["encoder"])
    drive(servo, np.zeros(5), T_TICK, plant_input="setpoint", plant_output="encoder", stepping="python")
    assert calls == []
    run_trials(_native(fmu_dir, tmp_path, "a.json"), 1, progress=lambda _m: None)
    drive(servo, np.zeros(5), T_TICK, plant_input="setpoint", plant_output="encoder")
    assert calls == ["native_loop", "drive_loop"]


@pytest.fixture
def no_c_compiler(monkeypatch, tmp_path):
    """A machine without a C compiler for the C loops: no $CC, no cc or gcc on PATH, nothing compiled yet."""
    monkeypatch.setenv("CC", str(tmp_path / "no-cc"))
    monkeypatch.setenv("PATH", str(tmp_path / "empty-path"))
    monkeypatch.setenv("FFCORE_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(nl, "_REASON", [])
    nl._library.cache_clear()
    yield
    nl._library.cache_clear()


def test_without_a_compiler_c_stepping_says_why_and_auto_takes_python(fmi3_servo_fmu, no_c_compiler):
    servo = inspect_fmu(fmi3_servo_fmu, role="plant", inputs=["setpoint"], outputs=["encoder"])
    kw = dict(plant_input="setpoint", plant_output="encoder")
    u = np.full(12, 100e-6)
    assert np.array_equal(drive(servo, u, T_TICK, **kw), drive(servo, u, T_TICK, stepping="python", **kw))
    reason = nl.loop_unavailable_reason()
    assert reason is not None and "no C compiler found" in reason
    with pytest.raises(FMUError) as exc:
        drive(servo, u, T_TICK, stepping="c", **kw)
    assert str(exc.value) == f"the C stepping loop cannot drive plant FMU 'KestrelServo.fmu': {reason}"


def test_the_c_loops_refuse_a_range_past_the_record(fmi3_servo_fmu):
    """The C loops write y[k] for every k they are given: a range past the record's end is refused, not written."""
    from ffc.cosim import Slave

    servo = inspect_fmu(fmi3_servo_fmu, role="plant", inputs=["setpoint"], outputs=["encoder"])
    with Slave(servo, "plant") as fmu:
        fast = nl.drive_loop(fmu)
        u, y = np.zeros(4), np.zeros(4)
        with pytest.raises(ValueError, match=r"^samples 2 \.\. 4 are outside a record of 4 samples$"):
            fast.run(input=fmu.vr("setpoint"), output=fmu.vr("encoder"), k0=2, k1=5, h=T_TICK, u=u, y=y)
