"""Native (C-source) FMI 2.0 co-simulation FMU of ffcore's built-in physical stage.

The pythonfmu plant FMU runs only inside a host that already has Python with
numpy and scipy. This package writes the stage plant as C (the same method,
parameters and order of operations as :class:`ffcore.plant.PhysicalPlant`),
wraps it in the FMI 2.0 co-simulation API (the official FMI headers from the
fmpy wheel, :mod:`ffc.native.fmi_headers`), compiles it with the machine's C compiler and packs it,
sources included, so that any FMI tool can load it with no Python at all.

Edge code: imports ffcore, never fmpy or pythonfmu.

The same package builds the feedforward + ILC controller as C (:mod:`ffc.native.controller`,
FMI 2.0 and 3.0): the session is computed in Python when the FMU is generated and the learning
update runs in C at the end of every trial.

Entry points: :func:`build_native_plant` and :func:`build_native_controllers` (``build_fmus.py
--native``), :func:`export_native_plant` and :func:`export_native_controller` (``ffc export-fmu``,
``ffc export-fmu --controller``), :func:`generate_native_sources`, :func:`generate_controller_sources`.
"""

from importlib import import_module

#: public name -> the submodule that defines it, loaded on first use (PEP 562): the master's C loops
#: (ffc.cosim.native_loop) need only .compiler and .fmi_headers, not the controller's session and
#: design modules that .controller imports
_EXPORTS = {
    "DEFAULT_NAME": "build", "NativeSources": "build", "build_native_plant": "build", "export_native_plant": "build",
    "generate_native_sources": "build", "reference_command": "build", "find_c_compiler": "compiler",
    "DEFAULT_CONTROLLER_NAME": "controller", "build_native_controllers": "controller",
    "export_native_controller": "controller", "generate_controller_sources": "controller",
    "NativeBuildError": "errors", "native_measure": "noise", "native_noise": "noise",
}

__all__ = ["DEFAULT_NAME", "NativeSources", "NativeBuildError", "build_native_plant", "export_native_plant",
           "generate_native_sources", "find_c_compiler", "native_noise", "native_measure", "reference_command",
           "DEFAULT_CONTROLLER_NAME", "build_native_controllers", "export_native_controller",
           "generate_controller_sources"]


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'ffc.native' has no attribute {name!r}")
    value = getattr(import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
