"""Build the native ILC controller FMU (FMI 2.0 or 3.0): the session in Python, the learning in C.

``ILCControllerNative.fmu`` is ffcore's feedforward + ILC controller with no Python at run time.
The model, the spec and the initial design are fixed when it is generated: the
:class:`ffcore.session.LearningSession` the Python controller would build from the same
parameters is computed here and its numbers are written into ``controller_data.h``
(:mod:`ffc.native.controller_codegen`); the learning update runs in C at the end of every trial
(``ilc_core.c``: the model as second-order sections, the adjoint by time reversal, O(N);
LSQR on the damped least-squares problem for norm-optimal ILC, as ffcore.ilc_methods). The learning-state file is the Python controller's
``ffcore.learning/1`` with the same fingerprint (``ilc_state.c``), so a campaign may switch
between the two controllers at any trial.

The FMU (a deterministic zip)::

    modelDescription.xml
    binaries/<platform>/<id>.so              compiled here (linux64 for FMI 2.0, x86_64-linux for 3.0)
    sources/*.c *.h buildDescription.xml     the controller's C, the official FMI headers, controller_data.h
    resources/model.json                     the model file it was generated from (its bytes)
    documentation/index.html

and beside it ``<stem>_in.csv`` (time, position_m: the built-in stage's response to the initial
command), ``<stem>_ref.csv`` (the outputs ffcore computes for that input) and ``<stem>_ref.opt``
(one whole trial), the FMI cross-check layout.
"""

from __future__ import annotations

import html
import os
import platform
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np

from ffcore import ContinuousModel, load_model
from ffcore.atomic import write_bytes_atomic, write_text_atomic
from ffcore.modelfile import default_model_path
from ffcore.plant import HARDWARE_LIKE, PhysicalPlant
from ffcore.session import FMU_PARAMETERS, LearningSession, SessionConfig
from ffcore.spec import (
    CONTROLLER_ERROR,
    CONTROLLER_INPUT,
    CONTROLLER_OUTPUT,
    CONTROLLER_VARIABLES,
    NATIVE_CONTROLLER_FMU,
    fmu_file_name,
)

from ..csvio import write_columns
from .build import _check_identifier
from .codegen import FMI2_COMMON, template_text
from .compiler import CFLAGS, compile_shared, find_c_compiler, platform_binary
from .controller_codegen import MAX_SAMPLES, check_realisable, render_controller_data
from .controller_variables import controller_variables, time_variable
from .description import (MATH_LIBRARY, PLACEHOLDER_GUID, DefaultExperiment, build_description_xml, content_guid,
                          model_description_xml)
from .description3 import model_description3_xml
from .errors import NativeBuildError
from .fmi_headers import header_files
from .packing import deterministic_zip

__all__ = ["DEFAULT_CONTROLLER_NAME", "DEFAULT_PARAMETERS", "CORE_SOURCES", "fmi_layer", "ControllerSources",
           "controller_parameters", "generate_controller_sources", "export_native_controller",
           "build_native_controllers", "REFERENCE_PLANT"]

DEFAULT_CONTROLLER_NAME = NATIVE_CONTROLLER_FMU

#: the controller FMUs' parameters and their start values (ffcore.spec.CONTROLLER_VARIABLES), SI units; the
#: native controller runs no hold check on its records, so its final value is the model's (final_value "model";
#: a campaign switching between the two controllers gives the Python one final_value=model too)
DEFAULT_PARAMETERS = {**{v.name: v.start for v in CONTROLLER_VARIABLES if v.causality == "parameter"},
                      "final_value": "model"}

#: the C files of every build, compiled in this order; the FMI layer (fmi_layer: ilc_fmi2.c or ilc_fmi3.c) follows
CORE_SOURCES = ("ilc_core.c", "ilc_basis.c", "ilc_json.c", "ilc_state.c", "ilc_writer.c", "ilc_controller.c")
_HEADERS = ("ilc_core.h", "ilc_basis.h", "ilc_json.h", "ilc_state.h", "ilc_writer.h", "ilc_controller.h")


def fmi_layer(fmi_version: int) -> tuple[str, ...]:
    """The C files after :data:`CORE_SOURCES`: the FMI layer (FMI 2.0: with fmi2_common.c, shared with the plant)."""
    return (FMI2_COMMON[0], "ilc_fmi2.c") if fmi_version == 2 else ("ilc_fmi3.c",)


#: the learning-state file is written by a POSIX thread (c/ilc_writer.h; Windows builds write it in the calling
#: thread): linked with -pthread (part of the C library on glibc >= 2.34 and macOS)
THREAD_LIBRARY = ("pthread", "POSIX threads: the thread that writes the learning-state file (ilc_writer.c)")
_LINK = () if platform.system() == "Windows" else ("-pthread",)

#: the plant of the reference run (<stem>_in.csv): the built-in stage's friction, DC-gain error and delay
#: on the generated model (no mode mismatch, which needs a complex pole pair)
REFERENCE_PLANT = HARDWARE_LIKE.with_values(mode_frequency_shift=0.0, mode_damping_scale=1.0)

_FMI3_PLATFORMS = {("Linux", "x86_64"): ("x86_64-linux", ".so"), ("Linux", "aarch64"): ("aarch64-linux", ".so"),
                   ("Darwin", "x86_64"): ("x86_64-darwin", ".dylib"), ("Darwin", "arm64"): ("aarch64-darwin", ".dylib"),
                   ("Windows", "amd64"): ("x86_64-windows", ".dll"), ("Windows", "x86_64"): ("x86_64-windows", ".dll")}


@dataclass(frozen=True)
class ControllerSources:
    """Everything generated before compiling (see :func:`generate_controller_sources`)."""

    model_identifier: str
    fmi_version: int
    guid: str
    files: dict[str, str] = field(repr=False)   # sources/: name -> text
    compiled: tuple[str, ...]
    model_description: str = field(repr=False)
    build_description: str = field(repr=False)
    session: LearningSession = field(repr=False)
    parameters: dict = field(repr=False)
    model_bytes: bytes = field(repr=False)


def controller_parameters(values: Mapping[str, object] | None = None) -> dict:
    """:data:`DEFAULT_PARAMETERS` updated with `values`; an unknown name is refused (naming the valid ones)."""
    out = dict(DEFAULT_PARAMETERS)
    for name, value in (values or {}).items():
        if name not in out:
            raise NativeBuildError(f"controller parameter {name!r} is unknown; valid names: {', '.join(out)}")
        out[name] = value
    return out


def _binary(name: str, fmi_version: int) -> str:
    if fmi_version == 2:
        return platform_binary(name)
    key = (platform.system(), platform.machine())
    folder = _FMI3_PLATFORMS.get(key) or _FMI3_PLATFORMS.get((key[0], key[1].lower()))
    if folder is None:
        raise NativeBuildError(f"no FMI 3.0 platform tuple for {key[0]} on {key[1]} (compile the FMU's sources/ on "
                               "a supported machine)")
    return f"binaries/{folder[0]}/{name}{folder[1]}"


def generate_controller_sources(*, model_file: str | os.PathLike | None = None,
                                parameters: Mapping[str, object] | None = None, fmi_version: int = 2,
                                name: str = DEFAULT_CONTROLLER_NAME) -> ControllerSources:
    """Compute the session and generate the C sources and XML files (nothing is compiled).

    Parameters
    ----------
    model_file : path or None
        ffcore.model/1 JSON; None: the paper's stage (Table I).
    parameters : mapping, optional
        Controller parameters (names of :data:`DEFAULT_PARAMETERS`, SI units) that differ from the
        defaults; they become the FMU's start values. ``model_file`` and ``learning_state_file``
        keep their run-time meaning ("" = the generated model / no file).
    fmi_version : {2, 3}
    name : str
        modelIdentifier (a C identifier).

    Raises
    ------
    ModelFileError, ModelError, DesignError, LearningError, ProfileError
        The model or the spec is refused by ffcore (the same checks as the Python controller).
    NativeBuildError
        The session cannot be realised in C (see :func:`ffc.native.controller_codegen.check_realisable`),
        a bad identifier or FMI version, or no official FMI headers.
    """
    _check_identifier(name)
    if fmi_version not in (2, 3):
        raise NativeBuildError(f"fmi_version = {fmi_version!r}; expected 2 or 3")
    params = controller_parameters(parameters)
    _check_trial_length(params)
    path = Path(model_file) if model_file is not None else default_model_path()
    data = load_model(path)
    session = LearningSession(SessionConfig.from_fmu_parameters(data, {k: params[k] for k in FMU_PARAMETERS}))
    check_realisable(session, model_label=f"the model file {str(path)!r} ({data.name!r})")
    model_bytes = path.read_bytes()
    variables = controller_variables(params, trial_samples=session.samples)
    period = float(params["sample_period_s"])
    experiment = DefaultExperiment(0.0, session.samples * period, period)
    c = session.config
    description = (f"ffcore feedforward ({c.initial}) and iterative learning controller in C (no Python needed): "
                   f"model '{data.name}', {c.profile_kind} move of {c.length_m!r} m at {c.sample_rate_hz:g} Hz, "
                   f"{session.samples} samples per trial; update law gradient (Algorithm 1), norm-optimal or basis "
                   "(a corrective filter learned on a basis of functions of the reference)")
    compiled = (*CORE_SOURCES, *fmi_layer(fmi_version))
    headers = header_files(fmi_version)
    options = " ".join(f for f in CFLAGS if f not in ("-shared", "-fPIC", "-Wall", "-Wextra"))

    def render(guid: str) -> tuple[dict[str, str], str, str]:
        files = {n: template_text(n) for n in (*_HEADERS, *compiled, *(FMI2_COMMON[1:] if fmi_version == 2 else ()))}
        files.update(headers)
        files["controller_data.h"] = render_controller_data(session=session, variables=variables,
                                                            model_bytes=model_bytes, model_identifier=name, guid=guid)
        if fmi_version == 2:
            xml = model_description_xml(variables, model_identifier=name, guid=guid, description=description,
                                        source_files=compiled, experiment=experiment)
        else:
            xml = model_description3_xml([*variables, time_variable(len(variables))], model_identifier=name,
                                         guid=guid, description=description, experiment=experiment)
        build = build_description_xml(model_identifier=name, source_files=compiled, compiler_options=options,
                                      libraries=(MATH_LIBRARY, THREAD_LIBRARY))
        return files, xml, build

    files, xml, build = render(PLACEHOLDER_GUID)
    guid = content_guid([xml, build, *(f"{k}\n{files[k]}" for k in sorted(files))])
    files, xml, build = render(guid)
    return ControllerSources(model_identifier=name, fmi_version=fmi_version, guid=guid, files=files, compiled=compiled,
                             model_description=xml, build_description=build, session=session, parameters=params,
                             model_bytes=model_bytes)


def export_native_controller(fmu_path: str | os.PathLike, *, model_file: str | os.PathLike | None = None,
                             parameters: Mapping[str, object] | None = None, fmi_version: int = 2,
                             name: str = DEFAULT_CONTROLLER_NAME) -> Path:
    """Build the native controller FMU at `fmu_path` and its reference run beside it; returns the FMU's path.

    Nothing is written when any step fails (the FMU and the CSV files are written atomically, the
    FMU last but for its reference files).

    Raises
    ------
    NativeBuildError
        No C compiler (checked first), an unsupported platform, a failed compile, or a session the
        C cannot realise; and the errors of :func:`generate_controller_sources`.
    """
    compiler = find_c_compiler()
    fmu_path = Path(fmu_path)
    if fmu_path.suffix.lower() != ".fmu":
        raise NativeBuildError(f"output {str(fmu_path)!r} must end in .fmu")
    gen = generate_controller_sources(model_file=model_file, parameters=parameters, fmi_version=fmi_version,
                                      name=name)
    binary_name = _binary(name, fmi_version)
    with tempfile.TemporaryDirectory(prefix="ffc-native-ctl-") as tmp:
        src = Path(tmp) / "sources"
        src.mkdir()
        for fname, text in gen.files.items():
            (src / fname).write_text(text, encoding="utf-8")
        result = compile_shared(src, gen.compiled, Path(tmp) / Path(binary_name).name, compiler=compiler, libs=_LINK)
        binary = result.output.read_bytes()
    members = {
        "modelDescription.xml": gen.model_description.encode("utf-8"),
        binary_name: binary,
        **{f"sources/{k}": v.encode("utf-8") for k, v in sorted(gen.files.items())},
        "sources/buildDescription.xml": gen.build_description.encode("utf-8"),
        "resources/model.json": gen.model_bytes,
        "documentation/index.html": _documentation(gen).encode("utf-8"),
    }
    data = deterministic_zip(members, executable={binary_name})
    reference = _reference(gen)
    write_bytes_atomic(fmu_path, data)
    stem = fmu_path.with_suffix("")
    write_columns(f"{stem}_in.csv", *reference[0])
    write_columns(f"{stem}_ref.csv", *reference[1])
    write_text_atomic(f"{stem}_ref.opt", reference[2])
    return fmu_path


def build_native_controllers(out_dir: str | os.PathLike, *, model_file: str | os.PathLike | None = None,
                             parameters: Mapping[str, object] | None = None,
                             name: str = DEFAULT_CONTROLLER_NAME) -> list[Path]:
    """``out_dir/<name>.fmu`` (FMI 2.0) and ``out_dir/<name>_fmi3.fmu`` (FMI 3.0); what ``ffc build-fmus --native``
    calls."""
    out = Path(out_dir)
    return [export_native_controller(out / fmu_file_name(name, v), model_file=model_file,
                                     parameters=parameters, fmi_version=v, name=name) for v in (2, 3)]


# --------------------------------------------------------------------------- helpers


def _check_trial_length(params: Mapping[str, object]) -> None:
    """Refuse, before any design is computed, a trial whose tail alone is longer than the C holds."""
    period = float(params["sample_period_s"])
    if not (period > 0 and np.isfinite(period)):
        raise NativeBuildError(f"sample_period_s = {period!r} must be a positive number of seconds")
    tail = float(params["tail_s"]) / period
    if tail > MAX_SAMPLES:
        raise NativeBuildError(f"the native controller cannot realise a trial of more than {tail:.0f} samples "
                               f"(tail_s = {params['tail_s']!r} s at sample_period_s = {period!r} s); at most "
                               f"{MAX_SAMPLES}: shorten tail_s or lower the sample rate")


def _reference(gen: ControllerSources):
    """The reference run: the built-in stage's position for the initial command, and what the controller outputs.

    For a model the built-in stage cannot carry (a static gain, a delay), the plant of the reference
    run is the discrete model itself.

    Rows at t_k = k h, k = 0 .. N (a whole trial: N steps, the last one ends it). At t_k the
    controller outputs the command for sample k (held at the last sample after the trial), the error
    recorded at sample k - 1 and the running maximum of its magnitude.
    """
    s = gen.session
    n, h = s.samples, float(gen.parameters["sample_period_s"])
    cont = ContinuousModel.from_data(s.config.model)
    if cont.order == 0 or cont.delay_s:  # a static gain or a delayed model: no friction stage, the model itself
        y = s.dmodel.simulate(s.command)
    else:
        y = PhysicalPlant(cont, REFERENCE_PLANT).simulate(s.command, s.dt).position
    t = np.arange(n + 1) * h
    position = np.concatenate([y, y[-1:]])
    command = np.concatenate([s.command, s.command[-1:]])
    err = y - s.reference
    recorded = np.concatenate([[0.0], err])
    inputs = (["time", CONTROLLER_INPUT], [t, position])
    outputs = (["time", CONTROLLER_OUTPUT, CONTROLLER_ERROR, "max_abs_error_m"],
               [t, command, recorded, np.maximum.accumulate(np.abs(recorded))])
    opt = f"StartTime,{0.0!r}\nStopTime,{n * h!r}\nStepSize,{h!r}\nRelTol,{1e-6!r}\n"
    return inputs, outputs, opt


def _documentation(gen: ControllerSources) -> str:
    c = gen.session.config
    rows = "\n".join(f"<tr><td>{html.escape(k)}</td><td>{html.escape(repr(v))}</td></tr>"
                     for k, v in gen.parameters.items())
    version = "2.0" if gen.fmi_version == 2 else "3.0"
    return f"""<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>{gen.model_identifier}</title></head><body>
<h1>{gen.model_identifier} (FMI {version} co-simulation)</h1>
<p>ffcore's feedforward and iterative learning controller (Wen and Potsaid, "An Experimental Study of a High
Performance Motion Control System": Section II feedforward, Section III Algorithm 1) as C, with no Python at run
time. One co-simulation run is one trial of {gen.session.samples} samples at {c.sample_rate_hz:g} Hz: step the FMU
at <code>sample_period_s</code> from t = 0; input <code>position_m</code>, output <code>command_m</code>.
After the trial's last sample the command is updated by <code>update_law</code> (<code>gradient</code>:
du = -alpha G* (y - y*); <code>norm-optimal</code>: du = argmin ||e + G du||^2 + w ||du||^2 by LSQR;
<code>basis</code>: u = u* + Phi theta, theta by least squares through the model or instrumental variables, on the
families of <code>basis</code>)
and written to <code>learning_state_file</code> (ffcore.learning/1 JSON, written atomically), from
which the next run continues. The file is the Python controller's (ILCController.fmu): a campaign may switch
between the two.</p>
<p><b>Baked.</b> Model <b>{html.escape(c.model.name)}</b> (resources/model.json), the move, the initial design
<b>{html.escape(c.initial)}</b> and the reference were computed when this FMU was generated; those parameters
accept only their start values. To change them, regenerate:
<code>ffc export-fmu --controller --model MODEL.json --length 0.0002 --a-max 200 --out X.fmu</code>.</p>
<p><b>Embedded use.</b> fmi2DoStep / fmi3DoStep allocate no memory and touch no file, except the trial's last
step (learning update, state file). Memory is allocated at instantiation and when an FMU state is taken.</p>
<p><b>Building elsewhere.</b> Compile the .c files that <code>sources/buildDescription.xml</code> lists with a C99
compiler, without fused multiply-add (gcc/clang: <code>-O2 -ffp-contract=off</code>), as a shared library named
{gen.model_identifier}. The official FMI headers are in <code>sources/</code> (2-Clause BSD, Modelica
Association).</p>
<h2>Generated with</h2>
<table>{rows}</table>
<p>GUID {gen.guid}</p>
</body></html>
"""
