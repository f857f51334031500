"""The figures of ``ffc reproduce``: the paper's Fig. 3-15 and ours beyond it.

Every figure draws results computed before it (:mod:`ffc.reproduce.section2`,
:mod:`~ffc.reproduce.section3`, :mod:`~ffc.reproduce.optimal`,
:mod:`~ffc.reproduce.learning_comparison`) into the staging folder; none
computes a result. :func:`jobs` lists them as zero-argument jobs, one figure
each, which :func:`ffc.plots.render` draws on the available cores. Every figure
that shows a settling result has an error panel zoomed on the +-epsilon band
with the settling instants marked (:class:`ffc.plots.ErrorPanel`), as the
paper's Figs. 7, 9, 11 and 13.
"""

from __future__ import annotations

from functools import partial
from pathlib import Path

import numpy as np

from ffcore import DiscreteModel
from ffcore.hinf import target_filter
from ffcore.spec import Spec

from .. import plots
from ..learning import LearningRun, trial_error_panel
from ..text import ms as fmt_ms
from .carry_over import CarryOver
from .learning_comparison import Comparison
from .optimal import OptimalSection
from .section2 import Section2

__all__ = ["jobs", "section2", "section3", "optimal", "learning_comparison", "carry_over"]


def jobs(s2: Section2, opt: OptimalSection, runs: dict[str, LearningRun], spec: Spec, comparison: Comparison | None,
         stage, carried: CarryOver | None = None) -> list:
    """Every figure of the report as a job (``job() -> path``), in the report's order (the learning comparison,
    the most expensive, last)."""
    out = section2(s2, stage) + optimal(opt, s2, stage) + section3(runs, spec, stage)
    out += carry_over(carried, stage) if carried is not None else []
    return out + (learning_comparison(comparison, stage) if comparison is not None else [])


def section2(s2: Section2, stage) -> list:
    """The Section II figures (Fig. 3-10 and all designs) as jobs."""
    out = [partial(_fig03, s2, stage), partial(_fig04, s2, stage)]
    if "aci" in s2.designs:
        out += [partial(_fig05, s2, stage),
                partial(_command, s2, "aci", stage, "fig06_aci_command.png",
                        "Fig. 6: command input, approximate causal inverse"),
                partial(_output, s2, "aci", stage, "fig07_aci_output.png",
                        "Fig. 7: output response, approximate causal inverse")]
    if "hinf" in s2.designs:
        out += [partial(_fig08, s2, stage), partial(_fig09, s2, stage), partial(_fig10, s2, stage)]
    return out + [partial(_all_methods, s2, stage)]


def _freqs(s2: Section2) -> np.ndarray:
    return np.logspace(1, np.log10(0.5 / s2.dmodel.dt), 1500)


def _fig03(s2: Section2, stage) -> Path:
    d, m = s2.dmodel, s2.model
    f = _freqs(s2)
    modes = np.abs(m.poles[m.poles.imag > 0]) / (2 * np.pi)
    return plots.bode(stage.file("figures/fig03_model_bode.png"), f,
                      [("continuous model (Table I)", m.freqresp(f)),
                       (f"ZOH at {d.sample_rate_hz / 1e3:g} kHz", d.freqresp(f))],
                      title="Fig. 3: identified stage model", marks_hz=modes)


def _fig04(s2: Section2, stage) -> Path:
    um, ms = 1e6, 1e3
    t, y_cont, y_zoh = s2.extra["step"]
    return plots.time_series(
        stage.file("figures/fig04_step_27um.png"),
        [[plots.Line(t * ms, y_cont * um, "continuous model"), plots.Line(t * ms, y_zoh * um, "ZOH model", "--")]],
        title="Fig. 4: 27 um step response of the model", ylabels=["position [um]"])


def _fig05(s2: Section2, stage) -> Path:
    d, f = s2.dmodel, _freqs(s2)
    gf = d.as_filter().then(s2.designs["aci"].filter).freqresp(f, d.dt)
    return plots.bode(stage.file("figures/fig05_aci_bode.png"), f, [("G F (approximate causal inverse)", gf)],
                      title="Fig. 5: overall transfer function, approximate causal inverse")


def _fig08(s2: Section2, stage) -> Path:
    d, f = s2.dmodel, _freqs(s2)
    gf = d.as_filter().then(s2.designs["hinf"].filter).freqresp(f, d.dt)
    gfw = d.as_filter().then(s2.designs["hinf_fw"].filter).freqresp(f, d.dt)
    return plots.bode(stage.file("figures/fig08_hinf_bode.png"), f,
                      [("G F", gf), ("W, eq. (7)", model_matching_target(d, f)), ("G F W^-1", gfw)],
                      title="Fig. 8: model matching, G F against W")


def _settle_at(start_s: float, settle_s: float | None, label: str, color: str):
    """A settling instant on a figure's ms axis: `settle_s` counted from `start_s` (the first applied sample)."""
    at = None if settle_s is None else (start_s + settle_s) * 1e3
    return plots.Settle(at, label + ("" if at is None else f" settles {fmt_ms(settle_s)}"), color)


def design_settle(ff, ev, label: str, color: str):
    """A design's settling instant on its command's time axis (0 = the reference's first sample)."""
    return _settle_at(float(ff.time[0]), ev.settling.time_s, label, color)


def model_matching_target(d: DiscreteModel, f) -> np.ndarray:
    return target_filter(d.dt)[0].freqresp(f, d.dt)


def _window(s2: Section2, shown=None):
    """The time window [ms]: the move and its settling, and the settling instant of a shown (design, evaluation)."""
    end = 1.8 * max(s2.profile.duration_s, 0.5e-3)
    if shown is not None:
        ff, ev = shown
        if ev.settling.time_s is not None:
            end = max(end, 1.15 * (float(ff.time[0]) + ev.settling.time_s))
    return (-0.1 * end * 1e3, end * 1e3)


def _command(s2, method, stage, name, title) -> Path:
    ff = s2.designs[method]
    um, ms = 1e6, 1e3
    return plots.time_series(stage.file(f"figures/{name}"),
                             [[plots.Line(ff.time * ms, ff.command * um, "command u*"),
                               plots.Line(ff.time * ms, ff.reference_on_grid() * um, "y_des", "--")]],
                             title=title, ylabels=["[um]"], xlim=_window(s2))


def _output(s2, method, stage, name, title) -> Path:
    ff, ev = s2.designs[method], s2.evaluations[method]
    um, ms = 1e6, 1e3
    t = ff.time
    return plots.time_series(stage.file(f"figures/{name}"),
                             [[plots.Line(t * ms, ev.output * um, "output y = G u*"),
                               plots.Line(t * ms, ff.reference_on_grid() * um, "y_des", "--")],
                              plots.ErrorPanel([plots.Line(t * ms, (ev.output - s2.spec.length_m) * um, "y - y_d")],
                                               epsilon=s2.spec.epsilon_m * um,
                                               settles=[design_settle(ff, ev, method, "C0")])],
                             title=title, ylabels=["position [um]", "y - y_d [um]"], xlim=_window(s2, [ff, ev]))


def _fig09(s2, stage) -> Path:
    """Fig. 9: the model-matching command and its version shifted by the paper's time shift."""
    ff = s2.designs["hinf"]
    um, ms = 1e6, 1e3
    shift = s2.extra["hinf_shift_samples"]
    t = ff.time
    return plots.time_series(stage.file("figures/fig09_hinf_command.png"),
                             [[plots.Line(t * ms, ff.command * um, "command (F y_des)"),
                               plots.Line((t - shift * ff.dt) * ms, ff.command * um,
                                          f"shifted by {shift * ff.dt * 1e6:.0f} us", "--")]],
                             title="Fig. 9: command input comparison, model matching", ylabels=["[um]"],
                             xlim=_window(s2))


def _fig10(s2, stage) -> Path:
    """Fig. 10: the model-matching output, shifted and not, against y_des; its error zoomed on the band."""
    ff, ev = s2.designs["hinf"], s2.evaluations["hinf"]
    um, ms = 1e6, 1e3
    shift = s2.extra["hinf_shift_samples"]
    t = ff.time
    ts = t - shift * ff.dt
    return plots.time_series(stage.file("figures/fig10_hinf_output.png"),
                             [[plots.Line(t * ms, ev.output * um, "simulated output"),
                               plots.Line(ts * ms, ev.output * um, "shifted output", "--"),
                               plots.Line(t * ms, ff.reference_on_grid() * um, "y_des", ":")],
                              plots.ErrorPanel([plots.Line(t * ms, (ev.output - s2.spec.length_m) * um, "y - y_d",
                                                           color="C0")],
                                               epsilon=s2.spec.epsilon_m * um,
                                               settles=[design_settle(ff, ev, "hinf", "C0")])],
                             title="Fig. 10: output comparison, model matching",
                             ylabels=["position [um]", "y - y_d [um]"], xlim=_window(s2, [ff, ev]))


def _all_methods(s2: Section2, stage):
    um, ms = 1e6, 1e3
    panels, labels = [], []
    for m, ff in s2.designs.items():
        if m not in s2.evaluations:
            continue
        ev = s2.evaluations[m]
        panels.append([plots.Line(ff.time * ms, ev.output * um, f"{m}: output (settles {fmt_ms(ev.settling.time_s)})"),
                       plots.Line(ff.time * ms, ff.command * um, f"{m}: command", "-", alpha=0.5)])
        labels.append(f"{m} [um]")
    for panel in panels:
        for ln in panel:
            # ZPETC's command is metres, not micrometres: clip for display, say so in the legend
            if np.max(np.abs(ln.y)) > 5 * s2.spec.length_m * um:
                ln.label += f" (clipped, peak {np.max(np.abs(ln.y)) / um:.3g} m)"
                ln.y = np.clip(ln.y, -2 * s2.spec.length_m * um, 2 * s2.spec.length_m * um)
    return plots.time_series(stage.file("figures/section2_all_methods.png"), panels,
                             title="Section II: command and output of each design (model)", ylabels=labels,
                             xlim=_window(s2))


def section3(runs: dict[str, LearningRun], spec: Spec, stage, *, shown: int = 7) -> list:
    """The Section III figures (Fig. 11-15 and the convergence) as jobs."""
    a, b = runs["from_inverse"], runs["zero_init_halfsine"]
    out = [partial(_fig11, a, spec, stage)]
    for r, fig_out, fig_in, tag in ((a, "fig12_ilc_output.png", "fig13_ilc_input.png", "from the inverse"),
                                    (b, "fig14_zero_init_output.png", "fig15_zero_init_input.png",
                                     "from zero input, half-sine")):
        k = min(shown, len(r.result.iterations) - 1)
        out += [partial(_ilc_output, r, k, stage, fig_out, tag), partial(_ilc_input, r, k, stage, fig_in, tag)]
    return out + [partial(_ilc_convergence, (a, b), spec, stage)]


def _t_ms(r: LearningRun) -> np.ndarray:
    return np.arange(r.result.reference.size) * r.dt * 1e3


def _trial_window(r: LearningRun, settles=()) -> tuple[float, float]:
    """The trial's window [ms]: the move and its settling, and every marked settling instant."""
    end = max(1.6 * r.profile_duration_s, 1.2e-3) * 1e3
    marks = [m.t for m in settles if m.t is not None]
    return (0.0, max([end] + [1.15 * m for m in marks]))


def _fig11(a: LearningRun, spec: Spec, stage) -> Path:
    """Fig. 11: the inverse's command on the model and on the stage; the errors zoomed on the band."""
    um = 1e6
    it0 = a.result.iterations[0]
    start = a.start_s(it0.command)
    t = _t_ms(a)
    marks = [_settle_at(start, a.model_settle_s, "model", "C0"), _settle_at(start, it0.settle_s, "plant", "C1")]
    return plots.time_series(
        stage.file("figures/fig11_model_vs_plant.png"),
        [[plots.Line(t, a.model_output * um, "model G u*"), plots.Line(t, it0.output * um, "plant", "--")],
         plots.ErrorPanel([plots.Line(t, (a.model_output - spec.length_m) * um, "model", color="C0"),
                           plots.Line(t, (it0.output - spec.length_m) * um, "plant", "--", color="C1")],
                          epsilon=spec.epsilon_m * um, settles=marks)],
        title="Fig. 11: approximate causal inverse, model against the physical stage",
        ylabels=["position [um]", "y - y_d [um]"], xlim=_trial_window(a, marks))


def _ilc_output(r: LearningRun, k: int, stage, name: str, tag: str) -> Path:
    """Fig. 12 / 14: reference, trial 0 and trial k; y - y_d zoomed on the band with the settling instants; y - y*."""
    um = 1e6
    t = _t_ms(r)
    it0, itk = r.result.iterations[0], r.result.iterations[k]
    errors = trial_error_panel(r, [it0, itk], styles=[":", "-"], colors=["C1", "C2"])
    return plots.time_series(
        stage.file(f"figures/{name}"),
        [[plots.Line(t, r.result.reference * um, "reference y*", "--", color="C0"),
          plots.Line(t, it0.output * um, "trial 0", ":", color="C1"),
          plots.Line(t, itk.output * um, f"after {k} iterations", color="C2")],
         errors,
         [plots.Line(t, (itk.output - r.result.reference) * um, f"y - y* after {k} iterations", color="C2")]],
        title=f"ILC {tag}: output", ylabels=["position [um]", "y - y_d [um]", "y - y* [um]"],
        xlim=_trial_window(r, errors.settles))


def _ilc_input(r: LearningRun, k: int, stage, name: str, tag: str) -> Path:
    um = 1e6
    t = _t_ms(r)
    return plots.time_series(
        stage.file(f"figures/{name}"),
        [[plots.Line(t, r.result.iterations[0].command * um, "initial input", "--"),
          plots.Line(t, r.result.iterations[k].command * um, f"after {k} iterations")]],
        title=f"ILC {tag}: input", ylabels=["command [um]"], xlim=_trial_window(r))


def _ilc_convergence(runs, spec: Spec, stage) -> Path:
    um, ms = 1e6, 1e3
    panels = [[], []]
    for r in runs:
        its = r.result.iterations
        x = [i.iteration for i in its]
        panels[0].append(plots.Line(x, [i.max_abs_error_m * um for i in its], f"{r.name}: max |y - y*|", "o-"))
        panels[0].append(plots.Line(x, [i.rms_error_m * um for i in its], f"{r.name}: rms", "s--"))
        panels[1].append(plots.Line(x, [np.nan if i.settle_s is None else i.settle_s * ms for i in its],
                                    f"{r.name}", "o-"))
    return plots.semilogy_series(stage.file("figures/ilc_convergence.png"), panels,
                                 title="ILC on the physical stage: error and settling time per iteration",
                                 ylabels=["error [um]", "settling [ms]"], xlabel="iteration",
                                 logy=[True, False], hlines=[spec.epsilon_m * um, None])


def optimal(sec: OptimalSection, s2: Section2, stage) -> list:
    """The optimal command and output beside the approximate causal inverse's, as a job."""
    return [partial(_optimal, sec, s2, stage)]


def _optimal(sec: OptimalSection, s2: Section2, stage) -> Path:
    um, ms = 1e6, 1e3
    r = sec.result
    t = np.arange(r.command.size) * r.dt * ms
    aci, ev = s2.designs["aci"], s2.evaluations["aci"]
    ta = (aci.time - aci.time[0]) * ms   # both commands from their first applied sample: settling instants compare
    end = 2.0 * sec.exact_stop_s * ms
    p = plots.time_series(
        stage.file("figures/optimal_command_output.png"),
        [[plots.Line(t, r.output * um, f"minimum settling output ({fmt_ms(r.settle_s)})"),
          plots.Line(ta, ev.output * um, f"approximate causal inverse ({fmt_ms(ev.settling.time_s)})", "--")],
         plots.ErrorPanel([plots.Line(t, (r.output - sec.spec.length_m) * um, "minimum settling", color="C0"),
                           plots.Line(ta, (ev.output - sec.spec.length_m) * um, "aci", "--", color="C1")],
                          epsilon=sec.spec.epsilon_m * um,
                          settles=[_settle_at(0.0, r.settle_s, "minimum settling", "C0"),
                                   _settle_at(0.0, ev.settling.time_s, "aci", "C1")]),
         [plots.Line(t, r.command * um, "minimum settling command"),
          plots.Line(ta, aci.command * um, "aci command", "--")]],
        title="Beyond the paper: the provably fastest command on the model",
        ylabels=["position [um]", "y - y_d [um]", "command [um]"], xlim=(0, end))
    return p


def learning_comparison(comp: Comparison, stage) -> list:
    """The learning comparison's figure as a job."""
    return [partial(_learning_comparison, comp, stage)]


def _learning_comparison(comp: Comparison, stage) -> Path:
    """Error 2-norm per trial, one panel per start and plant: ``figures/learning_comparison.png``."""
    from matplotlib.ticker import MaxNLocator
    starts = list(dict.fromkeys(r.start for r in comp.rows))
    plants = list(dict.fromkeys(r.plant for r in comp.rows))
    methods = list(dict.fromkeys(r.method for r in comp.rows))
    fig, axes = plots.subplots(len(starts), len(plants), figsize=(3.2 * len(plants), 2.9 * len(starts)),
                             squeeze=False, sharey="row")
    styles = ["o-", "s-", "^-", "v-", "d--", "x-", "+-"]
    by = {(r.start, r.plant, r.method): r for r in comp.rows}
    for i, start in enumerate(starts):
        for j, pname in enumerate(plants):
            ax = axes[i, j]
            for k, m in enumerate(methods):
                r = by.get((start, pname, m))
                if r is not None:
                    ax.semilogy(range(len(r.error_norms_m)), np.array(r.error_norms_m) * 1e6,
                                styles[k % len(styles)], ms=3, lw=1, label=m)
            ax.set_title(f"{pname}, from {start}", fontsize=9)
            plots.log_grid(ax, y=True)
            if i == len(starts) - 1:
                ax.set_xlabel("trial")
            if j == 0:
                ax.set_ylabel("||y - y*||_2 [um]")
    for ax in axes[-1]:
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    axes[0, 0].legend(fontsize=7, loc="lower left")
    fig.suptitle("Learning toward the LP optimum: error norm per trial", fontsize=10)
    fig.subplots_adjust(hspace=0.35)
    return plots.save_figure(fig, stage.file("figures/learning_comparison.png"), margins=(0.75, 0.15, 0.7, 0.5))




def carry_over(result: CarryOver, stage) -> list:
    """The carry-over figure as a job (none when the carry-over has no records)."""
    return [partial(_carry_over, result, stage)] if result.errors else []


def _carry_over(result: CarryOver, stage) -> Path:
    """y - y* of each unseen move's first trial, from 0.3 ms before the profile rests to 1.5 ms after, on the first
    stage: ``figures/carry_over.png``."""
    moves = list(result.rests)
    methods = list(dict.fromkeys(m for (_, _, m) in result.errors))
    cols = 3
    rows = (len(moves) + cols - 1) // cols
    fig, axes = plots.subplots(rows, cols, figsize=(4.0 * cols, 2.8 * rows), squeeze=False, sharey=True)
    styles = [":", "--", "-", "-."]
    for ax, (L, prof) in zip(axes.ravel(), moves):
        rest = result.rests[(L, prof)]
        for k, m in enumerate(methods):
            e = result.errors[(L, prof, m)]
            lo, hi = max(0, rest - int(0.3e-3 / result.dt)), min(e.size, rest + int(1.5e-3 / result.dt))
            t = np.arange(lo, hi) * result.dt * 1e3
            ax.plot(t, e[lo:hi] * 1e6, styles[k % len(styles)], lw=1, label=m)
        ax.axhline(1.0, color="0.4", lw=0.6)
        ax.axhline(-1.0, color="0.4", lw=0.6)
        ax.set_title(f"{L * 1e6:g} um {prof}", fontsize=9)
        ax.set_ylim(-3, 3)
        ax.grid(True, alpha=0.3)
        ax.set_xlabel("time [ms]")
    for ax in axes.ravel()[len(moves):]:
        ax.set_visible(False)
    axes[0, 0].set_ylabel("y - y* [um]")
    axes[0, 0].legend(fontsize=6, loc="best")
    fig.suptitle("Carry-over: first trial of unseen moves, the error around the end of the move (+-1 um lines)",
                 fontsize=10)
    fig.subplots_adjust(hspace=0.45)
    return plots.save_figure(fig, stage.file("figures/carry_over.png"), margins=(0.95, 0.2, 0.65, 0.6))  # the suptitle above the panel titles
