"""Find the machine's C compiler and build a shared library with it.

One lookup for everything ffcore compiles: the plant engine (:mod:`ffcore.engine.build`,
at first use) and the native FMUs (:mod:`ffc.native`). The compiler is ``$CC`` when
set, else ``cc``, else ``gcc`` (found with :func:`shutil.which`). Flags: ``-shared
-fPIC -O3 -std=c99 -ffp-contract=off -fvisibility=hidden`` and ``-lm``.
``-ffp-contract=off`` forbids fused multiply-adds, which some targets (aarch64, or
x86-64 with -march=native) would otherwise use and which change rounding; the C
plant then does the same operations as ffcore's Python one in the same order.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from .errors import CompilerError

__all__ = ["CFLAGS", "LIBS", "find_c_compiler", "compile_shared", "CompileResult", "first_error"]

CFLAGS = ("-shared", "-fPIC", "-O3", "-std=c99", "-ffp-contract=off", "-fvisibility=hidden", "-Wall", "-Wextra")
LIBS = ("-lm",)


def find_c_compiler() -> list[str]:
    """The C compiler command as an argument list ($CC, else cc, else gcc).

    Raises
    ------
    CompilerError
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
    raise CompilerError("no C compiler found (looked for " + ", ".join(tried) + " on PATH). Install one (for "
                        "example: apt-get install gcc; macOS: xcode-select --install) or set CC")


@dataclass(frozen=True)
class CompileResult:
    """What the compiler was asked and what it said."""

    command: tuple[str, ...]
    output: Path
    diagnostics: str  # the compiler's stderr (warnings); empty when clean


def first_error(text: str) -> str:
    """The compiler's first error line (gcc and clang: ``file:line:col: error: ...``), else its first line."""
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    for ln in lines:
        if re.search(r"\berror\b", ln, re.IGNORECASE):
            return ln
    return lines[0] if lines else "(no output)"


def compile_shared(source_dir: str | os.PathLike, sources: Sequence[str], output: str | os.PathLike, *,
                   compiler: Sequence[str] | None = None, timeout_s: float = 120.0,
                   include_dirs: Sequence[str | os.PathLike] = (), libs: Sequence[str] = (),
                   defines: Sequence[str] = (), label: str = "the C sources") -> CompileResult:
    """Compile `sources` (names relative to `source_dir`) into the shared library `output`.

    The compiler runs in `source_dir` with relative file names, so no build
    path ends up in the binary. `include_dirs` are added with ``-I``, `libs`
    (``-lNAME`` words) after :data:`LIBS`, `defines` are preprocessor macros
    (``NAME`` or ``NAME=VALUE``); `label` names what is compiled in messages.

    Raises
    ------
    CompilerError
        No compiler, or the compile failed (the message starts with the compiler's first error and
        carries its whole output).
    """
    cc = list(compiler) if compiler else find_c_compiler()
    output = Path(output).resolve()
    output.parent.mkdir(parents=True, exist_ok=True)
    cmd = (*cc, *CFLAGS, *(f"-I{d}" for d in include_dirs), *(f"-D{d}" for d in defines), "-o", str(output),
           *sources, *LIBS, *libs)
    try:
        proc = subprocess.run(cmd, cwd=source_dir, capture_output=True, text=True, timeout=timeout_s)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise CompilerError(f"the C compiler could not run: {' '.join(cmd)}: {exc}") from exc
    if proc.returncode != 0:
        out = (proc.stderr.strip() or proc.stdout.strip())
        raise CompilerError(f"compiling {label} failed (exit status {proc.returncode}): {first_error(out)}\n"
                            f"  {' '.join(cmd)}\n{out}")
    return CompileResult(command=tuple(cmd), output=output, diagnostics=proc.stderr.strip())
