"""Modelica against the real tools: the compiler rumoca and the Modelica Standard Library 4.1.0 (issue 14).

Reference numbers: transfer functions derived by hand in this file from the
models' own equations (the servo, the blocks, from the MSL's documented
equations), ffcore.model.ContinuousModel (the exported Stage) and
ffcore.plant.PhysicalPlant (the friction block). The compiler is rumoca, an
independent implementation of Modelica (in Rust), given the real library.
Skipped, with the reason, where rumoca or <shared>/msl/4.1.0 is absent.

Every compile against the MSL costs seconds (4-12 s measured on this shared
machine, docs/design/modelica.md), so each model is compiled once per session
(fixtures); the CLI tests reuse those compiles through the compiler's
in-process cache.
"""

from __future__ import annotations

import json
import os
import time
from fractions import Fraction
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from conftest import REPO, TABLE_I_DC, require_shared, table_i_roots
from ffc.cli import main
from ffc.modelica import (
    ClassNotFoundError,
    LibraryVersionError,
    ModelicaSyntaxError,
    StructureError,
    compiler,
    export_package,
    import_model,
    library_path,
    parse_text,
)
from ffc.modelica.library import check_uses
from ffcore import ContinuousModel, load_model, zoh
from ffcore.era import impulse_from_records
from ffcore.modelfile import save_model
from ffcore.plant import HARDWARE_LIKE, LINEAR, PhysicalPlant
from ffcore.sysid import identify_impulse

EXAMPLE = REPO / "examples" / "vendor_servo.mo"
BAD = Path(__file__).parent / "data" / "bad_servos.mo"
SIM = dict(solver="bdf", rtol=1e-12, atol=1e-16)


@pytest.fixture(scope="session")
def msl() -> Path:
    pytest.importorskip("rumoca", reason="the Modelica compiler rumoca is not installed (pip install 'ffcore[modelica]')")
    lib = require_shared("the Modelica Standard Library 4.1.0") / "msl" / "4.1.0"
    if not (lib / "Modelica" / "package.mo").is_file():
        pytest.fail(f"the Modelica Standard Library 4.1.0 source is missing from the shared folder ({lib})")
    return lib


@pytest.fixture(scope="session")
def session(msl):
    import rumoca

    return rumoca.Session(roots=[str(msl)])


def simulate(session, text: str, model: str, horizon_s: float, dt_s: float):
    """Compile `text` (packages + a harness) with rumoca and simulate it from rest."""
    import rumoca

    m = session.loads(text, model=model, filename="/nonexistent-ffc-tests/harness.mo")  # no siblings read
    return m.simulate(t=(0.0, horizon_s), dt=dt_s, config=rumoca.SimConfig(**SIM))


def rel_error(got, want) -> float:
    return float(np.max(np.abs(np.asarray(got) - np.asarray(want))) / np.max(np.abs(want)))


def nearest_rel_error(got, want) -> float:
    got = list(np.asarray(got, dtype=complex))
    worst = 0.0
    for w in np.atleast_1d(want):
        j = int(np.argmin([abs(g - w) for g in got]))
        worst = max(worst, abs(got.pop(j) - w) / abs(w))
    return worst


def frequency_response(model, s):
    return model.gain * np.prod(s[:, None] - model.zeros[None, :], axis=1) / np.prod(s[:, None] - model.poles[None, :], axis=1)


# ------------------------------------------------------------------ 1. the export, compiled by rumoca

A_MOVE = 500e-6   # the paper's move [m]
T_MOVE = 1e-3     # a cycloid over 1 ms: position, velocity and acceleration continuous


def cycloid(t):
    t = np.asarray(t, dtype=float)
    return np.where(t < T_MOVE, t / T_MOVE - np.sin(2 * np.pi * t / T_MOVE) / (2 * np.pi), 1.0)


@pytest.fixture(scope="session")
def identified():
    """ERA (ffcore.sysid) on 20 000 random samples of the hardware-like plant at 100 kHz: an identified model."""
    cont = ContinuousModel.from_data(load_model())
    d = zoh(PhysicalPlant(cont, HARDWARE_LIKE).mismatched, 100e3)
    u = np.concatenate([np.random.default_rng(5).standard_normal(20000), np.zeros(4000)])
    imp = impulse_from_records(u, d.simulate(u), 100e3, n_markov=3000)
    return identify_impulse(imp, order=10, name="identified-stage").model


@pytest.fixture(scope="session")
def export_run(session, identified):
    """The paper's stage and the identified model exported, one harness: steps into Stage, a smooth move into
    StageWithFriction (without and with the input delay), compiled and simulated once (2 ms)."""
    paper = load_model()
    amp = A_MOVE / paper.dc_gain
    texts = [export_package(paper, HARDWARE_LIKE), export_package(identified, HARDWARE_LIKE, package="IdentifiedStage")]
    harness = f"""
model ExportHarness
  Modelica.Blocks.Sources.Step step(height = 1, startTime = 0);
  WenPotsaid2004Stage.Stage paper;
  IdentifiedStage.Stage identified;
  WenPotsaid2004Stage.StageWithFriction fric(input_delay_s = 0);
  WenPotsaid2004Stage.StageWithFriction fricDelay;
  Real move "the cycloid";
equation
  move = if time < {T_MOVE!r} then {amp!r}*(time/{T_MOVE!r} - sin(2*Modelica.Constants.pi*time/{T_MOVE!r})/(2*Modelica.Constants.pi)) else {amp!r};
  connect(step.y, paper.u);
  connect(step.y, identified.u);
  fric.u = move;
  fricDelay.u = move;
end ExportHarness;
"""
    text = "within ;\n" + "".join(t.replace("within ;\n", "") for t in texts) + harness
    r = simulate(session, text, "ExportHarness", 2e-3, 1e-5)
    return SimpleNamespace(result=r, time=np.asarray(r.time), paper=paper, identified=identified, amp=amp)


@pytest.mark.parametrize("name", ["paper", "identified"])
def test_exported_stage_compiled_by_rumoca_steps_like_the_model(export_run, name):
    model = getattr(export_run, name)
    y = np.asarray(export_run.result[name + ".y"])
    ref = ContinuousModel.from_data(model).step(export_run.time)
    assert abs(ref[-1]) > 0.5                  # a real response over the 2 ms
    assert rel_error(y, ref) < 1e-9            # measured 1.4e-11 (paper), 1.7e-11 (identified)


def plant_on_cycloid(params, amp: float, substep_s: float, n_out: int = 200, dt_out: float = 1e-5):
    """PhysicalPlant fed the cycloid held at each sub-step's midpoint (second order in the sub-step)."""
    cont = ContinuousModel.from_data(load_model())
    st = PhysicalPlant(cont, params.with_values(substep_s=substep_s)).start()
    k = int(round(dt_out / substep_s))
    out = [st.position]
    for i in range(n_out):
        for j in range(k):
            st.advance(float(amp * cycloid(i * dt_out + (j + 0.5) * substep_s)), substep_s)
        out.append(st.position)
    return np.array(out)


@pytest.mark.parametrize("name, params, substep_s", [
    ("fric", HARDWARE_LIKE.with_values(input_delay_s=0.0), 1.25e-6 / 32),   # measured 3.5e-7
    ("fricDelay", HARDWARE_LIKE, 1.25e-6 / 16),                                 # measured 2.1e-7
])
def test_exported_friction_block_compiled_by_rumoca_moves_like_the_physical_plant(export_run, name, params, substep_s):
    # ffcore holds the friction force over substep_s (first order in it: 7e-7 at 1/16 of the default, 3.5e-7
    # at 1/32, without delay); rumoca's delay() interpolates its step history (about 2e-7 here)
    t = np.arange(201) * 1e-5
    y = np.interp(t, export_run.time, np.asarray(export_run.result[name + ".y"]))
    ref = plant_on_cycloid(params, export_run.amp, substep_s)
    assert rel_error(y, ref) < 1e-6
    linear = plant_on_cycloid(LINEAR, export_run.amp, 1e-5)
    assert rel_error(ref, linear) > 1e-4       # friction, mismatch and delay do act


# ------------------------------------------------------------------ 2. servo models written with the MSL


def hand_servo():
    """The transfer function of examples/vendor_servo.mo's Servo, derived by hand (see its documentation)."""
    m1, m2, c, d, kp, Ti, Td, Nd = 0.5, 0.1, 4e4, 20.0, 2e3, 0.05, 0.02, 5.0
    P_num = np.poly1d([m2, d, c])
    P_den = np.poly1d([m1 * m2, (m1 + m2) * d, (m1 + m2) * c, 0.0, 0.0])
    T = Td / Nd
    C_num = kp * (np.poly1d([Ti, 0.0]) * np.poly1d([T, 1.0]) + np.poly1d([T, 1.0]) + np.poly1d([Ti * Td, 0.0, 0.0]))
    C_den = np.poly1d([Ti, 0.0]) * np.poly1d([T, 1.0])
    num, den = C_num * P_num, C_den * P_den + C_num * P_num
    return np.roots(den.coeffs), np.roots(num.coeffs), num.coeffs[-1] / den.coeffs[-1], num.coeffs[0] / den.coeffs[0]


@pytest.fixture(scope="session")
def servo(msl):
    return import_model(EXAMPLE, class_name="VendorServo.Servo", library=[msl], environ={})


def test_mechanical_servo_imports_to_its_hand_derived_transfer_function(servo):
    poles, zeros, dc, k = hand_servo()
    m = servo.model
    assert m.poles.size == 6 and m.zeros.size == 4
    assert nearest_rel_error(m.poles, poles) < 1e-9          # measured 1.8e-13
    assert nearest_rel_error(m.zeros, zeros) < 1e-9          # measured 1.1e-15
    assert m.dc_gain == pytest.approx(dc, rel=1e-9)          # measured 5e-12
    assert m.gain == pytest.approx(k, rel=1e-9)
    assert servo.reader == "rumoca" and m.source["flattened_by"].startswith("rumoca 0.10")
    assert m.source["modelica_libraries"][0].startswith("Modelica 4.1.0 at ")
    assert any("higher-index" in n for n in servo.notes)     # the coupling's elongation is differentiated
    assert any("coupling.f_d*coupling.v_rel" in n for n in servo.notes)   # its loss power: left out, not an error


@pytest.fixture(scope="session")
def servo_round_trip(servo, session, tmp_path_factory):
    d = tmp_path_factory.mktemp("servo")
    js, mo = d / "servo.json", d / "ServoStage.mo"
    save_model(servo.model, js)
    assert main(["export-modelica", str(js), "--out", str(mo), "--package", "ServoStage", "--quiet"]) == 0
    harness = """
model ServoHarness
  Modelica.Blocks.Sources.Step step(height = 1, startTime = 0);
  ServoStage.Stage servo;
equation
  connect(step.y, servo.u);
end ServoHarness;
"""
    r = simulate(session, mo.read_text() + harness, "ServoHarness", 0.4, 4e-4)
    return np.asarray(r.time), np.asarray(r["servo.y"])


def test_mechanical_servo_round_trip_through_export_and_rumoca(servo, servo_round_trip):
    t, y = servo_round_trip
    ref = ContinuousModel.from_data(servo.model).step(t)
    assert abs(ref[-1] - 1.0) < 0.02           # settled near the command
    assert rel_error(y, ref) < 1e-9            # measured 5.5e-12


@pytest.fixture(scope="session")
def chain(msl):
    return import_model(EXAMPLE, class_name="VendorServo.SignalChain", library=[msl], environ={})


def hand_chain(s):
    """SignalChain: the product of its blocks' transfer functions, each from the MSL's equations."""
    w = 2 * np.pi
    k, T, Ta = 2.0, 0.1, 0.05
    pi_loop = k * (T * s + 1) / (T * s * (Ta * s + 1) + k * (T * s + 1))
    integ = 30.0 / (s + 30.0)
    wb = w * 200
    butter = np.prod([-p / (s - p) for p in wb * np.exp(1j * np.pi * np.array([2 / 3, 4 / 3, 1.0]))], axis=0)
    wc = w * 300 / np.sqrt(2 ** (1 / 2) - 1)
    critical = 1 / (s / wc + 1) ** 2
    wf = w * 500
    filt = 1 / ((s / wf) ** 2 + np.sqrt(2) * s / wf + 1)
    stages = np.prod([1 / (s / (w * f) + 1) for f in (150, 250, 400)], axis=0)
    wn, zz, zp = w * 600, 0.05, 0.5
    notch = (s**2 + 2 * zz * wn * s + wn**2) / (s**2 + 2 * zp * wn * s + wn**2)
    wr, D = w * 800, 0.3
    resonance = wr**2 / (s**2 + 2 * D * wr * s + wr**2)
    # PowerConverters.ACDC.Control.Filter(f = 100): fCut = 2 f, first order at fCut, two allpass sections
    # (1 - s/wa)/(1 + s/wa) with fa = f/tan(pi/na - atan(f/fCut)/(2 na)), na = 2
    f0, na = 100.0, 2
    fa = f0 / np.tan(np.pi / na - np.arctan(f0 / (2 * f0)) / (2 * na))
    measurement = 1 / (s / (w * 2 * f0) + 1) * ((1 - s / (w * fa)) / (1 + s / (w * fa))) ** na
    return pi_loop * integ * butter * critical * filt * stages * notch * resonance * measurement


def test_msl_blocks_import_to_the_product_of_their_transfer_functions(chain):
    m = chain.model
    assert m.poles.size == 20 and m.zeros.size == 5
    f = np.array([0.5, 3, 20, 100, 300, 600, 1000, 3000])
    s = 2j * np.pi * f
    assert rel_error(frequency_response(m, s), hand_chain(s)) < 1e-9
    assert m.dc_gain == pytest.approx(1.0, rel=1e-9)
    # every simple pole and zero on its own (CriticalDamping's double pole splits by ~sqrt(eps): not listed)
    w = 2 * np.pi
    simple = np.concatenate([np.roots([1, 60, 400]), [-30.0],
                             w * 200 * np.exp(1j * np.pi * np.array([2 / 3, 4 / 3, 1.0])),
                             w * 500 * np.exp(1j * np.pi * np.array([3 / 4, 5 / 4])),
                             [-w * 150, -w * 250, -w * 400],
                             np.roots([1, 2 * 0.5 * w * 600, (w * 600) ** 2]), np.roots([1, 2 * 0.3 * w * 800, (w * 800) ** 2])])
    assert nearest_rel_error(m.poles, simple) < 1e-9
    assert nearest_rel_error(m.zeros, np.concatenate([[-10.0], np.roots([1, 2 * 0.05 * w * 600, (w * 600) ** 2])])) < 1e-9
    assert np.sum(m.zeros.real > 0) == 2      # the allpass sections' zeros (at +2 pi fa, a double zero)


def test_paper_model_as_a_raw_msl_transfer_function_in_rad_s(msl):
    # exact integer polynomial coefficients (Table I values are integers in rad/s), written as doubles: the
    # denominator spans 1.6e45; the MSL's TransferFunction equations are its companion form in rad/s. A class
    # with one component and no connectors of its own: that component's are the model's.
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
    text = f"model PaperTF\n  Modelica.Blocks.Continuous.TransferFunction G(b = {b}, a = {a});\nend PaperTF;\n"
    r = import_model(text=text, library=[msl], environ={})
    assert nearest_rel_error(r.model.poles, poles) < 1e-12      # measured 5.1e-15
    assert nearest_rel_error(r.model.zeros, zeros) < 1e-12      # measured 1.6e-15
    assert r.model.dc_gain == pytest.approx(TABLE_I_DC, rel=1e-12)
    assert any("only component G" in n for n in r.notes)


# ------------------------------------------------------------------ the command line


def test_cli_with_library_and_with_modelicapath(servo, msl, tmp_path, monkeypatch, capsys):
    out = tmp_path / "servo.json"
    assert main(["import-modelica", str(EXAMPLE), "--class", "VendorServo.Servo", "--library", str(msl),
                 "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "flattened by rumoca" in err and "6 poles, 4 zeros" in err
    got = json.loads(out.read_text())
    assert got["source"]["modelica_class"] == "VendorServo.Servo"
    np.testing.assert_allclose(np.sort_complex(load_model(out).poles), np.sort_complex(servo.model.poles), rtol=1e-12)
    # MODELICAPATH as Modelica tools read it (an empty entry and a missing folder are skipped)
    monkeypatch.setenv("MODELICAPATH", os.pathsep.join(["", str(tmp_path / "missing"), str(msl)]))
    out2 = tmp_path / "servo2.json"
    assert main(["import-modelica", str(EXAMPLE), "--class", "VendorServo.Servo", "--out", str(out2), "--quiet"]) == 0
    assert load_model(out2).poles.tolist() == load_model(out).poles.tolist()


def cli_error(argv, out: Path, capsys) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert not out.exists()
    return err


def test_cli_nonlinear_components_are_named_with_their_line(msl, tmp_path, capsys):
    out = tmp_path / "m.json"
    text = BAD.read_text().splitlines()
    for cls, comp, kind in [("FrictionServo", "friction", "SupportFriction"), ("StopServo", "stop", "ElastoGap")]:
        line = next(i for i, s in enumerate(text, 1) if f" {comp}(" in s and kind in s)
        err = cli_error(["import-modelica", str(BAD), "--class", f"BadServos.{cls}", "--library", str(msl),
                         "--out", str(out), "--quiet"], out, capsys)
        assert "is not a linear model" in err
        assert f"{BAD}:{line}:" in err and f"in component {comp!r} (Modelica.Mechanics.Translational.Components.{kind})" in err
        assert "Modelica/Mechanics/Translational/" in err      # and the library's equation, with its place


def test_cli_class_not_in_the_library_names_it_and_the_paths_searched(msl, tmp_path, capsys):
    mo, out = tmp_path / "m.mo", tmp_path / "m.json"
    mo.write_text("model M\n  Modelica.Blocks.Interfaces.RealInput u;\n  Modelica.Blocks.Interfaces.RealOutput y;\n"
                  "  Modelica.Blocks.Continuous.Nope n;\nequation\n  y = u;\nend M;\n")
    err = cli_error(["import-modelica", str(mo), "--library", str(msl), "--out", str(out), "--quiet"], out, capsys)
    col = "  Modelica.Blocks.Continuous.Nope n;".index(" n;") + 2      # the declaration of n
    assert f"{mo}:4:{col}: class 'Modelica.Blocks.Continuous.Nope' is not defined" in err
    assert f"Modelica 4.1.0 at {msl / 'Modelica'}" in err and f"searched {msl} (--library)" in err


def test_cli_uses_annotation_of_another_library_version(msl, tmp_path, capsys):
    mo, out = tmp_path / "old.mo", tmp_path / "m.json"
    mo.write_text(EXAMPLE.read_text().replace('uses(Modelica(version = "4.1.0"))', 'uses(Modelica(version = "3.2.3"))'))
    err = cli_error(["import-modelica", str(mo), "--class", "VendorServo.Servo", "--library", str(msl),
                     "--out", str(out), "--quiet"], out, capsys)
    assert "VendorServo uses Modelica version 3.2.3, but the library on the path is version 4.1.0" in err
    assert "conversion script" in err
    with pytest.raises(LibraryVersionError):
        import_model(mo, class_name="VendorServo.Servo", library=[msl], environ={})


def test_cli_parse_error_gives_line_and_column_before_any_compile(msl, tmp_path, capsys):
    mo, out = tmp_path / "bad.mo", tmp_path / "m.json"
    line = "  Modelica.Blocks.Continuous.PI pi(k = 2 T = 0.1);"
    mo.write_text(f"model M\n{line}\nend M;\n")
    t0 = time.perf_counter()
    err = cli_error(["import-modelica", str(mo), "--library", str(msl), "--out", str(out), "--quiet"], out, capsys)
    assert f"{mo}:2:{line.index('T =') + 1}: syntax error" in err
    assert time.perf_counter() - t0 < 3.0      # found by ffcore's grammar, before rumoca is asked
    with pytest.raises(ModelicaSyntaxError):
        import_model(mo, library=[msl], environ={})


def test_the_export_declares_msl_4_0_0_which_4_1_0_reads_unchanged(msl):
    text = export_package(load_model(), HARDWARE_LIKE)
    notes = check_uses(parse_text(text, filename="Stage.mo"), library_path([msl], environ={}))
    assert notes == ["WenPotsaid2004Stage uses Modelica 4.0.0; read with Modelica 4.1.0 at "
                     f"{msl / 'Modelica'}, which declares that it reads 4.0.0 models unchanged"]


def test_a_class_not_found_says_where_it_was_looked_for(msl, tmp_path):
    text = "model M\n  VendorLib.Axis a;\nend M;\n"
    with pytest.raises(ClassNotFoundError) as info:
        import_model(text=text, library=[msl], environ={})
    assert str(info.value) == (f"<text>:2:18: 'VendorLib' is not defined in the file, and no library 'VendorLib' is on "
                               f"the library path (searched {msl} (--library))")


# ------------------------------------------------------------------ the compiler's caches


def test_flattened_models_are_cached_in_memory_and_on_disk(tmp_path, monkeypatch):
    pytest.importorskip("rumoca", reason="the Modelica compiler rumoca is not installed")
    monkeypatch.setenv("FFCORE_CACHE_DIR", str(tmp_path / "cache"))
    text = "model Lag\n  input Real u;\n  output Real y;\nequation\n  0.5*der(y) = u - y;\nend Lag;\n"
    first = compiler.compile_flat(text, filename="lag.mo", class_name="Lag", roots=())
    assert first.cached == "" and len(list((tmp_path / "cache" / "modelica").glob("*.json"))) == 1
    assert compiler.compile_flat(text, filename="lag.mo", class_name="Lag", roots=()).cached == "memory"
    compiler._MEMO.clear()
    again = compiler.compile_flat(text, filename="lag.mo", class_name="Lag", roots=())
    assert again.cached == "disk" and again.flat == first.flat and again.sources == first.sources
    other = compiler.compile_flat(text.replace("0.5", "0.25"), filename="lag.mo", class_name="Lag", roots=())
    assert other.cached == "" and other.flat != first.flat


def test_rumoca_errors_are_ffc_errors_with_the_users_place(tmp_path):
    pytest.importorskip("rumoca", reason="the Modelica compiler rumoca is not installed")
    text = "model M\n  input Real u;\n  output Real y;\n  Real x;\nequation\n  der(x) = -x + u;\nend M;\n"
    with pytest.raises(StructureError) as info:   # one equation short: rumoca says the model is unbalanced
        compiler.compile_flat(text, filename="m.mo", class_name="M", roots=())
    assert "not balanced" in str(info.value) and str(info.value).startswith("m.mo")
