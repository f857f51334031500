"""The two sources of an identification: an experiment on a plant FMU, or a measured record.

* **An FMU** (:func:`from_fmu`): a full-band Schroeder multisine (0, fs / 2) --
  the inverse-FFT route of :func:`ffcore.sysid.identify` needs every DFT bin
  up to Nyquist -- is applied through the co-simulation master
  (:func:`ffc.cosim.experiment.run_excitation`) and the response is read
  period by period (:func:`ffcore.frf.from_excitation`). While it runs, the
  record so far is appended to ``MODEL_partial.csv``: an experiment that is
  interrupted (Ctrl-C) or fails keeps its data, and ``ffc identify --data
  MODEL_partial.csv`` identifies from its whole periods.
* **A CSV record** (:func:`from_data`, :mod:`ffc.identification.records`).

This module does not import fmpy (``--data`` works without it).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

from ffcore.errors import IdentificationError
from ffcore.excitation import check_band, multisine
from ffcore.frf import from_excitation
from ffcore.spec import HANKEL_SIZE, PLANT_INPUT, PLANT_OUTPUT

from ..common import parse_assignments
from .options import IdentifyOptions
from .records import check_steady, frf_from_record, read_record

__all__ = ["Acquired", "from_data", "from_fmu", "parse_band", "check_order", "DEFAULTS"]

DEFAULTS = {"input_fmu": PLANT_INPUT, "output_fmu": PLANT_OUTPUT, "input_data": "input", "output_data": "output",
            "period_samples": 8192, "settle_periods": 1}


def parse_band(text: str | None, sample_rate_hz: float):
    """``--band LOW:HIGH`` [Hz] as a checked pair (below Nyquist), or None."""
    if text is None:
        return None
    lo, sep, hi = text.partition(":")
    try:
        band = (float(lo), float(hi)) if sep else None
    except ValueError:
        band = None
    if band is None:
        raise IdentificationError(f"--band {text!r} must look like LOW:HIGH in Hz, e.g. 100:15000")
    try:
        return check_band(band, sample_rate_hz)
    except IdentificationError as err:
        raise IdentificationError(f"--band {text}: {err}") from None


def check_order(order: int | None, period_samples: int, hankel: int | None, relative_degree: int = 1) -> None:
    """Refuse, before any sweep, what the fit after it would refuse: an order the impulse response of
    one period cannot carry, a Hankel size beyond it, a relative degree above the order."""
    if hankel is not None and 2 * hankel + 1 > period_samples:
        raise IdentificationError(
            f"--hankel {hankel} needs at least {2 * hankel + 1} impulse-response samples; --period-samples "
            f"{period_samples} gives {period_samples}: lower --hankel (at most {(period_samples - 1) // 2}) or "
            f"raise --period-samples")
    if order is None:
        return
    if relative_degree > order:
        raise IdentificationError(f"--relative-degree {relative_degree} exceeds --order {order}: a model of "
                                  f"order {order} has at most {order} more poles than zeros")
    rows = min(HANKEL_SIZE if hankel is None else hankel, (period_samples - 1) // 2)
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
    plant_step: object = None      # ffc.cosim.experiment.plant_step for an FMU run


def from_data(opts: IdentifyOptions, progress) -> Acquired:
    """The frequency response of the measured record ``opts.data``."""
    if opts.plant_param:
        raise IdentificationError("--plant-param needs a PLANT.fmu, not --data")
    in_name, out_name = opts.input or DEFAULTS["input_data"], opts.output or DEFAULTS["output_data"]
    rec = read_record(Path(opts.data), input_name=in_name, output_name=out_name, sample_rate_hz=opts.sample_rate)
    fs = rec.sample_rate_hz
    P = opts.period_samples or _header_int(rec.meta, "period_samples", DEFAULTS["period_samples"], opts.data)
    settle = (opts.settle_periods if opts.settle_periods is not None
              else _header_int(rec.meta, "settle_periods", DEFAULTS["settle_periods"], opts.data))
    band = parse_band(opts.band, fs)
    check_order(opts.order, P, opts.hankel, opts.relative_degree)
    frf, route = frf_from_record(rec, period_samples=P, settle_periods=settle)
    progress(f"{opts.data}: {rec.u.size} samples at {fs:g} Hz; {route}")
    source = {"source": "data", "data_file": Path(opts.data).name, "input": in_name, "output": out_name,
              "frf_route": route, "record_samples": int(rec.u.size), "period_samples": P,
              "settle_periods": settle, "record_header": rec.meta}
    return Acquired(frf, fs, band, source, in_name, out_name)


def _cosim():
    """ffc.cosim, imported on first use: fmpy is an optional extra and ``--data`` (and every other
    subcommand) must run without it."""
    try:
        from .. import cosim
        from ..cosim import experiment
    except ImportError as exc:
        raise IdentificationError(f"ffc identify PLANT.fmu needs fmpy ({exc}); install it with "
                                  "pip install 'ffcore[fmi]', or identify a measured record with --data") from None
    return cosim, experiment


def from_fmu(opts: IdentifyOptions, files, progress) -> Acquired:
    """A full-band multisine on the FMU ``opts.plant`` through the master, and its frequency response."""
    cosim, experiment = _cosim()
    in_name, out_name = opts.input or DEFAULTS["input_fmu"], opts.output or DEFAULTS["output_fmu"]
    plant_params = parse_assignments(opts.plant_param, "--plant-param")
    fs = opts.sample_rate or 100e3
    P = opts.period_samples or DEFAULTS["period_samples"]
    settle = DEFAULTS["settle_periods"] if opts.settle_periods is None else opts.settle_periods
    band = parse_band(opts.band, fs)
    check_order(opts.order, P, opts.hankel, opts.relative_degree)
    info = cosim.inspect_fmu(opts.plant, role="plant", inputs=[in_name], outputs=[out_name], parameters=list(plant_params))
    exc = multisine((0.0, fs / 2), amplitude=opts.amplitude, sample_rate_hz=fs, period_samples=P,
                    n_periods=opts.periods, settle_periods=settle, phases=opts.phases, seed=opts.seed)
    meta = {"ffc identify record of": info.path.name, "input": in_name, "output": out_name,
            "sample_rate_hz": repr(fs), "excitation": "multisine (0, fs/2)", "phases": opts.phases,
            "amplitude": repr(opts.amplitude), "period_samples": P, "settle_periods": settle,
            "n_periods": opts.periods, "plant_params": " ".join(f"{k}={v}" for k, v in plant_params.items())}
    limit = 1e4 * opts.amplitude if opts.output_limit is None else opts.output_limit
    progress(f"sweep of {info.path.name} ({in_name} -> {out_name}): multisine 0-{fs / 2:g} Hz, amplitude "
             f"{opts.amplitude:g}, {settle} + {opts.periods} periods of {P} samples = {exc.u.size} steps of "
             f"{1e6 / fs:g} us; record kept in {files['partial']} while it runs")
    try:
        y = experiment.run_excitation(info, exc, plant_input=in_name, plant_output=out_name, plant_params=plant_params,
                            partial=files["partial"], meta=meta, output_limit=limit or None, progress=progress)
    except experiment.ExcitationInterrupted as stop:
        print(f"ffc identify: sweep interrupted after {stop.samples} of {stop.total} samples "
              f"({max(0, stop.samples // P - settle)} whole measured periods); the partial record is kept in "
              f"{stop.path} (ffc identify --data {stop.path} --out ... identifies from its whole periods)",
              file=sys.stderr)
        raise KeyboardInterrupt from None
    try:
        check_steady(y, period_samples=P, settle_periods=settle, what=f"the output {out_name!r} of {info.name}")
    except IdentificationError as err:
        raise IdentificationError(f"{err}; the record is kept in {files['partial']}") from None
    route = f"multisine: {opts.periods} periods of {P} samples after {settle} settling"
    source = {"source": "fmu", "plant_fmu": info.path.name, "fmu_model_name": info.md.modelName,
              "fmu_guid": info.md.guid, "input": in_name, "output": out_name,
              "plant_params": {k: _number(v) for k, v in plant_params.items()}, "frf_route": route,
              "excitation": {"kind": exc.kind, "band_hz": [0.0, fs / 2], "amplitude": opts.amplitude,
                             "sample_rate_hz": fs, "period_samples": P, "n_periods": opts.periods,
                             "settle_periods": settle, "phases": opts.phases, "n_samples": int(exc.u.size)}}
    return Acquired(from_excitation(exc, y), fs, band, source, in_name, out_name, info, plant_params, experiment.plant_step)
