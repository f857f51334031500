"""The figures of ``ffc reproduce``: the paper's Fig. 3-15 and ours beyond it.

Every function draws results computed before it (:mod:`ffc.reproduce.section2`,
:mod:`~ffc.reproduce.section3`, :mod:`~ffc.reproduce.optimal`,
:mod:`~ffc.reproduce.learning_comparison`) into the staging folder and returns
the figures' paths relative to it; none computes a result.
"""

from __future__ import annotations

import numpy as np

from ffcore import DiscreteModel
from ffcore.hinf import target_filter
from ffcore.spec import Spec

from .. import plots
from ..learning import LearningRun
from ..text import ms as fmt_ms
from .learning_comparison import Comparison
from .optimal import OptimalSection
from .section2 import Section2

__all__ = ["section2", "section3", "optimal", "learning_comparison"]


def section2(s2: Section2, stage) -> list[str]:
    """Draw the Section II figures into the staging folder; returns their relative paths."""
    d, m = s2.dmodel, s2.model
    out = []
    um, ms = 1e6, 1e3
    f = np.logspace(1, np.log10(0.5 / d.dt), 1500)
    modes = np.abs(m.poles[m.poles.imag > 0]) / (2 * np.pi)

    out.append(_rel(plots.bode(stage.file("figures/fig03_model_bode.png"), f,
                               [("continuous model (Table I)", m.freqresp(f)),
                                (f"ZOH at {d.sample_rate_hz / 1e3:g} kHz", d.freqresp(f))],
                               title="Fig. 3: identified stage model", marks_hz=modes), stage))
    t = np.arange(int(3e-3 / d.dt)) * d.dt
    step = 27e-6
    out.append(_rel(plots.time_series(
        stage.file("figures/fig04_step_27um.png"),
        [[plots.Line(t * ms, m.step(t, step) * um, "continuous model"),
          plots.Line(t * ms, d.simulate(np.full(t.size, step)) * um, "ZOH model", "--")]],
        title="Fig. 4: 27 um step response of the model", ylabels=["position [um]"]), stage))

    if "aci" in s2.designs:
        ff = s2.designs["aci"]
        gf = d.as_filter().then(ff.filter).freqresp(f, d.dt)
        out.append(_rel(plots.bode(stage.file("figures/fig05_aci_bode.png"), f, [("G F (approximate causal inverse)", gf)],
                                   title="Fig. 5: overall transfer function, approximate causal inverse"), stage))
        out += _command_output(s2, "aci", stage, "fig06_aci_command.png", "fig07_aci_output.png",
                               "Fig. 6: command input, approximate causal inverse",
                               "Fig. 7: output response, approximate causal inverse")
    if "hinf" in s2.designs:
        ff = s2.designs["hinf"]
        mm_w = model_matching_target(d, f)
        gf = d.as_filter().then(ff.filter).freqresp(f, d.dt)
        gfw = d.as_filter().then(s2.designs["hinf_fw"].filter).freqresp(f, d.dt)
        out.append(_rel(plots.bode(stage.file("figures/fig08_hinf_bode.png"), f,
                                   [("G F", gf), ("W, eq. (7)", mm_w), ("G F W^-1", gfw)],
                                   title="Fig. 8: model matching, G F against W"), stage))
        out += _hinf_shift_figures(s2, stage)
    out.append(_rel(_all_methods(s2, stage), stage))
    return out


def model_matching_target(d: DiscreteModel, f) -> np.ndarray:
    return target_filter(d.dt)[0].freqresp(f, d.dt)


def _rel(path, stage) -> str:
    return str(path.relative_to(stage.path))


def _window(s2: Section2):
    end = 1.8 * max(s2.profile.duration_s, 0.5e-3)
    return (-0.1 * end * 1e3, end * 1e3)


def _command_output(s2, method, stage, cmd_name, out_name, cmd_title, out_title):
    ff, ev = s2.designs[method], s2.evaluations[method]
    um, ms = 1e6, 1e3
    t = ff.time
    y_des = ff.reference_on_grid()
    p1 = plots.time_series(stage.file(f"figures/{cmd_name}"),
                           [[plots.Line(t * ms, ff.command * um, "command u*"),
                             plots.Line(t * ms, y_des * um, "y_des", "--")]],
                           title=cmd_title, ylabels=["[um]"], xlim=_window(s2))
    p2 = plots.time_series(stage.file(f"figures/{out_name}"),
                           [[plots.Line(t * ms, ev.output * um, "output y = G u*"),
                             plots.Line(t * ms, y_des * um, "y_des", "--")],
                            [plots.Line(t * ms, (ev.output - s2.spec.length_m) * um, "y - target")]],
                           title=out_title, ylabels=["position [um]", "error [um]"],
                           band=None, xlim=_window(s2))
    return [_rel(p1, stage), _rel(p2, stage)]


def _hinf_shift_figures(s2, stage):
    """Fig. 9-10: the model-matching command and its shifted version, outputs against y_des."""
    ff, ev = s2.designs["hinf"], s2.evaluations["hinf"]
    um, ms = 1e6, 1e3
    y_des = ff.reference_on_grid()
    shift = s2.extra["hinf_shift_samples"]
    t = ff.time
    ts = t - shift * ff.dt
    p1 = plots.time_series(stage.file("figures/fig09_hinf_command.png"),
                           [[plots.Line(t * ms, ff.command * um, "command (F y_des)"),
                             plots.Line(ts * ms, ff.command * um, f"shifted by {shift * ff.dt * 1e6:.0f} us", "--")]],
                           title="Fig. 9: command input comparison, model matching", ylabels=["[um]"],
                           xlim=_window(s2))
    p2 = plots.time_series(stage.file("figures/fig10_hinf_output.png"),
                           [[plots.Line(t * ms, ev.output * um, "simulated output"),
                             plots.Line(ts * ms, ev.output * um, "shifted output", "--"),
                             plots.Line(t * ms, y_des * um, "y_des", ":")]],
                           title="Fig. 10: output comparison, model matching", ylabels=["position [um]"],
                           xlim=_window(s2))
    return [_rel(p1, stage), _rel(p2, stage)]


def _all_methods(s2: Section2, stage):
    um, ms = 1e6, 1e3
    panels, labels = [], []
    for m, ff in s2.designs.items():
        if m not in s2.evaluations:
            continue
        ev = s2.evaluations[m]
        panels.append([plots.Line(ff.time * ms, ev.output * um, f"{m}: output"),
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


def section3(runs: dict[str, LearningRun], spec: Spec, stage, *, shown: int = 7) -> list[str]:
    out = []
    um, ms = 1e6, 1e3
    a, b = runs["from_inverse"], runs["zero_init_halfsine"]

    def t(r):
        return np.arange(r.result.reference.size) * r.dt * ms

    def window(r):
        return (0, max(1.6 * r.profile_duration_s, 1.2e-3) * ms)

    it0 = a.result.iterations[0]
    out.append(plots.time_series(
        stage.file("figures/fig11_model_vs_plant.png"),
        [[plots.Line(t(a), a.model_output * um, "model G u*"), plots.Line(t(a), it0.output * um, "plant", "--")],
         [plots.Line(t(a), (a.model_output - spec.length_m) * um, "model - target"),
          plots.Line(t(a), (it0.output - spec.length_m) * um, "plant - target", "--")]],
        title="Fig. 11: approximate causal inverse, model against the physical stage",
        ylabels=["position [um]", "error [um]"], xlim=window(a)))
    for r, fig_out, fig_in, tag in ((a, "fig12_ilc_output.png", "fig13_ilc_input.png", "from the inverse"),
                                    (b, "fig14_zero_init_output.png", "fig15_zero_init_input.png",
                                     "from zero input, half-sine")):
        k = min(shown, len(r.result.iterations) - 1)
        itk = r.result.iterations[k]
        out.append(plots.time_series(
            stage.file(f"figures/{fig_out}"),
            [[plots.Line(t(r), r.result.reference * um, "reference y*", "--"),
              plots.Line(t(r), r.result.iterations[0].output * um, "trial 0", ":"),
              plots.Line(t(r), itk.output * um, f"after {k} iterations")],
             [plots.Line(t(r), (itk.output - r.result.reference) * um, f"y - y* after {k} iterations")]],
            title=f"ILC {tag}: output", ylabels=["position [um]", "error [um]"], xlim=window(r)))
        out.append(plots.time_series(
            stage.file(f"figures/{fig_in}"),
            [[plots.Line(t(r), r.result.iterations[0].command * um, "initial input", "--"),
              plots.Line(t(r), itk.command * um, f"after {k} iterations")]],
            title=f"ILC {tag}: input", ylabels=["command [um]"], xlim=window(r)))
    panels = [[], []]
    for r in (a, b):
        its = r.result.iterations
        x = [i.iteration for i in its]
        panels[0].append(plots.Line(x, [i.max_abs_error_m * um for i in its], f"{r.name}: max |y - y*|", "o-"))
        panels[0].append(plots.Line(x, [i.rms_error_m * um for i in its], f"{r.name}: rms", "s--"))
        panels[1].append(plots.Line(x, [np.nan if i.settle_s is None else i.settle_s * ms for i in its],
                                    f"{r.name}", "o-"))
    out.append(plots.semilogy_series(stage.file("figures/ilc_convergence.png"), panels,
                                     title="ILC on the physical stage: error and settling time per iteration",
                                     ylabels=["error [um]", "settling [ms]"], xlabel="iteration",
                                     logy=[True, False], hlines=[spec.epsilon_m * um, None]))
    return [str(p.relative_to(stage.path)) for p in out]


def optimal(sec: OptimalSection, s2: Section2, stage) -> list[str]:
    """The optimal command and output beside the approximate causal inverse's."""
    um, ms = 1e6, 1e3
    r = sec.result
    t = np.arange(r.command.size) * r.dt * ms
    aci, ev = s2.designs["aci"], s2.evaluations["aci"]
    end = 2.0 * sec.exact_stop_s * ms
    p = plots.time_series(
        stage.file("figures/optimal_command_output.png"),
        [[plots.Line(t, r.output * um, f"minimum settling output ({fmt_ms(r.settle_s)})"),
          plots.Line(aci.time * ms, ev.output * um, f"approximate causal inverse ({fmt_ms(ev.settling.time_s)})", "--")],
         [plots.Line(t, (r.output - sec.spec.length_m) * um, "minimum settling: y - y_d"),
          plots.Line(aci.time * ms, (ev.output - sec.spec.length_m) * um, "aci: y - y_d", "--")],
         [plots.Line(t, r.command * um, "minimum settling command"),
          plots.Line(aci.time * ms, aci.command * um, "aci command", "--")]],
        title="Beyond the paper: the provably fastest command on the model",
        ylabels=["position [um]", "error [um]", "command [um]"], xlim=(0, end))
    return [str(p.relative_to(stage.path))]


def learning_comparison(comp: Comparison, stage) -> list[str]:
    """Error 2-norm per trial, one panel per start and plant: ``figures/learning_comparison.png``."""
    import matplotlib.pyplot as plt  # ffc.plots has set the Agg backend
    starts = list(dict.fromkeys(r.start for r in comp.rows))
    plants = list(dict.fromkeys(r.plant for r in comp.rows))
    methods = list(dict.fromkeys(r.method for r in comp.rows))
    fig, axes = plt.subplots(len(starts), len(plants), figsize=(3.2 * len(plants), 2.9 * len(starts)),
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
            ax.grid(True, which="both", alpha=0.3)
            if i == len(starts) - 1:
                ax.set_xlabel("trial")
            if j == 0:
                ax.set_ylabel("||y - y*||_2 [um]")
    axes[0, 0].legend(fontsize=7, loc="best")
    fig.suptitle("Learning toward the LP optimum: error norm per trial", fontsize=10)
    fig.subplots_adjust(hspace=0.35)
    path = plots.save_figure(fig, stage.file("figures/learning_comparison.png"))
    return [str(path.relative_to(stage.path))]
