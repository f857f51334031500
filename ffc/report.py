"""``report.md``: our numbers beside the paper's, with the figures."""

from __future__ import annotations

from ffcore import designs
from ffcore.spec import STANDARD_GRAVITY

from . import learning_comparison
from .section3 import first_within
from .section_optimal import report_lines as optimal_lines

__all__ = ["render", "ms", "section2_lines", "learning_comparison_section", "PAPER_KINEMATIC"]

#: the paper's kinematic optimum (Section II); each design's result is its registry entry's paper_result
PAPER_KINEMATIC = "0.80 ms"


def ms(t) -> str:
    return "not settled" if t is None else f"{t * 1e3:.3f} ms"


def render(results: dict, s2, s2_alt, runs: dict, figures: list[str]) -> str:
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
        f"unstable zeros; the optimum ({det['hinf']['gamma_opt']:.3f}) has G F(1) = "
        f"{det['hinf']['dc_before_correction']:.3f}, so F is DC corrected. The paper's time shift "
        f"({(det.get('hinf_shift_s') or 0) * 1e6:.0f} us here) moves the output onto y_des but moves the "
        "command's start by the same amount: counted from the first applied sample, the settling time is "
        "unchanged.",
        "",
    ]
    lines += optimal_lines(results)
    lines += _section3(results, runs)
    lines += learning_comparison_section(results)
    lines += [
        "## Figures",
        "",
    ]
    for f in figures:
        lines.append(f"![{f}]({f})")
        lines.append("")
    lines += [f"Run time: {results['run']['elapsed_s']:.1f} s ({results['run']['date']}).", ""]
    return "\n".join(lines)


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
            f"{ms(alt['feedforward'][m]['settle_s'])} | {entry['preview_s'] * 1e6:.0f} us | "
            f"{_length(entry['max_abs_command_m'])} | {entry['peak_accel_m_s2']:.4g} m/s^2 |")
    return lines


def learning_comparison_section(results: dict) -> list[str]:
    """Update laws compared on mismatched stages (``ffc/learning_comparison.py``); [] without the entry."""
    rows = results.get("learning_comparison")
    if rows is None:
        return []
    return learning_comparison.report_lines(rows, results.get("learning_comparison_setup", {}))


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
    return "-" if t is None else f"{t * 1e3:.2f}"
