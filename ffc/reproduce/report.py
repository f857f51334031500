"""``report.md``: our numbers beside the paper's, with the figures; all of the report's text.

Every function reads ``results.json``'s content (and, for Section III's
per-iteration table, the runs); the design titles and the paper's results per
design are the registry's (:mod:`ffcore.designs`).
"""

from __future__ import annotations

import numpy as np

from ffcore import designs
from ffcore.spec import STANDARD_GRAVITY

from ..learning import first_within
from ..text import ms, preview, trial
from . import carry_over

__all__ = ["render", "section2_lines", "optimal_lines", "learning_comparison_section", "comparison_lines",
           "comparison_tables", "comparison_summary", "carry_over_lines", "adaptation_lines", "PAPER_KINEMATIC"]

#: the paper's kinematic optimum (Section II); each design's result is its registry entry's paper_result
PAPER_KINEMATIC = "0.80 ms"


def render(results: dict, runs: dict, figures: list[str]) -> str:
    """The whole ``report.md``."""
    spec = results["spec"]
    alt = results["comparison_a_max"]
    a, a_alt = spec["a_max_m_s2"], alt["a_max_m_s2"]
    lines = [
        "# ffcore: Wen & Potsaid reproduced",
        "",
        f"Model: {results['model']['name']} (DC gain {results['model']['dc_gain']}), ZOH at "
        f"{spec['sample_rate_hz'] / 1e3:g} kHz: {results['model']['discrete_zeros']} discrete zeros, "
        f"{results['model']['unstable_discrete_zeros']} outside the unit circle.",
        "",
        f"Move {spec['length_m'] * 1e6:g} um, band +-{spec['epsilon_m'] * 1e6:g} um, v_max {spec['v_max_m_s']:g} m/s, "
        f"a_max {a:g} m/s^2 ({a / STANDARD_GRAVITY:.0f} g). The paper prints a_max = \"300 g = 3.43e9 um/s^2\", but "
        f"300 g is 2942 m/s^2 and 3.43e9 um/s^2 is 350 g; the last column below uses a_max = {a_alt:g} m/s^2.",
        "",
        "Settling time: the first instant after which |y - y_d| < epsilon for every later sample, counted "
        "from the first sample of the command actually applied (pre-actuation counts).",
        "",
    ]
    lines += section2_lines(results)
    det = results["details"]
    lines += [
        "",
        "Notes per design:",
        "",
    ]
    for m, entry in results["feedforward"].items():
        lines.append(f"- **{m}**: {entry['note']}")
    lines += [
        f"- **hinf, F W^-1 variant**: settles at {ms(det['hinf_fw_settle_s'])} with a "
        f"{det['hinf_fw_preview_s'] * 1e6:.0f} us preview.",
        "",
        "### Where we differ from the paper, and why",
        "",
        f"- *Kinematic optimum.* The time-optimal triangle for this move takes {ms(results['kinematic']['settle_s'])}; "
        "the paper's 0.80 ms fits 300 g only when the output may enter the band moving and brake inside it "
        "(about 0.79 ms), not 3.43e9 um/s^2 (0.7636 ms).",
        "- *Approximate causal inverse.* Eq. (5) as printed contains 1/N_u(z), whose factors carry a delay of "
        "n_u = 7 samples that causality does not need; ffcore removes it (G F = z^-1 times an all-pass). "
        "Kept, it costs 70 us at 100 kHz.",
        "- *Non-causal inversion.* The paper could not get good tracking (numerical errors). Here the unstable "
        "zeros run backward in time as second-order sections and the inverse is exact to round-off; the cost "
        "is pre-actuation, and almost all of its energy is in the last few samples, so a short truncated "
        "pre-actuation settles fastest.",
        "- *ZPETC.* Its zero-phase G F is far from unity gain at high frequency for this plant (zeros close to "
        "z = 1 in N_u(1)); the command is metres for a 500 um move, as the paper anticipated.",
        f"- *Model matching.* Every stable F leaves |G F - W| >= max|W(z_i)| = {det['hinf']['bound']:.3f} at the "
        f"unstable zeros; the optimum (gamma {det['hinf']['gamma_opt']:.3f}) has G F(1) = {_dc_opt(det['hinf'])}, "
        f"the controller used (gamma {det['hinf']['gamma']:.3f}) {det['hinf']['dc_before_correction']:.3f}, so F "
        "is DC corrected. The paper's time shift "
        f"({(det.get('hinf_shift_s') or 0) * 1e6:.0f} us here) moves the output onto y_des but moves the "
        "command's start by the same amount: counted from the first applied sample, the settling time is "
        "unchanged.",
        "",
    ]
    lines += optimal_lines(results)
    lines += _section3(results, runs)
    lines += learning_comparison_section(results)
    lines += carry_over_lines(results.get("carry_over", {}))
    lines += adaptation_lines(results.get("adaptation", {}))
    lines += [
        "## Figures",
        "",
    ]
    for f in figures:
        lines.append(f"![{f}]({f})")
        lines.append("")
    lines += [f"Run time: {results['run']['elapsed_s']:.1f} s ({results['run']['date']}).", ""]
    return "\n".join(lines)


def _dc_opt(hinf: dict) -> str:
    v = hinf.get("dc_at_optimum")
    return "(not formed by SLICOT at the optimum)" if v is None else f"{v:.3f}"


def section2_lines(results: dict) -> list[str]:
    """The Section II table: every design of ``results["feedforward"]`` beside the paper (registry entries)."""
    spec, alt = results["spec"], results["comparison_a_max"]
    a, a_alt = spec["a_max_m_s2"], alt["a_max_m_s2"]
    lines = [
        "## Section II: inverse dynamics on the model",
        "",
        f"| design | paper | ffcore, a_max {a:g} | ffcore, a_max {a_alt:g} | preview | max abs u | peak accel of y |",
        "|---|---|---|---|---|---|---|",
        f"| kinematic (trapezoid duration) | {PAPER_KINEMATIC} | {ms(results['kinematic']['settle_s'])} "
        f"| {ms(alt['kinematic']['settle_s'])} | | | |",
    ]
    for m, entry in results["feedforward"].items():
        lines.append(
            f"| {designs.get(m).title} | {designs.get(m).paper_result or 'not in the paper'} | {ms(entry['settle_s'])} | "
            f"{ms(alt['feedforward'][m]['settle_s'])} | {preview(entry['preview_s'])} | "
            f"{_length(entry['max_abs_command_m'])} | {entry['peak_accel_m_s2']:.4g} m/s^2 |")
    return lines


def learning_comparison_section(results: dict) -> list[str]:
    """Update laws compared on mismatched stages (:mod:`ffc.reproduce.learning_comparison`); [] without it."""
    rows = results.get("learning_comparison")
    if rows is None:
        return []
    return comparison_lines(rows, results.get("learning_comparison_setup", {}))


def _length(x: float) -> str:
    return f"{x * 1e6:.4g} um" if abs(x) < 0.1 else f"{x:.3g} m"


def _section3(results: dict, runs: dict) -> list[str]:
    spec = results["spec"]
    eps = spec["epsilon_m"]
    a, b = runs["from_inverse"], runs["zero_init_halfsine"]
    ia = a.result.iterations
    ib = b.result.iterations
    ka, kb = first_within(a, eps), first_within(b, eps)
    tail_a = ia[7:] if len(ia) > 7 else ia[-1:]
    p = results["plant"]
    lines = [
        "## Section III: iterative learning on the physical stage",
        "",
        "The hardware is replaced by ffcore's built-in stage: the identified model plus Coulomb "
        f"{p['coulomb_n']:g} N and Stribeck {p['stribeck_n']:g} N friction on a servo path of stiffness "
        f"{p['servo_stiffness_n_m']:.3g} N/m at {p['servo_bandwidth_hz']:g} Hz, the 6.9 kHz mode moved by "
        f"{p['mode_frequency_shift'] * 100:+g} % with damping x{p['mode_damping_scale']:g}, DC gain error "
        f"{p['dc_gain_error'] * 100:+g} % and a {p['input_delay_s'] * 1e6:g} us input delay (all in `results.json` "
        f"under `plant`). Step size alpha = {results['ilc']['from_inverse']['alpha']:.3f} "
        "(2 / (G(1)^2 + ||G||inf^2), inside the monotone range).",
        "",
        "| run | paper | ffcore |",
        "|---|---|---|",
        f"| approximate causal inverse on the stage (trial 0) | lags near the end; worse than the model's 0.86 ms | "
        f"{ms(ia[0].settle_s)} (model {ms(results['feedforward'].get('aci', {}).get('settle_s'))}), max abs(y - y*) "
        f"{ia[0].max_abs_error_m * 1e6:.2f} um |",
        f"| ILC from the inverse, y* = G u* | within 1 um, 0.86 ms after 7 iterations | within 1 um from iteration "
        f"{ka if ka is not None else 'never'}; after 7: {ms(ia[min(7, len(ia) - 1)].settle_s)}, max abs(y - y*) "
        f"{ia[min(7, len(ia) - 1)].max_abs_error_m * 1e6:.3f} um; iterations 7..{ia[-1].iteration}: max abs(y - y*) at most "
        f"{max(i.max_abs_error_m for i in tail_a) * 1e6:.3f} um (no drift) |",
        f"| ILC from zero input, half-sine profile | tracked almost exactly after 7 iterations, settling about 0.95 ms | "
        f"within 1 um of y* over the whole trial from iteration {kb if kb is not None else 'never'}; after 7: "
        f"{ms(ib[min(7, len(ib) - 1)].settle_s)} against the profile's {b.profile_duration_s * 1e3:.3f} ms "
        f"(reference shifted by {b.reference_shift * b.dt * 1e6:.0f} us) |",
        "",
        "Per iteration (max abs(y - y*) [um] / settling [ms]):",
        "",
        "| iteration | " + " | ".join(str(i.iteration) for i in ia) + " |",
        "|---|" + "---|" * len(ia),
        "| from inverse | " + " | ".join(f"{i.max_abs_error_m * 1e6:.3f} / {_ms_short(i.settle_s)}" for i in ia) + " |",
        "| zero init, half-sine | " + " | ".join(f"{i.max_abs_error_m * 1e6:.3f} / {_ms_short(i.settle_s)}" for i in ib)
        + " |",
        "",
        f"Stopped: from inverse: {a.result.stopped}; zero init: {b.result.stopped}.",
        "",
        "- *Reference for zero initial input.* y_des itself cannot be followed from its first samples by a "
        "non-minimum-phase model without pre-actuation; y* is y_des delayed by the model's low-frequency group "
        f"delay ({b.reference_shift} samples), the delay every causal unity-gain inverse adds. The paper's "
        "0.95 ms is below the half-sine's own duration at 300 g (1.033 ms) and matches its duration at 3.43e9 um/s^2 "
        "(0.957 ms): the paper's half-sine used the larger a_max.",
        "",
    ]
    return lines


def _ms_short(t) -> str:
    return ms(t, digits=2, unit=False, none="-")


# --------------------------------------------------------------------------- beyond the paper


def optimal_lines(results: dict) -> list[str]:
    o, d = results["optimal"], results["details"]["optimal"]
    other = d["other_rate"]
    aci = results["feedforward"].get("aci", {}).get("settle_s")
    kind = "for a command of any length" if d["certified_any_input"] else "within the horizon"
    a_max = results["spec"]["a_max_m_s2"]
    aci_acc = results["feedforward"].get("aci", {}).get("peak_accel_m_s2")
    aci_text = ("" if aci_acc is None else
                f"; the approximate causal inverse's output peaks at {aci_acc:.4g} m/s^2, "
                + ("above a_max" if aci_acc > a_max * 1.001 else "within a_max"))
    return [
        "## Beyond the paper: the minimum settling time of the problem as posed",
        "",
        "The paper states the problem exactly (the fastest settling into +-epsilon under the output's velocity "
        "and acceleration limits) but solves an easier one. `ffc optimal` solves it: for a candidate settling "
        "sample K the constraints are a sparse linear program (states as variables), the smallest feasible K is "
        "searched, and K - 1 is certified infeasible by HiGHS.",
        "",
        "| | sample rate | ffcore |",
        "|---|---|---|",
        f"| minimum settling time on the model | {results['spec']['sample_rate_hz'] / 1e3:g} kHz | "
        f"{ms(o['settle_s'])}; {ms(o['infeasible_below_s'])} infeasible {kind} |",
        f"| same | {other['sample_rate_hz'] / 1e3:g} kHz | {ms(other['settle_s'])}; "
        f"{ms(other['infeasible_below_s'])} infeasible |",
        f"| approximate causal inverse (Section II) | {results['spec']['sample_rate_hz'] / 1e3:g} kHz | {ms(aci)} |",
        f"| kinematic bound, exact stop (triangle) | | {ms(d['exact_stop_s'])} |",
        f"| kinematic bound using the band (double integrator, same LP) | {results['spec']['sample_rate_hz'] / 1e3:g} kHz | "
        f"{ms(d['band_double_integrator_s'])} |",
        "",
        f"The non-minimum-phase zeros cost {((o['settle_s'] or 0) - (d['band_double_integrator_s'] or 0)) * 1e6:.0f} us "
        "over the double integrator that may use the band. The optimal output respects the limits "
        f"(peak velocity {o['peak_velocity_m_s']:.3g} m/s, peak acceleration {o['peak_accel_m_s2']:.4g} m/s^2, "
        f"a_max {a_max:.4g}){aci_text}. Search: {d['n_lp_solves']} LPs in {o['solve_time_s']:.1f} s.",
        "",
    ]


def _growth(row: dict) -> str:
    if row["monotonic"]:
        return "yes"
    k = int(np.argmax(np.diff(row["error_norms_m"]) / np.array(row["error_norms_m"][:-1]))) + 1
    return f"no (+{row['largest_growth'] * 100:.1f} % at trial {k})"


def comparison_tables(rows: list[dict], setup: dict) -> list[str]:
    """The comparison table (one per start) from ``results.json`` rows."""
    lines = []
    for start in dict.fromkeys(r["start"] for r in rows):
        n = setup["trials"].get(start) if setup else None
        lines += [f"Start: {start}" + (f" ({n} learning trials):" if n else ":"), "",
                  "| method | plant | trials to 1 um | trials to 1 um and T* + 10 us | last max abs(y - y*) | "
                  "last settling | monotonic | during the move |",
                  "|---|---|---|---|---|---|---|---|"]
        for r in rows:
            if r["start"] != start:
                continue
            stop = " (stopped: diverging)" if r["stopped"].startswith("diverging") else ""
            lines.append(f"| {r['method']} | {r['plant']} | {trial(r['trials_to_1um'])} | "
                         f"{trial(r['trials_to_target'])} | {r['final_max_abs_error_m'] * 1e6:.3f} um | "
                         f"{ms(r['final_settle_s'])}{stop} | {_growth(r)} | {'yes' if r['monotonic_move'] else 'no'} |")
        lines.append("")
    return lines


def comparison_lines(rows: list[dict], setup: dict) -> list[str]:
    """The report section: setup, the tables, how to read them."""
    if "skipped" in setup:
        return ["## Learning toward the optimum: update laws compared", "", f"Skipped: {setup['skipped']}", ""]
    opt, tgt = setup["optimal_settle_s"], setup["target_settle_s"]
    lines = [
        "## Learning toward the optimum: update laws compared",
        "",
        f"T* = {ms(opt)}: the LP minimum settling time on the model (`ffcore.optimal`). y* is the model "
        f"output of the LP optimum for a {setup['reference_band_m'] * 1e6:g} um band (it settles in the 1 um band "
        f"at {ms(setup['reference_settle_s'])}): the 1 um optimum touches the band edge after T* and ends on it, "
        "so no learned output near it settles by T*. Target on the stage: max abs(y - y*) < 1 um and settled by "
        f"T* + 10 us = {ms(tgt)}. Trials of {setup['samples']} samples; the correction is held from sample "
        f"{setup['hold_from']}. Plants: the built-in stage (`default`), and the same with its Coulomb and Stribeck "
        "friction doubled, with its 6.9 kHz mode shift set to +5 %, with its input delay set to one sample. "
        "Monotonic: the error 2-norm fell at every trial (otherwise the largest growth and where); during the "
        f"move: the same for the samples before y* comes to rest (sample {setup['rest_index']}), before the "
        "stage sticks. Trial 0 is "
        "the initial command; a run the divergence guard stopped keeps its best iterate.",
        "",
        "Summary over the plants (worst case: the largest number of trials; never = not within the run):",
        "",
    ]
    lines += comparison_summary(rows)
    lines += comparison_tables(rows, setup)
    return lines


def comparison_summary(rows: list[dict]) -> list[str]:
    """Per method and start: worst-case trials to 1 um and to the target over the plants, monotonic runs."""
    starts = list(dict.fromkeys(r["start"] for r in rows))
    methods = list(dict.fromkeys(r["method"] for r in rows))
    head = ("| method | " + " | ".join(f"from {s}: trials to 1 um / to target; monotonic whole trial / during the move"
                                      for s in starts) + " |")
    lines = [head, "|---|" + "---|" * len(starts)]
    for m in methods:
        cells = []
        for s in starts:
            sel = [r for r in rows if r["method"] == m and r["start"] == s]
            cells.append(f"{_worst(r['trials_to_1um'] for r in sel)} / {_worst(r['trials_to_target'] for r in sel)}; "
                         f"{sum(r['monotonic'] for r in sel)} / {sum(r['monotonic_move'] for r in sel)} "
                         f"of {len(sel)} plants")
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    return lines + [""]


def _worst(values) -> str:
    values = list(values)
    return "never" if any(v is None for v in values) else str(max(values))


def _training_text(setup: dict) -> str:
    several = next((t for t in setup.get("training", {}).values() if len(t) > 1), [])
    moves = [f"{m['length_m'] * 1e6:g} um" if m else f"{setup['learned_on_m'] * 1e6:g} um" for m in several]
    return (", ".join(moves[:-1]) + " and " + moves[-1] + " trapezoids") if moves else "several moves"


def _carry_cell(r: dict) -> str:
    mark = "" if r["target_met"] else " (miss)"
    return f"{r['max_error_after_m'] * 1e6:.2f} um / {ms(r['settle_s'])}{mark}"


def carry_over_lines(entry: dict) -> list[str]:
    """The report section from ``results.json``'s ``carry_over`` entry."""
    if not entry or "moves" not in entry:
        return []
    setup = entry["setup"]
    methods = [carry_over.PLAIN, carry_over.REPLAYED, *setup["bases"]]
    lines = [
        "## Carry-over: a corrective filter learned on one move, applied to others (issue 19)",
        "",
        f"The basis law learns u = u* + Phi(y*, u*) theta on the paper's {setup['learned_on_m'] * 1e6:g} um trapezoid "
        f"({setup['trials']} trials, "
        "least squares through the model); the filter is then applied, without further trials, to moves it has "
        "never seen. The filters marked *3 lengths* are learned in one campaign on "
        f"{_training_text(setup)} ({setup['trials']} rounds, each playing every training move once, one least-squares "
        "step on all their errors: a user plays the training moves they choose; none is an unseen move). Beside "
        "them: the plain feedforward of each move (u* alone) and plain ILC learned on the same "
        f"move ({setup['replayed']}) replayed scaled by the length ratio. Every move's u* is its design's command "
        "given the model's final value from the hold (what the basis law plays: it rests at the trial's end). Each "
        "cell: the first trial's largest "
        "|y - y*| after the move (from the planned profile's rest) / its settling time. Target: settled within "
        f"epsilon by {setup['target_factor']:g} x the move's model-based settling time (y* = G u* on the model); "
        "\"(miss)\" marks a cell that does not reach it, and the list under each table says why, measured.",
        "",
        "Bases: *derivatives* is position, velocity, acceleration, jerk and snap of y* and Coulomb friction "
        "terms (the sign of y*'s velocity, and through 0.1, 0.3, 1 and 3 ms low-passes: a friction force acts inside "
        "the servo loop, so its effect on position is the sign filtered by the loop's disturbance response); "
        "*command FIR* adds three taps on u* (u*[k-1], u*[k], u*[k+1]), which express a shift of the whole command; "
        "*modes* adds u* through each of the model's pole pairs, (w^2 / D) u* and (2 w s / D) u* with D = s^2 + "
        "2 zeta w s + w^2: to first order, the command that corrects a stage whose mode has another frequency or "
        "damping than the model's, whatever the move.",
        "",
        "Trials to learn the learning move (within epsilon of y* and settled by the target), per stage (the "
        "*3 lengths* filters: rounds, each of as many trials as training moves):",
        "",
    ]
    learn_rows = entry["learning"]
    plants = list(dict.fromkeys(r["plant"] for r in learn_rows))
    lmethods = list(dict.fromkeys(r["method"] for r in learn_rows))
    lines += ["| stage | " + " | ".join(lmethods) + " |", "|---" * (len(lmethods) + 1) + "|"]
    for p in plants:
        cells = []
        for m in lmethods:
            r = next(x for x in learn_rows if x["plant"] == p and x["method"] == m)
            t = "never" if r["trials_to_learn"] is None else str(r["trials_to_learn"])
            cells.append(f"{t} ({r['final_max_abs_error_m'] * 1e6:.2f} um, {ms(r['final_settle_s'])} last)")
        lines.append(f"| {p} | " + " | ".join(cells) + " |")
    lines.append("")
    rows = entry["moves"]
    for p in plants:
        mine = [r for r in rows if r["plant"] == p]
        moves = list(dict.fromkeys((r["length_m"], r["profile"]) for r in mine))
        lines += [f"### Stage: {p}", "", "| move | model-based settling | " + " | ".join(methods) + " |",
                  "|---" * (len(methods) + 2) + "|"]
        misses = []
        for L, prof in moves:
            cells = [next(r for r in mine if (r["length_m"], r["profile"]) == (L, prof) and r["method"] == m)
                     for m in methods]
            lines.append(f"| {L * 1e6:g} um {prof} | {ms(cells[0]['model_settle_s'])} | "
                         + " | ".join(_carry_cell(c) for c in cells) + " |")
            misses += [f"- {L * 1e6:g} um {prof}, {c['method']}: {c['why']}" for c in cells[2:] if not c["target_met"]]
        counts = []
        for m in methods:
            rows_m = [r for r in mine if r["method"] == m]
            counts.append(f"{m} {sum(r['target_met'] for r in rows_m)} of {len(rows_m)}")
        lines += ["", "Moves reaching the target: " + "; ".join(counts) + "."]
        if misses:
            lines += ["", "Misses of the learned filters:", "", *misses]
        if all("holds" in r for r in mine):
            held = [f"{m} {sum(r['target_met'] and r['holds'] for r in mine if r['method'] == m)}" for m in methods]
            lines += ["", "Reaching the target and holding when the command is held on after the trial (what "
                      "`ffc learn` plays): " + "; ".join(held) + " of 6."]
            lines += [f"- {r['length_m'] * 1e6:g} um {r['profile']}, {r['method']}: {r['hold_why']}"
                      for r in mine if r["target_met"] and not r["holds"]]
        lines.append("")
    return lines



def adaptation_lines(entry: dict) -> list[str]:
    """The LMS section from ``results.json``'s ``adaptation`` entry (:mod:`ffc.reproduce.adaptation`)."""
    if not entry or "runs" not in entry:
        return []
    lines = [
        "## Adaptation within a move: the paper's adaptive corrective filter",
        "",
        "Section IV proposes \"an FIR filter with adaptive coefficients to generate the corrective input (similar to "
        "the adaptive least mean square filter)\". Here the coefficients of the corrective filter adapt at every "
        f"sample by a filtered-reference LMS (normalised step {entry['step']:g}; the proven stability bound is 2, "
        f"docs/design/lms.md), over {entry['moves']} consecutive 500 um moves with no batch update between them. "
        f"The plain feedforward: max |y - y*| {entry['plain_max_abs_error_m'] * 1e6:.2f} um, settling "
        f"{ms(entry['plain_settle_s'])}.",
        "",
        "| basis | " + " | ".join(f"move {k}" for k in range(entry["moves"])) + " |",
        "|---" * (entry["moves"] + 1) + "|",
    ]
    for name, run in entry["runs"].items():
        lines.append(f"| {name} | " + " | ".join(f"{m['max_abs_error_m'] * 1e6:.2f} um, {ms(m['settle_s'])}"
                                                 for m in run["moves"]) + " |")
    held = [f"{name} {sum(bool(m.get('holds')) for m in run['moves'])} of {len(run['moves'])}"
            for name, run in entry["runs"].items()]
    lines += ["", "Each cell: max |y - y*| over the move's trial, settling time. The coefficients adapt on the basis "
              "law's held base (the plain feedforward here) with its rest window and freeze from the hold sample, so "
              "every move's command rests at the trial's end; moves whose settling holds with the command played "
              "on after the trial: " + "; ".join(held) + ". FIR taps on a smooth y* are nearly "
              "collinear, so the adaptation moves little more than their sum (a gain), which cannot express the "
              "friction lag; the derivative family's Coulomb terms can.", ""]
    return lines
