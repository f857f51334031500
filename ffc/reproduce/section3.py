"""Section III of the paper: gradient ILC on the built-in physical stage.

Two runs, as the paper's:

``from_inverse``
    u* from the approximate causal inverse for the trapezoid, y* = G u*.
``zero_init_halfsine``
    u = 0 initially, y* the half-sine acceleration profile shifted by the
    model's low-frequency group delay (see :func:`ffcore.inverse.inverse_group_delay`):
    a non-minimum-phase model cannot follow an unshifted y_des from its very
    first samples, and this is the delay every causal unity-gain inverse adds.

Each run is :func:`ffc.learning.run_learning`, the route of ``ffc learn``.
"""

from __future__ import annotations

from ffcore import ModelData
from ffcore.ilc import ILCOptions
from ffcore.plant import PhysicalPlant
from ffcore.spec import Spec

from ..learning import LearningRun, run_learning

__all__ = ["run", "run_json"]


def run(spec: Spec, data: ModelData, plant: PhysicalPlant, *, iterations: int = 10,
        progress=print) -> dict[str, LearningRun]:
    opts = ILCOptions(max_iterations=iterations)
    progress("section III: ILC from the approximate causal inverse (y* = G u*)")
    a = run_learning("from_inverse", spec, data, plant, profile_kind="trapezoid", initial="aci",
                     reference="model", options=opts, progress=progress)
    progress("section III: ILC from zero input, half-sine profile (y* = shifted y_des)")
    b = run_learning("zero_init_halfsine", spec, data, plant, profile_kind="halfsine", initial="zero",
                     reference="shifted", options=opts, progress=progress)
    return {"from_inverse": a, "zero_init_halfsine": b}


def run_json(runs: dict[str, LearningRun], alpha: float) -> dict:
    return {name: r.json(alpha) for name, r in runs.items()}
