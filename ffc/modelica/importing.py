"""Reading Modelica source: a linear SISO model (:func:`import_model`) and exported source read back against its
model (:func:`check_export`); both re-exported by :mod:`ffc.modelica`.

A model built from library blocks is flattened against the real library by rumoca
(:mod:`ffc.modelica.compiler`, :mod:`ffc.modelica.flat_ir`); a self-contained model by ffcore's own
reader (:mod:`ffc.modelica.flatten`); either way the equations go through the same linear evaluator
(:mod:`ffc.modelica.evaluate`). Why the work is split so: ``docs/design/modelica.md``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ffcore.model import ContinuousModel
from ffcore.modelfile import ModelData

from . import compiler
from . import syntax as S
from .errors import ClassNotFoundError, CompilerError, ModelicaError, where
from .evaluate import LinearSystem, linear_system, to_model_data
from .flat_ir import flat_model
from .flatmodel import FlatModel
from .flatten import candidate_classes, find_class, flatten
from .library import LibraryPath, check_uses, library_path, needed_libraries
from .parse import parse_file, parse_text
from .realize import step_response, zpk_from_ss

__all__ = ["ImportResult", "import_model", "ExportCheck", "check_export"]


@dataclass(frozen=True)
class ImportResult:
    """An imported model and how it was read (``reader``: ``"ffcore"`` or ``"rumoca"``)."""

    model: ModelData
    class_name: str
    system: LinearSystem
    notes: tuple[str, ...]
    reader: str = "ffcore"


def import_model(path: str | os.PathLike | None = None, *, text: str | None = None, class_name: str | None = None,
                 name: str | None = None, library=(), environ=None, progress=None) -> ImportResult:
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
    library : sequence of path-like
        Library directories (``--library``), searched before ``MODELICAPATH``.
    environ : mapping, optional
        Where ``MODELICAPATH`` is read (default :data:`os.environ`).
    progress : callable, optional
        Called with a message before a compile that takes seconds.

    Raises
    ------
    ModelicaError
        A subclass naming the problem: syntax (line, column), unsupported
        construct (line), nonlinear (place and component), not SISO, missing
        parameter value, no such class (with the paths searched), a library
        version the ``uses`` annotation does not match, a compiler failure.
    """
    if (path is None) == (text is None):
        raise ValueError("give exactly one of path and text")
    if path is not None:
        tree = parse_file(path)
        source_text = Path(path).read_text(encoding="utf-8")
    else:
        tree = parse_text(text, filename="<text>")
        source_text = text
    libpath = library_path(library, environ=environ)
    reader = _Reader(tree, source_text, libpath, progress)
    notes: list[str] = list(reader.notes)
    if class_name is None and len(candidate_classes(tree)) > 1:
        cls, system = _pick(tree, reader, notes)
    else:
        cls = find_class(tree, class_name)
        system = linear_system(reader.flatten(cls))
    notes.extend(system.notes)
    recorded = _recorded_name(cls)
    source = {"modelica_file": os.path.basename(str(path)) if path is not None else "<text>",
              "modelica_class": cls.full_name, "imported_by": "ffc import-modelica",
              "flattened_by": reader.flattened_by}
    if reader.library_text:
        source["modelica_libraries"] = reader.library_text
    if notes:
        source["import_notes"] = list(notes)
    model = to_model_data(system, name=name or recorded or cls.full_name, description=cls.description,
                          source=source)
    return ImportResult(model, cls.full_name, system, tuple(notes), reader.name)


class _Reader:
    """Flattens a class of the file: with rumoca against the library path when the file needs a library on it,
    else with ffcore's own reader (self-contained models, the MSL interfaces ffcore knows)."""

    def __init__(self, tree: S.StoredDefinition, text: str, libpath: LibraryPath, progress):
        self.tree, self.text, self.libpath, self.progress = tree, text, libpath, progress
        self.notes: list[str] = []
        self.libraries = {}
        needed = needed_libraries(tree)
        self.name = "ffcore"
        if needed and not libpath.empty:
            for lib, pos in needed.items():
                found = libpath.find(lib)
                if found is None:
                    raise ClassNotFoundError(f"{where(tree.filename, pos.line, pos.col)}{lib!r} is not defined in "
                                             f"the file, and no library {lib!r} is on the library path "
                                             f"({libpath.describe()})")
                self.libraries[lib] = found
            self.notes.extend(check_uses(tree, libpath))
            if compiler.available():
                self.name = "rumoca"
            else:
                self.notes.append("rumoca is not installed: read with ffcore's own reader, which knows only the MSL "
                                  "interfaces (pip install 'ffcore[modelica]' to read library blocks)")

    @property
    def flattened_by(self) -> str:
        return f"rumoca {compiler.rumoca_version()}" if self.name == "rumoca" else "ffcore"

    @property
    def library_text(self) -> list[str]:
        return [lib.describe() for lib in self.libraries.values()] if self.name == "rumoca" else []

    def flatten(self, cls: S.ClassDef) -> FlatModel:
        if self.name == "rumoca":
            return self._with_rumoca(cls)
        try:
            return flatten(self.tree, cls, library_note=self.libpath.describe())
        except ClassNotFoundError as exc:
            if self.libraries and not compiler.available():
                raise CompilerError(f"{exc}; the library is on the path, but reading its blocks needs the "
                                    "Modelica compiler rumoca: pip install 'ffcore[modelica]'") from None
            raise

    def _with_rumoca(self, cls: S.ClassDef) -> FlatModel:
        full = (self.tree.within + "." if self.tree.within else "") + cls.full_name
        try:
            ir = compiler.compile_flat(self.text, filename=self.tree.filename, class_name=full,
                                       roots=self.libpath.roots, within=self.tree.within,
                                       lone_component=_lone_component(cls), progress=self.progress)
        except ClassNotFoundError as exc:
            raise self._not_found(exc) from None
        components = {c.name: (c.type_name, c.pos) for c in cls.elements if isinstance(c, S.Component)}
        return flat_model(ir, name=cls.full_name, components=components, filename=self.tree.filename)

    def _not_found(self, exc: ClassNotFoundError) -> ClassNotFoundError:
        """rumoca's "unresolved" message with the place of the reference and where the library was searched."""
        msg = str(exc)
        missing = msg.split("'")[1] if msg.count("'") >= 2 else ""
        first = missing.split(".")[0]
        lib = self.libraries.get(first)
        pos = next((el.pos for c in self.tree.all_classes() for el in c.elements
                    if isinstance(el, (S.Component, S.Extends))
                    and (getattr(el, "type_name", None) or getattr(el, "name", "")) in (missing,)), None)
        at = where(self.tree.filename, pos.line, pos.col) if pos is not None else f"{self.tree.filename}: "
        in_lib = f"the library {lib.describe()}" if lib is not None else "any library"
        return ClassNotFoundError(f"{at}class {missing!r} is not defined: not in the file, not in {in_lib} "
                                  f"({self.libpath.describe()})")


def _lone_component(cls: S.ClassDef) -> str | None:
    """The only component of a class that declares no input, output or base class (its connectors are used)."""
    comps = [c for c in cls.elements if isinstance(c, S.Component) and not {"parameter", "constant"} & c.prefixes]
    bases = [e for e in cls.elements if isinstance(e, S.Extends) and ".Icons." not in f".{e.name}."]
    signals = [c for c in comps if {"input", "output"} & c.prefixes
               or c.type_name.split(".")[-1] in ("RealInput", "RealOutput")]
    return comps[0].name if len(comps) == 1 and not signals and not bases and not comps[0].subscripts else None


def _pick(tree: S.StoredDefinition, reader: _Reader, notes: list[str]):
    ok, failed = [], []
    for c in candidate_classes(tree):
        try:
            ok.append((c, linear_system(reader.flatten(c))))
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
