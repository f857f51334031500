"""The stage's friction law, defined once and rendered to Python, C and Modelica.

The law is data: an arithmetic expression in Python syntax over the stage velocity
``v`` [m/s] and the parameters of :data:`ffcore.spec.PLANT_PARAMETERS` (whose units
it is checked against), with the functions ``exp``, ``tanh`` and ``sq`` (x^2). From
that one text come

* the Python function the pure-Python plant evaluates (:meth:`FrictionLaw.bind`),
* the C functions of the engine and of the native FMU (``plant_physics.h``, written by
  :mod:`ffcore.engine.cgen` with :meth:`FrictionLaw.c_expression`),
* the equation of the Modelica block ``StageWithFriction`` (:meth:`FrictionLaw.modelica_expression`).

The Python and C renderings are fully parenthesised from the same syntax tree, so
both evaluate the same operations in the same order (the same doubles, given the same
libm); ``tests/test_friction.py`` evaluates all three and fails when they disagree.

Beside the force the law states an upper bound of dF/dv (``slope``: the force is
held over a sub-step, which is stable while substep_s * slope / mass <= 1) and the
parameters whose vanishing switches friction off (``gains``).
"""

from __future__ import annotations

import ast
import math
from dataclasses import dataclass
from functools import cached_property
from typing import Callable

from .errors import ModelError
from .spec import PLANT_PARAMETERS as PARAM_INFO
from .units import BASE_UNITS

__all__ = ["FrictionLaw", "FRICTION_LAW", "FUNCTIONS"]

#: the functions a law may call: name -> (C text, Modelica text); ``sq`` is written out as a product. The C
#: names are plant_physics.h's inline forms of libm's exp and tanh (ffcore.engine.cgen: the same doubles)
FUNCTIONS = {"exp": ("plant_exp", "exp"), "tanh": ("plant_tanh", "tanh"), "sq": (None, None)}
_PY_FUNCTIONS = {"exp": math.exp, "tanh": math.tanh}
_OPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/"}
_PRECEDENCE = {"+": 1, "-": 1, "*": 2, "/": 2}  # Modelica's, for the fewest parentheses


@dataclass(frozen=True)
class FrictionLaw:
    """A friction force law F(v) over the plant's parameters.

    Attributes
    ----------
    force : str
        F [N] as a Python-syntax expression of ``v`` [m/s] and parameter names.
    slope : str
        An upper bound of |dF/dv| [N.s/m] (parameters only).
    gains : tuple of str
        Parameters (>= 0) that all vanish exactly when the force is identically zero.
    """

    force: str
    slope: str
    gains: tuple[str, ...]

    def __post_init__(self):
        for text, unit in ((self.force, "N"), (self.slope, "N.s/m")):
            _dimension(_parse(text, allow_v=text is self.force), expected=BASE_UNITS[unit], text=text)
        unknown = [g for g in self.gains if g not in PARAM_INFO]
        if unknown:
            raise ModelError(f"friction law gains {unknown} are not plant parameters")

    @cached_property
    def parameters(self) -> tuple[str, ...]:
        """The parameters the law reads, in the order of PARAM_INFO."""
        used = set(self.gains)
        for text in (self.force, self.slope):
            used |= {n.id for n in ast.walk(_parse(text, allow_v=True)) if isinstance(n, ast.Name)}
        return tuple(name for name in PARAM_INFO if name in used)

    # ------------------------------------------------------------------ renderings
    def c_expression(self, which: str = "force", *, prefix: str = "p->") -> str:
        """C text of the force (or ``which="slope"``), parameters read as ``prefix + name``."""
        return _render(_parse(self._text(which), allow_v=True), _c_name(prefix), "c")

    def python_expression(self, which: str = "force") -> str:
        """Python text (parameters as plain names, ``exp``/``tanh`` as ``_exp``/``_tanh``)."""
        return _render(_parse(self._text(which), allow_v=True), lambda n: n, "python")

    def modelica_expression(self, which: str = "force") -> str:
        """Modelica text with the fewest parentheses, e.g. ``(a + b*exp(-(v/c)^2))*tanh(v/d)``."""
        return _modelica(_parse(self._text(which), allow_v=True))[0]

    def c_active(self, *, prefix: str = "p->") -> str:
        """C condition: nonzero unless every gain is 0."""
        return " || ".join(f"{prefix}{g} > 0" for g in self.gains) or "0"

    def bind(self, params) -> tuple[Callable[[float], float], float, bool]:
        """(F(v) with `params`' values, the slope bound, whether friction acts) for a parameter object."""
        values = [float(getattr(params, n)) for n in self.parameters]
        force, slope = self._compiled
        return force(*values), slope(*values), any(getattr(params, g) > 0 for g in self.gains)

    @cached_property
    def _compiled(self):
        args = ", ".join(self.parameters)
        source = (f"def make_force({args}):\n    return lambda v: {self.python_expression('force')}\n"
                  f"def slope({args}):\n    return {self.python_expression('slope')}\n")
        scope = {"_exp": math.exp, "_tanh": math.tanh}
        exec(compile(source, "<ffcore.friction>", "exec"), scope)  # noqa: S102 - our own, checked text
        return scope["make_force"], scope["slope"]

    def _text(self, which: str) -> str:
        if which not in ("force", "slope"):
            raise ValueError(f"which = {which!r} is unknown; expected 'force' or 'slope'")
        return self.force if which == "force" else self.slope


# ---------------------------------------------------------------------- parsing and checks
def _parse(text: str, *, allow_v: bool) -> ast.expr:
    try:
        tree = ast.parse(text, mode="eval").body
    except SyntaxError as exc:
        raise ModelError(f"friction law {text!r} is not an expression: {exc.msg}") from None
    for node in ast.walk(tree):
        ok = isinstance(node, (ast.BinOp, ast.UnaryOp, ast.Call, ast.Name, ast.Constant, ast.Load,
                               ast.USub, *_OPS))
        if isinstance(node, ast.BinOp):
            ok = type(node.op) in _OPS
        elif isinstance(node, ast.UnaryOp):
            ok = isinstance(node.op, ast.USub)
        elif isinstance(node, ast.Call):
            ok = isinstance(node.func, ast.Name) and node.func.id in FUNCTIONS and len(node.args) == 1 \
                and not node.keywords
        elif isinstance(node, ast.Name):
            ok = node.id in FUNCTIONS or (node.id == "v" and allow_v) or (node.id in PARAM_INFO
                                                                           and PARAM_INFO[node.id][0] is not None)
        elif isinstance(node, ast.Constant):
            ok = isinstance(node.value, (int, float)) and not isinstance(node.value, bool)
        if not ok:
            raise ModelError(f"friction law {text!r}: {ast.unparse(node)!r} is not allowed; expected + - * /, "
                             f"unary -, numbers, v, real plant parameters and {sorted(FUNCTIONS)}")
    return tree


def _dimension(node: ast.expr, *, expected: dict | None = None, text: str = "") -> dict:
    """SI base-unit exponents of `node` (checked: sums of like terms, dimensionless function arguments)."""
    def dim(n) -> dict:
        if isinstance(n, ast.Constant):
            return {}
        if isinstance(n, ast.Name):
            return dict(BASE_UNITS["m/s" if n.id == "v" else PARAM_INFO[n.id][0]])
        if isinstance(n, ast.UnaryOp):
            return dim(n.operand)
        if isinstance(n, ast.Call):
            arg = dim(n.args[0])
            if n.func.id == "sq":
                return {k: 2 * e for k, e in arg.items()}
            if arg:
                raise ModelError(f"friction law {text!r}: the argument of {n.func.id}() must be dimensionless, "
                                 f"{ast.unparse(n.args[0])!r} has units {arg}")
            return {}
        a, b = dim(n.left), dim(n.right)
        if isinstance(n.op, (ast.Add, ast.Sub)):
            if a != b:
                raise ModelError(f"friction law {text!r}: {ast.unparse(n)!r} adds {a} to {b}")
            return a
        sign = 1 if isinstance(n.op, ast.Mult) else -1
        out = dict(a)
        for k, e in b.items():
            out[k] = out.get(k, 0) + sign * e
        return {k: e for k, e in out.items() if e}

    got = dim(node)
    if expected is not None and got != expected:
        raise ModelError(f"friction law {text!r} has units {got}; expected {expected}")
    return got


# ---------------------------------------------------------------------- rendering
def _c_name(prefix: str) -> Callable[[str], str]:
    return lambda name: name if name == "v" else prefix + name


def _number(value) -> str:
    return repr(float(value))


def _render(node: ast.expr, name: Callable[[str], str], lang: str) -> str:
    """Fully parenthesised C or Python text: the syntax tree fixes every operation's order."""
    def r(n) -> str:
        if isinstance(n, ast.Constant):
            return _number(n.value)
        if isinstance(n, ast.Name):
            return name(n.id)
        if isinstance(n, ast.UnaryOp):
            return f"(-{r(n.operand)})"
        if isinstance(n, ast.Call):
            arg = r(n.args[0])
            if n.func.id == "sq":
                return f"({arg} * {arg})"
            return f"{FUNCTIONS[n.func.id][0]}({arg})" if lang == "c" else f"_{n.func.id}({arg})"
        return f"({r(n.left)} {_OPS[type(n.op)]} {r(n.right)})"
    return r(node)


def _modelica(node: ast.expr) -> tuple[str, int]:
    """(text, precedence) in Modelica's grammar: 1 a sum or a leading unary minus, 2 a product,
    3 a power, 4 a primary (a name, a number, a call). Parentheses only where the tree needs them."""
    if isinstance(node, ast.Constant):
        return _number(node.value), 4
    if isinstance(node, ast.Name):
        return node.id, 4
    if isinstance(node, ast.UnaryOp):
        text, prec = _modelica(node.operand)
        return "-" + (text if prec >= 2 else f"({text})"), 1
    if isinstance(node, ast.Call):
        text, prec = _modelica(node.args[0])
        if node.func.id == "sq":
            return (text if prec == 4 else f"({text})") + "^2", 3
        return f"{FUNCTIONS[node.func.id][1]}({text})", 4
    op = _OPS[type(node.op)]
    p = _PRECEDENCE[op]
    left, lp = _modelica(node.left)
    right, rp = _modelica(node.right)
    left = left if lp >= p else f"({left})"
    right = right if rp > p else f"({right})"
    return left + (f" {op} " if p == 1 else op) + right, p


#: F = (F_c + F_s exp(-(v/v_s)^2)) tanh(v/v_c) + b v (docs/plant.md); slope: its value at v = 0
FRICTION_LAW = FrictionLaw(
    force="(coulomb_n + stribeck_n * exp(-sq(v / stribeck_velocity_m_s))) * tanh(v / stick_velocity_m_s)"
          " + viscous_n_s_m * v",
    slope="(coulomb_n + stribeck_n) / stick_velocity_m_s + viscous_n_s_m",
    gains=("coulomb_n", "stribeck_n", "viscous_n_s_m"),
)
