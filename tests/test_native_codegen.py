"""ffc.native without a compiler: the generated sources, the variable table, the noise, the build errors.

(Behaviour of the compiled FMU: tests/test_native_fmu.py.)
"""

import re
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from ffc.cli import main
from ffc.native import NativeBuildError, build_native_plant, generate_native_sources, native_noise
from ffc.native.codegen import C_HEADERS, C_SOURCES
from ffc.native.controller import CORE_SOURCES, fmi_layer
from ffc.native.variables import plant_variables
from ffcore.errors import ModelError
from ffcore.plant import HARDWARE_LIKE, LINEAR, PlantParams

ROOT = Path(__file__).resolve().parent.parent


def test_importing_ffc_native_pulls_in_no_fmi_library():
    code = "import sys, ffc.native; print(sorted(m for m in ('fmpy', 'pythonfmu') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "[]"


def test_c_templates_are_package_data():
    """The FMI layers are ffc.native's package data, the plant engine ffcore.engine's (it travels with ffcore)."""
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    shipped = {p.name for pattern in data["ffc.native"] for p in (ROOT / "ffc" / "native").glob(pattern)}
    engine = {p.name for pattern in data["ffcore.engine"] for p in (ROOT / "ffcore" / "engine").glob(pattern)}
    assert {"model_data.h.in", "stage_fmi2.c"} <= shipped
    assert {"controller_data.h.in", *CORE_SOURCES, *fmi_layer(2), *fmi_layer(3), "fmi2_common.h"} <= shipped
    assert {"plant_engine.c", "plant_engine.h"} <= engine and set(C_SOURCES) <= shipped | engine


def test_parameter_ranges_agree_with_ffcore():
    """Each variable's bound is where PlantParams starts refusing (probed, not copied)."""
    variables = plant_variables(LINEAR)
    assert {v.name for v in variables if v.causality == "parameter"} == {*PlantParams.names(), "trial"}
    for v in variables:
        if v.causality != "parameter" or v.name == "trial":
            continue
        at, below = v.lower, v.lower - (1 if v.type == "Integer" else 1e-9)
        kind = int if v.type == "Integer" else float
        with pytest.raises(ModelError):
            LINEAR.with_values(**{v.name: kind(below)})
        if v.lower_strict:
            with pytest.raises(ModelError):
                LINEAR.with_values(**{v.name: kind(at)})
        else:
            LINEAR.with_values(**{v.name: kind(at)})


def test_modal_data_is_written_bit_for_bit(paper_model):
    """The hexadecimal literals of model_data.h read back as ffcore's own doubles."""
    gen = generate_native_sources()
    text = gen.sources.files["model_data.h"]
    modal = gen.plant.modal_form

    def array(name):
        body = re.search(rf"{name}\[PLANT_N\] = \{{(.*?)\}};", text, re.S).group(1)
        return np.array([float.fromhex(tok) for tok in re.findall(r"(-?0x[0-9a-fp.+-]+)", body)])

    for name, values in [("LAM_RE", modal.lam.real), ("LAM_IM", modal.lam.imag), ("B_RE", modal.b.real),
                         ("B_IM", modal.b.imag), ("C_RE", modal.c.real), ("C_IM", modal.c.imag)]:
        np.testing.assert_array_equal(array(f"PLANT_{name}"), values)
    assert f"#define PLANT_N {modal.lam.size}" in text
    assert set(gen.sources.files) == {*C_HEADERS, *C_SOURCES}


def test_guid_is_deterministic_and_follows_the_content():
    a = generate_native_sources()
    b = generate_native_sources()
    c = generate_native_sources(params=HARDWARE_LIKE.with_values(coulomb_n=5.0))
    assert a.guid == b.guid and a.model_description == b.model_description and a.sources == b.sources
    assert c.guid != a.guid
    assert f'guid="{a.guid}"' in a.model_description and f'"{a.guid}"' in a.sources.files["model_data.h"]


def test_bad_parameters_are_refused_before_generating():
    with pytest.raises(ModelError, match="mode_damping_scale"):
        generate_native_sources(params=HARDWARE_LIKE.with_values(mode_damping_scale=200.0))
    with pytest.raises(NativeBuildError, match="model identifier '1abc' is invalid"):
        generate_native_sources(name="1abc")


def test_native_noise_is_standard_normal_and_deterministic():
    a = native_noise(7, 3, 20000)
    assert abs(a.mean()) < 0.03 and abs(a.std() - 1) < 0.02  # 20000 draws: about 4 sigma
    np.testing.assert_array_equal(a[:100], native_noise(7, 3, 100))
    assert not np.array_equal(a[:100], native_noise(7, 4, 100))
    assert not np.array_equal(a[:100], native_noise(8, 3, 100))


# --------------------------------------------------------------------------- build errors
def test_no_c_compiler_gives_a_clear_message(monkeypatch, tmp_path):
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.delenv("CC", raising=False)
    with pytest.raises(NativeBuildError, match="no C compiler found .*cc, gcc"):
        build_native_plant(tmp_path)
    assert list(tmp_path.iterdir()) == []  # nothing half written


def test_export_fmu_cli_reports_a_missing_compiler(monkeypatch, tmp_path, capsys):
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.setenv("CC", "no-such-cc")
    assert main(["export-fmu", "x.json", "--out", str(tmp_path / "S.fmu")]) == 2
    err = capsys.readouterr().err
    assert "no C compiler found" in err and "$CC='no-such-cc'" in err
