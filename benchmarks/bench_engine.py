"""The plant engine (issue 17): the compiled C beside its pure-Python twin, and the commands users wait for.

Measured in one run (the machine is shared: its load average is printed beside the times):

1. the plant in process, per sample, friction on (``HARDWARE_LIKE``) and off (``LINEAR``), 100 kHz:
   a 1,000-sample trial on a fresh ``PhysicalPlant`` (its first call: transitions computed, state
   allocated; best of several fresh objects) and long records (1e5 and 1e6 samples; the pure-Python
   plant at 1e6 only with ``--full``, it takes minutes); the plant's construction;
2. one master step: ``PlantState.advance`` + ``outputs`` over 10 us;
3. commands in fresh processes, with ``FFCORE_ENGINE=c`` and ``=python``, and on the baseline
   revision (default ``main``, extracted with ``git archive``; ``--baseline none`` skips it): the
   README's 200-case Latin-hypercube sweep, ``ffc identify`` on the StagePlant FMU (each revision's
   own build), ``ffc reproduce``. Wall time and CPU time (the process and its children; for the
   sweep, plus the per-case CPU its workers record, since they are the forkserver's children).

Prints a Markdown report and writes it as the ``engine`` section of docs/benchmarks.md. Run from
the repository root:

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_engine.py [--quick] [--full] [--baseline REV|none]
"""

from __future__ import annotations

import argparse
import io
import json
import os
import resource
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))

import numpy as np  # noqa: E402

from _docs import machine, update_section  # noqa: E402

from ffcore import ContinuousModel, load_model  # noqa: E402
from ffcore.plant import HARDWARE_LIKE, LINEAR, PhysicalPlant  # noqa: E402

DT = 1e-5
SWEEP = ["sweep", "--sampling", "lhs", "--samples", "200", "--seed", "1", "--param", "coulomb_n=0:12",
         "--param", "dc_gain_error=-0.01:0.01", "--param", "noise_seed=0:100000", "--plant-param",
         "noise_std_m=5e-8", "--quiet"]
IDENTIFY = ["--order", "10", "--band", "100:15000", "--plant-param", "coulomb_n=0", "--quiet"]


def command(n: int) -> np.ndarray:
    """500 um moves back and forth every 2 ms (friction at every reversal), n samples."""
    k = np.arange(n)
    return np.where((k // 200) % 2 == 0, 500e-6, 0.0)


# ---------------------------------------------------------------------- in process
def clocks(fn, reps: int) -> tuple[float, float]:
    """(best wall time, best CPU time of this process) of `reps` calls of `fn` [s]; a shared machine
    stretches the first, seldom the second."""
    wall = cpu = np.inf
    for _ in range(reps):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall, cpu = min(wall, time.perf_counter() - t0), min(cpu, time.process_time() - c0)
    return wall, cpu


def plant_rows(full: bool, quick: bool) -> list[tuple]:
    """(params label, engine, what, N, wall [s], cpu [s]) rows."""
    cont = ContinuousModel.from_data(load_model())
    rows = []
    for label, params in (("friction", HARDWARE_LIKE), ("linear", LINEAR)):
        for engine in ("c", "python"):
            reps = 7 if engine == "c" else 2
            rows.append((label, engine, "construct a PhysicalPlant", 1,
                         *clocks(lambda: PhysicalPlant(cont, params, engine=engine), reps)))
            u = command(1000)
            fresh = [PhysicalPlant(cont, params, engine=engine) for _ in range(reps)]
            rows.append((label, engine, "1,000-sample trial, fresh plant", 1000,
                         *clocks(lambda: fresh.pop().simulate(u, DT), reps)))
            lengths = (100_000,) if quick else (100_000, 1_000_000)
            for n in lengths:
                if engine == "python" and (n > 100_000 and not full or label == "friction" and quick):
                    continue
                pl = PhysicalPlant(cont, params, engine=engine)
                un = command(n)
                rows.append((label, engine, f"{n:,}-sample record", n, *clocks(lambda: pl.simulate(un, DT), 1)))
            pl = PhysicalPlant(cont, params, engine=engine)
            steps = 20_000 if engine == "c" else 2_000
            us = command(steps)

            def stepping():
                st = pl.start()
                for x in us:
                    st.advance(x, DT)
                    st.outputs()

            rows.append((label, engine, "master step (advance + outputs)", steps, *clocks(stepping, 3)))
            print(f"  {label} {engine}: " + ", ".join(f"{w} {t / n * 1e6:.2f} us (CPU {c / n * 1e6:.2f})"
                                                      for lab, e, w, n, t, c in rows if lab == label and e == engine))
            sys.stdout.flush()
    return rows


# ---------------------------------------------------------------------- commands
def tree_of(rev: str, into: Path) -> Path:
    data = subprocess.run(["git", "-C", str(ROOT), "archive", rev], capture_output=True, check=True).stdout
    with tarfile.open(fileobj=io.BytesIO(data)) as tar:
        tar.extractall(into, filter="data")
    return into


def run(tree: Path, args: list[str], cwd: Path, engine: str | None, *, stdout: list | None = None) -> tuple[float, float]:
    """(wall, CPU of the process tree) of ``python -m ffc ARGS`` on the sources of `tree`; its standard
    output appended to `stdout` if given."""
    env = {**os.environ, "PYTHONPATH": str(tree), "OPENBLAS_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    if engine is not None:
        env["FFCORE_ENGINE"] = engine
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "ffc", *args], cwd=cwd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if r.returncode != 0:
        raise RuntimeError(f"ffc {' '.join(args)} failed ({r.returncode}):\n{r.stderr[-2000:]}")
    if stdout is not None:
        stdout.append(r.stdout)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def command_rows(baseline: str | None, quick: bool, work: Path) -> tuple[list[tuple], str]:
    """(command, variant, wall, cpu) rows; and the baseline's revision."""
    trees = [("this branch, compiled", ROOT, "c"), ("this branch, pure Python", ROOT, "python")]
    rev = ""
    if baseline:
        rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", baseline], capture_output=True,
                             text=True, check=True).stdout.strip()
        trees.append((f"baseline {rev}", tree_of(baseline, work / "baseline"), None))
    sweep = list(SWEEP)
    if quick:
        sweep[sweep.index("200")] = "20"
    rows = []
    for label, tree, engine in trees:
        out = work / label.replace(" ", "_").replace(",", "")
        out.mkdir(parents=True)
        # the compiled engine is built once before the timings (a user's first run compiles it, ~1 s)
        run(tree, ["build-fmus", "--out", str(out / "fmus"), "--quiet"], out, engine)
        for name, args in (
                ("README Latin-hypercube sweep" + (" (20 cases)" if quick else " (200 cases)"),
                 [*sweep, "--out", str(out / "sweep")]),
                ("ffc identify StagePlant.fmu", ["identify", str(out / "fmus" / "StagePlant.fmu"), *IDENTIFY,
                                                 "--out", str(out / "stage.json")]),
                ("ffc reproduce", ["reproduce", "--out", str(out / "report")])):
            wall, cpu = run(tree, args, out, engine)
            if args[0] == "sweep":  # the pool's workers are not this process's children: add their own count
                cpu += sum(json.loads(line)["run"]["cpu_s"] for line in (out / "sweep" / "cases.jsonl").open())
            rows.append((name, label, wall, cpu))
            print(f"  {name}, {label}: {wall:.1f} s wall, {cpu:.1f} s CPU (load {os.getloadavg()[0]:.2f})")
    return rows, rev


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a 20-case sweep, shorter records")
    ap.add_argument("--full", action="store_true", help="also the pure-Python plant at 1e6 samples")
    ap.add_argument("--baseline", default="main", help="git revision to compare the commands with, or none")
    ap.add_argument("--no-commands", action="store_true", help="only the in-process plant")
    args = ap.parse_args(argv)
    load0 = os.getloadavg()
    print("plant in process:")
    prows = plant_rows(args.full, args.quick)
    crows, rev = [], ""
    if not args.no_commands:
        print("commands:")
        with tempfile.TemporaryDirectory(prefix="ffc-bench-engine-") as tmp:
            crows, rev = command_rows(None if args.baseline == "none" else args.baseline, args.quick, Path(tmp))
    load1 = os.getloadavg()

    md = ["## The plant engine: compiled beside pure Python (`benchmarks/bench_engine.py`)", "",
          f"Machine: {machine()}. Load average {load0[0]:.2f} at the start, {load1[0]:.2f} at the end (the machine "
          "is shared by several engineers: wall times are upper bounds, CPU times steadier). The plant at 100 kHz, "
          "500 um moves back and forth every 2 ms; friction = hardware-like (8 friction sub-steps per sample, "
          "input delay), linear = no friction.", "",
          "| plant | engine | what | N | wall [s] | CPU [s] | per sample or step, wall [us] | CPU [us] |",
          "|---|---|---|---|---|---|---|---|"]
    for label, engine, what, n, t, c in prows:
        per = ("", "") if what.startswith("construct") else (f"{t / n * 1e6:.2f}", f"{c / n * 1e6:.2f}")
        md.append(f"| {label} | {engine} | {what} | {n:,} | {t:.4f} | {c:.4f} | {per[0]} | {per[1]} |")
    per = {(lab, e, w): c / n for lab, e, w, n, t, c in prows}
    fresh = ("friction", "c", "1,000-sample trial, fresh plant")
    if ("friction", "python", fresh[2]) in per:
        long = [(n, c) for lab, e, w, n, t, c in prows if (lab, e) == ("friction", "c") and "record" in w]
        md += ["", f"Friction plant, CPU per sample: fresh 1,000-sample trial {per[fresh] * 1e6:.2f} us compiled, "
                   f"{per[('friction', 'python', fresh[2])] * 1e6:.1f} us in pure Python "
                   f"({per[('friction', 'python', fresh[2])] / per[fresh]:.0f}x); long records "
                   + ", ".join(f"{n:,}: {c / n * 1e6:.2f} us" for n, c in long)
                   + ". Target (issue 17): at most 1.5 us."]
    if crows:
        md += ["", "Commands (fresh processes; the engine compiled before the timings):", "",
               "| command | variant | wall [s] | CPU [s] |", "|---|---|---|---|"]
        md += [f"| {name} | {label} | {wall:.1f} | {cpu:.1f} |" for name, label, wall, cpu in crows]
        by = {(name, label): (wall, cpu) for name, label, wall, cpu in crows}
        notes = []
        for name in dict.fromkeys(n for n, *_ in crows):
            c = by.get((name, "this branch, compiled"))
            b = by.get((name, f"baseline {rev}"))
            if c and b:
                notes.append(f"{name}: {b[0] / c[0]:.1f}x faster than {rev} in wall time, {b[1] / c[1]:.1f}x in CPU")
        md += ["", "; ".join(notes) + "." if notes else ""]
    md += ["", "Per sample, the compiled plant is a few exp/tanh and about a hundred flops per friction sub-step; "
               "the commands' remaining time is elsewhere: the LPs, the figures and imports in `ffc reproduce`; "
               "fmpy's and pythonfmu's per-call cost (three FMI calls per sample) in `ffc identify`."]
    text = "\n".join(md)
    print("\n" + text)
    print(f"\nwrote {update_section('engine', text)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
