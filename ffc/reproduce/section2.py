"""Section II of the paper: every registered feedforward design on the model.

:func:`run` computes the numbers (``results.json``'s ``kinematic`` and
``feedforward`` blocks, :func:`results`) and keeps the signals the figures
need (:func:`ffc.reproduce.figures.section2`, the paper's Fig. 3-10); the
H-infinity design's time shift is computed here, not in its figure.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ffcore import (
    ContinuousModel,
    DiscreteModel,
    Evaluation,
    Feedforward,
    Profile,
    designs,
    evaluate,
)
from ffcore.designs import design_note
from ffcore.feedforward import design
from ffcore.spec import Spec

from ..text import ms, preview

__all__ = ["Section2", "run", "hinf_shift", "results"]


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
        from ffcore.holds import hold_check
        from ffcore.limits import command_peaks

        out = {}
        for m, ev in self.evaluations.items():
            ff = self.designs[m]
            hold = hold_check(self.dmodel, ff.command, ev.output, target=ff.target, epsilon=self.spec.epsilon_m)
            out[m] = {
                "settle_s": ev.settling.time_s,
                "holds": bool(hold.holds and ev.settling.time_s is not None),
                "preview_s": ff.preview_s,
                **command_peaks(ff.command, ff.dt).to_json(),
                "peak_velocity_m_s": ev.peak_velocity_m_s,
                "peak_accel_m_s2": ev.peak_accel_m_s2,
                "note": self.notes[m],
            }
        return out


#: Fig. 4: the paper's step height [m] and how long it is shown [s]
STEP_M, STEP_FIGURE_S = 27e-6, 3e-3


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
        progress(f"  {m}: settle {ms(ev.settling.time_s)}, "
                 f"preview {preview(ff.preview_s)}, max |u| {ev.max_abs_command_m:.3g} m")
    t = np.arange(int(round(STEP_FIGURE_S / dmodel.dt))) * dmodel.dt   # Fig. 4: the paper's 27 um step
    s2.extra["step"] = (t, model.step(t, STEP_M), dmodel.simulate(np.full(t.size, STEP_M)))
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


def _first_in_band(y, spec: Spec) -> int:
    outside = np.flatnonzero(np.abs(y - spec.length_m) >= spec.epsilon_m)
    return int(outside[-1]) + 1 if outside.size else 0


def results(s2: Section2, s2_alt: Section2) -> dict:
    """``results.json``'s spec, kinematic, feedforward and comparison_a_max blocks (Section II at both a_max)."""
    return {
        "spec": s2.spec.to_json(),
        "kinematic": s2.kinematic_json(),
        "feedforward": s2.feedforward_json(),
        "comparison_a_max": {
            "a_max_m_s2": s2_alt.spec.a_max_m_s2,
            "kinematic": s2_alt.kinematic_json(),
            "feedforward": {m: {"settle_s": v["settle_s"]} for m, v in s2_alt.feedforward_json().items()},
        },
    }
