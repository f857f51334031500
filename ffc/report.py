"""``report.md``: our numbers beside the paper's, with the figures."""

from __future__ import annotations

from .section2 import METHOD_TITLES

__all__ = ["render", "ms"]

PAPER_SECTION2 = {
    "kinematic": "0.80 ms",
    "noncausal": "not pursued: long delay, numerical errors",
    "zpetc": "not pursued: no unity gain",
    "aci": "0.86 ms (7.5 % over 0.80)",
    "hinf": "0.86 ms (with a time shift)",
}


def ms(t) -> str:
    return "not settled" if t is None else f"{t * 1e3:.3f} ms"


def render(results: dict, s2, s2_alt, figures: list[str]) -> str:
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
        f"a_max {a:g} m/s^2 ({a / 9.80665:.0f} g). The paper prints a_max = \"300 g = 3.43e9 um/s^2\", but "
        f"300 g is 2942 m/s^2 and 3.43e9 um/s^2 is 350 g; the last column below uses a_max = {a_alt:g} m/s^2.",
        "",
        "Settling time: the first instant after which |y - y_d| < epsilon for every later sample, counted "
        "from the first sample of the command actually applied (pre-actuation counts).",
        "",
        "## Section II: inverse dynamics on the model",
        "",
        f"| design | paper | ffcore, a_max {a:g} | ffcore, a_max {a_alt:g} | preview | max abs u | peak accel of y |",
        "|---|---|---|---|---|---|---|",
        f"| kinematic (trapezoid duration) | {PAPER_SECTION2['kinematic']} | {ms(results['kinematic']['settle_s'])} "
        f"| {ms(alt['kinematic']['settle_s'])} | | | |",
    ]
    for m, entry in results["feedforward"].items():
        lines.append(
            f"| {METHOD_TITLES[m]} | {PAPER_SECTION2[m]} | {ms(entry['settle_s'])} | "
            f"{ms(alt['feedforward'][m]['settle_s'])} | {entry['preview_s'] * 1e6:.0f} us | "
            f"{_length(entry['max_abs_command_m'])} | {entry['peak_accel_m_s2']:.4g} m/s^2 |")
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
        "## Figures",
        "",
    ]
    for f in figures:
        lines.append(f"![{f}]({f})")
        lines.append("")
    lines += [f"Run time: {results['run']['elapsed_s']:.1f} s ({results['run']['date']}).", ""]
    return "\n".join(lines)


def _length(x: float) -> str:
    return f"{x * 1e6:.4g} um" if abs(x) < 0.1 else f"{x:.3g} m"
