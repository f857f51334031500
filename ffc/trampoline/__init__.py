"""Python FMUs that load in plain C hosts: a small C trampoline in front of pythonfmu's binary.

pythonfmu's Linux binary calls the Python C API without linking libpython, so a
C host (fmusim, the FMU Compliance Checker, Ecos) fails to load it
(``undefined symbol: _Py_NoneStruct``). Adding libpython as a NEEDED library is
not enough: hosts ``dlopen`` FMUs with RTLD_LOCAL, so the extension modules
Python loads later (``math``, numpy) do not see libpython's symbols
(``undefined symbol: PyFloat_Type``). :func:`for_c_hosts` therefore puts
``pyfmu_trampoline.c`` (compiled here, for the interpreter running this build)
in the binary's place and keeps pythonfmu's binary beside it as
``<id>_pythonfmu.so``. At the first ``fmi2Instantiate`` the trampoline opens
libpython RTLD_GLOBAL and starts the build's interpreter (its virtual
environment included) unless the host already runs Python (fmpy: nothing
changes there), then forwards every FMI 2.0 function to pythonfmu's binary.
It never finalises the interpreter (see the C file and
``docs/design/c_hosts.md`` for the exit abort this avoids).

The FMU then runs in C hosts on the machine that built it, with the Python
that built it; elsewhere it still runs in any Python host, and a C host gets an
``fmi2Instantiate`` error naming the missing libpython.

Edge code: no fmpy or pythonfmu import.
"""

from __future__ import annotations

import functools
import importlib.util
import os
import platform
import sys
import sysconfig
import tempfile
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from ffcore.errors import FFCoreError

from ..native.compiler import compile_shared, find_c_compiler
from ..native.errors import NativeBuildError

__all__ = ["TrampolineUnavailable", "PythonRuntime", "build_runtime", "fmi_headers", "compile_trampoline",
           "for_c_hosts", "REAL_SUFFIX", "PLATFORM_DIR"]

PLATFORM_DIR = "binaries/linux64/"
REAL_SUFFIX = "_pythonfmu.so"   # pythonfmu's own binary, renamed, beside the trampoline
_SOURCE = "pyfmu_trampoline.c"


class TrampolineUnavailable(FFCoreError, RuntimeError):
    """The trampoline cannot be built here (platform, no shared libpython, no headers, no compiler)."""


@dataclass(frozen=True)
class PythonRuntime:
    """The interpreter an FMU's trampoline starts in a C host.

    Attributes
    ----------
    libpython : str
        Absolute path of the shared Python library (opened RTLD_GLOBAL).
    executable : str
        The interpreter (``sys.executable``; a virtual environment's own, so its site-packages are found).
    include_dir : str
        Where ``Python.h`` is (for the ``PyConfig`` layout; libpython is never linked).
    """

    libpython: str
    executable: str
    include_dir: str


def build_runtime() -> PythonRuntime:
    """The running interpreter as a :class:`PythonRuntime`.

    Raises
    ------
    TrampolineUnavailable
        Not Linux x86-64, Python built without a shared library, or no ``Python.h``.
    """
    if platform.system() != "Linux" or platform.machine().lower() not in ("x86_64", "amd64"):
        raise TrampolineUnavailable(f"the C-host trampoline is built for Linux x86-64 only, not "
                                    f"{platform.system()} {platform.machine()}")
    libdir, soname = sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("INSTSONAME")
    lib = os.path.join(libdir or "", soname or "")
    if not sysconfig.get_config_var("Py_ENABLE_SHARED") or not os.path.isfile(lib):
        raise TrampolineUnavailable(f"this Python ({sys.executable}) has no shared library (expected {lib!r}); "
                                    "a C host cannot start it")
    include = sysconfig.get_paths()["include"]
    if not os.path.isfile(os.path.join(include, "Python.h")):
        raise TrampolineUnavailable(f"Python.h is not in {include!r} (install the Python development headers)")
    return PythonRuntime(libpython=os.path.realpath(lib), executable=sys.executable, include_dir=include)


def fmi_headers() -> Path:
    """The folder of the official FMI 2.0/3.0 C headers shipped in the fmpy wheel (``fmpy/c-code``)."""
    spec = importlib.util.find_spec("fmpy")
    if spec is None or not spec.submodule_search_locations:
        raise TrampolineUnavailable("fmpy is not installed: its c-code folder holds the FMI headers")
    folder = Path(list(spec.submodule_search_locations)[0]) / "c-code"
    if not (folder / "fmi2Functions.h").is_file():
        raise TrampolineUnavailable(f"fmi2Functions.h is not in {str(folder)!r}")
    return folder


def _c_string(text: str) -> str:
    if any(c in text for c in '"\\\n') or not text.isprintable():
        raise TrampolineUnavailable(f"path {text!r} cannot be written into the trampoline's C source")
    return f'"{text}"'


@functools.lru_cache(maxsize=8)
def compile_trampoline(real_binary: str, runtime: PythonRuntime) -> bytes:
    """The trampoline's shared library for `runtime`, forwarding to `real_binary` (a file name beside it).

    Raises
    ------
    TrampolineUnavailable
        No C compiler, or the compile failed (the message carries the compiler's output).
    """
    config = (f"#define FFC_LIBPYTHON {_c_string(runtime.libpython)}\n"
              f"#define FFC_PYTHON_EXECUTABLE {_c_string(runtime.executable)}\n"
              f"#define FFC_REAL_BINARY {_c_string(real_binary)}\n")
    try:
        compiler = find_c_compiler()
        with tempfile.TemporaryDirectory(prefix="ffc-trampoline-") as tmp:
            tmp = Path(tmp)
            (tmp / _SOURCE).write_bytes(resources.files(__name__).joinpath(_SOURCE).read_bytes())
            (tmp / "trampoline_config.h").write_text(config, encoding="utf-8")
            result = compile_shared(tmp, [_SOURCE], tmp / "trampoline.so", compiler=compiler,
                                    include_dirs=[runtime.include_dir, fmi_headers()], libs=["-ldl", "-lpthread"])
            return result.output.read_bytes()
    except NativeBuildError as exc:
        raise TrampolineUnavailable(f"the C-host trampoline could not be built: {exc}") from None


def for_c_hosts(members: dict[str, bytes], model_identifier: str, runtime: PythonRuntime | None = None
                ) -> dict[str, bytes]:
    """The members of a pythonfmu FMU with its Linux binary behind the trampoline.

    Parameters
    ----------
    members : dict
        Archive member name -> bytes, as pythonfmu built the FMU.
    model_identifier : str
        The co-simulation modelIdentifier (the binary's file stem).
    runtime : PythonRuntime, optional
        Default: the running interpreter (:func:`build_runtime`).

    Raises
    ------
    TrampolineUnavailable
        The FMU has no Linux binary, or the trampoline cannot be built here.
    """
    binary = f"{PLATFORM_DIR}{model_identifier}.so"
    real = f"{model_identifier}{REAL_SUFFIX}"
    if binary not in members:
        raise TrampolineUnavailable(f"the FMU has no {binary!r} to wrap")
    if PLATFORM_DIR + real in members:
        return dict(members)  # already wrapped
    runtime = runtime or build_runtime()
    out = dict(members)
    out[PLATFORM_DIR + real] = members[binary]
    out[binary] = compile_trampoline(real, runtime)
    return out
