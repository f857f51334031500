"""Where library classes come from: the library path, the libraries on it, their versions.

A Modelica tool finds a top-level library ``Name`` in the directories of its
library path (``MODELICAPATH``), as ``DIR/Name/package.mo``, ``DIR/Name.mo``,
or with a version in the name (``DIR/Name 4.1.0/package.mo``). The path here
is the directories given with ``--library`` (first, in the order given), then
the entries of the environment variable ``MODELICAPATH`` (separated by
:data:`os.pathsep`). A ``--library`` directory may also be a library's own
folder (``.../msl/4.1.0/Modelica``): its parent is then searched.

:func:`needed_libraries` lists the top-level names a file refers to without
defining them (``Modelica`` for ``Modelica.Blocks.Continuous.PI``);
:func:`check_uses` compares the file's ``annotation(uses(Name(version =
"...")))`` with the version the library on the path declares, accepting the
versions the library's ``conversion(noneFromVersion = ...)`` names (MSL 4.1.0
reads 4.0.0 models unchanged), as the Modelica specification (section 18.8)
describes.
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass
from pathlib import Path

from . import syntax as S
from .errors import ClassNotFoundError, LibraryVersionError, ModelicaError, where
from .parse import parse_file

__all__ = ["Library", "LibraryPath", "library_path", "needed_libraries", "check_uses", "BUILTIN_NAMES"]

#: names every Modelica tool knows without a library
BUILTIN_NAMES = frozenset({"Real", "Integer", "Boolean", "String", "StateSelect", "AssertionLevel", "ExternalObject",
                           "Clock", "time", "der", "connect", "size", "fill", "zeros", "ones", "pre", "edge",
                           "change", "delay", "sample", "initial", "terminal", "noEvent", "smooth", "homotopy",
                           "assert", "terminate", "reinit", "cardinality", "inStream", "actualStream", "semiLinear",
                           "spatialDistribution", "getInstanceName", "enumeration"})


@dataclass(frozen=True)
class Library:
    """A top-level library found on the path.

    Attributes
    ----------
    name : str
        Its top-level class name (``Modelica``).
    path : Path
        Its folder (holding ``package.mo``) or its single ``.mo`` file.
    root : Path
        The library-path directory it was found in (what a compiler is given).
    version : str or None
        The ``version`` annotation of its top-level class (None if it has none).
    none_from : tuple of str
        Versions it reads without conversion (``conversion(noneFromVersion = ...)``).
    converts_from : tuple of str
        Versions it reads only through a conversion script (``conversion(from(version = ...))``).
    """

    name: str
    path: Path
    root: Path
    version: str | None
    none_from: tuple[str, ...] = ()
    converts_from: tuple[str, ...] = ()

    def accepts(self, version: str) -> bool:
        """Whether a model written for `version` uses this library unchanged."""
        return self.version is None or version == self.version or version in self.none_from

    def describe(self) -> str:
        return f"{self.name} {self.version or '(no version annotation)'} at {self.path}"


@dataclass(frozen=True)
class LibraryPath:
    """The directories searched for libraries, in order, each with where it came from."""

    roots: tuple[Path, ...]
    origins: tuple[str, ...]

    @property
    def empty(self) -> bool:
        return not self.roots

    def find(self, name: str, version: str | None = None) -> Library | None:
        """The first library `name` on the path (with several versioned copies in one directory: `version`'s)."""
        for root in self.roots:
            lib = _find_in(root, name, version)
            if lib is not None:
                return lib
        return None

    def describe(self) -> str:
        """What was searched, for messages."""
        if not self.roots:
            return "no library path was given (neither --library DIR nor the environment variable MODELICAPATH)"
        return "searched " + ", ".join(f"{r} ({o})" for r, o in zip(self.roots, self.origins))


def library_path(dirs=(), *, environ=None) -> LibraryPath:
    """The library path: the ``--library`` directories `dirs`, then ``MODELICAPATH`` from `environ`.

    Raises
    ------
    ModelicaError
        A ``--library`` directory does not exist.
    """
    environ = os.environ if environ is None else environ
    roots: list[Path] = []
    origins: list[str] = []
    for d in dirs:
        p = Path(d).expanduser()
        if not p.is_dir():
            raise ModelicaError(f"--library {str(d)!r}: not a directory (expected a folder holding Modelica "
                                "libraries, such as the Modelica Standard Library's source folder)")
        if (p / "package.mo").is_file():  # the library's own folder: search its parent
            p = p.parent
        p = p.resolve()
        if p not in roots:
            roots.append(p)
            origins.append("--library")
    for entry in environ.get("MODELICAPATH", "").split(os.pathsep):
        if entry.strip():
            p = Path(entry.strip()).expanduser()
            if p.is_dir() and p.resolve() not in roots:
                roots.append(p.resolve())
                origins.append("MODELICAPATH")
    return LibraryPath(tuple(roots), tuple(origins))


def _find_in(root: Path, name: str, version: str | None) -> Library | None:
    plain = [root / name / "package.mo", root / f"{name}.mo"]
    for p in plain:
        if p.is_file():
            return _library(name, p, root)
    try:
        versioned = sorted(e for e in root.iterdir() if e.name.startswith(name + " "))
    except OSError:
        return None
    candidates = []
    for e in versioned:
        p = e / "package.mo" if e.is_dir() else e
        if p.is_file() and p.suffix == ".mo":
            candidates.append(_library(name, p, root))
    if not candidates:
        return None
    return next((c for c in candidates if version is not None and c.version == version), candidates[-1])


def _library(name: str, package_file: Path, root: Path) -> Library:
    st = package_file.stat()
    version, none_from, converts = _version_of(str(package_file), st.st_mtime_ns, st.st_size)
    folder = package_file.parent if package_file.name == "package.mo" else package_file
    return Library(name, folder, root, version, none_from, converts)


@functools.lru_cache(maxsize=32)
def _version_of(package_file: str, _mtime_ns: int, _size: int):
    """(version, noneFromVersion list, from(version) list) of a library's top-level class annotation."""
    try:
        tree = parse_file(package_file)
    except ModelicaError:
        return None, (), ()
    if not tree.classes or tree.classes[0].annotation is None:
        return None, (), ()
    ann = tree.classes[0].annotation
    version = _string_arg(ann, "version")
    none_from: list[str] = []
    converts: list[str] = []
    conv = _sub(ann, "conversion")
    if conv is not None:
        for em in conv.args:
            if em.name == ("noneFromVersion",) and em.mod is not None:
                none_from.extend(_strings(em.mod.value))
            elif em.name == ("from",) and em.mod is not None:
                for sub in em.mod.args:
                    if sub.name == ("version",) and sub.mod is not None:
                        converts.extend(_strings(sub.mod.value))
    return version, tuple(none_from), tuple(converts)


def _sub(mod: S.Modification, name: str) -> S.Modification | None:
    for em in mod.args:
        if em.name == (name,) and em.mod is not None:
            return em.mod
    return None


def _string_arg(mod: S.Modification, name: str) -> str | None:
    sub = _sub(mod, name)
    return sub.value.value if sub is not None and isinstance(sub.value, S.Str) else None


def _strings(expr) -> list[str]:
    if isinstance(expr, S.Str):
        return [expr.value]
    if isinstance(expr, S.ArrayCons):
        return [x.value for x in expr.items if isinstance(x, S.Str)]
    return []


# ------------------------------------------------------------------ what a file needs


def needed_libraries(tree: S.StoredDefinition) -> dict[str, S.Pos]:
    """Top-level names the file's classes refer to as classes without defining them (first place of each).

    Looked at: component types, ``extends``, imports, short class definitions,
    ``uses`` annotations, and dotted names and function calls in expressions
    whose first part is not an element in scope (``Modelica.Constants.pi``).
    """
    defined = {c.name for c in tree.classes}
    if tree.within:
        defined.add(tree.within.split(".")[0])
    out: dict[str, S.Pos] = {}

    def need(name: str, pos: S.Pos, scope: S.ClassDef | None) -> None:
        first = name.lstrip(".").split(".")[0]
        if not first or first in BUILTIN_NAMES or first in defined or first in out:
            return
        if scope is not None and _lexically_defined(first, scope):
            return
        out[first] = pos

    for cls in tree.all_classes():
        for name, pos, scope in _class_references(cls):
            need(name, pos, scope)
    return out


def _class_references(cls: S.ClassDef):
    """(name, place, scope to look it up in) of every name `cls` uses as a class."""
    locals_ = _element_names(cls)
    if cls.short_base and cls.short_base != "enumeration":
        yield cls.short_base, cls.pos, cls.parent
    for el in cls.elements:
        if isinstance(el, S.Component):
            yield el.type_name, el.pos, cls
        elif isinstance(el, S.Extends):
            yield el.name, el.pos, cls
        elif isinstance(el, S.Import):
            yield el.name, el.pos, None
    for node in _expressions(cls):
        if isinstance(node, S.Ref) and len(node.parts) > 1 and node.parts[0][0] not in locals_:
            yield node.dotted, node.pos, cls
        elif isinstance(node, S.Call) and "." in node.func and node.func.split(".")[0] not in locals_:
            yield node.func, node.pos, cls
    if cls.annotation is not None:
        for lib, _version, pos in _uses(cls.annotation):
            yield lib, pos, None


def _element_names(cls: S.ClassDef) -> set[str]:
    names: set[str] = set()
    c: S.ClassDef | None = cls
    while c is not None:
        for el in c.elements:
            if isinstance(el, (S.Component, S.ClassDef)):
                names.add(el.name)
        c = c.parent
    return names


def _lexically_defined(first: str, scope: S.ClassDef) -> bool:
    c: S.ClassDef | None = scope
    while c is not None:
        if c.name == first:
            return True
        for el in c.elements:
            if isinstance(el, S.ClassDef) and el.name == first:
                return True
            if isinstance(el, S.Import) and (el.alias == first or first in el.names
                                             or (not el.alias and not el.names and not el.wildcard
                                                 and el.name.split(".")[-1] == first)):
                return True
        c = c.parent
    return False


def _expressions(cls: S.ClassDef):
    """Every Ref and Call in the class's modifications and equations (not in annotations)."""
    stack: list = []
    for el in cls.elements:
        if isinstance(el, S.Component):
            stack.extend([el.modification, el.condition, *el.subscripts])
        elif isinstance(el, S.Extends):
            stack.append(el.modification)
    stack.extend(cls.equations)
    stack.extend(cls.initial_equations)
    stack.append(cls.short_modification)
    while stack:
        node = stack.pop()
        if node is None or isinstance(node, (str, int, float, bool, S.Pos)):
            continue
        if isinstance(node, (tuple, list)):
            stack.extend(node)
            continue
        if isinstance(node, (S.Ref, S.Call)):
            yield node
        for name in getattr(node, "__dataclass_fields__", {}):
            stack.append(getattr(node, name))


def _uses(ann: S.Modification):
    """(library, version, pos) of ``uses(Lib(version = "..."), ...)`` in a class annotation."""
    uses = _sub(ann, "uses")
    if uses is None:
        return
    for em in uses.args:
        version = _string_arg(em.mod, "version") if em.mod is not None else None
        yield em.name[0], version, em.pos


def check_uses(tree: S.StoredDefinition, path: LibraryPath) -> list[str]:
    """Compare the file's ``uses`` annotations with the libraries on `path`; notes of what was checked.

    Raises
    ------
    LibraryVersionError
        A library's version differs from the one a ``uses`` annotation names
        (and the library does not declare that it reads that version unchanged).
    ClassNotFoundError
        A library named in ``uses`` is not on the path.
    """
    notes = []
    for cls in tree.classes:
        if cls.annotation is None:
            continue
        for lib_name, version, pos in _uses(cls.annotation):
            at = where(tree.filename, pos.line, pos.col)
            lib = path.find(lib_name, version)
            if lib is None:
                raise ClassNotFoundError(f"{at}{cls.name} uses the library {lib_name}"
                                         + (f" {version}" if version else "")
                                         + f", which is not on the library path ({path.describe()})")
            if version is None:
                continue
            if not lib.accepts(version):
                how = (" (it reads that version only through a conversion script)" if version in lib.converts_from
                       else "")
                raise LibraryVersionError(f"{at}{cls.name} uses {lib_name} version {version}, but the library on the "
                                          f"path is version {lib.version} ({lib.path}){how}; give the matching "
                                          "library with --library or MODELICAPATH")
            if version != lib.version:
                notes.append(f"{cls.name} uses {lib_name} {version}; read with {lib.describe()}, which declares "
                             f"that it reads {version} models unchanged")
    return notes
