"""The native plant FMU's variables: one table for modelDescription.xml and model_data.h.

Names, causalities, units and descriptions are the contract shared with the
pythonfmu ``StagePlant`` FMU (fmu_src/ffcore_stage_plant.py): input
``command_m``, outputs ``position_m`` and ``velocity_m_s``, one parameter per
:class:`ffcore.plant.PlantParams` field under the same name, and ``trial``.
Value references: the Reals first (0, 1, ...), then the Integers.

The range of each parameter repeats ffcore's own check
(``PlantParams.__post_init__``); tests/test_native_fmu.py probes PlantParams
to prove the two agree.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from ffcore.plant import PlantParams

__all__ = ["Variable", "UNITS", "BAKED", "plant_variables"]

#: base-unit exponents of every unit used (FMI 2.0 UnitDefinitions)
UNITS = {
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "s": {"s": 1},
    "Hz": {"s": -1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
    "1": {},
}

#: parameters that change the linear part: fixed when the C source is generated
BAKED = ("mode_frequency_shift", "mode_damping_scale", "dc_gain_error")

# name: unit, description, lower bound, bound is strict (>) rather than >=
_PARAMETERS = {
    "coulomb_n": ("N", "Coulomb friction force [N]", 0.0, False),
    "stribeck_n": ("N", "Static friction excess at zero velocity (stiction) [N]", 0.0, False),
    "stribeck_velocity_m_s": ("m/s", "Stribeck velocity [m/s]", 0.0, True),
    "viscous_n_s_m": ("N.s/m", "Viscous friction coefficient [N.s/m]", 0.0, False),
    "stick_velocity_m_s": ("m/s", "Velocity band of the regularised friction sign [m/s]", 0.0, True),
    "servo_stiffness_n_m": ("N/m", "Servo loop stiffness seen by a force on the stage [N/m]", 0.0, True),
    "servo_bandwidth_hz": ("Hz", "Natural frequency of the force-to-position path [Hz]", 0.0, True),
    "servo_damping": ("1", "Damping ratio of the force-to-position path [1]", 0.0, True),
    "mode_frequency_shift": ("1", "Relative shift of the 6.9 kHz mode's frequency [1]", -1.0, True),
    "mode_damping_scale": ("1", "Factor on the 6.9 kHz mode's damping ratio [1]", 0.0, True),
    "dc_gain_error": ("1", "Relative DC gain error [1]", -1.0, True),
    "input_delay_s": ("s", "Input delay [s]", 0.0, False),
    "quantization_m": ("m", "Encoder resolution, 0 = off [m]", 0.0, False),
    "noise_std_m": ("m", "Measurement noise standard deviation, 0 = off [m]", 0.0, False),
    "noise_seed": (None, "Seed of the measurement noise [1]", 0, False),
    "substep_s": ("s", "Friction sub-step [s]", 0.0, True),
}
_TRIAL = ("trial", "Trial number (selects the measurement noise draw) [1]")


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
    reals = [
        Variable("command_m", "Real", "input", "continuous", None, "m", "Position command [m]", 0.0),
        Variable("position_m", "Real", "output", "continuous", "exact", "m", "Measured stage position [m]", 0.0),
        Variable("velocity_m_s", "Real", "output", "continuous", "exact", "m/s", "Stage velocity [m/s]", 0.0),
    ]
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
    integers.append(Variable(_TRIAL[0], "Integer", "parameter", "fixed", "exact", None, _TRIAL[1], 0, lower=0))
    return tuple(replace(v, value_reference=i) for i, v in enumerate(reals + integers))
