"""Shared base of the ffcore pythonfmu slaves (shipped inside each FMU's resources).

* Reproducible model descriptions: the GUID is a UUID5 of the model name and
  of the variables' declaration, and the build date is left out, so building
  twice from the same sources gives the same ``modelDescription.xml``.
* ``<InitialUnknowns>``: pythonfmu 0.7 writes none, and ``fmpy validate``
  then complains; every output is declared ``initial="exact"`` instead, which
  makes the description valid without them.
* Errors: :meth:`fail` logs one clear line with fmi2Error and raises a short
  exception, so the host sees an FMI error status and a reason.
"""

from __future__ import annotations

import uuid

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status
from pythonfmu.variables import Boolean

_NAMESPACE = uuid.UUID("5b0e8a0a-6e0b-4a44-9d59-7d7f5f0f0c11")


class SlaveError(Exception):
    """Raised after the reason has been logged with fmi2Error."""


class DeterministicSlave(Fmi2Slave):
    """Fmi2Slave with a content-derived GUID and no build timestamp."""

    def fail(self, message: str):
        self.log(message, Fmi2Status.error)
        raise SlaveError(message)

    def declare(self, name: str, kind: str, causality: str, description: str, *, variability: str | None = None,
                initial: str | None = None):
        cls = {"Real": Real, "Integer": Integer, "String": String, "Boolean": Boolean}[kind]
        caus = getattr(Fmi2Causality, causality)
        if variability is None:
            variability = {"parameter": "fixed", "output": "continuous" if kind == "Real" else "discrete",
                           "input": "continuous" if kind == "Real" else "discrete"}[causality]
        if initial is None and causality in ("parameter", "output"):
            initial = "exact"
        self.register_variable(cls(name, causality=caus, description=description,
                                   variability=getattr(Fmi2Variability, variability),
                                   initial=None if initial is None else getattr(Fmi2Initial, initial)))

    def to_xml(self, model_options=dict()):
        signature = self.modelName + "".join(
            f"|{v.name}:{type(v).__name__}:{v.causality}:{v.variability}:{v.description}" for v in self.vars.values())
        self.guid = uuid.uuid5(_NAMESPACE, signature)
        root = super().to_xml(model_options)
        root.attrib.pop("generationDateAndTime", None)
        return root
