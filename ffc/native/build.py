"""Build the native plant FMU: generate, compile, pack, and write the reference run beside it.

The FMU (zip, deterministic member order and dates)::

    modelDescription.xml
    binaries/linux64/StagePlantNative.so     compiled here (gcc -shared -fPIC -O2 ... -lm)
    sources/*.c *.h  buildDescription.xml    everything needed to compile it elsewhere
    resources/model.json                     the model file the linear part was baked from
    documentation/index.html

and beside it, in the style of the FMI cross-check: ``<stem>_in.csv``
(time, command_m), ``<stem>_ref.csv`` (time, position_m, velocity_m_s) and
``<stem>_ref.opt``, computed by :class:`ffcore.plant.PhysicalPlant` for a
step-then-ramp command with the FMU's default parameters.
"""

from __future__ import annotations

import html
import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ffcore import ContinuousModel, ModelData, load_model
from ffcore.atomic import write_bytes_atomic, write_text_atomic
from ffcore.modelfile import dumps_model
from ffcore.plant import HARDWARE_LIKE, PhysicalPlant, PlantParams
from ffcore.spec import NATIVE_PLANT_FMU, PLANT_INPUT, PLANT_OUTPUT, PLANT_VELOCITY

from ..csvio import write_columns
from .codegen import C_SOURCES, SourceSet, c_sources, render_model_data
from .compiler import CFLAGS, compile_shared, find_c_compiler, platform_binary
from .description import (
    PLACEHOLDER_GUID,
    DefaultExperiment,
    build_description_xml,
    content_guid,
    model_description_xml,
)
from .errors import NativeBuildError
from .noise import native_measure
from .packing import deterministic_zip
from .variables import BAKED, plant_variables

__all__ = ["DEFAULT_NAME", "REFERENCE_STEP_S", "REFERENCE_STEPS", "NativeSources", "generate_native_sources",
           "export_native_plant", "build_native_plant", "reference_command"]

DEFAULT_NAME = NATIVE_PLANT_FMU
REFERENCE_STEP_S = 1e-5
REFERENCE_STEPS = 400


@dataclass(frozen=True)
class NativeSources:
    """Everything generated before compiling (see :func:`generate_native_sources`)."""

    model_identifier: str
    guid: str
    sources: SourceSet
    model_description: str
    build_description: str
    model: ModelData
    params: PlantParams
    plant: PhysicalPlant


def _check_identifier(name: str) -> None:
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]{0,63}", name):
        raise NativeBuildError(f"model identifier {name!r} is invalid; expected a C identifier "
                               "(letters, digits, _; not starting with a digit)")


def generate_native_sources(*, model_file: str | os.PathLike | None = None, params: PlantParams = HARDWARE_LIKE,
                            name: str = DEFAULT_NAME) -> NativeSources:
    """Generate the C sources and XML files of the native plant FMU (nothing is compiled).

    Parameters
    ----------
    model_file : path or None
        ffcore.model/1 JSON; None: the paper's stage (Table I).
    params : PlantParams
        The FMU's default parameter values; ``mode_frequency_shift``,
        ``mode_damping_scale`` and ``dc_gain_error`` are baked into the linear part.
    name : str
        modelIdentifier (and modelName).

    Raises
    ------
    ModelFileError, ModelError
        A bad model file or parameters (the same checks as ffcore.plant).
    NativeBuildError
        A bad identifier.
    """
    _check_identifier(name)
    data = load_model(model_file)
    plant = PhysicalPlant(ContinuousModel.from_data(data), params)
    variables = plant_variables(params)
    experiment = DefaultExperiment(0.0, REFERENCE_STEPS * REFERENCE_STEP_S, REFERENCE_STEP_S)
    baked = ", ".join(f"{n} = {getattr(params, n)!r}" for n in BAKED)
    description = (f"ffcore built-in servo stage as C (no Python needed): model '{data.name}' plus friction and "
                   f"mismatch; linear part baked with {baked}")
    options = " ".join(f for f in CFLAGS if f not in ("-shared", "-fPIC", "-Wall", "-Wextra"))

    def render(guid: str) -> tuple[SourceSet, str, str]:
        model_data = render_model_data(modal=plant.modal_form, variables=variables, params=params,
                                       model_identifier=name, model_name=data.name, guid=guid)
        xml = model_description_xml(variables, model_identifier=name, guid=guid, description=description,
                                    source_files=C_SOURCES, experiment=experiment)
        build = build_description_xml(model_identifier=name, source_files=C_SOURCES, compiler_options=options)
        return c_sources(model_data), xml, build

    sources, xml, build = render(PLACEHOLDER_GUID)
    guid = content_guid([xml, build, *(f"{k}\n{sources.files[k]}" for k in sorted(sources.files))])
    sources, xml, build = render(guid)
    return NativeSources(model_identifier=name, guid=guid, sources=sources, model_description=xml,
                         build_description=build, model=data, params=params, plant=plant)


def export_native_plant(fmu_path: str | os.PathLike, *, model_file: str | os.PathLike | None = None,
                        params: PlantParams = HARDWARE_LIKE, name: str = DEFAULT_NAME) -> Path:
    """Build the native plant FMU at `fmu_path` and its reference run beside it; returns the FMU's path.

    Raises
    ------
    NativeBuildError
        No C compiler on this machine (checked first), an unsupported platform, or a failed compile.
    """
    compiler = find_c_compiler()
    fmu_path = Path(fmu_path)
    if fmu_path.suffix.lower() != ".fmu":
        raise NativeBuildError(f"output {str(fmu_path)!r} must end in .fmu")
    gen = generate_native_sources(model_file=model_file, params=params, name=name)
    binary_name = platform_binary(name)
    with tempfile.TemporaryDirectory(prefix="ffc-native-") as tmp:
        src = Path(tmp) / "sources"
        src.mkdir()
        for fname, text in gen.sources.files.items():
            (src / fname).write_text(text, encoding="utf-8")
        result = compile_shared(src, C_SOURCES, Path(tmp) / Path(binary_name).name, compiler=compiler)
        binary = result.output.read_bytes()
    members = {
        "modelDescription.xml": gen.model_description.encode("utf-8"),
        binary_name: binary,
        **{f"sources/{k}": v.encode("utf-8") for k, v in sorted(gen.sources.files.items())},
        "sources/buildDescription.xml": gen.build_description.encode("utf-8"),
        "resources/model.json": dumps_model(gen.model.to_json()).encode("utf-8"),
        "documentation/index.html": _documentation(gen).encode("utf-8"),
    }
    write_bytes_atomic(fmu_path, deterministic_zip(members, executable={binary_name}))
    _write_reference(fmu_path, gen.plant, params)
    return fmu_path


def build_native_plant(out_dir: str | os.PathLike, *, model_file: str | os.PathLike | None = None,
                       params: PlantParams = HARDWARE_LIKE, name: str = DEFAULT_NAME) -> Path:
    """Build ``out_dir/<name>.fmu`` (and its reference run); what ``build_fmus.py --native`` calls."""
    return export_native_plant(Path(out_dir) / f"{name}.fmu", model_file=model_file, params=params, name=name)


# --------------------------------------------------------------------------- helpers


def reference_command(dt: float = REFERENCE_STEP_S, steps: int = REFERENCE_STEPS) -> tuple[np.ndarray, np.ndarray]:
    """The reference run's command: at rest, a 100 um step at 0.1 ms, a ramp to 500 um over 1-2 ms, hold.

    Returns the times t_k = k dt, k = 0 .. steps, and u[k] [m] (held over [t_k, t_k + dt)).
    """
    k = np.arange(steps + 1)
    t = k * dt
    u = np.where(k >= 10, 100e-6, 0.0)
    ramp = (k >= 100) & (k < 200)
    u = np.where(ramp, 100e-6 + 400e-6 * (k - 100) / 100, u)
    u = np.where(k >= 200, 500e-6, u)
    return t, u


def _write_reference(fmu_path: Path, plant: PhysicalPlant, params: PlantParams) -> None:
    t, u = reference_command()
    rec = plant.simulate(u, REFERENCE_STEP_S)
    if params.noise_std_m > 0:  # the native FMU's own noise draws (see ffc.native.noise)
        y = native_measure(rec.true_position, noise_std_m=params.noise_std_m, quantization_m=params.quantization_m,
                           noise_seed=params.noise_seed, trial=0)
    else:
        y = rec.position
    stem = fmu_path.with_suffix("")
    write_columns(f"{stem}_in.csv", ["time", PLANT_INPUT], [t, u])
    write_columns(f"{stem}_ref.csv", ["time", PLANT_OUTPUT, PLANT_VELOCITY], [t, y, rec.velocity])
    write_text_atomic(f"{stem}_ref.opt", f"StartTime,{0.0!r}\nStopTime,{float(t[-1])!r}\nStepSize,{REFERENCE_STEP_S!r}\n"
                                         f"RelTol,{1e-6!r}\n")


def _documentation(gen: NativeSources) -> str:
    p = gen.params
    rows = "\n".join(f"<tr><td>{n}</td><td>{getattr(p, n)!r}</td></tr>" for n in PlantParams.names())
    baked = ", ".join(BAKED)
    return f"""<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>{gen.model_identifier}</title></head><body>
<h1>{gen.model_identifier}</h1>
<p>The built-in physical stage of ffcore (Wen and Potsaid, "An Experimental Study of a High Performance
Motion Control System") as C: the identified model <b>{html.escape(gen.model.name)}</b> with friction on the
servo path, mode and DC-gain mismatch, input delay and encoder effects. Same method and parameters as
<code>ffcore.plant.PhysicalPlant</code>: the linear part is stepped exactly in complex modal coordinates
(exp(lambda tau) for any step), the friction path exactly with the force held over sub-steps of
<code>substep_s</code> on the absolute grid t = j substep_s. Any communication step size gives the same
result for the same input signal.</p>
<p>Input <code>command_m</code> [m]; outputs <code>position_m</code> (measured: noise, then quantization) and
<code>velocity_m_s</code>, the plant's state at the communication point. Parameters are fixed: set them before
initialization; bad values are refused by fmi2ExitInitializationMode with fmi2Error and a logged reason.</p>
<p><b>Baked parameters.</b> {baked} change the linear part, which is computed when the FMU is generated.
This FMU accepts only the values below for them; for others, regenerate it:
<code>ffc export-fmu MODEL.json --out Stage.fmu --plant-param mode_frequency_shift=0.03</code>.</p>
<p><b>Noise.</b> The measurement noise is a documented counter-based generator (SplitMix64 and Box-Muller,
see ffc/native/noise.py), deterministic in (noise_seed, trial, sample): the same distribution as ffcore's
numpy draws, not the same numbers.</p>
<p><b>Building on another platform.</b> Compile <code>sources/plant_engine.c</code>,
<code>sources/fmi2_common.c</code> and <code>sources/stage_fmi2.c</code> as a shared library named
{gen.model_identifier} with a C99 compiler and the math library, without fused multiply-add (gcc/clang:
<code>-O3 -ffp-contract=off</code>), and place it in
<code>binaries/&lt;platform&gt;/</code>.</p>
<h2>Default parameters</h2>
<table>{rows}</table>
<p>GUID {gen.guid}</p>
</body></html>
"""
