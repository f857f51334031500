"""ffcore: inverse-dynamics feedforward and iterative learning control for servo stages.

Pure algorithms (numpy, scipy, python-control, slycot). Nothing here imports
fmpy, pythonfmu or matplotlib: the co-simulation master, the FMUs, plotting
and the command line live outside this package (``ffc``, ``fmu_src``).

Reference: J. T. Wen and B. Potsaid, "An Experimental Study of a High
Performance Motion Control System".
"""

from .discretize import DEFAULT_SAMPLE_RATE_HZ, DiscreteModel, zoh
from .errors import (
    DesignError,
    FFCoreError,
    HorizonWarning,
    LearningError,
    ModelError,
    ModelFileError,
    ProfileError,
    SimulationError,
)
from .feedforward import METHODS, Evaluation, Feedforward, design, evaluate
from .filters import DigitalFilter
from .metrics import SettlingResult, peak_rates, settling, tracking
from .model import ContinuousModel
from .modelfile import ModelData, default_model_path, load_model, save_model
from .trajectory import STANDARD_GRAVITY, Profile, custom_profile, make_profile

__version__ = "0.1.0"

__all__ = [
    "ContinuousModel", "DiscreteModel", "DigitalFilter", "ModelData", "Profile", "Feedforward",
    "Evaluation", "SettlingResult", "zoh", "load_model", "save_model", "default_model_path",
    "make_profile", "custom_profile", "design", "evaluate", "settling", "tracking", "peak_rates",
    "METHODS", "DEFAULT_SAMPLE_RATE_HZ", "STANDARD_GRAVITY",
    "FFCoreError", "ModelFileError", "ModelError", "ProfileError", "DesignError", "SimulationError",
    "LearningError", "HorizonWarning",
]
