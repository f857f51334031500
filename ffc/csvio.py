"""Small CSV writers/readers for signals (time-major, header row, SI units)."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Sequence

import numpy as np

from ffcore.atomic import write_text_atomic
from ffcore.errors import FFCoreError

__all__ = ["write_columns", "read_columns", "CSVError"]


class CSVError(FFCoreError, ValueError):
    """A CSV file is malformed or lacks the named columns."""


def write_columns(path, names: Sequence[str], columns: Sequence[np.ndarray]) -> Path:
    """Write equal-length columns with a header, atomically, full precision."""
    cols = [np.asarray(c, dtype=float) for c in columns]
    n = cols[0].size
    for name, c in zip(names, cols):
        if c.size != n:
            raise CSVError(f"column {name!r} has {c.size} rows; expected {n}")
    buf = io.StringIO()
    buf.write(",".join(names) + "\n")
    np.savetxt(buf, np.column_stack(cols), delimiter=",", fmt="%.17g")
    return write_text_atomic(path, buf.getvalue())


def read_columns(path, names: Sequence[str] | None = None) -> dict[str, np.ndarray]:
    """Read a headed numeric CSV; with `names`, check they are present."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise CSVError(f"CSV file {str(path)!r} cannot be read ({exc.strerror})") from exc
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.startswith("#")]
    if not lines:
        raise CSVError(f"CSV file {str(path)!r} is empty")
    header = [h.strip() for h in lines[0].split(",")]
    if len(lines) == 1:
        raise CSVError(f"CSV file {str(path)!r} has a header ({','.join(header)}) but no data rows")
    try:
        data = np.loadtxt(io.StringIO("\n".join(lines[1:])), delimiter=",", ndmin=2)
    except ValueError as exc:
        raise CSVError(f"CSV file {str(path)!r}: {exc}") from exc
    if data.shape[1] != len(header):
        raise CSVError(f"CSV file {str(path)!r} has {data.shape[1]} columns but a header of {len(header)}")
    cols = {h: data[:, i] for i, h in enumerate(header)}
    for name in names or ():
        if name not in cols:
            raise CSVError(f"CSV file {str(path)!r} has no column {name!r}; it has {header}")
    return cols
