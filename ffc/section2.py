"""Section II of the paper: the four inverse-dynamics designs on the model.

:func:`run` computes the numbers (``results.json``'s ``kinematic`` and
``feedforward`` blocks) and keeps the signals the figures need;
:func:`figures` draws Fig. 3-10 equivalents.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ffcore import ContinuousModel, DiscreteModel, Evaluation, Feedforward, Profile, designs, evaluate
from ffcore.designs import design_note
from ffcore.feedforward import design
from ffcore.hinf import target_filter
from ffcore.spec import Spec

from . import plots

__all__ = ["Section2", "run", "figures"]


@dataclass
class Section2:
    spec: Spec
    profile: Profile
    model: ContinuousModel
    dmodel: DiscreteModel
    designs: dict[str, Feedforward] = field(default_factory=dict)
    evaluations: dict[str, Evaluation] = field(default_factory=dict)
    notes: dict[str, str] = field(default_factory=dict)
    extra: dict = field(default_factory=dict)

    def kinematic_json(self) -> dict:
        return {"settle_s": self.profile.duration_s}

    def feedforward_json(self) -> dict:
        out = {}
        for m, ev in self.evaluations.items():
            ff = self.designs[m]
            out[m] = {
                "settle_s": ev.settling.time_s,
                "preview_s": ff.preview_s,
                "max_abs_command_m": ev.max_abs_command_m,
                "peak_velocity_m_s": ev.peak_velocity_m_s,
                "peak_accel_m_s2": ev.peak_accel_m_s2,
                "note": self.notes[m],
            }
        return out


def run(spec: Spec, model: ContinuousModel, dmodel: DiscreteModel, *, progress=print,
        methods: tuple[str, ...] | None = None) -> Section2:
    """Every registered design (or `methods`) on the model; the H-infinity extras when hinf is among them."""
    profile = spec.profile("trapezoid")
    s2 = Section2(spec=spec, profile=profile, model=model, dmodel=dmodel)
    for m in designs.names() if methods is None else methods:
        progress(f"section II: designing {designs.get(m).title}")
        ff = design(m, dmodel, profile, epsilon=spec.epsilon_m)
        ev = evaluate(ff, dmodel, epsilon=spec.epsilon_m)
        s2.designs[m], s2.evaluations[m] = ff, ev
        s2.notes[m] = design_note(ff, ev, dmodel, v_max_m_s=spec.v_max_m_s, a_max_m_s2=spec.a_max_m_s2)
        t = ev.settling.time_s
        progress(f"  {m}: settle {'not settled' if t is None else f'{t * 1e3:.3f} ms'}, "
                 f"preview {ff.preview_s * 1e6:.0f} us, max |u| {ev.max_abs_command_m:.3g} m")
    if "hinf" in s2.designs:
        fw = design("hinf", dmodel, profile, epsilon=spec.epsilon_m, options={"variant": "F/W"})
        ev = evaluate(fw, dmodel, epsilon=spec.epsilon_m)
        s2.designs["hinf_fw"], s2.extra["hinf_fw"] = fw, ev
        s2.extra["hinf_shift_samples"] = hinf_shift(s2)
        s2.extra["hinf_shift_s"] = s2.extra["hinf_shift_samples"] * s2.designs["hinf"].dt
    return s2


def hinf_shift(s2: Section2) -> int:
    """The paper's time shift of the model-matching output onto y_des: settling sample minus y_des's [samples]."""
    ff, ev = s2.designs["hinf"], s2.evaluations["hinf"]
    k_des = _first_in_band(ff.reference_on_grid(), s2.spec)
    k_out = ev.settling.index if ev.settling.index is not None else k_des
    return max(k_out - k_des, 0)


def figures(s2: Section2, stage) -> list[str]:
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


def _first_in_band(y, spec: Spec) -> int:
    outside = np.flatnonzero(np.abs(y - spec.length_m) >= spec.epsilon_m)
    return int(outside[-1]) + 1 if outside.size else 0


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
