"""A small abstract syntax tree for the part of Modelica the exchange reads.

:mod:`ffc.modelica.parse` builds it from the ANTLR parse tree. Every node
keeps the line and column (1-based) it starts at, so that whatever is not
supported later can be named with its place. Constructs that the evaluator
does not translate (``when``, ``algorithm``, ``external`` ...) are kept as
nodes too: they are reported when a class that uses them is imported, not
dropped while parsing.
"""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = [
    "Pos", "Expr", "Num", "Str", "Bool", "Ref", "Call", "Opaque", "Unary", "Binary", "IfExpr", "Range",
    "ArrayCons", "MatrixCons", "Colon", "EndIndex", "Modification", "ElementMod", "Component",
    "Extends", "Import", "ClassDef", "Equation", "EqSimple", "EqConnect", "EqFor", "EqIf", "EqOther",
    "StoredDefinition",
]


@dataclass(frozen=True)
class Pos:
    line: int
    col: int


# ------------------------------------------------------------------ expressions


@dataclass(frozen=True)
class Expr:
    pos: Pos


@dataclass(frozen=True)
class Num(Expr):
    value: float
    is_int: bool


@dataclass(frozen=True)
class Str(Expr):
    value: str


@dataclass(frozen=True)
class Bool(Expr):
    value: bool


@dataclass(frozen=True)
class Colon(Expr):
    """The subscript ``:``."""


@dataclass(frozen=True)
class EndIndex(Expr):
    """``end`` inside a subscript."""


@dataclass(frozen=True)
class Ref(Expr):
    """A component reference ``a.b[i].c``: parts of (identifier, subscripts)."""

    parts: tuple[tuple[str, tuple[Expr, ...]], ...]

    @property
    def dotted(self) -> str:
        return ".".join(name for name, _ in self.parts)

    def text(self) -> str:
        return ".".join(name + (f"[{', '.join('...' for _ in subs)}]" if subs else "") for name, subs in self.parts)


@dataclass(frozen=True)
class Opaque(Expr):
    """An expression kept only to be reported when evaluated (``what`` names it)."""

    what: str


@dataclass(frozen=True)
class Call(Expr):
    func: str
    args: tuple[Expr, ...]
    named: tuple[tuple[str, Expr], ...] = ()


@dataclass(frozen=True)
class Unary(Expr):
    op: str  # '-', '+', 'not'
    operand: Expr


@dataclass(frozen=True)
class Binary(Expr):
    op: str
    left: Expr
    right: Expr


@dataclass(frozen=True)
class IfExpr(Expr):
    branches: tuple[tuple[Expr, Expr], ...]
    otherwise: Expr


@dataclass(frozen=True)
class Range(Expr):
    start: Expr
    step: Expr | None
    stop: Expr


@dataclass(frozen=True)
class ArrayCons(Expr):
    """``{a, b, c}`` (or an array comprehension, kept as ``iterator``)."""

    items: tuple[Expr, ...]
    iterator: tuple | None = None


@dataclass(frozen=True)
class MatrixCons(Expr):
    """``[a, b; c, d]``."""

    rows: tuple[tuple[Expr, ...], ...]


# ------------------------------------------------------------------ declarations


@dataclass(frozen=True)
class Modification:
    """``(args) = value`` of a declaration, an extends clause or an element modification."""

    pos: Pos
    args: tuple["ElementMod", ...] = ()
    value: Expr | None = None


@dataclass(frozen=True)
class ElementMod:
    pos: Pos
    name: tuple[str, ...]
    mod: Modification | None
    each: bool = False
    final: bool = False
    description: str = ""
    redeclare: bool = False


@dataclass(frozen=True)
class Component:
    pos: Pos
    name: str
    type_name: str
    prefixes: frozenset[str]
    subscripts: tuple[Expr, ...]
    modification: Modification | None
    description: str
    condition: Expr | None = None
    annotation: Modification | None = None


@dataclass(frozen=True)
class Extends:
    pos: Pos
    name: str
    modification: Modification | None


@dataclass(frozen=True)
class Import:
    pos: Pos
    name: str               # the imported (qualified) name
    alias: str | None = None  # import A = B.C
    wildcard: bool = False    # import B.*
    names: tuple[str, ...] = ()  # import B.{x, y}


@dataclass(frozen=True)
class Equation:
    pos: Pos


@dataclass(frozen=True)
class EqSimple(Equation):
    lhs: Expr
    rhs: Expr


@dataclass(frozen=True)
class EqConnect(Equation):
    a: Ref
    b: Ref


@dataclass(frozen=True)
class EqFor(Equation):
    indices: tuple[tuple[str, Expr | None], ...]
    body: tuple[Equation, ...]


@dataclass(frozen=True)
class EqIf(Equation):
    branches: tuple[tuple[Expr, tuple[Equation, ...]], ...]
    otherwise: tuple[Equation, ...]


@dataclass(frozen=True)
class EqOther(Equation):
    """An equation form kept only to be reported (``when``, a function-call equation)."""

    kind: str


@dataclass
class ClassDef:
    pos: Pos
    name: str
    kind: str                       # model, block, package, connector, type, record, function, class
    description: str = ""
    partial: bool = False
    elements: list = field(default_factory=list)     # Component | Extends | Import | ClassDef
    equations: list = field(default_factory=list)
    initial_equations: list = field(default_factory=list)
    unsupported: list = field(default_factory=list)  # (Pos, what) of sections not translated
    annotation: Modification | None = None
    short_base: str | None = None                    # type X = Base(...) / connector X = input Real
    short_prefixes: frozenset[str] = frozenset()
    short_subscripts: tuple[Expr, ...] = ()
    short_modification: Modification | None = None
    parent: "ClassDef | None" = field(default=None, repr=False)

    @property
    def full_name(self) -> str:
        names = []
        c: ClassDef | None = self
        while c is not None:
            names.append(c.name)
            c = c.parent
        return ".".join(reversed(names))

    def classes(self) -> list["ClassDef"]:
        return [e for e in self.elements if isinstance(e, ClassDef)]


@dataclass
class StoredDefinition:
    filename: str
    within: str | None
    classes: list[ClassDef]

    def all_classes(self) -> list[ClassDef]:
        out: list[ClassDef] = []

        def walk(c: ClassDef):
            out.append(c)
            for sub in c.classes():
                walk(sub)

        for c in self.classes:
            walk(c)
        return out
