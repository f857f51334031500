"""Instantiate a class: resolve names, apply modifications, collect equations.

:func:`flatten` turns one class of a parsed file into a :class:`FlatModel`:
its variables (every array element numbered), its parameters (evaluated on
demand, cached, cycles detected; every parameter of the user's classes must
have a value), and its equations, each with the instance scope its names are
looked up in. Components may be of classes in the same file (with
modifications, ``extends`` with modifications, imports) or of the
interface classes of the Modelica Standard Library that
:mod:`ffc.modelica.msl` declares (connectors, partial blocks, icons, units,
constants): what ffcore's own export uses, so that it reads back with no
library installed. A model built from library blocks is read from the real
library by the Modelica compiler rumoca instead (:mod:`ffc.modelica.compiler`).

What is not translated raises :class:`UnsupportedConstructError` with its
line: ``when``, ``algorithm`` and ``external`` sections, ``redeclare``,
``inner``/``outer``, arrays of components, connectors with several variables,
user-defined functions. ``initial equation`` sections and ``start`` values
are recorded in :attr:`FlatModel.notes` and not used: an imported model is
taken from rest.

How the equations are read is up to the evaluator (:mod:`ffc.modelica.evaluate`
for linear ones, :mod:`ffc.modelica.simulate` for explicit ones), through the
hooks of :mod:`ffc.modelica.flatmodel`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import syntax as S
from .errors import (
    MissingValueError,
    ModelicaError,
    StructureError,
    UnsupportedConstructError,
    where,
)
from .expr import Scope, as_bool, as_int, evaluate, render
from .flatmodel import FlatEquation, FlatModel, FlatVar, ModelScope
from .lookup import MSL_FILENAME, Leaf, Resolver, candidate_classes, find_class

__all__ = ["flatten", "find_class", "candidate_classes", "MSL_FILENAME", "InstanceScope"]

#: attributes of Real/Integer/Boolean declarations (modifiable, no effect on the equations)
ATTRIBUTES = frozenset({"start", "fixed", "unit", "displayUnit", "quantity", "min", "max", "nominal",
                        "stateSelect", "unbounded"})

# ------------------------------------------------------------------ modifications


@dataclass
class ModEntry:
    """A modification of one element: value (evaluated in `env`) and nested modifications."""

    pos: S.Pos
    filename: str
    env: "Instance"
    lexical: S.ClassDef | None
    value: S.Expr | None = None
    sub: dict = field(default_factory=dict)
    each: bool = False


def _modmap(mod: S.Modification | None, env: "Instance", lexical, filename: str) -> dict[str, ModEntry]:
    out: dict[str, ModEntry] = {}
    if mod is None:
        return out
    for em in mod.args:
        if em.redeclare:
            raise UnsupportedConstructError(f"{where(filename, em.pos.line, em.pos.col)}a 'redeclare' or "
                                            "'replaceable' modification is not supported")
        entry = ModEntry(em.pos, filename, env, lexical, each=em.each)
        if em.mod is not None:
            entry.value = em.mod.value
            entry.sub = _modmap(em.mod, env, lexical, filename)
        for name in reversed(em.name[1:]):  # a.b.c = v  ->  a(b(c = v))
            entry = ModEntry(em.pos, filename, env, lexical, sub={name: entry})
        key = em.name[0]
        out[key] = _merge(entry, out[key]) if key in out else entry
    return out


def _merge(outer: ModEntry | None, inner: ModEntry | None) -> ModEntry | None:
    """`outer` overrides `inner` (value by value; nested entries merged)."""
    if outer is None:
        return inner
    if inner is None:
        return outer
    merged = ModEntry(outer.pos, outer.filename, outer.env, outer.lexical, outer.value, dict(inner.sub), outer.each)
    if outer.value is None:
        merged.value, merged.env, merged.lexical = inner.value, inner.env, inner.lexical
        merged.pos, merged.filename, merged.each = inner.pos, inner.filename, inner.each
    for k, v in outer.sub.items():
        merged.sub[k] = _merge(v, inner.sub.get(k))
    return merged


def _merge_maps(outer: dict, inner: dict) -> dict:
    out = dict(inner)
    for k, v in outer.items():
        out[k] = _merge(v, inner.get(k))
    return out


# ------------------------------------------------------------------ instances


@dataclass
class ParamMember:
    comp: S.Component
    lexical: S.ClassDef
    entry: ModEntry | None
    leaf: Leaf
    path: str
    filename: str
    value: object = None
    state: int = 0  # 0 not evaluated, 1 being evaluated, 2 done


class Instance:
    """One component instance (or, with ``package=True``, a package holding constants)."""

    def __init__(self, flat: FlatModel, resolver: Resolver, cls: S.ClassDef, path: str,
                 mods: dict[str, ModEntry], *, top: bool = False, package: bool = False):
        self.flat, self.resolver, self.cls, self.path = flat, resolver, cls, path
        self.top, self.package = top, package
        self.members: dict[str, object] = {}
        self._build(mods)

    @property
    def from_msl(self) -> bool:
        return self.resolver.filename_of(self.cls) == MSL_FILENAME

    def _build(self, mods: dict[str, ModEntry]) -> None:
        elements: list[tuple[S.Component, S.ClassDef, dict]] = []
        equations: list[tuple[S.Equation, S.ClassDef]] = []
        self._collect(self.cls, mods, elements, equations, depth=0)
        declared = {c.name for c, _, _ in elements}
        for key, entry in mods.items():
            if key not in declared:
                raise ModelicaError(f"{where(entry.filename, entry.pos.line, entry.pos.col)}modification of "
                                    f"{key!r}: {self.cls.full_name} has no element {key!r}")
        for comp, lexical, level_mods in elements:
            self._add_component(comp, lexical, level_mods.get(comp.name))
        if self.package:
            return
        for eq, lexical in equations:
            fname = self.resolver.filename_of(lexical)
            self.flat.equations.append(FlatEquation(eq.pos, fname, InstanceScope(self, lexical, fname), eq=eq,
                                                    origin=self.path))

    def _collect(self, cls: S.ClassDef, mods, elements, equations, depth: int) -> None:
        fname = self.resolver.filename_of(cls)
        if depth > 32:
            raise StructureError(f"{where(fname, cls.pos.line, cls.pos.col)}'extends' nested too deeply "
                                 f"(a cycle?) in {cls.full_name}")
        if not self.package:
            for pos, what in cls.unsupported:
                raise UnsupportedConstructError(f"{where(fname, pos.line, pos.col)}{what} (in {cls.full_name}) "
                                                "is not supported by the importer")
        for el in cls.elements:
            if isinstance(el, S.Extends):
                base = self.resolver.resolve(el.name, cls, el.pos, fname)
                if isinstance(base, Leaf) or base.short_base is not None:
                    raise UnsupportedConstructError(f"{where(fname, el.pos.line, el.pos.col)}'extends {el.name}' "
                                                    "of a type or short class is not supported")
                ext = _modmap(el.modification, self, cls, fname)
                self._collect(base, _merge_maps(mods, ext), elements, equations, depth + 1)
            elif isinstance(el, S.Component):
                elements.append((el, cls, mods))
        if not self.package:
            equations.extend((eq, cls) for eq in cls.equations)
            if cls.initial_equations:
                p = cls.initial_equations[0].pos
                self.flat.notes.append(f"{where(fname, p.line, p.col)}the initial equations of {cls.full_name} "
                                       "are not used (the model is taken from rest)")

    def _add_component(self, comp: S.Component, lexical: S.ClassDef, outer: ModEntry | None) -> None:
        fname = self.resolver.filename_of(lexical)
        at = where(fname, comp.pos.line, comp.pos.col)
        is_param = bool({"parameter", "constant"} & comp.prefixes)
        if self.package and not is_param:
            return
        if comp.name in self.members:
            raise ModelicaError(f"{at}{comp.name!r} is declared twice in {self.cls.full_name}")
        entry = _merge(outer, self._decl_entry(comp, lexical, fname))
        if comp.condition is not None:
            on = evaluate(comp.condition, InstanceScope(self, lexical, fname, params_only=True))
            try:
                keep = as_bool(on)
            except ValueError:
                raise ModelicaError(f"{at}the condition of {comp.name!r} is not a Boolean") from None
            if not keep:
                return
        t = self.resolver.resolve(comp.type_name, lexical, comp.pos, fname)
        leaf = self._leaf(t, fname)
        path = f"{self.path}.{comp.name}" if self.path else comp.name
        if leaf is None:
            self._add_instance(comp, t, entry, path, at)
            return
        if leaf.mods:
            entry = _merge(entry, ModEntry(comp.pos, fname, self, lexical, sub=leaf.mods))
        prefixes = comp.prefixes | leaf.prefixes
        if is_param or {"parameter", "constant"} & prefixes:
            self.members[comp.name] = ParamMember(comp, lexical, entry, leaf, path, fname)
            return
        self._check_attributes(entry, path)
        if leaf.kind != "Real":
            raise UnsupportedConstructError(f"{at}the {leaf.kind} variable {path!r} is not supported "
                                            "(only Real variables; parameters may be of any type)")
        scope = InstanceScope(self, lexical, fname, params_only=True)
        shape = tuple(self._dim(s, scope, path) for s in leaf.subscripts + comp.subscripts)
        unit = ""
        if entry is not None and entry.sub.get("unit") is not None and entry.sub["unit"].value is not None:
            u = entry.sub["unit"]
            val = evaluate(u.value, InstanceScope(u.env, u.lexical, u.filename, params_only=True))
            unit = val if isinstance(val, str) else ""
        var = FlatVar(path, shape, self.flat.new_ids(shape), prefixes, unit, comp.description, comp.pos, fname,
                      top=self.top)
        self.flat.variables.append(var)
        self.members[comp.name] = var
        if entry is not None and entry.value is not None:  # declaration equation: Real x = expr
            self.flat.equations.append(FlatEquation(
                entry.pos, entry.filename, InstanceScope(entry.env, entry.lexical, entry.filename),
                target=var, value=entry.value, origin=self.path))

    def _add_instance(self, comp: S.Component, t: S.ClassDef, entry: ModEntry | None, path: str, at: str) -> None:
        if comp.subscripts:
            raise UnsupportedConstructError(f"{at}the array of components {path!r} is not supported")
        if t.kind == "connector":
            raise UnsupportedConstructError(f"{at}the connector {path!r} of class {t.full_name} is not supported "
                                            "(only Real signal connectors such as RealInput and RealOutput)")
        if t.kind in ("package", "function", "record", "operator"):
            raise UnsupportedConstructError(f"{at}the {t.kind} component {path!r} is not supported")
        if t.partial:
            raise ModelicaError(f"{at}{path!r} is of the partial class {t.full_name}")
        if entry is not None and entry.value is not None:
            raise UnsupportedConstructError(f"{at}a binding '= ...' of the component {path!r} is not supported")
        self.members[comp.name] = Instance(self.flat, self.resolver, t, path, entry.sub if entry else {})

    def _decl_entry(self, comp: S.Component, lexical, fname) -> ModEntry | None:
        if comp.modification is None:
            return None
        return ModEntry(comp.modification.pos, fname, self, lexical, comp.modification.value,
                        _modmap(comp.modification, self, lexical, fname))

    def _leaf(self, t, fname: str) -> Leaf | None:
        """Follow short class definitions down to a built-in type (None for a structured class)."""
        prefixes: frozenset = frozenset()
        subs: tuple = ()
        mods: dict = {}
        for _ in range(32):
            if isinstance(t, Leaf):
                return Leaf(t.kind, prefixes | t.prefixes, subs + t.subscripts, mods or None)
            if t.short_base is None:
                return None
            if t.short_base == "enumeration":
                return Leaf("String", prefixes, subs, mods or None)
            prefixes |= t.short_prefixes
            subs = subs + t.short_subscripts
            if t.short_modification is not None:
                mods = _merge_maps(mods, _modmap(t.short_modification, self, t.parent,
                                                 self.resolver.filename_of(t)))
            t = self.resolver.resolve(t.short_base, t.parent, t.pos, self.resolver.filename_of(t))
        raise StructureError(f"{fname}: a short class definition refers to itself")

    def _check_attributes(self, entry: ModEntry | None, path: str) -> None:
        if entry is None:
            return
        for key, sub in entry.sub.items():
            if key not in ATTRIBUTES:
                raise ModelicaError(f"{where(sub.filename, sub.pos.line, sub.pos.col)}modification {key!r} of "
                                    f"the variable {path!r}: a Real has no attribute {key!r}")
        start = entry.sub.get("start")
        if start is None or start.value is None:
            return
        try:
            value = evaluate(start.value, InstanceScope(start.env, start.lexical, start.filename, params_only=True))
            at_rest = not isinstance(value, (str, bool)) and not np.any(np.asarray(value, dtype=float))
        except ModelicaError:
            at_rest = False
        if not at_rest:  # a zero start value agrees with starting from rest
            self.flat.notes.append(f"{where(start.filename, start.pos.line, start.pos.col)}the start value "
                                   f"'{render(start.value)}' of {path} is not used (the model is taken from rest)")

    def _dim(self, sub: S.Expr, scope: Scope, path: str) -> int:
        if isinstance(sub, S.Colon):
            raise UnsupportedConstructError(f"{scope.at(sub.pos)}the variable {path!r} has an unknown size ':'")
        try:
            n = as_int(evaluate(sub, scope))
        except ValueError as exc:
            raise ModelicaError(f"{scope.at(sub.pos)}size of {path!r}: {exc}") from None
        if n < 0:
            raise ModelicaError(f"{scope.at(sub.pos)}size of {path!r} is negative ({n})")
        return n

    # -- parameters
    def param_value(self, m: ParamMember):
        if m.state == 2:
            return m.value
        at = where(m.filename, m.comp.pos.line, m.comp.pos.col)
        if m.state == 1:
            raise StructureError(f"{at}the value of parameter {m.path!r} depends on itself")
        entry = m.entry
        if entry is None or entry.value is None:
            start = entry.sub.get("start") if entry is not None else None
            hint = f" (only a start value, {render(start.value)})" if start is not None and start.value else ""
            raise MissingValueError(f"{at}parameter {m.path!r} has no value{hint}; give it one with "
                                    "'= ...' or a modification")
        m.state = 1
        try:
            value = evaluate(entry.value, InstanceScope(entry.env, entry.lexical, entry.filename, params_only=True))
        finally:
            m.state = 0
        if m.leaf.kind in ("Real", "Integer"):
            if isinstance(value, str):
                raise ModelicaError(f"{at}parameter {m.path!r} is a {m.leaf.kind} but its value is a String")
            value = np.asarray(value, dtype=float)
            if not np.all(np.isfinite(value)):
                raise ModelicaError(f"{at}parameter {m.path!r} has a non-finite value")
        m.value, m.state = value, 2
        dims = m.leaf.subscripts + m.comp.subscripts  # may refer to the value itself: A[:, size(A, 1)]
        if dims and not isinstance(value, (str, bool)):
            scope = InstanceScope(self, m.lexical, m.filename, params_only=True)
            if entry.each and np.ndim(value) == 0:
                m.value = value = np.full(tuple(self._dim(d, scope, m.path) for d in dims), float(value))
            if np.ndim(value) != len(dims):
                raise ModelicaError(f"{at}parameter {m.path!r} is declared with {len(dims)} dimension(s) but its "
                                    f"value has shape {np.shape(value)}")
            for i, d in enumerate(dims):
                if not isinstance(d, S.Colon) and self._dim(d, scope, m.path) != np.shape(value)[i]:
                    raise ModelicaError(f"{at}parameter {m.path!r}: dimension {i + 1} is declared "
                                        f"{self._dim(d, scope, m.path)} but its value has shape {np.shape(value)}")
        return m.value

    def all_parameters(self):
        """(instance, member) for every parameter here and in sub-instances."""
        for m in list(self.members.values()):
            if isinstance(m, ParamMember):
                yield self, m
            elif isinstance(m, Instance):
                yield from m.all_parameters()

    def package_instance(self, cls: S.ClassDef) -> "Instance":
        pkg = self.resolver.packages.get(id(cls))
        if pkg is None:
            pkg = Instance(self.flat, self.resolver, cls, cls.full_name, {}, package=True)
            self.resolver.packages[id(cls)] = pkg
        return pkg


class InstanceScope(ModelScope):
    """Names inside an instance: loop variables, its members, then constants of enclosing classes."""

    def __init__(self, inst: Instance, lexical: S.ClassDef | None, filename: str, loop: dict | None = None,
                 *, params_only: bool = False):
        self.inst, self.lexical, self.filename = inst, lexical, filename
        self.flat = inst.flat
        self.loop = loop or {}
        self.params_only = params_only

    def with_loop(self, loop: dict, *, params_only: bool) -> "InstanceScope":
        return InstanceScope(self.inst, self.lexical, self.filename, loop, params_only=params_only)

    def ref(self, ref: S.Ref):
        first, subs = ref.parts[0]
        if first in self.loop and len(ref.parts) == 1:
            return self.subscripted(self.loop[first], subs, ref)
        cur: object = self.inst
        for i, (name, subs) in enumerate(ref.parts):
            member = cur.members.get(name)
            if member is None:
                if i == 0:
                    return self._lexical_constant(ref)
                raise ModelicaError(f"{self.at(ref.pos)}'{render(ref)}': {cur.path or cur.cls.name} has no "
                                    f"element {name!r}")
            last = i == len(ref.parts) - 1
            if isinstance(member, ParamMember):
                if not last:
                    raise UnsupportedConstructError(f"{self.at(ref.pos)}'{render(ref)}': access to an element of "
                                                    "a parameter (a record) is not supported")
                return self.subscripted(cur.param_value(member), subs, ref)
            if isinstance(member, FlatVar):
                if not last:
                    raise ModelicaError(f"{self.at(ref.pos)}'{render(ref)}': {member.path} is a variable")
                key = self.key(subs, member.shape, ref)
                h = self.hooks
                if h is None or h.variable is None:
                    raise ModelicaError(f"{self.at(ref.pos)}'{render(ref)}' is a variable: a parameter value, an "
                                        "array size or a condition cannot depend on it")
                return h.variable(member, key, ref, self)
            if subs:
                raise UnsupportedConstructError(f"{self.at(ref.pos)}'{render(ref)}': a subscripted component")
            if last:
                raise ModelicaError(f"{self.at(ref.pos)}'{render(ref)}' names a component, not a value")
            cur = member
        raise AssertionError("unreachable")  # pragma: no cover

    def _lexical_constant(self, ref: S.Ref):
        """Constants of enclosing classes, imported constants, Package.constant, enumeration literals."""
        names = [n for n, _ in ref.parts]
        res = self.inst.resolver
        if len(names) == 1:
            c = self.lexical
            while c is not None:
                val = self._constant_in(c, names[0])
                if val is not None:
                    return self.subscripted(val, ref.parts[0][1], ref)
                c = c.parent
            target = res.lexical(names[0], self.lexical)  # import Modelica.Constants.pi
            if isinstance(target, str) and "." in target:
                names = target.split(".")
        for k in range(len(names) - 1, 0, -1):
            try:
                cls = res.resolve(".".join(names[:k]), self.lexical, ref.pos, self.filename)
            except ModelicaError:
                continue
            if isinstance(cls, S.ClassDef) and k == len(names) - 1:
                if cls.short_base == "enumeration":
                    return f"{cls.name}.{names[k]}"
                val = self._constant_in(cls, names[k])
                if val is not None:
                    return self.subscripted(val, ref.parts[-1][1], ref)
            break
        raise ModelicaError(f"{self.at(ref.pos)}unknown name '{render(ref)}' (not an element of "
                            f"{self.inst.cls.full_name} nor a constant of an enclosing or named package)")

    def _constant_in(self, cls: S.ClassDef, name: str):
        comp = next((e for e in cls.elements if isinstance(e, S.Component) and e.name == name), None)
        if comp is None or not ({"constant", "parameter"} & comp.prefixes):
            return None
        pkg = self.inst.package_instance(cls)
        m = pkg.members.get(name)
        return pkg.param_value(m) if isinstance(m, ParamMember) else None


def flatten(tree: S.StoredDefinition, cls: S.ClassDef, *, library_note: str = "no library path was given") -> FlatModel:
    """Instantiate `cls` (a class of `tree`) with all its components.

    `library_note` says where libraries were looked for, for the message when
    a class is neither in the file nor among the MSL interfaces ffcore knows.
    """
    at = where(tree.filename, cls.pos.line, cls.pos.col)
    if cls.kind not in ("model", "block", "class"):
        raise ModelicaError(f"{at}{cls.full_name} is a {cls.kind}, not a model or block")
    if cls.partial:
        raise ModelicaError(f"{at}{cls.full_name} is partial (incomplete); choose a class that completes it")
    flat = FlatModel(cls.full_name, tree.filename)
    root = Instance(flat, Resolver(tree, library_note), cls, "", {}, top=True)
    # every parameter of the user's classes must have a value, used or not (MSL ones when used)
    for inst, m in root.all_parameters():
        if not inst.from_msl or m.entry is not None:
            inst.param_value(m)
    for name, member in root.members.items():
        if isinstance(member, Instance):
            flat.components[name] = (member.cls.full_name, _decl_pos(cls, name))
    if not flat.inputs() and not flat.outputs():
        # a class holding one block and nothing else: that block's connectors are the model's
        subs = [m for m in root.members.values() if isinstance(m, Instance)]
        if len(subs) == 1 and not any(isinstance(m, FlatVar) for m in root.members.values()):
            blk = subs[0]
            ins = [v for v in blk.members.values() if isinstance(v, FlatVar) and "input" in v.prefixes]
            outs = [v for v in blk.members.values() if isinstance(v, FlatVar) and "output" in v.prefixes]
            if len(ins) == 1 and len(outs) == 1:
                flat.lone_component = (blk.path, ins[0], outs[0])
    return flat


def _decl_pos(cls: S.ClassDef, name: str) -> S.Pos:
    comp = next((e for e in cls.elements if isinstance(e, S.Component) and e.name == name), None)
    return comp.pos if comp is not None else cls.pos
