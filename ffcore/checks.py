"""Argument checks used across ffcore: one helper per kind, one message format.

Each raises the caller's error class (an :class:`~ffcore.errors.FFCoreError`
subclass that is also a ``ValueError``) with the argument's name, its value and
what was expected.

>>> from ffcore.errors import ModelError
>>> integer_at_least("order", 10, 1, ModelError)
10
>>> sample_rate(100e3, ModelError)
100000.0
>>> integer_at_least("order", 0, 1, ModelError)
Traceback (most recent call last):
...
ffcore.errors.ModelError: order must be an integer >= 1, got 0
"""

from __future__ import annotations

import math
import numbers

__all__ = ["integer_at_least", "sample_rate"]


def integer_at_least(name: str, value, minimum: int, error: type[Exception]) -> int:
    """`value` as an int, or `error` when it is not an integer (bools are not) or is below `minimum`."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise error(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def sample_rate(value, error: type[Exception], *, name: str = "sample_rate_hz") -> float:
    """`value` [Hz] as a float, or `error` when it is not a positive finite number."""
    try:
        fs = float(value)
    except (TypeError, ValueError):
        fs = math.nan
    if isinstance(value, bool) or not (math.isfinite(fs) and fs > 0.0):
        raise error(f"{name} must be a positive finite number, got {value!r}")
    return fs
