"""ffcore: inverse-dynamics feedforward and iterative learning control for servo stages.

Pure algorithms (numpy, scipy, slycot). Nothing here imports fmpy, pythonfmu
or matplotlib: the co-simulation master, the FMUs, plotting and the command
line live outside this package (``ffc``).

The names below are loaded on first use (PEP 562), so that ``import ffcore.spec``
or ``ffcore.designs`` (what the command line's help needs) loads no numpy.

Reference: J. T. Wen and B. Potsaid, "An Experimental Study of a High
Performance Motion Control System".

>>> import ffcore
>>> ffcore.STANDARD_GRAVITY
9.80665
"""

from .lazy import package_exports

__version__ = "0.1.0"

#: public name -> the submodule that defines it
_EXPORTS = {
    "ContinuousModel": "model", "DiscreteModel": "discretize", "DigitalFilter": "filters",
    "ModelData": "modelfile", "Profile": "trajectory", "Feedforward": "feedforward", "Evaluation": "feedforward",
    "SettlingResult": "metrics", "zoh": "discretize", "load_model": "modelfile", "save_model": "modelfile",
    "default_model_path": "modelfile", "make_profile": "trajectory", "custom_profile": "trajectory",
    "design": "feedforward", "evaluate": "feedforward", "settling": "metrics", "tracking": "metrics",
    "peak_rates": "metrics", "DEFAULT_SAMPLE_RATE_HZ": "discretize", "STANDARD_GRAVITY": "units",
    "FFCoreError": "errors", "ModelFileError": "errors", "ModelError": "errors", "ProfileError": "errors",
    "DesignError": "errors", "SimulationError": "errors", "LearningError": "errors", "HorizonWarning": "errors",
}

__all__ = list(_EXPORTS)


__getattr__, __dir__ = package_exports(__name__, _EXPORTS)
