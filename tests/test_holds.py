"""Settling that holds (ffcore.holds) and the places that report it: independent checks."""

import math

import numpy as np
import pytest
import scipy.signal as sig

from ffc.cli import main
from ffc.sweep.rows import TrialMetrics, outcome_of
from ffcore import ContinuousModel, zoh
from ffcore.holds import final_command, hold_check, modal_tail, rest_index
from ffcore.ilc import ILCOptions, learn
from ffcore.limits import DriveLimits, violation
from ffcore.optimal import minimum_settling


def test_modal_bound_contains_the_free_response_from_dlsim(d100):
    """|y_k - y_inf| after the command rests never exceeds the modal bound (scipy.signal.dlsim as the oracle)."""
    u = np.concatenate([np.linspace(0, 500e-6, 60), np.full(40, 517e-6)])
    tail = modal_tail(d100, u)
    n = 3000
    uu = np.concatenate([u, np.full(n, u[-1])])
    _, y, _ = sig.dlsim((d100.Ad, d100.Bd[:, None], d100.Cd[None, :], np.array([[d100.Dd]]), d100.dt), uu)
    y = y[:, 0]
    dev = np.abs(y[tail.rest:] - tail.final_output_m)
    bound = tail.bound(np.arange(dev.size))
    assert np.all(dev <= bound * (1 + 1e-9) + 1e-18)
    assert tail.final_output_m == pytest.approx(d100.dc_gain * 517e-6, rel=1e-12)


def test_needed_tail_of_a_first_order_lag_is_the_closed_form():
    """G = 1/(tau s + 1): after a step the deviation is A exp(-t/tau); below eps/10 after tau ln(10 A / eps)."""
    tau = 5e-3
    m = ContinuousModel.from_zpk([-1 / tau], [], 1 / tau)
    d = zoh(m, 10e3)
    u = np.full(300, 200e-6)                  # 30 ms: shorter than the 38 ms needed
    y = d.simulate(u)
    hc = hold_check(d, u, y, target=200e-6, epsilon=1e-6)
    assert hc.needed_tail_s == pytest.approx(tau * math.log(10 * 200e-6 / 1e-6), abs=d.dt)
    assert not hc.long_enough and "need" in hc.reason
    longer = np.full(int(0.05 / d.dt), 200e-6)
    assert hold_check(d, longer, d.simulate(longer), target=200e-6, epsilon=1e-6).holds


def test_a_final_value_off_target_does_not_hold(d100):
    """The final value judged is the model's G(1) u_f while the record is too short for the model's tail, the
    record's own steady end once the record outlasts it (by the bound the model has less than epsilon / 10 left to
    move; the record carries what the model lacks, e.g. a stage's static friction)."""
    u = np.full(3000, 500e-6)                      # ends where G(1) puts 483 um, not 500
    short = hold_check(d100, u[:300], np.full(300, 500e-6), target=500e-6, epsilon=1e-6)
    assert not short.long_enough and short.record_final_m is None
    assert not short.holds and "creeps out of the band" in short.reason
    y = np.full(3000, 500e-6)                      # a long record that sits on the target: the stage is there
    hc = hold_check(d100, u, y, target=500e-6, epsilon=1e-6)
    assert hc.long_enough and hc.holds and hc.record_final_m == pytest.approx(500e-6)
    assert abs(hc.final_output_m - 483.25e-6) < 0.1e-6         # the model's own value, still reported (G(1) 0.9665)
    off = np.full(3000, 500.95e-6)                 # steady 0.95 um off: inside the band, but not by eps / 10
    hc = hold_check(d100, u, off, target=500e-6, epsilon=1e-6)
    assert not hc.holds and "record ends steady at 500.95 um" in hc.reason


def test_final_command_from_a_steady_record():
    """u_f + (target - y_end) / G(1), by hand."""
    d = zoh(ContinuousModel.from_zpk([-1000.0], [], 2000.0), 10e3)   # DC gain 2
    assert final_command(d, 200e-6) == pytest.approx(100e-6)
    assert final_command(d, 200e-6, current_m=101e-6, steady_output_m=201e-6) == pytest.approx(100.5e-6)
    assert rest_index([0.0, 1.0, 1.0]) == 1


def test_sweep_labels_follow_the_hold_rule():
    """Issue 13: 'settled' needs a settling that holds; 'diverged' never for a case whose max error fell every trial."""
    late = [TrialMetrics(None, 3e-6, 1e-6, False), TrialMetrics(10.65e-3, 0.9e-6, 0.3e-6, False)]
    assert outcome_of(late, stopped_by_guard=False) == "not settled"
    falling = [TrialMetrics(None, 3e-6, 1e-6, False), TrialMetrics(1e-3, 2e-6, 1e-6, True),
               TrialMetrics(1e-3, 1e-6, 1.2e-6, True)]
    assert outcome_of(falling, stopped_by_guard=True) == "settled"
    rising = [TrialMetrics(None, 3e-6, 1e-6, False), TrialMetrics(None, 4e-6, 2e-6, False)]
    assert outcome_of(rising, stopped_by_guard=True) == "diverged"


def test_learn_guard_ignores_a_growing_norm_while_the_max_error_falls(d100):
    """The divergence guard counts growth only when max |e| did not fall (a fabricated plant sequence)."""
    ref = np.zeros(50)
    outputs = iter([np.r_[np.full(10, 3.0), np.zeros(40)], np.r_[np.full(30, 2.0), np.zeros(20)],
                    np.r_[np.full(45, 1.5), np.zeros(5)], np.r_[np.full(50, 1.0)]])
    res = learn(lambda u, k: next(outputs) * 1e-6, d100, np.zeros(50), ref, target=0.0, epsilon=1e-6,
                options=ILCOptions(max_iterations=3), update=lambda e: (np.zeros_like(e), 0.0))
    assert not res.stopped.startswith("diverging") and len(res.iterations) == 4


def test_optimal_takes_the_command_acceleration_limit_as_a_constraint(d100):
    free = minimum_settling(d100, 500e-6, epsilon=1e-6, v_max=2.0, a_max=300 * 9.80665)
    r = minimum_settling(d100, 500e-6, epsilon=1e-6, v_max=2.0, a_max=300 * 9.80665, d2u_max=2e5)
    assert r.feasible and r.certificate.infeasible and r.settle_s >= free.settle_s
    assert violation(r.command, d100.dt, DriveLimits(d2u_max_m_s2=2e5 * (1 + 1e-5))) is None
    assert np.max(np.abs(np.diff(np.r_[0.0, 0.0, free.command], 2))) / d100.dt**2 > 2e5   # the limit bites


def test_design_refuses_or_projects_onto_the_limits(tmp_path, capsys, d100):
    from ffcore import design
    from ffcore.spec import SPEC_BY_NAME, Spec

    assert main(["design", "--du-max", "3"]) == 2
    # the first sample beyond 3 m/s of slew and the largest slew, from the design's command by numpy
    u = design("aci", d100, Spec().profile("trapezoid"), epsilon=SPEC_BY_NAME["epsilon_m"].default).command
    slew = np.abs(np.diff(np.r_[0.0, u])) / d100.dt
    k = int(np.argmax(slew > 3.0))
    assert f"sample {k}: slew = {slew[k]:.6g} m/s exceeds du_max_m_s = 3 m/s" in capsys.readouterr().err
    out = tmp_path / "u.csv"
    assert main(["design", "--du-max", "3", "--d2u-max", "3e5", "--limits", "project", "--out", str(out)]) == 0
    text = capsys.readouterr()
    assert "projected onto the drive's limits" in text.err and "max slew     3 m/s (limit 3)" in text.out
    u = np.loadtxt(out, delimiter=",", skiprows=1)[:, 1]
    assert violation(u, 1e-5, DriveLimits(du_max_m_s=3.0, d2u_max_m_s2=3e5)) is None


def test_learning_updates_are_projected_every_trial(tmp_path, capsys):
    out = tmp_path / "learn"
    assert main(["learn", "--iterations", "2", "--du-max", "3", "--limits", "project", "--linear", "--quiet",
                 "--out", str(out)]) == 0
    u = np.loadtxt(out / "command.csv", delimiter=",", skiprows=1)[:, 1]
    assert violation(u, 1e-5, DriveLimits(du_max_m_s=3.0)) is None
    rows = np.genfromtxt(out / "iterations.csv", delimiter=",", names=True)
    assert "holds" in rows.dtype.names and rows["holds"][-1] == 1
