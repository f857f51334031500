"""Native (C-source) FMI 2.0 co-simulation FMU of ffcore's built-in physical stage.

The pythonfmu plant FMU runs only inside a host that already has Python with
numpy and scipy. This package writes the stage plant as C (the same method,
parameters and order of operations as :class:`ffcore.plant.PhysicalPlant`),
wraps it in the FMI 2.0 co-simulation API (the official FMI headers from the
fmpy wheel, :mod:`ffc.native.fmi_headers`), compiles it with the machine's C compiler and packs it,
sources included, so that any FMI tool can load it with no Python at all.

Edge code: imports ffcore, never fmpy or pythonfmu.

Entry points: :func:`build_native_plant` (``build_fmus.py --native``),
:func:`export_native_plant` (``ffc export-fmu``), :func:`generate_native_sources`.
"""

from .build import (
    DEFAULT_NAME,
    NativeSources,
    build_native_plant,
    export_native_plant,
    generate_native_sources,
    reference_command,
)
from .compiler import find_c_compiler
from .errors import NativeBuildError
from .noise import native_measure, native_noise

__all__ = ["DEFAULT_NAME", "NativeSources", "NativeBuildError", "build_native_plant", "export_native_plant",
           "generate_native_sources", "find_c_compiler", "native_noise", "native_measure", "reference_command"]
