"""SI units used in ffcore's FMU variables, as FMI 2.0 base-unit exponents; standard gravity.

>>> BASE_UNITS["m/s2"], 300 * STANDARD_GRAVITY
({'m': 1, 's': -2}, 2941.995)
"""

__all__ = ["BASE_UNITS", "STANDARD_GRAVITY"]

#: standard acceleration of gravity g_n [m/s^2] (the paper's limits are in g)
STANDARD_GRAVITY = 9.80665

#: unit name -> exponents of the SI base units (FMI 2.0 ``<BaseUnit>`` attributes)
BASE_UNITS = {
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "m/s3": {"m": 1, "s": -3},
    "s": {"s": 1},
    "Hz": {"s": -1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
    "1": {},
}
