"""What a sweep runs: the plant, the swept parameters, the fixed settings, the cases.

A sweep is a :class:`SweepSpec`; :meth:`SweepSpec.cases` turns it into the
list of :class:`Case` objects that workers run. Every case carries all it
needs (resolved plant parameters, settings, the model's data, the FMUs'
content hashes), so it runs the same in any process on any machine, and
its :attr:`Case.case_id` is the hash of exactly that (see
:func:`ffcore.sampling.case_id`). The case settings are the table
:data:`ffc.sweep.settings.SETTINGS`.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

from ffcore.errors import FFCoreError
from ffcore.plant import HARDWARE_LIKE, LINEAR, PlantParams
from ffcore.sampling import Levels, case_id, canonical, grid, latin_hypercube

from .settings import SETTING_BY_NAME, SETTING_NAMES, SETTINGS, Setting, SweepError

__all__ = ["SweepError", "Setting", "SETTINGS", "SETTING_NAMES", "SETTING_BY_NAME", "FmuPlant", "SweepSpec", "Case",
           "RESULT_COLUMNS", "PLANT_KINDS"]

PLANT_KINDS = ("builtin", "fmu")


#: columns of the results table other than the swept parameters and the per-trial ones
RESULT_COLUMNS = ("case_id", "index", "outcome", "settle_s", "holds", "max_abs_error_m", "rms_error_m", "trials",
                  "error_type", "error", "stopped")


@dataclass(frozen=True)
class FmuPlant:
    """A vendor plant FMU run under ffcore's controller FMU (paths on this machine, content hashes)."""

    plant_path: str
    controller_path: str
    plant_input: str
    plant_output: str
    plant_sha256: str
    controller_sha256: str
    parameters: dict = field(default_factory=dict)   # settable plant parameters: name -> Python type

    def identity(self) -> dict:
        """What the results depend on: the FMUs' content and wiring (not where the files lie)."""
        return {"plant_sha256": self.plant_sha256, "controller_sha256": self.controller_sha256,
                "plant_input": self.plant_input, "plant_output": self.plant_output}


@dataclass(frozen=True)
class Case:
    """One member of the population: everything a worker needs to run it.

    Attributes
    ----------
    index : int
        Position in the sweep (grid order or sample number).
    case_id : str
        Hash of `kind`, `plant`, `settings`, the model and the FMU identity.
    values : dict
        The swept parameters' values (the table's parameter columns).
    kind : {"builtin", "fmu"}
    plant : dict
        All plant parameter values (builtin: every :class:`~ffcore.plant.PlantParams`
        field; fmu: the FMU parameters set).
    settings : dict
        All settings of :data:`SETTINGS` (reference resolved).
    model : dict
        The model file (``ffcore.model/1`` JSON) the design and the learning use.
    fmu : FmuPlant or None
    """

    index: int
    case_id: str
    values: dict
    kind: str
    plant: dict
    settings: dict
    model: dict
    fmu: FmuPlant | None = None


@dataclass(frozen=True)
class SweepSpec:
    """A whole sweep.

    Attributes
    ----------
    dims : tuple of Levels or Interval
        The swept parameters (plant parameters and sweepable settings), in order.
    sampling : {"grid", "lhs"}
    samples, seed : int
        Latin hypercube: number of cases and the seed they are drawn from.
    settings : dict
        Fixed settings (every name of :data:`SETTINGS`).
    kind : {"builtin", "fmu"}
    base : {"hardware", "linear"}
        Built-in plant: the defaults the fixed and swept values change.
    fixed : dict
        Plant parameters held at one value.
    model : dict
        Model file JSON.
    fmu : FmuPlant or None
    """

    dims: tuple
    settings: dict
    model: dict
    kind: str = "builtin"
    sampling: str = "grid"
    samples: int | None = None
    seed: int = 0
    base: str = "hardware"
    fixed: dict = field(default_factory=dict)
    fmu: FmuPlant | None = None

    def __post_init__(self):
        if self.kind not in PLANT_KINDS:
            raise SweepError(f"plant kind {self.kind!r} is unknown; expected one of {list(PLANT_KINDS)}")
        if self.sampling not in ("grid", "lhs"):
            raise SweepError(f"sampling {self.sampling!r} is unknown; expected 'grid' or 'lhs'")
        if self.base not in ("hardware", "linear"):
            raise SweepError(f"base {self.base!r} is unknown; expected 'hardware' or 'linear'")
        if (self.kind == "fmu") != (self.fmu is not None):
            raise SweepError("a vendor-FMU sweep needs its FMUs, and only it has them")
        if self.sampling == "lhs" and self.samples is None:
            raise SweepError("Latin hypercube sampling needs a number of samples (--samples N)")
        if self.sampling == "grid" and self.samples is not None:
            raise SweepError("--samples is for Latin hypercube sampling (--sampling lhs); a grid has one case per "
                             "combination of levels")
        missing = sorted(set(SETTING_NAMES) - set(self.settings))
        if missing:
            raise SweepError(f"settings {missing} are missing")
        taken = set(RESULT_COLUMNS) | {"values"}
        for d in self.dims:
            if d.name in taken:
                raise SweepError(f"parameter {d.name!r} has the name of a results column; rename it")
            if d.name in self.fixed:
                raise SweepError(f"parameter {d.name!r} is both swept and held fixed; give it once")

    # ------------------------------------------------------------------ names
    def plant_names(self) -> tuple[str, ...]:
        if self.kind == "fmu":
            return tuple(self.fmu.parameters)
        return tuple(n for n in PlantParams.names())

    @property
    def swept(self) -> tuple[str, ...]:
        return tuple(d.name for d in self.dims)

    def describe(self) -> dict:
        """A JSON-ready account of the sweep (``sweep.json``, the report)."""
        dims = []
        for d in self.dims:
            if isinstance(d, Levels):
                dims.append({"name": d.name, "values": list(d.values)})
            else:
                dims.append({"name": d.name, "low": d.low, "high": d.high, "integer": d.integer})
        out = {"kind": self.kind, "sampling": self.sampling, "samples": self.samples, "seed": self.seed,
               "dims": dims, "settings": dict(self.settings), "fixed": dict(self.fixed),
               "model": self.model.get("name", "")}
        if self.kind == "builtin":
            out["base"] = self.base
        else:
            out["fmu"] = {"plant": self.fmu.plant_path, "controller": self.fmu.controller_path,
                          **self.fmu.identity()}
        return out

    # ------------------------------------------------------------------ cases
    def cases(self) -> list[Case]:
        """The population, in order (grid order, or sample order for Latin hypercube)."""
        if self.sampling == "grid":
            samples = grid(self.dims)
        else:
            samples = latin_hypercube(self.dims, self.samples, seed=self.seed)
        model_sha = hashlib.sha256(canonical(self.model).encode()).hexdigest()
        base = LINEAR if self.base == "linear" else HARDWARE_LIKE
        out, seen = [], {}
        for i, values in enumerate(samples):
            settings = dict(self.settings)
            plant = dict(self.fixed)
            for name, v in values.items():
                if name in SETTING_BY_NAME:
                    settings[name] = SETTING_BY_NAME[name].check(v)
                else:
                    plant[name] = v
            if settings["reference"] == "auto":
                settings["reference"] = "shifted" if settings["design"] == "zero" else "model"
            if settings["reference"] == "model" and settings["design"] == "zero":
                raise SweepError(f"case {i} ({_show(values)}): reference 'model' (y* = G u*) needs a design, "
                                 "not 'zero'")
            if self.kind == "builtin":
                try:
                    plant = base.with_values(**plant).to_json()
                except FFCoreError as exc:
                    raise SweepError(f"case {i} ({_show(values)}): {exc}") from None
            ident = {"kind": self.kind, "settings": settings, "model_sha256": model_sha,
                     "fmu": None if self.fmu is None else self.fmu.identity()}
            cid = case_id(plant, ident)
            if cid in seen:
                raise SweepError(f"cases {seen[cid]} and {i} are the same ({_show(values)}): Latin hypercube "
                                 "sampling over levels only repeats cases; use grid sampling or a continuous range")
            seen[cid] = i
            out.append(Case(index=i, case_id=cid, values=dict(values), kind=self.kind, plant=plant,
                            settings=settings, model=self.model, fmu=self.fmu))
        return out


def _show(values: dict) -> str:
    return ", ".join(f"{k}={v!r}" for k, v in values.items()) or "no swept parameter"
