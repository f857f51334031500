"""Build the FMUs ffcore ships (pythonfmu, FMI 2.0 co-simulation).

* ``StagePlant.fmu`` from ``ffc/fmu_src/ffcore_stage_plant.py``
* ``ILCController.fmu`` from ``ffc/fmu_src/ffcore_ilc_controller.py``

Each carries its slave script, the shared base ``ffcore_fmu_base.py``,
pythonfmu, the ``ffcore`` package and the model files in ``resources/``; its
Linux binary is the C-host trampoline (:mod:`ffc.trampoline`), so plain C hosts
on this machine run it too. Everything is read from the installed packages (the
slave scripts are package data of ``ffc``, ``ffcore`` is wherever it was
imported from), so a wheel installed in any environment builds the same FMUs as
a source checkout.
Slave scripts have unique module names (all pythonfmu FMUs of a process share
``sys.modules``). Beside every FMU, ``<Model>_in.csv``, ``<Model>_ref.csv``
and ``<Model>_ref.opt`` hold a reference input and result computed in-process
by ffcore (the FMI cross-check layout), against which CI checks a fresh
simulation of the FMU.
"""

from __future__ import annotations

import io
import shutil
import tempfile
import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pythonfmu.builder import FmuBuilder

import ffcore
from ffcore import ContinuousModel, design, load_model, zoh
from ffcore.atomic import write_bytes_atomic, write_text_atomic
from ffcore.modelfile import models_dir
from ffcore.plant import HARDWARE_LIKE, PhysicalPlant
from ffcore.session import LearningSession, SessionConfig
from ffcore.spec import (
    CONTROLLER_ERROR,
    CONTROLLER_FMU,
    CONTROLLER_INPUT,
    CONTROLLER_OUTPUT,
    PLANT_FMU,
    PLANT_INPUT,
    PLANT_OUTPUT,
    PLANT_VELOCITY,
    Spec,
)

from .csvio import write_columns
from .trampoline import TrampolineUnavailable, for_c_hosts

__all__ = ["FMU_SOURCES", "SRC", "build_all", "build_fmu", "build_script", "write_reference", "FmuSpec"]

#: the pythonfmu slave scripts (package data of ffc)
SRC = Path(__file__).resolve().parent / "fmu_src"
#: the ffcore package shipped inside the FMUs: the one this process runs
FFCORE = Path(ffcore.__file__).resolve().parent


@dataclass(frozen=True)
class FmuSpec:
    name: str        # model name / modelIdentifier / file stem
    script: str      # slave script in ffc/fmu_src (its stem is the module name)


FMU_SOURCES = (
    FmuSpec(PLANT_FMU, "ffcore_stage_plant.py"),
    FmuSpec(CONTROLLER_FMU, "ffcore_ilc_controller.py"),
)


def build_script(script: Path, out_dir: Path, *, project_files=(), name: str | None = None, **options) -> Path:
    """Build any pythonfmu slave script into `out_dir` (reproducible zip, written atomically).

    The Linux binary goes behind the C-host trampoline (:func:`ffc.trampoline.for_c_hosts`), so
    fmusim, the FMU Compliance Checker and Ecos run the FMU on this machine; where the trampoline
    cannot be built (no C compiler, no shared libpython) the FMU is kept as pythonfmu made it
    (Python hosts only) and a warning says why.
    """
    out_dir = Path(out_dir)
    with tempfile.TemporaryDirectory(prefix="ffc-fmu-") as tmp:
        built = FmuBuilder.build_FMU(Path(script), dest=Path(tmp), project_files=list(project_files), **options)
        data = _normalise_zip(_for_c_hosts(Path(built)))
        stem = name or Path(built).stem
    return write_bytes_atomic(out_dir / f"{stem}.fmu", data)


def _for_c_hosts(fmu: Path) -> dict[str, bytes]:
    """The built FMU's members, its Linux binary wrapped by the C-host trampoline where it can be built."""
    with zipfile.ZipFile(fmu) as zf:
        members = {n: zf.read(n) for n in zf.namelist()}
    try:
        return for_c_hosts(members, fmu.stem)
    except TrampolineUnavailable as exc:
        warnings.warn(f"{fmu.name}: runs in Python hosts only: {exc}", stacklevel=3)
        return members


def build_fmu(spec: FmuSpec, out_dir: Path) -> Path:
    """Build one of ffcore's FMUs into `out_dir`: the slave with ffcore and the model files in resources."""
    with tempfile.TemporaryDirectory(prefix="ffc-fmu-src-") as tmp:
        tmp = Path(tmp)
        pkg = tmp / "ffcore"
        # an installed ffcore also holds its model files (ffcore/models): they ship once, in models/
        shutil.copytree(FFCORE, pkg, ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "models"))
        mdir = tmp / "models"
        mdir.mkdir()
        for f in models_dir().glob("*.json"):
            shutil.copy2(f, mdir / f.name)
        return build_script(SRC / spec.script, out_dir, project_files=[pkg, mdir, SRC / "ffcore_fmu_base.py"],
                            name=spec.name, canGetAndSetFMUstate=True, canSerializeFMUstate=True)


def _normalise_zip(members: dict[str, bytes]) -> bytes:
    """Pack with sorted entries and fixed timestamps: the same sources give the same bytes."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as dst:
        for name in sorted(members):
            info = zipfile.ZipInfo(name, date_time=(2020, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            dst.writestr(info, members[name])
    return buf.getvalue()


def write_reference(name: str, out_dir: Path) -> list[Path]:
    """Reference input, result and options for `name`, computed in-process by ffcore."""
    out_dir = Path(out_dir)
    data = load_model()
    cont = ContinuousModel.from_data(data)
    dt = 1e-5
    if name == PLANT_FMU:
        d = zoh(cont, 1 / dt)
        spec = Spec()  # the paper's move
        u = design("aci", d, spec.profile("trapezoid"), epsilon=spec.epsilon_m, horizon_s=2e-3).command
        rec = PhysicalPlant(cont, HARDWARE_LIKE).simulate(u, dt)
        t = np.arange(u.size) * dt
        inputs = (["time", PLANT_INPUT], [t, u])
        outputs = (["time", PLANT_OUTPUT, PLANT_VELOCITY], [t, rec.position, rec.velocity])
        stop = (u.size - 1) * dt
    elif name == CONTROLLER_FMU:
        # one whole trial: n steps from t_0 = 0 to t_n = n dt (the controller records samples 0 .. n - 1
        # and updates its command after the last); rows k = 0 .. n, the command held after the trial
        session = LearningSession(SessionConfig(model=data))  # the FMU's default parameters
        n = session.samples
        held = session.command[np.minimum(np.arange(n + 1), n - 1)]
        plant_y = PhysicalPlant(cont, HARDWARE_LIKE).simulate(held, dt).position
        t = np.arange(n + 1) * dt
        err = plant_y[:n] - session.reference
        inputs = (["time", CONTROLLER_INPUT], [t, plant_y])
        # outputs at t_k: the command for sample k, the error recorded up to the previous sample
        rec_err = np.concatenate([[0.0], err])
        outputs = (["time", CONTROLLER_OUTPUT, CONTROLLER_ERROR, "max_abs_error_m"],
                   [t, held, rec_err, np.maximum.accumulate(np.abs(rec_err))])
        stop = n * dt
    else:
        raise ValueError(f"no reference defined for {name!r}")
    paths = [write_columns(out_dir / f"{name}_in.csv", *inputs),
             write_columns(out_dir / f"{name}_ref.csv", *outputs),
             write_text_atomic(out_dir / f"{name}_ref.opt",
                               f"StartTime, 0.0\nStopTime, {stop!r}\nStepSize, {dt!r}\nRelTol, 1e-06\n")]
    return paths


def build_all(out_dir: Path, *, progress=print) -> list[Path]:
    out = []
    for spec in FMU_SOURCES:
        progress(f"building {spec.name}.fmu")
        out.append(build_fmu(spec, out_dir))
        out += write_reference(spec.name, out_dir)
    return out
