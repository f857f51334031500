"""Work on the machine's other core: forked worker processes, or this process where fork is not available.

``ffc reproduce`` solves its second LP (the other sample rate) in a
:class:`Background` worker while this process goes on with the rest, and draws
its figures with :func:`ffc.plots.render`; both fork, so the workers inherit
the loaded modules and the data (nothing is pickled but the arguments and the
result), and both fall back to running in this process on one core or
without fork (the same results: only the order of the work changes).
"""

from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import Future, ProcessPoolExecutor
from typing import Callable

__all__ = ["cores", "can_fork", "Background"]


def cores() -> int:
    """Cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def can_fork() -> bool:
    return "fork" in multiprocessing.get_all_start_methods()


class Background:
    """``with Background() as bg: f = bg.submit(fn, *args); ...; f.result()``: `fn` runs in a forked worker.

    On one core, without fork, or with ``enabled=False``, `fn` runs at once in this process (its
    exceptions then surface from ``result()`` as they would from the worker).
    """

    def __init__(self, *, enabled: bool = True):
        self.enabled = enabled and cores() > 1 and can_fork()
        self._pool: ProcessPoolExecutor | None = None

    def __enter__(self) -> "Background":
        if self.enabled:
            self._pool = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("fork"))
        return self

    def submit(self, fn: Callable, *args, **kwargs) -> Future:
        if self._pool is not None:
            return self._pool.submit(fn, *args, **kwargs)
        done: Future = Future()
        try:
            done.set_result(fn(*args, **kwargs))
        except Exception as exc:  # delivered by result(), as a worker's would be
            done.set_exception(exc)
        return done

    def shutdown(self, *, kill: bool = False) -> None:
        """Cancel what has not started; wait for what has, or with `kill` stop the worker first.

        After it returns the worker is gone, so nothing writes files any more (``kill`` is for failures
        and interrupts: the caller then discards what the worker was making). The executor has no public
        way to stop a running task before Python 3.14 (``terminate_workers``); its process table is used.
        """
        if self._pool is None:
            return
        if kill:
            terminate = getattr(self._pool, "terminate_workers", None)
            if terminate is not None:
                terminate()
            else:
                for proc in list((getattr(self._pool, "_processes", None) or {}).values()):
                    proc.terminate()
        self._pool.shutdown(wait=True, cancel_futures=True)
        self._pool = None

    def __exit__(self, exc_type, exc, tb) -> bool:
        self.shutdown(kill=exc_type is not None)   # a failure discards the worker's task: stop it, do not wait
        return False
