"""Evaluate Modelica expressions: to numbers, or to affine forms in the unknowns.

One evaluator serves three uses, chosen by the :class:`Scope` it is given:

* parameter values (numbers only: a variable in a binding is an error);
* linear equations (variables evaluate to :class:`~ffc.modelica.algebra.Lin`;
  a product of variables or a nonlinear function of one is reported with its
  place and text);
* numerical evaluation of explicit equations (variables are numbers), for
  :mod:`ffc.modelica.simulate`.

Supported: + - * / ^ and the elementwise forms, relations and logic on
numbers, ``if`` expressions with numeric conditions, ranges, ``{...}`` and
``[...; ...]`` constructors, subscripts with ``:`` and ``end``, and the
built-in functions in :data:`FUNCTIONS` (also under ``Modelica.Math.``).
"""

from __future__ import annotations

import math

import numpy as np

from . import algebra as L
from . import syntax as S
from .errors import ModelicaError, NonlinearModelError, UnsupportedConstructError, where

__all__ = ["Scope", "evaluate", "render", "FUNCTIONS", "as_int", "as_bool", "subscript_key"]


class Scope:
    """What names mean where an expression is evaluated (see :mod:`ffc.modelica.flatten`)."""

    filename = "<string>"
    linear = False  # True: variables are unknowns (Lin)

    def ref(self, ref: S.Ref):  # pragma: no cover - interface
        raise NotImplementedError

    def der(self, arg: S.Expr, value):  # pragma: no cover - interface
        raise NotImplementedError

    def delay(self, call: S.Call):  # pragma: no cover - interface
        raise UnsupportedConstructError(f"{self.at(call.pos)}delay() is not supported here")

    def time(self, pos: S.Pos):  # pragma: no cover - interface
        raise UnsupportedConstructError(f"{self.at(pos)}'time' is not supported here")

    def at(self, pos: S.Pos) -> str:
        return where(self.filename, pos.line, pos.col)

    def bind(self, name: str, value) -> "Scope":
        """A scope where the for-loop variable `name` has `value` (overridden by flatten)."""
        raise NotImplementedError  # pragma: no cover

    def function(self, name: str):
        """A callable ``f(args, nout=1)`` for a user or library function `name`, or None (built-ins only)."""
        return None


def _size(a, dim=None):
    shape = np.shape(a.const if L.is_lin(a) else a)
    if dim is None:
        return np.array(shape, dtype=float)
    d = as_int(dim)
    if not 1 <= d <= len(shape):
        raise ValueError(f"size(A, {d}) of an array of rank {len(shape)}")
    return float(shape[d - 1])


def _dims(args):
    return tuple(as_int(a) for a in args)


#: numeric functions: name -> (callable, linear) ; linear functions accept Lin arguments
FUNCTIONS = {
    "abs": (np.abs, False), "sign": (np.sign, False), "sqrt": (np.sqrt, False),
    "exp": (np.exp, False), "log": (np.log, False), "log10": (np.log10, False),
    "sin": (np.sin, False), "cos": (np.cos, False), "tan": (np.tan, False),
    "asin": (np.arcsin, False), "acos": (np.arccos, False), "atan": (np.arctan, False),
    "atan2": (np.arctan2, False), "sinh": (np.sinh, False), "cosh": (np.cosh, False), "tanh": (np.tanh, False),
    "floor": (np.floor, False), "ceil": (np.ceil, False), "integer": (np.floor, False),
    "min": (lambda *a: np.min(a[0]) if len(a) == 1 else np.minimum(*a), False),
    "max": (lambda *a: np.max(a[0]) if len(a) == 1 else np.maximum(*a), False),
    "mod": (lambda x, y: x - np.floor(x / y) * y, False), "rem": (np.fmod, False), "div": (np.trunc, False),
    "product": (np.prod, False),
    "zeros": (lambda *d: np.zeros(_dims(d)), False), "ones": (lambda *d: np.ones(_dims(d)), False),
    "fill": (lambda v, *d: np.full(_dims(d) + np.shape(v), v, dtype=float), False),
    "identity": (lambda n: np.eye(as_int(n)), False),
    "diagonal": (lambda v: np.diag(np.asarray(v, dtype=float)), False),
    "linspace": (lambda a, b, n: np.linspace(float(a), float(b), as_int(n)), False),
    "size": (_size, True),
    "ndims": (lambda a: float(np.ndim(a.const if L.is_lin(a) else a)), True),
    # linear in their argument
    "transpose": (lambda a: a.map(np.transpose) if L.is_lin(a) else np.transpose(a), True),
    "sum": (lambda a: a.map(np.sum) if L.is_lin(a) else np.sum(a), True),
    "scalar": (lambda a: a.map(lambda v: np.reshape(v, ())) if L.is_lin(a) else np.reshape(a, ()), True),
    "vector": (lambda a: a.map(np.ravel) if L.is_lin(a) else np.ravel(a), True),
    "cat": (lambda d, *a: np.concatenate([np.asarray(x, dtype=float) for x in a], axis=as_int(d) - 1), False),
    "outerProduct": (lambda a, b: np.outer(a, b), False),
    "cross": (lambda a, b: np.cross(a, b), False),
    "noEvent": (lambda a: a, True),
    "pre": (lambda a: a, True),
}


def as_int(value) -> int:
    v = np.asarray(value.const if L.is_lin(value) else value)
    if v.ndim != 0 or not float(v).is_integer():
        raise ValueError(f"expected an integer, got {render_value(value)}")
    return int(v)


def as_bool(value) -> bool:
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    v = np.asarray(value)
    if v.ndim == 0 and v.dtype != object:
        return bool(v)
    raise ValueError(f"expected a Boolean, got {render_value(value)}")


def render_value(value) -> str:
    if L.is_lin(value):
        return "an expression in the variables"
    return repr(value) if isinstance(value, (str, bool)) else np.array2string(np.asarray(value), threshold=8)


def evaluate(expr: S.Expr, scope: Scope):
    """Value of `expr`: a float ndarray, a Lin, a bool or a str."""
    try:
        return _eval(expr, scope)
    except L.NonlinearTerm as exc:  # not caught below (no position): name the whole expression
        raise NonlinearModelError(f"{scope.at(expr.pos)}not linear: {exc} in '{render(expr)}'") from None


def subscript_key(subs, shape, ref: S.Ref, scope: Scope) -> tuple:
    """The numpy key of Modelica subscripts `subs` (1-based, ``:``, ``end``) on an array of `shape`.

    Each subscript is evaluated in `scope` with ``end`` bound to that dimension's size.
    """
    if len(subs) > len(shape):
        raise ModelicaError(f"{scope.at(ref.pos)}'{render(ref)}': {len(subs)} subscripts for an array of "
                            f"rank {len(shape)}")
    key = []
    for d, s in enumerate(subs):
        if isinstance(s, S.Colon):
            key.append(slice(None))
            continue
        arr = np.asarray(evaluate(s, scope.bind("end", np.asarray(float(shape[d])))), dtype=float)
        idx = np.round(arr).astype(int) - 1
        if np.any(arr != np.round(arr)) or np.any(idx < 0) or np.any(idx >= shape[d]):
            raise ModelicaError(f"{scope.at(s.pos)}'{render(ref)}': subscript {render(s)} = {arr.tolist()} is out "
                                f"of the range 1..{shape[d]}")
        key.append(int(idx) if idx.ndim == 0 else idx)
    return tuple(key)


def _fail_shape(scope, expr, exc):
    return ModelicaError(f"{scope.at(expr.pos)}{exc} in '{render(expr)}'")


def _eval(e: S.Expr, scope: Scope):
    if isinstance(e, S.Num):
        return np.asarray(e.value)
    if isinstance(e, S.Str):
        return e.value
    if isinstance(e, S.Bool):
        return e.value
    if isinstance(e, S.Ref):
        if e.dotted == "time" and len(e.parts) == 1:
            return scope.time(e.pos)
        return scope.ref(e)
    if isinstance(e, S.EndIndex):   # inside a subscript, bound by subscript_key
        return scope.ref(S.Ref(e.pos, (("end", ()),)))
    if isinstance(e, S.Unary):
        v = _eval(e.operand, scope)
        if e.op == "not":
            if L.is_lin(v):
                raise NonlinearModelError(f"{scope.at(e.pos)}not linear: logic on variables in '{render(e)}'")
            return not as_bool(v)
        return L.neg(v) if e.op == "-" else v
    if isinstance(e, S.Binary):
        return _binary(e, scope)
    if isinstance(e, S.IfExpr):
        for cond, val in e.branches:
            c = _eval(cond, scope)
            if L.is_lin(c):
                raise NonlinearModelError(f"{scope.at(cond.pos)}not linear: an if-expression whose condition "
                                          f"depends on variables ('{render(cond)}')")
            if as_bool(c):
                return _eval(val, scope)
        return _eval(e.otherwise, scope)
    if isinstance(e, S.Range):
        start, stop = float(_numeric(e.start, scope)), float(_numeric(e.stop, scope))
        step = 1.0 if e.step is None else float(_numeric(e.step, scope))
        n = int(math.floor((stop - start) / step + 1e-9)) + 1
        return start + step * np.arange(max(n, 0), dtype=float)
    if isinstance(e, S.ArrayCons):
        if e.iterator is not None:
            return _comprehension(e, scope)
        try:
            return L.stack([_eval(x, scope) for x in e.items])
        except L.ShapeError as exc:
            raise _fail_shape(scope, e, exc) from None
    if isinstance(e, S.MatrixCons):
        try:
            return L.concat_matrix([[_eval(x, scope) for x in row] for row in e.rows])
        except L.ShapeError as exc:
            raise _fail_shape(scope, e, exc) from None
    if isinstance(e, S.Call):
        return _call(e, scope)
    if isinstance(e, S.Opaque):
        raise UnsupportedConstructError(f"{scope.at(e.pos)}{e.what} is not supported by ffcore's reader")
    raise UnsupportedConstructError(f"{scope.at(e.pos)}the expression '{render(e)}' is not supported")


def _numeric(e: S.Expr, scope: Scope):
    v = _eval(e, scope)
    if L.is_lin(v):
        if v.is_constant():
            return v.const
        raise NonlinearModelError(f"{scope.at(e.pos)}'{render(e)}' must not depend on variables here")
    return v


def _comprehension(e: S.ArrayCons, scope: Scope):
    (name, rng), *rest = e.iterator
    if rest or rng is None:
        raise UnsupportedConstructError(f"{scope.at(e.pos)}an array comprehension with several or implicit "
                                        "iterators is not supported")
    values = np.atleast_1d(_numeric(rng, scope))
    return L.stack([_eval(e.items[0], scope.bind(name, np.asarray(v))) for v in values])


_ARITH = {"+", "-", ".+", ".-", "*", ".*", "/", "./", "^", ".^"}


def _binary(e: S.Binary, scope: Scope):
    a = _eval(e.left, scope)
    b = _eval(e.right, scope)
    op = e.op
    try:
        if op in _ARITH:
            if isinstance(a, str) or isinstance(b, str):
                if op == "+" and isinstance(a, str) and isinstance(b, str):
                    return a + b
                raise ModelicaError(f"{scope.at(e.pos)}'{op}' on a String in '{render(e)}'")
            if op in ("+", ".+"):
                return L.add(a, b)
            if op in ("-", ".-"):
                return L.sub(a, b)
            if op == "*":
                return L.mul(a, b)
            if op in (".*", "/", "./", ".^"):
                return L.elementwise(op, a, b)
            # '^': scalar power (matrix power only with integer exponent on numbers)
            if not L.is_lin(a) and np.ndim(a) == 2 and not L.is_lin(b):
                return np.linalg.matrix_power(np.asarray(a, dtype=float), as_int(b))
            return L.elementwise("^", a, b)
        if L.is_lin(a) or L.is_lin(b):
            raise NonlinearModelError(f"{scope.at(e.pos)}not linear: '{op}' on variables (an event) "
                                      f"in '{render(e)}'")
        if op == "and":
            return as_bool(a) and as_bool(b)
        if op == "or":
            return as_bool(a) or as_bool(b)
        x, y = a, b
        if isinstance(x, str) or isinstance(y, str):
            return {"==": x == y, "<>": x != y}.get(op, False)
        x, y = float(np.asarray(x, dtype=float)), float(np.asarray(y, dtype=float))
        return {"<": x < y, "<=": x <= y, ">": x > y, ">=": x >= y, "==": x == y, "<>": x != y}[op]
    except L.NonlinearTerm as exc:
        raise NonlinearModelError(f"{scope.at(e.pos)}not linear: {exc} in '{render(e)}'") from None
    except L.ShapeError as exc:
        raise _fail_shape(scope, e, exc) from None
    except ValueError as exc:
        raise ModelicaError(f"{scope.at(e.pos)}{exc} in '{render(e)}'") from None


def _call(e: S.Call, scope: Scope):
    name = e.func[len("Modelica.Math."):] if e.func.startswith("Modelica.Math.") else e.func
    name = {"Matrices.transpose": "transpose"}.get(name, name)
    if name == "der":
        if len(e.args) != 1:
            raise ModelicaError(f"{scope.at(e.pos)}der() takes one argument, got {len(e.args)}")
        return scope.der(e.args[0], _eval(e.args[0], scope))
    if name == "delay":
        return scope.delay(e)
    if name in ("smooth", "homotopy"):
        if name == "smooth":
            return _eval(e.args[1], scope)
        actual = e.args[0] if e.args else dict(e.named).get("actual")
        return _eval(actual, scope)
    if name not in FUNCTIONS:
        user = scope.function(e.func)
        if user is None:
            raise UnsupportedConstructError(f"{scope.at(e.pos)}the function {e.func}() is not supported "
                                            "(only Modelica's built-in and elementary functions are)")
        args = [_eval(a, scope) for a in e.args]
        for a in args:
            if L.is_lin(a) and not a.is_constant():
                raise NonlinearModelError(f"{scope.at(e.pos)}not linear: the function {e.func}() of a variable "
                                          f"in '{render(e)}'")
        try:
            return user([a.const if L.is_lin(a) else a for a in args], nout=1)
        except ModelicaError as exc:
            raise type(exc)(f"{scope.at(e.pos)}{e.func}(): {exc}") from None
        except (TypeError, ValueError, IndexError) as exc:
            raise ModelicaError(f"{scope.at(e.pos)}{e.func}(): {exc}") from None
    if e.named:
        raise UnsupportedConstructError(f"{scope.at(e.pos)}named arguments to {e.func}() are not supported")
    fn, linear = FUNCTIONS[name]
    args = [_eval(a, scope) for a in e.args]
    if not linear:
        for a, arg in zip(args, e.args):
            if L.is_lin(a):
                if a.is_constant():
                    continue
                raise NonlinearModelError(f"{scope.at(e.pos)}not linear: {e.func}() of a variable "
                                          f"in '{render(e)}'")
        args = [a.const if L.is_lin(a) else a for a in args]
    try:
        out = fn(*args)
    except (TypeError, ValueError) as exc:
        raise ModelicaError(f"{scope.at(e.pos)}{e.func}(): {exc} in '{render(e)}'") from None
    return out if L.is_lin(out) else np.asarray(out, dtype=float)


# ------------------------------------------------------------------ rendering (for messages)

_PREC = {"or": 1, "and": 2, "<": 4, "<=": 4, ">": 4, ">=": 4, "==": 4, "<>": 4,
         "+": 5, "-": 5, ".+": 5, ".-": 5, "*": 6, "/": 6, ".*": 6, "./": 6, "^": 8, ".^": 8}


def render(e: S.Expr, parent: int = 0) -> str:
    """Modelica text of an expression (for messages)."""
    if isinstance(e, S.Num):
        return str(int(e.value)) if e.is_int else repr(e.value)
    if isinstance(e, S.Str):
        return '"' + e.value.replace('"', '\\"') + '"'
    if isinstance(e, S.Bool):
        return "true" if e.value else "false"
    if isinstance(e, S.Colon):
        return ":"
    if isinstance(e, S.EndIndex):
        return "end"
    if isinstance(e, S.Ref):
        return ".".join(n + (f"[{', '.join(render(s) for s in subs)}]" if subs else "") for n, subs in e.parts)
    if isinstance(e, S.Unary):
        inner = render(e.operand, 7)
        text = f"not {inner}" if e.op == "not" else f"{e.op}{inner}"
        return f"({text})" if parent > 5 else text
    if isinstance(e, S.Binary):
        p = _PREC[e.op]
        text = f"{render(e.left, p)}{_spaced(e.op)}{render(e.right, p + 1)}"
        return f"({text})" if p < parent else text
    if isinstance(e, S.Call):
        args = [render(a) for a in e.args] + [f"{k} = {render(v)}" for k, v in e.named]
        return f"{e.func}({', '.join(args)})"
    if isinstance(e, S.IfExpr):
        parts = " ".join(f"{'if' if i == 0 else 'elseif'} {render(c)} then {render(v)}"
                         for i, (c, v) in enumerate(e.branches))
        return f"({parts} else {render(e.otherwise)})"
    if isinstance(e, S.Range):
        mid = f":{render(e.step)}" if e.step is not None else ""
        return f"{render(e.start)}{mid}:{render(e.stop)}"
    if isinstance(e, S.ArrayCons):
        return "{" + ", ".join(render(x) for x in e.items) + ("" if e.iterator is None else " for ...") + "}"
    if isinstance(e, S.MatrixCons):
        return "[" + "; ".join(", ".join(render(x) for x in row) for row in e.rows) + "]"
    return "?"


def _spaced(op: str) -> str:
    return op if op in ("*", "/", "^", ".*", "./", ".^") else f" {op} "
