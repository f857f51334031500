"""The master's stepping loops in C: a trial of two FMUs, and the open-loop drive of one.

Through fmpy every FMI call costs a few microseconds of Python and ctypes, and one sample of
:func:`ffc.cosim.run_trial` makes seven of them: the master cannot step two C FMUs at 100 kHz in
real time that way. ``ffc/native/c/cosim_loop.c`` makes exactly the same calls in the same order
from C, with the FMUs' own function pointers and instances as fmpy loaded them, so the records are
identical bit for bit (tests/test_cosim_native_loop.py compares both loops). It is compiled against
the official FMI headers when first needed, once per machine (ffcore's cache folder, keyed by the
sources and the compiler, as the plant engine: a compile cost 0.3-0.7 s of every ``ffc identify``);
without a C compiler the Python loop runs instead.

* :func:`native_loop`: the closed loop of :func:`ffc.cosim.run_trial`, for native FMUs only
  (pythonfmu FMUs take the Python loop there).
* :func:`drive_loop`: the open loop of :func:`ffc.cosim.drive` (three calls per sample: get the
  output, set the input, doStep), for any FMI 2.0 or 3.0 co-simulation binary, pythonfmu's
  included: its FMI functions take the interpreter's lock themselves, and the loop then saves
  fmpy's wrappers and the master's Python (about 55 us per sample through them for the pythonfmu
  StagePlant, 17 us from C; ``benchmarks/bench_identify.py``).
"""

from __future__ import annotations

import ctypes
import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from fmpy.fmi1 import FMICallException

from ffcore.engine.build import cached_library
from ffcore.errors import CompilerError

from ..native.errors import NativeBuildError
from ..native.fmi_headers import header_dir
from .fmu import Slave

__all__ = ["NativeLoop", "native_loop", "DriveLoop", "drive_loop", "loop_unavailable_reason", "LoopStop"]

_CALLS = {2: ("fmi2GetReal", "fmi2SetReal", "fmi2DoStep"), 3: ("fmi3GetFloat64", "fmi3SetFloat64", "fmi3DoStep")}
_WHAT = ("getReal", "setReal")
LOOP_DONE, LOOP_FAILED, LOOP_NONFINITE, LOOP_TERMINATE = 0, 1, 2, 3


class _LoopFmu(ctypes.Structure):
    _fields_ = [("version", ctypes.c_int), ("instance", ctypes.c_void_p), ("get_real", ctypes.c_void_p),
                ("set_real", ctypes.c_void_p), ("do_step", ctypes.c_void_p)]


class _LoopResult(ctypes.Structure):
    _fields_ = [("code", ctypes.c_int), ("sample", ctypes.c_long), ("fmu", ctypes.c_int), ("call", ctypes.c_int),
                ("status", ctypes.c_int)]


@dataclass(frozen=True)
class LoopStop:
    """Why the loop stopped before the end: a non-finite plant output or an FMU asking to terminate."""

    code: int       # LOOP_NONFINITE or LOOP_TERMINATE
    sample: int
    fmu: int        # 0 plant, 1 controller


_REASON: list[str] = []


@functools.lru_cache(maxsize=1)
def _library():
    """The compiled loop (loaded once per process, compiled once per machine into ffcore's cache folder,
    as the plant engine is), or None with the reason in :func:`loop_unavailable_reason`."""
    src = Path(__file__).resolve().parent.parent / "native" / "c" / "cosim_loop.c"
    sources = {src.name: src.read_text(encoding="utf-8")}
    try:
        for h in ("fmi2FunctionTypes.h", "fmi2TypesPlatform.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h"):
            sources[h] = (header_dir() / h).read_text(encoding="utf-8")
        path = cached_library("ffc_cosim_loop", sources, (src.name,), label="the co-simulation loop")
        lib = ctypes.CDLL(str(path))
    except (CompilerError, NativeBuildError, OSError) as exc:
        _REASON.append(str(exc))
        return None
    lib.ffc_cosim_loop.restype = _LoopResult
    d = ctypes.POINTER(ctypes.c_double)
    lib.ffc_cosim_loop.argtypes = [ctypes.POINTER(_LoopFmu), ctypes.POINTER(_LoopFmu), *([ctypes.c_uint] * 5),
                                   ctypes.c_long, ctypes.c_long, ctypes.c_double, d, d, d, d]
    lib.ffc_drive_loop.restype = _LoopResult
    lib.ffc_drive_loop.argtypes = [ctypes.POINTER(_LoopFmu), ctypes.c_uint, ctypes.c_uint, ctypes.c_long,
                                   ctypes.c_long, ctypes.c_double, d, d]
    return lib


def loop_unavailable_reason() -> str | None:
    """Why the C loop could not be built in this process (None when it was, or was not tried)."""
    return _REASON[-1] if _REASON else None


def is_pythonfmu(slave: Slave) -> bool:
    """The FMU was built by pythonfmu (Python runs inside its FMI functions)."""
    return (slave.info.md.generationTool or "").startswith("PythonFMU")


def _loop_fmu(slave: Slave) -> _LoopFmu | None:
    """The instance and its three FMI functions as the C loops call them (None: not exported)."""
    version = 3 if slave.info.fmi3 else 2
    try:
        addrs = [ctypes.cast(getattr(slave.fmu.dll, name), ctypes.c_void_p).value for name in _CALLS[version]]
    except AttributeError:
        return None
    inst = slave.fmu.component
    inst = inst.value if isinstance(inst, ctypes.c_void_p) else inst
    return _LoopFmu(version, inst, *addrs)


def _raise_failed(slave: Slave, r: _LoopResult, h: float) -> None:
    """The FMUError the Python loop raises for the same failing call (through the FMU's :class:`Slave`)."""
    fname = _CALLS[3 if slave.info.fmi3 else 2][r.call]
    what = _WHAT[r.call] if r.call < 2 else f"{fname}(t={r.sample * h!r}, h={h!r})"

    def fail():
        raise FMICallException(function=fname, status=r.status)

    slave._call(what, fail)   # raises FMUError, naming the FMU, the call and its last log line


def _check_records(k0: int, k1: int, *arrays: np.ndarray) -> list:
    """Pointers to the records' data (contiguous float64 arrays holding samples k0 .. k1-1, else ValueError:
    the C loop writes y[k] for every k of the range, and a range past a record's end would write past its memory)."""
    d = ctypes.POINTER(ctypes.c_double)
    for a in arrays:
        if a.dtype != np.float64 or not a.flags.c_contiguous:
            raise ValueError("the loop's records must be contiguous float64 arrays")
        if not 0 <= k0 <= k1 <= a.size:
            raise ValueError(f"samples {k0} .. {k1 - 1} are outside a record of {a.size} samples")
    return [a.ctypes.data_as(d) for a in arrays]


class NativeLoop:
    """The C loop bound to a plant and a controller instance (see :func:`native_loop`)."""

    def __init__(self, lib, plant: Slave, ctl: Slave, plant_fmu: _LoopFmu, ctl_fmu: _LoopFmu):
        self._lib, self._slaves, self._fmus = lib, (plant, ctl), (plant_fmu, ctl_fmu)

    def run(self, *, plant_input: int, plant_output: int, ctl_input: int, ctl_output: int, ctl_error: int,
            k0: int, k1: int, h: float, y: np.ndarray, u: np.ndarray, e: np.ndarray,
            ns: np.ndarray | None = None) -> LoopStop | None:
        """Samples k0 .. k1-1 into y, u, e (float64 arrays of the trial's length); with `ns`, each sample's
        time [ns] (benchmarks).

        A failing FMI call raises :class:`FMUError` exactly as the Python loop's call would (through the
        FMU's :class:`Slave`); a non-finite output or a request to terminate is returned as a :class:`LoopStop`.
        """
        py, pu, pe, *pns = _check_records(k0, k1, y, u, e, *(() if ns is None else (ns,)))
        r = self._lib.ffc_cosim_loop(ctypes.byref(self._fmus[0]), ctypes.byref(self._fmus[1]), plant_input,
                                     plant_output, ctl_input, ctl_output, ctl_error, k0, k1, h, py, pu, pe,
                                     pns[0] if pns else None)
        if r.code == LOOP_DONE:
            return None
        if r.code == LOOP_FAILED:
            _raise_failed(self._slaves[r.fmu], r, h)
        return LoopStop(r.code, r.sample, r.fmu)


def native_loop(plant: Slave, ctl: Slave) -> NativeLoop | None:
    """The C loop for these two running instances, or None (a pythonfmu FMU, or no C compiler here)."""
    if is_pythonfmu(plant) or is_pythonfmu(ctl):
        return None
    pf, cf = _loop_fmu(plant), _loop_fmu(ctl)
    if pf is None or cf is None:
        return None
    lib = _library()
    return None if lib is None else NativeLoop(lib, plant, ctl, pf, cf)


class DriveLoop:
    """The C open-loop drive bound to one running instance (see :func:`drive_loop`)."""

    def __init__(self, lib, slave: Slave, fmu: _LoopFmu):
        self._lib, self._slave, self._fmu = lib, slave, fmu

    def run(self, *, input: int, output: int, k0: int, k1: int, h: float, u: np.ndarray,
            y: np.ndarray) -> LoopStop | None:
        """Samples k0 .. k1-1: y[k] = output at t_k = k h, then input <- u[k], then doStep(t_k, h).

        `u` and `y` are contiguous float64 arrays of the record's length. A failing FMI call raises
        :class:`FMUError` exactly as :func:`ffc.cosim.drive`'s Python loop would; a non-finite output
        (y[sample] holds it) or an FMI 3.0 request to terminate is returned as a :class:`LoopStop`.
        """
        pu, py = _check_records(k0, k1, u, y)
        r = self._lib.ffc_drive_loop(ctypes.byref(self._fmu), input, output, k0, k1, h, pu, py)
        if r.code == LOOP_DONE:
            return None
        if r.code == LOOP_FAILED:
            _raise_failed(self._slave, r, h)
        return LoopStop(r.code, r.sample, 0)


def drive_loop(slave: Slave) -> DriveLoop | None:
    """The C open-loop drive for this running instance, or None (no C compiler here, or the binary does
    not export the three functions)."""
    fmu = _loop_fmu(slave)
    if fmu is None:
        return None
    lib = _library()
    return None if lib is None else DriveLoop(lib, slave, fmu)
