"""How ffc writes times and trial numbers for people: milliseconds, "not settled", "never".

Inside, times are seconds (SI); reports, tables and progress lines show
milliseconds through :func:`ms`, so every one of them says the same.
"""

from __future__ import annotations

import re

# numpy's scalar reprs (numpy >= 2): np.float64(4e-06), np.int64(3), np.complex128(1+2j), np.str_('x')
_NUMPY_REPR = re.compile(r"\bnp\.(?:float|int|uint|complex|bool|str|bytes)\w*\(((?:[^()]|\([^()]*\))*)\)")

__all__ = ["ms", "trial", "preview", "plain"]


def ms(t_s: float | None, *, digits: int = 3, unit: bool = True, none: str = "not settled") -> str:
    """A time [s] in milliseconds, or `none` for None (a settling time that does not exist).

    >>> ms(0.00087), ms(None), ms(0.00087, digits=2, unit=False, none="-")
    ('0.870 ms', 'not settled', '0.87')
    """
    if t_s is None:
        return none
    text = f"{t_s * 1e3:.{digits}f}"
    return f"{text} ms" if unit else text


def preview(preview_s: float, *, digits: int = 0) -> str:
    """A design's preview [s] in microseconds; a negative one is a command that starts after y_des does.

    >>> preview(3e-5), preview(0.0), preview(-1e-5)
    ('30 us', '0 us', 'none (starts 10 us after y_des)')
    """
    us = preview_s * 1e6
    if us < 0:
        return f"none (starts {-us:.{digits}f} us after y_des)"
    return f"{abs(us):.{digits}f} us"


def trial(k: int | None) -> str:
    """A trial number, or "never" for None (a goal no trial reached).

    >>> trial(2), trial(None)
    ('2', 'never')
    """
    return "never" if k is None else str(k)


def plain(message: str) -> str:
    """A message for people: numpy scalar reprs written as plain numbers.

    The sources convert what they format; this is the command line's last guard.

    >>> plain("step np.float64(4e-06) s, pole np.complex128(-1+2j), n np.int64(3)")
    'step 4e-06 s, pole -1+2j, n 3'
    """
    return _NUMPY_REPR.sub(lambda m: m.group(1), message)
