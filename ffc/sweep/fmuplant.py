"""Vendor-FMU cases: the plant FMU under ffcore's controller FMU, by co-simulation.

:func:`load_fmu_plant` (client side, before any case runs) checks both FMUs
and the wiring with :meth:`ffc.cosim.CosimSetup.load`, lists the plant's
settable parameters and hashes both files: the case id depends on what the
FMUs contain, not on where they lie.

:func:`run_fmu_case` (worker side) loads the FMUs inside the worker process,
one controller learning-state file per case in a temporary folder, and plays
the trials with :func:`ffc.cosim.run_trial` under the divergence guard of
:func:`ffcore.ilc.learn` (same defaults). The FMUs reach the worker either
as paths on its machine (local pool) or as bytes (a Dask cluster: scattered
once to every worker, written once per worker process to a cache folder
named by their hash, and checked against it).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import socket
import tempfile
from pathlib import Path

import numpy as np

from ffcore.atomic import write_bytes_atomic
from ffcore.ilc import ILCOptions

from ..cosim import CosimSetup, FMUError, inspect_fmu, run_trial
from .rows import TrialMetrics, outcome_of
from .spec import Case, FmuPlant

__all__ = ["load_fmu_plant", "run_fmu_case", "fmu_assets"]

_PY_TYPES = {"Real": float, "Float64": float, "Float32": float, "Integer": int, "Int32": int, "Int64": int,
             "Boolean": bool, "String": str}


def _sha256(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def load_fmu_plant(plant: str, controller: str, plant_input: str, plant_output: str) -> FmuPlant:
    """Check the FMUs and the wiring; the plant's settable parameters and both content hashes."""
    info = inspect_fmu(plant, role="plant", inputs=[plant_input], outputs=[plant_output])
    params = {v.name: _PY_TYPES[v.type] for v in info.md.modelVariables
              if v.causality == "parameter" and v.type in _PY_TYPES}
    CosimSetup.load(plant, controller, plant_input=plant_input, plant_output=plant_output)
    return FmuPlant(plant_path=str(Path(plant).resolve()), controller_path=str(Path(controller).resolve()),
                    plant_input=plant_input, plant_output=plant_output, plant_sha256=_sha256(plant),
                    controller_sha256=_sha256(controller), parameters=params)


def fmu_assets(fmu: FmuPlant, *, as_bytes: bool) -> dict:
    """sha256 -> the FMU's bytes (to ship to remote workers) or its path (same machine)."""
    out = {}
    for sha, path in ((fmu.plant_sha256, fmu.plant_path), (fmu.controller_sha256, fmu.controller_path)):
        out[sha] = Path(path).read_bytes() if as_bytes else path
    return out


_VERIFIED: dict[str, str] = {}   # sha256 -> local path, checked in this process


def _local_fmu(sha: str, source, name: str) -> str:
    """A path on this machine holding the FMU with content `sha` (written from bytes once per process)."""
    hit = _VERIFIED.get(sha)
    if hit is not None and os.path.exists(hit):
        return hit
    if isinstance(source, (bytes, bytearray)):
        if hashlib.sha256(source).hexdigest() != sha:
            raise FMUError(f"the bytes shipped for {name!r} do not match its hash {sha[:12]}")
        path = Path(tempfile.gettempdir()) / f"ffc-sweep-fmus-{os.getuid() if hasattr(os, 'getuid') else 0}" / sha / name
        if not path.exists() or _sha256(path) != sha:
            write_bytes_atomic(path, bytes(source))
    else:
        path = Path(source)
        if not path.is_file():
            raise FMUError(f"FMU {str(path)!r} does not exist on this worker ({socket.gethostname()}); "
                           "ship it with the sweep (a Dask sweep does) or put it at the same path")
        if _sha256(path) != sha:
            raise FMUError(f"FMU {str(path)!r} has changed since the sweep started (content hash differs)")
    _VERIFIED[sha] = str(path)
    return str(path)


def run_fmu_case(case: Case, assets: dict, result) -> None:
    """Play the case's trials by co-simulation into `result` (a :class:`~ffc.sweep.case.CaseResult`)."""
    fmu, s = case.fmu, case.settings
    plant = _local_fmu(fmu.plant_sha256, assets.get(fmu.plant_sha256, fmu.plant_path), Path(fmu.plant_path).name)
    controller = _local_fmu(fmu.controller_sha256, assets.get(fmu.controller_sha256, fmu.controller_path),
                            Path(fmu.controller_path).name)
    guard = ILCOptions()
    with tempfile.TemporaryDirectory(prefix="ffc-sweep-case-") as tmp:
        model_file = Path(tmp) / "model.json"
        model_file.write_text(json.dumps(case.model), encoding="utf-8")
        cparams = {
            "learning_state_file": str(Path(tmp) / "learning.json"), "model_file": str(model_file),
            "profile_kind": s["profile"], "length_m": s["length_m"], "v_max_m_s": s["v_max_m_s"],
            "a_max_m_s2": s["a_max_m_s2"], "j_max_m_s3": s["j_max_m_s3"] if s["profile"] == "scurve" else 0.0,
            "epsilon_m": s["epsilon_m"], "design": s["design"], "reference": s["reference"], "reference_shift": -1,
            "ilc_alpha": s["alpha"], "sample_period_s": 1.0 / s["sample_rate_hz"], "tail_s": s["tail_s"],
            "hold_after_rest_s": s["hold_after_rest_s"], "u_max_m": s["u_max_m"], "du_max_m_s": s["du_max_m_s"],
            "d2u_max_m_s2": s["d2u_max_m_s2"], "limits": s["limits"], "final_value": s["final_value"],
        }
        setup = CosimSetup.load(plant, controller, plant_input=fmu.plant_input, plant_output=fmu.plant_output,
                                plant_params=dict(case.plant), controller_params=cparams)
        from ..commands.cosim import hold_judge

        judge = hold_judge(setup, cparams)
        best, growing = math.inf, 0
        result.stopped = f"reached max_iterations = {s['iterations']}"
        for k in range(s["iterations"] + 1):
            rec = run_trial(setup)
            holds = judge(rec)[0]
            result.trials.append(TrialMetrics(rec.settle_s, rec.max_abs_error_m, rec.rms_error_m, bool(holds)))
            norm = float(np.linalg.norm(rec.tracking_error))
            fell = len(result.trials) > 1 and rec.max_abs_error_m < result.trials[-2].max_abs_error_m
            if norm < best:
                best, growing = norm, 0
            elif norm > best * (1 + guard.growth_tolerance) and not fell:
                growing += 1
                if growing >= guard.patience:
                    result.stopped = (f"diverging: the error grew for {growing} trials in a row "
                                      f"({best:.3g} -> {norm:.3g})")
                    result.outcome = outcome_of(result.trials, True)
                    return
    result.outcome = outcome_of(result.trials, False)
