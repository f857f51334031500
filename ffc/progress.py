"""Progress lines on stderr with the elapsed time, for anything that takes seconds."""

from __future__ import annotations

import sys
import time

__all__ = ["Progress"]


class Progress:
    """Print ``[  1.2 s] message`` lines to stderr (silent when ``quiet``)."""

    def __init__(self, *, quiet: bool = False, stream=None):
        self.t0 = time.perf_counter()
        self.quiet = quiet
        self.stream = stream or sys.stderr

    @property
    def elapsed(self) -> float:
        return time.perf_counter() - self.t0

    def __call__(self, message: str) -> None:
        if not self.quiet:
            print(f"[{self.elapsed:6.1f} s] {message}", file=self.stream, flush=True)
