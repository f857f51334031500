"""modelDescription.xml and sources/buildDescription.xml of the native plant FMU.

Written from :mod:`ffc.native.variables`, deterministic: no date, attributes
in a fixed order, and a GUID that is a UUID5 of a hash of everything the
FMU's behaviour depends on (see :func:`content_guid`), so the same model
and parameters give the same files and GUID on every build.

The outputs declare ``dependencies=""``: at a communication point they are
the plant's state, which the input just set does not reach before the next
``fmi2DoStep`` (no direct feedthrough), so a master may close loops through
this FMU without an algebraic loop.
"""

from __future__ import annotations

import hashlib
import uuid
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Iterable, Sequence

import ffcore

from .variables import UNITS, Variable

__all__ = ["DefaultExperiment", "model_description_xml", "add_units_categories_experiment", "variable_attributes", "build_description_xml",
           "content_guid", "PLACEHOLDER_GUID", "LOG_CATEGORIES", "MATH_LIBRARY"]

#: the GUID written while the content hash is taken
PLACEHOLDER_GUID = "00000000-0000-0000-0000-000000000000"
_NAMESPACE = uuid.UUID("8c1d0b5e-3f6a-5d7e-9b1c-2a4f6e8d0c13")

LOG_CATEGORIES = (
    ("logStatusError", "Errors: refused parameters, calls in the wrong state, a failed step (always logged)"),
    ("logStatusWarning", "Warnings (always logged)"),
    ("logAll", "Informational messages (after fmi2SetDebugLogging)"),
)


@dataclass(frozen=True)
class DefaultExperiment:
    start_time_s: float
    stop_time_s: float
    step_size_s: float


def content_guid(texts: Iterable[str]) -> str:
    """UUID5 of the SHA-256 of `texts` (written with :data:`PLACEHOLDER_GUID` in place of the GUID)."""
    digest = hashlib.sha256()
    for text in texts:
        data = text.encode("utf-8")
        digest.update(len(data).to_bytes(8, "little"))
        digest.update(data)
    return str(uuid.uuid5(_NAMESPACE, digest.hexdigest()))


def _num(x: float | int) -> str:
    return str(x) if isinstance(x, int) else repr(float(x))


def variable_attributes(v) -> dict[str, str]:
    """A model variable's XML attributes, the same in FMI 2.0 and 3.0: name, value reference, description,
    causality, variability and, where set, initial."""
    attrs = {"name": v.name, "valueReference": str(v.value_reference), "description": v.description,
             "causality": v.causality, "variability": v.variability}
    if v.initial:
        attrs["initial"] = v.initial
    return attrs


def add_units_categories_experiment(root: ET.Element, variables: Sequence, experiment: DefaultExperiment) -> None:
    """``<UnitDefinitions>``, ``<LogCategories>`` and ``<DefaultExperiment>`` (the same in FMI 2.0 and 3.0)."""
    units = ET.SubElement(root, "UnitDefinitions")
    for name in sorted({v.unit for v in variables if v.unit}):
        unit = ET.SubElement(units, "Unit", {"name": name})
        if UNITS[name]:
            ET.SubElement(unit, "BaseUnit", {k: str(e) for k, e in UNITS[name].items()})
    cats = ET.SubElement(root, "LogCategories")
    for name, text in LOG_CATEGORIES:
        ET.SubElement(cats, "Category", {"name": name, "description": text})
    ET.SubElement(root, "DefaultExperiment", {
        "startTime": _num(experiment.start_time_s), "stopTime": _num(experiment.stop_time_s),
        "stepSize": _num(experiment.step_size_s)})


def model_description_xml(variables: Sequence[Variable], *, model_identifier: str, guid: str, description: str,
                          source_files: Sequence[str], experiment: DefaultExperiment) -> str:
    """The text of modelDescription.xml (FMI 2.0 co-simulation).

    `variables` may hold Real, Integer and String variables (anything with the attributes of
    :class:`ffc.native.variables.Variable`).
    """
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0",
        "modelName": model_identifier,
        "guid": guid,
        "description": description,
        "author": "ffcore",
        "version": ffcore.__version__,
        "generationTool": f"ffcore {ffcore.__version__} (ffc.native)",
        "variableNamingConvention": "structured",
        "numberOfEventIndicators": "0",
    })
    cs = ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": model_identifier,
        "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": "true",
        "canInterpolateInputs": "false",
        "maxOutputDerivativeOrder": "0",
        "canRunAsynchronuously": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canNotUseMemoryManagementFunctions": "false",
        "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true",
        "providesDirectionalDerivative": "false",
    })
    files = ET.SubElement(cs, "SourceFiles")
    for name in source_files:
        ET.SubElement(files, "File", {"name": name})
    add_units_categories_experiment(root, variables, experiment)
    mv = ET.SubElement(root, "ModelVariables")
    for v in variables:
        attrs = variable_attributes(v)
        sv = ET.SubElement(mv, "ScalarVariable", attrs)
        if v.type == "String":
            t = {"start": str(v.start)}
        else:
            t = {"start": _num(v.start)}
            if v.unit:
                t["unit"] = v.unit
            if v.baked:  # the only value this build accepts
                t["min"] = t["max"] = _num(v.start)
            elif v.lower is not None and not v.lower_strict:
                t["min"] = _num(v.lower)
        ET.SubElement(sv, v.type, t)
    ms = ET.SubElement(root, "ModelStructure")
    outs = ET.SubElement(ms, "Outputs")
    for i, v in enumerate(variables):
        if v.causality == "output":
            ET.SubElement(outs, "Unknown", {"index": str(i + 1), "dependencies": ""})
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


#: libraries every native FMU links: (name, description)
MATH_LIBRARY = ("m", "the C math library (libm)")


def build_description_xml(*, model_identifier: str, source_files: Sequence[str], compiler_options: str,
                          libraries: Sequence[tuple[str, str]] = (MATH_LIBRARY,)) -> str:
    """sources/buildDescription.xml (the FMI 3.0 format, which FMI 2.0.4 allows in FMI 2.0 FMUs).

    `libraries`: the external libraries to link, (name, description) each.
    """
    root = ET.Element("fmiBuildDescription", {"fmiVersion": "3.0"})
    bc = ET.SubElement(root, "BuildConfiguration", {
        "modelIdentifier": model_identifier,
        "description": "Any C99 compiler; no fused multiply-add (it changes rounding against ffcore)"})
    sfs = ET.SubElement(bc, "SourceFileSet", {"language": "C99", "compilerOptions": compiler_options})
    for name in source_files:
        ET.SubElement(sfs, "SourceFile", {"name": name})
    for lib, text in libraries:
        ET.SubElement(bc, "Library", {"name": lib, "external": "true", "description": text})
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
