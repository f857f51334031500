"""The native ILC controller FMU (FMI 2.0 and 3.0): against the Python controller, a dense oracle and FMI tools.

Reference numbers come from (a) the pythonfmu ILCController FMU, which runs ffcore's
LearningSession (an independent implementation of the same algorithm: numpy/scipy instead of C),
(b) dense lifted-matrix solves of the update laws (the Toeplitz matrix of the model's Markov
parameters from its state space, tests/conftest.lifted: another realisation than the C's
second-order sections), and (c) the FMU Compliance Checker and fmusim (../shared/tools, skipped
with the reason where absent). The FMUs are those of build_fmus.py --native (conftest's fmu_dir).

One module, parametrised by FMU, so that a general conformance suite can fold it in.
"""

from __future__ import annotations

import csv
import json
import re
import shutil
import subprocess
import sys
import time
import zipfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
from conftest import lifted, native_available, shared_tool

pytestmark = pytest.mark.skipif(not native_available(), reason="no C compiler to build the native FMUs")

fmpy = pytest.importorskip("fmpy")

from fmpy import extract, read_model_description  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

from ffc.cli import main  # noqa: E402
from ffc.cosim import CosimSetup, FMUError, Slave, inspect_fmu, run_trial, run_trials  # noqa: E402
from ffc.native import NativeBuildError, find_c_compiler  # noqa: E402
from ffc.native.controller import CORE_SOURCES, DEFAULT_PARAMETERS, fmi_layer  # noqa: E402
from ffc.native.core_library import load_core  # noqa: E402
from ffc.native.fmi_headers import fmi2_cosimulation_functions, header_dir  # noqa: E402
from ffcore import ContinuousModel, load_model, zoh  # noqa: E402
from ffcore.errors import LearningError  # noqa: E402
from ffcore.ilc import gradient_update, safe_step  # noqa: E402
from ffcore.ilc_methods import norm_optimal_update  # noqa: E402
from ffcore.norm_optimal import lq_realisation, norm_optimal_gains  # noqa: E402
from ffcore.modelfile import default_model_path  # noqa: E402
from ffcore.session import FMU_PARAMETERS, LearningSession, SessionConfig  # noqa: E402
from ffcore.spec import NATIVE_CONTROLLER_FMU, fmu_file_name  # noqa: E402

HOSTS = Path(__file__).resolve().parent / "native_hosts"
T = DEFAULT_PARAMETERS["sample_period_s"]
N = 1083                       # samples of the default trial (its move and 10 ms tail at 100 kHz, from the design's first applied sample)
TOL_M = 1e-12                  # the bound between the native and the Python controller
VERSIONS = [pytest.param(2, id="fmi2"), pytest.param(3, id="fmi3")]
LAWS = ["gradient", "norm-optimal", "basis"]
#: the basis law's parameters in the campaigns: derivatives and command taps, the data's Jacobian
BASIS = {"basis": "derivatives,command-fir", "basis_estimator": "iv"}


# --------------------------------------------------------------------------- fixtures and helpers
@pytest.fixture(scope="module")
def fmus(fmu_dir):
    paths = {v: fmu_dir / fmu_file_name(NATIVE_CONTROLLER_FMU, v) for v in (2, 3)}
    assert all(p.is_file() for p in paths.values())
    return paths


@pytest.fixture(scope="module")
def plant(fmu_dir):
    return fmu_dir / "StagePlantNative.fmu"


@pytest.fixture(scope="module")
def python_controller(fmu_dir):
    return fmu_dir / "ILCController.fmu"


def reference_positions(fmu: Path) -> np.ndarray:
    """The built-in stage's response to the initial command (<stem>_in.csv, written beside the FMU)."""
    data = np.genfromtxt(f"{str(fmu)[:-4]}_in.csv", delimiter=",", names=True)
    return data["position_m"]


def campaign(plant, controller, folder: Path, trials: int, *, law: str, state=None, **params):
    """Trials of a controller; both controllers with the final value fixed by the model (the native one's
    default: it runs no hold check on its records, ffc.native.controller.DEFAULT_PARAMETERS)."""
    folder.mkdir(parents=True, exist_ok=True)
    extra = BASIS if law == "basis" else {}
    setup = CosimSetup.load(plant, controller, controller_params={
        "learning_state_file": str(state or folder / "ls.json"), "update_law": law, "final_value": "model",
        **extra, **params})
    return run_trials(setup, trials, progress=lambda _m: None)


def worst(a, b):
    """Largest difference in command and in position between two lists of trial records [m]."""
    assert [r.trial for r in a] == [r.trial for r in b]
    return max(max(np.max(np.abs(x.command - y.command)), np.max(np.abs(x.position - y.position)))
               for x, y in zip(a, b))


@contextmanager
def standalone(fmu: Path, **params):
    """The controller alone (no plant), initialized with `params`, through the master's Slave."""
    with Slave(inspect_fmu(fmu, role="controller"), "ctl", start_values=params) as s:
        yield s


def drive(s: Slave, positions, start: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Feed positions[k] at samples k = start, start + 1, ...; returns the commands and errors output."""
    cy, cu, ce = s.vr("position_m"), s.vr("command_m"), s.vr("tracking_error_m")
    u, e = [], []
    for k, y in enumerate(positions, start=start):
        u.append(s.get_real([cu])[0])
        s.set_real([cy], [float(y)])
        s.do_step(k * T, T)
        e.append(s.get_real([ce])[0])
    return np.array(u), np.array(e)


def refused(exc_info) -> str:
    return str(exc_info.value)


# --------------------------------------------------------------------------- (1) the FMU and its description
@pytest.mark.parametrize("version", VERSIONS)
def test_validates_and_keeps_the_python_controllers_variables(fmus, python_controller, version):
    fmu = fmus[version]
    assert validate_fmu(str(fmu)) == []
    md = read_model_description(str(fmu), validate=True)
    py = read_model_description(str(python_controller))
    assert md.fmiVersion == ("2.0" if version == 2 else "3.0")
    as_fmi2 = {"Float64": "Real", "Int32": "Integer"}

    def table(m):
        return {v.name: (v.valueReference, as_fmi2.get(v.type, v.type), v.causality, v.variability,
                         getattr(v, "unit", None) if v.type in ("Real", "Float64") else None,
                         v.description if v.name != "model_file" else "")
                for v in m.modelVariables if v.causality != "independent"}
    assert table(md) == table(py)
    by = {v.name: v for v in md.modelVariables}
    for name in ("length_m", "a_max_m_s2", "sample_period_s", "tail_s"):   # baked: the generated value only
        assert float(by[name].min) == float(by[name].max) == float(by[name].start) == DEFAULT_PARAMETERS[name]
    assert int(by["trial_samples"].start) == N
    if version == 3:
        assert by["time"].causality == "independent" and by["time"].valueReference == len(py.modelVariables)


@pytest.mark.parametrize("version", VERSIONS)
def test_sources_compile_standalone_without_warnings_and_export_exactly_fmi(fmus, tmp_path, version):
    """A user elsewhere: unzip sources/ (the official FMI headers included), compile what buildDescription lists."""
    fmpy_model = pytest.importorskip("fmpy.model_description")
    with zipfile.ZipFile(fmus[version]) as zf:
        names = [n for n in zf.namelist() if n.startswith("sources/")]
        zf.extractall(tmp_path, members=names)
    (config,) = fmpy_model.read_build_description(str(fmus[version]))
    files = config.sourceFileSets[0].sourceFiles
    assert files == [*CORE_SOURCES, *fmi_layer(version)] and files[-1] == f"ilc_fmi{version}.c"
    headers = {f"fmi{version}Functions.h", f"fmi{version}FunctionTypes.h",
               f"fmi{version}PlatformTypes.h" if version == 3 else "fmi2TypesPlatform.h"}
    assert headers <= {Path(n).name for n in names}
    for h in headers:   # shipped unchanged, licence notice and all
        assert (tmp_path / "sources" / h).read_bytes() == (header_dir() / h).read_bytes()
    r = subprocess.run([*find_c_compiler(), "-shared", "-fPIC", "-O2", "-std=c99", "-ffp-contract=off",
                        "-fvisibility=hidden", "-Wall", "-Wextra", "-pedantic", "-o", "mine.so", *files, "-lm"],
                       cwd=tmp_path / "sources", capture_output=True, text=True)
    assert r.returncode == 0 and r.stderr == "", r.stderr
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("nm (binutils) not available")
    out = subprocess.run([nm, "-D", "--defined-only", str(tmp_path / "sources" / "mine.so")], capture_output=True,
                         text=True, check=True).stdout
    exported = {line.split()[-1] for line in out.splitlines() if line.split()[1:2] == ["T"]}
    if version == 2:
        assert exported == fmi2_cosimulation_functions()
    else:
        from fmpy.fmi3 import FMU3Slave
        assert exported == {n for n in dir(FMU3Slave) if n.startswith("fmi3")}


def test_no_global_mutable_state(fmus, tmp_path):
    """Every C file compiles to objects with empty .data and .bss: all state lives in the instance."""
    objdump = shutil.which("objdump")
    if objdump is None:
        pytest.skip("objdump (binutils) not available")
    with zipfile.ZipFile(fmus[2]) as zf:
        zf.extractall(tmp_path, members=[n for n in zf.namelist() if n.startswith("sources/")])
    src = tmp_path / "sources"
    for c in (*CORE_SOURCES, *fmi_layer(2)):
        subprocess.run([*find_c_compiler(), "-c", "-fPIC", "-O2", "-std=c99", "-o", "x.o", c], cwd=src, check=True)
        heads = subprocess.run([objdump, "-h", str(src / "x.o")], capture_output=True, text=True, check=True).stdout
        for line in heads.splitlines():
            f = line.split()
            if len(f) >= 3 and f[0].isdigit() and f[1] in (".data", ".bss"):
                assert int(f[2], 16) == 0, (c, line)


# --------------------------------------------------------------------------- (2) the Python controller's trials
@pytest.fixture(scope="module")
def campaigns(plant, fmus, python_controller, tmp_path_factory):
    """Trials 0-7 on the native plant, for each update law: the native FMI 2.0 and 3.0 and the Python controller."""
    root = tmp_path_factory.mktemp("campaigns")
    out = {}
    for law in LAWS:
        for label, ctl in (("fmi2", fmus[2]), ("fmi3", fmus[3]), ("python", python_controller)):
            out[law, label] = campaign(plant, ctl, root / f"{law}-{label}", 8, law=law)
            out[law, label + "-state"] = json.loads((root / f"{law}-{label}" / "ls.json").read_text())
    return out


@pytest.mark.parametrize("law", LAWS)
def test_trials_equal_the_python_controllers(campaigns, law):
    native, python = campaigns[law, "fmi2"], campaigns[law, "python"]
    assert len(native) == 8 and native[-1].trial == 7
    assert worst(native, python) <= TOL_M          # measured: 0 (gradient), ~4e-16 m (norm-optimal, basis)
    assert worst(campaigns[law, "fmi3"], native) == 0.0   # one C core behind both FMI versions
    # it learns; the basis law with instrumental variables and command taps is not monotone on the friction stage
    # (measured with the 1083-sample trial: 3.33, 0.54, 0.64, 0.47, 1.30, 0.50, 1.49, 2.18 um; least squares
    # falls every trial to 0.16 um), so its check is on the best trial
    if law == "basis":
        assert min(r.max_abs_error_m for r in native[1:]) < 0.2 * native[0].max_abs_error_m
    else:
        assert native[-1].max_abs_error_m < 0.2 * native[0].max_abs_error_m
    a, b = campaigns[law, "fmi2-state"], campaigns[law, "python-state"]
    assert a["fingerprint"] == b["fingerprint"] and a["fingerprint"]["update_law"] == law
    assert a["trial"] == b["trial"] == 8 and a["schema"] == b["schema"] == "ffcore.learning/1"
    np.testing.assert_allclose(a["command_m"], b["command_m"], rtol=0, atol=TOL_M)
    for x, y in zip(a["history"], b["history"]):
        # the Python session adds its hold check (holds, needed_tail_s), which the C reads and leaves out
        assert set(y) - set(x) == {"holds", "needed_tail_s"} and set(x) <= set(y)
        assert x["trial"] == y["trial"] and x["settle_s"] == pytest.approx(y["settle_s"])
        for key in ("max_abs_error_m", "rms_error_m", "error_norm_m", "update_max_m"):
            # to the commands' tolerance: LSQR stops where rounding puts it, and the final-value change makes
            # the norm-optimal solve's right-hand side larger (measured: 1.2e-15 m in max |e|, 2.4e-14 m in du);
            # the basis law's update is Phi dtheta, dtheta to the rounding of its conditioning
            assert x[key] == pytest.approx(y[key], rel=1e-9, abs=TOL_M), key
    assert a.keys() == b.keys() and ("theta" in a) == (law == "basis")
    if law == "basis":          # theta's poorly determined directions differ by rounding; their command does not
        names = LearningSession(SessionConfig(model=load_model(), update_law="basis",
                                              basis=BASIS["basis"])).basis_law.basis.names
        assert len(a["theta"]) == len(names) == 13


@pytest.mark.parametrize("law", ["norm-optimal", "basis"])
@pytest.mark.parametrize("first, then", [("python", "native"), ("native", "python")])
def test_a_campaign_switches_between_python_and_native_controllers(campaigns, plant, fmus, python_controller,
                                                                  tmp_path, first, then, law):
    """Trials 0-3 with one controller, 4-7 with the other, one learning-state file: the same as either alone
    (for the basis law the file carries theta, which the next controller checks against the command)."""
    ctl = {"python": python_controller, "native": fmus[2]}
    state = tmp_path / "ls.json"
    mixed = campaign(plant, ctl[first], tmp_path, 4, law=law, state=state)
    mixed += campaign(plant, ctl[then], tmp_path, 4, law=law, state=state)
    assert [r.trial for r in mixed] == list(range(8))
    assert worst(mixed, campaigns[law, "python"]) <= TOL_M
    assert json.loads(state.read_text())["trial"] == 8


# --------------------------------------------------------------------------- (3) the update against dense algebra
@pytest.mark.parametrize("law, params", [("gradient", {"ilc_alpha": 0.9}), ("norm-optimal", {"ilc_weight": 0.05})])
def test_update_equals_the_dense_lifted_solution(fmus, tmp_path, law, params):
    """One standalone trial; the new command in the state file minus the old equals the lifted-matrix update."""
    state = tmp_path / "ls.json"
    y = reference_positions(fmus[2])[:N]
    with standalone(fmus[2], learning_state_file=str(state), update_law=law, **params) as s:
        u_old, recorded = drive(s, y)
    e = recorded                                 # y[k] - y*[k], as the controller recorded it
    du = np.array(json.loads(state.read_text())["command_m"]) - u_old
    model = zoh(ContinuousModel.from_data(load_model()), 1 / T)
    G = lifted(model, N)
    # the final value fixed by the model (ffcore.trial_update, final_value "model"): the tail set to
    # target / G(1), the samples before it moved by the same change times y*/y*_end, the law on the rest
    session = LearningSession(SessionConfig.from_fmu_parameters(load_model(),
                                                                {k: DEFAULT_PARAMETERS[k] for k in FMU_PARAMETERS}))
    k, ref = session.hold_from, session.reference
    c = DEFAULT_PARAMETERS["length_m"] / model.dc_gain
    dtail = (c - np.mean(u_old[k:])) * ref / ref[-1]
    dtail[k:] = c - u_old[k:]
    e1 = e + G @ dtail
    P = np.eye(N)[:, :k]                         # the free samples (the tail fixed)
    if law == "gradient":
        expected, tol = P @ (-0.9 * P.T @ G.T @ e1) + dtail, 1e-9   # two realisations of G: SOS in C, Markov here
    else:
        A = G @ P
        expected = P @ np.linalg.solve(A.T @ A + 0.05 * np.eye(k), -A.T @ e1) + dtail
        sigma = np.linalg.norm(G, 2)
        tol = 1e-10 * (1 + sigma**2 / 0.05)      # LSQR's stopping tests (1e-10) times the condition number
    assert np.max(np.abs(expected)) > 1e-7       # a real correction
    np.testing.assert_allclose(du, expected, rtol=0, atol=tol * np.max(np.abs(expected)))


@pytest.mark.parametrize("basis, weight", [("derivatives", 0.0), ("derivatives,command-fir", 0.0),
                                           ("derivatives,fir", 1e-3)])
def test_basis_update_equals_the_dense_lifted_solution(fmus, tmp_path, basis, weight):
    """One standalone trial with the basis law: the C's new command minus the old is Phi dtheta, dtheta the
    least-squares solution with the lifted matrix (another realisation of G) on ffcore's basis functions."""
    state = tmp_path / "ls.json"
    y = reference_positions(fmus[2])[:N]
    with standalone(fmus[2], learning_state_file=str(state), update_law="basis", basis=basis,
                    basis_weight=weight) as s:
        u_old, e = drive(s, y)
    saved = json.loads(state.read_text())
    du = np.array(saved["command_m"]) - u_old
    session = LearningSession(SessionConfig(model=load_model(), update_law="basis", basis=basis, basis_weight=weight))
    b = session.basis_law.basis
    Z = lifted(session.dmodel, N) @ b.matrix
    scale = np.linalg.norm(Z, axis=0)
    ridge = np.sqrt(weight) * np.diag(b.penalised * scale)[b.penalised]
    d = np.linalg.lstsq(np.vstack([Z, ridge]) / scale, np.r_[-e, np.zeros(ridge.shape[0])], rcond=None)[0] / scale
    expected = b.matrix @ d
    assert np.max(np.abs(expected)) > 1e-7
    np.testing.assert_allclose(du, expected, rtol=0, atol=1e-7 * np.max(np.abs(expected)))
    # theta itself, on the scale of each function's model response [m]
    np.testing.assert_allclose(np.array(saved["theta"]) * scale, d * scale, rtol=0, atol=1e-7 * np.max(np.abs(d * scale)))


@pytest.mark.parametrize("basis, weight", [("derivatives", 0.0), ("derivatives,command-fir", 0.0),
                                           ("fir,command-fir", 0.01)])
@pytest.mark.parametrize("estimator", ["ls", "iv"])
@pytest.mark.parametrize("held", [False, True])
def test_c_basis_law_is_ffcores(tmp_path, basis, weight, estimator, held):
    """ilc_basis.c through ctypes against ffcore.basis and ffcore.basis_ilc: the functions to the last bit but
    tanh's (libm against numpy), the correction Phi dtheta to 1e-12 m (measured: 1e-21 .. 3e-13 m); `held`:
    the basis law's session, on its held base command with the rest window (LearningSession.basis_window)."""
    from ffcore.basis import BasisSpec
    from ffcore.basis_ilc import BasisSolver
    from ffcore.plant import HARDWARE_LIKE, PhysicalPlant
    from ffcore.spec import BASIS_RANK_RTOL

    core = load_core(tmp_path)
    s = LearningSession(SessionConfig(model=load_model(), update_law="basis" if held else "gradient"))
    w = s.basis_window if held else None
    assert held == (w is not None)
    y = PhysicalPlant(ContinuousModel.from_data(load_model()), HARDWARE_LIKE).simulate(s.command, s.dt).position
    e = y - s.reference
    spec = BasisSpec.parse(basis, taps=5)
    b = spec.build(s.reference, s.dt, command=s.initial_command, window=w)
    want = BasisSolver(s.dmodel, b, weight=weight, estimator=estimator).step(e, output=y)
    got = core.basis_step(s.dmodel.as_filter(), spec, s.reference, s.initial_command, e, y, dt=s.dt, weight=weight,
                          estimator=estimator, rtol=BASIS_RANK_RTOL, window=w)
    assert (got.factor_status, got.step_status) == (0, 0)
    linear = np.array([k != "nonlinear" for k in b.kinds])
    np.testing.assert_array_equal(got.phi[:, linear], b.matrix[:, linear])
    np.testing.assert_allclose(got.phi[:, ~linear], b.matrix[:, ~linear], rtol=1e-14, atol=1e-15)
    assert np.max(np.abs(b.matrix @ (got.dtheta - want))) < TOL_M


@pytest.mark.parametrize("hold_from, fixed", [(None, False), (300, False), (700, False), (700, True)])
def test_c_core_is_ffcores_update_law_with_the_hold(d100, tmp_path, hold_from, fixed):
    """ilc_core.c through ctypes: Algorithm 1 bit for bit as ffcore.ilc (the same sosfilt order and numpy's
    pairwise sums); norm-optimal, the same Riccati recursion and passes as ffcore.norm_optimal (summed in
    another order: numpy's products and the blocked passes), to rounding, with the correction held or fixed."""
    core = load_core(tmp_path)
    e = np.random.default_rng(3).standard_normal(1000) * 1e-6
    alpha = safe_step(d100)
    if not fixed:
        du = core.gradient_update(d100.as_filter(), e, alpha, hold_from=hold_from)
        np.testing.assert_array_equal(du, gradient_update(d100, e, alpha, hold_from=hold_from)[0])
        if hold_from is not None:
            assert np.ptp(du[hold_from:]) == 0.0
    gains = core.norm_optimal_gains(lq_realisation(d100), e.size, 0.01, hold_from=hold_from, fixed_tail=fixed)
    ref_gains = norm_optimal_gains(d100, 0.01, e.size, hold_from, tail="fixed" if fixed else "held")
    assert gains.status == 0
    np.testing.assert_allclose(gains.r_inverse, ref_gains.r_inverse, rtol=1e-13)
    np.testing.assert_allclose(gains.K, ref_gains.K, rtol=0, atol=1e-12 * np.max(np.abs(ref_gains.K)))
    solve = core.norm_optimal_update(gains, e)
    ref = norm_optimal_update(d100, e, weight=0.01, hold_from=hold_from, fixed_tail=fixed)
    # both are exact solves to rounding; their gains differ in the last bits (another summation order), which
    # the problem's condition number (1 + ||G||inf^2 / w, about 230 here) turns into about 1e-13 of du
    np.testing.assert_allclose(solve, ref.du, rtol=0, atol=2e-13 * np.max(np.abs(ref.du)))
    residual = core.norm_optimal_residual(d100.as_filter(), gains, e, solve)
    assert residual < 1e-12 and residual == pytest.approx(ref.relative_residual, rel=0.5)
    if hold_from is not None:
        assert np.ptp(solve[hold_from:]) == 0.0 and (not fixed or not np.any(solve[hold_from:]))


@pytest.fixture(scope="module")
def core(tmp_path_factory):
    return load_core(tmp_path_factory.mktemp("core"))


def _dlsim_lifted(model, n):
    """G (n x n, lower-triangular Toeplitz) from scipy.signal.dlsim's impulse response of (Ad, Bd, Cd, Dd)."""
    import scipy.signal as sig

    u = np.zeros(n)
    u[0] = 1.0
    _, h, _ = sig.dlsim((model.Ad, model.Bd[:, None], model.Cd[None, :], np.array([[model.Dd]]), model.dt), u)
    h = h.ravel()
    return np.array([np.r_[h[i::-1], np.zeros(n - 1 - i)] for i in range(n)])


@pytest.mark.parametrize("hold_from, fixed", [(None, False), (250, False), (250, True)])
@pytest.mark.parametrize("case, kernel", [("paper", 5), ("delayed", 0), ("biproper", 1)])
def test_c_norm_optimal_kernels_solve_the_lifted_problem(core, paper_model, case, kernel, hold_from, fixed):
    """Both kernels of the C passes (ilc_core.c): the pair kernel (A of 2x2 blocks on the pairs, the state in
    registers: the paper's model, and the biproper one with its feedthrough) and the band kernel (anything else:
    here a 3-sample input delay's register and coupling column), against the dense lifted solve
    du = P argmin ||e + G P v||^2 + w ||v||^2, G from scipy.signal.dlsim's impulse response, P the hold."""
    from conftest import BIPROPER_K, BIPROPER_POLES, BIPROPER_ZEROS

    models = {"paper": lambda: zoh(paper_model, 100e3),
              "delayed": lambda: zoh(ContinuousModel.from_zpk(paper_model.poles, paper_model.zeros, paper_model.gain,
                                                              delay_s=3 / 100e3), 100e3),
              "biproper": lambda: zoh(ContinuousModel.from_zpk(BIPROPER_POLES, BIPROPER_ZEROS, BIPROPER_K), 50e3)}
    model, n, w = models[case](), 400, 0.01
    e = np.random.default_rng(11).standard_normal(n) * 1e-6
    gains = core.norm_optimal_gains(lq_realisation(model), n, w, hold_from=hold_from, fixed_tail=fixed)
    assert gains.status == 0 and gains.kernel == kernel
    du = core.norm_optimal_update(gains, e)
    if hold_from is None:
        P = np.eye(n)
    else:
        tail = np.zeros((n, 0 if fixed else 1))
        if not fixed:
            tail[hold_from:, 0] = 1.0 / np.sqrt(n - hold_from)
        P = np.column_stack([np.eye(n)[:, :hold_from], tail])
    A = _dlsim_lifted(model, n) @ P
    want = P @ np.linalg.solve(A.T @ A + w * np.eye(P.shape[1]), -A.T @ e)
    np.testing.assert_allclose(du, want, rtol=0, atol=1e-12 * np.max(np.abs(want)))
    ref = norm_optimal_update(model, e, weight=w, hold_from=hold_from, fixed_tail=fixed).du
    np.testing.assert_allclose(du, ref, rtol=0, atol=2e-13 * np.max(np.abs(ref)))


@pytest.mark.parametrize("pairs", [1, 8, 9])
def test_c_gradient_is_ffcores_for_any_number_of_sections(core, pairs):
    """ilc_core.c's cascade keeps up to 8 sections' states in registers (a kernel per count) and loops over any
    more: both bit for bit as ffcore.ilc's Algorithm 1 (scipy.signal.sosfilt), the hold on."""
    poles = [2 * np.pi * 1e3 * (k + 1) * complex(-0.2, s) for k in range(pairs) for s in (1, -1)]
    model = zoh(ContinuousModel.from_zpk(poles, [], float(np.prod(np.abs(poles)))), 100e3)
    assert model.as_filter().sos.shape[0] == pairs
    e = np.random.default_rng(7).standard_normal(700) * 1e-6
    alpha = safe_step(model)
    du = core.gradient_update(model.as_filter(), e, alpha, hold_from=600)
    np.testing.assert_array_equal(du, gradient_update(model, e, alpha, hold_from=600)[0])


def test_c_sums_are_numpys_pairwise_sums(tmp_path):
    core = load_core(tmp_path)
    rng = np.random.default_rng(5)
    for n in (1, 7, 8, 9, 127, 128, 129, 1000, 8193, 100_000):
        x = rng.standard_normal(n)
        assert core.sum(x) == np.sum(x), n


# --------------------------------------------------------------------------- (4) FMU states
@pytest.mark.parametrize("version", VERSIONS)
def test_fmu_state_and_its_serialization_replay_the_trial_end(fmus, tmp_path, version):
    """A state taken mid-trial, restored (directly and through bytes) after the trial has ended, replays the rest
    and the update bit for bit: the learning done at the end is taken back with it (trial 1, one history entry).
    The file is written by the controller's writer thread after the last step; setting an FMU state waits for
    that write (ilc_writer.h), so the file is read after each restore."""
    state_file = tmp_path / "ls.json"
    y = reference_positions(fmus[version])[:N]
    with standalone(fmus[version], learning_state_file=str(state_file), update_law="norm-optimal") as s:
        drive(s, y[:600])
        snap = s.fmu.getFMUState()
        blob = s.fmu.serializeFMUState(snap)
        a = drive(s, y[600:], start=600)
        s.fmu.setFMUState(snap)
        first = state_file.read_bytes()
        state_file.unlink()
        b = drive(s, y[600:], start=600)
        restored = s.fmu.deserializeFMUState(blob)
        s.fmu.setFMUState(restored)
        assert state_file.read_bytes() == first
        c = drive(s, y[600:], start=600)
        for st in (snap, restored):
            s.fmu.freeFMUState(st)
    for x in (b, c):
        np.testing.assert_array_equal(x[0], a[0])
        np.testing.assert_array_equal(x[1], a[1])
    saved = json.loads(first)
    assert saved["trial"] == 1 and len(saved["history"]) == 1


@pytest.mark.parametrize("version", VERSIONS)
def test_a_foreign_or_truncated_serialized_state_is_refused(fmus, version):
    with standalone(fmus[version]) as s:
        blob = s.fmu.serializeFMUState(s.fmu.getFMUState())
        for bad in (blob[: len(blob) // 2], b"x" * len(blob), blob + b"\0"):
            with pytest.raises(Exception):
                s.fmu.deserializeFMUState(bad)
        assert "not an FMU state serialized by this build" in s.messages[-1][2]


# --------------------------------------------------------------------------- (5) embeddable: the step allocates nothing
@pytest.fixture(scope="module")
def counting_host(tmp_path_factory):
    if not sys.platform.startswith("linux"):
        pytest.skip("the counting shim interposes glibc's allocator (Linux only)")
    folder = tmp_path_factory.mktemp("host")
    cc = find_c_compiler()
    subprocess.run([*cc, "-shared", "-fPIC", "-O2", "-Wall", "-Wextra", "-o", str(folder / "count_shim.so"),
                    str(HOSTS / "count_shim.c"), "-ldl"], check=True, capture_output=True, text=True)
    subprocess.run([*cc, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-I", str(header_dir()), "-o",
                    str(folder / "ctl_host"), str(HOSTS / "ctl_host.c"), "-ldl"], check=True, capture_output=True,
                   text=True)
    return folder


def run_counting_host(host, fmu, tmp_path, state_file):
    md = read_model_description(str(fmu))
    folder = Path(extract(str(fmu), str(tmp_path / "x")))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    lib = folder / "binaries" / "linux64" / "ILCControllerNative.so"
    r = subprocess.run([str(host / "ctl_host"), str(lib), md.guid, f"{str(fmu)[:-4]}_in.csv", state_file, str(N),
                        repr(T), str(vr["position_m"]), str(vr["command_m"]), str(vr["learning_state_file"])],
                       capture_output=True, text=True, timeout=60,
                       env={"PATH": "/usr/bin:/bin", "LD_PRELOAD": str(host / "count_shim.so")})
    assert r.returncode == 0, r.stderr
    words = r.stdout.split()
    return dict(zip(words[0::2], words[1::2]))


def test_do_step_allocates_nothing_and_touches_no_file(counting_host, fmus, tmp_path):
    """A C host counts, with an LD_PRELOAD shim and its own memory callbacks, every heap and file call of its
    thread during each fmi2DoStep: none, the trial's last step included (it hands the learning-state file to
    the controller's writer thread); the writer thread's own calls (counted apart) create and rename the file
    before fmi2FreeInstance returns, and the file is then whole."""
    state = tmp_path / "ls.json"
    with_file = run_counting_host(counting_host, fmus[2], tmp_path, str(state))
    assert with_file["python"] == "no" and with_file["terminate"] == "OK"
    calls = ("heap", "files", "callbacks", "last_heap", "last_files", "last_callbacks")
    assert {k: with_file[k] for k in calls} == dict.fromkeys(calls, "0")
    assert int(with_file["other_files"]) >= 2 and int(with_file["other_heap"]) > 0  # open + rename, stdio's buffer
    assert json.loads(state.read_text())["trial"] == 1
    without = run_counting_host(counting_host, fmus[2], tmp_path / "b", "")
    assert {k: without[k] for k in (*calls, "other_heap", "other_files")} == \
        dict.fromkeys((*calls, "other_heap", "other_files"), "0")


def test_the_state_file_is_whole_when_a_c_host_exits_right_after_free_instance(counting_host, fmus, python_controller,
                                                                              tmp_path):
    """ctl_host returns from main right after fmi2FreeInstance (which waits for the writer thread): the file is
    complete and equals the one the Python controller (pythonfmu ILCController) writes after the same trial."""
    native, python = tmp_path / "native.json", tmp_path / "python.json"
    run_counting_host(counting_host, fmus[2], tmp_path, str(native))
    with standalone(python_controller, learning_state_file=str(python), final_value="model") as s:
        drive(s, reference_positions(fmus[2])[:N])
    a, b = json.loads(native.read_text()), json.loads(python.read_text())
    assert a["schema"] == b["schema"] and a["fingerprint"] == b["fingerprint"] and a["trial"] == b["trial"] == 1
    np.testing.assert_allclose(a["command_m"], b["command_m"], rtol=0, atol=TOL_M)
    assert len(a["command_m"]) == N and [h["trial"] for h in a["history"]] == [h["trial"] for h in b["history"]] == [0]
    for key in ("max_abs_error_m", "rms_error_m", "error_norm_m", "update_max_m"):
        assert a["history"][0][key] == pytest.approx(b["history"][0][key], rel=1e-9, abs=TOL_M), key


# --------------------------------------------------------------------------- (6) third-party importers
def _tool_problems(text: str) -> list[str]:
    return [line for line in text.splitlines() if re.search(r"warning|error", line, re.I)
            and not re.search(r"\b0 (warning|error)", line, re.I)]


def _compare_with_reference(out_csv: Path, fmu: Path, columns=("command_m", "tracking_error_m", "max_abs_error_m")):
    with open(out_csv, newline="") as f:
        rows = list(csv.DictReader(f))
    got = {k.strip('"'): np.array([float(r[k]) for r in rows]) for k in rows[0]}
    ref = np.genfromtxt(f"{str(fmu)[:-4]}_ref.csv", delimiter=",", names=True)
    t = got["time"]
    idx = np.rint(t / T).astype(int)
    assert idx[-1] >= N                                 # a whole trial
    for col in columns:
        np.testing.assert_allclose(got[col][idx <= N], ref[col][idx[idx <= N]], rtol=0, atol=1e-15)


@pytest.mark.parametrize("name", ["StagePlantNative", "ILCControllerNative"])
def test_fmu_compliance_checker_finds_nothing_over_a_whole_trial(fmu_dir, tmp_path, name):
    checker = shared_tool("fmuCheck.linux64")
    fmu = fmu_dir / f"{name}.fmu"
    stem = str(fmu)[:-4]
    opts = dict(line.split(",", 1) for line in Path(stem + "_ref.opt").read_text().split("\n") if line)
    out = tmp_path / "out.csv"
    r = subprocess.run([str(checker), "-k", "cs", "-s", opts["StopTime"].strip(), "-h", opts["StepSize"].strip(),
                        "-n", "0", "-i", stem + "_in.csv", "-o", str(out), "-l", "3", "-t", str(tmp_path), str(fmu)],
                       capture_output=True, text=True, timeout=120)
    report = r.stdout + r.stderr
    assert r.returncode == 0, report
    assert "FMU reported:\n\t0 warning(s) and error(s)" in report and "\t0 Warning(s)\n\t0 Error(s)" in report, report
    if name == "ILCControllerNative":
        _compare_with_reference(out, fmu)


@pytest.mark.parametrize("name", ["StagePlantNative.fmu", "ILCControllerNative.fmu", "ILCControllerNative_fmi3.fmu"])
def test_fmusim_finds_nothing_over_a_whole_trial(fmu_dir, tmp_path, name):
    fmusim = shared_tool("fmusim")
    fmu = fmu_dir / name
    stem = str(fmu)[:-4]
    opts = dict(line.split(",", 1) for line in Path(stem + "_ref.opt").read_text().split("\n") if line)
    h = float(opts["StepSize"])
    # fmusim treats times within 1e-5 s as equal and would drop the last 10 us step: ask for one more step
    stop = float(opts["StopTime"]) + h
    out = tmp_path / "out.csv"
    r = subprocess.run([str(fmusim), "--interface-type", "cs", "--stop-time", repr(stop), "--output-interval", repr(h),
                        "--input-file", stem + "_in.csv", "--output-file", str(out), "--log-level", "warning",
                        str(fmu)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and _tool_problems(r.stdout + r.stderr) == [], r.stdout + r.stderr
    if name.startswith("ILCController"):
        _compare_with_reference(out, fmu)


def test_fmusim_runs_the_fmi3_test_servo_cleanly(tmp_path):
    """The Kestrel servo (tests/vendor/fmi3_servo), compiled against the official headers, in fmusim."""
    fmusim = shared_tool("fmusim")
    from vendor.fmi3_servo.build import build_fmi3_servo

    fmu = build_fmi3_servo(tmp_path)
    r = subprocess.run([str(fmusim), "--interface-type", "cs", "--log-level", "warning", "--output-file",
                        str(tmp_path / "out.csv"), str(fmu)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and _tool_problems(r.stdout + r.stderr) == [], r.stdout + r.stderr


# --------------------------------------------------------------------------- (7) bad input
def _init_error(fmu, **params) -> str:
    with pytest.raises(FMUError) as exc:
        with standalone(fmu, **params):
            pass
    return refused(exc)


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("params, expected", [
    ({"sample_period_s": 2e-5}, "sample_period_s = 2e-05 differs from 1e-05, the value this FMU was generated for"),
    ({"sample_period_s": 2e-5}, "ffc export-fmu --controller --sample-rate 50000"),
    ({"length_m": 4e-4}, "length_m = 0.0004 differs from 0.0005"),
    ({"design": "zpetc"}, "design = 'zpetc' differs from 'aci'"),
    ({"reference_shift": 3}, "--reference-shift 3"),
    ({"update_law": "cg"}, "update_law = 'cg' is unknown; expected 'gradient' (Algorithm 1), 'norm-optimal' or "
                           "'basis'"),
    ({"basis": "splines"}, "basis family 'splines' is unknown"),
    ({"basis_taps": 0}, "basis_taps = 0 is invalid"),
    ({"basis_estimator": "ml"}, "basis_estimator = 'ml' is unknown"),
    ({"basis_weight": -1.0}, "basis_weight = -1 is invalid"),
    ({"update_law": "basis", "basis": "fir", "basis_taps": 2000}, "taps = 2000 is more than the 1083 samples"),
    ({"update_law": "basis", "basis": "derivatives,fir"},
     "rank-deficient on this trial's data: fir[+1] is redundant, its model response is within"),
    ({"update_law": "basis", "basis": "fir,command-fir", "basis_taps": 40},
     "the basis has 80 functions; the native controller holds at most 64"),
    ({"ilc_alpha": -1.0}, "ilc_alpha = -1 is invalid"),
    ({"ilc_weight": 0.0}, "ilc_weight = 0 is invalid"),
])
def test_a_parameter_other_than_the_generated_one_is_refused(fmus, version, params, expected):
    msg = _init_error(fmus[version], **params)
    assert "ExitInitializationMode failed" in msg and "status 3" in msg and expected in msg


def test_another_model_file_is_refused_and_the_same_one_accepted(fmus, tmp_path):
    other = tmp_path / "other.json"
    data = json.loads(default_model_path().read_text())
    data["name"] = "another-stage"
    other.write_text(json.dumps(data))
    msg = _init_error(fmus[2], model_file=str(other))
    assert f"model_file = '{other}' is not the model file this FMU was generated from" in msg
    assert f"ffc export-fmu --controller --model {other}" in msg
    assert "cannot be read" in _init_error(fmus[2], model_file=str(tmp_path / "missing.json"))
    copy = tmp_path / "copy.json"
    copy.write_bytes(default_model_path().read_bytes())
    with standalone(fmus[2], model_file=str(copy)) as s:
        assert s.get("trial_samples") == N


def test_a_step_off_the_generated_sample_grid_is_refused(plant, fmus, tmp_path):
    setup = CosimSetup.load(plant, fmus[2], controller_params={"learning_state_file": str(tmp_path / "ls.json")},
                            step=2e-5)
    with pytest.raises(FMUError, match="sample_period_s = 2e-05 differs from 1e-05"):
        run_trial(setup)
    with standalone(fmus[2]) as s:
        with pytest.raises(FMUError, match=r"stepped at t = 0 s by 2e-05 s; expected sample 0 at t = 0 s by the "
                                           r"sample period 1e-05 s"):
            s.do_step(0.0, 2e-5)


@pytest.fixture(scope="module")
def played_state(fmus, plant, tmp_path_factory):
    """A learning-state file the native controller wrote after one trial (its bytes)."""
    folder = tmp_path_factory.mktemp("played")
    campaign(plant, fmus[2], folder, 1, law="gradient")
    return (folder / "ls.json").read_bytes()


def _corrupt(text: str, how: str) -> str:
    raw = json.loads(text)
    if how == "truncated":
        return text[: len(text) // 2]
    if how == "not-json":
        return text.replace('"trial": 1', '"trial": one', 1)
    if how == "nan":
        raw["command_m"][5] = float("nan")
    elif how == "short":
        raw["command_m"] = raw["command_m"][:10]
    elif how == "schema":
        raw["schema"] = "ffcore.learning/0"
    elif how == "history":
        del raw["history"][0]["rms_error_m"]
    return json.dumps(raw)


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("how, expected", [
    ("truncated", "is corrupt: truncated: the text ends at byte"),
    ("not-json", "is corrupt: invalid JSON at byte"),
    ("nan", "is corrupt: command_m[5] is nan, expected (1083,) finite values"),
    ("short", "is corrupt: command has shape (10,), expected (1083,) finite values"),
    ("schema", "is not a ffcore.learning/1 file"),
    ("history", "is corrupt: history[0] has no 'rms_error_m'"),
])
def test_a_corrupt_learning_state_file_is_refused_and_kept(fmus, played_state, tmp_path, version, how, expected):
    state = tmp_path / "ls.json"
    state.write_text(_corrupt(played_state.decode(), how))
    before = state.read_bytes()
    msg = _init_error(fmus[version], learning_state_file=str(state))
    assert f"learning-state file '{state}' {expected}" in msg, msg
    assert state.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["ls.json"]


def test_a_basis_state_file_whose_command_is_not_u_star_plus_phi_theta_is_refused(fmus, plant, tmp_path):
    """The basis law's file carries theta; a command that is not u* + Phi theta (a corrupt file, or one written
    from another base command) is refused naming the gap and the way out, and the file is kept."""
    state = tmp_path / "ls.json"
    campaign(plant, fmus[2], tmp_path / "run", 1, law="basis", state=state)
    raw = json.loads(state.read_text())
    raw["theta"] = [t * 1.01 for t in raw["theta"]]
    state.write_text(json.dumps(raw))
    before = state.read_bytes()
    msg = _init_error(fmus[2], learning_state_file=str(state), update_law="basis", final_value="model", **BASIS)
    assert re.search(rf"learning-state file '{re.escape(str(state))}' does not fit this basis law: its command is "
                     r"\S+ m from u\* \+ Phi theta of its theta.*start a new campaign", msg), msg
    assert state.read_bytes() == before


def test_a_state_file_of_another_spec_or_model_names_the_field(plant, python_controller, fmus, tmp_path):
    """Files the Python controller wrote for another move, and for another model file."""
    spec = tmp_path / "spec.json"
    campaign(plant, python_controller, tmp_path / "a", 1, law="gradient", state=spec, length_m=4e-4)
    msg = _init_error(fmus[2], learning_state_file=str(spec))
    assert "belongs to another session: length_m is 0.0004 there but 0.0005 here (differences: ['length_m'])" in msg
    model = tmp_path / "stage.json"
    data = json.loads(default_model_path().read_text())
    data["dc_gain"] = 0.97
    data.pop("gain_rad_s", None)
    model.write_text(json.dumps(data))
    other = tmp_path / "model.json"
    campaign(plant, python_controller, tmp_path / "b", 1, law="gradient", state=other, model_file=str(model))
    msg = _init_error(fmus[2], learning_state_file=str(other))
    assert "belongs to another session: model is '" in msg and "(differences: ['model'])" in msg


def test_a_failed_trial_never_overwrites_the_learning_state(fmus, played_state, tmp_path):
    """A non-finite position: fmi2Error at the trial's end, the old file kept."""
    state = tmp_path / "ls.json"
    state.write_bytes(played_state)
    y = reference_positions(fmus[2])[:N].copy()
    y[100] = np.nan
    with pytest.raises(FMUError, match=r"trial 1 could not be completed: output has a non-finite value nan at "
                                       r"sample 100; the learning state was not changed"):
        with standalone(fmus[2], learning_state_file=str(state)) as s:
            drive(s, y)
    assert state.read_bytes() == played_state and sorted(p.name for p in tmp_path.iterdir()) == ["ls.json"]


UNWRITABLE = "/proc/self/ffc-ls.json"   # absent (a fresh session), and no file can be created there, even by root


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs /proc to make a write fail (even for root)")
@pytest.mark.parametrize("version", VERSIONS)
def test_a_state_file_that_cannot_be_written_is_an_error_at_terminate(fmus, version):
    """The trial's last step hands the file to the writer thread and returns fmi2OK; the failed write is an
    error of fmi2Terminate / fmi3Terminate (which waits for the write), naming the file and the reason."""
    name = "fmi3Terminate" if version == 3 else "fmi2Terminate"
    with pytest.raises(FMUError, match=rf"{name} failed .*trial 0 could not be completed: learning-state file "
                                       rf"'{UNWRITABLE}': the temporary file '/proc/self/\.ffc-ls\.json\..*' cannot be "
                                       r"created: No such file or directory"):
        with standalone(fmus[version], learning_state_file=UNWRITABLE) as s:
            drive(s, reference_positions(fmus[version])[:N])     # every step succeeds, the last included


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs /proc to make a write fail (even for root)")
def test_a_failed_write_is_an_error_of_the_next_step_that_sees_it(fmus):
    """A step after the trial's end reports a write that has failed meanwhile (polled, without waiting)."""
    with pytest.raises(FMUError, match=rf"fmi2DoStep.* failed .*trial 0 could not be completed: learning-state "
                                       rf"file '{UNWRITABLE}'"):
        with standalone(fmus[2], learning_state_file=UNWRITABLE) as s:
            drive(s, reference_positions(fmus[2])[:N])
            for k in range(N, N + 500):               # the writer fails within microseconds; 5 s at most
                s.set_real([s.vr("position_m")], [0.0])
                s.do_step(k * T, T)
                time.sleep(0.01)


# --------------------------------------------------------------------------- (8) generation: CLI and refusals
def test_cli_builds_a_controller_for_another_model_that_shares_its_file_with_python(plant, python_controller,
                                                                                    tmp_path):
    """ffc export-fmu --controller with a model file and the spec options of ffc learn; its learning-state file
    (a model name with quotes and non-ASCII characters) is continued by the Python controller and back."""
    data = json.loads(default_model_path().read_text())
    data["name"] = 'Bühler "B" stage'
    model = tmp_path / "stage.json"
    model.write_text(json.dumps(data, ensure_ascii=False), encoding="utf-8")
    out = tmp_path / "Ctl.fmu"
    assert main(["export-fmu", "--controller", "--model", str(model), "--length", "3e-4", "--a-max", "2000",
                 "--tail", "6e-3", "--method", "norm-optimal", "--fmi-version", "3", "--out", str(out),
                 "--quiet"]) == 0
    assert read_model_description(str(out)).fmiVersion == "3.0" and validate_fmu(str(out)) == []
    spec = {"length_m": 3e-4, "a_max_m_s2": 2000.0, "tail_s": 6e-3}
    state = tmp_path / "ls.json"
    native = campaign(plant, out, tmp_path, 2, law="norm-optimal", state=state)
    python = campaign(plant, python_controller, tmp_path, 1, law="norm-optimal", state=state,
                      model_file=str(model), **spec)
    native += campaign(plant, out, tmp_path, 1, law="norm-optimal", state=state)
    assert [r.trial for r in native + python] == [0, 1, 3, 2]
    assert json.loads(state.read_text(encoding="utf-8"))["fingerprint"]["model_name"] == data["name"]
    alone = campaign(plant, python_controller, tmp_path / "alone", 4, law="norm-optimal", model_file=str(model),
                     **spec)
    assert worst([*native[:2], *python, native[2]], alone) <= TOL_M


def test_generation_refuses_a_model_it_cannot_realise(tmp_path, capsys):
    unstable = json.loads(default_model_path().read_text())
    unstable["poles_rad_s"][0] = {"re": 100.0, "im": 5000.0}
    unstable["poles_rad_s"][1] = {"re": 100.0, "im": -5000.0}
    bad = tmp_path / "unstable.json"
    bad.write_text(json.dumps(unstable))
    assert main(["export-fmu", "--controller", "--model", str(bad), "--out", str(tmp_path / "X.fmu")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "ffc export-fmu: error:" in err and "100" in err
    assert main(["export-fmu", "--controller", "--tail", "100", "--out", str(tmp_path / "Y.fmu")]) == 2
    assert "the native controller cannot realise" in capsys.readouterr().err
    assert not list(tmp_path.glob("*.fmu")) and not list(tmp_path.glob("*.csv"))


def test_controller_options_need_controller(tmp_path, capsys):
    assert main(["export-fmu", "--length", "1e-4", "--out", str(tmp_path / "P.fmu")]) == 2
    assert "--length: controller options; add --controller" in capsys.readouterr().err
    assert main(["export-fmu", "--controller", "--plant-param", "coulomb_n=1", "--out", str(tmp_path / "C.fmu")]) == 2
    assert "do not apply to --controller" in capsys.readouterr().err


# --------------------------------------------------------------------------- (9) the Python side: update_law
def test_session_update_law_and_fmu_parameters():
    data = load_model()
    params = {k: DEFAULT_PARAMETERS[k] for k in FMU_PARAMETERS}
    cfg = SessionConfig.from_fmu_parameters(data, {**params, "update_law": "norm-optimal", "ilc_weight": 0.05})
    assert (cfg.update_law, cfg.weight, cfg.alpha, cfg.j_max_m_s3, cfg.reference_shift) == \
        ("norm-optimal", 0.05, None, None, None)
    assert cfg.sample_rate_hz == 1 / 1e-5 and cfg.fingerprint()["update_law"] == "norm-optimal"
    session = LearningSession(cfg)
    e = np.random.default_rng(0).standard_normal(session.samples) * 1e-7
    np.testing.assert_array_equal(session.update(e),
                                  norm_optimal_update(session.dmodel, e, weight=0.05, hold_from=session.hold_from,
                                                      fixed_tail=session.updater.fixed).du)
    with pytest.raises(LearningError, match="update_law 'cg' is unknown"):
        SessionConfig(model=data, update_law="cg")
    with pytest.raises(LearningError, match="weight must be a positive finite number"):
        SessionConfig(model=data, weight=0.0)
    with pytest.raises(LearningError, match=r"controller parameters \['ilc_weight'\] are missing"):
        SessionConfig.from_fmu_parameters(data, {k: v for k, v in params.items() if k != "ilc_weight"})


def test_generation_refuses_unknown_parameters():
    from ffc.native.controller import controller_parameters

    with pytest.raises(NativeBuildError, match="controller parameter 'lenght_m' is unknown"):
        controller_parameters({"lenght_m": 1e-4})

