"""``ffc reproduce`` end to end, and its figures alone (issue 17 item 4: at most 10 s, figures at most 5 s).

Measured in one run on the machine as it is (the load average is printed beside every time):

1. ``ffc reproduce --out DIR`` in fresh processes, with the compiled plant engine and with its
   pure-Python twin (``FFCORE_ENGINE=c`` / ``python``): wall time, CPU time of the process and its
   children (the forked LP worker and figure workers), and the phases read off its progress lines
   (Section II, the LP optimum, Section III and the learning comparison, the figures);
2. the report's figures alone, from a study computed once in this process: :func:`ffc.plots.render` on
   one core and on every core (forked workers), best of ``--repeat``.

Prints a Markdown report and writes it as the ``reproduce`` section of docs/benchmarks.md. Run from
the repository root (the engine is compiled before the timings, as a user's first run does):

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_reproduce.py [--repeat N] [--no-python]
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))

from _docs import machine, update_section  # noqa: E402

#: the phase from the command's start to its first progress line (ffc.commands.reproduce's Progress counts from there)
START = "imports (the spec rate's LPs and the band bounds meanwhile on the other core)"
#: progress line -> phase it starts
PHASES = ((None, START),
          ("beyond the paper: minimum settling", "spec rate's LP command verified (the reference LP and the 2nd "
                                                 "rate's queued there, the carry-over on the other worker)"),
          ("section II: designing", "Section II (both a_max)"),
          ("section III:", "Section III, adaptation"),
          ("learning toward the optimum", "learning comparison"),
          ("drawing figures", "last figures (the rest drawn meanwhile on the other core)"),
          ("wrote ", None))


def children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def reproduce(engine: str, out: Path) -> dict:
    """One fresh ``ffc reproduce``: wall, CPU (process tree), the phases' wall times, the load before."""
    env = {**os.environ, "FFCORE_ENGINE": engine}
    load = os.getloadavg()[0]
    c0, t0 = children_cpu(), time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "ffc", "reproduce", "--out", str(out)], env=env, capture_output=True,
                       text=True)
    wall, cpu = time.perf_counter() - t0, children_cpu() - c0
    if r.returncode != 0:
        raise RuntimeError(f"ffc reproduce failed ({r.returncode}):\n{r.stderr[-2000:]}")
    stamps = [(0.0, START)]
    for line in r.stderr.splitlines():
        m = re.match(r"\[\s*([\d.]+) s\] (.*)", line)
        if m:
            for key, phase in PHASES:
                if key is not None and m.group(2).startswith(key) and not any(p == phase for _, p in stamps):
                    stamps.append((float(m.group(1)), phase))
    phases = {p: stamps[i + 1][0] - t for i, (t, p) in enumerate(stamps[:-1]) if p is not None}
    return {"wall": wall, "cpu": cpu, "phases": phases, "load": load}


def figures(repeat: int) -> tuple[list[tuple], int]:
    """(workers, best wall, CPU of that run incl. workers) rows of drawing every figure; the figure count."""
    from ffc.common import load_discrete
    from ffc.outdir import StagedOutput
    from ffc.parallel import cores
    from ffc.plots import render
    from ffc.reproduce import compute, figures as figs
    from ffcore.plant import HARDWARE_LIKE
    from ffcore.spec import Spec

    spec = Spec()
    data, cont, dmodel = load_discrete(None, spec.sample_rate_hz)
    study = compute(spec, data, cont, dmodel, HARDWARE_LIKE, iterations=10, progress=lambda _m: None)
    rows, n = [], 0
    for workers in sorted({1, cores()}):
        best = (float("inf"), float("nan"), float("nan"))
        for _ in range(repeat):
            with tempfile.TemporaryDirectory(prefix="ffc-bench-figs-") as tmp, StagedOutput(tmp) as stage:
                jobs = figs.jobs(study.s2, study.optimal, study.runs, spec, study.comparison, stage,
                                 carried=study.carried)
                n = len(jobs)
                load = os.getloadavg()[0]
                c0, k0, t0 = time.process_time(), children_cpu(), time.perf_counter()
                render(jobs, workers=workers, first=[n - 1])
                wall = time.perf_counter() - t0
                cpu = time.process_time() - c0 + children_cpu() - k0
            if wall < best[0]:
                best = (wall, cpu, load)
        rows.append((workers, *best))
        print(f"  figures on {workers} worker(s): {best[0]:.2f} s wall, {best[1]:.2f} s CPU (load {best[2]:.2f})")
    return rows, n


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2, help="runs of each measurement; the best is reported")
    ap.add_argument("--no-python", action="store_true", help="leave out the pure-Python plant's run")
    args = ap.parse_args(argv)
    load0 = os.getloadavg()
    runs = []
    with tempfile.TemporaryDirectory(prefix="ffc-bench-reproduce-") as tmp:
        reproduce("c", Path(tmp) / "warm")   # compiles the engine into the cache, loads the files once
        for engine in ("c",) if args.no_python else ("c", "python"):
            best = None
            for i in range(args.repeat if engine == "c" else 1):
                r = reproduce(engine, Path(tmp) / f"{engine}{i}")
                print(f"  ffc reproduce, engine {engine}: {r['wall']:.1f} s wall, {r['cpu']:.1f} s CPU "
                      f"(load {r['load']:.2f})")
                best = r if best is None or r["wall"] < best["wall"] else best
            runs.append((engine, best))
    print("figures alone:")
    frows, n = figures(args.repeat)
    load1 = os.getloadavg()

    md = ["## `ffc reproduce` and its figures (`benchmarks/bench_reproduce.py`)", "",
          f"Machine: {machine()}. Load average {load0[0]:.2f} at the start, {load1[0]:.2f} at the end (the machine "
          "is shared by several engineers; each time below has the 1-minute load average at its start beside it: "
          "wall times are upper bounds, CPU times steadier). Best of "
          f"{args.repeat} runs of the compiled plant; the engine compiled before the timings.", "",
          "| `ffc reproduce --out DIR` | wall [s] | CPU [s] (with its workers) | load | " +
          " | ".join(p for _, p in PHASES if p) + " |",
          "|---|---|---|---|" + "---|" * sum(1 for _, p in PHASES if p)]
    for engine, r in runs:
        label = {"c": "compiled plant (default)", "python": "pure-Python plant (FFCORE_ENGINE=python)"}[engine]
        md.append(f"| {label} | {r['wall']:.1f} | {r['cpu']:.1f} | {r['load']:.2f} | "
                  + " | ".join(f"{r['phases'].get(p, float('nan')):.1f}" for _, p in PHASES if p) + " |")
    md += ["", f"The {n} figures alone (`ffc.plots.render`, from a study computed once):", "",
           "| workers | wall [s] | CPU [s] | load |", "|---|---|---|---|"]
    md += [f"| {w} | {wall:.2f} | {cpu:.2f} | {load:.2f} |" for w, wall, cpu, load in frows]
    c = dict(runs)["c"]
    md += ["", f"Targets (issue 17): `ffc reproduce` at most 10 s on these 2 cores -- {c['wall']:.1f} s wall here, "
               f"{c['cpu']:.1f} s CPU, so at least {c['cpu'] / 2:.1f} s on 2 idle cores; figures at most 5 s -- "
               f"{min(w for _, w, _, _ in frows):.2f} s wall, {min(cpu for _, _, cpu, _ in frows):.2f} s CPU."]
    text = "\n".join(md)
    print("\n" + text)
    print(f"\nwrote {update_section('reproduce', text)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
