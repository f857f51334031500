"""Run a sweep into a folder: resume what is there, stream rows as cases finish, write the outputs.

Order of events in :func:`run_sweep`:

1. the cases are drawn (bad input is refused here: nothing has run);
2. the output folder is checked, the Dask scheduler (``scheduler=``) is
   reached and asked for a worker: a scheduler that cannot be reached ends the
   sweep with :class:`~ffc.sweep.spec.SweepError` before any case runs;
3. the folder's results are read: finished cases are skipped (``retry_failed``
   runs the failed ones again);
4. the remaining cases run (this process, a local pool, or the cluster) and
   each row is appended to ``cases.jsonl`` as it arrives;
5. when every case has a row: ``results.csv`` (and ``results.parquet`` with
   pyarrow), the figures and ``report.md``, all together (staged, whole or
   nothing). An interrupted sweep writes none of them; rerun it to resume.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

from ..outdir import StagedOutput, check_writable
from . import summary
from .execute import connect, default_workers, run_dask, run_pool, run_serial
from .spec import Case, SweepError, SweepSpec
from .store import ResultStore
from .table import have_parquet, table_columns, write_csv, write_parquet

__all__ = ["SweepRun", "run_sweep", "write_outputs"]


@dataclass(frozen=True)
class SweepRun:
    """What :func:`run_sweep` did."""

    folder: Path
    cases: int
    skipped: int            # finished before this run
    ran: int                # finished in this run
    rows: list              # every case's row, in case order
    outputs: list           # files written at the end (relative to folder)
    dropped_lines: int      # unreadable lines found in cases.jsonl (a crash mid-write)


def _describe_row(row: dict) -> str:
    o = row["outcome"]
    if o == "settled":
        what = f"settled {row['settle_s'] * 1e3:.3f} ms"
    elif o == "failed":
        what = f"failed: {row['error_type']}: {' | '.join(row['error'].splitlines())[:200]}"
    else:
        what = o
    vals = " ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in row["values"].items())
    return f"case {row['index']} [{row['case_id'][:8]}] {what} after {row['trials']} trial(s)  {vals}"


def run_sweep(spec: SweepSpec, out: str | Path, *, workers: int | None = None, scheduler: str | None = None,
              client=None, connect_timeout: float = 10.0, retry_failed: bool = False,
              heatmap: Sequence[str] | None = None, progress: Callable[[str], None] = lambda _m: None,
              on_row: Callable[[dict], None] | None = None) -> SweepRun:
    """Run (or resume) `spec` into folder `out`.

    Parameters
    ----------
    workers : int, optional
        Local processes (default: the cores available; 1 runs the cases in this process).
    scheduler : str, optional
        Address of a Dask scheduler (``tcp://host:8786``); the cases run there.
    client : distributed.Client, optional
        An existing client instead of `scheduler` (not closed here).
    retry_failed : bool
        Run again the cases recorded as failed.
    heatmap : (str, str), optional
        The two swept parameters of the heat map (default: the first two numeric ones).
    on_row : callable, optional
        Called with each new row after it is on disk.
    """
    cases = spec.cases()
    names = spec.swept
    if heatmap is not None:
        heatmap = tuple(heatmap)
        bad = [h for h in heatmap if h not in names]
        if len(heatmap) != 2 or bad:
            raise SweepError(f"heat map axes {list(heatmap)}: expected two swept parameters of {list(names)}")
    check_writable(out)
    own = None
    if scheduler is not None and client is None:
        client = own = connect(scheduler, timeout=connect_timeout)
        progress(f"connected to the Dask scheduler at {scheduler} "
                 f"({len(client.scheduler_info().get('workers', {}))} workers)")
    try:
        with ResultStore(out, cases, spec.describe()) as store:
            done = {cid for cid, r in store.rows.items() if not (retry_failed and r["outcome"] == "failed")}
            todo = [c for c in cases if c.case_id not in done]
            skipped = len(cases) - len(todo)
            if store.dropped:
                progress(f"dropped {store.dropped} unreadable line(s) of {store.path.name} (cut short by a crash)")
            progress(f"{len(cases)} cases: {skipped} already finished in {out}, {len(todo)} to run")
            count = [0]

            def accept(row: dict) -> None:
                if store.add(row, replace=retry_failed):
                    count[0] += 1
                    progress(f"{skipped + count[0]}/{len(cases)} {_describe_row(row)}")
                    if on_row is not None:
                        on_row(row)

            if todo:
                assets = _assets(spec, remote=client is not None)
                if client is not None:
                    run_dask(todo, client=client, on_row=accept, assets=assets)
                else:
                    n = default_workers() if workers is None else workers
                    if n == 1:
                        run_serial(todo, on_row=accept, assets=assets)
                    else:
                        run_pool(todo, workers=n, on_row=accept, assets=assets)
            rows = [store.rows[c.case_id] for c in cases]
            dropped = store.dropped
    finally:
        if own is not None:
            own.close()
    outputs = write_outputs(out, spec, cases, rows, heatmap=heatmap)
    return SweepRun(Path(out), len(cases), skipped, count[0], rows, outputs, dropped)


def _assets(spec: SweepSpec, *, remote: bool) -> dict | None:
    if spec.fmu is None:
        return None
    from .fmuplant import fmu_assets  # fmpy only for FMU sweeps

    return fmu_assets(spec.fmu, as_bytes=remote)


def write_outputs(out: str | Path, spec: SweepSpec, cases: Sequence[Case], rows: Sequence[dict], *,
                  heatmap: Sequence[str] | None = None) -> list[str]:
    """The table, the figures and report.md of a finished sweep (staged: whole or nothing)."""
    n_trials = spec.settings["iterations"] + 1
    cols = table_columns(rows, spec.swept, n_trials)
    stats = summary.statistics(rows, n_trials)
    axes = summary.pick_heatmap_axes(spec.dims, heatmap)
    describe = spec.describe()
    with StagedOutput(out) as stage:
        written = [write_csv(stage.file("results.csv"), cols)]
        if have_parquet():
            written.append(write_parquet(stage.file("results.parquet"), cols))
        figs = summary.figures(stage.file, rows, stats, epsilon_m=spec.settings["epsilon_m"],
                               dt=1.0 / spec.settings["sample_rate_hz"], axes=axes,
                               grid_sampling=spec.sampling == "grid")
        rel = [str(p.relative_to(stage.path)) for p in figs]
        report = stage.file("report.md")
        report.write_text(summary.render_report(stats, rows, describe, rel), encoding="utf-8")
        written += figs + [report]
        names = [str(p.relative_to(stage.path)) for p in written]
    return names
