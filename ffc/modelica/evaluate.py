"""Linear equations of a flattened model -> state space -> ffcore model.

Every equation is evaluated to affine forms in the scalar unknowns (variable
elements and their derivatives, see :mod:`ffc.modelica.algebra`). Variables
that appear under ``der()`` are the states; the derivatives and all other
variables except the input are solved from the equations
(``M [der(x); w] = -(F x + G u)``), which must be as many as those unknowns
and non-singular: an index-1 linear DAE, the form of hand-written models,
MSL block diagrams and what ffc exports. The result is the state space
(A, B, C, D) in seconds, and from it (:func:`ffc.modelica.realize.zpk_from_ss`)
the poles, zeros and gain of an ``ffcore.model/1`` model.

Every problem found while reading the equations is collected and reported
together (the first few, each with its place), so that a user sees all the
nonlinear terms of a model at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ffcore.errors import ModelFileError
from ffcore.modelfile import SCHEMA, ModelData, parse_model

from . import algebra as L
from . import syntax as S
from .errors import ModelicaError, NonlinearModelError, NotSISOError, StructureError, where
from .expr import evaluate, render
from .flatten import FlatModel, FlatVar, Hooks, InstanceScope, expand_equations
from .realize import zpk_from_ss

__all__ = ["LinearSystem", "linear_system", "to_model_data"]

#: a residual constant term larger than this (relative to the equation's coefficients) is an offset
OFFSET_RTOL = 1e-12
#: reciprocal condition number below which the equations are called singular
RCOND_MIN = 1e-13
_MAX_REPORTED = 6


@dataclass(frozen=True)
class LinearSystem:
    """dx/dt = A x + B u, y = C x + D u [SI, time in seconds]."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    states: tuple[str, ...]
    input: FlatVar
    output: FlatVar
    notes: tuple[str, ...]


class _LinearHooks(Hooks):
    def __init__(self):
        super().__init__(variable=self._variable, der=self._der, delay=self._delay, time=self._time)

    @staticmethod
    def _variable(var: FlatVar, key, ref, scope):
        return L.index(L.Lin.unknown(var.ids), key) if key else L.Lin.unknown(var.ids)

    @staticmethod
    def _der(arg: S.Expr, value, scope):
        if not L.is_lin(value):
            return np.zeros(np.shape(value))
        terms = {}
        for k, v in value.terms.items():
            if k < 0:
                raise NonlinearModelError(f"{scope.at(arg.pos)}der(der(...)) in 'der({render(arg)})': a second "
                                          "derivative is not supported (write the model in first-order form)")
            terms[L.der_id(k)] = v
        return L.Lin(np.zeros(value.shape), terms)

    @staticmethod
    def _delay(call: S.Call, scope):
        raise NonlinearModelError(f"{scope.at(call.pos)}'{render(call)}': a time delay has no finite "
                                  "pole/zero model (not a finite-dimensional linear system)")

    @staticmethod
    def _time(pos: S.Pos, scope):
        raise NonlinearModelError(f"{scope.at(pos)}'time' in an equation: the model is time-varying")


def _rows_of(kind, a, b, scope: InstanceScope, pos: S.Pos, filename: str):
    """Scalar rows (coef dict, const) of one expanded equation."""
    at = where(filename, pos.line, pos.col)
    if kind == "rows":
        return a
    if kind == "bind":
        lhs = L.Lin.unknown(a.ids)
        rhs = evaluate(b, scope)
    elif kind == "connect":
        lhs, rhs = (_connector(r, scope) for r in (a, b))
    else:
        lhs, rhs = evaluate(a, scope), evaluate(b, scope)
    for side in (lhs, rhs):
        if isinstance(side, (str, bool)):
            raise ModelicaError(f"{at}an equation between non-Real values is not supported")
    res = L.sub(lhs, rhs)
    if not L.is_lin(res):
        res = L.as_lin(res)
    rows = res.rows()
    for coef, const in rows:
        scale = max([abs(c) for c in coef.values()] + [0.0])
        if not coef:
            raise StructureError(f"{at}an equation without variables ({'0 = 0' if const == 0 else 'inconsistent'})")
        if abs(const) > OFFSET_RTOL * scale:
            raise NonlinearModelError(f"{at}the equation has a constant term ({-const:.6g}): the model is affine "
                                      "(an offset), not linear")
    return [(coef, 0.0) for coef, _ in rows]


def _connector(ref: S.Ref, scope: InstanceScope):
    v = evaluate(ref, scope)
    if not L.is_lin(v):
        raise ModelicaError(f"{scope.at(ref.pos)}connect({render(ref)}, ...): not a variable")
    return v


def linear_system(flat: FlatModel) -> LinearSystem:
    """The state space of a flattened linear SISO model.

    Raises
    ------
    NonlinearModelError
        A nonlinear term, a delay, a time dependence or an offset (all listed, with places).
    NotSISOError
        Not exactly one input and one output.
    StructureError
        The equations do not determine the unknowns (count, singular, higher index).
    """
    flat.hooks = _LinearHooks()
    rows: list[tuple[dict, float, str]] = []
    problems: list[ModelicaError] = []
    try:
        for kind, a, b, scope, pos, filename in expand_equations(flat):
            try:
                for coef, const in _rows_of(kind, a, b, scope, pos, filename):
                    rows.append((coef, const, where(filename, pos.line, pos.col)))
            except NonlinearModelError as exc:
                problems.append(exc)
    finally:
        flat.hooks = None
    if problems:
        listed = "; ".join(str(p) for p in problems[:_MAX_REPORTED])
        more = f"; and {len(problems) - _MAX_REPORTED} more" if len(problems) > _MAX_REPORTED else ""
        raise NonlinearModelError(f"{flat.name} is not a linear model ({len(problems)} problem"
                                  f"{'s' if len(problems) > 1 else ''}): {listed}{more}")
    u_var, y_var = _io(flat)
    return _solve(flat, rows, u_var, y_var)


def _io(flat: FlatModel) -> tuple[FlatVar, FlatVar]:
    ins, outs = flat.inputs(), flat.outputs()
    if not ins and not outs:
        # a class holding one block and nothing else: that block's connectors are the model's
        subs = [m for m in flat.root.members.values() if not isinstance(m, FlatVar) and hasattr(m, "members")]
        own_vars = [m for m in flat.root.members.values() if isinstance(m, FlatVar)]
        if len(subs) == 1 and not own_vars:
            blk = subs[0]
            ins = [v for v in blk.members.values() if isinstance(v, FlatVar) and "input" in v.prefixes]
            outs = [v for v in blk.members.values() if isinstance(v, FlatVar) and "output" in v.prefixes]
            flat.notes.append(f"{flat.name} declares no input or output: the connectors of its only component "
                              f"{blk.path} are used")
    n_in = sum(int(np.prod(v.shape, dtype=int)) for v in ins)
    n_out = sum(int(np.prod(v.shape, dtype=int)) for v in outs)
    if n_in != 1 or n_out != 1:
        def names(vs):
            return ", ".join(v.path + (f"[{','.join(map(str, v.shape))}]" if v.shape else "") for v in vs) or "none"
        kind = "multi-input" if n_in > 1 else "multi-output" if n_out > 1 else "incomplete"
        raise NotSISOError(f"{flat.name} is a {kind} model ({n_in} input(s): {names(ins)}; {n_out} output(s): "
                           f"{names(outs)}); ffcore needs exactly one input and one output (SISO)")
    return ins[0], outs[0]


def _solve(flat: FlatModel, rows, u_var: FlatVar, y_var: FlatVar) -> LinearSystem:
    names = flat.scalar_names()
    u_id = int(np.ravel(u_var.ids)[0])
    y_id = int(np.ravel(y_var.ids)[0])
    ders = sorted({k for coef, _, _ in rows for k in coef if k < 0}, key=lambda d: L.var_of_der(d))
    states = [L.var_of_der(d) for d in ders]
    if u_id in states:
        raise StructureError(f"der() of the input {u_var.path} appears in the equations: the model is not proper")
    state_set = set(states)
    algebraic = [k for k in range(flat.n_scalars) if k not in state_set and k != u_id]
    unknowns = ders + algebraic
    if len(rows) != len(unknowns):
        raise StructureError(
            f"{flat.name} has {len(rows)} scalar equations for {len(unknowns)} unknowns "
            f"({len(states)} derivatives of states, {len(algebraic)} other variables): "
            + ("too many equations (over-determined)" if len(rows) > len(unknowns) else
               "too few equations (an unconnected input or a variable without equation?)"))
    col = {k: i for i, k in enumerate(unknowns)}
    scol = {k: i for i, k in enumerate(states)}
    n, ns = len(unknowns), len(states)
    M = np.zeros((n, n))
    F = np.zeros((n, ns + 1))
    for r, (coef, _, _) in enumerate(rows):
        for k, c in coef.items():
            if k in col:
                M[r, col[k]] += c
            elif k in scol:
                F[r, scol[k]] += c
            elif k == u_id:
                F[r, ns] += c
            else:
                raise StructureError(f"unknown {names[L.var_of_der(k)] if k < 0 else names[k]!r} in the equations")
    if n:
        # equilibrate rows and columns (powers of two), then solve
        rs = 2.0 ** -np.round(np.log2(np.maximum(np.max(np.abs(M), axis=1), 1e-300)))
        Mr = M * rs[:, None]
        cs = 2.0 ** -np.round(np.log2(np.maximum(np.max(np.abs(Mr), axis=0), 1e-300)))
        Ms = Mr * cs[None, :]
        if not np.all(np.isfinite(Ms)) or not 1.0 / np.linalg.cond(Ms) > RCOND_MIN:
            raise StructureError(_singular_message(flat, Ms, unknowns, names))
        X = -cs[:, None] * sla.solve(Ms, F * rs[:, None])
    else:
        X = np.zeros((0, ns + 1))
    A = X[:ns, :ns]
    B = X[:ns, ns:]
    if y_id in scol:
        C = np.zeros((1, ns))
        C[0, scol[y_id]] = 1.0
        D = np.zeros((1, 1))
    else:
        r = col[y_id]
        C = X[r:r + 1, :ns]
        D = X[r:r + 1, ns:]
    return LinearSystem(A, B, C, D, tuple(names[k] for k in states), u_var, y_var, tuple(flat.notes))


def _singular_message(flat: FlatModel, M: np.ndarray, unknowns: list[int], names: list[str]) -> str:
    _, s, vt = np.linalg.svd(M)
    null = vt[-1]
    involved = [unknowns[i] for i in np.argsort(-np.abs(null))[:4] if abs(null[i]) > 1e-8]
    label = [f"der({names[L.var_of_der(k)]})" if k < 0 else names[k] for k in involved]
    return (f"the equations of {flat.name} do not determine {', '.join(label)} (singular system: a higher-index "
            "model such as a derivative of an algebraic variable, or an algebraic loop that does not close)")


def to_model_data(system: LinearSystem, *, name: str, description: str = "", source: dict | None = None) -> ModelData:
    """The ffcore model (poles, zeros, gain) of a linear system, validated by :func:`ffcore.modelfile.parse_model`."""
    try:
        zpk = zpk_from_ss(system.A, system.B, system.C, system.D)
    except ValueError as exc:
        raise ModelicaError(f"{name}: {exc}") from None
    raw = {
        "schema": SCHEMA, "name": name, "description": description, "source": source or {},
        "input_unit": system.input.unit or "m", "output_unit": system.output.unit or "m",
        "poles_rad_s": [_enc(p) for p in zpk.poles], "zeros_rad_s": [_enc(z) for z in zpk.zeros],
        "gain_rad_s": zpk.gain,
    }
    try:
        return parse_model(raw)
    except ModelFileError as exc:
        raise ModelicaError(f"{name}: the imported model is not a valid ffcore model: {exc}") from None


def _enc(v: complex):
    v = complex(v)
    return float(v.real) if v.imag == 0 else {"re": float(v.real), "im": float(v.imag)}
