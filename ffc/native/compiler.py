"""Find the machine's C compiler and build the FMU's shared library with it.

The compiler is ``$CC`` when set, else ``cc``, else ``gcc`` (found with
:func:`shutil.which`). Flags: ``-shared -fPIC -O2 -std=c99 -ffp-contract=off
-fvisibility=hidden`` and ``-lm``. ``-ffp-contract=off`` forbids fused
multiply-adds, which some targets (aarch64, or x86-64 with -march=native)
would otherwise use and which change rounding; the plant then does the same
operations as ffcore.plant in the same order.
"""

from __future__ import annotations

import os
import platform
import shlex
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from .errors import NativeBuildError

__all__ = ["CFLAGS", "LIBS", "find_c_compiler", "platform_binary", "compile_shared", "CompileResult"]

CFLAGS = ("-shared", "-fPIC", "-O2", "-std=c99", "-ffp-contract=off", "-fvisibility=hidden", "-Wall", "-Wextra")
LIBS = ("-lm",)


def find_c_compiler() -> list[str]:
    """The C compiler command as an argument list ($CC, else cc, else gcc).

    Raises
    ------
    NativeBuildError
        None of them is found; the message says what was looked for.
    """
    cc_env = os.environ.get("CC", "").strip()
    tried = []
    if cc_env:
        words = shlex.split(cc_env)
        if shutil.which(words[0]):
            return [shutil.which(words[0]), *words[1:]]
        tried.append(f"$CC={cc_env!r}")
    for name in ("cc", "gcc"):
        path = shutil.which(name)
        if path:
            return [path]
        tried.append(name)
    raise NativeBuildError(
        "no C compiler found (looked for " + ", ".join(tried) + " on PATH): the native FMU is compiled on this "
        "machine. Install one (for example: apt-get install gcc) or set CC; the pythonfmu FMUs need no compiler")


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


@dataclass(frozen=True)
class CompileResult:
    """What the compiler was asked and what it said."""

    command: tuple[str, ...]
    output: Path
    diagnostics: str  # the compiler's stderr (warnings); empty when clean


def compile_shared(source_dir: str | os.PathLike, sources: Sequence[str], output: str | os.PathLike, *,
                   compiler: Sequence[str] | None = None, timeout_s: float = 120.0,
                   include_dirs: Sequence[str | os.PathLike] = (), libs: Sequence[str] = ()) -> CompileResult:
    """Compile `sources` (names relative to `source_dir`) into the shared library `output`.

    `include_dirs` are added with ``-I``, `libs` (``-lNAME`` words) after :data:`LIBS`.

    The compiler runs in `source_dir` with relative file names, so no build
    path ends up in the binary.

    Raises
    ------
    NativeBuildError
        No compiler, or the compile failed (the message carries the compiler's output).
    """
    cc = list(compiler) if compiler else find_c_compiler()
    output = Path(output).resolve()
    output.parent.mkdir(parents=True, exist_ok=True)
    cmd = (*cc, *CFLAGS, *(f"-I{d}" for d in include_dirs), "-o", str(output), *sources, *LIBS, *libs)
    try:
        proc = subprocess.run(cmd, cwd=source_dir, capture_output=True, text=True, timeout=timeout_s)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise NativeBuildError(f"the C compiler could not run: {' '.join(cmd)}: {exc}") from exc
    if proc.returncode != 0:
        raise NativeBuildError(f"compiling the native FMU failed (exit status {proc.returncode}):\n"
                               f"  {' '.join(cmd)}\n{proc.stderr.strip()}")
    return CompileResult(command=tuple(cmd), output=output, diagnostics=proc.stderr.strip())
