"""Open-loop identification experiments through the master, with the record kept on disk as it grows.

:func:`run_excitation` applies an excitation signal (a multisine of
:mod:`ffcore.excitation`) to a plant FMU; :func:`plant_step` its step response.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from ffcore.errors import FFCoreError, IdentificationError
from ffcore.excitation import Excitation

from .fmu import FMUInfo
from .master import drive

__all__ = ["ExcitationInterrupted", "PartialRecord", "run_excitation", "plant_step"]


class ExcitationInterrupted(KeyboardInterrupt):
    """Ctrl-C during the experiment; the record so far is on disk at `path`."""

    def __init__(self, path: Path, samples: int, total: int):
        super().__init__(f"sweep interrupted after {samples} of {total} samples")
        self.path, self.samples, self.total = path, samples, total


class PartialRecord:
    """Append-only CSV of an experiment in progress: ``time_s,input,output``.

    ``# key: value`` comment lines first (what :func:`read_record` reads back
    as defaults), then the header, then one block of whole rows per
    :meth:`append` (one ``write`` + ``fsync``): the file is a valid record
    after every chunk. Rewriting the file atomically at every chunk would cost
    O(N^2) formatting for a long sweep; appending costs O(N).
    """

    def __init__(self, path: Path, u: np.ndarray, sample_rate_hz: float, meta: dict):
        self.path = Path(path)
        self.u = np.asarray(u, dtype=float)
        self.fs = float(sample_rate_hz)
        self.rows = 0
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = open(self.path, "w", encoding="utf-8")
        head = "".join(f"# {k}: {v}\n" for k, v in meta.items()) + "time_s,input,output\n"
        self._write(head)

    def _write(self, text: str) -> None:
        self._fh.write(text)
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def append(self, k: int, y: np.ndarray) -> None:
        """Rows self.rows .. k - 1 (y holds at least k samples)."""
        if k <= self.rows:
            return
        idx = np.arange(self.rows, k)
        t = (idx / self.fs).tolist()
        self._write("".join(f"{a!r},{b!r},{c!r}\n" for a, b, c in zip(t, self.u[idx].tolist(), y[idx].tolist())))
        self.rows = k

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.close()


def run_excitation(info: FMUInfo, exc: Excitation, *, plant_input: str, plant_output: str, plant_params: dict,
              partial: Path, meta: dict, output_limit: float | None, progress) -> np.ndarray:
    """Apply `exc` to the FMU through the master, keeping the record on disk as it grows; returns y.

    y[k] is the output at t_k = k / fs (see :func:`ffc.cosim.drive`). The record
    goes to `partial` (:class:`PartialRecord`, `meta` as its header) every
    period, and the output is checked against `output_limit` there.

    Raises
    ------
    ExcitationInterrupted
        On Ctrl-C (after the record so far is written).
    FMUError, IdentificationError
        The FMU failed or diverged (non-finite output, or |y| above
        `output_limit`); the message names the value and where the record is kept.
    """
    fs = exc.sample_rate_hz
    n = exc.u.size
    period = exc.segments[0].length if exc.segments else n
    record = PartialRecord(partial, exc.u, fs, meta)
    t0 = last = time.perf_counter()

    def on_chunk(k, y):
        nonlocal last
        start = record.rows
        record.append(k, y)
        if output_limit and k > start:
            j = start + int(np.argmax(np.abs(y[start:k])))
            if abs(y[j]) > output_limit:
                raise IdentificationError(
                    f"the output {plant_output!r} of {info.name} reached {y[j]:.6g} at t = {j / fs:.6g} s, beyond "
                    f"--output-limit {output_limit:g}: the plant diverges under the sweep (amplitude "
                    f"{exc.amplitude:g}); lower --amplitude or check the FMU's parameters")
        now = time.perf_counter()
        if now - last >= 1.0 or k == n:
            last = now
            progress(f"sweep: {k}/{n} samples ({100 * k / n:.0f} %), {k // period} whole periods, "
                     f"{k / max(now - t0, 1e-9) / 1e3:.1f} k samples/s")

    try:
        y = drive(info, exc.u, 1.0 / fs, plant_input=plant_input, plant_output=plant_output,
                  plant_params=plant_params, chunk=period, on_chunk=on_chunk)
    except KeyboardInterrupt:
        record.close()
        raise ExcitationInterrupted(record.path, record.rows, n) from None
    except FFCoreError as err:
        record.close()
        raise type(err)(f"{err}; the {record.rows} samples recorded before are kept in {record.path}") from None
    record.close()
    return y


def plant_step(info: FMUInfo, amplitude: float, n: int, sample_rate_hz: float, *, plant_input: str,
               plant_output: str, plant_params: dict) -> np.ndarray:
    """The FMU's response to a step of `amplitude` held from t = 0, n samples."""
    return drive(info, np.full(n, float(amplitude)), 1.0 / sample_rate_hz, plant_input=plant_input,
                 plant_output=plant_output, plant_params=plant_params)
