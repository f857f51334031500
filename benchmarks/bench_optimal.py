"""Benchmark of the minimum-settling-time LP search (ffcore.optimal).

Prints, and writes as its section of docs/benchmarks.md:

1. the whole search's wall time, LP count and peak memory against the
   horizon (1 ms to 20 ms at 100 kHz), each case in a fresh process pinned to
   one core (``taskset -c 0`` when available, OPENBLAS_NUM_THREADS=1), with
   the time of one feasibility LP on the full horizon beside it (the cost the
   search's short-horizon stage avoids);
2. the optimum on the paper's model at 100 kHz and 200 kHz (default horizon),
   its certificate, and the gaps to the kinematic bounds: the exact-stop
   triangle 2 sqrt(L / a) = 0.8245 ms and the double integrator solved by the
   same LP with the band (about 0.79 ms).

Run from the repository root:

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=. python benchmarks/bench_optimal.py
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import shutil
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
import scipy

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ffcore import ContinuousModel, design, evaluate, load_model, make_profile, zoh  # noqa: E402
from ffcore._settling_lp import Layout, Plant, Solver, Spec  # noqa: E402
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _docs import update_section  # noqa: E402
from ffcore.optimal import DEFAULT_MARGIN, double_integrator, minimum_settling  # noqa: E402

L, EPS, V = 500e-6, 1e-6, 2.0
A_300G = 300 * 9.80665
HORIZONS_MS = (1, 2, 3, 5, 10, 15, 20)


def one_case(fs: float, horizon_ms: float | None, repeats: int = 3) -> dict:
    """Run one search in this process `repeats` times; best wall time, its CPU time, memory.

    Memory: peak RSS of the process after the timed runs (ru_maxrss), then one
    more run under tracemalloc (which slows Python down, so it is not timed).
    """
    model = zoh(ContinuousModel.from_data(load_model()), fs)
    horizon_s = None if horizon_ms is None else horizon_ms * 1e-3
    best = None
    for _ in range(repeats):
        c0 = time.process_time()
        r = minimum_settling(model, L, epsilon=EPS, v_max=V, a_max=A_300G, horizon_s=horizon_s)
        cpu = time.process_time() - c0
        if best is None or r.solve_time_s < best[0].solve_time_s:
            best = (r, cpu)
    r, cpu = best
    maxrss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    tracemalloc.start()
    minimum_settling(model, L, epsilon=EPS, v_max=V, a_max=A_300G, horizon_s=horizon_s)
    _, traced_peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    out = {"fs": fs, "horizon_ms": r.horizon_s * 1e3, "N": r.horizon_samples, "feasible": r.feasible,
           "settle_ms": None if r.settle_s is None else r.settle_s * 1e3,
           "infeasible_below_ms": None if r.infeasible_below_s is None else r.infeasible_below_s * 1e3,
           "solve_time_s": r.solve_time_s, "cpu_s": cpu, "n_lp": r.n_lp_solves,
           "traced_peak_mb": traced_peak / 1e6, "maxrss_mb": maxrss_mb, "message": r.message}
    if r.feasible:
        out.update(certificate_status=r.certificate.status, certificate_terminal=r.certificate.terminal,
                   certificate_horizon=r.certificate.horizon_samples, any_input=r.certified_any_input,
                   min_eps_um=r.min_epsilon_below_m * 1e6, peak_v=r.peak_velocity_m_s,
                   peak_a=r.peak_accel_m_s2, max_u_um=r.max_abs_command_m * 1e6, K=r.settle_index,
                   k_kin=r.kinematic_lower_index)
        # one feasibility LP at the optimum on the full horizon (what a search without
        # the short-horizon stage would pay per LP)
        dt = model.dt
        spec = Spec(target=L / EPS, w=V * dt / EPS, s=A_300G * dt * dt / EPS, u=math.inf, du=math.inf)
        lp = Layout.build(Plant.of(model), r.horizon_samples, terminal=True)
        t = time.perf_counter()
        Solver(spec, 600.0, DEFAULT_MARGIN).verdict(lp, r.settle_index, relaxed=False)
        out.update(full_lp_s=time.perf_counter() - t, nnz=int(lp.A.nnz), nvar=int(lp.nvar),
                   maxrss_full_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
    return out


def run_isolated(fs: float, horizon_ms: float | None) -> dict:
    """one_case in a fresh interpreter pinned to one core."""
    cmd = [sys.executable, __file__, "--case", str(fs), "none" if horizon_ms is None else str(horizon_ms)]
    if shutil.which("taskset"):
        cmd = ["taskset", "-c", "0"] + cmd
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    out = subprocess.run(cmd, capture_output=True, text=True, env=env, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def bounds(fs: float) -> dict:
    """Double-integrator bounds and the approximate causal inverse at `fs`, for comparison."""
    g = zoh(ContinuousModel.from_data(load_model()), fs)
    aci = evaluate(design("aci", g, make_profile("trapezoid", L, V, A_300G), epsilon=EPS), g, epsilon=EPS)
    di = double_integrator(fs)
    band = minimum_settling(di, L, epsilon=EPS, v_max=V, a_max=A_300G)
    exact = minimum_settling(di, L, epsilon=1e-9, v_max=V, a_max=A_300G)
    return {"band_ms": band.settle_s * 1e3, "band_below_ms": band.infeasible_below_s * 1e3,
            "exact_1nm_ms": exact.settle_s * 1e3, "band_time_s": band.solve_time_s,
            "aci_ms": aci.settling.time_s * 1e3, "aci_peak_a": aci.peak_accel_m_s2}


def fmt(x, spec=".4g"):
    return "-" if x is None else format(x, spec)


def report(rows: list[dict], results: list[dict], kin: dict[float, dict]) -> str:
    tri = 2 * math.sqrt(L / A_300G) * 1e3
    cores = "pinned to one core (taskset -c 0)" if shutil.which("taskset") else "one process"
    lines = [
        "## Minimum-settling-time LP (`ffcore.optimal`)",
        "",
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, each case in a fresh "
        f"process {cores}, OPENBLAS_NUM_THREADS=1; Python {platform.python_version()}, numpy {np.__version__}, "
        f"scipy {scipy.__version__} (HiGHS through `scipy.optimize.linprog`, interior point). "
        f"Move {L * 1e6:.0f} um, epsilon {EPS * 1e6:.0f} um, v_max {V} m/s, a_max 300 g = {A_300G:.3f} m/s^2, "
        "the paper's model (Table I) under ZOH.",
        "",
        "### Search time and memory against the horizon (100 kHz)",
        "",
        "`search` is the whole `minimum_settling` call (kinematic bound, galloping and bisection on a "
        "short horizon, the final solve, the certificate and its min-band check, the verification), best "
        "wall time of 3 runs, with the CPU time of that run (CPU close to wall: one core's work; the "
        f"machine is shared, load average {os.getloadavg()[0]:.1f} when this was written); "
        "`one LP on N` is a single feasibility LP at the optimum on the full horizon, which grows with N "
        "(the search avoids most of those). Peak RSS is the whole process (Python, numpy, scipy, HiGHS; about "
        "115 MB of it is the interpreter and the libraries); traced is the Python-side peak (tracemalloc: "
        "matrices and vectors). A dense Markov-parameter formulation would hold (N + 1)^2 doubles per "
        "lifted matrix and about 6 N^2 in its inequality rows: 190 MB at N = 2000, against 122,050 "
        "non-zeros here.",
        "",
        "| horizon [ms] | N | settle [ms] | search wall [s] | search CPU [s] | LPs | one LP on N [s] "
        "| non-zeros | variables | search peak RSS [MB] | search traced peak [MB] | RSS after one LP on N [MB] |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        settle = fmt(r["settle_ms"], ".3f") if r["feasible"] else "infeasible"
        lines.append(f"| {r['horizon_ms']:.3g} | {r['N']} | {settle} | {r['solve_time_s']:.2f} | {r['cpu_s']:.2f} "
                     f"| {r['n_lp']} "
                     f"| {fmt(r.get('full_lp_s'), '.2f')} | {r.get('nnz', '-')} | {r.get('nvar', '-')} "
                     f"| {r['maxrss_mb']:.0f} | {r['traced_peak_mb']:.1f} | {fmt(r.get('maxrss_full_mb'), '.0f')} |")
    infeasible = [r for r in rows if not r["feasible"]]
    if infeasible:
        lines += ["", "Infeasible horizons return a result, not an exception: "
                  + "; ".join(f"{r['horizon_ms']:.3g} ms: \"{r['message']}\"" for r in infeasible)]
    lines += [
        "",
        "### The optimum on the paper's model (default horizon: kinematic time + 2 ms)",
        "",
        "| rate | settle [ms] | K | infeasible below [ms] | certificate | needs epsilon >= [um] "
        "| search wall / CPU [s] | LPs | peak v [m/s] | peak a [m/s^2] | max abs u [um] | gap to 0.8245 ms | "
        "DI band bound [ms] | gap to DI band | DI exact stop (1 nm) [ms] | ACI settle [ms] | ACI peak a [m/s^2] |",
        "|---|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in results:
        k = kin[r["fs"]]
        scope = "any input" if r["any_input"] else f"terminal, N = {r['certificate_horizon']}"
        lines.append(
            f"| {r['fs'] / 1e3:.0f} kHz | {r['settle_ms']:.3f} | {r['K']} | {r['infeasible_below_ms']:.3f} "
            f"| HiGHS status {r['certificate_status']} (infeasible), {scope} | {r['min_eps_um']:.3f} "
            f"| {r['solve_time_s']:.2f} / {r['cpu_s']:.2f} | {r['n_lp']} | {r['peak_v']:.3f} | {r['peak_a']:.1f} "
            f"| {r['max_u_um']:.1f} "
            f"| {r['settle_ms'] - tri:+.4f} ms | {k['band_ms']:.3f} | {r['settle_ms'] - k['band_ms']:+.3f} ms "
            f"| {k['exact_1nm_ms']:.3f} | {k['aci_ms']:.3f} | {k['aci_peak_a']:.0f} |")
    lines += [
        "",
        f"Exact-stop bound: the continuous triangle 2 sqrt(L / a_max) = {tri:.4f} ms. DI band bound: the ZOH "
        "double integrator through the same LP and search (finite-difference limits, band +-1 um); its "
        "continuous counterpart (enter the band at 499 um moving, brake inside it) is 0.7885 ms. DI exact "
        "stop: the same with a 1 nm band; about a sample below the continuous triangle: limits on finite "
        "differences of the samples are weaker than limits on the continuous acceleration. ACI: the "
        "approximate causal inverse of the trapezoid (0.86 ms in the paper), whose output exceeds a_max by "
        "finite differences, so the LP's optimum is below it under stricter limits.",
        "",
    ]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--case", nargs=2, metavar=("FS", "HORIZON_MS"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.case:
        fs, h = float(args.case[0]), None if args.case[1] == "none" else float(args.case[1])
        print(json.dumps(one_case(fs, h)))
        return 0
    rows = []
    for h in HORIZONS_MS:
        r = run_isolated(100e3, h)
        print(f"horizon {h:>4} ms: N = {r['N']:>5}, settle {fmt(r['settle_ms'])} ms, search "
              f"{r['solve_time_s']:.2f} s ({r['n_lp']} LPs), one LP on N {fmt(r.get('full_lp_s'), '.2f')} s, "
              f"RSS {r['maxrss_mb']:.0f} MB", flush=True)
        rows.append(r)
    results = []
    for fs in (100e3, 200e3):
        r = run_isolated(fs, None)
        print(f"{fs / 1e3:.0f} kHz: settle {r['settle_ms']:.3f} ms, infeasible below {r['infeasible_below_ms']:.3f} "
              f"ms, {r['message']}; search {r['solve_time_s']:.2f} s", flush=True)
        results.append(r)
    kin = {}
    for fs in (100e3, 200e3):
        kin[fs] = bounds(fs)
        print(f"{fs / 1e3:.0f} kHz double integrator: band {kin[fs]['band_ms']:.3f} ms, exact (1 nm) "
              f"{kin[fs]['exact_1nm_ms']:.3f} ms", flush=True)
    text = report(rows, results, kin)
    print()
    print(text)
    print(f"written {update_section('optimal', text)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
