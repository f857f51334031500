"""Where cases run: this process, a local process pool, or a Dask distributed cluster.

Every executor calls ``on_row(row)`` in the calling process as each case
finishes (in completion order); the caller streams rows to disk. Cases are
independent tasks; no executor decides anything a result depends on.

* :func:`run_serial`: one case after the other in this process (``--workers 1``).
* :func:`run_pool`: :class:`concurrent.futures.ProcessPoolExecutor` with the
  ``forkserver`` start method (``spawn`` where there is none): workers start
  from a clean single-threaded server that has imported the case code once,
  so a pool is cheap to start and safe beside threads (a Dask client, a GUI).
  A worker that dies (a vendor FMU that crashes the process) breaks the pool:
  each case that was running then runs again alone in a one-process pool, the
  one that kills its process there is recorded as failed (``WorkerDied``), and
  the rest of the sweep goes on in a new pool.
* :func:`run_dask`: an existing ``dask.distributed`` cluster. The FMUs of a
  vendor-FMU sweep are scattered once to every worker; each case is one task
  whose key is its case id; a worker lost mid-task has its task rescheduled by
  the scheduler, and a task that keeps killing workers comes back as
  ``KilledWorker`` and is recorded as failed. ``dask.distributed`` is imported
  here only, and only when a cluster is used: the local pool needs no Dask.
"""

from __future__ import annotations

import multiprocessing
import os
import tempfile
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Callable, Sequence

from .case import run_case
from .rows import CaseResult, failed_row, make_row
from .spec import Case, SweepError

__all__ = ["run_serial", "run_pool", "run_dask", "connect", "default_workers"]

OnRow = Callable[[dict], None]

def default_workers() -> int:
    """Cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


def run_serial(cases: Sequence[Case], *, on_row: OnRow, assets: dict | None = None) -> None:
    for case in cases:
        on_row(run_case(case, assets))


# ---------------------------------------------------------------------- local pool
def _context():
    methods = multiprocessing.get_all_start_methods()
    ctx = multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")
    if ctx.get_start_method() == "forkserver":
        ctx.set_forkserver_preload(["ffc.sweep.case"])
    return ctx


def _pool_task(case: Case, assets: dict | None, marks: str) -> dict:
    """run_case, leaving a mark while it runs: marks left after a crash name the cases that were running."""
    mark = Path(marks) / case.case_id
    mark.touch()
    try:
        return run_case(case, assets)
    finally:
        mark.unlink(missing_ok=True)


def run_pool(cases: Sequence[Case], *, workers: int, on_row: OnRow, assets: dict | None = None) -> None:
    """Run `cases` on `workers` local processes."""
    if workers < 1:
        raise SweepError(f"workers = {workers!r}: expected an integer >= 1")
    # one case per worker at a time: BLAS threads on top would oversubscribe the cores
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    pending = {c.case_id: c for c in cases}
    ctx = _context()
    with tempfile.TemporaryDirectory(prefix="ffc-sweep-running-") as marks:
        while pending:
            suspects = _pool_round(list(pending.values()), workers, on_row, assets, marks, ctx, pending)
            # a worker died: run each case that was running then alone; one that kills its worker alone is it
            for cid in suspects:
                case = pending.get(cid)
                if case is not None and _pool_round([case], 1, on_row, assets, marks, ctx, pending):
                    pending.pop(cid)
                    on_row(make_row(case, CaseResult(
                        outcome="failed", error_type="WorkerDied",
                        error="the worker process died while running this case (alone in its pool)"),
                        elapsed_s=0.0))


def _pool_round(cases, workers, on_row, assets, marks, ctx, pending) -> list[str]:
    """One pool; returns the ids of the cases that were running when a worker died ([] if none died)."""
    ex = ProcessPoolExecutor(max_workers=min(workers, len(cases)), mp_context=ctx)
    try:
        futures = {ex.submit(_pool_task, c, assets, marks): c for c in cases}
        todo = set(futures)
        while todo:
            done, todo = wait(todo, return_when=FIRST_COMPLETED)
            for fut in done:
                try:
                    row = fut.result()
                except BrokenProcessPool:
                    running = [p.name for p in Path(marks).iterdir()]
                    for p in Path(marks).iterdir():
                        p.unlink(missing_ok=True)
                    return running or [futures[fut].case_id]
                case = futures[fut]
                pending.pop(case.case_id, None)
                on_row(row)
        return []
    except BaseException:
        ex.shutdown(wait=True, cancel_futures=True)
        raise
    finally:
        ex.shutdown(wait=True, cancel_futures=True)


# ---------------------------------------------------------------------- Dask
def connect(address: str, *, timeout: float = 10.0):
    """A ``distributed.Client`` on the scheduler at `address` with at least one worker, or :class:`SweepError`."""
    try:
        from distributed import Client  # optional dependency: only for --scheduler
    except ImportError:
        raise SweepError("--scheduler needs dask.distributed; install it with: pip install 'ffcore[sweep]'") from None
    try:
        client = Client(address, timeout=timeout, set_as_default=False)
    except Exception as exc:  # OSError, TimeoutError, ValueError for a malformed address...
        raise SweepError(f"cannot reach the Dask scheduler at {address!r} within {timeout:g} s "
                         f"({type(exc).__name__}: {exc}); no case was run") from None
    try:
        client.wait_for_workers(1, timeout=timeout)
    except Exception:
        client.close()
        raise SweepError(f"the Dask scheduler at {address!r} has no worker after {timeout:g} s; start some with "
                         f"`dask worker {address}`; no case was run") from None
    return client


def run_dask(cases: Sequence[Case], *, client, on_row: OnRow, assets: dict | None = None) -> None:
    """Run `cases` as tasks of the cluster behind `client`."""
    from distributed import as_completed  # optional dependency: only for --scheduler

    with client.as_current():  # as_completed looks up the client; ours need not be the default one
        _run_dask(cases, client, on_row, assets, as_completed)


def _run_dask(cases, client, on_row, assets, as_completed) -> None:
    shipped = client.scatter(dict(assets), broadcast=True) if assets else {}
    futures = {}
    for c in cases:
        fut = client.submit(run_case, c, shipped, key=f"ffc-sweep-{c.case_id}", pure=False)
        futures[fut.key] = (fut, c)
    try:
        for fut in as_completed([f for f, _ in futures.values()]):
            case = futures[fut.key][1]
            try:
                row = fut.result()
            except Exception as exc:  # KilledWorker, a lost task: recorded, the sweep goes on
                row = failed_row(case, exc)
            on_row(row)
            fut.release()
    except BaseException:
        client.cancel([f for f, _ in futures.values()])
        raise
    finally:
        for f in shipped.values():
            f.release()
