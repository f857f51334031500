"""The native ILC controller FMU's variables: one table for modelDescription.xml and controller_data.h.

The contract is the pythonfmu ``ILCController``'s (fmu_src/ffcore_ilc_controller.py): the same
names, value references, types, causalities, variabilities, units and descriptions, so that a host
(or ``ffc cosim``) can swap one for the other; tests/test_native_controller.py compares the two
model descriptions. Differences, both forced by compiling the session in:

* the spec parameters (everything the initial design, the reference and the trial grid depend on)
  are *baked*: their start value is the only one accepted (Reals also carry ``min = max``), and
  another value is refused at initialization with the option that regenerates the FMU;
* ``model_file`` accepts only "" or a file with exactly the bytes of the model file the FMU was
  generated from (shipped as ``resources/model.json``).

``ilc_alpha``, ``ilc_weight``, ``update_law`` and ``learning_state_file`` are read at run time.
The FMI 3.0 build adds the independent variable ``time`` after them.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Mapping

from ffcore.units import BASE_UNITS

__all__ = ["ControllerVariable", "controller_variables", "time_variable", "BAKED_FLAGS", "RUNTIME_PARAMETERS", "UNITS"]

UNITS = BASE_UNITS

#: baked parameter -> the ``ffc export-fmu --controller`` option that sets it (and whether it takes 1/value)
BAKED_FLAGS = {
    "profile_kind": ("--profile", False),
    "length_m": ("--length", False),
    "v_max_m_s": ("--v-max", False),
    "a_max_m_s2": ("--a-max", False),
    "j_max_m_s3": ("--j-max", False),
    "epsilon_m": ("--epsilon", False),
    "design": ("--initial", False),
    "reference": ("--reference", False),
    "reference_shift": ("--reference-shift", False),
    "sample_period_s": ("--sample-rate", True),
    "tail_s": ("--tail", False),
    "hold_after_rest_s": ("--hold-after-rest", False),
}

#: parameters the C controller reads at run time
RUNTIME_PARAMETERS = ("model_file", "ilc_alpha", "learning_state_file", "update_law", "ilc_weight")

# name, type, causality, unit, description (value reference = position; the pythonfmu ILCController's order)
_TABLE = (
    ("position_m", "Real", "input", "m", "Measured stage position [m]"),
    ("command_m", "Real", "output", "m", "Position command to the stage [m]"),
    ("trial", "Integer", "output", None, "Number of the trial being played (0 = initial command) [1]"),
    ("trial_samples", "Integer", "output", None,
     "Samples in one trial (stop time = trial_samples * sample_period_s) [1]"),
    ("tracking_error_m", "Real", "output", "m", "Tracking error y - y* at the last recorded sample [m]"),
    ("max_abs_error_m", "Real", "output", "m", "Largest |y - y*| so far in this trial [m]"),
    ("model_file", "String", "parameter", None,
     "Model file (ffcore.model/1 JSON); empty: the model this FMU was generated from (resources/model.json); "
     "another file is refused"),
    ("profile_kind", "String", "parameter", None, "Motion profile: trapezoid, halfsine or scurve"),
    ("length_m", "Real", "parameter", "m", "Move length [m]"),
    ("v_max_m_s", "Real", "parameter", "m/s", "Velocity limit [m/s]"),
    ("a_max_m_s2", "Real", "parameter", "m/s2", "Acceleration limit [m/s2]"),
    ("j_max_m_s3", "Real", "parameter", "m/s3", "Jerk limit for scurve, 0 = none [m/s3]"),
    ("epsilon_m", "Real", "parameter", "m", "Settling band half-width [m]"),
    ("design", "String", "parameter", None, "Initial command: noncausal, zpetc, aci, hinf or zero"),
    ("reference", "String", "parameter", None, "Learning reference: model (y* = G u*) or shifted (y_des delayed)"),
    ("reference_shift", "Integer", "parameter", None,
     "Delay of y_des for reference=shifted, -1 = the model's group delay [samples]"),
    ("ilc_alpha", "Real", "parameter", "1", "ILC step size, 0 = the safe default 2/(G(1)^2 + ||G||inf^2) [1]"),
    ("sample_period_s", "Real", "parameter", "s", "Controller sample period [s]"),
    ("tail_s", "Real", "parameter", "s", "Trial length after the move [s]"),
    ("hold_after_rest_s", "Real", "parameter", "s",
     "Correction held constant from this long after the reference rests [s]"),
    ("learning_state_file", "String", "parameter", None,
     "Learning-state file (ffcore.learning/1 JSON), created on the first trial; empty: none"),
    ("update_law", "String", "parameter", None, "Learning update between trials: gradient (Algorithm 1) or norm-optimal"),
    ("ilc_weight", "Real", "parameter", "1",
     "Norm-optimal weight w on ||du||^2 against ||e||^2 (update_law = norm-optimal) [1]"),
)

_LOWER = {"ilc_alpha": 0.0}   # min of the run-time Reals in the model description (ilc_weight > 0: checked in C)


@dataclass(frozen=True)
class ControllerVariable:
    """One FMI variable of the native controller (the attributes ffc.native.description reads).

    Attributes
    ----------
    name, type, causality, variability, initial, unit, description
        As in modelDescription.xml (``type`` "Real", "Integer" or "String"; FMI 3.0 maps them to
        Float64, Int32, String; ``initial`` None when absent).
    start : float or int or str
    lower : float or None
        ``min`` in the description (not strict).
    baked : bool
        Fixed at generation: only `start` is accepted.
    flag : str or None
        For a baked parameter, the ``ffc export-fmu --controller`` option that sets it.
    flag_reciprocal : bool
        The option takes 1 / value (``--sample-rate`` for ``sample_period_s``).
    value_reference : int
    """

    name: str
    type: str
    causality: str
    variability: str
    initial: str | None
    unit: str | None
    description: str
    start: float | int | str
    lower: float | None = None
    lower_strict: bool = False
    baked: bool = False
    flag: str | None = None
    flag_reciprocal: bool = False
    value_reference: int = -1


def controller_variables(values: Mapping[str, object], *, trial_samples: int) -> tuple[ControllerVariable, ...]:
    """The variables with `values` (parameter name -> value, SI units) as the parameters' start values.

    Parameters
    ----------
    values : mapping
        Every parameter of the table (ffcore.session.FMU_PARAMETERS, model_file, learning_state_file).
    trial_samples : int
        Samples of the generated trial (the start of the ``trial_samples`` output).
    """
    missing = [name for name, _t, causality, _u, _d in _TABLE if causality == "parameter" and name not in values]
    if missing:
        raise KeyError(f"controller_variables: no value for parameter(s) {missing}")
    out = []
    for vr, (name, kind, causality, unit, description) in enumerate(_TABLE):
        if causality == "parameter":
            start = values[name]
            start = float(start) if kind == "Real" else int(start) if kind == "Integer" else str(start)
            variability, initial = "fixed", "exact"
        elif causality == "output":
            start = trial_samples if name == "trial_samples" else (0.0 if kind == "Real" else 0)
            variability, initial = ("continuous" if kind == "Real" else "discrete"), "exact"
        else:
            start, variability, initial = 0.0, "continuous", None
        flag, reciprocal = BAKED_FLAGS.get(name, (None, False))
        out.append(ControllerVariable(name, kind, causality, variability, initial, unit, description, start,
                                      lower=_LOWER.get(name), baked=name in BAKED_FLAGS, flag=flag,
                                      flag_reciprocal=reciprocal, value_reference=vr))
    return tuple(out)


def time_variable(value_reference: int) -> ControllerVariable:
    """FMI 3.0's independent variable."""
    return replace(ControllerVariable("time", "Real", "independent", "continuous", None, "s", "Simulation time [s]",
                                      0.0), value_reference=value_reference)
