"""Modelica exchange of servo models (the edge of ffc; ffcore stays free of it).

* :func:`export_package`: the stage as Modelica source (MSL 4): ``Stage``
  (linear, a cascade of scaled sections) and ``StageWithFriction``
  (:class:`ffcore.plant.PhysicalPlant` as equations).
* :func:`import_model`: a linear SISO model from Modelica source to an
  ``ffcore.model/1`` :class:`~ffcore.modelfile.ModelData`. A model built from
  library blocks (``Modelica.Blocks.Continuous.PID``,
  ``Modelica.Mechanics.Translational.Components.Mass`` ...) is flattened
  against the real library on the library path (``--library``,
  ``MODELICAPATH``) by the Modelica compiler rumoca
  (:mod:`ffc.modelica.compiler`, :mod:`ffc.modelica.flat_ir`); a
  self-contained model, and what :func:`export_package` writes, by ffcore's
  own reader (:mod:`ffc.modelica.flatten`, no library needed). Either way the
  equations go through the same linear evaluator (:mod:`ffc.modelica.evaluate`).
  Why the work is split so: ``docs/design/modelica.md``.
* :func:`check_export`: read exported source back and compare it with the model.

Parsing uses a real Modelica grammar (:mod:`ffc.modelica.parse`); whatever is
not supported is reported with its line (:mod:`ffc.modelica.errors`).

The names below are imported from their submodules on first use (:func:`ffcore.lazy.package_exports`):
``ffc reproduce`` writes ``Stage.mo`` through :func:`export_package` alone, without the parser and the
readers (a third of a second of imports).
"""

from __future__ import annotations

from ffcore.lazy import package_exports

_EXPORTS = {
    "MSL_VERSION": "msl", "export_package": "export", "package_name": "export",
    "import_model": "importing", "ImportResult": "importing", "check_export": "importing", "ExportCheck": "importing",
    "parse_file": "parse", "parse_text": "parse", "library_path": "library", "LibraryPath": "library",
    **{name: "errors" for name in ("ModelicaError", "ModelicaSyntaxError", "UnsupportedConstructError",
                                   "NonlinearModelError", "NotSISOError", "MissingValueError", "ClassNotFoundError",
                                   "StructureError", "LibraryVersionError", "CompilerError")},
}

__all__ = list(_EXPORTS)

__getattr__, __dir__ = package_exports(__name__, _EXPORTS)
