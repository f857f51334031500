"""Beyond the paper: the minimum settling time of the problem as posed, for ``ffc reproduce``."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ffcore import ContinuousModel, zoh
from ffcore.optimal import OptimalResult, double_integrator, minimum_settling
from ffcore.spec import Spec

from . import plots

__all__ = ["OptimalSection", "run", "figures", "report_lines", "optimal_entry", "band_bound_s"]


@dataclass
class OptimalSection:
    spec: Spec
    result: OptimalResult
    band_bound_s: float | None
    exact_stop_s: float
    other_rate_hz: float
    other: OptimalResult
    other_band_bound_s: float | None

    def entry(self) -> dict:
        return optimal_entry(self.result)

    def details(self) -> dict:
        return {"certified_any_input": self.result.certified_any_input, "message": self.result.message,
                "n_lp_solves": self.result.n_lp_solves, "exact_stop_s": self.exact_stop_s,
                "band_double_integrator_s": self.band_bound_s,
                "other_rate": {"sample_rate_hz": self.other_rate_hz, "settle_s": self.other.settle_s,
                               "infeasible_below_s": self.other.infeasible_below_s,
                               "band_double_integrator_s": self.other_band_bound_s,
                               "solve_time_s": self.other.solve_time_s}}


def optimal_entry(r: OptimalResult) -> dict:
    """The results.json "optimal" block."""
    return {"settle_s": r.settle_s, "infeasible_below_s": r.infeasible_below_s, "solve_time_s": r.solve_time_s,
            "peak_velocity_m_s": r.peak_velocity_m_s, "peak_accel_m_s2": r.peak_accel_m_s2,
            "max_abs_command_m": r.max_abs_command_m}


def band_bound_s(spec: Spec, rate: float) -> float | None:
    """Kinematic bound using the band: the same LP on a ZOH double integrator [s]."""
    return minimum_settling(double_integrator(rate), spec.length_m, epsilon=spec.epsilon_m, v_max=spec.v_max_m_s,
                            a_max=spec.a_max_m_s2).settle_s


def _solve(spec: Spec, model: ContinuousModel, rate: float) -> tuple[OptimalResult, float | None]:
    r = minimum_settling(zoh(model, rate), spec.length_m, epsilon=spec.epsilon_m, v_max=spec.v_max_m_s,
                         a_max=spec.a_max_m_s2)
    return r, band_bound_s(spec, rate)


def run(spec: Spec, model: ContinuousModel, *, progress=print) -> OptimalSection:
    progress(f"beyond the paper: minimum settling time by LP at {spec.sample_rate_hz / 1e3:g} kHz")
    r, band = _solve(spec, model, spec.sample_rate_hz)
    other_rate = 200e3 if spec.sample_rate_hz != 200e3 else 100e3
    progress(f"  settle {r.settle_s * 1e3:.3f} ms, {r.infeasible_below_s * 1e3:.3f} ms certified infeasible "
             f"({r.n_lp_solves} LPs, {r.solve_time_s:.1f} s); again at {other_rate / 1e3:g} kHz")
    o, o_band = _solve(replace(spec, sample_rate_hz=other_rate), model, other_rate)
    return OptimalSection(spec=spec, result=r, band_bound_s=band, exact_stop_s=spec.profile("trapezoid").duration_s,
                          other_rate_hz=other_rate, other=o, other_band_bound_s=o_band)


def figures(sec: OptimalSection, s2, stage) -> list[str]:
    """The optimal command and output beside the approximate causal inverse's."""
    um, ms = 1e6, 1e3
    r = sec.result
    t = np.arange(r.command.size) * r.dt * ms
    aci, ev = s2.designs["aci"], s2.evaluations["aci"]
    end = 2.0 * sec.exact_stop_s * ms
    p = plots.time_series(
        stage.file("figures/optimal_command_output.png"),
        [[plots.Line(t, r.output * um, f"minimum settling output ({r.settle_s * ms:.3f} ms)"),
          plots.Line(aci.time * ms, ev.output * um, f"approximate causal inverse ({ms_or(ev.settling.time_s)})", "--")],
         [plots.Line(t, (r.output - sec.spec.length_m) * um, "minimum settling: y - y_d"),
          plots.Line(aci.time * ms, (ev.output - sec.spec.length_m) * um, "aci: y - y_d", "--")],
         [plots.Line(t, r.command * um, "minimum settling command"),
          plots.Line(aci.time * ms, aci.command * um, "aci command", "--")]],
        title="Beyond the paper: the provably fastest command on the model",
        ylabels=["position [um]", "error [um]", "command [um]"], xlim=(0, end))
    return [str(p.relative_to(stage.path))]


def ms_or(t) -> str:
    return "not settled" if t is None else f"{t * 1e3:.3f} ms"


def report_lines(results: dict) -> list[str]:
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
        f"{ms_or(o['settle_s'])}; {ms_or(o['infeasible_below_s'])} infeasible {kind} |",
        f"| same | {other['sample_rate_hz'] / 1e3:g} kHz | {ms_or(other['settle_s'])}; "
        f"{ms_or(other['infeasible_below_s'])} infeasible |",
        f"| approximate causal inverse (Section II) | {results['spec']['sample_rate_hz'] / 1e3:g} kHz | {ms_or(aci)} |",
        f"| kinematic bound, exact stop (triangle) | | {ms_or(d['exact_stop_s'])} |",
        f"| kinematic bound using the band (double integrator, same LP) | {results['spec']['sample_rate_hz'] / 1e3:g} kHz | "
        f"{ms_or(d['band_double_integrator_s'])} |",
        "",
        f"The non-minimum-phase zeros cost {((o['settle_s'] or 0) - (d['band_double_integrator_s'] or 0)) * 1e6:.0f} us "
        "over the double integrator that may use the band. The optimal output respects the limits "
        f"(peak velocity {o['peak_velocity_m_s']:.3g} m/s, peak acceleration {o['peak_accel_m_s2']:.4g} m/s^2, "
        f"a_max {a_max:.4g}){aci_text}. Search: {d['n_lp_solves']} LPs in {o['solve_time_s']:.1f} s.",
        "",
    ]
