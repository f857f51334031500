"""Modelica exchange of servo models (the edge of ffc; ffcore stays free of it).

* :func:`export_package`: the stage as Modelica source (MSL 4.0.0): ``Stage``
  (linear, a cascade of scaled sections) and ``StageWithFriction``
  (:class:`ffcore.plant.PhysicalPlant` as equations).
* :func:`import_model`: a linear SISO model from Modelica source (what
  :func:`export_package` writes, ``Modelica.Blocks.Continuous.TransferFunction``,
  ``StateSpace``, block diagrams of first/second-order blocks, plain
  ``der(x) = ...`` equations) to an ``ffcore.model/1`` :class:`~ffcore.modelfile.ModelData`.
* :func:`check_export`: read exported source back and compare it with the model.

Parsing uses a real Modelica grammar (:mod:`ffc.modelica.parse`); whatever is
not supported is reported with its line (:mod:`ffc.modelica.errors`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from ffcore.model import ContinuousModel
from ffcore.modelfile import ModelData

from . import syntax as S
from .errors import (
    ClassNotFoundError,
    MissingValueError,
    ModelicaError,
    ModelicaSyntaxError,
    NonlinearModelError,
    NotSISOError,
    StructureError,
    UnsupportedConstructError,
)
from .evaluate import LinearSystem, linear_system, to_model_data
from .export import export_package, package_name
from .flatten import candidate_classes, find_class, flatten
from .msl import MSL_VERSION
from .parse import parse_file, parse_text
from .realize import step_response, zpk_from_ss

__all__ = [
    "MSL_VERSION", "export_package", "package_name", "import_model", "ImportResult", "check_export",
    "ExportCheck", "parse_file", "parse_text", "ModelicaError", "ModelicaSyntaxError",
    "UnsupportedConstructError", "NonlinearModelError", "NotSISOError", "MissingValueError",
    "ClassNotFoundError", "StructureError",
]


@dataclass(frozen=True)
class ImportResult:
    """An imported model and how it was read."""

    model: ModelData
    class_name: str
    system: LinearSystem
    notes: tuple[str, ...]


def import_model(path: str | os.PathLike | None = None, *, text: str | None = None, class_name: str | None = None,
                 name: str | None = None) -> ImportResult:
    """Read a linear SISO servo model from a ``.mo`` file (or `text`).

    Parameters
    ----------
    path : path-like, optional
        The Modelica file (or give `text`).
    class_name : str, optional
        The class to import (dotted, e.g. ``Pkg.Stage`` or ``Stage``). Without
        it, the file's only model/block not used by another class is taken;
        when there are several, the only one of them that is a linear SISO
        model (the others' problems are listed if none or several are).
    name : str, optional
        The model name in the JSON (default: the name an ffc export recorded,
        else the class name).

    Raises
    ------
    ModelicaError
        A subclass naming the problem: syntax (line, column), unsupported
        construct (line), nonlinear, not SISO, missing parameter value, no such class.
    """
    if (path is None) == (text is None):
        raise ValueError("give exactly one of path and text")
    tree = parse_file(path) if path is not None else parse_text(text)
    notes: list[str] = []
    if class_name is None and len(candidate_classes(tree)) > 1:
        cls, system = _pick(tree, notes)
    else:
        cls = find_class(tree, class_name)
        system = linear_system(flatten(tree, cls))
    notes.extend(system.notes)
    recorded = _recorded_name(cls)
    source = {"modelica_file": os.path.basename(str(path)) if path is not None else "<text>",
              "modelica_class": cls.full_name, "imported_by": "ffc import-modelica"}
    if notes:
        source["import_notes"] = list(notes)
    model = to_model_data(system, name=name or recorded or cls.full_name, description=cls.description,
                          source=source)
    return ImportResult(model, cls.full_name, system, tuple(notes))


def _pick(tree: S.StoredDefinition, notes: list[str]):
    ok, failed = [], []
    for c in candidate_classes(tree):
        try:
            ok.append((c, linear_system(flatten(tree, c))))
        except ModelicaError as exc:
            failed.append(f"{c.full_name}: {exc}")
    if len(ok) == 1:
        others = ", ".join(f.split(":")[0] for f in failed)
        notes.append(f"chose {ok[0][0].full_name}, the only linear SISO model in the file (not: {others}); "
                     "use --class to choose another")
        return ok[0]
    names = ", ".join(c.full_name for c, _ in ok) if ok else "none"
    raise ClassNotFoundError(f"{tree.filename}: several models or blocks; linear SISO ones: {names}"
                             + (f"; the others: {'; '.join(failed)}" if not ok else "") + "; choose one with --class")


def _recorded_name(cls: S.ClassDef) -> str | None:
    """The model name an ffc export recorded in the vendor annotation ``__ffcore(modelName = "...")``."""
    if cls.annotation is None:
        return None
    for em in cls.annotation.args:
        if em.name == ("__ffcore",) and em.mod is not None:
            for sub in em.mod.args:
                if sub.name == ("modelName",) and sub.mod is not None and isinstance(sub.mod.value, S.Str):
                    return sub.mod.value.value
    return None


@dataclass(frozen=True)
class ExportCheck:
    """How exactly exported source reproduces the model (relative errors; step error in output units)."""

    pole_rel_error: float
    zero_rel_error: float
    gain_rel_error: float
    step_max_error: float
    step_horizon_s: float


def check_export(text: str, data: ModelData, *, class_name: str = "Stage", horizon_s: float = 2e-3,
                 n_points: int = 201) -> ExportCheck:
    """Parse exported `text` back, rebuild the state space from its equations and compare with `data`.

    The step response is computed from the parsed equations (matrix exponential,
    :func:`ffc.modelica.realize.step_response`) and compared with
    :meth:`ffcore.model.ContinuousModel.step` on `n_points` instants up to `horizon_s`.
    """
    tree = parse_text(text, filename="<export>")
    system = linear_system(flatten(tree, find_class(tree, class_name)))
    zpk = zpk_from_ss(system.A, system.B, system.C, system.D)
    t = np.linspace(0.0, horizon_s, n_points)
    y = step_response(system.A, system.B, system.C, system.D, t)
    ref = ContinuousModel.from_data(data).step(t)
    return ExportCheck(_match(zpk.poles, data.poles), _match(zpk.zeros, data.zeros),
                       abs(zpk.gain / data.gain - 1.0), float(np.max(np.abs(y - ref))), horizon_s)


def _match(got: np.ndarray, want: np.ndarray) -> float:
    """Largest relative distance from each expected root to its nearest unused computed root."""
    got, want = list(np.asarray(got, dtype=complex)), np.asarray(want, dtype=complex)
    if len(got) != want.size:
        return float("inf")
    worst = 0.0
    for w in want:
        j = int(np.argmin([abs(g - w) for g in got]))
        worst = max(worst, abs(got.pop(j) - w) / max(abs(w), 1e-300))
    return worst
