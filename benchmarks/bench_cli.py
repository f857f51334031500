"""Start-up of the command line: ``ffc --help``, ``ffc <cmd> --help`` and a bad argument, wall time.

Targets (issue 15): help under 0.5 s, a bad-argument error under 1 s. Each figure is the best of
``--repeat`` fresh processes (``python -m ffc ...``), beside the same command run on the baseline
revision (before the parsers stopped importing numpy, scipy, matplotlib and fmpy), extracted with
``git archive`` into a temporary folder. Prints the table and writes it to docs/benchmarks.md.

    python benchmarks/bench_cli.py [--repeat 5] [--baseline 0a80190]
"""

from __future__ import annotations

import argparse
import os
import pathlib
import subprocess
import sys
import tarfile
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))

from _docs import machine, update_section  # noqa: E402

#: main before issue 15: every command module imported the numerics when the parser was built
BASELINE = "0a80190"

CASES = [("ffc --help", ["--help"]), ("ffc --version", ["--version"])] + [
    (f"ffc {c} --help", [c, "--help"]) for c in
    ("reproduce", "design", "optimal", "learn", "identify", "cosim", "sweep", "build-fmus", "export-fmu",
     "export-modelica", "import-modelica")] + [
    ("ffc design --sample-rate x (bad argument)", ["design", "--sample-rate", "x"]),
    ("ffc learn --iterations -1 (bad argument)", ["learn", "--iterations", "-1"]),
]


def timed(tree: pathlib.Path, args: list[str], repeat: int) -> float | None:
    env = {**os.environ, "PYTHONPATH": str(tree), "OPENBLAS_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    best = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-m", "ffc", *args], cwd=tree, env=env, capture_output=True)
        dt = time.perf_counter() - t0
        if r.returncode not in (0, 2) or b"invalid choice" in r.stderr:
            return None  # the command does not exist there
        best = dt if best is None else min(best, dt)
    return best


def baseline_tree(rev: str, into: pathlib.Path) -> pathlib.Path:
    data = subprocess.run(["git", "-C", str(ROOT), "archive", rev], capture_output=True, check=True).stdout
    with tarfile.open(fileobj=__import__("io").BytesIO(data)) as tar:
        tar.extractall(into, filter="data")
    return into


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--baseline", default=BASELINE, help=f"git revision to compare with (default {BASELINE})")
    args = ap.parse_args(argv)
    load = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="ffc-bench-cli-") as tmp:
        old = baseline_tree(args.baseline, pathlib.Path(tmp))
        rows = []
        for label, cmd in CASES:
            new_s, old_s = timed(ROOT, cmd, args.repeat), timed(old, cmd, args.repeat)
            rows.append((label, new_s, old_s))
            print(f"{label:45s} {new_s:6.3f} s   (baseline {'-' if old_s is None else f'{old_s:6.3f} s'})")
    end_load = os.getloadavg()

    def cell(v):
        return "(no such command)" if v is None else f"{v:.3f}"

    worst_help = max(v for label, v, _ in rows if "--help" in label)
    worst_error = max(v for label, v, _ in rows if "bad argument" in label)
    md = "\n".join([
        "## Command-line start-up (`benchmarks/bench_cli.py`)",
        "",
        f"Machine: {machine()}. Load average {load[0]:.2f} at the start, {end_load[0]:.2f} at the end (the "
        f"machine is shared). Best of {args.repeat} fresh processes; baseline: revision {args.baseline}.",
        "",
        "| command | now [s] | baseline [s] |",
        "|---|---|---|",
        *[f"| `{label}` | {cell(new)} | {cell(old)} |" for label, new, old in rows],
        "",
        f"Slowest help {worst_help:.3f} s (target 0.5 s), slowest bad-argument error {worst_error:.3f} s (target "
        "1 s): the parsers are built from `ffcore.spec` and `ffcore.designs` alone, and every command imports "
        "its numerics in `run`.",
    ])
    print(f"\nwrote {update_section('cli', md)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
