"""Adaptation within a move (the paper's Section IV proposal): the filtered-reference LMS on the built-in stage.

Moves of the paper's 500 um trapezoid played one after the other on the stage, the coefficients of
the corrective filter adapting at every sample (:func:`ffcore.lms.adapt`, no batch update between
moves), for the bases of :data:`BASES` at the normalised step :data:`ffcore.spec.LMS_STEP` (the
proven bound is 2). Per move: max |y - y*| and the settling time, beside the plain feedforward's, and
whether it holds: the move's command played on past the trial on the same stage
(:func:`ffcore.trial_update.extended`) settles when the trial did. The commands adapt on the basis law's
held base with its rest window and freeze from the hold sample (:func:`ffcore.lms.adapt`'s ``hold_from``), so
that each move's command rests at the trial's end; the plain feedforward is that base.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ffcore import ContinuousModel, ModelData
from ffcore.basis import BasisSpec
from ffcore.lms import adapt
from ffcore.metrics import settling
from ffcore.plant import PhysicalPlant, PlantParams
from ffcore.session import LearningSession
from ffcore.spec import LMS_STEP, Spec
from ffcore.trial_update import extended

from ..learning import session_config
from ..text import ms

__all__ = ["BASES", "MOVES", "Adaptation", "run"]

#: the bases adapted, by table name: the derivative terms, and the paper's FIR filter (taps on y*)
BASES = {"derivatives": BasisSpec(families=("derivatives",)), "FIR on y*, 3 taps": BasisSpec(families=("fir",))}
#: moves played one after the other
MOVES = 8


@dataclass(frozen=True)
class Adaptation:
    plain_max_abs_error_m: float
    plain_settle_s: float | None
    step: float
    runs: dict            # basis name -> {"bound": ..., "moves": [{"max_abs_error_m", "rms_error_m", "settle_s"}]}

    def to_json(self) -> dict:
        return {"plain_max_abs_error_m": self.plain_max_abs_error_m, "plain_settle_s": self.plain_settle_s,
                "step": self.step, "moves": MOVES, "runs": self.runs}


def run(spec: Spec, data: ModelData, cont: ContinuousModel, params: PlantParams, *, progress=print) -> Adaptation:
    """The LMS on the stage with `params`, for every basis of :data:`BASES`."""
    s = LearningSession(session_config(spec, data, profile_kind="trapezoid", initial="aci", reference="model"))
    plant = PhysicalPlant(cont, params)
    eps = spec.epsilon_m

    def holds(u, settle_s, trial):
        held = plant.simulate(extended(s.dmodel, u, eps), s.dt, trial=trial).position
        st = settling(held, spec.length_m, eps, s.dt).time_s
        return settle_s is not None and st is not None and abs(st - settle_s) < 1e-3 * s.dt

    y0 = plant.simulate(s.basis_base, s.dt).position
    runs = {}
    for name, bspec in BASES.items():
        basis = bspec.build(s.reference, s.dt, command=s.basis_base, window=s.basis_window)
        out = adapt(plant, s.dmodel, basis, initial_command=s.basis_base, reference=s.reference,
                    target=spec.length_m, epsilon=spec.epsilon_m, moves=MOVES, step=LMS_STEP,
                    hold_from=s.hold_from if s.basis_held else None)
        runs[name] = {"bound_mu_max": out.bound.mu_max, "bound_peak_sample": out.bound.peak_sample,
                      "moves": [{"max_abs_error_m": m.max_abs_error_m, "rms_error_m": m.rms_error_m,
                                 "settle_s": m.settle_s, "holds": holds(m.command, m.settle_s, m.move)}
                                for m in out.moves]}
        progress(f"  LMS ({name}, step {LMS_STEP:g}): moves 0..{MOVES - 1} max|e| "
                 + ", ".join(f"{m.max_abs_error_m * 1e6:.2f}" for m in out.moves) + f" um; last settle "
                 f"{ms(out.final.settle_s)}")
    return Adaptation(plain_max_abs_error_m=float(np.max(np.abs(y0 - s.reference))),
                      plain_settle_s=settling(y0, spec.length_m, spec.epsilon_m, s.dt).time_s, step=LMS_STEP,
                      runs=runs)
