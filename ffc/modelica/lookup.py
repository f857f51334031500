"""Class lookup for ffcore's own reader: names in the file, then the MSL interfaces it knows.

:class:`Resolver` finds the class (or built-in type) a name denotes where it
is used: lexically through the enclosing classes and their imports, then the
file's top-level classes, then the ``Modelica`` package of
:mod:`ffc.modelica.msl`. :func:`find_class` and :func:`candidate_classes`
choose the class to import.
"""

from __future__ import annotations

from dataclasses import dataclass

from . import syntax as S
from .errors import ClassNotFoundError, ModelicaError, where
from .msl import REAL_TYPE_PACKAGES, msl_root

__all__ = ["Leaf", "Resolver", "find_class", "candidate_classes", "MSL_FILENAME"]

MSL_FILENAME = "<MSL interfaces>"

_BUILTIN_TYPES = {"Real", "Integer", "Boolean", "String"}


@dataclass(frozen=True)
class Leaf:
    """A built-in type: Real (also every SI unit type), Integer, Boolean, String."""

    kind: str
    prefixes: frozenset = frozenset()
    subscripts: tuple = ()
    mods: dict | None = None  # from short class definitions, lower priority than the declaration


class Resolver:
    """Lexical class lookup in the file, then the MSL interface classes of :mod:`ffc.modelica.msl`.

    `library_note` says, for messages, where a library would have been looked
    for (:meth:`ffc.modelica.library.LibraryPath.describe`).
    """

    def __init__(self, tree: S.StoredDefinition, library_note: str):
        self.tree = tree
        self.msl = msl_root()
        self.library_note = library_note
        self.packages: dict = {}

    def filename_of(self, cls: S.ClassDef) -> str:
        c = cls
        while c.parent is not None:
            c = c.parent
        return MSL_FILENAME if c is self.msl else self.tree.filename

    def resolve(self, name: str, scope: S.ClassDef | None, pos: S.Pos, filename: str):
        """The class (ClassDef) or built-in type (Leaf) that `name` denotes in `scope`."""
        parts = name.lstrip(".").split(".")
        found = None if name.startswith(".") else self.lexical(parts[0], scope)
        if found is None:
            found = self._global(parts[0])
        if found is None:
            raise ClassNotFoundError(f"{where(filename, pos.line, pos.col)}class {name!r} is not defined: not in "
                                     f"this file, and no library {parts[0]!r} is read ({self.library_note})")
        if isinstance(found, str):  # through an import: resolve the target from the top
            return self.resolve(".".join([found] + parts[1:]), None, pos, filename)
        return self._descend(found, parts[1:], name, pos, filename)

    def lexical(self, first: str, scope: S.ClassDef | None):
        """ClassDef, or the qualified name an import maps `first` to, or None."""
        c = scope
        while c is not None:
            if c.name == first and c.parent is None:
                return c
            for el in c.elements:
                if isinstance(el, S.ClassDef) and el.name == first:
                    return el
                if isinstance(el, S.Import):
                    if el.alias == first:
                        return el.name
                    if first in el.names:
                        return el.name + "." + first
                    if not (el.alias or el.names or el.wildcard) and el.name.split(".")[-1] == first:
                        return el.name
            for el in c.elements:
                if isinstance(el, S.Import) and el.wildcard and self._exists(el.name + "." + first):
                    return el.name + "." + first
            c = c.parent
        return None

    def _exists(self, name: str) -> bool:
        try:
            self.resolve(name, None, S.Pos(0, 0), "")
            return True
        except ModelicaError:
            return False

    def _global(self, first: str):
        if first in _BUILTIN_TYPES:
            return Leaf(first)
        for c in self.tree.classes:
            if c.name == first:
                return c
        return self.msl if first == "Modelica" else None

    def _descend(self, found, rest: list[str], name: str, pos: S.Pos, filename: str):
        cur = found
        for i, part in enumerate(rest):
            if isinstance(cur, Leaf):
                raise ClassNotFoundError(f"{where(filename, pos.line, pos.col)}class {name!r}: {rest[i - 1]!r} "
                                         "is a built-in type")
            full = ".".join([cur.full_name] + rest[i:])
            if any(full.startswith(p) for p in REAL_TYPE_PACKAGES):
                return Leaf("Real")
            sub = next((c for c in cur.classes() if c.name == part), None)
            if sub is None and self.filename_of(cur) == MSL_FILENAME:
                raise ClassNotFoundError(
                    f"{where(filename, pos.line, pos.col)}class {name!r} is not defined here: it is a class of the "
                    "Modelica Standard Library, and without the library ffcore knows only its interfaces "
                    f"(connectors, partial blocks, icons, units, constants); {self.library_note}. Give the "
                    "library with --library DIR or MODELICAPATH")
            if sub is None:
                raise ClassNotFoundError(f"{where(filename, pos.line, pos.col)}class {name!r} is not defined: "
                                         f"{cur.full_name} has no class {part!r}")
            cur = sub
        return cur


def find_class(tree: S.StoredDefinition, name: str | None) -> S.ClassDef:
    """The class `name` (dotted from the top of the file, or relative to a top package) or the only candidate."""
    if name is None:
        cands = candidate_classes(tree)
        if len(cands) == 1:
            return cands[0]
        if not cands:
            raise ClassNotFoundError(f"{tree.filename}: defines no model or block to import")
        raise ClassNotFoundError(f"{tree.filename}: defines several models or blocks "
                                 f"({', '.join(c.full_name for c in cands)}); choose one with --class")
    matches = [c for c in tree.all_classes() if c.full_name == name]
    if not matches:
        matches = [c for c in tree.all_classes() if c.full_name.endswith("." + name)]
    if len(matches) != 1:
        known = ", ".join(c.full_name for c in candidate_classes(tree)) or "none"
        what = "is ambiguous" if matches else "does not exist"
        raise ClassNotFoundError(f"{tree.filename}: class {name!r} {what} (models and blocks in the file: {known})")
    return matches[0]


def candidate_classes(tree: S.StoredDefinition) -> list[S.ClassDef]:
    """Non-partial models and blocks that no other class of the file uses as a component or base."""
    used = set()
    for c in tree.all_classes():
        for el in c.elements:
            if isinstance(el, S.Component):
                used.add(el.type_name.split(".")[-1])
            elif isinstance(el, S.Extends):
                used.add(el.name.split(".")[-1])
    return [c for c in tree.all_classes() if c.kind in ("model", "block", "class") and not c.partial
            and c.short_base is None and c.name not in used]
