"""``ffc identify`` through an FMU: where the time goes, against record length and Hankel size.

Builds StagePlant.fmu and the test vendor servo AcmeServo.fmu into a temporary
folder, then measures

1. the sweep cost per master step for each plant (fmpy + the pythonfmu slave),
   with and without the partial record written to disk as the sweep runs;
2. the stages of one identification against record length (measured periods
   of a 4096-sample multisine on the linear built-in plant with 40 dB output
   noise from the FMU's own noise parameter): sweep, FRF, ERA, bootstrap,
   files and figures, and the accuracy against Table I;
3. ERA cost and accuracy against the Hankel size on the longest record.

Run from the repository root:

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=. python benchmarks/bench_identify.py

It prints a Markdown report and writes it as its section of docs/benchmarks.md
(``--quick`` for a smaller grid, about 15 s).
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import sys  # noqa: E402

import numpy as np  # noqa: E402
import scipy  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _docs import update_section  # noqa: E402

from ffc.identification import outputs as idn  # noqa: E402
from ffc.cosim import drive, inspect_fmu  # noqa: E402
from ffc.cosim.experiment import run_excitation  # noqa: E402
from ffc.fmus import build_all, build_script  # noqa: E402
from ffcore import ContinuousModel, load_model, save_model, zoh  # noqa: E402
from ffcore.excitation import multisine  # noqa: E402
from ffcore.frf import from_excitation  # noqa: E402
from ffcore.sysid import identify  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
FS = 100e3
P = 4096
SNR_DB = 40.0
BAND = (100.0, 15e3)
LINEAR = {"coulomb_n": 0.0, "stribeck_n": 0.0, "mode_frequency_shift": 0.0, "mode_damping_scale": 1.0,
          "dc_gain_error": 0.0, "input_delay_s": 0.0}

# Table I of Wen & Potsaid [1e4 rad/s] (the zeros' imaginary exponent restored, docs/design/model.md)
_P = [(-1.1840, 0.8844), (-0.3235, 1.6269), (-0.0794, 4.3621), (-1.4372, 5.0167), (-0.0254, 7.1992)]
_Z = [(0.1249, 3.1757), (0.0065, 4.2147), (3.2706, 5.4823), (-0.0032, 7.1750)]
POLES = np.array([complex(a, b) * 1e4 for a, b in _P])
ZEROS_ALL = np.array([complex(a, b) * 1e4 for a, b in _Z] + [complex(a, -b) * 1e4 for a, b in _Z] + [9.0389e4])
POLES_ALL = np.concatenate([POLES, POLES.conj()])


def table_i(f):
    s = 2j * np.pi * np.asarray(f)
    g = np.prod(s[:, None] - ZEROS_ALL[None, :], axis=1) / np.prod(s[:, None] - POLES_ALL[None, :], axis=1)
    return 0.9665 * g / (np.prod(-ZEROS_ALL) / np.prod(-POLES_ALL)).real


def errors(model_data, frf):
    m = ContinuousModel.from_data(model_data)
    pole = max(np.min(np.abs(np.abs(m.poles) - abs(p))) / abs(p) for p in POLES)
    mask = frf.trusted(0.9, BAND)
    f = frf.f_hz[mask]
    return pole, float(np.max(np.abs(m.freqresp(f) / table_i(f) - 1))), float(mask.sum() / np.sum(
        (frf.f_hz >= BAND[0]) & (frf.f_hz <= BAND[1])))


def timed(fn):
    """CPU time of this process (the FMUs run in it): steadier than wall time on a shared machine."""
    t0 = time.process_time()
    out = fn()
    return time.process_time() - t0, out


def step_costs(fmus: Path, tmp: Path, n: int):
    """Per master step [us], through drive() and run_excitation() (partial record on disk), start-up excluded.

    Start-up (extract, instantiate, initialize, terminate, free) is timed with a 16-step run and
    subtracted; best of two runs each.
    """
    cases = [
        ("StagePlant.fmu, friction and mismatch off", "StagePlant.fmu", "command_m", "position_m", FS, LINEAR),
        ("StagePlant.fmu, linear + measurement noise", "StagePlant.fmu", "command_m", "position_m", FS,
         {**LINEAR, "noise_std_m": 1e-8}),
        ("StagePlant.fmu, defaults (friction on, 1.25 us sub-steps)", "StagePlant.fmu", "command_m", "position_m",
         FS, {}),
        ("AcmeServo.fmu (vendor, RK4 on 5 us sub-steps) at 20 kHz", "AcmeServo.fmu", "pos_ref", "pos_enc", 20e3, {}),
    ]
    rows = []
    for label, name, i, o, fs, params in cases:
        info = inspect_fmu(fmus / name, role="plant", inputs=[i], outputs=[o], parameters=list(params))
        exc = multisine((0.0, fs / 2), amplitude=500e-6, sample_rate_hz=fs, period_samples=P,
                        n_periods=max(1, n // P - 1))

        def best(fn, repeats=2):
            return min(timed(fn)[0] for _ in range(repeats))

        t0 = best(lambda: drive(info, exc.u[:16], 1 / fs, plant_input=i, plant_output=o, plant_params=params))
        t_drive = best(lambda: drive(info, exc.u, 1 / fs, plant_input=i, plant_output=o, plant_params=params))
        t_sweep = best(lambda: run_excitation(info, exc, plant_input=i, plant_output=o, plant_params=params,
                                         partial=tmp / "bench_partial.csv", meta={}, output_limit=None,
                                         progress=lambda _m: None))
        rows.append((label, exc.u.size, t0, 1e6 * (t_drive - t0) / exc.u.size, 1e6 * (t_sweep - t0) / exc.u.size))
    return rows


def record_lengths(fmus: Path, tmp: Path, lengths):
    info = inspect_fmu(fmus / "StagePlant.fmu", role="plant", inputs=["command_m"], outputs=["position_m"])
    plant = zoh(ContinuousModel.from_data(load_model()), FS)
    rows, last = [], None
    for K in lengths:
        exc = multisine((0.0, FS / 2), amplitude=500e-6, sample_rate_hz=FS, period_samples=P, n_periods=K)
        sigma = float(np.sqrt(np.mean(plant.simulate(exc.u)[P:] ** 2))) / 10 ** (SNR_DB / 20)
        params = {**LINEAR, "noise_std_m": sigma, "noise_seed": 1}
        t_sweep, y = timed(lambda: run_excitation(info, exc, plant_input="command_m", plant_output="position_m",
                                             plant_params=params, partial=tmp / "bench_partial.csv", meta={},
                                             output_limit=None, progress=lambda _m: None))
        t_frf, frf = timed(lambda: from_excitation(exc, y))
        t_era, res = timed(lambda: identify(frf, order=10, n_bootstrap=0, band_hz=BAND))
        t_boot, _ = timed(lambda: identify(frf, order=10, n_bootstrap=20, band_hz=BAND))
        model_d = idn.discrete(res.model, FS)
        t_step, y_step = timed(lambda: drive(info, np.full(300, 27e-6), 1 / FS, plant_input="command_m",
                                             plant_output="position_m", plant_params=params))

        def files():
            save_model(res.model, tmp / "m.json")
            idn.write_frf_csv(tmp / "m_frf.csv", frf, model_d)
            idn.bode_figure(tmp / "m_fig03.png", frf, [("model", model_d)], band_hz=BAND, min_coherence=0.9,
                            title="bench")
            idn.step_figure(tmp / "m_fig04.png", np.arange(300) / FS,
                            [("plant", y_step), ("model", model_d.simulate(np.full(300, 27e-6)))], step_m=27e-6,
                            title="bench")

        t_files, _ = timed(files)
        pole, frf_err, trusted = errors(res.model, frf)
        rows.append((K, exc.u.size, t_sweep, t_frf, t_era, (t_boot - t_era) / 20, t_step, t_files, pole, frf_err,
                     trusted))
        last = frf
    return rows, last


def hankel_sizes(frf, sizes):
    rows = []
    for n in sizes:
        t, res = timed(lambda: identify(frf, order=10, n_bootstrap=0, hankel_rows=n, hankel_cols=n, band_hz=BAND))
        pole, frf_err, _ = errors(res.model, frf)
        rows.append((n, t, pole, frf_err))
    return rows


def report(steps, lengths, hankel, n_step) -> str:
    out = [
        "# `ffc identify` through an FMU: cost against record length and Hankel size",
        "",
        "Generated by `benchmarks/bench_identify.py`; do not edit by hand. The library alone (no FMU) is in",
        "the section written by `benchmarks/bench_sysid.py` above.",
        "",
        f"Machine: {platform.machine()}, Python {platform.python_version()}, numpy {np.__version__}, "
        f"scipy {scipy.__version__}, OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}, "
        f"{os.cpu_count()} CPUs shared with other jobs. Times are CPU time of the benchmark process",
        "(`time.process_time`; the pythonfmu slaves run inside it), which other jobs disturb less than wall",
        "time; single runs unless noted.",
        "",
        "## Sweep cost per master step",
        "",
        f"About {n_step} steps of a multisine; `drive` is the master alone, `run_excitation` adds the partial",
        f"record appended to disk (and fsync'ed) every period ({P} samples). Start-up = extract, instantiate,",
        "initialize, terminate and free one instance (subtracted from the per-step figures). Best of 2.",
        "",
        "| plant | steps | start-up [s] | drive [us/step] | run_excitation [us/step] |",
        "|---|---:|---:|---:|---:|",
    ]
    for label, n, t0, td, ts in steps:
        out.append(f"| {label} | {n} | {t0:.2f} | {td:.1f} | {ts:.1f} |")
    out += [
        "",
        f"## One identification against record length (P = {P}, order 10, Hankel 400 x 400)",
        "",
        f"StagePlant.fmu with friction and mismatch off and {SNR_DB:g} dB output noise (its `noise_std_m`, seed 1).",
        "Sweep = 1 settling + K measured periods through the master; bootstrap per replicate; step = the 27 um",
        "step through the FMU (300 steps); files = model, FRF CSV and both figures. Errors against Table I:",
        f"pole = largest natural-frequency error; FRF = largest |G/G_I - 1| on bins with coherence >= 0.9 in "
        f"{BAND[0]:g} Hz - {BAND[1] / 1e3:g} kHz (trusted = their share of the band).",
        "",
        "| periods K | steps | sweep [s] | FRF [ms] | ERA [ms] | bootstrap [ms/replicate] | step [s] | files [s] | "
        "pole err [%] | FRF err [%] | trusted [%] |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for K, N, ts, tf, te, tb, tstep, tfile, pe, fe, tr in lengths:
        out.append(f"| {K} | {N} | {ts:.2f} | {1e3 * tf:.1f} | {1e3 * te:.0f} | {1e3 * tb:.0f} | {tstep:.2f} | "
                   f"{tfile:.2f} | {100 * pe:.3f} | {100 * fe:.2f} | {100 * tr:.0f} |")
    out += [
        "",
        f"## ERA against Hankel size (the K = {lengths[-1][0]} record above)",
        "",
        "| rows = cols | identify, no bootstrap [ms] | pole err [%] | FRF err [%] |",
        "|---:|---:|---:|---:|",
    ]
    for n, t, pe, fe in hankel:
        out.append(f"| {n} | {1e3 * t:.0f} | {100 * pe:.3f} | {100 * fe:.2f} |")
    out += [
        "",
        "How to read: the sweep is the whole cost of `ffc identify` on an FMU. It is linear in the record",
        "length at a fixed cost per step that depends on the plant (friction sub-steps and RK4 sub-steps are",
        "Python loops inside the slave), so choose the record by the accuracy it buys: the FRF error falls",
        "about as 1/sqrt(K) while the cost grows as K, until the Hankel size sets a floor (one seed here;",
        "the bench_sysid section has the worst of five). Everything after the sweep is independent of the",
        "record length except the FRF (O(N), milliseconds) and is dominated by the Hankel SVD and the",
        "figures. The partial record costs the formatting of one CSV row per step (a few us).",
        "",
    ]
    return "\n".join(out)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="ffc-bench-") as tmp:
        tmp = Path(tmp)
        build_all(tmp, progress=lambda _m: None)
        build_script(ROOT / "tests" / "vendor" / "acme_servo_slave.py", tmp, name="AcmeServo")
        n_step = 8192 if args.quick else 32768
        steps = step_costs(tmp, tmp, n_step)
        lengths, frf = record_lengths(tmp, tmp, (2, 8) if args.quick else (2, 8, 32, 64))
        hankel = hankel_sizes(frf, (100, 400) if args.quick else (100, 200, 400, 800))
    text = report(steps, lengths, hankel, n_step)
    print(text)
    print(f"wrote {update_section('identify', text)}")


if __name__ == "__main__":
    main()
