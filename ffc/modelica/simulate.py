"""Simulate a flattened model whose equations are explicit, nonlinear allowed.

For checking exported blocks in-process (no Modelica tool is needed): every
equation must read ``name = expr`` or ``der(name) = expr`` (whole variables or
elements); they are ordered by what their right-hand sides read (found by
evaluating each once with a recording hook), then integrated with
:func:`scipy.integrate.solve_ivp` (LSODA) between the instants where the
sampled input or its delayed copy jumps. ``delay(u, T)`` is supported for the
model's input ``u`` with a parameter ``T``. Connect equations, built-in
blocks and implicit equations are not: this is a checker for the form that
:mod:`ffc.modelica.export` writes, not a Modelica simulator.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from . import algebra as L
from . import syntax as S
from .errors import ModelicaError, NotSISOError, StructureError, UnsupportedConstructError, where
from .expr import FUNCTIONS, evaluate, render
from .flatmodel import FlatModel, FlatVar, Hooks, ModelScope, expand_equations

__all__ = ["ExplicitModel", "SimulationResult"]


@dataclass(frozen=True)
class SimulationResult:
    """Output y at t_k = k dt [m] (before the input sample u[k] acts), and the states there."""

    time_s: np.ndarray
    output: np.ndarray
    states: np.ndarray


@dataclass
class _Assign:
    ids: np.ndarray     # target scalar ids (variables) or der ids
    is_der: bool
    rhs: S.Expr
    scope: ModelScope
    where: str
    deps: set


class _NumericHooks(Hooks):
    def __init__(self, model: "ExplicitModel"):
        super().__init__(variable=self._variable, der=self._der, delay=self._delay, time=self._time)
        self.m = model
        self.record: set | None = None

    def _variable(self, var: FlatVar, key, ref, scope):
        ids = var.ids[key] if key else var.ids
        if self.record is not None:
            self.record.update(int(k) for k in np.ravel(ids))
        return self.m.values[ids]

    def _der(self, arg: S.Expr, value, scope):
        if not (isinstance(arg, S.Ref)):
            raise UnsupportedConstructError(f"{scope.at(arg.pos)}der() of an expression ('{render(arg)}'): the "
                                            "checker needs der(variable)")
        var, key = self.m.var_of(arg, scope)
        ids = var.ids[key] if key else var.ids
        if self.record is not None:
            self.record.update(-int(k) - 1 for k in np.ravel(ids))
        return self.m.ders[ids]

    def _delay(self, call: S.Call, scope):
        if len(call.args) not in (2, 3) or not isinstance(call.args[0], S.Ref):
            raise UnsupportedConstructError(f"{scope.at(call.pos)}'{render(call)}': the checker supports "
                                            "delay(u, T) of the input only")
        var, _ = self.m.var_of(call.args[0], scope)
        if var is not self.m.input:
            raise UnsupportedConstructError(f"{scope.at(call.pos)}'{render(call)}': the checker supports "
                                            "delay() of the model's input only")
        pscope = scope.parameters()
        T = float(evaluate(call.args[1], pscope))
        if T < 0:
            raise ModelicaError(f"{scope.at(call.pos)}'{render(call)}': negative delay {T!r}")
        self.m.delays.add(T)
        if self.record is not None:
            return np.asarray(0.0)
        return np.asarray(self.m.input_at(self.m.t - T))

    def _time(self, pos, scope):
        return np.asarray(self.m.t)


class ExplicitModel:
    """A flattened model in explicit form, ready to simulate from rest."""

    def __init__(self, flat: FlatModel):
        self.flat = flat
        ins, outs = flat.inputs(), flat.outputs()
        if len(ins) != 1 or len(outs) != 1 or ins[0].shape or outs[0].shape:
            raise NotSISOError(f"{flat.name}: the checker needs one scalar input and one scalar output")
        self.input, self.output = ins[0], outs[0]
        self.values = np.zeros(flat.n_scalars)
        self.ders = np.zeros(flat.n_scalars)
        self.t = 0.0
        self.delays: set[float] = set()
        self._u = (np.zeros(1), 1.0)
        self.hooks = _NumericHooks(self)
        self._vars = {v.path: v for v in flat.variables}
        flat.hooks = self.hooks
        try:
            self.assigns = self._order(self._collect())
        finally:
            flat.hooks = None
        assigned = {int(k) for a in self.assigns if a.is_der for k in np.ravel(a.ids)}
        self.state_ids = np.array(sorted(assigned), dtype=int)
        self._program = [(a.ids, a.is_der, self._compile(a.rhs, a.scope)) for a in self.assigns]

    def var_of(self, ref: S.Ref, scope: ModelScope) -> tuple[FlatVar, tuple]:
        """The variable (and subscript key) a reference names, in `scope`."""
        prefix = scope.inst.path
        names = [n for n, _ in ref.parts]
        full = ".".join(([prefix] if prefix else []) + names)
        var = self._vars.get(full)
        if var is None:
            raise UnsupportedConstructError(f"{scope.at(ref.pos)}'{render(ref)}' is not a variable of "
                                            f"{self.flat.name}")
        return var, scope.key(ref.parts[-1][1], var.shape, ref) if ref.parts[-1][1] else ()

    def _collect(self) -> list[_Assign]:
        out = []
        for kind, a, b, scope, pos, filename, _origin in expand_equations(self.flat):
            at = where(filename, pos.line, pos.col)
            if kind == "bind":
                out.append(_Assign(a.ids, False, b, scope, at, set()))
                continue
            if kind != "residual":
                raise UnsupportedConstructError(f"{at}the checker supports explicit equations only "
                                                f"(found a {kind} equation)")
            lhs, is_der = a, False
            if isinstance(lhs, S.Call) and lhs.func == "der" and len(lhs.args) == 1:
                lhs, is_der = lhs.args[0], True
            if not isinstance(lhs, S.Ref):
                raise UnsupportedConstructError(f"{at}the checker needs 'name = expr' or 'der(name) = expr', "
                                                f"got '{render(a)} = ...'")
            var, key = self.var_of(lhs, scope)
            ids = var.ids[key] if key else var.ids
            out.append(_Assign(np.asarray(ids), is_der, b, scope, at, set()))
        return out

    def _order(self, assigns: list[_Assign]) -> list[_Assign]:
        targets: dict[int, int] = {}
        for i, a in enumerate(assigns):
            for k in np.ravel(a.ids):
                key = -int(k) - 1 if a.is_der else int(k)
                if key in targets:
                    raise StructureError(f"{a.where}{'der of ' if a.is_der else ''}{self.flat.scalar_names()[int(k)]}"
                                         " is assigned by two equations")
                targets[key] = i
            self.hooks.record = a.deps
            try:
                evaluate(a.rhs, a.scope)
            finally:
                self.hooks.record = None
        states = {-k - 1 for k in targets if k < 0}
        known = states | {int(self.input.ids)}
        missing = [n for k, n in enumerate(self.flat.scalar_names()) if k not in known and k not in targets]
        if missing:
            raise StructureError(f"{self.flat.name}: no equation assigns {', '.join(missing[:5])}")
        order, done, visiting = [], set(), set()

        def visit(i):
            if i in done:
                return
            if i in visiting:
                raise StructureError(f"{assigns[i].where}an algebraic loop: the checker needs explicit equations")
            visiting.add(i)
            for d in assigns[i].deps:
                if d >= 0 and d in known:
                    continue
                if d in targets:
                    visit(targets[d])
            visiting.discard(i)
            done.add(i)
            order.append(assigns[i])

        for i in range(len(assigns)):
            visit(i)
        return order

    # ------------------------------------------------------------------ compilation
    def _compile(self, e: S.Expr, scope: ModelScope):
        """A closure computing `e` from the current values (names resolved once).

        Anything not handled here falls back to the general evaluator, so the
        result is the same, only slower.
        """
        values, ders = self.values, self.ders
        if isinstance(e, S.Num):
            c = float(e.value)
            return lambda: c
        if isinstance(e, S.Ref):
            if len(e.parts) == 1 and e.parts[0][0] == "time":
                return lambda: self.t
            full = ".".join(([scope.inst.path] if scope.inst.path else []) + [n for n, _ in e.parts])
            var = self._vars.get(full)
            if var is None:  # a parameter or constant: evaluate now
                c = np.asarray(evaluate(e, scope), dtype=float)
                return lambda: c
            _, key = self.var_of(e, scope)
            ids = var.ids[key] if key else var.ids
            if np.ndim(ids) == 0:
                k = int(ids)
                return lambda: values[k]
            return lambda: values[ids]
        if isinstance(e, S.Unary) and e.op in ("-", "+"):
            f = self._compile(e.operand, scope)
            return (lambda: -f()) if e.op == "-" else f
        if isinstance(e, S.Binary) and e.op in ("+", "-", "*", "/", "^", ".*", "./", ".^", ".+", ".-"):
            f, g = self._compile(e.left, scope), self._compile(e.right, scope)
            op = e.op
            if op in ("+", ".+"):
                return lambda: f() + g()
            if op in ("-", ".-"):
                return lambda: f() - g()
            if op in ("/", "./"):
                return lambda: f() / g()
            if op in ("^", ".^"):
                return lambda: np.power(f(), g())
            if op == ".*":
                return lambda: f() * g()
            return lambda: L.mul(f(), g())
        if isinstance(e, S.Call) and e.func == "der" and len(e.args) == 1 and isinstance(e.args[0], S.Ref):
            var, key = self.var_of(e.args[0], scope)
            ids = var.ids[key] if key else var.ids
            return lambda: ders[ids]
        if isinstance(e, S.Call) and e.func == "delay":
            return lambda: evaluate(e, scope)
        name = e.func[len("Modelica.Math."):] if isinstance(e, S.Call) and e.func.startswith("Modelica.Math.") \
            else getattr(e, "func", None)
        if isinstance(e, S.Call) and not e.named and name in FUNCTIONS and not FUNCTIONS[name][1] \
                and name not in ("zeros", "ones", "fill", "identity", "linspace", "size"):
            fn = FUNCTIONS[name][0]
            args = [self._compile(a, scope) for a in e.args]
            if len(args) == 1:
                a0 = args[0]
                return lambda: fn(a0())
            return lambda: fn(*[a() for a in args])
        return lambda: np.asarray(evaluate(e, scope), dtype=float)

    # ------------------------------------------------------------------ simulation
    def input_at(self, t: float) -> float:
        u, dt = self._u
        if t < 0:
            return 0.0
        k = int(np.floor(t / dt + 1e-9))
        return float(u[min(k, u.size - 1)])

    def _eval_all(self, t: float, x: np.ndarray) -> None:
        self.t = t
        self.values[self.state_ids] = x
        self.values[int(self.input.ids)] = self.input_at(t)
        for ids, is_der, fn in self._program:
            (self.ders if is_der else self.values)[ids] = fn()

    def _rhs(self, t, x):
        self._eval_all(t, x)
        return self.ders[self.state_ids].copy()

    def simulate(self, u, dt: float, *, rtol: float = 1e-9, atol: float = 1e-15) -> SimulationResult:
        """Apply the sampled command `u` (held over each period `dt`) from rest; y at t_k = k dt."""
        u = np.asarray(u, dtype=float)
        self._u = (u, float(dt))
        self.flat.hooks = self.hooks
        try:
            self._eval_all(0.0, np.zeros(self.state_ids.size))  # also finds the delays
            t_end = u.size * dt
            cuts = {k * dt for k in range(u.size + 1)}
            for T in self.delays:
                cuts |= {k * dt + T for k in range(u.size) if k * dt + T < t_end}
            cuts = np.array(sorted(cuts))
            samples = np.arange(u.size) * dt
            x = np.zeros(self.state_ids.size)
            ys = np.empty(u.size)
            xs = np.empty((u.size, x.size))
            j = 0
            for t0, t1 in zip(cuts[:-1], cuts[1:]):
                if t1 - t0 <= 1e-12 * dt:
                    continue
                while j < u.size and samples[j] <= t0 + 1e-12 * dt:
                    self._eval_all(samples[j] - 1e-9 * dt if samples[j] > 0 else 0.0, x)
                    ys[j], xs[j] = self.values[int(self.output.ids)], x
                    j += 1
                sol = solve_ivp(lambda t, z: self._rhs(min(max(t, t0 + 1e-12 * dt), t1 - 1e-12 * dt), z),
                                (t0, t1), x, method="LSODA", rtol=rtol, atol=atol)
                if not sol.success:
                    raise ModelicaError(f"{self.flat.name}: integration failed at t = {t0!r} s: {sol.message}")
                x = sol.y[:, -1]
        finally:
            self.flat.hooks = None
        return SimulationResult(samples, ys, xs)
