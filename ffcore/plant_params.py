"""Parameters of the built-in physical stage (:mod:`ffcore.plant`): one table, SI units.

:data:`PARAM_INFO` (:data:`ffcore.spec.PLANT_PARAMETERS`) gives every parameter's unit and
description: the plant FMUs (pythonfmu and native), the reports, the friction law
(:mod:`ffcore.friction`) and the C engine's parameter struct (:mod:`ffcore.engine.cgen`)
all read it.
:class:`PlantParams` checks the values; :data:`LINEAR` and :data:`HARDWARE_LIKE` are
the two parameter sets the project uses (docs/plant.md).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace

from .errors import ModelError
from .spec import PLANT_PARAMETERS

__all__ = ["PARAM_INFO", "PlantParams", "LINEAR", "HARDWARE_LIKE"]

#: unit and description of every parameter (the table lives in :mod:`ffcore.spec`)
PARAM_INFO = PLANT_PARAMETERS


@dataclass(frozen=True)
class PlantParams:
    """Parameters of :class:`PhysicalPlant` (SI units).

    Attributes
    ----------
    coulomb_n : float
        Coulomb friction force F_c [N], >= 0.
    stribeck_n : float
        Extra static friction at zero velocity F_s [N], >= 0 (breakaway F_c + F_s).
    stribeck_velocity_m_s : float
        Stribeck velocity v_s [m/s], > 0.
    viscous_n_s_m : float
        Viscous coefficient b [N s/m], >= 0.
    stick_velocity_m_s : float
        Velocity band of the regularised sign v_c [m/s], > 0.
    servo_stiffness_n_m : float
        Position-loop stiffness k seen by a force on the stage [N/m], > 0.
    servo_bandwidth_hz : float
        Natural frequency of the force-to-position path [Hz], > 0.
    servo_damping : float
        Damping ratio of that path, > 0.
    mode_frequency_shift : float
        Relative shift of the 6.9 kHz mode's natural frequency (0.02 = +2 %), > -1.
    mode_damping_scale : float
        Factor on that mode's damping ratio, > 0.
    dc_gain_error : float
        Relative DC gain error (0.001 = +0.1 %), > -1.
    input_delay_s : float
        Input delay [s], >= 0.
    quantization_m : float
        Encoder resolution [m], 0 = off.
    noise_std_m : float
        Measurement noise standard deviation [m], 0 = off.
    noise_seed : int
        Seed of the measurement noise.
    substep_s : float
        Friction sub-step [s], > 0.
    """

    coulomb_n: float = 0.0
    stribeck_n: float = 0.0
    stribeck_velocity_m_s: float = 2e-3
    viscous_n_s_m: float = 0.0
    stick_velocity_m_s: float = 1e-4
    servo_stiffness_n_m: float = 2.0e6
    servo_bandwidth_hz: float = 300.0
    servo_damping: float = 0.7
    mode_frequency_shift: float = 0.0
    mode_damping_scale: float = 1.0
    dc_gain_error: float = 0.0
    input_delay_s: float = 0.0
    quantization_m: float = 0.0
    noise_std_m: float = 0.0
    noise_seed: int = 0
    substep_s: float = 1.25e-6

    def __post_init__(self):
        checks = {
            "coulomb_n": (self.coulomb_n, ">= 0", self.coulomb_n >= 0),
            "stribeck_n": (self.stribeck_n, ">= 0", self.stribeck_n >= 0),
            "stribeck_velocity_m_s": (self.stribeck_velocity_m_s, "> 0", self.stribeck_velocity_m_s > 0),
            "viscous_n_s_m": (self.viscous_n_s_m, ">= 0", self.viscous_n_s_m >= 0),
            "stick_velocity_m_s": (self.stick_velocity_m_s, "> 0", self.stick_velocity_m_s > 0),
            "servo_stiffness_n_m": (self.servo_stiffness_n_m, "> 0", self.servo_stiffness_n_m > 0),
            "servo_bandwidth_hz": (self.servo_bandwidth_hz, "> 0", self.servo_bandwidth_hz > 0),
            "servo_damping": (self.servo_damping, "> 0", self.servo_damping > 0),
            "mode_frequency_shift": (self.mode_frequency_shift, "> -1", self.mode_frequency_shift > -1),
            "mode_damping_scale": (self.mode_damping_scale, "> 0", self.mode_damping_scale > 0),
            "dc_gain_error": (self.dc_gain_error, "> -1", self.dc_gain_error > -1),
            "input_delay_s": (self.input_delay_s, ">= 0", self.input_delay_s >= 0),
            "quantization_m": (self.quantization_m, ">= 0", self.quantization_m >= 0),
            "noise_std_m": (self.noise_std_m, ">= 0", self.noise_std_m >= 0),
            "substep_s": (self.substep_s, "> 0", self.substep_s > 0),
        }
        for name, (value, expected, ok) in checks.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or not ok:
                raise ModelError(f"plant parameter {name} = {value!r} is invalid; expected a finite number {expected}")
        if not isinstance(self.noise_seed, int) or isinstance(self.noise_seed, bool) or self.noise_seed < 0:
            raise ModelError(f"plant parameter noise_seed = {self.noise_seed!r} is invalid; expected an integer >= 0")

    def to_json(self) -> dict:
        return asdict(self)

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    def with_values(self, **values) -> "PlantParams":
        """A copy with some parameters changed (unknown names are refused)."""
        unknown = sorted(set(values) - set(self.names()))
        if unknown:
            raise ModelError(f"unknown plant parameter(s) {unknown}; valid names: {list(self.names())}")
        return replace(self, **values)


#: the linear identified model: no friction, no mismatch, no noise
LINEAR = PlantParams()

#: hardware-like defaults (see the module docstring and docs/plant.md)
HARDWARE_LIKE = PlantParams(
    coulomb_n=6.0,
    stribeck_n=2.0,
    stribeck_velocity_m_s=2e-3,
    viscous_n_s_m=0.0,
    stick_velocity_m_s=1e-4,
    servo_stiffness_n_m=2.0e6,
    servo_bandwidth_hz=300.0,
    servo_damping=0.7,
    mode_frequency_shift=0.02,
    mode_damping_scale=1.5,
    dc_gain_error=0.001,
    input_delay_s=2e-6,
)
