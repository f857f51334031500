"""Modules imported on first use: :data:`signal` stands for ``scipy.signal``, :data:`fft` for ``scipy.fft``.

``import scipy.signal`` loads scipy.stats, scipy.interpolate, scipy.optimize and scipy.spatial with
it: about a second of CPU, as much as numpy, scipy.linalg and scipy.fft together. Most commands
never call it (``ffc identify`` on an FMU only needs FFTs and linear algebra; the FMUs import the
plant alone), so the modules that use it (:mod:`ffcore.filters`, :mod:`ffcore.era`,
:mod:`ffcore.frf`, :mod:`ffcore.excitation`, :mod:`ffcore.ilc_methods`) name it through this proxy,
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

__all__ = ["LazyModule", "signal", "fft"]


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
