"""ffc reproduce: its files and the results.json keys other tools read (issues 2, 3, 7)."""

import json

import numpy as np
import pytest

from ffc.modelica import import_model
from ffcore import load_model
from ffc.reproduce import adaptation, carry_over
from ffcore.plant import PlantParams
from ffcore.spec import CARRY_OVER_MOVES, ILC_ITERATIONS

FF_KEYS = {"settle_s", "holds", "max_command_slew_m_s", "max_command_accel_m_s2", "preview_s", "max_abs_command_m", "peak_velocity_m_s", "peak_accel_m_s2", "note"}


@pytest.fixture(scope="module")
def report(reproduce_report):
    """The session's one run of the README's main command (conftest.reproduce_report)."""
    assert "[" in reproduce_report.stderr and " s]" in reproduce_report.stderr  # progress lines with the time
    return reproduce_report.out


def test_files(report):
    assert (report / "report.md").exists() and (report / "Stage.mo").exists()
    figs = {p.name for p in (report / "figures").glob("*.png")}
    for name in ("fig03_model_bode.png", "fig04_step_27um.png", "fig05_aci_bode.png", "fig06_aci_command.png",
                 "fig07_aci_output.png", "fig08_hinf_bode.png", "fig11_model_vs_plant.png", "fig12_ilc_output.png",
                 "fig13_ilc_input.png", "fig14_zero_init_output.png", "fig15_zero_init_input.png",
                 "ilc_convergence.png", "optimal_command_output.png", "learning_comparison.png", "carry_over.png"):
        assert name in figs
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

