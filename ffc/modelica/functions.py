"""Evaluate Modelica functions (algorithm sections) on numbers, for parameter values.

Library blocks compute some parameters with functions: MSL's
``Modelica.Blocks.Continuous.Filter`` gets its pole coefficients from
``Internal.Filter.base.Butterworth``, ``roots.lowPass`` ... in its initial
equations. rumoca writes those functions into the flat model
(:mod:`ffc.modelica.flat_ir` turns them into :class:`Function`), and this
module runs them: inputs with defaults, outputs and protected variables sized
from their declarations, assignments (also to elements and slices),
``for``, ``while``, ``if``, ``break``, ``return``, ``assert`` and calls with
several outputs. Expressions are evaluated by :mod:`ffc.modelica.expr`;
values are numbers only (a function of a model variable is not linear and is
reported as such by the caller). External functions are not run.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import syntax as S
from .errors import ModelicaError, UnsupportedConstructError, where
from .expr import Scope, as_bool, as_int, evaluate, render, subscript_key

__all__ = ["Function", "Param", "Assign", "CallAssign", "For", "While", "If", "Break", "Return", "Assert",
           "call_function", "MAX_STEPS"]

#: statements executed in one call before the evaluation is called runaway
MAX_STEPS = 1_000_000


@dataclass(frozen=True)
class Param:
    """An input, output or protected variable of a function."""

    name: str
    dims: tuple          # S.Expr per dimension, or S.Colon for ':' (sized by what is assigned)
    default: S.Expr | None
    kind: str            # Real, Integer, Boolean, String or an enumeration's name


@dataclass(frozen=True)
class Assign:
    pos: S.Pos
    target: S.Ref
    value: S.Expr


@dataclass(frozen=True)
class CallAssign:
    """``(a, b) := f(...)`` (targets may be None for an output left out)."""

    pos: S.Pos
    targets: tuple
    call: S.Call


@dataclass(frozen=True)
class For:
    pos: S.Pos
    indices: tuple       # (name, range expression)
    body: tuple


@dataclass(frozen=True)
class While:
    pos: S.Pos
    cond: S.Expr
    body: tuple


@dataclass(frozen=True)
class If:
    pos: S.Pos
    branches: tuple      # (condition, body)
    otherwise: tuple


@dataclass(frozen=True)
class Break:
    pos: S.Pos


@dataclass(frozen=True)
class Return:
    pos: S.Pos


@dataclass(frozen=True)
class Assert:
    pos: S.Pos
    cond: S.Expr
    message: S.Expr


@dataclass(frozen=True)
class Function:
    """A function as rumoca wrote it into the flat model."""

    name: str
    inputs: tuple
    outputs: tuple
    locals: tuple
    body: tuple
    filename: str
    external: bool = False


class _BreakLoop(Exception):
    pass


class _ReturnFromFunction(Exception):
    pass


class FunctionScope(Scope):
    """Names inside a running function: its variables, loop indices, and other functions."""

    def __init__(self, fn: Function, values: dict, lookup, filename: str, loop: dict | None = None,
                 steps: list | None = None):
        self.fn, self.values, self.lookup, self.filename = fn, values, lookup, filename
        self.loop = loop or {}
        self.steps = steps if steps is not None else [0]   # shared by the loops' scopes

    def ref(self, ref: S.Ref):
        name, subs = ref.parts[0]
        if len(ref.parts) != 1:
            raise UnsupportedConstructError(f"{self.at(ref.pos)}'{render(ref)}': records are not supported in "
                                            f"functions ({self.fn.name})")
        if name in self.loop:
            value = self.loop[name]
        elif name in self.values:
            value = self.values[name]
            if value is None:
                raise ModelicaError(f"{self.at(ref.pos)}{self.fn.name}: '{name}' is read before it is assigned")
        else:
            value = self.lookup.constant(name, ref)
        if not subs:
            return value
        return np.asarray(value)[subscript_key(subs, np.shape(value), ref, self)]

    def function(self, name: str):
        return self.lookup.function(name)

    def der(self, arg, value):
        raise ModelicaError(f"{self.at(arg.pos)}der() inside the function {self.fn.name}")

    def bind(self, name: str, value) -> "FunctionScope":
        return FunctionScope(self.fn, self.values, self.lookup, self.filename, {**self.loop, name: value}, self.steps)


def call_function(fn: Function, args: list, lookup, *, nout: int = 1, at: str = ""):
    """Run `fn` on numeric `args`; its first output, or a tuple of the first `nout` outputs.

    `lookup` provides ``function(name)`` (other functions) and ``constant(name, ref)``
    (package constants the body refers to).
    """
    if fn.external:
        raise UnsupportedConstructError(f"{at}{fn.name} is an external function: ffcore does not run "
                                        "external (C or Fortran) code")
    if len(args) > len(fn.inputs):
        raise ModelicaError(f"{at}{fn.name} takes {len(fn.inputs)} input(s), got {len(args)}")
    values: dict = {}
    scope = FunctionScope(fn, values, lookup, fn.filename)
    for i, p in enumerate(fn.inputs):
        if i < len(args):
            values[p.name] = args[i]
        elif p.default is not None:
            values[p.name] = _typed(evaluate(p.default, scope), p)
        else:
            raise ModelicaError(f"{at}{fn.name}: no value for its input {p.name!r}")
    for p in fn.outputs + fn.locals:
        if p.default is not None:
            values[p.name] = _typed(evaluate(p.default, scope), p)
        elif any(isinstance(d, S.Colon) for d in p.dims):
            values[p.name] = None
        else:
            shape = tuple(as_int(evaluate(d, scope)) for d in p.dims)
            values[p.name] = np.zeros(shape) if p.kind != "Boolean" else np.zeros(shape, dtype=bool)
    try:
        _run(fn.body, scope)
    except _ReturnFromFunction:
        pass
    except _BreakLoop:
        raise ModelicaError(f"{at}{fn.name}: 'break' outside a loop") from None
    outs = []
    for p in fn.outputs[:max(nout, 1)]:
        v = values[p.name]
        if v is None:
            raise ModelicaError(f"{at}{fn.name}: its output {p.name!r} is never assigned")
        outs.append(v)
    if nout > len(fn.outputs):
        raise ModelicaError(f"{at}{fn.name} has {len(fn.outputs)} output(s), {nout} are asked for")
    return outs[0] if nout == 1 else tuple(outs)


def _typed(value, p: Param):
    if p.kind in ("Real", "Integer") and not isinstance(value, (str, bool, np.bool_)):
        return np.asarray(value, dtype=float)
    return value


def _run(body, scope: FunctionScope) -> None:
    for st in body:
        scope.steps[0] += 1
        if scope.steps[0] > MAX_STEPS:
            raise ModelicaError(f"{scope.at(st.pos)}{scope.fn.name}: more than {MAX_STEPS} statements executed "
                                "(an endless loop?)")
        _STATEMENTS[type(st)](st, scope)


def _do_assign(st: Assign, scope: FunctionScope) -> None:
    _assign(scope, st.target, evaluate(st.value, scope), st.pos)


def _do_call(st: CallAssign, scope: FunctionScope) -> None:
    fn = scope.function(st.call.func)
    if fn is None:
        raise UnsupportedConstructError(f"{scope.at(st.pos)}{scope.fn.name}: the function {st.call.func}() is not known")
    results = fn([evaluate(a, scope) for a in st.call.args], nout=len(st.targets))
    for target, value in zip(st.targets, results if isinstance(results, tuple) else (results,)):
        if target is not None:
            _assign(scope, target, value, st.pos)


def _do_for(st: For, scope: FunctionScope) -> None:
    try:
        _run_for(list(st.indices), st.body, scope)
    except _BreakLoop:
        pass


def _do_while(st: While, scope: FunctionScope) -> None:
    while as_bool(evaluate(st.cond, scope)):
        scope.steps[0] += 1
        if scope.steps[0] > MAX_STEPS:
            raise ModelicaError(f"{scope.at(st.pos)}{scope.fn.name}: a while loop ran more than {MAX_STEPS} times")
        try:
            _run(st.body, scope)
        except _BreakLoop:
            break


def _do_if(st: If, scope: FunctionScope) -> None:
    for cond, sub in st.branches:
        if as_bool(evaluate(cond, scope)):
            _run(sub, scope)
            return
    _run(st.otherwise, scope)


def _do_break(st: Break, scope: FunctionScope) -> None:
    raise _BreakLoop()


def _do_return(st: Return, scope: FunctionScope) -> None:
    raise _ReturnFromFunction()


def _do_assert(st: Assert, scope: FunctionScope) -> None:
    if not as_bool(evaluate(st.cond, scope)):
        raise ModelicaError(f"{scope.at(st.pos)}assert in {scope.fn.name} failed: {evaluate(st.message, scope)}")


_STATEMENTS = {Assign: _do_assign, CallAssign: _do_call, For: _do_for, While: _do_while, If: _do_if,
               Break: _do_break, Return: _do_return, Assert: _do_assert}


def _run_for(indices: list, body, scope: FunctionScope) -> None:
    (name, rng), rest = indices[0], indices[1:]
    for v in np.atleast_1d(np.asarray(evaluate(rng, scope), dtype=float)):
        inner = scope.bind(name, np.asarray(v))
        if rest:
            _run_for(rest, body, inner)
        else:
            _run(body, inner)


def _assign(scope: FunctionScope, target: S.Ref, value, pos: S.Pos) -> None:
    name, subs = target.parts[0]
    if name not in scope.values:
        raise ModelicaError(f"{where(scope.filename, pos.line, pos.col)}{scope.fn.name}: assignment to "
                            f"{name!r}, which is not one of its variables")
    if not subs:
        scope.values[name] = value if isinstance(value, (str, bool)) else np.array(value, dtype=float, copy=True)
        return
    current = scope.values[name]
    if current is None:
        raise ModelicaError(f"{where(scope.filename, pos.line, pos.col)}{scope.fn.name}: element of {name!r} "
                            "assigned before its size is known")
    arr = np.array(current, dtype=float, copy=True)
    arr[subscript_key(subs, arr.shape, target, scope)] = value
    scope.values[name] = arr
