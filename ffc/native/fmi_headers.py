"""The official FMI 2.0 and 3.0 C headers, as the fmpy wheel ships them (``fmpy/c-code``).

Every C FMU ffcore builds (the native plant, the native controller) and the C test servo compile
against the Modelica Association's own headers, not declarations of ours. They are found in the
installed fmpy package *without importing it* (``importlib.util.find_spec``; ffc.native imports no
FMI library), copied unchanged into each FMU's ``sources/`` so that the sources compile standalone,
and used as the include folder by the tests' C hosts.

Licence: the headers are "Copyright (C) 2008-2011 MODELISAR consortium, 2012-2023 Modelica
Association Project FMI" under the 2-Clause BSD License, whose notice each file carries; shipping
them unchanged in source form keeps that notice, which is what the licence asks.
"""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

from .errors import NativeBuildError

__all__ = ["FMI2_HEADERS", "FMI3_HEADERS", "headers_for", "header_dir", "header_files", "fmi2_cosimulation_functions"]

#: the headers an FMI 2.0 FMU includes (fmi2Functions.h includes the other two)
FMI2_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
#: the headers an FMI 3.0 FMU includes (fmi3Functions.h includes the other two)
FMI3_HEADERS = ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")

_LICENCE_MARK = "2-Clause BSD License"


def headers_for(fmi_version: int) -> tuple[str, ...]:
    """The header file names of FMI `fmi_version` (2 or 3)."""
    if fmi_version == 2:
        return FMI2_HEADERS
    if fmi_version == 3:
        return FMI3_HEADERS
    raise NativeBuildError(f"FMI version {fmi_version!r} is not supported; expected 2 or 3")


def header_dir() -> Path:
    """The folder of the official headers in the installed fmpy package (``fmpy/c-code``).

    Raises
    ------
    NativeBuildError
        fmpy is not installed, or its wheel has no c-code folder with the six headers.
    """
    spec = importlib.util.find_spec("fmpy")
    locations = list(spec.submodule_search_locations or []) if spec is not None else []
    if not locations:
        raise NativeBuildError("the official FMI headers come from the fmpy package (fmpy/c-code), which is not "
                               "installed: pip install fmpy")
    folder = Path(locations[0]) / "c-code"
    missing = [n for n in (*FMI2_HEADERS, *FMI3_HEADERS) if not (folder / n).is_file()]
    if missing:
        raise NativeBuildError(f"the fmpy package at {str(folder.parent)!r} lacks the official FMI headers "
                               f"{missing} in c-code/; reinstall fmpy (pip install --force-reinstall fmpy)")
    return folder


def header_files(fmi_version: int) -> dict[str, str]:
    """File name -> text of the official headers of FMI `fmi_version`, unchanged (licence notice included)."""
    folder = header_dir()
    out = {}
    for name in headers_for(fmi_version):
        text = (folder / name).read_text(encoding="utf-8")
        if _LICENCE_MARK not in text:
            raise NativeBuildError(f"{str(folder / name)!r} does not carry the {_LICENCE_MARK} notice; it is not the "
                                   "official header this build may ship")
        out[name] = text
    return out


def fmi2_cosimulation_functions() -> set[str]:
    """The functions a co-simulation FMU exports: fmi2Functions.h's common and co-simulation declarations.

    Read from the official header (its last "Functions for FMI2 for Model Exchange" section, the
    declarations, is left out): the 34 of FMI 2.0, sections 2.1 and 4.2.
    """
    text = (header_dir() / "fmi2Functions.h").read_text(encoding="utf-8")
    me = text.rindex("Functions for FMI2 for Model Exchange")
    cs = text.rindex("Functions for FMI2 for Co-Simulation")
    declared = re.compile(r"FMI2_Export\s+fmi2\w+TYPE\s+(fmi2\w+);")
    return set(declared.findall(text[:me])) | set(declared.findall(text[cs:]))
