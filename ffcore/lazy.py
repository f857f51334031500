"""Modules imported on first use: :data:`signal` stands for ``scipy.signal``, :data:`fft` for ``scipy.fft``;
:func:`package_exports` loads a package's names from their submodules on first use (PEP 562).

``import scipy.signal`` loads scipy.stats, scipy.interpolate, scipy.optimize and scipy.spatial with
it: about a second of CPU, as much as numpy, scipy.linalg and scipy.fft together. Most commands
never call it (``ffc identify`` on an FMU only needs FFTs and linear algebra; the FMUs import the
plant alone), so the modules that use it (:mod:`ffcore.filters`, :mod:`ffcore.era`,
:mod:`ffcore.frf`, :mod:`ffcore.excitation`, :mod:`ffcore.ilc_methods`, :mod:`ffcore.basis`,
:mod:`ffcore.alignment`, :mod:`ffcore.holds`) name it through this proxy,
which imports it at the first attribute looked up (``sig.sosfilt``) and is then a dictionary
look-up per use. ``scipy.fft`` (scipy.special with it, a tenth of a second) serves only
:func:`ffcore.era.impulse_from_records`; numpy's FFTs do the rest. Measured in docs/benchmarks.md,
section identify_speed.

>>> from ffcore.lazy import signal
>>> signal.get_window("hann", 4).tolist()
[0.0, 0.5, 1.0, 0.5]
"""

from __future__ import annotations

import importlib
import sys

__all__ = ["LazyModule", "signal", "fft", "package_exports"]


class LazyModule:
    """A module imported at the first attribute looked up on it (then cached by ``sys.modules``)."""

    def __init__(self, name: str):
        self._name = name

    def __getattr__(self, attr: str):
        return getattr(importlib.import_module(self._name), attr)

    def __repr__(self) -> str:
        return f"<LazyModule {self._name!r}>"


#: ``scipy.signal``, imported when first used
signal = LazyModule("scipy.signal")
#: ``scipy.fft``, imported when first used
fft = LazyModule("scipy.fft")


def package_exports(package: str, exports: dict[str, str]):
    """The ``__getattr__`` and ``__dir__`` of a package whose names live in its submodules (PEP 562).

    `exports` maps each name to its submodule (relative to `package`); the submodule is imported the
    first time the name is looked up, and the name is then kept in the package's namespace.
    Use as ``__getattr__, __dir__ = package_exports(__name__, _EXPORTS)``.
    """
    def __getattr__(name: str):
        module = exports.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f".{module}", package), name)
        setattr(sys.modules[package], name, value)
        return value

    def __dir__():
        return sorted(set(vars(sys.modules[package])) | set(exports))

    return __getattr__, __dir__
