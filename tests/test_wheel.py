"""ffcore installed from its wheel in a fresh virtual environment builds every FMU (issue 15, item 4).

The wheel is built from this checkout (``pip wheel --no-deps``) and installed with ``--no-deps`` into a new
venv in a temporary folder; the new venv sees this environment's third-party packages (numpy, pythonfmu...)
through a path file, never this checkout, so no network is needed. ``ffc build-fmus --native`` then runs
from a folder outside the checkout, and its FMUs are compared with the ones this checkout builds.
"""

import pathlib
import shutil
import subprocess
import sys
import sysconfig
import venv
import zipfile

import pytest

from conftest import native_available



@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    root = pathlib.Path(__file__).resolve().parent.parent
    tmp = tmp_path_factory.mktemp("wheel")
    # build from a copy: setuptools writes build/ and *.egg-info beside the sources
    src = tmp / "src"
    shutil.copytree(root, src, ignore=shutil.ignore_patterns(".git", ".venv", "build", "dist", "*.egg-info",
                                                              "__pycache__", ".pytest_cache", "report"))
    wheels = tmp / "wheels"
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q",
                        "-w", str(wheels), str(src)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    (wheel,) = wheels.glob("ffcore-*.whl")
    env = tmp / "venv"
    venv.create(env, with_pip=False)
    py = env / "bin" / "python"
    site = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True).stdout.strip()
    # this environment's packages (not its editable ffcore: .pth files of an added path are not run)
    (pathlib.Path(site) / "host-packages.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    r = subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps", "--no-index",
                        "-q", str(wheel)], capture_output=True, text=True, timeout=600)
    if r.returncode != 0 and "no such option: --python" in r.stderr:
        r = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-index", "-q",
                            "--target", site, str(wheel)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    return env, wheel, tmp


def test_the_wheel_holds_the_slave_scripts_and_the_model(installed):
    _, wheel, _ = installed
    names = set(zipfile.ZipFile(wheel).namelist())
    assert {"ffc/fmu_src/ffcore_stage_plant.py", "ffc/fmu_src/ffcore_ilc_controller.py",
            "ffc/fmu_src/ffcore_fmu_base.py", "ffcore/models/wen_potsaid_2004.json",
            "ffc/native/c/stage_fmi2.c", "ffcore/engine/plant_engine.c", "ffcore/engine/plant_engine.h"} <= names


def test_build_fmus_from_the_installed_wheel(installed, fmu_dir):
    env, _, tmp = installed
    work = tmp / "elsewhere"
    work.mkdir()
    where = subprocess.run([str(env / "bin" / "python"), "-c", "import ffc, ffcore; print(ffc.__file__, ffcore.__file__)"],
                           cwd=work, capture_output=True, text=True, check=True).stdout
    assert str(env) in where and "site-packages" in where, where
    args = [str(env / "bin" / "ffc"), "build-fmus", "--out", "dist", "--quiet"]
    if native_available():
        args.append("--native")
    r = subprocess.run(args, cwd=work, capture_output=True, text=True, timeout=600,
                       env={"PATH": "/usr/bin:/bin", "OPENBLAS_NUM_THREADS": "1", "HOME": str(tmp)})
    assert r.returncode == 0, r.stderr
    # the same sources give the same FMU wherever ffcore is installed, but for the C-host trampoline
    # (binaries/linux64/<id>.so), which records the interpreter that built it (ffc/trampoline)
    for name in ("StagePlant.fmu", "ILCController.fmu"):
        trampoline = f"binaries/linux64/{name.replace('.fmu', '.so')}"
        with zipfile.ZipFile(work / "dist" / name) as a, zipfile.ZipFile(fmu_dir / name) as b:
            assert a.namelist() == b.namelist(), name
            for member in a.namelist():
                if member != trampoline:
                    assert a.read(member) == b.read(member), (name, member)
            assert str(env / "bin" / "python").encode() in a.read(trampoline)
            assert sys.executable.encode() in b.read(trampoline)
        assert (work / "dist" / name.replace(".fmu", "_ref.csv")).exists()
    if native_available():
        with zipfile.ZipFile(work / "dist" / "StagePlantNative.fmu") as z:
            assert "binaries/linux64/StagePlantNative.so" in z.namelist()
            assert "sources/plant_engine.c" in z.namelist()
