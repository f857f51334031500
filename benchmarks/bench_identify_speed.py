"""``ffc identify`` on the StagePlant FMU (the README's command), this tree beside older revisions.

Each revision (this tree, ``main``, and the revision before the plant engine landed, ``035c3cf^1``;
``--baseline REV`` repeatable to choose others) is extracted with ``git archive``, builds its own
FMUs, and runs

    ffc identify StagePlant.fmu --order 10 --band 100:15000 --plant-param coulomb_n=0

in fresh processes, ``--reps`` times each, the revisions interleaved so that a change of the
machine's load falls on all of them. Reported: the best wall time and the best CPU time (the
process and its children, such as a compiler) of each revision, the load average beside every
run, and whether each revision printed the same identified model as this tree (the summary's
poles, zeros, gain and fit lines, compared as text, the zeros' bootstrap std masked: see
:func:`model_text`) and wrote the same model file (poles, zeros and gains, largest relative
difference).

Bytecode: every tree is byte-compiled first and the runs may use it (PYTHONDONTWRITEBYTECODE is
removed from their environment), as an installed ffcore runs; otherwise every run would compile
ffc and ffcore from source (about 0.6 s of CPU).

Prints a Markdown report and writes it as the ``identify_speed`` section of docs/benchmarks.md.
Run from the repository root:

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_identify_speed.py [--reps N] [--baseline REV ...]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))

import numpy as np  # noqa: E402

from _docs import machine, update_section  # noqa: E402
from bench_engine import IDENTIFY, run, tree_of  # noqa: E402

BASELINES = ("main", "035c3cf^1")
#: the lines of ``ffc identify``'s stdout that state the identified model (the rest are timings and paths)
_MODEL_LINES = ("ERA order", "Hankel singular values", "DC gain", "poles:", "zeros:", "saved model", " ")


def model_text(stdout: str) -> str:
    """The model lines of `stdout`, the zeros' bootstrap std masked: with noise-free periods the replicates
    differ by rounding only (1e-10 rad/s on 3e4 rad/s), and those digits change with the process's memory
    layout (the same revision prints other digits when run from another folder)."""
    return "\n".join(re.sub(r"\([^)]*\)", "(std)", ln) for ln in stdout.splitlines() if ln.startswith(_MODEL_LINES))


def model_difference(a: Path, b: Path) -> float:
    """Largest relative difference of the poles, zeros and gains of two model files."""
    ma, mb = (json.loads(p.read_text()) for p in (a, b))
    worst = 0.0
    for key in ("poles_rad_s", "zeros_rad_s"):
        za, zb = (np.sort_complex(np.array([complex(z["re"], z["im"]) if isinstance(z, dict) else complex(z)
                                            for z in m[key]])) for m in (ma, mb))
        if za.shape != zb.shape:
            return float("inf")
        if za.size:
            worst = max(worst, float(np.max(np.abs(za - zb) / np.abs(za))))
    for key in ("dc_gain", "gain_rad_s"):
        worst = max(worst, abs(ma[key] - mb[key]) / abs(ma[key]))
    return worst


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=2, help="runs per revision (best of them reported)")
    ap.add_argument("--baseline", action="append", help=f"git revision to compare with (default {BASELINES})")
    args = ap.parse_args(argv)
    baselines = args.baseline or list(BASELINES)
    os.environ.pop("PYTHONDONTWRITEBYTECODE", None)  # the runs inherit os.environ (bench_engine.run)
    load0 = os.getloadavg()
    runs: dict[str, list[tuple[float, float, float]]] = {}
    with tempfile.TemporaryDirectory(prefix="ffc-bench-idspeed-") as tmp:
        work = Path(tmp)
        trees = {"this tree": ROOT}
        for rev in baselines:
            sha = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", rev], capture_output=True,
                                 text=True, check=True).stdout.strip()
            trees[f"{rev} ({sha})"] = tree_of(rev, work / sha)
        for label, tree in trees.items():
            out = work / ("out-" + str(abs(hash(label))))
            out.mkdir()
            subprocess.run([sys.executable, "-m", "compileall", "-q", str(tree / "ffc"), str(tree / "ffcore")],
                           check=False, capture_output=True)
            print(f"{label}: building its FMUs", flush=True)
            run(tree, ["build-fmus", "--out", str(out / "fmus"), "--quiet"], out, None)
            trees[label] = (tree, out)
        for rep in range(args.reps):
            for label, (tree, out) in trees.items():
                stdout: list[str] = []
                wall, cpu = run(tree, ["identify", str(out / "fmus" / "StagePlant.fmu"), *IDENTIFY, "--out",
                                       str(out / f"stage{rep}.json")], out, None, stdout=stdout)
                load = os.getloadavg()[0]
                runs.setdefault(label, []).append((wall, cpu, load))
                (out / f"stdout{rep}.txt").write_text(stdout[0])
                print(f"  {label}, run {rep + 1}: {wall:.1f} s wall, {cpu:.1f} s CPU (load {load:.2f})", flush=True)
        ref_tree, ref_out = trees["this tree"]
        ref_text = model_text((ref_out / "stdout0.txt").read_text())
        same, differing = {}, []
        for label, (tree, out) in trees.items():
            text = model_text((out / "stdout0.txt").read_text())
            same[label] = (text == ref_text, model_difference(ref_out / "stage0.json", out / "stage0.json"))
            lines = [f"    {label}: {b.strip()}\n    this tree: {a.strip()}"
                     for a, b in zip(ref_text.splitlines(), text.splitlines()) if a != b]
            differing += lines[:4]
    load1 = os.getloadavg()

    best = {label: (min(w for w, _, _ in r), min(c for _, c, _ in r)) for label, r in runs.items()}
    md = ["## `ffc identify` on the StagePlant FMU: this tree beside older revisions "
          "(`benchmarks/bench_identify_speed.py`)", "",
          f"Machine: {machine()}. Load average {load0[0]:.2f} at the start, {load1[0]:.2f} at the end (2 cores "
          "shared by several engineers: wall times are upper bounds, CPU times steadier but stretched by the "
          f"contention too). `ffc identify StagePlant.fmu {' '.join(a for a in IDENTIFY if a != '--quiet')}` "
          f"(139,264 samples through the pythonfmu FMU, ERA with 20 bootstrap replicates, Fig. 3 and Fig. 4); "
          f"best of {args.reps} runs per revision, interleaved; each revision builds its own FMUs; bytecode "
          "compiled beforehand.", "",
          "| revision | wall [s] | CPU [s] | each run: wall / CPU [s] (load) | same printed model | "
          "model file, largest relative difference |", "|---|---|---|---|---|---|"]
    for label, r in runs.items():
        each = "; ".join(f"{w:.1f} / {c:.1f} ({ld:.1f})" for w, c, ld in r)
        eq, diff = same[label]
        md.append(f"| {label} | {best[label][0]:.1f} | {best[label][1]:.1f} | {each} | {'yes' if eq else 'NO'} | "
                  f"{diff:.1e} |")
    mine = best["this tree"]
    md += ["", "; ".join(f"this tree against {label}: {b[0] / mine[0]:.1f}x in wall time, {b[1] / mine[1]:.1f}x "
                         f"in CPU" for label, b in best.items() if label != "this tree") + "."]
    if differing:
        md += ["", "Printed lines that differ from this tree's (at most four per revision):", "", *differing]
    text = "\n".join(md)
    print("\n" + text)
    print(f"\nwrote {update_section('identify_speed', text)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
