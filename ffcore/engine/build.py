"""Compile the plant engine once on this machine, cache it, and load it.

The library is built at first use with the native FMU's compiler lookup
(:func:`ffcore.ccompiler.find_c_compiler`: ``$CC``, ``cc``, ``gcc``) into the cache
folder ``$FFCORE_CACHE_DIR``, else ``$XDG_CACHE_HOME/ffcore``, else
``~/.cache/ffcore``, under a name keyed by a hash of the sources (the static C
files and the generated ``plant_physics.h``), the compiler (its command, and the
size and time stamp of its executable) and the flags. A new ffcore, a changed
law or another compiler therefore builds a new library beside the old ones.

The compiler writes into a temporary file in the cache folder, which is renamed
onto the final name only when the compile succeeded: no half-built library is
ever left there, and two processes compiling at once each rename a complete
file (the second replaces the first with identical content).

:func:`cached_library` is that cache for any C source (ffc's co-simulation loop uses it too).

``FFCORE_ENGINE`` chooses: ``auto`` (default: compiled, else pure Python with one
warning saying why and how to get a compiler), ``c`` (compiled or an error),
``python`` (pure Python, no compiler looked for).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import sys
import tempfile
import threading
import warnings
from pathlib import Path

from ..ccompiler import CFLAGS, LIBS, compile_shared, find_c_compiler
from ..errors import CompilerError, EngineWarning
from .binding import declare
from .cgen import ENGINE_SOURCE, engine_sources

__all__ = ["ENGINE_ENV", "CACHE_ENV", "DEFINES", "cache_dir", "library_path", "cached_library", "build_library",
           "load_engine", "engine_choice"]

ENGINE_ENV = "FFCORE_ENGINE"
CACHE_ENV = "FFCORE_CACHE_DIR"
#: preprocessor macros of the in-process library (exports the PLANT_API functions)
DEFINES = ("PLANT_SHARED_LIBRARY",)

_lock = threading.Lock()
_loaded: dict[str, object] = {}   # "lib" -> CDLL, or "error" -> the reason the compiled engine is unavailable
_warned = False


def cache_dir() -> Path:
    """Where compiled engines are kept."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "ffcore"


def _suffix() -> str:
    return {"win32": ".dll", "darwin": ".dylib"}.get(sys.platform, ".so")


def _compiler_identity(cc: list[str]) -> str:
    real = os.path.realpath(cc[0])
    try:
        st = os.stat(real)
        return f"{cc!r} {real} {st.st_size} {st.st_mtime_ns}"
    except OSError:
        return f"{cc!r} {real}"


def library_path(cc: list[str], sources: dict[str, str], folder: Path | None = None, *, stem: str = "plant_engine",
                 defines: tuple[str, ...] = DEFINES) -> Path:
    """The cached library's path for this compiler, these sources and macros (`stem` names it)."""
    h = hashlib.sha256()
    for part in (_compiler_identity(cc), " ".join((*CFLAGS, *defines, *LIBS)), platform.machine(), sys.platform,
                 *(f"{name}\n{sources[name]}" for name in sorted(sources))):
        h.update(part.encode("utf-8"))
        h.update(b"\0")
    return (folder or cache_dir()) / f"{stem}-{h.hexdigest()[:20]}{_suffix()}"


def cached_library(stem: str, sources: dict[str, str], main: tuple[str, ...], *, defines: tuple[str, ...] = (),
                   label: str, folder: Path | None = None) -> Path:
    """A shared library compiled from `sources` (file name -> text; `main` the files given to the
    compiler, the others headers) into the cache folder, or the one already there.

    Keyed as :func:`library_path` says; the compile goes to a temporary file in the cache folder that
    is renamed onto the final name only when it succeeded. `label` names what is compiled in messages.

    Raises
    ------
    CompilerError
        No compiler, a failed compile (the message starts with the compiler's first error), or a
        cache folder that cannot be written.
    """
    cc = find_c_compiler()
    target = library_path(cc, sources, folder, stem=stem, defines=defines)
    if target.is_file():
        return target
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, partial = tempfile.mkstemp(dir=target.parent, prefix=f".{target.stem}-", suffix=".partial")
        os.close(fd)
    except OSError as exc:
        raise CompilerError(f"ffcore's cache folder {str(target.parent)!r} cannot be written for {label} "
                            f"({exc.strerror}); set {CACHE_ENV} to a writable folder") from None
    try:
        with tempfile.TemporaryDirectory(prefix=f"ffcore-{stem}-") as src:
            for name, text in sources.items():
                Path(src, name).write_text(text, encoding="utf-8")
            compile_shared(src, list(main), partial, compiler=cc, defines=defines, label=label)
        os.chmod(partial, 0o755)
        os.replace(partial, target)
    finally:
        if os.path.exists(partial):
            os.unlink(partial)
    return target


def build_library(*, folder: Path | None = None) -> Path:
    """The compiled engine's path, compiling it first if the cache does not hold it.

    Raises
    ------
    CompilerError
        No compiler, a failed compile (the message starts with the compiler's first error), or a
        cache folder that cannot be written.
    """
    return cached_library("plant_engine", engine_sources(), (ENGINE_SOURCE,), defines=DEFINES,
                          label="ffcore's plant engine", folder=folder)


def engine_choice() -> str:
    """The value of FFCORE_ENGINE: "auto", "c" or "python"."""
    choice = os.environ.get(ENGINE_ENV, "auto").strip().lower() or "auto"
    if choice not in ("auto", "c", "python"):
        raise CompilerError(f"{ENGINE_ENV}={os.environ[ENGINE_ENV]!r} is unknown; expected auto, c or python")
    return choice


def load_engine(choice: str | None = None):
    """The compiled engine (a declared :class:`ctypes.CDLL`), or None for the pure-Python plant.

    `choice` overrides FFCORE_ENGINE ("auto", "c" or "python").

    Built or loaded once per process. With FFCORE_ENGINE=auto a failure warns once
    (:class:`~ffcore.errors.EngineWarning`) and returns None; with FFCORE_ENGINE=c it raises.

    Raises
    ------
    CompilerError
        FFCORE_ENGINE=c and the engine cannot be built or loaded, or FFCORE_ENGINE is unknown.
    """
    global _warned
    choice = engine_choice() if choice is None else choice
    if choice == "python":
        return None
    with _lock:
        if not _loaded:
            try:
                path = build_library()
                try:
                    _loaded["lib"] = declare(ctypes.CDLL(str(path)))
                except OSError as exc:
                    raise CompilerError(f"the compiled plant engine {str(path)!r} cannot be loaded: {exc}") from None
            except CompilerError as exc:
                _loaded["error"] = exc
        error = _loaded.get("error")
        if error is None:
            return _loaded["lib"]
        if choice == "c":
            raise CompilerError(f"{ENGINE_ENV}=c: {error}")
        if not _warned:
            _warned = True
            first = str(error).splitlines()[0]
            warnings.warn(f"ffcore: the compiled plant engine is not available ({first}); the plant runs in pure "
                          f"Python, with the same numbers but about 100 times slower. Set {ENGINE_ENV}=python to "
                          "choose that without this warning.", EngineWarning, stacklevel=3)
        return None


def _reset_for_tests() -> None:
    """Forget the loaded library and the warning (tests that change the environment)."""
    global _warned
    with _lock:
        _loaded.clear()
        _warned = False
