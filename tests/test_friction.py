"""The friction law, defined once (ffcore.friction), and its three renderings.

Python (what the pure-Python plant evaluates), C (the engine's plant_physics.h,
called through the compiled library) and Modelica (the StageWithFriction
equation, parsed and evaluated here by a small evaluator of Modelica's
expression grammar written for this test) must give the same force; the
reference is the law as docs/plant.md writes it, typed out below.
"""

import ctypes
import math
import re

import numpy as np
import pytest

from ffcore.errors import CompilerError, ModelError
from ffcore.friction import FRICTION_LAW, FrictionLaw
from ffcore.plant import HARDWARE_LIKE, LINEAR, PARAM_INFO

try:
    from ffcore.engine.build import load_engine
    LIB = load_engine("c")
except CompilerError:
    LIB = None


def documented_law(p, v):
    """F = (F_c + F_s exp(-(v/v_s)^2)) tanh(v/v_c) + b v (docs/plant.md, the paper's Section II-E stand-in)."""
    return ((p.coulomb_n + p.stribeck_n * math.exp(-((v / p.stribeck_velocity_m_s) ** 2)))
            * math.tanh(v / p.stick_velocity_m_s) + p.viscous_n_s_m * v)


def random_cases(seed, n=40):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        p = LINEAR.with_values(coulomb_n=float(rng.uniform(0, 20)), stribeck_n=float(rng.uniform(0, 5)),
                               stribeck_velocity_m_s=float(10 ** rng.uniform(-4, -1)),
                               viscous_n_s_m=float(rng.uniform(0, 500)),
                               stick_velocity_m_s=float(10 ** rng.uniform(-5, -2)))
        v = rng.normal(0, 1, 25) * 10 ** rng.uniform(-6, 0, 25)
        yield p, v


# ---------------------------------------------------------------------- a small Modelica evaluator
_TOKEN = re.compile(r"\s*(?:(\d+\.?\d*(?:[eE][+-]?\d+)?)|([A-Za-z_][A-Za-z_0-9]*)|(.))")


class _ModelicaExpression:
    """Recursive descent over Modelica 3.6's expression grammar (sections 3.4 and B.2.7):
    expression := [-] term {(+|-) term}; term := factor {(*|/) factor};
    factor := primary [^ primary]; primary := number | name | name(expression) | (expression)."""

    FUNCTIONS = {"exp": math.exp, "tanh": math.tanh}

    def __init__(self, text: str, env: dict):
        self.text, self.env, self.pos = text, env, 0
        self.tokens = [m.group(m.lastindex) for m in _TOKEN.finditer(text) if m.lastindex]

    def peek(self):
        return self.tokens[self.pos] if self.pos < len(self.tokens) else None

    def take(self, expected=None):
        tok = self.tokens[self.pos]
        if expected is not None and tok != expected:
            raise SyntaxError(f"expected {expected!r}, got {tok!r} in {self.text!r}")
        self.pos += 1
        return tok

    def expression(self):
        neg = self.peek() == "-"
        if neg:
            self.take()
        value = -self.term() if neg else self.term()
        while self.peek() in ("+", "-"):
            value = value + self.term() if self.take() == "+" else value - self.term()
        return value

    def term(self):
        value = self.factor()
        while self.peek() in ("*", "/"):
            value = value * self.factor() if self.take() == "*" else value / self.factor()
        return value

    def factor(self):
        base = self.primary()
        if self.peek() == "^":
            self.take()
            return base ** self.primary()
        return base

    def primary(self):
        tok = self.take()
        if tok == "(":
            value = self.expression()
            self.take(")")
            return value
        if re.fullmatch(r"\d.*", tok):
            return float(tok)
        if self.peek() == "(":
            self.take("(")
            arg = self.expression()
            self.take(")")
            return self.FUNCTIONS[tok](arg)
        return self.env[tok]


def modelica_eval(text: str, env: dict) -> float:
    """Evaluate a Modelica arithmetic expression: + - * / ^, unary minus, parentheses, exp(), tanh()."""
    parser = _ModelicaExpression(text, env)
    value = parser.expression()
    if parser.pos != len(parser.tokens):
        raise SyntaxError(f"trailing {parser.tokens[parser.pos:]} in {text!r}")
    return value


def test_the_evaluator_reads_modelica_precedence():
    assert modelica_eval("-2^2 + 3*4/2 - (1 - 2)", {}) == -4 + 6 + 1
    assert modelica_eval("-x*y + exp(0)", {"x": 2.0, "y": 3.0}) == -5.0


# ---------------------------------------------------------------------- the renderings agree
def test_python_rendering_is_the_documented_law():
    for p, v in random_cases(1):
        force = FRICTION_LAW.bind(p)[0]
        for x in v:
            assert force(x) == pytest.approx(documented_law(p, x), rel=1e-14, abs=1e-300)


@pytest.mark.skipif(LIB is None, reason="needs a C compiler for the compiled engine")
def test_c_rendering_gives_the_same_doubles_as_python():
    from ffcore.engine.binding import parameters

    for p, v in random_cases(2):
        force = FRICTION_LAW.bind(p)[0]
        cp = parameters(p)
        for x in v:
            assert LIB.plant_friction(ctypes.byref(cp), float(x)) == force(x)


def test_modelica_rendering_evaluates_to_the_same_force():
    text = FRICTION_LAW.modelica_expression()
    for p, v in random_cases(3):
        force = FRICTION_LAW.bind(p)[0]
        env = {name: getattr(p, name) for name in FRICTION_LAW.parameters}
        for x in v:
            assert modelica_eval(text, {**env, "v": float(x)}) == pytest.approx(force(x), rel=1e-14, abs=1e-300)


def test_the_exported_modelica_block_carries_the_law():
    from ffc.modelica.export import export_package
    from ffcore import load_model

    text = export_package(load_model(), HARDWARE_LIKE)
    block = text[text.index("block StageWithFriction"):text.index("end StageWithFriction;")]
    (rhs,) = re.findall(r"^\s*f = (.*);$", block, re.M)
    env = {}
    for name in FRICTION_LAW.parameters:
        decl = re.search(rf"parameter (\S+) {name} = (\S+) ", block)
        assert decl, name
        env[name] = float(decl.group(2))
        unit = PARAM_INFO[name][0]
        assert decl.group(1) == {"N": "Modelica.Units.SI.Force", "m/s": "Modelica.Units.SI.Velocity",
                                 "N.s/m": "Modelica.Units.SI.TranslationalDampingConstant"}[unit]
    force = FRICTION_LAW.bind(HARDWARE_LIKE)[0]
    for x in (-3e-3, -1e-4, -2e-6, 0.0, 5e-7, 7e-5, 2e-3, 0.4):
        assert modelica_eval(rhs, {**env, "v": x}) == pytest.approx(force(x), rel=1e-14, abs=1e-300)


# ---------------------------------------------------------------------- the law's other statements
def test_slope_bounds_the_law_and_gains_switch_it_off():
    for p, _ in random_cases(4, n=15):
        force, slope, active = FRICTION_LAW.bind(p)
        v = np.linspace(-20, 20, 40001) * p.stick_velocity_m_s
        f = np.array([force(x) for x in v])
        assert np.max(np.abs(np.diff(f) / np.diff(v))) <= slope * (1 + 1e-6)
        assert active
    off = LINEAR.with_values(coulomb_n=0.0, stribeck_n=0.0, viscous_n_s_m=0.0)
    force, _, active = FRICTION_LAW.bind(off)
    assert not active and all(force(x) == 0.0 for x in (-1.0, -1e-6, 0.0, 3e-5, 2.0))
    assert FRICTION_LAW.bind(HARDWARE_LIKE)[2]


@pytest.mark.parametrize("force, slope, match", [
    ("coulomb_n + v", "viscous_n_s_m", "adds"),
    ("coulomb_n * tanh(v)", "viscous_n_s_m", "must be dimensionless"),
    ("coulomb_n * abs(v / stick_velocity_m_s)", "viscous_n_s_m", r"'abs\(v / stick_velocity_m_s\)' is not allowed"),
    ("coulomb_n + mystery_n", "viscous_n_s_m", "'mystery_n' is not allowed"),
    ("coulomb_n * noise_seed", "viscous_n_s_m", "'noise_seed' is not allowed"),
    ("coulomb_n", "coulomb_n", "has units"),
    ("coulomb_n +", "viscous_n_s_m", "is not an expression"),
])
def test_a_law_that_does_not_check_out_is_refused(force, slope, match):
    with pytest.raises(ModelError, match=match):
        FrictionLaw(force=force, slope=slope, gains=("coulomb_n",))


def test_renderings_are_fully_parenthesised_in_c_and_minimal_in_modelica():
    law = FrictionLaw(force="coulomb_n - viscous_n_s_m * (v - stick_velocity_m_s) / 2", slope="viscous_n_s_m",
                      gains=("coulomb_n",))
    assert law.modelica_expression() == "coulomb_n - viscous_n_s_m*(v - stick_velocity_m_s)/2.0"
    assert law.c_expression() == "(p->coulomb_n - ((p->viscous_n_s_m * (v - p->stick_velocity_m_s)) / 2.0))"
    assert FRICTION_LAW.modelica_expression() == (
        "(coulomb_n + stribeck_n*exp(-(v/stribeck_velocity_m_s)^2))*tanh(v/stick_velocity_m_s) + viscous_n_s_m*v")
