"""The native ILC controller FMU's variables: one table for modelDescription.xml and controller_data.h.

The contract is the pythonfmu ``ILCController``'s: both read ffcore.spec.CONTROLLER_VARIABLES, so
the names, value references (the table's order), types, causalities, units and descriptions are the
same and a host (or ``ffc cosim``) can swap one for the other; tests/test_native_controller.py
compares the two model descriptions. Differences, both forced by compiling the session in:

* the spec parameters (everything the initial design, the reference and the trial grid depend on)
  are *baked*: their start value is the only one accepted (Reals also carry ``min = max``), and
  another value is refused at initialization with the option that regenerates the FMU;
* ``model_file`` accepts only "" or a file with exactly the bytes of the model file the FMU was
  generated from (shipped as ``resources/model.json``).

``ilc_alpha``, ``ilc_weight``, ``update_law``, the basis law's ``basis``, ``basis_taps``,
``basis_preview``, ``basis_estimator``, ``basis_weight`` and ``learning_state_file`` are read at run time.
The FMI 3.0 build adds the independent variable ``time`` after them.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Mapping

from ffcore import designs
from ffcore.spec import CONTROLLER_VARIABLES
from ffcore.units import BASE_UNITS

from .variables import Variable

__all__ = ["ControllerVariable", "controller_variables", "time_variable", "BAKED_FLAGS", "RUNTIME_PARAMETERS",
           "UNITS", "MODEL_FILE_DESCRIPTION"]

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
RUNTIME_PARAMETERS = ("model_file", "ilc_alpha", "learning_state_file", "update_law", "ilc_weight", "basis",
                      "basis_taps", "basis_preview", "basis_estimator", "basis_weight")

#: the native build's description of model_file (its model is compiled in)
MODEL_FILE_DESCRIPTION = ("Model file (ffcore.model/1 JSON); empty: the model this FMU was generated from "
                          "(resources/model.json); another file is refused")

_LOWER = {"ilc_alpha": 0.0, "basis_weight": 0.0}   # min of the run-time Reals (ilc_weight > 0: checked in C)


@dataclass(frozen=True)
class ControllerVariable(Variable):
    """One FMI variable of the native controller: :class:`ffc.native.variables.Variable` (``type`` also
    "String"; FMI 3.0 maps Real, Integer, String to Float64, Int32, String) plus, for a baked
    parameter, how to regenerate the FMU.

    Attributes
    ----------
    flag : str or None
        For a baked parameter, the ``ffc export-fmu --controller`` option that sets it.
    flag_reciprocal : bool
        The option takes 1 / value (``--sample-rate`` for ``sample_period_s``).
    """

    flag: str | None = None
    flag_reciprocal: bool = False


def controller_variables(values: Mapping[str, object], *, trial_samples: int) -> tuple[ControllerVariable, ...]:
    """The variables with `values` (parameter name -> value, SI units) as the parameters' start values.

    Parameters
    ----------
    values : mapping
        Every parameter of the table (ffcore.session.FMU_PARAMETERS, model_file, learning_state_file).
    trial_samples : int
        Samples of the generated trial (the start of the ``trial_samples`` output).
    """
    missing = [v.name for v in CONTROLLER_VARIABLES if v.causality == "parameter" and v.name not in values]
    if missing:
        raise KeyError(f"controller_variables: no value for parameter(s) {missing}")
    out = []
    for vr, v in enumerate(CONTROLLER_VARIABLES):
        name, kind, causality, unit = v.name, v.type, v.causality, v.unit
        description = (MODEL_FILE_DESCRIPTION if name == "model_file"
                       else v.description.format(designs=", ".join(designs.names())) if name == "design"
                       else v.description)
        if causality == "parameter":
            start = values[name]
            start = float(start) if kind == "Real" else int(start) if kind == "Integer" else str(start)
            variability, initial = "fixed", "exact"
        elif causality == "output":
            start = trial_samples if name == "trial_samples" else v.start
            variability, initial = ("continuous" if kind == "Real" else "discrete"), "exact"
        else:
            start, variability, initial = v.start, "continuous", None
        flag, reciprocal = BAKED_FLAGS.get(name, (None, False))
        out.append(ControllerVariable(name, kind, causality, variability, initial, unit, description, start,
                                      lower=_LOWER.get(name), baked=name in BAKED_FLAGS, flag=flag,
                                      flag_reciprocal=reciprocal, value_reference=vr))
    return tuple(out)


def time_variable(value_reference: int) -> ControllerVariable:
    """FMI 3.0's independent variable."""
    return replace(ControllerVariable("time", "Real", "independent", "continuous", None, "s", "Simulation time [s]",
                                      0.0), value_reference=value_reference)
