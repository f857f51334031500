"""Co-simulation: the fmpy master and FMU checks. The only code that imports fmpy."""

from .fmu import FMUError, FMUInfo, Slave, inspect_fmu
from .master import CosimSetup, TrialRecord, deferred_interrupt, drive, run_trial, run_trials

__all__ = ["FMUError", "FMUInfo", "Slave", "inspect_fmu", "CosimSetup", "TrialRecord", "run_trial", "run_trials", "drive", "deferred_interrupt"]
