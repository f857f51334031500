"""Robustness sweeps: feedforward and learning over a population of plants.

A sweep (:class:`SweepSpec`, from a TOML file and ``--param`` flags via
:func:`load_spec`) draws cases (grid or Latin hypercube, :mod:`ffcore.sampling`)
over the built-in stage's parameters or a vendor FMU's, runs each case's
feedforward and learning trials (:func:`run_case`) on a local process pool or
a Dask distributed cluster, streams one row per case to an append-only file
(resumable) and ends with the table, the figures and report.md (:func:`run_sweep`).
"""

from .case import run_case
from .config import Overrides, load_spec
from .run import SweepRun, run_sweep
from .spec import SETTINGS, Case, SweepError, SweepSpec

__all__ = ["SweepSpec", "Case", "SweepError", "SETTINGS", "Overrides", "load_spec", "run_case", "run_sweep",
           "SweepRun"]
