"""Populations of cases: grid and Latin hypercube samples of named parameters.

A robustness sweep asks whether one feedforward (and the learning that
follows it) holds across a population of plants. This module draws that
population and names each member:

* :class:`Levels` is a parameter swept over explicit values (numbers or
  strings); :func:`levels` builds evenly spaced levels from ``low, high,
  count`` (numpy's ``linspace``, integers rounded and refused if repeated).
* :class:`Interval` is a continuous range, for Latin hypercube sampling only.
* :func:`grid` is the Cartesian product of levels (the last parameter varies
  fastest); :func:`latin_hypercube` draws ``n`` points with
  :class:`scipy.stats.qmc.LatinHypercube` seeded from ``seed`` only (one
  stratum per sample on every axis; on a :class:`Levels` axis the stratum is
  mapped onto the levels, index ``floor(u * count)``).
* :func:`case_id` is a stable name for a case: the first 16 hex digits of the
  SHA-256 of its canonical JSON (sorted keys, exact float ``repr``). The same
  values and settings give the same id on any machine and in any process.

Pure numpy/scipy: nothing here runs a case.

References: M. D. McKay, R. J. Beckman and W. J. Conover, "A comparison of
three methods for selecting values of input variables in the analysis of
output from a computer code", Technometrics 21 (1979) (Latin hypercube).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np
from scipy.stats import qmc

from .errors import FFCoreError

__all__ = ["SamplingError", "Levels", "Interval", "levels", "grid", "latin_hypercube", "case_id", "canonical"]


class SamplingError(FFCoreError, ValueError):
    """A parameter range or a sampling request is empty or malformed."""


@dataclass(frozen=True)
class Levels:
    """A parameter swept over explicit values (numbers or strings), in this order."""

    name: str
    values: tuple

    def __post_init__(self):
        if not self.values:
            raise SamplingError(f"parameter {self.name!r} has an empty list of values; expected at least one")
        seen = set()
        for v in self.values:
            if isinstance(v, float) and not math.isfinite(v):
                raise SamplingError(f"parameter {self.name!r} has the non-finite value {v!r}")
            if v in seen:
                raise SamplingError(f"parameter {self.name!r} lists the value {v!r} twice; expected distinct values")
            seen.add(v)


@dataclass(frozen=True)
class Interval:
    """A continuous range [low, high] (Latin hypercube only); ``integer`` draws integers in it."""

    name: str
    low: float
    high: float
    integer: bool = False

    def __post_init__(self):
        if not (math.isfinite(self.low) and math.isfinite(self.high)):
            raise SamplingError(f"parameter {self.name!r}: range {self.low!r}..{self.high!r} must be finite")
        if not self.high > self.low:
            raise SamplingError(f"parameter {self.name!r}: range {self.low!r}..{self.high!r} is empty; "
                                "expected low < high")


def levels(name: str, low: float, high: float, count: int, *, integer: bool = False) -> Levels:
    """`count` evenly spaced levels from `low` to `high` (both included).

    Examples
    --------
    >>> levels("coulomb_n", 0, 12, 3)
    Levels(name='coulomb_n', values=(0.0, 6.0, 12.0))
    """
    if not (isinstance(count, int) and not isinstance(count, bool)) or count < 1:
        raise SamplingError(f"parameter {name!r}: count = {count!r} gives an empty range; expected an integer >= 1")
    if not (math.isfinite(low) and math.isfinite(high)):
        raise SamplingError(f"parameter {name!r}: range {low!r}..{high!r} must be finite")
    if count > 1 and not high > low:
        raise SamplingError(f"parameter {name!r}: range {low!r}..{high!r} with {count} levels is empty; "
                            "expected low < high (or count = 1)")
    if count == 1 and high != low:
        raise SamplingError(f"parameter {name!r}: one level between {low!r} and {high!r} is ambiguous; "
                            "give low = high or a count >= 2")
    vals = np.linspace(low, high, count)
    if integer:
        ints = [int(round(v)) for v in vals]
        if len(set(ints)) != len(ints):
            raise SamplingError(f"parameter {name!r} is an integer: {count} levels from {low!r} to {high!r} "
                                f"repeat values ({ints}); expected at most {int(high - low) + 1} levels")
        return Levels(name, tuple(ints))
    return Levels(name, tuple(float(v) for v in vals))


def _check_names(dims: Sequence) -> None:
    names = [d.name for d in dims]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise SamplingError(f"parameter(s) {dup} are swept twice; expected each name once")


def grid(dims: Sequence[Levels]) -> list[dict]:
    """Every combination of the levels (the last parameter varies fastest); [{}] for no parameters.

    Examples
    --------
    >>> grid([levels("a", 0, 1, 2), levels("b", 0, 2, 3)])[:2]
    [{'a': 0.0, 'b': 0.0}, {'a': 0.0, 'b': 1.0}]
    """
    _check_names(dims)
    for d in dims:
        if not isinstance(d, Levels):
            raise SamplingError(f"parameter {d.name!r} is a continuous range; a grid needs levels "
                                "(LOW:HIGH:COUNT or a list of values)")
    names = [d.name for d in dims]
    return [dict(zip(names, combo)) for combo in itertools.product(*(d.values for d in dims))]


def latin_hypercube(dims: Sequence[Levels | Interval], n: int, *, seed: int) -> list[dict]:
    """`n` Latin hypercube samples of the parameters, reproducible from `seed` alone.

    Uses :class:`scipy.stats.qmc.LatinHypercube` (scrambled: a random point
    inside each stratum) driven by ``numpy.random.default_rng(seed)``.
    """
    _check_names(dims)
    if not (isinstance(n, int) and not isinstance(n, bool)) or n < 1:
        raise SamplingError(f"samples = {n!r}: expected an integer >= 1")
    if not (isinstance(seed, int) and not isinstance(seed, bool)) or seed < 0:
        raise SamplingError(f"seed = {seed!r}: expected an integer >= 0")
    if not dims:
        raise SamplingError("Latin hypercube sampling needs at least one swept parameter")
    rng = np.random.default_rng(seed)
    try:
        engine = qmc.LatinHypercube(d=len(dims), rng=rng)
    except TypeError:  # scipy < 1.15 names the generator `seed`
        engine = qmc.LatinHypercube(d=len(dims), seed=rng)
    u = engine.random(n)
    out = [dict() for _ in range(n)]
    for j, d in enumerate(dims):
        col = u[:, j]
        if isinstance(d, Levels):
            idx = np.minimum((col * len(d.values)).astype(int), len(d.values) - 1)
            vals = [d.values[i] for i in idx]
        elif d.integer:
            lo, hi = math.ceil(d.low), math.floor(d.high)
            if hi < lo:
                raise SamplingError(f"parameter {d.name!r} is an integer and {d.low!r}..{d.high!r} holds none")
            vals = [int(min(lo + math.floor(x * (hi - lo + 1)), hi)) for x in col]
        else:
            vals = [float(d.low + x * (d.high - d.low)) for x in col]
        for row, v in zip(out, vals):
            row[d.name] = v
    return out


def canonical(obj: Any) -> str:
    """Canonical JSON text: sorted keys, no spaces, exact floats, numpy scalars as Python numbers."""

    def plain(x):
        if isinstance(x, Mapping):
            return {str(k): plain(v) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [plain(v) for v in x]
        if isinstance(x, np.generic):
            return x.item()
        if isinstance(x, float) and not math.isfinite(x):
            raise SamplingError(f"cannot name a case holding the non-finite value {x!r}")
        return x

    return json.dumps(plain(obj), sort_keys=True, separators=(",", ":"), allow_nan=False)


def case_id(values: Mapping, settings: Mapping) -> str:
    """Stable 16-hex-digit id of a case from its parameter values and settings."""
    text = canonical({"values": values, "settings": settings})
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]
