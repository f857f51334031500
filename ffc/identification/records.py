"""Measured records: reading a CSV record and its frequency response (``ffc identify --data``).

A CSV record has columns ``time_s``, input and output, and may start with
``# key: value`` lines (what :class:`ffc.cosim.experiment.PartialRecord`
writes while an experiment runs). A periodic input (period
``period_samples``) is read by whole periods after the settling periods,
exactly; any other input by Welch-averaged H1 with a Hann window
(``nperseg = period_samples``), which needs an input with energy in every bin
(e.g. random).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ffcore.errors import IdentificationError
from ffcore.frf import FrequencyResponse, h1

from ..csvio import read_table

__all__ = ["Record", "read_record", "frf_from_record", "is_periodic", "check_steady", "PERIODIC_RTOL", "MAX_GROWTH"]

#: an input repeats with period P when max |u[k + P] - u[k]| <= PERIODIC_RTOL max |u|
PERIODIC_RTOL = 1e-9
#: a periodic response whose last period's RMS exceeds the first's by this factor is diverging
MAX_GROWTH = 10.0


@dataclass(frozen=True, eq=False)
class Record:
    """Input/output samples at t_k = k / fs: u[k] held over [t_k, t_k+1), y[k] read at t_k."""

    u: np.ndarray
    y: np.ndarray
    sample_rate_hz: float
    meta: dict = field(default_factory=dict)


# --------------------------------------------------------------------------- records on disk


def read_record(path: Path, *, input_name: str, output_name: str, sample_rate_hz: float | None) -> Record:
    """A measured record from CSV: ``time_s`` (or `sample_rate_hz`), input and output columns.

    ``# key: value`` comment lines (as :class:`ffc.cosim.experiment.PartialRecord` writes) come back in ``meta``.

    Raises
    ------
    CSVError, IdentificationError
        Missing columns; a non-finite sample (named with its column, row and
        time); a time column that is not uniformly spaced or disagrees with
        `sample_rate_hz`.
    """
    path = Path(path)
    table = read_table(path, [input_name, output_name])
    cols = table.columns
    meta = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.startswith("#"):
            break
        key, sep, value = line[1:].partition(":")
        if sep:
            meta[key.strip()] = value.strip()
    u, y = cols[input_name], cols[output_name]
    for name, col in ((input_name, u), (output_name, y)):
        bad = np.flatnonzero(~np.isfinite(col))
        if bad.size:
            i = int(bad[0])
            when = f" (time_s = {float(cols['time_s'][i])!r})" if "time_s" in cols else ""
            raise IdentificationError(
                f"{path}: column {name!r} has a non-finite value {float(col[i])!r} at line {table.line(i)}{when}; "
                f"{bad.size} of {col.size} samples are not finite: remove or repair them")
    if "time_s" in cols:
        t = cols["time_s"]
        if t.size < 2:
            raise IdentificationError(f"{path}: {t.size} sample(s); a record needs many periods of data")
        dt = np.diff(t)
        step = float(np.median(dt))
        if not (step > 0 and np.all(np.abs(dt - step) <= 1e-6 * step)):
            k = int(np.argmax(np.abs(dt - step)))
            raise IdentificationError(
                f"{path}: time_s is not uniformly spaced: step {float(dt[k])!r} s from line {table.line(k)} to "
                f"{table.line(k + 1)}, median {step!r} s")
        fs = 1.0 / step
        if sample_rate_hz is not None and abs(fs - sample_rate_hz) > 1e-6 * sample_rate_hz:
            raise IdentificationError(
                f"{path}: time_s gives a sample rate of {fs:.9g} Hz but --sample-rate is {sample_rate_hz:g} Hz")
    elif sample_rate_hz is not None:
        fs = float(sample_rate_hz)
    else:
        raise IdentificationError(f"{path} has no time_s column: give --sample-rate")
    return Record(u=u, y=y, sample_rate_hz=float(fs), meta=meta)


def check_steady(y: np.ndarray, *, period_samples: int, settle_periods: int, what: str,
                 max_growth: float = MAX_GROWTH) -> None:
    """Refuse a periodic response whose level grows from period to period (a diverging plant).

    Compares the RMS of the last measured period with the first; a finite but
    exploding output would otherwise give a meaningless FRF and model.
    """
    P = period_samples
    start = settle_periods * P
    whole = (y.size - start) // P
    if whole < 2:
        return
    first = float(np.sqrt(np.mean(y[start:start + P] ** 2)))
    last = float(np.sqrt(np.mean(y[start + (whole - 1) * P:start + whole * P] ** 2)))
    if last > max_growth * max(first, np.finfo(float).tiny):
        raise IdentificationError(
            f"{what} grows from RMS {first:.6g} in the first measured period to {last:.6g} in period {whole} "
            f"(x {last / max(first, np.finfo(float).tiny):.3g}, more than x {max_growth:g}): the plant diverges under "
            f"the sweep; lower --amplitude or check the plant")


def is_periodic(u: np.ndarray, period: int) -> bool:
    if u.size < 2 * period:
        return False
    scale = float(np.max(np.abs(u))) or 1.0
    return bool(np.max(np.abs(u[period:] - u[:-period])) <= PERIODIC_RTOL * scale)


def frf_from_record(rec: Record, *, period_samples: int, settle_periods: int) -> tuple[FrequencyResponse, str]:
    """The FRF of a record: whole periods of a periodic input, else Welch H1 (Hann, 50 % overlap)."""
    P = period_samples
    n = rec.u.size
    if is_periodic(rec.u, P):
        skip = settle_periods * P
        whole = (n - skip) // P
        if whole < 1:
            raise IdentificationError(
                f"the record has {n} samples: after {settle_periods} settling period(s) of {P} samples no whole "
                f"period is left (ERA needs at least one, the coherence at least two)")
        route = f"periodic input: {whole} whole period(s) of {P} samples after {settle_periods} settling"
        check_steady(rec.y[: skip + whole * P], period_samples=P, settle_periods=settle_periods,
                     what="the recorded output")
        frf = h1(rec.u[: skip + whole * P], rec.y[: skip + whole * P], rec.sample_rate_hz, nperseg=P,
                 window="boxcar", noverlap=0, skip=skip)
        return frf, route
    route = f"non-periodic input: Welch H1, Hann window, {P} samples per segment, 50 % overlap"
    if n < P:
        raise IdentificationError(
            f"the record has {n} samples, fewer than --period-samples {P} (one Welch segment); "
            f"lower --period-samples or record longer")
    return h1(rec.u, rec.y, rec.sample_rate_hz, nperseg=P), route
