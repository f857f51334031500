"""Identification as ``ffc identify`` runs it: acquire a frequency response, fit a model by ERA, write it.

* :mod:`.options`: :class:`IdentifyOptions`, what one identification is asked to do.
* :mod:`.acquire`: the two sources, an experiment on a plant FMU through the master
  (:mod:`ffc.cosim.experiment`) or a measured record (:mod:`.records`).
* :mod:`.outputs`: the model file, ``MODEL_frf.csv`` and the paper's Fig. 3 and Fig. 4.
* :func:`run_identification`: the whole pipeline, with the numerics of :mod:`ffcore.sysid`.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from ffcore import load_model, save_model
from ffcore.errors import FFCoreError, IdentificationError
from ffcore.sysid import identify

from ..outdir import StagedOutput, check_writable
from .acquire import Acquired, from_data, from_fmu
from .options import IdentifyOptions
from .outputs import bode_figure, discrete, model_fit, model_step, output_files, step_figure, write_frf_csv

__all__ = ["IdentifyOptions", "run_identification", "fit", "write_outputs"]


def fit(opts: IdentifyOptions, acq: Acquired, name: str):
    """ERA on the frequency response, after checking that some bin in the band is trusted."""
    frf, band = acq.frf, acq.band
    if not frf.trusted(opts.min_coherence, band).any():
        where = f"in --band {band[0]:g}:{band[1]:g} Hz " if band else ""
        raise IdentificationError(
            f"no frequency {where}has coherence >= {opts.min_coherence:g} (largest {np.nanmax(frf.coherence):.3g} "
            f"over {frf.n_averages} averages): the output is not the linear response to the excitation (noise, "
            f"drift, a diverging plant or a strong nonlinearity); average more periods, raise --amplitude, or "
            f"lower --min-coherence to accept it")
    hankel = {} if opts.hankel is None else {"hankel_rows": opts.hankel, "hankel_cols": opts.hankel}
    return identify(frf, order=opts.order, relative_degree=opts.relative_degree, min_coherence=opts.min_coherence,
                    band_hz=band, n_bootstrap=opts.bootstrap if frf.n_averages >= 2 else 0, seed=opts.seed,
                    name=name, **hankel)


def write_outputs(opts: IdentifyOptions, acq: Acquired, result, model, files, compare, progress) -> None:
    """Fig. 4's step of the plant (FMU run, or the data's own impulse response) and of the model; then all files."""
    fs = acq.sample_rate_hz
    n_step = max(2, int(round(opts.step_duration * fs)))
    if acq.info is not None:
        progress(f"step of {opts.step * 1e6:g} um through {acq.info.path.name}: {n_step} steps")
        y_plant = acq.plant_step(acq.info, opts.step, n_step, fs, plant_input=acq.in_name,
                                 plant_output=acq.out_name, plant_params=acq.plant_params)
        plant_label = f"plant ({acq.info.path.name})"
    else:
        h = result.impulse.markov
        n_step = min(n_step, h.size)
        y_plant = opts.step * np.cumsum(h[:n_step])
        plant_label = "data (sum of the measured impulse response)"
    t = np.arange(n_step) / fs
    step_in = np.full(n_step, opts.step)
    model_d = discrete(model, fs)
    step_lines = [(plant_label, y_plant), (f"model, order {result.order}", model_step(model_d, step_in))]
    bode_models = [(f"model, order {result.order} (ZOH at {fs / 1e3:g} kHz)", model_d)]
    if compare is not None:
        cmp_d = discrete(compare[1], fs)
        step_lines.append((compare[0], model_step(cmp_d, step_in)))
        bode_models.append((compare[0], cmp_d))
    with StagedOutput(files["model"].parent) as stage:
        save_model(model, stage.file(files["model"].name))
        write_frf_csv(stage.file(files["frf"].name), acq.frf, model_d)
        bode_figure(stage.file(files["bode"].name), acq.frf, bode_models, band_hz=acq.band,
                        min_coherence=opts.min_coherence,
                        title=f"Fig. 3: measured frequency response vs identified model ({model.name})")
        step_figure(stage.file(files["step"].name), t, step_lines, step_m=opts.step,
                        title=f"Fig. 4: {opts.step * 1e6:g} um step response, plant and model ({model.name})")


def run_identification(opts: IdentifyOptions, *, progress=print) -> dict[str, Path]:
    """Acquire, fit, write: the model file and the files beside it (all or nothing); returns their paths.

    The model's summary and its fit are printed on stdout, progress lines go to `progress`.
    """
    if (opts.plant is None) == (opts.data is None):
        raise IdentificationError("give either PLANT.fmu or --data FILE.csv (one of them)")
    if not (0.0 <= opts.min_coherence <= 1.0):
        raise IdentificationError(f"--min-coherence {opts.min_coherence!r} must be in [0, 1]")
    out = Path(opts.out)
    check_writable(out.parent)
    files = output_files(out, opts.step)
    compare = None
    if opts.compare:
        compare = ("Table I (paper)" if opts.compare == "paper" else Path(opts.compare).name,
                   load_model(None if opts.compare == "paper" else opts.compare))
    # each source's own errors say where a sweep's record is kept
    acq = from_data(opts, progress) if opts.data is not None else from_fmu(opts, files, progress)
    try:
        result = fit(opts, acq, opts.name or out.stem)
        progress(f"FRF: {acq.frf.n_averages} averages, {int(acq.frf.excited.sum())} bins; order {result.order} "
                 f"({'given' if opts.order else 'automatic'}; the largest Hankel singular-value gap is at "
                 f"{result.suggested_order})")
        print(result.summary())
        fit_max, fit_rms = model_fit(acq.frf, discrete(result.model, acq.sample_rate_hz),
                                         min_coherence=opts.min_coherence, band_hz=acq.band)
        print(f"saved model (ZOH at {acq.sample_rate_hz / 1e3:g} kHz) vs measurement, trusted bins"
              f"{f' in {acq.band[0]:g}-{acq.band[1]:g} Hz' if acq.band else ''}: max {100 * fit_max:.2f} %, "
              f"rms {100 * fit_rms:.2f} %")
        model = replace(result.model, identification={
            **result.model.identification, "tool": "ffc identify", **acq.source,
            "report_band_hz": list(acq.band) if acq.band else None, "step_m": opts.step,
            "model_fit_error_max": fit_max if np.isfinite(fit_max) else None,
            "model_fit_error_rms": fit_rms if np.isfinite(fit_rms) else None})
        write_outputs(opts, acq, result, model, files, compare, progress)
    except FFCoreError as err:
        if acq.info is not None:
            raise type(err)(f"{err}; the sweep's record is kept in {files['partial']}: rerun with --data "
                            f"{files['partial']} to identify without sweeping again") from None
        raise
    if acq.info is not None:
        files["partial"].unlink(missing_ok=True)
    return {key: files[key] for key in ("model", "frf", "bode", "step")}
