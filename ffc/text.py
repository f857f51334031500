"""How ffc writes times and trial numbers for people: milliseconds, "not settled", "never".

Inside, times are seconds (SI); reports, tables and progress lines show
milliseconds through :func:`ms`, so every one of them says the same.
"""

from __future__ import annotations

__all__ = ["ms", "trial"]


def ms(t_s: float | None, *, digits: int = 3, unit: bool = True, none: str = "not settled") -> str:
    """A time [s] in milliseconds, or `none` for None (a settling time that does not exist).

    >>> ms(0.00087), ms(None), ms(0.00087, digits=2, unit=False, none="-")
    ('0.870 ms', 'not settled', '0.87')
    """
    if t_s is None:
        return none
    text = f"{t_s * 1e3:.{digits}f}"
    return f"{text} ms" if unit else text


def trial(k: int | None) -> str:
    """A trial number, or "never" for None (a goal no trial reached).

    >>> trial(2), trial(None)
    ('2', 'never')
    """
    return "never" if k is None else str(k)
