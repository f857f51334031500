"""``ffc export-ssp``: the loop as an SSP 1.0 package that Ecos runs (issue 12, item 3).

References: the SSP 1.0 XSD schemas (modelica/ssp-standard v1.0.1, BSD-2, shipped in
tests/data/ssp with their licence) validated with xmlschema; Ecos (PyPI ecospy) as the
independent SSP tool; ``ffc cosim`` (the fmpy master) as the result to match.
"""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
import xmlschema

from ffc import hosts
from ffc.cosim import CosimSetup, FMUError, run_trial
from ffc.ssp import PARAMETER_SET, write_ssp

from conftest import native_available

SCHEMAS = Path(__file__).resolve().parent / "data" / "ssp"
NATIVE = pytest.mark.skipif(not native_available(), reason="no C compiler for StagePlantNative.fmu")
# controllers: the pythonfmu build (through the C-host trampoline) and, where built, the native one
CONTROLLERS = ["ILCController", "ILCControllerNative"]
PARAMS = ({"coulomb_n": "0.002", "noise_std_m": "0.0"}, {"length_m": "4e-4", "tail_s": "4e-3"})


def _controller(fmu_dir, name):
    path = fmu_dir / f"{name}.fmu"
    if not path.is_file():
        pytest.skip(f"{name}.fmu was not built (no C compiler: conftest.fmu_dir builds the native FMUs where one is found)")
    return path


@pytest.fixture(scope="module")
def ecos_available():
    try:
        hosts.ecos()
    except hosts.HostUnavailable as exc:
        pytest.skip(str(exc))


def test_cli_writes_a_package_that_validates_against_the_ssp_1_0_schemas(fmu_dir, tmp_path):
    out = tmp_path / "loop.ssp"
    r = subprocess.run([sys.executable, "-m", "ffc", "export-ssp", "--plant", str(fmu_dir / "StagePlant.fmu"),
                        "--controller", str(fmu_dir / "ILCController.fmu"), "--plant-param", "coulomb_n=0.002",
                        "--controller-param", "length_m=4e-4", "--controller-param", "design=zpetc",
                        "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "ecos simulate --path" in r.stderr + r.stdout
    with zipfile.ZipFile(out) as z:
        names = set(z.namelist())
        assert names == {"SystemStructure.ssd", "resources/StagePlant.fmu", "resources/ILCController.fmu",
                         "resources/plant.ssv", "resources/controller.ssv"}
        assert z.read("resources/StagePlant.fmu") == (fmu_dir / "StagePlant.fmu").read_bytes()
        ssd, ssv = z.read("SystemStructure.ssd").decode(), z.read("resources/controller.ssv").decode()
    xmlschema.XMLSchema(str(SCHEMAS / "SystemStructureDescription.xsd")).validate(ssd)
    values = xmlschema.XMLSchema(str(SCHEMAS / "SystemStructureParameterValues.xsd"))
    values.validate(ssv)
    params = values.to_dict(ssv)
    assert params["@name"] == PARAMETER_SET
    got = {p["@name"]: next(v for k, v in p.items() if k.startswith("ssv:"))
           for p in params["ssv:Parameters"]["ssv:Parameter"]}
    assert got == {"length_m": {"@value": 4e-4}, "design": {"@value": "zpetc"}}


def test_the_schema_check_can_fail(fmu_dir, tmp_path):
    pkg = write_ssp(tmp_path / "x.ssp", CosimSetup.load(fmu_dir / "StagePlant.fmu", fmu_dir / "ILCController.fmu"))
    with zipfile.ZipFile(pkg.path) as z:
        ssd = z.read("SystemStructure.ssd").decode()
    bad = ssd.replace('kind="input"', 'kind="sideways"', 1)
    with pytest.raises(xmlschema.XMLSchemaValidationError):
        xmlschema.XMLSchema(str(SCHEMAS / "SystemStructureDescription.xsd")).validate(bad)


@NATIVE
@pytest.mark.parametrize("params", [0, 1], ids=["defaults", "parameter-set"])
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_ecos_runs_trial_0_as_ffc_cosim_does(fmu_dir, tmp_path, ecos_available, controller, params):
    """Ecos's CLI runs the package (exit 0, no warning, every step); its engine, stepped through
    ecospy, gives the positions of ffc cosim's trial 0 to 1e-12 m (its CLI prints 6 decimals)."""
    pp, cp = ({}, {}) if params == 0 else PARAMS
    ctl = _controller(fmu_dir, controller)
    if controller == "ILCControllerNative" and cp:  # the native controller bakes the move: generate it for cp
        from ffc.native.controller import export_native_controller

        ctl = export_native_controller(tmp_path / "gen" / ctl.name, parameters=cp)
    setup = CosimSetup.load(fmu_dir / "StagePlantNative.fmu", ctl, plant_params=pp, controller_params=cp)
    pkg = write_ssp(tmp_path / "loop.ssp", setup)
    rec = run_trial(setup)
    n = rec.position.size
    assert abs(pkg.stop_time_s - n * pkg.step_s) < 1e-15

    run = hosts.run_ecos(pkg.path, stop=pkg.stop_time_s, step=pkg.step_s, workdir=tmp_path,
                         parameter_set=pkg.parameter_set)
    assert run.clean, run.describe()
    csv = hosts.read_ecos_csv(run.output, "plant::position_m", "controller::trial_samples")
    assert csv["time"].size == n + 1 and csv["controller::trial_samples"][0] == n
    # the CLI's CSV has 6 decimals (ostream fixed): to half a micrometre
    assert np.max(np.abs(csv["plant::position_m"][:n] - rec.position)) <= 0.5e-6 * (1 + 1e-9)

    trace = hosts.ecos_trace(pkg.path, step=pkg.step_s, steps=n, parameter_set=pkg.parameter_set,
                             names=["plant::position_m", "controller::command_m"])
    assert np.max(np.abs(trace["plant::position_m"][:n] - rec.position)) <= 1e-12
    assert np.max(np.abs(trace["controller::command_m"][:n] - rec.command)) <= 1e-12
    assert np.max(np.abs(rec.position)) > 0.9 * float(cp.get("length_m", 5e-4))  # the move really happened


def test_bad_requests_are_refused_before_anything_is_written(fmu_dir, tmp_path):
    plant, ctl = fmu_dir / "StagePlant.fmu", fmu_dir / "ILCController.fmu"
    out = tmp_path / "x.ssp"
    with pytest.raises(FMUError, match="has no variable 'no_such'"):
        write_ssp(out, CosimSetup.load(plant, ctl, plant_params={"no_such": "1"}))
    with pytest.raises(FMUError, match="value 'fast' for Real parameter 'length_m' is not valid"):
        write_ssp(out, CosimSetup.load(plant, ctl, controller_params={"length_m": "fast"}))
    with pytest.raises(FMUError, match="initial design 'magic' is unknown"):
        write_ssp(out, CosimSetup.load(plant, ctl, controller_params={"design": "magic"}))
    same = tmp_path / "other" / "StagePlant.fmu"
    same.parent.mkdir()
    same.write_bytes(ctl.read_bytes())
    with pytest.raises(FMUError, match="both named 'StagePlant.fmu'"):
        write_ssp(out, CosimSetup.load(plant, same))
    assert not out.exists() and [p.name for p in tmp_path.iterdir()] == ["other"]
    r = subprocess.run([sys.executable, "-m", "ffc", "export-ssp", "--plant", str(plant), "--controller", str(ctl),
                        "--out", str(tmp_path / "x.zip")], capture_output=True, text=True)
    assert r.returncode == 2 and "must end in .ssp" in r.stderr and "Traceback" not in r.stderr
