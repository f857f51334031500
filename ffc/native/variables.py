"""The native plant FMU's variables: one table for modelDescription.xml and model_data.h.

Names, causalities, units and descriptions are the contract shared with the
pythonfmu ``StagePlant`` FMU, both read from :data:`ffcore.spec.PLANT_VARIABLES`: input
``command_m``, outputs ``position_m`` and ``velocity_m_s``, one parameter per
:class:`ffcore.plant.PlantParams` field under the same name, and ``trial``.
Value references: the Reals first (0, 1, ...), then the Integers.

The range of each parameter repeats ffcore's own check
(``PlantParams.__post_init__``); tests/test_native_fmu.py probes PlantParams
to prove the two agree.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from ffcore.plant import PARAM_INFO, PlantParams
from ffcore.spec import PLANT_LINEAR_PARAMETERS, PLANT_VARIABLES
from ffcore.units import BASE_UNITS

__all__ = ["Variable", "UNITS", "BAKED", "plant_variables"]

#: base-unit exponents of every unit used (FMI 2.0 UnitDefinitions)
UNITS = BASE_UNITS

#: parameters that change the linear part: fixed when the C source is generated
BAKED = PLANT_LINEAR_PARAMETERS

# name: lower bound, bound is strict (>) rather than >= (units and descriptions: ffcore.plant.PARAM_INFO)
_BOUNDS = {
    "coulomb_n": (0.0, False),
    "stribeck_n": (0.0, False),
    "stribeck_velocity_m_s": (0.0, True),
    "viscous_n_s_m": (0.0, False),
    "stick_velocity_m_s": (0.0, True),
    "servo_stiffness_n_m": (0.0, True),
    "servo_bandwidth_hz": (0.0, True),
    "servo_damping": (0.0, True),
    "mode_frequency_shift": (-1.0, True),
    "mode_damping_scale": (0.0, True),
    "dc_gain_error": (-1.0, True),
    "input_delay_s": (0.0, False),
    "quantization_m": (0.0, False),
    "noise_std_m": (0.0, False),
    "noise_seed": (0, False),
    "substep_s": (0.0, True),
}
_PARAMETERS = {name: (PARAM_INFO[name][0], PARAM_INFO[name][1], *_BOUNDS[name]) for name in _BOUNDS}
_IO = {v.name: v for v in PLANT_VARIABLES}   # the interface shared with StagePlant (ffcore.spec)


@dataclass(frozen=True)
class Variable:
    """One FMI scalar variable of the native plant FMU.

    Attributes
    ----------
    name, type, causality, variability, initial
        As in modelDescription.xml (``type`` is "Real" or "Integer"; ``initial`` None when absent).
    unit : str or None
        A key of :data:`UNITS`.
    description : str
    start : float or int
    lower : float or int or None
        The value must be >= lower (> lower when ``lower_strict``); checked at initialization.
    lower_strict : bool
    baked : bool
        Fixed at generation (see :data:`BAKED`): any other value is refused at initialization.
    value_reference : int
    """

    name: str
    type: str
    causality: str
    variability: str
    initial: str | None
    unit: str | None
    description: str
    start: float | int
    lower: float | int | None = None
    lower_strict: bool = False
    baked: bool = False
    value_reference: int = -1


def plant_variables(params: PlantParams) -> tuple[Variable, ...]:
    """The variables of the native plant FMU, with `params` as the start values (Reals first)."""
    missing = sorted(set(PlantParams.names()) - set(_PARAMETERS))
    if missing:  # a new PlantParams field needs a unit and a description here (and a C field)
        raise KeyError(f"ffc.native.variables has no entry for plant parameter(s) {missing}")
    reals = [Variable(v.name, "Real", v.causality, "continuous", "exact" if v.causality == "output" else None,
                      v.unit, v.description, float(v.start))
             for v in PLANT_VARIABLES if v.type == "Real"]
    integers = []
    for name in PlantParams.names():
        unit, description, lower, strict = _PARAMETERS[name]
        value = getattr(params, name)
        if name == "noise_seed":
            integers.append(Variable(name, "Integer", "parameter", "fixed", "exact", None, description, int(value),
                                     lower=int(lower)))
        else:
            reals.append(Variable(name, "Real", "parameter", "fixed", "exact", unit, description, float(value),
                                  lower=lower, lower_strict=strict, baked=name in BAKED))
    trial = _IO["trial"]
    integers.append(Variable(trial.name, "Integer", "parameter", "fixed", "exact", None, trial.description,
                             int(trial.start), lower=0))
    return tuple(replace(v, value_reference=i) for i, v in enumerate(reals + integers))
