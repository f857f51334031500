"""Cost of one ILC iteration against trial length (issue 3).

One iteration = one trial on the built-in physical stage (hardware-like
friction, sub-stepped) + the gradient update du = -alpha G* e (adjoint by time
reversal). Also the update alone against one sosfilt pass of the model over
the same record. Run:  python benchmarks/bench_ilc.py [--max 1e6]
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import sys  # noqa: E402
import time  # noqa: E402
import tracemalloc  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import scipy.signal as sig  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _docs import machine, update_section  # noqa: E402

from ffcore import ContinuousModel, load_model, zoh  # noqa: E402
from ffcore.ilc import gradient_update, safe_step  # noqa: E402
from ffcore.plant import HARDWARE_LIKE, LINEAR, PhysicalPlant  # noqa: E402


def best(fn, reps):
    t = np.inf
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        t = min(t, time.perf_counter() - t0)
    return t


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--max", type=float, default=1e6)
    args = ap.parse_args()
    cont = ContinuousModel.from_data(load_model())
    d = zoh(cont, 100e3)
    alpha = safe_step(d)
    sos = d.as_filter().sos
    rows = []
    for n in (1_000, 10_000, 100_000, 1_000_000):
        if n > args.max:
            break
        rng = np.random.default_rng(0)
        u = np.cumsum(rng.standard_normal(n)) * 1e-7
        e = rng.standard_normal(n) * 1e-7
        reps = 3 if n <= 10_000 else 1
        t_sos = best(lambda: sig.sosfilt(sos, e), 5)
        t_upd = best(lambda: gradient_update(d, e, alpha, hold_from=n // 2), 5)
        plants = {"linear": PhysicalPlant(cont, LINEAR), "friction": PhysicalPlant(cont, HARDWARE_LIKE)}
        t_lin = best(lambda: plants["linear"].simulate(u, d.dt), reps)
        t_fr = best(lambda: plants["friction"].simulate(u, d.dt), reps)
        tracemalloc.start()
        plants["friction"].simulate(u[: min(n, 100_000)], d.dt)
        gradient_update(d, e, alpha, hold_from=n // 2)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        rows.append((n, t_sos, t_upd, t_lin, t_fr, peak))
        print(f"N={n:>9,d}  sosfilt {t_sos * 1e3:8.2f} ms  update {t_upd * 1e3:8.2f} ms ({t_upd / t_sos:4.1f}x)  "
              f"plant linear {t_lin:7.2f} s  friction {t_fr:7.2f} s ({t_fr / n * 1e6:5.1f} us/sample)  "
              f"iteration {t_fr + t_upd:7.2f} s  peak {peak / 2**20:6.1f} MiB")
    md = ["## ILC iteration: plant trial + gradient update, against trial length (`benchmarks/bench_ilc.py`)", "",
          f"Machine: {machine()}, load average {os.getloadavg()[0]:.2f} (wall times; a shared machine stretches "
          "them: `benchmarks/bench_engine.py` gives CPU times too). Plant: ffcore's physical stage at 100 kHz "
          "(friction on 1.25 us sub-steps). "
          "Update: du = -alpha G* e with the adjoint by time reversal and the held tail.", "",
          "| N | one sosfilt pass [ms] | update [ms] | update / sosfilt | plant, linear [s] | plant, friction [s] | "
          "friction per sample [us] | one iteration [s] | peak memory [MiB] |",
          "|---|---|---|---|---|---|---|---|---|"]
    for n, t_sos, t_upd, t_lin, t_fr, peak in rows:
        md.append(f"| {n:,} | {t_sos * 1e3:.2f} | {t_upd * 1e3:.2f} | {t_upd / t_sos:.1f} | {t_lin:.3f} | {t_fr:.3f} "
                  f"| {t_fr / n * 1e6:.1f} | {t_fr + t_upd:.3f} | {peak / 2**20:.1f} |")
    md += ["", "Both parts grow linearly (per-sample cost flat). The update is a small multiple of one sosfilt "
               "pass (the adjoint is one pass on the reversed record; the rest is reversal, the held-tail mean and "
               "the step). The plant is the compiled engine, one call per trial (exact modal steps, friction on "
               "8 sub-steps per sample; the same doubles as the StagePlant FMUs, docs/design/plant.md); peak memory "
               "is measured with the plant at up to 1e5 samples."]
    print(f"wrote {update_section('ilc', chr(10).join(md))}")


if __name__ == "__main__":
    main()
