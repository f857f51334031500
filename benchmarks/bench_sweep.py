"""Sweep throughput: cases per second against the number of workers, and the cost of a cluster task.

Population: the built-in stage (hardware-like defaults), a grid over Coulomb
friction and the 6.9 kHz mode's shift, the aci design, the paper's move and
trial length (10 ms after the move), 3 learning trials after the feedforward
one (4 trials per case). Measured, each into a fresh folder (nothing resumed):

* ``serial``: ``--workers 1`` (the cases in this process);
* ``pool N``: the local process pool with N workers (start included);
* ``dask N``: a ``dask.distributed.LocalCluster`` of N single-threaded worker
  processes, cluster start excluded; the first sweep on new workers (cold:
  they import ffcore) and a second one (warm);
* the cluster's own cost per task: round trips of a task that does nothing,
  submitted the way the sweep submits cases.

Run from the repository root (the machine should be otherwise idle):

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=. python benchmarks/bench_sweep.py

It prints a Markdown report and writes it as its section of docs/benchmarks.md
(``--quick`` for a smaller population).
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from _docs import machine, update_section  # noqa: E402
from ffc.sweep import Overrides, execute, load_spec, run_sweep  # noqa: E402



def _noop(x):
    return x


def population(quick: bool):
    counts = ("3", "2") if quick else ("4", "4")
    return load_spec(None, Overrides(params=[f"coulomb_n=0:12:{counts[0]}", f"mode_frequency_shift=-0.02:0.02:{counts[1]}"],
                                     settings={"iterations": 3}))


def timed(spec, **kw) -> tuple[float, list]:
    out = Path(tempfile.mkdtemp(prefix="ffc-bench-sweep-"))
    try:
        t0 = time.perf_counter()
        res = run_sweep(spec, out, **kw)
        wall = time.perf_counter() - t0
        return wall, res.rows
    finally:
        shutil.rmtree(out, ignore_errors=True)


def main() -> str:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    spec = population(args.quick)
    n = len(spec.cases())
    load0 = os.getloadavg()[0]
    rows_md = []
    cpu_per_case = []

    def record(label, wall, rows, workers):
        busy = sum(r["run"]["elapsed_s"] for r in rows)
        cpu = sum(r["run"]["cpu_s"] for r in rows)
        per_case = busy / len(rows)
        # wall time not spent computing cases, per case, with `workers` computing in parallel
        overhead = (wall - busy / workers) / len(rows)
        cpu_per_case.append(cpu / len(rows))
        rows_md.append(f"| {label} | {workers} | {n} | {wall:.2f} | {n / wall:.2f} | {per_case * 1e3:.0f} | "
                       f"{cpu / len(rows) * 1e3:.0f} | {cpu / busy:.2f} | {overhead * 1e3:.0f} | "
                       f"{workers * len(rows) / cpu:.2f} |")
        print(rows_md[-1], flush=True)
        return n / wall

    print(f"{n} cases", flush=True)
    rates = {}
    rates["serial"] = record("serial (in-process)", *timed(spec, workers=1), 1)
    for w in (1, 2):
        # run_sweep runs workers=1 in-process; call the pool directly for a one-process pool
        if w == 1:
            rows = []
            t0 = time.perf_counter()
            execute.run_pool(spec.cases(), workers=1, on_row=rows.append)
            rates["pool 1"] = record("local pool (cases only, no files)", time.perf_counter() - t0, rows, 1)
        else:
            rates["pool 2"] = record("local pool", *timed(spec, workers=2), 2)

    task_ms = None
    try:
        import distributed
    except ImportError:
        distributed = None
    if distributed is not None:
        with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None,
                                      silence_logs=40) as cluster, \
                distributed.Client(cluster, set_as_default=False) as client:
            rates["dask cold"] = record("dask LocalCluster, cold workers", *timed(spec, client=client), 2)
            rates["dask warm"] = record("dask LocalCluster, warm workers", *timed(spec, client=client), 2)
            m = 400
            client.gather([client.submit(_noop, i, pure=False) for i in range(20)])  # warm
            t0 = time.perf_counter()
            with client.as_current():
                for f in distributed.as_completed([client.submit(_noop, i, key=f"noop-{i}", pure=False)
                                                   for i in range(m)]):
                    f.result()
            task_ms = (time.perf_counter() - t0) / m * 1e3

    text = [
        "## Robustness sweeps: cases per second against workers (`benchmarks/bench_sweep.py`)",
        "",
        f"Machine: {machine()}. Load average before the run: {load0:.2f} (the 2 cores are shared, so "
        "absolute numbers move with what else runs).",
        "",
        f"Population: {n} cases, built-in stage (hardware-like), grid over coulomb_n x mode_frequency_shift, "
        "aci design, 500 um trapezoid at 300 g, 10 ms after the move, 4 trials per case (feedforward + 3 "
        "learning). Each sweep into a fresh folder, rows fsync'd as they finish, table, figures and "
        "report included.",
        "",
        "| executor | workers | cases | wall [s] | cases/s | wall per case in its worker [ms] | CPU per case [ms] "
        "| core share | overhead per case [ms] | cases/s with a free core per worker |",
        "|---|---|---|---|---|---|---|---|---|---|",
        *rows_md,
        "",
        "wall per case: the mean wall time of a case inside its worker; CPU per case: its CPU time there; "
        "core share: CPU / wall inside the workers (1.0 = each worker had a core to itself; less = the "
        "cores were shared with other work on the machine); overhead per case: (wall - total worker wall / "
        "workers) / cases, everything that is not computing a case (process start and imports, task "
        "dispatch, writing rows, the final table and figures); cases/s with a free core per worker: "
        "workers / CPU per case, the rate this executor reaches when nothing else runs (an upper bound: "
        "overhead not included).",
        "",
    ]
    if task_ms is not None:
        text += [f"Dask's own cost per task, measured with {400} tasks that do nothing (submit, run, result "
                 f"back to the client, one at a time through `as_completed`): {task_ms:.2f} ms per task on this "
                 "LocalCluster of 2 workers.", ""]
    speed = rates.get("pool 2", np.nan) / rates["serial"]
    cpu_case = float(np.median(cpu_per_case))
    text += [
        f"Two local workers give {speed:.2f}x the serial rate here (the ideal is 2x on 2 free cores). Read it "
        "with the core share column: when the machine's cores are shared with other work, each worker gets "
        "a fraction of a core and the speed-up shrinks with it; the CPU per case stays put.",
        "",
        "Past one machine: cases are independent tasks, so the rate grows with the number of worker cores "
        "until something central saturates: the scheduler (the distributed documentation quotes about 1 ms of "
        "overhead per task; measured above on these shared cores, with the client and the scheduler in one "
        "process: " + (f"{task_ms:.1f} ms" if task_ms is not None else "not measured, no dask") + ") and the "
        "client, which appends and fsyncs one row per case. With cases of "
        f"{cpu_case * 1e3:.0f} ms of CPU, one scheduler and client keep about "
        + (f"{cpu_case / (task_ms / 1e3):.0f}" if task_ms else "several hundred")
        + " worker cores busy at the cost measured here (CPU per case / cost per task), several hundred at "
        "1 ms per task; longer cases (longer trials, more iterations, FMU co-simulation at about 15 us per "
        "step) push that further. The FMUs of a vendor-FMU sweep are scattered once to every worker, not per "
        "task. Start the workers with `OPENBLAS_NUM_THREADS=1` and one thread per process "
        "(`dask worker ADDRESS --nthreads 1 --nworkers N`), with the same ffcore, numpy and scipy as the "
        "client: identical tables need identical libraries.",
    ]
    report = "\n".join(text) + "\n"
    print(f"wrote {update_section('sweep', report)}")
    print(report)
    return report


if __name__ == "__main__":
    main()
