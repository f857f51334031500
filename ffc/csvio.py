"""Small CSV writers/readers for signals (time-major, header row, SI units)."""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from ffcore.atomic import write_text_atomic
from ffcore.errors import FFCoreError

__all__ = ["write_columns", "read_columns", "read_table", "Table", "CSVError"]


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


@dataclass(frozen=True, eq=False)
class Table:
    """A headed numeric CSV: its columns and, for every data row, its line number in the file (1 = first line)."""

    header: list[str]
    columns: dict[str, np.ndarray]
    lines: np.ndarray

    def line(self, row: int) -> int:
        """The file line of data row `row` (0-based), the number every message gives."""
        return int(self.lines[row])


def read_table(path, names: Sequence[str] | None = None) -> Table:
    """Read a headed numeric CSV (``#`` lines are comments); with `names`, check they are present.

    Every error names the file and, for a bad value, its line (as an editor numbers them) and column.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise CSVError(f"CSV file {str(path)!r} cannot be read ({exc.strerror})") from exc
    except UnicodeDecodeError:
        raise CSVError(f"CSV file {str(path)!r} is not UTF-8 text") from None
    rows = [(i + 1, ln) for i, ln in enumerate(text.splitlines()) if ln.strip() and not ln.lstrip().startswith("#")]
    if not rows:
        raise CSVError(f"CSV file {str(path)!r} is empty")
    header_line, header_text = rows[0]
    header = [h.strip() for h in header_text.split(",")]
    if any(not h for h in header) or len(set(header)) != len(header):
        raise CSVError(f"CSV file {str(path)!r}, line {header_line}: the header {header_text.strip()!r} must name "
                       f"every column once")
    for name in names or ():
        if name not in header:
            raise CSVError(f"CSV file {str(path)!r} has no column {name!r}; it has {header}")
    if len(rows) == 1:
        raise CSVError(f"CSV file {str(path)!r} has a header ({', '.join(header)}) but no data rows")
    data = np.empty((len(rows) - 1, len(header)))
    lines = np.empty(len(rows) - 1, dtype=int)
    for r, (line, row) in enumerate(rows[1:]):
        fields = row.split(",")
        if len(fields) != len(header):
            raise CSVError(f"CSV file {str(path)!r}, line {line}: {len(fields)} values; expected {len(header)}, "
                           f"one per header column ({', '.join(header)})")
        for c, item in enumerate(fields):
            try:
                data[r, c] = float(item)
            except ValueError:
                raise CSVError(f"CSV file {str(path)!r}, line {line}, column {header[c]!r}: {item.strip()!r} is not "
                               f"a number") from None
        lines[r] = line
    return Table(header, {h: data[:, i] for i, h in enumerate(header)}, lines)


def read_columns(path, names: Sequence[str] | None = None) -> dict[str, np.ndarray]:
    """Read a headed numeric CSV (see :func:`read_table`); with `names`, check they are present."""
    return read_table(path, names).columns
