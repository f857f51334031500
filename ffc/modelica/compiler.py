"""Flatten a model against a real Modelica library with the compiler rumoca.

rumoca (PyPI ``rumoca``, Apache-2.0; the Rust compiler is inside its wheel)
resolves every class of the model in the library, applies modifications,
expands component arrays, ``for`` loops and connections (flow sums, potential
equalities, unconnected flanges), removes disabled conditional components, and
writes the flattened model as data (``Model.to_dict("flat")``): variables with
their bindings and equations as expression trees with source spans. That is
what :mod:`ffc.modelica.flat_ir` reads. Nothing here simulates.

Measured here (``docs/design/modelica.md``): the first compile of a model
that uses the Modelica Standard Library in a fresh process takes about 7-12 s
when rumoca's own cache of parsed library files (``~/.cache/rumoca``) is
warm, about 30 s when it is cold; each further compile 4-10 s. So:

* one :class:`rumoca.Session` per library path is kept for the process;
* a flattened model is kept in memory for the process, keyed by the source
  text, the class and the library path;
* and on disk (:func:`cache_dir`), keyed also by the rumoca version and the
  size and modification time of every ``.mo`` file of the library path, so
  that importing the same model again is a file read (about 0.1 s).

The user's text is given to rumoca under one fixed name in a folder that
does not exist: rumoca also reads the ``.mo`` files next to a file it is
given (other versions of the same package there would clash with the
model), and a session keeps every text it was given (so each load replaces
the last one under the same name).
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import os
import re
import time
from dataclasses import dataclass
from pathlib import Path

from ffcore.atomic import write_text_atomic

from .errors import ClassNotFoundError, CompilerError, ModelicaError, StructureError

__all__ = ["FlatIR", "available", "rumoca_version", "compile_flat", "cache_dir", "CACHE_FORMAT"]

#: bumped when what is stored (or how flat_ir reads it) changes
CACHE_FORMAT = 1

_SESSIONS: dict = {}
_MEMO: dict = {}
_MEMO_SIZE = 16


@dataclass(frozen=True)
class FlatIR:
    """A model flattened by rumoca.

    Attributes
    ----------
    class_name : str
        The class compiled (the wrapper's, when `lone_component` is set).
    flat : dict
        rumoca's flat model (``Model.to_dict("flat")``).
    sources : dict
        Source id (as a string) -> [file path, [offset of every line start]],
        for the files the flat model's spans refer to; the user's text is
        under the path `filename` was given as.
    lone_component : tuple or None
        (component, input connector, output connector) when the class declares
        no input or output and its only component's connectors were made the
        model's (``ffc_u``, ``ffc_y`` in the flat model).
    seconds : float
        Wall time of the compile [s] (0 when read from a cache).
    cached : str
        ``""`` (compiled now), ``"memory"`` or ``"disk"``.
    """

    class_name: str
    flat: dict
    sources: dict
    lone_component: tuple | None
    seconds: float
    filename: str
    cached: str = ""


def available() -> bool:
    """Whether rumoca can be imported."""
    return importlib.util.find_spec("rumoca") is not None


def rumoca_version() -> str:
    import rumoca  # noqa: PLC0415 (optional dependency)

    return rumoca.version()


def cache_dir() -> Path:
    """Where flattened models are kept: ``modelica/`` in ffcore's cache folder, ``$FFCORE_CACHE_DIR``, else
    ``$XDG_CACHE_HOME/ffcore``, else ``~/.cache/ffcore``."""
    base = os.environ.get("FFCORE_CACHE_DIR")
    if not base:
        base = os.path.join(os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"),
                            "ffcore")
    return Path(base) / "modelica"


def compile_flat(text: str, *, filename: str, class_name: str, roots: tuple[Path, ...], within: str | None = None,
                 lone_component: str | None = None, progress=None) -> FlatIR:
    """Flatten `class_name` of the Modelica source `text` with rumoca against the libraries in `roots`.

    Parameters
    ----------
    text : str
        The model's source (the whole file).
    filename : str
        Its name, for messages.
    class_name : str
        The full name of the class to flatten (with the ``within`` prefix).
    roots : tuple of Path
        The library path (directories holding top-level libraries).
    within : str, optional
        The file's ``within`` clause (the package its classes belong to).
    lone_component : str, optional
        The class has no input or output and this is its only component: make
        that component's connectors ``u`` and ``y`` (or ``u[1]``, ``y[1]``)
        the model's input and output.
    progress : callable, optional
        Called with a message before a compile (which takes seconds).

    Raises
    ------
    CompilerError
        rumoca is not installed, or cannot compile the model.
    ClassNotFoundError
        A class is not in the file nor in the libraries.
    """
    if not available():
        raise CompilerError(f"{filename}: reading this model needs the Modelica compiler rumoca, which is not "
                            "installed: pip install 'ffcore[modelica]' (or pip install rumoca)")
    key_text = "\0".join([text, filename, class_name, within or "", lone_component or "", *map(str, roots)])
    key = hashlib.sha256(key_text.encode()).hexdigest()
    hit = _MEMO.get(key)
    if hit is not None:
        return FlatIR(hit.class_name, hit.flat, hit.sources, hit.lone_component, 0.0, hit.filename, "memory")
    disk_key = hashlib.sha256((key + rumoca_version() + str(CACHE_FORMAT) + _fingerprint(roots)).encode()).hexdigest()
    result = _read_cache(disk_key, filename)
    if result is None:
        if progress is not None:
            progress(f"compiling {class_name} with rumoca {rumoca_version()} against "
                     f"{', '.join(map(str, roots))} (a few seconds; 30 s the first time)")
        result = _compile(text, filename, class_name, roots, within, lone_component)
        _write_cache(disk_key, result)
    _MEMO[key] = result
    while len(_MEMO) > _MEMO_SIZE:
        _MEMO.pop(next(iter(_MEMO)))
    return result


#: where the user's text is put for rumoca: a folder that does not exist (rumoca reads the siblings of a real
#: file), and always the same name, so that each load replaces the previous text in the session (two texts
#: defining the same class would otherwise clash)
_FAKE_PATH = os.path.join(os.path.sep, "nonexistent-ffc-input", "model.mo")


def _session(roots: tuple[Path, ...]):
    import rumoca  # noqa: PLC0415 (optional dependency)

    s = _SESSIONS.get(roots)
    if s is None:
        s = _SESSIONS[roots] = rumoca.Session(roots=[str(r) for r in roots])
    return s


def _wrapper(class_name: str, component: str, subscript: str) -> str:
    return (f"\nmodel FfcLoneComponentIO \"ffc: the connectors of {component} as the model's input and output\"\n"
            f"  extends {class_name};\n  input Real ffc_u;\n  output Real ffc_y;\nequation\n"
            f"  {component}.u{subscript} = ffc_u;\n  ffc_y = {component}.y{subscript};\nend FfcLoneComponentIO;\n")


def _compile(text, filename, class_name, roots, within, lone_component) -> FlatIR:
    fake = _FAKE_PATH
    session = _session(roots)
    t0 = time.perf_counter()
    if lone_component is None:
        model = _load(session, text, class_name, fake, filename)
        compiled, lone = class_name, None
    else:
        compiled = (within + "." if within else "") + "FfcLoneComponentIO"
        first_error = None
        for sub in ("", "[1]"):   # a SISO block's u, y; a MIMO block's u[1], y[1]
            try:
                model = _load(session, text + _wrapper(class_name, lone_component, sub), compiled, fake, filename)
                break
            except ModelicaError as exc:
                first_error = first_error or exc
        else:
            raise first_error
        lone = (lone_component, f"{lone_component}.u{sub}", f"{lone_component}.y{sub}")
    flat = model.to_dict("flat")
    sources = _sources(model.to_dict("dae")["source_map"]["files"], flat, fake, filename, roots)
    return FlatIR(compiled, flat, sources, lone, time.perf_counter() - t0, filename)


def _load(session, text, class_name, fake, filename):
    import rumoca  # noqa: PLC0415 (optional dependency)

    try:
        return session.loads(text, model=class_name, filename=fake)
    except rumoca.RumocaError as exc:
        raise _translate(str(exc), fake, filename, class_name) from None


_UNRESOLVED = re.compile(r"unresolved (?:type )?reference: '([^']+)'")
_PLACE = re.compile(r"\[([^\[\]]+):(\d+):(\d+)\]")


def _translate(message: str, fake: str, filename: str, class_name: str) -> ModelicaError:
    """rumoca's message as an ffc error (its place moved from the private path to the user's file)."""
    msg = message.replace(fake, filename).strip()
    first = msg.splitlines()[0]
    m = _PLACE.search(first)
    where_ = f"{m.group(1)}:{m.group(2)}:{m.group(3)}: " if m else f"{filename}: "
    text = _PLACE.sub("", first).strip()
    text = re.sub(r"^(todae failed: |typecheck failed: )?\S+ (could not be compiled|failed in \w+): ", "", text)
    u = _UNRESOLVED.search(msg)
    if u is not None:
        return ClassNotFoundError(f"{where_}class {u.group(1)!r} is not defined (rumoca: {text})")
    if "unbalanced model" in text:
        return StructureError(f"{where_}{class_name} is not balanced (rumoca: {text})")
    return CompilerError(f"{where_}rumoca {rumoca_version()} cannot compile {class_name}: {text}")


def _sources(files, flat: dict, fake: str, filename: str, roots) -> dict:
    """Line starts of the files the flat model's spans refer to (library files named relative to their root)."""
    used = set()
    stack = [flat]
    while stack:
        o = stack.pop()
        if isinstance(o, dict):
            src = o.get("source")
            if isinstance(src, int) and "start" in o:
                used.add(src)
            stack.extend(o.values())
        elif isinstance(o, list):
            stack.extend(o)
    out = {}
    for sid, path, text in files:
        if sid in used:
            starts = [0] + [m.end() for m in re.finditer("\n", text)]
            out[str(sid)] = [filename if path == fake else _relative(path, roots), starts]
    return out


def _relative(path: str, roots) -> str:
    for root in roots:
        try:
            return str(Path(path).relative_to(root))
        except ValueError:
            continue
    return path


def _fingerprint(roots: tuple[Path, ...]) -> str:
    h = hashlib.sha256()
    for root in roots:
        for dirpath, dirnames, filenames in os.walk(root):
            dirnames.sort()
            for name in sorted(filenames):
                if name.endswith(".mo"):
                    st = os.stat(os.path.join(dirpath, name))
                    h.update(f"{dirpath}/{name}:{st.st_size}:{st.st_mtime_ns}\n".encode())
    return h.hexdigest()


def _read_cache(disk_key: str, filename: str) -> FlatIR | None:
    d = cache_dir()
    try:
        raw = json.loads((d / f"{disk_key}.json").read_text(encoding="utf-8"))
        sources = {sid: [filename if entry[0] == raw["filename"] else entry[0], entry[1]]
                   for sid, entry in raw["sources"].items()}
        lone = tuple(raw["lone_component"]) if raw["lone_component"] else None
        return FlatIR(raw["class_name"], raw["flat"], sources, lone, 0.0, filename, "disk")
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _write_cache(disk_key: str, result: FlatIR) -> None:
    d = cache_dir()
    payload = {"class_name": result.class_name, "flat": result.flat, "sources": result.sources,
               "lone_component": list(result.lone_component) if result.lone_component else None,
               "filename": result.filename}
    try:
        d.mkdir(parents=True, exist_ok=True)
        write_text_atomic(d / f"{disk_key}.json", json.dumps(payload))
    except OSError:
        pass  # a cache that cannot be written only costs time
