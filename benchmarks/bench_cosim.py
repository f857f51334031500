"""Cost of the co-simulation master per step against a raw FMU2Slave loop (issue 4).

Builds StagePlant.fmu and ILCController.fmu, then times one trial (1084
steps at 100 kHz) through ffc.cosim.run_trial and through a hand-written loop
over fmpy's FMU2Slave calls doing the same exchanges. Prints and writes the
per-step costs, their ratio and the real-time factor to docs/benchmarks.md.
Run:  python benchmarks/bench_cosim.py
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from _docs import machine, update_section  # noqa: E402

from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402

from ffc.cosim import CosimSetup, run_trial  # noqa: E402
from ffc.fmus import build_all  # noqa: E402


def raw_loop(plant_path, ctl_path, n, h=1e-5):
    """The same exchanges with bare FMU2Slave calls (no checks, no recording beyond arrays)."""
    fmus = []
    for path in (plant_path, ctl_path):
        md = read_model_description(str(path))
        d = extract(str(path))
        f = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=path.stem)
        f.instantiate()
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.exitInitializationMode()
        fmus.append((f, {v.name: v.valueReference for v in md.modelVariables}))
    (p, pv), (c, cv) = fmus
    try:
        t0 = time.perf_counter()
        for k in range(n):
            y = p.getReal([pv["position_m"]])[0]
            c.setReal([cv["position_m"]], [y])
            u = c.getReal([cv["command_m"]])[0]
            p.setReal([pv["command_m"]], [u])
            p.doStep(k * h, h)
            c.doStep(k * h, h)
            c.getReal([cv["tracking_error_m"]])
        return time.perf_counter() - t0
    finally:
        for f, _ in fmus:
            f.terminate()
            f.freeInstance()


def main():
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        build_all(tmp, progress=lambda _m: None)
        setup = CosimSetup.load(tmp / "StagePlant.fmu", tmp / "ILCController.fmu",
                                controller_params={"learning_state_file": str(tmp / "ls.json")})
        rec = run_trial(setup)  # warm-up (imports, first design)
        n = rec.time.size
        runs = [(_timed(lambda: recs.append(run_trial(setup))), recs[-1].loop_seconds) for recs in [[] for _ in range(3)]]
        best_master = min(r[0] for r in runs)
        best_loop = min(r[1] for r in runs)
        best_raw = min(raw_loop(tmp / "StagePlant.fmu", tmp / "ILCController.fmu", n) for _ in range(3))
    per_master = best_master / n * 1e6
    per_raw = best_raw / n * 1e6
    sim_time = n * 1e-5
    lines = [
        "## Co-simulation master (`benchmarks/bench_cosim.py`)", "",
        f"Machine: {machine()}. One trial = {n} steps at 100 kHz ({sim_time * 1e3:.2f} ms simulated), "
        "StagePlant.fmu (hardware-like friction) against ILCController.fmu; best of 3.", "",
        "| loop | wall time per trial [s] | per step [us] | real-time factor (wall / simulated) |",
        "|---|---|---|---|",
        f"| `ffc.cosim.run_trial` (instantiate, init, loop, learning update, free) | {best_master:.3f} | {per_master:.1f} | {best_master / sim_time:.0f} |",
        f"| `ffc.cosim.run_trial`, its stepping loop alone | {best_loop:.3f} | {best_loop / n * 1e6:.1f} | {best_loop / sim_time:.0f} |",
        f"| hand-written FMU2Slave loop (loop only) | {best_raw:.3f} | {per_raw:.1f} | {best_raw / sim_time:.0f} |",
        "",
        f"Ratio of the master's stepping loop to the raw loop: {best_loop / best_raw:.2f} (whole trial: "
        f"{best_master / best_raw:.2f}; the whole trial adds instantiating both FMUs, the controller's "
        "initialization (the feedforward design) and its end-of-trial learning update). The per-step exchange "
        "is the same seven FMI calls; the master adds only its error checking and recording. Python FMUs cost a few "
        "microseconds per call each (the slaves run in the host interpreter), so a 100 kHz trial runs about "
        f"{best_master / sim_time:.0f} times slower than real time.",
    ]
    for ln in lines[-7:-2]:
        print(ln)
    print(lines[-1])
    print(f"wrote {update_section('cosim', chr(10).join(lines))}")


def _timed(fn):
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


if __name__ == "__main__":
    main()
