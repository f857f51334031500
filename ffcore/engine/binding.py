"""ctypes front of the compiled plant engine: the same interface as :mod:`.oracle`.

The struct mirrors below are checked against the library at load time (its ABI
version and the sizes of the structs Python fills), and the parameter struct is
built from :func:`.cgen.parameter_fields`, the list the C text was generated
from. Handles are freed by :func:`weakref.finalize`. Every state owns its
transition memo, so states used from different threads do not share memory
(the library releases the GIL while it runs).
"""

from __future__ import annotations

import ctypes as C
import weakref

import numpy as np

from ..errors import CompilerError
from .cgen import parameter_fields

__all__ = ["ABI_VERSION", "Parameters", "Scalars", "declare", "CompiledModel", "CompiledState"]

#: PLANT_ABI_VERSION of the plant_engine.h this module mirrors
ABI_VERSION = 1

_P = C.c_void_p
_D = C.POINTER(C.c_double)


class Scalars(C.Structure):
    """PlantScalars: the state apart from its arrays (the first member of PlantState)."""

    _fields_ = [("n", C.c_longlong), ("j", C.c_longlong), ("xf", C.c_double * 2), ("u_now", C.c_double),
                ("force", C.c_double), ("last_u", C.c_double), ("update_due", C.c_int), ("has_last_u", C.c_int),
                ("n_pending", C.c_longlong)]


class _Modal(C.Structure):
    _fields_ = [("n", C.c_int), *((k, _D) for k in ("lam_re", "lam_im", "b_re", "b_im", "c_re", "c_im")),
                ("d", C.c_double)]


#: PlantParameters of plant_physics.h
Parameters = type("Parameters", (C.Structure,), {"_fields_": [
    (name, C.c_double if kind == "real" else C.c_ulonglong) for name, kind in parameter_fields()]})

_SIGNATURES = {
    "plant_abi_version": (C.c_int, []),
    "plant_sizeof_scalars": (C.c_size_t, []),
    "plant_sizeof_parameters": (C.c_size_t, []),
    "plant_model_new": (_P, [C.POINTER(_Modal), C.POINTER(Parameters)]),
    "plant_model_free": (None, [_P]),
    "plant_state_new": (_P, [C.c_int]),
    "plant_state_free": (None, [_P]),
    "plant_cache_new": (_P, [C.c_int]),
    "plant_cache_free": (None, [_P]),
    "plant_courant": (C.c_double, [_P]),
    "plant_advance": (C.c_int, [_P, _P, _P, C.c_double, C.c_longlong]),
    "plant_step": (C.c_int, [_P, _P, _P, C.c_double, C.c_longlong, C.c_double * 2]),
    "plant_run": (C.c_int, [_P, _P, _P, _P, C.c_longlong, C.c_longlong, _P, _P, _P, _P, C.POINTER(C.c_longlong)]),
    "plant_outputs": (None, [_P, _P, C.c_double * 2]),
    "plant_friction": (C.c_double, [C.POINTER(Parameters), C.c_double]),
    "plant_state_get": (None, [_P, C.POINTER(Scalars), _P, _P, _P, _P]),
    "plant_state_set": (C.c_int, [_P, C.POINTER(Scalars), _P, _P, _P, _P]),
}


def declare(lib: C.CDLL) -> C.CDLL:
    """Set the argument and result types of `lib`'s functions and check that it is the engine we mirror.

    Raises
    ------
    CompilerError
        A missing function, another ABI version or other struct sizes (a stale or foreign library).
    """
    for name, (restype, argtypes) in _SIGNATURES.items():
        try:
            fn = getattr(lib, name)
        except AttributeError:
            raise CompilerError(f"the plant engine library {lib._name!r} has no function {name}") from None
        fn.restype, fn.argtypes = restype, argtypes
    got = (lib.plant_abi_version(), lib.plant_sizeof_scalars(), lib.plant_sizeof_parameters())
    want = (ABI_VERSION, C.sizeof(Scalars), C.sizeof(Parameters))
    if got != want:
        raise CompilerError(f"the plant engine library {lib._name!r} has ABI version and struct sizes {got}; "
                            f"ffcore expects {want}")
    return lib


def parameters(params) -> Parameters:
    """The C parameter struct of a PlantParams."""
    return Parameters(**{name: getattr(params, name) for name, _ in parameter_fields()})


def _ptr(a: np.ndarray | None) -> int | None:
    return None if a is None else a.ctypes.data


class CompiledModel:
    """A PlantModel in C built from modal data and parameters (see :class:`.oracle.OracleModel`)."""

    def __init__(self, lib: C.CDLL, lam, b, c, d: float, params):
        lam, b, c = (np.asarray(x, dtype=complex) for x in (lam, b, c))
        self.lib = lib
        self.n = lam.size
        arrays = [np.ascontiguousarray(x, dtype=float) for x in (lam.real, lam.imag, b.real, b.imag, c.real, c.imag)]
        modal = _Modal(self.n, *(a.ctypes.data_as(_D) for a in arrays), float(d))
        self.ptr = lib.plant_model_new(C.byref(modal), C.byref(parameters(params)))  # copies the arrays
        if not self.ptr:
            raise MemoryError("out of memory for the plant engine's model")
        weakref.finalize(self, lib.plant_model_free, self.ptr)

    @property
    def courant(self) -> float:
        return self.lib.plant_courant(self.ptr)

    def new_state(self) -> "CompiledState":
        return CompiledState(self)

    def run(self, u: np.ndarray, d: int, noise: np.ndarray | None):
        """A whole record from rest: (code, y, v, ym, n at the end) as :meth:`.oracle.OracleModel.run`."""
        st = CompiledState(self)
        u = np.ascontiguousarray(u, dtype=float)
        noise = None if noise is None else np.ascontiguousarray(noise, dtype=float)
        y, v, ym = np.empty(u.size), np.empty(u.size), np.empty(u.size)
        done = C.c_longlong(0)
        code = self.lib.plant_run(self.ptr, st.ptr, st.cache, _ptr(u), u.size, d, _ptr(noise), _ptr(y), _ptr(v),
                                  _ptr(ym), C.byref(done))
        return code, y, v, ym, st.n


class CompiledState:
    """A PlantState in C with its own transition memo (see :class:`.oracle.OracleState`)."""

    def __init__(self, model: CompiledModel):
        lib = model.lib
        self.model = model
        self._step, self._outputs = lib.plant_step, lib.plant_outputs
        self.ptr = lib.plant_state_new(model.n)
        self.cache = lib.plant_cache_new(model.n)
        if not self.ptr or not self.cache:
            lib.plant_state_free(self.ptr)
            lib.plant_cache_free(self.cache)
            raise MemoryError("out of memory for the plant engine's state")
        weakref.finalize(self, lib.plant_state_free, self.ptr)
        weakref.finalize(self, lib.plant_cache_free, self.cache)
        self._s = Scalars.from_address(self.ptr)  # a live view of the C state's scalars
        self._out = (C.c_double * 2)()  # the outputs, refreshed by every advance and restore
        self._outputs(model.ptr, self.ptr, self._out)

    @property
    def n(self) -> int:
        return self._s.n

    def step(self, u: float, d: int) -> int:
        """``plant_step``: hold `u` for `d` quanta, then the outputs (OUTPUT where one is not finite)."""
        return self._step(self.model.ptr, self.ptr, self.cache, u, d, self._out)

    def outputs(self) -> tuple[float, float]:
        out = self._out
        return out[0], out[1]

    def snapshot(self) -> dict:
        s = Scalars()
        n_pending = self._s.n_pending
        z_re, z_im = np.empty(self.model.n), np.empty(self.model.n)
        at, val = np.empty(n_pending, dtype=np.int64), np.empty(n_pending)
        self.model.lib.plant_state_get(self.ptr, C.byref(s), _ptr(z_re), _ptr(z_im), _ptr(at), _ptr(val))
        return {"n": s.n, "j": s.j, "z_re": z_re.tolist(), "z_im": z_im.tolist(), "xf": [s.xf[0], s.xf[1]],
                "u_now": s.u_now, "pending": [[int(a), float(b)] for a, b in zip(at, val)], "force": s.force,
                "last_u": s.last_u if s.has_last_u else None, "update_due": bool(s.update_due)}

    def restore(self, snap: dict) -> int:
        pending = snap["pending"]
        z_re = np.array(snap["z_re"], dtype=float).reshape(self.model.n)
        z_im = np.array(snap["z_im"], dtype=float).reshape(self.model.n)
        at = np.array([int(a) for a, _ in pending], dtype=np.int64)
        val = np.array([float(b) for _, b in pending], dtype=float)
        last = snap["last_u"]
        s = Scalars(n=int(snap["n"]), j=int(snap["j"]), xf=(C.c_double * 2)(*map(float, snap["xf"])),
                    u_now=float(snap["u_now"]), force=float(snap["force"]),
                    last_u=0.0 if last is None else float(last), update_due=int(bool(snap["update_due"])),
                    has_last_u=int(last is not None), n_pending=len(pending))
        code = self.model.lib.plant_state_set(self.ptr, C.byref(s), _ptr(z_re), _ptr(z_im), _ptr(at), _ptr(val))
        self._outputs(self.model.ptr, self.ptr, self._out)
        return code
