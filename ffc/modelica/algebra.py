"""Affine array expressions for extracting linear equations.

A :class:`Lin` is ``const + sum_k terms[k] * v_k``: an array (any shape) that
depends affinely on scalar unknowns ``v_k`` (variable elements and their time
derivatives, numbered by the caller). Arithmetic follows Modelica's array
rules (``*`` is the matrix product for arrays of rank 1 and 2, elementwise
with a scalar); a product of two unknown-dependent operands, or a nonlinear
function of one, raises :class:`NonlinearTerm`, which the caller turns into
an error naming the place.
"""

from __future__ import annotations

import numpy as np

__all__ = ["der_id", "var_of_der", "Lin", "NonlinearTerm", "ShapeError", "mul", "elementwise", "add", "sub", "neg", "div",
           "index", "stack", "concat_matrix", "is_lin", "as_lin"]


def der_id(k: int) -> int:
    """Unknown number of der(v_k): derivatives are numbered -1, -2, ... (variables 0, 1, ...)."""
    return -k - 1


def var_of_der(d: int) -> int:
    return -d - 1


class NonlinearTerm(Exception):
    """Internal: an operation is not linear in the unknowns (caller names the place)."""


class ShapeError(Exception):
    """Internal: operand shapes do not fit (caller names the place)."""


class Lin:
    __slots__ = ("const", "terms")

    def __init__(self, const, terms: dict[int, np.ndarray] | None = None):
        self.const = np.asarray(const, dtype=float)
        self.terms = {} if terms is None else terms

    @property
    def shape(self) -> tuple[int, ...]:
        return self.const.shape

    @classmethod
    def unknown(cls, ids: np.ndarray) -> "Lin":
        """The array of unknowns with the given ids (same shape as `ids`)."""
        ids = np.asarray(ids, dtype=int)
        terms = {}
        for pos, k in np.ndenumerate(ids):
            e = np.zeros(ids.shape)
            e[pos] = 1.0
            terms[int(k)] = e
        return cls(np.zeros(ids.shape), terms)

    def map(self, f) -> "Lin":
        return Lin(f(self.const), {k: f(v) for k, v in self.terms.items()})

    def is_constant(self) -> bool:
        return all(not np.any(v) for v in self.terms.values())

    def rows(self) -> list[tuple[dict[int, float], float]]:
        """Scalar equations ``sum coef * v + const = 0``, one per element."""
        out = []
        for pos in np.ndindex(self.shape):
            coef = {k: float(v[pos]) for k, v in self.terms.items() if v[pos] != 0.0}
            out.append((coef, float(self.const[pos])))
        return out


def is_lin(x) -> bool:
    return isinstance(x, Lin)


def as_lin(x) -> Lin:
    return x if isinstance(x, Lin) else Lin(np.asarray(x, dtype=float))


def _check_same(a_shape, b_shape, op: str):
    if a_shape != b_shape and a_shape != () and b_shape != ():
        raise ShapeError(f"'{op}' of arrays with shapes {a_shape} and {b_shape}")


def add(a, b):
    if not (is_lin(a) or is_lin(b)):
        _check_same(np.shape(a), np.shape(b), "+")
        return np.asarray(a, dtype=float) + np.asarray(b, dtype=float)
    a, b = as_lin(a), as_lin(b)
    _check_same(a.shape, b.shape, "+")
    shape = np.broadcast_shapes(a.shape, b.shape)
    terms = {k: np.broadcast_to(v, shape).copy() for k, v in a.terms.items()}
    for k, v in b.terms.items():
        terms[k] = terms[k] + v if k in terms else np.broadcast_to(v, shape).copy()
    return Lin(a.const + b.const, terms)


def neg(a):
    return a.map(lambda v: -v) if is_lin(a) else -np.asarray(a, dtype=float)


def sub(a, b):
    return add(a, neg(b))


def _mmul(x, y):
    """Modelica ``*`` on numeric arrays."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if x.ndim == 0 or y.ndim == 0:
        return x * y
    if x.ndim > 2 or y.ndim > 2:
        raise ShapeError(f"'*' of arrays of rank {x.ndim} and {y.ndim}")
    if x.shape[-1] != y.shape[0]:
        raise ShapeError(f"'*' of arrays with shapes {x.shape} and {y.shape}")
    return x @ y


def mul(a, b):
    if is_lin(a) and is_lin(b):
        if a.is_constant():
            return mul(a.const, b)
        if b.is_constant():
            return mul(a, b.const)
        raise NonlinearTerm("a product of two variables")
    if is_lin(a):
        return a.map(lambda v: _mmul(v, b))
    if is_lin(b):
        return b.map(lambda v: _mmul(a, v))
    return _mmul(a, b)


def elementwise(op: str, a, b):
    """``.*``, ``./``, ``.^`` (and ``/``, ``^`` with a numeric right side)."""
    if not (is_lin(a) or is_lin(b)):
        x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        _check_same(x.shape, y.shape, op)
        if op in ("*", ".*"):
            return x * y
        if op in ("/", "./"):
            return x / y
        return np.power(x, y)
    if op in ("*", ".*"):
        if is_lin(a) and is_lin(b):
            return mul(a, b)  # raises unless one is constant
        lin, num = (a, b) if is_lin(a) else (b, a)
        return lin.map(lambda v: v * np.asarray(num, dtype=float))
    if op in ("/", "./"):
        if is_lin(b):
            if b.is_constant():
                return elementwise(op, a, b.const)
            raise NonlinearTerm("a division by a variable")
        return a.map(lambda v: v / np.asarray(b, dtype=float))
    # power
    if is_lin(b) and not b.is_constant():
        raise NonlinearTerm("a variable in an exponent")
    expo = np.asarray(b.const if is_lin(b) else b, dtype=float)
    if np.all(expo == 1.0):
        return a
    if is_lin(a) and a.is_constant():
        return np.power(a.const, expo)
    raise NonlinearTerm("a power of a variable")


def div(a, b):
    return elementwise("/", a, b)


def index(a, key):
    return a.map(lambda v: v[key]) if is_lin(a) else np.asarray(a)[key]


def stack(items: list):
    """``{a, b, ...}``: a new leading dimension."""
    if not any(is_lin(x) for x in items):
        shapes = {np.shape(x) for x in items}
        if len(shapes) > 1:
            raise ShapeError(f"array constructor with elements of shapes {sorted(shapes)}")
        return np.array([np.asarray(x, dtype=float) for x in items], dtype=float)
    lins = [as_lin(x) for x in items]
    shapes = {x.shape for x in lins}
    if len(shapes) > 1:
        raise ShapeError(f"array constructor with elements of shapes {sorted(shapes)}")
    keys = sorted({k for x in lins for k in x.terms})
    zero = np.zeros(lins[0].shape)
    return Lin(np.stack([x.const for x in lins]), {k: np.stack([x.terms.get(k, zero) for x in lins]) for k in keys})


def concat_matrix(rows: list[list]):
    """``[a, b; c, d]``: scalars and vectors promoted to matrices (vectors as columns)."""

    def promote(x):
        if is_lin(x):
            return x.map(lambda v: _as_matrix(v))
        return _as_matrix(np.asarray(x, dtype=float))

    prow = [[promote(x) for x in row] for row in rows]
    if not any(is_lin(x) for row in prow for x in row):
        try:
            return np.vstack([np.hstack(row) for row in prow])
        except ValueError as exc:
            raise ShapeError(f"matrix constructor: {exc}") from None
    lins = [[as_lin(x) for x in row] for row in prow]
    keys = sorted({k for row in lins for x in row for k in x.terms})
    try:
        const = np.vstack([np.hstack([x.const for x in row]) for row in lins])
        terms = {k: np.vstack([np.hstack([x.terms.get(k, np.zeros(x.shape)) for x in row]) for row in lins])
                 for k in keys}
    except ValueError as exc:
        raise ShapeError(f"matrix constructor: {exc}") from None
    return Lin(const, terms)


def _as_matrix(v: np.ndarray) -> np.ndarray:
    if v.ndim == 0:
        return v.reshape(1, 1)
    if v.ndim == 1:
        return v.reshape(-1, 1)
    return v
