"""Generate the C sources of the native plant FMU.

The stage's equations are ffcore's plant engine, the very files ffcore compiles
for its in-process plant (``ffcore/engine/plant_engine.{c,h}`` and the
``plant_physics.h`` generated from the parameter table and the friction law,
:mod:`ffcore.engine.cgen`). The FMI layer is ``ffc/native/c/stage_fmi2.c``; the
generated ``model_data.h`` holds the numbers: the linear part in complex modal
coordinates taken from :attr:`ffcore.plant.PhysicalPlant.modal_form` (written as
exact hexadecimal floating literals, so the FMU steps the very doubles ffcore
steps, and gives the same numbers), and the variable table.

Why modal form: it is what ffcore.plant integrates, exactly, for any step
(z <- exp(lam tau) z + (exp(lam tau) - 1)/lam b u); it comes from the balanced,
time-scaled cascade realisation of :mod:`ffcore.model`, so no polynomial
coefficient of the model is ever formed (docs/design/model.md, numerical traps).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from string import Template
from typing import Sequence

import numpy as np

import ffcore
from ffcore.engine.cgen import ENGINE_HEADER, ENGINE_SOURCE, PHYSICS_HEADER, engine_sources
from ffcore.plant import ModalForm, PlantParams

from .fmi_headers import FMI2_HEADERS, header_files
from .variables import Variable

__all__ = ["FMI2_COMMON", "C_SOURCES", "C_HEADERS", "SourceSet", "render_model_data", "c_sources", "template_text"]

#: what every FMI 2.0 FMU of ffc.native compiles (the states and logging: c/fmi2_common.h); the controller too
FMI2_COMMON = ("fmi2_common.c", "fmi2_common.h")
#: compiled, in this order (the first is ffcore's plant engine)
C_SOURCES = (ENGINE_SOURCE, FMI2_COMMON[0], "stage_fmi2.c")
#: included by them (plant_physics.h and model_data.h are generated; the fmi2*.h are the official FMI 2.0
#: headers, ffc.native.fmi_headers)
C_HEADERS = (*FMI2_HEADERS, FMI2_COMMON[1], ENGINE_HEADER, PHYSICS_HEADER, "model_data.h")


@dataclass(frozen=True)
class SourceSet:
    """The ``sources/`` folder of the FMU: file name -> text."""

    files: dict[str, str]

    @property
    def compiled(self) -> tuple[str, ...]:
        return C_SOURCES


def template_text(name: str) -> str:
    """One file of ``ffc/native/c/`` (shipped as package data)."""
    return resources.files("ffc.native").joinpath("c", name).read_text(encoding="utf-8")


def _c_double(x: float) -> str:
    x = float(x)
    if not math.isfinite(x):
        raise ValueError(f"cannot write the non-finite value {x!r} into the C model data")
    return f"{x.hex()} /* {x!r} */"


def _c_array(values: np.ndarray) -> str:
    return "\n".join(f"    {_c_double(v)}," for v in values)


def _c_string(text: str) -> str:
    if any(ch in text for ch in '"\\\n') or not text.isascii():
        raise ValueError(f"{text!r} cannot be written as a plain C string literal")
    return f'"{text}"'


def render_model_data(*, modal: ModalForm, variables: Sequence[Variable], params: PlantParams,
                      model_identifier: str, model_name: str, guid: str) -> str:
    """The text of ``model_data.h``."""
    reals = [v for v in variables if v.type == "Real"]
    integers = [v for v in variables if v.type == "Integer"]
    if [v.value_reference for v in variables] != list(range(len(variables))) or list(variables[:len(reals)]) != reals:
        raise ValueError("variables must be numbered 0, 1, ... with the Reals first")
    causality = {"input": "MD_INPUT", "output": "MD_OUTPUT", "parameter": "MD_PARAMETER"}
    defines = "\n".join(f"#define MD_VR_{v.name} {v.value_reference}" for v in variables)
    real_rows = []
    for v in reals:
        has_lower = v.lower is not None
        lower = _c_double(v.lower) if has_lower else "0.0"
        real_rows.append(f"    {{{_c_string(v.name)}, {causality[v.causality]}, {_c_double(v.start)}, "
                         f"{int(has_lower)}, {lower}, {int(v.lower_strict)}, {int(v.baked)}}},")
    int_rows = [f"    {{{_c_string(v.name)}, {causality[v.causality]}, {int(v.start)}, {int(v.lower)}}},"
                for v in integers]
    lam, b, c = np.asarray(modal.lam), np.asarray(modal.b), np.asarray(modal.c)
    return Template(template_text("model_data.h.in")).substitute(
        ffcore_version=ffcore.__version__,
        model_name=model_name.replace("*/", "* /"),
        mode_frequency_shift=repr(params.mode_frequency_shift),
        mode_damping_scale=repr(params.mode_damping_scale),
        dc_gain_error=repr(params.dc_gain_error),
        model_identifier=model_identifier,
        guid=guid,
        n=lam.size,
        lam_re=_c_array(lam.real), lam_im=_c_array(lam.imag),
        b_re=_c_array(b.real), b_im=_c_array(b.imag),
        c_re=_c_array(c.real), c_im=_c_array(c.imag),
        d=_c_double(modal.d),
        n_real=len(reals), n_integer=len(integers),
        vr_defines=defines,
        real_table="\n".join(real_rows),
        integer_table="\n".join(int_rows),
    )


def c_sources(model_data: str) -> SourceSet:
    """The complete ``sources/`` folder: the engine, the FMI layer, the official FMI 2.0 headers and the
    generated ``model_data.h``."""
    files = engine_sources()
    for name in (*FMI2_COMMON, "stage_fmi2.c"):
        files[name] = template_text(name)
    files.update(header_files(2))
    files["model_data.h"] = model_data
    return SourceSet(files=files)
