"""The native FMU's C compiler: :mod:`ffcore.ccompiler`'s lookup and build, raising NativeBuildError.

The lookup (``$CC``, ``cc``, ``gcc``) and the flags live in ffcore, which compiles
the plant engine with them; here they get the FMU's words and error type, and
the FMI platform folder of the binary.
"""

from __future__ import annotations

import os
import platform
from typing import Sequence

from ffcore import ccompiler
from ffcore.ccompiler import CFLAGS, LIBS, CompileResult
from ffcore.errors import CompilerError

from .errors import NativeBuildError

__all__ = ["CFLAGS", "LIBS", "find_c_compiler", "platform_binary", "compile_shared", "CompileResult"]


def find_c_compiler() -> list[str]:
    """The C compiler command as an argument list ($CC, else cc, else gcc).

    Raises
    ------
    NativeBuildError
        None of them is found; the message says what was looked for.
    """
    try:
        return ccompiler.find_c_compiler()
    except CompilerError as exc:
        raise NativeBuildError(f"{exc}: the native FMU is compiled on this machine; the pythonfmu FMUs need no "
                               "compiler") from None


def compile_shared(source_dir: str | os.PathLike, sources: Sequence[str], output: str | os.PathLike, *,
                   compiler: Sequence[str] | None = None, timeout_s: float = 120.0,
                   include_dirs: Sequence[str | os.PathLike] = (), libs: Sequence[str] = (),
                   defines: Sequence[str] = ()) -> CompileResult:
    """:func:`ffcore.ccompiler.compile_shared` for an FMU (NativeBuildError on failure).

    `include_dirs` are added with ``-I``, `libs` (``-lNAME`` words) after :data:`LIBS`.
    """
    cc = list(compiler) if compiler else find_c_compiler()
    try:
        return ccompiler.compile_shared(source_dir, sources, output, compiler=cc, timeout_s=timeout_s,
                                        include_dirs=include_dirs, libs=libs, defines=defines,
                                        label="the native FMU")
    except CompilerError as exc:
        raise NativeBuildError(str(exc)) from None


def platform_binary(model_identifier: str) -> str:
    """Path of the shared library inside the FMU for this machine, e.g. ``binaries/linux64/X.so``."""
    system, machine = platform.system(), platform.machine().lower()
    if machine in ("x86_64", "amd64"):
        folder = {"Linux": ("linux64", ".so"), "Darwin": ("darwin64", ".dylib"), "Windows": ("win64", ".dll")}.get(system)
        if folder:
            return f"binaries/{folder[0]}/{model_identifier}{folder[1]}"
    if system == "Darwin" and machine == "arm64":
        return f"binaries/darwin64/{model_identifier}.dylib"
    raise NativeBuildError(
        f"no FMI 2.0 platform name for {system} on {machine}; FMI 2.0 defines linux64, darwin64 and win64 "
        "(compile the FMU's sources/ on such a machine)")
