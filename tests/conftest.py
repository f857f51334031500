"""Shared fixtures. SLICOT under several OpenBLAS threads on 2 cores is slow: pin one."""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import pathlib  # noqa: E402
from dataclasses import dataclass  # noqa: E402

from ffcore import ContinuousModel, load_model, zoh  # noqa: E402

# no silent skips in CI (FFC_CI=1): the hooks and their allowed list (tests/allowed_skips.txt)
from skip_policy import pytest_make_collect_report, pytest_runtest_makereport, pytest_terminal_summary  # noqa: E402,F401

VENDOR = pathlib.Path(__file__).resolve().parent / "vendor"
# Table I of Wen & Potsaid, in 1e4 rad/s (the zeros' imaginary parts with the
# exponent restored; see docs/design/model.md). Tests use these literals as their
# independent reference, not the model file.
TABLE_I_POLES = [(-1.1840, 0.8844), (-0.3235, 1.6269), (-0.0794, 4.3621), (-1.4372, 5.0167), (-0.0254, 7.1992)]
TABLE_I_ZEROS = [(0.1249, 3.1757), (0.0065, 4.2147), (3.2706, 5.4823), (-0.0032, 7.1750)]
TABLE_I_REAL_ZERO = 9.0389
TABLE_I_DC = 0.9665
A_300G = 300 * 9.80665


def table_i_roots():
    p = [complex(r, i) * 1e4 for r, i in TABLE_I_POLES]
    z = [complex(r, i) * 1e4 for r, i in TABLE_I_ZEROS]
    poles = np.array(p + [c.conjugate() for c in p])
    zeros = np.array(z + [c.conjugate() for c in z] + [TABLE_I_REAL_ZERO * 1e4])
    return poles, zeros


# A biproper model (as many zeros as poles, feedthrough D = 3): the paper's stage has D = 0, so only a
# model like this one tells a ZOH, filter or inverse that drops the feedthrough from one that keeps it.
# G(s) = 3 (s - 5000)(s + 40000/3) / ((s + 3000)^2 + 4000^2) [rad/s]: closed forms G(inf) = D = 3 and
# G(0) = 3 * (-5000) * (40000/3) / (3000^2 + 4000^2) = -8 (dropping D would give -11); one right-half-plane zero.
BIPROPER_POLES = [complex(-3000, 4000), complex(-3000, -4000)]
BIPROPER_ZEROS = [5000.0, -40000.0 / 3.0]
BIPROPER_K = 3.0
BIPROPER_DC = -8.0


def biproper_tf():
    """(num, den) of the biproper G(s) in rad/s, expanded by hand (order 2: no conditioning trap)."""
    num = BIPROPER_K * np.array([1.0, 40000.0 / 3.0 - 5000.0, -5000.0 * 40000.0 / 3.0])
    den = np.array([1.0, 6000.0, 3000.0**2 + 4000.0**2])
    return num, den


def biproper_dlsim(u, dt):
    """Independent oracle: scipy's ZOH (cont2discrete) of biproper_tf and its dlsim, at rest before u[0]."""
    import scipy.signal as sig

    num, den = biproper_tf()
    numd, dend, _ = sig.cont2discrete((num, den), dt, method="zoh")
    _, y = sig.dlsim((numd.ravel(), dend, dt), np.asarray(u, dtype=float))
    return y.ravel(), (numd.ravel(), dend)


@pytest.fixture(scope="session")
def biproper():
    return ContinuousModel.from_zpk(BIPROPER_POLES, BIPROPER_ZEROS, BIPROPER_K, name="biproper")


def lifted_from_impulse(h):
    """Dense lower-triangular Toeplitz matrix of impulse response `h` (test oracle only)."""
    n = len(h)
    T = np.zeros((n, n))
    for k in range(n):
        T[k:, k] = h[: n - k]
    return T


def lifted(model, n):
    """Dense lower-triangular Toeplitz matrix of `model`'s first n Markov parameters (test oracle only)."""
    h = model.markov(n)
    T = np.zeros((n, n))
    for k in range(n):
        T[k:, k] = h[: n - k]
    return T


def match_roots(found, reference):
    """Pair every reference root (imag >= 0) with the nearest found root."""
    return [(r, found[np.argmin(np.abs(found - r))]) for r in reference if r.imag >= 0]


def assert_poles_match_table_i(model, rtol):
    """Every Table I pole's natural frequency is matched by one of `model`'s within `rtol`."""
    poles, _ = table_i_roots()
    for ref, got in match_roots(model.poles, poles):
        assert abs(abs(got) - abs(ref)) / abs(ref) < rtol, (ref, got)


@pytest.fixture(scope="session", autouse=True)
def engine_cache(tmp_path_factory):
    """The compiled plant engine is built once per session into a temporary cache, not the user's."""
    if not os.environ.get("FFCORE_CACHE_DIR"):
        os.environ["FFCORE_CACHE_DIR"] = str(tmp_path_factory.mktemp("ffcore-cache"))
    return pathlib.Path(os.environ["FFCORE_CACHE_DIR"])


def pytest_addoption(parser):
    parser.addoption("--run-slow", action="store_true", default=bool(os.environ.get("FFC_RUN_SLOW")),
                     help="also run the tests marked slow (tens of seconds each; also FFC_RUN_SLOW=1)")


def pytest_collection_modifyitems(config, items):
    if config.getoption("--run-slow"):
        return
    skip = pytest.mark.skip(reason="slow (tens of seconds on 2 cores): run with --run-slow or FFC_RUN_SLOW=1")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)


@dataclass(frozen=True)
class ReproduceRun:
    """The README's main command's ``ffc reproduce --out report``, run once per session."""

    out: pathlib.Path
    stderr: str
    wall_s: float


@pytest.fixture(scope="session")
def reproduce_report(tmp_path_factory, engine_cache):
    """``ffc reproduce --out report`` exactly as the README's main command runs it, in a fresh process, once
    for every test that reads a report (tests/test_reproduce.py, test_modelica.py, test_readme.py)."""
    import subprocess
    import sys
    import time

    out = tmp_path_factory.mktemp("main-command") / "report"
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "ffc", "reproduce", "--out", str(out)], capture_output=True,
                       text=True, timeout=1200, env=dict(os.environ, FFCORE_CACHE_DIR=str(engine_cache)))
    assert r.returncode == 0, r.stderr[-3000:]
    return ReproduceRun(out, r.stderr, time.perf_counter() - t0)


@pytest.fixture(scope="session")
def paper_model():
    return ContinuousModel.from_data(load_model())


@pytest.fixture(scope="session")
def d100(paper_model):
    return zoh(paper_model, 100e3)


@pytest.fixture(scope="session")
def d200(paper_model):
    return zoh(paper_model, 200e3)


@pytest.fixture(scope="session")
def lp_scenario(d100):
    """Learning toward the LP optimum at the paper's spec (ffc.reproduce.learning_comparison): two LP solves,
    shared by the tests that need them."""
    from ffc.reproduce import learning_comparison as lc
    from ffcore.spec import Spec

    return lc.optimal_scenario(Spec(500e-6, 1e-6, 2.0, A_300G, 100e3), d100)


def build_test_fmus(out: pathlib.Path) -> pathlib.Path:
    """Every FMU the project ships (build_fmus.py's set, --native where a C compiler is found) plus the test
    vendor servo, into `out`."""
    from ffc.fmus import build_all, build_script

    build_all(out, progress=lambda _m: None)
    build_script(VENDOR / "acme_servo_slave.py", out, name="AcmeServo")
    build_script(VENDOR / "twomass_servo_slave.py", out, name="KestrelTwoMass")
    if native_available():  # build_fmus.py --native
        from ffc.native import build_native_controllers, build_native_plant

        build_native_plant(out)
        build_native_controllers(out)
    return out


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    """The FMUs of :func:`build_test_fmus`, built once per session; ``$FFC_TEST_FMU_DIR`` names a folder
    where they were built already (benchmarks/mutation.py: one build for every mutant's run)."""
    prebuilt = os.environ.get("FFC_TEST_FMU_DIR")
    if prebuilt:
        return pathlib.Path(prebuilt)
    return build_test_fmus(tmp_path_factory.mktemp("fmus"))


def native_available() -> bool:
    from ffc.native import find_c_compiler
    from ffc.native.errors import NativeBuildError

    try:
        find_c_compiler()
        return True
    except NativeBuildError:
        return False


REPO = pathlib.Path(__file__).resolve().parent.parent


def shared_dir():
    """The shared resources (tools, Reference FMUs): ``$FFC_SHARED``, else ``<repo>/../shared``, else
    ``<repo>/../../shared``; None where absent (ffc.hosts.shared_dir, one implementation)."""
    from ffc.hosts import shared_dir as find

    return find()


def tampered_fmu(src, dst, *, drop=(), add=(), replace=None):
    """A copy of FMU `src` at `dst` without the members starting with `drop`, with the (name, bytes) of `add`, and
    with ``replace(text)`` of its modelDescription.xml: a vendor's broken FMU, made from a good one."""
    import zipfile

    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            if any(item.filename.startswith(d) for d in drop):
                continue
            data = zin.read(item.filename)
            if replace and item.filename == "modelDescription.xml":
                data = replace(data.decode()).encode()
            zout.writestr(item, data)
        for name, data in add:
            zout.writestr(name, data)
    return dst


# the Kestrel servo's test move: a 2 ms triangle (2 sqrt(L / a)) within its 5 ms trial
KESTREL_MOVE = {"length_m": 200e-6, "a_max_m_s2": 200.0, "tail_s": 5e-3}
KESTREL_CONTROLLER = "KestrelController.fmu"


def export_kestrel_controller(path: pathlib.Path) -> pathlib.Path:
    """The native FMI 2.0 controller generated for the Kestrel servo's model and KESTREL_MOVE, at `path`."""
    from ffc.native import export_native_controller
    from vendor.fmi3_servo.build import MODEL_FILE

    return export_native_controller(path, model_file=MODEL_FILE, parameters=KESTREL_MOVE)


def build_kestrel_fmus(out: pathlib.Path) -> tuple[pathlib.Path, pathlib.Path]:
    """The Kestrel FMI 3.0 test servo (tests/vendor/fmi3_servo) and its native controller, into `out` (both
    need a C compiler)."""
    from vendor.fmi3_servo.build import build_fmi3_servo

    return build_fmi3_servo(out), export_kestrel_controller(out / KESTREL_CONTROLLER)


def _prebuilt(name: str) -> pathlib.Path | None:
    """FMU `name` of the folder ``$FFC_TEST_FMU_DIR`` names, if it is there (benchmarks/mutation.py builds
    them once for every mutant's run)."""
    folder = os.environ.get("FFC_TEST_FMU_DIR")
    path = pathlib.Path(folder) / name if folder else None
    return path if path is not None and path.is_file() else None


@pytest.fixture(scope="session")
def fmi3_servo_fmu(tmp_path_factory):
    """The Kestrel FMI 3.0 test servo (tests/vendor/fmi3_servo), built once (or prebuilt in
    ``$FFC_TEST_FMU_DIR``); skips without a C compiler."""
    if not native_available():
        pytest.skip("no C compiler to build the FMI 3.0 test servo")
    from vendor.fmi3_servo.build import build_fmi3_servo, model_identifier

    return _prebuilt(f"{model_identifier()}.fmu") or build_fmi3_servo(tmp_path_factory.mktemp("kestrel"))


@pytest.fixture(scope="session")
def kestrel_controller_fmu(tmp_path_factory):
    """The native FMI 2.0 controller for the Kestrel servo's model and KESTREL_MOVE, built once (or prebuilt
    in ``$FFC_TEST_FMU_DIR``); skips without a C compiler."""
    if not native_available():
        pytest.skip("no C compiler to build the native controller")
    return _prebuilt(KESTREL_CONTROLLER) or export_kestrel_controller(
        tmp_path_factory.mktemp("kestrel-controller") / KESTREL_CONTROLLER)


@pytest.fixture(scope="session")
def loud_model_file(tmp_path_factory):
    """tests/oracles.py's LOUD_MODEL (an output past the float range from a finite state) as a model file."""
    import json

    from oracles import LOUD_MODEL

    path = tmp_path_factory.mktemp("loud") / "loud.json"
    path.write_text(json.dumps(LOUD_MODEL))
    return path


@pytest.fixture(scope="session")
def loud_native_fmu(loud_model_file):
    """The native plant FMU of the loud stage, friction, mismatch and delay off (LINEAR), built once; skips
    without a C compiler."""
    if not native_available():
        pytest.skip("no C compiler to build the native plant FMU")
    from ffc.native import build_native_plant
    from ffcore.plant import LINEAR

    return build_native_plant(loud_model_file.parent, model_file=loud_model_file, params=LINEAR, name="LoudStage")


def require_shared(what: str) -> pathlib.Path:
    """The shared resources folder, or pytest.skip saying it is absent (an allowed skip in CI:
    tests/allowed_skips.txt); `what` names what the test needed from it."""
    folder = shared_dir()
    if folder is None:
        pytest.skip(f"no shared resources folder ($FFC_SHARED, {REPO.parent / 'shared'} or "
                    f"{REPO.parent.parent / 'shared'}) for {what}")
    return folder


def shared_tool(name: str) -> pathlib.Path:
    """A prebuilt tool of <shared>/tools, or pytest.skip with the reason."""
    folder = require_shared(name)
    tool = folder / "tools" / name
    if not (tool.is_file() and os.access(tool, os.X_OK)):
        pytest.skip(f"{tool} is absent or not executable")
    return tool
