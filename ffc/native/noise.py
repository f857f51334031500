"""The native FMU's measurement noise, in Python (the C is ``fmu_noise`` in stage_fmi2.c).

ffcore draws the noise of trial t from ``numpy.random.default_rng([noise_seed, t])``
(PCG64 and numpy's ziggurat normal). Reproducing that in C is possible but
large; the native FMU uses a small counter-based generator instead, written
out here so that anyone can reproduce its draws:

* key = mix(mix(seed * G + 1) xor mix(trial * G + 2)), G = 0x9E3779B97F4A7C15,
  mix = the SplitMix64 finalizer (Steele, Lea and Flood, "Fast splittable
  pseudorandom number generators", OOPSLA 2014), all arithmetic mod 2^64;
* sample k (the k-th communication point, k = 0 at initialization) takes the
  SplitMix64 outputs r1 = mix(key + (2k+1) G) and r2 = mix(key + (2k+2) G),
  u1 = ((r1 >> 11) + 1) 2^-53 in (0, 1], u2 = (r2 >> 11) 2^-53 in [0, 1);
* the standard normal is sqrt(-2 ln u1) cos(2 pi u2) (Box-Muller).

So the noise is deterministic in (noise_seed, trial, k), has the same
distribution as ffcore's, and is **not** the same sequence of numbers.
Quantization and the noiseless output match ffcore exactly.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["native_noise", "native_measure"]

_MASK = (1 << 64) - 1
_GOLDEN = 0x9E3779B97F4A7C15


def _mix64(z: int) -> int:
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK
    return z ^ (z >> 31)


def native_noise(seed: int, trial: int, count: int) -> np.ndarray:
    """Standard normal draws 0 .. count-1 of the native FMU for (`seed`, `trial`)."""
    key = _mix64(_mix64((seed * _GOLDEN + 1) & _MASK) ^ _mix64((trial * _GOLDEN + 2) & _MASK))
    out = np.empty(count)
    for k in range(count):
        r1 = _mix64((key + (2 * k + 1) * _GOLDEN) & _MASK)
        r2 = _mix64((key + (2 * k + 2) * _GOLDEN) & _MASK)
        u1 = ((r1 >> 11) + 1.0) * (1.0 / 9007199254740992.0)
        u2 = (r2 >> 11) * (1.0 / 9007199254740992.0)
        out[k] = math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)
    return out


def native_measure(y: np.ndarray, *, noise_std_m: float, quantization_m: float, noise_seed: int,
                   trial: int = 0) -> np.ndarray:
    """The native FMU's encoder reading of true positions `y` [m]: noise, then quantization.

    Quantization as :meth:`ffcore.plant.PhysicalPlant.measure` (round half to even).
    """
    out = np.array(y, dtype=float, copy=True)
    if noise_std_m > 0:
        out = out + noise_std_m * native_noise(noise_seed, trial, out.size)
    if quantization_m > 0:
        out = quantization_m * np.round(out / quantization_m)
    return out
