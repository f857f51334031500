"""Robustness sweeps: feedforward and learning over a population of plants.

A sweep (:class:`SweepSpec`, from a TOML file and ``--param`` flags via
:func:`load_spec`) draws cases (grid or Latin hypercube, :mod:`ffcore.sampling`)
over the built-in stage's parameters or a vendor FMU's, runs each case's
feedforward and learning trials (:func:`run_case`) on a local process pool or
a Dask distributed cluster, streams one row per case to an append-only file
(resumable) and ends with the table, the figures and report.md (:func:`run_sweep`).

The names below load on first use (PEP 562): ``ffc sweep --help`` reads only
:mod:`ffc.sweep.settings`.
"""

from importlib import import_module

_EXPORTS = {"SweepSpec": "spec", "Case": "spec", "SweepError": "settings", "SETTINGS": "settings",
            "Overrides": "config", "load_spec": "config", "run_case": "case", "run_sweep": "run", "SweepRun": "run"}

__all__ = list(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'ffc.sweep' has no attribute {name!r}")
    return getattr(import_module(f".{module}", __name__), name)
