"""modelDescription.xml of an FMI 3.0 co-simulation FMU, from the same variable tables as FMI 2.0.

Real, Integer and String variables become Float64, Int32 and String (a String's start value is a
``<Start value=...>`` child); the independent variable (causality "independent") carries no start
value. Outputs declare ``dependencies=""`` (no direct feedthrough, as in the FMI 2.0 description);
the ``instantiationToken`` is the GUID in braces. Deterministic like
:func:`ffc.native.description.model_description_xml`.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from typing import Sequence

import ffcore

from .description import DefaultExperiment, add_units_categories_experiment, variable_attributes

__all__ = ["FMI3_TYPES", "instantiation_token", "model_description3_xml"]

#: FMI 2.0 type name -> FMI 3.0 element
FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "String": "String"}


def instantiation_token(guid: str) -> str:
    """FMI 3.0's instantiationToken for a GUID (the usual braced form)."""
    return "{" + guid + "}"


def _num(x: float | int) -> str:
    return str(x) if isinstance(x, int) else repr(float(x))


def model_description3_xml(variables: Sequence, *, model_identifier: str, guid: str, description: str,
                           experiment: DefaultExperiment, can_get_and_set_state: bool = True) -> str:
    """The text of modelDescription.xml (FMI 3.0 co-simulation) for `variables` (value references as given)."""
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "3.0",
        "modelName": model_identifier,
        "instantiationToken": instantiation_token(guid),
        "description": description,
        "author": "ffcore",
        "version": ffcore.__version__,
        "generationTool": f"ffcore {ffcore.__version__} (ffc.native)",
        "variableNamingConvention": "structured",
    })
    state = "true" if can_get_and_set_state else "false"
    ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": model_identifier,
        "canHandleVariableCommunicationStepSize": "true",
        "canGetAndSetFMUState": state,
        "canSerializeFMUState": state,
        "hasEventMode": "true",
        "providesIntermediateUpdate": "false",
        "canReturnEarlyAfterIntermediateUpdate": "false",
    })
    add_units_categories_experiment(root, variables, experiment)
    mv = ET.SubElement(root, "ModelVariables")
    for v in variables:
        attrs = variable_attributes(v)
        if v.type == "String":
            el = ET.SubElement(mv, "String", attrs)
            ET.SubElement(el, "Start", {"value": str(v.start)})
            continue
        if v.causality != "independent":
            attrs["start"] = _num(v.start)
        if v.type == "Real" and v.unit:
            attrs["unit"] = v.unit
        if getattr(v, "baked", False):
            attrs["min"] = attrs["max"] = _num(v.start)
        elif getattr(v, "lower", None) is not None and not getattr(v, "lower_strict", False):
            attrs["min"] = _num(v.lower)
        ET.SubElement(mv, FMI3_TYPES[v.type], attrs)
    ms = ET.SubElement(root, "ModelStructure")
    for v in variables:
        if v.causality == "output":
            ET.SubElement(ms, "Output", {"valueReference": str(v.value_reference), "dependencies": ""})
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
