"""Cost of each feedforward design's filter against record length (issue 2).

Applies F of every design, then G, to records of 1e3 .. 1e6 samples and
reports time per sample and peak memory (tracemalloc). Linear growth means
the time per sample stays flat. Run:  python benchmarks/bench_filters.py
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import sys  # noqa: E402
import time  # noqa: E402
import tracemalloc  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
from _docs import machine, update_section  # noqa: E402

from ffcore import ContinuousModel, load_model, make_profile, zoh  # noqa: E402
from ffcore.hinf import model_matching  # noqa: E402
from ffcore.inverse import aci_filter, noncausal_filter, zpetc_filter  # noqa: E402

SIZES = (1_000, 10_000, 100_000, 1_000_000)


def main() -> None:
    d = zoh(ContinuousModel.from_data(load_model()), 100e3)
    G = d.as_filter()
    filters = {"noncausal": noncausal_filter(d), "zpetc": zpetc_filter(d), "aci": aci_filter(d),
               "hinf": model_matching(d).filter}
    prof = make_profile("trapezoid", 500e-6, 2.0, 300 * 9.80665)
    rows = []
    for name, F in filters.items():
        for n in SIZES:
            # a train of moves back and forth fills the record with real content
            base = prof.sample(d.dt, 400).position
            x = np.resize(np.concatenate([base, base[::-1]]), n)
            pre = min(F.preview(), 50_000)
            best = np.inf
            for _ in range(3 if n < 1_000_000 else 1):
                t0 = time.perf_counter()
                u = F.apply(x, pre=pre).output
                G.apply(u, pre=0)
                best = min(best, time.perf_counter() - t0)
            tracemalloc.start()
            u = F.apply(x, pre=pre).output
            G.apply(u, pre=0)
            peak = tracemalloc.get_traced_memory()[1]
            tracemalloc.stop()
            rows.append((name, n, pre, best, best / (n + pre) * 1e9, peak / 2**20, peak / (n + pre)))
            print(f"{name:10s} N={n:>9,d} pre={pre:>6d}  {best * 1e3:9.2f} ms  {rows[-1][4]:7.1f} ns/sample  "
                  f"peak {rows[-1][5]:8.2f} MiB ({rows[-1][6]:.0f} B/sample)")
    md = ["## Feedforward filters: F then G, against record length (`benchmarks/bench_filters.py`)", "",
          f"Machine: {machine()}. Best of 3 (1 at 1e6). Pre-actuation samples are part of the record.", "",
          "| design | N | pre | time [ms] | ns/sample | peak memory [MiB] | bytes/sample |", "|---|---|---|---|---|---|---|"]
    for name, n, pre, t, ns, mib, bps in rows:
        md.append(f"| {name} | {n:,} | {pre} | {t * 1e3:.2f} | {ns:.1f} | {mib:.2f} | {bps:.0f} |")
    md += ["", "The time per sample stays flat from 1e4 to 1e6 samples and memory is a fixed number of bytes per "
               "sample: the cost grows linearly (SOS cascades, no N x N matrix). At 1e3 samples the fixed "
               "overhead of building the filter calls dominates."]
    path = update_section("filters", "\n".join(md))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
