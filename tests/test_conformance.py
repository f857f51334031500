"""Every FMU ffcore ships, through FMI importers ffcore did not write (issue 12, item 4).

fmusim (the Reference FMUs' simulator) and the FMU Compliance Checker are prebuilt in
``<shared>/tools`` (tests skip with the reason where absent); Ecos comes from PyPI (``ecospy``,
``tbb``: the test extra). Each run covers a whole trial (the ``<Model>_ref.opt`` beside the FMU,
else the case's own experiment) in a clean environment -- no LD_PRELOAD, no activated virtual
environment -- and must exit 0 with 0 warnings and 0 errors, the FMU's own messages included.
Where a reference result ships (``<Model>_ref.csv``, computed in-process by ffcore), fmusim's
result must match it to the ``RelTol`` of ``_ref.opt``.

To add an FMU: one :class:`Case` in CASE_LIST (the FMU is looked up in the session's ``fmu_dir``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_csv, read_model_description

from ffc import hosts

from conftest import native_available

C_COMPILER = pytest.mark.skipif(not native_available(), reason="no C compiler")


@dataclass(frozen=True)
class Case:
    name: str                       # <name>.fmu in fmu_dir (or the fixture below)
    stop_s: float | None = None     # experiment when no <name>_ref.opt ships
    step_s: float | None = None
    fmi: str = "2"                  # its FMI version (checked against the FMU's)


CASE_LIST = [
    (Case("StagePlant"), ()),
    (Case("ILCController"), ()),
    (Case("StagePlantNative"), C_COMPILER),
    (Case("ILCControllerNative"), C_COMPILER),
    (Case("ILCControllerNative_fmi3", fmi="3"), C_COMPILER),
    (Case("AcmeServo", stop_s=4e-3, step_s=5e-5), ()),                   # tests/vendor, pythonfmu
    (Case("KestrelServo", stop_s=4e-3, step_s=4e-5, fmi="3"), C_COMPILER),
]
HOSTS = ["fmusim", "fmuCheck", "ecos"]
#: the hosts' FMI versions (the FMU Compliance Checker reads FMI 1.0 and 2.0 only): no pair outside them is collected
HOST_FMI = {"fmusim": ("2", "3"), "fmuCheck": ("2",), "ecos": ("2", "3")}
HOST_CASES = [pytest.param(host, case, id=f"{case.name}-{host}", marks=marks)
              for case, marks in CASE_LIST for host in HOSTS if case.fmi in HOST_FMI[host]]


@dataclass(frozen=True)
class Experiment:
    fmu: Path
    fmi: str
    stop_s: float
    step_s: float
    input_csv: Path | None
    ref_csv: Path | None
    rel_tol: float


@pytest.fixture(scope="module")
def experiments(fmu_dir, request):
    def get(case: Case) -> Experiment:
        if case.name == "KestrelServo":
            fmu = request.getfixturevalue("fmi3_servo_fmu")
        else:
            fmu = fmu_dir / f"{case.name}.fmu"
        opt = fmu.with_name(f"{case.name}_ref.opt")
        inp, ref = fmu.with_name(f"{case.name}_in.csv"), fmu.with_name(f"{case.name}_ref.csv")
        if opt.is_file():
            o = {k.strip(): float(v) for k, v in (line.split(",") for line in opt.read_text().splitlines() if line)}
            stop, step, tol = o["StopTime"], o["StepSize"], o["RelTol"]
        else:
            stop, step, tol = case.stop_s, case.step_s, 0.0
        return Experiment(fmu, read_model_description(str(fmu)).fmiVersion[0], stop, step,
                          inp if inp.is_file() else None, ref if ref.is_file() else None, tol)
    return get


def _check_tool(host):
    try:
        {"fmusim": hosts.fmusim, "fmuCheck": hosts.fmucheck, "ecos": hosts.ecos}[host]()
    except hosts.HostUnavailable as exc:
        pytest.skip(str(exc))


@pytest.mark.parametrize("host, case", HOST_CASES)
def test_whole_trial_in_a_third_party_host(experiments, case, host, tmp_path):
    _check_tool(host)
    ex = experiments(case)
    assert ex.fmi == case.fmi, (case.name, ex.fmi)
    out = tmp_path / "out.csv"
    if host == "fmusim":
        run = hosts.run_fmusim(ex.fmu, stop=ex.stop_s, step=ex.step_s, output=out, input_csv=ex.input_csv)
    elif host == "fmuCheck":
        run = hosts.run_fmucheck(ex.fmu, stop=ex.stop_s, step=ex.step_s, output=out, input_csv=ex.input_csv)
    else:  # Ecos has no CSV input: the FMU's inputs keep their start values over the trial
        run = hosts.run_ecos(ex.fmu, stop=ex.stop_s, step=ex.step_s, workdir=tmp_path)
    assert run.clean, run.describe()
    rows = sum(1 for _ in open(run.output)) - 1
    if host in ("fmusim", "ecos"):  # every step of [0, stop] taken: rows at t_0 .. t_n
        assert rows == round(ex.stop_s / ex.step_s) + 1, (rows, ex.stop_s / ex.step_s)
    if host == "fmusim" and ex.ref_csv is not None:
        ref, res = read_csv(str(ex.ref_csv)), read_csv(str(run.output))
        assert np.allclose(res["time"][: len(ref)], ref["time"], rtol=0, atol=1e-12)
        for name in ref.dtype.names[1:]:
            scale = max(float(np.max(np.abs(ref[name]))), 1e-300)
            assert np.max(np.abs(res[name][: len(ref)] - ref[name])) <= ex.rel_tol * scale, name


def test_an_incomplete_trial_is_reported_as_a_warning(experiments, tmp_path):
    """The checks above can fail: one step short, the controller warns and every host reports it."""
    ex = experiments(Case("ILCController"))
    short = ex.stop_s - ex.step_s
    found = 0
    for host in HOSTS:
        try:
            {"fmusim": hosts.fmusim, "fmuCheck": hosts.fmucheck, "ecos": hosts.ecos}[host]()
        except hosts.HostUnavailable:
            continue
        if host == "fmusim":
            run = hosts.run_fmusim(ex.fmu, stop=short, step=ex.step_s, output=tmp_path / "a.csv",
                                   input_csv=ex.input_csv)
        elif host == "fmuCheck":
            run = hosts.run_fmucheck(ex.fmu, stop=short, step=ex.step_s, output=tmp_path / "b.csv",
                                     input_csv=ex.input_csv)
        else:
            run = hosts.run_ecos(ex.fmu, stop=short, step=ex.step_s, workdir=tmp_path)
        assert run.returncode == 0 and any("terminated after" in w for w in run.warnings), (host, run.describe())
        found += 1
    if not found:
        pytest.skip("no third-party host on this machine")


@pytest.mark.parametrize("host", HOSTS)
def test_python_fmus_exit_cleanly_run_after_run(experiments, fmu_dir, host, tmp_path):
    """A few of benchmarks/bench_hosts_stress.py's runs (50 per host there): the Python FMUs, no
    LD_PRELOAD, no activated environment, every run exits 0 with no warning. In Ecos both Python FMUs
    run in one process (the SSP of StagePlant.fmu + ILCController.fmu)."""
    _check_tool(host)
    from ffc.cosim import CosimSetup
    from ffc.ssp import write_ssp

    ex = experiments(Case("ILCController"))
    pkg = None
    if host == "ecos":
        pkg = write_ssp(tmp_path / "loop.ssp", CosimSetup.load(fmu_dir / "StagePlant.fmu", ex.fmu))
    for i in range(3):
        out = tmp_path / f"{i}.csv"
        if host == "fmusim":
            run = hosts.run_fmusim(ex.fmu, stop=ex.stop_s, step=ex.step_s, output=out, input_csv=ex.input_csv)
        elif host == "fmuCheck":
            run = hosts.run_fmucheck(ex.fmu, stop=ex.stop_s, step=ex.step_s, output=out, input_csv=ex.input_csv)
        else:
            run = hosts.run_ecos(pkg.path, stop=pkg.stop_time_s, step=pkg.step_s, workdir=tmp_path / str(i))
        assert run.clean, f"run {i + 1}: {run.describe()}"
