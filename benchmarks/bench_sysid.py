"""Identification cost and accuracy against record length and Hankel size.

Plant: the ZOH model of Table I at 100 kHz (in-process, no FMU), driven by a
full-band Schroeder multisine (P = 8192 samples per period), output noise at
40 dB SNR (20 log10(rms(y) / sigma)). For each setting: wall time of the
stages (simulate, FRF, ERA without bootstrap, one bootstrap replicate) and
the errors against Table I, worst over five noise seeds: largest pole
natural-frequency error, largest zero error |z - z_ref| / |z_ref|, largest
relative frequency-response error over 100 Hz - 15 kHz where coherence >= 0.9.

Run from the repository root:

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=. python benchmarks/bench_sysid.py

It prints a Markdown report and writes it as its section of docs/benchmarks.md
(``--out`` to write elsewhere, ``--quick`` for a smaller grid).
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import sys  # noqa: E402

import numpy as np  # noqa: E402
import scipy  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _docs import update_section  # noqa: E402

from ffcore import ContinuousModel, load_model, zoh  # noqa: E402
from ffcore.era import hankel_svd, impulse_from_frf, realize, to_continuous  # noqa: E402
from ffcore.excitation import multisine  # noqa: E402
from ffcore.frf import from_excitation  # noqa: E402
from ffcore.sysid import identify  # noqa: E402

FS = 100e3
P = 8192
BAND = (100.0, 15e3)
SNR_DB = 40.0
SEEDS = (1, 2, 3, 4, 5)

# Table I of Wen & Potsaid [1e4 rad/s] (the zeros' imaginary exponent restored, docs/design/model.md)
_P = [(-1.1840, 0.8844), (-0.3235, 1.6269), (-0.0794, 4.3621), (-1.4372, 5.0167), (-0.0254, 7.1992)]
_Z = [(0.1249, 3.1757), (0.0065, 4.2147), (3.2706, 5.4823), (-0.0032, 7.1750)]
POLES = np.array([complex(a, b) * 1e4 for a, b in _P])
ZEROS = np.array([complex(a, b) * 1e4 for a, b in _Z] + [9.0389e4])


def _best_of(fn, repeats):
    best, out = np.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def _errors(model, frf, truth):
    pole = max(np.min(np.abs(np.abs(model.poles) - abs(p))) / abs(p) for p in POLES)
    zero = max(np.min(np.abs(model.zeros - z)) / abs(z) for z in ZEROS)
    mask = frf.trusted(0.9, BAND)
    f = frf.f_hz[mask]
    g = ContinuousModel.from_data(model).freqresp(f)
    t = truth.freqresp(f)
    return pole, zero, float(np.max(np.abs(g - t) / np.abs(t)))


def run(quick: bool, repeats: int):
    truth = ContinuousModel.from_data(load_model())
    plant = zoh(truth, FS)
    rows = []
    lengths = (4, 16, 64) if quick else (4, 8, 16, 32, 64, 128)
    sizes = (100, 400) if quick else (50, 100, 200, 400, 800, 1200)

    def worst(K, r, c, first):
        """Worst errors over SEEDS noise realizations (the first one's FRF is given)."""
        errs, orders = [], []
        for seed in SEEDS:
            frf = first if seed == SEEDS[0] else experiment(K, seed, timed=False)[1]
            res = identify(frf, order=10, hankel_rows=r, hankel_cols=c, n_bootstrap=0)
            errs.append(_errors(res.model, frf, truth))
            orders.append(res.suggested_order)
        e = np.max(np.array(errs), axis=0)
        return float(e[0]), float(e[1]), float(e[2]), sorted(set(orders))

    cache = {}

    def experiment(K, seed=SEEDS[0], timed=True):
        if (K, seed) in cache:
            return cache[K, seed]
        exc = multisine((0.0, FS / 2), amplitude=1e-6, sample_rate_hz=FS, period_samples=P, n_periods=K)
        t_sim, y = _best_of(lambda: plant.simulate(exc.u), repeats if timed else 1)
        sigma = np.sqrt(np.mean(y ** 2)) / 10 ** (SNR_DB / 20)
        y = y + np.random.default_rng(seed).normal(0.0, sigma, y.size)
        t_frf, frf = _best_of(lambda: from_excitation(exc, y), repeats if timed else 1)
        cache[K, seed] = (exc, frf, t_sim, t_frf)
        return cache[K, seed]

    # 1. record length (number of averaged periods), Hankel 400 x 400
    for K in lengths:
        exc, frf, t_sim, t_frf = experiment(K)
        t_era, res = _best_of(lambda: identify(frf, order=10, n_bootstrap=0), repeats)
        t_boot, _ = _best_of(lambda: identify(frf, order=10, n_bootstrap=5), 1)
        pole, zero, fr, orders = worst(K, 400, 400, frf)
        rows.append((K, exc.u.size, t_sim, t_frf, t_era, (t_boot - t_era) / 5, pole, zero, fr, orders))

    # 2. Hankel size at 64 periods; the SVD dominates. Last: rectangular (few rows, many columns)
    exc, frf, t_sim, t_frf = experiment(64)
    h = impulse_from_frf(frf).markov
    svd_rows = []
    shapes = [(n, n) for n in sizes] + ([(100, 1500)] if quick else [(100, 1500), (200, 1500), (400, 1500)])
    for r, c in shapes:
        t_era, res = _best_of(lambda: identify(frf, order=10, hankel_rows=r, hankel_cols=c, n_bootstrap=0), repeats)
        t_svd, fac = _best_of(lambda: hankel_svd(h, rows=r, cols=c, sample_rate_hz=FS, max_order=14), repeats)
        t_real, _ = _best_of(lambda: to_continuous(realize(fac, 10)), repeats)
        pole, zero, fr, orders = worst(64, r, c, frf)
        svd_rows.append((r, c, t_svd, t_real, t_era, pole, zero, fr, orders))
    return rows, svd_rows


def report(rows, svd_rows, repeats) -> str:
    out = [
        "# System identification benchmarks",
        "",
        "Generated by `benchmarks/bench_sysid.py`; do not edit by hand.",
        "",
        f"Machine: {platform.machine()}, Python {platform.python_version()}, numpy {np.__version__}, "
        f"scipy {scipy.__version__}, OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}, "
        f"{os.cpu_count()} CPUs; times are the best of {repeats}.",
        "",
        f"Plant: ZOH model of Table I at {FS / 1e3:g} kHz. Input: full-band Schroeder multisine, "
        f"{P} samples per period, one settling period. Output noise {SNR_DB:g} dB SNR (seeded). "
        f"Errors are against Table I, the worst over {len(SEEDS)} noise seeds: pole = largest natural-frequency error, zero = largest |z - z_ref| / |z_ref|, "
        f"FRF = largest relative error of the model over {BAND[0]:g} Hz - {BAND[1] / 1e3:g} kHz where coherence >= 0.9.",
        "",
        "## Cost against record length (Hankel 400 x 400, order 10)",
        "",
        "| periods | samples | simulate [ms] | FRF [ms] | ERA [ms] | per bootstrap replicate [ms] | pole err [%] | zero err [%] | FRF err [%] | suggested order |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for K, N, ts, tf, te, tb, pe, ze, fe, so in rows:
        out.append(f"| {K} | {N} | {1e3 * ts:.1f} | {1e3 * tf:.1f} | {1e3 * te:.1f} | {1e3 * tb:.1f} | "
                   f"{100 * pe:.3f} | {100 * ze:.3f} | {100 * fe:.2f} | {_orders(so)} |")
    out += [
        "",
        "## Cost against Hankel size (64 periods)",
        "",
        "| rows | cols | Hankel SVD [ms] | realize + inverse ZOH + zeros [ms] | identify (no bootstrap) [ms] | pole err [%] | zero err [%] | FRF err [%] | suggested order |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r, c, tsvd, treal, te, pe, ze, fe, so in svd_rows:
        out.append(f"| {r} | {c} | {1e3 * tsvd:.1f} | {1e3 * treal:.2f} | {1e3 * te:.1f} | "
                   f"{100 * pe:.3f} | {100 * ze:.3f} | {100 * fe:.2f} | {_orders(so)} |")
    out += [
        "",
        "How to read: ERA and identify times exclude the bootstrap (identify also realizes orders 12 and 14",
        "for the order-shift check of the zeros); a bootstrap replicate repeats inverse FFT, SVD and",
        "conversion. Simulation and FRF are O(N); everything after the FRF is independent of the record",
        "length and dominated by the Hankel SVD, O(rows cols min(rows, cols)).",
        "",
    ]
    return "\n".join(out)


def _orders(orders):
    return ", ".join(str(o) for o in orders)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    rows, svd_rows = run(args.quick, args.repeats)
    text = report(rows, svd_rows, args.repeats)
    print(text)
    print(f"wrote {update_section('sysid', text)}")


if __name__ == "__main__":
    main()
