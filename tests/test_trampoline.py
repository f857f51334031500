"""The C-host trampoline in front of pythonfmu's binary (ffc/trampoline, docs/design/c_hosts.md)."""

from __future__ import annotations

import subprocess
import zipfile

import pytest

from ffc import hosts
from ffc.trampoline import PLATFORM_DIR, REAL_SUFFIX, PythonRuntime, TrampolineUnavailable, build_runtime, for_c_hosts

from conftest import native_available

pytestmark = pytest.mark.skipif(not native_available(), reason="no C compiler to build the trampoline")


def members(path):
    with zipfile.ZipFile(path) as z:
        return {n: z.read(n) for n in z.namelist()}


def test_the_shipped_python_fmus_carry_the_trampoline(fmu_dir):
    for name in ("StagePlant", "ILCController", "AcmeServo"):
        m = members(fmu_dir / f"{name}.fmu")
        binary, real = f"{PLATFORM_DIR}{name}.so", f"{PLATFORM_DIR}{name}{REAL_SUFFIX}"
        assert binary in m and real in m and m[binary] != m[real]
        # the trampoline needs no Python symbol to load; pythonfmu's binary does
        undefined = subprocess.run(["nm", "-D", "--undefined-only", "/dev/stdin"], input=m[binary],
                                   capture_output=True).stdout.decode()
        assert "Py" not in undefined
    assert for_c_hosts(m, "AcmeServo") == m  # wrapping twice changes nothing


def test_refusals():
    with pytest.raises(TrampolineUnavailable, match="has no 'binaries/linux64/X.so' to wrap"):
        for_c_hosts({"modelDescription.xml": b""}, "X")
    with pytest.raises(TrampolineUnavailable, match="cannot be written into the trampoline's C source"):
        runtime = build_runtime()
        for_c_hosts({f"{PLATFORM_DIR}X.so": b""}, "X",
                    PythonRuntime(libpython='/x"y.so', executable=runtime.executable, include_dir=runtime.include_dir))


def test_a_missing_libpython_is_an_instantiate_error_naming_it(fmu_dir, tmp_path):
    """On a machine without the Python the FMU was built with, a C host gets a clear fmi2Instantiate error."""
    try:
        hosts.fmusim()
    except hosts.HostUnavailable as exc:
        pytest.skip(str(exc))
    rt = build_runtime()
    gone = PythonRuntime(libpython=str(tmp_path / "libpython3.99.so.1.0"), executable=rt.executable,
                         include_dir=rt.include_dir)
    m = members(fmu_dir / "StagePlant.fmu")
    m[f"{PLATFORM_DIR}StagePlant.so"] = m.pop(f"{PLATFORM_DIR}StagePlant{REAL_SUFFIX}")  # pythonfmu's, unwrapped
    moved = for_c_hosts(m, "StagePlant", gone)
    fmu = tmp_path / "StagePlant.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        for n, data in moved.items():
            z.writestr(n, data)
    run = hosts.run_fmusim(fmu, stop=1e-4, step=1e-5, output=tmp_path / "o.csv")
    assert run.returncode != 0
    assert any("libpython3.99.so.1.0" in e and "cannot be loaded" in e for e in run.errors), run.describe()
