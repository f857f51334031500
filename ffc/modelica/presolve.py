"""Before the linear solve: variables the equations make constants, and what each equation reads.

Library blocks compute some coefficients as *variables*: MSL's
``LowpassButterworth`` has ``Real w0[m]``, ``D[m]``, ``k2[m]`` with equations
``k2 = ones(m)``, ``w0[i] = (polereal[i]^2 + poleimag[i]^2)*w`` and uses them
in products ``D[i]*w0[i]*x1[i]``. Such a variable is fixed by an equation that
reads nothing but parameters and other such constants; a Modelica tool
evaluates it once. :func:`propagate_constants` does the same: an equation
``v = expr`` (or ``expr = v``) whose other side evaluates to a number, with
``v`` not a state, makes ``v`` a constant, repeatedly until nothing changes.
Booleans set this way (MSL's ``Integrator.local_reset = false``) too.

:func:`structure_of` evaluates an equation with every variable zero to learn
which scalars it reads and how many scalar equations it is (for the
structural analysis of :mod:`ffc.modelica.structure`), and :func:`der_ids`
which scalars appear under ``der()``.
"""

from __future__ import annotations

import numpy as np

from . import algebra as L
from . import syntax as S
from .errors import ModelicaError
from .expr import evaluate
from .flatmodel import FlatModel, FlatVar, Hooks

__all__ = ["propagate_constants", "structure_of", "der_ids"]


class _NotConstant(Exception):
    pass


class _Target:
    """What a bare variable reference evaluates to while looking for ``v = expr``."""

    def __init__(self, var: FlatVar, key):
        self.var, self.key = var, key


class _ConstHooks(Hooks):
    def __init__(self, known: dict):
        super().__init__(variable=self._variable, der=self._der, delay=self._delay, time=self._time)
        self.known = known
        self.target_mode = False

    def _variable(self, var: FlatVar, key, ref, scope):
        if self.target_mode:
            return _Target(var, key)
        ids = var.ids[key] if key else var.ids
        flat_ids = [int(k) for k in np.ravel(ids)]
        if not all(k in self.known for k in flat_ids):
            raise _NotConstant()
        values = [self.known[k] for k in flat_ids]
        if var.kind == "Boolean" and np.ndim(ids) == 0:
            return bool(values[0])
        return np.reshape(np.asarray(values, dtype=float), np.shape(ids))

    def _der(self, arg, value, scope):
        raise _NotConstant()

    def _delay(self, call, scope):
        raise _NotConstant()

    def _time(self, pos, scope):
        raise _NotConstant()


def _target_of(expr: S.Expr, scope, hooks: _ConstHooks) -> _Target | None:
    if not isinstance(expr, S.Ref):
        return None
    hooks.target_mode = True
    try:
        t = evaluate(expr, scope)
    except (ModelicaError, ValueError, TypeError):
        return None
    finally:
        hooks.target_mode = False
    return t if isinstance(t, _Target) else None


def propagate_constants(flat: FlatModel, items: list, keep: set[int], states: set[int]) -> tuple[dict, list]:
    """(known values by scalar id, the equations left) for the expanded equations `items`.

    `keep` are scalars never made constant (the model's input and output);
    `states` those that appear under ``der()``.
    """
    known: dict[int, object] = {}
    hooks = _ConstHooks(known)
    saved, flat.hooks = flat.hooks, hooks
    left = list(items)
    try:
        progress = True
        while progress:
            progress = False
            rest = []
            for item in left:
                if _try_constant(item, hooks, known, keep, states):
                    progress = True
                else:
                    rest.append(item)
            left = rest
    finally:
        flat.hooks = saved
    return known, left


def _try_constant(item, hooks: _ConstHooks, known: dict, keep: set[int], states: set[int]) -> bool:
    kind, a, b, scope = item[:4]
    if kind == "bind":
        sides = [(_Target(a, ()), b)]
    elif kind == "residual":
        sides = [(_target_of(a, scope, hooks), b), (_target_of(b, scope, hooks), a)]
    else:
        return False
    for target, other in sides:
        if target is None:
            continue
        ids = np.asarray(target.var.ids[target.key] if target.key else target.var.ids)
        flat_ids = [int(k) for k in np.ravel(ids)]
        if any(k in keep or k in states or k in known for k in flat_ids):
            continue
        try:
            with np.errstate(all="ignore"):
                value = evaluate(other, scope)
        except (_NotConstant, ModelicaError, ValueError, TypeError, L.ShapeError):
            continue
        if L.is_lin(value) or isinstance(value, str):
            continue
        if isinstance(value, (bool, np.bool_)):
            if target.var.kind != "Boolean":
                continue
            values = [bool(value)] * len(flat_ids)
        else:
            arr = np.asarray(value, dtype=float)
            if arr.shape not in ((), ids.shape) or not np.all(np.isfinite(arr)):
                continue
            values = list(np.broadcast_to(arr, ids.shape).ravel())
        for k, v in zip(flat_ids, values):
            known[k] = v
        return True
    return False


class _ReadHooks(Hooks):
    """Every variable zero; records the scalars read (and those read under der())."""

    def __init__(self, known: dict):
        super().__init__(variable=self._variable, der=self._der, delay=self._delay, time=self._time)
        self.known = known
        self.read: set[int] = set()
        self.under_der: set[int] = set()

    def _variable(self, var: FlatVar, key, ref, scope):
        ids = var.ids[key] if key else var.ids
        self.read.update(int(k) for k in np.ravel(ids))
        if var.kind == "Boolean" and np.ndim(ids) == 0:
            return bool(self.known.get(int(ids), False))
        return np.reshape(np.asarray([self.known.get(int(k), 0.0) for k in np.ravel(ids)], dtype=float),
                          np.shape(ids))

    def _der(self, arg, value, scope):
        outer, self.read = self.read, set()
        try:
            evaluate(arg, scope)
        finally:
            self.under_der |= self.read
            self.read = outer | self.read
        return np.zeros(np.shape(value))

    def _delay(self, call, scope):
        return np.zeros(np.shape(evaluate(call.args[0], scope))) if call.args else 0.0

    def _time(self, pos, scope):
        return np.asarray(0.0)


def _read(flat: FlatModel, item, known: dict):
    kind, a, b, scope = item[:4]
    hooks = _ReadHooks(known)
    saved, flat.hooks = flat.hooks, hooks
    try:
        with np.errstate(all="ignore"):
            if kind == "bind":
                hooks.read.update(int(k) for k in np.ravel(a.ids))
                size = int(np.size(a.ids))
                evaluate(b, scope)
            else:
                lhs, rhs = evaluate(a, scope), evaluate(b, scope)
                size = max(int(np.size(lhs)) if not isinstance(lhs, str) else 1,
                           int(np.size(rhs)) if not isinstance(rhs, str) else 1)
    except (ModelicaError, ValueError, TypeError, L.ShapeError):
        return None
    finally:
        flat.hooks = saved
    return hooks, size


def structure_of(flat: FlatModel, item, known: dict) -> tuple[frozenset[int], int] | None:
    """(scalars read, except known constants; number of scalar equations) of one expanded equation, or None.

    When the equation cannot be evaluated even with zeros (a call of an
    external function, say), every variable reference in it is read on its
    own, and the equation counts as one scalar equation per element of its
    left-hand side when that evaluates, else one.
    """
    got = _read(flat, item, known)
    if got is not None:
        hooks, size = got
        return frozenset(k for k in hooks.read if k not in known), size
    kind, a, b, scope = item[:4]
    if kind != "residual":
        return None
    hooks = _ReadHooks(known)
    saved, flat.hooks = flat.hooks, hooks
    size = 1
    try:
        for side in (a, b):
            for ref in _refs(side):
                try:
                    value = evaluate(ref, scope)
                except (ModelicaError, ValueError, TypeError, L.ShapeError):
                    continue
                if side is a and ref is a:
                    size = max(1, int(np.size(value)))
    finally:
        flat.hooks = saved
    return frozenset(k for k in hooks.read if k not in known), size


def _refs(expr):
    """Every variable reference in an expression (not the names of called functions)."""
    stack = [expr]
    while stack:
        e = stack.pop()
        if isinstance(e, S.Ref):
            yield e
            for _, subs in e.parts:
                stack.extend(subs)
        elif isinstance(e, S.Call):
            stack.extend(e.args)
            stack.extend(v for _, v in e.named)
        elif isinstance(e, (S.Unary,)):
            stack.append(e.operand)
        elif isinstance(e, S.Binary):
            stack.extend((e.left, e.right))
        elif isinstance(e, S.IfExpr):
            for c, v in e.branches:
                stack.extend((c, v))
            stack.append(e.otherwise)
        elif isinstance(e, S.Range):
            stack.extend(x for x in (e.start, e.step, e.stop) if x is not None)
        elif isinstance(e, S.ArrayCons):
            stack.extend(e.items)
        elif isinstance(e, S.MatrixCons):
            stack.extend(x for row in e.rows for x in row)


def der_ids(flat: FlatModel, items: list) -> set[int]:
    """The scalars that appear under ``der()`` in the expanded equations `items`."""
    out: set[int] = set()
    for item in items:
        got = _read(flat, item, {})
        if got is not None:
            out |= got[0].under_der
    return out
