"""Modelica exchange (ffc export-modelica / import-modelica, ffc.modelica).

Reference numbers: Table I of the paper (conftest literals), closed forms of
the hand-written test models, and ffcore.plant.PhysicalPlant for the friction
block. The exported file is always read back through the grammar and its
equations, never through the exporter's own numbers.
"""

import json
import os
import re

import numpy as np
import pytest
import scipy.linalg as sla

from ffc.cli import main
from ffc.modelica import (
    ClassNotFoundError,
    LibraryVersionError,
    ModelicaError,
    MissingValueError,
    ModelicaSyntaxError,
    NonlinearModelError,
    NotSISOError,
    UnsupportedConstructError,
    export_package,
    import_model,
    library_path,
    parse_text,
)
from ffc.modelica.evaluate import linear_system
from ffc.modelica.library import check_uses
from ffc.modelica.flatten import find_class, flatten
from ffc.modelica.realize import step_response
from ffc.modelica.simulate import ExplicitModel
from ffcore import ContinuousModel, ModelData, load_model, make_profile
from ffcore.plant import HARDWARE_LIKE, LINEAR, PhysicalPlant, PlantParams

from conftest import TABLE_I_DC, table_i_roots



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
package Blocks
  block Lag "first-order lag written in the file"
    parameter Real T;
    Modelica.Blocks.Interfaces.RealInput u;
    Modelica.Blocks.Interfaces.RealOutput y;
  equation
    T*der(y) = u - y;
  end Lag;
  block Casc "block diagram of the file's own blocks: feedback around two lags"
    extends Modelica.Blocks.Interfaces.SISO;
    Lag a(T = 1e-3);
    Lag b(T = 1e-2);
    Real e;
  equation
    e = u - 0.5*b.y;
    connect(a.u, e);
    connect(a.y, b.u);
    y = 2*b.y;
  end Casc;
  block One "one component and nothing else: its connectors are the model's"
    Lag only(T = 0.25);
  end One;
end Blocks;
"""


def test_plain_equations_and_block_diagrams_of_the_files_own_classes():
    plain = import_model(text=MODELS, class_name="Plain").model
    assert nearest_rel_error(plain.poles, [complex(-1, 2**0.5), complex(-1, -(2**0.5))]) < 1e-12
    assert nearest_rel_error(plain.zeros, [-2.0]) < 1e-12          # (0.5 s + 1)/(s^2 + 2 s + 3)
    assert plain.dc_gain == pytest.approx(1 / 3, rel=1e-12)
    casc = import_model(text=MODELS, class_name="Blocks.Casc").model
    # y = 2 b, b = L_b L_a (u - 0.5 b): y/u = 2 L / (1 + 0.5 L), L = 1/((1e-3 s + 1)(1e-2 s + 1))
    den = np.polyadd(np.polymul([1e-3, 1], [1e-2, 1]), [0.5])
    assert nearest_rel_error(casc.poles, np.roots(den)) < 1e-12
    assert casc.zeros.size == 0 and casc.dc_gain == pytest.approx(2 / 1.5, rel=1e-12)
    one = import_model(text=MODELS, class_name="Blocks.One")
    assert nearest_rel_error(one.model.poles, [-4.0]) < 1e-12 and one.model.dc_gain == pytest.approx(1.0, rel=1e-12)
    assert any("only component only" in n for n in one.notes)


def test_a_model_built_from_library_blocks_needs_the_library(tmp_path):
    # without a library, ffcore knows only the MSL interfaces: the class and where libraries were looked for
    text = "model M\n  Modelica.Blocks.Continuous.PI pi(k = 2, T = 0.1);\nend M;\n"
    with pytest.raises(ClassNotFoundError) as info:
        import_model(text=text, environ={})
    msg = str(info.value)
    assert msg.startswith("<text>:2:33: class 'Modelica.Blocks.Continuous.PI' is not defined")
    assert "no library path was given (neither --library DIR nor the environment variable MODELICAPATH)" in msg
    # a library path without the library: named, with every directory searched
    empty = tmp_path / "libs"
    empty.mkdir()
    with pytest.raises(ClassNotFoundError) as info:
        import_model(text=text, environ={"MODELICAPATH": str(empty)})
    assert "no library 'Modelica' is on the library path" in str(info.value)
    assert f"searched {empty} (MODELICAPATH)" in str(info.value)


TWO_MASS = """
model TwoMass "PD position loop on two masses and a spring-damper, as Modelica.Mechanics.Translational writes them"
  parameter Real m1 = 0.5, m2 = 0.1, c = 4e4, d = 20, kp = 2e3, kd = 40;
  input Real r "position command";
  output Real y "position of mass 1";
  Real f, s1(start = 0), v1, s2, v2, s_rel, v_rel, f_c, f_d, fs, lossPower, w, k;
equation
  f = kp*(r - s1) - kd*v1;
  v1 = der(s1);
  m1*der(v1) = f + fs;
  v2 = der(s2);
  m2*der(v2) = -fs;
  s_rel = s2 - s1;       // the spring's elongation is differentiated too: a higher-index DAE
  v_rel = der(s_rel);
  w = 2*d;               // a constant computed by an equation ...
  k = w/2;               // ... and another from it, used in a product below
  f_c = c*s_rel;
  f_d = k*v_rel;
  fs = f_c + f_d;
  lossPower = f_d*v_rel; // nonlinear, but the output does not depend on it
  y = s1;
end TwoMass;
"""


def test_higher_index_mechanics_with_an_unused_nonlinear_equation():
    # hand-derived: P = N/D, N = m2 s^2 + d s + c, D = s^2 (m1 m2 s^2 + (m1 + m2)(d s + c));
    # y/r = kp N / (D + (kp + kd s) N)
    r = import_model(text=TWO_MASS, environ={})
    m1, m2, c, d, kp, kd = 0.5, 0.1, 4e4, 20.0, 2e3, 40.0
    N = np.array([m2, d, c])
    D = np.polymul([1.0, 0.0, 0.0], [m1 * m2, (m1 + m2) * d, (m1 + m2) * c])
    den = np.polyadd(D, np.polymul([kd, kp], N))
    assert nearest_rel_error(r.model.poles, np.roots(den)) < 1e-12
    assert nearest_rel_error(r.model.zeros, np.roots(N)) < 1e-12
    assert r.model.dc_gain == pytest.approx(1.0, rel=1e-12)
    assert r.model.gain == pytest.approx(kp * m2 / (m1 * m2), rel=1e-12)
    assert any("higher-index" in n for n in r.notes)
    assert any("left out" in n and "f_d*v_rel" in n for n in r.notes)


def test_library_path_versions_and_uses_annotations(tmp_path):
    # --library first, then MODELICAPATH; a library's own folder searches its parent; versioned folders
    a, b = tmp_path / "a", tmp_path / "b"
    (a / "Lib").mkdir(parents=True)
    (a / "Lib" / "package.mo").write_text('package Lib\n  annotation(version = "2.1.0", conversion(noneFromVersion = '
                                          '"2.0.0", from(version = {"1.0"}, script = "x.mos")));\nend Lib;\n')
    (b / "Old 1.0").mkdir(parents=True)
    (b / "Old 1.0" / "package.mo").write_text('package Old\n  annotation(version = "1.0");\nend Old;\n')
    path = library_path([a / "Lib"], environ={"MODELICAPATH": os.pathsep.join([str(b), str(tmp_path / "none")])})
    assert path.roots == (a.resolve(), b.resolve()) and path.origins == ("--library", "MODELICAPATH")
    lib, old = path.find("Lib"), path.find("Old")
    assert (lib.version, lib.none_from, lib.converts_from) == ("2.1.0", ("2.0.0",), ("1.0",))
    assert old.version == "1.0" and old.path == b.resolve() / "Old 1.0"
    assert path.find("Nope") is None

    def uses(version):
        return parse_text(f'model M\n  annotation(uses(Lib(version = "{version}")));\nend M;\n', filename="m.mo")

    assert check_uses(uses("2.1.0"), path) == []
    assert "reads 2.0.0 models unchanged" in check_uses(uses("2.0.0"), path)[0]
    with pytest.raises(LibraryVersionError, match=r"m.mo:2:\d+: M uses Lib version 1.0, but the library on the path is "
                                                  r"version 2.1.0 .*only through a conversion script"):
        check_uses(uses("1.0"), path)
    with pytest.raises(ClassNotFoundError, match="uses the library Nope 3, which is not on the library path"):
        check_uses(parse_text('model M\n  annotation(uses(Nope(version = "3")));\nend M;\n'), path)
    with pytest.raises(ModelicaError, match="not a directory"):
        library_path([tmp_path / "missing"], environ={})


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
    "own param": ("block L\n  parameter Real T;\n  Modelica.Blocks.Interfaces.RealInput u;\n"
                  "  Modelica.Blocks.Interfaces.RealOutput y;\nequation\n  T*der(y) = u - y;\nend L;\n"
                  "model M\n  L f;\nend M;\n", "M", MissingValueError, "'f.T' has no value"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_is_a_clear_error(case):
    text, cls, error, message = BAD[case]
    with pytest.raises(error, match=message.replace("[", r"\[").replace("*", r"\*")):
        import_model(text=text, class_name=cls, environ={})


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
