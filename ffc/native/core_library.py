"""The native controller's C learning core (``c/ilc_core.c``, ``c/ilc_basis.c``) called from Python, through ctypes.

The same functions the FMUs run at the end of a trial, compiled here on their own, so that tests
can compare them with ffcore's Python laws and benchmarks can time them against one
``scipy.signal.sosfilt`` pass. Every call converts its arrays to contiguous float64.

>>> core = load_core(tmp_folder)                                  # doctest: +SKIP
>>> du = core.gradient_update(model.as_filter(), e, alpha, hold_from=None)   # doctest: +SKIP
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from ffcore.basis import lowpass_coefficients

from .compiler import compile_shared

__all__ = ["CoreLibrary", "CoreGains", "CoreBasisStep", "FAMILY_BITS", "load_core"]

_D = ctypes.POINTER(ctypes.c_double)


class _Filter(ctypes.Structure):
    _fields_ = [("n_sections", ctypes.c_size_t), ("sos", ctypes.c_void_p), ("gain", ctypes.c_double),
                ("shift", ctypes.c_size_t)]


class _Hold(ctypes.Structure):
    _fields_ = [("n", ctypes.c_size_t), ("k", ctypes.c_size_t), ("active", ctypes.c_int), ("fixed", ctypes.c_int),
                ("s", ctypes.c_double)]


class _LqModel(ctypes.Structure):
    _fields_ = [("nx", ctypes.c_size_t), ("diag", ctypes.c_void_p), ("upper", ctypes.c_void_p),
                ("lower", ctypes.c_void_p), ("nnz", ctypes.c_size_t), ("rows", ctypes.c_void_p),
                ("cols", ctypes.c_void_p), ("values", ctypes.c_void_p), ("b", ctypes.c_void_p), ("c", ctypes.c_void_p),
                ("d", ctypes.c_double)]


class _BasisSpec(ctypes.Structure):
    _fields_ = [("families", ctypes.c_uint), ("taps", ctypes.c_int), ("preview", ctypes.c_int),
                ("band", ctypes.c_double), ("n_lowpass", ctypes.c_size_t), ("lp_b0", ctypes.c_void_p),
                ("lp_a", ctypes.c_void_p), ("window", ctypes.c_void_p)]


class _BasisSolver(ctypes.Structure):
    _fields_ = [("n", ctypes.c_size_t), ("p", ctypes.c_size_t), ("m", ctypes.c_size_t), ("weight", ctypes.c_double),
                ("z", ctypes.c_void_p), ("scale", ctypes.c_void_p), ("qr", ctypes.c_void_p), ("tau", ctypes.c_void_p),
                ("penalised", ctypes.c_void_p), ("kinds", ctypes.c_void_p)]


#: ILC_BASIS_* bits of ilc_basis.h
FAMILY_BITS = {"derivatives": 1, "fir": 2, "command-fir": 4}


@dataclass(frozen=True)
class CoreBasisStep:
    """A basis-law step in C: the status (0, or ilc_basis_factor's / ilc_basis_step's code) and dtheta."""

    factor_status: int
    step_status: int
    dtheta: np.ndarray
    phi: np.ndarray


class CoreGains:
    """The norm-optimal law's Riccati gains computed in C (ilc_norm_optimal_gains) for one model, w, N, hold.

    Attributes
    ----------
    status : int
        0, or t + 1 where the recursion's R_t >= w check failed.
    K, r_inverse : ndarray
        The gains (steps x nx) and 1 / R_t.
    """

    def __init__(self, lib, realisation, n: int, weight: float, hold_from: int | None, fixed_tail: bool):
        diag, upper, lower, (rows, cols, values) = realisation.bands()
        self._keep = [_array(diag), _array(upper), _array(lower), np.ascontiguousarray(rows, dtype=np.intc),
                      np.ascontiguousarray(cols, dtype=np.intc), _array(values), _array(realisation.B),
                      _array(realisation.C)]
        dg, up, lo, r, c, v, b, cc = self._keep
        self.model = _LqModel(realisation.states, dg.ctypes.data, up.ctypes.data, lo.ctypes.data, rows.size,
                              r.ctypes.data, c.ctypes.data, v.ctypes.data, b.ctypes.data, cc.ctypes.data,
                              float(realisation.D))
        make = lib.ilc_hold_fixed if fixed_tail else lib.ilc_hold
        self.hold = make(n, -1 if hold_from is None else int(hold_from))
        steps = lib.ilc_norm_optimal_steps(ctypes.byref(self.hold))
        self.K = np.zeros((steps, realisation.states))
        self.r_inverse = np.zeros(steps)
        self.work = np.zeros(max(lib.ilc_norm_optimal_gains_work(realisation.states), 2 * realisation.states, 1))
        self.status = lib.ilc_norm_optimal_gains(ctypes.byref(self.model), ctypes.byref(self.hold), float(weight),
                                                 self.K.ctypes.data_as(_D), self.r_inverse.ctypes.data_as(_D),
                                                 self.work.ctypes.data_as(_D))
        self.weight, self.samples = float(weight), int(n)


def _array(x) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=float)


class CoreLibrary:
    """ilc_core.c loaded (see :func:`load_core`)."""

    def __init__(self, lib: ctypes.CDLL):
        self._lib = lib
        lib.ilc_hold.restype, lib.ilc_hold.argtypes = _Hold, [ctypes.c_size_t, ctypes.c_long]
        lib.ilc_hold_fixed.restype, lib.ilc_hold_fixed.argtypes = _Hold, [ctypes.c_size_t, ctypes.c_long]
        lib.ilc_norm_optimal_steps.restype, lib.ilc_norm_optimal_steps.argtypes = ctypes.c_size_t, [ctypes.c_void_p]
        lib.ilc_norm_optimal_gains_work.restype = ctypes.c_size_t
        lib.ilc_norm_optimal_gains_work.argtypes = [ctypes.c_size_t]
        lib.ilc_norm_optimal_gains.restype = ctypes.c_size_t
        lib.ilc_norm_optimal_gains.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_double, _D, _D, _D]
        lib.ilc_norm_optimal_update.restype = None
        lib.ilc_norm_optimal_update.argtypes = [ctypes.c_void_p, ctypes.c_void_p, _D, _D, _D, _D, _D]
        lib.ilc_norm_optimal_residual.restype = ctypes.c_double
        lib.ilc_norm_optimal_residual.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_double, _D, _D,
                                                  ctypes.c_size_t, _D]
        lib.ilc_gradient_update.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_double, _D, _D,
                                            ctypes.c_size_t]
        lib.ilc_sum.restype, lib.ilc_sum.argtypes = ctypes.c_double, [_D, ctypes.c_size_t]
        lib.ilc_basis_size.restype, lib.ilc_basis_size.argtypes = ctypes.c_size_t, [ctypes.c_void_p]
        lib.ilc_basis_build.argtypes = [ctypes.c_void_p, _D, _D, ctypes.c_size_t, ctypes.c_double, _D,
                                        ctypes.c_void_p, ctypes.c_void_p]
        lib.ilc_basis_factor.restype = ctypes.c_int
        lib.ilc_basis_factor.argtypes = [ctypes.c_void_p, ctypes.c_void_p, _D, ctypes.c_double]
        lib.ilc_basis_step.restype = ctypes.c_int
        lib.ilc_basis_step.argtypes = [ctypes.c_void_p, ctypes.c_int, _D, _D, ctypes.c_void_p, ctypes.c_void_p,
                                       ctypes.c_double, ctypes.c_double, _D, _D, ctypes.c_void_p]

    def bind(self, digital_filter, n: int, hold_from: int | None):
        """(filter, hold, keep-alive) arguments for a record of n samples; reuse them to time repeated calls."""
        sos = np.ascontiguousarray(digital_filter.sos, dtype=float)
        filt = _Filter(sos.shape[0], sos.ctypes.data, float(digital_filter.gain), int(digital_filter.shift))
        hold = self._lib.ilc_hold(n, -1 if hold_from is None else int(hold_from))
        return filt, hold, sos

    def gradient_update(self, digital_filter, error, alpha: float, *, hold_from: int | None = None,
                        bound=None) -> np.ndarray:
        """Algorithm 1 in C: -alpha G^T e with the tail from `hold_from` replaced by its mean [m]."""
        e = _array(error)
        filt, hold, _keep = bound or self.bind(digital_filter, e.size, hold_from)
        du = np.empty_like(e)
        self._lib.ilc_gradient_update(ctypes.byref(filt), ctypes.byref(hold), float(alpha), e.ctypes.data_as(_D),
                                      du.ctypes.data_as(_D), e.size)
        return du

    def norm_optimal_gains(self, realisation, n: int, weight: float, *, hold_from: int | None = None,
                           fixed_tail: bool = False) -> CoreGains:
        """The Riccati gains in C for `realisation` (:func:`ffcore.norm_optimal.lq_realisation`)."""
        return CoreGains(self._lib, realisation, n, weight, hold_from, fixed_tail)

    def norm_optimal_update(self, gains: CoreGains, error) -> np.ndarray:
        """Norm-optimal ILC in C with `gains`: the backward and the forward pass [m]."""
        e = _array(error)
        if e.size != gains.samples:
            raise ValueError(f"error has {e.size} samples; the gains are for {gains.samples}")
        du = np.empty_like(e)
        self._lib.ilc_norm_optimal_update(ctypes.byref(gains.model), ctypes.byref(gains.hold),
                                          gains.K.ctypes.data_as(_D), gains.r_inverse.ctypes.data_as(_D),
                                          e.ctypes.data_as(_D), du.ctypes.data_as(_D), gains.work.ctypes.data_as(_D))
        return du

    def norm_optimal_residual(self, digital_filter, gains: CoreGains, error, du) -> float:
        """The normal equations' relative residual of `du`, in C (ilc_norm_optimal_residual)."""
        e, d = _array(error), _array(du)
        filt, _hold, _keep = self.bind(digital_filter, e.size, None)
        work = np.empty(3 * e.size)
        return self._lib.ilc_norm_optimal_residual(ctypes.byref(filt), ctypes.byref(gains.hold), gains.weight,
                                                   e.ctypes.data_as(_D), d.ctypes.data_as(_D), e.size,
                                                   work.ctypes.data_as(_D))

    def basis_step(self, digital_filter, spec, reference, command, error, output, *, dt: float, weight: float,
                   estimator: str, rtol: float, window=None) -> CoreBasisStep:
        """The basis law's functions (with the rest `window`, if any), factorization and one step in C
        (ilc_basis.c), for a BasisSpec `spec`."""
        if "modes" in spec.families:
            raise ValueError(f"basis {spec.text!r}: ilc_basis.c implements derivatives, fir and command-fir, "
                             "not modes")
        ref, cmd, e, y = _array(reference), _array(command), _array(error), _array(output)
        win = None if window is None else _array(window)
        n = ref.size
        lp = [lowpass_coefficients(t, dt) for t in spec.coulomb_time_constants_s]
        b0 = np.ascontiguousarray([c[0] for c in lp] or [0.0])
        a = np.ascontiguousarray([c[1] for c in lp] or [0.0])
        bs = _BasisSpec(sum(FAMILY_BITS[f] for f in spec.families), spec.taps, spec.preview, spec.coulomb_band_m_s,
                        len(lp), b0.ctypes.data, a.ctypes.data, None if win is None else win.ctypes.data)
        p = self._lib.ilc_basis_size(ctypes.byref(bs))
        phi = np.zeros(n * p)
        kinds = np.zeros(p, dtype=np.intc)
        pen = np.zeros(p, dtype=np.intc)
        self._lib.ilc_basis_build(ctypes.byref(bs), ref.ctypes.data_as(_D), cmd.ctypes.data_as(_D), n, float(dt),
                                  phi.ctypes.data_as(_D), kinds.ctypes.data, pen.ctypes.data)
        q = int(pen.sum()) if weight > 0 else 0
        m = n + q
        z, scale, qr, tau = np.zeros(n * p), np.zeros(p), np.zeros(m * p), np.zeros(p)
        solver = _BasisSolver(n, p, m, float(weight), z.ctypes.data, scale.ctypes.data, qr.ctypes.data,
                              tau.ctypes.data, pen.ctypes.data, kinds.ctypes.data)
        filt, _hold, _keep = self.bind(digital_filter, n, None)
        fs = self._lib.ilc_basis_factor(ctypes.byref(solver), ctypes.byref(filt), phi.ctypes.data_as(_D), float(rtol))
        d = np.zeros(p)
        ss = -999
        if fs == 0:
            work = np.zeros(m * p + p * p + m + n)
            ipiv = np.zeros(p, dtype=np.uintp)
            ss = self._lib.ilc_basis_step(ctypes.byref(solver), 0 if estimator == "ls" else 1, e.ctypes.data_as(_D),
                                          y.ctypes.data_as(_D), ctypes.byref(filt), ctypes.byref(bs), float(dt),
                                          float(rtol), d.ctypes.data_as(_D), work.ctypes.data_as(_D), ipiv.ctypes.data)
        return CoreBasisStep(factor_status=fs, step_status=ss, dtheta=d, phi=phi.reshape(p, n).T)

    def sum(self, x) -> float:
        """numpy's pairwise summation, in C."""
        a = _array(x)
        return self._lib.ilc_sum(a.ctypes.data_as(_D), a.size)


def load_core(folder: str | Path) -> CoreLibrary:
    """Compile ``ilc_core.c`` into `folder` (the FMUs' flags) and load it.

    Raises
    ------
    NativeBuildError
        No C compiler, or the compile failed.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for name in ("ilc_core.c", "ilc_core.h", "ilc_basis.c", "ilc_basis.h"):
        (folder / name).write_text(resources.files("ffc.native").joinpath("c", name).read_text(encoding="utf-8"),
                                   encoding="utf-8")
    # the FMUs' flags hide every symbol but the FMI functions: export the core's here
    (folder / "ilc_core_exports.c").write_text('#pragma GCC visibility push(default)\n#include "ilc_core.c"\n'
                                               '#include "ilc_basis.c"\n#pragma GCC visibility pop\n',
                                               encoding="utf-8")
    result = compile_shared(folder, ["ilc_core_exports.c"], folder / "libilc_core.so")
    return CoreLibrary(ctypes.CDLL(str(result.output)))
