"""A flattened model: variables, equations with the scope their names live in, and how to expand them.

Both readers produce it: :mod:`ffc.modelica.flatten` (ffcore's own
instantiation of a file's classes) and :mod:`ffc.modelica.flat_ir` (the flat
model the Modelica compiler rumoca writes from the real library). The
evaluators read it: :mod:`ffc.modelica.evaluate` (linear equations to a state
space) and :mod:`ffc.modelica.simulate` (explicit equations, numerically).
An evaluator installs :class:`Hooks` on the model, which say what a variable,
``der()``, ``delay()`` and ``time`` evaluate to.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import algebra as L
from . import syntax as S
from .errors import ModelicaError, UnsupportedConstructError, where
from .expr import Scope, as_bool, evaluate, render, subscript_key

__all__ = ["FlatVar", "FlatEquation", "Hooks", "FlatModel", "ModelScope", "expand_equations"]


@dataclass
class FlatVar:
    """A (possibly array) variable of the flattened model; ``ids`` numbers its elements.

    ``kind`` is ``"Real"`` for continuous variables; a discrete Boolean or
    Integer variable (possible in a flat model from rumoca) has its type name.
    """

    path: str
    shape: tuple[int, ...]
    ids: np.ndarray
    prefixes: frozenset
    unit: str
    description: str
    pos: S.Pos
    filename: str
    top: bool
    kind: str = "Real"


@dataclass
class FlatEquation:
    """One equation of the model.

    Exactly one form is set: ``eq`` (a parsed equation, names resolved in
    ``scope``) or ``target``/``value`` (a declaration equation ``Real x = value``).
    ``origin`` is the instance the equation comes from ("" for the model itself).
    """

    pos: S.Pos
    filename: str
    scope: "ModelScope | None" = None
    eq: S.Equation | None = None
    target: FlatVar | None = None
    value: S.Expr | None = None
    origin: str = ""


@dataclass
class Hooks:
    """What variables, der(), delay() and time mean for the current evaluator."""

    variable: object = None  # (FlatVar, key, Ref, scope) -> value
    der: object = None       # (arg Expr, value, scope) -> value
    delay: object = None     # (Call, scope) -> value
    time: object = None      # (Pos, scope) -> value


@dataclass
class FlatModel:
    """Variables and equations of one instantiated class.

    ``components`` maps the model's own component names to (class name, place
    of the declaration), so that a message about an equation inside a library
    block can name the component the user declared.
    """

    name: str
    filename: str
    variables: list[FlatVar] = field(default_factory=list)
    equations: list[FlatEquation] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    n_scalars: int = 0
    hooks: Hooks | None = None
    components: dict = field(default_factory=dict)
    lone_component: tuple | None = None  # (instance name, input FlatVar, output FlatVar) when I/O come from it
    source: str = "ffcore"                # which reader flattened it: "ffcore" or "rumoca"

    def new_ids(self, shape: tuple[int, ...]) -> np.ndarray:
        n = int(np.prod(shape, dtype=int)) if shape else 1
        ids = np.arange(self.n_scalars, self.n_scalars + n).reshape(shape)
        self.n_scalars += n
        return ids

    def scalar_names(self) -> list[str]:
        names = [""] * self.n_scalars
        for v in self.variables:
            for pos, k in np.ndenumerate(v.ids):
                names[int(k)] = v.path + ("[" + ",".join(str(i + 1) for i in pos) + "]" if v.shape else "")
        return names

    def inputs(self) -> list[FlatVar]:
        return [v for v in self.variables if v.top and "input" in v.prefixes]

    def outputs(self) -> list[FlatVar]:
        return [v for v in self.variables if v.top and "output" in v.prefixes]

    def component_of(self, origin: str) -> str:
        """``FILE:LINE:COL: in component 'name' (Class)``: where the user declared the component an instance
        path (``coupling``, ``ctrl.I``) is inside; empty for the model's own equations."""
        top = origin.split(".")[0].split("[")[0] if origin else ""
        if top not in self.components:
            return f"in {origin!r}: " if origin else ""
        type_name, pos = self.components[top]
        inner = f" ({origin!r} inside it)" if origin != top else ""
        return f"{where(self.filename, pos.line, pos.col)}in component {top!r} ({type_name}){inner}: "


class ModelScope(Scope):
    """A scope inside a flattened model: evaluator hooks, and a parameters-only view of itself.

    Subclasses set ``flat`` (the :class:`FlatModel`), ``filename``, ``loop``
    (for-loop values) and ``params_only``, and implement :meth:`with_loop`.
    """

    flat: FlatModel
    params_only: bool = False
    loop: dict

    @property
    def hooks(self) -> Hooks | None:
        return None if self.params_only else self.flat.hooks

    def with_loop(self, loop: dict, *, params_only: bool) -> "ModelScope":  # pragma: no cover - interface
        raise NotImplementedError

    def bind(self, name: str, value) -> "ModelScope":
        return self.with_loop({**self.loop, name: value}, params_only=self.params_only)

    def parameters(self) -> "ModelScope":
        """The same names, where a variable is an error (for sizes, conditions, ranges)."""
        return self.with_loop(self.loop, params_only=True)

    def key(self, subs, shape, ref: S.Ref) -> tuple:
        """The numpy key of `ref`'s subscripts `subs` on an array of `shape` (parameters only)."""
        return subscript_key(subs, shape, ref, self.parameters())

    def subscripted(self, value, subs, ref: S.Ref):
        """`value` (a number array or a Lin) subscripted by `subs`."""
        if not subs:
            return value
        if isinstance(value, (str, bool)):
            raise ModelicaError(f"{self.at(ref.pos)}'{render(ref)}': a subscript of a non-array")
        return L.index(value, self.key(subs, np.shape(value.const if L.is_lin(value) else value), ref))

    def der(self, arg: S.Expr, value):
        h = self.hooks
        if h is None or h.der is None:
            raise ModelicaError(f"{self.at(arg.pos)}der() is not allowed here")
        return h.der(arg, value, self)

    def delay(self, call: S.Call):
        h = self.hooks
        if h is None or h.delay is None:
            return super().delay(call)
        return h.delay(call, self)

    def time(self, pos: S.Pos):
        h = self.hooks
        if h is None or h.time is None:
            return super().time(pos)
        return h.time(pos, self)


def expand_equations(flat: FlatModel):
    """Yield the model's equations as ('residual', lhs, rhs, scope, pos, filename, origin), ('bind', var, value,
    scope, pos, filename, origin) or ('connect', a, b, ...), with for-loops unrolled and if-equations on
    parameters resolved."""
    for fe in flat.equations:
        if fe.target is not None:
            yield ("bind", fe.target, fe.value, fe.scope, fe.pos, fe.filename, fe.origin)
        else:
            for item in _expand(fe.eq, fe.scope):
                yield item + (fe.origin,)


def _expand(eq: S.Equation, scope: ModelScope):
    at = scope.at(eq.pos)
    if isinstance(eq, S.EqSimple):
        yield ("residual", eq.lhs, eq.rhs, scope, eq.pos, scope.filename)
    elif isinstance(eq, S.EqConnect):
        yield ("connect", eq.a, eq.b, scope, eq.pos, scope.filename)
    elif isinstance(eq, S.EqFor):
        yield from _expand_for(eq, list(eq.indices), scope)
    elif isinstance(eq, S.EqIf):
        pscope = scope.parameters()
        for cond, body in eq.branches:
            try:
                c = as_bool(evaluate(cond, pscope))
            except ModelicaError as exc:
                raise UnsupportedConstructError(f"{at}an if-equation whose condition is not a parameter "
                                                f"expression is not supported ({exc})") from None
            except ValueError as exc:
                raise ModelicaError(f"{at}the condition of an if-equation: {exc}") from None
            if c:
                for sub in body:
                    yield from _expand(sub, scope)
                return
        for sub in eq.otherwise:
            yield from _expand(sub, scope)
    else:
        raise UnsupportedConstructError(f"{at}{eq.kind} is not supported by the importer")


def _expand_for(eq: S.EqFor, indices: list, scope: ModelScope):
    if not indices:
        for sub in eq.body:
            yield from _expand(sub, scope)
        return
    (name, rng), rest = indices[0], indices[1:]
    if rng is None:
        raise UnsupportedConstructError(f"{scope.at(eq.pos)}a for-equation with an implicit range is not supported")
    values = evaluate(rng, scope.parameters())
    for v in np.atleast_1d(np.asarray(values, dtype=float)):
        yield from _expand_for(eq, rest, scope.bind(name, np.asarray(v)))
