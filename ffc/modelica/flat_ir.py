"""Read the flat model rumoca writes (``Model.to_dict("flat")``) as a :class:`~ffc.modelica.flatmodel.FlatModel`.

rumoca's flat model lists every variable by its flattened name
(``ctrl.I.k``, ``G[2].a``) with its dimensions, variability, causality,
binding and start value, and every equation as a residual expression tree
with the source span it came from and the component it belongs to. This
module turns the expression trees into :mod:`ffc.modelica.syntax` nodes
(rumoca's ``Binary{op: "Mul"}`` into ``Binary("*")``, ``BuiltinCall{Der}``
into ``der(...)``, ``Array{kind: "Vertical"}`` into a matrix constructor ...),
so that ffcore's one evaluator (:mod:`ffc.modelica.expr`) reads them as it
reads the user's own equations, and spans into file, line and column through
rumoca's source map.

Parameters are evaluated on demand (cycles detected), from their binding;
a parameter declared ``fixed = false`` takes its value from the initial
equation that assigns it (MSL's ``Filter`` computes its coefficients so, with
functions that :mod:`ffc.modelica.functions` runs). Enumeration literals
evaluate to their names. Initial equations are otherwise not used: an
imported model is taken from rest.
"""

from __future__ import annotations

import bisect

import numpy as np

from . import syntax as S
from .compiler import FlatIR
from .errors import MissingValueError, ModelicaError, StructureError, UnsupportedConstructError, where
from .expr import evaluate, render
from .flatmodel import FlatEquation, FlatModel, FlatVar, ModelScope
from .functions import (
    Assert,
    Assign,
    Break,
    CallAssign,
    For,
    Function,
    If,
    Param,
    Return,
    While,
    call_function,
)

__all__ = ["flat_model", "IRScope"]

_BINARY = {"Add": "+", "Sub": "-", "Mul": "*", "Div": "/", "Exp": "^", "AddElem": ".+", "SubElem": ".-",
           "MulElem": ".*", "DivElem": "./", "ExpElem": ".^", "Eq": "==", "Neq": "<>", "Lt": "<", "Le": "<=",
           "Gt": ">", "Ge": ">=", "And": "and", "Or": "or"}
_UNARY = {"Minus": "-", "Plus": "+", "Not": "not"}
#: rumoca's built-in call names that are not the Modelica name with a lower-case first letter
_BUILTIN = {"Integer": "integer", "NoEvent": "noEvent", "OuterProduct": "outerProduct"}


class _Places:
    """Span -> (file, Pos) through the line starts the compiler kept."""

    def __init__(self, sources: dict):
        self.sources = sources

    def __call__(self, span) -> tuple[str, S.Pos]:
        if not isinstance(span, dict) or str(span.get("source")) not in self.sources:
            return "<rumoca>", S.Pos(0, 0)
        path, starts = self.sources[str(span["source"])]
        line = bisect.bisect_right(starts, span["start"])
        return path, S.Pos(line, span["start"] - starts[line - 1] + 1)


class _Converter:
    """rumoca expression trees -> :mod:`syntax` nodes."""

    def __init__(self, places: _Places):
        self.places = places

    def pos(self, node) -> S.Pos:
        return self.places(node.get("span") if isinstance(node, dict) else None)[1]

    def expr(self, node) -> S.Expr:
        (kind, v), = node.items()
        pos = self.pos(v)
        build = getattr(self, "_" + kind, None)
        return build(v, pos) if build is not None else S.Opaque(pos, f"rumoca's {kind} expression")

    # one method per rumoca node kind, named after it
    def _Literal(self, v, pos):
        (t, x), = v["value"].items()
        if t == "Boolean":
            return S.Bool(pos, bool(x))
        if t == "String":
            return S.Str(pos, x)
        return S.Num(pos, float(x), t == "Integer")

    def _VarRef(self, v, pos):
        return S.Ref(pos, ((v["name"]["name"], self.subs(v.get("subscripts") or [])),))

    def _Binary(self, v, pos):
        op = _BINARY.get(v["op"])
        if op is None:
            return S.Opaque(pos, f"the operator {v['op']}")
        return S.Binary(pos, op, self.expr(v["lhs"]), self.expr(v["rhs"]))

    def _Unary(self, v, pos):
        return S.Unary(pos, _UNARY.get(v["op"], v["op"]), self.expr(v["rhs"]))

    def _BuiltinCall(self, v, pos):
        name = _BUILTIN.get(v["function"], v["function"][:1].lower() + v["function"][1:])
        return S.Call(pos, name, tuple(self.expr(a) for a in v["args"]))

    def _FunctionCall(self, v, pos):
        return S.Call(pos, v["name"]["name"], tuple(self.expr(a) for a in v["args"]))

    def _If(self, v, pos):
        return S.IfExpr(pos, tuple((self.expr(c), self.expr(x)) for c, x in v["branches"]), self.expr(v["else_branch"]))

    def _Range(self, v, pos):
        return S.Range(pos, self.expr(v["start"]), self.expr(v["step"]) if v.get("step") else None, self.expr(v["end"]))

    def _Array(self, v, pos):
        items = tuple(self.expr(a) for a in v["elements"])
        if v.get("kind") == "Horizontal":            # [a, b]
            return S.MatrixCons(pos, (items,))
        if v.get("kind") == "Vertical":              # [a, b; c, d]: rows of horizontal arrays
            return S.MatrixCons(pos, tuple(x.rows[0] if isinstance(x, S.MatrixCons) and len(x.rows) == 1 else (x,)
                                           for x in items))
        return S.ArrayCons(pos, items)

    def _ArrayComprehension(self, v, pos):
        indices = tuple((i["ident"], self.expr(i["range"])) for i in v.get("indices", []))
        return S.ArrayCons(pos, (self.expr(v["expr"]),), iterator=indices)

    def _Index(self, v, pos):
        base = self.expr(v["base"])
        if isinstance(base, S.Ref) and not base.parts[-1][1]:
            name, _ = base.parts[-1]
            return S.Ref(pos, base.parts[:-1] + ((name, self.subs(v["subscripts"])),))
        return S.Opaque(pos, "a subscripted expression")

    def _Tuple(self, v, pos):
        return S.Opaque(pos, "a list of outputs")

    def subs(self, subs) -> tuple:
        out = []
        for s in subs:
            (kind, v), = s.items()
            if kind == "Index":
                out.append(S.Num(S.Pos(0, 0), float(v["value"]), True))
            elif kind == "Expr":
                out.append(self.expr(v["expr"]))
            elif kind == "Colon":
                out.append(S.Colon(self.pos(v)))
            else:
                out.append(S.Opaque(S.Pos(0, 0), f"rumoca's {kind} subscript"))
        return tuple(out)

    def comp(self, c) -> S.Ref:
        parts = tuple((p["ident"], self.subs(p.get("subs") or [])) for p in c["parts"])
        if len(parts) > 1:   # a.b in a function: records are not run
            return S.Ref(S.Pos(0, 0), ((".".join(n for n, _ in parts), parts[-1][1]),))
        return S.Ref(S.Pos(0, 0), parts)

    def statements(self, body) -> tuple:
        out = []
        for st in body or []:
            (kind, v), = st.items()
            pos = self.pos(v)
            if kind == "Assignment":
                out.append(Assign(pos, self.comp(v["comp"]), self.expr(v["value"])))
            elif kind == "FunctionCall":
                call = S.Call(pos, v["comp"]["name"], tuple(self.expr(a) for a in v["args"]))
                targets = tuple(self.comp(o) if o else None for o in v.get("outputs") or [])
                out.append(CallAssign(pos, targets, call))
            elif kind == "For":
                out.append(For(pos, tuple((i["ident"], self.expr(i["range"])) for i in v["indices"]),
                               self.statements(v["equations"])))
            elif kind == "While":
                out.append(While(pos, self.expr(v["cond"]), self.statements(v.get("stmts") or v.get("equations"))))
            elif kind == "If":
                out.append(If(pos, tuple((self.expr(b["cond"]), self.statements(b["stmts"])) for b in v["cond_blocks"]),
                              self.statements(v.get("else_block"))))
            elif kind == "Break":
                out.append(Break(pos))
            elif kind == "Return":
                out.append(Return(pos))
            elif kind == "Assert":
                out.append(Assert(pos, self.expr(v["condition"]), self.expr(v["message"])))
            else:
                raise UnsupportedConstructError(f"a {kind} statement in a function is not supported")
        return tuple(out)

    def function(self, raw: dict) -> Function:
        def params(items):
            out = []
            for p in items:
                dims = tuple(S.Colon(S.Pos(0, 0)) if "Colon" in d else
                             (S.Num(S.Pos(0, 0), float(d["Index"]["value"]), True) if "Index" in d
                              else self.expr(d["Expr"]["expr"])) for d in p.get("shape_expr") or [])
                out.append(Param(p["name"], dims, self.expr(p["default"]) if p.get("default") else None,
                                 p.get("type_name") or "Real"))
            return tuple(out)

        filename, _ = self.places(raw.get("span"))
        return Function(raw["name"], params(raw["inputs"]), params(raw["outputs"]), params(raw["locals"]),
                        self.statements(raw["body"]), filename, external=raw.get("external") is not None)


class _Parameter:
    __slots__ = ("name", "binding", "filename", "pos", "dims", "kind", "fixed", "start", "value", "state")

    def __init__(self, name, binding, filename, pos, dims, kind, fixed, start):
        self.name, self.binding, self.filename, self.pos = name, binding, filename, pos
        self.dims, self.kind, self.fixed, self.start = dims, kind, fixed, start
        self.value = None
        self.state = 0   # 0 not evaluated, 1 being evaluated, 2 done


class _Model:
    """What the names of a rumoca flat model mean: variables, parameters, enumeration literals, functions."""

    def __init__(self, flat: FlatModel, raw: dict, conv: _Converter):
        self.flat, self.raw, self.conv = flat, raw, conv
        self.vars: dict[str, FlatVar] = {}
        self.params: dict[str, _Parameter] = {}
        self.enum_literals = set(raw.get("enum_literal_ordinals") or {})
        self.functions: dict[str, Function] = {}
        self._function_raw = raw.get("functions") or {}
        self.initial: dict[str, tuple] = {}      # parameter -> (initial equation rhs, output index, file)

    # -- functions
    def function(self, name: str):
        fn = self.functions.get(name)
        if fn is None:
            raw = self._function_raw.get(name)
            if raw is None:
                return None
            fn = self.functions[name] = self.conv.function(raw)
        return lambda args, nout=1: call_function(fn, list(args), self, nout=nout, at=f"{fn.filename}: ")

    def constant(self, name: str, ref: S.Ref):
        if name in self.params:
            return self.param_value(self.params[name])
        if name in self.enum_literals:
            return name
        raise ModelicaError(f"'{render(ref)}' is not known inside a function")

    # -- parameters
    def param_value(self, p: _Parameter):
        if p.state == 2:
            return p.value
        at = where(p.filename, p.pos.line, p.pos.col)
        if p.state == 1:
            raise StructureError(f"{at}the value of parameter {p.name!r} depends on itself")
        p.state = 1
        try:
            if p.binding is not None:
                value = evaluate(p.binding, IRScope(self, p.filename, params_only=True))
            elif p.fixed is False and p.name in self.initial:
                rhs, index, filename = self.initial[p.name]
                value = self._from_initial(rhs, index, filename)
            else:
                hint = f" (only a start value, {render(p.start)})" if p.start is not None else ""
                raise MissingValueError(f"{at}parameter {p.name!r} has no value{hint}; give it one with "
                                        "'= ...' or a modification")
        finally:
            p.state = 0
        if p.kind in ("Real", "Integer"):
            if isinstance(value, (str, bool)):
                raise ModelicaError(f"{at}parameter {p.name!r} is a {p.kind} but its value is {value!r}")
            value = np.asarray(value, dtype=float)
            if p.dims and value.ndim == 0:
                value = np.full(tuple(p.dims), float(value))
            if not np.all(np.isfinite(value)):
                raise ModelicaError(f"{at}parameter {p.name!r} has a non-finite value")
        p.value, p.state = value, 2
        return value

    def _from_initial(self, rhs: S.Expr, index: int, filename: str):
        scope = IRScope(self, filename, params_only=True)
        if isinstance(rhs, S.Call) and self.function(rhs.func) is not None:
            args = [evaluate(a, scope) for a in rhs.args]
            out = self.function(rhs.func)(args, nout=index + 1)
            return out[index] if isinstance(out, tuple) else out
        if index != 0:
            raise UnsupportedConstructError(f"{scope.at(rhs.pos)}a list of outputs from '{render(rhs)}'")
        return evaluate(rhs, scope)


class IRScope(ModelScope):
    """Names in a rumoca flat model: flattened variable and parameter names, loop indices, literals."""

    def __init__(self, model: _Model, filename: str, loop: dict | None = None, *, params_only: bool = False):
        self.model, self.flat, self.filename = model, model.flat, filename
        self.loop = loop or {}
        self.params_only = params_only

    def with_loop(self, loop: dict, *, params_only: bool) -> "IRScope":
        return IRScope(self.model, self.filename, loop, params_only=params_only)

    def function(self, name: str):
        return self.model.function(name)

    def ref(self, ref: S.Ref):
        name, subs = ref.parts[-1] if len(ref.parts) == 1 else (ref.dotted, ref.parts[-1][1])
        m = self.model
        if name in self.loop:
            return self.subscripted(self.loop[name], subs, ref)
        var = m.vars.get(name)
        if var is not None:
            h = self.hooks
            if h is None or h.variable is None:
                raise ModelicaError(f"{self.at(ref.pos)}'{render(ref)}' is a variable: a parameter value, an "
                                    "array size or a condition cannot depend on it")
            return h.variable(var, self.key(subs, var.shape, ref), ref, self)
        p = m.params.get(name)
        if p is not None:
            return self.subscripted(m.param_value(p), subs, ref)
        if name in m.enum_literals:
            return name
        raise ModelicaError(f"{self.at(ref.pos)}unknown name '{render(ref)}' in the flat model")

def _is_param(v: dict) -> bool:
    var = v.get("variability")
    return isinstance(var, dict) and ("Parameter" in var or "Constant" in var)


def _causality(v: dict) -> str:
    c = v.get("causality")
    if isinstance(c, dict):
        return "input" if "Input" in c else "output" if "Output" in c else ""
    return ""


def _top(name: str) -> bool:
    depth = 0
    for ch in name:
        depth += ch == "["
        depth -= ch == "]"
        if ch == "." and depth == 0:
            return False
    return True


def flat_model(ir: FlatIR, *, name: str, components: dict, filename: str) -> FlatModel:
    """The :class:`FlatModel` of a model rumoca flattened (see the module doc).

    Parameters
    ----------
    ir : FlatIR
        What :func:`ffc.modelica.compiler.compile_flat` returned.
    name : str
        The model's name (for messages).
    components : dict
        The model's own components: name -> (class name, Pos of the declaration in `filename`).
    filename : str
        The user's file (for messages).
    """
    raw = ir.flat
    places = _Places(ir.sources)
    conv = _Converter(places)
    flat = FlatModel(name, filename, components=dict(components), source="rumoca")
    model = _Model(flat, raw, conv)
    types = raw.get("variable_type_names") or {}
    lone = ir.lone_component
    for vname, v in raw["variables"].items():
        span = v.get("source_span")
        fname, pos = places(span)
        dims = tuple(int(d) for d in v.get("dims") or [])
        kind = types.get(vname, "Real")
        if _is_param(v):
            binding = conv.expr(v["binding"]) if v.get("binding") else None
            start = conv.expr(v["start"]) if v.get("start") else None
            fixed = v.get("fixed")
            fixed = fixed[0] if isinstance(fixed, list) and fixed else fixed
            model.params[vname] = _Parameter(vname, binding, fname, pos, dims, kind, fixed, start)
            continue
        if any(d == 0 for d in dims):
            continue    # an empty array: no scalars
        prefixes = frozenset({_causality(v)} - {""})
        top = _top(vname) and lone is None
        var = FlatVar(vname, dims, flat.new_ids(dims), prefixes, v.get("unit") or "", v.get("description") or "",
                      pos, fname, top, kind if kind in ("Real", "Integer", "Boolean", "String") else "enumeration")
        flat.variables.append(var)
        model.vars[vname] = var
    if lone is not None:   # the wrapper's ffc_u, ffc_y stand for the only component's connectors
        comp, u_name, y_name = lone
        u, y = model.vars["ffc_u"], model.vars["ffc_y"]
        for v, shown in ((u, u_name), (y, y_name)):
            inner = model.vars.get(shown.split("[")[0])
            v.path, v.unit = shown, inner.unit if inner is not None else ""
        flat.lone_component = (comp, u, y)
    _initial_assignments(model, raw, conv, places)
    for eq in raw["equations"]:
        fname, pos = places(eq.get("span"))
        res = conv.expr(eq["residual"])
        lhs, rhs = (res.left, res.right) if isinstance(res, S.Binary) and res.op == "-" else (res, S.Num(pos, 0.0, True))
        origin = eq.get("origin") or {}
        comp = origin.get("ComponentEquation", {}).get("component", "") if isinstance(origin, dict) else ""
        flat.equations.append(FlatEquation(pos, fname, IRScope(model, fname), eq=S.EqSimple(pos, lhs, rhs),
                                           origin=comp))
    for section, what in (("algorithms", "an algorithm section"), ("when_chains", "a when-equation")):
        if raw.get(section):
            item = raw[section][0]
            fname, pos = places(item.get("span") if isinstance(item, dict) else None)
            raise UnsupportedConstructError(f"{where(fname, pos.line, pos.col)}{name} contains {what} (a discrete-"
                                            "time or event part): not a linear time-invariant model")
    _check_top_parameters(model)
    _notes(flat, raw)
    return flat


def _initial_assignments(model: _Model, raw: dict, conv: _Converter, places: _Places) -> None:
    """Initial equations ``(p1, p2) = f(...)`` / ``p = expr`` that give ``fixed = false`` parameters their values."""
    free = {n for n, p in model.params.items() if p.fixed is False and p.binding is None}
    if not free:
        return
    for eq in raw.get("initial_equations") or []:
        res = eq.get("residual") or {}
        b = res.get("Binary") if isinstance(res, dict) else None
        if not b or b.get("op") != "Sub":
            continue
        lhs = b["lhs"]
        names = [x["VarRef"]["name"]["name"] if "VarRef" in x else None
                 for x in (lhs["Tuple"]["elements"] if "Tuple" in lhs else [lhs])]
        if not any(n in free for n in names):
            continue
        fname, _ = places(eq.get("span"))
        rhs = conv.expr(b["rhs"])
        for i, n in enumerate(names):
            if n in free:
                model.initial[n] = (rhs, i, fname)


def _check_top_parameters(model: _Model) -> None:
    """Every parameter declared in the model's own class must have a value (library ones when used)."""
    for name, p in model.params.items():
        if _top(name) and p.kind in ("Real", "Integer", "Boolean"):
            model.param_value(p)


def _notes(flat: FlatModel, raw: dict) -> None:
    n_init = len(raw.get("initial_equations") or [])
    if n_init:
        owners = sorted({(e.get("origin") or {}).get("ComponentEquation", {}).get("component", "") or flat.name
                         for e in raw["initial_equations"] if isinstance(e.get("origin"), dict)})
        shown = ", ".join(owners[:6]) + (", ..." if len(owners) > 6 else "")
        flat.notes.append(f"{n_init} initial equation(s) not used (the model is taken from rest): {shown}")

