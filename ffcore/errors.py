"""Exception hierarchy of ffcore.

Every exception derives from :class:`FFCoreError` and from the builtin that
describes it best, so callers can catch either (``except ValueError`` keeps
working). Messages name the argument, the value received and what was expected.

>>> from ffcore import ContinuousModel, load_model, zoh
>>> try:
...     zoh(ContinuousModel.from_data(load_model()), -1.0)
... except ValueError as exc:                  # a ModelError is also a ValueError
...     print(type(exc).__name__, exc)
ModelError sample_rate_hz must be a positive finite number, got -1.0
"""

__all__ = [
    "FFCoreError",
    "ModelFileError",
    "ModelError",
    "ProfileError",
    "DesignError",
    "SimulationError",
    "LearningError",
    "IdentificationError",
    "CompilerError",
    "HorizonWarning",
    "EngineWarning",
]


class FFCoreError(Exception):
    """Root of all ffcore errors."""


class ModelFileError(FFCoreError, ValueError):
    """A model file is malformed: missing or mistyped keys, bad numbers, unstable poles."""


class ModelError(FFCoreError, ValueError):
    """A model object cannot be built or used as asked (e.g. an unstable model)."""


class ProfileError(FFCoreError, ValueError):
    """A motion profile cannot meet its limits, or a trajectory violates them."""


class DesignError(FFCoreError, ValueError):
    """A feedforward design cannot be computed with the given options."""


class SimulationError(FFCoreError, ArithmeticError):
    """A simulation produced non-finite values or left its valid range."""


class LearningError(FFCoreError, ValueError):
    """Iterative learning was asked for something it cannot do (bad step size, horizon)."""


class IdentificationError(FFCoreError, ValueError):
    """Identification cannot proceed: an excitation band above Nyquist, records with
    non-finite samples, too few samples for the requested order, or a realization
    with no stable continuous-time equivalent."""


class CompilerError(FFCoreError, RuntimeError):
    """C code cannot be compiled here: no C compiler, or the compile failed."""


class HorizonWarning(UserWarning):
    """The simulated horizon is too short for the slowest mode to decay below epsilon."""


class EngineWarning(UserWarning):
    """The compiled plant engine is not available; the plant runs in pure Python (slower, same numbers)."""
