"""``ffc identify``: sweep a plant FMU (or read a measured record), ERA, model file and the paper's figures.

Semantics of the frequency options (documented in ``--help`` and docs/design/identification.md):

* The excitation always covers the full band (0, fs / 2): ERA by inverse FFT
  needs every DFT bin up to Nyquist (:func:`ffcore.era.impulse_from_frf`), and
  the least-squares route needs an input with energy everywhere too.
* ``--band LOW:HIGH`` is the band where the fit is judged and reported (the
  fit error in the summary and the model file, the shaded band of Fig. 3).
  It must lie below Nyquist.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, replace
from pathlib import Path

from ffcore.errors import FFCoreError, IdentificationError
from ffcore.spec import HANKEL_SIZE as DEFAULT_HANKEL_SIZE
from ffcore.spec import PLANT_INPUT, PLANT_OUTPUT

from ..common import add_quiet_option, int_at_least, parse_assignments, positive_float
from ..outdir import StagedOutput, check_writable
from ..progress import Progress

DEFAULTS = {"input_fmu": PLANT_INPUT, "output_fmu": PLANT_OUTPUT, "input_data": "input", "output_data": "output",
            "period_samples": 8192, "settle_periods": 1}


def register(sub) -> None:
    p = sub.add_parser(
        "identify", help="identify a pole/zero model from a plant FMU (sine sweep) or a measured record",
        description="Run a full-band multisine on a plant FMU through the co-simulation master (or read a measured "
                    "record with --data), estimate the frequency response with coherence, fit a model by ERA and "
                    "write MODEL.json (ffcore.model/1), MODEL_frf.csv, MODEL_fig03_bode.png (measurement vs model) "
                    "and MODEL_fig04_step_27um.png (step of plant and model), all or nothing. While the sweep runs "
                    "its record is kept in MODEL_partial.csv (removed on success; kept if interrupted or failed).",
)
    p.add_argument("plant", nargs="?", metavar="PLANT.fmu", help="plant FMU (co-simulation, FMI 2 or 3)")
    p.add_argument("--data", metavar="FILE.csv", help="measured record instead of an FMU: columns time_s, input, "
                                                       "output (names via --input/--output)")
    p.add_argument("--out", metavar="MODEL.json", required=True, help="model file to write (other files beside it)")
    p.add_argument("--input", metavar="NAME", help="FMU input variable / CSV input column "
                                                   f"(default {PLANT_INPUT} for an FMU, input for --data)")
    p.add_argument("--output", metavar="NAME", help="FMU output variable / CSV output column "
                                                    f"(default {PLANT_OUTPUT} for an FMU, output for --data)")
    p.add_argument("--plant-param", action="append", default=[], metavar="NAME=VALUE",
                   help="set an FMU parameter before the sweep (repeatable), e.g. coulomb_n=0 on the built-in plant")
    p.add_argument("--amplitude", type=positive_float, default=500e-6, metavar="A",
                   help="peak of the multisine command [input unit, m] (default 500e-6); friction distorts small sweeps")
    p.add_argument("--sample-rate", type=positive_float, default=None, metavar="HZ",
                   help="master step / sample rate [Hz] (default 100e3; --data: from time_s). Sample a plant with "
                        "its own digital loop at that loop's rate")
    p.add_argument("--period-samples", type=int_at_least(1), default=None, metavar="P",
                   help="samples per multisine period (resolution fs / P; the impulse response must decay within "
                        "P samples) (default 8192; --data: the file's header, else 8192)")
    p.add_argument("--periods", type=int_at_least(1), default=16, metavar="K", help="measured periods, the averages (default 16)")
    p.add_argument("--settle-periods", type=int_at_least(0), default=None, metavar="S",
                   help="periods applied before measuring (default 1; --data: the file's header, else 1)")
    p.add_argument("--phases", choices=("schroeder", "random"), default="schroeder", help="multisine phases (default schroeder)")
    p.add_argument("--band", metavar="LOW:HIGH", default=None,
                   help="band [Hz] where the fit is judged and reported (the excitation always covers 0 to fs/2, "
                        "which ERA needs); default all excited frequencies")
    p.add_argument("--order", type=int_at_least(1), default=None, metavar="N",
                   help="model order (default: the order the Hankel singular values suggest, printed)")
    p.add_argument("--relative-degree", type=int_at_least(0), default=1, metavar="R",
                   help="poles minus zeros of the model (default 1, the paper's; a rigid body under PD: 2)")
    p.add_argument("--hankel", type=int_at_least(1), default=None, metavar="ROWS",
                   help=f"Hankel rows = columns (default min({DEFAULT_HANKEL_SIZE}, (P - 1) // 2))")
    p.add_argument("--min-coherence", type=float, default=0.9, metavar="GAMMA2",
                   help="bins below it are left out of the fit report (default 0.9)")
    p.add_argument("--bootstrap", type=int_at_least(0), default=20, metavar="N",
                   help="bootstrap replicates for the zero confidence (default 20; 0: off)")
    p.add_argument("--seed", type=int, default=0, help="seed of the bootstrap and of --phases random (default 0)")
    p.add_argument("--step", type=positive_float, default=27e-6, metavar="M",
                   help="step height for Fig. 4 [input unit, m] (default 27e-6, the paper's)")
    p.add_argument("--step-duration", type=positive_float, default=3e-3, metavar="S", help="Fig. 4 duration [s] (default 3e-3)")
    p.add_argument("--compare", metavar="FILE|paper", default=None,
                   help="also draw this model in both figures ('paper': Table I)")
    p.add_argument("--output-limit", type=float, default=None, metavar="M",
                   help="stop the sweep when |output| exceeds this (default 1e4 x amplitude; 0: off)")
    p.add_argument("--name", default=None, help="model name in the file (default: the file's stem)")
    add_quiet_option(p)
    p.set_defaults(func=run)




def parse_band(text: str | None, sample_rate_hz: float):
    from ffcore.excitation import check_band

    if text is None:
        return None
    lo, sep, hi = text.partition(":")
    try:
        band = (float(lo), float(hi)) if sep else None
    except ValueError:
        band = None
    if band is None:
        raise argparse.ArgumentTypeError(f"--band {text!r} must look like LOW:HIGH in Hz, e.g. 100:15000")
    try:
        return check_band(band, sample_rate_hz)
    except IdentificationError as err:
        raise IdentificationError(f"--band {text}: {err}") from None


def check_order(order: int | None, period_samples: int, hankel: int | None) -> None:
    """Refuse, before any sweep, an order the impulse response of one period cannot carry."""
    if order is None:
        return
    rows = min(DEFAULT_HANKEL_SIZE if hankel is None else hankel, (period_samples - 1) // 2)
    if rows < order:
        raise IdentificationError(
            f"--order {order} needs a Hankel matrix of at least {order} x {order}, i.e. at least {2 * order + 1} "
            f"impulse-response samples; --period-samples {period_samples} gives {period_samples} samples and at most "
            f"{rows} Hankel rows{'' if hankel is None else f' (--hankel {hankel})'}: raise --period-samples or "
            f"lower --order")


def _number(text: str):
    try:
        return float(text)
    except ValueError:
        return text


def _header_int(meta: dict, key: str, default: int, path) -> int:
    try:
        return int(meta.get(key, default))
    except ValueError:
        raise IdentificationError(f"{path}: header line '# {key}: {meta[key]}' is not an integer") from None


@dataclass
class Acquired:
    """What the two sources hand to the identification."""

    frf: object                    # ffcore.frf.FrequencyResponse
    sample_rate_hz: float
    band: tuple[float, float] | None
    source: dict
    in_name: str
    out_name: str
    info: object = None            # FMUInfo for an FMU run
    plant_params: dict | None = None
    plant_step: object = None      # ffc.cosim.sweep.plant_step for an FMU run


def from_data(args, progress) -> Acquired:
    from .. import identification as idn

    if args.plant_param:
        raise argparse.ArgumentTypeError("--plant-param needs a PLANT.fmu, not --data")
    in_name, out_name = args.input or DEFAULTS["input_data"], args.output or DEFAULTS["output_data"]
    rec = idn.read_record(Path(args.data), input_name=in_name, output_name=out_name, sample_rate_hz=args.sample_rate)
    fs = rec.sample_rate_hz
    P = args.period_samples or _header_int(rec.meta, "period_samples", DEFAULTS["period_samples"], args.data)
    settle = (args.settle_periods if args.settle_periods is not None
              else _header_int(rec.meta, "settle_periods", DEFAULTS["settle_periods"], args.data))
    band = parse_band(args.band, fs)
    check_order(args.order, P, args.hankel)
    frf, route = idn.frf_from_record(rec, period_samples=P, settle_periods=settle)
    progress(f"{args.data}: {rec.u.size} samples at {fs:g} Hz; {route}")
    source = {"source": "data", "data_file": Path(args.data).name, "input": in_name, "output": out_name,
              "frf_route": route, "record_samples": int(rec.u.size), "period_samples": P,
              "settle_periods": settle, "record_header": rec.meta}
    return Acquired(frf, fs, band, source, in_name, out_name)


def _cosim():
    """ffc.cosim, imported on first use: fmpy is an optional extra and ``--data`` (and every other
    subcommand) must run without it."""
    try:
        from .. import cosim
        from ..cosim import sweep
    except ImportError as exc:
        raise IdentificationError(f"ffc identify PLANT.fmu needs fmpy ({exc}); install it with "
                                  "pip install 'ffcore[fmu]', or identify a measured record with --data") from None
    return cosim, sweep


def from_fmu(args, files, progress) -> Acquired:
    from ffcore.excitation import multisine
    from ffcore.frf import from_excitation

    from .. import identification as idn

    cosim, sweep = _cosim()
    in_name, out_name = args.input or DEFAULTS["input_fmu"], args.output or DEFAULTS["output_fmu"]
    plant_params = parse_assignments(args.plant_param, "--plant-param")
    fs = args.sample_rate or 100e3
    P = args.period_samples or DEFAULTS["period_samples"]
    settle = DEFAULTS["settle_periods"] if args.settle_periods is None else args.settle_periods
    band = parse_band(args.band, fs)
    check_order(args.order, P, args.hankel)
    info = cosim.inspect_fmu(args.plant, role="plant", inputs=[in_name], outputs=[out_name], parameters=list(plant_params))
    exc = multisine((0.0, fs / 2), amplitude=args.amplitude, sample_rate_hz=fs, period_samples=P,
                    n_periods=args.periods, settle_periods=settle, phases=args.phases, seed=args.seed)
    meta = {"ffc identify record of": info.path.name, "input": in_name, "output": out_name,
            "sample_rate_hz": repr(fs), "excitation": "multisine (0, fs/2)", "phases": args.phases,
            "amplitude": repr(args.amplitude), "period_samples": P, "settle_periods": settle,
            "n_periods": args.periods, "plant_params": " ".join(f"{k}={v}" for k, v in plant_params.items())}
    limit = 1e4 * args.amplitude if args.output_limit is None else args.output_limit
    progress(f"sweep of {info.path.name} ({in_name} -> {out_name}): multisine 0-{fs / 2:g} Hz, amplitude "
             f"{args.amplitude:g}, {settle} + {args.periods} periods of {P} samples = {exc.u.size} steps of "
             f"{1e6 / fs:g} us; record kept in {files['partial']} while it runs")
    try:
        y = sweep.run_sweep(info, exc, plant_input=in_name, plant_output=out_name, plant_params=plant_params,
                            partial=files["partial"], meta=meta, output_limit=limit or None, progress=progress)
    except sweep.SweepInterrupted as stop:
        print(f"ffc identify: sweep interrupted after {stop.samples} of {stop.total} samples "
              f"({max(0, stop.samples // P - settle)} whole measured periods); the partial record is kept in "
              f"{stop.path} (ffc identify --data {stop.path} --out ... identifies from its whole periods)",
              file=sys.stderr)
        raise KeyboardInterrupt from None
    try:
        idn.check_steady(y, period_samples=P, settle_periods=settle, what=f"the output {out_name!r} of {info.name}")
    except IdentificationError as err:
        raise IdentificationError(f"{err}; the record is kept in {files['partial']}") from None
    route = f"multisine: {args.periods} periods of {P} samples after {settle} settling"
    source = {"source": "fmu", "plant_fmu": info.path.name, "fmu_model_name": info.md.modelName,
              "fmu_guid": info.md.guid, "input": in_name, "output": out_name,
              "plant_params": {k: _number(v) for k, v in plant_params.items()}, "frf_route": route,
              "excitation": {"kind": exc.kind, "band_hz": [0.0, fs / 2], "amplitude": args.amplitude,
                             "sample_rate_hz": fs, "period_samples": P, "n_periods": args.periods,
                             "settle_periods": settle, "phases": args.phases, "n_samples": int(exc.u.size)}}
    return Acquired(from_excitation(exc, y), fs, band, source, in_name, out_name, info, plant_params, sweep.plant_step)


def fit(args, acq: Acquired, name: str):
    import numpy as np

    from ffcore.sysid import identify

    frf, band = acq.frf, acq.band
    if not frf.trusted(args.min_coherence, band).any():
        where = f"in --band {band[0]:g}:{band[1]:g} Hz " if band else ""
        raise IdentificationError(
            f"no frequency {where}has coherence >= {args.min_coherence:g} (largest {np.nanmax(frf.coherence):.3g} "
            f"over {frf.n_averages} averages): the output is not the linear response to the excitation (noise, "
            f"drift, a diverging plant or a strong nonlinearity); average more periods, raise --amplitude, or "
            f"lower --min-coherence to accept it")
    hankel = {} if args.hankel is None else {"hankel_rows": args.hankel, "hankel_cols": args.hankel}
    return identify(frf, order=args.order, relative_degree=args.relative_degree, min_coherence=args.min_coherence,
                    band_hz=band, n_bootstrap=args.bootstrap if frf.n_averages >= 2 else 0, seed=args.seed,
                    name=name, **hankel)


def write_outputs(args, acq: Acquired, result, model, files, compare, progress) -> None:
    """Fig. 4's step of the plant (FMU run, or the data's own impulse response) and of the model; then all files."""
    import numpy as np

    from ffcore import save_model

    from .. import identification as idn

    fs = acq.sample_rate_hz
    n_step = max(2, int(round(args.step_duration * fs)))
    if acq.info is not None:
        progress(f"step of {args.step * 1e6:g} um through {acq.info.path.name}: {n_step} steps")
        y_plant = acq.plant_step(acq.info, args.step, n_step, fs, plant_input=acq.in_name,
                                 plant_output=acq.out_name, plant_params=acq.plant_params)
        plant_label = f"plant ({acq.info.path.name})"
    else:
        h = result.impulse.markov
        n_step = min(n_step, h.size)
        y_plant = args.step * np.cumsum(h[:n_step])
        plant_label = "data (sum of the measured impulse response)"
    t = np.arange(n_step) / fs
    step_in = np.full(n_step, args.step)
    model_d = idn.discrete(model, fs)
    step_lines = [(plant_label, y_plant), (f"model, order {result.order}", model_d.simulate(step_in))]
    bode_models = [(f"model, order {result.order} (ZOH at {fs / 1e3:g} kHz)", model_d)]
    if compare is not None:
        cmp_d = idn.discrete(compare[1], fs)
        step_lines.append((compare[0], cmp_d.simulate(step_in)))
        bode_models.append((compare[0], cmp_d))
    with StagedOutput(files["model"].parent) as stage:
        save_model(model, stage.file(files["model"].name))
        idn.write_frf_csv(stage.file(files["frf"].name), acq.frf, model_d)
        idn.bode_figure(stage.file(files["bode"].name), acq.frf, bode_models, band_hz=acq.band,
                        min_coherence=args.min_coherence,
                        title=f"Fig. 3: measured frequency response vs identified model ({model.name})")
        idn.step_figure(stage.file(files["step"].name), t, step_lines, step_m=args.step,
                        title=f"Fig. 4: {args.step * 1e6:g} um step response, plant and model ({model.name})")


def run(args) -> int:
    import numpy as np

    from ffcore import load_model

    from .. import identification as idn

    progress = Progress(quiet=args.quiet)
    if (args.plant is None) == (args.data is None):
        raise argparse.ArgumentTypeError("give either PLANT.fmu or --data FILE.csv (one of them)")
    if not (0.0 <= args.min_coherence <= 1.0):
        raise argparse.ArgumentTypeError(f"--min-coherence {args.min_coherence!r} must be in [0, 1]")
    out = Path(args.out)
    check_writable(out.parent)
    files = idn.output_files(out, args.step)
    compare = None
    if args.compare:
        compare = ("Table I (paper)" if args.compare == "paper" else Path(args.compare).name,
                   load_model(None if args.compare == "paper" else args.compare))
    # each source's own errors say where a sweep's record is kept
    acq = from_data(args, progress) if args.data is not None else from_fmu(args, files, progress)
    try:
        result = fit(args, acq, args.name or out.stem)
        progress(f"FRF: {acq.frf.n_averages} averages, {int(acq.frf.excited.sum())} bins; order {result.order} "
                 f"({'given' if args.order else 'suggested'}; the Hankel singular values suggest "
                 f"{result.suggested_order})")
        print(result.summary())
        fit_max, fit_rms = idn.model_fit(acq.frf, idn.discrete(result.model, acq.sample_rate_hz),
                                         min_coherence=args.min_coherence, band_hz=acq.band)
        print(f"saved model (ZOH at {acq.sample_rate_hz / 1e3:g} kHz) vs measurement, trusted bins"
              f"{f' in {acq.band[0]:g}-{acq.band[1]:g} Hz' if acq.band else ''}: max {100 * fit_max:.2f} %, "
              f"rms {100 * fit_rms:.2f} %")
        model = replace(result.model, identification={
            **result.model.identification, "tool": "ffc identify", **acq.source,
            "report_band_hz": list(acq.band) if acq.band else None, "step_m": args.step,
            "model_fit_error_max": fit_max if np.isfinite(fit_max) else None,
            "model_fit_error_rms": fit_rms if np.isfinite(fit_rms) else None})
        write_outputs(args, acq, result, model, files, compare, progress)
    except FFCoreError as err:
        if acq.info is not None:
            raise type(err)(f"{err}; the sweep's record is kept in {files['partial']}: rerun with --data "
                            f"{files['partial']} to identify without sweeping again") from None
        raise
    if acq.info is not None:
        files["partial"].unlink(missing_ok=True)
    for key in ("model", "frf", "bode", "step"):
        progress(f"wrote {files[key]}")
    return 0
