"""Linear equations of a flattened model -> state space -> ffcore model.

Every equation is evaluated to affine forms in the scalar unknowns (variable
elements and their derivatives, see :mod:`ffc.modelica.algebra`). Variables
that appear under ``der()`` are the states. Equations the output does not
depend on are left out first (:mod:`ffc.modelica.structure`: a component's
loss power, a Boolean reset flag), so that only the equations that determine
the output must be linear. Then the derivatives and the other unknowns are
solved from the equations (``M [der(x); w] = -(F x + G u)``), which must be as
many as those unknowns: an index-1 linear DAE (hand-written models, block
diagrams, what ffc exports) is solved directly; a higher-index one (a
mechanical model whose spring elongation is differentiated) is reduced
exactly as a descriptor system (:mod:`ffc.modelica.descriptor`). The result
is the state space (A, B, C, D) in seconds, and from it
(:func:`ffc.modelica.realize.zpk_from_ss`) the poles, zeros and gain of an
``ffcore.model/1`` model.

Every problem found while reading the equations is collected and reported
together (the first few, each with its place and, inside a library block,
the component it belongs to), so that a user sees all the nonlinear terms of
a model at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ffcore.errors import ModelFileError
from ffcore.modelfile import SCHEMA, ModelData, parse_model

from . import algebra as L
from . import syntax as S
from .descriptor import descriptor_to_state_space, descriptor_zeros
from .errors import (
    MissingValueError,
    ModelicaError,
    NonlinearModelError,
    NotSISOError,
    StructureError,
    UnsupportedConstructError,
    where,
)
from .expr import evaluate, render
from .flatmodel import FlatModel, FlatVar, Hooks, ModelScope, expand_equations
from .presolve import der_ids, propagate_constants, structure_of
from .realize import zpk_from_ss
from .structure import relevant_rows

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
    zeros: np.ndarray | None = None   # [rad/s] when computed from a descriptor form (else from A, B, C, D)


class _LinearHooks(Hooks):
    def __init__(self, known: dict):
        super().__init__(variable=self._variable, der=self._der, delay=self._delay, time=self._time)
        self.known = known

    def _variable(self, var: FlatVar, key, ref, scope):
        ids = np.asarray(var.ids[key] if key else var.ids)
        flat_ids = [int(k) for k in np.ravel(ids)]
        if self.known and all(k in self.known for k in flat_ids):   # a constant computed by an equation
            values = [self.known[k] for k in flat_ids]
            if var.kind == "Boolean" and ids.ndim == 0:
                return bool(values[0])
            return np.reshape(np.asarray(values, dtype=float), ids.shape)
        if var.kind != "Real":
            raise NonlinearModelError(f"{scope.at(ref.pos)}the {var.kind} variable {var.path!r} switches between "
                                      "equations (an event, a mode): not a linear model")
        lin = L.Lin.unknown(ids)
        if self.known:
            for pos, k in np.ndenumerate(ids):
                if int(k) in self.known:
                    lin.const[pos] = float(self.known[int(k)])
                    del lin.terms[int(k)]
        return lin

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


def _rows_of(kind, a, b, scope: ModelScope, pos: S.Pos, filename: str):
    """Scalar rows (coef dict, const) of one expanded equation."""
    at = where(filename, pos.line, pos.col)
    if kind == "bind":
        lhs = L.Lin.unknown(a.ids)
        rhs = evaluate(b, scope)
    elif kind == "connect":
        lhs, rhs = (_connector(r, scope) for r in (a, b))
    else:
        lhs, rhs = evaluate(a, scope), evaluate(b, scope)
    for side in (lhs, rhs):
        if isinstance(side, (str, bool)):
            raise UnsupportedConstructError(f"{at}an equation between non-Real values ({render(a) if kind != 'bind' else a.path} = "
                                            f"{render(b)}) in the part of the model the output depends on")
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


def _connector(ref: S.Ref, scope: ModelScope):
    v = evaluate(ref, scope)
    if not L.is_lin(v):
        raise ModelicaError(f"{scope.at(ref.pos)}connect({render(ref)}, ...): not a variable")
    return v


#: errors of one equation that matter only if the output depends on it
_DEFERRED = (NonlinearModelError, UnsupportedConstructError, MissingValueError)


def linear_system(flat: FlatModel) -> LinearSystem:
    """The state space of a flattened linear SISO model.

    Raises
    ------
    NonlinearModelError
        A nonlinear term, a delay, a time dependence or an offset in an
        equation the output depends on (all listed, with places).
    NotSISOError
        Not exactly one input and one output.
    StructureError
        The equations do not determine the unknowns (count, singular).
    """
    u_var, y_var = _io(flat)
    u_ids = {int(k) for k in np.ravel(u_var.ids)}
    y_ids = {int(k) for k in np.ravel(y_var.ids)}
    items = list(expand_equations(flat))
    known, items = propagate_constants(flat, items, u_ids | y_ids, der_ids(flat, items))
    flat.hooks = _LinearHooks(known)
    linear: list[tuple[dict, str, str]] = []         # (coef, place, origin)
    deferred: list[tuple[Exception, tuple, str]] = []  # (error, expanded equation, origin)
    try:
        for item in items:
            kind, a, b, scope, pos, filename, origin = item
            try:
                for coef, _ in _rows_of(kind, a, b, scope, pos, filename):
                    linear.append((coef, where(filename, pos.line, pos.col), origin))
            except _DEFERRED as exc:
                deferred.append((exc, item, origin))
    finally:
        flat.hooks = None
    rows, unused = _prune(flat, linear, deferred, u_ids | set(known), int(np.ravel(y_var.ids)[0]), known)
    if unused:
        head, rest = unused[0], unused[1:]
        shown = "; ".join(rest[:_MAX_REPORTED]) + ("; ..." if len(rest) > _MAX_REPORTED else "")
        flat.notes.append(head + (f": {shown}" if shown else ""))
    return _solve(flat, rows, u_var, y_var)


def _prune(flat: FlatModel, linear, deferred, u_ids: set[int], y_id: int, known: dict):
    """The linear rows that determine the output, and where the others were; raise for a problem among them."""
    def unknowns(keys):
        return frozenset(L.var_of_der(k) if k < 0 else k for k in keys) - u_ids

    cols = [k for k in range(flat.n_scalars) if k not in u_ids]
    col_of = {k: i for i, k in enumerate(cols)}
    struct_rows = [frozenset(col_of[k] for k in unknowns(coef)) for coef, _, _ in linear]
    owner = [("linear", i) for i in range(len(linear))]
    structures = [structure_of(flat, item, known) for _, item, _ in deferred]
    keep = None
    if all(st is not None for st in structures) and y_id in col_of:
        for j, (read, size) in enumerate(structures):
            struct_rows.extend([frozenset(col_of[k] for k in read if k in col_of)] * size)
            owner.extend([("deferred", j)] * size)
        keep = relevant_rows(struct_rows, len(cols), {col_of[y_id]})
    if keep is None:   # structure unknown or not a complete matching: every equation counts
        keep = set(range(len(owner)))
        bad = list(range(len(deferred)))
    else:
        bad = sorted({owner[r][1] for r in keep if owner[r][0] == "deferred"})
    if bad:
        nonlinear = [j for j in bad if isinstance(deferred[j][0], NonlinearModelError)]
        if not nonlinear:   # e.g. a missing parameter value: its own error, with the component
            exc, _, origin = deferred[bad[0]]
            raise type(exc)(_with_component(flat, exc, origin)) from None
        ordered = nonlinear + [j for j in bad if j not in nonlinear]
        groups: dict[str, list[str]] = {}      # by the component the user declared (or the model itself)
        for j in ordered:
            exc, _, origin = deferred[j]
            groups.setdefault(flat.component_of(origin), []).append(str(exc))
        parts = []
        for head, msgs in list(groups.items())[:_MAX_REPORTED]:
            shown = "; ".join(msgs[:3]) + (f"; and {len(msgs) - 3} more there" if len(msgs) > 3 else "")
            parts.append(f"{head}{shown}")
        more = f"; and {len(groups) - _MAX_REPORTED} more components" if len(groups) > _MAX_REPORTED else ""
        raise NonlinearModelError(f"{flat.name} is not a linear model ({len(ordered)} problem"
                                  f"{'s' if len(ordered) > 1 else ''} in equations the output depends on): "
                                  f"{' | '.join(parts)}{more}")
    kept = sorted(owner[r][1] for r in keep if owner[r][0] == "linear")
    n_linear = len(linear) - len(set(kept))
    unused = [f"{len(deferred) + n_linear} equation(s) the output does not depend on were left out"
              + (f" ({n_linear} linear: aliases, unused outputs)" if n_linear else "")] if deferred or n_linear else []
    unused += [_with_component(flat, exc, origin) for exc, _, origin in deferred]
    return [linear[i][0] for i in kept], unused


def _with_component(flat: FlatModel, exc: Exception, origin: str) -> str:
    """The message of `exc`, led by the place where the user declared the component it comes from."""
    return f"{flat.component_of(origin)}{exc}"


def _io(flat: FlatModel) -> tuple[FlatVar, FlatVar]:
    ins, outs = flat.inputs(), flat.outputs()
    if not ins and not outs and flat.lone_component is not None:
        name, u, y = flat.lone_component
        ins, outs = [u], [y]
        flat.notes.append(f"{flat.name} declares no input or output: the connectors of its only component "
                          f"{name} are used")
    n_in = sum(int(np.prod(v.shape, dtype=int)) for v in ins)
    n_out = sum(int(np.prod(v.shape, dtype=int)) for v in outs)
    if n_in != 1 or n_out != 1:
        def names(vs):
            return ", ".join(v.path + (f"[{','.join(map(str, v.shape))}]" if v.shape else "") for v in vs) or "none"
        kind = "multi-input" if n_in > 1 else "multi-output" if n_out > 1 else "incomplete"
        raise NotSISOError(f"{flat.name} is a {kind} model ({n_in} input(s): {names(ins)}; {n_out} output(s): "
                           f"{names(outs)}); ffcore needs exactly one input and one output (SISO)")
    return ins[0], outs[0]


def _solve(flat: FlatModel, rows: list[dict], u_var: FlatVar, y_var: FlatVar) -> LinearSystem:
    names = flat.scalar_names()
    u_id = int(np.ravel(u_var.ids)[0])
    y_id = int(np.ravel(y_var.ids)[0])
    ders = sorted({k for coef in rows for k in coef if k < 0}, key=lambda d: L.var_of_der(d))
    states = [L.var_of_der(d) for d in ders]
    if u_id in states:
        raise StructureError(f"der() of the input {u_var.path} appears in the equations: the model is not proper")
    state_set = set(states)
    used = {L.var_of_der(k) if k < 0 else k for coef in rows for k in coef} | {y_id}
    algebraic = [k for k in sorted(used) if k not in state_set and k != u_id]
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
    for r, coef in enumerate(rows):
        for k, c in coef.items():
            if k in col:
                M[r, col[k]] += c
            elif k in scol:
                F[r, scol[k]] += c
            elif k == u_id:
                F[r, ns] += c
            else:
                raise StructureError(f"unknown {names[L.var_of_der(k)] if k < 0 else names[k]!r} in the equations")
    notes = list(flat.notes)
    if n:
        # equilibrate rows and columns (powers of two), then solve
        rs = 2.0 ** -np.round(np.log2(np.maximum(np.max(np.abs(M), axis=1), 1e-300)))
        Mr = M * rs[:, None]
        cs = 2.0 ** -np.round(np.log2(np.maximum(np.max(np.abs(Mr), axis=0), 1e-300)))
        Ms = Mr * cs[None, :]
        if not np.all(np.isfinite(Ms)) or not 1.0 / np.linalg.cond(Ms) > RCOND_MIN:
            A, B, C, D, zeros = _descriptor(flat, rows, states, algebraic, u_id, y_id, Ms, unknowns, names)
            notes.append(f"{flat.name}: the equations are a higher-index DAE ({len(states)} variables under der(), "
                         f"{A.shape[0]} of them independent); reduced exactly as a descriptor system")
            return LinearSystem(A, B, C, D, tuple(names[k] for k in states[:A.shape[0]]), u_var, y_var, tuple(notes),
                                zeros)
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
    return LinearSystem(A, B, C, D, tuple(names[k] for k in states), u_var, y_var, tuple(notes))


def _descriptor(flat, rows, states, algebraic, u_id, y_id, Ms, unknowns, names):
    """E z' + A0 z + b u = 0 over every unknown z (states and algebraic), reduced by :mod:`descriptor`."""
    z = states + algebraic
    zc = {k: i for i, k in enumerate(z)}
    n = len(z)
    E = np.zeros((len(rows), n))
    A0 = np.zeros((len(rows), n))
    b = np.zeros(len(rows))
    for r, coef in enumerate(rows):
        for k, c in coef.items():
            if k < 0:
                E[r, zc[L.var_of_der(k)]] += c
            elif k == u_id:
                b[r] += c
            else:
                A0[r, zc[k]] += c
    if E.shape[0] != n:
        raise StructureError(f"{flat.name}: {E.shape[0]} equations for {n} unknowns")
    Cz = np.zeros(n)
    Cz[zc[y_id]] = 1.0
    try:
        return descriptor_to_state_space(E, -A0, -b, Cz) + (descriptor_zeros(E, -A0, -b, Cz),)
    except ValueError as exc:
        if "singular" in str(exc):
            raise StructureError(_singular_message(flat, Ms, unknowns, names)) from None
        raise StructureError(f"{flat.name}: {exc}") from None


def _singular_message(flat: FlatModel, M: np.ndarray, unknowns: list[int], names: list[str]) -> str:
    _, s, vt = np.linalg.svd(M)
    null = vt[-1]
    involved = [unknowns[i] for i in np.argsort(-np.abs(null))[:4] if abs(null[i]) > 1e-8]
    label = [f"der({names[L.var_of_der(k)]})" if k < 0 else names[k] for k in involved]
    return (f"the equations of {flat.name} do not determine {', '.join(label)} (singular system: the equations "
            "are dependent, or an algebraic loop does not close)")


def to_model_data(system: LinearSystem, *, name: str, description: str = "", source: dict | None = None) -> ModelData:
    """The ffcore model (poles, zeros, gain) of a linear system, validated by :func:`ffcore.modelfile.parse_model`."""
    try:
        zpk = zpk_from_ss(system.A, system.B, system.C, system.D, zeros=system.zeros)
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
