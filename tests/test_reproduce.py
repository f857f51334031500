"""ffc reproduce: its files and the results.json keys other tools read (issues 2, 3, 7)."""

import json

import numpy as np
import pytest

from ffc.learning import session_config
from ffc.modelica import import_model
from ffcore import load_model
from ffc.reproduce import adaptation, carry_over
from ffcore.plant import PlantParams
from ffcore.session import LearningSession
from ffcore.spec import CARRY_OVER_MOVES, ILC_ITERATIONS, Spec

from conftest import TABLE_I_DC
from oracles import (dense_algorithm_1, dense_norm_optimal, first_applied_index, settle_index, table_i_dlsim,
                     table_i_hinf_norm, table_i_lifted)
from regression_values import LP_OPTIMUM_SETTLE_S

FF_KEYS = {"settle_s", "holds", "max_command_slew_m_s", "max_command_accel_m_s2", "preview_s", "max_abs_command_m", "peak_velocity_m_s", "peak_accel_m_s2", "note"}


@pytest.fixture(scope="module")
def report(reproduce_report):
    """The session's one run of the README's main command (conftest.reproduce_report)."""
    assert "[" in reproduce_report.stderr and " s]" in reproduce_report.stderr  # progress lines with the time
    return reproduce_report.out


def test_files(report):
    assert (report / "report.md").exists() and (report / "Stage.mo").exists()
    figs = {p.name for p in (report / "figures").glob("*.png")}
    assert figs == {"fig03_model_bode.png", "fig04_step_27um.png", "fig05_aci_bode.png", "fig06_aci_command.png",
                    "fig07_aci_output.png", "fig08_hinf_bode.png", "fig09_hinf_command.png", "fig10_hinf_output.png",
                    "section2_all_methods.png", "fig11_model_vs_plant.png", "fig12_ilc_output.png",
                    "fig13_ilc_input.png", "fig14_zero_init_output.png", "fig15_zero_init_input.png",
                    "ilc_convergence.png", "optimal_command_output.png", "learning_comparison.png", "carry_over.png"}
    md = (report / "report.md").read_text()
    for name in figs:   # each figure shown in the report, once
        assert md.count(f"![figures/{name}](figures/{name})") == 1, name
    assert not list(report.glob(".staging-*"))


def test_results_json_contract(report):
    r = json.loads((report / "results.json").read_text())
    assert set(r["spec"]) == {"length_m", "epsilon_m", "v_max_m_s", "a_max_m_s2", "sample_rate_hz"}
    assert r["spec"]["a_max_m_s2"] == pytest.approx(300 * 9.80665)
    assert r["kinematic"]["settle_s"] == pytest.approx(0.8245e-3, abs=1e-7)
    assert set(r["feedforward"]) == {"noncausal", "zpetc", "aci", "hinf"}
    for entry in r["feedforward"].values():
        assert set(entry) == FF_KEYS and isinstance(entry["note"], str) and entry["note"]
    assert r["feedforward"]["aci"]["settle_s"] == pytest.approx(0.86e-3, abs=5e-6)   # the paper's 0.86 ms
    assert set(r["optimal"]) == {"settle_s", "holds", "infeasible_below_s", "solve_time_s", "peak_velocity_m_s",
                                 "peak_accel_m_s2", "max_abs_command_m"}
    assert r["feedforward"]["aci"]["holds"] is True and r["optimal"]["holds"] is True
    assert r["optimal"]["settle_s"] <= r["feedforward"]["aci"]["settle_s"]
    assert set(r["plant"]) == set(PlantParams.names())
    for run in ("from_inverse", "zero_init_halfsine"):
        block = r["ilc"][run]
        assert {"initial", "alpha", "iterations"} <= set(block)
        assert [it["iteration"] for it in block["iterations"]] == list(range(ILC_ITERATIONS + 1))
        for it in block["iterations"]:
            assert set(it) == {"iteration", "settle_s", "holds", "max_abs_error_m", "rms_error_m"}
            assert it["holds"] in (True, False)
    assert r["ilc"]["from_inverse"]["initial"] == "aci" and r["ilc"]["zero_init_halfsine"]["initial"] == "zero"


def test_learning_comparison_rows(report):
    r = json.loads((report / "results.json").read_text())
    rows = r["learning_comparison"]
    assert len(rows) == 5 * 4 * 2   # laws x plants x starts (ffc.reproduce.learning_comparison)
    for row in rows:
        assert {"start", "method", "plant", "trials_to_1um", "trials_to_target", "final_max_abs_error_m",
                "final_settle_s", "monotonic", "monotonic_move", "error_norms_m"} <= set(row)
    assert r["learning_comparison_setup"]["optimal_settle_s"] == r["optimal"]["settle_s"]
    assert "Learning toward the optimum" in (report / "report.md").read_text()


def test_carry_over_rows(report):
    """The carry-over section (ffc.reproduce.carry_over): every unseen move x command x stage, trials to learn."""
    entry = json.loads((report / "results.json").read_text())["carry_over"]
    methods = {carry_over.PLAIN, carry_over.REPLAYED, *carry_over.BASES}
    assert len(entry["moves"]) == len(CARRY_OVER_MOVES) * len(methods) * 4
    for row in entry["moves"]:
        assert row["method"] in methods and set(row) >= {"length_m", "profile", "model_settle_s",
                                                          "max_error_after_m", "settle_s", "target_met", "why"}
        assert (row["why"] == "") == row["target_met"]
        assert (row["hold_why"] == "") == row["holds"]      # held on after the trial (what ffc learn plays)
    assert len(entry["learning"]) == (len(carry_over.BASES) + len(carry_over.ILC_LAWS)) * 4
    assert "## Carry-over" in (report / "report.md").read_text()
    lms = json.loads((report / "results.json").read_text())["adaptation"]
    assert set(lms["runs"]) == set(adaptation.BASES) and lms["step"] < 2
    assert all(len(run["moves"]) == adaptation.MOVES for run in lms["runs"].values())
    assert "## Adaptation within a move" in (report / "report.md").read_text()


def test_stage_mo_reads_back_to_the_model(report):
    # the Modelica package beside the report (one reproduce run serves both checks: it costs a minute)
    got = import_model(report / "Stage.mo", class_name="Stage", environ={}).model
    want = load_model()
    assert got.name == want.name
    for g, w in zip(np.sort_complex(got.poles), np.sort_complex(want.poles)):
        assert abs(g - w) < 1e-9 * abs(w)



def test_report_gives_each_hinf_dc_gain_to_its_controller(report):
    # issue 16: report.md gave the optimum the DC gain of the 1.1 x gamma_opt controller actually used
    r = json.loads((report / "results.json").read_text())
    h = r["details"]["hinf"]
    assert h["gamma"] == pytest.approx(1.1 * h["gamma_opt"], rel=1e-9)        # the controller used: 1.1 gamma_opt
    assert abs(h["dc_at_optimum"] - h["dc_before_correction"]) > 0.05          # two different controllers
    text = (report / "report.md").read_text()
    assert (f"the optimum (gamma {h['gamma_opt']:.3f}) has G F(1) = {h['dc_at_optimum']:.3f}, the controller used "
            f"(gamma {h['gamma']:.3f}) {h['dc_before_correction']:.3f}") in text


# ------------------------------------------------------------------ the numbers, against independent computations
def _stage(r, paper_model):
    from ffcore.plant import PhysicalPlant

    return PhysicalPlant(paper_model, PlantParams(**r["plant"]))


@pytest.mark.parametrize("run, profile, initial, reference", [
    ("from_inverse", "trapezoid", "aci", "model"), ("zero_init_halfsine", "halfsine", "zero", "shifted")])
def test_section_iii_first_trials_by_an_independent_computation(report, paper_model, run, profile, initial,
                                                                reference):
    """Trial 0 of results.json's Section III runs (the one every update law shares): its error from the session's
    initial command and reference played on the stage results.json names, the error's norms, and the settling
    time (the rule of tests/oracles.py) of the command held on for three trial lengths; the step 2 / (G(1)^2 +
    ||G||^2) from Table I's DC gain and a fine-grid peak gain. The later trials follow the fixed final value
    (ffcore.trial_update); Algorithm 1's free-final-value trials are held against dense Algorithm 1 in
    test_learning_methods.py."""
    r = json.loads((report / "results.json").read_text())
    block = r["ilc"][run]
    spec = Spec(**{k: r["spec"][k] for k in ("length_m", "epsilon_m", "v_max_m_s", "a_max_m_s2", "sample_rate_hz")})
    s = LearningSession(session_config(spec, load_model(), profile_kind=profile, initial=initial, reference=reference))
    stage = _stage(r, paper_model)
    assert block["alpha"] == pytest.approx(2.0 / (TABLE_I_DC**2 + table_i_hinf_norm(s.dt) ** 2), rel=1e-6)
    u0 = s.initial_command
    y = stage.simulate(np.concatenate([u0, np.full(3 * u0.size, u0[-1])]), s.dt, trial=0).position
    e = y[:s.samples] - s.reference
    first = block["iterations"][0]
    assert first["max_abs_error_m"] == pytest.approx(np.max(np.abs(e)), rel=1e-9)
    assert first["rms_error_m"] == pytest.approx(np.sqrt(np.mean(e**2)), rel=1e-9)
    k = settle_index(y, spec.length_m, spec.epsilon_m, start=first_applied_index(u0))
    if first["holds"]:        # a settling time is reported only where it holds (ffcore.holds)
        assert k is not None and first["settle_s"] == pytest.approx(k * s.dt, abs=1e-12)
    else:
        assert first["settle_s"] is None
    if initial == "zero":     # nothing moves: the output never enters the band
        assert k is None and first["settle_s"] is None


def test_feedforward_settling_times_by_an_independent_simulation(report, d100):
    """Each design's settling time in results.json equals the settling (rule of tests/oracles.py) of scipy's dlsim
    of its command on Table I; the ACI one is the paper's 0.86 ms; the LP optimum is the regression value the
    dense LP of test_optimal.py holds."""
    from ffcore import design
    from ffcore.spec import Spec as CoreSpec

    r = json.loads((report / "results.json").read_text())
    prof = CoreSpec().profile("trapezoid")
    for method, entry in r["feedforward"].items():
        ff = design(method, d100, prof, epsilon=1e-6)
        y = table_i_dlsim(ff.command, d100.dt)
        k = settle_index(y, 500e-6, 1e-6, start=first_applied_index(ff.command))
        assert k is not None and entry["settle_s"] == pytest.approx(k * d100.dt, abs=1e-12), method
    assert r["feedforward"]["aci"]["settle_s"] == pytest.approx(0.86e-3, abs=0.5 * d100.dt)     # Section II-C
    assert r["optimal"]["settle_s"] == pytest.approx(LP_OPTIMUM_SETTLE_S.value, abs=1e-12)
    assert r["optimal"]["infeasible_below_s"] == pytest.approx(LP_OPTIMUM_SETTLE_S.value - d100.dt, abs=1e-12)
    assert r["kinematic"]["settle_s"] == pytest.approx(2 * np.sqrt(500e-6 / (300 * 9.80665)), rel=1e-12)


@pytest.mark.parametrize("method, start", [("gradient (Algorithm 1)", "LP command"),
                                           ("norm-optimal, w = 0.01", "LP command"),
                                           ("gradient (Algorithm 1)", "zero input")])
def test_learning_comparison_rows_by_dense_computations(report, paper_model, lp_scenario, method, start):
    """Rows of the comparison on the default stage: the error norms of every trial from dense computations of
    the update law (the lifted matrix of scipy's dlsim: Algorithm 1, or the normal equations of norm-optimal
    ILC solved directly) from the same LP scenario, and the trials-to-1 um count that follows from them."""
    from ffc.reproduce.learning_comparison import TRIALS

    r = json.loads((report / "results.json").read_text())
    row = next(x for x in r["learning_comparison"] if x["method"] == method and x["start"] == start
               and x["plant"] == "default")
    sc = lp_scenario
    assert r["learning_comparison_setup"]["optimal_settle_s"] == pytest.approx(sc.optimal_settle_s, abs=1e-15)
    stage = _stage(r, paper_model)
    n, dt = sc.reference.size, sc.dt
    T = table_i_lifted(n, dt)
    u0 = sc.command if start == "LP command" else np.zeros(n)

    def plant(u, j):
        return stage.simulate(u, dt, trial=j).position

    if method.startswith("gradient"):
        alpha = 2.0 / (TABLE_I_DC**2 + table_i_hinf_norm(dt) ** 2)
        oracle = dense_algorithm_1(plant, T, u0, sc.reference, alpha=alpha, hold_from=sc.hold_from,
                                   trials=TRIALS[start])
        rel = 1e-6              # the steps differ by the two peak-gain grids (2e-8 relative)
    else:
        oracle = dense_norm_optimal(plant, T, u0, sc.reference, weight=0.01, hold_from=sc.hold_from,
                                    trials=TRIALS[start])
        rel = 1e-6              # LSQR stops at a 1e-10 relative residual
    np.testing.assert_allclose(row["error_norms_m"], [o.error_norm for o in oracle], rtol=rel)
    to_1um = next((j for j, o in enumerate(oracle) if o.max_abs_error_m < 1e-6), None)
    assert row["trials_to_1um"] == to_1um


def test_a_failure_while_figures_are_drawn_leaves_nothing(tmp_path, monkeypatch):
    """ffc reproduce draws Sections II and III on the other core while it computes the rest: a failure after
    that drawing started stops the worker, removes the staging folder and leaves the output folder empty."""
    from ffc import reproduce
    from ffc.common import load_discrete
    from ffcore.plant import HARDWARE_LIKE

    started = []

    def fail(*_a, **_k):
        started.append(True)
        raise RuntimeError("the learning comparison failed (test)")

    monkeypatch.setattr(reproduce.learning_comparison, "for_reproduce", fail)
    spec = Spec()
    data, cont, dmodel = load_discrete(None, spec.sample_rate_hz)
    out = tmp_path / "rep"
    with pytest.raises(RuntimeError, match="learning comparison failed"):
        reproduce.run(spec, data, cont, dmodel, HARDWARE_LIKE, iterations=2, out=out, progress=lambda _m: None)
    assert started == [True]
    assert out.is_dir() and list(out.iterdir()) == []


def test_the_lp_worker_functions_import_neither_scipy_signal_nor_the_study():
    """ffc reproduce solves its LPs in a worker forked before scipy.signal, matplotlib and ffc.reproduce are
    imported (ffc.commands.reproduce): a task whose function lived in a module importing them would import them
    there first (seconds of CPU, the worker idle meanwhile). In a fresh process ffc.optimum's functions leave all
    three unimported, and the search they return, carried here by pickle, verifies to minimum_settling's result
    (the one-call path, an independent run of the same LPs)."""
    import base64
    import pickle
    import subprocess
    import sys

    from ffc.optimum import band_bound_s
    from ffcore.optimal import double_integrator, minimum_settling

    code = ("import base64, pickle, sys\n"
            "from ffc.optimum import band_bound_s, search_at_rate, search_lps, search_spec_rate\n"
            "from ffcore.optimal import double_integrator\n"
            "from ffcore.spec import Spec\n"
            "s = search_lps(double_integrator(100e3), Spec(), polish=False)\n"
            "print(sorted(m for m in ('scipy.signal', 'matplotlib', 'ffc.reproduce') if m in sys.modules))\n"
            "print(base64.b64encode(pickle.dumps(s)).decode())\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out[0] == "[]"
    spec = Spec()
    r = pickle.loads(base64.b64decode(out[1])).result()
    oracle = minimum_settling(double_integrator(100e3), spec.length_m, epsilon=spec.epsilon_m, v_max=spec.v_max_m_s,
                              a_max=spec.a_max_m_s2, polish=False)
    assert r.feasible and (r.settle_index, r.message) == (oracle.settle_index, oracle.message)
    np.testing.assert_array_equal(r.command, oracle.command)
    assert band_bound_s(spec, 100e3) == oracle.settle_s


def test_the_command_tunes_the_garbage_collector_for_the_study_and_restores_it(tmp_path, monkeypatch):
    """ffc reproduce freezes the imported modules out of the collector's generations before its workers fork and
    collects the youngest generation less often while the study runs (ffc.commands.reproduce); a caller's process
    gets the collector back as it was: its thresholds and nothing left frozen."""
    import gc

    from ffc import optimum, reproduce
    from ffc.cli import main
    from ffc.commands.reproduce import GC_YOUNG_THRESHOLD

    seen = {}

    def study(*_a, **_k):
        seen.update(threshold=gc.get_threshold(), frozen=gc.get_freeze_count())
        return []

    monkeypatch.setattr(reproduce, "run", study)
    monkeypatch.setattr(optimum, "search_spec_rate", lambda *_a: None)    # no LPs: the study is not run
    monkeypatch.setattr(optimum, "start_band_bounds", lambda *_a: ())
    before = gc.get_threshold()
    assert gc.get_freeze_count() == 0
    assert main(["reproduce", "--quiet", "--out", str(tmp_path / "r")]) == 0
    assert seen["threshold"] == (GC_YOUNG_THRESHOLD, *before[1:]) and seen["frozen"] > 10_000
    assert gc.get_threshold() == before and gc.get_freeze_count() == 0
