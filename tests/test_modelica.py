"""Modelica exchange (ffc export-modelica / import-modelica, ffc.modelica).

Reference numbers: Table I of the paper (conftest literals), closed forms of
the hand-written test models, and ffcore.plant.PhysicalPlant for the friction
block. The exported file is always read back through the grammar and its
equations, never through the exporter's own numbers.
"""

import json
import re
from pathlib import Path
from fractions import Fraction

import numpy as np
import pytest
import scipy.linalg as sla

from ffc.cli import main
from ffc.modelica import (
    ClassNotFoundError,
    MissingValueError,
    ModelicaSyntaxError,
    NonlinearModelError,
    NotSISOError,
    UnsupportedConstructError,
    export_package,
    import_model,
    parse_text,
)
from ffc.modelica.evaluate import linear_system
from ffc.modelica.flatten import find_class, flatten
from ffc.modelica.realize import step_response
from ffc.modelica.simulate import ExplicitModel
from ffcore import ContinuousModel, ModelData, load_model, make_profile
from ffcore.plant import HARDWARE_LIKE, LINEAR, PhysicalPlant, PlantParams

from conftest import TABLE_I_DC, table_i_roots

DATA = Path(__file__).parent / "data"


def nearest_rel_error(got, want):
    """Largest relative distance from each expected root to its nearest unused computed root."""
    got = list(np.asarray(got, dtype=complex))
    assert len(got) == len(want)
    worst = 0.0
    for w in want:
        j = int(np.argmin([abs(g - w) for g in got]))
        worst = max(worst, abs(got.pop(j) - w) / abs(w))
    return worst


@pytest.fixture(scope="module")
def paper():
    return load_model()


@pytest.fixture(scope="module")
def exported(paper):
    return export_package(paper, HARDWARE_LIKE, source_file="wen_potsaid_2004.json")


def linear_of(text, cls):
    tree = parse_text(text, filename="Stage.mo")
    return linear_system(flatten(tree, find_class(tree, cls)))


# ------------------------------------------------------------------ round trip and cross-checks


def test_cli_round_trip_json_mo_json(tmp_path, paper):
    mo, js = tmp_path / "Stage.mo", tmp_path / "m.json"
    assert main(["export-modelica", "--out", str(mo), "--quiet"]) == 0
    assert main(["import-modelica", str(mo), "--out", str(js), "--quiet"]) == 0
    back = load_model(js)
    poles, zeros = table_i_roots()
    assert nearest_rel_error(back.poles, poles) < 1e-9
    assert nearest_rel_error(back.zeros, zeros) < 1e-9
    assert back.gain == pytest.approx(paper.gain, rel=1e-9)
    assert back.dc_gain == pytest.approx(TABLE_I_DC, rel=1e-9)
    assert back.name == paper.name and back.input_unit == "m" and back.output_unit == "m"
    assert json.loads(js.read_text())["source"]["modelica_class"].endswith(".Stage")


def test_exported_equations_reproduce_the_step_response(exported, paper):
    # state space from the parsed equations; exact ZOH stepping with our own matrix exponential
    ls = linear_of(exported, "Stage")
    n = ls.A.shape[0]
    dt = 1e-6
    M = np.zeros((n + 1, n + 1))
    M[:n, :n], M[:n, n] = ls.A * dt, ls.B[:, 0] * dt
    E = sla.expm(M)
    x = np.zeros(n)
    y = []
    for _ in range(2001):
        y.append(float(ls.C[0] @ x + ls.D[0, 0]))
        x = E[:n, :n] @ x + E[:n, n]
    t = np.arange(2001) * dt
    ref = ContinuousModel.from_data(paper).step(t[::20])
    assert np.max(np.abs(np.array(y)[::20] - ref)) < 1e-9
    assert abs(y[-1]) > 0.5  # a real response, not zeros


def test_export_is_a_cascade_of_well_scaled_sections(exported):
    tree = parse_text(exported)
    stage = find_class(tree, "Stage")
    sections = [c for c in stage.elements if getattr(c, "type_name", "") == "SecondOrderSection"]
    assert len(sections) == 5
    for comp in sections:
        for em in comp.modification.args:
            if em.name[0] != "w0":
                value = em.mod.value
                v = -value.operand.value if hasattr(value, "operand") else value.value
                assert abs(v) < 10, (comp.name, em.name, v)  # no polynomial in rad/s anywhere
    assert "uses(Modelica(version = \"4.0.0\"))" in exported
    assert "Modelica.Blocks.Interfaces.RealInput u(unit = \"m\")" in exported
    assert "Table I" in exported and "J. T. Wen and B. Potsaid" in exported  # the documentation names the source


def test_hand_written_transfer_function_imports_to_the_model_it_states():
    r = import_model(DATA / "servo_tf.mo")
    wn, zeta, p, z, K = 2 * np.pi * 2300, 0.35, 4.0e4, 9.0e4, 0.98
    pole = complex(-zeta * wn, wn * np.sqrt(1 - zeta**2))
    assert nearest_rel_error(r.model.poles, [pole, pole.conjugate(), -p]) < 1e-12
    assert nearest_rel_error(r.model.zeros, [z]) < 1e-12
    assert r.model.dc_gain == pytest.approx(K, rel=1e-12)
    assert r.model.gain == pytest.approx(-K * wn**2 * p / z, rel=1e-12)
    assert r.class_name == "ServoTF" and r.model.output_unit == "m"


def test_paper_model_as_raw_transfer_function_in_rad_s():
    # exact integer polynomial coefficients (Table I values are integers in rad/s), written as doubles:
    # the denominator spans 1.6e45; the importer scales time before forming a companion matrix
    poles, zeros = table_i_roots()

    def poly(roots):
        c = [1]
        for r in roots:
            if r.imag > 0:
                c = list(np.convolve(np.array(c, dtype=object),
                                     np.array([1, -2 * int(r.real), int(r.real) ** 2 + int(r.imag) ** 2], dtype=object)))
            elif r.imag == 0:
                c = list(np.convolve(np.array(c, dtype=object), np.array([1, -int(r.real)], dtype=object)))
        return c

    k = Fraction(load_model().gain)
    b = "{" + ", ".join(repr(float(k * x)) for x in poly(zeros)) + "}"
    a = "{" + ", ".join(repr(float(x)) for x in poly(poles)) + "}"
    text = (f"model PaperTF\n  Modelica.Blocks.Continuous.TransferFunction G(b = {b}, a = {a});\nend PaperTF;\n")
    r = import_model(text=text)
    assert nearest_rel_error(r.model.poles, poles) < 1e-12
    assert nearest_rel_error(r.model.zeros, zeros) < 1e-12
    assert r.model.dc_gain == pytest.approx(TABLE_I_DC, rel=1e-12)


MODELS = """
model Plain "plain der(x) equations with parameters"
  parameter Real a = 3;
  parameter Real c[2] = {1, 0.5};
  input Real u;
  output Real y;
  Real x[2];
equation
  der(x[1]) = x[2];
  der(x[2]) = -a*x[1] - 2*x[2] + u;
  y = c*x;
end Plain;
model SS "MSL StateSpace, its connectors used directly"
  Modelica.Blocks.Continuous.StateSpace plant(A = [0, 1; -4, -1], B = [0; 1], C = [1, 0], D = [0]);
end SS;
package Blocks
  block Casc "block diagram: feedback around first- and second-order blocks"
    Modelica.Blocks.Interfaces.RealInput u;
    Modelica.Blocks.Interfaces.RealOutput y;
    Modelica.Blocks.Continuous.FirstOrder f(k = 2, T = 1e-3);
    Modelica.Blocks.Continuous.SecondOrder s(w = 1e4, D = 0.1);
    Modelica.Blocks.Math.Feedback fb;
    Modelica.Blocks.Math.Gain g(k = 0.5);
  equation
    connect(u, fb.u1);
    connect(fb.y, f.u);
    connect(f.y, s.u);
    connect(s.y, y);
    connect(s.y, g.u);
    connect(g.y, fb.u2);
  end Casc;
end Blocks;
"""


def test_state_space_block_diagram_and_plain_equations():
    plain = import_model(text=MODELS, class_name="Plain").model
    assert nearest_rel_error(plain.poles, [complex(-1, 2**0.5), complex(-1, -(2**0.5))]) < 1e-12
    assert nearest_rel_error(plain.zeros, [-2.0]) < 1e-12          # (0.5 s + 1)/(s^2 + 2 s + 3)
    assert plain.dc_gain == pytest.approx(1 / 3, rel=1e-12)
    ss = import_model(text=MODELS, class_name="SS").model
    assert nearest_rel_error(ss.poles, [complex(-0.5, 15**0.5 / 2), complex(-0.5, -(15**0.5) / 2)]) < 1e-12
    assert ss.zeros.size == 0 and ss.dc_gain == pytest.approx(0.25, rel=1e-12)
    casc = import_model(text=MODELS, class_name="Blocks.Casc").model
    # closed loop: L = 2/(1e-3 s + 1) * 1e8/(s^2 + 2e3 s + 1e8), y/u = L / (1 + 0.5 L)
    den = np.polyadd(np.polymul([1e-3, 1], [1, 2e3, 1e8]), [1e8])
    assert nearest_rel_error(casc.poles, np.roots(den)) < 1e-10
    assert casc.dc_gain == pytest.approx(1.0, rel=1e-12)


# ------------------------------------------------------------------ the friction block


def test_friction_block_has_the_plant_parameters_with_units(exported):
    tree = parse_text(exported)
    blk = find_class(tree, "StageWithFriction")
    params = {c.name: c for c in blk.elements if getattr(c, "prefixes", None) and "parameter" in c.prefixes}
    physical = set(PlantParams.names()) - {"quantization_m", "noise_std_m", "noise_seed", "substep_s"}
    assert physical <= set(params)
    assert params["coulomb_n"].type_name == "Modelica.Units.SI.Force"
    assert params["input_delay_s"].type_name == "Modelica.Units.SI.Time"
    assert all(params[n].description for n in physical)
    assert {"final"} <= params["mode_frequency_shift"].prefixes  # applied at export time
    assert "delay(u, input_delay_s)" in exported and "tanh(v/stick_velocity_m_s)" in exported


def test_friction_block_evaluated_in_process_matches_the_physical_plant(exported, paper):
    tree = parse_text(exported, filename="Stage.mo")
    block = ExplicitModel(flatten(tree, find_class(tree, "StageWithFriction")))
    dt = 1e-5
    t = np.arange(160) * dt
    u = make_profile("trapezoid", 500e-6, 2.0, 2942.0).evaluate(t)[0] / paper.dc_gain
    mo = block.simulate(u, dt).output
    cont = ContinuousModel.from_data(paper)
    ref = PhysicalPlant(cont, HARDWARE_LIKE).simulate(u, dt).true_position
    lin = PhysicalPlant(cont, LINEAR).simulate(u, dt).true_position
    # continuous friction vs ffcore's force held over 1.25 us sub-steps: measured 3.7e-9 m
    assert np.max(np.abs(mo - ref)) < 1e-8
    assert np.max(np.abs(ref - lin)) > 100 * 1e-8  # friction and mismatch do show


# ------------------------------------------------------------------ bad input


BAD = {
    "syntax": ("model M\n  Real x;\nequation\n  der(x) = -x +* 2;\nend M;\n", None, ModelicaSyntaxError, ":4:"),
    "nonlinear": ("model M\n  input Real u; output Real y;\n  Real x;\nequation\n  der(x) = -x^2 + u;\n  y = x;\nend M;\n",
                  None, NonlinearModelError, "not a linear model"),
    "multi-input": ("model M\n  input Real u1; input Real u2; output Real y;\nequation\n  y = u1 + u2;\nend M;\n",
                    None, NotSISOError, "multi-input"),
    "no value": ("model M\n  parameter Real T;\n  input Real u; output Real y;\nequation\n  T*der(y) = u - y;\nend M;\n",
                 None, MissingValueError, "parameter 'T' has no value"),
    "no class": ("model M\n  input Real u; output Real y;\nequation\n  der(y) = u - y;\nend M;\n", "Nope",
                 ClassNotFoundError, "'Nope' does not exist"),
    "when": ("model M\n  input Real u; output Real y;\nequation\n  der(y) = u - y;\n  when y > 1 then\n  end when;\n"
             "end M;\n", None, UnsupportedConstructError, ":5:"),
    "msl param": ("model M\n  Modelica.Blocks.Continuous.FirstOrder f(k = 2);\nend M;\n", None, MissingValueError,
                  "'f.T' has no value"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_is_a_clear_error(case):
    text, cls, error, message = BAD[case]
    with pytest.raises(error, match=message.replace("[", r"\[").replace("*", r"\*")):
        import_model(text=text, class_name=cls)


@pytest.mark.parametrize("case", ["syntax", "nonlinear", "multi-input", "no value", "no class"])
def test_cli_bad_input_exits_nonzero_and_writes_nothing(tmp_path, capsys, case):
    text, cls, _, message = BAD[case]
    mo = tmp_path / "in.mo"
    mo.write_text(text)
    out = tmp_path / "out.json"
    argv = ["import-modelica", str(mo), "--out", str(out), "--quiet"] + (["--class", cls] if cls else [])
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_syntax_error_gives_line_and_column():
    with pytest.raises(ModelicaSyntaxError) as info:
        parse_text("model M\n  Real x\nequation\nend M;\n", filename="f.mo")
    assert (info.value.line, info.value.column) == (3, 1)
    assert str(info.value).startswith("f.mo:3:1: syntax error")
    with pytest.raises(ModelicaSyntaxError, match="after the last complete class"):
        parse_text("model M\nend M;\ngarbage\n")


def test_friction_block_is_named_nonlinear_on_import(tmp_path, exported):
    mo = tmp_path / "Stage.mo"
    mo.write_text(exported)
    with pytest.raises(NonlinearModelError, match=r"StageWithFriction is not a linear model.*delay.*"):
        import_model(mo, class_name="StageWithFriction")


def test_reproduce_writes_the_stage_as_modelica(reproduce_report, paper):
    out = reproduce_report.out   # the session's one run of the README's main command
    r = import_model(out / "Stage.mo", class_name="Stage")
    assert nearest_rel_error(r.model.poles, paper.poles) < 1e-9
    assert (out / "report.md").exists()


@pytest.mark.parametrize("poles, zeros", [
    ([-100.0, complex(-2000, 3000), complex(-2000, -3000)], [5e4]),          # odd order: a first-order section
    ([-1000.0, -3000.0], [-2000.0, 4000.0]),                                  # biproper: feedthrough
    ([-10.0, -20.0, -30.0, -40.0, -5e5], [complex(10, 700), complex(10, -700)]),  # real pole pairs, spread scales
])
def test_other_model_shapes_round_trip(poles, zeros):
    cont = ContinuousModel.from_zpk(poles, zeros, 3.0)
    model = ModelData(name="shape", poles=cont.poles, zeros=cont.zeros, dc_gain=cont.dc_gain, gain=3.0)
    text = export_package(model, LINEAR)
    back = import_model(text=text, class_name="Stage").model
    assert nearest_rel_error(back.poles, poles) < 1e-12
    if zeros:
        assert nearest_rel_error(back.zeros, zeros) < 1e-12
    assert back.gain == pytest.approx(3.0, rel=1e-12)
    ls = linear_of(text, "Stage")
    t = np.linspace(0, 2e-3, 9)
    ref = cont.step(t)
    assert np.max(np.abs(step_response(ls.A, ls.B, ls.C, ls.D, t) - ref)) < 1e-9 * max(1.0, np.max(np.abs(ref)))


def test_exported_package_parses_with_a_second_independent_grammar(exported):
    # pymoca's own ANTLR grammar (Modelica 3.x): a check that does not share our parser's quirks
    pymoca_parser = pytest.importorskip("pymoca.parser")
    tree = pymoca_parser.parse(exported)
    pkg = tree.classes["WenPotsaid2004Stage"]
    assert {"Stage", "StageWithFriction", "SecondOrderSection"} <= set(pkg.classes)


def test_exported_si_types_exist_in_msl4(exported):
    # the importer accepts any Modelica.Units.SI name as Real, so check the export's names against MSL 4.0.0
    msl4 = {"AngularFrequency", "Force", "Frequency", "Mass", "Position", "Time", "TranslationalDampingConstant",
            "TranslationalSpringConstant", "Velocity", "Length", "Acceleration"}
    used = set(re.findall(r"Modelica\.Units\.SI\.(\w+)", exported))
    assert used and used <= msl4
