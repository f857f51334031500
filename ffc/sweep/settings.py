"""The case settings of a sweep: one table for the sweep file, the flags, the types, defaults and checks.

The move and trial settings are the quantities of :mod:`ffcore.spec` (same
flags, placeholders and help as every other command). Light: no numpy, so
``ffc sweep --help`` builds its parser from it at once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

from ffcore import designs
from ffcore.errors import FFCoreError
from ffcore.spec import (
    FINAL_VALUE_MODES,
    ILC_ITERATIONS,
    LIMIT_MODES,
    LIMITS,
    MOVE_PROFILES,
    OPTIONS,
    SPEC_BY_NAME,
    TRIAL_BY_NAME,
    Quantity,
)

__all__ = ["SweepError", "Setting", "SETTINGS", "SETTING_NAMES", "SETTING_BY_NAME"]


class SweepError(FFCoreError, ValueError):
    """A sweep cannot be set up as asked (unknown parameter, empty range, unreachable scheduler...)."""


@dataclass(frozen=True)
class Setting:
    """One case setting: its sweep-file key, command-line flag, type, default and check."""

    name: str
    kind: type
    default: Any
    flag: str
    help: str
    sweepable: bool = True
    choices: tuple | Callable[[], tuple] = ()   # or a function giving them (the design registry)
    minimum: float | None = 0.0        # values must be > minimum (None: no bound)
    allow_equal: bool = False          # ... or equal to it
    metavar: str | None = None         # command-line placeholder (default: the name in capitals)

    def allowed(self) -> tuple:
        """The valid values of a choice setting (empty: any value of its type)."""
        return tuple(self.choices() if callable(self.choices) else self.choices)

    def check(self, value: Any) -> Any:
        """The value converted to this setting's type, or :class:`SweepError`."""
        try:
            if self.kind is int:
                if isinstance(value, bool) or (isinstance(value, float) and not value.is_integer()):
                    raise ValueError
                v = int(value)
            elif self.kind is float:
                if isinstance(value, bool):
                    raise ValueError
                v = float(value)
            else:
                v = str(value)
        except (TypeError, ValueError):
            what = {int: "an integer", float: "a number"}.get(self.kind, "a string")
            raise SweepError(f"setting {self.name} = {value!r} is not {what}") from None
        allowed = self.allowed()
        if allowed and v not in allowed:
            raise SweepError(f"setting {self.name} = {v!r} is unknown; expected one of {list(allowed)}")
        if self.kind in (int, float):
            if not math.isfinite(v):
                raise SweepError(f"setting {self.name} = {v!r} must be finite")
            if self.minimum is not None:
                ok = v >= self.minimum if self.allow_equal else v > self.minimum
                if not ok:
                    rel = ">=" if self.allow_equal else ">"
                    raise SweepError(f"setting {self.name} = {v!r} is invalid; expected {rel} {self.minimum:g}")
        return v


def _quantity(q: Quantity, **kw) -> Setting:
    return Setting(q.name, float, q.default, q.flag, q.help, metavar=q.metavar, **kw)


def _designs() -> tuple[str, ...]:
    return (*designs.names(), "zero")


#: the case settings (SI units): sweep-file key, flag, type, default
SETTINGS = (
    Setting("design", str, "aci", "--design", "initial command: a feedforward design or zero (default aci)",
            choices=_designs),
    Setting("reference", str, "auto", "--reference", OPTIONS["--reference"].help, choices=("auto", "model", "shifted")),
    Setting("profile", str, "trapezoid", "--profile", OPTIONS["--profile"].help, choices=MOVE_PROFILES),
    _quantity(TRIAL_BY_NAME["j_max_m_s3"]),
    _quantity(SPEC_BY_NAME["length_m"], minimum=None),
    _quantity(SPEC_BY_NAME["epsilon_m"]),
    _quantity(SPEC_BY_NAME["v_max_m_s"]),
    _quantity(SPEC_BY_NAME["a_max_m_s2"]),
    _quantity(SPEC_BY_NAME["sample_rate_hz"]),
    Setting("iterations", int, ILC_ITERATIONS, "--iterations", OPTIONS["--iterations"].help,
            sweepable=False, allow_equal=True, metavar=OPTIONS["--iterations"].metavar),
    # 0 in a sweep file (and on the command line) stands for the default step
    Setting("alpha", float, 0.0, "--alpha", OPTIONS["--alpha"].help, allow_equal=True,
            metavar=OPTIONS["--alpha"].metavar),
    _quantity(TRIAL_BY_NAME["tail_s"]),
    _quantity(TRIAL_BY_NAME["hold_after_rest_s"]),
    # 0 in a sweep file (and on the command line) stands for no limit
    *(Setting(q.name, float, 0.0, q.flag, q.help, allow_equal=True, metavar=q.metavar) for q in LIMITS),
    Setting("limits", str, "refuse", "--limits", OPTIONS["--limits"].help, choices=LIMIT_MODES),
    Setting("final_value", str, "record", "--final-value", OPTIONS["--final-value"].help, choices=FINAL_VALUE_MODES),
)
SETTING_NAMES = tuple(s.name for s in SETTINGS)
SETTING_BY_NAME = {s.name: s for s in SETTINGS}
