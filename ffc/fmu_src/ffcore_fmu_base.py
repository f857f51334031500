"""Shared base of the ffcore pythonfmu slaves (shipped inside each FMU's resources).

* Reproducible model descriptions: the GUID is a UUID5 of the model name and
  of the variables' declaration, and the build date is left out, so building
  twice from the same sources gives the same ``modelDescription.xml``.
* ``<InitialUnknowns>``: pythonfmu 0.7 writes none, and ``fmpy validate``
  then complains; every output is declared ``initial="exact"`` instead, which
  makes the description valid without them.
* Units: :meth:`declare` takes the SI unit of a Real variable; the model
  description gets ``unit`` attributes and the matching ``<UnitDefinitions>``
  (pythonfmu 0.7 has no unit support).
* Errors: :meth:`fail` logs one clear line with fmi2Error and raises a short
  exception, so the host sees an FMI error status and a reason.
* Speed: :meth:`get_real` and :meth:`set_real` of one Real variable declared
  here (the master's calls, every sample) read and write its attribute through
  one table, without pythonfmu's type check and getter/setter closures (3.0 ->
  0.9 us per sample for the pair); any other call takes pythonfmu's own path,
  with its errors.
"""

from __future__ import annotations

import uuid
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status
from pythonfmu.variables import Boolean

from ffcore.units import BASE_UNITS

_NAMESPACE = uuid.UUID("5b0e8a0a-6e0b-4a44-9d59-7d7f5f0f0c11")


class SlaveError(Exception):
    """Raised after the reason has been logged with fmi2Error."""


class DeterministicSlave(Fmi2Slave):
    """Fmi2Slave with a content-derived GUID and no build timestamp."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._real_get: dict[int, str] = {}   # value reference -> attribute, Real variables declared here
        self._real_set: dict[int, str] = {}   # the same, those pythonfmu gave a setter

    def get_real(self, vrs):
        if len(vrs) == 1:  # the master's call, every sample
            name = self._real_get.get(vrs[0])
            if name is not None:
                return [float(getattr(self, name))]
        return super().get_real(vrs)

    def set_real(self, vrs, values):
        if len(vrs) == 1:
            name = self._real_set.get(vrs[0])
            if name is not None:
                setattr(self, name, values[0])
                return None
        return super().set_real(vrs, values)

    def fail(self, message: str):
        self.log(message, Fmi2Status.error)
        raise SlaveError(message)

    def declare(self, name: str, kind: str, causality: str, description: str, *, variability: str | None = None,
                initial: str | None = None, unit: str | None = None):
        if unit is not None:
            if unit not in BASE_UNITS:
                raise ValueError(f"unit {unit!r} of {name!r} is not in ffcore.units.BASE_UNITS")
            self.__dict__.setdefault("_units", {})[name] = unit
        cls = {"Real": Real, "Integer": Integer, "String": String, "Boolean": Boolean}[kind]
        caus = getattr(Fmi2Causality, causality)
        if variability is None:
            variability = {"parameter": "fixed", "output": "continuous" if kind == "Real" else "discrete",
                           "input": "continuous" if kind == "Real" else "discrete"}[causality]
        if initial is None and causality in ("parameter", "output"):
            initial = "exact"
        var = cls(name, causality=caus, description=description, variability=getattr(Fmi2Variability, variability),
                  initial=None if initial is None else getattr(Fmi2Initial, initial))
        self.register_variable(var)
        if kind == "Real" and "." not in name:  # pythonfmu's own getter then reads this attribute, its setter writes it
            self._real_get[var.value_reference] = name
            if var.setter is not None:
                self._real_set[var.value_reference] = name

    def to_xml(self, model_options=dict()):
        signature = self.modelName + "".join(
            f"|{v.name}:{type(v).__name__}:{v.causality}:{v.variability}:{v.description}" for v in self.vars.values())
        self.guid = uuid.uuid5(_NAMESPACE, signature)
        root = super().to_xml(model_options)
        root.attrib.pop("generationDateAndTime", None)
        units = self.__dict__.get("_units", {})
        if units:
            defs = Element("UnitDefinitions")
            for u in sorted(set(units.values())):
                unit = SubElement(defs, "Unit", name=u)
                if BASE_UNITS[u]:
                    SubElement(unit, "BaseUnit", {k: str(v) for k, v in BASE_UNITS[u].items()})
            children = list(root)
            at = next(i for i, c in enumerate(children) if c.tag == "CoSimulation") + 1
            root.insert(at, defs)
            for sv in root.iter("ScalarVariable"):
                u = units.get(sv.get("name"))
                if u is not None:
                    sv.find("Real").set("unit", u)
        return root
