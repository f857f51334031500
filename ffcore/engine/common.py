"""What both plant backends (compiled and pure Python) share: the clock and the failures.

The plant's clock is an integer count of quanta, ``substep_s / TICKS`` each (about
1 fs at the default sub-step): every split of time a caller makes is exact and
the step transitions repeat. Both backends refuse a step that would take the
clock past ``MAX_QUANTA`` (about 1.5 h of simulated time at the default sub-step),
so that the C engine's 64-bit counter never wraps, and report failures through
:func:`raise_for` with the same words.
"""

from __future__ import annotations

from ..errors import SimulationError

__all__ = ["TICKS", "MAX_QUANTA", "OK", "NONFINITE", "MEMORY", "RANGE", "OUTPUT", "raise_for", "check_range"]

#: quanta per friction sub-step (PLANT_TICKS in plant_engine.h)
TICKS = 1 << 30
#: the clock's range [quanta] (PLANT_MAX_QUANTA)
MAX_QUANTA = 1 << 62

#: return codes of the engine's functions (plant_engine.h); OUTPUT (a finite state, a non-finite output) comes
#: from a step only and is raised by its caller, who knows the command (ffcore.plant.PlantState.advance)
OK, NONFINITE, MEMORY, RANGE, OUTPUT = 0, 1, 2, 3, 4


def check_range(n: int, d: int, delay_ticks: int) -> int:
    """The code for a step of `d` quanta from `n`: RANGE past the clock's range, else OK."""
    if d < 1 or n > MAX_QUANTA - d or (delay_ticks > 0 and n > MAX_QUANTA - delay_ticks):
        return RANGE
    return OK


def raise_for(code: int, *, n: int, quantum: float) -> None:
    """Raise the error a failed step reports (nothing for OK); `n` is the clock after the step [quanta]."""
    if code == OK:
        return
    if code == NONFINITE:
        raise SimulationError(f"the plant state became non-finite at t = {n * quantum!r} s")
    if code == RANGE:
        raise SimulationError(f"the step would take the plant's clock past its range of {MAX_QUANTA * quantum!r} s "
                              f"(2^62 quanta of substep_s / 2^30) at t = {n * quantum!r} s; split the run into "
                              "shorter ones or lengthen substep_s")
    if code == MEMORY:
        raise MemoryError("out of memory for the plant's state or its input delay queue")
    raise SimulationError(f"the plant engine returned the unknown code {code!r}")
